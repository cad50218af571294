"""The sweep benchmark stays runnable (a tiny configuration; no timings are checked)."""

import importlib.util
from pathlib import Path

import pytest


@pytest.mark.slow
def test_bench_sweep_runs_and_its_estimates_cover_the_error(capsys):
    path = Path(__file__).parents[1] / "benchmarks" / "bench_sweep.py"
    spec = importlib.util.spec_from_file_location("bench_sweep", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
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
