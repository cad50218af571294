"""``lisfem run --sensitivity`` and ``lisfem fit`` on the bundled 2D LIS datafile."""

import io
import json
import math
import pathlib

import pytest

from lisfem.cli import main
from lisfem.lis.reference import lis_2d_exact

ROOT = pathlib.Path(__file__).resolve().parents[1]
FILE = str(ROOT / "datafiles" / "lis_droplet_2d.fe")
d = math.radians


def exact(oil_volume=0.002, theta_ow_cb=15.0):
    return lis_2d_exact(d(40), d(160), d(160), d(theta_ow_cb), d(15), 1.0, oil_volume)


def test_run_sensitivity_prints_and_writes_json(tmp_path):
    out = io.StringIO()
    js = tmp_path / "out.json"
    code = main(["run", FILE, "--resolution", "64", "--sensitivity", "oil_volume,theta_ow_cb",
                 "--json", str(js)], out=out)
    assert code == 0, out.getvalue()
    text = out.getvalue()
    assert "sensitivities" in text and "theta_app [deg]" in text
    sens = json.loads(js.read_text())["sensitivities"]
    # per unit of the file's PARAMETERs (theta_ow_cb in degrees), theta_app in radians; against
    # the exact construction (64 edges, extrapolated: measured agreement ~1e-8 relative)
    h = 1e-3
    for p, make in (("oil_volume", lambda s: exact(oil_volume=0.002 * (1 + s * h))),
                    ("theta_ow_cb", lambda s: exact(theta_ow_cb=15.0 * (1 + s * h)))):
        step = (0.002 if p == "oil_volume" else 15.0) * h
        for q, f in (("theta_app", "theta_app"), ("h", "h"), ("pressure_oil", "dP_og")):
            fd = (getattr(make(1), f) - getattr(make(-1), f)) / (2 * step)
            key = "theta_ow_cb_deg" if p == "theta_ow_cb" else p     # per degree: _deg
            assert sens[q][key] == pytest.approx(fd, rel=1e-5), (q, p)
            assert sens[q][f"{key}_error"] >= 0


def test_fit_recovers_parameters_from_exact_data(tmp_path):
    ref = exact()
    out = io.StringIO()
    js = tmp_path / "fit.json"
    code = main(["fit", FILE, "--resolution", "64",
                 "--data", f"theta_app={math.degrees(ref.theta_app)}:0.001",
                 "--data", f"h={ref.h}:1e-5", "--free", "oil_volume=0.003",
                 "--free", "theta_ow_cb=20", "--json", str(js)], out=out)
    assert code == 0, out.getvalue()
    rec = json.loads(js.read_text())
    for p, truth in (("oil_volume", 0.002), ("theta_ow_cb_deg", 15.0)):   # degrees: _deg
        assert abs(rec["params"][p] - truth) <= 3 * rec["errors"][p], (p, rec)
    assert "± " in out.getvalue() and "chi2" in out.getvalue()
    # the forward model's error per datum (in the data's units: radians in the JSON), printed
    # with its share of the variance, far under the sigmas here
    assert set(rec["model_errors"]) == {"theta_app", "h"}
    assert rec["model_errors"]["h"] <= 0.1 * 1e-5
    assert rec["model_errors"]["theta_app"] <= 0.1 * d(0.001)
    assert rec["model"]["target_met"] and rec["status"] == 0
    assert "model error" in out.getvalue() and "model check" in out.getvalue()


def test_fit_model_error_above_sigma_exits_3(tmp_path):
    # sigmas no 32-edge model can meet (the refinement capped by --max-edges): status 3, exit 3
    ref = exact()
    out = io.StringIO()
    js = tmp_path / "fit.json"
    code = main(["fit", FILE, "--resolution", "16", "--max-edges", "32",
                 "--data", f"theta_app={math.degrees(ref.theta_app)}:1e-9",
                 "--data", f"h={ref.h}:1e-12", "--free", "oil_volume=0.003",
                 "--json", str(js)], out=out)
    assert code == 3, out.getvalue()
    rec = json.loads(js.read_text())
    assert rec["status"] == 3 and "exceeds the data's sigma" in rec["message"]
    assert "max_edges=32" in rec["message"]
    assert rec["model_errors"]["h"] > 1e-12
    assert "exceeds the data's sigma" in out.getvalue()


def test_fit_refuses_unknown_parameter(capsys):
    code = main(["fit", FILE, "--data", "h=0.05:1e-4", "--free", "gravity"], out=io.StringIO())
    assert code == 2
    assert "no such PARAMETER" in capsys.readouterr().err


def test_fit_out_of_reach_names_the_bound(capsys):
    code = main(["fit", FILE, "--resolution", "16", "--data", "theta_app=95:0.1",
                 "--free", "oil_volume"], out=io.StringIO())
    assert code == 1
    assert "theta_app^S = 90 deg" in capsys.readouterr().err
