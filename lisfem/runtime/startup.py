"""How lisfem imports its heavy dependencies: the same modules, without three costs of import
time that no lisfem process needs (measured in docs/benchmarks.md, "Three start-up costs
lisfem's processes no longer pay").

Each measure applies only in a process lisfem owns (the console entry,
:func:`start_command_line_process`): a library must not change its caller's module table, its
``importlib.metadata`` or its garbage collector. A Python caller gets plain imports.

**JAX's ROCm-plugin scan** (:func:`import_jax`, command-line processes). At import,
JAX 0.10 (``jax._src.numpy.array_constructors``) looks for a ROCm GPU plugin by iterating
``importlib.metadata.distributions()`` and parsing each one's METADATA file for its ``Name``
(``name.startswith('jax-rocm') and name.endswith('-plugin')``): a cost linear in the number
of installed distributions (large in a large conda environment), and no option turns it
off. :func:`import_jax` imports JAX with ``importlib.metadata.distributions``
wrapped so that, *for calls made directly from that module only*, it yields just the
distributions whose normalised name (``PathDistribution._normalized_name``, read from the
``.dist-info``/``.egg-info`` folder name without opening a file) starts with ``jax_rocm``, plus
every distribution whose name cannot be read that way. Every distribution JAX's own test would
select is in that set (a name that starts with ``jax-rocm`` normalises to one that starts with
``jax_rocm``), and JAX still applies its test, so a machine with a ROCm plugin finds it as
before. Every other caller, in any thread (the PJRT plugin discovery through ``entry_points``
included), sees every distribution. The wrapper is removed as soon as the import returns. It
does nothing when JAX is already imported. If a JAX release moves or rewrites the scan, the
wrapper no longer matches its caller and JAX behaves exactly as without it.

**NumPy submodules SciPy touches but never uses** (:func:`defer_unused_numpy_submodules`,
called by the command line before anything imports SciPy). ``import scipy.sparse`` goes through
SciPy's array-API layer, which copies NumPy's namespace with ``hasattr(numpy, name)`` for every
name in ``dir(numpy)``; that imports ``numpy.f2py`` (the Fortran wrapper generator) and
``numpy.testing`` (with ``unittest``): a large share of SciPy's import time, for modules no
solve calls. :func:`defer_unused_numpy_submodules` registers those two as lazy modules (the standard
library's ``importlib.util.LazyLoader``): each is a real module object, executed in full on its
first attribute access, so any code that uses them gets them unchanged. Only the command line
calls it (it changes the module table of the process, which a library should not do behind its
caller's back); Python 3.11's ``LazyLoader`` is not safe against two threads touching the same
lazy module first at the same moment, and no lisfem code touches these two.

**The garbage collector during JAX's import** (command-line processes only). Importing JAX
creates ~140,000 long-lived objects and almost no garbage, and Python's cyclic collector
traverses them again and again while they are made (each collection walks the young objects
made so far, two full collections among them). In a process lisfem owns (:func:`start_command_line_process`),
:func:`import_jax` pauses the collector for the import, then moves every object alive to the
permanent generation (``gc.freeze``: later collections skip them; what they hold is never
collected, which at start-up is modules, classes and functions that live as long as the
process) and resumes it.

:func:`start_command_line_process` (the console entry calls it first) turns all three on;
``LISFEM_FAST_STARTUP=0`` turns them off (the numbers are the same either way, tested).

**Upstream, and when to remove each.**

- The ROCm scan is JAX's open issue jax-ml/jax#37879 ("ROCm plugin discovery is slow in large
  venvs", asking for the scan to move to entry points or to initialisation time). Remove the
  narrowing when the JAX versions lisfem allows no longer iterate ``distributions()`` at import
  (:data:`SCANNING_MODULE` then no longer calls it, and ``benchmarks/bench_startup.py``'s "jax,
  as lisfem" row equals its plain ``import jax`` row).
- The NumPy submodules: SciPy's array-API layer (``scipy._lib.array_api_compat``) copies NumPy's
  namespace with ``hasattr``; no upstream issue tracks its cost (none found). Remove the deferral
  when ``python -X importtime -c "import scipy.sparse.linalg"`` no longer lists ``numpy.f2py``
  for the SciPy versions lisfem allows.
- The collector: CPython's generational collector traverses young objects however long-lived
  they will be; no upstream issue is specific to this. Remove the pause when the collector's
  time during ``import jax`` (``gc.callbacks``, as docs/benchmarks.md measures it) is no
  larger without the pause than with it on every Python lisfem supports.

Hand-written rather than a library: what they avoid is import-time work inside JAX and SciPy;
the alternative for the first, a lean virtual environment (few distributions), is advice for
users, not something the package can do.
"""

from __future__ import annotations

import contextlib
import gc
import importlib.util
import os
import sys

SCANNING_MODULE = "jax._src.numpy.array_constructors"
"""The module whose direct calls to ``importlib.metadata.distributions`` are narrowed."""

UNUSED_NUMPY_SUBMODULES = ("numpy.f2py", "numpy.testing")
"""What :func:`defer_unused_numpy_submodules` makes lazy."""


def _could_be_rocm_plugin(dist) -> bool:
    """True unless ``dist``'s folder name shows it is not a ``jax-rocm*`` distribution."""
    try:
        name = dist._normalized_name
    except Exception:               # not a PathDistribution, or an unreadable name: keep it
        return True
    return not isinstance(name, str) or name.startswith("jax_rocm")


def narrowed_distributions(all_distributions, scanning_module: str = SCANNING_MODULE):
    """``importlib.metadata.distributions`` narrowed to possible ROCm plugins for calls whose
    caller's module is ``scanning_module``; unchanged for every other caller."""

    def distributions(**kwargs):
        caller = sys._getframe(1).f_globals.get("__name__")
        found = all_distributions(**kwargs)
        if caller != scanning_module:
            return found
        return (d for d in found if _could_be_rocm_plugin(d))

    distributions.__wrapped__ = all_distributions
    return distributions


_command_line_process = False


def enabled() -> bool:
    """False with ``LISFEM_FAST_STARTUP=0``: every measure of this module off."""
    return os.environ.get("LISFEM_FAST_STARTUP", "1") != "0"


def start_command_line_process():
    """The console entry's first step: this process is lisfem's own, so the NumPy submodules
    are deferred now and JAX's import will run with the collector paused, then frozen."""
    global _command_line_process
    if enabled():
        _command_line_process = True
        defer_unused_numpy_submodules()


@contextlib.contextmanager
def collector_paused_then_frozen():
    """Run the block with the cyclic garbage collector paused; then ``gc.freeze()`` every
    object alive and resume the collector (if it was running)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        if was_enabled:
            gc.enable()


def import_jax():
    """Import and return the ``jax`` module; in a command-line process, without the metadata
    scan described above and with the collector paused and then frozen. A library caller's
    process gets a plain ``import jax``."""
    if "jax" in sys.modules or not enabled() or not _command_line_process:
        import jax
        return jax
    import importlib.metadata as metadata
    original = metadata.distributions
    metadata.distributions = narrowed_distributions(original)
    try:
        with (collector_paused_then_frozen() if _command_line_process
              else contextlib.nullcontext()):
            import jax
    finally:
        metadata.distributions = original
    return jax


def defer_unused_numpy_submodules(names=UNUSED_NUMPY_SUBMODULES) -> list[str]:
    """Register each of ``names`` not yet imported as a lazy module (executed on its first
    attribute access), bound on its parent package as an import would bind it. Imports NumPy.
    Returns the names it made lazy; does nothing with ``LISFEM_FAST_STARTUP=0``."""
    if not enabled():
        return []
    deferred = []
    for name in names:
        if name in sys.modules:
            continue
        try:
            spec = importlib.util.find_spec(name)      # imports the parent package
        except (ImportError, ValueError):              # a speed-up never stops a run
            continue
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            continue
        spec.loader = importlib.util.LazyLoader(spec.loader)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        parent, _, child = name.rpartition(".")
        setattr(sys.modules[parent], child, module)
        deferred.append(name)
    return deferred
