"""Meridian planes: a level set that holds each vertex of a surface of revolution at its
azimuth about the ``z`` axis, and the 1->4 refinement that keeps it.

A triangulated surface of revolution (a drop, a tube between plates) has tangential modes in
which vertices slide azimuthally: the discrete energy need not rise along them, and on a
cylinder it falls (a saddle: docs/surface-model.md, the drop between two plates) or collapses
facets at a contact line (the 3D LIS droplet). Holding every vertex in its meridian plane is a
discretisation of the symmetric problem whose levels converge: the constraint is one equality
row per vertex, exact (planes), so a linearised step stays on it.

Moved here from :mod:`lisfem.lis.droplet_surface` (which re-exports it) so that the core's
builders (:func:`lisfem.exact.surface_builders.plates_drop`, and about the ``y`` axis
:func:`~lisfem.exact.surface_builders.wedge_drop`) use the same constraint.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

#: the constraint's name (a surface carries at most one)
MERIDIANS = "meridians"


def meridian_constraint(n_next, axis: str = "z"):
    """The level set ``r sin(n_next phi / 2) = 0`` (``r``, ``phi`` the cylindrical radius and
    azimuth about the ``z`` axis, ``phi = atan2(y, x)``; ``axis="y"``: about the ``y`` axis,
    ``r = sqrt(x^2 + z^2)``, ``phi = atan2(z, x)``, the planes through the ``y`` axis at the
    polar angles ``2 pi k / n_next`` from ``+x`` towards ``+z``): the half planes at the
    azimuths ``2 pi k / n_next``,
    the azimuths of a mesh of ``n_next / 2`` vertices per ring and of its edges' midpoints.

    Every vertex (but one on the axis) carries it, so no vertex moves azimuthally; every edge
    carries it, and :func:`refine_meridians` puts each midpoint on its parent edge's mean
    azimuth by a rotation (Newton onto this level set from the chord's midpoint can reach
    another of its planes: :func:`mean_azimuth_midpoints`). ``n_next`` must be even: the zeros are then
    exactly those azimuths (``sin`` of half the angle, so no plane between them)."""
    from lisfem.model.surface import SurfaceConstraint
    n2 = 0.5 * int(n_next)
    if axis == "z":
        def formula(x, y, z, xp):
            return xp.sqrt(x * x + y * y) * xp.sin(n2 * xp.arctan2(y, x))
    elif axis == "y":
        def formula(x, y, z, xp):
            return xp.sqrt(x * x + z * z) * xp.sin(n2 * xp.arctan2(z, x))
    else:
        raise ValueError(f"meridian_constraint: axis must be 'z' or 'y', not {axis!r}")

    return SurfaceConstraint(MERIDIANS, formula)


def refine_meridians(surface):
    """:func:`lisfem.mesh.triangles.refine` of a surface held in meridian planes: the meridian
    constraint (named :data:`MERIDIANS`) first set to the refined mesh's azimuths (twice
    ``surface.metadata["meridian_azimuths"]``), each midpoint of an edge on it rotated onto its
    parent edge's mean azimuth (:func:`mean_azimuth_midpoints`), then projected onto its
    edge's other constraints; every vertex keeps its own azimuth (about
    ``metadata.get("meridian_axis", "z")``). Set as a surface's ``metadata["refine"]``, which
    :func:`lisfem.solver.surface_driver.minimize` and the accuracy loop use in place of
    ``refine``."""
    from lisfem.mesh.triangles import project_points, refine
    names = [c.name for c in surface.constraints]
    i = names.index(MERIDIANS)
    n = 2 * int(surface.metadata["meridian_azimuths"])
    axis = surface.metadata.get("meridian_axis", "z")
    cons = list(surface.constraints)
    cons[i] = meridian_constraint(2 * n, axis)
    meta = dict(surface.metadata, meridian_azimuths=n)
    s = replace(surface, constraints=tuple(cons), metadata=meta)
    out = refine(s, project=lambda point, cs: point)      # chord midpoints, placed below
    nv, ne = surface.n_vertices, len(surface.edges)
    if out.n_vertices != nv + ne:
        raise ValueError("refine_meridians: every edge must be split (no NO_REFINE edges)")
    y = mean_azimuth_midpoints(surface, np.asarray(out.vertices, float), i, 2 * n, axis)
    sets = [tuple(cs) for cs in surface.edge_constraints]
    rest = [k for k, cs in enumerate(sets) if any(c != i for c in cs)]
    if rest:
        y[nv + np.asarray(rest)] = project_points(
            replace(out, vertices=y), y[nv + np.asarray(rest)], [sets[k] for k in rest],
            [f"midpoint of edge {k}" for k in rest])
    return replace(out, vertices=y)


def mean_azimuth_midpoints(coarse, fine_vertices, i_mer, n_next, axis="z"):
    """The refined vertices (midpoint of coarse edge ``j`` at ``coarse.n_vertices + j``) with
    the midpoint of each edge on the meridian constraint ``i_mer`` rotated about the axis
    (radius and height kept) onto its parent edge's mean azimuth: the mean of its ends'
    azimuths, of the ends off the axis and held by a constraint (an end on the axis has none;
    an end held in its plane by another constraint, a floor or wall through the axis, counts; a
    free end, the apex of a tilted drop moved off the axis, has no plane and does not count).
    Newton onto
    ``r sin(n_next phi / 2)`` from the chord's midpoint can land on another plane: measured on
    the 3D LIS droplet at oil volume 0.1, cap diagonals' chord midpoints 2.9 deg off their mean
    azimuth at a planes' spacing of 7.5 deg went onto an end's azimuth, 0.12 away, and the
    refined level failed. ``ValueError`` if a mean azimuth is not one of the planes (an edge
    spanning more than one azimuthal step)."""
    a, b = (0, 1) if axis == "z" else (0, 2)
    e = np.asarray(coarse.edges)
    x = np.asarray(coarse.vertices, float)
    rad = np.hypot(x[:, a], x[:, b])
    on = rad > 1e-9 * max(float(rad.max(initial=0.0)), np.finfo(float).tiny)   # off the axis
    on &= np.array([len(cs) > 0 for cs in coarse.vertex_constraints], dtype=bool)  # in a plane
    az = np.arctan2(x[:, b], x[:, a])
    u = np.where(on[:, None], np.column_stack([np.cos(az), np.sin(az)]), 0.0)
    held = np.flatnonzero([i_mer in cs for cs in coarse.edge_constraints])
    w = u[e[held, 0]] + u[e[held, 1]]
    want = np.arctan2(w[:, 1], w[:, 0])
    step = 2.0 * np.pi / int(n_next)
    k = np.round(want / step)
    off = np.abs(want - k * step)
    if np.any(off > 1e-6 * step) or np.any(np.hypot(w[:, 0], w[:, 1]) < 0.5):
        j = int(held[np.argmax(off)])
        raise ValueError(f"refine_meridians: edge {j}'s ends are not on adjacent meridians "
                         f"(mean azimuth {np.degrees(want[np.argmax(off)]):.6f} deg, planes "
                         f"every {np.degrees(step):.6f} deg)")
    y = np.array(fine_vertices, dtype=np.float64)
    m = coarse.n_vertices + held
    r = np.hypot(y[m, a], y[m, b])
    y[m, a], y[m, b] = r * np.cos(k * step), r * np.sin(k * step)
    return y


__all__ = ["MERIDIANS", "meridian_constraint", "refine_meridians", "mean_azimuth_midpoints"]
