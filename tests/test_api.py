"""The public API: every name re-exported by lisfem resolves, and importing lisfem is light."""

import subprocess
import sys

import lisfem


def test_every_public_name_resolves():
    for name in lisfem.__all__:
        assert getattr(lisfem, name) is not None, name


def test_import_lisfem_and_analytic_do_not_import_jax():
    code = "import sys, lisfem, lisfem.analytic; print('jax' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_public_functions_are_not_shadowed_by_submodules():
    """``lisfem.sweep`` is the function even after its module has been imported."""
    import importlib

    importlib.import_module("lisfem.sweeps")
    importlib.import_module("lisfem.extrapolate")
    for name, (_, attr) in lisfem._LAZY.items():
        if attr is not None:      # declared as a function or class, not a module
            assert not isinstance(getattr(lisfem, name), type(lisfem)), f"lisfem.{name}"
