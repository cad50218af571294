"""lisfem's cache folders: its compiled kernels (every caller) and JAX's persistent cache (the CLI).

Two caches, both in lisfem's folder of the user's cache directory:

- **compiled kernels** (:class:`lisfem.runtime.kernels.Kernel`), for every caller, library or
  command line, on by default: :func:`kernel_cache_dir` says where (``~/.cache/lisfem/kernels``;
  ``LISFEM_KERNEL_CACHE_DIR`` moves it, ``LISFEM_KERNEL_CACHE=0`` turns it off);
  ``lisfem.runtime.kernels.kernel_cache_info`` says what it holds and
  ``lisfem.clear_kernel_cache`` empties it (they need the installation's key, so they live
  beside it). Nothing in ``jax.config`` is read or changed for it.
- **JAX's persistent compilation cache**, for the processes lisfem owns only (the command line
  and the workers of a parallel grid): :func:`enable_compilation_cache`, in
  ``~/.cache/lisfem/jax`` (``LISFEM_CACHE_DIR`` moves it). A library caller's JAX configuration
  is left alone.

This module imports neither JAX nor NumPy, nor any other module of lisfem at import time.
"""

from __future__ import annotations

import logging
import os

log = logging.getLogger(__name__)


def enable_compilation_cache():
    """Turn on JAX's persistent compilation cache (and float64) in lisfem's cache folder; a
    read-only home runs without it (logged)."""
    from lisfem.runtime.startup import import_jax
    jax = import_jax()
    jax.config.update("jax_enable_x64", True)
    path = os.environ.get("LISFEM_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "lisfem", "jax")
    try:
        os.makedirs(path, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
        try:
            jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
        except AttributeError:
            pass
    except OSError as exc:     # a read-only home: run without the cache
        log.info("JAX compilation cache disabled: %s", exc)


# --- the folder of compiled kernels ---------------------------------------------------------

def kernel_cache_dir() -> str | None:
    """The folder of lisfem's compiled kernels, or ``None`` when ``LISFEM_KERNEL_CACHE=0``.

    The first of: ``$LISFEM_KERNEL_CACHE_DIR``; ``$LISFEM_CACHE_DIR/lisfem-kernels`` (beside
    JAX's persistent cache of the command line, which ``LISFEM_CACHE_DIR`` moves); the user's
    cache folder, ``$XDG_CACHE_HOME/lisfem/kernels`` (``~/.cache/lisfem/kernels`` when
    ``XDG_CACHE_HOME`` is unset). Read from the environment on every call (a dict look-up), so
    a variable set after import counts. JAX's configuration is not consulted."""
    if os.environ.get("LISFEM_KERNEL_CACHE", "1").strip() == "0":
        return None
    path = os.environ.get("LISFEM_KERNEL_CACHE_DIR")
    if path:
        return os.path.expanduser(path)
    base = os.environ.get("LISFEM_CACHE_DIR")
    if base:
        return os.path.join(os.path.expanduser(base), "lisfem-kernels")
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(xdg, "lisfem", "kernels")
