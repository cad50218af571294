"""Input validation shared by the Python builders (:mod:`lisfem.exact.catalogue`), the ``.fe``
reader's parameter binding (:mod:`lisfem.evolver.datafile`) and the command line. A layer's own
checks build on these (the LIS Neumann angles: :mod:`lisfem.lis.validation`).

Pure Python and NumPy (no JAX), so ``lisfem check`` stays fast. Every function raises
:class:`TypeError` (not a number) or :class:`ValueError` (a number out of range) with a message
that names the argument and the value, and returns the cleaned value.
"""

from __future__ import annotations

import math


class InputError(ValueError):
    """An input value out of range (a ValueError, so callers can catch either)."""


class InputTypeError(TypeError):
    """An input of the wrong type (a TypeError)."""

#: estimated peak memory of one solve per edge (bytes), measured on the LIS droplet
#: (``lisfem lis --resolution N``: the sparse KKT factorisation, JAX's compiled kernels and the
#: per-level copies). Used only for the resolution bound below.
BYTES_PER_EDGE = 15_000

#: default memory budget of one solve (bytes); ``LISFEM_MAX_MEMORY_GB`` overrides it
DEFAULT_MAX_MEMORY = 4e9

#: a target volume smaller than this fraction of the droplet (or of the body's volume at load)
#: cannot be resolved in double precision: every edge of that body would be below round-off
MIN_RELATIVE_VOLUME = 1e-12


def number(name: str, value) -> float:
    """``value`` as a finite float; ``TypeError`` for a non-number, ``ValueError`` for nan/inf."""
    if isinstance(value, (str, bytes, bool)) or value is None:
        raise InputTypeError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    try:
        value = float(value)      # numpy and JAX scalars, 0-d arrays
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a number, got {value!r} "
                        f"({type(value).__name__})") from None
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{name} must be a finite number, got {v!r}")
    return v


def positive(name: str, value) -> float:
    """A finite number > 0 (volumes, tensions)."""
    v = number(name, value)
    if not v > 0:
        raise InputError(f"{name} must be a positive number, got {v!r}")
    return v


def volume(name: str, value, *, reference: float | None = None) -> float:
    """A positive, finite volume; with ``reference`` (a volume it is compared with, e.g. the
    droplet's), also not below :data:`MIN_RELATIVE_VOLUME` times it."""
    v = positive(name, value)
    if reference is not None and v < MIN_RELATIVE_VOLUME * abs(reference):
        raise InputError(f"{name} = {v!r} is too small: below {MIN_RELATIVE_VOLUME:g} times "
                         f"{abs(reference):.6g}, it cannot be resolved in double precision")
    return v


def open_angle(name: str, value, *, degrees: bool = False) -> float:
    """An angle strictly inside (0, 180) degrees (``degrees=False``: radians, (0, pi))."""
    v = number(name, value)
    top = 180.0 if degrees else math.pi
    if not 0.0 < v < top:
        unit = "deg" if degrees else "rad"
        raise InputError(f"{name} must lie strictly between 0 and {'180' if degrees else 'pi'} "
                         f"{'degrees' if degrees else 'radians'}, got {v!r} {unit}")
    return v


def max_resolution(interfaces: int = 3) -> int:
    """The largest resolution (edges per interface) within the memory budget
    (``LISFEM_MAX_MEMORY_GB``, default 4 GB) for a scene of ``interfaces`` chains."""
    import os
    budget = DEFAULT_MAX_MEMORY
    env = os.environ.get("LISFEM_MAX_MEMORY_GB")
    if env:
        try:
            budget = float(env) * 1e9
        except ValueError:
            raise InputError(f"LISFEM_MAX_MEMORY_GB must be a number of gigabytes, got "
                             f"{env!r}") from None
    return max(2, int(budget / (BYTES_PER_EDGE * max(1, interfaces))))


def resolution(value, *, name: str = "resolution", minimum: int = 2, interfaces: int = 3,
               check_memory: bool = True) -> int:
    """A whole number of edges per interface, ``>= minimum`` and (``check_memory``) within
    :func:`max_resolution` (set ``LISFEM_MAX_MEMORY_GB`` to raise the bound)."""
    try:
        v = number(name, value)
    except TypeError:
        raise InputTypeError(f"{name} must be a whole number of edges, got {value!r} "
                        f"({type(value).__name__})") from None
    except ValueError:
        raise InputError(f"{name} must be a whole number of edges per interface, "
                         f"got {value!r}") from None
    if not math.isfinite(v) or v != int(v):
        raise InputError(f"{name} must be a whole number of edges per interface, got {value!r}")
    n = int(v)
    if n < minimum:
        raise InputError(f"{name} must be an integer >= {minimum} (edges per interface), "
                         f"got {n}")
    if check_memory:
        top = max_resolution(interfaces)
        if n > top:
            gb = n * interfaces * BYTES_PER_EDGE / 1e9
            raise InputError(
                f"{name} = {n} edges per interface would need about {gb:.3g} GB of memory "
                f"(estimate); the limit is {top} (set LISFEM_MAX_MEMORY_GB to allow more)")
    return n
