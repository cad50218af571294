"""Accuracy targets on the surface model (issue 33: "exact answers at accuracies down to 1e-8
relative, energy and pressure, through --accuracy and solve_with_error, each within its error
bar"): the drop on a plane at 90 and 45 degrees against the exact spherical cap, the command
line on a SOAPFILM file (datafiles/mound_90.fe: mound.fe after its ``re``), and
the exit rule of a missed target.

Independent references: :func:`lisfem.exact.reference.cap_3d_exact` (the cap of volume 1 at
Young's angle), a closed form. The measured numbers are in
docs/surface-model.md ("The 1e-8 target").
"""

import json
import math

import numpy as np
import pytest

import lisfem
from helpers import ROOT, run_cli
from lisfem.exact.catalogue import sessile_drop
from lisfem.exact.reference import cap_3d_exact

MOUND = ROOT / "datafiles" / "mound_90.fe"
CAP90 = cap_3d_exact(1.0, math.pi / 2)


def test_mound_90_is_the_drop_builders_start():
    """The datafile's 24 facets are ``sessile_drop("surface", volume=1)``'s mesh, vertex for
    vertex, so the command line and Python solve the same levels."""
    from lisfem.evolver.datafile import load_datafile
    s = load_datafile(str(MOUND)).surface
    ref = sessile_drop("surface", volume=1.0)
    assert (s.n_vertices, s.n_edges, s.n_facets) == (17, 40, 24)
    # (the builder's coordinates carry the round-off perturbation of --perturb: 1e-13)
    assert np.allclose(s.vertices, ref.vertices, rtol=0, atol=1e-12)
    assert (s.edges == ref.edges).all() and (s.facet_edges == ref.facet_edges).all()
    assert (s.facet_signs == ref.facet_signs).all()
    assert s.body_volumes()[0] == pytest.approx(1.0, rel=1e-15)


def test_a_missed_target_exits_3_naming_the_budget(tmp_path):
    """``--accuracy 1e-8`` with a mesh budget the levels cannot meet: the three levels (24 to
    384 facets, 592 edges) are reported with their bars, the JSON says ``met`` false and why,
    and the exit code is 3 with the missed quantities and the budget on standard error."""
    out = tmp_path / "m.json"
    code, text, err = run_cli(["run", str(MOUND), "--accuracy", "1e-8", "--max-edges", "1000",
                               "--json", str(out)])
    assert code == 3, (code, err)
    assert "accuracy target missed" in err and "max_edges=1000" in err
    assert "energy error" in err and "pressure_body1 error" in err
    rec = json.loads(out.read_text())
    acc = rec["accuracy"]
    assert rec["success"] and acc["met"] is False and "max_edges=1000" in acc["reason"]
    assert set(acc["missed"]) == {"energy", "pressure_body1"}
    assert [lv["facets"] for lv in rec["levels"]] == [24, 96, 384]
    # the reported values are still honest estimates: each bar covers the exact cap
    assert abs(rec["energy"] - CAP90.energy) <= rec["energy_error"]
    b = rec["bodies"][0]
    assert abs(b["pressure"] - CAP90.pressure) <= b["pressure_error"]


@pytest.mark.slow
def test_cap_at_45_degrees_meets_1e_8():
    """``solve_with_error(sessile_drop("surface", theta_young=45 deg), accuracy=1e-8)``: six
    levels, 24 to 24,576 facets, the target met by the second Richardson step; energy and
    pressure each within its bar, the bar within a few times the true error (measured in
    docs/surface-model.md, "The 1e-8 target")."""
    exact = cap_3d_exact(1.0, math.radians(45.0))
    est = lisfem.solve_with_error(sessile_drop("surface", volume=1.0,
                                               theta_young=math.radians(45.0)),
                                  accuracy=1e-8, max_edges=40000)
    assert est.solution.success and est.target_met and est.reason is None
    assert [h["facets"] for h in est.history] == [24, 96, 384, 1536, 6144, 24576]
    for name, ref in (("energy", exact.energy), ("pressure_1", exact.pressure)):
        true = abs(est.best(name) - ref)
        assert true <= est.error(name) <= 1e-8 * abs(ref), (name, true, est.error(name))
        assert est.error(name) < 3.5 * true, (name, true, est.error(name))


def _cli_at_1e_8(tmp_path, path):
    """``lisfem run PATH --accuracy 1e-8 --max-edges 40000 --json``: (exit code, record)."""
    out = tmp_path / "run.json"
    code, _, err = run_cli(["run", str(path), "--accuracy", "1e-8", "--max-edges", "40000",
                            "--json", str(out)])
    return code, err, json.loads(out.read_text())


@pytest.mark.slow
def test_cli_meets_1e_8_on_the_90_degree_mound(tmp_path):
    """datafiles/mound_90.fe from the command line: exit 0, the target met at 24,576 facets,
    the JSON's energy and pressure each within its bar of the exact hemisphere, the bar at most
    1e-8 relative and within a few times the true error. Measured: the Python run's levels to
    all digits, energy 3.8383165765 +- 2.2e-8 and pressure 2.5588777177 +- 1.5e-8, true errors
    2.3e-9 relative, the bars 2.4 times them (2.5 minutes of CPU time)."""
    code, err, rec = _cli_at_1e_8(tmp_path, MOUND)
    assert code == 0, err
    assert rec["accuracy"]["met"] and rec["accuracy"]["reason"] is None
    assert [lv["facets"] for lv in rec["levels"]] == [24, 96, 384, 1536, 6144, 24576]
    b = rec["bodies"][0]
    for value, bar, ref in ((rec["energy"], rec["energy_error"], CAP90.energy),
                            (b["pressure"], b["pressure_error"], CAP90.pressure)):
        true = abs(value - ref)
        assert true <= bar <= 1e-8 * abs(ref), (value, bar, ref)
        assert bar < 3.0 * true, (bar, true)

