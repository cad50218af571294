"""Units carried by names (lisfem.model.units): the same name holds the same unit in the CLI's and the
Python API's outputs of one study, every angle-valued column and key says its unit, and
``--json -`` writes the JSON (only) to stdout."""

import json
import math
import os
import re

import numpy as np
import pytest

import lisfem
from helpers import ROOT, run_cli
from lisfem.solver import SolverOptions
from lisfem.studies.sweep_csv import MATCH_RTOL, read_csv_with_settings, read_units

FILE = os.path.join(ROOT, "datafiles", "lis_droplet_2d.fe")
d = np.radians

#: columns that describe how a point was reached (its path, its cost), not what it is: the CLI
#: starts from the datafile's guess, the Python sweep from the builder's
BOOKKEEPING = {"seconds", "nit", "nit_levels", "nit_march", "start", "message", "coarse",
               "warnings"}


def is_angle(name):
    """The test's own reading of the naming convention: a word ``theta`` not after cos/sin/tan."""
    return re.search(r"(^|_)theta(_|$)", name) is not None and \
        re.search(r"(^|_)(cos|sin|tan)_theta(_|$)", name) is None


def in_degrees(name):
    return "deg" in name.split("_")


def base_of(name):
    """The quantity a column is about (``theta_app_extrapolated_error`` -> ``theta_app``)."""
    for tail in ("_extrapolated_error", "_extrapolated", "_error", "_minus_eq13", "_best_error",
                 "_best"):
        if name.endswith(tail):
            return name[: -len(tail)]
    return name


@pytest.fixture(scope="module")
def both_sweeps(tmp_path_factory):
    """theta_ow_cb = 10 and 20 degrees, 16 edges per interface: ``lisfem sweep`` of the datafile
    and ``lisfem.sweep`` of the builder (the same discrete problem)."""
    tmp = tmp_path_factory.mktemp("units")
    cli_csv, py_csv = tmp / "cli.csv", tmp / "py.csv"
    code, _, err = run_cli(["sweep", FILE, "--set", "theta_ow_cb=10:20:2", "--resolution", "16",
                            "--csv", str(cli_csv), "-q"])
    assert code == 0, err
    fixed = dict(model="string", theta_o=d(40), theta_w=d(160), theta_g=d(160),
                 theta_og_cb=d(15), droplet_volume=1.0, oil_volume=0.002, resolution=16)
    res = lisfem.sweep(lisfem.lis_droplet, "theta_ow_cb", [d(10), d(20)], fixed=fixed,
                       csv=py_csv)
    assert all(res.success)
    return cli_csv, py_csv, res


def test_cli_and_python_sweeps_agree_wherever_the_names_agree(both_sweeps):
    cli_csv, _, res = both_sweeps
    _, cli_rows, complete, _ = read_csv_with_settings(cli_csv)
    assert complete and len(cli_rows) == len(res.rows) == 2
    # the two paths converge separately, each to the solver's criterion (scaled KKT residual
    # tol = 1e-10): equal to that, relative to the size of the quantity (measured: at most
    # 3.9e-13, 3.3e-13 under --perturb=1e-13:1 and :2)
    tol = SolverOptions().tol
    for c, p in zip(cli_rows, res.rows):
        # the swept PARAMETER: degrees in the CLI, as the datafile declares it, so _deg
        assert "theta_ow_cb" not in c and "theta_ow_cb_deg" in c and "theta_ow_cb_deg" not in p
        assert c["theta_ow_cb_deg"] == pytest.approx(math.degrees(p["theta_ow_cb"]),
                                                     rel=MATCH_RTOL)
        shared = [k for k in c if k in p and k not in BOOKKEEPING]
        assert len(shared) > 50 and "theta_app" in shared and "theta_app_error" in shared
        for k in shared:
            a, b = c[k], p[k]
            if isinstance(b, float) and math.isnan(b):
                assert isinstance(a, float) and math.isnan(a), k
            elif isinstance(b, float):
                scale = max(abs(b), abs(p.get(base_of(k), 0.0)))
                assert abs(a - b) <= tol * scale, (k, a, b)
            else:
                assert a == b, (k, a, b)


def test_every_angle_column_says_its_unit(both_sweeps):
    cli_csv, py_csv, res = both_sweeps
    for path, rows in ((cli_csv, read_csv_with_settings(cli_csv)[1]), (py_csv, res.rows)):
        units = read_units(path)["columns"]
        angles = [k for k in rows[0] if is_angle(k)]
        assert "theta_app" in angles and "theta_app_minus_eq13" in angles
        assert "cos_theta_app_eq11" in rows[0] and "cos_theta_app_eq11" not in units
        for k in angles:
            assert units.get(k) == ("degree" if in_degrees(k) else "radian"), (path, k)
            if not k.endswith(("_error", "_minus_eq13")):    # the values fit the unit said
                for r in rows:
                    v = r[k]
                    if in_degrees(k):
                        assert math.pi < v < 180, (k, v)
                    else:
                        assert 0 < v <= math.pi, (k, v)
        assert set(units) == set(angles)
    assert res.units == read_units(py_csv)["columns"]
    # the CLI's settings: the file's angle PARAMETERs are in degrees, so named *_deg
    settings = read_csv_with_settings(cli_csv)[0]["settings"]["parameters"]
    assert settings["theta_o_deg"] == 40 and "theta_o" not in settings
    assert read_units(cli_csv)["settings"]["settings.parameters.theta_o_deg"] == "degree"


def test_xarray_variables_carry_cf_units(both_sweeps):
    pytest.importorskip("xarray", reason="xarray (the [xarray] extra) is not installed")
    ds = both_sweeps[2].to_xarray()
    assert ds["theta_app"].attrs["units"] == "radian"
    assert ds["theta_ow_cb"].attrs["units"] == "radian"
    assert ds["theta_app_error"].attrs["units"] == "radian"
    assert "units" not in ds["h"].attrs and "units" not in ds["cos_theta_app_eq11"].attrs
    assert "radian" in ds.attrs["units_rule"]


def test_sweep_console_errors_follow_the_name_pattern():
    code, text, _ = run_cli(["sweep", FILE, "--set", "oil_volume=0.002:0.002:1",
                             "--resolution", "16"])
    assert code == 0
    header = text.strip().splitlines()[0].split(",")
    assert "theta_app_deg" in header and "theta_app_deg_error" in header
    # <name>_error in the unit of <name>: never theta_app_error_deg
    assert not [h for h in header if h.endswith("_error_deg")]


def _angle_paths(data, prefix=""):
    """The dotted paths of the angle-valued numbers of a JSON record, by the test's reading."""
    out = {}
    for k, v in data.items():
        path = prefix + k
        if isinstance(v, dict):
            out.update(_angle_paths(v, path + "."))
        elif is_angle(k) and isinstance(v, (int, float)) and not isinstance(v, bool):
            out[path] = v
    return out


def test_json_dash_writes_only_the_json_to_stdout(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(["run", FILE, "--resolution", "16", "--json", "-"])
    assert code == 0, err
    assert not (tmp_path / "-").exists()
    data = json.loads(out)                    # stdout is the JSON and nothing else
    assert "theta_app" in err and "energy" in err      # the printed report went to stderr
    units = data["units"]
    # the datafile's angle PARAMETERs in degrees, named so; the LIS block's radians and degrees
    assert data["parameters"]["theta_ow_cb_deg"] == 15 and "theta_ow_cb" not in data["parameters"]
    lis = data["lis"]
    assert lis["theta_app_deg"] == pytest.approx(math.degrees(lis["theta_app"]), rel=MATCH_RTOL)
    assert lis["theta_app_deg_error"] == pytest.approx(math.degrees(lis["theta_app_error"]),
                                                       rel=MATCH_RTOL)
    paths = {p: v for p, v in _angle_paths(data).items() if not p.startswith("mesh.")}
    assert "lis.theta_app" in paths and "parameters.theta_o_deg" in paths
    for p, v in paths.items():
        assert units.get(p) == ("degree" if in_degrees(p.rsplit(".", 1)[-1]) else "radian"), p


def test_an_angle_parameter_no_kind_declares_keeps_the_files_unit(tmp_path):
    """``theta_young`` of the sessile-drop file is in degrees by the file's comment only: lisfem
    cannot know it, so the name stays and the units blocks say "as in the datafile"."""
    from lisfem.model.units import FILE_UNIT
    sessile = os.path.join(ROOT, "datafiles", "sessile_drop_2d.fe")
    out = tmp_path / "s.csv"
    code, _, err = run_cli(["sweep", sessile, "--set", "theta_young=60:70:2", "--resolution", "16",
                            "--csv", str(out), "-q"])
    assert code == 0, err
    # theta_young as in the file; the sessile drop's measured contact angle in radians
    # (lisfem.exact.kind), with its errors and extrapolations
    assert read_units(out)["columns"] == {"theta_young": FILE_UNIT, **{
        f"theta_contact{s}": "radian" for s in ("", "_error", "_extrapolated",
                                                "_extrapolated_error")}}
    assert [r["theta_young"] for r in read_csv_with_settings(out)[1]] == [60, 70]
    code, text, err = run_cli(["run", sessile, "--resolution", "16", "--json", "-"])
    assert code == 0, err
    data = json.loads(text)
    assert data["parameters"]["theta_young"] == 60
    assert data["units"]["parameters.theta_young"] == FILE_UNIT


def test_fit_records_name_degree_parameters():
    from lisfem.cli.fit import degree_keys
    from lisfem.model.units import FILE_UNIT
    values = dict(theta_ow_cb=15.0, oil_volume=0.002, theta_young=60.0, theta_o=40.0,
                  theta_w=160.0, theta_g=160.0)
    rec = dict(params={"theta_ow_cb": 13.0, "oil_volume": 0.003, "theta_young": 61.0},
               errors={"theta_ow_cb": 0.4, "oil_volume": 1e-4, "theta_young": 0.1},
               names=["theta_ow_cb", "oil_volume", "theta_young"], fixed={},
               parameters=dict(values), data={"theta_app": {"value": 1.5, "sigma": 1e-3}})
    got = degree_keys(rec, values)
    assert got["params"] == {"theta_ow_cb_deg": 13.0, "oil_volume": 0.003, "theta_young": 61.0}
    assert got["names"] == ["theta_ow_cb_deg", "oil_volume", "theta_young"]
    assert got["parameters"]["theta_o_deg"] == 40.0 and "theta_o" not in got["parameters"]
    assert got["units"]["params.theta_young"] == FILE_UNIT
    assert got["data"] == rec["data"]                 # measured angles: radians, named so
