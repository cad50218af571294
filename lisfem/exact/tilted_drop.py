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

The contact angles: :func:`pinned_angles` (the discrete force balance at the contact vertices,
:mod:`lisfem.exact.surface_contact_angle`: second order, a measure for the accuracy loop's
error bars) and :func:`contact_angles` (each contact edge's facet angle: first order).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.model.surface import SurfaceBoundary
from lisfem.model.surface_centroid import SurfaceCentroid, SurfacePotential

__all__ = ["tilted_drop", "pinned_tilted_drop", "contact_angles", "pinned_angles"]


def tilted_drop(drop, *, alpha: float, gravity: float, density: float = 1.0,
                centroid: float | None = None):
    """``drop`` (a Surface of one body on the plane ``z = 0``, e.g. a converged
    ``sessile_drop("surface")``) on the plate tilted by ``alpha`` (radians, ``|alpha| < pi/2``)
    under gravity ``gravity`` (Surface Evolver's G) with the body's ``density``; the centroid's
    ``x`` held at ``centroid`` (default: where it is). The start is ``drop``'s mesh; its
    continuation stages are dropped (the mesh is taken as converged)."""
    _check_tilt(alpha, gravity, density, len(drop.bodies))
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


def _circle(centre, radius):
    cx, cy, R = float(centre[0]), float(centre[1]), float(radius)

    def curve(p):
        return ((cx + R * np.cos(p), cy + R * np.sin(p), 0.0),
                (-R * np.sin(p), R * np.cos(p), 0.0))
    return curve


def pinned_tilted_drop(drop, *, alpha: float, gravity: float, density: float = 1.0,
                       constraint: int = 0):
    """``drop`` (a converged Surface of one body on the plane ``constraint``, ``z = 0``: a drop
    that settled on the level plate) with its contact line pinned, on the plate tilted by
    ``alpha`` (the frame of :func:`tilted_drop`): full contact-angle hysteresis. The contact
    vertices go onto the circle (``z = 0``) about their mean position with their mean radius
    (a parametric boundary, ``SurfaceBoundary`` ``"contact"``: refinement puts the new contact
    vertices on it) and are fixed, the contact edges too; no centroid row (the pins hold the
    drop); the potential ``"slope"`` and gravity ``G cos(alpha)`` as :func:`tilted_drop`. The
    drop's own weight along the slope deforms it: the downhill angle grows, the uphill one
    shrinks."""
    _check_tilt(alpha, gravity, density, len(drop.bodies))
    ec = drop.edge_constraints
    vc = drop.vertex_constraints
    on_e = np.array([constraint in cs for cs in ec], bool)
    on_v = np.array([constraint in cs for cs in vc], bool)
    if not on_e.any():
        raise ValueError(f"pinned_tilted_drop: no edge lies on constraint {constraint}")
    V = np.array(drop.vertices, dtype=float)
    c = V[on_v, :2].mean(axis=0)
    d = V[on_v, :2] - c
    R = float(np.hypot(d[:, 0], d[:, 1]).mean())
    p = np.full(len(V), np.nan)
    p[on_v] = np.arctan2(d[:, 1], d[:, 0])
    V[on_v, 0] = c[0] + R * np.cos(p[on_v])
    V[on_v, 1] = c[1] + R * np.sin(p[on_v])
    V[on_v, 2] = 0.0
    vb = np.where(on_v, 0, -1)
    eb = np.where(on_e, 0, -1)
    b = drop.bodies[0]
    return replace(drop, vertices=V, fixed=np.asarray(drop.fixed, bool) | on_v,
                   edge_fixed=np.asarray(drop.edge_fixed, bool) | on_e,
                   boundaries=(SurfaceBoundary("contact", _circle(c, R)),),
                   vertex_boundary=vb, vertex_parameter=p, edge_boundary=eb,
                   gravity=float(gravity * np.cos(alpha)),
                   bodies=(replace(b, density=float(density)),),
                   terms=(SurfacePotential("slope", b.name, "x",
                                           float(density * gravity * np.sin(alpha))),),
                   metadata=dict(drop.metadata, continuation=(), alpha=float(alpha),
                                 tilt_gravity=float(gravity), pinned_radius=R),
                   parameters=dict(drop.parameters, alpha=float(alpha)))


def _check_tilt(alpha, gravity, density, n_bodies):
    if n_bodies != 1:
        raise ValueError(f"tilted_drop: needs a surface of one body, got {n_bodies}")
    if not (np.isfinite(alpha) and abs(alpha) < np.pi / 2):
        raise ValueError(f"tilted_drop: alpha = {alpha!r} must be a finite angle in "
                         "(-pi/2, pi/2) radians")
    for name, v in (("gravity", gravity), ("density", density)):
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"tilted_drop: {name} = {v!r} must be finite and >= 0")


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


def pinned_angles(solution, constraint: int = 0) -> dict:
    """The contact angles (radians, through the liquid) of a converged solve on the plane
    ``constraint`` (``z = 0``) from the discrete force balance at the contact vertices
    (:func:`lisfem.exact.surface_contact_angle.contact_angle_measures`): ``theta_uphill`` and
    ``theta_downhill`` (at the contact vertex of largest / smallest ``x``, on the coarsest
    mesh's vertices, so the same point on every level), ``theta_contact`` (the mean over the
    line) and ``theta_contact_spread``. Every float field is a measure
    ``solve_with_error(..., measure=pinned_angles)`` estimates (the spread first order only)."""
    from lisfem.exact.surface_contact_angle import contact_angle_measures
    return contact_angle_measures(solution, constraint)
