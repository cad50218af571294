"""No private name crosses a module boundary inside lisfem/ (issue 32).

A name with a leading underscore belongs to the module that defines it. Another lisfem module
may neither import it (``from lisfem.x import _helper``) nor read it through the module
(``x._helper``, ``lisfem.x._helper``); a name two modules share is public in the one that
defines it. The check reads the source (AST), imports nothing, and covers module-level and
function-level imports alike. Reading ``obj._attr`` of another module's *objects* is not checked
here (telling a module's objects apart needs types). Tests may still test a module's private
helpers: only lisfem/ is checked.
"""

from __future__ import annotations

import ast
import pathlib

from test_imports import MODULES        # lisfem module name -> path (one walk of lisfem/)

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _dotted(node) -> str | None:
    """``a.b.c`` for a Name/Attribute chain, else None."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    parts.append(node.id)
    return ".".join(reversed(parts))


def crossings(source: str, module: str, modules=MODULES) -> list:
    """``(line, text)`` for every private name of another lisfem module that ``source`` (the
    text of lisfem module ``module``) imports or reads through that module."""
    tree = ast.parse(source)
    found = []
    aliases = {}      # local name -> lisfem module it is bound to
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:      # a relative import: resolve it against this module's package
                base = module.split(".")
                if modules.get(module, pathlib.Path()).name != "__init__.py":
                    base = base[:-1]
                base = base[:len(base) - (node.level - 1)]
                source_mod = ".".join(base + ([node.module] if node.module else []))
            else:
                source_mod = node.module or ""
            if not (source_mod == "lisfem" or source_mod.startswith("lisfem.")):
                continue
            for a in node.names:
                if f"{source_mod}.{a.name}" in modules:
                    aliases[a.asname or a.name] = f"{source_mod}.{a.name}"
                elif _private(a.name) and source_mod != module:
                    found.append((node.lineno, f"from {source_mod} import {a.name}"))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name in modules:
                    # ``import lisfem.x.y`` binds ``lisfem``; ``import lisfem.x.y as m`` binds m
                    aliases[a.asname] = a.name if a.asname else None
    aliases.pop(None, None)
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and _private(node.attr)):
            continue
        base = _dotted(node.value)
        if base is None:
            continue
        head, _, rest = base.partition(".")
        target = aliases.get(head)
        if target is not None:
            target = f"{target}.{rest}" if rest else target
        elif head == "lisfem":
            target = base
        if target in modules and target != module:
            found.append((node.lineno, f"{base}.{node.attr} ({target}.{node.attr})"))
    return sorted(set(found))


def test_the_check_finds_each_kind_of_crossing():
    """The detector itself: each form is caught, and the allowed forms are not."""
    mods = {"lisfem.a": pathlib.Path("lisfem/a.py"), "lisfem.b": pathlib.Path("lisfem/b.py"),
            "lisfem.pkg": pathlib.Path("lisfem/pkg/__init__.py"),
            "lisfem.pkg.c": pathlib.Path("lisfem/pkg/c.py")}
    bad = (
        "from lisfem.b import _helper\n"                  # 1: a private name imported
        "from lisfem.pkg import c\n"
        "import lisfem.b as bee\n"
        "import lisfem.pkg.c\n"
        "def f():\n"
        "    from lisfem.pkg.c import public, _LIMIT\n"   # 6: inside a function too
        "    return c._x, bee._y, lisfem.pkg.c._z\n"      # 7: three reads through modules
    )
    got = crossings(bad, "lisfem.a", mods)
    assert [line for line, _ in got] == [1, 6, 7, 7, 7], got
    fine = (
        "from lisfem.b import helper, __version__\n"
        "from lisfem.a import _mine\n"                    # its own private name
        "import numpy as np\n"
        "x = np._NoValue\n"                               # not a lisfem module
        "def g(self, obj):\n"
        "    return self._cache, obj._field\n"            # objects: not checked here
    )
    assert crossings(fine, "lisfem.a", mods) == []
    # a relative import resolves against the package
    assert crossings("from .c import _x\n", "lisfem.pkg", mods) == [(1, "from lisfem.pkg.c import _x")]


def test_no_private_name_crosses_a_module_boundary():
    assert len(MODULES) > 50          # the package was found
    found = {str(path.relative_to(ROOT)): hits for module, path in MODULES.items()
             if (hits := crossings(path.read_text(), module))}
    assert not found, (
        "private names of other lisfem modules (make the name public in its defining module, "
        "or move it to the module that uses it):\n"
        + "\n".join(f"  {f}:{line}: {text}" for f, hits in sorted(found.items())
                     for line, text in hits))


def test_public_names_point_at_their_defining_modules():
    """``lisfem._PUBLIC`` maps each function and class to the module that defines it, not to a
    package face that re-exports it."""
    import importlib

    import lisfem

    wrong = {}
    for name, (module, attr) in lisfem._PUBLIC.items():
        if attr is None:
            continue
        home = getattr(getattr(importlib.import_module(module), attr), "__module__", module)
        if home != module:
            wrong[name] = f"{module} (defined in {home})"
    assert not wrong, wrong
