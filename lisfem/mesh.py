"""Mesh operations on a scene's curves: one stack for lisfem's solver and Surface Evolver's commands.

A *chain* is a maximal path of edges whose interior vertices are plain: degree 2, free, on no
equality constraint, referenced by no point term or landmark, and with both edges alike (same
tension, interface, signed body membership relative to the path, and the same carried edge
attributes: ``edge_constraints``, ``edge_fixed``, ``edge_no_refine``, ``edge_attributes``).
Walls (one-sided constraints) do not make a vertex special: chains run through walled vertices.
Chain end points (triple points, contact vertices, fixed or constrained vertices) are *special*
and are never removed or moved by these operations. A closed loop of plain vertices gets its
first vertex as an anchor.

Two kinds of operation, sharing the same geometry and the same carrying of attributes:

chain rebuilds (:func:`refine` with counts, :func:`resample`, :func:`coarsen`,
:func:`redistribute`): the solver's coarse-to-fine levels. Special vertices come first, in their
order, then each chain's new vertices and edges; every new edge takes its chain's per-edge fields
(tension, interface, body membership, carried attributes); new interior vertices are free and
inherit the walls declared by the chain's vertices (ends included).

index-stable operations (Surface Evolver's commands): :func:`split_edges` (``r``),
:func:`refine_long` (``l``), :func:`delete_short` (``t``), :func:`average_vertices` (``V``).
Old vertices and edges keep their indices where Surface Evolver's do (splitting appends), a new
vertex inherits the ``FIXED`` flag and the constraints of the edge it splits.

A new vertex of a plain edge goes on the edge's local circle: the circle whose signed curvature is
the mean of the Menger curvatures of the vertex triples along the chain that the edge belongs to,
so refining a converged polygon that lies on a circular arc keeps every vertex on that arc.

Every operation returns a new :class:`~lisfem.scene.Scene`; point terms and landmarks are
remapped, per-vertex attributes (``vertex_attributes``) of new vertices are ``()``.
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
    # other tension, interface, signed body membership relative to the path, or other carried
    # edge attributes (so a rebuild can give a chain's new edges its attributes; vectorised)
    E = scene.edges
    m = len(E)
    if m == 0:
        return spec
    order, first, eid = _incident_pairs(scene)
    leaves = np.concatenate([np.ones(m), -np.ones(m)])      # +1: the edge leaves the vertex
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
    codes = _attribute_codes(scene)
    if codes is not None:
        differs |= codes[e1] != codes[e2]
    spec[cand[differs]] = True
    return spec


def _attribute_codes(scene: Scene) -> np.ndarray | None:
    """One integer per edge, equal for edges whose carried attributes (``edge_constraints``,
    ``edge_fixed``, ``edge_no_refine``, ``edge_attributes``) are equal; None when no edge
    carries any."""
    if not (any(scene.edge_constraints) or scene.edge_fixed.any() or scene.edge_no_refine.any()
            or scene.edge_attributes):
        return None
    keys = zip(scene.edge_constraints, scene.edge_fixed.tolist(), scene.edge_no_refine.tolist(),
               *scene.edge_attributes.values())
    index: dict = {}
    return np.array([index.setdefault(k, len(index)) for k in keys], dtype=np.int64)


def _edge_fields(scene: Scene, parent: np.ndarray) -> dict:
    """The per-edge fields of new edges, edge ``i`` taking those of old edge ``parent[i]``
    (keyword arguments for :func:`dataclasses.replace`)."""
    parent = np.asarray(parent, dtype=np.int64)
    out = dict(tensions=scene.tensions[parent], edge_interface=scene.edge_interface[parent],
               edge_fixed=scene.edge_fixed[parent], edge_no_refine=scene.edge_no_refine[parent])
    ec = scene.edge_constraints
    out["edge_constraints"] = (tuple(ec[e] for e in parent.tolist()) if any(ec) else ())
    out["edge_attributes"] = {k: tuple(v[e] for e in parent.tolist())
                              for k, v in scene.edge_attributes.items()}
    return out


def _vertex_attributes(scene: Scene, parent: np.ndarray) -> dict:
    """``vertex_attributes`` of new vertices: vertex ``i`` takes those of old vertex
    ``parent[i]``, or ``()`` where ``parent[i] < 0`` (a created vertex)."""
    return {k: tuple(v[p] if p >= 0 else () for p in np.asarray(parent).tolist())
            for k, v in scene.vertex_attributes.items()}


_CHAIN_CACHE: "OrderedDict[tuple, tuple]" = OrderedDict()
_CHAIN_CACHE_SIZE = 64


def _topology_key(scene: Scene) -> tuple:
    """Everything :func:`chains` depends on (the topology and the per-edge and per-vertex
    attributes, not the coordinates); hashing it costs ~50 us at 800 vertices, walking the
    chains ~3 ms."""
    return (scene.model, scene.n_vertices, scene.edges.tobytes(), scene.fixed.tobytes(),
            scene.tensions.tobytes(), scene.edge_interface.tobytes(), scene.vertex_constraints,
            scene.edge_constraints if any(scene.edge_constraints) else None,
            scene.edge_fixed.tobytes(), scene.edge_no_refine.tobytes(),
            tuple(sorted(scene.edge_attributes.items())),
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


def chain_turning(scene: Scene, ch: Chain) -> np.ndarray:
    """Turning angles of a chain's arc edges along the chain (an edge run backwards turns the
    other way); zeros for straight edges."""
    if not scene.n_edge_dofs:
        return np.zeros(len(ch.edges))
    return np.asarray(ch.orient, float) * scene.edge_dofs[list(ch.edges), 0]


def _turning_from_polyline(P: np.ndarray, closed: bool) -> np.ndarray:
    """Turning angle of each edge of the polyline ``P`` on its local circle (the mean Menger
    curvature of :func:`_edge_curvatures`): ``2 asin(kappa c / 2)``."""
    kappa = _edge_curvatures(P, closed)
    c = np.linalg.norm(np.diff(P, axis=0), axis=1)
    return 2.0 * np.arcsin(np.clip(0.5 * kappa * c, -1.0, 1.0))


def arc_polyline(P: np.ndarray, phi: np.ndarray, per_edge: int = 16) -> np.ndarray:
    """Points along a chain of arcs through ``P`` with turning angles ``phi`` (along the chain),
    ``per_edge`` segments per arc; the chain's vertices are kept exactly."""
    from lisfem.elements import arc_points

    P = np.asarray(P, dtype=np.float64)
    t = np.linspace(0.0, 1.0, per_edge + 1)[:-1]
    pts = arc_points(P[:-1], P[1:], phi, t).reshape(-1, 2)
    return np.concatenate([pts, P[-1:]])


def rebuild(scene: Scene, chain_points: list[tuple], *, chain_dofs: list | None = None,
            element: str | None = None) -> Scene:
    """A new scene whose chains follow the given polylines (end points must be unchanged).

    ``chain_points`` lists every chain of :func:`chains` with its new points, as ``(chain,
    points)`` or ``(chain, points, source)``, ``source[i]`` the old vertex that point ``i`` is
    (its ``vertex_attributes`` are kept) or -1 for a new point. The special
    vertices come first, in their order; then the new interior vertices and the edges chain by
    chain. The chains of the new scene are recorded for :func:`chains`.

    Curved elements (``element``, default the scene's): ``chain_dofs[i]`` are the turning angles
    of chain ``i``'s new edges along it; without them they are estimated from the new points'
    local circles.
    """
    element = scene.element if element is None else element
    spec_mask = special_vertices(scene)
    for ch, *_ in chain_points:   # anchors of closed loops become kept vertices too
        spec_mask[ch.vertices[0]] = True
    spec = np.flatnonzero(spec_mask)
    new_index = np.full(scene.n_vertices, -1, dtype=np.int64)
    new_index[spec] = np.arange(len(spec))
    V0 = np.asarray(scene.vertices)
    memb = _membership(scene)
    nv, ne = len(spec), 0
    vert_blocks, edge_blocks, parents = [V0[spec]], [], []
    body_edges = [[] for _ in scene.bodies]
    body_signs = [[] for _ in scene.bodies]
    new_chains = []
    chain_walls = []                        # the walls of each chain's new interior vertices
    sources = []
    turning = []
    for i, (ch, P, *src) in enumerate(chain_points):
        if element != "linear":
            turning.append(np.asarray(chain_dofs[i], float) if chain_dofs is not None
                           else _turning_from_polyline(np.asarray(P, float), ch.closed))
        sources.append(np.asarray(src[0])[1:-1] if src else np.full(len(P) - 2, -1))
        P = np.asarray(P, dtype=np.float64)
        e0, o0 = ch.edges[0], ch.orient[0]
        k = len(P) - 1                      # edges of the new chain
        ids = np.r_[new_index[ch.vertices[0]], nv + np.arange(k - 1),
                    new_index[ch.vertices[-1]]]
        vert_blocks.append(P[1:-1])
        edge_blocks.append(np.column_stack([ids[:-1], ids[1:]]))
        eids = ne + np.arange(k)
        parents.append(np.full(k, e0))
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
    parent_v = np.concatenate([spec] + sources).astype(np.int64)
    out = replace(scene, vertices=verts,
                  edges=np.concatenate(edge_blocks) if edge_blocks else np.zeros((0, 2), int),
                  fixed=fixed, vertex_constraints=vcons, bodies=bodies, point_terms=points,
                  terms=tuple(t.carry(new_index) for t in scene.terms),
                  landmarks=landmarks, vertex_attributes=_vertex_attributes(scene, parent_v),
                  element=element,
                  edge_dofs=(np.concatenate(turning)[:, None] if element != "linear" and turning
                             else None),
                  **_edge_fields(scene, np.concatenate(parents) if parents
                                 else np.zeros(0, np.int64)))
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


def refinable_chains(scene: Scene) -> list[bool]:
    """Per chain (in the order of :func:`chains`): may a resolution change add vertices to it?

    Not when its edges are ``FIXED`` (a wire or a display edge), ``NO_REFINE``, or lie on a
    two-sided constraint (SE semantics: their new vertices would sit on it); walls do not pin an
    edge, its new vertices inherit them. A chain's edges carry the same attributes (chains
    break where they change), so its first edge decides."""
    lvs = scene.constraints
    out = []
    for ch in chains(scene):
        e = ch.edges[0]
        on_level_set = any(not lvs[c].one_sided for c in scene.edge_constraints[e])
        out.append(not (on_level_set or scene.edge_fixed[e] or scene.edge_no_refine[e]))
    return out


def chain_edge_counts(scene: Scene) -> list[int]:
    return [len(ch.edges) for ch in chains(scene)]


def refine(scene: Scene, counts: list[int] | None = None) -> Scene:
    """Split chain edges with the new vertices on local circles, chain by chain (a rebuild:
    the solver's coarse-to-fine refinement; Surface Evolver's index-stable ``r`` is
    :func:`split_edges`, which puts the new vertices of plain edges at the same points).

    ``counts=None`` splits every edge. Otherwise ``counts[i]`` is the new number of edges of chain
    ``i`` (in the order of :func:`chains`), between its current count and twice it; the longest
    edges are split first.
    """
    out, dofs = [], []
    for i, ch in enumerate(chains(scene)):
        P = _chain_points(scene, ch)
        ne = len(ch.edges)
        target = 2 * ne if counts is None else int(counts[i])
        if not ne <= target <= 2 * ne:
            raise ValueError(f"chain {i}: cannot refine {ne} edges to {target}")
        which = np.zeros(ne, dtype=bool)
        L = np.linalg.norm(np.diff(P, axis=0), axis=1)
        which[np.argsort(-L, kind="stable")[: target - ne]] = True
        src = np.insert(np.asarray(ch.vertices), np.flatnonzero(which) + 1, -1)
        if scene.element == "arc":
            # an arc splits into two arcs of half its turning angle, at its midpoint: the shape
            # is unchanged
            from lisfem.elements import arc_points

            phi = chain_turning(scene, ch)
            sel = np.flatnonzero(which)
            mids = arc_points(P[sel], P[sel + 1], phi[sel], [0.5])[:, 0]
            out.append((ch, np.insert(P, sel + 1, mids, axis=0), src))
            dofs.append(np.repeat(np.where(which, 0.5 * phi, phi), np.where(which, 2, 1)))
        else:
            out.append((ch, _split_points(P, ch.closed, which), src))
    return rebuild(scene, out, chain_dofs=dofs if scene.element == "arc" else None)


def resample(scene: Scene, counts: list[int]) -> Scene:
    """Replace each chain by ``counts[i]`` edges equally spaced along it (coarsening)."""
    if scene.element == "arc":
        return _resample_arcs(scene, counts)
    out = []
    for i, ch in enumerate(chains(scene)):
        P = _chain_points(scene, ch)
        out.append((ch, _resample_polyline(P, max(1, int(counts[i])))))
    return rebuild(scene, out)


def _resample_arcs(scene: Scene, counts, element: str = "arc") -> Scene:
    """:func:`resample` for arc edges (or, on a straight scene, its conversion to arcs): each
    chain's curve (its arcs, or its polyline) is cut into ``counts[i]`` pieces equal in length,
    each replaced by the arc through its end points and its middle point (the inscribed-angle
    theorem; exact where the curve is a circle)."""
    from lisfem.elements import arc_turning

    out, dofs = [], []
    for i, ch in enumerate(chains(scene)):
        P = _chain_points(scene, ch)
        D = arc_polyline(P, chain_turning(scene, ch)) if scene.element == "arc" else P
        m = max(1, int(counts[i]))
        Q = P if scene.element != "arc" and len(P) - 1 == 2 * m else _resample_polyline(D, 2 * m)
        out.append((ch, Q[::2]))
        dofs.append(arc_turning(Q[:-1:2], Q[1::2], Q[2::2]))
    return rebuild(scene, out, chain_dofs=dofs, element=element)


def to_arcs(scene: Scene, counts: list[int] | None = None) -> Scene:
    """The scene with circular-arc edges (``element="arc"``), ``counts[i]`` arcs on chain ``i``
    (default: half its edges, at least one), each through two points of the polyline and the
    point halfway between them along it (its own vertices where a chain has twice as many
    edges). String model: :class:`lisfem.elements.StringArc`; axisymmetric model: the
    generating curve as arcs, :class:`lisfem.elements.AxisymmetricArc`."""
    if counts is None:
        counts = [max(1, len(ch.edges) // 2) for ch in chains(scene)]
    return _resample_arcs(scene, counts)


def level_counts(counts: list[int], coarse: int = 4) -> list[list[int]]:
    """Edge counts per chain for a coarse-to-fine schedule ending at ``counts``.

    Each level halves the previous one (rounding up) until every chain has at most
    ``max(coarse, ...)`` edges; chains never go below one edge or above their target.
    """
    levels = [list(counts)]
    while max(levels[-1]) > coarse:
        levels.append([max(1, (c + 1) // 2) if c > coarse else c for c in levels[-1]])
    return levels[::-1]


# --- coarsening and redistribution (chain rebuilds) ---------------------------------------

def coarsen(scene: Scene, factor: int = 2, *, min_edges: int = 1) -> Scene:
    """Remove plain vertices so every chain keeps about ``1/factor`` of its edges (at least
    ``min_edges``, never more than it has). The kept vertices do not move; special vertices are
    never removed. The inverse of ``factor``-fold uniform refinement on a converged shape.
    """
    factor = int(factor)
    if factor < 1:
        raise ValueError(f"factor must be an integer >= 1, got {factor!r}")
    out, dofs = [], []
    for ch in chains(scene):
        P = _chain_points(scene, ch)
        ne = len(P) - 1
        m = min(ne, max(int(min_edges), -(-ne // factor)))
        idx = np.unique(np.round(np.linspace(0, ne, m + 1)).astype(int))
        out.append((ch, P[idx], np.asarray(ch.vertices)[idx]))
        if scene.element == "arc":   # the arc through the kept ends and a middle point
            from lisfem.elements import arc_points, arc_turning

            phi = chain_turning(scene, ch)
            a, b = idx[:-1], idx[1:]
            mid = np.array([arc_points(P[(i + j) // 2], P[(i + j) // 2 + 1], phi[(i + j) // 2],
                                       [0.5])[0, 0] if (j - i) % 2 else P[(i + j) // 2]
                            for i, j in zip(a, b)]).reshape(-1, 2)
            dofs.append(np.where(b - a == 1, phi[a], arc_turning(P[a], mid, P[b])))
    return rebuild(scene, out, chain_dofs=dofs if scene.element == "arc" else None)


def _menger(a, b, c):
    """Signed Menger curvature of the point triples ``(a, b, c)`` (rows), positive for a left
    (counter-clockwise) turn; 0 for a degenerate triple."""
    ab, bc, ac = b - a, c - b, c - a
    cross = ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]
    den = (np.linalg.norm(ab, axis=1) * np.linalg.norm(bc, axis=1) * np.linalg.norm(ac, axis=1))
    return np.where(den > 0, 2.0 * cross / np.where(den > 0, den, 1.0), 0.0)


def _edge_curvatures(P: np.ndarray, closed: bool) -> np.ndarray:
    """Curvature of the local circle of each edge: the mean of the Menger curvatures of the
    vertex triples it belongs to (the same circle as :func:`refine` uses), vectorised."""
    Q = np.r_[P[-2:-1], P, P[1:2]] if closed else P
    k = _menger(Q[:-2], Q[1:-1], Q[2:])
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
        moved = (ch, redistribute_points(P, m, ch.closed))   # the same vertices, moved
        out.append(moved + (ch.vertices,) if m is None else moved)
    return rebuild(scene, out)


# --- index-stable operations: Surface Evolver's r, l, t, V ----------------------------------

def _value_and_grad(f, p):
    """``f(x, y)`` and its gradient at the point ``p`` (a datafile formula's own derivative, or
    JAX's)."""
    vg = getattr(f, "value_and_grad", None)
    if vg is not None:
        g, dg = vg(float(p[0]), float(p[1]))
        return float(g), np.asarray(dg, dtype=float)
    from lisfem._jax import jax, jnp
    val, grad = jax.value_and_grad(lambda q: f(q[0], q[1]))(jnp.asarray(p, dtype=jnp.float64))
    return float(val), np.asarray(grad, dtype=float)


def newton_onto(point, evaluate, tol: float, max_iter: int = 50):
    """Least-norm Newton steps from ``point`` onto the zero set of ``evaluate(p) -> (values,
    gradients)`` (one row per level set), until ``max|values| <= tol``.

    Returns ``(point, problem)``: ``problem`` is None, or why it stopped short: ``"not
    finite"`` (a value or gradient), ``"dependent"`` (the gradients vanish or are dependent) or
    ``"diverged"`` (a step left the finite numbers); the point is then the last finite one.
    Shared by :func:`project` and the datafile reader (which reports the problem with the
    vertex's file position)."""
    p = np.array(point, dtype=float)
    for _ in range(max_iter):
        vals, jac = evaluate(p)
        vals, jac = np.asarray(vals, dtype=float), np.asarray(jac, dtype=float)
        if not (np.all(np.isfinite(vals)) and np.all(np.isfinite(jac))):
            return p, "not finite"
        if np.max(np.abs(vals)) <= tol:
            break
        try:
            q = p - jac.T @ np.linalg.solve(jac @ jac.T, vals)
        except np.linalg.LinAlgError:
            return p, "dependent"
        if not np.all(np.isfinite(q)):
            return p, "diverged"
        p = q
    return p, None


def project(point, levelsets, scale: float = 1.0):
    """Project a point onto the intersection of level sets (:func:`newton_onto`, to 1e-15 of
    the scene's size); where that cannot be done the nearest point reached is returned (the
    solver's constraint rows restore the rest)."""
    def evaluate(p):
        vals, jac = zip(*(_value_and_grad(ls.formula, p) for ls in levelsets))
        return np.array(vals), np.array(jac)

    return newton_onto(point, evaluate, 1e-15 * max(scale, 1.0))[0]


def _incident_pairs(scene: Scene):
    """``(order, first, eid)``: the edges at vertex ``v`` are ``eid[order[first[v] + i]]``,
    ``i < degree(v)``, in edge order."""
    E = scene.edges
    m = len(E)
    ends = np.concatenate([E[:, 0], E[:, 1]])
    eid = np.concatenate([np.arange(m), np.arange(m)])
    order = np.argsort(ends, kind="stable")
    first = np.searchsorted(ends[order], np.arange(scene.n_vertices))
    return order, first, eid


def _across(scene: Scene, plain: np.ndarray, v: np.ndarray, e: np.ndarray, pairs) -> np.ndarray:
    """For each end vertex ``v[i]`` of edge ``e[i]``: the vertex at the other end of ``v``'s
    other edge if ``v`` is plain (the previous or next vertex along the chain), else -1."""
    order, first, eid = pairs
    E = scene.edges
    out = np.full(len(v), -1, dtype=np.int64)
    ok = plain[v]
    f = first[v[ok]]
    e1, e2 = eid[order[f]], eid[order[f + 1]]
    o = np.where(e1 == e[ok], e2, e1)
    out[ok] = np.where(E[o, 0] == v[ok], E[o, 1], E[o, 0])
    return out


def _local_curvatures(scene: Scene, sel: np.ndarray, plain: np.ndarray) -> np.ndarray:
    """Curvature of the local circle of the edges ``sel``: the mean of the Menger curvatures
    of the vertex triples along the chain the edge belongs to (as :func:`_edge_curvatures`)."""
    V = scene.vertices
    a, b = scene.edges[sel, 0], scene.edges[sel, 1]
    pairs = _incident_pairs(scene)
    prev, nxt = _across(scene, plain, a, sel, pairs), _across(scene, plain, b, sel, pairs)
    k_a = np.where(prev >= 0, _menger(V[prev], V[a], V[b]), np.nan)
    k_b = np.where(nxt >= 0, _menger(V[a], V[b], V[nxt]), np.nan)
    both = np.column_stack([k_a, k_b])
    count = np.sum(~np.isnan(both), axis=1)
    return np.where(count > 0, np.nansum(both, axis=1) / np.maximum(count, 1), 0.0)


def split_edges(scene: Scene, which=None) -> Scene:
    """Split the marked edges (all by default) at new vertices: Surface Evolver's ``r``.

    Indices are stable: edge ``k`` keeps its tail half and ends at its new vertex; the new
    vertices and the head halves are appended in edge order. ``NO_REFINE`` edges are never
    split. A new vertex inherits its edge's ``FIXED`` flag and constraints, and joins the
    ``<constraint>.energy`` point term of each (a datafile constraint's ``ENERGY``). A plain
    edge's new vertex goes on its local circle (module docstring); a fixed edge's, or one on
    equality constraints, at the chord midpoint projected onto those constraints. An edge's
    wall holds the new vertex only where the point would be on the wrong side (it is then
    projected onto that wall).
    """
    E = scene.n_edges
    which = np.ones(E, bool) if which is None else np.asarray(which, bool).copy()
    which &= ~scene.edge_no_refine
    sel = np.flatnonzero(which)
    if not len(sel):
        return scene
    V = scene.vertices
    a, b = scene.edges[sel, 0], scene.edges[sel, 1]
    plain = ~special_vertices(scene)
    arcs = scene.element == "arc"
    if arcs:     # arc edges: the new vertex at the arc's midpoint, two arcs of half its angle
        from lisfem.elements import arc_points
        phi = scene.edge_dofs[:, 0]
        new = arc_points(V[a], V[b], phi[sel], [0.5])[:, 0]
    else:
        new = _arc_point(V[a], V[b], _local_curvatures(scene, sel, plain),
                         np.full(len(sel), 0.5))
    size = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) or 1.0
    cons = scene.constraints
    for i, e in enumerate(sel.tolist()):
        ec = scene.edge_constraints[e]
        if not ec and not scene.edge_fixed[e]:
            continue
        on = [cons[c] for c in ec if not cons[c].one_sided]
        if (on or scene.edge_fixed[e]) and not arcs:
            new[i] = 0.5 * (V[a[i]] + V[b[i]])
            if on:
                new[i] = project(new[i], on, size)
        crossed = [lv for lv in (cons[c] for c in ec) if lv.one_sided
                   and lv.side * _value_and_grad(lv.formula, new[i])[0] < 0]
        if crossed:
            new[i] = project(new[i], crossed + on, size)
    nv, ne, k = scene.n_vertices, E, len(sel)
    vid = nv + np.arange(k)
    edges = np.array(scene.edges)
    edges[sel, 1] = vid
    edges = np.r_[edges, np.column_stack([vid, b])]
    vcons = scene.vertex_constraints + tuple(scene.edge_constraints[e] for e in sel.tolist())
    energy = {cons[c].name + ".energy" for e in sel.tolist() for c in scene.edge_constraints[e]}
    points = []
    for pt in scene.point_terms:
        if pt.body is None and pt.name in energy:
            extra = [int(v) for v, e in zip(vid, sel.tolist())
                     if pt.name in {cons[c].name + ".energy" for c in scene.edge_constraints[e]}]
            pt = replace(pt, vertices=pt.vertices + tuple(extra),
                         weights=pt.weights + (1.0,) * len(extra))
        points.append(pt)
    bodies = []
    for b_ in scene.bodies:
        sign = {}
        for e, sg in zip(b_.edges, b_.signs):
            sign[e] = sign.get(e, 0) + sg
        half = [(ne + i, int(np.sign(sign[e]))) for i, e in enumerate(sel.tolist())
                if sign.get(e, 0)]
        bodies.append(replace(b_, edges=b_.edges + tuple(h[0] for h in half),
                              signs=b_.signs + tuple(h[1] for h in half)))
    extra = {}
    if arcs:
        half = phi.copy()
        half[sel] *= 0.5
        extra["edge_dofs"] = np.r_[half, half[sel]][:, None]
    return replace(scene, vertices=np.r_[V, new], edges=edges, **extra,
                   fixed=np.r_[scene.fixed, scene.edge_fixed[sel]], vertex_constraints=vcons,
                   bodies=tuple(bodies), point_terms=tuple(points),
                   vertex_attributes=_vertex_attributes(scene, np.r_[np.arange(nv),
                                                                     np.full(k, -1)]),
                   **_edge_fields(scene, np.r_[np.arange(ne), sel]))


def refine_long(scene: Scene, max_length: float) -> Scene:
    """Split once every edge longer than ``max_length``: Surface Evolver's ``l``
    (:func:`split_edges` on those edges). Call it repeatedly to reach the bound everywhere
    (each call at most halves the longest edge)."""
    if not (np.isfinite(max_length) and max_length > 0):
        raise ValueError(f"max_length must be a positive number, got {max_length!r}")
    return split_edges(scene, _lengths(scene) > max_length)


def _lengths(scene: Scene) -> np.ndarray:
    V, E = scene.vertices, scene.edges
    return np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)


def _compact(scene: Scene, keep_v: np.ndarray, keep_e: np.ndarray, edges) -> Scene:
    """Drop the vertices and edges not kept and renumber everything that refers to them."""
    vmap = -np.ones(scene.n_vertices, dtype=np.int64)
    vmap[keep_v] = np.arange(int(keep_v.sum()))
    emap = -np.ones(scene.n_edges, dtype=np.int64)
    emap[keep_e] = np.arange(int(keep_e.sum()))
    bodies = []
    for b in scene.bodies:
        pairs = [(int(emap[k]), s) for k, s in zip(b.edges, b.signs) if emap[k] >= 0]
        bodies.append(replace(b, edges=tuple(p[0] for p in pairs),
                              signs=tuple(p[1] for p in pairs)))
    pts = tuple(replace(pt, vertices=tuple(int(vmap[v]) for v in pt.vertices))
                for pt in scene.point_terms)
    kv = np.flatnonzero(keep_v)
    return replace(scene, vertices=scene.vertices[kv],
                   edges=vmap[np.asarray(edges, dtype=np.int64)[keep_e]],
                   fixed=scene.fixed[kv],
                   vertex_constraints=tuple(scene.vertex_constraints[v] for v in kv.tolist()),
                   bodies=tuple(bodies), point_terms=pts,
                   terms=tuple(t.carry(vmap) for t in scene.terms),
                   landmarks={k: int(vmap[v]) for k, v in scene.landmarks.items()},
                   vertex_attributes=_vertex_attributes(scene, kv),
                   **_edge_fields(scene, np.flatnonzero(keep_e)))


def delete_short(scene: Scene, min_length: float) -> Scene:
    """Delete the edges shorter than ``min_length`` where possible: Surface Evolver's ``t``.

    Shortest first, an edge is deleted by merging a plain end vertex (not special, see the
    module docstring) into its other end, which does not move; its other edge then runs to the
    kept vertex. ``FIXED`` edges, edges between two special vertices and merges that would close
    a two-edge loop are left alone. Repeated until nothing more can be deleted.
    """
    if not (np.isfinite(min_length) and min_length >= 0):
        raise ValueError(f"min_length must be a non-negative number, got {min_length!r}")
    while scene.n_edges:
        L = _lengths(scene)
        E = scene.edges
        plain = ~special_vertices(scene)
        order, first, eid = _incident_pairs(scene)
        used = np.zeros(scene.n_vertices, bool)
        keep_v = np.ones(scene.n_vertices, bool)
        keep_e = np.ones(scene.n_edges, bool)
        edges = np.array(E)
        for e in np.argsort(L, kind="stable").tolist():
            if L[e] >= min_length:
                break
            if scene.edge_fixed[e]:
                continue
            a, b = (int(i) for i in E[e])
            if used[a] or used[b]:
                continue
            for gone, kept in ((b, a), (a, b)):
                if not plain[gone]:
                    continue
                f = first[gone]
                e1, e2 = int(eid[order[f]]), int(eid[order[f + 1]])
                other = e2 if e1 == e else e1
                if kept in edges[other]:      # would close a two-edge loop
                    continue
                edges[other] = [kept if v == gone else v for v in edges[other]]
                keep_v[gone] = False
                keep_e[e] = False
                used[[a, b]] = True
                used[edges[other]] = True
                break
        if keep_e.all():
            break
        scene = _compact(scene, keep_v, keep_e, edges)
    return scene


def average_vertices(scene: Scene) -> Scene:
    """Surface Evolver's ``V`` in lisfem: tangential vertex averaging.

    Every plain vertex moves along the chord of its two neighbours to the projection of their
    midpoint (simultaneously, from the old positions). This keeps a 2D body's area exactly and
    the curve's shape to second order; Surface Evolver's ``V`` also smooths normally. In the
    axisymmetric model radii are kept ``>= 0``.
    """
    if not scene.n_vertices:
        return scene
    plain = np.flatnonzero(~special_vertices(scene))
    if not len(plain):
        return scene
    V = scene.vertices
    order, first, eid = _incident_pairs(scene)
    E = scene.edges
    e1, e2 = eid[order[first[plain]]], eid[order[first[plain] + 1]]
    n1 = np.where(E[e1, 0] == plain, E[e1, 1], E[e1, 0])
    n2 = np.where(E[e2, 0] == plain, E[e2, 1], E[e2, 0])
    t = V[n2] - V[n1]
    L = np.linalg.norm(t, axis=1)
    ok = L > 0
    v, t = plain[ok], t[ok] / L[ok, None]
    new = np.array(V)
    shift = np.sum((0.5 * (V[n1[ok]] + V[n2[ok]]) - V[v]) * t, axis=1)
    new[v] = V[v] + shift[:, None] * t
    if scene.model == "axisymmetric":
        new[:, 0] = np.maximum(new[:, 0], 0.0)
    return scene.with_vertices(new)


# --- tangle checks ---------------------------------------------------------------------------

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
