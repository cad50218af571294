"""Exact drops under gravity: the Young-Laplace equation shot from the apex (reference layer).

Plain NumPy/SciPy, independent of the finite-element solver (like :mod:`lisfem.exact.reference`). One
ODE serves both problems and both models:

* :func:`sessile_drop_gravity`: a drop on the flat substrate ``y = 0`` with Young angle
  ``theta_young``, given volume and ``bond = density * gravity / tension`` (per unit length
  squared, in the scene's length unit: a scene with tension, density and gravity has this
  ``bond``);
* :func:`pendant_drop_exact`, :func:`pendant_drop_branch`, :func:`pendant_drop_fold`: a drop
  hanging below a ring (2D: a slot) of radius ``R`` in the plane ``y = 0``, its contact line
  pinned on the ring, with Bond number ``bond = rho g R^2 / gamma``. Its volume has a largest
  value along the branch (the fold, where stability at fixed volume is lost).
  :func:`pendant_profile_points` and :func:`sessile_profile_points` sample the exact profiles
  (synthetic measurements for fits).

The shooting frame (both problems): the apex at the origin, the profile descending from it, arc
length ``s``, ``psi`` the tangent's angle below the horizontal (0 at the apex), ``d`` the depth
below the apex. The Laplace law with hydrostatic pressure is

    dpsi/ds = c0 + q d - k sin(psi) / r,     dr/ds = cos(psi),   dd/ds = sin(psi)

with ``k = 1`` (axisymmetric: the azimuthal curvature ``sin(psi)/r``) or ``k = 0`` (2D),
``c0 = 2 b`` (axisymmetric) or ``b`` (2D) for apex curvature ``b``, and ``q = rho g / gamma``
for a sessile drop (pressure grows with depth). A pendant drop is the same profile mirrored
(``y -> -y``: its apex is the lowest point, and ``d`` its height above the apex) with ``q =
-rho g / gamma``. At ``r = 0`` the limit ``sin(psi)/r = dpsi/ds`` gives ``dpsi/ds = (c0 + q
d)/2``. Integrated by ``scipy.integrate.solve_ivp`` (DOP853, relative tolerance 1e-11), with
the volume (axisymmetric: ``pi r^2 dd``; 2D: the whole area, ``2 r dd``), the surface measure
and the gravity moment as extra components.

Pressures are Lagrange multipliers ``P = dE/dV`` as the solver reports them (the liquid's
pressure at ``y = 0`` relative to the gas): ``gamma (kappa_1 + kappa_2) = P - rho g y`` on the
surface, so ``P = gamma c0 + rho g h`` at a sessile apex of height ``h`` and ``P = gamma c0 -
rho g h`` at a pendant apex at ``y = -h``. Energies are ``gamma * surface + rho g * integral
of y dV`` (sessile: ``- gamma cos(theta) * wetted measure`` besides); 2D quantities are the whole
drop's (lisfem's 2D builders are half scenes: half the area, half the energy). Angles are
radians.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy import integrate, optimize

__all__ = ["Profile", "shoot", "SessileGravitySolution", "sessile_drop_gravity",
           "PendantSolution", "PendantFold", "pendant_drop_exact", "pendant_drop_branch",
           "pendant_drop_fold", "PendantShape", "pendant_shape", "pendant_profile_points",
           "sessile_profile_points"]

RTOL = 1e-11


def _check_model(model):
    if model not in ("string", "axisymmetric"):
        raise ValueError(f"model must be 'string' or 'axisymmetric', not {model!r}")
    return model == "axisymmetric"


@dataclass(frozen=True)
class Profile:
    """One shot profile (shooting frame, see the module docstring) at its end point ``s``.

    r, d, psi   radius, depth below the apex, tangent angle below the horizontal
    volume      enclosed between the apex plane and depth d (2D: whole area)
    surface     the surface's measure (axisymmetric: area; 2D: the whole curve's length)
    moment      integral of d dV (the gravity moment about the apex plane)
    s           arc length from the apex (one side)
    """

    r: float
    d: float
    psi: float
    volume: float
    surface: float
    moment: float
    s: float


def _rhs(axi, c0, q):
    def f(s, u):
        r, d, psi = u[0], u[1], u[2]
        curv = c0 + q * d
        if axi:
            dpsi = 0.5 * curv if r <= 0.0 else curv - math.sin(psi) / r
            dv = math.pi * r * r * math.sin(psi)
            da = 2 * math.pi * r
        else:
            dpsi = curv
            dv = 2 * r * math.sin(psi)
            da = 2.0
        return [math.cos(psi), math.sin(psi), dpsi, dv, da, d * dv]
    return f


def shoot(model: str, apex_curvature: float, q: float, *, s_max: float, events=None):
    """Integrate the profile from the apex (``b = apex_curvature``, ``q`` signed, see the module
    docstring) up to arc length ``s_max`` or a terminal event (``events(s, u)`` on the state
    ``(r, d, psi, volume, surface, moment)``). Returns the ``solve_ivp`` result."""
    axi = _check_model(model)
    c0 = (2.0 if axi else 1.0) * apex_curvature
    return integrate.solve_ivp(_rhs(axi, c0, q), (0.0, s_max), [0.0] * 6, method="DOP853",
                               rtol=RTOL, atol=1e-14, events=events)


def _profile_at_event(sol) -> Profile:
    for ts, ys in zip(sol.t_events or (), sol.y_events or ()):
        if len(ts):
            u = ys[0]
            return Profile(*u[:6], s=float(ts[0]))
    raise _NoEvent(sol.message)


class _NoEvent(RuntimeError):
    pass


def _terminal(fun, direction=0):
    fun.terminal = True
    fun.direction = direction
    return fun


# --- sessile drop -----------------------------------------------------------------------------

@dataclass(frozen=True)
class SessileGravitySolution:
    """A sessile drop under gravity (``y = 0`` the substrate, apex on the axis at ``height``).

    apex_curvature   b (1/length); contact_radius (2D: half-width); height; pressure (the
    multiplier P = dE/dV); surface (axisymmetric area; 2D whole length); energy (whole drop);
    the inputs volume, theta_young, bond (rho g / gamma), tension, model.
    """

    model: str
    volume: float
    theta_young: float
    bond: float
    tension: float
    apex_curvature: float
    contact_radius: float
    height: float
    pressure: float
    surface: float
    energy: float


def _sessile_profile(model, b, q, theta) -> Profile:
    hit = _terminal(lambda s, u: u[2] - theta, 1)
    # the profile turns through theta within a few capillary lengths or radii
    s_max = 50.0 * (1.0 / b + (1.0 / math.sqrt(q) if q > 0 else 0.0)) + 10.0
    return _profile_at_event(shoot(model, b, q, s_max=s_max, events=[hit]))


def sessile_drop_gravity(model: str, *, volume: float, theta_young: float, bond: float,
                         tension: float = 1.0) -> SessileGravitySolution:
    """The sessile drop of ``volume`` (2D: whole area) with Young angle ``theta_young`` in
    ``(0, pi)`` under gravity ``bond = density * gravity / tension >= 0`` (per length^2).

    The apex curvature is found by Brent's method on the shot volume, which falls monotonically
    as the apex curvature grows; ``bond = 0`` gives the spherical cap (circular arc) of
    :mod:`lisfem.exact.reference`, a check of this code.
    """
    axi = _check_model(model)
    if not (volume > 0 and math.isfinite(volume)):
        raise ValueError(f"volume must be positive and finite, got {volume!r}")
    if not 0.0 < theta_young < math.pi:
        raise ValueError(f"theta_young must lie in (0, pi), got {theta_young!r}")
    if not (bond >= 0 and math.isfinite(bond)):
        raise ValueError(f"bond must be >= 0 and finite, got {bond!r}")
    q = float(bond)

    def excess(log_b):
        return math.log(_sessile_profile(model, math.exp(log_b), q, theta_young).volume
                        / volume)

    L = volume ** (1 / 3 if axi else 1 / 2)       # the drop's size
    lo, hi = math.log(0.01 / L), math.log(100.0 / L)
    while excess(lo) < 0:
        lo -= 2.0
    while excess(hi) > 0:
        hi += 2.0
    log_b = optimize.brentq(excess, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=200)
    b = math.exp(log_b)
    p = _sessile_profile(model, b, q, theta_young)
    h = p.d
    c0 = (2.0 if axi else 1.0) * b
    wetted = math.pi * p.r ** 2 if axi else 2.0 * p.r
    # integral of y dV with y = h - d
    grav = q * (h * p.volume - p.moment)
    energy = tension * (p.surface - math.cos(theta_young) * wetted + grav)
    return SessileGravitySolution(model, float(volume), float(theta_young), q, float(tension),
                                  b, p.r, h, tension * (c0 + q * h), p.surface, energy)


# --- pendant drop ------------------------------------------------------------------------------

@dataclass(frozen=True)
class PendantSolution:
    """A pendant drop on the ring ``r = radius`` at ``y = 0``, apex at ``y = -height``.

    pressure: the multiplier P = dE/dV (gamma = 1); contact_angle: the tangent's angle at the
    ring measured from the horizontal (above pi/2 once the drop bulges wider than the ring);
    surface (axisymmetric area, 2D whole length); energy = surface + bond/R^2 * integral y dV
    (whole drop, gamma = 1); volume (2D: whole area).
    """

    model: str
    bond: float
    radius: float
    volume: float
    height: float
    apex_curvature: float
    pressure: float
    contact_angle: float
    surface: float
    energy: float


def _pendant_at(model, b, q, h) -> Profile:
    hit = _terminal(lambda s, u: u[1] - h, 1)
    return _profile_at_event(shoot(model, b, q, s_max=20.0 * (h + 1.0) + 20.0 / b,
                                   events=[hit]))


def _pendant_solution(model, bond, R, h, b) -> PendantSolution:
    axi = model == "axisymmetric"
    q = -bond / R ** 2
    p = _pendant_at(model, b, q, h)
    c0 = (2.0 if axi else 1.0) * b
    # real frame: y = d - h (the apex at -h); integral y dV = M - h V
    grav = bond / R ** 2 * (p.moment - h * p.volume)
    return PendantSolution(model, float(bond), float(R), p.volume, h, b,
                           c0 - bond / R ** 2 * h, p.psi, p.surface, p.surface + grav)


def _solve_b(model, q, R, h, b0):
    """Apex curvature of the pendant profile through the ring at depth ``h`` (from ``b0``)."""
    def miss(b):
        if b <= 0:
            return -R
        try:
            return _pendant_at(model, b, q, h).r - R
        except _NoEvent:
            return -R
    return optimize.newton(miss, b0, tol=1e-14, maxiter=100, rtol=1e-14)


def pendant_drop_branch(model: str = "axisymmetric", *, bond: float, radius: float = 1.0,
                        height_max: float | None = None, steps: int = 24):
    """The branch of pendant drops from flat towards depth ``height_max`` (default ``3
    radius``), as a list of :class:`PendantSolution` at ``steps`` equally spaced apex depths, by
    continuation in the depth ``h`` (each ``h`` solved for the apex curvature by the secant
    method from the extrapolated previous one). The depth grows monotonically along the
    branch, through the fold in volume; the list ends once the volume has fallen to 80% of its
    largest (or where, past the fold, no profile reaches the ring: its neck closes)."""
    return list(_branch(model, float(bond), float(radius),
                        None if height_max is None else float(height_max), int(steps)))


@functools.lru_cache(maxsize=64)
def _branch(model, bond, radius, height_max, steps):
    """The pendant branch's profiles (see :func:`pendant_drop_branch`; cached)."""
    _check_model(model)
    R = float(radius)
    if not (bond > 0 and math.isfinite(bond)):
        raise ValueError(f"bond must be positive and finite, got {bond!r}")
    if not R > 0:
        raise ValueError(f"radius must be positive, got {radius!r}")
    q = -bond / R ** 2
    h_max = 3.0 * R if height_max is None else float(height_max)
    hs = np.linspace(h_max / steps, h_max, steps)
    out, bs = [], []
    for h in hs:
        if len(bs) >= 2:
            b0 = 2 * bs[-1] - bs[-2]
        else:   # a shallow circular cap through the ring: curvature 2h/(R^2 + h^2)
            b0 = 2 * h / (R * R + h * h)
        try:
            b = _solve_b(model, q, R, h, b0)
            sol = _pendant_solution(model, bond, R, h, b)
        except (RuntimeError, _NoEvent):
            if len(out) > 2 and out[-1].volume < out[-2].volume:
                break        # past the fold: the neck closes before depth h
            raise
        if len(out) > 2 and out[-1].volume < out[-2].volume and sol.volume > out[-1].volume:
            break            # a turn back up: another branch (a second bulge)
        bs.append(b)
        out.append(sol)
        if sol.volume < 0.8 * max(s.volume for s in out):
            break            # well past the fold
    return tuple(out)


@dataclass(frozen=True)
class PendantFold:
    """The largest volume of the pendant-drop branch (the fold) and the drop there."""

    volume: float
    height: float
    pressure: float
    solution: PendantSolution


def _volume_of_height(model, bond, R, branch):
    hs = np.array([s.height for s in branch])
    bs = np.array([s.apex_curvature for s in branch])
    q = -bond / R ** 2

    def vol(h):
        b0 = float(np.interp(h, hs, bs)) if h >= hs[0] else 2 * h / (R * R + h * h)
        b = _solve_b(model, q, R, h, b0)
        return _pendant_at(model, b, q, h).volume, b
    return vol


@functools.lru_cache(maxsize=64)
def pendant_drop_fold(model: str = "axisymmetric", *, bond: float,
                      radius: float = 1.0) -> PendantFold:
    """The fold of the pendant-drop branch: its largest volume (relative accuracy ~1e-11),
    found by Brent's method on the volume as a function of the apex's depth."""
    R = float(radius)
    branch = pendant_drop_branch(model, bond=bond, radius=R)
    vols = [s.volume for s in branch]
    k = int(np.argmax(vols))
    if k == 0 or k == len(vols) - 1:
        raise RuntimeError(f"no fold of the pendant branch up to depth {branch[-1].height}")
    vol = _volume_of_height(model, bond, R, branch)
    res = optimize.minimize_scalar(lambda h: -vol(h)[0],
                                   bracket=(branch[k - 1].height, branch[k].height,
                                            branch[k + 1].height),
                                   tol=1e-7)
    h = float(res.x)
    V, b = vol(h)
    sol = _pendant_solution(model, bond, R, h, b)
    return PendantFold(V, h, sol.pressure, sol)


def pendant_drop_exact(model: str = "axisymmetric", *, bond: float, volume: float,
                       radius: float = 1.0, branch: str = "stable") -> PendantSolution:
    """The pendant drop of ``volume`` (2D: whole area) on the ring of ``radius``: on the
    ``"stable"`` branch (depth below the fold's) or the ``"unstable"`` one (beyond it, up to a
    depth of 3 radii). ValueError above the fold's volume (no equilibrium)."""
    R = float(radius)
    fold = pendant_drop_fold(model, bond=bond, radius=R)
    if not volume > 0:
        raise ValueError(f"volume must be positive, got {volume!r}")
    if volume > fold.volume:
        raise ValueError(f"no pendant drop of volume {volume!r} at bond {bond!r}: the largest "
                         f"is {fold.volume:.12g} (the fold, apex depth {fold.height:.6g})")
    br = pendant_drop_branch(model, bond=bond, radius=R)
    vol = _volume_of_height(model, bond, R, br)
    if branch == "stable":
        lo, hi = 1e-3 * br[0].height, fold.height
    elif branch == "unstable":
        lo, hi = fold.height, br[-1].height
        if vol(hi)[0] > volume:
            raise ValueError(f"the unstable branch reaches volume {volume!r} beyond depth {hi}")
    else:
        raise ValueError(f"branch must be 'stable' or 'unstable', not {branch!r}")
    h = optimize.brentq(lambda h: vol(h)[0] - volume, lo, hi, xtol=1e-13, rtol=1e-13)
    return _pendant_solution(model, bond, R, h, vol(h)[1])


@dataclass(frozen=True)
class PendantShape:
    """The pendant-drop method's diameters of an exact pendant drop (lengths as the drop's;
    2D: widths).

    equatorial_diameter  ``d_e``: the diameter where the tangent first turns vertical (the
                         equator), or the ring's when the profile widens all the way up to it
    equator_height       height of the equator above the apex
    selected_diameter    ``d_s``: the diameter at height ``d_e`` above the apex (None when the
                         drop is shorter than ``d_e``)
    shape_factor         ``S = d_s / d_e`` (Andreas, Hauser and Tucker), or None
    neck_diameter        the diameter at the ring (``2 radius``)
    """

    equatorial_diameter: float
    equator_height: float
    selected_diameter: float | None
    shape_factor: float | None
    neck_diameter: float


def pendant_shape(solution: PendantSolution) -> PendantShape:
    """The diameters of the pendant-drop method for an exact :class:`PendantSolution`: its
    profile shot again from the apex (the same ``solve_ivp`` settings), the equator where the
    tangent turns vertical (``psi = pi/2``, a terminal event before the ring), the selected
    plane where the height above the apex reaches ``d_e``."""
    model, R, h = solution.model, solution.radius, solution.height
    q = -solution.bond / R ** 2
    b = solution.apex_curvature
    s_max = 20.0 * (h + 1.0) + 20.0 / b
    ring = _terminal(lambda s, u: u[1] - h, 1)
    vertical = _terminal(lambda s, u: math.cos(u[2]), -1)
    sol = shoot(model, b, q, s_max=s_max, events=[vertical, ring])
    if len(sol.t_events[0]):
        u = sol.y_events[0][0]
        r_e, d_e_height = float(u[0]), float(u[1])
    else:                                       # the profile widens up to the ring
        r_e, d_e_height = float(R), float(h)
    d_e = 2.0 * r_e
    r_s = None
    if d_e <= h:
        at = _terminal(lambda s, u: u[1] - d_e, 1)
        r_s = float(_profile_at_event(shoot(model, b, q, s_max=s_max, events=[at])).r)
    return PendantShape(d_e, d_e_height, None if r_s is None else 2.0 * r_s,
                        None if r_s is None else 2.0 * r_s / d_e, 2.0 * float(R))


def pendant_profile_points(model: str = "axisymmetric", *, bond: float, volume: float,
                           n: int, radius: float = 1.0, branch: str = "stable") -> np.ndarray:
    """``n`` points of the exact pendant profile of :func:`pendant_drop_exact`, in the scene's
    frame (``(r, y)``: the ring at ``(radius, 0)``, the apex at ``(0, -height)``), equally
    spaced in arc length from the apex (the first point) to the ring (the last).

    Integrated by the same ODE (DOP853, relative tolerance 1e-11), evaluated at the points;
    ``(n, 2)`` array of float."""
    n = int(n)
    if n < 2:
        raise ValueError(f"n must be at least 2, got {n!r}")
    sol = pendant_drop_exact(model, bond=bond, volume=volume, radius=radius, branch=branch)
    R = float(radius)
    q = -float(bond) / R ** 2
    end = _pendant_at(model, sol.apex_curvature, q, sol.height)
    x, y = _profile_arc(model, sol.apex_curvature, q, end.s, n, "pendant")
    return np.column_stack([x, y - sol.height])


def _profile_arc(model: str, apex_curvature: float, q: float, length: float, n: int,
                 what: str):
    """``(x, y)``: ``n`` points of the profile shot from the apex, equally spaced in arc length
    over ``[0, length]`` (the ODE and settings of the exact solutions; ``what`` names the
    profile in the error)."""
    axi = model == "axisymmetric"
    c0 = (2.0 if axi else 1.0) * apex_curvature
    s = np.linspace(0.0, length, n)
    out = integrate.solve_ivp(_rhs(axi, c0, q), (0.0, length), [0.0] * 6, method="DOP853",
                              rtol=RTOL, atol=1e-14, t_eval=s)
    if not out.success:        # pragma: no cover - the same integration succeeded before
        raise RuntimeError(f"the {what} profile's integration failed: {out.message}")
    return out.y[0], out.y[1]


def sessile_profile_points(model: str = "axisymmetric", *, volume: float, theta_young: float,
                           bond: float, n: int) -> np.ndarray:
    """``n`` points of the exact sessile profile of :func:`sessile_drop_gravity`, in the scene's
    frame (``(r, y)``: the apex at ``(0, height)``, the contact line at ``(contact_radius,
    0)``), equally spaced in arc length from the apex (the first point) to the contact line (the
    last). The same ODE and settings; ``(n, 2)`` array of float."""
    n = int(n)
    if n < 2:
        raise ValueError(f"n must be at least 2, got {n!r}")
    sol = sessile_drop_gravity(model, volume=volume, theta_young=theta_young, bond=bond)
    q = float(bond)
    end = _sessile_profile(model, sol.apex_curvature, q, float(theta_young))
    x, y = _profile_arc(model, sol.apex_curvature, q, end.s, n, "sessile")
    return np.column_stack([x, sol.height - y])
