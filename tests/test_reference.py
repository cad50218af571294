"""Tests of the independent exact references in :mod:`lisfem.exact.reference` and
:mod:`lisfem.lis.reference`.

The references never use the paper's Eq. 13; here Eq. 13 is computed from the paper's A, B, C and
used as an oracle in 2D (alpha = 1, exact), and only *reported* against the 3D reference
(alpha = 2 is an approximation). Geometric checks re-derive quantities from sampled points
(shoelace areas, revolved volumes, finite-difference tangents and curvatures, an independent
Radau re-integration) rather than from the reference's own formulas.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from lisfem.exact import reference as ref
from lisfem.lis import reference as lis_ref

D = math.radians
SYM = (D(40), D(160), D(160), D(15), D(15))
ASYM_W = [145.0, 150.0, 170.0, 175.0]


def angles(theta_w_deg, theta_o_deg=40.0, cb_deg=15.0):
    tw = D(theta_w_deg)
    to = D(theta_o_deg)
    return (to, tw, 2 * math.pi - to - tw, D(cb_deg), D(cb_deg))


def eq13_cos(ratio, theta_o, theta_w, theta_g, cb_ow, cb_og, alpha=1.0):
    """The paper's Eq. 13 with A, B, C (Eqs. A-C); ``dP_wg/dP_og = -ratio``."""
    k = 1.0 + ratio / alpha
    A = math.sin(theta_g) * math.cos(theta_w) + k * math.sin(theta_w) * math.cos(theta_g)
    B = -math.sin(theta_g) * math.sin(theta_w) * ratio / alpha
    C = math.sin(theta_g) * math.cos(cb_ow) - k * math.sin(theta_w) * math.cos(cb_og)
    return (A * C + B * math.sqrt(A * A + B * B - C * C)) / (A * A + B * B)


def shoelace(pts):
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def start_tangent(pts):
    """Second-order one-sided tangent angle at pts[0] (points equally spaced in arc length)."""
    d = -3 * pts[0] + 4 * pts[1] - pts[2]
    return math.atan2(d[1], d[0])


def end_tangent(pts):
    d = 3 * pts[-1] - 4 * pts[-2] + pts[-3]
    return math.atan2(d[1], d[0])


def circle3(p0, p1, p2):
    """Signed curvature of the circle through three points in travel order."""
    d1, d2, d3 = p1 - p0, p2 - p1, p2 - p0
    cr = d1[0] * d2[1] - d1[1] * d2[0]
    return 2 * cr / (np.linalg.norm(d1) * np.linalg.norm(d2) * np.linalg.norm(d3))


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


# ------------------------------------------------------------------------------------------
# material parameters and simple shapes
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("tw", [145.0, 160.0, 175.0])
def test_tensions_balance_neumann_triangle(tw):
    to, tw_, tg, _, _ = angles(tw)
    g_ow, g_wg, g_og = lis_ref.neumann_tensions(to, tw_, tg)
    assert g_wg == 1.0
    theta = 1.1  # any rotation of the triangle
    t = lambda a: np.array([math.cos(a), math.sin(a)])  # noqa: E731
    s = (g_wg * t(math.pi - theta) + g_ow * t(math.pi - theta + tw_)
         + g_og * t(math.pi - theta - tg))
    assert np.max(np.abs(s)) < 1e-14


def test_bad_parameters_raise():
    with pytest.raises(ValueError):
        lis_ref.neumann_tensions(D(40), D(160), D(150))  # does not sum to 2 pi
    with pytest.raises(ValueError):
        lis_ref.lis_2d_exact(*SYM, droplet_area=1.0, oil_area=-1.0)
    with pytest.raises(ValueError):
        lis_ref.lis_2d_exact(*SYM, droplet_area=1.0, oil_area=1e3)  # ridge would swallow the drop
    with pytest.raises(ValueError):
        lis_ref.lis_axisymmetric_reference(*SYM, droplet_volume=0.0, oil_volume=1e-3)
    with pytest.raises(ValueError):
        lis_ref.lis_2d_from_ratio(-0.5, *SYM)


def test_circle_exact():
    s = ref.circle_exact(2.5, gamma=0.7)
    assert math.pi * s.radius ** 2 == pytest.approx(2.5, rel=1e-14)
    assert s.pressure == pytest.approx(0.7 / s.radius, rel=1e-14)
    h = 1e-5
    dE = (ref.circle_exact(2.5 + h, 0.7).energy - ref.circle_exact(2.5 - h, 0.7).energy) / (2 * h)
    assert dE == pytest.approx(s.pressure, rel=1e-8)


@pytest.mark.parametrize("theta_deg", [30.0, 90.0, 150.0])
def test_cap_2d_exact(theta_deg):
    t = D(theta_deg)
    s = ref.cap_2d_exact(1.7, t, gamma=1.3)
    R, w = s.radius, s.half_width
    yc = s.height - R  # centre height
    area = integrate.quad(lambda y: 2 * math.sqrt(max(R * R - (y - yc) ** 2, 0.0)), 0.0,
                          s.height, epsabs=0, epsrel=1e-13)[0]
    assert area == pytest.approx(1.7, rel=1e-10)
    assert w == pytest.approx(math.sqrt(R * R - yc * yc), rel=1e-12)
    # Young angle at (w, 0): the radius there makes the contact angle with the vertical
    assert math.atan2(w, -yc) == pytest.approx(t, abs=1e-12)
    h = 1e-5
    dE = (ref.cap_2d_exact(1.7 + h, t, 1.3).energy - ref.cap_2d_exact(1.7 - h, t, 1.3).energy) / (2 * h)
    assert dE == pytest.approx(s.pressure, rel=1e-8)
    assert s.energy == pytest.approx(2 * s.pressure * s.area, rel=1e-13)


def test_sphere_exact():
    s = ref.sphere_exact(3.0, gamma=0.4)
    assert 4 / 3 * math.pi * s.radius ** 3 == pytest.approx(3.0, rel=1e-14)
    assert s.pressure == pytest.approx(0.8 / s.radius, rel=1e-14)
    h = 1e-5
    dE = (ref.sphere_exact(3 + h, 0.4).energy - ref.sphere_exact(3 - h, 0.4).energy) / (2 * h)
    assert dE == pytest.approx(s.pressure, rel=1e-8)
    assert 2 * s.energy == pytest.approx(3 * s.pressure * s.volume, rel=1e-13)


@pytest.mark.parametrize("theta_deg", [20.0, 90.0, 140.0])
def test_cap_3d_exact(theta_deg):
    t = D(theta_deg)
    s = ref.cap_3d_exact(0.9, t, gamma=1.0)
    R = s.radius
    yc = s.height - R
    vol = integrate.quad(lambda y: math.pi * (R * R - (y - yc) ** 2), 0.0, s.height,
                         epsabs=0, epsrel=1e-13)[0]
    assert vol == pytest.approx(0.9, rel=1e-11)
    assert s.contact_radius == pytest.approx(math.sqrt(R * R - yc * yc), rel=1e-12)
    assert math.atan2(s.contact_radius, -yc) == pytest.approx(t, abs=1e-12)
    h = 1e-5
    dE = (ref.cap_3d_exact(0.9 + h, t).energy - ref.cap_3d_exact(0.9 - h, t).energy) / (2 * h)
    assert dE == pytest.approx(s.pressure, rel=1e-8)
    assert 2 * s.energy == pytest.approx(3 * s.pressure * s.volume, rel=1e-13)


def test_meridian_ode_sign_convention_sphere_and_cylinder():
    R = 0.8
    # sphere: from the bottom pole, counterclockwise, centre on the left: curvature sum 2/R
    p = ref.meridian_profile(0.0, -R, 0.0, 2.0 / R, math.pi * R, n=51)
    assert np.max(np.abs(np.hypot(p[:, 0], p[:, 1]) - R)) < 1e-10
    assert p[-1, 0] == pytest.approx(0.0, abs=1e-9) and p[-1, 1] == pytest.approx(R, abs=1e-10)
    # cylinder x = R travelling upwards (axis on the left): curvature sum 1/R
    c = ref.meridian_profile(R, 0.0, math.pi / 2, 1.0 / R, 3.0, n=31)
    assert np.max(np.abs(c[:, 0] - R)) < 1e-11
    assert np.max(np.abs(c[:, 2] - math.pi / 2)) < 1e-11


# ------------------------------------------------------------------------------------------
# 2D LIS: exact arcs
# ------------------------------------------------------------------------------------------

RATIOS = np.geomspace(0.02, 2.0, 12)


@pytest.mark.parametrize("tw", [160.0] + ASYM_W)
def test_2d_reproduces_eq13_alpha1(tw):
    ang = angles(tw)
    worst = 0.0
    for ratio in RATIOS:
        s = lis_ref.lis_2d_from_ratio(ratio, *ang, droplet_area=1.0)
        assert s.pressure_ratio == pytest.approx(ratio, rel=1e-12)
        c13 = eq13_cos(ratio, *ang, alpha=1.0)
        worst = max(worst, abs(s.theta_app - math.acos(c13)))
        # and from areas: re-solve by areas, compare at the resulting ratio
        s2 = lis_ref.lis_2d_exact(*ang, droplet_area=2.0, oil_area=2.0 * s.oil_area)
        assert s2.theta_app == pytest.approx(s.theta_app, abs=1e-11)
        worst = max(worst, abs(s2.theta_app - math.acos(eq13_cos(s2.pressure_ratio, *ang))))
    assert worst < 1e-10


@pytest.mark.parametrize("tw,q,cb", [(160.0, 1e-3, 15.0), (160.0, 0.05, 15.0),
                                     (150.0, 0.02, 15.0), (175.0, 0.2, 15.0), (160.0, 0.01, 5.0)])
def test_2d_geometry_from_points(tw, q, cb):
    ang = angles(tw, cb_deg=cb)
    s = lis_ref.lis_2d_exact(*ang, droplet_area=1.3, oil_area=1.3 * q)
    assert s.droplet_area == pytest.approx(1.3, rel=1e-12)
    assert s.oil_area == pytest.approx(1.3 * q, rel=1e-12)
    n = 4001
    wg, ow, og = (s.arc_points(k, n) for k in ("wg", "ow", "og"))
    T = np.array([s.r, s.h])
    # end points
    assert np.allclose(wg[0], [0.0, s.apex_height], atol=1e-13)
    assert np.allclose(wg[-1], T, atol=1e-13) and np.allclose(ow[0], T) and np.allclose(og[0], T)
    assert np.allclose(ow[-1], [s.a, 0.0], atol=1e-13)
    assert np.allclose(og[-1], [s.b, 0.0], atol=1e-13)
    assert 0 < s.a < s.b
    # areas by the shoelace formula on the sampled boundaries (second-order accurate)
    drop = np.vstack([[0.0, 0.0], ow[::-1], wg[::-1][1:]])
    ridge = np.vstack([ow, og[::-1][:-1]])
    assert shoelace(drop) == pytest.approx(s.droplet_area / 2, rel=1e-6)
    assert shoelace(ridge) == pytest.approx(s.oil_area, rel=1e-6)
    # apex is horizontal (mirror line), Neumann directions at T, CB angles through the oil
    assert wrap(start_tangent(wg)) == pytest.approx(0.0, abs=1e-6)
    theta = s.theta_app
    assert wrap(start_tangent(wg[::-1]) - (math.pi - theta)) == pytest.approx(0, abs=1e-6)
    assert wrap(start_tangent(ow) - (math.pi - theta + s.theta_w)) == pytest.approx(0, abs=1e-6)
    assert wrap(start_tangent(og) - (math.pi - theta - s.theta_g)) == pytest.approx(0, abs=1e-6)
    assert wrap(start_tangent(ow[::-1]) - s.theta_ow_cb) == pytest.approx(0, abs=1e-6)
    assert wrap(start_tangent(og[::-1]) - (math.pi - s.theta_og_cb)) == pytest.approx(0, abs=1e-6)
    # every interface is an arc of the stated radius; Laplace in every interface
    k_wg = circle3(wg[0], wg[n // 3], wg[-1])  # apex -> T: centre below (on the right)
    k_ow = circle3(ow[0], ow[n // 2], ow[-1])
    k_og = circle3(og[0], og[n // 3], og[-1])
    assert -1 / k_wg == pytest.approx(s.r_wg, rel=1e-9)
    assert -1 / k_ow == pytest.approx(s.r_ow, rel=1e-9)
    assert 1 / k_og == pytest.approx(s.r_og, rel=1e-9)
    g_wg, g_ow, g_og = s.gamma_wg, s.gamma_ow, s.gamma_og
    assert s.dP_wg == pytest.approx(g_wg / s.r_wg, rel=1e-13)
    assert s.dP_og == pytest.approx(-g_og / s.r_og, rel=1e-13)
    # the Laplace cycle is not built in (r_wg comes from Eq. 11): check it
    assert s.dP_wg - s.dP_og == pytest.approx(g_ow / s.r_ow, rel=1e-11)
    # ridge height, two forms (Eq. 4), and the geometric interpretation (Eq. 11)
    assert s.h == pytest.approx(s.r_ow * (math.cos(s.theta_ow_cb) - math.cos(s.theta_w - theta)), rel=1e-11)
    assert s.h == pytest.approx(s.r_og * (math.cos(s.theta_og_cb) + math.cos(theta + s.theta_g)), rel=1e-11)
    assert math.cos(theta) == pytest.approx(math.cos(s.theta_app_s) + s.h / s.r_wg, abs=1e-13)
    # energy from sampled lengths
    length = lambda p: float(np.sum(np.hypot(*np.diff(p, axis=0).T)))  # noqa: E731
    E = (g_wg * length(wg) + g_ow * length(ow) + g_og * length(og)
         + s.a * g_ow * math.cos(s.theta_ow_cb) - s.b * g_og * math.cos(s.theta_og_cb))
    assert E == pytest.approx(s.energy, rel=1e-6)


@pytest.mark.parametrize("tw,q", [(160.0, 0.002), (160.0, 0.05), (145.0, 0.01), (175.0, 0.1)])
def test_2d_first_law_and_scaling(tw, q):
    """Half scene: dE = dP_wg d(A_w/2) + dP_og dA_o, and E = 2 (dP_wg A_w/2 + dP_og A_o)."""
    ang = angles(tw)
    Aw, Ao = 1.0, q
    s = lis_ref.lis_2d_exact(*ang, Aw, Ao)
    eps = 1e-5
    E = lambda aw, ao: lis_ref.lis_2d_exact(*ang, aw, ao).energy  # noqa: E731
    dE_dVw_half = (E(Aw * (1 + eps), Ao) - E(Aw * (1 - eps), Ao)) / (2 * eps * Aw / 2)
    dE_dVo = (E(Aw, Ao * (1 + eps)) - E(Aw, Ao * (1 - eps))) / (2 * eps * Ao)
    scale = max(abs(s.dP_wg), abs(s.dP_og))
    assert abs(dE_dVw_half - s.dP_wg) < 1e-7 * scale
    assert abs(dE_dVo - s.dP_og) < 1e-7 * scale
    # E is homogeneous of degree 1 in length, areas of degree 2: E = 2 sum(dP V) (Euler)
    assert s.energy == pytest.approx(2 * (s.dP_wg * Aw / 2 + s.dP_og * Ao), rel=1e-12)
    assert lis_ref.scaling_check(s) < 1e-12
    fl = lis_ref.first_law_check(s)
    assert fl["err_wg"] < 1e-7 and fl["err_og"] < 1e-7


def test_2d_vanishing_ridge_limit():
    prev = None
    for q in (1e-4, 1e-6, 1e-8, 1e-10):
        s = lis_ref.lis_2d_exact(*SYM, 1.0, q)
        d = s.theta_app_s - s.theta_app
        assert d > 0
        if prev is not None:
            assert prev / d == pytest.approx(10.0, rel=0.05)  # d ~ sqrt(q)
        prev = d
    assert prev < 1e-4


# ------------------------------------------------------------------------------------------
# axisymmetric LIS: Young-Laplace shooting
# ------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def axi():
    return lis_ref.lis_axisymmetric_reference(*SYM, droplet_volume=1.0, oil_volume=0.01)


@pytest.fixture(scope="module")
def axi_asym():
    return lis_ref.lis_axisymmetric_reference(*angles(150.0), droplet_volume=2.0, oil_volume=0.1)


@pytest.fixture(scope="module")
def axi_small_cb():
    """Near-horizontal arrivals (CB 5 deg), the hardest case for the shooting."""
    return lis_ref.lis_axisymmetric_reference(*angles(160.0, cb_deg=5.0), droplet_volume=1.0,
                                              oil_volume=0.01)


def _revolved_volume(pts):
    """pi * integral of x^2 dy along a polyline (trapezoid on x^2)."""
    x2 = pts[:, 0] ** 2
    return math.pi * float(np.sum(0.5 * (x2[1:] + x2[:-1]) * np.diff(pts[:, 1])))


def _revolved_area(pts):
    """2 pi * integral of x ds along a polyline."""
    ds = np.hypot(*np.diff(pts, axis=0).T)
    return 2 * math.pi * float(np.sum(0.5 * (pts[1:, 0] + pts[:-1, 0]) * ds))


@pytest.mark.parametrize("which", ["axi", "axi_asym", "axi_small_cb"])
def test_axisymmetric_boundary_conditions(which, request):
    s = request.getfixturevalue(which)
    Vw = 2.0 if which == "axi_asym" else 1.0
    Vo = 0.1 if which == "axi_asym" else 0.01
    assert s.droplet_volume == pytest.approx(Vw, rel=1e-10)
    assert s.oil_volume == pytest.approx(Vo, rel=1e-10)
    assert s.residual < 1e-9
    assert 0 < s.a < s.r < s.b and s.h > 0
    theta = s.theta_app
    assert s.r_wg == pytest.approx(s.r / math.sin(theta), rel=1e-14)
    assert s.dP_wg == pytest.approx(2 * s.gamma_wg / s.r_wg, rel=1e-13)
    n = 4001
    wg, ow, og = (s.arc_points(k, n) for k in ("wg", "ow", "og"))
    T = np.array([s.r, s.h])
    assert np.allclose(wg[0], [0, s.apex_height]) and np.allclose(wg[-1], T)
    assert np.allclose(ow[0], T) and np.allclose(og[0], T)
    assert np.allclose(ow[-1], [s.a, 0.0], atol=1e-12)
    assert np.allclose(og[-1], [s.b, 0.0], atol=1e-12)
    # tangents from the sampled points: Neumann at T, CB through the oil at the substrate
    assert wrap(start_tangent(wg[::-1]) - (math.pi - theta)) == pytest.approx(0, abs=1e-6)
    assert wrap(start_tangent(ow) - (math.pi - theta + s.theta_w)) == pytest.approx(0, abs=1e-6)
    assert wrap(start_tangent(og) - (math.pi - theta - s.theta_g)) == pytest.approx(0, abs=1e-6)
    assert wrap(start_tangent(ow[::-1]) - s.theta_ow_cb) == pytest.approx(0, abs=1e-6)
    assert wrap(start_tangent(og[::-1]) - (math.pi - s.theta_og_cb)) == pytest.approx(0, abs=1e-6)
    # constant mean curvature along each meridian (finite differences of the dense output)
    for name, c in (("ow", (s.dP_og - s.dP_wg) / s.gamma_ow), ("og", -s.dP_og / s.gamma_og)):
        pts = s.arc_points(name, n)
        phi = s.tangent_angles(name, n)
        ds = (s.length_ow if name == "ow" else s.length_og) / (n - 1)
        k1 = np.gradient(phi, ds, edge_order=2)
        H = k1 + np.sin(phi) / pts[:, 0]
        assert np.max(np.abs(H - c)) < 1e-6 * abs(c)
    # volumes and areas by revolving the sampled meridians
    v_drop = _revolved_volume(wg[::-1]) - _revolved_volume(ow)  # counterclockwise boundary
    v_oil = _revolved_volume(ow) - _revolved_volume(og)
    assert v_drop == pytest.approx(s.droplet_volume, rel=1e-6)
    assert v_oil == pytest.approx(s.oil_volume, rel=1e-6)
    A = [_revolved_area(p) for p in (wg, ow, og)]
    assert A == pytest.approx([s.area_wg, s.area_ow, s.area_og], rel=1e-6)
    E = (s.gamma_wg * A[0] + s.gamma_ow * A[1] + s.gamma_og * A[2]
         + math.pi * s.a ** 2 * s.gamma_ow * math.cos(s.theta_ow_cb)
         - math.pi * s.b ** 2 * s.gamma_og * math.cos(s.theta_og_cb))
    assert E == pytest.approx(s.energy, rel=1e-6)


@pytest.mark.parametrize("which", ["axi", "axi_asym", "axi_small_cb"])
def test_axisymmetric_independent_reintegration(which, request):
    """Re-integrate the ridge meridians with Radau from T with the reported pressures."""
    s = request.getfixturevalue(which)
    theta = s.theta_app
    for name, phi0, c, L, end, phi_end in (
        ("ow", math.pi - theta + s.theta_w, (s.dP_og - s.dP_wg) / s.gamma_ow, s.length_ow,
         (s.a, 0.0), math.pi + s.theta_ow_cb),
        ("og", math.pi - theta - s.theta_g, -s.dP_og / s.gamma_og, s.length_og,
         (s.b, 0.0), -s.theta_og_cb),
    ):
        p = ref.meridian_profile(s.r, s.h, phi0, c, L, n=3, rtol=1e-11, method="Radau")
        assert np.allclose(p[-1, :2], end, atol=1e-7 * s.r), name
        assert wrap(p[-1, 2] - phi_end) == pytest.approx(0.0, abs=1e-7), name


def test_axisymmetric_first_law_and_scaling(axi):
    s = axi
    eps = 1e-4
    solve = lambda vw, vo: lis_ref.lis_axisymmetric_reference(  # noqa: E731
        *SYM, droplet_volume=vw, oil_volume=vo, initial_guess=s)
    Vw, Vo = s.droplet_volume, s.oil_volume
    dE_dVw = (solve(Vw * (1 + eps), Vo).energy - solve(Vw * (1 - eps), Vo).energy) / (2 * eps * Vw)
    dE_dVo = (solve(Vw, Vo * (1 + eps)).energy - solve(Vw, Vo * (1 - eps)).energy) / (2 * eps * Vo)
    scale = max(abs(s.dP_wg), abs(s.dP_og))
    assert abs(dE_dVw - s.dP_wg) < 1e-6 * scale
    assert abs(dE_dVo - s.dP_og) < 1e-6 * scale
    # E of degree 2, volumes of degree 3: 2 E = 3 sum(dP V)
    assert 2 * s.energy == pytest.approx(3 * (s.dP_wg * Vw + s.dP_og * Vo), rel=1e-10)
    assert lis_ref.scaling_check(s) < 1e-10


def test_axisymmetric_scaling_asym(axi_asym, axi_small_cb):
    assert lis_ref.scaling_check(axi_asym) < 1e-10
    assert lis_ref.scaling_check(axi_small_cb) < 1e-10
    fl = lis_ref.first_law_check(axi_asym)
    assert fl["err_wg"] < 1e-6 and fl["err_og"] < 1e-6


def test_axisymmetric_vanishing_ridge_limit():
    prev = None
    ts = lis_ref.theta_app_vanishing_ridge(*SYM)
    for q in (1e-4, 1e-6, 1e-8):
        s = lis_ref.lis_axisymmetric_reference(*SYM, 1.0, q)
        assert s.theta_app_s == pytest.approx(ts, abs=1e-15)
        d = ts - s.theta_app
        assert d > 0
        if prev is not None:
            assert prev / d == pytest.approx(10.0, rel=0.05)  # d ~ sqrt(q)
        prev = d
    assert prev < 1e-3


def test_axisymmetric_radii_orderings_as_design(axi):
    """docs/paper-corrections.md, 7: in 3D the pressure radius underestimates the fitted r_ow and
    overestimates r_og (three-point fits through end points and midpoint)."""
    s = axi
    assert s.r_ow_pressure < s.r_ow_fit
    assert s.r_og_pressure > s.r_og_fit


def test_axisymmetric_vs_eq13_alpha2_reported(axi, axi_asym, record_property):
    """3D is not Eq. 13 (never tuned to it): the difference is real and stays what it was when
    recorded (cos(theta_app) - Eq. 13 with alpha = 2: 0.0091512 for the symmetric case at
    pressure ratio 0.495, i.e. Eq. 13 is 0.526 deg too high; 0.000171 for the asymmetric case at
    ratio 1.08, 0.012 deg). The shooting reference is converged to ~1e-10, so 1e-7 is loose."""
    recorded = {id(axi): (0.009151183411160294, 0.5259213289629981),
                id(axi_asym): (0.00017138334191357796, 0.012185706703640548)}
    for s in (axi, axi_asym):
        c13 = eq13_cos(s.pressure_ratio, s.theta_o, s.theta_w, s.theta_g, s.theta_ow_cb,
                       s.theta_og_cb, alpha=2.0)
        diff = math.cos(s.theta_app) - c13
        want_cos, want_deg = recorded[id(s)]
        assert diff == pytest.approx(want_cos, abs=1e-7)
        assert math.degrees(math.acos(c13) - s.theta_app) == pytest.approx(want_deg, abs=1e-5)
        msg = (f"theta_w={math.degrees(s.theta_w):.0f} ratio={s.pressure_ratio:.4f}: "
               f"theta_app={math.degrees(s.theta_app):.6f} deg, Eq.13(alpha=2)="
               f"{math.degrees(math.acos(c13)):.6f} deg, dcos={diff:+.3e}")
        print(msg)
        record_property(f"eq13_alpha2_theta_w_{math.degrees(s.theta_w):.0f}", msg)
