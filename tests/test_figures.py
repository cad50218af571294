"""``lisfem reproduce`` (issue 16): the paper's Figs. 3-7 regenerated, on a quick subset.

2D (string model) is exact for Eq. 13, Eq. 11 and the linear expansion's slope, so every point
must lie on them: theta_app on Eq. 13 to 0.01 deg, h/r_wg = Delta cos(theta_app) to 1e-4, fitted
slopes on Lambda_1 sin(theta_w)/sin(theta_o) to 1%. 3D (axisymmetric) is checked only for what
lisfem computes (converged, its own orderings), never tuned to Eq. 13.
"""

import csv
import math

import numpy as np
import pytest

from lisfem.lis import analytic
from lisfem.cli import main
from lisfem.lis import figures as F
from lisfem.lis import paper


@pytest.fixture(scope="module")
def study2d():
    return F.Study(F.settings(quick=True))


def test_fit_slope_exact_quadratic():
    x = np.geomspace(0.002, 0.02, 6)
    y = 0.7 + 0.3 * x - 2.0 * x * x
    b, err, a = F.fit_slope(x, y, np.full_like(x, 1e-9))
    assert b == pytest.approx(0.3, rel=1e-8) and a == pytest.approx(0.7, rel=1e-12)
    assert err < 1e-5
    rng = np.random.default_rng(1)
    noisy = y + rng.normal(0, 1e-5, len(x))
    b, err, _ = F.fit_slope(x, noisy, np.full_like(x, 1e-5))
    assert abs(b - 0.3) < 4 * err and err > 1e-4   # the uncertainty covers the noise


def test_fig5_2d_points_on_eq13_and_eq11(study2d):
    fig = F.compute("fig5", "string", study2d)
    assert {r["theta_o_deg"] for r in fig.rows} == {10.0, 30.0, 60.0}
    for r in fig.rows:
        assert r["pressure_ratio"] == pytest.approx(r["target_ratio"], rel=1e-6)
        # the issue asks 0.01 deg and 1e-4; measured at most 4.1e-6 deg (this quick study) and
        # 1.8e-11
        assert abs(r["theta_app_deg"] - r["theta_app_eq13_deg"]) < 1.5e-5
        assert abs(r["h_over_r_wg"] - r["delta_cos_theta_app"]) < 1e-10
        # the error estimate is honest here: Eq. 13 is exact in 2D
        assert abs(r["theta_app_deg"] - r["theta_app_eq13_deg"]) < max(
            3 * r["theta_app_deg_error"], 1e-6)
        assert r["delta_cos_theta_app"] > 0 and r["delta_theta_app_deg"] < 0


def test_fig3_fig4_2d_radii_and_height(study2d):
    # measured (extrapolated values, quick study): radii 3.0e-8, heights 1.4e-7 relative
    for r in F.compute("fig3", "string", study2d).rows:
        assert r["r_ow_pressure"] == pytest.approx(r["r_ow_fit3"], rel=1.2e-7)
        assert r["r_og_pressure"] == pytest.approx(r["r_og_fit3"], rel=1.2e-7)
        for k in ("h_eq4_fit", "h_eq4_pressure", "h_eq4_fit_ow", "h_eq4_pressure_og"):
            assert r[k] == pytest.approx(r["h"], rel=5e-7)


@pytest.mark.parametrize("angles", [F.symmetric(40.0), (40.0, 150.0, 170.0)])
def test_2d_slopes_match_linear_expansion(study2d, angles):
    pts = [study2d.point("string", angles, q) for q in study2d.cfg.slope_ratios]
    row = F.slope_row("string", angles, pts)
    rad = np.radians(list(angles) + [15.0, 15.0])
    pred = analytic.lambda_1(*rad) * math.sin(rad[1]) / math.sin(rad[0])
    assert row["slope_linear_prediction"] == pytest.approx(pred, rel=1e-12)
    for k in ("slope_cos_theta_app", "slope_h_over_r_wg"):
        assert row[k] == pytest.approx(pred, rel=0.01)
        assert abs(row[k] / pred - 1) < 1e-3
        assert 0 < row[k + "_error"] < 0.01 * pred


@pytest.mark.slow
def test_cli_reproduce_fig6_quick(tmp_path):
    out = tmp_path / "figs"
    assert main(["reproduce", "fig6", "--quick", "--out", str(out), "-q"]) == 0
    rows = list(csv.DictReader(open(out / "fig6.csv")))
    assert 40.0 in {float(r["theta_o_deg"]) for r in rows}
    for col in ("model", "theta_o_deg", "theta_w_deg", "theta_g_deg", "slope_cos_theta_app",
                "slope_cos_theta_app_error", "slope_h_over_r_wg", "slope_linear_prediction"):
        assert col in rows[0]
    for r in rows:
        assert float(r["slope_cos_theta_app"]) == pytest.approx(
            float(r["slope_linear_prediction"]), rel=0.01)
    pts = list(csv.DictReader(open(out / "fig6_points.csv")))
    for col in ("pressure_ratio", "theta_app_deg", "theta_app_deg_error", "cos_theta_app",
                "delta_cos_theta_app", "h_over_r_wg", "theta_app_eq13_deg", "r_ow_fit3",
                "r_og_fit3", "r_ow_pressure", "r_og_pressure", "h", "h_eq4_fit",
                "h_eq4_pressure"):
        assert col in pts[0] and col + ("" if col.endswith("_error") else "_error") in pts[0]
    assert (out / "fig6.png").stat().st_size > 1000


def test_cli_doc_needs_all_and_both_models(tmp_path):
    assert main(["reproduce", "fig3", "--doc", str(tmp_path / "p.md"), "--out",
                 str(tmp_path)]) == 2


@pytest.mark.slow        # about 45 s on 2 cores: CI runs it with the slow cases
def test_document_3d_small(tmp_path):
    """Both models on a tiny subset: the document is generated and lisfem's own 3D results
    decide the verdicts (pressure radius below the fitted r_ow, above the fitted r_og; Eq. 13
    with alpha = 2 off by more than the error estimate)."""
    cfg = F.Settings(resolution=64, ratios_fig3=(0.05, 0.5), ratios_fig5=(0.02, 0.3),
                     theta_o_fig5=(30.0,), slope_ratios=(0.004, 0.008, 0.016, 0.03),
                     theta_o_fig6=(40.0,), theta_w_fig7=(150.0, 160.0, 170.0), quick=True)
    res = F.reproduce(F.FIGURES, F.MODELS, str(tmp_path), cfg, png=False)
    res.pop("_study")
    for r in res["fig3"][1].rows:
        assert r["model"] == "axisymmetric"
        assert r["r_ow_pressure"] < r["r_ow_fit3"] - r["r_ow_fit3_error"]
        assert r["r_og_pressure"] > r["r_og_fit3"] + r["r_og_fit3_error"]
    for r in res["fig5"][1].rows:
        assert abs(r["theta_app_minus_eq13_deg"]) > 10 * r["theta_app_deg_error"]
    text = paper.document(res, cfg)
    assert text.count("\n## ") == 15 and "Verdict: **contradicted** (known correction" in text
    assert "nan" not in text


def test_reproduce_checks_matplotlib_before_computing(tmp_path, monkeypatch, capsys):
    # `pip install -e .` has no matplotlib: the PNGs are refused before any solve, not after
    import sys
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.setitem(sys.modules, "matplotlib.backend_bases", None)
    out = tmp_path / "figs"
    assert main(["reproduce", "fig5", "--quick", "--out", str(out), "-q"]) == 2
    assert "needs matplotlib" in capsys.readouterr().err
    assert not (out / "fig5.csv").exists()
