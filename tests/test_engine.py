"""The engine that runs Surface Evolver commands on lisfem, against real Surface Evolver 2.70 runs.

Reference numbers: tests/fe_files/recorded_se.json (SE's defaults), plus the runs quoted below
(``evolver FILE`` with the commands shown, Surface Evolver 2.70a, Debian evolver-nox).

Why two SE references: SE's ``hessian`` moves vertices only along the curve normal by default
(``hessian_normal`` on), so the tangential vertex positions it ends with are left over from
its ``g``/``V`` history and are not the discrete minimum; lisfem's Newton moves every
coordinate. With ``hessian_normal off`` SE converges to the true discrete minimum, which lisfem
must match to rounding (same mesh, same discrete problem). Against SE's default runs lisfem
must give a lower (or equal) energy, close to SE's.
"""

import io
import json
import os

import numpy as np
import pytest

import lisfem
from lisfem.evolver.engine import Engine
from lisfem.mesh import average_vertices, delete_short, split_edges
from lisfem.evolver import execute, load_fe
from lisfem.model import integrals as femeasure

from helpers import load_script

HERE = os.path.dirname(__file__)
FE = os.path.join(HERE, "fe_files")
RECORDED = json.load(open(os.path.join(FE, "recorded_se.json")))["files"]

# recorded by tests/fe_files/record_se.py: 'gogo; hessian_normal off; hessian x5' (every
# coordinate free in SE's Newton steps) and, for slidestr.fe, the two vertices 'r' creates on
# the fixed display edges 4 and 5 (constraint 2), which inherit FIXED and the constraint
SE_FULL_NEWTON = {name: rec["full_newton"] for name, rec in RECORDED.items()
                  if "full_newton" in rec}
SE_SLIDESTR_R_FIXED = [tuple(p) for p in RECORDED["slidestr.fe"]["refined_vertices"]["xy"]]


def _run(name, commands):
    model = load_fe(os.path.join(FE, name))
    eng = Engine(model.scene)
    out = io.StringIO()
    execute(model, list(model.read_commands), eng, out)
    execute(model, commands, eng, out)
    return model, eng, out.getvalue()


@pytest.fixture(scope="module")
def evolved():
    return {name: _run(name, rec["evolved"]["commands"]) for name, rec in RECORDED.items()}


@pytest.mark.parametrize("name", sorted(RECORDED))
def test_se_commands_give_se_mesh_and_constraints(evolved, name):
    _, eng, _ = evolved[name]
    rec = RECORDED[name]["evolved"]
    assert eng.vertex_count == rec["vertex_count"]
    assert eng.volume("body1") == pytest.approx(rec["volume"], rel=1e-11)
    assert eng.target("body1") == pytest.approx(rec["target"], rel=1e-15)
    assert eng.solution.success


def test_bubble_matches_se_exactly(evolved):
    # the discrete minimum is the regular 32-gon: SE reaches it whatever its hessian mode
    _, eng, _ = evolved["bubble.fe"]
    rec = RECORDED["bubble.fe"]["evolved"]
    assert eng.total_energy == pytest.approx(rec["total_energy"], rel=1e-12)
    assert eng.pressure("body1") == pytest.approx(rec["pressure"], rel=1e-11)
    n = 32   # and independently: perimeter of the regular n-gon of area 1
    assert eng.total_energy == pytest.approx(2 * np.sqrt(n * np.tan(np.pi / n)), rel=1e-13)


@pytest.mark.parametrize("name", sorted(SE_FULL_NEWTON))
def test_matches_se_full_newton(evolved, name):
    _, eng, _ = evolved[name]
    ref = SE_FULL_NEWTON[name]
    assert eng.vertex_count == ref["vertex_count"]
    assert eng.total_energy == pytest.approx(ref["total_energy"], rel=1e-12)
    assert eng.pressure("body1") == pytest.approx(ref["pressure"], rel=1e-9)


@pytest.mark.parametrize("name", sorted(SE_FULL_NEWTON))
def test_against_se_default_hessian(evolved, name):
    # SE's default (normal-only) hessian stops at a tangentially unrelaxed state: its energy is
    # higher than the discrete minimum by a little (1e-4 relative here)
    _, eng, _ = evolved[name]
    rec = RECORDED[name]["evolved"]
    assert eng.total_energy <= rec["total_energy"] + 1e-12
    assert eng.total_energy == pytest.approx(rec["total_energy"], rel=5e-4)
    assert eng.pressure("body1") == pytest.approx(rec["pressure"], rel=5e-3)


def test_v_prints_volumes_and_pressures(evolved):
    _, eng, _ = evolved["slidestr.fe"]
    model = load_fe(os.path.join(FE, "slidestr.fe"))
    out = io.StringIO()
    execute(model, "v; print total_energy; printf \"%.6f\\n\", body[1].pressure", eng, out)
    text = out.getvalue().splitlines()
    assert "pressure" in text[0]
    vals = text[1].split()
    assert float(vals[1]) == pytest.approx(0.7) and float(vals[2]) == pytest.approx(0.7)
    assert float(vals[3]) == pytest.approx(eng.pressure("body1"), rel=1e-12)
    assert float(text[2]) == pytest.approx(eng.total_energy, rel=1e-14)
    assert float(text[3]) == pytest.approx(eng.pressure("body1"), abs=1e-6)


def test_refine_inherits_fixed_and_constraints_like_se():
    model = load_fe(os.path.join(FE, "slidestr.fe"))
    sc = split_edges(model.scene)
    assert sc.n_vertices == 12 and sc.n_edges == 10        # SE: 12 vertices after r
    new = np.arange(model.scene.n_vertices, sc.n_vertices)
    fixed_new = [v for v in new if sc.fixed[v]]
    assert len(fixed_new) == 2
    c2 = model.constraint_ids[2]
    for v, ref in zip(fixed_new, SE_SLIDESTR_R_FIXED):
        assert sc.vertex_constraints[v] == (c2,)
        np.testing.assert_allclose(sc.vertices[v], ref, rtol=0, atol=1e-13)
    for v in new:
        if not sc.fixed[v]:
            assert sc.vertex_constraints[v] == ()
    # old indices are stable and the body keeps its area (its free edges were split)
    np.testing.assert_array_equal(sc.vertices[:7], model.scene.vertices)
    assert len(sc.body("body1").edges) == 6
    assert tuple(sc.edge_fixed) == (False,) * 3 + (True,) * 2 + (False,) * 3 + (True,) * 2


def test_refine_new_vertex_on_constraint_joins_its_energy():
    text = """STRING
SPACE_DIMENSION 2
constraint 1 formula: y = 0 energy: e1: -0.5*x
vertices
1 0 0 constraint 1
2 1 0 constraint 1
3 1 1
edges
1 1 2 constraint 1
2 2 3
"""
    model = load_fe(text)
    sc = split_edges(model.scene)
    (pt,) = sc.point_terms
    assert sorted(pt.vertices) == [0, 1, 3]           # the new vertex on edge 1
    assert sc.vertex_constraints[3] == (0,)
    # SE adds e1 at every vertex on the constraint: -0.5 * (0 + 1 + 0.5)
    length = Engine(sc).total_length
    assert femeasure.energy(sc) - length == pytest.approx(-0.75, abs=1e-14)


def test_refine_keeps_converged_arc():
    from lisfem.solver import newton
    sol = newton(lisfem.free_bubble("string", volume=np.pi, resolution=16))
    sc = split_edges(sol.scene)
    c = sc.vertices.mean(axis=0)
    r = np.linalg.norm(sc.vertices - c, axis=1)
    assert np.ptp(r) < 2e-3 * r.mean()              # new vertices near the circle
    assert femeasure.body_volumes(sc)["bubble"] > np.pi              # arc, not chord


def test_delete_short_and_average():
    sc = lisfem.sessile_drop("string", volume=1.0, theta_young=1.0, resolution=16)
    sc = split_edges(sc, np.arange(sc.n_edges) < 4)      # 4 short edges near the apex
    L = np.linalg.norm(np.diff(sc.vertices[sc.edges], axis=1)[:, 0], axis=1)
    short = np.median(L) * 0.75
    out = delete_short(sc, short)
    assert out.n_vertices < sc.n_vertices
    assert set(out.landmarks) == set(sc.landmarks)
    for k, v in out.landmarks.items():                     # special vertices never move
        np.testing.assert_array_equal(out.vertices[v], sc.vertices[sc.landmarks[k]])
    assert out.edges.max() < out.n_vertices and len(out.body("drop").edges) == out.n_edges
    av = average_vertices(sc)
    # V moves vertices along the chord of their neighbours: a 2D area is kept exactly
    assert femeasure.body_volumes(av)["drop"] == pytest.approx(
        femeasure.body_volumes(sc)["drop"], rel=1e-14)
    L2 = np.linalg.norm(np.diff(av.vertices[av.edges], axis=1)[:, 0], axis=1)
    assert np.std(L2) < np.std(L)


def test_refine_long_splits_only_long_edges():
    model = load_fe(os.path.join(FE, "bubble.fe"))
    eng = Engine(model.scene)
    execute(model, "l 0.9", eng, io.StringIO())
    assert eng.vertex_count == 4 + 4
    execute(model, "l 0.6", eng, io.StringIO())
    assert eng.vertex_count == 8
    execute(model, "r", eng, io.StringIO())
    assert eng.vertex_count == 16
    execute(model, "t 0.3", eng, io.StringIO())   # every edge is 0.276 long: all deletable
    V, E = eng.scene.vertices, eng.scene.edges
    assert np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1).min() >= 0.3
    assert 4 <= eng.vertex_count < 16 and eng.scene.n_edges == eng.vertex_count


@pytest.mark.evolver
def test_recorded_surface_evolver_numbers_are_reproducible():
    """With an ``evolver`` on PATH, rerun record_se.py's runs and compare with the JSON."""
    rec = load_script("tests/fe_files/record_se.py")
    for fe in rec.FILES:
        for stage, cmds in rec.STAGES.items():
            got = rec.run(fe, cmds)
            want = RECORDED[fe][stage]
            for k in ("total_energy", "volume", "pressure"):
                assert got[k] == pytest.approx(want[k], rel=1e-12, abs=1e-14), (fe, stage, k)
            assert got["vertex_count"] == want["vertex_count"]


def test_g_falls_back_to_the_equal_edge_equilibrium_of_the_default_solve():
    # axisymmetric, refined twice from the file's crude 4-edge start: the free-coordinate Newton
    # stalls (residual 0.41 after 30 steps), the equal-edge rows converge, the free polish of
    # their equilibrium fails, so the equal-edge equilibrium stands, flagged by a warning; it is
    # the default solver's (minimize) on the same mesh (measured: 1e-16 relative energy, 2e-15
    # pressure)
    from lisfem.solver import minimize
    path = os.path.join(HERE, "..", "datafiles", "sessile_drop_axi.fe")
    model = load_fe(path)
    eng = Engine(model.scene)
    execute(model, list(model.read_commands), eng, io.StringIO())
    execute(model, "r; r", eng, io.StringIO())
    ref = minimize(eng.scene)
    execute(model, "g 30", eng, io.StringIO())
    assert eng.not_equilibrium() is None and ref.success
    assert any("equal edges on each chain" in w for w in eng.solution.warnings)
    assert eng.total_energy == pytest.approx(ref.energy, rel=1e-13)
    assert eng.pressure("drop") == pytest.approx(ref.pressures["drop"], rel=1e-13)
