"""lisfem's cache folders: its compiled kernels (every caller) and JAX's persistent cache (the CLI).

Two caches, both in lisfem's folder of the user's cache directory:

- **compiled kernels** (:class:`lisfem.runtime.kernels.Kernel`), for every caller, library or
  command line, on by default: :func:`kernel_cache_dir` says where (``~/.cache/lisfem/kernels``;
  ``LISFEM_KERNEL_CACHE_DIR`` moves it, ``LISFEM_KERNEL_CACHE=0`` turns it off),
  :func:`kernel_cache_info` what it holds, :func:`clear_kernel_cache` empties it. Nothing in
  ``jax.config`` is read or changed for it.
- **JAX's persistent compilation cache**, for the processes lisfem owns only (the command line
  and the workers of a parallel grid): :func:`enable_compilation_cache`, in
  ``~/.cache/lisfem/jax`` (``LISFEM_CACHE_DIR`` moves it). A library caller's JAX configuration
  is left alone.

This module imports neither JAX nor NumPy (the folder functions are plain file operations);
``clear_kernel_cache(stale_only=True)`` imports the kernels to know which entries are current.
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


def entry_prefix_of(fingerprint: str) -> str:
    """The start of an entry's file name: the first 16 hex digits of the installation's
    fingerprint (package sources, versions, CPU: ``kernels._host_fingerprint``), so entries this
    installation can load are told from stale ones by their name. An entry's name is
    ``<prefix>-<40 hex digits of its key>.xla``."""
    return fingerprint[:16]


def _current_prefix() -> str:
    from lisfem.runtime import kernels
    return entry_prefix_of(kernels._host_fingerprint()) + "-"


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
    (its sources, versions, CPU) can load; the rest are stale and never read again (this
    imports JAX). ``path``: the folder (default :func:`kernel_cache_dir`)."""
    d = kernel_cache_dir() if path is None else path
    found = [(n, s) for n, s in _entries(d) if n.endswith(".xla")]
    info = dict(path=d, entries=len(found), bytes=sum(s for _, s in found))
    if current:
        prefix = _current_prefix()
        mine = [s for n, s in found if n.startswith(prefix)]
        info.update(current=len(mine), current_bytes=sum(mine))
    return info


def clear_kernel_cache(stale_only: bool = False, path: str | None = None) -> dict:
    """Delete lisfem's compiled kernels from disk; returns ``dict(path, removed, bytes)``.

    Only lisfem's own files are removed (``*.xla`` entries and ``*.tmp`` left-overs in
    :func:`kernel_cache_dir`, or in ``path``); the folder itself and anything else in it stay.
    JAX's persistent cache of the command line (``~/.cache/lisfem/jax``, or
    ``$LISFEM_CACHE_DIR``) is JAX's format: delete that folder by hand. ``stale_only``: keep the
    entries this installation can still load and remove those of other versions or edits of
    lisfem, other JAX versions or CPUs (this imports JAX). Kernels already loaded in a running
    process keep working; the next process compiles again what was removed, so clearing is
    safe while other processes run (a writer whose file was removed keeps its kernel in
    memory)."""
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
