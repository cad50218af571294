"""Chain rebuilds: the solver's coarse-to-fine levels (resampling, refinement, coarsening).

:func:`refine` with counts, :func:`resample`, :func:`coarsen`, :func:`redistribute`,
:func:`with_element`, :func:`to_arcs` and the schedule :func:`level_counts` replace every chain
(:mod:`lisfem.mesh.topology`) by new points through :func:`rebuild`. Special vertices come first, in
their order, then each chain's new vertices and edges; every new edge takes its chain's per-edge
fields (tension, interface, body membership, carried attributes); new interior vertices are free
and inherit the walls declared by the chain's vertices (ends included). Chain ``i`` of a rebuilt
scene is chain ``i`` of the original.

A new vertex of a plain edge goes on the edge's local circle (:mod:`lisfem.model.local_circles`), so
refining a converged polygon that lies on a circular arc keeps every vertex on that arc. Every
operation returns a new :class:`~lisfem.model.scene.Scene`; point terms and landmarks are remapped.

A chain of edges on a parametric BOUNDARY curve (:mod:`lisfem.model.boundary`) is rebuilt on the
curve: each new interior point (resampled, split, moved) is projected onto the old polyline and
gets the old parameters interpolated piecewise-linearly in its arc length there
(:func:`lisfem.model.boundary.chain_parameters`), the vertex goes to ``curve(p)``, its new edges lie
on the curve; a kept, unmoved vertex keeps its parameter exactly. Such chains are straight:
rebuilding a scene with edges on a curve to a curved element raises ``ValueError``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.model.elements import element_for, element_of
from lisfem.model import boundary
from lisfem.mesh.topology import (Chain, body_membership, carried_edge_fields,
                                  carried_vertex_attributes, chain_coordinates, chain_dofs, chains,
                                  remember_chains, special_vertices, topology_key)
from lisfem.model.scene import Scene


def rebuild(scene: Scene, chain_points: list[tuple], *, chain_dofs: list | None = None,
            element: str | None = None) -> Scene:
    """A new scene whose chains follow the given polylines (end points must be unchanged).

    ``chain_points`` lists every chain of :func:`chains` with its new points, as ``(chain,
    points)`` or ``(chain, points, source)``, ``source[i]`` the old vertex that point ``i`` is
    (its ``vertex_attributes`` are kept) or -1 for a new point. The special
    vertices come first, in their order; then the new interior vertices and the edges chain by
    chain. The chains of the new scene are recorded for :func:`chains`.

    ``element`` (default the scene's) is the element of the new scene; ``chain_dofs[i]`` are the
    dofs of chain ``i``'s new edges along it (``(k, n_dofs)``); without them the element
    estimates them from the new points (an arc: its local circle).
    """
    element = scene.element if element is None else element
    el = element_for(scene.model, element)
    on_curve = np.any(scene.edge_boundary >= 0)
    if on_curve and el.n_dofs:
        raise ValueError(f"{el.name!r} edges on a parametric BOUNDARY curve are not supported "
                         f"(a curved edge between two curve points does not follow the curve): "
                         f"solve files with edges on a BOUNDARY with element='linear'")
    spec_mask = special_vertices(scene)
    for ch, *_ in chain_points:   # anchors of closed loops become kept vertices too
        spec_mask[ch.vertices[0]] = True
    spec = np.flatnonzero(spec_mask)
    new_index = np.full(scene.n_vertices, -1, dtype=np.int64)
    new_index[spec] = np.arange(len(spec))
    V0 = np.asarray(scene.vertices)
    memb = body_membership(scene)
    nv, ne = len(spec), 0
    vert_blocks, edge_blocks, parents = [V0[spec]], [], []
    body_edges = [[] for _ in scene.bodies]
    body_signs = [[] for _ in scene.bodies]
    new_chains = []
    chain_walls = []                        # the walls of each chain's new interior vertices
    sources = []
    turning = []
    curve_vb, curve_vp = [], []             # boundary fields of each chain's new vertices
    for i, (ch, P, *src) in enumerate(chain_points):
        sources.append(np.asarray(src[0])[1:-1] if src else np.full(len(P) - 2, -1))
        P = np.asarray(P, dtype=np.float64)
        c = int(scene.edge_boundary[ch.edges[0]]) if on_curve else -1
        if c >= 0:        # a boundary chain: its new vertices on the curve
            P = P.copy()
            vp, P[1:-1] = boundary.chain_parameters(
                scene.boundaries[c], V0[list(ch.vertices)],
                scene.vertex_parameter[list(ch.vertices)], P[1:-1],
                keep=_positions(ch, sources[-1]))
            curve_vb.append(np.full(len(P) - 2, c))
            curve_vp.append(vp)
        else:
            curve_vb.append(np.full(len(P) - 2, -1))
            curve_vp.append(np.zeros(len(P) - 2))
        turning.append(np.asarray(chain_dofs[i], float).reshape(len(P) - 1, el.n_dofs)
                       if chain_dofs is not None
                       else el.chain_from_points(P, ch.closed))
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
    points = tuple(pt.carry(new_index) for pt in scene.point_terms)
    landmarks = {k: int(new_index[v]) for k, v in scene.landmarks.items()}
    parent_v = np.concatenate([spec] + sources).astype(np.int64)
    bfields = boundary.vertex_fields(scene, parent_v)
    if on_curve:
        bfields = dict(
            vertex_boundary=np.concatenate([scene.vertex_boundary[spec]] + curve_vb),
            vertex_parameter=np.concatenate([scene.vertex_parameter[spec]] + curve_vp))
    out = replace(scene, vertices=verts,
                  edges=np.concatenate(edge_blocks) if edge_blocks else np.zeros((0, 2), int),
                  fixed=fixed, vertex_constraints=vcons, bodies=bodies, point_terms=points,
                  terms=tuple(t.carry(new_index) for t in scene.terms),
                  landmarks=landmarks, vertex_attributes=carried_vertex_attributes(scene, parent_v),
                  **bfields, element=element,
                  edge_dofs=np.concatenate(turning) if turning else None,
                  **carried_edge_fields(scene, np.concatenate(parents) if parents
                                 else np.zeros(0, np.int64)))
    new_chains.sort(key=lambda ch: min(ch.edges))
    remember_chains(topology_key(out), tuple(new_chains))
    return out


def _positions(ch: Chain, source: np.ndarray) -> np.ndarray:
    """Per new interior point: its old vertex's position along the chain (``source`` holds
    old vertex indices, -1 for a new point), -1 for a new point."""
    where = {v: k for k, v in enumerate(ch.vertices)}
    return np.array([where.get(int(v), -1) if v >= 0 else -1 for v in source], dtype=np.int64)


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
    """Split chain edges at their middles, chain by chain (a rebuild: the solver's
    coarse-to-fine refinement; Surface Evolver's index-stable ``r`` is :func:`split_edges`, which
    puts the new vertices of plain edges at the same points). The element splits: a straight
    edge's new vertex goes on its local circle, an arc splits into two arcs of half its turning
    angle (the shape unchanged).

    ``counts=None`` splits every edge. Otherwise ``counts[i]`` is the new number of edges of chain
    ``i`` (in the order of :func:`chains`), between its current count and twice it; the longest
    edges are split first.
    """
    el = element_of(scene)
    out, dofs = [], []
    for i, ch in enumerate(chains(scene)):
        P = chain_coordinates(scene, ch)
        ne = len(ch.edges)
        target = 2 * ne if counts is None else int(counts[i])
        if not ne <= target <= 2 * ne:
            raise ValueError(f"chain {i}: cannot refine {ne} edges to {target}")
        which = np.zeros(ne, dtype=bool)
        L = np.linalg.norm(np.diff(P, axis=0), axis=1)
        which[np.argsort(-L, kind="stable")[: target - ne]] = True
        src = np.insert(np.asarray(ch.vertices), np.flatnonzero(which) + 1, -1)
        Q, d = el.chain_split(P, chain_dofs(scene, ch), which, ch.closed)
        out.append((ch, Q, src))
        dofs.append(d)
    return rebuild(scene, out, chain_dofs=dofs)


def resample(scene: Scene, counts: list[int], element: str | None = None) -> Scene:
    """Replace each chain by ``counts[i]`` edges equally spaced along it (coarsening), of the
    element ``element`` (default: the scene's; another converts the scene, e.g.
    :func:`to_arcs`). The chain's curve (its vertices for straight edges, its curved edges
    sampled otherwise) is cut into equal pieces; a curved element's edges pass through the
    curve's points halfway along them (the inscribed-angle theorem for arcs: exact on a
    circle)."""
    old = element_of(scene)
    new = old if element is None else element_for(scene.model, element)
    out, dofs = [], []
    for i, ch in enumerate(chains(scene)):
        P = chain_coordinates(scene, ch)
        D = old.chain_polyline(P, chain_dofs(scene, ch))
        Q, d = new.chain_resample(D, max(1, int(counts[i])), at_vertices=not old.n_dofs)
        out.append((ch, Q))
        dofs.append(d)
    return rebuild(scene, out, chain_dofs=dofs, element=new.name)


def with_element(scene: Scene, element: str, counts: list[int] | None = None) -> Scene:
    """The scene with edges of the element ``element`` (``"linear"``, ``"arc"``, see
    :func:`lisfem.model.elements.element_for`), ``counts[i]`` edges on chain ``i``: by default the
    scene itself if it already has that element, else its own counts (halved, at least one,
    when straight edges become arcs, which are twice as accurate per edge; doubled the other
    way). Each chain's curve is resampled (:func:`resample`)."""
    new = element_for(scene.model, element)
    old = element_of(scene)
    if new is old and counts is None:
        return scene
    if counts is None:
        ratio = 0.5 if (new.n_dofs and not old.n_dofs) else (2.0 if old.n_dofs and not
                                                             new.n_dofs else 1.0)
        counts = [max(1, int(len(ch.edges) * ratio)) for ch in chains(scene)]
    return resample(scene, counts, element=new.name)


def to_arcs(scene: Scene, counts: list[int] | None = None) -> Scene:
    """The scene with circular-arc edges (``element="arc"``), ``counts[i]`` arcs on chain ``i``
    (default: half its edges, at least one), each through two points of the polyline and the
    point halfway between them along it (its own vertices where a chain has twice as many
    edges). String model: :class:`lisfem.model.elements.StringArc`; axisymmetric model: the
    generating curve as arcs, :class:`lisfem.model.elements.AxisymmetricArc`."""
    if counts is None:
        counts = [max(1, len(ch.edges) // 2) for ch in chains(scene)]
    return resample(scene, counts, element="arc")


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
    never removed. The inverse of ``factor``-fold uniform refinement on a converged shape
    (curved elements: each new edge through the old curve's point halfway along it).
    """
    factor = int(factor)
    if factor < 1:
        raise ValueError(f"factor must be an integer >= 1, got {factor!r}")
    el = element_of(scene)
    out, dofs = [], []
    for ch in chains(scene):
        P = chain_coordinates(scene, ch)
        ne = len(P) - 1
        m = min(ne, max(int(min_edges), -(-ne // factor)))
        idx = np.unique(np.round(np.linspace(0, ne, m + 1)).astype(int))
        out.append((ch, P[idx], np.asarray(ch.vertices)[idx]))
        dofs.append(el.chain_coarsen(P, chain_dofs(scene, ch), idx))
    return rebuild(scene, out, chain_dofs=dofs)


def redistribute(scene: Scene, counts: list[int] | None = None) -> Scene:
    """Tangential redistribution: move the plain vertices of every chain to equal length
    spacing along the chain's curve (straight edges: the local-circle interpolation of the
    current vertices; arcs: the arcs themselves, each new arc through the old curve's point
    halfway along it).

    The shape changes by O(h^3) (not at all on circular arcs, up to round-off); special
    vertices do not move. ``counts`` optionally sets a new number of edges per chain (in the
    order of :func:`chains`): a resampling on the curve rather than on the chords
    (:func:`resample`).
    """
    el = element_of(scene)
    out, dofs = [], []
    for i, ch in enumerate(chains(scene)):
        P = chain_coordinates(scene, ch)
        m = None if counts is None else max(1, int(counts[i]))
        Q, d = el.chain_redistribute(P, chain_dofs(scene, ch), m, ch.closed)
        moved = (ch, Q)   # the same vertices, moved
        out.append(moved + (ch.vertices,) if m is None else moved)
        dofs.append(d)
    return rebuild(scene, out, chain_dofs=dofs)
