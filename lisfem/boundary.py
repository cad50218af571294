"""Parametric boundary curves: vertices whose degree of freedom is a curve parameter.

A :class:`BoundaryCurve` is a plane curve ``p -> (x(p), y(p))`` (Surface Evolver's ``BOUNDARY n
PARAMETERS 1`` with ``x1:`` and ``x2:`` formulas). A vertex on a boundary
(``Scene.vertex_boundary[v] >= 0``) sits at ``curve(p_v)`` with ``p_v`` in
``Scene.vertex_parameter``; the solver's unknown for it is ``p_v`` (one number instead of the
two coordinates), so it slides along the curve exactly, with no constraint row. An edge on a
boundary (``Scene.edge_boundary``) gives the vertex that splitting it creates the mean of its end
points' parameters (Surface Evolver's default ``interp_bdry_param``).

Conventions: ``p`` is dimensionless as the formulas define it; coordinates are those of the
scene. The assembly (:mod:`lisfem.assembly`) evaluates every kernel in the coordinates and maps
its derivatives to the parameters by the chain rule (gradient ``J^T g``; Hessian ``J^T H J``
plus ``sum_i (dL/dx_i) d2x_i/dp2`` on the diagonal of the parameters), so no kernel knows about
boundaries. The formulas must be JAX-traceable (they are differentiated twice, by
``jax.jvp``, no hand-written derivatives).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np


@dataclass(frozen=True, eq=False)
class BoundaryCurve:
    """The plane curve ``(x(p), y(p))``; ``x`` and ``y`` are JAX-traceable functions of one
    array argument (elementwise)."""

    name: str
    x: Callable
    y: Callable

    def points(self, p) -> np.ndarray:
        """``(k, 2)`` coordinates at the parameters ``p`` (k,)."""
        X, _, _ = self.derivatives(p)
        return X

    def derivatives(self, p):
        """``(X, dX, d2X)``, each ``(k, 2)``: the points, ``dX/dp`` and ``d2X/dp2`` at ``p``."""
        p = np.asarray(p, dtype=np.float64).reshape(-1)
        if not len(p):
            z = np.zeros((0, 2))
            return z, z, z
        out = _derivative_kernel(self)(p)
        X, D1, D2 = (np.asarray(a) for a in out)
        return X, D1, D2


@lru_cache(maxsize=None)
def _derivative_kernel(curve: BoundaryCurve):
    """The jitted ``p -> (X, X', X'')`` of one curve (forward mode, elementwise)."""
    from lisfem._jax import jax, jnp

    def f(p):
        return jnp.stack([jnp.asarray(curve.x(p), dtype=float) + 0 * p,
                          jnp.asarray(curve.y(p), dtype=float) + 0 * p], axis=-1)

    def d1(p):
        return jax.jvp(f, (p,), (jnp.ones_like(p),))

    def all3(p):
        (X, D1), (_, D2) = jax.jvp(d1, (p,), (jnp.ones_like(p),))
        return X, D1, D2

    return jax.jit(all3)


def place(scene_boundaries, vertex_boundary, vertex_parameter, vertices) -> np.ndarray:
    """``vertices`` with every boundary vertex moved to its curve point."""
    V = np.array(vertices, dtype=np.float64)
    vb = np.asarray(vertex_boundary)
    for k, curve in enumerate(scene_boundaries):
        idx = np.flatnonzero(vb == k)
        if len(idx):
            V[idx] = curve.points(np.asarray(vertex_parameter)[idx])
    return V


def vertex_fields(scene, parent) -> dict:
    """``vertex_boundary`` and ``vertex_parameter`` of new vertices, vertex ``i`` taking old
    vertex ``parent[i]``'s, or none where ``parent[i] < 0`` (keyword arguments for
    :func:`dataclasses.replace`)."""
    if not scene.boundaries:
        return {}
    parent = np.asarray(parent, dtype=np.int64)
    ok = parent >= 0
    vb = np.where(ok, scene.vertex_boundary[np.where(ok, parent, 0)], -1)
    vp = np.where(ok, scene.vertex_parameter[np.where(ok, parent, 0)], 0.0)
    return dict(vertex_boundary=vb, vertex_parameter=vp)
