"""Local circles of a polygon: the straight element's interpolation for mesh operations.

A polygon's edge ``i`` is given the circle whose signed curvature is the mean of the Menger
curvatures of the vertex triples it belongs to (:func:`edge_curvatures`); a new vertex on a
straight edge goes on that circle, so refining a converged polygon that lies on a circular arc
keeps every vertex on the arc, and moving vertices along these arcs changes a smooth curve's
shape by O(h^3). Pure NumPy kernels (rows are edges or points), used by
:class:`lisfem.model.elements.StraightChains` and :func:`lisfem.mesh.split_edges`.
"""

from __future__ import annotations

import numpy as np


def menger(a, b, c):
    """Signed Menger curvature of the point triples ``(a, b, c)`` (rows), positive for a left
    (counter-clockwise) turn; 0 for a degenerate triple."""
    ab, bc, ac = b - a, c - b, c - a
    cross = ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]
    den = (np.linalg.norm(ab, axis=1) * np.linalg.norm(bc, axis=1) * np.linalg.norm(ac, axis=1))
    return np.where(den > 0, 2.0 * cross / np.where(den > 0, den, 1.0), 0.0)


def edge_curvatures(P: np.ndarray, closed: bool) -> np.ndarray:
    """Curvature of the local circle of each edge of the polygon ``P``: the mean of the Menger
    curvatures of the vertex triples it belongs to, vectorised."""
    Q = np.r_[P[-2:-1], P, P[1:2]] if closed else P
    k = menger(Q[:-2], Q[1:-1], Q[2:])
    if closed:        # k[j] is the curvature at vertex j (j = 0..ne-1, vertex ne = vertex 0)
        return 0.5 * (k[:-1] + k[1:]) if len(k) > 1 else k
    ne = len(P) - 1
    if ne == 1:
        return np.zeros(1)
    # k[j] is at interior vertex j+1; edge i touches vertices i and i+1
    left = np.r_[np.nan, k]     # curvature at vertex i (nan at the first end)
    right = np.r_[k, np.nan]    # curvature at vertex i+1
    both = np.column_stack([left[:ne], right[:ne]])
    return np.nanmean(both, axis=1)


def arc_point(a, b, kappa, t):
    """Points at arc-length fraction ``t`` along the arc of signed curvature ``kappa`` from
    ``a`` to ``b`` (vectorised over rows; falls back to the chord for flat or over-half arcs)."""
    chord = b - a
    L = np.linalg.norm(chord, axis=1)
    half = 0.5 * kappa * L
    arc = (np.abs(half) < 1) & (np.abs(kappa) * L > 1e-12) & (L > 0)
    out = a + t[:, None] * chord
    if np.any(arc):
        k, Lc, tt = kappa[arc], L[arc], t[arc]
        u = chord[arc] / Lc[:, None]
        nl = np.column_stack([-u[:, 1], u[:, 0]])
        beta = np.arcsin(half[arc])           # half the turning angle of the arc
        # centre at the left normal distance cos(beta)/k from the chord midpoint
        phi = beta * (2 * tt - 1)             # angle from the arc's middle
        along = np.sin(phi) / k               # projection on the chord direction
        off = (np.cos(phi) - np.cos(beta)) / k   # distance from the chord, to the right of it
        mid = 0.5 * (a[arc] + b[arc])
        out[arc] = mid + along[:, None] * u - off[:, None] * nl
    return out


def arc_lengths(P: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    """Length of each edge's local-circle arc (the chord where the arc is flat or over half)."""
    L = np.linalg.norm(np.diff(P, axis=0), axis=1)
    half = 0.5 * kappa * L
    ok = (np.abs(half) < 1) & (np.abs(kappa) * L > 1e-12)
    out = L.copy()
    out[ok] = 2 * np.arcsin(half[ok]) / kappa[ok]
    return out


def split_points(P: np.ndarray, closed: bool, which: np.ndarray) -> np.ndarray:
    """Insert the local-circle midpoints after the points ``P[i]`` of the edges marked in
    ``which`` (vectorised)."""
    P = np.asarray(P, dtype=np.float64)
    sel = np.flatnonzero(which)
    if len(sel) == 0:
        return P.copy()
    kappa = edge_curvatures(P, closed)[sel]
    mids = arc_point(P[sel], P[sel + 1], kappa, np.full(len(sel), 0.5))
    return np.insert(P, sel + 1, mids, axis=0)


def resample_polyline(P: np.ndarray, m: int) -> np.ndarray:
    """``m + 1`` points equally spaced in arc length along the polyline ``P`` (ends kept)."""
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    t = np.linspace(0.0, s[-1], m + 1)
    out = np.column_stack([np.interp(t, s, P[:, 0]), np.interp(t, s, P[:, 1])])
    out[0], out[-1] = P[0], P[-1]
    return out


def turning_from_polyline(P: np.ndarray, closed: bool) -> np.ndarray:
    """Turning angle of each edge of the polygon ``P`` on its local circle: ``2 asin(kappa c /
    2)``."""
    kappa = edge_curvatures(P, closed)
    c = np.linalg.norm(np.diff(P, axis=0), axis=1)
    return 2.0 * np.arcsin(np.clip(0.5 * kappa * c, -1.0, 1.0))


def redistribute_points(P: np.ndarray, m: int | None = None, closed: bool = False) -> np.ndarray:
    """``m + 1`` points (default: as many as ``P``) equally spaced in arc length along the
    piecewise-circular curve through ``P`` (each edge replaced by its local-circle arc).

    End points are kept exactly. The arcs reproduce a smooth curve to O(h^3) (a circle exactly),
    so moving vertices along them changes the shape by O(h^3) at most.
    """
    P = np.asarray(P, dtype=np.float64)
    ne = len(P) - 1
    m = ne if m is None else int(m)
    if ne < 1 or m < 1:
        raise ValueError("a chain needs at least one edge")
    kappa = edge_curvatures(P, closed)
    s_edge = arc_lengths(P, kappa)
    s = np.r_[0.0, np.cumsum(s_edge)]
    target = np.linspace(0.0, s[-1], m + 1)[1:-1]
    i = np.clip(np.searchsorted(s, target, side="right") - 1, 0, ne - 1)
    t = np.where(s_edge[i] > 0, (target - s[i]) / np.where(s_edge[i] > 0, s_edge[i], 1), 0.0)
    inner = arc_point(P[i], P[i + 1], kappa[i], np.clip(t, 0.0, 1.0))
    return np.r_[P[:1], inner, P[-1:]]
