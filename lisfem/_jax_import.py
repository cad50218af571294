"""Import JAX without its ROCm-plugin scan reading every installed distribution's metadata.

At import, JAX 0.10 (``jax._src.numpy.array_constructors``) looks for a ROCm GPU plugin by
iterating ``importlib.metadata.distributions()`` and parsing each one's METADATA file for its
``Name`` (``name.startswith('jax-rocm') and name.endswith('-plugin')``). That costs about
0.75 ms per installed distribution: 0.10 s of a 2 s ``lisfem run`` on a Python with 136
distributions, more in a large conda environment. It cannot be switched off by any option.

:func:`import_jax` imports JAX with ``importlib.metadata.distributions`` wrapped so that, *for
calls made directly from that module only*, it yields just the distributions whose normalised
name (``PathDistribution._normalized_name``, read from the ``.dist-info``/``.egg-info`` folder
name without opening a file) starts with ``jax_rocm``, plus every distribution whose name cannot
be read that way. Every distribution JAX's own test would select is in that set (a name that
starts with ``jax-rocm`` normalises to one that starts with ``jax_rocm``), and JAX still applies
its test, so a machine with a ROCm plugin finds it as before. Every other caller, in any thread
(the PJRT plugin discovery through ``entry_points`` included), sees every distribution. The
wrapper is removed as soon as the import returns. It does nothing when JAX is already imported,
and ``LISFEM_JAX_PLUGIN_SCAN=full`` turns it off. If a JAX release moves or rewrites the scan,
the wrapper no longer matches its caller and JAX behaves exactly as without it.

Hand-written rather than a library: the alternative, a lean virtual environment (few
distributions), is advice for users, not something the package can do.
"""

from __future__ import annotations

import os
import sys

SCANNING_MODULE = "jax._src.numpy.array_constructors"
"""The module whose direct calls to ``importlib.metadata.distributions`` are narrowed."""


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


def import_jax():
    """Import and return the ``jax`` module, without the metadata scan described above."""
    if "jax" in sys.modules or os.environ.get("LISFEM_JAX_PLUGIN_SCAN") == "full":
        import jax
        return jax
    import importlib.metadata as metadata
    original = metadata.distributions
    metadata.distributions = narrowed_distributions(original)
    try:
        import jax
    finally:
        metadata.distributions = original
    return jax
