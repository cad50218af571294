"""Round-off perturbation mode: what another CPU, BLAS or JAX version does to the last digits.

Set ``LISFEM_PERTURB=EPS[:SEED]`` (for example ``LISFEM_PERTURB=1e-13:2``; the seed defaults
to 0), or run ``pytest --perturb=1e-13:2`` (tests/conftest.py sets the variable, so
subprocesses inherit it). Then, by a seeded relative amount ``|d| <= EPS``:

- every builder's coordinates (:mod:`lisfem.exact.catalogue`, :func:`lisfem.lis.lis_droplet`):
  ``x (1 + d)`` (:func:`coordinates`), as another libm's ``sin``/``cos`` would give them.
  A datafile's coordinates are decimal numbers read exactly on any machine, and mesh
  operations copy the vertices they keep bit for bit, so neither is perturbed;
- every initial guess: the state each Newton solve starts from (:func:`initial_guess`);
- the order of the floating-point sums that scatter per-edge gradients and Hessians into the
  global ones (:func:`sum_order`: a seeded permutation of the scatter plan).

Zero coordinates stay zero (a relative perturbation), so vertices on ``x = 0`` or ``y = 0`` stay
exactly there, as they do on any machine. The perturbation is a deterministic function of the
seed and of the data it is applied to (the generator is seeded from a checksum of the array),
so one run is reproducible and two equal inputs get equal perturbations.

Without the variable (the default) every function here returns its input unchanged.
Used to find tests whose tolerances sit at the round-off level (docs/accuracy.md).
"""

from __future__ import annotations

import os
import zlib

import numpy as np

ENV = "LISFEM_PERTURB"


def settings() -> tuple[float, int] | None:
    """``(eps, seed)`` from :data:`ENV`, or None when the mode is off (unset, empty or 0)."""
    text = os.environ.get(ENV, "").strip()
    if not text:
        return None
    eps_text, _, seed_text = text.partition(":")
    try:
        eps = float(eps_text)
        seed = int(seed_text) if seed_text.strip() else 0
    except ValueError:
        raise ValueError(f"{ENV}={text!r}: expected EPS[:SEED], e.g. 1e-13:2") from None
    if not (0 <= eps < 1e-3) or seed < 0:
        raise ValueError(f"{ENV}={text!r}: EPS must be in [0, 1e-3) and SEED >= 0")
    return None if eps == 0 else (eps, seed)


def _rng(seed: int, tag: int, data: np.ndarray) -> np.random.Generator:
    check = zlib.crc32(np.ascontiguousarray(data).tobytes())
    return np.random.default_rng([seed, tag, check, data.size])


def _relative(a: np.ndarray, tag: int) -> np.ndarray:
    s = settings()
    if s is None or a.size == 0:
        return a
    eps, seed = s
    a = np.asarray(a, dtype=np.float64)
    d = _rng(seed, tag, a).uniform(-eps, eps, a.shape)
    return a * (1.0 + d)


def coordinates(vertices) -> np.ndarray:
    """A builder's computed vertex coordinates, perturbed."""
    return _relative(np.asarray(vertices, dtype=np.float64), 1)


def initial_guess(state: np.ndarray) -> np.ndarray:
    """The state a Newton solve starts from, perturbed."""
    return _relative(state, 2)


def sum_order(*plan: np.ndarray) -> tuple:
    """The arrays of one scatter plan (equal lengths: positions, targets, ...), all permuted by
    one seeded permutation: ``np.bincount`` and a sparse matrix's duplicate entries then add
    the same terms in another order."""
    s = settings()
    if s is None or not plan or len(plan[0]) < 2:
        return plan
    n = len(plan[0])
    perm = np.random.default_rng([s[1], 3, n]).permutation(n)
    return tuple(np.asarray(a)[perm] for a in plan)
