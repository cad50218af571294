"""Tests of lisfem.lis.analytic: the paper's closed forms against independent checks.

The oracles here are not the formulas themselves: a sine-law round trip, the Young/Cassie-Baxter
derivation of Eq. 2, a numerical Taylor fit of the full solution, and an exact 2D ridge built from
circular arcs by coordinates and a root finder.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.polynomial import Polynomial
from scipy.optimize import brentq

import lisfem.lis.analytic as an

from helpers import run_python

d = np.radians

# (theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb) in radians
SYMMETRIC = tuple(d([40.0, 160.0, 160.0, 15.0, 15.0]))
CASES = [
    SYMMETRIC,
    tuple(d([40.0, 150.0, 170.0, 15.0, 15.0])),
    tuple(d([40.0, 170.0, 150.0, 15.0, 15.0])),
    tuple(d([60.0, 150.0, 150.0, 30.0, 20.0])),
    tuple(d([10.0, 175.0, 175.0, 15.0, 15.0])),
    tuple(d([40.0, 170.0, 150.0, 60.0, 40.0])),
]


# ----------------------------------------------------------------------------- Neumann triangle


def neumann_angles():
    """Strategy: valid Neumann angles (each in (0, pi), summing to 2 pi)."""

    @st.composite
    def build(draw):
        to = draw(st.floats(0.02, math.pi - 0.02))
        tw = draw(st.floats(math.pi - to + 0.01, math.pi - 0.01))
        tg = 2 * math.pi - to - tw
        assume(0.01 < tg < math.pi - 0.01)
        return to, tw, tg

    return build()


@settings(max_examples=300, deadline=None)
@given(neumann_angles(), st.floats(0.01, 100.0))
def test_sine_law_round_trip_from_angles(angles, scale):
    to, tw, tg = angles
    gow, gwg, gog = an.tensions_from_neumann(to, tw, tg, gamma_wg=scale)
    assert gwg == pytest.approx(scale)
    # the sine law itself, Eq. 5
    assert np.sin(tg) / gow == pytest.approx(np.sin(to) / gwg, rel=1e-12)
    assert np.sin(tw) / gog == pytest.approx(np.sin(to) / gwg, rel=1e-12)
    back = an.neumann_from_tensions(gow, gwg, gog)
    np.testing.assert_allclose(back, (to, tw, tg), rtol=0, atol=1e-9)
    assert sum(back) == pytest.approx(2 * np.pi, abs=1e-12)


@settings(max_examples=300, deadline=None)
@given(st.floats(0.1, 10.0), st.floats(0.1, 10.0), st.floats(0.1, 10.0))
def test_sine_law_round_trip_from_tensions(gow, gwg, gog):
    assume(gow < 0.999 * (gwg + gog) and gwg < 0.999 * (gow + gog) and gog < 0.999 * (gow + gwg))
    to, tw, tg = an.neumann_from_tensions(gow, gwg, gog)
    for t in (to, tw, tg):
        assert 0 < t < np.pi
    assert to + tw + tg == pytest.approx(2 * np.pi, abs=1e-12)
    np.testing.assert_allclose(an.tensions_from_neumann(to, tw, tg, gamma_wg=gwg), (gow, gwg, gog), rtol=1e-8)


def test_neumann_force_balance_in_the_rotated_triangle():
    """Tension vectors at the triple point (directions of docs/paper-corrections.md, 2) sum to zero for any theta_app."""
    to, tw, tg = d([50.0, 140.0, 170.0])
    gow, gwg, gog = an.tensions_from_neumann(to, tw, tg)
    for t in d([20.0, 75.0, 130.0]):
        e = lambda phi: np.array([np.cos(phi), np.sin(phi)])  # noqa: E731
        f = gwg * e(np.pi - t) + gow * e(np.pi - t + tw) + gog * e(np.pi - t - tg)
        np.testing.assert_allclose(f, 0.0, atol=1e-14)


def test_equal_tensions_give_equal_angles():
    np.testing.assert_allclose(an.neumann_from_tensions(1.0, 1.0, 1.0), [2 * np.pi / 3] * 3, atol=1e-14)


# ----------------------------------------------------------------------------- vanishing ridge


@pytest.mark.parametrize("theta_o_deg", [10.0, 30.0, 40.0, 60.0])
def test_symmetric_case_gives_ninety_degrees(theta_o_deg):
    tw = tg = (360.0 - theta_o_deg) / 2
    p = d([theta_o_deg, tw, tg, 15.0, 15.0])
    assert an.cos_theta_app_vanishing(*p) == pytest.approx(0.0, abs=1e-15)
    assert np.degrees(an.theta_app_vanishing(*p)) == pytest.approx(90.0, abs=1e-12)
    assert np.degrees(an.theta_app(0.0, *p, 1)) == pytest.approx(90.0, abs=1e-12)


def test_young_with_effective_tensions_equals_eq2_with_cassie_baxter():
    """Eq. 1 with gamma_as^eff built from Young's law for the oil equals Eq. 2 with Eq. 3 angles."""
    to, tw, tg = d([35.0, 150.0, 175.0])
    gow, gwg, gog = an.tensions_from_neumann(to, tw, tg, gamma_wg=0.072)
    gamma_os = 0.013
    for f_s, y_ow, y_og in [(0.3, d(40.0), d(10.0)), (0.7, d(110.0), d(60.0)), (0.05, d(5.0), d(170.0))]:
        gamma_ws = gamma_os + gow * np.cos(y_ow)  # Young for oil on solid under water
        gamma_gs = gamma_os + gog * np.cos(y_og)  # Young for oil on solid under gas
        lhs = an.cos_theta_app_young(
            an.effective_tension(f_s, gamma_gs, gog), an.effective_tension(f_s, gamma_ws, gow), gwg
        )
        cb_ow = np.arccos(an.cos_theta_cb(f_s, y_ow))
        cb_og = np.arccos(an.cos_theta_cb(f_s, y_og))
        assert lhs == pytest.approx(an.cos_theta_app_vanishing(to, tw, tg, cb_ow, cb_og), abs=1e-13)


def test_cos_theta_cb_limits():
    assert an.cos_theta_cb(1.0, 0.7) == pytest.approx(np.cos(0.7))
    assert an.cos_theta_cb(0.0, 0.7) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="solid fraction"):
        an.cos_theta_cb(1.2, 0.7)


@pytest.mark.parametrize("case", CASES)
def test_vanishing_ridge_limit_of_full_solution(case):
    c0 = an.cos_theta_app_vanishing(*case)
    assert an.cos_theta_app(0.0, *case, 1) == pytest.approx(c0, abs=1e-14)
    for alpha in (1, 2):
        errs = [abs(an.cos_theta_app(r, *case, alpha) - c0) for r in (1e-3, 1e-4, 1e-5)]
        assert errs[-1] < 1e-4
        # linear approach: each decade of ratio reduces the deviation tenfold
        assert errs[0] / errs[1] == pytest.approx(10.0, rel=0.05)
        assert errs[1] / errs[2] == pytest.approx(10.0, rel=0.005)


# ----------------------------------------------------------------------------- full solution


def _printed_roots(ratio, case, alpha):
    A, B, C = an.full_solution_coefficients(ratio, *case, alpha)
    sq = np.sqrt(A * A + B * B - C * C)
    n2 = A * A + B * B
    return (A * C + B * sq) / n2, (A * C - B * sq) / n2, (B * C - A * sq) / n2, (B * C + A * sq) / n2


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("ratio", [0.01, 0.1, 0.3, 1.0, 3.0])
@pytest.mark.parametrize("alpha", [1, 2])
def test_printed_root_equals_atan2_form_and_other_root_is_mirror(case, ratio, alpha):
    cos_plus, cos_minus, sin_plus, sin_minus = _printed_roots(ratio, case, alpha)
    A, B, C = an.full_solution_coefficients(ratio, *case, alpha)
    assert B < 0  # B keeps its sign: (1/alpha) dP_wg/dP_og = -ratio/alpha
    t = an.theta_app(ratio, *case, alpha)
    assert 0 < t < np.pi
    assert np.cos(t) == pytest.approx(cos_plus, abs=1e-13)
    assert an.cos_theta_app(ratio, *case, alpha) == pytest.approx(np.cos(t), abs=1e-13)
    assert sin_plus > 0 and np.sin(t) == pytest.approx(sin_plus, abs=1e-12)
    # both roots solve Eq. 12 written as A cos + B sin = C ...
    assert A * cos_plus + B * sin_plus == pytest.approx(C, abs=1e-13)
    assert A * cos_minus + B * sin_minus == pytest.approx(C, abs=1e-13)
    # ... but the other one is the mirror solution (sin theta_app < 0); |B| would pick it
    assert sin_minus < 0
    assert cos_minus != pytest.approx(cos_plus, abs=1e-6)


@pytest.mark.parametrize("case", CASES)
def test_full_solution_satisfies_eq12(case):
    for ratio in (0.05, 0.5, 5.0):
        for alpha in (1, 2):
            t = an.theta_app(ratio, *case, alpha)
            to, tw, tg, cow, cog = case
            lhs = np.sin(tg) * (np.cos(cow) - np.cos(tw - t)) / (np.sin(tw) * (np.cos(cog) + np.cos(t + tg)))
            assert lhs == pytest.approx(1 + ratio / alpha, rel=1e-11)


@pytest.mark.parametrize("case", CASES)
def test_lambdas_match_taylor_fit_of_full_solution(case):
    n, xmax = 60, 0.05
    x = xmax * (1 - np.cos(np.pi * (np.arange(n) + 0.5) / n)) / 2  # Chebyshev nodes on [0, xmax]
    y = an.cos_theta_app_from_xi(x, *case)
    coef = Polynomial.fit(x, y, 10).convert().coef
    assert coef[0] == pytest.approx(an.cos_theta_app_vanishing(*case), abs=1e-12)
    l1, l2 = an.lambda_1(*case), an.lambda_2(*case)
    assert abs(l2) > 1e-3  # the check below would be vacuous otherwise
    assert coef[1] == pytest.approx(l1, abs=1e-10)
    assert coef[2] == pytest.approx(l2, abs=1e-8)


@pytest.mark.parametrize("case", CASES)
def test_expansion_error_orders(case):
    """Linear expansion error ~ xi^2, quadratic ~ xi^3 (halving the ratio: 4x and 8x)."""
    alpha = 2
    e_lin, e_quad = [], []
    for r in (0.004, 0.002, 0.001):
        exact = an.cos_theta_app(r, *case, alpha)
        e_lin.append(abs(an.cos_theta_app_linear(r, *case, alpha) - exact))
        e_quad.append(abs(an.cos_theta_app_quadratic(r, *case, alpha) - exact))
    assert e_lin[1] / e_lin[2] == pytest.approx(4.0, rel=0.02)
    assert e_quad[1] / e_quad[2] == pytest.approx(8.0, rel=0.05)
    assert e_quad[2] < e_lin[2]


def test_xi_and_radius_ratio():
    to, tw, tg = SYMMETRIC[:3]
    gow, gwg, gog = an.tensions_from_neumann(to, tw, tg)
    assert an.xi(0.6, to, tw, 2) == pytest.approx(gog / gwg * 0.3)
    assert an.radius_ratio(0.6, to, tw, tg, 2) == pytest.approx(gog / gow * 1.3)
    # xi = r_og/r_wg with the pressure radii
    for alpha in (1, 2):
        dP_wg, dP_og = 0.8, -2.5
        R = an.pressure_radii(dP_wg, dP_og, gow, gwg, gog, alpha)
        assert an.xi(-dP_wg / dP_og, to, tw, alpha) == pytest.approx(R.r_og / R.r_wg, rel=1e-14)
    # Eq. 6 from the 2D pressures (Eq. 8), alpha = 1
    R = an.pressure_radii(0.8, -2.5, gow, gwg, gog, 1)
    assert R["r_og"] / R["r_ow"] == pytest.approx(an.radius_ratio(0.8 / 2.5, to, tw, tg, 1), rel=1e-14)


def test_pressure_radii_conventions():
    R = an.pressure_radii(2.0, -0.5, 0.3, 1.2, 0.7, 2)
    assert tuple(R) == pytest.approx((2 * 1.2 / 2.0, 0.7 / 0.5, 0.3 / 2.5))
    r_wg, r_og, r_ow = R
    assert (R.r_wg, R["r_og"], R[2]) == (r_wg, r_og, r_ow)
    assert dict(R) == {"r_wg": r_wg, "r_og": r_og, "r_ow": r_ow}
    flat = an.pressure_radii(1.0, 0.0, 1.0, 1.0, 1.0, 1)
    assert flat.r_og == np.inf


def test_paper_claim_slope_is_largest_when_theta_w_equals_theta_g():
    """Fig. 7: with theta_o = 40 deg the linear slope peaks at theta_w = theta_g and vanishes at the ends."""
    to = d(40.0)
    tw = d(np.linspace(140.5, 179.5, 391))
    tg = 2 * np.pi - to - tw
    slope = an.lambda_1(to, tw, tg, d(15.0), d(15.0)) * np.sin(tw) / np.sin(to)  # d cos / d ratio, alpha = 1
    assert np.degrees(tw[np.argmax(slope)]) == pytest.approx(160.0, abs=0.1)
    assert np.all(slope > 0)
    peak = np.argmax(slope)
    assert np.all(np.diff(slope[: peak + 1]) > 0) and np.all(np.diff(slope[peak:]) < 0)
    # 0.5 deg from either end of the physical interval the slope is down to ~6% of its peak
    assert slope[0] < 0.1 * slope.max() and slope[-1] < 0.1 * slope.max()
    assert slope[0] == pytest.approx(slope[-1], rel=1e-9)  # mirror symmetry about theta_w = theta_g


# ----------------------------------------------------------------------------- exact 2D geometry


def _arc_to_substrate(T, e, center, cb_tangent):
    """Follow the circle through T (leaving along unit vector e) to the point whose tangent, pointed
    back toward T, is ``cb_tangent``. Returns (point, swept angle in [0, 2 pi))."""
    v = T - center
    R = np.hypot(*v)
    s = np.sign(e[0] * (center - T)[1] - e[1] * (center - T)[0])  # +1: centre on the left, ccw
    # travel tangent at polar angle psi is s * (-sin psi, cos psi); it must equal -cb_tangent
    u = -np.asarray(cb_tangent)
    psi = np.arctan2(-s * u[0], s * u[1])
    psi_T = np.arctan2(v[1], v[0])
    swept = (s * (psi - psi_T)) % (2 * np.pi)
    return center + R * np.array([np.cos(psi), np.sin(psi)]), swept


def exact_ridge_2d(dP_wg, dP_og, tensions, neumann, cb):
    """All equilibria of the 2D ridge built from arcs; each as dict(theta, h, valid, ...).

    Triple point T at the origin, droplet to the left. Tension directions turn with theta_app;
    the ow and og arcs have the radii given by the pressures, with their centres on the
    high-pressure side, and must meet the substrate y = -h at the CB angles (through the oil).
    """
    gow, gwg, gog = tensions
    to, tw, tg = neumann
    cow, cog = cb
    r_ow = gow / (dP_wg - dP_og)
    r_og = -gog / dP_og
    T = np.zeros(2)
    e = lambda phi: np.array([np.cos(phi), np.sin(phi)])  # noqa: E731

    def arcs(t):
        e_wg, e_ow, e_og = e(np.pi - t), e(np.pi - t + tw), e(np.pi - t - tg)
        assert np.allclose(gwg * e_wg + gow * e_ow + gog * e_og, 0.0, atol=1e-12)
        n_drop = np.array([e_ow[1], -e_ow[0]])  # e_ow turned towards e_wg (droplet side)
        n_gas = np.array([-e_og[1], e_og[0]])  # e_og turned towards e_wg (gas side)
        p_ow, sw_ow = _arc_to_substrate(T, e_ow, T + r_ow * n_drop, (np.cos(cow), np.sin(cow)))
        p_og, sw_og = _arc_to_substrate(T, e_og, T + r_og * n_gas, (-np.cos(cog), np.sin(cog)))
        return p_ow, p_og, sw_ow, sw_og

    def f(t):
        p_ow, p_og, _, _ = arcs(t)
        return p_ow[1] - p_og[1]

    grid = np.linspace(1e-6, np.pi - 1e-6, 721)
    vals = np.array([f(t) for t in grid])
    sols = []
    for i in np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0):
        t = brentq(f, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15, maxiter=200)
        p_ow, p_og, sw_ow, sw_og = arcs(t)
        h = -p_ow[1]
        valid = h > 0 and 0 < sw_ow < np.pi and 0 < sw_og < np.pi and p_ow[0] < p_og[0]
        sols.append(dict(theta=t, h=h, valid=valid, a=p_ow[0], b=p_og[0]))
    return sols, r_ow, r_og


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("ratio", [0.03, 0.3, 1.0, 3.0, 30.0, 100.0])
def test_exact_2d_ridge_geometry(case, ratio):
    to, tw, tg, cow, cog = case
    tensions = an.tensions_from_neumann(to, tw, tg, gamma_wg=0.8)
    dP_og = -1.7
    dP_wg = -ratio * dP_og
    sols, r_ow, r_og = exact_ridge_2d(dP_wg, dP_og, tensions, (to, tw, tg), (cow, cog))
    valid = [s for s in sols if s["valid"]]
    assert len(valid) == 1, sols
    (sol,) = valid
    # the analytic full solution is the (unique) physical equilibrium
    assert sol["theta"] == pytest.approx(an.theta_app(ratio, *case, 1), abs=1e-11)
    R = an.pressure_radii(dP_wg, dP_og, *tensions, 1)
    assert (R.r_ow, R.r_og) == pytest.approx((r_ow, r_og), rel=1e-15)
    h_ow, h_og = an.ridge_height(R.r_ow, R.r_og, sol["theta"], tw, tg, cow, cog)
    assert h_ow == pytest.approx(sol["h"], rel=1e-9)
    assert h_og == pytest.approx(sol["h"], rel=1e-9)
    # Eq. 11, the geometric interpretation, exact in 2D
    assert np.cos(sol["theta"]) == pytest.approx(an.cos_theta_app_geometric(*case, sol["h"], R.r_wg), abs=1e-11)
    assert an.cos_theta_app(ratio, *case, 1) == pytest.approx(np.cos(sol["theta"]), abs=1e-11)


@pytest.mark.parametrize("case", CASES)
def test_rotation_of_the_neumann_triangle_eq14(case):
    """Delta theta_app ~ -h/r to first order (the corrected sign): the ridge lowers the angle."""
    to, tw, tg, cow, cog = case
    tensions = an.tensions_from_neumann(to, tw, tg)
    ts = an.theta_app_vanishing(*case)
    rel = []
    for ratio in (1e-2, 1e-3):
        dP_og = -1.0
        dP_wg = ratio
        R = an.pressure_radii(dP_wg, dP_og, *tensions, 1)
        t = an.theta_app(ratio, *case, 1)
        h, _ = an.ridge_height(R.r_ow, R.r_og, t, tw, tg, cow, cog)
        r = R.r_wg * np.sin(t)
        assert h > 0 and t < ts
        rel.append(abs((t - ts) / an.delta_theta_app(h, r) - 1))
    assert rel[1] < 0.02
    # the error vanishes at least linearly in the ratio (quadratically when theta_app^S = 90 deg)
    assert rel[0] / rel[1] > 8.0


# ----------------------------------------------------------------------------- errors


FUNCS_WITH_RATIO = [an.cos_theta_app, an.theta_app, an.cos_theta_app_linear, an.cos_theta_app_quadratic]


@pytest.mark.parametrize("func", FUNCS_WITH_RATIO)
def test_neumann_angle_outside_range(func):
    with pytest.raises(ValueError, match=r"theta_w must lie strictly in \(0, pi\)"):
        func(0.1, d(40.0), d(190.0), d(130.0), d(15.0), d(15.0), 1)
    with pytest.raises(ValueError, match=r"theta_o must lie strictly in \(0, pi\)"):
        func(0.1, 0.0, np.pi, np.pi, d(15.0), d(15.0), 1)


@pytest.mark.parametrize("func", FUNCS_WITH_RATIO)
def test_neumann_angles_not_summing_to_two_pi(func):
    with pytest.raises(ValueError, match="must sum to 2 pi"):
        func(0.1, d(40.0), d(160.0), d(150.0), d(15.0), d(15.0), 1)
    with pytest.raises(ValueError, match="must sum to 2 pi"):
        an.tensions_from_neumann(d(40.0), d(160.0), d(160.0) + 1e-6)
    an.validate_neumann(d(40.0), d(160.0), d(160.0) + 1e-12)  # round-off is accepted


@pytest.mark.parametrize("func", FUNCS_WITH_RATIO)
def test_negative_pressure_ratio(func):
    with pytest.raises(ValueError, match=r"pressure_ratio = -dP_wg/dP_og must be >= 0"):
        func(-0.1, *SYMMETRIC, 1)
    with pytest.raises(ValueError, match="pressure_ratio"):
        func(np.array([0.1, -1e-9]), *SYMMETRIC, 2)


def test_bad_alpha_and_nonfinite():
    with pytest.raises(ValueError, match="alpha must be positive"):
        an.theta_app(0.1, *SYMMETRIC, 0)
    with pytest.raises(ValueError, match="must be finite"):
        an.theta_app(np.nan, *SYMMETRIC, 1)


def test_triangle_inequality():
    with pytest.raises(ValueError, match="triangle inequality"):
        an.neumann_from_tensions(1.0, 3.0, 1.0)
    with pytest.raises(ValueError, match="triangle inequality"):
        an.neumann_from_tensions(np.array([1.0, 2.0]), 1.0, 1.0)  # equality: degenerate
    with pytest.raises(ValueError, match="positive"):
        an.neumann_from_tensions(-1.0, 1.0, 1.0)


NO_EQ = tuple(d([40.0, 160.0, 160.0, 150.0, 5.0]))  # cos(theta_app^S) ~ 0.991: exists at ratio 0.2, not at 0.5
ABOVE_PI = tuple(d([60.0, 150.0, 150.0, 60.0, 165.0]))  # the '+' root passes pi at ratio 3


@pytest.mark.parametrize("func", [an.cos_theta_app, an.theta_app])
def test_no_equilibrium_raises_never_nan(func):
    assert np.isfinite(func(0.2, *NO_EQ, 1))
    with np.errstate(all="raise"):
        with pytest.raises(ValueError, match="no equilibrium exists"):
            func(0.5, *NO_EQ, 1)
        with pytest.raises(ValueError, match="no equilibrium exists"):
            func(np.array([0.0, 0.2, 0.5]), *NO_EQ, 1)  # one bad element
        with pytest.raises(ValueError, match="no equilibrium exists"):
            func(3.0, *ABOVE_PI, 1)
    assert np.isfinite(func(0.5, *ABOVE_PI, 1))


def test_no_vanishing_ridge_equilibrium():
    p = d([40.0, 160.0, 160.0, 170.0, 10.0])  # Eq. 2 gives cos > 1
    assert an.cos_theta_app_vanishing(*p) > 1
    for f in (an.theta_app_vanishing, an.lambda_1, an.lambda_2):
        with pytest.raises(ValueError, match="no equilibrium exists"):
            f(*p)
    with pytest.raises(ValueError, match="no equilibrium exists"):
        an.theta_app(0.0, *p, 1)


def test_xi_input_checks():
    with pytest.raises(ValueError, match="xi must be >= 0"):
        an.theta_app_from_xi(-0.1, *SYMMETRIC)


# ----------------------------------------------------------------------------- vectorisation


def test_vectorised_calls_match_scalar_calls():
    ratio = np.array([[0.0], [0.1], [1.0]])  # (3, 1)
    to = d(np.array([20.0, 40.0, 60.0, 80.0]))  # (4,)
    tw = np.pi - to / 2 + d(3.0)
    tg = 2 * np.pi - to - tw
    cow, cog = d(15.0), d(np.array([10.0, 15.0, 20.0, 25.0]))
    for alpha in (1, 2):
        for func in FUNCS_WITH_RATIO:
            out = func(ratio, to, tw, tg, cow, cog, alpha)
            assert out.shape == (3, 4)
            for i in range(3):
                for j in range(4):
                    scalar = func(float(ratio[i, 0]), to[j], tw[j], tg[j], cow, cog[j], alpha)
                    assert np.ndim(scalar) == 0
                    assert out[i, j] == pytest.approx(scalar, abs=1e-15)
        x = an.xi(ratio, to, tw, alpha)
        rr = an.radius_ratio(ratio, to, tw, tg, alpha)
        for i in range(3):
            for j in range(4):
                assert x[i, j] == an.xi(float(ratio[i, 0]), to[j], tw[j], alpha)
                assert rr[i, j] == an.radius_ratio(float(ratio[i, 0]), to[j], tw[j], tg[j], alpha)
    for func in (an.cos_theta_app_vanishing, an.theta_app_vanishing, an.lambda_1, an.lambda_2):
        out = func(to, tw, tg, cow, cog)
        assert out.shape == (4,)
        for j in range(4):
            assert out[j] == pytest.approx(func(to[j], tw[j], tg[j], cow, cog[j]), abs=1e-15)
    g = an.tensions_from_neumann(to, tw, tg)
    assert all(np.shape(v) == (4,) for v in g)
    back = an.neumann_from_tensions(*g)
    np.testing.assert_allclose(back, np.broadcast_arrays(to, tw, tg), atol=1e-12)
    h = an.ridge_height(np.array([1.0, 2.0]), 3.0, d(80.0), tw[1], tg[1], cow, cog[1])
    assert h[0].shape == (2,) and h[1].shape == ()


def test_scalar_calls_return_scalars():
    assert isinstance(an.theta_app(0.3, *SYMMETRIC, 1), float)
    assert isinstance(an.cos_theta_app(0.3, *SYMMETRIC, 2), float)
    assert isinstance(an.xi(0.3, SYMMETRIC[0], SYMMETRIC[1], 2), float)


def test_module_does_not_import_jax():
    """The analytic module must import fast: loaded on its own, it pulls in no JAX."""
    code = (
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location('_lisfem_analytic_alone', {an.__file__!r})\n"
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)\n"
        "print('jax' in sys.modules)\n"
    )
    out = run_python("-c", code, check=True)
    assert out.stdout.strip() == "False"
