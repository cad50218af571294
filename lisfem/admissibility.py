"""Is a state physically admissible? Walls respected, no crossing edges, nothing through the axis.

A Newton/KKT residual says a state is stationary, not that it is a physical shape: a curve may
pass through a wall it must not cross, fold over itself, or (axisymmetric) reach a negative
radius, and the signed areas of such a state can still meet their targets (Surface Evolver
itself settles in such a "pocket" on the LIS droplet at large Neumann angles). The solver reports
a state as converged only when :func:`admissibility` finds nothing; the messages say what
crosses what, and where.
"""

from __future__ import annotations

import numpy as np

from lisfem.mesh import crossing_pairs
from lisfem.scene import Scene

_WALL_TOL = 1e-9    # relative to the scene's size: a vertex this far through a wall is "through"


def admissibility(scene: Scene, wall_values: np.ndarray | None = None, *,
                  max_messages: int = 3) -> list[str]:
    """Messages naming each inadmissible feature of ``scene`` (empty: admissible).

    Checked: every vertex on the allowed side of each wall it declares (signed value ``>= -1e-9``
    times the scene size; a straight edge between two allowed vertices cannot cross a flat
    wall such as a substrate), no two non-adjacent edges crossing or touching
    (:func:`lisfem.mesh.crossing_pairs`; an edge whose two vertices are fixed is a fixed
    boundary or a display edge, as in Surface Evolver's examples, and is left out), and, in the axisymmetric model, no vertex at a
    negative radius (an edge between non-negative radii cannot cross the axis).
    ``wall_values``: the signed wall values of the scene's (vertex, wall) pairs in the order of
    :class:`lisfem.assembly.Problem`, if already computed.
    """
    V = np.asarray(scene.vertices)
    out: list[str] = []
    if not len(V):
        return out
    size = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) or 1.0
    if any(lv.one_sided for lv in scene.constraints):
        from lisfem.assembly import Problem
        prob = Problem(scene)
        c = prob.wall_values(V, derivatives=False)[0] if wall_values is None else wall_values
        for i in np.flatnonzero(c < -_WALL_TOL * size)[:max_messages]:
            v = int(prob.wall_vertex[i])
            name = scene.constraints[prob.wall_constraint[i]].name
            out.append(f"vertex {v} at ({V[v, 0]:.6g}, {V[v, 1]:.6g}) is through wall "
                       f"{name!r} (signed value {c[i]:.3g})")
    if scene.n_edge_dofs:
        c = arc_wall_values(scene)
        for (e, w), val in list(c.items()):
            if val < -_WALL_TOL * size and len(out) < max_messages:
                out.append(f"arc edge {e} bulges through wall {scene.constraints[w].name!r} "
                           f"between its end points (signed value {val:.3g})")
    if scene.model == "axisymmetric":
        for v in np.flatnonzero(V[:, 0] < -_WALL_TOL * size)[:max_messages]:
            out.append(f"vertex {int(v)} at ({V[v, 0]:.6g}, {V[v, 1]:.6g}) is through the axis")
        if scene.n_edge_dofs:
            for e, val in arc_axis_values(scene).items():
                if val < -_WALL_TOL * size and len(out) < max_messages:
                    out.append(f"arc edge {e} bulges through the axis between its end points "
                               f"(smallest radius {val:.3g})")
    moving = np.flatnonzero(~np.all(scene.fixed[scene.edges], axis=1))
    if scene.n_edge_dofs and len(moving):     # arcs: crossings of their sampled polylines
        P, E, owner = arc_segments(scene, moving)
        sub = crossing_pairs(P, E)
        pairs = np.unique(np.sort(np.column_stack([owner[sub[:, 0]], owner[sub[:, 1]]]), axis=1),
                          axis=0) if len(sub) else np.zeros((0, 2), int)
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    else:
        pairs = (moving[crossing_pairs(V, scene.edges[moving])] if len(moving)
                 else np.zeros((0, 2), int))
    names = scene.interface_names
    for i, j in pairs[:max_messages]:
        a, b = scene.edges[i], scene.edges[j]
        where = 0.25 * (V[a[0]] + V[a[1]] + V[b[0]] + V[b[1]])

        def label(e):
            k = scene.edge_interface[e]
            return f"edge {int(e)}" + (f" ({names[k]})" if k < len(names) else "")

        out.append(f"{label(i)} crosses {label(j)} near ({where[0]:.6g}, {where[1]:.6g})")
    if len(pairs) > max_messages:
        out.append(f"{len(pairs)} crossing pairs of edges in all")
    return out


_SAMPLES = 16     # interior points per arc checked against walls and for crossings


def arc_segments(scene: Scene, which=None, per_edge: int = _SAMPLES):
    """The arc edges ``which`` (default all) as a polyline: ``(points, segments, owner)``, the
    segments of each arc sharing points with its neighbours (its end vertices are shared with
    the adjacent edges, so only true crossings are found); ``owner[k]`` is the edge of segment
    ``k``."""
    from lisfem.elements import arc_points

    which = np.arange(scene.n_edges) if which is None else np.asarray(which)
    V = np.asarray(scene.vertices)
    nv = len(V)
    E = scene.edges[which]
    t = np.linspace(0.0, 1.0, per_edge + 1)[1:-1]
    inner = arc_points(V[E[:, 0]], V[E[:, 1]], scene.edge_dofs[which, 0], t)   # (k, m, 2)
    k, m = inner.shape[:2]
    ids = nv + np.arange(k * m).reshape(k, m)
    chain = np.column_stack([E[:, 0], ids, E[:, 1]])                           # (k, m + 2)
    segs = np.stack([chain[:, :-1], chain[:, 1:]], axis=-1).reshape(-1, 2)
    owner = np.repeat(which, m + 1)
    return np.concatenate([V, inner.reshape(-1, 2)]), segs, owner


def arc_wall_values(scene: Scene) -> dict:
    """``{(edge, wall): smallest signed value s g}`` over the interior of every arc edge, for
    each wall (one-sided level set) declared by one of its end vertices: an arc may not bulge
    through a wall between its end points. Exact for walls along the coordinate axes (the
    substrate ``y = 0``): the arc's points with a horizontal or vertical tangent are checked,
    with ``_SAMPLES`` points spread along it."""
    from lisfem.integrals import _call

    out = {}
    V = np.asarray(scene.vertices)
    for e, (a, b) in enumerate(scene.edges):
        walls = set(scene.walls(int(a))) | set(scene.walls(int(b)))
        if not walls:
            continue
        P = _arc_check_points(V[a], V[b], float(scene.edge_dofs[e, 0]))
        for w in walls:
            lv = scene.constraints[w]
            out[(e, w)] = float(np.min(lv.side * _call(lv.formula, P[:, 0], P[:, 1])))
    return out


def arc_axis_values(scene: Scene) -> dict:
    """``{edge: smallest radius}`` over the interior of every arc edge of an axisymmetric scene
    (exact: the points with a vertical tangent are among those checked): an arc may not bulge
    through the axis ``r = 0`` between its end points."""
    V = np.asarray(scene.vertices)
    return {e: float(np.min(_arc_check_points(V[a], V[b], float(scene.edge_dofs[e, 0]))[:, 0]))
            for e, (a, b) in enumerate(scene.edges)}


def _arc_check_points(p0, p1, phi: float) -> np.ndarray:
    """Interior points of the arc ``p0 -> p1`` checked against walls and the axis: ``_SAMPLES``
    spread along it and those where its tangent is horizontal or vertical (the extremes in
    each coordinate)."""
    from lisfem.elements import arc_points

    t = list(np.linspace(0.0, 1.0, _SAMPLES + 1)[1:-1])
    if abs(phi) > 1e-12:        # where the tangent angle is a multiple of pi/2
        d = p1 - p0
        a0 = np.arctan2(d[1], d[0]) - 0.5 * phi
        lo, hi = sorted((a0, a0 + phi))
        for kk in range(int(np.floor(lo / (np.pi / 2))), int(np.ceil(hi / (np.pi / 2))) + 1):
            tt = (kk * np.pi / 2 - a0) / phi
            if 0.0 < tt < 1.0:
                t.append(tt)
    return arc_points(p0, p1, phi, t)[0]
