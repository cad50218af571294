"""Builders of the surface model (``model="surface"``) for the catalogue's ring problems.

- :func:`liquid_bridge`: an open tube between two coaxial rings of ``radius`` in the planes
  ``z = 0`` and ``z = separation``; at zero pressure (``volume=None``, no body) the catenoid
  (:func:`lisfem.exact.reference.catenoid_bridge`), at a prescribed ``volume`` the bridge of
  the axisymmetric :func:`lisfem.exact.catalogue.liquid_bridge`.
- :func:`corner_drop`: a drop on the floor ``z = 0`` against one or two one-sided walls
  (``x >= 0``, ``y >= 0``), 90 degrees on each plane: the quarter and eighth sphere of
  :func:`lisfem.exact.reference.corner_drop_exact`.
- :func:`pendant_drop`: a drop hanging below a ring of ``radius`` in the plane ``z = 0``, with
  gravity (``G = bond tension / radius^2``, density 1, Surface Evolver's ``z`` up).

The rings are pinned: their vertices and edges are fixed, and they carry the level set
``x^2 + y^2 - radius^2 = 0`` (constraint ``"ring"``), so that 1->4 refinement puts each new
ring vertex ON the circle (:func:`lisfem.mesh.triangles.refine` projects a midpoint onto its
edge's constraints, and a fixed edge's midpoint stays fixed); a fixed vertex has no level-set
row, so the constraint only places midpoints. The start is a crude generating line revolved
about the z axis (:func:`lisfem.mesh.start_shapes.surface_of_revolution`), ``n_azimuth``
vertices per ring; ``resolution`` is the number of 1->4 refinements :func:`lisfem.minimize`
makes (``metadata["refinements"]``).

Volumes use the default content field (``integral z dx dy``, docs/surface-model.md "Terms").
The plate at ``z = 0`` adds nothing to it, so a drop below that plane needs no closing facets.
The bridge's top plate at ``z = separation`` adds ``separation`` times the area of the ring's
polygon: it is closed by a fan of fixed, zero-tension facets (a lid holding content, no
energy), refined with the ring, so the body holds exactly the liquid between the planes at
every level, as the axisymmetric bridge's point term does.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from lisfem.model import validation
from lisfem.runtime import roundoff

RING = "ring"


def _check_positive(name, value, where):
    value = validation.number(name, value)
    if not (math.isfinite(value) and value > 0):
        raise validation.InputError(f"{where}: {name} = {value!r} must be positive and finite")
    return float(value)


def _check_count(name, value, minimum, where):
    if isinstance(value, bool) or int(value) != value or value < minimum:
        raise validation.InputError(f"{where}: {name} must be an integer >= {minimum}, not "
                                    f"{value!r}")
    return int(value)


def _ring_constraint(radius):
    from lisfem.model.surface import SurfaceConstraint
    r2 = float(radius) ** 2

    def formula(x, y, z, xp):
        return x * x + y * y - r2

    return SurfaceConstraint(RING, formula)


def _pin_rings(s, ring_vertices, radius):
    """The surface with ``ring_vertices`` fixed and on the ring constraint, and every edge
    joining two of them fixed and on it too (the rings' edges, and a lid's none other: a lid's
    spokes end at its centre)."""
    on = np.zeros(s.n_vertices, bool)
    on[np.asarray(ring_vertices, dtype=np.int64)] = True
    ring_edge = on[s.edges[:, 0]] & on[s.edges[:, 1]]
    fixed = np.asarray(s.fixed, bool) | on
    efixed = np.asarray(s.edge_fixed, bool) | ring_edge
    vcons = tuple((0,) if on[v] else () for v in range(s.n_vertices))
    econs = tuple((0,) if ring_edge[e] else () for e in range(s.n_edges))
    return replace(s, fixed=fixed, edge_fixed=efixed, constraints=(_ring_constraint(radius),),
                   vertex_constraints=vcons, edge_constraints=econs)


def liquid_bridge(*, volume: float, separation: float, radius: float = 1.0,
                  tension: float = 1.0, resolution: int | None = None, n_azimuth: int = 8):
    """The bridge between two rings as a triangulated surface (``liquid_bridge("surface",
    ...)``); the catenoid is the bridge at ``reference.catenoid_bridge(neck).volume``.

    Parameters
    ----------
    volume : float
        The liquid between the planes (> 0).
    separation : float
        Distance between the rings' planes ``z = 0`` and ``z = separation``.
    radius, tension : float
        The rings' radius; surface tension (energy per area).
    resolution : int, optional
        1->4 refinements of the coarse-to-fine solve (default 3: tubes of 32, 128, 512 and
        2,048 facets at ``n_azimuth = 8``, plus the lid's 8 .. 512).
    n_azimuth : int, default 8
        Vertices per ring of the start.

    Returns a Surface: the tube from the bottom ring through a middle ring of ``radius`` (a
    straight tube; the first solve pulls it to the volume) to the top ring, outward normals;
    the lid on its own copy of the top ring (fixed facets of tension 0: the tube meets the lid
    at more than 90 degrees, which the solver's fold check would take for a fold if they shared
    edges); one body ``"bridge"`` of tube and lid at target ``volume``; landmarks
    ``bottom``/``top`` (a vertex of each ring), ``metadata["kind"] = "liquid_bridge"``.
    """
    from lisfem.mesh.start_shapes import surface_of_revolution
    from lisfem.model.surface import Surface, SurfaceBody

    where = "liquid_bridge('surface')"
    volume = _check_positive("volume", volume, where)
    H = _check_positive("separation", separation, where)
    R = _check_positive("radius", radius, where)
    tension = _check_positive("tension", tension, where)
    k = _check_count("resolution", 3 if resolution is None else resolution, 0, where)
    n = _check_count("n_azimuth", n_azimuth, 3, where)
    tube = surface_of_revolution([R, R, R], [0.0, 0.5 * H, H], n)
    bottom, top = np.arange(n), np.arange(2 * n, 3 * n)
    c0 = tube.n_vertices
    v = np.vstack([tube.vertices, tube.vertices[top], [(0.0, 0.0, H)]])
    lid = [(c0 + j, c0 + (j + 1) % n, c0 + n) for j in range(n)]     # normal +z
    tri = np.vstack([tube.facet_vertices, lid])
    nt = tube.n_facets
    s = Surface.from_triangles(v, tri, landmarks=dict(bottom=0, top=int(top[0])))
    s = _pin_rings(s, np.concatenate([bottom, top, np.arange(c0, c0 + n)]), R)
    fixed = np.asarray(s.fixed, bool).copy()
    fixed[c0 + n] = True
    lid_facet = np.arange(s.n_facets) >= nt
    body = SurfaceBody("bridge", tuple(range(s.n_facets)), (1,) * s.n_facets, target=volume)
    return replace(
        s, vertices=roundoff.coordinates(s.vertices),     # LISFEM_PERTURB (off by default)
        fixed=fixed, edge_fixed=np.asarray(s.edge_fixed, bool) | (fixed[s.edges[:, 0]]
                                                                  & fixed[s.edges[:, 1]]),
        facet_fixed=lid_facet, facet_tension=np.where(lid_facet, 0.0, tension), bodies=(body,),
        metadata=dict(kind="liquid_bridge", model="surface", volume=volume, separation=H,
                      radius=R, tension=tension, refinements=k),
        parameters=dict(volume=volume, tension=tension))


def pendant_drop(*, bond: float = 1.0, volume: float = 1.0, radius: float = 1.0,
                 tension: float = 1.0, resolution: int | None = None, n_azimuth: int = 8):
    """A drop hanging below a ring of ``radius`` in the plane ``z = 0`` as a triangulated
    surface (``pendant_drop("surface", ...)``), density 1, gravity ``G = bond tension /
    radius^2`` (Surface Evolver's: the energy ``G integral z dV``, ``z`` up).

    The start is the spherical cap through the ring holding ``volume`` (the axisymmetric
    builder's guess), revolved with ``n_azimuth`` vertices per ring: the apex on the axis, two
    rings between it and the pinned ring. ``resolution`` is the number of 1->4 refinements
    (default 3). The plate ``z = 0`` adds nothing to the volume or the gravity energy, so the
    body is the drop's facets alone. Returns a Surface with one body ``"drop"``, landmarks
    ``apex`` and ``contact``.
    """
    from lisfem.mesh.start_shapes import surface_of_revolution
    from lisfem.model.surface import SurfaceBody

    where = "pendant_drop('surface')"
    volume = _check_positive("volume", volume, where)
    R = _check_positive("radius", radius, where)
    tension = _check_positive("tension", tension, where)
    bond = validation.number("bond", bond)
    if not (math.isfinite(bond) and bond >= 0):
        raise validation.InputError(f"{where}: bond = {bond!r}: the Bond number must be >= 0")
    k = _check_count("resolution", 3 if resolution is None else resolution, 0, where)
    n = _check_count("n_azimuth", n_azimuth, 3, where)
    # the cap through the ring holding volume: pi h (3 R^2 + h^2) / 6 = volume (Cardano)
    q, w = 3.0 * volume / np.pi, math.hypot(3.0 * volume / np.pi, R ** 3)
    h = float(np.cbrt(q + w) + np.cbrt(q - w))
    rho = (R * R + h * h) / (2 * h)
    centre = -h + rho
    ang = np.linspace(-np.pi / 2, np.arctan2(-centre, R), 4)
    r, z = rho * np.cos(ang), centre + rho * np.sin(ang)
    r[0], r[-1], z[-1] = 0.0, R, 0.0
    s = surface_of_revolution(r, z, n)
    ring = np.arange(s.n_vertices - n, s.n_vertices)
    s = _pin_rings(s, ring, R)
    body = SurfaceBody("drop", tuple(range(s.n_facets)), (1,) * s.n_facets, target=volume,
                       density=1.0)
    return replace(
        s, vertices=roundoff.coordinates(s.vertices), facet_tension=float(tension),
        bodies=(body,), gravity=bond * tension / R ** 2,
        landmarks=dict(apex=int(s.landmarks["axis_start"]), contact=int(ring[0])),
        metadata=dict(kind="pendant_drop", model="surface", volume=volume, bond=bond,
                      radius=R, tension=tension, refinements=k),
        parameters=dict(volume=volume, tension=tension))


def corner_drop(volume: float = 1.0, walls: int = 1, tension: float = 1.0,
                resolution: int = 3):
    """A drop of ``volume`` on the floor ``z = 0`` (an equality level set, 90 degrees, no
    energy) against ``walls`` one-sided walls, ``x >= 0`` (1) and also ``y >= 0`` (2), that it
    wets at 90 degrees; exact: :func:`lisfem.exact.reference.corner_drop_exact` (the quarter
    and the eighth sphere).

    The start is :func:`lisfem.mesh.start_shapes.open_box` of volume ``volume``: the cube
    without its bottom face and without its faces on the walls (16 facets for one wall, 12 for
    two), the walls on every vertex and edge (Surface Evolver's GLOBAL). Its contact lines on
    the walls start on them and are held there; every other vertex is free to leave the walls
    and held only if a step would carry it through. ``resolution``: the 1->4 refinements of
    :func:`lisfem.minimize` (``metadata["refinements"]``, default 3).
    """
    from lisfem.mesh.start_shapes import open_box
    where = "corner_drop('surface')"
    volume = _check_positive("volume", volume, where)
    tension = _check_positive("tension", tension, where)
    resolution = _check_count("resolution", resolution, 0, where)
    if walls not in (1, 2):
        raise validation.InputError(f"{where}: walls must be 1 or 2, not {walls!r}")
    side = volume ** (1.0 / 3.0)
    s = open_box(side, walls=("left", "front")[:walls], target=volume)
    s = replace(s, facet_tension=np.full(s.n_facets, tension))
    return replace(s, metadata=dict(kind="corner_drop", model="surface", volume=volume,
                                    walls=walls, tension=tension, refinements=resolution))
