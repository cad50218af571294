"""The walk of a SOAPFILM file from its own PARAMETER values to the ``--set`` ones
(:mod:`lisfem.evolver.parameter_walk`), the rescue of ``lisfem run FILE.fe --set ...`` when the
levels from the file's start fail.

mound.fe at 150 degrees: with the pinned steps alone (session 14, before the orthogonal
gauge's rescue :data:`lisfem.solver.tangential.ORTHOGONAL_RESCUE`) the second level (84
facets) from the file's cube did not converge, nor after its two other rescues (the start
refined once, the edges on the plane halved); the walk 90 -> 150 gave levels that converge.
With that rescue the file's own start converges directly (the walk is not tried); the walk is
checked as the rescue without it, against the exact spherical cap
(:func:`lisfem.exact.reference.cap_3d_exact`) and, on the coarsest mesh, against the minimum
the file's own start reaches there directly (path independence)."""

import json
import math
import pathlib
import subprocess
import sys
from dataclasses import replace

import pytest

from lisfem.evolver.datafile import load_datafile
from lisfem.evolver.parameter_walk import changed_parameters, walked_start
from lisfem.evolver.solve_surface import prepare_surface

MOUND = pathlib.Path(__file__).parent / "fe_files" / "soapfilm" / "mound.fe"


def test_changed_parameters_name_the_set_values_only():
    assert changed_parameters(load_datafile(MOUND, parameters={"angle": 150})) == {
        "angle": (90.0, 150.0)}
    assert changed_parameters(load_datafile(MOUND)) == {}
    assert changed_parameters(load_datafile(MOUND, parameters={"angle": 90})) == {}
    start, why = walked_start(load_datafile(MOUND), 2, prepare_surface)
    assert start is None and "no PARAMETER differs" in why


@pytest.mark.slow
def test_walked_start_is_the_coarse_minimum_the_file_reaches_directly():
    """The walk ends at the coarsest mesh's minimum at 150 degrees: the one the file's own
    start reaches there directly (level 0 converges both ways; the states are congruent, so
    their energies and pressures agree to the Newton tolerance)."""
    from lisfem.solver import surface_driver
    model = load_datafile(MOUND, parameters={"angle": 150})
    start, note = walked_start(model, 2, prepare_surface)
    assert start is not None and "angle 90 -> 150" in note
    assert start.metadata["refinements"] == 2
    walked = surface_driver.minimize(replace(start, metadata={**start.metadata,
                                                              "refinements": 0}),
                                     refinements=0)
    direct = surface_driver.minimize(prepare_surface(model)[0], refinements=0)
    assert walked.success and direct.success
    assert walked.nit <= 1                     # the walk's last step is that minimum already
    assert walked.energy == pytest.approx(direct.energy, rel=1e-10)
    assert walked.pressures["body1"] == pytest.approx(direct.pressures["body1"], rel=1e-9)


#: ``lisfem run`` with the pinned Newton steps alone (session 14: no orthogonal-gauge rescue)
_OLD_GAUGE = ("import lisfem.solver.tangential as t; t.ORTHOGONAL_RESCUE = False; "
              "from lisfem.cli import console_main; console_main()")


def _check_cap(rec):
    """The energy and pressure of a run's JSON hold the exact cap within their bars (the finest
    level's change: 1.2-1.3 times the true error, measured)."""
    from lisfem.exact.reference import cap_3d_exact
    exact = cap_3d_exact(volume=1.0, theta_young=math.radians(150))
    err = abs(rec["energy"] - exact.energy)
    assert err <= rec["energy_error"] <= 5 * err
    body, = rec["bodies"]
    perr = abs(body["pressure"] - exact.pressure)
    assert perr <= body["pressure_error"] <= 5 * perr


@pytest.mark.slow
def test_run_at_150_degrees_converges_through_the_walk(tmp_path):
    """``lisfem run mound.fe --set angle=150`` with the pinned steps alone (session 14), where
    the levels from the file's start fail at 84 facets: exit 0, the summary's ``start``
    line and the JSON say the start was walked, the cap within the bars."""
    out = tmp_path / "r.json"
    p = subprocess.run([sys.executable, "-c", _OLD_GAUGE, "run", str(MOUND), "--set",
                        "angle=150", "--json", str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "  start         the file was solved at its own PARAMETER values" in p.stdout
    rec = json.loads(out.read_text())
    assert rec["success"] and "angle 90 -> 150" in rec["walked"]
    _check_cap(rec)


@pytest.mark.slow
def test_run_at_150_degrees_converges_directly(tmp_path):
    """The same run with the orthogonal gauge's rescue: exit 0 from the file's own start, no walk (no
    ``start`` line, ``walked`` empty), the same levels (24, 84, 324 facets) and the cap within
    the bars."""
    out = tmp_path / "r.json"
    p = subprocess.run([sys.executable, "-m", "lisfem", "run", str(MOUND), "--set",
                        "angle=150", "--json", str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "  start  " not in p.stdout
    rec = json.loads(out.read_text())
    assert rec["success"] and not rec.get("walked")
    assert [lv["facets"] for lv in rec["levels"]] == [24, 84, 324]
    _check_cap(rec)
