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
    carries it, so :func:`~lisfem.mesh.triangles.refine` projects each midpoint onto the nearest
    such plane, its parent edge's mean azimuth (a chord's midpoint lies within ``pi / n_next``
    of it unless its ends' radii differ threefold). ``n_next`` must be even: the zeros are then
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
    ``surface.metadata["meridian_azimuths"]``), so each midpoint goes onto its parent edge's
    mean azimuth and every vertex keeps its own (:func:`meridian_constraint`, about
    ``metadata.get("meridian_axis", "z")``). Set as a
    surface's ``metadata["refine"]``, which :func:`lisfem.solver.surface_driver.minimize` and
    the accuracy loop use in place of ``refine``."""
    from lisfem.mesh.triangles import refine
    names = [c.name for c in surface.constraints]
    i = names.index(MERIDIANS)
    n = 2 * int(surface.metadata["meridian_azimuths"])
    cons = list(surface.constraints)
    cons[i] = meridian_constraint(2 * n, surface.metadata.get("meridian_axis", "z"))
    meta = dict(surface.metadata, meridian_azimuths=n)
    return refine(replace(surface, constraints=tuple(cons), metadata=meta))


__all__ = ["MERIDIANS", "meridian_constraint", "refine_meridians"]
