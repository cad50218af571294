"""The LIS droplet in 2D, where every interface is an arc and Eq. 13 (alpha = 1) is exact."""

import numpy as np
import pytest

import lisfem
from lisfem.lis import analytic
from lisfem.lis import reference
from lisfem.accuracy import roundoff_noise

D = np.radians
SYM = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15))


def asym(theta_w):
    return dict(theta_o=D(40), theta_w=D(theta_w), theta_g=D(320 - theta_w),
                theta_ow_cb=D(15), theta_og_cb=D(15))


# bounds per case, about 4x the errors measured at the default 128 edges per interface
# (theta_app - Eq. 13 in deg, Eq. 4 h relative, Eq. 11 absolute, fitted/pressure radii relative);
# measured e.g. sym 2e-3: 8.0e-5 deg, 3.5e-5, 3.5e-13, 8.0e-6; tw175 1e-2: 5.0e-3 deg, 3.7e-4,
# 2.6e-5, 1.2e-5
TOL = {("sym", 1.2e-5): (3e-5, 1.5e-4, 3e-12, 3e-5), ("sym", 1e-4): (8e-5, 1.5e-4, 4e-12, 3e-5),
       ("sym", 2e-3): (3e-4, 1.5e-4, 2e-12, 3e-5), ("sym", 3e-2): (4.5e-4, 1e-4, 2e-13, 4.5e-5),
       ("tw145", 1e-4): (1e-3, 2e-5, 1.2e-5, 7e-5), ("tw145", 1e-2): (9e-4, 3.5e-5, 1e-5, 8e-5),
       ("tw150", 1e-4): (1.1e-3, 2.7e-5, 1.6e-5, 5e-5), ("tw150", 1e-2): (9e-4, 1.4e-5, 1.4e-5, 6e-5),
       ("tw170", 1e-4): (4.5e-3, 6e-4, 6.5e-5, 5e-5), ("tw170", 1e-2): (7e-3, 6e-4, 5.5e-5, 3.7e-5),
       ("tw175", 1e-4): (1e-2, 1.5e-3, 1.2e-4, 7e-5), ("tw175", 1e-2): (1e-2, 1.5e-3, 1e-4, 5e-5)}
CASES = ([("sym", SYM, v) for v in (1.2e-5, 1e-4, 2e-3, 3e-2)]
         + [(f"tw{tw}", asym(tw), v) for tw in (145, 150, 170, 175) for v in (1e-4, 1e-2)])


def solve(params, oil, resolution=None, **kw):
    extra = {} if resolution is None else dict(resolution=resolution)
    s = lisfem.lis_droplet(**params, droplet_volume=1.0, oil_volume=oil, **extra)
    sol = lisfem.minimize(s, **kw)
    assert sol.success, sol.message
    return sol, lisfem.measure_lis(sol)


def _eq11_noise(sol, m):
    """The round-off noise of Eq. 11's two sides, from each quantity's measured noise
    (:func:`lisfem.accuracy.roundoff_noise`, relative). In the symmetric cases Eq. 11 holds
    to round-off (measured 3e-14..5e-12 over LISFEM_PERTURB seeds, 3.4e-12 for oil 1.2e-5 on
    one CPU against 3e-12 allowed from another's run), so the bound there is this noise:
    2e-12..8e-11, 13-100x the measured differences."""
    nz = roundoff_noise(sol, lisfem.measure_lis)
    return (abs(np.sin(m.theta_app)) * nz["theta_app"] * abs(m.theta_app)
            + abs(m.h / m.r_wg) * (nz["h"] + nz["r_wg"]))


@pytest.mark.parametrize("name, params, oil", CASES, ids=[f"{c[0]}-{c[2]:g}" for c in CASES])
def test_theta_app_matches_eq13_at_default_resolution(name, params, oil):
    sol, m = solve(params, oil)
    t_eq13, t_h, t_eq11, t_r = TOL[(name, oil)]
    # Eq. 13 at the measured pressure ratio, alpha = 1 (exact in 2D)
    eq13 = analytic.theta_app(m.pressure_ratio, *params.values(), 1)
    assert abs(np.degrees(m.theta_app - eq13)) < t_eq13
    assert m.theta_app_eq13 == pytest.approx(eq13, abs=1e-14)
    # h: Eq. 4 from the fitted radii (both forms), and the geometric identity Eq. 11
    assert m.h_eq4_fit_ow == pytest.approx(m.h, rel=t_h)
    assert m.h_eq4_fit_og == pytest.approx(m.h, rel=t_h)
    cs = analytic.cos_theta_app_vanishing(*params.values())
    assert abs(np.cos(m.theta_app) - (cs + m.h / m.r_wg)) < max(t_eq11, _eq11_noise(sol, m))
    # 2D: fitted and pressure radii agree (every interface is an arc)
    assert m.r_og_lsq == pytest.approx(m.r_og_pressure, rel=t_r)
    assert m.r_ow_lsq == pytest.approx(m.r_ow_pressure, rel=t_r)
    # Newton from the builder's guess: at most 20 iterations in all (every level together)
    assert sol.nit <= 20
    # no vertex off its constraint
    X = sol.x
    lm = sol.scene.landmarks
    assert abs(X[lm["apex"], 0]) < 1e-13
    assert abs(X[lm["contact_ow"], 1]) < 1e-13 and abs(X[lm["contact_og"], 1]) < 1e-13


# measured (sym / tw150): dP_wg 6.2e-6 / 4.7e-6, dP_og 3.0e-5 / 1.5e-5, theta_app 8.5e-7 /
# 2.7e-4 deg, h 1.1e-5 / 3.4e-6, energy 5.8e-6 / 4.2e-6 relative; bounds about 4x
@pytest.mark.parametrize("params, oil, tol", [
    (SYM, 2e-3, dict(wg=2.5e-5, og=1.2e-4, theta=4e-6, h=4.5e-5, energy=2.5e-5)),
    (asym(150), 1e-2, dict(wg=2e-5, og=6e-5, theta=1.1e-3, h=1.4e-5, energy=1.7e-5))])
def test_pressures_match_exact_arc_construction(params, oil, tol):
    sol, m = solve(params, oil)
    ex = reference.lis_2d_exact(*params.values(), droplet_area=1.0, oil_area=oil)
    assert m.dP_wg == pytest.approx(ex.dP_wg, rel=tol["wg"])
    assert m.dP_og == pytest.approx(ex.dP_og, rel=tol["og"])
    assert np.degrees(m.theta_app) == pytest.approx(np.degrees(ex.theta_app), abs=tol["theta"])
    assert m.h == pytest.approx(ex.h, rel=tol["h"])
    assert sol.energy == pytest.approx(ex.energy, rel=tol["energy"])
    # scaling identity of the half scene: E = 2 (P_w V_w/2 + P_o V_o) (measured 2.4e-13)
    assert sol.energy == pytest.approx(2 * (m.dP_wg * 0.5 + m.dP_og * oil), rel=1e-12)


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
        s = lisfem.lis_droplet(**SYM, droplet_volume=1.0, oil_volume=oil + k * dv, resolution=64)
        e[k] = lisfem.minimize(s).energy
    _, m = solve(SYM, oil, resolution=64)
    assert (e[1] - e[-1]) / (2 * dv) == pytest.approx(m.dP_og, rel=1e-6)


def test_measure_lis_refuses_a_diverged_state():
    """Non-finite pressures (a solve that failed with NON_FINITE multipliers) get a clear error,
    not NaN measures (a Scene cannot hold non-finite coordinates at all)."""
    from types import SimpleNamespace
    deg = np.radians([40, 160, 160, 15, 15])
    sc = lisfem.lis_droplet(theta_o=deg[0], theta_w=deg[1], theta_g=deg[2], theta_ow_cb=deg[3],
                            theta_og_cb=deg[4], droplet_volume=1.5, oil_volume=0.005,
                            resolution=8)
    with pytest.raises(ValueError, match="non-finite pressures"):
        lisfem.measure_lis(SimpleNamespace(scene=sc, pressures=dict(droplet=float("nan"),
                                                                    oil=-3.0)))
    # the output layer leaves the LIS block out for such a state instead
    assert lisfem.lis.lis_block(sc, dict(droplet=float("nan"), oil=-3.0)) is None
    assert lisfem.lis.lis_block(sc, dict(droplet=1.0, oil=-3.0)) is not None
