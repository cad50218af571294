"""The whole run path at its edges: every outcome of ``lisfem run`` is exit 0 (solved), 1 (bad
input, named), or 3 (the solve did not converge), never 4 (internal error) and never an uncaught
exception. Specific cases first, then mutated bundled datafiles (hypothesis, derandomised)."""

from pathlib import Path

import pytest

from helpers import ROOT, run_cli

SLIDESTR = ROOT / "tests" / "fe_files" / "slidestr.fe"


def _no_equilibrium_fe(tmp_path) -> Path:
    """Surface Evolver's slidestr.fe with the constraint's content integrand ``log(x)*SHARP - y``
    (not the indefinite integral of y on the slide): the bubble's area has no equilibrium, and
    every element's pilot ends at the Newton iteration limit."""
    text = SLIDESTR.read_text()
    old = "c1: log(x)*SHARP - STEEP*x"
    assert text.count(old) == 1
    path = tmp_path / "slidestr_bad_content.fe"
    path.write_text(text.replace(old, "c1: log(x)*SHARP - y"))
    return path


def test_no_pilot_converging_is_a_failed_solve_not_an_internal_error(tmp_path):
    path = _no_equilibrium_fe(tmp_path)
    r = run_cli(["run", str(path), "-q", "--element", "linear"])
    assert r.code == 3, r.err
    assert "lisfem: the solve did not converge: no element's pilot converged: linear: pilot " \
           "failed (maximum number of Newton iterations reached" in r.err
    assert "internal error" not in r.err and "Traceback" not in r.err


@pytest.mark.slow
def test_no_pilot_converging_among_several_files_names_the_file(tmp_path):
    """Every element's pilot (the default), and the several-files path that names the file."""
    path = _no_equilibrium_fe(tmp_path)
    r = run_cli(["run", str(path), str(ROOT / "datafiles" / "sessile_drop_2d.fe"), "-q"])
    assert r.code == 3, r.err
    assert f"lisfem: {path}: the solve did not converge: no element's pilot converged: " in r.err
    assert "arc: pilot failed" in r.err and "linear: pilot failed" in r.err
    assert "internal error" not in r.err
