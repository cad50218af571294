"""Grids of parameters (lisfem.studies.grid): parallel lines equal serial ones bit for bit, a killed
grid resumes without losing or duplicating a row, the dask path equals the serial one."""

import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

import lisfem
from helpers import run_python
from lisfem.studies import sweep_csv

GRID = {"volume": [1.0, 1.3], "theta_young": [1.4, 1.9]}
FIXED = dict(model="string", resolution=16)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _same_rows(a, b):
    """Every column but the wall-clock time, exactly (NaN equal to NaN)."""
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert set(ra) == set(rb)
        for k in ra:
            if k == "seconds":
                continue
            x, y = ra[k], rb[k]
            if isinstance(x, float) and math.isnan(x):
                assert isinstance(y, float) and math.isnan(y), k
            else:
                assert x == y, (k, x, y)


@pytest.fixture(scope="module")
def serial():
    return lisfem.sweep(lisfem.sessile_drop, GRID, fixed=FIXED, jobs=1)


def test_grid_rows_are_the_lines_sweeps(serial):
    """Grid order (line after line), each line the one-parameter continuation sweep."""
    assert serial.parameters == ("volume", "theta_young")
    assert [(r["theta_young"], r["volume"]) for r in serial.rows] == \
        [(1.4, 1.0), (1.4, 1.3), (1.9, 1.0), (1.9, 1.3)]
    line = lisfem.sweep(lisfem.sessile_drop, "volume", GRID["volume"],
                        fixed=dict(FIXED, theta_young=1.9))
    _same_rows([{k: v for k, v in r.items() if k != "theta_young"} for r in serial.rows[2:]],
               list(line.rows))
    # the answers are right: the 2D cap's pressure (a closed form)
    from lisfem.exact.reference import cap_2d_exact
    for r in serial.rows:
        p = cap_2d_exact(r["volume"], r["theta_young"]).pressure
        assert abs(r["pressure_drop_extrapolated"] - p) <= 3 * r["pressure_drop_error"] + 1e-9


def test_parallel_grid_equals_serial_bit_for_bit(serial, tmp_path):
    par = lisfem.sweep(lisfem.sessile_drop, GRID, fixed=FIXED, jobs=2, csv=tmp_path / "g.csv")
    _same_rows(serial.rows, par.rows)
    _same_rows(par.rows, sweep_csv.read_csv(tmp_path / "g.csv"))
    assert not os.path.exists(tmp_path / "g.csv.parts")


def test_dataframe_and_xarray(serial):
    df = serial.to_dataframe()
    assert len(df) == 4 and {"volume", "theta_young", "energy"} <= set(df.columns)
    xr = pytest.importorskip("xarray", reason="xarray (the [xarray] extra) is not installed")
    ds = serial.to_xarray()
    assert isinstance(ds, xr.Dataset)
    assert ds["energy"].dims == ("volume", "theta_young")
    assert float(ds["energy"].sel(volume=1.3, theta_young=1.9)) == serial.rows[3]["energy"]


class FakeStream:
    """A stream that records what is written, a terminal or not."""

    def __init__(self, tty=False):
        self.tty, self.text = tty, ""

    def write(self, s):
        self.text += s
        return len(s)

    def flush(self):
        pass

    def isatty(self):
        return self.tty


def _counts(text):
    """The ``(done, total, failed)`` of each plain progress line."""
    import re
    return [tuple(map(int, m.groups())) for m in
            re.finditer(r"grid: (\d+)/(\d+) points \(\d+%\), (\d+) failed", text)]


def test_progress_line_on_stderr(capsys):
    """On stderr when asked (pytest's stderr is no terminal: plain lines, no carriage return)."""
    lisfem.sweep(lisfem.sessile_drop, {"volume": [1.0], "theta_young": [1.4]}, fixed=FIXED,
                 progress=True)
    err = capsys.readouterr().err
    assert "grid: 1/1 points (100%), 0 failed" in err and "ETA" in err
    assert "\r" not in err and err.endswith("\n")


def test_progress_counts_finished_points_monotone_with_two_jobs():
    """jobs=2: every line a plain line (the stream is no terminal), the count never goes down,
    from 0 to every point."""
    out = FakeStream(tty=False)
    grid = {"volume": [1.0, 1.1, 1.2], "theta_young": [1.4, 1.9]}
    lisfem.sweep(lisfem.sessile_drop, grid, fixed=FIXED, jobs=2, progress=True,
                 progress_stream=out)
    assert "\r" not in out.text
    lines = out.text.splitlines()
    counts = _counts(out.text)
    assert len(counts) == len(lines) >= 2          # every line a progress line
    done = [c[0] for c in counts]
    assert done == sorted(done) and done[0] == 0 and done[-1] == 6
    assert all(c[1] == 6 and c[2] == 0 for c in counts)


def test_progress_display_rules():
    """Held monotone; a bar redrawn with carriage returns only on a terminal; nothing when off
    (and tqdm is not even needed then)."""
    from lisfem.runtime.progress import CountProgress
    out = FakeStream(tty=False)
    bar = CountProgress(12, stream=out)
    for d in (0, 5, 4, 5, 7):          # a count read from a part file mid-write can dip
        bar.update(d)
    bar.close()
    assert [c[0] for c in _counts(out.text)] == [0, 5, 7]
    tty = FakeStream(tty=True)
    bar = CountProgress(12, stream=tty)
    bar.update(3, 1)
    bar.close()
    assert "\r" in tty.text and "3/12" in tty.text and "1 failed" in tty.text
    quiet = FakeStream(tty=True)
    bar = CountProgress(12, stream=quiet, enabled=False)
    bar.update(3)
    bar.close()
    assert quiet.text == ""


def _drop_last_row(monkeypatch, times):
    """Plant a loss: the first ``times`` runs of each line hand back one row too few."""
    from lisfem.studies import grid
    real, calls = grid.run_line, {}

    def short(builder, line_name, line_values, fixed, combo, part_csv, sweep_kw):
        rows = real(builder, line_name, line_values, fixed, combo, part_csv, sweep_kw)
        key = tuple(sorted(combo.items()))
        calls[key] = calls.get(key, 0) + 1
        return rows[:-1] if calls[key] <= times else rows

    monkeypatch.setattr(grid, "run_line", short)
    return calls


def test_a_point_a_line_does_not_hand_back_is_run_again(serial, monkeypatch):
    calls = _drop_last_row(monkeypatch, times=1)
    res = lisfem.sweep(lisfem.sessile_drop, GRID, fixed=FIXED, jobs=1)
    assert sorted(calls.values()) == [2, 2]          # each line run a second time
    _same_rows(serial.rows, res.rows)


def test_a_point_lost_twice_is_a_failed_row_in_the_result_and_the_csv(serial, monkeypatch,
                                                                       tmp_path):
    csv = tmp_path / "lost.csv"
    _drop_last_row(monkeypatch, times=2)
    res = lisfem.sweep(lisfem.sessile_drop, GRID, fixed=FIXED, jobs=1, csv=csv)
    assert len(res.rows) == 4 and all(r is not None for r in res.rows)
    lost = [r for r in res.rows if not r["success"]]
    assert [(r["theta_young"], r["volume"]) for r in lost] == [(1.4, 1.3), (1.9, 1.3)]
    for r in lost:
        assert r["start"] == "lost" and r["message"].startswith("lost: the line along volume")
        assert "handed back rows for 1 of its 2 points" in r["message"]
    _same_rows([serial.rows[0], serial.rows[2]], [res.rows[0], res.rows[2]])
    back = sweep_csv.read_csv(csv)
    assert [(r["theta_young"], r["volume"], r["success"]) for r in back] == \
        [(1.4, 1.0, True), (1.4, 1.3, False), (1.9, 1.0, True), (1.9, 1.3, False)]
    assert back[1]["message"] == lost[0]["message"]
    # resumed without the loss, the lost points are computed; the others are kept as they were
    monkeypatch.undo()
    again = lisfem.sweep(lisfem.sessile_drop, GRID, fixed=FIXED, jobs=1, csv=csv)
    assert again.rows[0]["seconds"] == res.rows[0]["seconds"]     # kept, not redone
    _same_rows(serial.rows, again.rows)
    _same_rows(again.rows, sweep_csv.read_csv(csv))


def test_status_line_only_on_a_terminal():
    """The CLI's solver status (lisfem.cli.common.Progress is lisfem.runtime.progress.StatusLine):
    redrawn in place on a terminal and cleared at the end; nothing in a file or when off."""
    from lisfem.cli.common import Progress
    tty = FakeStream(tty=True)
    st = Progress(tty, True)
    st("level 0 iteration 1  E = 2.5")
    st("level 1 iteration 3  E = 2.25")
    st.done()
    assert "level 1 iteration 3  E = 2.25" in tty.text and tty.text.startswith("\r")
    for out, on in ((FakeStream(tty=False), True), (FakeStream(tty=True), False)):
        st = Progress(out, on)
        st("level 0 iteration 1")
        st.done()
        assert out.text == "" and not st.enabled


KILLED = textwrap.dedent("""
    import os, sys, time
    import lisfem

    # each of the two workers holds its line at a known point (after writing the line's rows
    # before it): it leaves a marker file and waits there until the test kills the process
    # group. With GRID_GO set, nothing waits (the resumed run).
    HOLD = {(1.4, 1.2), (1.6, 1.3)}          # (theta_young, volume)

    def builder(**kw):
        at = (kw["theta_young"], kw["volume"])
        if at in HOLD and not os.environ.get("GRID_GO"):
            open(os.path.join(os.environ["GRID_MARKS"], "held-%s-%s" % at), "w").close()
            while True:
                time.sleep(0.05)
        return lisfem.sessile_drop(**kw)

    if __name__ == "__main__":
        res = lisfem.sweep(builder, {"volume": [1.0, 1.1, 1.2, 1.3, 1.4],
                           "theta_young": [1.4, 1.6, 1.9]},
                           fixed=dict(model="string", resolution=16), jobs=2, csv=sys.argv[1])
        sys.exit(0 if all(res.success) else 3)
""")


def _rows_on_disk(csv):
    rows = sweep_csv.read_csv(csv) if os.path.exists(csv) else []
    parts = str(csv) + ".parts"
    if os.path.isdir(parts):
        for f in sorted(os.listdir(parts)):
            if f.endswith(".csv"):
                settings, part, _, _ = sweep_csv.read_csv_with_settings(os.path.join(parts, f))
                th = settings["fixed"]["theta_young"]      # the line's own value
                rows.extend(dict(r, theta_young=th) for r in part)
    return rows


@pytest.mark.slow
def test_resume_after_sigkill_of_the_process_and_its_workers(tmp_path):
    """Killed at a known point, not at a moment: the two workers each hold their line at a
    known point, so exactly 5 of the 15 rows are on disk when the process group is killed."""
    csv = tmp_path / "k.csv"
    script = tmp_path / "run.py"
    script.write_text(KILLED)
    marks = tmp_path / "marks"
    marks.mkdir()
    env = dict(os.environ, PYTHONPATH=ROOT, GRID_MARKS=str(marks))
    env.pop("GRID_GO", None)
    log = open(tmp_path / "run.log", "w+")
    proc = subprocess.Popen([sys.executable, str(script), str(csv)], env=env, cwd=ROOT,
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=log)
    try:
        # wait for both holds (a condition, not a moment; the bound only turns a hang into a
        # failure)
        t0 = time.monotonic()
        while len(os.listdir(marks)) < 2:
            if proc.poll() is not None:
                pytest.fail("the grid ended before both workers reached their held point: "
                            + (tmp_path / "run.log").read_text()[-2000:])
            if time.monotonic() - t0 > 900:
                pytest.fail("the workers did not reach their held points in 900 s")
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)          # the process and its workers
        proc.wait()
        log.close()
    # SIGKILL reaches the workers asynchronously: wait until every lock's holder is gone (a
    # killed, unreaped worker is a zombie, which holds no lock)
    from lisfem.studies.sweep_csv import _alive
    for lock in tmp_path.rglob("*.lock"):
        try:
            pid = int(lock.read_text().split()[1])
        except (OSError, ValueError, IndexError):
            continue
        t0 = time.monotonic()
        while _alive(pid):
            assert time.monotonic() - t0 < 60, f"process {pid} outlived SIGKILL by 60 s"
            time.sleep(0.1)
    before = _rows_on_disk(csv)
    assert sorted((r["theta_young"], r["volume"]) for r in before) == \
        [(1.4, 1.0), (1.4, 1.1), (1.6, 1.0), (1.6, 1.1), (1.6, 1.2)]
    # resumed (the same builder, nothing held): every point once, the finished ones kept
    run = run_python(str(script), str(csv), env=dict(GRID_MARKS=str(marks), GRID_GO="1"),
                     timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    rows = sweep_csv.read_csv(csv)
    keys = [(r["volume"], r["theta_young"]) for r in rows]
    assert len(keys) == 15 and len(set(keys)) == 15          # every point once
    by_key = {(r["volume"], r["theta_young"]): r for r in rows}
    for r in before:      # a finished row is kept as it was (its time shows it was not redone)
        assert by_key[(r["volume"], r["theta_young"])]["seconds"] == r["seconds"]
    assert all(r["success"] for r in rows)
    # the answers are right: the 2D cap's pressure (a closed form)
    from lisfem.exact.reference import cap_2d_exact
    for r in rows:
        p = cap_2d_exact(r["volume"], r["theta_young"]).pressure
        assert abs(r["pressure_drop_extrapolated"] - p) <= 3 * r["pressure_drop_error"] + 1e-9


@pytest.mark.slow
def test_dask_grid_equals_serial(serial):
    distributed = pytest.importorskip(
        "distributed", reason="dask.distributed (the [distributed] extra) is not installed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        res = lisfem.sweep(lisfem.sessile_drop, GRID, fixed=FIXED, client=client)
    _same_rows(serial.rows, res.rows)


def test_cli_grid_writes_one_csv_and_a_heat_map(tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="matplotlib (the [plot] extra) is not installed")
    from lisfem.cli import main
    csv, png = tmp_path / "map.csv", tmp_path / "map.png"
    rc = main(["sweep", os.path.join(ROOT, "datafiles", "lis_droplet_2d.fe"),
               "--set", "oil_volume=0.002:0.004:2", "--set", "theta_ow_cb=15:20:2",
               "--resolution", "16", "--jobs", "1", "--csv", str(csv), "--plot", str(png),
               "-q"])
    assert rc == 0
    assert "grid:" not in capsys.readouterr().err          # -q: no progress
    settings, rows, complete, ours = sweep_csv.read_csv_with_settings(csv)
    assert ours and complete and len(rows) == 4
    assert sorted(settings["grid"]) == ["oil_volume", "theta_ow_cb_deg"]   # in degrees: _deg
    assert png.stat().st_size > 1000


@pytest.mark.slow
def test_dask_grid_survives_a_lost_worker(serial, tmp_path):
    """A worker that dies in the middle of a line (its process exits, as on a node that
    fails) loses nothing: the scheduler runs the line again on another worker and the rows
    equal the serial run's bit for bit."""
    distributed = pytest.importorskip(
        "distributed", reason="dask.distributed (the [distributed] extra) is not installed")
    marker = str(tmp_path / "killed-once")

    def dies_once(**kw):       # a local function: dask ships it by value to the workers
        try:
            distributed.get_worker()
        except ValueError:     # not on a worker (the client's own checks): build normally
            return lisfem.sessile_drop(**kw)
        if kw.get("theta_young") == 1.9 and kw.get("volume") == 1.3 \
                and not os.path.exists(marker):
            open(marker, "w").close()
            os._exit(1)        # the worker process dies mid-line, without a word
        return lisfem.sessile_drop(**kw)

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        res = lisfem.sweep(dies_once, GRID, fixed=FIXED, client=client)
    assert os.path.exists(marker)          # the worker did die
    _same_rows(serial.rows, res.rows)
