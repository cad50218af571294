"""What is measured on the classic drops of :mod:`lisfem.exact.catalogue`, from a solution.

Both models; lengths in the scene's units, angles in radians, 2D quantities those of the whole
drop (lisfem's 2D builders are half scenes: diameters are twice the half scene's
``x``, the volume twice the half scene's area, the area twice the curve's length).

:func:`measure_sessile` (``sessile_drop``, with or without gravity): ``apex_height`` (the apex
landmark's ``y``), ``contact_radius`` (the contact landmark's ``x``; 2D the half-width),
``theta_contact`` (through the drop, at the contact line), ``enclosed_volume``,
``surface_area`` (the drop-gas interface: axisymmetric its area, 2D its whole length). The
names are apart from the builders' ``volume`` argument, which a sweep's parameter column holds.

:func:`measure_pendant` (``pendant_drop``): ``height`` (ring plane minus apex), ``equatorial_
diameter`` ``d_e`` (at the equator: the first vertical tangent), ``neck_diameter`` (the diameter at the ring, the
attachment: the ring's own for a pinned drop), ``shape_factor`` ``S = d_s / d_e`` with ``d_s``
the diameter at height ``d_e`` above the apex (Andreas, Hauser and Tucker's pendant-drop
method; None when the drop is shorter than ``d_e``), ``enclosed_volume``,
``surface_area``.

:func:`measure_bridge` (``liquid_bridge``): ``neck_radius`` (the narrowest radius between
the rings, 2D the half-width: the minimum of the cubic through the four points around the
narrowest one; an end when the bridge widens from the rings), ``enclosed_volume``,
``surface_area``.

:func:`measure_bubble` (``free_bubble``): ``radius`` (a least-squares circle fit of the curve's
points: the bubble's circle in 2D, the sphere's meridian axisymmetric), ``enclosed_volume``,
``surface_area``.

How the local quantities are read off the discrete curve (second order on straight edges,
like the energy, so Richardson extrapolation applies to them):

- the contact angle: straight edges, the tangent at the contact vertex of the quadratic through
  it and the next two vertices (chord-length parameter); arc edges, the tangent of the
  element's own arc at the contact (as ``theta_app`` of the LIS droplet on arcs);
- the equator (the first vertical tangent from the apex, where ``x`` stops growing; the ring
  when ``x`` grows all the way up to it): the maximum of the cubic ``x(y)`` through the four
  points around the point where ``x`` peaks;
- ``x`` at a height: the cubic ``x(y)`` through the four points around it.

Cubics, not parabolas: a parabola's interpolation error is O(h^3) and changes with where the
height falls between the vertices, which made the shape factor converge irregularly (observed
orders 1.5-1.8 on 32-512 edges, and an error bar 0.8 times the true error at 256); the cubic's
O(h^4) leaves the discretisation's smooth O(h^2).

On arc edges the points are taken along the arcs
(:func:`lisfem.mesh.curve_geometry.path_points`). The helpers take ``xp`` (NumPy or
``jax.numpy``) so :mod:`lisfem.exact.differentiable` differentiates the same formulas.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from lisfem.mesh.curve_geometry import fit_circle, interface_path, path_points, start_tangent

#: the ``kind`` a catalogue builder writes into ``scene.metadata``
SESSILE, PENDANT, BUBBLE, BRIDGE = "sessile_drop", "pendant_drop", "free_bubble", "liquid_bridge"


# --- the formulas (NumPy or JAX) ------------------------------------------------------------

def end_tangent(p0, p1, p2, xp=np):
    """Unit tangent at ``p0`` of the quadratic through ``p0, p1, p2`` (chord-length parameter),
    pointing towards ``p1``: second order in the edge length."""
    s1 = xp.sqrt(xp.sum((p1 - p0) ** 2))
    s2 = s1 + xp.sqrt(xp.sum((p2 - p1) ** 2))
    t = (-(1 / s1 + 1 / s2) * p0 + s2 / (s1 * (s2 - s1)) * p1
         - s1 / (s2 * (s2 - s1)) * p2)
    return t / xp.sqrt(xp.sum(t * t))


def angle_through_drop(t, xp=np):
    """The angle (radians) between the substrate towards the drop (``-x``) and the tangent
    ``t`` leaving the contact along the interface: the contact angle through the drop."""
    return xp.arctan2(t[1], -t[0])


def cubic(ys, xs, xp=np):
    """``(c, y0, scale)``: the cubic ``x(y) = c0 + c1 u + c2 u^2 + c3 u^3``, ``u = (y - y0) /
    scale``, through the four points ``(ys[i], xs[i])`` (centred and scaled for conditioning)."""
    y0 = ys[1]
    scale = ys[2] - ys[1]
    u = (ys - y0) / scale
    A = xp.stack([u ** 0, u, u ** 2, u ** 3], axis=1)
    return xp.linalg.solve(A, xs), y0, scale


def cubic_at(ys, xs, y, xp=np):
    """The cubic ``x(y)`` through four points, at ``y`` (interpolation error O(h^4))."""
    c, y0, scale = cubic(ys, xs, xp)
    u = (y - y0) / scale
    return c[0] + u * (c[1] + u * (c[2] + u * c[3]))


def cubic_peak(ys, xs, xp=np):
    """The local maximum of the cubic ``x(y)`` through four points: the root of ``x'(y)``
    with ``x'' < 0`` (``u = c1 / (sqrt(c2^2 - 3 c1 c3) - c2)``, stable as ``c3 -> 0``)."""
    c, y0, scale = cubic(ys, xs, xp)
    u = c[1] / (xp.sqrt(c[2] ** 2 - 3 * c[1] * c[3]) - c[2])
    return c[0] + u * (c[1] + u * (c[2] + u * c[3]))


def peak_window(P) -> int | None:
    """The first index ``j`` of the four profile points ``P[j:j+4]`` around the equator (from
    the apex: the first point after which ``x`` falls, with its two neighbours and the next
    point on the side of the parabola's vertex), or None when ``x`` grows all the way (the
    widest point is the last) or the equator is too near an end for four points."""
    fall = np.flatnonzero(np.diff(P[:, 0]) < 0)
    if not len(fall) or fall[0] == 0:
        return None
    k = int(fall[0])
    x0, x2 = P[k - 1, 0], P[k + 1, 0]
    y0, y1, y2 = P[k - 1, 1], P[k, 1], P[k + 1, 1]
    # the parabola's vertex lies towards the larger neighbour
    j = k - 1 if x2 >= x0 else k - 2
    if y1 == y0 or y2 == y1 or j < 0 or j + 4 > len(P):
        return None
    return j


def height_window(P, y) -> int | None:
    """The first index ``j`` of the four points ``P[j:j+4]`` whose cubic interpolates at height
    ``y`` (two below, two at or above it, kept off the ends), or None above the curve. The
    path's heights must grow from ``P[0]`` up to ``y``."""
    above = np.flatnonzero(P[:, 1] >= y)
    if not len(above) or len(P) < 4:
        return None
    return int(min(max(above[0] - 2, 0), len(P) - 4))


# --- the scenes ----------------------------------------------------------------------------

def kind_name(scene) -> str | None:
    """The catalogue kind of a scene: ``scene.metadata["kind"]`` from a builder, or for a
    datafile (no ``kind``) with exactly the landmarks ``apex`` and ``contact`` on one body and one
    interface, joined by one curve, ``pendant_drop`` when the contact vertex is fixed (pinned on
    a ring) and ``sessile_drop`` otherwise; None for any other scene."""
    md = scene.metadata
    if md.get("kind") is not None:
        return md["kind"] if md["kind"] in (SESSILE, PENDANT, BUBBLE, BRIDGE) else None
    if set(scene.landmarks) != {"apex", "contact"} or len(scene.bodies) != 1 \
            or len(scene.interface_names) != 1:
        return None
    apex, contact = int(scene.landmarks["apex"]), int(scene.landmarks["contact"])
    try:      # one curve from the contact to the apex, or no drop to measure
        path = profile_path(scene, contact)
    except (ValueError, IndexError):
        return None
    if len(path) < 2 or int(path[-1]) != apex:
        return None
    return PENDANT if bool(np.asarray(scene.fixed)[contact]) else SESSILE


def profile_path(scene, start: int) -> np.ndarray:
    """The vertices of the scene's one curve walked from ``start`` (a landmark)."""
    return interface_path(scene, scene.interface_names[0], int(start))


def whole(scene) -> float:
    """2 in 2D (the builders' half scenes: the whole drop's quantities), 1 axisymmetric."""
    return 2.0 if scene.model == "string" else 1.0


def body_volume(scene) -> float:
    """The scene's one body's volume (2D: the whole drop's area), by the elements' formulas."""
    from lisfem.model.integrals import body_volumes
    return whole(scene) * abs(float(body_volumes(scene)[scene.bodies[0].name]))


def interface_area(scene) -> float:
    """The curve's measure with tension 1 (axisymmetric: area of revolution; 2D: the whole
    drop's length)."""
    from lisfem.model.builtin_terms import LineTension
    ones = replace(scene, tensions=np.ones(scene.n_edges))
    return whole(scene) * LineTension.of(ones, per_edge=True).value(ones)


def _finite_pressures(solution):
    for name, p in dict(getattr(solution, "pressures", {}) or {}).items():
        if not np.isfinite(float(p)):
            raise ValueError(f"non-finite pressure of body {name!r} ({p}): nothing to measure "
                             f"(a solve that diverged?)")


def _on_surface(cls, values: dict):
    """``cls`` with ``values`` and None for every other field (a surface's unmeasured ones)."""
    return cls(**{f: values.get(f) for f in cls.__dataclass_fields__})


def _landmark(scene, name, kind):
    try:
        return int(scene.landmarks[name])
    except KeyError:
        raise ValueError(f"the scene has no landmark {name!r}: not a {kind} scene (a "
                         f"{kind} has the landmarks apex and contact)") from None


# --- sessile drop --------------------------------------------------------------------------

@dataclass(frozen=True)
class SessileMeasures:
    """Measured quantities of a sessile drop (lengths in scene units, the angle in radians;
    2D: the whole drop's volume and area, the half-width as ``contact_radius``).

    apex_height      the apex's height above the substrate ``y = 0``
    contact_radius   the contact line's radius (2D: half-width)
    theta_contact    through the drop, at the contact line (module docstring)
    enclosed_volume  the drop's volume (2D: its area)
    surface_area     the drop-gas interface's area (2D: its length)
    """

    apex_height: float
    contact_radius: float
    theta_contact: float
    enclosed_volume: float
    surface_area: float

    def asdict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class SurfaceSessileMeasures(SessileMeasures):
    """A sessile drop's measures on a triangulated surface: those of :class:`SessileMeasures`
    (``theta_contact`` the mean force-balance angle) and the spread of the angle along the
    contact line (:mod:`lisfem.exact.surface_measure`).

    theta_contact_spread  max - min of the contact vertices' angles (radians)
    """

    theta_contact_spread: float = 0.0


def contact_tangent(scene, path, P=None):
    """Unit tangent of the curve at ``path[0]`` along it: the element's own on arc edges,
    else :func:`end_tangent` of the first three vertices."""
    if scene.n_edge_dofs:
        return start_tangent(scene, path)
    V = np.asarray(scene.vertices) if P is None else P
    return end_tangent(V[path[0]], V[path[1]], V[path[2]])


def measure_sessile(solution) -> SessileMeasures:
    """Measure a sessile drop (:func:`lisfem.sessile_drop`, or a datafile with the landmarks
    ``apex`` and ``contact``). ``solution``: anything with ``scene`` (and ``pressures``).
    Raises ValueError without the landmarks, with fewer than two edges, or with non-finite
    pressures."""
    scene = solution.scene
    _finite_pressures(solution)
    if getattr(scene, "model", None) == "surface":     # lisfem.exact.surface_measure
        from lisfem.exact import surface_measure
        return SurfaceSessileMeasures(**surface_measure.surface_sessile(solution))
    apex, contact = _landmark(scene, "apex", SESSILE), _landmark(scene, "contact", SESSILE)
    V = np.asarray(scene.vertices)
    path = profile_path(scene, contact)
    if len(path) < 3 and not scene.n_edge_dofs:
        raise ValueError("a sessile drop of straight edges needs at least two edges to "
                         "measure its contact angle")
    t = contact_tangent(scene, path)
    return SessileMeasures(apex_height=float(V[apex, 1]), contact_radius=float(V[contact, 0]),
                           theta_contact=float(angle_through_drop(t)),
                           enclosed_volume=body_volume(scene),
                           surface_area=interface_area(scene))


# --- pendant drop --------------------------------------------------------------------------

@dataclass(frozen=True)
class PendantMeasures:
    """Measured quantities of a pendant drop (lengths in scene units; 2D: widths for
    diameters, the whole drop's volume and area).

    height               ring plane (the contact's ``y``) minus the apex's ``y``
    equatorial_diameter  ``d_e``: the diameter at the equator (module docstring)
    neck_diameter        the diameter at the ring (the attachment)
    shape_factor         ``S = d_s / d_e``, ``d_s`` the diameter at height ``d_e`` above the
                         apex; None when the drop is shorter than ``d_e``
    enclosed_volume      the drop's volume (2D: its area)
    surface_area         its surface's area (2D: its length)
    """

    height: float
    equatorial_diameter: float
    neck_diameter: float
    shape_factor: float | None
    enclosed_volume: float
    surface_area: float

    def asdict(self) -> dict:
        return asdict(self)


def pendant_points(scene):
    """``(P, path)``: the points of the profile from the apex to the contact (the vertices, or
    points along the arcs) and the vertex path."""
    path = profile_path(scene, _landmark(scene, "apex", PENDANT))
    return path_points(scene, path), path


def equatorial_radius(P) -> float:
    """Half the equatorial diameter of the profile points ``P`` (module docstring)."""
    j = peak_window(P)
    if j is None:
        return float(P[-1, 0])
    return float(cubic_peak(P[j:j + 4, 1], P[j:j + 4, 0]))


def radius_at_height(P, y) -> float | None:
    """The profile's ``x`` at height ``y`` (None above the profile)."""
    j = height_window(P, y)
    if j is None:
        return None
    return float(cubic_at(P[j:j + 4, 1], P[j:j + 4, 0], y))


def measure_pendant(solution) -> PendantMeasures:
    """Measure a pendant drop (:func:`lisfem.pendant_drop`). ``solution``: anything with
    ``scene``. Raises ValueError without the landmarks ``apex`` and ``contact``."""
    scene = solution.scene
    _finite_pressures(solution)
    if getattr(scene, "model", None) == "surface":     # lisfem.exact.surface_measure
        from lisfem.exact import surface_measure
        return _on_surface(PendantMeasures, surface_measure.surface_common(solution))
    contact = _landmark(scene, "contact", PENDANT)
    P, _path = pendant_points(scene)
    V = np.asarray(scene.vertices)
    y_apex = float(P[0, 1])
    w = 2.0       # diameters (2D: widths) are twice the half scene's radii
    r_e = equatorial_radius(P)
    r_s = radius_at_height(P, y_apex + w * r_e)
    return PendantMeasures(height=float(V[contact, 1]) - y_apex, equatorial_diameter=w * r_e,
                           neck_diameter=w * float(V[contact, 0]),
                           shape_factor=None if r_s is None else r_s / r_e,
                           enclosed_volume=body_volume(scene),
                           surface_area=interface_area(scene))


# --- free bubble ---------------------------------------------------------------------------

@dataclass(frozen=True)
class BubbleMeasures:
    """Measured quantities of a free bubble (lengths in scene units).

    radius        the least-squares circle of the curve's points (2D: the bubble; axisymmetric:
                  the meridian of the sphere)
    enclosed_volume  the enclosed area (2D), the volume (axisymmetric)
    surface_area     the length (2D), the area (axisymmetric)
    """

    radius: float
    enclosed_volume: float
    surface_area: float

    def asdict(self) -> dict:
        return asdict(self)


def bubble_points(scene) -> np.ndarray:
    """The curve's points (vertices, or along the arcs) in the order of the one chain, the
    closing point of a closed curve left out."""
    from lisfem.mesh.topology import chains
    ch = chains(scene)
    if len(ch) != 1:
        raise ValueError(f"a free bubble is one curve; this scene has {len(ch)}")
    path = np.asarray(ch[0].vertices)
    P = path_points(scene, path)
    return P[:-1] if ch[0].closed and np.allclose(P[0], P[-1]) else P


def measure_bubble(solution) -> BubbleMeasures:
    """Measure a free bubble (:func:`lisfem.free_bubble`). ``solution``: anything with
    ``scene``."""
    scene = solution.scene
    _finite_pressures(solution)
    if getattr(scene, "model", None) == "surface":     # lisfem.exact.surface_measure
        from lisfem.exact import surface_measure
        return _on_surface(BubbleMeasures, surface_measure.surface_common(solution))
    P = bubble_points(scene)
    if scene.model == "axisymmetric":       # the meridian and its mirror image: a whole circle
        P = np.concatenate([P, P[1:-1] * np.array([-1.0, 1.0])])
    _c, R = fit_circle(P)
    scale = 1.0 if scene.model == "axisymmetric" else 0.5    # a closed 2D curve is whole
    return BubbleMeasures(radius=float(R), enclosed_volume=scale * body_volume(scene),
                          surface_area=scale * interface_area(scene))


# --- liquid bridge -------------------------------------------------------------------------

@dataclass(frozen=True)
class BridgeMeasures:
    """Measured quantities of a liquid bridge (lengths in scene units).

    neck_radius      the narrowest radius between the rings (2D: half-width)
    enclosed_volume  the liquid between the planes (2D: the whole bridge's area)
    surface_area     the interface's area (2D: the whole length, both sides)
    """

    neck_radius: float
    enclosed_volume: float
    surface_area: float

    def asdict(self) -> dict:
        return asdict(self)


def bridge_points(scene) -> np.ndarray:
    """The profile's points from the bottom ring to the top one (vertices, or along arcs)."""
    return path_points(scene, profile_path(scene, _landmark(scene, "bottom", BRIDGE)))


def neck_window(P) -> int | None:
    """:func:`peak_window` of the mirrored profile: the four points around the first local
    minimum of ``x`` from the bottom, or None (the narrowest point is an end)."""
    return peak_window(P * np.array([-1.0, 1.0]))


def measure_bridge(solution) -> BridgeMeasures:
    """Measure a liquid bridge (:func:`lisfem.exact.catalogue.liquid_bridge`)."""
    scene = solution.scene
    _finite_pressures(solution)
    if getattr(scene, "model", None) == "surface":     # lisfem.exact.surface_measure
        from lisfem.exact import surface_measure
        return _on_surface(BridgeMeasures, surface_measure.surface_common(solution))
    P = bridge_points(scene)
    j = neck_window(P)
    neck = (float(min(P[0, 0], P[-1, 0])) if j is None
            else -float(cubic_peak(P[j:j + 4, 1], -P[j:j + 4, 0])))
    return BridgeMeasures(neck_radius=neck, enclosed_volume=body_volume(scene),
                          surface_area=interface_area(scene))
