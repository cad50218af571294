"""``lisfem run`` on SOAPFILM files and Surface Evolver dumps (lisfem/evolver/solve_surface.py,
lisfem/cli/surface_run.py): the dumps' energies through the solver's assembly, Newton on a dump's
mesh against Surface Evolver's energy, coarse to fine on cube.fe and mound.fe against the exact
sphere and hemisphere, the exit rule and the refusals.

Independent references: the dumps' ``Total energy`` (Surface Evolver 2.70,
tests/fe_files/soapfilm/README.md); the NumPy integrals of lisfem/model/surface_integrals.py;
the exact sphere of volume 1 (cube.fe) and the 90-degree hemisphere of volume 1 (mound.fe, no
gravity).
"""

import functools
import json
import math

import pytest

from helpers import ROOT, run_cli
from lisfem.assembly.surface_problem import SurfaceProblem
from lisfem.evolver.datafile import load_datafile
from lisfem.evolver.errors import FeError
from lisfem.evolver.solve_surface import run_surface_file
from lisfem.exact.reference import cap_3d_exact
from lisfem.model import surface_integrals as SI

SOAP = ROOT / "tests" / "fe_files" / "soapfilm"

#: the sphere of volume 1: area and pressure (tension 1)
R_SPHERE = (3 / (4 * math.pi)) ** (1 / 3)
SPHERE_AREA, SPHERE_PRESSURE = 4 * math.pi * R_SPHERE ** 2, 2 / R_SPHERE
#: the hemisphere of volume 1 on the plane at 90 degrees (mound.fe, WALLT = 0)
R_HEMI = (3 / (2 * math.pi)) ** (1 / 3)
HEMI_ENERGY, HEMI_PRESSURE = 2 * math.pi * R_HEMI ** 2, 2 / R_HEMI


@pytest.mark.parametrize("dump", ["mound_gogo.dmp", "mound_gogo2.dmp", "cube_gogo.dmp"])
def test_the_assembly_gives_the_dumps_total_energy_and_volume(dump):
    # the solver's JAX assembly at the dump's very vertices: Surface Evolver's Total energy
    # (14 digits printed) and /*actual*/ volume; measured 2e-15 relative. 1e-10 leaves room for
    # the round-off perturbation mode and is still far below any term's size (the contact
    # energy of mound_gogo2 is -2.85)
    m = load_datafile(SOAP / dump)
    s = m.surface
    energy, vols = SurfaceProblem(s).values(s.vertices, all_bodies=True)
    assert energy == pytest.approx(m.dump["total_energy"], rel=1e-10, abs=0)
    assert vols[0] == pytest.approx(m.dump["actual_volumes"][0], rel=1e-10, abs=0)
    assert energy == pytest.approx(SI.energy(s), rel=1e-10, abs=0)


@pytest.mark.parametrize("dump, margin", [("mound_gogo.dmp", 1.6e-3),
                                          ("mound_gogo2.dmp", 6.0e-4)])
def test_newton_on_a_dumps_mesh_ends_below_surface_evolvers_energy(dump, margin):
    # lisfem run of the dump: Newton on that mesh only (388 facets, no refinement, no flip)
    # ends at the mesh's minimum, below Surface Evolver's gogo/gogo2 state (measured 1.67e-3
    # and 6.35e-4 below: Surface Evolver's script stops after its last g 5 and hessian steps)
    m = load_datafile(SOAP / dump)
    run = run_surface_file(m)
    sol = run.solution
    assert run.mode == "newton" and sol.success and not sol.warnings
    assert sol.scene.n_facets == m.surface.n_facets == 388
    assert (sol.scene.facet_edges == m.surface.facet_edges).all()
    se = m.dump["total_energy"]
    assert sol.energy < se - margin
    # the energy reported is the NumPy energy of the final vertices, at the target volume
    assert sol.energy == pytest.approx(SI.energy(sol.scene), rel=1e-12, abs=0)
    assert SI.body_volumes(sol.scene)[0] == pytest.approx(1.0, rel=1e-10, abs=0)


def test_lisfem_run_of_a_dump_prints_and_writes_every_number(tmp_path):
    out = tmp_path / "m.json"
    code, text, err = run_cli(["run", str(SOAP / "mound_gogo2.dmp"), "--json", str(out)])
    assert code == 0, err
    assert "surface model (SOAPFILM, a dump), 388 facets" in text
    assert "Newton on the file's mesh (no refinement)" in text
    assert "Surface Evolver's energy of the file's mesh" in text
    rec = json.loads(out.read_text())
    assert rec["model"] == "surface" and rec["mode"] == "newton" and rec["success"]
    assert rec["facets"] == 388 and rec["refinements"] == 0 and rec["energy_error"] is None
    assert rec["energy"] < rec["dump_total_energy"] - 6.0e-4
    assert rec["bodies"][0]["volume"] == pytest.approx(1.0, rel=1e-10, abs=0)
    assert rec["parameters"]["angle"] == 45


def test_cube_coarse_to_fine_brackets_the_sphere_with_its_error_bars(tmp_path):
    # the default for a datafile: 2 refinements, 24 -> 96 -> 384 facets, with Richardson
    # estimates of the finest mesh's error; measured: energy error 1.62e-2 estimated 2.08e-2,
    # pressure error 1.08e-2 estimated 1.38e-2: each estimate bounds the error by at most 2x
    out = tmp_path / "c.json"
    code, text, err = run_cli(["run", str(SOAP / "cube.fe"), "--json", str(out)])
    assert code == 0, err
    rec = json.loads(out.read_text())
    assert rec["mode"] == "estimate" and [lv["facets"] for lv in rec["levels"]] == [24, 96, 384]
    e_err = abs(rec["energy"] - SPHERE_AREA)
    assert e_err <= rec["energy_error"] <= 2 * e_err
    b = rec["bodies"][0]
    p_err = abs(b["pressure"] - SPHERE_PRESSURE)
    assert p_err <= b["pressure_error"] <= 2 * p_err
    assert rec["min_reduced_eigenvalue"] > 0 and not rec["warnings"]
    assert "energy" in text and "±" in text and "body1" in text


def test_mound_coarse_to_fine_brackets_the_hemisphere():
    # 90 degrees, no gravity: a hemisphere of volume 1; measured: energy error 1.00e-2
    # estimated 1.4e-2, pressure error 6.7e-3 estimated 8.9e-3
    m = load_datafile(SOAP / "mound.fe")
    run = run_surface_file(m)
    assert run.mode == "estimate" and run.success and len(run.solution.levels) == 3
    est = run.estimate
    e_err = abs(est.value("energy") - HEMI_ENERGY)
    assert e_err <= est.finest_error("energy") <= 2 * e_err
    p_err = abs(est.value("pressure_body1") - HEMI_PRESSURE)
    assert p_err <= est.finest_error("pressure_body1") <= 2 * p_err


@pytest.mark.parametrize("angle", [75, pytest.param(45, marks=pytest.mark.slow)])
def test_mound_away_from_90_degrees_brackets_the_exact_cap_with_its_error_bars(angle, tmp_path):
    # mound.fe's own start away from 90 degrees: the second refinement (324 facets) stalled
    # (at 75: a free vertex ran onto the contact line, smallest facet angle 4e-13 degrees);
    # the driver now solves a failing refined level again from its start mesh equiangulated
    # (16 flips). Measured against the spherical cap of volume 1: at 75 degrees energy error
    # 7.53e-3 estimated 1.21e-2, pressure error 5.02e-3 estimated 8.06e-3; at 45 degrees
    # 4.39e-3 estimated 7.39e-3, 2.92e-3 estimated 4.93e-3 (each bar 1.6-1.7 times its error).
    # Under --perturb=1e-13 seeds 1 and 3 the 75 degree level of 84 facets fails too and is
    # retried (4 flips): the levels are then not nested and the bar is the finest change,
    # 2.54e-2 for an energy error of 6.89e-3 (3.7 times; pressure the same ratio)
    cap = cap_3d_exact(1.0, math.radians(angle))
    out = tmp_path / "m.json"
    code, text, err = run_cli(["run", str(SOAP / "mound.fe"), "--set", f"angle={angle}",
                               "--json", str(out)])
    assert code == 0, err
    rec = json.loads(out.read_text())
    assert rec["mode"] == "estimate" and [lv["facets"] for lv in rec["levels"]] == [24, 84, 324]
    assert rec["levels"][-1]["flipped_start"] > 0
    e_err = abs(rec["energy"] - cap.energy)
    assert e_err <= rec["energy_error"] <= 4 * e_err
    b = rec["bodies"][0]
    p_err = abs(b["pressure"] - cap.pressure)
    assert p_err <= b["pressure_error"] <= 4 * p_err
    assert rec["min_reduced_eigenvalue"] > 0 and not rec["warnings"]


def test_a_failing_refined_level_is_rescued_as_the_driver_rescues_one():
    # the accuracy loop's finer levels go through surface_driver.rescue_refined_level, the
    # driver's own rescue: mound.fe at 75 degrees, the 84-facet equilibrium refined 1->4 (324
    # facets) stalls as a free vertex runs onto the contact line; from the start mesh
    # equiangulated (16 flips) it converges. Measured against the spherical cap of volume 1:
    # energy error 3.65e-2 at 84 facets, 7.53e-3 at 324 (ratio 4.85: order 2.3 in h). Under
    # --perturb=1e-13 seeds 1 and 3 the 84-facet level flips 4 edges first and the 324-facet
    # start 8: errors 3.23e-2 and 6.89e-3, ratio 4.69
    from lisfem.solver import surface_driver
    from lisfem.solver.options import SolverOptions
    m = load_datafile(SOAP / "mound.fe", {"angle": 75})
    coarse = surface_driver.minimize(m.surface, refinements=1)
    assert coarse.success and [lv["facets"] for lv in coarse.levels] == [24, 84]
    sol = surface_driver.rescue_refined_level(
        surface_driver.refine_level(coarse.scene), pressures=dict(coarse.pressures),
        options=SolverOptions().replace(check_stability=False))
    rec = sol.levels[0]
    assert sol.success and rec["rescued"] and rec["flipped_start"] > 0, sol.message
    assert rec["facets"] == 324 and rec["min_angle"] > 20
    cap = cap_3d_exact(1.0, math.radians(75))
    ratio = (coarse.energy - cap.energy) / (sol.energy - cap.energy)
    assert 4.5 < ratio < 5.2
    assert 0 < sol.pressures["body1"] - cap.pressure < sol.energy - cap.energy


#: mound.fe's own start at --accuracy 1e-4: at most angles a level from the cube collapses a
#: facet even after the rescue (84 to 5,136 facets, docs/surface-model.md), and the levels start
#: again from the file's mesh with its contact edges halved (mound.fe's re); which path a run
#: takes turns on a facet collapsing or not (a version of session 16's flat stars' hold that
#: held a drop's flat top made the cube's own levels converge at 70 degrees: 24 to 5,124
#: facets, bar 3.97 times the error), so it is not asserted: either must meet the target
#: within its bar. Measured: the
#: energy's bar over its true error 4.00, 4.21, 4.57 at 30, 45, 60 degrees (three levels) and
#: 2.89, 2.96 at 80, 90 (four levels: the bar at the extrapolants' own order, 4.99 before it at 90,
#: accuracy.surface_levels.extrapolant_order_bar); the pressure's the same
MOUND_ACCURACY_BAR_RATIO = 5.5


@pytest.mark.slow
@pytest.mark.parametrize("angle", [30, 40, 50, 60, 70, 80, 90])
def test_mound_fe_from_its_own_start_meets_1e_4_at_every_angle(angle, tmp_path):
    cap = cap_3d_exact(1.0, math.radians(angle))
    out = tmp_path / "m.json"
    code, text, err = run_cli(["run", str(SOAP / "mound.fe"), "--set", f"angle={angle}",
                               "--accuracy", "1e-4", "--json", str(out)])
    assert code == 0, err
    rec = json.loads(out.read_text())
    assert rec["accuracy"]["met"] and rec["success"]
    halved = any("edges on constraints halved" in n for n in rec["notes"])
    # the restart from the contact edges halved starts at 28 facets, the cube's own at 24
    assert [lv["facets"] for lv in rec["levels"]][0] == (28 if halved else 24)
    e_err = abs(rec["energy"] - cap.energy)
    assert e_err <= rec["energy_error"] <= MOUND_ACCURACY_BAR_RATIO * e_err
    assert rec["energy_error"] <= 1e-4 * cap.energy
    b = rec["bodies"][0]
    p_err = abs(b["pressure"] - cap.pressure)
    assert p_err <= b["pressure_error"] <= MOUND_ACCURACY_BAR_RATIO * p_err
    assert rec["min_reduced_eigenvalue"] > 0 and not rec["warnings"]


@pytest.mark.slow
def test_mound_fe_at_60_degrees_converges_and_its_bars_hold_the_cap(tmp_path):
    # 60 degrees, no target. Before session 16 the file's 24 facets gave no minimum (a facet
    # collapsing), the levels from them refined once collapsed a facet at 324, and the levels
    # restarted from the contact edges halved (28, 100, 388 facets): energy error 3.87e-3
    # estimated 4.90e-3, pressure error 2.58e-3 estimated 3.27e-3 (each 1.27 times). Since
    # session 16 the cube's own levels converge (24, 84, 324 facets, each a true minimum; no
    # note): energy error 6.02e-3
    # estimated 9.97e-3, pressure error 4.02e-3 estimated 6.65e-3 (each 1.66 times). Which path
    # a run takes turns on a facet collapsing or not, so it is not asserted; either path's
    # bars must hold the exact cap.
    cap = cap_3d_exact(1.0, math.radians(60))
    out = tmp_path / "m.json"
    code, text, err = run_cli(["run", str(SOAP / "mound.fe"), "--set", "angle=60",
                               "--json", str(out)])
    assert code == 0, err
    rec = json.loads(out.read_text())
    halved = any("edges on constraints halved" in n for n in rec["notes"])
    assert [lv["facets"] for lv in rec["levels"]] == ([28, 100, 388] if halved
                                                      else [24, 84, 324])
    e_err = abs(rec["energy"] - cap.energy)
    assert e_err <= rec["energy_error"] <= 2.0 * e_err
    b = rec["bodies"][0]
    p_err = abs(b["pressure"] - cap.pressure)
    assert p_err <= b["pressure_error"] <= 2.0 * p_err


def test_a_solve_that_does_not_converge_exits_3(monkeypatch):
    from lisfem.solver import surface_driver
    monkeypatch.setattr(surface_driver, "newton",
                        functools.partial(surface_driver.newton, max_iter=1))
    code, text, err = run_cli(["run", str(SOAP / "mound_gogo.dmp")])
    assert code == 3 and "not converged" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("argv, words", [
    (["--commands", "g 2; l 0.1"], "'l' (refine long edges) is not supported on a surface"),
    (["--resolution", "8"], "--resolution (edges per curve) applies to string-model files"),
    (["--element", "arc"], "a SOAPFILM file has flat triangular facets"),
    (["--vtk", "x.vtu"], "--vtk is not available for SOAPFILM"),
])
def test_what_a_surface_run_does_not_take_is_refused_with_the_file(argv, words, tmp_path,
                                                                    monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(["run", str(SOAP / "cube.fe"), *argv])
    assert code in (1, 2) and words in err and "cube.fe" in err and "Traceback" not in err


def test_refine_is_refused_on_a_string_model_file():
    code, _, err = run_cli(["run", str(ROOT / "tests" / "fe_files" / "bubble.fe"),
                            "--refine", "1"])
    assert code == 1 and "--refine applies to SOAPFILM" in err


def test_a_read_section_command_that_changes_the_problem_is_refused(tmp_path):
    text = (SOAP / "mound.fe").read_text().replace("read\n", "read\nangle := 45\n", 1)
    path = tmp_path / "mound45.fe"
    path.write_text(text)
    with pytest.raises(FeError) as info:
        run_surface_file(load_datafile(path))
    assert "the READ section's command" in info.value.message
    assert info.value.line == text.splitlines().index("angle := 45") + 1


def test_a_dumps_display_toggles_are_accepted_and_noted():
    m = load_datafile(SOAP / "cube_gogo.dmp")
    from lisfem.evolver.solve_surface import prepare_surface
    surface, notes = prepare_surface(m)
    assert surface.gravity == 0 and surface.n_facets == m.surface.n_facets
    assert any("gravity off" in n for n in notes) and any("autorecalc" in n for n in notes)


# --- command scripts on a surface (lisfem/evolver/surface_engine.py) ----------------------------

@pytest.mark.slow
@pytest.mark.parametrize("script, dump", [("gogo", "mound_gogo.dmp"),
                                          ("gogo2", "mound_gogo2.dmp"),
                                          ("gogo3", "mound_gogo3.dmp")])
def test_mounds_scripts_end_at_the_minimum_of_surface_evolvers_own_mesh(script, dump, tmp_path):
    # mound.fe's gogo (re; g 5; r; g 5; r; g 5; hessian; hessian) and gogo2 (angle := 45, V
    # between the steps) make Surface Evolver's mesh (388 facets, 214 vertices, 600 edges);
    # lisfem's final state is the discrete minimum of that mesh: Newton on Surface Evolver's
    # dump of the same script gives the same energy (measured: 1e-16 relative; the tolerance
    # is the solver's noise floor, 1e-10 relative: each solve stops at its own residual),
    # below Surface Evolver's own; gogo3 (``G 5``: the gravity constant set by the script)
    # likewise (measured 5.0786409, 3.7e-3 below)
    out = tmp_path / "s.json"
    code, text, err = run_cli(["run", str(SOAP / "mound.fe"), "--commands", script,
                               "--json", str(out)])
    assert code == 0, err
    rec = json.loads(out.read_text())
    assert rec["mode"] == "commands" and rec["success"] and rec["verdict"] is None
    assert (rec["facets"], rec["vertices"], rec["edges"]) == (388, 214, 600)
    m = load_datafile(SOAP / dump)
    on_dump = run_surface_file(m).solution.energy
    assert rec["energy"] == pytest.approx(on_dump, rel=1e-10, abs=0)
    assert rec["energy"] < m.dump["total_energy"]
    assert rec["bodies"][0]["volume"] == pytest.approx(1.0, rel=1e-10, abs=0)
    assert rec["parameters"]["angle"] == 90          # the file's value; the script set 45


def test_cubes_gogo_ends_below_surface_evolvers_energy():
    # cube.fe's gogo (g 5; r; g 5; hessian; r; g 5; hessian): 384 facets; Surface Evolver's
    # state after it (cube_gogo.dmp) has 4.85445981; lisfem's is the discrete minimum of its
    # mesh (measured 4.8521523, 2.3e-3 below), a true minimum (reduced Hessian positive)
    m = load_datafile(SOAP / "cube.fe")
    run = run_surface_file(m, commands="gogo")
    assert run.success and run.final.n_facets == 384
    se = load_datafile(SOAP / "cube_gogo.dmp").dump["total_energy"]
    assert SI.energy(run.final) < se - 2.0e-3
    assert run.solution.min_reduced_eigenvalue > 0
    assert SI.energy(run.final) == pytest.approx(run.solution.energy, rel=1e-12, abs=0)


def test_a_script_that_changes_the_mesh_after_its_last_solve_exits_3():
    code, text, err = run_cli(["run", str(SOAP / "cube.fe"), "--commands", "g 20; r"])
    assert code == 3
    assert "the state changed (r) after the last solve (g 20)" in err
    assert "not an equilibrium" in text


def test_the_mesh_commands_run_on_a_surface_and_a_final_solve_converges():
    # u, t, w, V, refine edges where on_constraint: each changes the mesh (t and w with bounds
    # that collapse some edges of the refined mound), the final g converges on the new mesh
    m = load_datafile(SOAP / "mound.fe")
    run = run_surface_file(m, commands="re; g 10; r; g 10; u; t 0.05; w 0.002; V; g 20")
    assert run.success, run.verdict
    assert run.final.n_facets < 4 * 84
    assert SI.energy(run.final) == pytest.approx(run.solution.energy, rel=1e-12, abs=0)


def test_an_accuracy_target_reports_the_extrapolated_sphere_with_its_error(tmp_path):
    # --accuracy 3e-3 on cube.fe: met by the three levels' Richardson extrapolation; measured:
    # energy 4.83555 (error 4.2e-4, estimated 1.6e-3), pressure 3.22370 (error 2.8e-4,
    # estimated 1.05e-3): each estimate bounds its error within 5x
    out = tmp_path / "a.json"
    code, text, err = run_cli(["run", str(SOAP / "cube.fe"), "--accuracy", "3e-3",
                               "--json", str(out)])
    assert code == 0, err
    rec = json.loads(out.read_text())
    assert rec["accuracy"]["met"] and rec["accuracy"]["target"] == 3e-3
    e_err = abs(rec["energy"] - SPHERE_AREA)
    assert e_err <= rec["energy_error"] <= 5 * e_err
    assert rec["energy_error"] <= 3e-3 * rec["energy"]
    b = rec["bodies"][0]
    p_err = abs(b["pressure"] - SPHERE_PRESSURE)
    assert p_err <= b["pressure_error"] <= 5 * p_err
    assert rec["mesh_energy"] > rec["energy"]          # the finest mesh lies above


@pytest.mark.parametrize("extra", [[], ["--commands", "g 4"]])
def test_a_vertex_coordinate_whose_products_overflow_exits_3_at_once(tmp_path, extra):
    """datafiles/corner_drop.fe with one coordinate 1e308 (a mutant the run fuzz drew): finite,
    but its products overflow, and LAPACK's least squares on the resulting inf/NaN rows did
    not return (the fuzz test hung there). The solve now refuses such a start at once
    (tangential.MAX_COORDINATE): exit 3, the message naming the coordinate."""
    text = (ROOT / "datafiles" / "corner_drop.fe").read_text()
    old = "3   1.0  1.0 0.0  constraint 1"
    assert old in text
    bad = tmp_path / "huge.fe"
    bad.write_text(text.replace(old, "3   1.0  1e308 0.0  constraint 1"))
    res = run_cli(["run", str(bad), "-q", *extra])
    assert res.code == 3, res
    assert "above 1e+100 in magnitude (largest 1e+308)" in res.err, res.err
