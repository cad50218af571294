"""A sessile drop on a plate tilted by ``alpha`` with its centroid along the slope held (issue
34, item 4), as a triangulated surface, and its contact angles measured on the contact line.

Equivalent frame: the plate is ``z = 0`` and gravity is tilted, ``g = -G (sin alpha, 0,
cos alpha)`` (downhill is ``-x``). The energy gains ``density G cos(alpha) integral z dV``
(the surface's ``gravity``) and ``density G sin(alpha) integral x dV``
(:class:`~lisfem.model.surface_centroid.SurfacePotential` ``"slope"``), and
:class:`~lisfem.model.surface_centroid.SurfaceCentroid` ``"centroid_x"`` holds the centroid's
``x`` where it was.

Exact (identities of the KKT system, on every mesh): a translation along ``x`` keeps the area,
the wetting energy, the volume and ``integral z dV`` and moves the centroid by itself, so the
multiplier is the drop's weight along the slope, ``f = density G V sin(alpha)``. More: the
row's reaction ``f grad(M / V)`` is ``f / V grad M`` plus a pressure shift, so it cancels the
slope's potential exactly and the held drop's shape is that of the same drop on a level plate
under gravity ``G cos(alpha)``; its pressure is that one's plus ``density G sin(alpha) c``
(``c`` the held centroid). The uphill and downhill contact angles are therefore equal: a held
centroid is not contact-line pinning (hysteresis), which is what makes a real drop on an
incline asymmetric.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.model.surface_centroid import SurfaceCentroid, SurfacePotential

__all__ = ["tilted_drop", "contact_angles"]


def tilted_drop(drop, *, alpha: float, gravity: float, density: float = 1.0,
                centroid: float | None = None):
    """``drop`` (a Surface of one body on the plane ``z = 0``, e.g. a converged
    ``sessile_drop("surface")``) on the plate tilted by ``alpha`` (radians, ``|alpha| < pi/2``)
    under gravity ``gravity`` (Surface Evolver's G) with the body's ``density``; the centroid's
    ``x`` held at ``centroid`` (default: where it is). The start is ``drop``'s mesh; its
    continuation stages are dropped (the mesh is taken as converged)."""
    if len(drop.bodies) != 1:
        raise ValueError(f"tilted_drop: needs a surface of one body, got {len(drop.bodies)}")
    if not (np.isfinite(alpha) and abs(alpha) < np.pi / 2):
        raise ValueError(f"tilted_drop: alpha = {alpha!r} must be a finite angle in "
                         "(-pi/2, pi/2) radians")
    for name, v in (("gravity", gravity), ("density", density)):
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"tilted_drop: {name} = {v!r} must be finite and >= 0")
    b = drop.bodies[0]
    c = SurfaceCentroid("centroid_x", b.name, "x", 0.0).value(drop) if centroid is None \
        else float(centroid)
    return replace(drop, gravity=float(gravity * np.cos(alpha)),
                   bodies=(replace(b, density=float(density)),),
                   terms=(SurfaceCentroid("centroid_x", b.name, "x", c),
                          SurfacePotential("slope", b.name, "x",
                                           float(density * gravity * np.sin(alpha)))),
                   metadata=dict(drop.metadata, continuation=(), alpha=float(alpha),
                                 tilt_gravity=float(gravity)),
                   parameters=dict(drop.parameters, alpha=float(alpha)))


def contact_angles(surface, constraint: int = 0) -> dict:
    """The contact angles (radians, through the liquid) along the contact line on the plane
    ``constraint`` (``z = 0``): per contact edge the angle between the plane and its facet,
    ``arccos(n_z)`` with ``n`` the facet's unit normal out of the body. A flat facet's angle is
    the surface's angle averaged over the facet's height: first order in the mesh size.

    Returns ``angles`` (per contact edge), ``x`` and ``y`` (edge midpoints), ``uphill``
    (largest ``x``), ``downhill`` (smallest ``x``), ``mean`` and ``spread`` (max - min)."""
    ec = surface.edge_constraints
    edges = [e for e, cs in enumerate(ec) if constraint in cs]
    if not edges:
        raise ValueError(f"contact_angles: no edge lies on constraint {constraint}")
    b = surface.bodies[0]
    sign = dict(zip(b.facets, b.signs))
    fe = np.asarray(surface.facet_edges)
    fv = np.asarray(surface.facet_vertices)
    V = np.asarray(surface.vertices)
    ang, mx, my = [], [], []
    for e in edges:
        fs = [f for f in np.flatnonzero(np.any(fe == e, axis=1)) if int(f) in sign]
        if len(fs) != 1:
            raise ValueError(f"contact_angles: contact edge {e} borders {len(fs)} facets of "
                             f"body {b.name!r}, not 1")
        f = int(fs[0])
        p = V[fv[f]]
        n = np.cross(p[1] - p[0], p[2] - p[0]) * sign[f]
        ang.append(float(np.arccos(np.clip(n[2] / np.linalg.norm(n), -1.0, 1.0))))
        a, c = V[np.asarray(surface.edges)[e]]
        mx.append(0.5 * (a[0] + c[0]))
        my.append(0.5 * (a[1] + c[1]))
    ang, mx, my = np.array(ang), np.array(mx), np.array(my)
    return dict(angles=ang, x=mx, y=my, uphill=float(ang[np.argmax(mx)]),
                downhill=float(ang[np.argmin(mx)]), mean=float(ang.mean()),
                spread=float(ang.max() - ang.min()))
