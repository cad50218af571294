"""The import graph of lisfem: no cycle, and the core imports none of the layers on top of it.

Every ``import`` and ``from ... import`` in every module under ``lisfem/`` is read from the AST,
wherever it stands (module level or inside a function), and resolved to a lisfem module.
"""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent / "lisfem"

#: the general core: it may offer hooks (lisfem.model.kinds) but names no layer
CORE = ("scene", "elements", "integrals", "assembly", "kkt", "solver", "mesh", "chains",
        "levels", "mesh_ops", "tangle", "continuation", "admissibility", "extrapolate",
        "richardson", "noise", "accuracy", "sweeps", "sweep_csv", "analytic", "measure", "kinds",
        "diagnosis", "validation", "export", "catalogue", "_jax", "_imports", "terms",
        "parameters", "parameter_derivatives")
#: the layers on top of the core and the test oracle
LAYERS = ("lisfem.lis", "lisfem.evolver", "lisfem.cli", "lisfem.exact.reference")


def _module_name(path: pathlib.Path) -> str:
    parts = ["lisfem", *path.relative_to(ROOT).with_suffix("").parts]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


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
    assert "lisfem.solver" in GRAPH["lisfem.accuracy.loop"]             # inside a function
    assert "lisfem.model.kinds" in GRAPH["lisfem.evolver.builder"]           # a relative import
    assert "lisfem.evolver.commands" in GRAPH["lisfem.evolver.builder"]     # ``from . import commands``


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


@pytest.mark.parametrize("name", CORE)
def test_core_imports_no_layer(name):
    module = f"lisfem.{name}"
    assert module in MODULES, f"{module} is listed as core but does not exist"
    bad = sorted(t for t in GRAPH[module]
                 if any(t == lay or t.startswith(lay + ".") for lay in LAYERS))
    assert not bad, f"{module} imports {bad}"


FRONT_ENDS = sorted(m for m in MODULES if m.startswith(("lisfem.cli", "lisfem.evolver")))


@pytest.mark.parametrize("module", FRONT_ENDS)
def test_front_ends_import_no_lis_layer(module):
    """cli/ and fe/ reach the LIS layer only through the problem-kind registry."""
    bad = sorted(t for t in GRAPH[module] if t == "lisfem.lis" or t.startswith("lisfem.lis."))
    assert not bad, f"{module} imports {bad}"


def test_the_front_end_walk_covers_both_packages():
    assert "lisfem.cli.output" in FRONT_ENDS and "lisfem.evolver.datafile" in FRONT_ENDS
