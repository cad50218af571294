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
from lisfem.studies import line_sweep as sweeps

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
    _same_rows(par.rows, sweeps.read_csv(tmp_path / "g.csv"))
    assert not os.path.exists(tmp_path / "g.csv.parts")


def test_dataframe_and_xarray(serial):
    df = serial.to_dataframe()
    assert len(df) == 4 and {"volume", "theta_young", "energy"} <= set(df.columns)
    xr = pytest.importorskip("xarray", reason="xarray (the [xarray] extra) is not installed")
    ds = serial.to_xarray()
    assert isinstance(ds, xr.Dataset)
    assert ds["energy"].dims == ("volume", "theta_young")
    assert float(ds["energy"].sel(volume=1.3, theta_young=1.9)) == serial.rows[3]["energy"]


def test_progress_line_on_stderr(capsys):
    lisfem.sweep(lisfem.sessile_drop, {"volume": [1.0], "theta_young": [1.4]}, fixed=FIXED,
                 progress=True)
    err = capsys.readouterr().err
    assert "grid: 1/1 points (100%), 0 failed" in err and "ETA" in err


KILLED = textwrap.dedent("""
    import sys
    import lisfem
    if __name__ == "__main__":
        lisfem.sweep(lisfem.sessile_drop, {"volume": [1.0, 1.1, 1.2, 1.3, 1.4],
                     "theta_young": [1.4, 1.6, 1.9]},
                     fixed=dict(model="string", resolution=16), jobs=2, csv=sys.argv[1])
""")


def _rows_on_disk(csv):
    rows = sweeps.read_csv(csv) if os.path.exists(csv) else []
    parts = str(csv) + ".parts"
    if os.path.isdir(parts):
        for f in sorted(os.listdir(parts)):
            if f.endswith(".csv"):
                settings, part, _, _ = sweeps.read_csv_with_settings(os.path.join(parts, f))
                th = settings["fixed"]["theta_young"]      # the line's own value
                rows.extend(dict(r, theta_young=th) for r in part)
    return rows


@pytest.mark.slow
def test_resume_after_sigkill_of_the_process_and_its_workers(tmp_path):
    csv = tmp_path / "k.csv"
    script = tmp_path / "run.py"
    script.write_text(KILLED)
    env = dict(os.environ, PYTHONPATH=ROOT)
    proc = subprocess.Popen([sys.executable, str(script), str(csv)], env=env, cwd=ROOT,
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline and len(_rows_on_disk(csv)) < 5:
        time.sleep(0.3)
        assert proc.poll() is None, "the sweep ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)          # the process and its workers
    proc.wait()
    # SIGKILL reaches the workers asynchronously: wait until every lock's holder is gone (a
    # killed, unreaped worker is a zombie, which holds no lock)
    from lisfem.studies.sweep_csv import _alive
    for lock in tmp_path.rglob("*.lock"):
        try:
            pid = int(lock.read_text().split()[1])
        except (OSError, ValueError, IndexError):
            continue
        t0 = time.time()
        while _alive(pid) and time.time() - t0 < 30:
            time.sleep(0.1)
    before = _rows_on_disk(csv)
    assert 5 <= len(before) < 15
    res = lisfem.sweep(lisfem.sessile_drop, {"volume": [1.0, 1.1, 1.2, 1.3, 1.4],
                                             "theta_young": [1.4, 1.6, 1.9]},
                       fixed=FIXED, jobs=1, csv=csv)
    rows = sweeps.read_csv(csv)
    keys = [(r["volume"], r["theta_young"]) for r in rows]
    assert len(keys) == 15 and len(set(keys)) == 15          # every point once
    by_key = {(r["volume"], r["theta_young"]): r for r in rows}
    for r in before:      # a finished row is kept as it was (its time shows it was not redone)
        assert by_key[(r["volume"], r["theta_young"])]["seconds"] == r["seconds"]
    assert all(res.success)


def test_dask_grid_equals_serial(serial):
    distributed = pytest.importorskip(
        "distributed", reason="dask.distributed (the [distributed] extra) is not installed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        res = lisfem.sweep(lisfem.sessile_drop, GRID, fixed=FIXED, client=client)
    _same_rows(serial.rows, res.rows)


def test_cli_grid_writes_one_csv_and_a_heat_map(tmp_path):
    pytest.importorskip("matplotlib", reason="matplotlib (the [plot] extra) is not installed")
    from lisfem.cli import main
    csv, png = tmp_path / "map.csv", tmp_path / "map.png"
    rc = main(["sweep", os.path.join(ROOT, "datafiles", "lis_droplet_2d.fe"),
               "--set", "oil_volume=0.002:0.004:2", "--set", "theta_ow_cb=15:20:2",
               "--resolution", "16", "--jobs", "1", "--csv", str(csv), "--plot", str(png),
               "-q"])
    assert rc == 0
    settings, rows, complete, ours = sweeps.read_csv_with_settings(csv)
    assert ours and complete and len(rows) == 4
    assert sorted(settings["grid"]) == ["oil_volume", "theta_ow_cb"]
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
