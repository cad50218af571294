"""JAX set-up shared by every module that compiles kernels: float64, checked.

Importing this module enables ``jax_enable_x64`` before any array exists. If float64 cannot be
had (for example because another library created arrays first with x64 off), it raises a clear
error instead of letting the solver compute silently in float32.
"""

import hashlib
import logging
import os
import pickle
import platform
import threading

from lisfem.runtime.startup import import_jax

jax = import_jax()

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

# (a dtype query, not ``jnp.zeros(1)``: that would compile and run a kernel at import time)
if jax.dtypes.canonicalize_dtype(np.float64) != np.float64:  # pragma: no cover - defensive
    raise RuntimeError("lisfem needs JAX in float64 (jax_enable_x64); it is not in effect")

log = logging.getLogger("lisfem.kernels")


class Float64Error(RuntimeError):
    """JAX is not computing in float64 (``jax_enable_x64`` was switched off)."""


def require_float64():
    """Raise :class:`Float64Error` unless JAX computes in float64; cheap (a config read), so
    every solve calls it: code that switched ``jax_enable_x64`` off after lisfem was imported
    would otherwise make Newton fail in float32 with no word about why."""
    if not jax.config.read("jax_enable_x64"):
        raise Float64Error(
            "lisfem needs JAX in float64, but jax_enable_x64 is off (something switched it off "
            "after lisfem was imported); switch it back on with "
            "jax.config.update('jax_enable_x64', True) before solving")


# --- kernels compiled once per shape, kept on disk as executables ----------------------------
#
# A warm ``jax.jit`` call in a new process still traces the Python function (autodiff of the
# element formulas), lowers it to StableHLO and hashes the module before JAX's persistent
# compilation cache can answer, for every kernel and shape of every process (measured in
# docs/benchmarks.md, "Earlier step (issue 14)"). A :class:`Kernel` compiles each shape once (``jit(f).lower(...).compile()``,
# the same executable a ``jit`` call would run, so the numbers are identical) and, when a
# persistent cache directory is configured (``jax_compilation_cache_dir``, which the CLI sets),
# stores the compiled executable beside it (``<dir>/lisfem-kernels``) under a key of the kernel's
# identity, the shapes, lisfem's version, the JAX/jaxlib versions, the backend and the host CPU,
# and the content of every source file of the package (:func:`_package_sources`: all of
# ``lisfem/**/*.py``, so an edit to any code a trace can reach compiles the kernels again).
# A later process loads it (a few ms) instead of tracing.
# Anything that fails on the way (an unreadable or stale file, a JAX without executable
# serialisation) falls back to compiling; ``LISFEM_KERNEL_CACHE=0`` turns the disk part off.

_fingerprint = None
_lock = threading.Lock()


class _Stats:
    """Per-process counts: ``compiled`` (traced, lowered and compiled here), ``loaded`` (read from
    the disk cache), ``keys`` (every (kernel, shapes) this process has used)."""

    def __init__(self):
        self.compiled = 0
        self.loaded = 0
        self.keys = set()


stats = _Stats()


def _package_sources(root: str) -> list[str]:
    """Every ``*.py`` file under the package folder ``root`` (sub-folders included, ``__pycache__``
    and hidden folders left out), as paths relative to ``root`` with ``/`` separators, sorted.
    Found by walking the folder, not listed by hand: anything a kernel's trace can reach (the
    element formulas, the terms, the expression compiler, whatever module moves where) is in."""
    found = []
    for folder, dirs, files in os.walk(root):
        dirs[:] = [d for d in dirs if d != "__pycache__" and not d.startswith(".")]
        rel = os.path.relpath(folder, root)
        for name in files:
            if name.endswith(".py"):
                found.append(name if rel == "." else f"{rel}/{name}".replace(os.sep, "/"))
    return sorted(found)


def _sources_digest(root: str) -> bytes:
    """SHA-256 over the relative path, size and content of every package source file
    (:func:`_package_sources`): an edit anywhere in the package, even one restored later to the
    same size, gives another digest. Content, not ``stat`` (size and mtime miss an edit of equal
    size within the file system's time resolution, and a checkout that restores mtimes); linear
    in the package's size, a small part of a process's start-up (docs/benchmarks.md)."""
    h = hashlib.sha256()
    for rel in _package_sources(root):
        try:
            with open(os.path.join(root, rel), "rb") as f:
                data = f.read()
        except OSError:
            data = b"<unreadable>"
        h.update(f"{rel}\0{len(data)}\0".encode())
        h.update(data)
    return h.digest()


def package_root() -> str:
    """The folder of the ``lisfem`` package (the one holding its ``__init__.py``), wherever this
    module sits below it: the key must cover the whole package, not this module's folder."""
    import lisfem
    return os.path.dirname(os.path.abspath(lisfem.__file__))


def _host_fingerprint() -> str:
    """The part of every kernel-cache key that is not the kernel's own: the package's sources
    (all of them, :func:`_sources_digest`), lisfem's version, JAX/jaxlib, the device and the
    host CPU. Computed once per process."""
    global _fingerprint
    if _fingerprint is None:
        h = hashlib.sha256()
        h.update(_sources_digest(package_root()))
        h.update(repr(_lisfem_version()).encode())
        import jaxlib
        dev = jax.devices()[0]
        h.update(repr((jax.__version__, jaxlib.__version__, platform.machine(), dev.platform,
                       dev.device_kind, getattr(dev.client, "platform_version", ""))).encode())
        try:   # the compiled code targets this CPU's instruction set
            with open("/proc/cpuinfo") as f:
                for line in f:
                    if line.startswith(("flags", "model name", "Features")):
                        h.update(line.encode())
        except OSError:
            h.update(platform.processor().encode())
        _fingerprint = h.hexdigest()
    return _fingerprint


def _lisfem_version() -> str:
    """``lisfem.__version__`` (a module attribute, not importlib.metadata: that costs an import
    on every start-up, and ``lisfem/__init__.py``, which holds it, is hashed anyway)."""
    import lisfem
    return getattr(lisfem, "__version__", "")


def kernel_cache_dir() -> str | None:
    """Where compiled kernels are kept: ``<jax_compilation_cache_dir>/lisfem-kernels``, or
    ``None`` when no persistent cache is configured or ``LISFEM_KERNEL_CACHE=0``."""
    if os.environ.get("LISFEM_KERNEL_CACHE", "1") == "0":
        return None
    base = getattr(jax.config, "jax_compilation_cache_dir", None)
    return os.path.join(base, "lisfem-kernels") if base else None


class _Loaded:
    """A deserialised executable (marked, so a failure to run it falls back to compiling)."""

    _lisfem_loaded = True

    def __init__(self, exe):
        self._exe = exe

    def __call__(self, *args):
        return self._exe(*args)


class Kernel:
    """``jax.jit(fn)`` compiled ahead of time per argument shape, cached in memory and on disk.

    ``key`` names what ``fn`` computes, stably across processes (``None``: never stored on
    disk). Arguments are float64 NumPy arrays; the outputs are those of ``jax.jit(fn)``.
    """

    def __init__(self, fn, key: str | None = None):
        self.fn = fn
        self.jit = jax.jit(fn)
        self.key = key
        self._exe = {}

    def __call__(self, *args):
        sig = tuple(np.shape(a) for a in args)
        exe = self._exe.get(sig)
        if exe is None:
            with _lock:
                exe = self._exe.get(sig)
                if exe is None:
                    exe = self._exe[sig] = self._get(args, sig)
        stats.keys.add((self.key or id(self), sig))
        try:
            return jax.block_until_ready(exe(*args))
        except (TypeError, ValueError):   # an argument of another dtype: let jit convert it
            return self.jit(*args)
        except Exception as exc:          # a loaded executable that does not run: recompile
            if not getattr(exe, "_lisfem_loaded", False):
                raise
            log.warning("cached kernel failed (%s); compiling it again", exc)
            path = self._path(sig)
            if path is not None:
                try:
                    os.remove(path)
                except OSError:
                    pass
            exe = self._exe[sig] = self._compile(sig, None)
            return exe(*args)

    def _path(self, sig):
        d = kernel_cache_dir()
        if d is None or self.key is None:
            return None
        h = hashlib.sha256(repr((_host_fingerprint(), self.key, sig)).encode()).hexdigest()
        return os.path.join(d, h[:40] + ".xla")

    def _get(self, args, sig):
        path = self._path(sig)
        if path is not None and os.path.exists(path):
            try:
                from jax.experimental import serialize_executable as se
                with open(path, "rb") as f:
                    payload, in_tree, out_tree = pickle.load(f)
                exe = se.deserialize_and_load(payload, in_tree, out_tree)
                stats.loaded += 1
                return _Loaded(exe)
            except Exception as exc:   # stale or unreadable: compile again and overwrite
                log.info("kernel cache entry %s not used: %s", path, exc)
        return self._compile(sig, path)

    def _compile(self, sig, path):
        specs = [jax.ShapeDtypeStruct(s, np.float64) for s in sig]
        if path is None:
            exe = self.jit.lower(*specs).compile()
        else:
            # compiled here, not taken from JAX's persistent cache: an executable that cache
            # deserialised does not survive being serialised again (it fails when run)
            from jax._src import config as _config
            with _config.enable_compilation_cache(False):
                exe = self.jit.lower(*specs).compile()
        stats.compiled += 1
        if path is not None:
            try:
                from jax.experimental import serialize_executable as se
                data = pickle.dumps(se.serialize(exe))
                os.makedirs(os.path.dirname(path), exist_ok=True)
                tmp = f"{path}.{os.getpid()}.tmp"
                with open(tmp, "wb") as f:
                    f.write(data)
                os.replace(tmp, path)
            except Exception as exc:   # read-only, full disk, no serialisation: memory only
                log.info("kernel not stored in %s: %s", path, exc)
        return exe


__all__ = ["jax", "jnp", "require_float64", "Float64Error", "Kernel", "kernel_cache_dir",
           "stats"]
