"""Could a warm ``lisfem run`` skip ``import jax``? A compiled kernel run through jaxlib alone.

lisfem keeps its compiled kernels on disk (``lisfem.runtime.kernels.Kernel``); a warm process only loads
and runs them, so in principle it needs jaxlib (the XLA runtime) but not jax (tracing,
autodiff, lowering). This measures what that would save and what it takes, on the installed
jax/jaxlib (``--path DIR`` puts another ``pip install --target`` first on ``PYTHONPATH``):

1. a subprocess with jax compiles a kernel of lisfem's shape (1024 rows, float64: values and
   derivatives of a smooth function), serialises the XLA executable and its outputs;
2. a subprocess with **jaxlib only** deserialises it, runs it and compares the outputs with
   jax's, bit for bit; it fails if anything imports jax;
3. interleaved rounds time three processes: ``import numpy, scipy.sparse.linalg`` (the floor),
   the same plus jaxlib's load-and-run, and the same plus ``import jax`` and jax's
   load-and-run (``jax.experimental.serialize_executable``, what lisfem does today).

The jaxlib-only path needs private API (``jaxlib._jax``: ``get_tfrt_cpu_client``,
``deserialize_executable``, ``batched_device_put``, ``execute_sharded``,
``buffer_to_dlpack_managed_tensor``) and stand-ins for jax's Python sharding class (the
attributes the C++ code reads from it, found by trial); the C++ layer also tries to import jax
when it wraps outputs, which the script must block. See docs/benchmarks.md for the verdict.

Run: python benchmarks/bench_jaxlib_only.py [--rounds 7] [--path DIR]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

MAKE = r'''
import pickle, sys
import numpy as np
import jax, jax.numpy as jnp
jax.config.update("jax_enable_x64", True)
def f(x, y):
    e = jnp.sin(x) * y + x ** 3
    return e.sum(axis=1), jax.vmap(jax.grad(lambda r, s: (jnp.sin(r) * s + r ** 3).sum()))(x, y)
spec = jax.ShapeDtypeStruct((1024, 4), np.float64)
compiled = jax.jit(f).lower(spec, spec).compile()
exe = compiled._executable.xla_executable
x = np.random.default_rng(0).random((1024, 4)); y = x + 1.0
ref = [np.asarray(o) for o in jax.tree_util.tree_leaves(compiled(x, y))]
from jax.experimental import serialize_executable as se
with open(sys.argv[1], "wb") as fh:        # plain bytes and arrays: no jax object inside
    pickle.dump(dict(xla=exe.client.serialize_executable(exe), x=x, y=y, ref=ref), fh)
with open(sys.argv[1] + ".jax", "wb") as fh:
    pickle.dump(se.serialize(compiled), fh)
'''

#: load and run through jaxlib alone (the private-API shims are the point of the experiment)
JAXLIB_ONLY = r'''
import pickle, sys
import numpy as np, scipy.sparse.linalg
class _NoJax:          # the C++ layer looks for jax when it wraps outputs: refuse it
    def find_spec(self, name, path=None, target=None):
        if name == "jax" or name.startswith("jax."):
            raise ImportError("jax is not to be imported here")
sys.meta_path.insert(0, _NoJax())
import jaxlib._jax as j
try:
    from jaxlib._hlo import HloSharding          # jaxlib 0.10
except ImportError:
    HloSharding = j.HloSharding                  # jaxlib 0.7-0.9
with open(sys.argv[1], "rb") as fh:
    d = pickle.load(fh)
client = j.get_tfrt_cpu_client(asynchronous=False)
dev = client.local_devices()[0]
exe = client.deserialize_executable(d["xla"], j.DeviceList((dev,)), None)
class Aval:            # what batched_device_put reads of jax's abstract value
    def __init__(self, a):
        self.shape, self.dtype, self.weak_type, self.ndim = a.shape, a.dtype, False, a.ndim
class Sharding(j.SingleDeviceSharding):   # what the C++ code reads of jax's Python sharding
    memory_kind = property(lambda self: self._memory_kind)
    _device_assignment = property(lambda self: (self._device,))
    device_set = property(lambda self: {self._device})
    is_fully_addressable = is_fully_replicated = True
    num_devices = 1
    def _to_xla_hlo_sharding(self, ndim):
        return HloSharding.replicate()
    def shard_shape(self, shape):
        return shape
sharding = Sharding(dev)
args = [j.batched_device_put(Aval(a), sharding, [a], [dev], enable_x64=True)
        for a in (d["x"], d["y"])]
class _Host:           # numpy reads a device buffer through DLPack
    def __init__(self, a): self.a = a
    def __dlpack__(self, stream=None, **kw): return j.buffer_to_dlpack_managed_tensor(self.a)
    def __dlpack_device__(self): return (1, 0)
outs = exe.execute_sharded(args).disassemble_into_single_device_arrays()
vals = [np.from_dlpack(_Host(o[0])).copy() for o in outs]
same = len(vals) == len(d["ref"]) and all(np.array_equal(v, r) for v, r in zip(vals, d["ref"]))
assert "jax" not in sys.modules
print("identical" if same else "DIFFERENT")
'''

WITH_JAX = r'''
import pickle, sys
import numpy as np, scipy.sparse.linalg
import jax
jax.config.update("jax_enable_x64", True)
from jax.experimental import serialize_executable as se
with open(sys.argv[1], "rb") as fh:
    d = pickle.load(fh)
with open(sys.argv[1] + ".jax", "rb") as fh:
    compiled = se.deserialize_and_load(*pickle.load(fh))
vals = [np.asarray(o) for o in jax.tree_util.tree_leaves(compiled(d["x"], d["y"]))]
print("identical" if all(np.array_equal(v, r) for v, r in zip(vals, d["ref"])) else "DIFFERENT")
'''

FLOOR = "import numpy, scipy.sparse.linalg"


def _run(code, arg, env):
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", code, arg], capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(p.stderr[-3000:])
    return wall, p.stdout.strip()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--path", metavar="DIR", help="first on PYTHONPATH (another jax/jaxlib)")
    args = ap.parse_args(argv)
    env = dict(os.environ)
    if args.path:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (args.path, env.get("PYTHONPATH")) if p)
    env["TF_CPP_MIN_LOG_LEVEL"] = "2"
    with tempfile.TemporaryDirectory(prefix="lisfem-jaxlib-") as tmp:
        exe = os.path.join(tmp, "kernel.pkl")
        subprocess.run([sys.executable, "-c", MAKE, exe], env=env, check=True,
                       capture_output=True)
        ver = subprocess.run([sys.executable, "-c", "import jax, jaxlib; print(jax.__version__,"
                              " jaxlib.__version__)"], env=env, capture_output=True, text=True,
                             check=True).stdout.split()
        rows = {"import numpy, scipy.sparse.linalg": FLOOR,
                "  + jaxlib alone: load and run": JAXLIB_ONLY,
                "  + import jax: load and run": WITH_JAX}
        times = {k: [] for k in rows}
        verdict = {}
        for _ in range(args.rounds):
            for name, code in rows.items():
                wall, out = _run(code, exe, env)
                times[name].append(wall)
                verdict[name] = out
    print(f"jax {ver[0]}, jaxlib {ver[1]}: one kernel (1024 x 4 float64) loaded and run, "
          f"medians of {args.rounds} interleaved rounds")
    floor = statistics.median(times["import numpy, scipy.sparse.linalg"])
    print(f"{'process':<36} {'wall s':>7} {'- floor s':>9}  outputs vs jax's compile")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"{name:<36} {med:>7.3f} {med - floor:>9.3f}  {verdict[name]}")
    return {k: statistics.median(v) for k, v in times.items()}


if __name__ == "__main__":
    main()
