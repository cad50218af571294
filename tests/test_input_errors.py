import lisfem
"""Bad input always gets a clear error, and a result is never lost to an output error (issue 13).

One test (at least) per defect of the issue: output paths checked before the solve, writes that
fail after it, the top-level handler, SIGTERM, -v, float64, and every out-of-range value through
the CLI (``run``/``check``/``lis``) and the API (the builders share :mod:`lisfem.model.validation`).
"""

import logging
import os
import sys

import numpy as np
import pytest


from helpers import run_cli, run_python

HERE = os.path.dirname(__file__)
ROOT = os.path.abspath(os.path.join(HERE, os.pardir))
LIS = os.path.join(ROOT, "datafiles", "lis_droplet_2d.fe")
SESSILE = os.path.join(ROOT, "datafiles", "sessile_drop_2d.fe")
FE = os.path.join(HERE, "fe_files")


def _cli(argv):
    """:func:`helpers.run_cli`, and no command here may end in a traceback."""
    run = run_cli(argv)
    assert "Traceback" not in run.err
    return run


# --- outputs -----------------------------------------------------------------------------------

@pytest.mark.parametrize("option, path, words", [
    ("--json", "/missing/dir/x.json", "does not exist"),
    ("--vtk", "out.xyz", "unknown mesh format"),
    ("--plot", "/missing/dir/x.png", "does not exist"),
    ("--plot", "x.notanimage", "unknown image format"),
    ("--json", ".", "is a folder"),
])
def test_output_paths_are_checked_before_the_solve(option, path, words, monkeypatch):
    import lisfem.evolver.engine
    monkeypatch.setattr(lisfem.evolver.engine.Engine, "solve", lambda *a, **k: pytest.fail("solved"))
    code, out, err = _cli(["run", SESSILE, option, path])
    assert code == 2 and words in err and option in err and out == ""
    code, out, err = _cli(["lis", option, path])
    assert code == 2 and words in err


def test_plot_without_matplotlib_is_reported_before_the_solve(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib.backend_bases", None)   # import fails
    code, _, err = _cli(["run", SESSILE, "--plot", "x.png"])
    assert code == 2 and "needs matplotlib" in err


def test_a_write_that_fails_after_the_solve_keeps_the_summary_and_other_outputs(tmp_path,
                                                                               monkeypatch):
    from lisfem.io import export

    def full_disk(path, data):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(export, "write_json", full_disk)
    vtu = tmp_path / "m.vtu"
    code, out, err = _cli(["run", SESSILE, "--resolution", "8", "--json",
                           str(tmp_path / "r.json"), "--vtk", str(vtu)])
    assert code == 1
    assert err.strip().splitlines() == [f"lisfem: --json {tmp_path / 'r.json'}: cannot write: "
                                        f"No space left on device"]
    assert "energy" in out and "converged" in out          # the summary is printed
    assert vtu.stat().st_size > 0                           # the other output is written


# --- the top-level handler, signals, -v, float64 ---------------------------------------------

def test_an_internal_error_is_reported_as_a_bug_with_the_traceback_in_a_file(monkeypatch):
    import lisfem.cli.check as check_command

    def broken(args, out):
        raise ZeroDivisionError("planted")
    monkeypatch.setattr(check_command, "command", broken)
    code, _, err = _cli(["check", SESSILE])
    assert code == 4 and "a bug in lisfem" in err and "ZeroDivisionError: planted" in err
    where = err.split("are in ")[1].strip()
    try:
        assert "ZeroDivisionError: planted" in open(where).read()
        assert "Traceback" in open(where).read()
    finally:
        os.remove(where)


def test_sigterm_is_handled_like_ctrl_c():
    code = ("import os, signal, sys, time\n"
            "import lisfem.cli.check as c\n"
            "def slow(args, out):\n"
            "    os.kill(os.getpid(), signal.SIGTERM)\n"
            "    time.sleep(30)\n"
            "c.command = slow\n"
            "from lisfem.cli import main\n"
            "sys.exit(main(['check', 'x.fe']))\n")
    p = run_python("-c", code, timeout=60)
    assert p.returncode == 143
    assert p.stderr.strip() == "lisfem: terminated (SIGTERM)"


def test_verbose_logs_choices_levels_newton_steps_and_timings(caplog):
    with caplog.at_level(logging.DEBUG, logger="lisfem"):
        code, _, _ = _cli(["run", SESSILE, "--resolution", "8", "-v"])
    assert code == 0
    text = "\n".join(r.getMessage() for r in caplog.records)
    assert "refine to 8 edges per curve (--resolution)" in text      # the choice
    assert "level 0 it 1 E=" in text                                  # Newton steps
    assert "level 0: edges" in text                                   # levels
    assert "solve: converged in" in text and " s (" in text           # timing
    caplog.clear()
    with caplog.at_level(logging.DEBUG, logger="lisfem"):
        assert _cli(["lis", "--resolution", "8", "-v"])[0] == 0
    text = "\n".join(r.getMessage() for r in caplog.records)
    assert "built the string LIS droplet" in text and "level 0 it 1 E=" in text


def test_float64_is_checked_at_every_solve():
    code = ("import jax, lisfem\n"
            "from lisfem import minimize, newton\n"
            "sc = lisfem.free_bubble(resolution=8)\n"
            "assert minimize(sc).success\n"
            "jax.config.update('jax_enable_x64', False)\n"
            "for f in (minimize, newton):\n"
            "    try:\n"
            "        f(sc)\n"
            "    except lisfem.runtime.kernels.Float64Error as e:\n"
            "        print(e)\n")
    p = run_python("-c", code, timeout=120)
    lines = p.stdout.strip().splitlines()
    assert p.returncode == 0, p.stderr
    assert len(lines) == 2 and all("float64" in ln and "jax_enable_x64" in ln for ln in lines)


# --- values out of range -----------------------------------------------------------------------

@pytest.mark.parametrize("argv", [["--resolution", "0"], ["--resolution", "-5"],
                                  ["--resolution", "2.5"]])
def test_run_resolution_must_be_a_whole_number_of_at_least_two(argv):
    code, _, err = _cli(["run", LIS, *argv])
    assert code == 2 and "--resolution" in err and "edges" in err


@pytest.mark.parametrize("setting, words", [
    ("resolution=0", "resolution"),
    ("resolution=nan", "not a finite number"),
    ("resolution=1e7", "GB of memory"),
    ("oil_volume=-1", "opposite sign"),
    ("droplet_volume=-1", "opposite sign"),
    ("droplet_volume=0", "volume is 0"),
    ("oil_volume=0", "volume is 0"),
    ("oil_volume=1e-320", "too small"),
    ("theta_ow_cb=0", "between 0 and 180"),
    ("theta_og_cb=-5", "between 0 and 180"),
    ("theta_ow_cb=180", "between 0 and 180"),
    ("theta_ow_cb=nan", "not a finite number"),
    ("theta_o=200", "between 0 and 180"),
    ("theta_g=150", "sum to 360"),
])
def test_every_out_of_range_parameter_is_an_error_with_file_and_line(setting, words):
    name = setting.split("=")[0]
    for cmd in ("check", "run"):
        code, out, err = _cli([cmd, LIS, "--set", setting])
        msg = (out if cmd == "check" else err).strip().splitlines()[-1]
        assert code == 1, (cmd, msg)
        assert words in msg
        path, line, col = msg.removeprefix("lisfem: ").split(":")[:3]
        assert path == LIS and int(line) > 1
        declared = open(LIS).read().splitlines()[int(line) - 1]
        assert name.split("_volume")[0] in declared      # the PARAMETER or the BODIES line


def test_the_neumann_error_says_a_second_angle_must_change():
    code, out, _ = _cli(["check", LIS, "--set", "theta_g=150"])
    assert code == 1 and "40 + 160 + 150 = 350" in out and "matching change" in out
    assert _cli(["check", LIS, "--set", "theta_g=150", "--set", "theta_w=170"])[0] == 0


def test_a_nan_only_in_an_energy_expression_fails_check(tmp_path):
    text = open(os.path.join(FE, "sessile2d.fe")).read().replace(
        "#define CT cos(THETA*pi/180)", "PARAMETER K = 1\n#define CT cos(THETA*pi/180)*sqrt(K)")
    fe = tmp_path / "nan.fe"
    fe.write_text(text)
    assert _cli(["check", str(fe)])[0] == 0
    code, out, _ = _cli(["check", str(fe), "--set", "K=-1"])
    assert code == 1 and "energy at load" not in out
    line = int(out.split(":")[1])
    assert "e1:" in text.splitlines()[line - 1]           # the integrand's own line
    assert "energy integrand" in out and "not finite" in out and "constraint1" in out


def test_lis_subcommand_validates_before_building(tmp_path):
    code, _, err = _cli(["lis", "--resolution", "10000000"])
    assert code == 2 and "GB of memory" in err and "LISFEM_MAX_MEMORY_GB" in err
    for argv, words in ((["--theta-g", "150"], "sum to 360"), (["--oil-volume", "0"], "positive"),
                        (["--theta-ow-cb", "180"], "between 0 and 180"),
                        (["--oil-volume", "1e-320"], "too small")):
        code, _, err = _cli(["lis", *argv])
        assert code == 1 and words in err, (argv, err)


def test_the_memory_bound_can_be_raised(monkeypatch):
    from lisfem.model import validation
    with pytest.raises(ValueError, match="GB of memory"):
        validation.resolution(10_000_000)
    monkeypatch.setenv("LISFEM_MAX_MEMORY_GB", "1e6")
    assert validation.resolution(10_000_000) == 10_000_000


KW = dict(theta_o=np.radians(40), theta_w=np.radians(160), theta_g=np.radians(160),
          theta_ow_cb=np.radians(15), theta_og_cb=np.radians(15), droplet_volume=1.0,
          oil_volume=0.002, resolution=8)


@pytest.mark.parametrize("change, error, words", [
    (dict(oil_volume="0.002"), TypeError, "oil_volume must be a number, got '0.002'"),
    (dict(droplet_volume=None), TypeError, "droplet_volume must be a number, got None"),
    (dict(oil_volume=1e-320), ValueError, "oil_volume = 1e-320 is too small"),
    (dict(oil_volume=-1.0), ValueError, "oil_volume must be a positive number"),
    (dict(droplet_volume=0.0), ValueError, "droplet_volume must be a positive number"),
    (dict(droplet_volume=np.inf), ValueError, "droplet_volume must be a finite number"),
    (dict(theta_ow_cb=0.0), ValueError, "theta_ow_cb must lie strictly between 0 and pi"),
    (dict(theta_og_cb=np.pi), ValueError, "theta_og_cb must lie strictly between 0 and pi"),
    (dict(theta_ow_cb=np.nan), ValueError, "theta_ow_cb must be a finite number"),
    (dict(theta_g=np.radians(150)), ValueError, "sum to 2 pi"),
    (dict(resolution=0), ValueError, "resolution must be an integer >= 2"),
    (dict(resolution=np.nan), ValueError, "resolution must be a whole number"),
    (dict(resolution="8"), TypeError, "resolution must be a whole number of edges"),
])
def test_api_builder_errors_name_the_argument(change, error, words):
    with pytest.raises(error, match=words.replace("(", r"\(").replace("+", r"\+")):
        lisfem.lis_droplet("string", **{**KW, **change})


def test_api_datafile_errors_are_the_same_checks():
    from lisfem.evolver import FeError, load_fe
    with pytest.raises(FeError, match="parameter oil_volume must be a number"):
        load_fe(LIS, parameters=dict(oil_volume="abc"))
    with pytest.raises(FeError, match="sum to 360"):
        load_fe(LIS, parameters=dict(theta_o=50))
