"""Parametric boundary curves: vertices whose degree of freedom is a curve parameter.

A :class:`BoundaryCurve` is a plane curve ``p -> (x(p), y(p))`` (Surface Evolver's ``BOUNDARY n
PARAMETERS 1`` with ``x1:`` and ``x2:`` formulas). A vertex on a boundary
(``Scene.vertex_boundary[v] >= 0``) sits at ``curve(p_v)`` with ``p_v`` in
``Scene.vertex_parameter``; the solver's unknown for it is ``p_v`` (one number instead of the
two coordinates), so it slides along the curve exactly, with no constraint row. An edge on a
boundary (``Scene.edge_boundary``) gives the vertex that splitting it creates the mean of its end
points' parameters (Surface Evolver's default ``interp_bdry_param``).

The default coarse-to-fine solve rebuilds chains (:mod:`lisfem.mesh.resampling`): a run of edges on one
curve is one chain (:mod:`lisfem.mesh.topology`), and the new vertices of a rebuilt chain go on the
curve at parameters interpolated in the old polyline's arc length (:func:`chain_parameters`).
Its edges stay straight (curved elements on them are refused: an arc between two curve points
does not follow the curve).

Conventions: ``p`` is dimensionless as the formulas define it; coordinates are those of the
scene. The assembly (:mod:`lisfem.assembly.problem`) evaluates every kernel in the coordinates and maps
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


def curve_derivatives(components):
    """The jitted ``p (k,) -> (X, X', X'')``, each ``(k, d)``, of a parametric curve whose
    ``components(p)`` are its ``d`` coordinate expressions (JAX-traceable, elementwise in
    ``p``; a constant is broadcast): forward mode twice."""
    from lisfem.runtime.kernels import jax, jnp

    def f(p):
        return jnp.stack([jnp.asarray(c, dtype=float) + 0 * p for c in components(p)], axis=-1)

    def d1(p):
        return jax.jvp(f, (p,), (jnp.ones_like(p),))

    def all3(p):
        (X, D1), (_, D2) = jax.jvp(d1, (p,), (jnp.ones_like(p),))
        return X, D1, D2

    return jax.jit(all3)


@lru_cache(maxsize=None)
def _derivative_kernel(curve: BoundaryCurve):
    """The jitted ``p -> (X, X', X'')`` of one plane curve (:func:`curve_derivatives`)."""
    return curve_derivatives(lambda p: (curve.x(p), curve.y(p)))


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


def chain_parameters(curve: BoundaryCurve, old_points, old_params, new_points,
                     keep=None) -> tuple:
    """``(params, points)`` of new vertices of a chain of edges on ``curve``.

    ``old_points`` (n, 2) and ``old_params`` (n,) are the chain's old vertices in order along
    it, ``new_points`` (k, 2) the new ones (a resampling or a refinement of the chain, near the
    old polyline). Each new point is projected onto the old polyline; its parameter is the old
    parameters interpolated piecewise-linearly in the old polyline's arc length at that
    position (so the new spacing follows the arc length of the old one, and a chord's midpoint
    gets the mean parameter of its ends, as :func:`lisfem.mesh.operations.split_edges` gives it); the
    returned points are ``curve(params)``. ``keep[j] >= 0``: new point ``j`` is old vertex
    ``keep[j]`` (its parameter is kept exactly when it has not moved).

    Raises ``ValueError`` when a curve point lands farther from its polyline position than the
    old edge there is long: the parameters jump along the chain (a closed curve's parameter
    wrapping around between two vertices), where interpolating them means nothing.
    """
    P = np.asarray(old_points, dtype=np.float64).reshape(-1, 2)
    p_old = np.asarray(old_params, dtype=np.float64).reshape(-1)
    Q = np.asarray(new_points, dtype=np.float64).reshape(-1, 2)
    if not len(Q):
        return np.zeros(0), np.zeros((0, 2))
    A, D = P[:-1], np.diff(P, axis=0)
    seg = np.linalg.norm(D, axis=1)
    s_old = np.r_[0.0, np.cumsum(seg)]
    dd = np.maximum(np.einsum("ij,ij->i", D, D), np.finfo(float).tiny)
    s_new = np.empty(len(Q))
    which = np.empty(len(Q), dtype=np.int64)
    for lo in range(0, len(Q), 256):       # nearest segment, 256 points at a time
        q = Q[lo:lo + 256, None, :]
        t = np.clip(np.einsum("kij,ij->ki", q - A, D) / dd, 0.0, 1.0)
        dist = np.linalg.norm(q - (A + t[..., None] * D), axis=2)
        j = np.argmin(dist, axis=1)
        r = np.arange(len(j))
        which[lo:lo + 256] = j
        s_new[lo:lo + 256] = s_old[j] + t[r, j] * seg[j]
    params = np.interp(s_new, s_old, p_old)
    if keep is not None:
        keep = np.asarray(keep, dtype=np.int64).reshape(-1)
        same = (keep >= 0) & np.all(Q == P[np.maximum(keep, 0)], axis=1)
        params[same] = p_old[keep[same]]
    X = curve.points(params)
    polyline_at = np.array([np.interp(s_new, s_old, P[:, i]) for i in range(2)]).T
    off = np.linalg.norm(X - polyline_at, axis=1)
    bad = np.flatnonzero(off > seg[which])
    if len(bad):
        j = int(which[bad[0]])
        raise ValueError(
            f"boundary {curve.name}: the curve parameter jumps along a chain of edges on it "
            f"(from {p_old[j]:.6g} to {p_old[j + 1]:.6g} over an edge of length {seg[j]:.3g}; "
            f"interpolating it puts a new vertex {off[bad[0]]:.3g} away): give the vertices "
            f"parameters that vary continuously along the curve")
    return params, X
