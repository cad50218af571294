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

from lisfem.mesh.tangle import crossing_pairs
from lisfem.model.scene import Scene

#: relative to the scene's size: a vertex this far through a wall (or the axis) is "through"
WALL_TOL = 1e-9


def admissibility(scene: Scene, wall_values: np.ndarray | None = None, *,
                  max_messages: int = 3) -> list[str]:
    """Messages naming each inadmissible feature of ``scene`` (empty: admissible).

    Checked: every vertex on the allowed side of each wall it declares (signed value ``>= -1e-9``
    times the scene size; a straight edge between two allowed vertices cannot cross a flat wall
    such as a substrate), no two non-adjacent edges crossing or touching
    (:func:`lisfem.mesh.crossing_pairs`; an edge whose two vertices are fixed is a fixed boundary
    or a display edge, as in Surface Evolver's examples, and is left out), and, in the
    axisymmetric model, no vertex at a negative radius (an edge between non-negative radii cannot
    cross the axis).

    Parameters
    ----------
    scene : Scene
        The state to check.
    wall_values : array of float, optional
        The signed wall values of the scene's (vertex, wall) pairs in the order of
        :class:`lisfem.assembly.problem.Problem`, if already computed.
    max_messages : int, default 3
        At most this many messages per kind of feature.

    Returns
    -------
    list of str
        One message per inadmissible feature found.
    """
    V = np.asarray(scene.vertices)
    out: list[str] = []
    if not len(V):
        return out
    size = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) or 1.0
    if any(lv.one_sided for lv in scene.constraints):
        from lisfem.assembly.problem import Problem
        prob = Problem(scene)
        c = prob.wall_values(V, derivatives=False)[0] if wall_values is None else wall_values
        for i in np.flatnonzero(c < -WALL_TOL * size)[:max_messages]:
            v = int(prob.wall_vertex[i])
            name = scene.constraints[prob.wall_constraint[i]].name
            out.append(f"vertex {v} at ({V[v, 0]:.6g}, {V[v, 1]:.6g}) is through wall "
                       f"{name!r} (signed value {c[i]:.3g})")
    for (e, w), val in list(arc_wall_values(scene).items()):
        if val < -WALL_TOL * size and len(out) < max_messages:
            out.append(f"arc edge {e} bulges through wall {scene.constraints[w].name!r} "
                       f"between its end points (signed value {val:.3g})")
    if scene.model == "axisymmetric":
        for v in np.flatnonzero(V[:, 0] < -WALL_TOL * size)[:max_messages]:
            out.append(f"vertex {int(v)} at ({V[v, 0]:.6g}, {V[v, 1]:.6g}) is through the axis")
        for e, val in arc_axis_values(scene).items():
            if val < -WALL_TOL * size and len(out) < max_messages:
                out.append(f"arc edge {e} bulges through the axis between its end points "
                           f"(smallest radius {val:.3g})")
    moving = np.flatnonzero(~np.all(scene.fixed[scene.edges], axis=1))
    pairs = crossing_edges(scene, moving)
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


def crossing_edges(scene: Scene, which=None) -> np.ndarray:
    """Pairs ``(i, j)`` of the edges ``which`` (default all) that cross or touch, non-adjacent
    ones only (:func:`lisfem.mesh.crossing_pairs` on the element's segments: the edges
    themselves, or curved edges sampled along their curves)."""
    from lisfem.model.elements import element_of
    el = element_of(scene)
    which = np.arange(scene.n_edges) if which is None else np.asarray(which)
    if not len(which):
        return np.zeros((0, 2), int)
    P, E, owner = el.segments(scene.vertices, scene.edges, scene.edge_dofs, which)
    sub = crossing_pairs(P, E)
    if not el.samples:        # the segments are the edges
        return owner[sub] if len(sub) else np.zeros((0, 2), int)
    if not len(sub):
        return np.zeros((0, 2), int)
    pairs = np.unique(np.sort(owner[sub], axis=1), axis=0)
    return pairs[pairs[:, 0] != pairs[:, 1]]


def arc_segments(scene: Scene, which=None):
    """The edges ``which`` (default all) as straight segments for crossing tests: ``(points,
    segments, owner)`` (:meth:`lisfem.model.elements.Element.segments`; curved edges sampled)."""
    from lisfem.model.elements import element_of
    return element_of(scene).segments(scene.vertices, scene.edges, scene.edge_dofs, which)


def arc_wall_values(scene: Scene) -> dict:
    """``{(edge, wall): smallest signed value s g}`` over the interior of every curved edge, for
    each wall (one-sided level set) declared by one of its end vertices: an edge may not bulge
    through a wall between its end points (the element's
    :meth:`~lisfem.model.elements.Element.interior_points`; exact for walls along the coordinate
    axes such as the substrate ``y = 0``). Empty for straight edges."""
    from lisfem.model.elements import element_of
    from lisfem.model.terms import call_numpy

    el = element_of(scene)
    out = {}
    if not el.n_dofs:
        return out
    V = np.asarray(scene.vertices)
    for e, (a, b) in enumerate(scene.edges):
        walls = set(scene.walls(int(a))) | set(scene.walls(int(b)))
        if not walls:
            continue
        P = el.interior_points(V[a], V[b], scene.edge_dofs[e])
        if not len(P):
            continue
        for w in walls:
            lv = scene.constraints[w]
            out[(e, w)] = float(np.min(lv.side * call_numpy(lv.formula, P[:, 0], P[:, 1])))
    return out


def arc_axis_values(scene: Scene) -> dict:
    """``{edge: smallest radius}`` over the interior of every curved edge of an axisymmetric
    scene (the element's interior points; exact for arcs): an edge may not bulge through the
    axis ``r = 0`` between its end points. Empty for straight edges."""
    from lisfem.model.elements import element_of

    el = element_of(scene)
    if not el.n_dofs:
        return {}
    V = np.asarray(scene.vertices)
    out = {}
    for e, (a, b) in enumerate(scene.edges):
        P = el.interior_points(V[a], V[b], scene.edge_dofs[e])
        if len(P):
            out[e] = float(np.min(P[:, 0]))
    return out
