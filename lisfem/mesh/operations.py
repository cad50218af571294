"""Surface Evolver's index-stable mesh commands: ``r``, ``l``, ``t``, ``V``.

:func:`split_edges` (``r``), :func:`refine_long` (``l``), :func:`delete_short` (``t``),
:func:`average_vertices` (``V``). Old vertices and edges keep their indices where Surface
Evolver's do (splitting appends), a new vertex inherits the ``FIXED`` flag and the constraints of
the edge it splits (projected onto them: :func:`newton_onto`, :func:`project`). A new vertex of a
plain edge goes on the edge's local circle: the circle whose signed curvature is the mean of the
Menger curvatures of the vertex triples along the chain (:mod:`lisfem.mesh.topology`) that the edge
belongs to. Special vertices are never removed or moved.

Every operation returns a new :class:`~lisfem.model.scene.Scene`; point terms and landmarks are
remapped, per-vertex attributes (``vertex_attributes``) of new vertices are ``()``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.model.elements import element_of
from lisfem.model.local_circles import menger as _menger
from lisfem.model import boundary
from lisfem.mesh.topology import (carried_edge_fields, carried_vertex_attributes, chain_dofs,
                                  chain_coordinates, chains, incident_edges, special_vertices)
from lisfem.model.scene import Scene


def _value_and_grad(f, p):
    """``f(x, y)`` and its gradient at the point ``p`` (a datafile formula's own derivative, or
    JAX's)."""
    vg = getattr(f, "value_and_grad", None)
    if vg is not None:
        g, dg = vg(float(p[0]), float(p[1]))
        return float(g), np.asarray(dg, dtype=float)
    from lisfem.runtime.kernels import jax, jnp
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
    pairs = incident_edges(scene)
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
    el = element_of(scene)
    # the element splits: a straight edge's new vertex on its local circle; an arc at its
    # middle into two arcs of half its turning angle
    new, half_dofs = el.split_midpoints(
        V[a], V[b], scene.edge_dofs[sel],
        np.zeros(len(sel)) if el.exact_split else _local_curvatures(scene, sel, plain))
    size = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) or 1.0
    cons = scene.constraints
    for i, e in enumerate(sel.tolist()):
        ec = scene.edge_constraints[e]
        if not ec and not scene.edge_fixed[e]:
            continue
        on = [cons[c] for c in ec if not cons[c].one_sided]
        if (on or scene.edge_fixed[e]) and not el.exact_split:
            new[i] = 0.5 * (V[a[i]] + V[b[i]])
            if on:
                new[i] = project(new[i], on, size)
        crossed = [lv for lv in (cons[c] for c in ec) if lv.one_sided
                   and lv.side * _value_and_grad(lv.formula, new[i])[0] < 0]
        if crossed:
            new[i] = project(new[i], crossed + on, size)
    bfields = {}
    if scene.boundaries:      # an edge on a boundary: the new vertex at the mean parameter
        nb = scene.edge_boundary[sel]
        pm = np.where(nb >= 0, 0.5 * (scene.vertex_parameter[a] + scene.vertex_parameter[b]),
                      0.0)
        for c, curve in enumerate(scene.boundaries):
            on_c = np.flatnonzero(nb == c)
            if len(on_c):
                new[on_c] = curve.points(pm[on_c])
        bfields = dict(vertex_boundary=np.r_[scene.vertex_boundary, nb],
                       vertex_parameter=np.r_[scene.vertex_parameter, pm])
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
    dofs = np.array(scene.edge_dofs)
    dofs[sel] = half_dofs
    return replace(scene, vertices=np.r_[V, new], edges=edges, edge_dofs=np.r_[dofs, half_dofs],
                   **bfields,
                   fixed=np.r_[scene.fixed, scene.edge_fixed[sel]], vertex_constraints=vcons,
                   bodies=tuple(bodies), point_terms=tuple(points),
                   vertex_attributes=carried_vertex_attributes(scene, np.r_[np.arange(nv),
                                                                     np.full(k, -1)]),
                   **carried_edge_fields(scene, np.r_[np.arange(ne), sel]))


def refine_long(scene: Scene, max_length: float) -> Scene:
    """Split once every edge longer than ``max_length``: Surface Evolver's ``l``
    (:func:`split_edges` on those edges). Call it repeatedly to reach the bound everywhere
    (each call at most halves the longest edge)."""
    if not (np.isfinite(max_length) and max_length > 0):
        raise ValueError(f"max_length must be a positive number, got {max_length!r}")
    return split_edges(scene, _lengths(scene) > max_length)


def _lengths(scene: Scene) -> np.ndarray:
    """Each edge's curve length (the chord for straight edges, the arc's length for arcs)."""
    V, E = scene.vertices, scene.edges
    return element_of(scene).curve_lengths(V[E[:, 0]], V[E[:, 1]], scene.edge_dofs)


def _compact(scene: Scene, keep_v: np.ndarray, keep_e: np.ndarray, edges, dofs=None) -> Scene:
    """Drop the vertices and edges not kept and renumber everything that refers to them
    (``dofs``: the edges' dofs before dropping, default the scene's)."""
    vmap = -np.ones(scene.n_vertices, dtype=np.int64)
    vmap[keep_v] = np.arange(int(keep_v.sum()))
    emap = -np.ones(scene.n_edges, dtype=np.int64)
    emap[keep_e] = np.arange(int(keep_e.sum()))
    bodies = [b.carry(vmap, emap) for b in scene.bodies]     # (lisfem.model.terms.Term.carry)
    pts = tuple(pt.carry(vmap, emap) for pt in scene.point_terms)
    kv = np.flatnonzero(keep_v)
    return replace(scene, vertices=scene.vertices[kv],
                   edges=vmap[np.asarray(edges, dtype=np.int64)[keep_e]],
                   edge_dofs=np.asarray(scene.edge_dofs if dofs is None else dofs)[keep_e],
                   fixed=scene.fixed[kv],
                   vertex_constraints=tuple(scene.vertex_constraints[v] for v in kv.tolist()),
                   bodies=tuple(bodies), point_terms=pts,
                   terms=tuple(t.carry(vmap) for t in scene.terms),
                   landmarks={k: int(vmap[v]) for k, v in scene.landmarks.items()},
                   vertex_attributes=carried_vertex_attributes(scene, kv),
                   **boundary.vertex_fields(scene, kv),
                   **carried_edge_fields(scene, np.flatnonzero(keep_e)))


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
        order, first, eid = incident_edges(scene)
        used = np.zeros(scene.n_vertices, bool)
        keep_v = np.ones(scene.n_vertices, bool)
        keep_e = np.ones(scene.n_edges, bool)
        edges = np.array(E)
        dofs = np.array(scene.edge_dofs)
        el = element_of(scene)
        V = scene.vertices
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
                if el.n_dofs:   # the merged edge's curve: through the other edge's middle
                    mid = el.points(V[edges[other, 0]], V[edges[other, 1]], dofs[[other]],
                                    [0.5])[0, 0]
                    ends = [kept if v == gone else v for v in edges[other]]
                    dofs[other] = el.through(V[ends[0]], mid, V[ends[1]])[0]
                edges[other] = [kept if v == gone else v for v in edges[other]]
                keep_v[gone] = False
                keep_e[e] = False
                used[[a, b]] = True
                used[edges[other]] = True
                break
        if keep_e.all():
            break
        scene = _compact(scene, keep_v, keep_e, edges, dofs)
    return scene


def average_vertices(scene: Scene) -> Scene:
    """Surface Evolver's ``V`` in lisfem: tangential vertex averaging, chain by chain.

    Every plain vertex moves, simultaneously from the old positions, along its chain's curve:
    straight edges along the chord of its two neighbours to the projection of their midpoint
    (this keeps a 2D body's area exactly and the curve's shape to second order); arcs along the
    arcs to the point halfway in length between its neighbours, each new arc through the old
    curve's point halfway along it (a circle exactly). Surface Evolver's ``V`` also smooths
    normally. Indices are kept. In the axisymmetric model radii are kept ``>= 0``.
    """
    if not scene.n_vertices:
        return scene
    el = element_of(scene)
    new = np.array(scene.vertices)
    dofs = np.array(scene.edge_dofs)
    for ch in chains(scene):
        if len(ch.edges) < 2 or scene.edge_boundary[ch.edges[0]] >= 0:
            continue       # (a chain on a BOUNDARY curve: its vertices stay on the curve)
        P = chain_coordinates(scene, ch)
        Q, d = el.chain_average(P, chain_dofs(scene, ch), ch.closed)
        inner = list(ch.vertices[:-1] if ch.closed else ch.vertices[1:-1])
        new[inner] = Q[:-1][:len(inner)] if ch.closed else Q[1:-1]
        dofs[list(ch.edges)] = el.oriented(d, ch.orient)
    if scene.model == "axisymmetric":
        new[:, 0] = np.maximum(new[:, 0], 0.0)
    if not el.n_dofs:
        return scene.with_vertices(new)
    rows = np.zeros((scene.n_edges, 2))
    rows[:, :el.n_dofs] = dofs
    return scene.with_state(np.concatenate([new, rows]))
