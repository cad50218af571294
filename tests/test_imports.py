"""The import graph of lisfem: no cycle, and every import goes down the stages of the flow.

The stages are the package's folders (:data:`STAGES`, bottom first); the rules are read from the
folders, not from a list of modules, so a new module is checked the moment it exists and a new
folder fails :func:`test_every_module_sits_in_a_stage` until it is given its place.

Every ``import`` and ``from ... import`` in every module under ``lisfem/`` is read from the AST,
wherever it stands (module level or inside a function), and resolved to a lisfem module.
"""

import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent / "lisfem"

#: the folders in the order of the flow, bottom first: a module imports from its own folder or
#: from a folder listed before it. ``lis`` is the layer on top of the core; ``io``, ``evolver``
#: and ``cli`` are the front ends, which reach ``lis`` only through the problem-kind registry.
STAGES = ("runtime", "model", "mesh", "assembly", "solver", "accuracy", "studies", "exact", "io",
          "lis", "evolver", "cli")
#: the general core: names no problem family (the LIS vocabulary below stays in lis/)
CORE = STAGES[:STAGES.index("exact") + 1]
FRONT_END_STAGES = ("io", "evolver", "cli")
#: the package face (lisfem/__init__.py, lisfem/__main__.py): above every stage
TOP = "lisfem"


def _module_name(path: pathlib.Path) -> str:
    parts = ["lisfem", *path.relative_to(ROOT).with_suffix("").parts]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def stage(module: str) -> str:
    """The folder a module sits in (``lisfem.mesh.topology`` -> ``mesh``); TOP for the face."""
    parts = module.split(".")
    if len(parts) == 1 or MODULES[module].parent == ROOT:
        return TOP
    return parts[1]


def _resolve(name: str) -> str | None:
    """The lisfem module ``name`` is, or the nearest enclosing one (``lisfem.x.attr`` ->
    ``lisfem.x``); None outside lisfem."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str) -> set:
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            # ``from pkg import name``: the submodule pkg.name if there is one, else pkg
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base
                     for a in node.names]
        else:
            continue
        for n in names:
            target = _resolve(n) if n.startswith("lisfem") else None
            if target and target != module and target != "lisfem":
                out.add(target)
    return out


GRAPH = {m: _imports(m) for m in MODULES}


def test_the_walk_sees_the_known_imports():
    assert "lisfem.model.kinds" in GRAPH["lisfem.accuracy.loop"]
    assert "lisfem.solver.driver" in GRAPH["lisfem.accuracy.loop"]       # inside a function
    assert "lisfem.model.kinds" in GRAPH["lisfem.evolver.builder"]       # a relative import
    assert "lisfem.evolver.commands" in GRAPH["lisfem.evolver.builder"]  # ``from . import commands``


def test_every_module_sits_in_a_stage():
    loose = sorted(m for m in MODULES if stage(m) not in (*STAGES, TOP))
    assert not loose, f"modules in a folder that has no place in STAGES: {loose}"
    top = sorted(m for m in MODULES if stage(m) == TOP)
    assert top == ["lisfem", "lisfem.__main__"], f"modules loose at the top of lisfem/: {top}"


def test_no_import_cycle():
    state: dict = {}
    stack: list = []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for t in sorted(GRAPH[m]):
            if state.get(t) == "open":
                cycle = stack[stack.index(t):] + [t]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = "done"

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)


def _upward(module: str) -> list:
    """The imports of ``module`` that go up the stages, or from a front end into lis/."""
    here = stage(module)
    if here == TOP:
        return []
    rank = STAGES.index(here)
    bad = []
    for t in sorted(GRAPH[module]):
        there = stage(t)
        if there == TOP or STAGES.index(there) > rank:
            bad.append(t)
        elif here in FRONT_END_STAGES and there == "lis":
            bad.append(t)
    return bad


@pytest.mark.parametrize("stage_name", STAGES)
def test_each_stage_imports_only_what_lies_below(stage_name):
    bad = {m: _upward(m) for m in MODULES if stage(m) == stage_name}
    bad = {m: t for m, t in bad.items() if t}
    assert not bad, f"imports up the stages (STAGES, bottom first: {STAGES}): {bad}"


def test_the_rule_catches_an_upward_import():
    """The check itself: a core module importing the CLI, or a front end importing lis/, is
    caught (the graph is patched, not the code)."""
    module = "lisfem.studies.grid"
    saved = GRAPH[module]
    try:
        GRAPH[module] = saved | {"lisfem.cli.common"}
        assert "lisfem.cli.common" in _upward(module)
        GRAPH[module] = saved | {"lisfem.lis.analytic"}
        assert "lisfem.lis.analytic" in _upward(module)
    finally:
        GRAPH[module] = saved
    front = "lisfem.cli.output"
    saved = GRAPH[front]
    try:
        GRAPH[front] = saved | {"lisfem.lis.report"}
        assert "lisfem.lis.report" in _upward(front)
    finally:
        GRAPH[front] = saved


# --- LIS knowledge stays in lis/ -----------------------------------------------------------------

#: words only the LIS layer may use in code (string constants and names outside docstrings and
#: comments): the kind's name, its measured quantities and its parameters
LIS_WORDS = ("lis_droplet", "theta_app", "theta_ow_cb", "theta_og_cb", "theta_o", "theta_w",
             "theta_g", "droplet_volume", "oil_volume", "pressure_ratio", "ridge")
#: the package face declares the kind by name (the registry's one line)
LIS_ALLOWED = {"lisfem": {"lis_droplet"}}


def _code_words(path: pathlib.Path) -> set:
    """String constants and identifiers of a module, docstrings left out."""
    tree = ast.parse(path.read_text(), str(path))
    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docstrings.add(id(body[0].value))
    words = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                and id(node) not in docstrings:
            words.add(node.value)
        elif isinstance(node, ast.Name):
            words.add(node.id)
        elif isinstance(node, ast.Attribute):
            words.add(node.attr)
        elif isinstance(node, ast.arg):
            words.add(node.arg)
        elif isinstance(node, ast.keyword) and node.arg:
            words.add(node.arg)
    return words


def lis_knowledge(module: str) -> list:
    """The LIS words a module outside lis/ uses in its code (not its docstrings or comments):
    a word counts where it stands whole (``theta_app``, ``theta_app_error``, ``"theta_app [deg]"``;
    not ``theta_o`` inside ``theta_og_cb``, nor ``ridge`` inside ``bridge``)."""
    allowed = LIS_ALLOWED.get(module, set())
    words = _code_words(MODULES[module])
    return sorted(word for word in LIS_WORDS if word not in allowed and any(
        re.search(rf"(?<![A-Za-z0-9]){word}(?![a-z0-9])", w) for w in words))


@pytest.mark.parametrize("stage_name", [s for s in STAGES if s != "lis"])
def test_no_lis_knowledge_outside_lis(stage_name):
    bad = {m: lis_knowledge(m) for m in MODULES if stage(m) == stage_name}
    bad = {m: w for m, w in bad.items() if w}
    assert not bad, ("LIS knowledge outside lisfem/lis/ (reach it through the problem kind's "
                     f"hooks, lisfem.model.kinds): {bad}")


def test_the_lis_check_sees_lis_words():
    assert "theta_app" in lis_knowledge("lisfem.lis.report")
    assert lis_knowledge("lisfem") == []
