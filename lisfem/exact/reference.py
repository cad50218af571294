"""Independent exact solutions of the general scenes, for validating the finite-element solver.

Closed forms of the free circle and sphere, the 2D and 3D sessile caps, a liquid in a spherical
tank without gravity (:func:`tank_lens_exact`), the liquid bridges
between two rings (the catenoid at zero pressure, the 2D circular arc), and the
constant-mean-curvature meridian (:func:`meridian_profile`), which the tests compare the solver
with. Plain NumPy/SciPy (no JAX), independent of the solver. The LIS droplet's exact references
(the 2D arcs, the axisymmetric shooting) are in :mod:`lisfem.lis.reference`; drops with gravity
in :mod:`lisfem.exact.young_laplace`.

Conventions (shared with the rest of lisfem): half scene in the plane ``x >= 0``, mirror line /
axis ``x = 0``, substrate ``y = 0``. A meridian is parametrised by arc length ``s`` with tangent
angle ``phi``: ``dx/ds = cos(phi)``, ``dy/ds = sin(phi)``; the signed in-plane curvature
``kappa = dphi/ds`` is positive when the centre is on the *left* of the direction of travel,
and the Laplace law reads ``P_left - P_right = gamma * (kappa + sin(phi)/x)`` in the
axisymmetric case (``kappa`` alone in 2D). Checked on a sphere (bottom -> top counterclockwise:
``kappa = sin(phi)/x = 1/R``) and a cylinder (``x = R`` upwards: ``kappa = 0``,
``sin(phi)/x = 1/R``). Energies are relative to the bare substrate (Young's law). Angles are
radians throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import integrate

__all__ = [
    "CircleSolution",
    "Cap2DSolution",
    "SphereSolution",
    "Cap3DSolution",
    "circle_exact",
    "cap_2d_exact",
    "sphere_exact",
    "cap_3d_exact",
    "CornerDropSolution",
    "corner_drop_exact",
    "wall_cap_exact",
    "wedge_drop_exact",
    "PlatesDropSolution",
    "plates_drop_exact",
    "TankLensSolution",
    "tank_lens_exact",
    "meridian_profile",
    "BridgeSolution",
    "catenoid_bridge",
    "arc_bridge_2d",
]

_PI = math.pi


# simple exact shapes
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CircleSolution:
    """Free closed curve of given area: radius, pressure ``gamma/R``, energy ``2 pi R gamma``."""

    area: float
    gamma: float
    radius: float
    pressure: float
    energy: float


@dataclass(frozen=True)
class Cap2DSolution:
    """2D sessile drop (whole drop): a circular arc meeting ``y = 0`` at the Young angle.

    ``energy = gamma * arc length - 2 half_width gamma cos(theta_young)`` (relative to the bare
    substrate, Young's law ``gamma_sl - gamma_sg = -gamma cos(theta_young)``).
    """

    area: float
    theta_young: float
    gamma: float
    radius: float
    pressure: float
    half_width: float
    height: float
    arc_length: float
    energy: float


@dataclass(frozen=True)
class SphereSolution:
    """Free sphere of given volume: radius, pressure ``2 gamma/R``, energy ``4 pi R^2 gamma``."""

    volume: float
    gamma: float
    radius: float
    pressure: float
    energy: float


@dataclass(frozen=True)
class Cap3DSolution:
    """3D sessile drop: spherical cap meeting ``z = 0`` at the Young angle.

    ``energy = gamma * cap area - pi contact_radius^2 gamma cos(theta_young)``.
    """

    volume: float
    theta_young: float
    gamma: float
    radius: float
    pressure: float
    contact_radius: float
    height: float
    surface_area: float
    energy: float


def circle_exact(area: float, gamma: float = 1.0) -> CircleSolution:
    """Closed curve enclosing ``area``: ``R = sqrt(area/pi)``, pressure ``gamma/R``."""
    if not area > 0:
        raise ValueError("area must be positive")
    R = math.sqrt(area / _PI)
    return CircleSolution(area, gamma, R, gamma / R, 2.0 * _PI * R * gamma)


def cap_2d_exact(area: float, theta_young: float, gamma: float = 1.0) -> Cap2DSolution:
    """2D sessile drop of (whole) ``area`` with Young angle ``theta_young`` in ``(0, pi)``.

    ``area = R^2 (theta - sin(theta) cos(theta))``; half-width ``R sin(theta)``, height
    ``R (1 - cos(theta))``, pressure ``gamma/R``.
    """
    if not area > 0:
        raise ValueError("area must be positive")
    if not (0.0 < theta_young < _PI):
        raise ValueError("theta_young must lie in (0, pi)")
    t = theta_young
    R = math.sqrt(area / (t - math.sin(t) * math.cos(t)))
    w = R * math.sin(t)
    L = 2.0 * R * t
    return Cap2DSolution(area, t, gamma, R, gamma / R, w, R * (1.0 - math.cos(t)), L,
                         gamma * L - 2.0 * w * gamma * math.cos(t))


def sphere_exact(volume: float, gamma: float = 1.0) -> SphereSolution:
    """Sphere of ``volume``: ``R = (3 V / 4 pi)^(1/3)``, pressure ``2 gamma/R``."""
    if not volume > 0:
        raise ValueError("volume must be positive")
    R = (3.0 * volume / (4.0 * _PI)) ** (1.0 / 3.0)
    return SphereSolution(volume, gamma, R, 2.0 * gamma / R, 4.0 * _PI * R * R * gamma)


def cap_3d_exact(volume: float, theta_young: float, gamma: float = 1.0) -> Cap3DSolution:
    """Spherical cap of ``volume`` with Young angle ``theta_young`` in ``(0, pi)``.

    ``V = pi R^3 (2 - 3 cos(theta) + cos(theta)^3) / 3``; contact radius ``R sin(theta)``, height
    ``R (1 - cos(theta))``, pressure ``2 gamma/R``.
    """
    if not volume > 0:
        raise ValueError("volume must be positive")
    if not (0.0 < theta_young < _PI):
        raise ValueError("theta_young must lie in (0, pi)")
    c = math.cos(theta_young)
    R = (3.0 * volume / (_PI * (1.0 - c) ** 2 * (2.0 + c))) ** (1.0 / 3.0)
    rc = R * math.sin(theta_young)
    A = 2.0 * _PI * R * R * (1.0 - c)
    return Cap3DSolution(volume, theta_young, gamma, R, 2.0 * gamma / R, rc, R * (1.0 - c), A,
                         gamma * A - _PI * rc * rc * gamma * c)


@dataclass(frozen=True)
class CornerDropSolution:
    """A drop on the floor ``z = 0`` against ``walls`` vertical walls at right angles to each
    other, wetting the floor and every wall at 90 degrees: the sphere's part ``fraction =
    2^-(walls + 1)`` (a hemisphere, a quarter sphere, an eighth sphere) about the point where the
    planes meet. ``energy = fraction 4 pi R^2 gamma`` (the wetted areas cost nothing at 90
    degrees), pressure ``2 gamma/R``."""

    volume: float
    walls: int
    gamma: float
    fraction: float
    radius: float
    pressure: float
    energy: float


def corner_drop_exact(volume: float, walls: int, gamma: float = 1.0) -> CornerDropSolution:
    """The drop of ``volume`` on the floor against ``walls`` (0, 1 or 2) perpendicular vertical
    walls, contact angle 90 degrees on each plane.

    Derivation: at 90 degrees the wetted areas cost nothing (``-gamma cos(theta) = 0``), so the
    energy is ``gamma`` times the free area alone; reflecting the drop in the floor and in each
    wall gives a closed surface of volume ``V / fraction`` and area ``A / fraction``, with
    ``fraction = 2^-(walls + 1)``, and every closed surface of that volume has at least the
    sphere's area (the isoperimetric inequality), with equality only for the sphere, which the
    reflections map to itself when it is centred on the planes' common point. So the drop is
    the sphere's part in the corner: ``V = fraction (4/3) pi R^3``, ``E = fraction 4 pi R^2
    gamma``, and by Laplace ``P = 2 gamma / R`` (also ``dE/dV``).
    """
    if not volume > 0:
        raise ValueError("volume must be positive")
    if walls not in (0, 1, 2):
        raise ValueError(f"walls must be 0, 1 or 2, not {walls!r}")
    f = 0.5 ** (walls + 1)
    R = (3.0 * volume / (4.0 * _PI * f)) ** (1.0 / 3.0)
    return CornerDropSolution(volume, walls, gamma, f, R, 2.0 * gamma / R,
                              f * 4.0 * _PI * R * R * gamma)


def wall_cap_exact(volume: float, theta: float, walls: int = 1,
                   gamma: float = 1.0) -> Cap3DSolution:
    """The drop of ``volume`` on the floor at the Young angle ``theta`` (radians) against
    ``walls`` (1 or 2) perpendicular vertical walls that it wets at 90 degrees: the part
    ``2^-walls`` (a half, a quarter) of the spherical cap of volume ``2^walls V``.

    Derivation: reflecting the drop in each wall gives a drop on the floor of volume ``2^walls
    V``, free area ``2^walls A`` and wetted area ``2^walls A_wet``, so the energies are in the
    same ratio; a wall at 90 degrees costs nothing when wetted and the reflected surface meets
    no wall, so the drop's minimum is the reflected problem's minimum, the cap
    (:func:`cap_3d_exact`), which the reflections map to itself when its axis is the walls'
    common line. Returned: the cap's fields for the drop itself (``volume``, ``surface_area``
    and ``energy`` times ``2^-walls``; ``radius``, ``pressure = 2 gamma/R``,
    ``contact_radius``, ``height`` as the cap's). With one wall the same holds for a drop
    wetting the floor at 90 degrees and the wall at ``theta`` (reflect in the floor; the
    cap then sits on the wall)."""
    if walls not in (1, 2):
        raise ValueError(f"walls must be 1 or 2, not {walls!r}")
    f = 0.5 ** walls
    c = cap_3d_exact(volume / f, theta, gamma)
    return Cap3DSolution(volume, c.theta_young, gamma, c.radius, c.pressure, c.contact_radius,
                         c.height, f * c.surface_area, f * c.energy)


def wedge_drop_exact(volume: float, wedge: float, gamma: float = 1.0) -> CornerDropSolution:
    """The drop of ``volume`` in a wedge of dihedral angle ``wedge`` (radians, in ``(0, pi]``)
    between two planes that it wets at 90 degrees: the sector of the sphere centred on the
    planes' common line, ``fraction = wedge / (2 pi)`` of it (``walls`` is 1).

    Derivation: at 90 degrees the wetted areas cost nothing, so the energy is ``gamma`` times
    the free area; a wedge of angle ``<= pi`` is a convex cone, in which the sets of least
    relative perimeter at fixed volume are the balls centred on its vertex set, cut by it (the
    isoperimetric inequality in convex cones, Lions and Pacella 1990). So ``V = fraction (4/3)
    pi R^3``, ``E = fraction 4 pi R^2 gamma`` and ``P = 2 gamma / R`` (also ``dE/dV``)."""
    if not volume > 0:
        raise ValueError("volume must be positive")
    if not 0.0 < wedge <= _PI:
        raise ValueError(f"wedge must lie in (0, pi], not {wedge!r}")
    f = wedge / (2.0 * _PI)
    R = (3.0 * volume / (4.0 * _PI * f)) ** (1.0 / 3.0)
    return CornerDropSolution(volume, 1, gamma, f, R, 2.0 * gamma / R,
                              f * 4.0 * _PI * R * R * gamma)


@dataclass(frozen=True)
class PlatesDropSolution:
    """A drop of ``volume`` between the parallel plates ``z = 0`` and ``z = gap``, wetting both
    at the Young angle ``theta`` (radians, through the liquid): an axisymmetric bridge,
    symmetric about the mid-plane. ``mid_radius``: its radius at mid-height (the neck when
    ``theta < 90`` degrees, the belly above); ``contact_radius``: the contact circles';
    ``pressure = gamma (kappa_1 + kappa_2)`` (liquid minus gas, also ``dE/dV``); ``area`` the
    free surface's; ``energy = gamma (area - 2 cos(theta) pi contact_radius^2)``."""

    volume: float
    gap: float
    theta: float
    gamma: float
    mid_radius: float
    contact_radius: float
    pressure: float
    area: float
    energy: float


def _plates_profile(r0, p, half):
    """Half the bridge of :func:`plates_drop_exact` from the mid-plane (radius ``r0``, vertical
    tangent) up to ``z = half``, reduced pressure ``p = P / gamma``: ``(psi, r, volume, area)``
    at the plate, or None if the profile turns back (``cos psi <= 0``) or reaches the axis."""
    def rhs(s, y):
        r, psi = y[0], y[2]
        return [math.sin(psi), math.cos(psi), math.cos(psi) / r - p,
                _PI * r * r * math.cos(psi), 2.0 * _PI * r]

    def top(s, y):
        return y[1] - half
    top.terminal, top.direction = True, 1

    def bad(s, y):
        return min(math.cos(y[2]), y[0] / r0) - 1e-3
    bad.terminal = True
    out = integrate.solve_ivp(rhs, (0.0, 50.0 * (half + r0)), [r0, 0.0, 0.0, 0.0, 0.0],
                              events=(top, bad), rtol=1e-12, atol=1e-14, method="DOP853")
    if not len(out.t_events[0]):
        return None
    r, z, psi, vol, area = out.y_events[0][0]
    return psi, r, vol, area


def plates_drop_exact(volume: float, gap: float, theta: float,
                      gamma: float = 1.0) -> PlatesDropSolution:
    """The drop of ``volume`` between the plates ``z = 0`` and ``z = gap`` at the Young angle
    ``theta`` (radians) on both: the axisymmetric bridge symmetric about the mid-plane.

    At 90 degrees it is the cylinder ``R = sqrt(V / (pi gap))``: area ``2 pi R gap``, pressure
    ``gamma / R``, the wetted areas costing nothing (closed form). Otherwise the Young-Laplace
    equation of the meridian, in arc length ``s`` with the tangent's angle ``psi`` from the
    ``z`` axis (``dr/ds = sin psi``, ``dz/ds = cos psi``, ``dpsi/ds = cos psi / r - P/gamma``;
    its first integral ``r cos psi - P r^2 / (2 gamma)`` is constant, a Delaunay surface), is
    integrated from the mid-plane (``psi = 0``, radius ``r0``) to the plate
    (``scipy.integrate.solve_ivp``, DOP853, ``rtol=1e-12``), and ``(r0, P)`` are found by
    ``scipy.optimize.root`` so that the plate meets it at ``psi = pi/2 - theta`` (the angle
    through the liquid) and the volume is ``volume``, from the cylinder. Between the plates at
    90 degrees the cylinder is stable for ``gap < pi R`` (the Rayleigh-Plateau mode of half a
    wavelength); the other angles are solved in the same range (the equilibrium found is the
    one continuous with the cylinder)."""
    if not (volume > 0 and gap > 0 and gamma > 0):
        raise ValueError("volume, gap and gamma must be positive")
    if not 0.0 < theta < _PI:
        raise ValueError(f"theta must lie in (0, pi), not {theta!r}")
    R = math.sqrt(volume / (_PI * gap))
    if abs(theta - _PI / 2) < 1e-15:
        area = 2.0 * _PI * R * gap
        return PlatesDropSolution(volume, gap, theta, gamma, R, R, gamma / R, area, gamma * area)
    from scipy import optimize
    half = 0.5 * gap

    def resid(u):
        got = _plates_profile(u[0], u[1], half)
        if got is None:
            return [1e3, 1e3]
        psi, _, vol, _ = got
        return [psi - (_PI / 2 - theta), (2.0 * vol - volume) / volume]

    sol = optimize.root(resid, [R, 1.0 / R], method="hybr", options=dict(xtol=1e-13))
    got = _plates_profile(sol.x[0], sol.x[1], half)
    if not sol.success or got is None or max(abs(x) for x in resid(sol.x)) > 1e-10:
        raise ValueError(f"plates_drop_exact: no bridge found for volume {volume}, gap {gap}, "
                         f"theta {theta} ({sol.message})")
    psi, rc, vol, area = got
    area = 2.0 * area
    return PlatesDropSolution(volume, gap, theta, gamma, float(sol.x[0]), float(rc),
                              gamma * float(sol.x[1]), float(area),
                              float(gamma * (area - 2.0 * math.cos(theta) * _PI * rc * rc)))


@dataclass(frozen=True)
class TankLensSolution:
    """A liquid of ``volume`` in a spherical tank of radius ``tank_radius`` (centre at the
    origin, ``z`` up), wetting its wall at the contact angle ``theta`` (through the liquid),
    without gravity: its free surface is a spherical cap (a plane at 90 degrees and half full)
    spanning the contact circle at height ``z_contact`` (radius ``contact_radius``).

    ``sagitta``: the free surface's height at the axis above the contact plane (negative: it
    dips, a meniscus wetting the wall); ``curvature_radius``: the cap's radius ``a`` (signed,
    ``inf`` for a plane; > 0 when the surface bulges out of the liquid); ``pressure = 2
    gamma / a`` (the multiplier ``dE/dV``, liquid minus gas); ``energy = gamma (A_free - cos
    theta A_wet)`` (relative to the dry tank); ``energy_from_equator = energy + 2 pi R^2 gamma
    cos theta`` (relative to the tank wetted up to its equator: Surface Evolver's sphere.fe
    writes the wall energy ``-cos theta (A_wet - 2 pi R^2)``).
    """

    volume: float
    theta: float
    gamma: float
    tank_radius: float
    z_contact: float
    contact_radius: float
    sagitta: float
    curvature_radius: float
    pressure: float
    free_area: float
    wetted_area: float
    energy: float
    energy_from_equator: float


def tank_lens_exact(volume: float, theta: float, tank_radius: float = 1.0,
                    gamma: float = 1.0) -> TankLensSolution:
    """A liquid in a spherical tank at contact angle ``theta`` (radians, through the liquid),
    no gravity (:class:`TankLensSolution`; Surface Evolver's sphere.fe with ``G = 0``).

    Derivation. Without gravity the free surface has constant mean curvature and, by the
    symmetry of the tank, is a spherical cap (or a disc) on the axis, spanning the contact
    circle at height ``z0`` of radius ``rho = sqrt(R^2 - z0^2)``. In the meridian plane the
    wall's outward normal at the contact point is at the elevation ``psi = asin(z0 / R)``;
    the free surface's normal out of the liquid makes the angle ``theta`` with the wall's
    inward normal (``cos theta = -n_wall . n_free``), turned towards ``+z``: its direction
    angle is ``pi + psi - theta``. A sphere through the contact point with that normal and its
    centre on the axis has the signed radius ``a = -rho / cos(psi - theta)`` and the sagitta
    ``s = a (1 + sin(psi - theta)) = -rho tan(pi/4 + (psi - theta)/2)`` (finite for every
    ``psi`` in ``[-pi/2, pi/2]``, ``theta`` in ``(0, pi)``). The liquid is the tank's
    segment below ``z0``, ``pi (R + z0)^2 (2R - z0) / 3``, plus the cap over the contact
    plane, ``pi s (3 rho^2 + s^2) / 6`` (signed with ``s``); the volume grows from 0 to the
    tank's as ``z0`` runs from ``-R`` to ``R``, so ``z0`` is the root of ``V(z0) = volume``
    (``brentq``). Then ``A_free = pi (rho^2 + s^2)``, ``A_wet = 2 pi R (R + z0)``, and the
    pressure is the Laplace jump ``2 gamma / a`` (``dE/dV`` along the equilibria; the tests
    check both against a constrained minimisation over all caps and a finite difference).
    Half full at 90 degrees: ``z0 = 0``, the flat disc, ``E = pi R^2 gamma``, ``P = 0``.
    """
    from scipy.optimize import brentq

    R = float(tank_radius)
    if not R > 0:
        raise ValueError("tank_radius must be positive")
    if not (0.0 < volume < 4.0 / 3.0 * _PI * R ** 3):
        raise ValueError("volume must lie strictly between 0 and the tank's 4 pi R^3 / 3")
    if not (0.0 < theta < _PI):
        raise ValueError("theta must lie in (0, pi)")

    def shape(z0):
        rho = math.sqrt(max(R * R - z0 * z0, 0.0))
        g = math.asin(max(-1.0, min(1.0, z0 / R))) - theta
        s = -rho * math.tan(0.25 * _PI + 0.5 * g)
        return rho, g, s

    def vol(z0):
        rho, _, s = shape(z0)
        return _PI * (R + z0) ** 2 * (2.0 * R - z0) / 3.0 + _PI * s * (3.0 * rho * rho + s * s) / 6.0

    z0 = brentq(lambda z: vol(z) - volume, -R, R, xtol=1e-15 * R, rtol=1e-15, maxiter=500)
    rho, g, s = shape(z0)
    cg = math.cos(g)
    a = -rho / cg if cg != 0.0 else math.inf
    P = -2.0 * gamma * cg / rho
    A = _PI * (rho * rho + s * s)
    Aw = 2.0 * _PI * R * (R + z0)
    E = gamma * (A - math.cos(theta) * Aw)
    return TankLensSolution(volume, theta, gamma, R, z0, rho, s, a, P, A, Aw, E,
                            E + 2.0 * _PI * R * R * gamma * math.cos(theta))


def meridian_profile(x0: float, y0: float, phi0: float, curvature_sum: float, length: float,
                     n: int = 101, rtol: float = 1e-12, method: str = "DOP853") -> np.ndarray:
    """Integrate a constant-mean-curvature meridian ``dphi/ds = curvature_sum - sin(phi)/x``.

    ``curvature_sum = (P_left - P_right)/gamma`` (sum of the two principal curvatures, positive
    when the centre of curvature is on the left of the direction of travel). Returns an
    ``(n, 3)`` array of ``(x, y, phi)`` equally spaced in arc length over ``[0, length]``. Example:
    from ``(0+, -R)`` with ``phi0 = 0`` and ``curvature_sum = 2/R`` it traces the sphere of radius
    ``R``; from ``(R, 0)`` with ``phi0 = pi/2`` and ``curvature_sum = 1/R`` the cylinder ``x = R``.
    ``method`` is any :func:`scipy.integrate.solve_ivp` method (tests use ``"Radau"`` to
    re-integrate the reference's meridians independently of its DOP853 shots).
    """
    def rhs(s, z):
        x, y, phi = z
        if x == 0.0:  # regular limit on the axis: sin(phi)/x -> dphi/ds, so dphi/ds = c/2
            return [math.cos(phi), math.sin(phi), 0.5 * curvature_sum]
        return [math.cos(phi), math.sin(phi), curvature_sum - math.sin(phi) / x]

    if x0 == 0.0:
        if abs(math.sin(phi0)) > 1e-14:
            raise ValueError("a meridian starting on the axis must start horizontally")
    s = np.linspace(0.0, length, int(n))
    sol = integrate.solve_ivp(rhs, (0.0, length), [x0, y0, phi0], method=method, t_eval=s,
                              rtol=rtol, atol=rtol * 1e-2 * max(1.0, abs(length)))
    if not sol.success:
        raise ValueError(f"meridian integration failed: {sol.message}")
    return sol.y.T.copy()


# liquid bridges between two rings (lisfem.exact.catalogue.liquid_bridge)
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class BridgeSolution:
    """A liquid bridge between rings of ``radius`` ``separation`` apart: ``neck`` its
    narrowest radius (2D: half-width), ``volume`` (2D: the whole area), ``area`` (2D: the
    whole length), ``pressure`` (the multiplier ``dE/dV``, ``gamma = 1``)."""
    radius: float
    separation: float
    neck: float
    volume: float
    area: float
    pressure: float


def catenoid_bridge(neck: float, radius: float = 1.0) -> BridgeSolution:
    """The catenoid ``r = c cosh(z / c)`` of neck ``c`` through rings of ``radius`` at ``z =
    +-H/2``, ``H = 2 c acosh(radius / c)``: volume ``pi c^2 (H/2 + c sinh(H/c) / 2)``, area
    ``2 V / c``, pressure 0 (zero mean curvature)."""
    if not 0 < neck < radius:
        raise ValueError("the neck must lie in (0, radius)")
    c = float(neck)
    H = 2 * c * math.acosh(radius / c)
    V = _PI * c * c * (H / 2 + c * math.sinh(H / c) / 2)
    return BridgeSolution(float(radius), H, c, V, 2 * V / c, 0.0)


def arc_bridge_2d(area: float, separation: float, radius: float = 1.0) -> BridgeSolution:
    """The 2D bridge of (whole) ``area`` between the points ``(+-radius, 0)`` and ``(+-radius,
    separation)``: each side a circular arc through its two points bulging towards the mirror
    line (``area < 2 radius separation``, central angle ``phi`` in ``(0, pi]`` so that the
    neck is at mid-height), ``R_arc^2 (phi - sin phi) / 2`` the segment cut off each side,
    ``separation = 2 R_arc sin(phi / 2)``, pressure ``-1 / R_arc``."""
    from scipy import optimize
    H, R = float(separation), float(radius)
    seg = R * H - area / 2
    if not seg > 0:
        raise ValueError("arc_bridge_2d covers bridges narrower than the rectangle "
                         "(area < 2 radius separation)")

    def excess(phi):
        rho = H / (2 * math.sin(phi / 2))
        return rho * rho * (phi - math.sin(phi)) / 2 - seg

    if excess(_PI) < 0:
        raise ValueError("the arcs would turn past a half circle: the neck is not at mid-height")
    phi = optimize.brentq(excess, 1e-9, _PI, xtol=1e-15, rtol=1e-15)
    rho = H / (2 * math.sin(phi / 2))
    neck = R - rho * (1 - math.cos(phi / 2))
    return BridgeSolution(R, H, neck, float(area), 2 * rho * phi, -1.0 / rho)
