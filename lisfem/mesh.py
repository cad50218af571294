"""Mesh operations on a scene's curves: chains, uniform refinement on circles, resampling.

A *chain* is a maximal path of edges whose interior vertices are plain: degree 2, free, on no
constraint, referenced by no point term or landmark, and with both edges alike (same tension,
interface and signed body membership relative to the path). Chain end points (triple points,
contact vertices, fixed or constrained vertices) are *special* and are never removed or moved
by these operations. A closed loop of plain vertices gets its first vertex as an anchor.

Refinement puts each new vertex on the circle through the edge and its neighbours (the mean of
the two local circles where both exist), not on the chord, so refining a converged polygon that
lies on a circular arc keeps every vertex on that arc.

Every operation returns a new :class:`~lisfem.scene.Scene`; special vertices keep their order and
their constraints, point terms and landmarks are remapped.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from lisfem.scene import Scene


@dataclass(frozen=True)
class Chain:
    """Vertex path ``vertices[0] -> vertices[-1]`` through edges ``edges`` (with ``orient[i]`` = +1
    when edge i runs along the path)."""

    vertices: tuple
    edges: tuple
    orient: tuple

    @property
    def closed(self) -> bool:
        return self.vertices[0] == self.vertices[-1]


def _membership(scene: Scene) -> dict:
    memb: dict = {}
    for j, b in enumerate(scene.bodies):
        for k, s in zip(b.edges, b.signs):
            memb.setdefault(k, {})
            memb[k][j] = memb[k].get(j, 0) + s
    return memb


def special_vertices(scene: Scene) -> np.ndarray:
    """Boolean mask of the vertices that chains may not remove."""
    n = scene.n_vertices
    deg = scene.vertex_degree()
    spec = (deg != 2) | scene.fixed
    # equality constraints pin a vertex's role; walls (one-sided) do not: a chain runs through
    # the vertices that merely may not cross a wall, and its new vertices inherit the walls
    one_sided = [lv.one_sided for lv in scene.constraints]
    spec |= np.array([any(not one_sided[c] for c in cs) for cs in scene.vertex_constraints],
                     dtype=bool)
    for pt in scene.point_terms:
        spec[list(pt.vertices)] = True
    for v in scene.landmarks.values():
        spec[v] = True
    # a degree-2 vertex whose two edges differ (as seen along a path through it) is special:
    # other tension, interface, or signed body membership relative to the path (vectorised)
    E = scene.edges
    m = len(E)
    if m == 0:
        return spec
    ends = np.concatenate([E[:, 0], E[:, 1]])
    eid = np.concatenate([np.arange(m), np.arange(m)])
    leaves = np.concatenate([np.ones(m), -np.ones(m)])      # +1: the edge leaves the vertex
    order = np.argsort(ends, kind="stable")
    first = np.searchsorted(ends[order], np.arange(n))
    cand = np.flatnonzero(~spec)
    k1, k2 = order[first[cand]], order[first[cand] + 1]
    e1, e2 = eid[k1], eid[k2]
    o1, o2 = -leaves[k1], leaves[k2]      # along the path: in through e1, out through e2
    inc = np.zeros((m, len(scene.bodies)))
    for j, b in enumerate(scene.bodies):
        np.add.at(inc[:, j], list(b.edges), list(b.signs))
    differs = ((scene.tensions[e1] != scene.tensions[e2])
               | (scene.edge_interface[e1] != scene.edge_interface[e2])
               | np.any(inc[e1] * o1[:, None] != inc[e2] * o2[:, None], axis=1))
    spec[cand[differs]] = True
    return spec


_CHAIN_CACHE: "OrderedDict[tuple, tuple]" = OrderedDict()
_CHAIN_CACHE_SIZE = 64


def _topology_key(scene: Scene) -> tuple:
    """Everything :func:`chains` depends on (the topology and the per-edge and per-vertex
    attributes, not the coordinates); hashing it costs ~50 us at 800 vertices, walking the
    chains ~3 ms."""
    return (scene.model, scene.n_vertices, scene.edges.tobytes(), scene.fixed.tobytes(),
            scene.tensions.tobytes(), scene.edge_interface.tobytes(), scene.vertex_constraints,
            tuple((b.edges, b.signs) for b in scene.bodies),
            tuple(pt.vertices for pt in scene.point_terms),
            tuple(sorted(scene.landmarks.items())))


def _remember(key: tuple, found: tuple) -> None:
    _CHAIN_CACHE[key] = found
    _CHAIN_CACHE.move_to_end(key)
    while len(_CHAIN_CACHE) > _CHAIN_CACHE_SIZE:
        _CHAIN_CACHE.popitem(last=False)


def chains(scene: Scene) -> list[Chain]:
    """All chains of the scene, each walked from a special vertex (or an anchor of a loop).

    Ordered by their smallest edge index; :func:`rebuild` creates edges chain by chain in this
    order, so chain ``i`` of a rebuilt scene is chain ``i`` of the original. The result depends
    only on the topology, so it is cached by it (a Newton solve asks for the chains of the same
    mesh at every new position; :func:`rebuild` records the chains it creates).
    """
    key = _topology_key(scene)
    found = _CHAIN_CACHE.get(key)
    if found is None:
        found = tuple(_walk_chains(scene))
        _remember(key, found)
    else:
        _CHAIN_CACHE.move_to_end(key)
    return list(found)


def _walk_chains(scene: Scene) -> list[Chain]:
    n = scene.n_vertices
    spec = special_vertices(scene)
    adj = [[] for _ in range(n)]
    for e, (a, b) in enumerate(scene.edges.tolist()):
        adj[a].append((e, b, +1))
        adj[b].append((e, a, -1))
    spec = spec.tolist()
    used = [False] * scene.n_edges
    out = []

    def walk(start, e, nxt, o):
        verts, edges, ori = [start], [e], [o]
        used[e] = True
        v = nxt
        while not spec[v] and v != start:
            verts.append(v)
            (ea, va, oa), (eb, vb, ob) = adj[v]
            e, nxt, o = (eb, vb, ob) if used[ea] or ea == edges[-1] else (ea, va, oa)
            if used[e]:
                break
            used[e] = True
            edges.append(e)
            ori.append(o)
            v = nxt
        verts.append(v)
        return Chain(tuple(verts), tuple(edges), tuple(ori))

    for s in [i for i, f in enumerate(spec) if f]:
        for e, nb, o in adj[s]:
            if not used[e]:
                out.append(walk(s, e, nb, o))
    # loops with no special vertex: anchor at their smallest vertex
    for e in range(scene.n_edges):
        if used[e]:
            continue
        a, b = (int(v) for v in scene.edges[e])
        spec[a] = True
        out.append(walk(a, e, b, +1))
        spec[a] = False
    # a canonical order that rebuild() preserves: by the smallest edge index of each chain
    out.sort(key=lambda ch: min(ch.edges))
    return out


def _signed_curvature(a, b, c):
    """Menger curvature of three points, positive for a left (counter-clockwise) turn."""
    ab, bc, ac = b - a, c - b, c - a
    cross = ab[0] * ac[1] - ab[1] * ac[0]
    den = np.linalg.norm(ab) * np.linalg.norm(bc) * np.linalg.norm(ac)
    return 0.0 if den == 0 else 2.0 * cross / den


def _arc_midpoint(a, b, kappa):
    """Midpoint of the arc of signed curvature ``kappa`` from ``a`` to ``b``."""
    m = 0.5 * (a + b)
    t = b - a
    L = np.linalg.norm(t)
    if L == 0 or kappa == 0:
        return m
    nl = np.array([-t[1], t[0]]) / L  # left normal
    half = 0.5 * kappa * L
    if abs(half) >= 1:  # more than a half circle: fall back to the chord
        return m
    sag = (1.0 - np.sqrt(1.0 - half * half)) / kappa
    return m - sag * nl


def _split_points(P: np.ndarray, closed: bool, which: np.ndarray) -> np.ndarray:
    """Insert arc midpoints after the points ``P[i]`` of the edges marked in ``which``.

    The arc of edge ``i`` is its local circle (:func:`_edge_curvatures`: the mean Menger
    curvature of the vertex triples the edge belongs to); vectorised."""
    P = np.asarray(P, dtype=np.float64)
    sel = np.flatnonzero(which)
    if len(sel) == 0:
        return P.copy()
    kappa = _edge_curvatures(P, closed)[sel]
    mids = _arc_point(P[sel], P[sel + 1], kappa, np.full(len(sel), 0.5))
    return np.insert(P, sel + 1, mids, axis=0)


def _resample_polyline(P: np.ndarray, m: int) -> np.ndarray:
    """``m + 1`` points equally spaced in arc length along the polyline ``P`` (ends kept)."""
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    t = np.linspace(0.0, s[-1], m + 1)
    out = np.column_stack([np.interp(t, s, P[:, 0]), np.interp(t, s, P[:, 1])])
    out[0], out[-1] = P[0], P[-1]
    return out


def rebuild(scene: Scene, chain_points: list[tuple[Chain, np.ndarray]]) -> Scene:
    """A new scene whose chains follow the given polylines (end points must be unchanged).

    ``chain_points`` lists every chain of :func:`chains` with its new points. The special
    vertices come first, in their order; then the new interior vertices and the edges chain by
    chain. The chains of the new scene are recorded for :func:`chains`.
    """
    spec_mask = special_vertices(scene)
    for ch, _ in chain_points:   # anchors of closed loops become kept vertices too
        spec_mask[ch.vertices[0]] = True
    spec = np.flatnonzero(spec_mask)
    new_index = np.full(scene.n_vertices, -1, dtype=np.int64)
    new_index[spec] = np.arange(len(spec))
    V0 = np.asarray(scene.vertices)
    memb = _membership(scene)
    nv, ne = len(spec), 0
    vert_blocks, edge_blocks, tens, iface = [V0[spec]], [], [], []
    body_edges = [[] for _ in scene.bodies]
    body_signs = [[] for _ in scene.bodies]
    new_chains = []
    chain_walls = []                        # the walls of each chain's new interior vertices
    for ch, P in chain_points:
        P = np.asarray(P, dtype=np.float64)
        e0, o0 = ch.edges[0], ch.orient[0]
        k = len(P) - 1                      # edges of the new chain
        ids = np.r_[new_index[ch.vertices[0]], nv + np.arange(k - 1),
                    new_index[ch.vertices[-1]]]
        vert_blocks.append(P[1:-1])
        edge_blocks.append(np.column_stack([ids[:-1], ids[1:]]))
        eids = ne + np.arange(k)
        tens.append(np.full(k, scene.tensions[e0]))
        iface.append(np.full(k, scene.edge_interface[e0]))
        for j, s in memb.get(e0, {}).items():
            if s:
                body_edges[j].append(eids)
                body_signs[j].append(np.full(k, int(np.sign(s * o0))))
        new_chains.append(Chain(tuple(ids.tolist()), tuple(eids.tolist()), (1,) * k))
        chain_walls.append(((_chain_walls(scene, ch),) * (k - 1)))
        nv += k - 1
        ne += k
    verts = np.concatenate(vert_blocks, axis=0)
    fixed = np.r_[np.asarray(scene.fixed)[spec], np.zeros(nv - len(spec), dtype=bool)]
    vcons = tuple(scene.vertex_constraints[v] for v in spec) + sum(chain_walls, ())

    def cat(blocks, dtype):
        return tuple(np.concatenate(blocks).astype(dtype).tolist()) if blocks else ()

    bodies = tuple(replace(b, edges=cat(body_edges[j], np.int64), signs=cat(body_signs[j], int))
                   for j, b in enumerate(scene.bodies))
    points = tuple(replace(pt, vertices=tuple(int(new_index[v]) for v in pt.vertices))
                   for pt in scene.point_terms)
    landmarks = {k: int(new_index[v]) for k, v in scene.landmarks.items()}
    out = replace(scene, vertices=verts,
                  edges=np.concatenate(edge_blocks) if edge_blocks else np.zeros((0, 2), int),
                  tensions=np.concatenate(tens) if tens else np.zeros(0), fixed=fixed,
                  vertex_constraints=vcons, bodies=bodies, point_terms=points,
                  edge_interface=np.concatenate(iface) if iface else np.zeros(0, int),
                  landmarks=landmarks)
    new_chains.sort(key=lambda ch: min(ch.edges))
    _remember(_topology_key(out), tuple(new_chains))
    return out


def _chain_walls(scene: Scene, ch: Chain) -> tuple:
    """The walls (one-sided constraints) the new interior vertices of a chain declare: every
    wall that any vertex of the chain (its ends included) declares, so a chain between a
    walled triple point and a contact point keeps the wall on its new vertices."""
    if not any(lv.one_sided for lv in scene.constraints):
        return ()
    found = set()
    for v in ch.vertices:
        found.update(scene.walls(v))
    return tuple(sorted(found))


def _chain_points(scene: Scene, ch: Chain) -> np.ndarray:
    return np.asarray(scene.vertices)[list(ch.vertices)]


def chain_edge_counts(scene: Scene) -> list[int]:
    return [len(ch.edges) for ch in chains(scene)]


def refine(scene: Scene, counts: list[int] | None = None) -> Scene:
    """Split edges with the new vertices on local circles (Surface Evolver's ``r``).

    ``counts=None`` splits every edge. Otherwise ``counts[i]`` is the new number of edges of chain
    ``i`` (in the order of :func:`chains`), between its current count and twice it; the longest
    edges are split first.
    """
    out = []
    for i, ch in enumerate(chains(scene)):
        P = _chain_points(scene, ch)
        ne = len(ch.edges)
        target = 2 * ne if counts is None else int(counts[i])
        if not ne <= target <= 2 * ne:
            raise ValueError(f"chain {i}: cannot refine {ne} edges to {target}")
        which = np.zeros(ne, dtype=bool)
        L = np.linalg.norm(np.diff(P, axis=0), axis=1)
        which[np.argsort(-L, kind="stable")[: target - ne]] = True
        out.append((ch, _split_points(P, ch.closed, which)))
    return rebuild(scene, out)


def resample(scene: Scene, counts: list[int]) -> Scene:
    """Replace each chain by ``counts[i]`` edges equally spaced along it (coarsening)."""
    out = []
    for i, ch in enumerate(chains(scene)):
        P = _chain_points(scene, ch)
        out.append((ch, _resample_polyline(P, max(1, int(counts[i])))))
    return rebuild(scene, out)


def level_counts(counts: list[int], coarse: int = 4) -> list[list[int]]:
    """Edge counts per chain for a coarse-to-fine schedule ending at ``counts``.

    Each level halves the previous one (rounding up) until every chain has at most
    ``max(coarse, ...)`` edges; chains never go below one edge or above their target.
    """
    levels = [list(counts)]
    while max(levels[-1]) > coarse:
        levels.append([max(1, (c + 1) // 2) if c > coarse else c for c in levels[-1]])
    return levels[::-1]


# --- length-driven refinement and coarsening, redistribution, tangle checks -----------------

def refine_long(scene: Scene, max_length: float) -> Scene:
    """Split once every chain edge longer than ``max_length`` (Surface Evolver's ``l``).

    The new vertex goes on the local circle, as in :func:`refine`. Edges at most ``max_length``
    long, and every special vertex, are left alone. Call it repeatedly to reach the bound
    everywhere (each call at most halves the longest edge).
    """
    if not (np.isfinite(max_length) and max_length > 0):
        raise ValueError(f"max_length must be a positive number, got {max_length!r}")
    out = []
    for ch in chains(scene):
        P = _chain_points(scene, ch)
        L = np.linalg.norm(np.diff(P, axis=0), axis=1)
        out.append((ch, _split_points(P, ch.closed, L > max_length)))
    return rebuild(scene, out)


def _keep_for_min_length(P: np.ndarray, min_length: float) -> np.ndarray:
    """Indices of the points of a chain to keep so no edge is shorter than ``min_length``.

    The end points are always kept; interior points are dropped greedily from the start, and
    the last kept interior point is dropped when the final edge would be too short (a chain
    shorter than ``min_length`` becomes one edge).
    """
    keep = [0]
    for i in range(1, len(P) - 1):
        if np.linalg.norm(P[i] - P[keep[-1]]) >= min_length:
            keep.append(i)
    while len(keep) > 1 and np.linalg.norm(P[-1] - P[keep[-1]]) < min_length:
        keep.pop()
    keep.append(len(P) - 1)
    return np.asarray(keep)


def delete_short(scene: Scene, min_length: float) -> Scene:
    """Remove plain chain vertices so that no chain edge is shorter than ``min_length``
    (Surface Evolver's ``t``, edge weeding).

    Special vertices (triple points, contact vertices, fixed or constrained vertices, chain
    ends, landmarks, vertices of point terms) are never removed, so an edge between two special
    vertices may stay shorter than the bound. Removed vertices are simply deleted: the kept
    vertices do not move.
    """
    if not (np.isfinite(min_length) and min_length >= 0):
        raise ValueError(f"min_length must be a non-negative number, got {min_length!r}")
    out = []
    for ch in chains(scene):
        P = _chain_points(scene, ch)
        out.append((ch, P[_keep_for_min_length(P, min_length)]))
    return rebuild(scene, out)


def coarsen(scene: Scene, factor: int = 2, *, min_edges: int = 1) -> Scene:
    """Remove plain vertices so every chain keeps about ``1/factor`` of its edges (at least
    ``min_edges``, never more than it has). The kept vertices do not move; special vertices are
    never removed. The inverse of ``factor``-fold uniform refinement on a converged shape.
    """
    factor = int(factor)
    if factor < 1:
        raise ValueError(f"factor must be an integer >= 1, got {factor!r}")
    out = []
    for ch in chains(scene):
        P = _chain_points(scene, ch)
        ne = len(P) - 1
        m = min(ne, max(int(min_edges), -(-ne // factor)))
        idx = np.unique(np.round(np.linspace(0, ne, m + 1)).astype(int))
        out.append((ch, P[idx]))
    return rebuild(scene, out)


def _edge_curvatures(P: np.ndarray, closed: bool) -> np.ndarray:
    """Curvature of the local circle of each edge: the mean of the Menger curvatures of the
    vertex triples it belongs to (the same circle as :func:`refine` uses), vectorised."""
    Q = np.r_[P[-2:-1], P, P[1:2]] if closed else P
    a, b, c = Q[:-2], Q[1:-1], Q[2:]
    ab, bc, ac = b - a, c - b, c - a
    cross = ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]
    den = (np.linalg.norm(ab, axis=1) * np.linalg.norm(bc, axis=1) * np.linalg.norm(ac, axis=1))
    k = np.where(den > 0, 2.0 * cross / np.where(den > 0, den, 1.0), 0.0)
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


def _arc_point(a, b, kappa, t):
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


def _arc_lengths(P: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    L = np.linalg.norm(np.diff(P, axis=0), axis=1)
    half = 0.5 * kappa * L
    ok = (np.abs(half) < 1) & (np.abs(kappa) * L > 1e-12)
    out = L.copy()
    out[ok] = 2 * np.arcsin(half[ok]) / kappa[ok]
    return out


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
    kappa = _edge_curvatures(P, closed)
    s_edge = _arc_lengths(P, kappa)
    s = np.r_[0.0, np.cumsum(s_edge)]
    target = np.linspace(0.0, s[-1], m + 1)[1:-1]
    i = np.clip(np.searchsorted(s, target, side="right") - 1, 0, ne - 1)
    t = np.where(s_edge[i] > 0, (target - s[i]) / np.where(s_edge[i] > 0, s_edge[i], 1), 0.0)
    inner = _arc_point(P[i], P[i + 1], kappa[i], np.clip(t, 0.0, 1.0))
    return np.r_[P[:1], inner, P[-1:]]


def redistribute(scene: Scene, counts: list[int] | None = None) -> Scene:
    """Tangential redistribution: move the plain vertices of every chain to equal arc-length
    spacing along the local-circle interpolation of the current vertices.

    The shape changes by O(h^3) (not at all on circular arcs, up to round-off); special
    vertices do not move. ``counts`` optionally sets a new number of edges per chain (in the
    order of :func:`chains`): a resampling on the arcs rather than on the chords
    (:func:`resample`).
    """
    out = []
    for i, ch in enumerate(chains(scene)):
        P = _chain_points(scene, ch)
        m = None if counts is None else max(1, int(counts[i]))
        out.append((ch, redistribute_points(P, m, ch.closed)))
    return rebuild(scene, out)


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
