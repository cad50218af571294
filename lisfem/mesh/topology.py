"""Chains of a scene's curves: the maximal paths of edges through plain vertices.

A *chain* is a maximal path of edges whose interior vertices are plain: degree 2, free, on no
equality constraint, referenced by no point term or landmark, and with both edges alike (same
tension, interface, signed body membership relative to the path, and the same carried edge
attributes: ``edge_constraints``, ``edge_fixed``, ``edge_no_refine``, ``edge_attributes``,
``edge_boundary``). A vertex on a parametric BOUNDARY curve (:mod:`lisfem.model.boundary`) is plain
only when both its edges lie on that curve: a run of edges on one curve is one chain (a
*boundary chain*, its new vertices go on the curve, :func:`lisfem.mesh.resampling.rebuild`), and a
boundary vertex where the curve changes or an edge leaves it (a contact point) ends chains.
Walls (one-sided constraints) do not make a vertex special: chains run through walled vertices.
Chain end points (triple points, contact vertices, fixed or constrained vertices) are *special*
and are never removed or moved by the mesh operations (:mod:`lisfem.mesh.resampling`,
:mod:`lisfem.mesh.operations`). A closed loop of plain vertices gets its first vertex as an anchor.

Also here: the carrying of per-edge and per-vertex attributes to new edges and vertices, which
both kinds of mesh operation share. The chains of a topology are cached.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from lisfem.model.elements import element_of
from lisfem.model.scene import Scene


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


def body_membership(scene: Scene) -> dict:
    """Edge -> {body index: summed orientation sign} for every edge on a body's boundary."""
    memb: dict = {}
    for j, b in enumerate(scene.bodies):
        for k, s in zip(b.edges, b.signs):
            memb.setdefault(k, {})
            memb[k][j] = memb[k].get(j, 0) + s
    return memb


def special_vertices(scene: Scene) -> np.ndarray:
    """Boolean mask of the vertices that chains may not remove."""
    deg = scene.vertex_degree()
    # a vertex on a BOUNDARY curve is plain only between two edges on that curve (below:
    # ``edge_boundary`` is compared like the carried attributes); else its curve ends a chain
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
    order, first, eid = incident_edges(scene)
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
    eb = scene.edge_boundary
    differs |= (eb[e1] != eb[e2]) | (eb[e1] < 0) & (scene.vertex_boundary[cand] >= 0)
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


def carried_edge_fields(scene: Scene, parent: np.ndarray) -> dict:
    """The per-edge fields of new edges, edge ``i`` taking those of old edge ``parent[i]``
    (keyword arguments for :func:`dataclasses.replace`)."""
    parent = np.asarray(parent, dtype=np.int64)
    out = dict(tensions=scene.tensions[parent], edge_interface=scene.edge_interface[parent],
               edge_fixed=scene.edge_fixed[parent], edge_no_refine=scene.edge_no_refine[parent])
    ec = scene.edge_constraints
    out["edge_constraints"] = (tuple(ec[e] for e in parent.tolist()) if any(ec) else ())
    out["edge_attributes"] = {k: tuple(v[e] for e in parent.tolist())
                              for k, v in scene.edge_attributes.items()}
    if scene.boundaries:
        out["edge_boundary"] = scene.edge_boundary[parent]
    return out


def carried_vertex_attributes(scene: Scene, parent: np.ndarray) -> dict:
    """``vertex_attributes`` of new vertices: vertex ``i`` takes those of old vertex
    ``parent[i]``, or ``()`` where ``parent[i] < 0`` (a created vertex)."""
    return {k: tuple(v[p] if p >= 0 else () for p in np.asarray(parent).tolist())
            for k, v in scene.vertex_attributes.items()}


_CHAIN_CACHE: "OrderedDict[tuple, tuple]" = OrderedDict()
_CHAIN_CACHE_SIZE = 64


def topology_key(scene: Scene) -> tuple:
    """Everything :func:`chains` depends on (the topology and the per-edge and per-vertex
    attributes, not the coordinates); hashing it is a pass over the arrays, far cheaper than
    walking the chains."""
    return (scene.model, scene.n_vertices, scene.edges.tobytes(), scene.fixed.tobytes(),
            scene.tensions.tobytes(), scene.edge_interface.tobytes(), scene.vertex_constraints,
            scene.edge_constraints if any(scene.edge_constraints) else None,
            scene.edge_fixed.tobytes(), scene.edge_no_refine.tobytes(),
            tuple(sorted(scene.edge_attributes.items())),
            tuple((b.edges, b.signs) for b in scene.bodies),
            tuple(pt.vertices for pt in scene.point_terms),
            tuple(sorted(scene.landmarks.items())), scene.vertex_boundary.tobytes(),
            scene.edge_boundary.tobytes())


def remember_chains(key: tuple, found: tuple) -> None:
    """Cache the chains ``found`` of the scene whose :func:`topology_key` is ``key`` (for a
    rebuild that knows its new chains, so :func:`chains` need not walk them)."""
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
    key = topology_key(scene)
    found = _CHAIN_CACHE.get(key)
    if found is None:
        found = tuple(_walk_chains(scene))
        remember_chains(key, found)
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


def chain_dofs(scene: Scene, ch: Chain) -> np.ndarray:
    """The dofs of a chain's edges along the chain (``(k, n_dofs)``; an edge run backwards has
    its dofs reversed, e.g. an arc's turning angle negated)."""
    el = element_of(scene)
    return el.oriented(scene.edge_dofs[list(ch.edges)], ch.orient)


def chain_turning(scene: Scene, ch: Chain) -> np.ndarray:
    """Turning angles of a chain's arc edges along the chain; zeros for straight edges."""
    d = chain_dofs(scene, ch)
    return d[:, 0] if d.shape[1] else np.zeros(len(ch.edges))


def arc_polyline(P: np.ndarray, phi: np.ndarray, per_edge: int = 16) -> np.ndarray:
    """Points along a chain of circular arcs through ``P`` with turning angles ``phi`` (along the
    chain), ``per_edge`` segments per arc; the chain's vertices are kept exactly."""
    from lisfem.model.elements import StringArc
    return StringArc.chain_polyline(P, np.asarray(phi, float)[:, None], per_edge)



def chain_coordinates(scene: Scene, ch: Chain) -> np.ndarray:
    """The coordinates of the chain's vertices, in walking order, shape ``(len, 2)``."""
    return np.asarray(scene.vertices)[list(ch.vertices)]


def incident_edges(scene: Scene):
    """``(order, first, eid)``: the edges at vertex ``v`` are ``eid[order[first[v] + i]]``,
    ``i < degree(v)``, in edge order."""
    E = scene.edges
    m = len(E)
    ends = np.concatenate([E[:, 0], E[:, 1]])
    eid = np.concatenate([np.arange(m), np.arange(m)])
    order = np.argsort(ends, kind="stable")
    first = np.searchsorted(ends[order], np.arange(scene.n_vertices))
    return order, first, eid
