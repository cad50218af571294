"""The on-disk kernel cache (lisfem.runtime.kernels.Kernel): a loaded executable gives the numbers a fresh
compilation gives, a damaged entry is compiled again, and no cache directory means no files."""

import os

import numpy as np
import pytest

import lisfem
from lisfem.runtime import kernels as _jax
from lisfem.runtime.kernels import Kernel, jax, jnp
from lisfem.assembly.problem import Problem


def _f(q):
    return jnp.sin(q[:, 0]) * q[:, 1], jnp.sqrt(q[:, 0] ** 2 + q[:, 1] ** 2)


@pytest.fixture
def cache_dir(tmp_path):
    old = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(tmp_path))
    yield tmp_path / "lisfem-kernels"
    jax.config.update("jax_compilation_cache_dir", old)


def test_loaded_kernel_matches_compiled_one_bitwise(cache_dir):
    q = np.random.default_rng(1).random((64, 2))
    k1 = Kernel(_f, key=("test", "f"))
    a = k1(q)
    assert len(os.listdir(cache_dir)) == 1
    loaded = _jax.stats.loaded
    k2 = Kernel(_f, key=("test", "f"))          # a new process would build it like this
    b = k2(q)
    assert _jax.stats.loaded == loaded + 1
    ref = jax.jit(_f)(q)
    for x, y, z in zip(a, b, ref):
        assert np.array_equal(np.asarray(x), np.asarray(y))
        assert np.array_equal(np.asarray(x), np.asarray(z))


def test_damaged_entry_is_compiled_again(cache_dir):
    q = np.random.default_rng(2).random((64, 2))
    Kernel(_f, key=("test", "damaged"))(q)
    (path,) = list(cache_dir.iterdir())
    path.write_bytes(b"not an executable")
    compiled = _jax.stats.compiled
    out = Kernel(_f, key=("test", "damaged"))(q)
    assert _jax.stats.compiled == compiled + 1
    assert np.allclose(np.asarray(out[1]), np.hypot(q[:, 0], q[:, 1]), rtol=1e-15, atol=0)
    assert path.read_bytes() != b"not an executable"     # rewritten


def test_no_cache_directory_writes_nothing(tmp_path):
    old = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", None)
    try:
        assert _jax.kernel_cache_dir() is None
        compiled = _jax.stats.compiled
        Kernel(_f, key=("test", "nodir"))(np.ones((64, 2)))
        assert _jax.stats.compiled == compiled + 1
    finally:
        jax.config.update("jax_compilation_cache_dir", old)


def test_other_dtype_still_evaluates():
    k = Kernel(_f, key=None)
    k(np.ones((64, 2)))
    out = k(np.ones((64, 2), dtype=np.float32))
    assert np.asarray(out[1]).shape == (64,)


def test_problem_values_do_not_depend_on_the_kernel_batch():
    """Kernels run on at least 1024 rows; the NumPy side keeps its own padding."""
    d = np.radians
    s = lisfem.lis_droplet(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15),
                           theta_og_cb=d(15), droplet_volume=1.0, oil_volume=2e-3,
                           resolution=8)
    prob = Problem(s)
    assert prob.nk >= 1024 and prob.ne_pad == 64
    e, v, c = prob.values(np.asarray(s.vertices))
    lin = prob.linearize(np.asarray(s.vertices), np.zeros(len(v)), np.zeros(prob.m))
    assert np.isclose(e, lin.energy, rtol=0, atol=1e-14)
    assert np.allclose(v, lin.volumes, rtol=0, atol=1e-15)


# --- the key covers every source file of the package ---------------------------------------

_RUNNER = """\
import json, sys
import lisfem
from lisfem.runtime import kernels as _jax
from lisfem.cli import main
code = main(sys.argv[1:])
print(json.dumps(dict(code=code, compiled=_jax.stats.compiled, loaded=_jax.stats.loaded,
                      package=lisfem.__file__)))
"""


def _sessile_exact(tension):
    """The continuum half-scene energy of datafiles/sessile_drop_2d.fe with ``tension`` on the
    free surface (wetting energy -0.5 x unchanged): Young's angle t = acos(0.5 / tension), the
    arc R^2 (t - sin t cos t) = 1, energy tension * sqrt(t - sin t cos t)."""
    import math
    t = math.acos(0.5 / tension)
    return tension * math.sqrt(t - math.sin(t) * math.cos(t))


def test_edit_anywhere_in_the_package_recompiles_the_kernels(tmp_path):
    """The 1.001 edit of ``LineTension.element_value`` (lisfem/model/builtin_terms.py, a module the
    kernel's trace reaches) in a copy of the package: with the disk cache on, the next process
    compiles again and reports the new energy, not the one of the cached kernel."""
    import json
    import shutil
    from helpers import ROOT, run_python

    shutil.copytree(ROOT / "lisfem", tmp_path / "lisfem",
                    ignore=shutil.ignore_patterns("__pycache__"))
    runner = tmp_path / "runner.py"    # its folder comes first on sys.path: the copy is imported
    runner.write_text(_RUNNER)
    out = tmp_path / "out.json"
    env = dict(LISFEM_CACHE_DIR=str(tmp_path / "cache"), LISFEM_KERNEL_CACHE="1")

    def run():
        p = run_python(str(runner), "run", "datafiles/sessile_drop_2d.fe", "-q",
                       "--json", str(out), env=env, path=(tmp_path,))
        assert p.returncode == 0, p.stderr
        info = json.loads(p.stdout.strip().splitlines()[-1])
        assert info["code"] == 0 and info["package"].startswith(str(tmp_path)), info
        return info, json.loads(out.read_text())["energy"]

    # the 64-edge energy lies 1.5e-5 above the continuum (O(N^-2)); the edit moves it 1.3e-3
    tol = 4e-5
    first, e0 = run()
    assert first["compiled"] > 0 and abs(e0 - _sessile_exact(1.0)) < tol
    warm, e = run()
    assert warm["loaded"] > 0 and warm["compiled"] == 0 and e == e0
    src = tmp_path / "lisfem" / "model" / "builtin_terms.py"
    text = src.read_text()
    old = "return element.measure(*ends, xp)"
    assert text.count(old) == 1
    src.write_text(text.replace(old, "return 1.001 * element.measure(*ends, xp)"))
    edited, e1 = run()
    assert edited["compiled"] > 0 and edited["loaded"] == 0
    assert abs(e1 - _sessile_exact(1.001)) < tol


def test_the_source_list_is_found_by_walking_the_package(tmp_path):
    """Every ``*.py`` at any depth, ``__pycache__`` left out; a change of content (even one of
    equal size) or a new file in a sub-folder changes the digest."""
    pkg = tmp_path / "pkg"
    (pkg / "sub" / "deeper").mkdir(parents=True)
    (pkg / "__pycache__").mkdir()
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    (pkg / "__pycache__" / "a.cpython.py").write_text("")
    (pkg / "notes.txt").write_text("")
    assert _jax._package_sources(str(pkg)) == ["a.py", "sub/b.py"]
    d0 = _jax._sources_digest(str(pkg))
    (pkg / "a.py").write_text("x = 2\n")                       # same size
    d1 = _jax._sources_digest(str(pkg))
    (pkg / "sub" / "deeper" / "c.py").write_text("")
    d2 = _jax._sources_digest(str(pkg))
    assert len({d0, d1, d2}) == 3
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "deeper" / "c.py").unlink()
    assert _jax._sources_digest(str(pkg)) == d0
    here = _jax.package_root()
    assert os.path.isfile(os.path.join(here, "__init__.py")) and os.path.basename(here) == "lisfem"
    found = _jax._package_sources(here)
    assert {"runtime/kernels.py", "model/terms.py", "model/builtin_terms.py", "evolver/expr.py",
            "cli/errors.py"} <= set(found)
