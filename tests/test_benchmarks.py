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


def test_bench_se_surface_times_every_command_and_each_level():
    """Surface Evolver's command file prints the clock after every command; a level's own
    seconds are the clock difference across its commands (from the start's clock)."""
    mod = load_script("benchmarks/bench_se_surface.py")
    text = mod.se_commands(2, "fast")
    cmds = [ln.split(";")[0] for ln in text.splitlines() if not ln.startswith(("printf", "q"))]
    assert cmds == ["re", "g 5", "hessian", "r", "g 1", "hessian"]
    assert text.count("clock") == 1 + len(cmds) + 2          # start, every command, each level
    out = "\n".join(["C 0 start 5 5.0 0.010", "C 1 re 28 5.0 0.011", "C 1 g_5 28 4.0 0.020",
                     "L 28 4.0 0.020", "C 2 r 100 4.0 0.030", "C 2 g_1 100 3.9 0.070",
                     "L 100 3.9 0.070"])
    levels, commands = mod.parse_se(out)
    assert [(f, c) for f, _, c, _ in levels] == [(28, 0.020), (100, 0.070)]
    assert [round(own, 9) for *_, own in levels] == [0.010, 0.050]
    assert commands[2][:2] == (1, "g 5") and commands[-1][:2] == (2, "g 1")


@pytest.mark.slow
def test_bench_se_surface_recipes_reach_the_same_surface_evolver_levels():
    """Both recipes' levels converge to the hemisphere as h^2 (the error falls by 4 per
    refinement: measured 3.94 from 388 to 1,540 facets) and agree with each other at 1,540
    facets (measured 4.9e-4 relative apart in their errors): the fast recipe times the same
    answers."""
    import math
    import shutil

    from lisfem.exact.reference import cap_3d_exact

    mod = load_script("benchmarks/bench_se_surface.py")
    if not shutil.which("evolver") or not Path(mod.MOUND).exists():
        pytest.skip("no Surface Evolver or no mound.fe")
    exact = cap_3d_exact(1.0, math.pi / 2).energy
    errs = {}
    for recipe in mod.RECIPES:
        levels, _ = mod.run_se(4, recipe=recipe)
        assert [f for f, *_ in levels] == [28, 100, 388, 1540]
        errs[recipe] = [e / exact - 1.0 for _, e, _, _ in levels]
        assert abs(errs[recipe][2] / errs[recipe][3] - 4.0) < 0.1
    assert abs(errs["fast"][3] / errs["loop"][3] - 1.0) < 2e-3
