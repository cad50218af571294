"""Fits to measurements (lisfem.studies.fitting): synthetic data from the exact 2D construction are
recovered, the stated uncertainties are right (coverage over seeded noisy trials), a target out
of reach is named, profiles fit."""

import math

import numpy as np
import pytest

import lisfem
from lisfem.studies.fitting import FitError, Profile, fit
from lisfem.lis.reference import lis_2d_exact

d = np.radians
TRUE = dict(oil_volume=2e-3, theta_ow_cb=d(15))
FIXED = dict(model="string", theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_og_cb=d(15),
             droplet_volume=1.0, element="arc")
START = dict(oil_volume=3e-3, theta_ow_cb=d(20))


def exact(oil_volume=TRUE["oil_volume"], theta_ow_cb=TRUE["theta_ow_cb"]):
    return lis_2d_exact(d(40), d(160), d(160), theta_ow_cb, d(15), 1.0, oil_volume)


def test_exact_data_are_recovered():
    # arcs: the discrete 2D equilibrium is exact, so exact data give the parameters back
    # (measured 1.5e-14 relative)
    ref = exact()
    res = fit(lisfem.lis_droplet, {"theta_app": (ref.theta_app, 1e-4), "h": (ref.h, 1e-4)},
              free=START, fixed=FIXED)
    assert res.success, res.message
    for k, v in TRUE.items():
        assert res.params[k] == pytest.approx(v, rel=1e-7)
    assert res.chi2 < 1e-12
    assert res.dof == 0
    assert res.solution.success


def test_uncertainty_matches_linear_propagation():
    # the covariance is (J^T J)^-1 of the weighted Jacobian: check it against a Jacobian made
    # by differencing the exact construction
    ref = exact()
    s_th, s_h = 1e-4, 1e-4
    res = fit(lisfem.lis_droplet, {"theta_app": (ref.theta_app, s_th), "h": (ref.h, s_h)},
              free=START, fixed=FIXED)
    J = np.zeros((2, 2))
    for j, k in enumerate(("oil_volume", "theta_ow_cb")):
        h = 1e-5 * TRUE[k]
        a, b = exact(**{k: TRUE[k] + h}), exact(**{k: TRUE[k] - h})
        J[0, j] = (a.theta_app - b.theta_app) / (2 * h) / s_th
        J[1, j] = (a.h - b.h) / (2 * h) / s_h
    cov = np.linalg.inv(J.T @ J)
    assert np.allclose(res.covariance, cov, rtol=1e-5)


def test_out_of_reach_angle_names_the_bound():
    # with both CB angles fixed theta_app^S = 90 deg here; every ridge lowers the angle
    fixed = dict(FIXED, theta_ow_cb=d(15))
    with pytest.raises(FitError, match=r"theta_app\^S = 90 deg"):
        fit(lisfem.lis_droplet, {"theta_app": (d(95), d(0.1))}, free={"oil_volume": 2e-3},
            fixed=fixed)


def test_underdetermined_and_bad_data_are_refused():
    with pytest.raises(FitError, match="underdetermined"):
        fit(lisfem.lis_droplet, {"theta_app": (1.5, 1e-3)}, free=START, fixed=FIXED)
    with pytest.raises(FitError, match="sigma positive"):
        fit(lisfem.lis_droplet, {"theta_app": (1.5, 0.0)}, free={"oil_volume": 2e-3},
            fixed=dict(FIXED, theta_ow_cb=d(15)))


def test_profile_fit():
    # measured points on the oil-gas interface (exact arc), straight edges: the oil volume
    # comes back within its uncertainty (discretisation ~1e-6 of the distance, sigma 1e-4)
    ref = exact()
    pts = ref.arc_points("og", 12)[1:-1]
    fixed = dict(FIXED, theta_ow_cb=TRUE["theta_ow_cb"], element="linear", resolution=64)
    res = fit(lisfem.lis_droplet, {"og": Profile("og", pts, 1e-4)},
              free={"oil_volume": 2.5e-3}, fixed=fixed)
    assert res.success, res.message
    err = res.errors["oil_volume"]
    assert abs(res.params["oil_volume"] - TRUE["oil_volume"]) <= 3 * err
    assert err < 1e-5


@pytest.mark.slow
def test_noisy_trials_cover_the_truth():
    # 50 seeded trials with Gaussian noise of the stated sigma: each recovered parameter lies
    # within 2 sigma (its own reported error) of the truth in >= 90% of them (95.4% expected)
    ref = exact()
    s_th, s_h = 2e-4, 2e-4
    rng = np.random.default_rng(2024)
    hits = {k: 0 for k in TRUE}
    pulls = {k: [] for k in TRUE}
    n = 50
    for _ in range(n):
        data = {"theta_app": (ref.theta_app + s_th * rng.standard_normal(), s_th),
                "h": (ref.h + s_h * rng.standard_normal(), s_h)}
        res = fit(lisfem.lis_droplet, data, free=dict(TRUE), fixed=FIXED)
        assert res.success, res.message
        for k, v in TRUE.items():
            pull = (res.params[k] - v) / res.errors[k]
            pulls[k].append(pull)
            hits[k] += abs(pull) <= 2
    for k in TRUE:
        assert hits[k] >= 0.9 * n, (k, hits[k])
        # the spread of the pulls is ~1 if the errors are right (not only >= 90% covered)
        assert 0.7 < np.std(pulls[k]) < 1.3, (k, np.std(pulls[k]))
