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
