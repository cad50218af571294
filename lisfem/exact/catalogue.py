"""Scene builders for the classic exact problems, and the pieces builders share.

:func:`free_bubble`, :func:`sessile_drop`, :func:`triple_junction`, :func:`pendant_drop`,
:func:`liquid_bridge`: each returns a
:class:`~lisfem.model.scene.Scene` at the requested resolution (edges per interface) with a crude
initial guess; :func:`lisfem.minimize` does the rest. Builders take ``model="string"`` (plane
curves) or ``model="axisymmetric"`` (generating curves ``(r, z)`` revolved about ``r = 0``) where
both make sense. Half scenes have the mirror line (2D) or axis (3D) at ``x = 0`` and the
substrate at ``y = 0``, a wall (one-sided constraint ``y >= 0``) for every vertex that is not a
contact point. The LIS droplet is built by :func:`lisfem.lis.lis_droplet`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.runtime import roundoff
from lisfem.model import validation
from lisfem.model.elements import element_for
from lisfem.model.scene import Scene, axis_x0, coordinate_x, disc_area, substrate_y0
from lisfem.model.builtin_terms import Body, LevelSet, PointTerm

AXIS = LevelSet("axis x=0", axis_x0)
SUBSTRATE = LevelSet("substrate y=0", substrate_y0)
WALL = LevelSet("substrate wall y>=0", substrate_y0, side=1)   # no interface below y = 0


def check_model(model):
    """Raise ValueError unless ``model`` is ``"string"`` or ``"axisymmetric"``."""
    if model not in ("string", "axisymmetric"):
        raise ValueError(f"model must be 'string' or 'axisymmetric', not {model!r}")


def check_resolution(resolution, minimum=2, interfaces=1):
    """``resolution`` (edges per interface) as a checked int (see lisfem.model.validation)."""
    return validation.resolution(resolution, minimum=minimum, interfaces=interfaces)


def check_positive(name, value):
    """``value`` as a positive finite float (a volume or area), or a ValueError naming ``name``."""
    return validation.volume(name, value)


def polygon_content(points: np.ndarray, model: str) -> float:
    """Content of a closed polygon (area in 2D, volume of revolution about x = 0 in 3D).

    Positive for a counter-clockwise polygon; the same integrals as :mod:`lisfem.model.elements`,
    in numpy, for building initial guesses.
    """
    P = np.asarray(points, dtype=float)
    x0, y0 = P[:, 0], P[:, 1]
    x1, y1 = np.concatenate([x0[1:], x0[:1]]), np.concatenate([y0[1:], y0[:1]])
    dx, dy = x1 - x0, y1 - y0
    if model == "string":
        return float(np.sum(-0.5 * (y0 + y1) * dx))
    return float(np.sum(-2 * np.pi * dx * (x0 * y0 + 0.5 * (x0 * dy + y0 * dx) + dx * dy / 3)))


def cap_radius(volume, theta, model):
    """Radius of a cap of contact angle theta holding ``volume`` (half-area in 2D)."""
    if model == "string":
        return np.sqrt(2 * volume / (theta - np.sin(theta) * np.cos(theta)))
    c = np.cos(theta)
    return (3 * volume / (np.pi * (2 - 3 * c + c ** 3))) ** (1 / 3)


def with_builder_element(build, model: str, element: str, resolution, minimum: int = 1):
    """``build(resolution)`` with the edges of ``element`` (``"linear"`` or ``"arc"``, see
    :func:`lisfem.model.elements.element_for`): straight edges are built directly (default
    resolution 128); a curved element's scene is the straight guess at twice its resolution
    (default: the element's ``default_resolution``, at least ``minimum``) resampled to that many
    curved edges per interface (:func:`lisfem.mesh.resample`)."""
    el = element_for(model, element)         # raises on an unknown element
    if not el.n_dofs:
        return build(el.default_resolution if resolution is None else resolution)
    m = max(minimum, el.default_resolution) if resolution is None else int(resolution)
    if m < minimum:
        raise ValueError(f"resolution must be at least {minimum} {el.name} edges per "
                         f"interface, got {m!r}")
    from lisfem.mesh.resampling import resample
    from lisfem.mesh.topology import chains
    linear = build(2 * m)
    out = resample(linear, [m] * len(chains(linear)), element=el.name)
    return replace(out, metadata=dict(out.metadata, element=el.name, resolution=m))


def _surface_builder(name, element, **kw):
    """``model="surface"`` of a catalogue builder: :mod:`lisfem.exact.surface_builders`."""
    from lisfem.exact import surface_builders
    from lisfem.model.facets import ELEMENT_NAMES
    if element not in ELEMENT_NAMES:
        raise ValueError(f"{name}('surface'): element must be one of {ELEMENT_NAMES} (flat "
                         f"facets), not {element!r}")
    return getattr(surface_builders, name)(**kw)


def free_bubble(model: str = "string", *, volume: float = np.pi, tension: float = 1.0,
                resolution: int | None = None, aspect: float = 1.3,
                element: str = "linear") -> Scene:
    """A free closed curve (2D) or a free bubble (3D) of given area/volume.

    Exact answer: a circle of radius R with pressure ``tension/R`` (2D) or a sphere with pressure
    ``2 tension/R`` (3D). The initial guess is an ellipse of the given aspect ratio. In 3D the
    generating curve runs from the bottom to the top of the axis (both ends on ``x = 0``).

    ``model="surface"`` (triangulated surfaces, :class:`~lisfem.model.surface.Surface`): the
    start is Surface Evolver's crude cube of volume ``volume`` about the origin, each square cut
    into 4 triangles around its centre (24 facets); ``resolution`` is then the number of 1->4
    refinements :func:`lisfem.minimize` makes after solving the cube (default 3: levels of 24,
    96, 384 and 1,536 facets), kept in ``metadata["refinements"]``.

    Parameters
    ----------
    model : {"string", "axisymmetric", "surface"}, default "string"
        2D, 3D axisymmetric, or 3D triangulated.
    volume : float, default pi
        The enclosed area (2D) or volume (3D).
    tension : float, default 1.0
        Surface tension (energy per unit length in 2D, per unit area in 3D).
    resolution : int, optional
        Edges of the curve: default 128 for ``"linear"``, 2 for ``"arc"``; for ``"surface"``
        the 1->4 refinements of the coarse-to-fine solve (default 3).
    aspect : float, default 1.3
        Aspect ratio of the initial ellipse (not used by ``"surface"``).
    element : {"linear", "arc"}, default "linear"
        Straight edges or circular arcs (:func:`with_builder_element`); flat facets
        (``"linear"``) only for ``"surface"``.

    Returns
    -------
    Scene or Surface
        One closed curve (2D) or generating curve (3D) holding ``volume``; for ``"surface"`` a
        closed Surface with one body ``"bubble"``.

    Raises
    ------
    ValueError
        An unknown model or element, or a resolution below the element's minimum.
    """
    if model == "surface":
        return _surface_bubble(volume, tension, 3 if resolution is None else resolution,
                               element)
    check_model(model)
    if resolution is None or element_for(model, element).n_dofs:
        return with_builder_element(
            lambda n: free_bubble(model, volume=volume, tension=tension, resolution=n,
                                  aspect=aspect), model, element, resolution, minimum=2)
    n = check_resolution(resolution, 3)
    volume = check_positive("volume", volume)
    if model == "string":
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        a = np.sqrt(volume / np.pi * aspect)
        verts = np.column_stack([a * np.cos(t), a / aspect * np.sin(t)])
        edges = np.column_stack([np.arange(n), (np.arange(n) + 1) % n])
        vcons = [()] * n
        constraints = ()
    else:
        t = np.linspace(-np.pi / 2, np.pi / 2, n + 1)
        a = (3 * volume / (4 * np.pi) * aspect) ** (1 / 3)
        verts = np.column_stack([a / aspect * np.cos(t), a * np.sin(t)])
        verts[0, 0] = verts[-1, 0] = 0.0
        edges = np.column_stack([np.arange(n), np.arange(1, n + 1)])
        vcons = [()] * (n + 1)
        vcons[0] = vcons[-1] = (0,)
        constraints = (AXIS,)
    m = len(edges)
    verts = roundoff.coordinates(verts)     # LISFEM_PERTURB (off by default)
    return Scene(model=model, vertices=verts, edges=edges, tensions=np.full(m, float(tension)),
                 fixed=np.zeros(len(verts), bool), vertex_constraints=tuple(vcons),
                 constraints=constraints,
                 bodies=(Body("bubble", tuple(range(m)), (1,) * m, volume),),
                 interface_names=("surface",),
                 metadata=dict(kind="free_bubble", model=model, volume=volume, tension=tension),
                 parameters=dict(volume=volume, tension=tension),
                 laws={"tension/surface": lambda p, xp: 1.0 * p["tension"],
                       "target/bubble": lambda p, xp: 1.0 * p["volume"]})


def _surface_bubble(volume, tension, refinements, element):
    """:func:`free_bubble` for ``model="surface"``: the crude cube of volume ``volume`` centred
    at the origin, facet tension ``tension``, body ``"bubble"`` at target ``volume``."""
    from lisfem.mesh.start_shapes import crude_cube
    from lisfem.model.surface import SurfaceBody

    from lisfem.model.facets import ELEMENT_NAMES
    if element not in ELEMENT_NAMES:
        raise ValueError(f"free_bubble('surface'): element must be one of {ELEMENT_NAMES} "
                         f"(flat facets), not {element!r}")
    volume = check_positive("volume", volume)
    tension = check_positive("tension", tension)
    if isinstance(refinements, bool) or int(refinements) != refinements or refinements < 0:
        raise ValueError(f"free_bubble('surface'): resolution (1->4 refinements) must be an "
                         f"integer >= 0, not {refinements!r}")
    side = volume ** (1.0 / 3.0)
    cube = crude_cube(side)
    verts = roundoff.coordinates(cube.vertices - 0.5 * side)   # LISFEM_PERTURB (off by default)
    body = cube.bodies[0]
    return replace(cube, vertices=verts, facet_tension=float(tension),
                   bodies=(SurfaceBody("bubble", body.facets, body.signs, target=volume),),
                   metadata=dict(kind="free_bubble", model="surface", volume=volume,
                                 tension=tension, refinements=int(refinements)),
                   parameters=dict(volume=volume, tension=tension),
                   laws={"tension/surface": _surface_tension_law,
                         "target/bubble": _surface_volume_law})


#: the largest step (degrees) of the coarse level's continuation in the contact angle
DROP_ANGLE_STEP_DEG = 15.0
#: the largest step of the coarse level's continuation in gravity, in Bond number
#: ``density G volume^(2/3) / tension``
DROP_BOND_STEP = 1.0


def _contact_plane(theta_deg: float, tension: float):
    """The plane ``z = 0`` with the contact energy ``w = (-tension k y, 0, 0)``,
    ``k = -cos(theta)`` (``-tension cos(theta)`` times the wetted area on counter-clockwise
    contact edges)."""
    from lisfem.model.surface import SurfaceConstraint

    wk = float(tension) * -np.cos(np.radians(float(theta_deg)))      # tension k

    def energy(x, y, z, xp):
        return (-wk * y, 0.0 * y, 0.0 * y)

    return SurfaceConstraint("z = 0", lambda x, y, z, xp: z, energy=energy)


def _surface_drop(volume, theta_young, tension, refinements, gravity, density, element):
    """:func:`sessile_drop` for ``model="surface"`` (its docstring)."""
    from lisfem.mesh.start_shapes import open_cube
    from lisfem.mesh.triangles import refine

    from lisfem.model.facets import ELEMENT_NAMES
    if element not in ELEMENT_NAMES:
        raise ValueError(f"sessile_drop('surface'): element must be one of {ELEMENT_NAMES} "
                         f"(flat facets), not {element!r}")
    gravity = validation.number("gravity", gravity)
    density = check_positive("density", density) if gravity else 0.0
    volume = check_positive("volume", volume)
    tension = check_positive("tension", tension)
    theta_young = validation.open_angle("theta_young", theta_young)
    if isinstance(refinements, bool) or int(refinements) != refinements or refinements < 0:
        raise ValueError(f"sessile_drop('surface'): resolution (1->4 refinements) must be an "
                         f"integer >= 0, not {refinements!r}")
    theta_deg = float(np.degrees(theta_young))
    cube = open_cube(volume ** (1.0 / 3.0), angle_deg=None, target=volume)
    cube = replace(cube, constraints=(_contact_plane(theta_deg, tension),),
                   facet_tension=float(tension))
    bottom = np.array([0 in cs for cs in cube.edge_constraints])
    s = refine(cube, edges=bottom)                  # mound.fe's re
    # LISFEM_PERTURB (off by default): relative, so the plane's z = 0 stays exact
    verts = roundoff.coordinates(s.vertices)
    n = int(np.ceil(abs(90.0 - theta_deg) / DROP_ANGLE_STEP_DEG - 1e-12))
    path = [90.0 + (theta_deg - 90.0) * i / n for i in range(n)] if n else []
    stages = tuple((f"{a:g} deg", (_contact_plane(a, tension),)) for a in path)
    body = replace(s.bodies[0], density=density)
    if gravity:       # the angle at G = 0, then G in steps of at most DROP_BOND_STEP
        bond = abs(density * gravity) * volume ** (2.0 / 3.0) / tension
        m = max(1, int(np.ceil(bond / DROP_BOND_STEP - 1e-12)))
        here = (_contact_plane(theta_deg, tension),)
        stages = tuple((f"{lab}, G = 0", dict(constraints=tuple(c), gravity=0.0))
                       for lab, c in stages) + tuple(
            (f"{theta_deg:g} deg, G = {gravity * j / m:.6g}",
             dict(constraints=here, gravity=gravity * j / m)) for j in range(m))
    extra = dict(gravity=gravity, density=density) if gravity else {}
    top = np.flatnonzero(s.vertices[:, 2] == s.vertices[:, 2].max())
    centre = s.vertices[top, :2].mean(axis=0)           # the top face's centre: the apex
    apex = int(top[np.argmin(np.linalg.norm(s.vertices[top, :2] - centre, axis=1))])
    return replace(s, vertices=verts, gravity=gravity, bodies=(body,),
                   landmarks=dict(apex=apex),
                   metadata=dict(kind="sessile_drop", model="surface", volume=volume,
                                 theta_young=theta_young, tension=tension,
                                 refinements=int(refinements), continuation=stages, **extra),
                   parameters=dict(volume=volume, theta_young=theta_young, tension=tension,
                                   **extra),
                   laws=_surface_drop_laws(body.name, "z = 0", bool(gravity)))


def _surface_tension_law(p, xp):
    return 1.0 * p["tension"]


def _surface_volume_law(p, xp):
    return 1.0 * p["volume"]


def _surface_contact_energy_law(p, x, y, z, xp):
    """The contact plane's ENERGY integrand ``(-tension k y, 0, 0)``, ``k = -cos(theta)``
    (:func:`_contact_plane`) as a law of the parameters (:mod:`lisfem.model.surface_parameters`)."""
    return (p["tension"] * xp.cos(p["theta_young"]) * y, 0.0 * y, 0.0 * y)


def _surface_drop_laws(body: str, plane: str, gravity: bool) -> dict:
    """The laws of ``sessile_drop("surface")``: tension, volume, the Young angle in the
    contact energy, and with gravity G and the density."""
    laws = {"tension/surface": _surface_tension_law, f"target/{body}": _surface_volume_law,
            f"energy/{plane}": _surface_contact_energy_law}
    if gravity:
        laws.update({"gravity": lambda p, xp: 1.0 * p["gravity"],
                     f"density/{body}": lambda p, xp: 1.0 * p["density"]})
    return laws


def sessile_drop(model: str = "string", *, volume: float = 1.0, theta_young: float = np.pi / 2,
                 tension: float = 1.0, resolution: int | None = None, gravity: float = 0.0,
                 density: float = 1.0, element: str = "linear") -> Scene:
    """A drop on the substrate with Young angle ``theta_young``, half scene.

    The wetting energy is ``-tension cos(theta_young)`` times the wetted measure (a point term on
    the contact vertex). Exact answer without gravity: a circular arc (2D) or spherical cap (3D)
    meeting the substrate at ``theta_young`` with pressure ``tension/R`` (2D) or ``2 tension/R``
    (3D). With gravity the drop is no longer a circular cap: its exact shape solves the
    Young-Laplace equation with gravity (a shooting reference, :mod:`lisfem.exact.young_laplace`).
    The guess is a cap at a different angle.

    ``model="surface"`` (triangulated surfaces, :class:`~lisfem.model.surface.Surface`):
    Surface Evolver's ``mound.fe`` start, the open cube of volume ``volume`` on the plane
    ``z = 0`` (:func:`lisfem.mesh.start_shapes.open_cube`) after its ``re`` (the contact edges
    halved first: 8 contact vertices, 24 facets; the start without it ends at saddles,
    docs/surface-model.md Table 6). The contact vertices are on the level set ``z = 0`` whose
    constraint energy ``w = (-tension k y, 0, 0)``, ``k = -cos(theta_young)``, integrated along
    the counter-clockwise contact edges is ``-tension cos(theta_young)`` times the wetted area.
    The coarsest level is reached by continuation in the angle from 90 degrees in steps of at
    most 15 degrees (``metadata["continuation"]``, used by :func:`lisfem.minimize`), then
    ``resolution`` 1->4 refinements (default 3; ``metadata["refinements"]``). With gravity
    (``z`` up, energy ``gravity density integral z dV``) the angle's stages run at ``G = 0``,
    then stages in ``G`` at the drop's angle in Bond steps of at most :data:`DROP_BOND_STEP`;
    the landmark ``apex`` is the top face's centre (docs/surface-model.md, "A drop on a plane
    with gravity").

    Parameters
    ----------
    model : {"string", "axisymmetric", "surface"}, default "string"
        2D, 3D axisymmetric or 3D triangulated.
    volume : float, default 1.0
        The drop's volume (2D: the whole drop's area).
    theta_young : float, default pi/2
        Young's contact angle in radians, through the drop.
    tension : float, default 1.0
        Surface tension of the drop-gas interface.
    resolution : int, optional
        Edges of the interface: default 128 for ``"linear"``; for ``"arc"`` 1 in 2D, 8 in 3D;
        for ``"surface"`` the 1->4 refinements of the coarse-to-fine solve (default 3).
    gravity : float, default 0.0
        ``g``: the energy gains ``g density integral y dV`` (gravity pulls towards ``-y``, onto the
        substrate; the Bond number is ``density g R^2 / tension``).
    density : float, default 1.0
        The drop's density (only with gravity).
    element : {"linear", "arc"}, default "linear"
        Straight or circular-arc edges (:func:`with_builder_element`).

    Returns
    -------
    Scene or Surface
        The half drop, its contact vertex on the substrate ``y = 0``; for ``"surface"`` the
        whole drop, body ``"1"``.

    Raises
    ------
    ValueError
        An unknown model or element, or a value out of range (a non-finite gravity, a
        non-positive density with gravity).
    """
    if model == "surface":
        return _surface_drop(volume, theta_young, tension,
                             3 if resolution is None else resolution, gravity, density,
                             element)
    check_model(model)
    if resolution is None or element_for(model, element).n_dofs:
        return with_builder_element(
            lambda n: sessile_drop(model, volume=volume, theta_young=theta_young,
                                   tension=tension, resolution=n, gravity=gravity,
                                   density=density), model, element, resolution)
    n = check_resolution(resolution)
    volume = check_positive("volume", volume)
    theta_young = validation.open_angle("theta_young", theta_young)
    v = volume / 2 if model == "string" else volume
    guess = 0.5 * theta_young + 0.5 * np.pi / 2
    R = cap_radius(v, guess, model)
    yc = -R * np.cos(guess)
    ang = np.linspace(np.pi / 2, np.pi / 2 - guess, n + 1)
    verts = np.column_stack([R * np.cos(ang), yc + R * np.sin(ang)])
    verts[0, 0], verts[-1, 1] = 0.0, 0.0
    edges = np.column_stack([np.arange(n), np.arange(1, n + 1)])
    vcons = [(2,)] * (n + 1)        # the substrate is a wall for the free vertices
    vcons[0], vcons[n] = (0, 2), (1,)
    wet = coordinate_x if model == "string" else disc_area
    verts = roundoff.coordinates(verts)     # LISFEM_PERTURB (off by default)
    return Scene(model=model, vertices=verts, edges=edges, tensions=np.full(n, float(tension)),
                 fixed=np.zeros(n + 1, bool), vertex_constraints=tuple(vcons),
                 constraints=(AXIS, SUBSTRATE, WALL),
                 bodies=(Body("drop", tuple(range(n)), (-1,) * n, v,
                              density=float(density) if gravity else 0.0),),
                 point_terms=(PointTerm("wetting", (n,), (-tension * np.cos(theta_young),), wet),),
                 interface_names=("surface",), landmarks=dict(apex=0, contact=n),
                 gravity=float(gravity),
                 metadata=dict(kind="sessile_drop", model=model, volume=volume,
                               theta_young=theta_young, tension=tension,
                               **(dict(gravity=float(gravity), density=float(density))
                                  if gravity else {})),
                 parameters=dict(volume=volume, theta_young=theta_young, tension=tension),
                 laws={"tension/surface": lambda p, xp: 1.0 * p["tension"],
                       "weights/wetting": lambda p, xp: -p["tension"] * xp.cos(p["theta_young"]),
                       "target/drop": lambda p, xp: (0.5 if model == "string" else 1.0)
                       * p["volume"]})


def triple_junction(tensions=(1.0, 1.0, 1.0), *, resolution: int = 4,
                    start=(0.15, -0.1), element: str = "linear") -> Scene:
    """Three straight films from fixed ends to one free junction (2D).

    The fixed ends lie at unit distance in the directions 90, 210 and 330 degrees. Exact answer:
    the junction where the tension vectors balance, so the angle between films i and j satisfies
    the sine law (Neumann's triangle).

    Parameters
    ----------
    tensions : sequence of three floats, default (1, 1, 1)
        The films' tensions (energy per unit length); they must satisfy the strict triangle
        inequality.
    resolution : int, default 4
        Edges (or arcs) per film.
    start : (float, float), default (0.15, -0.1)
        The junction's initial position.
    element : {"linear", "arc"}, default "linear"
        Straight or circular-arc edges.

    Returns
    -------
    Scene
        The three films, their outer ends fixed.

    Raises
    ------
    ValueError
        Tensions that are not three positive numbers or violate the triangle inequality (no
        junction exists).
    """
    if element_for("string", element).n_dofs:
        return with_builder_element(
            lambda n: triple_junction(tensions, resolution=n, start=start), "string", element,
            resolution)
    n = check_resolution(resolution, 1)
    t = np.asarray(tensions, dtype=float)
    if t.shape != (3,) or np.any(t <= 0):
        raise ValueError("tensions must be three positive numbers")
    if np.any(2 * t >= t.sum()):
        raise ValueError(f"tensions {tuple(t)} violate the triangle inequality: no junction")
    ends = np.array([[np.cos(a), np.sin(a)] for a in np.radians([90.0, 210.0, 330.0])])
    J = np.asarray(start, dtype=float)
    verts = [J]
    edges, tens, iface = [], [], []
    fixed = [False]
    for k in range(3):
        prev = 0
        for i in range(1, n + 1):
            verts.append(J + (ends[k] - J) * i / n)
            fixed.append(i == n)
            edges.append((prev, len(verts) - 1))
            prev = len(verts) - 1
            tens.append(t[k])
            iface.append(k)
    verts = roundoff.coordinates(np.array(verts))     # LISFEM_PERTURB
    return Scene(model="string", vertices=np.array(verts), edges=np.array(edges),
                 tensions=np.array(tens), fixed=np.array(fixed),
                 vertex_constraints=tuple(() for _ in verts), edge_interface=np.array(iface),
                 interface_names=("film0", "film1", "film2"), landmarks=dict(junction=0),
                 metadata=dict(kind="triple_junction", tensions=tuple(t)),
                 parameters={f"tension{k}": float(t[k]) for k in range(3)},
                 laws={f"tension/film{k}": (lambda k: lambda p, xp: 1.0 * p[f"tension{k}"])(k)
                       for k in range(3)})


def _cap_height(volume, radius, model):
    """Height of the circular cap (2D arc) over a chord of half-width ``radius`` holding
    ``volume`` (2D: the whole area), by bisection (the content grows monotonically)."""
    R = radius

    def content(h):
        rho = (R * R + h * h) / (2 * h)
        if model == "axisymmetric":
            return np.pi * h * (3 * R * R + h * h) / 6
        a = 2 * np.arctan2(h, R) * 2        # the arc's turning angle (twice the half angle)
        return 0.5 * rho * rho * (a - np.sin(a))

    lo, hi = 1e-9 * R, R
    while content(hi) < volume:
        hi *= 2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if content(mid) < volume else (lo, mid)
    return 0.5 * (lo + hi)


def pendant_drop(model: str = "axisymmetric", *, bond: float = 1.0, volume: float = 1.0,
                 radius: float = 1.0, tension: float = 1.0, resolution: int | None = None,
                 element: str = "linear") -> Scene:
    """A drop hanging below a ring (2D: a slot) in the plane ``y = 0``, half scene.

    The contact line is pinned on the ring (the vertex at ``(radius, 0)`` is fixed); the apex is
    on the axis below it. The scene has density 1 and ``gravity = bond tension / radius^2``
    (towards ``-y``). The volume has a largest value along the branch (the fold: beyond it no
    pendant drop exists); the exact branch is
    :func:`lisfem.exact.young_laplace.pendant_drop_exact`. The initial guess is the circular cap
    through the ring holding ``volume``.

    Parameters
    ----------
    model : {"string", "axisymmetric", "surface"}, default "axisymmetric"
        2D, 3D axisymmetric, or 3D triangulated (:func:`lisfem.exact.surface_builders.
        pendant_drop`: the ring in ``z = 0``, ``resolution`` the 1->4 refinements).
    bond : float, default 1.0
        Bond number ``density g radius^2 / tension`` (>= 0).
    volume : float, default 1.0
        The liquid below the ring's plane (2D: the whole drop's area; the half scene holds half).
    radius : float, default 1.0
        The ring's radius (2D: the slot's half width).
    tension : float, default 1.0
        Surface tension.
    resolution : int, optional
        Edges of the interface: default 64 for ``"linear"``, the element's default for ``"arc"``.
    element : {"linear", "arc"}, default "linear"
        Straight or circular-arc edges (:func:`with_builder_element`).

    Returns
    -------
    Scene
        The half drop, its contact vertex fixed on the ring.

    Raises
    ------
    ValueError
        A negative Bond number (:class:`lisfem.model.validation.InputError`), an unknown model
        or element, or a value out of range.
    """
    if model == "surface":
        return _surface_builder("pendant_drop", element, bond=bond, volume=volume,
                                radius=radius, tension=tension, resolution=resolution)
    check_model(model)
    if element_for(model, element).n_dofs:
        return with_builder_element(
            lambda n: pendant_drop(model, bond=bond, volume=volume, radius=radius,
                                   tension=tension, resolution=n), model, element, resolution)
    if resolution is None:
        resolution = 64
    n = check_resolution(resolution)
    volume = check_positive("volume", volume)
    radius = check_positive("radius", radius)
    tension = check_positive("tension", tension)
    bond = validation.number("bond", bond)
    if bond < 0:
        raise validation.InputError(f"bond = {bond!r}: the Bond number must be >= 0")
    v = volume / 2 if model == "string" else volume
    h = _cap_height(volume, radius, model)
    rho = (radius * radius + h * h) / (2 * h)
    centre = -h + rho
    # angles from the centre: the apex straight below, the ring at atan2(-centre, radius)
    a0, a1 = -np.pi / 2, np.arctan2(-centre, radius)
    ang = np.linspace(a0, a1, n + 1)
    verts = np.column_stack([rho * np.cos(ang), centre + rho * np.sin(ang)])
    verts[0, 0] = 0.0
    verts[-1] = (radius, 0.0)
    edges = np.column_stack([np.arange(n), np.arange(1, n + 1)])
    vcons = [()] * (n + 1)
    vcons[0] = (0,)
    fixed = np.zeros(n + 1, bool)
    fixed[n] = True
    return Scene(model=model, vertices=verts, edges=edges, tensions=np.full(n, float(tension)),
                 fixed=fixed, vertex_constraints=tuple(vcons), constraints=(AXIS,),
                 bodies=(Body("drop", tuple(range(n)), (1,) * n, v, density=1.0),),
                 gravity=bond * tension / radius ** 2,
                 interface_names=("surface",), landmarks=dict(apex=0, contact=n),
                 metadata=dict(kind="pendant_drop", model=model, volume=volume, bond=bond,
                               radius=radius, tension=tension))


def liquid_bridge(model: str = "axisymmetric", *, volume: float, separation: float,
                  radius: float = 1.0, tension: float = 1.0, resolution: int | None = None,
                  element: str = "linear") -> Scene:
    """A liquid bridge between two rings (2D: two pairs of points) of ``radius`` in the planes
    ``y = 0`` and ``y = separation``, half scene, its contact lines pinned on the rings.

    The interface runs from the bottom ring ``(radius, 0)`` to the top one ``(radius,
    separation)``, both vertices fixed; the liquid lies between it and the axis (2D: the mirror
    line ``x = 0``). The top plate's share of the content is a point term on the top vertex
    (``pi x^2 y`` axisymmetric, ``x y`` in 2D: the plate's part of the closed boundary), so
    the body holds exactly the liquid between the planes. No gravity. Exact answers: at zero
    pressure the catenoid ``r = c cosh((y - separation/2) / c)`` through the rings
    (axisymmetric), a circular arc through the two points (2D; a straight line at zero
    pressure); the neck is the narrowest radius. The initial guess is the parabola through the
    rings holding ``volume``.

    Parameters
    ----------
    model : {"string", "axisymmetric", "surface"}, default "axisymmetric"
        2D, 3D axisymmetric, or 3D triangulated (:func:`lisfem.exact.surface_builders.
        liquid_bridge`: rings in ``z = 0`` and ``z = separation``, ``resolution`` the 1->4
        refinements).
    volume : float
        The liquid between the planes (2D: the whole bridge's area; the half scene holds half).
    separation : float
        The distance between the planes.
    radius : float, default 1.0
        The rings' radius (2D: the half-width between the contact points).
    tension : float, default 1.0
        Surface tension.
    resolution : int, optional
        Edges of the interface: default 64 for ``"linear"``, the element's default for ``"arc"``.
    element : {"linear", "arc"}, default "linear"
        Straight or circular-arc edges (:func:`with_builder_element`).

    Returns
    -------
    Scene
        The half bridge (landmarks ``bottom`` and ``top``, one body ``bridge``).

    Raises
    ------
    ValueError
        An unknown model or element, a value out of range, or a volume the parabolic guess
        cannot hold without crossing the axis.
    """
    if model == "surface":
        return _surface_builder("liquid_bridge", element, volume=volume, separation=separation,
                                radius=radius, tension=tension, resolution=resolution)
    check_model(model)
    if element_for(model, element).n_dofs:
        return with_builder_element(
            lambda n: liquid_bridge(model, volume=volume, separation=separation, radius=radius,
                                    tension=tension, resolution=n), model, element, resolution)
    n = check_resolution(64 if resolution is None else resolution)
    volume = check_positive("volume", volume)
    H = check_positive("separation", separation)
    R = check_positive("radius", radius)
    tension = check_positive("tension", tension)
    v = volume / 2 if model == "string" else volume
    # x(y) = R + b * 4 t (1 - t), t = y / H: the content between it and the axis is
    # 2D  H (R + 2 b / 3);  axisymmetric  pi H (R^2 + 4 R b / 3 + 8 b^2 / 15)
    if model == "string":
        b = 1.5 * (v / H - R)
    else:
        qa, qb, qc = 8.0 / 15.0, 4.0 * R / 3.0, R * R - v / (np.pi * H)
        b = (-qb + np.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa) if qb * qb >= 4 * qa * qc \
            else None
    if b is None or R + b <= 0.05 * R:
        raise validation.InputError(
            f"liquid_bridge: volume = {volume!r} is too small for rings of radius {R!r} "
            f"{H!r} apart: the bridge's guess would cross the axis")
    t = np.linspace(0.0, 1.0, n + 1)
    verts = np.column_stack([R + b * 4 * t * (1 - t), H * t])
    verts[0], verts[-1] = (R, 0.0), (R, H)
    edges = np.column_stack([np.arange(n), np.arange(1, n + 1)])
    fixed = np.zeros(n + 1, bool)
    fixed[[0, n]] = True
    if model == "string":
        def plate(x, y):
            return x * y
    else:
        def plate(x, y):
            return np.pi * x * x * y
    verts = roundoff.coordinates(verts)     # LISFEM_PERTURB (off by default)
    return Scene(model=model, vertices=verts, edges=edges, tensions=np.full(n, float(tension)),
                 fixed=fixed, vertex_constraints=tuple(() for _ in range(n + 1)),
                 bodies=(Body("bridge", tuple(range(n)), (1,) * n, v),),
                 point_terms=(PointTerm("top plate", (n,), (1.0,), plate, body="bridge"),),
                 interface_names=("surface",), landmarks=dict(bottom=0, top=n),
                 metadata=dict(kind="liquid_bridge", model=model, volume=volume, separation=H,
                               radius=R, tension=tension),
                 parameters=dict(volume=volume, tension=tension),
                 laws={"tension/surface": lambda p, xp: 1.0 * p["tension"],
                       "target/bridge": lambda p, xp: (0.5 if model == "string" else 1.0)
                       * p["volume"]})
