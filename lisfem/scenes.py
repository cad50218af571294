"""Scene builders: the LIS droplet and the classic exact problems.

Each builder returns a :class:`~lisfem.scene.Scene` at the requested resolution (edges per
interface, not a global edge length, so a small ridge is resolved as finely as the droplet) with
a crude initial guess; :func:`lisfem.minimize` does the rest. Every builder takes
``model="string"`` (plane curves) or ``model="axisymmetric"`` (generating curves ``(r, z)``
revolved about ``r = 0``) where both make sense.

The LIS droplet is built as a half droplet: the mirror line (2D) or axis (3D) is ``x = 0`` and
the substrate is ``y = 0``, and a wall (a one-sided constraint ``y >= 0``) for every vertex that
is not a contact point: no interface can pass below it. In 2D ``droplet_volume`` is the whole droplet's area (the half scene's
body holds half of it) and ``oil_volume`` the area of one ridge; in 3D both are full volumes (the
ridge is a ring). Pressures and every measured quantity are those of the whole droplet.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from lisfem import analytic, validation
from lisfem.scene import (Body, LevelSet, PointTerm, Scene, axis_x0, coordinate_x, disc_area,
                          substrate_y0)

AXIS = LevelSet("axis x=0", axis_x0)
SUBSTRATE = LevelSet("substrate y=0", substrate_y0)
WALL = LevelSet("substrate wall y>=0", substrate_y0, side=1)   # no interface below y = 0


def _check_model(model):
    if model not in ("string", "axisymmetric"):
        raise ValueError(f"model must be 'string' or 'axisymmetric', not {model!r}")


def _check_resolution(resolution, minimum=2, interfaces=1):
    return validation.resolution(resolution, minimum=minimum, interfaces=interfaces)


def _positive(name, value):
    return validation.volume(name, value)


def polygon_content(points: np.ndarray, model: str) -> float:
    """Content of a closed polygon (area in 2D, volume of revolution about x = 0 in 3D).

    Positive for a counter-clockwise polygon; the same integrals as :mod:`lisfem.elements`,
    in numpy, for building initial guesses.
    """
    P = np.asarray(points, dtype=float)
    x0, y0 = P[:, 0], P[:, 1]
    x1, y1 = np.concatenate([x0[1:], x0[:1]]), np.concatenate([y0[1:], y0[:1]])
    dx, dy = x1 - x0, y1 - y0
    if model == "string":
        return float(np.sum(-0.5 * (y0 + y1) * dx))
    return float(np.sum(-2 * np.pi * dx * (x0 * y0 + 0.5 * (x0 * dy + y0 * dx) + dx * dy / 3)))


def _cap_radius(volume, theta, model):
    """Radius of a cap of contact angle theta holding ``volume`` (half-area in 2D)."""
    if model == "string":
        return np.sqrt(2 * volume / (theta - np.sin(theta) * np.cos(theta)))
    c = np.cos(theta)
    return (3 * volume / (np.pi * (2 - 3 * c + c ** 3))) ** (1 / 3)


def _arc(p0, phi0, phi1, drop, n):
    """n+1 points of a circular arc from p0 leaving at angle phi0, arriving at angle phi1 after a
    height drop ``drop`` > 0 (None if no such arc runs forward)."""
    dphi = (phi1 - phi0 + np.pi) % (2 * np.pi) - np.pi
    kappa = (np.cos(phi0 + dphi) - np.cos(phi0)) / drop
    if abs(dphi) < 1e-9 or abs(kappa) < 1e-12:
        s = np.sin(phi0)
        if s >= 0:
            return None
        t = np.linspace(0, 1, n + 1)[:, None]
        return p0 + t * drop / -s * np.array([np.cos(phi0), np.sin(phi0)])
    if dphi / kappa <= 0:
        return None
    phi = phi0 + np.linspace(0, 1, n + 1) * dphi
    x = p0[0] + (np.sin(phi) - np.sin(phi0)) / kappa
    y = p0[1] - (np.cos(phi) - np.cos(phi0)) / kappa
    out = np.column_stack([x, y])
    out[-1, 1] = 0.0
    return out


_GUESS_POINTS = 32   # arc points used while sizing the initial guess (Newton fixes the rest)


def _ridge_height(oil_of, target, cap_height, R, near=None):
    """The ridge height whose initial-guess ridge holds ``target`` (None if none does).

    ``oil_of(h)`` is the guess ridge's content (None where no ridge can be drawn). With ``near``
    (the height of a previous, slightly different cap) a bracket around it is tried first;
    otherwise, or if that fails, a scan from 1e-9 R to 0.9 of the cap height brackets the
    root for ``brentq``.
    """
    def f(hh):
        return (oil_of(hh) or 0.0) - target

    if near is not None:
        lo, hi = 0.5 * near, min(2.0 * near, 0.9 * cap_height)
        flo, fhi = f(lo), f(hi)
        if oil_of(lo) is not None and flo < 0 < fhi:
            return brentq(f, lo, hi, xtol=1e-12 * lo, rtol=1e-10)
    hs = np.geomspace(1e-9 * R, 0.9 * cap_height, 40)
    vals = [oil_of(hh) for hh in hs]
    ok = [i for i, v in enumerate(vals) if v is not None and v > 0]
    if not ok or max(vals[i] for i in ok) < target:
        return None
    i_hi = next(i for i in ok if vals[i] >= target)
    lo = hs[max(ok[0], i_hi - 1)] if i_hi > ok[0] else hs[ok[0]] * 1e-3
    return brentq(f, lo, hs[i_hi], xtol=1e-12 * lo, rtol=1e-10)


def lis_droplet(model: str = "string", *, theta_o: float, theta_w: float, theta_g: float,
                theta_ow_cb: float, theta_og_cb: float, droplet_volume: float,
                oil_volume: float, resolution: int = 128) -> Scene:
    """A droplet on a liquid-infused substrate with its lubricant ridge (half scene).

    Angles in radians: the Neumann angles ``theta_o + theta_w + theta_g = 2 pi`` (each in
    ``(0, pi)``) and the Cassie-Baxter angles of the oil on the substrate under the droplet
    (``theta_ow_cb``) and under the gas (``theta_og_cb``), both measured through the oil. Tensions
    by the sine law with ``gamma_wg = 1``. Bodies ``droplet`` and ``oil``; interfaces ``wg``
    (apex -> triple point), ``ow`` (triple point -> inner contact) and ``og`` (triple point ->
    outer contact), each with ``resolution`` edges. The wetting energy relative to a gas-exposed
    substrate, ``gamma_ow cos(theta_ow_cb) * (wetted measure to a) - gamma_og cos(theta_og_cb) *
    (wetted measure to b)`` (DESIGN.md), is two point terms on the contact vertices.

    Initial guess: a cap at the vanishing-ridge angle (Eq. 2) and two circular ridge arcs leaving
    the cap at the Neumann angles and reaching the substrate at the CB angles, sized to the oil
    volume.
    """
    _check_model(model)
    n = _check_resolution(resolution, interfaces=3)
    theta_o, theta_w, theta_g = validation.neumann(theta_o, theta_w, theta_g)
    theta_ow_cb = validation.open_angle("theta_ow_cb", theta_ow_cb)
    theta_og_cb = validation.open_angle("theta_og_cb", theta_og_cb)
    droplet_volume = _positive("droplet_volume", droplet_volume)
    oil_volume = validation.volume("oil_volume", oil_volume, reference=droplet_volume)
    g_ow, g_wg, g_og = (float(t) for t in analytic.tensions_from_neumann(theta_o, theta_w, theta_g))
    cos_s = g_og * np.cos(theta_og_cb) - g_ow * np.cos(theta_ow_cb)
    if not -1 < cos_s < 1:
        raise ValueError(f"no vanishing-ridge apparent angle: cos(theta_app^S) = {cos_s:.6g} lies "
                         "outside (-1, 1) (the droplet would spread completely or detach)")
    theta_s = float(np.arccos(cos_s))
    v_drop = droplet_volume / 2 if model == "string" else droplet_volume

    def ridge(R, h, n):
        """Triple point and the two ridge arcs for a cap of radius R cut at height h."""
        yc = -R * np.cos(theta_s)
        if h - yc >= R:
            return None
        T = np.array([np.sqrt(R * R - (h - yc) ** 2), h])
        theta_t = np.pi - np.arctan2(T[0] / R, -(h - yc) / R)
        ow = _arc(T, np.pi - theta_t + theta_w, np.pi + theta_ow_cb, h, n)
        og = _arc(T, np.pi - theta_t - theta_g, -theta_og_cb, h, n)
        if ow is None or og is None or not 0 < ow[-1, 0] < og[-1, 0]:
            return None
        return T, ow, og

    def build(R, h, n=n):
        arcs = ridge(R, h, n)
        if arcs is None:
            return None
        T, ow, og = arcs
        yc = -R * np.cos(theta_s)
        ang_t = np.arctan2(T[1] - yc, T[0])
        ang = np.linspace(np.pi / 2, ang_t, n + 1)
        wg = np.column_stack([R * np.cos(ang), yc + R * np.sin(ang)])
        wg[0, 0], wg[-1] = 0.0, T
        return wg, ow, og

    def oil_of(R, h):
        g = ridge(R, h, _GUESS_POINTS)
        if g is None:
            return None
        _, ow, og = g
        return polygon_content(np.concatenate([og[::-1], ow[1:]]), model)

    R = _cap_radius(v_drop, theta_s, model)
    h = None
    for _ in range(3):
        h = _ridge_height(lambda hh: oil_of(R, hh), oil_volume, R * (1 - np.cos(theta_s)), R, h)
        if h is None:
            raise ValueError(
                f"cannot build an initial ridge holding oil_volume={oil_volume:g} next to a "
                f"droplet of volume {droplet_volume:g}: the ridge would engulf the droplet")
        wg, ow, og = build(R, h, _GUESS_POINTS)
        drop = polygon_content(np.r_[[[0.0, 0.0]], ow[::-1], wg[::-1][1:]], model)
        R_sized = R
        R *= (v_drop / drop) ** (1 / (2 if model == "string" else 3))
    wg, ow, og = build(R, h) or build(R_sized, h)

    verts = np.r_[wg, ow[1:], og[1:]]
    T, C1, C2 = n, 2 * n, 3 * n
    wg_e = [(i, i + 1) for i in range(n)]
    ow_idx = [T] + list(range(n + 1, 2 * n + 1))
    og_idx = [T] + list(range(2 * n + 1, 3 * n + 1))
    ow_e = list(zip(ow_idx[:-1], ow_idx[1:]))
    og_e = list(zip(og_idx[:-1], og_idx[1:]))
    edges = np.array(wg_e + ow_e + og_e)
    tensions = np.r_[np.full(n, g_wg), np.full(n, g_ow), np.full(n, g_og)]
    iface = np.r_[np.zeros(n, int), np.ones(n, int), np.full(n, 2)]
    E_wg, E_ow, E_og = np.arange(n), np.arange(n, 2 * n), np.arange(2 * n, 3 * n)
    bodies = (
        Body("droplet", tuple(np.r_[E_wg, E_ow]), tuple([-1] * (2 * n)), v_drop),
        Body("oil", tuple(np.r_[E_ow, E_og]), tuple([1] * n + [-1] * n), oil_volume),
    )
    wet = coordinate_x if model == "string" else disc_area
    points = (
        PointTerm("wetting under droplet", (C1,), (g_ow * np.cos(theta_ow_cb),), wet),
        PointTerm("wetting under gas", (C2,), (-g_og * np.cos(theta_og_cb),), wet),
    )
    vcons = [(2,)] * len(verts)      # every vertex: the substrate is a wall
    vcons[0] = (0, 2)
    vcons[C1] = (1,)
    vcons[C2] = (1,)
    meta = dict(kind="lis_droplet", model=model, theta_o=theta_o, theta_w=theta_w,
                theta_g=theta_g, theta_ow_cb=theta_ow_cb, theta_og_cb=theta_og_cb,
                droplet_volume=droplet_volume, oil_volume=oil_volume, resolution=n,
                gamma_ow=g_ow, gamma_wg=g_wg, gamma_og=g_og)
    return Scene(model=model, vertices=verts, edges=edges, tensions=tensions,
                 fixed=np.zeros(len(verts), bool), vertex_constraints=tuple(vcons),
                 constraints=(AXIS, SUBSTRATE, WALL), bodies=bodies, point_terms=points,
                 edge_interface=iface, interface_names=("wg", "ow", "og"),
                 landmarks=dict(apex=0, triple=T, contact_ow=C1, contact_og=C2), metadata=meta)


def free_bubble(model: str = "string", *, volume: float = np.pi, tension: float = 1.0,
                resolution: int = 128, aspect: float = 1.3) -> Scene:
    """A free closed curve (2D) or a free bubble (3D) of given area/volume.

    Exact answer: a circle of radius R with pressure ``tension/R`` (2D) or a sphere with pressure
    ``2 tension/R`` (3D). The initial guess is an ellipse of the given aspect ratio. In 3D the
    generating curve runs from the bottom to the top of the axis (both ends on ``x = 0``).
    """
    _check_model(model)
    n = _check_resolution(resolution, 3)
    volume = _positive("volume", volume)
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
    return Scene(model=model, vertices=verts, edges=edges, tensions=np.full(m, float(tension)),
                 fixed=np.zeros(len(verts), bool), vertex_constraints=tuple(vcons),
                 constraints=constraints,
                 bodies=(Body("bubble", tuple(range(m)), (1,) * m, volume),),
                 interface_names=("surface",),
                 metadata=dict(kind="free_bubble", model=model, volume=volume, tension=tension))


def sessile_drop(model: str = "string", *, volume: float = 1.0, theta_young: float = np.pi / 2,
                 tension: float = 1.0, resolution: int = 128) -> Scene:
    """A drop on the substrate with Young angle ``theta_young`` (radians), half scene.

    The wetting energy is ``-tension cos(theta_young)`` times the wetted measure (a point term on
    the contact vertex). In 2D ``volume`` is the whole drop's area. Exact answer: a circular arc
    (2D) or spherical cap (3D) meeting the substrate at ``theta_young`` with pressure
    ``tension/R`` (2D) or ``2 tension/R`` (3D). The guess is a cap at a different angle.
    """
    _check_model(model)
    n = _check_resolution(resolution)
    volume = _positive("volume", volume)
    theta_young = validation.open_angle("theta_young", theta_young)
    v = volume / 2 if model == "string" else volume
    guess = 0.5 * theta_young + 0.5 * np.pi / 2
    R = _cap_radius(v, guess, model)
    yc = -R * np.cos(guess)
    ang = np.linspace(np.pi / 2, np.pi / 2 - guess, n + 1)
    verts = np.column_stack([R * np.cos(ang), yc + R * np.sin(ang)])
    verts[0, 0], verts[-1, 1] = 0.0, 0.0
    edges = np.column_stack([np.arange(n), np.arange(1, n + 1)])
    vcons = [(2,)] * (n + 1)        # the substrate is a wall for the free vertices
    vcons[0], vcons[n] = (0, 2), (1,)
    wet = coordinate_x if model == "string" else disc_area
    return Scene(model=model, vertices=verts, edges=edges, tensions=np.full(n, float(tension)),
                 fixed=np.zeros(n + 1, bool), vertex_constraints=tuple(vcons),
                 constraints=(AXIS, SUBSTRATE, WALL),
                 bodies=(Body("drop", tuple(range(n)), (-1,) * n, v),),
                 point_terms=(PointTerm("wetting", (n,), (-tension * np.cos(theta_young),), wet),),
                 interface_names=("surface",), landmarks=dict(apex=0, contact=n),
                 metadata=dict(kind="sessile_drop", model=model, volume=volume,
                               theta_young=theta_young, tension=tension))


def triple_junction(tensions=(1.0, 1.0, 1.0), *, resolution: int = 4,
                    start=(0.15, -0.1)) -> Scene:
    """Three straight films from fixed ends at unit distance (directions 90, 210, 330 deg) to one
    free junction (2D). Exact answer: the junction where the tension vectors balance, so the
    angle between films i and j satisfies the sine law (Neumann's triangle)."""
    n = _check_resolution(resolution, 1)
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
    return Scene(model="string", vertices=np.array(verts), edges=np.array(edges),
                 tensions=np.array(tens), fixed=np.array(fixed),
                 vertex_constraints=tuple(() for _ in verts), edge_interface=np.array(iface),
                 interface_names=("film0", "film1", "film2"), landmarks=dict(junction=0),
                 metadata=dict(kind="triple_junction", tensions=tuple(t)))
