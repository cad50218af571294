"""JAX's persistent compilation cache in lisfem's cache folder, for the processes lisfem owns.

``LISFEM_CACHE_DIR`` moves the folder (default ``~/.cache/lisfem/jax``). The command line and
the workers of a parallel grid turn it on; a library caller's JAX configuration is left alone.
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
