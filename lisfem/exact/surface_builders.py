"""Builders of the surface model (``model="surface"``) for the catalogue's ring problems.

- :func:`liquid_bridge`: an open tube between two coaxial rings of ``radius`` in the planes
  ``z = 0`` and ``z = separation``; at zero pressure (``volume=None``, no body) the catenoid
  (:func:`lisfem.exact.reference.catenoid_bridge`), at a prescribed ``volume`` the bridge of
  the axisymmetric :func:`lisfem.exact.catalogue.liquid_bridge`.
- :func:`corner_drop`: a drop on the floor ``z = 0`` against one or two one-sided walls
  (``x >= 0``, ``y >= 0``), 90 degrees on each plane: the quarter and eighth sphere of
  :func:`lisfem.exact.reference.corner_drop_exact`.
- :func:`plates_drop`: a drop pressed between the parallel plates ``z = 0`` and ``z = gap``,
  wetting both at one Young angle (an open tube, its rims on the plates, its vertices held in
  their meridian planes): the bridge of :func:`lisfem.exact.reference.plates_drop_exact` (the
  cylinder at 90 degrees).
- :func:`wedge_drop`: a drop in a wedge of planes it wets at 90 degrees, meshed as a lune
  about the corner line with its vertices in planes through that line: the sphere's sector of
  :func:`lisfem.exact.reference.wedge_drop_exact`.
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
#: the largest step (degrees) of corner_drop's continuation in its angles (the catalogue's
#: DROP_ANGLE_STEP_DEG for sessile_drop('surface'))
ANGLE_STEP_DEG = 15.0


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
        parameters=dict(volume=volume, tension=tension, bond=bond),
        laws=_pendant_laws(R))


def _pendant_laws(R: float) -> dict:
    """``pendant_drop("surface")``'s laws (:mod:`lisfem.model.surface_parameters`): the
    tension, the drop's target volume and the gravity constant ``bond tension / R^2``."""
    return {"tension/surface": lambda p, xp: 1.0 * p["tension"],
            "target/drop": lambda p, xp: 1.0 * p["volume"],
            "gravity": lambda p, xp: p["bond"] * p["tension"] / R ** 2}


def corner_drop(volume: float = 1.0, walls: int = 1, tension: float = 1.0,
                resolution: int = 3, theta_floor: float = math.pi / 2,
                theta_wall: float = math.pi / 2, wedge: float = math.pi / 2):
    """A drop of ``volume`` on the floor ``z = 0`` (an equality level set) against ``walls``
    one-sided walls, ``x >= 0`` (1) and also ``y >= 0`` (2), wetting the floor at the Young angle
    ``theta_floor`` and each wall at ``theta_wall`` (radians, through the liquid; default 90
    degrees, no contact energy). Exact answers: :func:`lisfem.exact.reference.corner_drop_exact`
    (90 degrees everywhere: the quarter and eighth sphere), :func:`~lisfem.exact.reference.
    wall_cap_exact` (the floor at any angle, the walls at 90 degrees; or one wall at any angle
    and the floor at 90, the same problem turned about the corner line) and
    :func:`~lisfem.exact.reference.wedge_drop_exact` (``wedge`` != 90 degrees).

    ``wedge`` (one wall only): the dihedral angle between the floor and the wall, which is the
    plane ``sin(wedge) x - cos(wedge) z = 0`` through the ``y`` axis (the liquid on the side
    ``>= 0``); at any angle but 90 degrees the wall is not vertical, so it bounds part of the
    volume's ``integral z dx dy``: the wall carries the CONTENT integrand ``c = (y z, 0, 0)``
    along its edges (Stokes: around the wetted part of the wall, run as the facets run their
    edges, it is that part's ``integral z n_z dA``, ``n`` out of the liquid; it vanishes on the
    floor and on the corner line, so the floor's contact edges, which carry the GLOBAL wall too,
    add nothing).

    The start is :func:`lisfem.mesh.start_shapes.open_box` of volume ``volume`` (the cube
    without its bottom face and its faces on the walls: 16 facets for one wall, 12 for two;
    mapped onto the wedge by scaling the polar angle about the ``y`` axis by ``wedge / 90
    deg``; a shear ``x -> x + z cot(wedge)`` folded the 60 degree wedge's coarsest level,
    measured), the walls on every vertex and edge (Surface Evolver's GLOBAL); away from 90
    degrees everywhere its contact edges are halved first (mound.fe's ``re``: 22 or 17
    facets). Contact energies are Surface Evolver's
    edge integrals ``integral w . dl`` along the contact edges, each in its stored direction, so
    the builder stores every contact edge in the direction its facet runs it (a contact line
    whose edges run both ways is no boundary of the wetted area: :func:`lisfem.model.
    surface_integrals.contact_orientation_problems`, refused by the assembly):

    - the floor (``theta_floor`` != 90 degrees): ``w = (-k y, 0, 0)`` on the constraint ``"z =
      0"``, ``k = -tension cos(theta_floor)``: ``k`` times the wetted floor area (the closing
      segments on the walls add nothing, ``dx = 0`` or ``y = 0`` there);
    - a wall (``theta_wall`` != 90 degrees): its contact line goes on a separate equality
      constraint, the wall's plane (``"x = 0"``, ``"y = 0"`` or ``"wall = 0"``: Surface Evolver's
      way; lisfem, as Surface Evolver, counts an integrand on every edge that carries the
      constraint, and the wall is GLOBAL), with ``w = k_w s (0, 1, 0)`` (``x = 0``; ``s`` the
      distance from the corner line within the wall) or ``k_w z (1, 0, 0)`` (``y = 0``),
      signed so that the integral is ``k_w`` times the wetted wall area; its vertices stay on
      the wall (also the wall's pairs, which are then only checked).

    Every other vertex is free to leave the walls and held only if a step would carry it
    through. ``resolution``: the 1->4 refinements of :func:`lisfem.minimize`
    (``metadata["refinements"]``, default 3).
    """
    from lisfem.mesh.start_shapes import open_box
    where = "corner_drop('surface')"
    volume = _check_positive("volume", volume, where)
    tension = _check_positive("tension", tension, where)
    resolution = _check_count("resolution", resolution, 0, where)
    if walls not in (1, 2):
        raise validation.InputError(f"{where}: walls must be 1 or 2, not {walls!r}")
    for name, angle in (("theta_floor", theta_floor), ("theta_wall", theta_wall),
                        ("wedge", wedge)):
        if not (isinstance(angle, (int, float)) and 0.0 < float(angle) < math.pi):
            raise validation.InputError(f"{where}: {name} must be an angle in (0, pi) radians, "
                                        f"not {angle!r}")
    right = abs(wedge - math.pi / 2) < 1e-12
    if walls == 2 and not right:
        raise validation.InputError(f"{where}: a wedge other than 90 degrees needs walls=1")
    side = volume ** (1.0 / 3.0)
    s = open_box(side, walls=("left", "front")[:walls], target=volume)
    s = replace(s, facet_tension=np.full(s.n_facets, tension))
    meta = dict(kind="corner_drop", model="surface", volume=volume, walls=walls,
                tension=tension, refinements=resolution)
    if right and theta_floor == math.pi / 2 and theta_wall == math.pi / 2:
        return replace(s, metadata=meta)
    meta.update(theta_floor=float(theta_floor), theta_wall=float(theta_wall),
                wedge=float(wedge))
    if not right:
        s = _onto_wedge(s, float(wedge))
    lines = theta_wall != math.pi / 2
    # mound.fe's re: every contact edge halved (from the box's 16 facets the 45 degree floor's
    # third level stalled, measured; from 22 it converges, as sessile_drop('surface') does)
    from lisfem.mesh.triangles import refine
    count = np.bincount(np.asarray(s.facet_edges).ravel(), minlength=s.n_edges)
    s = refine(s, edges=count == 1)
    out = _contact_energies(s, tension, float(theta_floor), float(theta_wall), float(wedge), lines)
    # the coarsest level from 90 degrees in steps of at most ANGLE_STEP_DEG (both angles
    # together), as sessile_drop('surface')
    span = max(abs(theta_floor - math.pi / 2), abs(theta_wall - math.pi / 2))
    n = int(math.ceil(math.degrees(span) / ANGLE_STEP_DEG - 1e-12))
    stages = []
    for i in range(n):
        tf = math.pi / 2 + (theta_floor - math.pi / 2) * i / n
        tw = math.pi / 2 + (theta_wall - math.pi / 2) * i / n
        stage = _contact_energies(s, tension, tf, tw, float(wedge), lines)
        stages.append((f"floor {math.degrees(tf):g} deg, wall {math.degrees(tw):g} deg",
                       stage.constraints))
    meta["continuation"] = tuple(stages)
    return replace(out, metadata=meta, parameters=dict(volume=volume, tension=tension))


def plates_drop(volume: float = 1.0, gap: float = 1.0, theta: float = math.pi / 2,
                tension: float = 1.0, n_azimuth: int = 6, rings: int | None = None,
                resolution: int = 2, meridians: bool = True):
    """A drop of ``volume`` pressed between the plates ``z = 0`` and ``z = gap`` (equality level
    sets), wetting both at the Young angle ``theta`` (radians, through the liquid): Surface
    Evolver's way, an open tube whose rims are the contact lines on the plates, each plate's
    wetted area in an edge energy. Exact answer :func:`lisfem.exact.reference.plates_drop_exact`
    (the cylinder ``R = sqrt(V / (pi gap))`` at 90 degrees).

    The start is :func:`lisfem.mesh.start_shapes.staggered_tube` on the cylinder of that
    radius, ``n_azimuth`` vertices per ring, ``rings`` bands (default: near-equilateral
    triangles, ``round(gap / (0.866 chord))``, at least 1); the top rim carries the top plate's
    part of the volume as its CONTENT. Every vertex and edge carries the meridian constraint
    (:func:`lisfem.mesh.meridians.meridian_constraint`, refined by ``refine_meridians``, the
    surface's ``metadata["refine"]``): with free vertices the tube's discrete energy is a
    saddle in azimuthal tangential modes (docs/surface-model.md, "A drop pressed between two
    plates": measured negative reduced eigenvalues at the symmetric equilibrium, and Newton
    leaves it into a collapsed mesh), so the symmetric drop is discretised with each vertex at
    its azimuth. Contact energies: ``w = (-k y, 0, 0)`` on the bottom rim and ``(k y, 0, 0)``
    on the top one (``k = -tension cos(theta)``; each rim stored as its facets run it, so each
    integral is ``k`` times the plate's wetted area); away from 90 degrees the coarsest level
    is reached by continuation in the angle (steps of at most :data:`ANGLE_STEP_DEG`).
    ``resolution``: the 1->4 refinements of :func:`lisfem.minimize`.

    ``meridians=False``: the vertices free, no continuation (its 90 degree stage is the
    saddle). The held equilibrium is then a minimum of the free problem only where the drop
    bulges (measured: the free reduced Hessian's smallest eigenvalue -0.144 at 60 degrees,
    -4.2e-3 at 90, +1.1e-2 at 100, +2.0e-2 at 120 on 24 facets), so free vertices converge
    at obtuse angles (120 and 135 degrees: three levels, true minima) and not at 90 or
    below."""
    from lisfem.mesh.meridians import meridian_constraint, refine_meridians
    from lisfem.mesh.start_shapes import staggered_tube
    where = "plates_drop('surface')"
    volume = _check_positive("volume", volume, where)
    gap = _check_positive("gap", gap, where)
    tension = _check_positive("tension", tension, where)
    resolution = _check_count("resolution", resolution, 0, where)
    n = _check_count("n_azimuth", n_azimuth, 3, where)
    if not (isinstance(theta, (int, float)) and 0.0 < float(theta) < math.pi):
        raise validation.InputError(f"{where}: theta must be an angle in (0, pi) radians, "
                                    f"not {theta!r}")
    R = math.sqrt(volume / (math.pi * gap))
    chord = 2.0 * R * math.sin(math.pi / n)
    m = (max(1, int(round(gap / (0.866 * chord)))) if rings is None
         else _check_count("rings", rings, 1, where))
    s = staggered_tube(R, gap, n, m, target=volume)
    s = replace(s, facet_tension=np.full(s.n_facets, tension))
    cons = s.constraints
    if meridians:
        cons = cons + (meridian_constraint(2 * n),)
        k = len(cons) - 1
        s = replace(s, constraints=cons,
                    vertex_constraints=tuple(vc + (k,) for vc in s.vertex_constraints),
                    edge_constraints=tuple(ec + (k,) for ec in s.edge_constraints))
    # the sign of each rim's -y dx integral as its edges are stored (the wetted area, +1)
    V, E = np.asarray(s.vertices), np.asarray(s.edges)
    signs = []
    for c in (0, 1):
        rim = np.array([c in ec for ec in s.edge_constraints])
        a, b = V[E[rim, 0]], V[E[rim, 1]]
        signs.append(1.0 if float(np.sum(-0.5 * (a[:, 1] + b[:, 1]) * (b[:, 0] - a[:, 0]))) > 0
                     else -1.0)

    def staged(angle):
        if angle == math.pi / 2:
            return cons
        kf = -tension * math.cos(angle)
        out = list(cons)
        for c in (0, 1):
            q = signs[c] * kf
            out[c] = replace(cons[c], energy=(lambda q: lambda x, y, z, xp: (
                -q * y, 0.0 * y, 0.0 * y))(q))
        return tuple(out)

    meta = dict(kind="plates_drop", model="surface", volume=volume, gap=gap,
                theta=float(theta), tension=tension, refinements=resolution)
    if meridians:
        meta.update(meridian_azimuths=n, refine=refine_meridians)
    # free vertices: no continuation, its 90 degree stage is the saddle (measured; from the
    # start the obtuse angles converge directly)
    steps = (int(math.ceil(abs(math.degrees(theta) - 90.0) / ANGLE_STEP_DEG - 1e-12))
             if meridians else 0)
    meta["continuation"] = tuple(
        (f"plates {90.0 + (math.degrees(theta) - 90.0) * i / steps:g} deg",
         staged(math.pi / 2 + (theta - math.pi / 2) * i / steps)) for i in range(steps))
    return replace(s, constraints=staged(float(theta)), metadata=meta)


def wedge_drop(volume: float = 1.0, wedge: float = math.pi / 3, tension: float = 1.0,
               n_phi: int = 2, rings: int = 4, resolution: int = 2, meridians: bool = True):
    """A drop of ``volume`` in the wedge between the floor ``z = 0`` (an equality level set on
    its contact line) and the wall ``sin(wedge) x - cos(wedge) z >= 0`` (GLOBAL, with the
    CONTENT ``(y z, 0, 0)`` of :func:`corner_drop`), wetting both at 90 degrees: the problem of
    ``corner_drop(wedge=...)`` on a mesh with the sector's symmetry. Exact answer
    :func:`lisfem.exact.reference.wedge_drop_exact`.

    The start is the sector of the sphere of that volume about the corner line (the ``y``
    axis), meshed as a lune: its two tips on the corner line, ``rings - 1`` rings at equal polar
    angles from the ``y`` axis, each of ``n_phi + 1`` vertices at equal angles about it from the
    floor to the wall, each quadrilateral cut by alternating diagonals. Every vertex off the
    floor, the wall and the corner line, and every interior edge, carries the meridian
    constraint about the ``y`` axis (:func:`lisfem.mesh.meridians.meridian_constraint` with
    ``axis="y"``, refined by ``refine_meridians``): on ``corner_drop``'s mapped box two free
    vertices near the floor's contact line merge at the 60 degree wedge's third level as the
    energy still falls (docs/surface-model.md, Walls), a tangential collapse that the planes
    through the corner line rule out. ``2 pi n_phi / wedge`` must be an even integer (the
    planes' count, so that the floor and the wall are among them). ``meridians=False``: the
    same lune with its vertices free (no planes, any ``wedge``): measured, it converges too
    (60 degrees, 12 to 768 facets, true minima), so the collapse is the mapped box's."""
    from lisfem.mesh.meridians import meridian_constraint, refine_meridians
    from lisfem.model.surface import Surface, SurfaceBody, SurfaceConstraint
    where = "wedge_drop('surface')"
    volume = _check_positive("volume", volume, where)
    tension = _check_positive("tension", tension, where)
    resolution = _check_count("resolution", resolution, 0, where)
    nphi = _check_count("n_phi", n_phi, 1, where)
    m = _check_count("rings", rings, 2, where)
    if not (isinstance(wedge, (int, float)) and 0.0 < float(wedge) <= math.pi):
        raise validation.InputError(f"{where}: wedge must be an angle in (0, pi] radians, "
                                    f"not {wedge!r}")
    w = float(wedge)
    planes = 2.0 * math.pi * nphi / w
    N = int(round(planes))
    if meridians and (abs(planes - N) > 1e-9 or N % 2):
        raise validation.InputError(f"{where}: 2 pi n_phi / wedge must be an even integer (the "
                                    f"meridian planes' count), not {planes!r}")
    R = (3.0 * volume / (2.0 * w)) ** (1.0 / 3.0)
    pts, idx = [(0.0, R, 0.0), (0.0, -R, 0.0)], {}
    for k in range(1, m):
        a = math.pi * k / m
        for j in range(nphi + 1):
            ph = w * j / nphi
            idx[k, j] = len(pts)
            pts.append((R * math.sin(a) * math.cos(ph), R * math.cos(a),
                        R * math.sin(a) * math.sin(ph)))
    tri = []
    for j in range(nphi):
        tri += [(0, idx[1, j], idx[1, j + 1]), (1, idx[m - 1, j], idx[m - 1, j + 1])]
    for k in range(1, m - 1):
        for j in range(nphi):
            a, b, c, d = idx[k, j], idx[k, j + 1], idx[k + 1, j], idx[k + 1, j + 1]
            tri += [(a, b, d), (a, d, c)] if (j + k) % 2 else [(a, b, c), (b, d, c)]
    v, tri = np.array(pts), np.array(tri, dtype=np.int64)
    for t in range(len(tri)):                               # outward: away from the centre
        p = v[tri[t]]
        if np.cross(p[1] - p[0], p[2] - p[0]) @ p.mean(axis=0) < 0:
            tri[t] = tri[t][::-1]
    v[np.abs(v) < 1e-15] = 0.0
    sn, cs = math.sin(w), math.cos(w)
    floor = SurfaceConstraint("z = 0", lambda x, y, z, xp: z)
    wall = SurfaceConstraint("wall >= 0", lambda x, y, z, xp: sn * x - cs * z, side=1,
                             content=lambda x, y, z, xp: (y * z, 0.0 * z, 0.0 * z))
    on_floor = np.abs(v[:, 2]) <= 1e-12 * R
    held = on_floor | (np.abs(sn * v[:, 0] - cs * v[:, 2]) <= 1e-12 * R)
    held |= np.hypot(v[:, 0], v[:, 2]) <= 1e-12 * R          # the tips, on the corner line
    vc = tuple(((0,) if on_floor[i] else ()) + (1,) + (() if held[i] or not meridians else (2,))
               for i in range(len(v)))
    body = SurfaceBody("1", tuple(range(len(tri))), (1,) * len(tri), target=volume)
    cons = (floor, wall) + ((meridian_constraint(N, "y"),) if meridians else ())
    s = Surface.from_triangles(v, tri, constraints=cons, bodies=(body,), vertex_constraints=vc)
    count = np.bincount(np.asarray(s.facet_edges).ravel(), minlength=s.n_edges)
    ec = tuple(((0,) if on_floor[a] and on_floor[b] else ()) + (1,)
               + ((2,) if count[e] == 2 and meridians else ())
               for e, (a, b) in enumerate(np.asarray(s.edges).tolist()))
    s = replace(s, edge_constraints=ec, facet_tension=np.full(len(tri), tension))
    s = _contact_energies(s, tension, math.pi / 2, math.pi / 2, w, False)
    meta = dict(kind="wedge_drop", model="surface", volume=volume, wedge=w, tension=tension,
                refinements=resolution)
    if meridians:
        meta.update(meridian_azimuths=N // 2, meridian_axis="y", refine=refine_meridians)
    return replace(s, metadata=meta)


def _onto_wedge(s, wedge):
    """The open box sheared onto the wedge (``x -> x + z cot(wedge)``), its wall ``x >= 0``
    replaced by ``sin(wedge) x - cos(wedge) z >= 0`` with the CONTENT ``(y z, 0, 0)``
    (:func:`corner_drop`)."""
    from lisfem.model.surface import SurfaceConstraint
    sn, cs = math.sin(wedge), math.cos(wedge)
    v = np.array(s.vertices)
    r = np.hypot(v[:, 0], v[:, 2])
    phi = np.arctan2(v[:, 2], v[:, 0]) * (wedge / (math.pi / 2))
    v[:, 0], v[:, 2] = r * np.cos(phi), r * np.sin(phi)
    v[:, 2] = np.where(np.abs(v[:, 2]) < 1e-15, 0.0, v[:, 2])
    wall = SurfaceConstraint("wall >= 0", lambda x, y, z, xp: sn * x - cs * z, side=1,
                             content=lambda x, y, z, xp: (y * z, 0.0 * z, 0.0 * z))
    return replace(s, vertices=v, constraints=(s.constraints[0], wall) + s.constraints[2:])


def _contact_energies(s, tension, theta_floor, theta_wall, wedge, lines):
    """The contact energies of :func:`corner_drop` on the open box ``s``: the contact edges
    stored as their facets run them, the floor's energy on constraint 0, each wall's contact
    line on a new equality constraint with its energy (``lines``: also at 90 degrees, with
    none, so that every continuation stage has the same constraints)."""
    from lisfem.mesh.start_shapes import reverse_edges
    from lisfem.model.surface import SurfaceConstraint
    V = np.asarray(s.vertices)
    count = np.bincount(np.asarray(s.facet_edges).ravel(), minlength=s.n_edges)
    fe, fs = np.asarray(s.facet_edges), np.asarray(s.facet_signs)
    run = np.zeros(s.n_edges, dtype=np.int64)        # the sign a boundary edge's facet runs it
    for f in range(s.n_facets):
        for e, g in zip(fe[f], fs[f]):
            if count[e] == 1:
                run[e] = g
    s = reverse_edges(s, np.flatnonzero(run < 0).tolist())
    E = np.asarray(s.edges)
    boundary = count == 1
    sn, cs = math.sin(wedge), math.cos(wedge)
    cons = list(s.constraints)
    vc = [list(c) for c in s.vertex_constraints]
    ec = [list(c) for c in s.edge_constraints]
    if theta_floor != math.pi / 2:
        kf = -tension * math.cos(theta_floor)
        cons[0] = replace(cons[0], energy=lambda x, y, z, xp: (-kf * y, 0.0 * y, 0.0 * y))
    if lines:
        k = -tension * math.cos(theta_wall)
        planes = [("x = 0" if abs(wedge - math.pi / 2) < 1e-12 else "wall = 0",
                   lambda x, y, z, xp: sn * x - cs * z,
                   lambda p: (cs * p[:, 0] + sn * p[:, 2], p[:, 1]))]
        if len(cons) > 2:
            planes.append(("y = 0", lambda x, y, z, xp: y, lambda p: (p[:, 2], p[:, 0])))
        for name, formula, coords in planes:
            on_v = np.abs(formula(V[:, 0], V[:, 1], V[:, 2], np)) <= 1e-12 * (1 + np.abs(V).max())
            line = np.flatnonzero(boundary & on_v[E].all(axis=1))
            # the sign making integral of (s along the wall) d(t across it) the wetted area, as
            # the facets run the line (Green's theorem in the wall's coordinates (s, t))
            a, b = coords(V[E[line, 0]]), coords(V[E[line, 1]])
            sgn = 1.0 if float(np.sum(0.5 * (a[0] + b[0]) * (b[1] - a[1]))) > 0 else -1.0
            if name == "y = 0":
                energy = (lambda q: lambda x, y, z, xp: (q * z, 0.0 * z, 0.0 * z))(sgn * k)
            else:
                energy = (lambda q: lambda x, y, z, xp: (0.0 * z, q * (cs * x + sn * z),
                                                         0.0 * z))(sgn * k)
            c = len(cons)
            cons.append(SurfaceConstraint(name, formula, energy=energy))
            for v in np.unique(E[line]):
                vc[v].append(c)
            for e in line:
                ec[e].append(c)
    return replace(s, constraints=tuple(cons), vertex_constraints=tuple(map(tuple, vc)),
                   edge_constraints=tuple(map(tuple, ec)))
