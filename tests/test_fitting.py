"""Fits to measurements (lisfem.studies.fitting): synthetic data from the exact 2D construction are
recovered, the stated uncertainties are right (coverage over seeded noisy trials), a target out
of reach is named, profiles fit."""

import math

import numpy as np
import pytest

import lisfem
from lisfem.studies import fitting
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
    # comes back within its uncertainty (measured pull -0.69), which includes the model's
    # error: the 64 edges' own distance to the exact points is up to 3.27e-5 (sigma 1e-4), and
    # the estimate from the levels is 3.21e-5; above the 0.1 sigma target, so said in message
    ref = exact()
    pts = ref.arc_points("og", 12)[1:-1]
    fixed = dict(FIXED, theta_ow_cb=TRUE["theta_ow_cb"], element="linear", resolution=64)
    res = fit(lisfem.lis_droplet, {"og": Profile("og", pts, 1e-4)},
              free={"oil_volume": 2.5e-3}, fixed=fixed)
    assert res.success, res.message
    err = res.errors["oil_volume"]
    assert abs(res.params["oil_volume"] - TRUE["oil_volume"]) <= 3 * err
    assert err < 1e-5
    sol = lisfem.minimize(lisfem.lis_droplet(**dict(fixed, oil_volume=TRUE["oil_volume"])))
    true_model_error = np.abs(fitting._profile_residuals(sol, Profile("og", pts, 1e-4))).max()
    assert 0.9 < max(res.model_errors["og"]) / true_model_error < 1.1
    assert "model-error target" in res.message and "og" in res.message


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


# --- the forward model's own error (straight edges: not exact) ------------------------------

STRAIGHT = {k: v for k, v in FIXED.items() if k != "element"}    # 128 straight edges
S_TH, S_H = 1e-6, 1e-8       # the sigmas: far below the 128-edge model error


def exact_data(s_th=S_TH, s_h=S_H):
    ref = exact()
    return {"theta_app": (ref.theta_app, s_th), "h": (ref.h, s_h)}


def exact_jacobian():
    """d(theta_app, h)/d(oil_volume, theta_ow_cb) by central differences of the exact
    construction (unweighted)."""
    J = np.zeros((2, 2))
    for j, k in enumerate(("oil_volume", "theta_ow_cb")):
        h = 1e-5 * TRUE[k]
        a, b = exact(**{k: TRUE[k] + h}), exact(**{k: TRUE[k] - h})
        J[:, j] = [(a.theta_app - b.theta_app) / (2 * h), (a.h - b.h) / (2 * h)]
    return J


def test_straight_edges_without_model_check_are_biased():
    # what the model check repairs (the report): on 128 straight edges the fitted oil
    # volume lies 16.6 sigma from the truth (measured), chi2 ~ 1e-13, and nothing says so
    # but the message that the model error was not estimated
    res = fit(lisfem.lis_droplet, exact_data(), free=START, fixed=STRAIGHT, model_accuracy=None)
    assert res.success
    assert abs(res.params["oil_volume"] - TRUE["oil_volume"]) > 10 * res.errors["oil_volume"]
    assert "not estimated" in res.message
    assert res.model_errors == {}


def test_straight_edges_with_model_error_cover_the_truth():
    # default model check (target 0.1 sigma): the truth within 3 reported sigma (measured
    # pulls 5.6e-4 and 7e-6), the errors the linear propagation of data + model covariance
    # through the exact construction's Jacobian (measured agreement 1.2e-8: the covariance's
    # Jacobian is extrapolated over the check's levels), and not inflated: the model adds
    # 0.015% to h's variance (measured share 1.5e-4), the errors 6.7e-6 above the data's alone
    res = fit(lisfem.lis_droplet, exact_data(), free=START, fixed=STRAIGHT)
    assert res.success, res.message
    for k, v in TRUE.items():
        assert abs(res.params[k] - v) <= 3 * res.errors[k], (k, res.params[k], res.errors[k])
    assert set(res.model_errors) == {"theta_app", "h"}
    assert res.model["target_met"]
    for k, s in (("theta_app", S_TH), ("h", S_H)):
        m = res.model_errors[k]
        assert 0 < m <= 0.1 * s
        assert res.model_error_share[k] == pytest.approx(m * m / (s * s + m * m), rel=1e-12)
    J = exact_jacobian()
    var = np.array([S_TH ** 2 + res.model_errors["theta_app"] ** 2,
                    S_H ** 2 + res.model_errors["h"] ** 2])
    cov_total = np.linalg.inv(J.T @ (J / var[:, None]))
    cov_data = np.linalg.inv(J.T @ (J / np.array([S_TH ** 2, S_H ** 2])[:, None]))
    for i, k in enumerate(TRUE):
        assert res.errors[k] == pytest.approx(math.sqrt(cov_total[i, i]), rel=5e-8)
        assert 1 <= res.errors[k] / math.sqrt(cov_data[i, i]) < 1 + 3e-5
    assert res.model["jacobian"].startswith("model check")
    # the reported correction is the model's: extrapolated value - the 128-edge value
    assert res.model["extrapolated"] == ["theta_app", "h"]
    assert res.model["edges"] >= 256
    rec = res.asdict()
    assert rec["model_errors"]["h"] == res.model_errors["h"]


def test_arc_elements_model_error_is_tiny():
    # arcs are exact in 2D: the truth comes back to round-off (measured 3e-15 relative, 1.3e-10
    # with --perturb=1e-13:7) and the model's estimated error, the estimator's round-off floor
    # (shares of the variance 2.1e-7 and 2.6e-6 measured, 1.5e-6 and 1.8e-5 perturbed), meets
    # the target in one check
    res = fit(lisfem.lis_droplet, exact_data(), free=START, fixed=FIXED)
    assert res.success, res.message
    for k, v in TRUE.items():
        assert res.params[k] == pytest.approx(v, rel=1e-8)
    assert res.model["target_met"] and res.model["corrections"] == 1
    for k, s in (("theta_app", S_TH), ("h", S_H)):
        assert res.model_errors[k] <= 0.1 * s


def test_model_error_above_sigma_is_a_failed_status():
    # sigmas far below what 64 straight edges can give (max_edges caps the refinement): the
    # fit says so in status 3 and its message names the data and the cap
    res = fit(lisfem.lis_droplet, exact_data(1e-10, 1e-12), free=START,
              fixed=dict(STRAIGHT, resolution=32), max_edges=64)
    assert res.status == 3 and not res.success
    assert "exceeds the data's sigma" in res.message and "max_edges=64" in res.message
    assert "theta_app" in res.message and "h (" in res.message
    assert not res.model["target_met"]
    assert res.model_errors["h"] > 1e-12 and res.model_error_share["h"] > 0.5
    # the errors are honest all the same: the truth within 3 of them (measured pulls < 0.2)
    for k, v in TRUE.items():
        assert abs(res.params[k] - v) <= 3 * res.errors[k]


def test_model_accuracy_is_checked():
    with pytest.raises(FitError, match="model_accuracy"):
        fit(lisfem.lis_droplet, exact_data(), free=START, fixed=FIXED, model_accuracy=0)


def test_axisymmetric_cap_fit_covers_the_truth():
    # 3D: a sessile drop without gravity is a spherical cap (reference.cap_3d_exact); its
    # pressure and energy (sigma 1e-6 each) on 32 straight generating edges, volume and Young
    # angle fitted from a start 30% / 15 deg away. The mesh alone puts theta_young 176 sigma
    # off (measured); with the model check the truth lies within 3 sigma (measured 0.002)
    from lisfem.exact.reference import cap_3d_exact
    ref = cap_3d_exact(1.0, d(60))
    data = {"pressure_drop": (ref.pressure, 1e-6), "energy": (ref.energy, 1e-6)}
    truth = dict(volume=1.0, theta_young=d(60))
    res = fit(lisfem.sessile_drop, data, free=dict(volume=1.3, theta_young=d(75)),
              fixed=dict(model="axisymmetric", resolution=32))
    assert res.success, res.message
    for k, v in truth.items():
        assert abs(res.params[k] - v) <= 3 * res.errors[k], (k, res.params[k], res.errors[k])
    assert res.model["target_met"] and res.model["edges"] >= 64
    assert all(0 < res.model_errors[k] <= 1e-7 for k in data)
    # the correction is the 32-edge mesh's own error (truth - its value at the truth: -1.9e-4
    # energy, -1.2e-4 pressure, ~150 sigma), within the estimated model error (measured gap
    # 2.3e-9 and 1.6e-9 against estimates 1.2e-8 and 8.1e-9)
    sol = lisfem.minimize(lisfem.sessile_drop("axisymmetric", volume=1.0, theta_young=d(60),
                                              resolution=32))
    for k, mesh, exact_value in (("energy", float(sol.energy), ref.energy),
                                 ("pressure_drop", float(sol.pressures["drop"]), ref.pressure)):
        assert abs(res.model_corrections[k] - (exact_value - mesh)) <= res.model_errors[k], k
        assert abs(exact_value - mesh) > 100 * data[k][1]


@pytest.mark.slow
def test_axisymmetric_lis_fit_covers_the_truth():
    # a 3D LIS droplet (32 straight edges per interface) fitted to exact data from the
    # Young-Laplace shooting reference (theta_app sigma 1e-5 rad, h sigma 1e-6): the mesh alone
    # puts the parameters 10.6 and 37 sigma off (measured); with the model check (to 256 edges,
    # extrapolated) the truth lies within 3 sigma (measured pulls 0.004 and 0.024), and the
    # errors are not inflated: theta_app's model share was 0.0037
    from lisfem.lis.reference import lis_axisymmetric_reference
    ref = lis_axisymmetric_reference(d(40), d(160), d(160), d(15), d(15), 1.0, 0.02, rtol=1e-12)
    truth = dict(oil_volume=0.02, theta_ow_cb=d(15))
    fixed = dict(FIXED, model="axisymmetric", element="linear", resolution=32)
    data = {"theta_app": (ref.theta_app, 1e-5), "h": (ref.h, 1e-6)}
    res = fit(lisfem.lis_droplet, data, free=dict(oil_volume=0.025, theta_ow_cb=d(20)),
              fixed=fixed)
    assert res.success, res.message
    for k, v in truth.items():
        assert abs(res.params[k] - v) <= 3 * res.errors[k], (k, res.params[k], res.errors[k])
    assert res.model["target_met"] and res.model["extrapolated"] == ["theta_app", "h"]
    assert all(res.model_error_share[k] < 0.01 for k in data)
