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
    if scene.model == "axisymmetric":
        for v in np.flatnonzero(V[:, 0] < -_WALL_TOL * size)[:max_messages]:
            out.append(f"vertex {int(v)} at ({V[v, 0]:.6g}, {V[v, 1]:.6g}) is through the axis")
    moving = np.flatnonzero(~np.all(scene.fixed[scene.edges], axis=1))
    pairs = moving[crossing_pairs(V, scene.edges[moving])] if len(moving) else np.zeros((0, 2), int)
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
