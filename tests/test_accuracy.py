"""Accuracy on request (issue 12): ``solve_with_error(accuracy=)``, ``lisfem run --accuracy``,
the default accuracy target of a datafile without a resolution, the ``_error`` JSON keys and
sweeps with a target. Every estimate is checked against an exact solution (``lisfem.exact.reference``,
``lisfem.lis.reference``):
an estimate may never be smaller than the true error. Measured tightness (docs/accuracy.md,
benchmarks/bench_coverage.py, also under the round-off perturbation mode): estimate/true error
1.1-10 (median 6) over the random 2D sets where the estimate is above the noise floor; the
tolerances below are the asked accuracies, which the estimates meet, and the true errors are
within them by 5-10x.
"""

import json
import math
import os

import numpy as np
import pytest

import lisfem
from lisfem.lis import reference

from catalogue_cases import CASES as CATALOGUE_CASES
from helpers import no_saddle_warnings, random_lis_sets_radians, run_cli
from lisfem.accuracy import NOISE_PER_RESIDUAL, best_estimate, roundoff_noise, solve_with_error
from lisfem.accuracy.noise import measured_values, newton_correction

HERE = os.path.dirname(__file__)
USER_FILE = os.path.join(HERE, "fe_files", "lis_ridge_user.fe")
DATA = os.path.join(HERE, "..", "datafiles")

SYM = {k: math.radians(v) for k, v in dict(theta_o=40, theta_w=160, theta_g=160,
                                           theta_ow_cb=15, theta_og_cb=15).items()}
USER_EXACT = reference.lis_2d_exact(**SYM, droplet_area=math.pi / 2, oil_area=0.005)


# --- the estimator --------------------------------------------------------------------------

def test_best_estimate_extrapolates_clean_second_order():
    exact = 1.0
    vals = [exact + 0.3 * h ** 2 + 0.2 * h ** 4 for h in (1 / 8, 1 / 16, 1 / 32, 1 / 64)]
    best, err, asym = best_estimate(vals, 2.0)
    assert asym
    assert abs(best - exact) <= err <= 10 * abs(best - exact)


def test_best_estimate_falls_back_to_the_finest_value_when_not_asymptotic():
    vals = [1.0, 1.1, 1.05, 1.07]        # oscillating: no order
    best, err, asym = best_estimate(vals, 2.0)
    assert not asym and best == 1.07 and err >= 0.02


def test_best_estimate_with_slowly_converging_extrapolants_is_still_honest():
    # an h^2 log h term: the extrapolants converge at order < 2
    exact = 2.0
    vals = [exact + h ** 2 + 0.5 * h ** 2 * math.log(h) for h in (2.0 ** -k for k in range(3, 9))]
    for k in range(4, len(vals) + 1):
        best, err, _ = best_estimate(vals[:k], 2.0)
        assert abs(best - exact) <= err, k


# --- solve_with_error(accuracy=) ---------------------------------------------------------

#: the quantities of a LIS scene whose round-off grows with the ridge's smallness (its edges are
#: ~1e-7 long at coordinates ~0.7 on 1024 edges per curve for an oil area 1e-8 of the droplet's)
RIDGE_QUANTITIES = {"pressure_oil", "pressure_ratio", "h"}

#: seed 1 of the shared sampler: #0, #4, #6, #12 and #18 are tiny ridges (oil areas 1e-9..5e-7)
SEED1 = random_lis_sets_radians(24, 1)
QUICK = (0, 1, 4, 6, 12)


def _check_random_set_at_1e8(r, oil, ref):
    sc = lisfem.lis_droplet(**r, droplet_volume=1.0, oil_volume=oil, resolution=16)
    with no_saddle_warnings():
        est = solve_with_error(sc, accuracy=1e-8)
    assert est.success, est.summary()
    true = {"theta_app": ref.theta_app, "pressure_droplet": ref.dP_wg, "pressure_oil": ref.dP_og,
            "h": ref.h, "r": ref.r, "pressure_ratio": ref.pressure_ratio, "energy": ref.energy}
    for name, v in true.items():                 # every estimate is honest
        assert abs(est.best(name) - v) <= est.error(name), name
    # the requirement: theta_app within its error, and that error at most 1e-8 relative
    assert est.error("theta_app") <= 1e-8 * abs(est.best("theta_app"))
    if not est.target_met:
        # only a tiny ridge's own quantities may stop at their measured round-off noise
        assert set(est.missed) <= RIDGE_QUANTITIES and "round-off noise" in est.reason, \
            est.summary()
    else:
        for name in true:
            assert est.error(name) <= 1e-8 * abs(est.best(name)), name
    # the levels doubled from the finest equilibrium: consecutive edge counts, ratio 2
    edges = [max(lv["edges"]) for lv in est.solution.levels]
    assert all(b == 2 * a for a, b in zip(edges, edges[1:]))
    assert all("seconds" in lv for lv in est.solution.levels)
    return est


@pytest.mark.parametrize("k", QUICK)
def test_random_2d_sets_meet_1e8_with_honest_estimates(k):
    est = _check_random_set_at_1e8(*SEED1[k])
    if k == 0:   # an oil area 1.8e-8 of the droplet's: met with the measured noise floors
        assert est.target_met, est.summary()


@pytest.mark.slow
@pytest.mark.parametrize("k", [k for k in range(len(SEED1)) if k not in QUICK])
def test_random_2d_sets_meet_1e8_with_honest_estimates_all(k):
    _check_random_set_at_1e8(*SEED1[k])


@pytest.mark.parametrize("k", (0, 4, 6, 12, 18))
def test_roundoff_noise_covers_the_round_off_of_an_exact_discretisation(k):
    """With circular-arc edges the 2D LIS droplet is exact, so what remains is round-off: the
    measured per-quantity noise must cover it (measured: the error is at most 0.03 of it, with
    PROBE_SAFETY 30), and for theta_app it is far below the residual-based floor."""
    r, oil, ref = SEED1[k]
    sc = lisfem.lis_droplet(**r, droplet_volume=1.0, oil_volume=oil, resolution=256,
                            element="arc")
    sol = lisfem.minimize(sc)
    m = measured_values(sol, lisfem.measure_lis)
    noise = roundoff_noise(sol, lisfem.measure_lis)
    true = {"theta_app": ref.theta_app, "pressure_droplet": ref.dP_wg, "pressure_oil": ref.dP_og,
            "h": ref.h, "r": ref.r, "pressure_ratio": ref.pressure_ratio, "energy": ref.energy}
    for name, v in true.items():
        assert abs(m[name] - v) <= noise[name] * abs(v), name
    # far below the residual floor: measured 2e-3..2.1e-2 of it (PROBE_SAFETY 30)
    assert noise["theta_app"] <= 5e-2 * NOISE_PER_RESIDUAL * sol.residual


def test_newton_probe_reports_states_and_keeps_the_converged_one():
    sc = lisfem.sessile_drop("string", volume=1.0, theta_young=1.0, resolution=32)
    sol = lisfem.minimize(sc)
    plain = lisfem.newton(sol.scene, pressures=dict(sol.pressures))
    probed = lisfem.newton(sol.scene, pressures=dict(sol.pressures), probe=3)
    assert len(probed.probes) == 3 and not plain.probes
    assert np.array_equal(probed.x, plain.x) and probed.pressures == plain.pressures
    # full Newton steps at convergence move by round-off only: the coordinates (~1) by 1.4e-14
    # here, 1.1e-13 under LISFEM_PERTURB=1e-13 (its start is 1e-13 off), the pressure by
    # 4e-15..1.2e-14; the bounds are ~100x those and 10x below the solver's tol=1e-10, so a
    # step that did more than round-off would still show
    for p in probed.probes:
        assert np.max(np.abs(p["x"] - plain.x)) <= 1e-11
        assert abs(p["pressures"]["drop"] - plain.pressures["drop"]) <= 1e-12


def test_newton_correction_measures_the_distance_to_the_equilibrium():
    """A converged drop given a pressure 1e-6 off (relative): the correction the re-solve makes
    is that offset (measured within 2.3e-14 of it, absolute, plain and under seeds 2 and 3); at
    the converged state itself it is round-off (measured <= 3.3e-14). The bounds are ~30x those
    (round-off; 1e-3 of the solver's tol=1e-10), so a correction that missed the offset by more
    than round-off would show."""
    from dataclasses import replace
    sol = lisfem.minimize(lisfem.sessile_drop("string", volume=1.0, theta_young=1.0,
                                              resolution=64))
    p = sol.pressures["drop"]
    off = replace(sol, pressures={"drop": p * (1 + 1e-6)})
    assert abs(newton_correction(off)["pressure_drop"] - 1e-6 * abs(p)) <= 1e-12
    assert newton_correction(sol)["pressure_drop"] <= 1e-12


@pytest.mark.parametrize("label,scene,name,exact", CATALOGUE_CASES)
def test_catalogue_meets_the_target_honestly(label, scene, name, exact):
    est = solve_with_error(scene(), accuracy=1e-8)
    assert est.target_met, est.summary()
    assert abs(est.best(name) - exact) <= est.error(name) <= 1e-8 * abs(exact)


def test_axisymmetric_lis_estimate_is_honest():
    ang = {k: math.radians(v) for k, v in dict(theta_o=139.41, theta_w=103.47, theta_g=117.12,
                                               theta_ow_cb=9.81, theta_og_cb=37.95).items()}
    oil = 0.0019631
    ref = reference.lis_axisymmetric_reference(**ang, droplet_volume=1.0, oil_volume=oil,
                                               rtol=1e-13)
    sc = lisfem.lis_droplet("axisymmetric", **ang, droplet_volume=1.0, oil_volume=oil,
                            resolution=16)
    est = solve_with_error(sc, accuracy=1e-6)
    assert est.target_met
    for name, v in (("theta_app", ref.theta_app), ("pressure_ratio", ref.pressure_ratio),
                    ("h", ref.h), ("pressure_oil", ref.dP_og)):
        assert abs(est.best(name) - v) <= est.error(name) <= 1e-6 * abs(v) * 1.01, name


def test_a_cap_is_reported_as_a_missed_target_with_the_reason():
    sc = lisfem.lis_droplet(**SYM, droplet_volume=1.0, oil_volume=0.002, resolution=16)
    est = solve_with_error(sc, accuracy=1e-12, max_edges=128)
    assert est.success and not est.target_met
    assert est.missed_by > 1 and "max_edges=128" in est.reason
    assert max(est.edges) == 128 and est.missed
    assert "missed" in est.summary()
    # a mapping of absolute tolerances targets only the quantities it names
    est2 = solve_with_error(sc, accuracy={"theta_app": 1e-5})
    assert est2.target_met and set(est2.targets) == {"theta_app"}
    with pytest.raises(ValueError, match="not measured"):
        solve_with_error(sc, accuracy={"nonsense": 1e-5})
    with pytest.raises(ValueError, match="positive"):
        solve_with_error(sc, accuracy=-1)


# --- the CLI on a Surface Evolver user's datafile -------------------------------------------

def _json_run(tmp_path, *extra):
    path = tmp_path / "out.json"
    rc, text, _ = run_cli(["run", USER_FILE, "--json", str(path), *extra],
                          ignore_saddles=True)
    assert rc == 0, text
    return json.loads(path.read_text()), text


def _check_user_file(d, rel):
    ex = {"droplet": USER_EXACT.dP_wg, "oil": USER_EXACT.dP_og}
    for body, exact in ex.items():
        b = d["bodies"][body]
        assert abs(b["pressure"] - exact) <= rel * abs(exact), body
        assert abs(b["pressure"] - exact) <= b["pressure_error"], body
    assert abs(d["energy"] - USER_EXACT.energy) <= d["energy_error"]
    lis = d["lis"]
    assert abs(lis["theta_app"] - USER_EXACT.theta_app) <= lis["theta_app_error"]
    assert abs(lis["theta_app_deg"] - math.degrees(USER_EXACT.theta_app)) \
        <= lis["theta_app_deg_error"]
    for key, exact in (("h", USER_EXACT.h), ("r", USER_EXACT.r),
                       ("pressure_ratio", USER_EXACT.pressure_ratio)):
        assert abs(lis[key] - exact) <= lis[key + "_error"], key
    assert all("seconds" in lv for lv in d["levels"])


def test_user_datafile_with_the_defaults_is_within_1e5(tmp_path):
    d, text = _json_run(tmp_path)
    _check_user_file(d, 1e-5)
    assert d["accuracy"]["target"] == 1e-6 and d["accuracy"]["met"]
    assert "what accuracy cost" in text and "\N{PLUS-MINUS SIGN}" in text


def test_pinned_cost_table_shows_the_errors_of_the_reported_values(tmp_path):
    """On a pinned mesh the summary reports each level's own values, so the cost table (and
    the JSON's level_finest_errors) must show their errors, not the extrapolants' (which are
    far smaller): its last row is the printed ``±``, and it covers the exact 2D solution's
    true error of that level's value without overstating it more than 5x (measured 1.22x)."""
    path = tmp_path / "p.json"
    rc, text, _ = run_cli(["run", os.path.join(DATA, "lis_droplet_2d.fe"), "--json", str(path)],
                          ignore_saddles=True)
    assert rc == 0
    d = json.loads(path.read_text())
    assert d["accuracy"]["mode"] == "pinned"
    assert "of that level's own values" in text
    exact = reference.lis_2d_exact(**SYM, droplet_area=1.0, oil_area=0.002)
    last = d["accuracy"]["level_finest_errors"][-1]
    assert last["theta_app"] == pytest.approx(d["lis"]["theta_app_error"], rel=1e-9)
    true = abs(d["lis"]["theta_app"] - exact.theta_app)
    assert true <= last["theta_app"] <= 5 * true
    # the extrapolants' errors are the other list: smaller, since they extrapolate
    assert d["accuracy"]["level_errors"][-1]["theta_app"] < last["theta_app"]


def test_user_datafile_with_accuracy_1e9_is_within_1e8(tmp_path):
    d, _ = _json_run(tmp_path, "--accuracy", "1e-9")
    _check_user_file(d, 1e-8)
    assert d["accuracy"]["met"]


def test_bundled_datafile_stays_pinned_unless_accuracy_is_given(tmp_path):
    path = tmp_path / "p.json"
    rc, text, _ = run_cli(["run", os.path.join(DATA, "lis_droplet_2d.fe"), "--json", str(path)],
                          ignore_saddles=True)
    assert rc == 0
    d = json.loads(path.read_text())
    assert max(d["levels"][-1]["edges"]) == 128 and d["accuracy"]["mode"] == "pinned"
    assert "pressure_error" in d["bodies"]["droplet"] and "mesh pinned" in text
    rc, _, _ = run_cli(["run", os.path.join(DATA, "lis_droplet_2d.fe"), "--accuracy", "1e-7",
                        "--json", str(path)], ignore_saddles=True)
    d = json.loads(path.read_text())
    assert d["accuracy"]["mode"] == "target" and d["accuracy"]["met"]
    rc, _, _ = run_cli(["run", USER_FILE, "--accuracy", "1e-7", "--resolution", "64"],
                       ignore_saddles=True)
    assert rc == 2


def test_accuracy_target_keeps_the_parameter_continuation(tmp_path):
    d, _ = _json_run(tmp_path, "--set", "ridgearea=0.01", "--accuracy", "1e-7")
    ex = reference.lis_2d_exact(**SYM, droplet_area=math.pi / 2, oil_area=0.01)
    assert d["success"] and d["accuracy"]["met"]
    assert abs(d["bodies"]["oil"]["pressure"] - ex.dP_og) <= d["bodies"]["oil"]["pressure_error"]


def test_sweep_with_an_accuracy_target():
    def build(oil_volume):
        return lisfem.lis_droplet(**SYM, droplet_volume=1.0, oil_volume=oil_volume,
                                  resolution=32)
    res = lisfem.sweep(build, "oil_volume", [0.002, 0.004], accuracy=1e-8,
                       check_stability=False)
    for row in res.rows:
        ref = reference.lis_2d_exact(**SYM, droplet_area=1.0, oil_area=row["oil_volume"])
        assert row["target_met"]
        assert abs(row["theta_app_best"] - ref.theta_app) <= row["theta_app_best_error"] \
            <= 1e-8 * ref.theta_app
