"""Measures of the catalogue's drops on triangulated surfaces (``model="surface"``), the
surface counterpart of :mod:`lisfem.exact.measure` (which dispatches here for a
:class:`~lisfem.model.surface.Surface`).

A sessile drop (``sessile_drop("surface")``, on the plane ``z = 0``, ``z`` up):

- ``apex_height``: the height of the vertex at the landmark ``apex`` (the top face's centre of
  mound.fe's cube, on the mesh's four-fold symmetry axis, so it stays the top of the drop);
- ``contact_radius``: the wetted radius ``sqrt(A_wet / pi)``, ``A_wet`` the area of the
  polygon of the contact edges (the edges on the constraint ``"z = 0"``), by the shoelace
  formula;
- ``enclosed_volume`` and ``surface_area``: the body's volume and the facets' total area;
- ``theta_contact``: the mean contact angle (radians, through the liquid) from the discrete
  force balance at the contact vertices (:mod:`lisfem.exact.surface_contact_angle`: second
  order in ``h``, as the others); ``theta_contact_spread``: its max - min over the contact
  vertices (0 on the exact cap; first order: set by the mesh's irregular vertices, so its bar
  is the estimator's outside the asymptotic range). The facet angle
  (:func:`contact_angles`) converges at first order only.

The other kinds on a surface (``free_bubble``, ``pendant_drop``, ``liquid_bridge``) have
``enclosed_volume`` and ``surface_area`` here; their shape measures are None (not yet).

Every one but the spread is a vertex position, a sum over facets/edges or a mean of the
discrete minimum's forces, so its error is O(h^2) like the energy's and the accuracy loop
extrapolates it the same way.
"""

from __future__ import annotations

import math

import numpy as np


def contact_edges(surface, name: str = "z = 0") -> np.ndarray:
    """Indices of the edges that carry the constraint ``name`` (the contact line)."""
    names = [c.name for c in surface.constraints]
    if name not in names:
        raise ValueError(f"the surface has no constraint {name!r} (constraints: "
                         f"{', '.join(map(repr, names)) or 'none'}): no contact line to measure")
    k = names.index(name)
    return np.array([i for i, cs in enumerate(surface.edge_constraints) if k in cs], dtype=int)


def wetted_area(surface, name: str = "z = 0") -> float:
    """The area enclosed by the contact edges in the plane ``x, y`` (shoelace over the edges,
    each in its own direction; the absolute value, so either orientation of the loop)."""
    e = contact_edges(surface, name)
    if not len(e):
        raise ValueError(f"no edge carries the constraint {name!r}: no contact line to measure")
    V = np.asarray(surface.vertices)
    t, h = V[surface.edges[e, 0]], V[surface.edges[e, 1]]
    return abs(0.5 * float(np.sum(t[:, 0] * h[:, 1] - h[:, 0] * t[:, 1])))


def interface_area(surface) -> float:
    """The total area of the facets that carry a tension (a lid of tension 0, the bridge's, is
    not interface)."""
    t = np.broadcast_to(np.asarray(surface.facet_tension, dtype=float), (surface.n_facets,))
    return float(np.sum(surface.facet_areas()[t != 0.0]))


def enclosed_volume(surface) -> float:
    """The first body's volume (absolute value)."""
    from lisfem.model.surface_integrals import body_volumes
    return abs(float(body_volumes(surface)[0]))


def surface_common(solution) -> dict:
    """``enclosed_volume`` and ``surface_area`` of any catalogue surface (the measures the
    other kinds have on a surface; their shape measures are not measured there yet)."""
    return dict(enclosed_volume=enclosed_volume(solution.scene),
                surface_area=interface_area(solution.scene))


def surface_sessile(solution) -> dict:
    """The sessile drop's measures on a surface (module docstring): ``apex_height``,
    ``contact_radius``, ``theta_contact``, ``theta_contact_spread``, ``enclosed_volume``,
    ``surface_area``. ``solution``: a converged solve (``scene``: a Surface with the landmark
    ``apex``; ``pressures``: the multipliers the contact angle's force balance needs). Raises
    ValueError without the landmark or the contact constraint."""
    from lisfem.exact.surface_contact_angle import contact_angle_measures
    s = solution.scene
    if "apex" not in s.landmarks:
        raise ValueError("the surface has no landmark 'apex': not a sessile_drop('surface') "
                         "scene")
    V = np.asarray(s.vertices)
    ang = contact_angle_measures(solution, "z = 0")
    return dict(apex_height=float(V[int(s.landmarks["apex"]), 2]),
                contact_radius=math.sqrt(wetted_area(s) / math.pi),
                theta_contact=ang["theta_contact"],
                theta_contact_spread=ang["theta_contact_spread"], **surface_common(solution))


def contact_angles(surface, name: str) -> tuple:
    """The contact angle along the contact line on the constraint ``name`` (a plane or a wall):
    ``(theta, length)`` per edge that carries it and bounds one facet, ``theta`` (radians,
    through the liquid) from ``cos(theta) = n . m``, ``n`` the facet's unit normal out of the
    first body (its sign there), ``m`` the constraint's unit gradient at the edge's midpoint
    turned into the liquid (towards the facet's third vertex). It is the angle of the facet
    next to the line, so it converges to the drop's angle at first order in ``h`` only (the
    facet's normal is the surface's at a third of its height); Young's law holds where the
    mean of ``theta`` tends to the Young angle under refinement."""
    from lisfem.assembly.problem import kernel_size
    from lisfem.assembly.surface_problem import level_set_kernel
    e = contact_edges(surface, name)
    fe = np.asarray(surface.facet_edges)
    count = np.bincount(fe.ravel(), minlength=surface.n_edges)
    e = e[count[e] == 1]
    if not len(e):
        raise ValueError(f"no border edge carries the constraint {name!r}: no contact line")
    con = [c for c in surface.constraints if c.name == name][0]
    sign = np.zeros(surface.n_facets)
    if surface.bodies:
        b = surface.bodies[0]
        sign[list(b.facets)] = b.signs
    else:
        sign[:] = 1.0
    V = np.asarray(surface.vertices)
    fv = np.asarray(surface.facet_vertices)
    facet = np.array([int(np.flatnonzero((fe == k).any(axis=1))[0]) for k in e])
    mid = 0.5 * (V[surface.edges[e, 0]] + V[surface.edges[e, 1]])
    pts = np.empty((kernel_size(len(e)), 3))
    pts[:] = mid[0]
    pts[:len(e)] = mid
    m = np.asarray(level_set_kernel(con.formula)(pts)[1])[:len(e)]
    m = m / np.linalg.norm(m, axis=1, keepdims=True)
    p = V[fv[facet]]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]) * sign[facet, None]
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    third = p.sum(axis=1) - V[surface.edges[e, 0]] - V[surface.edges[e, 1]]
    m = m * np.where(np.einsum("ki,ki->k", third - mid, m) < 0, -1.0, 1.0)[:, None]
    theta = np.arccos(np.clip(np.einsum("ki,ki->k", n, m), -1.0, 1.0))
    length = np.linalg.norm(V[surface.edges[e, 1]] - V[surface.edges[e, 0]], axis=1)
    return theta, length


def mean_contact_angle(surface, name: str) -> float:
    """The length-weighted mean of :func:`contact_angles` (radians)."""
    theta, length = contact_angles(surface, name)
    return float(np.dot(theta, length) / length.sum())


__all__ = ["contact_edges", "wetted_area", "interface_area", "enclosed_volume",
           "surface_common", "surface_sessile", "contact_angles", "mean_contact_angle"]
