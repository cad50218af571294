"""The public API: the curated names of ``lisfem`` resolve, ``import lisfem`` is light, and what
is not public stays importable from its module."""

import pytest

import lisfem

from helpers import run_python


def test_every_public_name_resolves():
    for name in lisfem.__all__:
        assert getattr(lisfem, name) is not None, name
    assert sorted(dir(lisfem)) == sorted(lisfem.__all__)


def test_every_public_name_imports_in_a_fresh_process():
    """``from lisfem import NAME`` for every name of ``__all__``, nothing imported before."""
    names = [n for n in lisfem.__all__ if n != "__version__"]
    code = f"from lisfem import {', '.join(names)}\nprint('ok')"
    out = run_python("-c", code, check=True).stdout
    assert out.strip() == "ok"


def test_import_lisfem_imports_neither_jax_nor_scipy():
    code = ("import sys, lisfem, lisfem.lis.analytic; "
            "print(*(m in sys.modules for m in ('jax', 'jaxlib', 'scipy')))")
    assert run_python("-c", code, check=True).stdout.split() == ["False", "False", "False"]


def test_mesh_operations_and_helpers_live_in_their_modules():
    from lisfem import accuracy as extrapolate, mesh
    for name in ("refine", "resample", "refine_long", "delete_short", "split_edges",
                 "average_vertices", "coarsen", "redistribute", "edges_cross"):
        assert callable(getattr(mesh, name)), name
        assert name not in lisfem.__all__ and not hasattr(lisfem, name), name
    for name in ("richardson", "Richardson", "solve_levels"):
        assert getattr(extrapolate, name) is not None
        assert name not in lisfem.__all__, name


def test_public_functions_are_not_shadowed_by_submodules():
    """``lisfem.sweep`` is the function even after its module has been imported."""
    import importlib

    importlib.import_module("lisfem.studies.line_sweep")
    importlib.import_module("lisfem.accuracy")
    for name, (_, attr) in lisfem._PUBLIC.items():
        if attr is not None:      # declared as a function or class, not a module
            assert not isinstance(getattr(lisfem, name), type(lisfem)), f"lisfem.{name}"


# --- docstrings a reader can scan (numpydoc, as NumPy and SciPy write them) -------------------

#: the public functions and classes (not the modules), by name, without importing them
PUBLIC_OBJECTS = sorted(n for n, (_, attr) in lisfem._PUBLIC.items() if attr is not None)


def _section(doc: str, title: str):
    """The lines of the numpydoc section ``title`` (a title line underlined with dashes), or
    None when there is none."""
    lines = doc.splitlines()

    def header(i):
        return i + 1 < len(lines) and lines[i + 1].strip() and set(lines[i + 1].strip()) == {"-"}

    for i, line in enumerate(lines):
        if line.strip() == title and header(i):
            out = []
            for j in range(i + 2, len(lines)):
                if header(j):
                    break
                out.append(lines[j])
            return out
    return None


def _documented(section) -> set:
    """The parameter names a Parameters section describes: its unindented lines,
    ``name : type`` or ``name1, name2 : type`` (``*args``/``**kwargs`` without the stars)."""
    names = set()
    for line in section:
        if line and not line[0].isspace():
            for name in line.split(" : ")[0].split(","):
                names.add(name.strip().lstrip("*"))
    return names


@pytest.mark.parametrize("name", PUBLIC_OBJECTS)
def test_public_entry_point_docstring_has_numpydoc_sections(name):
    """Every public function and class: a Parameters section naming every argument of its
    signature (a class: its constructor's fields); a function also a Returns section."""
    import inspect

    obj = getattr(lisfem, name)
    assert inspect.isclass(obj) or callable(obj), name
    doc = inspect.getdoc(obj) or ""
    params = _section(doc, "Parameters")
    assert params is not None, f"lisfem.{name}: no Parameters section"
    if not inspect.isclass(obj):
        returns = _section(doc, "Returns")
        assert returns and any(line.strip() for line in returns), \
            f"lisfem.{name}: no Returns section"
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):       # an exception class: its message, no signature
        return
    wanted = {p.name for p in sig.parameters.values() if p.name != "self"}
    missing = wanted - _documented(params)
    assert not missing, f"lisfem.{name}: Parameters does not describe {sorted(missing)}"


def test_to_uncertainties_is_public_and_loads_its_package_only_when_called():
    """``lisfem.to_uncertainties`` is :func:`lisfem.io.uncertain.to_uncertainties`; resolving
    the name imports neither ``uncertainties`` (the optional extra) nor JAX."""
    from lisfem.io.uncertain import to_uncertainties

    assert "to_uncertainties" in lisfem.__all__
    assert lisfem.to_uncertainties is to_uncertainties
    code = ("import sys, lisfem; f = lisfem.to_uncertainties; "
            "print(*(m in sys.modules for m in ('uncertainties', 'jax')))")
    assert run_python("-c", code, check=True).stdout.split() == ["False", "False"]
