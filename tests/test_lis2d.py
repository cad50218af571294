"""The LIS droplet in 2D, where every interface is an arc and Eq. 13 (alpha = 1) is exact."""

import numpy as np
import pytest

import lisfem
from lisfem import analytic, reference, scenes

D = np.radians
SYM = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15))


def asym(theta_w):
    return dict(theta_o=D(40), theta_w=D(theta_w), theta_g=D(320 - theta_w),
                theta_ow_cb=D(15), theta_og_cb=D(15))


CASES = ([("sym", SYM, v) for v in (1.2e-5, 1e-4, 2e-3, 3e-2)]
         + [(f"tw{tw}", asym(tw), v) for tw in (145, 150, 170, 175) for v in (1e-4, 1e-2)])


def solve(params, oil, resolution=None, **kw):
    extra = {} if resolution is None else dict(resolution=resolution)
    s = scenes.lis_droplet(**params, droplet_volume=1.0, oil_volume=oil, **extra)
    sol = lisfem.minimize(s, **kw)
    assert sol.success, sol.message
    return sol, lisfem.measure_lis(sol)


@pytest.mark.parametrize("name, params, oil", CASES, ids=[f"{c[0]}-{c[2]:g}" for c in CASES])
def test_theta_app_matches_eq13_at_default_resolution(name, params, oil):
    sol, m = solve(params, oil)
    # Eq. 13 at the measured pressure ratio, alpha = 1 (exact in 2D)
    eq13 = analytic.theta_app(m.pressure_ratio, *params.values(), 1)
    assert abs(np.degrees(m.theta_app - eq13)) < 0.01
    assert m.theta_app_eq13 == pytest.approx(eq13, abs=1e-14)
    # h: Eq. 4 from the fitted radii (both forms), and the geometric identity Eq. 11
    assert m.h_eq4_fit_ow == pytest.approx(m.h, rel=1e-3)
    assert m.h_eq4_fit_og == pytest.approx(m.h, rel=1e-3)
    cs = analytic.cos_theta_app_vanishing(*params.values())
    assert np.cos(m.theta_app) == pytest.approx(cs + m.h / m.r_wg, abs=2e-4)
    # 2D: fitted and pressure radii agree (every interface is an arc)
    assert m.r_og_lsq == pytest.approx(m.r_og_pressure, rel=1e-3)
    assert m.r_ow_lsq == pytest.approx(m.r_ow_pressure, rel=1e-3)
    # Newton from the builder's guess: at most 20 iterations in all (every level together)
    assert sol.nit <= 20
    # no vertex off its constraint
    X = sol.x
    lm = sol.scene.landmarks
    assert abs(X[lm["apex"], 0]) < 1e-13
    assert abs(X[lm["contact_ow"], 1]) < 1e-13 and abs(X[lm["contact_og"], 1]) < 1e-13


@pytest.mark.parametrize("params, oil", [(SYM, 2e-3), (asym(150), 1e-2)])
def test_pressures_match_exact_arc_construction(params, oil):
    sol, m = solve(params, oil)
    ex = reference.lis_2d_exact(*params.values(), droplet_area=1.0, oil_area=oil)
    assert m.dP_wg == pytest.approx(ex.dP_wg, rel=1e-4)
    assert m.dP_og == pytest.approx(ex.dP_og, rel=1e-4)
    assert np.degrees(m.theta_app) == pytest.approx(np.degrees(ex.theta_app), abs=0.01)
    assert m.h == pytest.approx(ex.h, rel=1e-3)
    assert sol.energy == pytest.approx(ex.energy, rel=1e-5)
    # scaling identity of the half scene: E = 2 (P_w V_w/2 + P_o V_o)
    assert sol.energy == pytest.approx(2 * (m.dP_wg * 0.5 + m.dP_og * oil), rel=1e-9)


@pytest.mark.parametrize("params, oil", [(SYM, 2e-3), (asym(175), 1e-4)])
def test_theta_app_error_is_second_order(params, oil):
    res = [16, 32, 64]
    errs = []
    for n in res:
        _, m = solve(params, oil, resolution=n)
        errs.append(m.theta_app - analytic.theta_app(m.pressure_ratio, *params.values(), 1))
    order = -np.polyfit(np.log(res), np.log(np.abs(errs)), 1)[0]
    assert order >= 1.8
    # the last-edge slope is only first order: it must not be what theta_app reports
    _, m = solve(params, oil, resolution=64)
    assert abs(m.theta_app_edge - m.theta_app) > 10 * abs(errs[-1])


def test_vanishing_ridge_limit():
    prev = None
    target = analytic.theta_app_vanishing(*SYM.values())
    for oil in (1e-3, 1e-4, 1e-5):
        _, m = solve(SYM, oil, resolution=32)
        gap = abs(m.theta_app - target)
        if prev is not None:
            assert gap < prev
        prev = gap
    assert np.degrees(prev) < 0.5


def test_first_law():
    """dE = P_w dV_w + P_o dV_o for the half scene (central differences of the energy)."""
    oil, dv = 2e-3, 2e-6
    e = {}
    for k in (-1, 1):
        s = scenes.lis_droplet(**SYM, droplet_volume=1.0, oil_volume=oil + k * dv, resolution=64)
        e[k] = lisfem.minimize(s).energy
    _, m = solve(SYM, oil, resolution=64)
    assert (e[1] - e[-1]) / (2 * dv) == pytest.approx(m.dP_og, rel=1e-6)
