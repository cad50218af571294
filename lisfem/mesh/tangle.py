"""The tangle check: do any two non-adjacent edges of a polyline mesh cross or touch?

:func:`crossing_pairs` and :func:`edges_cross`, vectorised and about linear in the number of
edges (a multi-level grid hash, :func:`_candidate_pairs`, above ``_ALL_PAIRS_LIMIT`` edges; every
pair below). Pure geometry on coordinates and an edge list; no scene.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def _segments_intersect(p0, p1, q0, q1) -> np.ndarray:
    """Row-wise: does segment p0-p1 meet segment q0-q1 (touching counts)?"""
    o1 = _orient(p0[:, 0], p0[:, 1], p1[:, 0], p1[:, 1], q0[:, 0], q0[:, 1])
    o2 = _orient(p0[:, 0], p0[:, 1], p1[:, 0], p1[:, 1], q1[:, 0], q1[:, 1])
    o3 = _orient(q0[:, 0], q0[:, 1], q1[:, 0], q1[:, 1], p0[:, 0], p0[:, 1])
    o4 = _orient(q0[:, 0], q0[:, 1], q1[:, 0], q1[:, 1], p1[:, 0], p1[:, 1])
    proper = (np.sign(o1) * np.sign(o2) <= 0) & (np.sign(o3) * np.sign(o4) <= 0)
    # all four zero: collinear; they meet only if their extents overlap
    lo_p, hi_p = np.minimum(p0, p1), np.maximum(p0, p1)
    lo_q, hi_q = np.minimum(q0, q1), np.maximum(q0, q1)
    overlap = np.all((lo_p <= hi_q) & (lo_q <= hi_p), axis=1)
    return proper & overlap


def _candidate_pairs(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Pairs ``(i, j)``, ``i < j``, of boxes that may overlap: a multi-level grid hash.

    Each box gets the grid level whose cell size is at least its size (so it touches at most
    2 x 2 cells there) and is registered in the cells it touches at that level and every coarser
    level that some box uses. Two boxes are paired when the larger one's native cells meet the
    smaller one's registration at the larger one's level. Work and output grow about linearly
    with the number of boxes for curves (few boxes per cell), whatever the spread of sizes.
    """
    n = len(lo)
    origin = lo.min(axis=0)
    extent = float(np.max(hi.max(axis=0) - origin)) or 1.0
    size = np.max(hi - lo, axis=1)
    # the finest cell: the smallest box, but at most 2^24 cells across the scene (keys fit)
    base = max(float(size[size > 0].min()) if np.any(size > 0) else extent, extent * 2.0 ** -24)
    level = np.maximum(0, np.ceil(np.log2(np.maximum(size, base) / base) - 1e-12)).astype(np.int64)
    ids = np.arange(n)
    keys_r, box_r, keys_n, box_n = [], [], [], []
    offset = 0
    for L in np.unique(level):
        cell = base * 2.0 ** int(L)
        ncell = int(np.floor(extent / cell)) + 3
        sel = level <= L
        b = ids[sel]
        c0 = np.floor((lo[sel] - origin) / cell).astype(np.int64)
        c1 = np.floor((hi[sel] - origin) / cell).astype(np.int64)
        native = level[sel] == L
        for dx in (0, 1):
            for dy in (0, 1):
                cx, cy = c0[:, 0] + dx, c0[:, 1] + dy
                ok = (cx <= c1[:, 0]) & (cy <= c1[:, 1])
                key = offset + cx[ok] * ncell + cy[ok]
                keys_r.append(key)
                box_r.append(b[ok])
                nat = native[ok]
                keys_n.append(key[nat])
                box_n.append(b[ok][nat])
        offset += ncell * ncell
    rk, rb = np.concatenate(keys_r), np.concatenate(box_r)
    nk, nb = np.concatenate(keys_n), np.concatenate(box_n)
    order = np.argsort(rk, kind="stable")
    rk, rb = rk[order], rb[order]
    start = np.searchsorted(rk, nk, side="left")
    stop = np.searchsorted(rk, nk, side="right")
    counts = stop - start
    total = int(counts.sum())
    if total == 0:
        return np.zeros((0, 2), dtype=np.int64)
    first = np.repeat(nb, counts)
    offs = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    second = rb[np.repeat(start, counts) + offs]
    i, j = np.minimum(first, second), np.maximum(first, second)
    keep = i != j
    code = np.unique(i[keep] * np.int64(n) + j[keep])   # n^2 < 2^63 for any mesh in memory
    return np.stack([code // n, code % n], axis=1)


_ALL_PAIRS_LIMIT = 80       # edges; about where the grid hash becomes cheaper (measured)


@lru_cache(maxsize=16)
def _all_pairs(n: int) -> np.ndarray:
    i, j = np.triu_indices(n, 1)
    out = np.stack([i, j], axis=1).astype(np.int64)
    out.setflags(write=False)
    return out


def crossing_pairs(coords, edges) -> np.ndarray:
    """Pairs ``(i, j)`` of non-adjacent edges (no shared vertex) that intersect or touch."""
    X = np.asarray(coords, dtype=np.float64)
    E = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if len(E) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    p0, p1 = X[E[:, 0]], X[E[:, 1]]
    lo, hi = np.minimum(p0, p1), np.maximum(p0, p1)
    # few edges: every pair is cheaper than the grid hash's set-up
    pairs = _all_pairs(len(E)) if len(E) <= _ALL_PAIRS_LIMIT else _candidate_pairs(lo, hi)
    if len(pairs) == 0:
        return pairs
    a, b = E[pairs[:, 0]], E[pairs[:, 1]]
    adjacent = ((a[:, 0] == b[:, 0]) | (a[:, 0] == b[:, 1]) | (a[:, 1] == b[:, 0])
                | (a[:, 1] == b[:, 1]))
    pairs = pairs[~adjacent]
    if len(pairs) == 0:
        return pairs
    i, j = pairs[:, 0], pairs[:, 1]
    boxes = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)
    pairs = pairs[boxes]
    i, j = pairs[:, 0], pairs[:, 1]
    hit = _segments_intersect(p0[i], p1[i], p0[j], p1[j])
    return pairs[hit]


def edges_cross(coords, edges) -> bool:
    """Do any two non-adjacent edges intersect (or touch)? Vectorised, about linear in the
    number of edges (a multi-level grid hash, so tiny and large edges mix cheaply)."""
    return len(crossing_pairs(coords, edges)) > 0
