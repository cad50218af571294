"""What the paper measures on an LIS droplet, from a solution.

Works for both models: in the axisymmetric model the curves are generating curves, the droplet-
gas interface is a spherical cap whose generating curve is a circle, ``r`` is the triple-line
radius and the pressure radii use ``alpha = 2``.

Signed radii (positive for the usual shape, matching the pressure conventions):
``r_wg`` > 0 when the droplet-gas interface is convex, ``r_ow`` > 0 when the oil-droplet
interface bulges into the oil (the droplet at higher pressure), ``r_og`` > 0 when the oil-gas
interface is concave (a suction in the ridge). The pressure radii are
``r_wg = alpha gamma_wg / dP_wg``, ``r_og = -gamma_og / dP_og``, ``r_ow = gamma_ow / (dP_wg - dP_og)``;
in 3D they are the paper's approximations, not the exact in-plane radii.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from lisfem.lis import analytic
from lisfem.lis.names import BODIES, LANDMARKS, angles_of
from lisfem.mesh.curve_geometry import (fit_circle, interface_path, path_points, signed_fit3,
                                        signed_lsq, start_tangent, turn_sign)


@dataclass(frozen=True)
class LISMeasures:
    """Measured quantities of an LIS droplet (angles in radians, lengths in scene units).

    Parameters
    ----------
    theta_app : float
        Apparent angle from the circle fitted to the droplet-gas interface, evaluated at the
        triple point, through the droplet (arc edges: from the tangent of the arc at the triple
        point; the fits use points on the arcs).
    theta_app_edge : float
        The same from the slope of the last wg edge (first order only).
    h, r : float
        Triple-point height and radius (x).
    a, b : float
        Inner and outer contact radii of the ridge on the substrate.
    r_wg : float
        Radius of the fitted droplet-gas circle.
    r_ow_fit3, r_og_fit3 : float
        Three-point arc radii (end points and middle point, as the paper).
    r_ow_lsq, r_og_lsq : float
        Least-squares circle radii.
    r_wg_pressure, r_ow_pressure, r_og_pressure : float
        Radii from the Laplace pressures.
    dP_wg, dP_og : float
        Droplet and oil pressures (Lagrange multipliers, P = dE*/dV).
    pressure_ratio : float
        ``-dP_wg/dP_og``.
    alpha : float
        1 (2D) or 2 (axisymmetric).
    theta_app_s : float or None
        Vanishing-ridge angle (Eq. 2).
    theta_app_eq13, theta_app_linear, theta_app_quadratic : float or None
        Predictions at the measured pressure ratio.
    h_over_r_wg : float
        Measured ``h / r_wg``.
    cos_theta_app_eq11 : float or None
        ``cos(theta_app^S) + h/r_wg``.
    h_eq4_fit_ow, h_eq4_fit_og, h_eq4_pressure_ow, h_eq4_pressure_og : float or None
        Eq. 4 from either pair of radii (fitted three-point, or pressure) and the measured
        theta_app.
    """

    theta_app: float
    theta_app_edge: float
    h: float
    r: float
    a: float
    b: float
    r_wg: float
    r_ow_fit3: float
    r_og_fit3: float
    r_ow_lsq: float
    r_og_lsq: float
    r_wg_pressure: float
    r_ow_pressure: float
    r_og_pressure: float
    dP_wg: float
    dP_og: float
    pressure_ratio: float
    alpha: float
    theta_app_s: float | None
    theta_app_eq13: float | None
    theta_app_linear: float | None
    theta_app_quadratic: float | None
    h_over_r_wg: float
    cos_theta_app_eq11: float | None
    h_eq4_fit_ow: float | None
    h_eq4_fit_og: float | None
    h_eq4_pressure_ow: float | None
    h_eq4_pressure_og: float | None

    def asdict(self) -> dict:
        return asdict(self)


def body_names(scene) -> tuple:
    """``(droplet, oil)``: the bodies named ``droplet`` and ``oil``, else the first and second
    body (a datafile may name them otherwise)."""
    names = [b.name for b in scene.bodies]
    if len(names) < 2:       # bad input (a datafile with the LIS landmarks but one body): exit 1
        from lisfem.model.validation import InputError
        raise InputError(f"an LIS droplet scene (interfaces wg, ow, og; landmarks triple, "
                         f"contact_ow, contact_og) has two bodies, droplet and oil; this one "
                         f"has {len(names)}")
    drop, oil = BODIES
    return (drop if drop in names else names[0]), (oil if oil in names else names[1])


def measure_lis(solution, *, droplet: str | None = None, oil: str | None = None) -> LISMeasures:
    """Measure an LIS droplet solution.

    Needs a scene with interfaces ``wg``, ``ow``, ``og`` and landmarks ``triple``,
    ``contact_ow``, ``contact_og`` (as built by :func:`lisfem.lis.lis_droplet` or declared in a
    datafile).

    Parameters
    ----------
    solution : Solution
        A :class:`~lisfem.solver.Solution`, or anything with ``scene`` and ``pressures``.
    droplet, oil : str, optional
        The body names (default :func:`body_names`).

    Returns
    -------
    LISMeasures
        Angles in radians, lengths in scene units. The analytic predictions need the angles in
        ``scene.metadata``; they are None otherwise.

    Raises
    ------
    ValueError
        The scene lacks the interfaces, landmarks or bodies above.
    """
    scene = solution.scene
    if droplet is None or oil is None:
        d, o = body_names(scene)
        droplet, oil = droplet or d, oil or o
    V = np.asarray(scene.vertices)
    for key in LANDMARKS:
        if key not in scene.landmarks:
            raise ValueError(f"the scene has no landmark {key!r}: not an LIS droplet scene")
    T = scene.landmarks["triple"]
    # the curves themselves: the vertices (straight edges) or points on the arcs (arc edges)
    wg_path = interface_path(scene, "wg", T)
    wg = path_points(scene, wg_path)
    ow = path_points(scene, interface_path(scene, "ow", T))
    og = path_points(scene, interface_path(scene, "og", T))
    alpha = 2.0 if scene.model == "axisymmetric" else 1.0

    def tension(name):
        return float(scene.tensions[scene.interface_edges(name)[0]])

    g_wg, g_ow, g_og = tension("wg"), tension("ow"), tension("og")
    dP_wg = float(solution.pressures[droplet])
    dP_og = float(solution.pressures[oil])
    if not (np.isfinite(dP_wg) and np.isfinite(dP_og)):
        raise ValueError(f"non-finite pressures (droplet {dP_wg}, oil {dP_og}): nothing to "
                         f"measure (a solve that diverged?)")

    c, r_wg = fit_circle(wg)
    r_wg *= 1 if turn_sign(wg, c) > 0 else -1
    # tangent of the fitted circle at the projection of T, pointing along wg away from T
    pT = c + (wg[0] - c) / np.linalg.norm(wg[0] - c) * abs(r_wg)
    rad = pT - c
    tan = np.array([-rad[1], rad[0]])
    if tan @ (wg[1] - wg[0]) < 0:
        tan = -tan
    theta_app = float(np.pi - np.arctan2(tan[1], tan[0]))
    if scene.n_edge_dofs:     # arc edges: the tangent of the element's own arc at T
        tan = start_tangent(scene, wg_path)
        theta_app = float(np.pi - np.arctan2(tan[1], tan[0]))
    d = V[wg_path[1]] - V[wg_path[0]]
    theta_app_edge = float(np.pi - np.arctan2(d[1], d[0]))

    h, r = float(V[T, 1]), float(V[T, 0])
    meas = dict(
        theta_app=theta_app, theta_app_edge=theta_app_edge, h=h, r=r,
        a=float(V[scene.landmarks["contact_ow"], 0]), b=float(V[scene.landmarks["contact_og"], 0]),
        r_wg=float(r_wg),
        r_ow_fit3=signed_fit3(ow, -1), r_og_fit3=signed_fit3(og, +1),
        r_ow_lsq=signed_lsq(ow, -1), r_og_lsq=signed_lsq(og, +1),
        r_wg_pressure=alpha * g_wg / dP_wg, r_ow_pressure=g_ow / (dP_wg - dP_og),
        r_og_pressure=-g_og / dP_og, dP_wg=dP_wg, dP_og=dP_og,
        pressure_ratio=-dP_wg / dP_og, alpha=alpha, h_over_r_wg=h / r_wg)
    md = scene.metadata
    pred = dict.fromkeys(("theta_app_s", "theta_app_eq13", "theta_app_linear",
                          "theta_app_quadratic", "cos_theta_app_eq11", "h_eq4_fit_ow",
                          "h_eq4_fit_og", "h_eq4_pressure_ow", "h_eq4_pressure_og"))
    ang = angles_of(md)
    if ang is not None:
        ratio = meas["pressure_ratio"]
        cs = float(analytic.cos_theta_app_vanishing(*ang))
        pred["theta_app_s"] = float(np.arccos(cs))
        pred["cos_theta_app_eq11"] = cs + h / r_wg
        if ratio >= 0:
            pred["theta_app_eq13"] = float(np.arccos(analytic.cos_theta_app(ratio, *ang, alpha)))
            for key, fn in (("theta_app_linear", analytic.cos_theta_app_linear),
                            ("theta_app_quadratic", analytic.cos_theta_app_quadratic)):
                cval = float(fn(ratio, *ang, alpha))
                pred[key] = float(np.arccos(cval)) if -1 <= cval <= 1 else None
        tw, tg, tow, tog = md["theta_w"], md["theta_g"], md["theta_ow_cb"], md["theta_og_cb"]
        for tag, rr_ow, rr_og in (("fit", meas["r_ow_fit3"], meas["r_og_fit3"]),
                                  ("pressure", meas["r_ow_pressure"], meas["r_og_pressure"])):
            h_ow, h_og = analytic.ridge_height(rr_ow, rr_og, theta_app, tw, tg, tow, tog)
            pred[f"h_eq4_{tag}_ow"], pred[f"h_eq4_{tag}_og"] = float(h_ow), float(h_og)
    return LISMeasures(**meas, **pred)
