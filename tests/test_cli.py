"""The lisfem command line, called through main(argv)."""

import csv
import json
import os

import numpy as np
import pytest

import lisfem
from lisfem.model import numfmt

from helpers import UNDEFINED_VERTEX_FE, run_cli, run_python

HERE = os.path.dirname(__file__)
ROOT = os.path.abspath(os.path.join(HERE, os.pardir))
DATA = os.path.join(ROOT, "datafiles")
FE = os.path.join(HERE, "fe_files")


def test_check_ok_and_errors(tmp_path):
    code, text, _ = run_cli(["check", os.path.join(FE, "slidestr.fe")])
    assert code == 0 and "ok" in text
    # compared above round-off (its 15th digit is the machine's)
    vol = float(text.split("volume at load")[1].split()[0].rstrip(",;)"))
    assert vol == pytest.approx(0.626911249145721, rel=1e-12)
    bad = tmp_path / "bad.fe"
    bad.write_text(UNDEFINED_VERTEX_FE)
    code, text, _ = run_cli(["check", str(bad)])
    assert code == 1
    assert text.strip() == f"{bad}:7:5: vertex 3 is not defined: expected a vertex number " \
                           f"from the VERTICES section"


def test_check_does_not_import_jax():
    code = ("import sys; from lisfem.cli import main; "
            f"rc = main(['check', {os.path.join(FE, 'sessile2d.fe')!r}]); "
            "assert rc == 0; assert 'jax' not in sys.modules, 'jax imported'")
    r = run_python("-c", code, timeout=120)
    assert r.returncode == 0, r.stderr


def test_run_summary_and_exports(tmp_path):
    js, vtu, png = tmp_path / "r.json", tmp_path / "r.vtu", tmp_path / "r.png"
    code, text, _ = run_cli(["run", os.path.join(DATA, "lis_droplet_axi.fe"), "--resolution", "16",
                             "--json", str(js), "--vtk", str(vtu), "--plot", str(png)])
    assert code == 0
    for word in ("energy", "droplet", "oil", "theta_app", "Eq. 13", "pressure ratio"):
        assert word in text
    data = json.loads(js.read_text())
    with open(os.path.join(DATA, "lis_droplet_axi.fe"), "rb") as fh:
        import hashlib
        assert data["input_sha256"] == hashlib.sha256(fh.read()).hexdigest()
    from lisfem import __version__
    assert data["lisfem_version"] == __version__
    assert set(data["bodies"]) == {"droplet", "oil"}
    assert data["bodies"]["oil"]["volume"] == pytest.approx(0.002, rel=1e-10)
    assert data["bodies"]["droplet"]["pressure"] > 0 > data["bodies"]["oil"]["pressure"]
    # the summary prints the JSON's value with its error (two digits, the value to that place)
    assert numfmt.with_error(data["energy"], data["energy_error"]) in text
    assert data["lis"]["pressure_ratio"] == pytest.approx(
        -data["bodies"]["droplet"]["pressure"] / data["bodies"]["oil"]["pressure"], rel=1e-14)
    assert data["n_edges"] == 48
    import meshio
    m = meshio.read(vtu)
    lines = m.cells_dict["line"]
    quads, tris = m.cells_dict["quad"], m.cells_dict["triangle"]
    V = np.array(data["mesh"]["vertices"])
    on = V[:, 0] == 0.0               # the apex: its edge sweeps triangles, not degenerate quads
    assert on.sum() == 1 and len(lines) == 48 and len(tris) == 64 and len(quads) == 47 * 64
    np.testing.assert_allclose(m.points[: len(V)][:, [0, 2]], V, atol=1e-14)
    # every revolved point lies at its vertex's radius and height (the axis point once, last)
    P = m.points[len(V):len(V) + 64 * (~on).sum()].reshape(64, (~on).sum(), 3)
    np.testing.assert_allclose(np.hypot(P[..., 0], P[..., 1]),
                               np.broadcast_to(V[~on, 0], P.shape[:2]), atol=1e-14)
    np.testing.assert_array_equal(m.points[-1], [0.0, 0.0, V[on, 1][0]])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_string_vtk_and_se_commands(tmp_path):
    vtu = tmp_path / "b.vtu"
    code, text, _ = run_cli(["run", os.path.join(FE, "bubble.fe"), "--commands",
                             "gogo; hessian; v", "--vtk", str(vtu)])
    assert code == 0
    assert "pressure" in text.splitlines()[0]
    import meshio
    m = meshio.read(vtu)
    assert len(m.cells_dict["line"]) == 32 and np.all(m.points[:, 2] == 0)
    n = 32
    # no estimate after --commands: the value to numfmt.DEFAULT_DIGITS significant digits
    printed = next(ln.split()[1] for ln in text.splitlines() if ln.startswith("  energy"))
    assert len(printed.replace(".", "").lstrip("0")) <= numfmt.DEFAULT_DIGITS
    assert float(printed) == pytest.approx(2 * np.sqrt(n * np.tan(np.pi / n)), rel=1e-7)


def test_run_set_parameter_and_errors(tmp_path):
    js = tmp_path / "s.json"
    code, _, _ = run_cli(["run", os.path.join(DATA, "sessile_drop_2d.fe"), "--set",
                          "theta_young=90", "--resolution", "16", "-q", "--json", str(js)])
    assert code == 0
    data = json.loads(js.read_text())
    R = np.sqrt(2 / np.pi)        # half disc of area 1 at 90 degrees
    assert data["bodies"]["drop"]["pressure"] == pytest.approx(1 / R, rel=3e-3)
    assert data["parameters"]["theta_young"] == 90
    code, _, _ = run_cli(["run", os.path.join(DATA, "sessile_drop_2d.fe"), "--set", "nosuch=1"])
    assert code == 1
    code, _, _ = run_cli(["run", os.path.join(FE, "bubble.fe"), "--commands", "gogo; zoom"])
    assert code == 1
    assert run_cli(["run"]).code == 2


def test_sweep_writes_rows_and_resumes(tmp_path):
    out = tmp_path / "sw.csv"
    argv = ["sweep", os.path.join(DATA, "sessile_drop_2d.fe"), "--set",
            "theta_young=60:120:3", "--resolution", "16", "--csv", str(out), "-q"]
    assert run_cli(argv).code == 0
    rows = list(csv.DictReader(ln for ln in open(out) if not ln.startswith("#")))
    assert [float(r["theta_young"]) for r in rows] == [60.0, 90.0, 120.0]
    # each row equals a single run at that value
    js = tmp_path / "one.json"
    run_cli(["run", os.path.join(DATA, "sessile_drop_2d.fe"), "--set", "theta_young=120",
             "--resolution", "16", "-q", "--json", str(js)])
    one = json.loads(js.read_text())
    assert float(rows[2]["pressure_drop"]) == pytest.approx(one["bodies"]["drop"]["pressure"],
                                                            rel=1e-13)
    # resume: extend the range; only the new value is solved and appended
    argv[3] = "theta_young=60:150:4"
    assert run_cli(argv).code == 0
    rows = list(csv.DictReader(ln for ln in open(out) if not ln.startswith("#")))
    assert [float(r["theta_young"]) for r in rows] == [60.0, 90.0, 120.0, 150.0]


def test_lis_subcommand_matches_builder(tmp_path):
    js = tmp_path / "l.json"
    code, text, _ = run_cli(["lis", "--resolution", "16", "--oil-volume", "0.01", "--json",
                             str(js)])
    assert code == 0 and "theta_app" in text
    data = json.loads(js.read_text())
    from lisfem.evolver.engine import Engine
    d = np.radians
    sc = lisfem.lis_droplet("string", theta_o=d(40), theta_w=d(160), theta_g=d(160),
                            theta_ow_cb=d(15), theta_og_cb=d(15), droplet_volume=1,
                            oil_volume=0.01, resolution=16)
    sol = Engine(sc).solve()
    assert data["energy"] == pytest.approx(sol.energy, rel=1e-12)
    assert data["bodies"]["oil"]["pressure"] == pytest.approx(sol.pressures["oil"], rel=1e-9)
    assert data["parameters"]["theta_o_deg"] == 40     # the PARAMETER in degrees: _deg


def test_sweep_of_an_lis_datafile_continues_and_prints_the_extrapolated_angle(tmp_path):
    out = tmp_path / "lis.csv"
    code, text, _ = run_cli(["sweep", os.path.join(DATA, "lis_droplet_2d.fe"), "--set",
                             "oil_volume=0.001:0.002:3", "--resolution", "32", "--csv", str(out)])
    assert code == 0
    header = text.strip().splitlines()[0].split(",")
    assert "theta_app_extrapolated_deg" in header and "theta_app_extrapolated_deg_error" in header
    rows = list(csv.DictReader(ln for ln in open(out) if not ln.startswith("#")))
    assert [r["start"] for r in rows] == ["builder", "continuation", "continuation"]
    from lisfem.lis import reference
    d = np.radians
    for r in rows:     # both estimates cover the true errors (the exact 2D solution)
        ex = reference.lis_2d_exact(d(40), d(160), d(160), d(15), d(15), droplet_area=1.0,
                                    oil_area=float(r["oil_volume"])).theta_app
        assert abs(float(r["theta_app"]) - ex) <= float(r["theta_app_error"])
        assert abs(float(r["theta_app_extrapolated"]) - ex) <= float(r["theta_app_extrapolated_error"])


def test_lis_axisymmetric_reports_theta_app_with_an_honest_error(tmp_path):
    """``lisfem lis`` has ``run``'s accuracy semantics: the angle comes with its error, which
    covers the Young-Laplace shooting reference (3D: no exact solution)."""
    from lisfem.lis import reference
    js = tmp_path / "a.json"
    code, text, _ = run_cli(["lis", "--model", "axisymmetric", "--accuracy", "1e-5", "--json",
                             str(js)])
    assert code == 0
    d = json.loads(js.read_text())
    lis = d["lis"]
    assert d["accuracy"]["mode"] == "target" and d["accuracy"]["met"]
    ref = reference.lis_axisymmetric_reference(*np.radians([40, 160, 160, 15, 15]),
                                               droplet_volume=1.0, oil_volume=0.002, rtol=1e-12)
    err = lis["theta_app_deg_error"]
    assert err is not None and err <= 1e-5 * lis["theta_app_deg"]
    assert abs(lis["theta_app_deg"] - np.degrees(ref.theta_app)) <= err
    assert abs(lis["pressure_ratio"] - ref.pressure_ratio) <= lis["pressure_ratio_error"]
    assert numfmt.with_error(lis["theta_app_deg"], err, "\N{DEGREE SIGN}") in text


def test_a_missed_accuracy_target_exits_3_in_every_model():
    """An accuracy target the limits do not let the refinement reach is not a success:
    ``lisfem run`` (string model) and ``lisfem lis`` exit 3 and say on stderr which quantity
    missed its tolerance and why the refinement stopped, while the report and JSON still hold
    the best estimates with their bars (``accuracy.met`` false). The same limits with a
    target the levels reach exit 0 (the control)."""
    argv = ["run", "datafiles/sessile_drop_2d.fe", "--element", "linear", "--max-edges", "64",
            "-q"]
    missed = run_cli(argv + ["--accuracy", "1e-10"])
    assert missed.code == 3, missed
    assert "accuracy target missed" in missed.err and "energy error" in missed.err
    assert "max_edges=64" in missed.err and "sessile_drop_2d.fe" in missed.err
    met = run_cli(argv + ["--accuracy", "1e-3"])
    assert met.code == 0 and "missed" not in met.err, met
    lis = run_cli(["lis", "--model", "string", "--element", "linear", "--max-edges", "32",
                   "--accuracy", "1e-10", "-q"])
    assert lis.code == 3 and "accuracy target missed" in lis.err, lis


def test_a_sweep_whose_points_miss_their_target_exits_3(tmp_path):
    """``lisfem sweep --accuracy`` whose points converge but miss the target (the edge limit)
    exits 3, counting them on stderr; the rows are in the CSV with ``target_met`` false. A
    reachable target over the same points exits 0 (the control)."""
    argv = ["sweep", "datafiles/sessile_drop_2d.fe", "--set", "theta_young=50:60:2",
            "--element", "linear", "--max-edges", "64", "--force", "-q"]
    missed = run_cli(argv + ["--accuracy", "1e-10", "--csv", str(tmp_path / "a.csv")])
    assert missed.code == 3 and "2 of 2 points missed the accuracy target" in missed.err, missed
    assert "max_edges=64" in missed.err
    met = run_cli(argv + ["--accuracy", "1e-3", "--csv", str(tmp_path / "b.csv")])
    assert met.code == 0 and "missed" not in met.err, met
