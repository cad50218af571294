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

from lisfem.runtime.compilation_cache import kernel_cache_dir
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
# docs/benchmarks.md, "Earlier step (issue 14)"). A :class:`Kernel` compiles each shape once
# (``jit(f).lower(...).compile()``, the same executable a ``jit`` call would run, so the numbers
# are identical) and stores the compiled executable in lisfem's own cache folder
# (:func:`kernel_cache_dir`) under a key of the kernel's identity, the shapes, lisfem's version,
# the JAX/jaxlib versions, the backend and the host CPU, and the content of every source file of
# the package (:func:`_package_sources`: all of ``lisfem/**/*.py``, so an edit to any code a
# trace can reach compiles the kernels again).
# A later process loads it (a few ms) instead of tracing.
# Anything that fails on the way (an unreadable or stale file, a JAX without executable
# serialisation, a read-only folder) falls back to compiling; ``LISFEM_KERNEL_CACHE=0`` turns
# the disk part off.
#
# On by default, for the command line and for library callers alike, and independent of JAX's
# own configuration: the folder is lisfem's (``~/.cache/lisfem/kernels``), nothing in
# ``jax.config`` is read or changed, and a cached kernel gives the numbers a fresh compilation
# gives, bit for bit (tests/test_kernel_cache.py). A library that caches its own compiled code in
# the user's cache folder by default is common practice (numba's ``cache=True`` functions,
# matplotlib's font list); JAX does not cache by default because its cache would hold any
# caller's programs, whereas this one holds only lisfem's own kernels (sizes: docs/solver.md).
# Opting in by a call would have left every script without it; the gain in a second process is
# measured in docs/benchmarks.md ("Kernels cached for library callers too").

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


# --- the folder's entries: what it holds, and clearing it --------------------------------

def entry_prefix_of(fingerprint: str) -> str:
    """The start of an entry's file name: the first 16 hex digits of the installation's
    fingerprint (package sources, versions, CPU: :func:`_host_fingerprint`), so entries this
    installation can load are told from stale ones by their name. An entry's name is
    ``<prefix>-<40 hex digits of its key>.xla``."""
    return fingerprint[:16]


def _current_prefix() -> str:
    return entry_prefix_of(_host_fingerprint()) + "-"


def _entries(d: str | None):
    """``(name, size in bytes)`` of the files lisfem wrote in folder ``d`` (``*.xla`` entries and
    ``*.tmp`` left-overs of an interrupted write); nothing when ``d`` does not exist."""
    if d is None or not os.path.isdir(d):
        return []
    out = []
    for name in sorted(os.listdir(d)):
        if name.endswith((".xla", ".tmp")):
            try:
                out.append((name, os.path.getsize(os.path.join(d, name))))
            except OSError:     # removed meanwhile by another process
                pass
    return out


def kernel_cache_info(path: str | None = None, current: bool = False) -> dict:
    """What the kernel folder holds: ``dict(path, entries, bytes)`` (``*.xla`` files only);
    with ``current=True`` also ``current`` and ``current_bytes``, the entries this installation
    (its sources, versions, CPU) can load; the rest are stale and never read again.
    ``path``: the folder (default :func:`kernel_cache_dir`)."""
    d = kernel_cache_dir() if path is None else path
    found = [(n, s) for n, s in _entries(d) if n.endswith(".xla")]
    info = dict(path=d, entries=len(found), bytes=sum(s for _, s in found))
    if current:
        prefix = _current_prefix()
        mine = [s for n, s in found if n.startswith(prefix)]
        info.update(current=len(mine), current_bytes=sum(mine))
    return info


def clear_kernel_cache(stale_only: bool = False, path: str | None = None) -> dict:
    """Delete lisfem's compiled kernels from disk (docs/solver.md, "The kernel cache on disk").

    Only lisfem's own files are removed (``*.xla`` entries and ``*.tmp`` left-overs of an
    interrupted write); the folder itself and anything else in it stay. JAX's persistent cache
    of the command line (``~/.cache/lisfem/jax``, or ``$LISFEM_CACHE_DIR``) is JAX's format:
    delete that folder by hand. Kernels already loaded in a running process keep working; the
    next process compiles again what was removed, so clearing is safe while other processes run
    (a writer whose file was removed keeps its kernel in memory).

    Parameters
    ----------
    stale_only : bool
        Keep the entries this installation can still load and remove only those of other
        versions or edits of lisfem, other JAX versions or CPUs.
    path : str or None
        The folder to clear; default :func:`kernel_cache_dir` (``None`` there, with
        ``LISFEM_KERNEL_CACHE=0``, clears nothing).

    Returns
    -------
    dict
        ``path`` (the folder), ``removed`` (files removed), ``bytes`` (their total size).
    """
    d = kernel_cache_dir() if path is None else path
    keep = _current_prefix() if stale_only else None
    out = dict(path=d, removed=0, bytes=0)
    for name, size in _entries(d):
        if keep is not None and name.startswith(keep):    # current entries and their writes
            continue
        try:
            os.remove(os.path.join(d, name))
        except OSError:
            continue
        out["removed"] += 1
        out["bytes"] += size
    return out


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
        return os.path.join(d, f"{entry_prefix_of(_host_fingerprint())}-{h[:40]}.xla")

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


_programs: dict = {}
_by_identity: dict = {}
_PLAIN = (bool, int, float, complex, str, bytes, type(None))


def _code_identity(code) -> tuple:
    """A code object as plain values, the same in every process of this Python: bytecode,
    names, argument counts, flags and constants (nested code objects the same way).
    (Not ``marshal``: its output depends on reference counts.)"""
    consts = tuple(_code_identity(c) if hasattr(c, "co_code") else (type(c).__name__, repr(c))
                   for c in code.co_consts)
    return (code.co_code, code.co_names, code.co_varnames, code.co_freevars, code.co_cellvars,
            code.co_argcount, code.co_posonlyargcount, code.co_kwonlyargcount, code.co_flags,
            consts)


def _in_package(module) -> bool:
    return bool(module) and (module == "lisfem" or module.startswith("lisfem."))


def function_identity(fn, _depth: int = 0):
    """``(identity, in_package)``: a hashable value naming what a plain Python function
    computes, or ``(None, False)``; ``in_package`` when it and every function it closes over
    are defined in lisfem's own package.

    The identity is the function's module, its code (:func:`_code_identity`) and the values of
    its closure cells and defaults (:func:`_value_identity`: plain values, their tuples, lists
    and dicts, frozen dataclasses, functions with an identity); anything else (an array, another
    object in a cell) gives none. Two
    builder calls that make the same lambdas over the same numbers get equal identities. A
    function of the package reads only the package's module constants, which the source digest
    of every kernel-cache key covers, so its identity is stable across processes
    (``in_package``: usable as a disk key); for other functions it holds in this process only,
    and, as with ``jax.jit``, a module global reassigned later is not noticed."""
    import types

    if _depth > 8 or not isinstance(fn, types.FunctionType):
        return None, False
    inside = _in_package(getattr(fn, "__module__", None))
    kwdefaults = sorted((fn.__kwdefaults__ or {}).items())
    parts = [fn.__module__, _code_identity(fn.__code__), tuple(n for n, _ in kwdefaults)]
    values = list(fn.__defaults__ or ()) + [v for _, v in kwdefaults]
    for cell in fn.__closure__ or ():
        try:
            values.append(cell.cell_contents)
        except ValueError:          # an empty cell
            return None, False
    subs, subs_inside = _identities(values, _depth + 1)
    if subs is None:
        return None, False
    return tuple(parts + subs), inside and subs_inside


def _identities(values, depth: int):
    """``(identities, all in package)`` of each of ``values`` (:func:`_value_identity`), or
    ``(None, False)`` as soon as one has none."""
    out, inside = [], True
    for v in values:
        sub, sub_inside = _value_identity(v, depth)
        if sub is None:
            return None, False
        out.append(sub)
        inside = inside and sub_inside
    return out, inside


def _value_identity(v, depth: int):
    """``(identity, in_package)`` of a value a function closes over: plain values (NumPy
    scalars too), tuples, lists and dicts of such values (their contents now: the identity is
    taken at every call), frozen dataclass instances (a datafile's expression nodes; the
    class's methods are its module's code, in the package or not) and functions
    (:func:`function_identity`); ``(None, False)`` for anything else."""
    import dataclasses

    if depth > 12:
        return None, False
    if isinstance(v, _PLAIN) or isinstance(v, np.generic):
        return (type(v).__name__, repr(v)), True
    if isinstance(v, (tuple, list)) or isinstance(v, dict):
        items = sorted(v.items(), key=lambda kv: repr(kv[0])) if isinstance(v, dict) else v
        subs, inside = _identities(items, depth + 1)
        if subs is None:
            return None, False
        return tuple([type(v).__name__, *subs]), inside
    cls = type(v)
    if dataclasses.is_dataclass(v) and cls.__dataclass_params__.frozen:
        names = [f.name for f in dataclasses.fields(v)]
        subs, inside = _identities([getattr(v, n) for n in names], depth + 1)
        if subs is None:
            return None, False
        return (cls.__module__, cls.__qualname__, *zip(names, subs)), \
            _in_package(cls.__module__) and inside
    return function_identity(v, depth)


def run_program(fn, *args, label: str, identity=None, stable: bool = False):
    """``jax.jit(fn)(*args)`` for a function with no name of its own (a closure, a scene's
    laws), compiled once and kept on disk like a :class:`Kernel`.

    ``identity`` (hashable; ``None``: none) names what ``fn`` computes: with ``stable`` (the
    same in every process, e.g. :func:`function_identity` of lisfem's own functions) it is the
    disk key itself, and nothing is traced unless the executable must be compiled. Otherwise
    the disk key is the SHA-256 of ``fn``'s lowered StableHLO text (every operation and
    constant of the program, no debug information): two functions that lower to the same
    program share one executable, one that computes anything else, even by one constant, gets
    another; tracing and lowering then cost milliseconds per call (a tenth of a second for the
    first in a process), and an ``identity`` lets later calls in this process skip them.
    ``args``: float64 arrays."""
    if identity is not None:
        kern = _by_identity.get((label, identity, stable))
        if kern is None and stable:
            kern = _by_identity.setdefault((label, identity, stable),
                                           Kernel(fn, key=("program", label, identity)))
        if kern is not None:
            return kern(*args)
    specs = [jax.ShapeDtypeStruct(np.shape(a), np.float64) for a in args]
    text = jax.jit(fn).lower(*specs).as_text()
    digest = hashlib.sha256(text.encode()).hexdigest()
    kern = _programs.get((label, digest))
    if kern is None:
        kern = _programs.setdefault((label, digest), Kernel(fn, key=("program", label, digest)))
    if identity is not None:
        _by_identity[(label, identity, stable)] = kern
    return kern(*args)


__all__ = ["jax", "jnp", "require_float64", "Float64Error", "Kernel", "kernel_cache_dir",
           "kernel_cache_info", "clear_kernel_cache", "stats", "run_program",
           "function_identity"]
