"""Continuation sweeps, CSV resume, and Richardson error estimates checked against exact 2D."""

import math
from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.lis import reference
from lisfem.accuracy import richardson, solve_levels, solve_with_error
from lisfem.mesh import chain_edge_counts
from lisfem.solver.status import MAX_ITER
from lisfem.studies.line_sweep import continue_from, sweep_line
from lisfem.studies.sweep_csv import read_csv

d = np.radians
ANGLES = dict(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15),
              theta_og_cb=d(15))
FIXED = dict(ANGLES, droplet_volume=1.0, resolution=32)


def exact(oil, **angles):
    a = dict(ANGLES, **angles)
    return reference.lis_2d_exact(**a, droplet_area=1.0, oil_area=oil)


# --- Richardson on synthetic sequences ---------------------------------------------------------

def test_richardson_recovers_a_second_order_sequence():
    h = np.array([1.0, 0.5, 0.25])
    v = 3.0 + 0.7 * h ** 2 + 0.05 * h ** 3
    r = richardson(v, 2, order=2)
    assert r.asymptotic and abs(r.order - 2) < 0.2
    assert abs(r.extrapolated - 3.0) < abs(v[-1] - 3.0) / 20
    assert r.error >= abs(v[-1] - 3.0)
    assert r.extrapolated_error >= abs(r.extrapolated - 3.0)
    r_obs = richardson(v, 2)            # observed order
    assert abs(r_obs.order_used - r.order) < 1e-12


def test_richardson_is_conservative_outside_the_asymptotic_range():
    h = np.array([1.0, 0.5, 0.25])
    v = 1.0 + 0.5 * h ** 2 - 2.0 * h ** 4        # differences change character
    r = richardson(v, 2, order=2)
    assert r.error >= abs(v[-1] - 1.0)
    with pytest.raises(ValueError, match="at least two"):
        richardson([1.0])
    with pytest.raises(ValueError, match="observed order needs three"):
        richardson([1.0, 1.1])
    with pytest.raises(ValueError, match="ratios"):
        richardson([1.0, 1.1, 1.2], 1.0)


# --- estimates against the exact 2D equilibrium (and Eq. 13) -----------------------------------

@pytest.mark.parametrize("oil", [1e-4, 0.01])
def test_error_estimates_bound_the_true_error(oil):
    ref = exact(oil)
    s = lisfem.lis_droplet(**ANGLES, droplet_volume=1.0, oil_volume=oil, resolution=64)
    est = solve_with_error(s)
    assert est.success and est.edges == (16, 32, 64)
    m = est.measures
    # Eq. 13 (alpha = 1) is exact in 2D: at the exact ratio it gives the exact angle
    eq13 = math.acos(float(__import__("lisfem").analytic.cos_theta_app(
        ref.pressure_ratio, *ANGLES.values(), 1.0)))
    assert abs(eq13 - ref.theta_app) < 1e-10
    for name, true in (("theta_app", ref.theta_app), ("pressure_droplet", ref.dP_wg),
                       ("pressure_oil", ref.dP_og), ("energy", ref.energy),
                       ("pressure_ratio", ref.pressure_ratio)):
        r = est.estimates[name]
        err = abs(m[name] - true)
        assert r.error >= err, (name, r.error, err)
        # and not loose: measured estimate / true error 1.24..1.28 for every quantity
        assert r.error <= 1.6 * err, (name, r.error, err)
        # extrapolated error / finest error: measured 0.009..0.023 (theta_app), <= 4.6e-4 else
        assert abs(r.extrapolated - true) < (0.1 if name == "theta_app" else 2e-3) * err, name
    # the extrapolated ratio and angle satisfy Eq. 13 better than the finest level does
    fin = abs(m["theta_app"] - m["theta_app_eq13"])
    ex_ratio = est.estimates["pressure_ratio"].extrapolated
    ex13 = math.acos(float(__import__("lisfem").analytic.cos_theta_app(
        ex_ratio, *ANGLES.values(), 1.0)))
    assert abs(est.estimates["theta_app"].extrapolated - ex13) < 0.1 * fin


# --- sweeps ------------------------------------------------------------------------------------

def test_continue_from_takes_targets_and_tensions_by_name():
    s1 = lisfem.lis_droplet(**ANGLES, droplet_volume=1.0, oil_volume=0.001, resolution=8)
    a2 = dict(ANGLES, theta_w=d(150), theta_g=d(170))
    s2 = lisfem.lis_droplet(**a2, droplet_volume=1.0, oil_volume=0.01, resolution=8)
    w = continue_from(s1, s2)
    assert np.array_equal(w.vertices, s1.vertices)
    assert w.body("oil").target == 0.01 and w.body("droplet").target == 0.5
    for name in ("wg", "ow", "og"):
        assert np.all(w.tensions[w.interface_edges(name)] == s2.tensions[s2.interface_edges(name)][0])
    assert w.metadata["theta_w"] == d(150)
    assert w.point_terms[1].weights == s2.point_terms[1].weights
    free = lisfem.free_bubble(resolution=8)
    assert continue_from(s1, free) is None


def test_sweep_continuation_csv_resume_and_failures(tmp_path):
    path = tmp_path / "sweep.csv"
    values = [1e-4, 1e-3, 1e-2, 5.0, 0.1]       # 10x jumps, and one impossible ridge
    res = sweep_line(lisfem.lis_droplet, "oil_volume", values, fixed=FIXED, csv=path)
    rows = res.rows
    assert [r["oil_volume"] for r in rows] == values
    assert [r["success"] for r in rows] == [True, True, True, False, True]
    assert rows[0]["start"] == "builder"
    assert all(r["start"] == "continuation" for r in rows[1:3])
    assert rows[4]["start"] == "continuation"          # from the last good point (0.01)
    assert "engulf" in rows[3]["message"]
    assert rows[1]["nit_march"] > 0                     # the 10x jump was walked in steps
    for r, v in zip(rows, values):
        if not r["success"]:
            continue
        ref = exact(v)
        assert abs(r["theta_app"] - ref.theta_app) <= r["theta_app_error"]
        assert abs(r["theta_app_extrapolated"] - ref.theta_app) < abs(r["theta_app"] - ref.theta_app)
        assert abs(r["theta_app_extrapolated"] - ref.theta_app) <= r["theta_app_extrapolated_error"]
        assert abs(r["pressure_ratio"] - ref.pressure_ratio) <= r["pressure_ratio_error"]
        assert abs(r["theta_app_minus_eq13"]) < d(8e-3)     # measured 3.4e-4 .. 2.0e-3 deg at 32 edges
        assert len(r["nit_levels"].split(";")) == 3      # 8 -> 16 -> 32
    # the file holds every row, readable and equal to the result
    back = read_csv(path)
    assert len(back) == len(values)
    assert back[2]["theta_app"] == rows[2]["theta_app"]
    assert back[3]["success"] is False and "engulf" in back[3]["message"]
    # resume: an interrupted sweep (first two rows kept) recomputes only the missing values
    lines = path.read_text().splitlines()
    assert lines[0] == "# lisfem sweep CSV" and lines[1].startswith("# settings: ")
    assert lines[2].startswith("# units: ")            # the angle columns' units
    path.write_text("\n".join(lines[:6]) + "\n")     # settings, units, CSV header, two rows
    res2 = sweep_line(lisfem.lis_droplet, "oil_volume", values, fixed=FIXED, csv=path)
    assert [r["start"] for r in res2.rows][:2] == ["builder", "continuation"]  # loaded as is
    assert res2.rows[0]["seconds"] == rows[0]["seconds"]       # not recomputed
    assert res2.rows[2]["seconds"] != rows[2]["seconds"]       # recomputed
    assert abs(res2.rows[2]["theta_app"] - rows[2]["theta_app"]) < 1e-9
    assert len(read_csv(path)) == len(values)


def test_sweep_over_a_non_volume_parameter():
    def builder(theta_w, **kw):
        return lisfem.lis_droplet(theta_w=theta_w, theta_g=2 * np.pi - d(40) - theta_w, **kw)

    fixed = dict(theta_o=d(40), theta_ow_cb=d(15), theta_og_cb=d(15), droplet_volume=1.0,
                 oil_volume=0.002, resolution=32)
    res = sweep_line(builder, "theta_w", [d(150), d(160), d(170)], fixed=fixed)
    assert all(res.success)
    # angles changed: walked from the previous equilibrium (not a targets-only continuation)
    assert [r["start"] for r in res.rows] == ["builder"] + ["parameter continuation"] * 2
    for r, tw in zip(res.rows, (150, 160, 170)):
        ref = exact(0.002, theta_w=d(tw), theta_g=d(320 - tw))
        assert abs(r["theta_app"] - ref.theta_app) <= r["theta_app_error"]


def test_solve_levels_retries_a_failing_coarse_level(monkeypatch):
    from lisfem.solver import iteration

    real = iteration.run

    def flaky(prob, *args, **kw):       # a first level of at most 8 edges per chain "fails"
        out = real(prob, *args, **kw)
        if kw["level"] == 0 and max(chain_edge_counts(prob.scene)) <= 8:
            out = replace(out, status=MAX_ITER)
        return out

    monkeypatch.setattr(iteration, "run", flaky)
    s = lisfem.lis_droplet(**ANGLES, droplet_volume=1.0, oil_volume=0.002, resolution=32)
    res = solve_levels(s, coarse=8)
    assert res.success and res.coarse == 16
    # 8, then 8 again from the guess's own volumes, then 16
    assert [(a["coarse"], a["volumes_from_guess"]) for a in res.attempts] == [
        (8, False), (8, True), (16, True)]
    assert [lv["edges"][0] for lv in res.solution.levels] == [16, 32]
    assert len(res.level_solutions) == 2 and all(ls.success for ls in res.level_solutions)
    bad = solve_levels(s, coarse=8, retry=False)
    assert not bad.success and "maximum number of Newton iterations" in bad.solution.message


def test_near_spreading_oil_converges_with_honest_error():
    # theta_w = 178 deg: the oil-gas tension is 0.054 and the oil nearly spreads
    a = dict(ANGLES, theta_w=d(178), theta_g=d(142))
    s = lisfem.lis_droplet(**a, droplet_volume=1.0, oil_volume=0.002, resolution=64)
    est = solve_with_error(s)
    assert est.success
    ref = reference.lis_2d_exact(**a, droplet_area=1.0, oil_area=0.002)
    r = est.estimates["theta_app"]
    assert abs(r.value - ref.theta_app) <= r.error
    assert abs(r.extrapolated - ref.theta_app) < 0.1 * abs(r.value - ref.theta_app)
    assert abs(r.extrapolated - ref.theta_app) < d(4e-4)      # measured 1.1e-4 deg


def test_a_datafile_sweep_continues_and_reuses_compiled_formulas():
    """Each value re-reads the datafile, which compiles new Formula objects; equal formulas
    (same text, same values of the parameters they use) must count as the same point term, so
    the sweep continues from the previous equilibrium instead of restarting every point from
    the file's crude guess, and they share compiled kernels."""
    from pathlib import Path

    from lisfem.assembly.problem import _point_kernels
    from lisfem.evolver.solve_file import prepare_scene

    path = Path(__file__).parents[1] / "datafiles" / "lis_droplet_2d.fe"

    def build(oil_volume):
        return prepare_scene(path, {"oil_volume": oil_volume}, 16)

    a, b = build(1e-3), build(2e-3)
    assert all(p.func == q.func and hash(p.func) == hash(q.func) and p.func is not q.func
               for p, q in zip(a.point_terms, b.point_terms))
    assert _point_kernels(a.point_terms[0].func) is _point_kernels(b.point_terms[0].func)
    other = prepare_scene(path, {"theta_ow_cb": 20}, 16)     # a parameter the formula uses
    assert other.point_terms[0].func != a.point_terms[0].func
    res = sweep_line(build, "oil_volume", [1e-3, 1.5e-3, 2e-3])
    assert all(res.success)
    assert [r["start"] for r in res.rows] == ["builder", "continuation", "continuation"]
