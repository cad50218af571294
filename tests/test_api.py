"""The public API: the curated names of ``lisfem`` resolve, ``import lisfem`` is light, and what
is not public stays importable from its module."""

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
