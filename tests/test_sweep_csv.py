"""Sweep CSVs never give old answers for new settings and never lose or duplicate a row
(issue 13): settings block, plain numbers, partial rows, the lock, foreign files."""

import os

import numpy as np
import pytest

import lisfem
from lisfem.studies.line_sweep import sweep_line
from lisfem.studies.sweep_csv import SweepCSVError, read_csv, read_csv_with_settings

from helpers import run_cli

DATA = os.path.join(os.path.dirname(__file__), os.pardir, "datafiles")
FIXED = dict(model="string", theta_young=np.radians(70.0), resolution=8)


def _sweep(path, values, **kw):
    fixed = {**FIXED, **kw.pop("fixed", {})}
    return sweep_line(lisfem.sessile_drop, "volume", values, fixed=fixed, csv=path,
                      error_levels=2, **kw)


def test_numpy_values_are_stored_as_plain_numbers_and_resume_reuses_them(tmp_path):
    path = tmp_path / "s.csv"
    values = np.geomspace(1e-1, 1e1, 3)            # np.float64, as in the README example
    first = _sweep(path, values)
    text = path.read_text()
    assert "np.float64" not in text
    assert repr(float(values[0])) in text
    again = _sweep(path, values)                   # nothing recomputed, nothing appended
    assert [r["seconds"] for r in again.rows] == [r["seconds"] for r in first.rows]
    assert len(read_csv(path)) == 3
    # matched with a relative tolerance: values that differ only in the last bits
    again = _sweep(path, values * (1 + 1e-14))
    assert [r["seconds"] for r in again.rows] == [r["seconds"] for r in first.rows]


def test_resume_refuses_a_csv_made_with_other_settings_and_force_starts_anew(tmp_path):
    path = tmp_path / "s.csv"
    _sweep(path, [1.0, 2.0])
    before = path.read_text()
    with pytest.raises(SweepCSVError, match=r"other settings.*theta_young"):
        _sweep(path, [1.0, 2.0], fixed=dict(theta_young=np.radians(80.0)))
    assert path.read_text() == before              # untouched
    with pytest.raises(SweepCSVError, match="resolution"):
        _sweep(path, [1.0], fixed=dict(resolution=16))
    res = _sweep(path, [1.0], fixed=dict(theta_young=np.radians(80.0)), force=True)
    settings, rows, complete, ours = read_csv_with_settings(path)
    assert ours and complete and len(rows) == 1
    assert settings["fixed"]["theta_young"] == pytest.approx(np.radians(80.0), rel=1e-15)
    assert rows[0]["seconds"] == res.rows[0]["seconds"]
    for key in ("builder", "lisfem_version", "parameter", "coarse", "error_levels"):
        assert key in settings


def test_a_partial_last_row_is_dropped_and_recomputed(tmp_path):
    path = tmp_path / "s.csv"
    first = _sweep(path, [1.0, 2.0, 3.0])
    text = path.read_text()
    path.write_text(text[: len(text) - 25])        # the last write was cut short
    _, rows, complete, _ = read_csv_with_settings(path)
    assert not complete and [r["volume"] for r in rows] == [1.0, 2.0]
    again = _sweep(path, [1.0, 2.0, 3.0])
    assert [r["seconds"] for r in again.rows[:2]] == [r["seconds"] for r in first.rows[:2]]
    assert again.rows[2]["seconds"] != first.rows[2]["seconds"]       # recomputed
    assert again.rows[2]["pressure_drop"] == pytest.approx(first.rows[2]["pressure_drop"],
                                                           rel=1e-9)
    assert [r["volume"] for r in read_csv(path)] == [1.0, 2.0, 3.0]   # no duplicate, no stub
    # a row with missing fields (not at the end) is dropped too
    lines = path.read_text().splitlines()
    k = [i for i, ln in enumerate(lines) if not ln.startswith("#")][2]   # header, 1, 2
    lines[k] = ",".join(lines[k].split(",")[:3])       # the row of volume 2
    path.write_text("\n".join(lines) + "\n")
    assert [r["volume"] for r in read_csv(path)] == [1.0, 3.0]


def test_a_second_writer_is_refused_and_a_stale_lock_is_taken_over(tmp_path):
    import socket
    path = tmp_path / "s.csv"
    lock = tmp_path / "s.csv.lock"
    lock.write_text(f"{socket.gethostname()} {os.getpid()}")     # a live writer: this process
    with pytest.raises(SweepCSVError, match="another sweep"):
        _sweep(path, [1.0])
    assert not path.exists()
    lock.write_text(f"{socket.gethostname()} 999999999")         # no such process
    _sweep(path, [1.0])
    assert len(read_csv(path)) == 1 and not lock.exists()


def test_a_csv_lisfem_did_not_write_is_never_overwritten(tmp_path):
    path = tmp_path / "data.csv"
    path.write_text("a,b\n1,2\n")
    for kw in ({}, dict(force=True), dict(resume=False)):
        with pytest.raises(SweepCSVError, match="not written by a lisfem sweep"):
            _sweep(path, [1.0], **kw)
        assert path.read_text() == "a,b\n1,2\n"


def test_cli_sweep_refuses_other_settings_and_foreign_csv(tmp_path):
    out = tmp_path / "sw.csv"
    fe = os.path.join(DATA, "sessile_drop_2d.fe")
    argv = ["sweep", fe, "--set", "volume=1:2:2", "--resolution", "8", "--csv", str(out), "-q"]
    assert run_cli(argv)[0] == 0
    code, _, err = run_cli(argv + ["--set", "theta_young=80"])     # the old answers are for 60
    assert code == 1 and "other settings" in err and "theta_young" in err
    assert "Traceback" not in err
    assert run_cli(argv + ["--set", "theta_young=80", "--force"])[0] == 0
    assert read_csv_with_settings(out)[0]["settings"]["parameters"]["theta_young"] == 80
    foreign = tmp_path / "mine.csv"
    foreign.write_text("x\n1\n")
    argv[argv.index("--csv") + 1] = str(foreign)
    code, _, err = run_cli(argv)
    assert code == 1 and "not written by a lisfem sweep" in err
    assert foreign.read_text() == "x\n1\n"
