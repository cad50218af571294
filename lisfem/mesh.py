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

from dataclasses import dataclass, replace

import numpy as np

from lisfem.scene import Body, PointTerm, Scene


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


def _edge_signature(scene: Scene, memb: dict, e: int, o: int):
    return (float(scene.tensions[e]), int(scene.edge_interface[e]),
            tuple(sorted((b, s * o) for b, s in memb.get(e, {}).items())))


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
    spec |= np.array([len(c) > 0 for c in scene.vertex_constraints], dtype=bool)
    for pt in scene.point_terms:
        spec[list(pt.vertices)] = True
    for v in scene.landmarks.values():
        spec[v] = True
    memb = _membership(scene)
    # a degree-2 vertex whose two edges differ (as seen along a path through it) is special
    inc = [[] for _ in range(n)]
    for e, (a, b) in enumerate(scene.edges):
        inc[a].append((e, +1))   # edge leaves a
        inc[b].append((e, -1))   # edge enters b
    for v in np.flatnonzero(~spec):
        (e1, s1), (e2, s2) = inc[v]
        # path comes in through e1 and leaves through e2: orientation along path
        o1 = -s1  # e1 enters v along the path if it ends at v (s1 = -1 -> o1 = +1)
        o2 = s2
        if _edge_signature(scene, memb, e1, o1) != _edge_signature(scene, memb, e2, o2):
            spec[v] = True
    return spec


def chains(scene: Scene) -> list[Chain]:
    """All chains of the scene, each walked from a special vertex (or an anchor of a loop).

    Ordered by their smallest edge index; :func:`rebuild` creates edges chain by chain in this
    order, so chain ``i`` of a rebuilt scene is chain ``i`` of the original.
    """
    n = scene.n_vertices
    spec = special_vertices(scene)
    adj = [[] for _ in range(n)]
    for e, (a, b) in enumerate(scene.edges):
        adj[a].append((e, b, +1))
        adj[b].append((e, a, -1))
    used = np.zeros(scene.n_edges, dtype=bool)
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

    for s in np.flatnonzero(spec):
        for e, nb, o in adj[s]:
            if not used[e]:
                out.append(walk(s, e, nb, o))
    # loops with no special vertex: anchor at their smallest vertex
    while not used.all():
        e = int(np.flatnonzero(~used)[0])
        a = int(scene.edges[e, 0])
        spec[a] = True
        out.append(walk(a, e, int(scene.edges[e, 1]), +1))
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
    """Insert arc midpoints after the points ``P[i]`` of the edges marked in ``which``."""
    ne = len(P) - 1
    out = [P[0]]
    for i in range(ne):
        a, b = P[i], P[i + 1]
        if which[i]:
            ks = []
            if i > 0 or closed:
                ks.append(_signed_curvature(P[i - 1] if i > 0 else P[-2], a, b))
            if i < ne - 1 or closed:
                ks.append(_signed_curvature(a, b, P[i + 2] if i < ne - 1 else P[1]))
            out.append(_arc_midpoint(a, b, float(np.mean(ks)) if ks else 0.0))
        out.append(b)
    return np.array(out)


def _resample_polyline(P: np.ndarray, m: int) -> np.ndarray:
    """``m + 1`` points equally spaced in arc length along the polyline ``P`` (ends kept)."""
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    t = np.linspace(0.0, s[-1], m + 1)
    out = np.column_stack([np.interp(t, s, P[:, 0]), np.interp(t, s, P[:, 1])])
    out[0], out[-1] = P[0], P[-1]
    return out


def rebuild(scene: Scene, chain_points: list[tuple[Chain, np.ndarray]]) -> Scene:
    """A new scene whose chains follow the given polylines (end points must be unchanged)."""
    spec_mask = special_vertices(scene)
    spec = np.flatnonzero(spec_mask)
    for ch, _ in chain_points:   # anchors of closed loops become kept vertices too
        if ch.vertices[0] not in set(spec):
            spec = np.sort(np.r_[spec, ch.vertices[0]])
    new_index = {int(v): i for i, v in enumerate(spec)}
    verts = [scene.vertices[v] for v in spec]
    fixed = [bool(scene.fixed[v]) for v in spec]
    vcons = [scene.vertex_constraints[v] for v in spec]
    memb = _membership(scene)
    edges, tens, iface = [], [], []
    body_edges = [[] for _ in scene.bodies]
    body_signs = [[] for _ in scene.bodies]
    for ch, P in chain_points:
        e0, o0 = ch.edges[0], ch.orient[0]
        ids = [new_index[int(ch.vertices[0])]]
        for p in P[1:-1]:
            ids.append(len(verts))
            verts.append(p)
            fixed.append(False)
            vcons.append(())
        ids.append(new_index[int(ch.vertices[-1])])
        for a, b in zip(ids[:-1], ids[1:]):
            k = len(edges)
            edges.append((a, b))
            tens.append(scene.tensions[e0])
            iface.append(scene.edge_interface[e0])
            for j, s in memb.get(e0, {}).items():
                if s:
                    body_edges[j].append(k)
                    body_signs[j].append(int(np.sign(s * o0)))
    bodies = tuple(replace(b, edges=tuple(body_edges[j]), signs=tuple(body_signs[j]))
                   for j, b in enumerate(scene.bodies))
    points = tuple(replace(pt, vertices=tuple(new_index[int(v)] for v in pt.vertices))
                   for pt in scene.point_terms)
    landmarks = {k: new_index[int(v)] for k, v in scene.landmarks.items()}
    return replace(scene, vertices=np.array(verts), edges=np.array(edges, dtype=np.int64),
                   tensions=np.array(tens), fixed=np.array(fixed), vertex_constraints=tuple(vcons),
                   bodies=bodies, point_terms=points, edge_interface=np.array(iface),
                   landmarks=landmarks)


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
