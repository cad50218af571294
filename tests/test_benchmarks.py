"""The sweep benchmark stays runnable (a tiny configuration; no timings are checked)."""

from pathlib import Path

import pytest

from helpers import load_script


@pytest.mark.slow
def test_bench_sweep_runs_and_its_estimates_cover_the_error(capsys):
    mod = load_script("benchmarks/bench_sweep.py")
    mod.main(["--resolution", "32", "--points", "3", "--max-direct", "64"])
    out = capsys.readouterr().out
    rows = [(ln[:22].strip(), ln[22:].split()) for ln in out.splitlines()
            if ln.startswith(("continuation ", "direct ", "independent default  "))]
    assert [m for m, _ in rows] == ["continuation", "direct", "direct", "direct",
                                    "independent default", "continuation (.fe)", "direct (.fe)"]
    assert all(cells[1] == "True" for _, cells in rows)       # every point converged
    cont = rows[0][1]
    assert cont[-1] == "True"                                 # estimates cover the true errors
    assert float(cont[-3]) < float(cont[-4]) / 10             # extrapolation buys accuracy
    assert "at equal accuracy" in out and "at equal resolution" in out


def test_regression_check_passes_on_the_quick_cases(capsys, tmp_path):
    """The baseline is what this code reaches (CI runs the same check after pytest)."""
    mod = load_script("benchmarks/regression.py")
    assert mod.main(["--quick", "--check"]) == 0
    assert "regression check passed" in capsys.readouterr().out


def test_regression_check_fails_on_a_worse_case(tmp_path, capsys):
    import json
    mod = load_script("benchmarks/regression.py")
    data = json.loads(Path(mod.BASELINE).read_text())
    data["cases"]["bubble2d_n64"]["errors"]["pressure_rel"] /= 10     # pretend it was better
    data["cases"]["bubble2d_n64"]["nit"] -= 3
    bad = tmp_path / "baseline.json"
    bad.write_text(json.dumps(data))
    assert mod.main(["--quick", "--check", "--baseline", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "bubble2d_n64: pressure_rel" in out and "bubble2d_n64: nit" in out


@pytest.mark.slow
def test_bench_startup_runs(capsys):
    mod = load_script("benchmarks/bench_startup.py")
    med = mod.main(["--rounds", "1"])
    for row in ("python -c 'import jax'", "lisfem run, warm cache (after)",
                "lisfem run, empty cache (after)", "lisfem run of 10 files, 1 process",
                "lisfem run of 10 files, 10 processes"):
        assert row in med and med[row] > 0, row
    out = capsys.readouterr().out
    assert "ml_dtypes" in out and "empty cache" in out
