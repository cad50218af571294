"""One-sided constraints (walls), admissibility, parameter continuation, robust starts."""

import math
import os

import numpy as np
import pytest

import lisfem
from lisfem.exact import reference
from lisfem.lis import reference as lis_reference
from lisfem.solver.admissibility import admissibility
from lisfem.cli import main
from lisfem.solver.continuation import scene_path
from lisfem.evolver import load_fe
from lisfem.evolver.solve_file import run_file
from lisfem.mesh import crossing_pairs, refine, resample
from lisfem.model.scene import Scene, axis_x0, substrate_y0
from lisfem.model.builtin_terms import Body, LevelSet

from helpers import UNREACHABLE_VOLUME_FE

HERE = os.path.dirname(__file__)
DATA = os.path.join(HERE, "..", "datafiles")
FE = os.path.join(HERE, "fe_files")


def heavy_half_drop(n=32, centre=0.6, wall=True):
    """Half of a heavy 2D drop (area pi) above a floor y >= 0, mirror line x = 0; the start is a
    semicircle of radius 1 centred at height ``centre`` (below 1: it starts through the floor)."""
    t = np.linspace(np.pi / 2, -np.pi / 2, n + 1)
    V = np.column_stack([np.cos(t), centre + np.sin(t)])
    V[0, 0] = V[-1, 0] = 0.0
    E = np.column_stack([np.arange(n), np.arange(1, n + 1)])
    floor = LevelSet("floor", substrate_y0, side=1)
    vc = [(1,) if wall else ()] * (n + 1)
    vc[0] = (0, 1) if wall else (0,)
    vc[-1] = (0, 1) if wall else (0,)
    return Scene(model="string", vertices=V, edges=E, tensions=np.ones(n), fixed=np.zeros(n + 1, bool),
                 vertex_constraints=tuple(vc),
                 constraints=(LevelSet("mirror", axis_x0), floor),
                 bodies=(Body("drop", tuple(range(n)), (-1,) * n, np.pi / 2, density=1.0),),
                 gravity=4.0)


# --- walls in the solver ---------------------------------------------------------------------

def test_levelset_side_is_checked():
    with pytest.raises(ValueError, match="side"):
        LevelSet("bad", substrate_y0, side=2)
    assert LevelSet("w", substrate_y0, side=-1).one_sided


def test_heavy_drop_rests_on_the_floor_with_the_weight_in_the_contact_forces():
    # the start dips through the floor; gravity presses the drop onto it. Independent check:
    # the wall's contact forces carry the whole weight, sum(mu) = g rho A (vertical balance of
    # the half drop: the mirror line carries no vertical force)
    s = heavy_half_drop()
    sol = lisfem.minimize(s, refine_levels=False)
    assert sol.success, sol.message
    V = sol.x
    assert V[:, 1].min() >= -1e-12
    assert len(sol.contacts) >= 3
    forces = np.array([c["force"] for c in sol.contacts])
    assert np.all(forces >= 0)
    weight = s.gravity * 1.0 * (np.pi / 2)
    assert forces.sum() == pytest.approx(weight, rel=1e-9)
    # the bottom vertex on the mirror line is held by the floor too (the two rows are independent)
    assert any(c["vertex"] == s.n_vertices - 1 for c in sol.contacts)
    assert not admissibility(sol.scene)


def test_without_the_wall_the_same_start_sinks_through():
    # control: the same scene without the wall has no floor (its minimum is far below y = 0),
    # so the wall, not luck, keeps the walled drop above it
    sol = lisfem.newton(heavy_half_drop(wall=False), max_iter=3, check_stability=False)
    assert sol.x[:, 1].min() < -0.3


def test_a_vertex_pulling_away_is_released():
    # a light drop started through the floor: every vertex below it is put on the floor and
    # held there at first; at the minimum only the few at the bottom still press on it
    s = heavy_half_drop(centre=0.3)
    s = Scene(**{**{k: getattr(s, k) for k in ("model", "vertices", "edges", "tensions", "fixed",
                                                "vertex_constraints", "constraints", "bodies")},
                 "gravity": 0.5})
    sol = lisfem.minimize(s, refine_levels=False)
    assert sol.success, sol.message
    held_at_start = sol.history[0]["active_walls"]
    assert held_at_start >= 8
    assert 1 <= len(sol.contacts) < held_at_start
    assert sum(c["force"] for c in sol.contacts) == pytest.approx(0.5 * np.pi / 2, rel=1e-9)


def test_admissibility_names_crossings_and_walls():
    V = np.array([[0, 0], [1, 1], [1, 0], [0, 1]], float)
    E = np.array([[0, 1], [2, 3]])
    s = Scene(model="string", vertices=V, edges=E, tensions=np.ones(2), fixed=np.zeros(4, bool),
              vertex_constraints=((), (), (), ()), interface_names=("a",))
    msg = admissibility(s)
    assert len(msg) == 1 and "edge 0 (a) crosses edge 1 (a)" in msg[0]
    w = Scene(model="string", vertices=[[0, 0.5], [1, -0.25]], edges=[[0, 1]], tensions=[1.0],
              fixed=[False, False], vertex_constraints=((0,), (0,)),
              constraints=(LevelSet("floor", substrate_y0, side=1),))
    msg = admissibility(w)
    assert len(msg) == 1 and "vertex 1" in msg[0] and "'floor'" in msg[0] and "-0.25" in msg[0]


def test_a_stationary_state_through_a_wall_is_a_failure_not_converged():
    # the contact point is held on y = -0.05 by its own constraint while it also declares the
    # wall y >= 0: the solver cannot move it, the stationary state is inadmissible
    s = lisfem.sessile_drop(theta_young=math.radians(90), resolution=8)
    low = LevelSet("low substrate", lambda x, y: y + 0.05)
    vc = list(s.vertex_constraints)
    vc[-1] = (3, 2)
    bad = Scene(**{**{k: getattr(s, k) for k in ("model", "edges", "tensions", "fixed", "bodies",
                                                 "point_terms", "interface_names", "landmarks")},
                   "vertices": s.vertices, "vertex_constraints": tuple(vc),
                   "constraints": s.constraints + (low,)})
    sol = lisfem.minimize(bad, retry=False)
    assert not sol.success
    assert sol.status == lisfem.solver.INADMISSIBLE
    assert "through wall 'substrate wall y>=0'" in sol.message


# --- the reader -------------------------------------------------------------------------------

def test_reader_one_sided_constraints(tmp_path):
    f = tmp_path / "w.fe"
    f.write_text("STRING\nconstraint 1 nonnegative\nformula: y = 0\n"
                 "constraint 2 global nonpositive\nformula: x - 5\n"
                 "vertices\n1 0 1 constraint 1\n2 1 -0.5 constraint 1\n3 2 1\n"
                 "edges\n1 1 2\n2 2 3\n")
    m = load_fe(str(f))
    c1, c2 = m.scene.constraints
    assert (c1.side, c2.side) == (1, -1)
    # a vertex through a wall is projected onto it at load (Surface Evolver does the same)
    assert m.scene.vertices[1].tolist() == [1.0, 0.0]
    assert m.scene.vertices[0].tolist() == [0.0, 1.0]
    # GLOBAL: every vertex and every edge carries it, so refining keeps it
    assert all(1 in cs for cs in m.scene.vertex_constraints)
    assert all(1 in cs for cs in m.scene.edge_constraints)


def test_new_vertices_inherit_the_chain_walls():
    s = lisfem.lis_droplet(theta_o=math.radians(40), theta_w=math.radians(160),
                           theta_g=math.radians(160), theta_ow_cb=math.radians(15),
                           theta_og_cb=math.radians(15), droplet_volume=1.0, oil_volume=0.002,
                           resolution=8)
    wall = [k for k, c in enumerate(s.constraints) if c.one_sided]
    assert len(wall) == 1
    for out in (refine(s), resample(s, [3, 3, 3])):
        eq = [cs for cs in out.vertex_constraints if not set(cs) - set(wall)]
        assert len(eq) == out.n_vertices - 3        # all but the axis and the two contacts
        assert all(wall[0] in cs for cs in eq)


# --- parameter continuation ------------------------------------------------------------------

def test_scene_path_blends_data_and_keeps_the_ends():
    a = lisfem.sessile_drop(theta_young=math.radians(60), volume=1.0, resolution=8)
    b = lisfem.sessile_drop(theta_young=math.radians(120), volume=0.01, resolution=8)
    path = scene_path(a, b)
    assert path(1.0) is b
    mid = path(0.5)
    assert mid.bodies[0].target == pytest.approx(math.sqrt(a.bodies[0].target * b.bodies[0].target))
    w = sum(p.weights[0] for p in mid.point_terms)
    assert w == pytest.approx(0.5 * (a.point_terms[0].weights[0] + b.point_terms[0].weights[0]))
    with pytest.raises(ValueError, match="meshes differ"):
        scene_path(a, lisfem.sessile_drop(resolution=16))


def test_minimize_from_a_start_walks_to_the_requested_data():
    # the guess fits 60 deg and area 1; asked: 150 deg and area 0.05
    a = lisfem.sessile_drop(theta_young=math.radians(60), volume=1.0, resolution=64)
    b = lisfem.sessile_drop(theta_young=math.radians(150), volume=0.05, resolution=64)
    sol = lisfem.minimize(b.with_vertices(a.vertices), start=a)
    assert sol.success, sol.message
    assert sol.attempts[0]["continuation"]["t"] == 1.0
    exact = reference.cap_2d_exact(0.05, math.radians(150))
    assert sol.pressures["drop"] == pytest.approx(exact.pressure, rel=3e-4)


# --- the issue's cases from the bundled datafiles ---------------------------------------------

def _lis_2d_set(theta_w, theta_g, ratio, theta_o=40.0, cb=(15.0, 15.0)):
    a = dict(theta_o=theta_o, theta_w=theta_w, theta_g=theta_g, theta_ow_cb=cb[0],
             theta_og_cb=cb[1])
    r = {k: math.radians(v) for k, v in a.items()}
    return a, r, lis_reference.lis_2d_from_ratio(ratio, **r).oil_area


def test_issue_case_that_went_through_the_substrate():
    # reported converged at 60.34 deg with the oil-gas interface under the substrate
    sets = dict(theta_w=170, theta_g=150, oil_volume=1e-5)
    _, eng = run_file(os.path.join(DATA, "lis_droplet_2d.fe"), sets, out=open(os.devnull, "w"))
    sol = eng.solution
    assert sol.success
    assert sol.x[:, 1].min() >= -1e-12 and len(crossing_pairs(sol.x, sol.scene.edges)) == 0
    exact = lis_reference.lis_2d_exact(math.radians(40), math.radians(170), math.radians(150),
                                       math.radians(15), math.radians(15), 1.0, 1e-5)
    got = lisfem.measure_lis(sol).theta_app
    assert math.degrees(abs(got - exact.theta_app)) < 3e-3     # 1.4e-3 deg at 128 edges


def _dipped_datafile(tmp_path, parameters=None):
    """The bundled 2D datafile with its oil-gas vertices moved below the substrate (a crude
    polygon through the wall) and, optionally, its PARAMETER values replaced."""
    text = open(os.path.join(DATA, "lis_droplet_2d.fe")).read()
    lines = text.split("\n")
    for vid, y in (("10", "-0.03"), ("11", "-0.05"), ("12", "-0.03")):
        i = next(k for k, ln in enumerate(lines) if ln.split()[:1] == [vid] and "." in ln)
        parts = lines[i].split()
        parts[2] = y
        lines[i] = "  " + " ".join(parts)
    for k, v in (parameters or {}).items():
        i = next(j for j, ln in enumerate(lines) if ln.startswith(f"PARAMETER {k} ="))
        lines[i] = f"PARAMETER {k} = {v!r}"
    f = tmp_path / "pocket.fe"
    f.write_text("\n".join(lines))
    return str(f)


@pytest.mark.parametrize("route", ["set", "file"])
def test_pocket_start_converges_to_the_physical_state(tmp_path, route):
    # theta_w = 170, ratio 1: Surface Evolver settles in a "pocket" with oil under the
    # substrate. Start from a crude polygon whose oil-gas vertices dip below y = 0, with the
    # parameters given by --set (the guess fits the file's values: continuation) or written
    # into the file (the guess fits nothing: relaxed at its own volumes, then walked)
    a, r, oil = _lis_2d_set(170.0, 150.0, 1.0)
    new = dict(a, oil_volume=oil)
    if route == "set":
        _, eng = run_file(_dipped_datafile(tmp_path), new, out=open(os.devnull, "w"))
    else:
        _, eng = run_file(_dipped_datafile(tmp_path, new), out=open(os.devnull, "w"))
    sol = eng.solution
    assert sol.success, sol.message
    assert sol.x[:, 1].min() >= -1e-12
    ratio = -sol.pressures["droplet"] / sol.pressures["oil"]
    assert ratio == pytest.approx(1.0, abs=2e-4)           # 7.1e-5 off at 128 edges
    exact = lis_reference.lis_2d_exact(**r, droplet_area=1.0, oil_area=oil)
    assert math.degrees(abs(lisfem.measure_lis(sol).theta_app - exact.theta_app)) < 4e-3


def test_slidestr_on_its_own_mesh_matches_g():
    # Surface Evolver's own example (3 edges, gravity, a curved wall) on its own mesh. The
    # default solve keeps each chain's edges equal; with gravity that is a different
    # discretisation from the free-coordinate minimum g 20 reaches (SE's hessian_normal off):
    # never below it, and on 3 edges 3.7e-4 above it
    path = os.path.join(FE, "slidestr.fe")
    _, eng = run_file(path, resolution=3, out=open(os.devnull, "w"))
    _, ref = run_file(path, commands="g 20", out=open(os.devnull, "w"))
    assert eng.solution.success, eng.solution.message
    assert ref.solution.success
    assert eng.solution.volumes["body1"] == pytest.approx(0.7, rel=1e-12)
    rel = eng.solution.energy / ref.solution.energy - 1
    assert 0 <= rel < 1e-3


def test_slidestr_converges_with_the_defaults():
    # `lisfem run slidestr.fe` as a user types it: no resolution in the file, so the default
    # accuracy target; the fixed display edges are never refined. Checked against independent
    # direct solves at 256 and 512 edges on the drop, extrapolated (second order: their
    # differences fall 4.0x per doubling; the extrapolant's own error is O(N^-4), ~1e-9): the
    # reported energy and pressure lie within their estimated errors of it
    path = os.path.join(FE, "slidestr.fe")
    _, eng = run_file(path, out=open(os.devnull, "w"))
    sol, est = eng.solution, eng.estimate
    assert sol.success, sol.message
    assert est.target_met
    assert chain_edges_fixed_untouched(sol.scene)
    from lisfem.evolver.solve_file import prepare_scene
    a, b = (lisfem.minimize(prepare_scene(path, resolution=n)) for n in (256, 512))
    assert a.success and b.success
    for name, va, vb in (("energy", a.energy, b.energy),
                         ("pressure_body1", a.pressures["body1"], b.pressures["body1"])):
        ref = vb + (vb - va) / 3
        assert abs(est.best(name) - ref) <= est.error(name) + 1e-9 * abs(ref), name


def chain_edges_fixed_untouched(scene):
    """The fixed display edges of slidestr.fe are still two single edges."""
    fixed = np.flatnonzero(scene.edge_fixed)
    return len(fixed) == 2


def test_quiet_failure_prints_its_reason(tmp_path, capsys):
    # a datafile whose body cannot hold its volume (nothing can move; helpers): the solve
    # fails, -q still says why. (With free edges the refined curve can balloon to hold the
    # volume; whether Newton gets there in 50 steps depends on round-off: it did under
    # LISFEM_PERTURB seed 1, so such a test is not a failure on every machine.)
    f = tmp_path / "bad.fe"
    f.write_text(UNREACHABLE_VOLUME_FE)
    code = main(["run", str(f), "-q", "--resolution", "2"])
    err = capsys.readouterr().err
    assert code == 3
    assert "the solve failed" in err and "bad.fe" in err


def test_datafile_sweep_of_an_angle_walks_it_from_the_previous_equilibrium():
    from lisfem.cli import prepare_scene
    path = os.path.join(DATA, "lis_droplet_2d.fe")
    values = [15.0, 50.0, 85.0]
    res = lisfem.sweep(lambda **kw: prepare_scene(path, kw), "theta_og_cb", values)
    assert [r["start"] for r in res.rows] == ["builder"] + ["parameter continuation"] * 2
    for row, v in zip(res.rows, values):
        assert row["success"]
        r = {k: math.radians(x) for k, x in dict(theta_o=40, theta_w=160, theta_g=160,
                                                  theta_ow_cb=15, theta_og_cb=v).items()}
        exact = lis_reference.lis_2d_exact(**r, droplet_area=1.0, oil_area=0.002).theta_app
        # 128 edges per interface: 8.5e-7, 2.9e-4 and 1.2e-3 deg (the discretisation error)
        assert math.degrees(abs(row["theta_app"] - exact)) < 4e-3


# --- the saddle check describes the reported level --------------------------------------------

def test_stability_is_checked_on_the_reported_level():
    s = lisfem.lis_droplet(theta_o=math.radians(40), theta_w=math.radians(160),
                           theta_g=math.radians(160), theta_ow_cb=math.radians(15),
                           theta_og_cb=math.radians(15), droplet_volume=1.0, oil_volume=0.002,
                           resolution=128)
    sol = lisfem.minimize(s)
    again = lisfem.newton(sol.scene, pressures=dict(sol.pressures))
    assert again.nit <= 1
    assert sol.min_reduced_eigenvalue == pytest.approx(again.min_reduced_eigenvalue, rel=1e-9)


def test_lanczos_check_agrees_with_the_dense_one():
    from lisfem.solver import iteration, stability
    s = lisfem.lis_droplet(theta_o=math.radians(40), theta_w=math.radians(160),
                           theta_g=math.radians(160), theta_ow_cb=math.radians(15),
                           theta_og_cb=math.radians(15), droplet_volume=1.0, oil_volume=0.002,
                           resolution=64)
    sol = lisfem.minimize(s, check_stability=False)
    prob = lisfem.assembly.problem.Problem(sol.scene)
    out = iteration.run(prob, sol.x, np.array([sol.pressures[b] for b in prob.body_names]), None,
                        tol=1e-10, vol_rtol=1e-12, max_iter=5, level=0, history=[])
    lin = out.lin
    dense = stability.reduced_min_eigenvalue(lin, dense_limit=10 ** 6)
    lanczos = stability.reduced_min_eigenvalue(lin, dense_limit=0)
    assert dense > 0
    assert lanczos == pytest.approx(dense, rel=1e-9)


def test_lanczos_check_reports_a_saddle():
    # a sessile drop with every energy term's sign flipped: the same shape is stationary (a
    # maximum) at the opposite pressure; 514 unknowns, so the Lanczos path checks it
    from dataclasses import replace
    from lisfem.solver import SaddleWarning
    base = lisfem.minimize(lisfem.sessile_drop(theta_young=math.radians(70), resolution=256))
    sc = base.scene
    flipped = replace(sc, tensions=-np.asarray(sc.tensions),
                      point_terms=tuple(replace(p, weights=tuple(-w for w in p.weights))
                                        for p in sc.point_terms))
    with pytest.warns(SaddleWarning):
        sol = lisfem.newton(flipped, pressures={"drop": -base.pressures["drop"]})
    assert sol.success and 2 * sol.scene.n_vertices > 400
    assert sol.min_reduced_eigenvalue < 0
    assert base.min_reduced_eigenvalue > 0


def test_check_stability_post_processes_a_solution():
    s = lisfem.sessile_drop(theta_young=math.radians(70), resolution=64)
    sol = lisfem.minimize(s)
    min_eig, saddle = lisfem.check_stability(sol)
    assert saddle is None
    assert min_eig == pytest.approx(sol.min_reduced_eigenvalue, rel=1e-8)


def test_a_wall_never_holds_a_vertex_that_pulls_away_at_convergence():
    # the cap on releases (against cycling) applies during the iterations only
    from lisfem.solver.walls import WallActiveSet
    s = heavy_half_drop()
    prob = lisfem.assembly.problem.Problem(s)
    w = WallActiveSet(prob, 1.0, np.asarray(s.vertices))
    i = int(np.flatnonzero(w.movable)[0])
    for _ in range(3):
        w.active[i] = True
        assert w.release(np.array([-1.0]), 1e-9)
    w.active[i] = True
    assert not w.release(np.array([-1.0]), 1e-9)              # capped: stays held
    assert w.release(np.array([-1.0]), 1e-9, limit=None)      # the convergence test: released
    assert not w.active[i]
