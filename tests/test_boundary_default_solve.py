"""The default coarse-to-fine solve (``lisfem run FILE``, ``--resolution``, ``--accuracy``,
``--set``) of files with edges ON a parametric BOUNDARY curve, from the files' crude polygons.

A run of edges on one curve is one chain (lisfem.mesh.topology); resampling or refining it puts the
new vertices on the curve (lisfem.mesh.resampling.rebuild, lisfem.model.boundary.chain_parameters). Checked
against the exact equilibria: the 2D drop in a circular cup (datafiles/cup_drop_boundary.fe;
its exact energy and pressure: helpers.exact_cup_drop) and a 2D cap on a line parametrised nonlinearly
(x = p^3 + p), whose base edges lie on the curve. The reported error bars must cover the exact
values and be within 5x of the true errors.
"""

import io
import json
import math

import numpy as np
import pytest

from lisfem import mesh
from lisfem.evolver import FeError, load_fe
from lisfem.evolver.solve_file import run_file
from lisfem.mesh.operations import split_edges

from helpers import ROOT, exact_cup_drop, run_python

CUP = ROOT / "datafiles" / "cup_drop_boundary.fe"


def exact_cap(wet, area):
    """``(energy, pressure)`` of a 2D cap on a straight line: Young's angle acos(-wet), radius
    r from area = r^2 (theta - sin theta cos theta); energy = 2 theta r + wet 2 r sin theta."""
    theta = math.acos(-wet)
    r = math.sqrt(area / (theta - math.sin(theta) * math.cos(theta)))
    return 2 * theta * r + wet * 2 * r * math.sin(theta), 1 / r


def _honest(est, name, exact, factor=5.0, finest=False):
    """The error bar of ``name`` covers the exact value and is within ``factor`` of the true
    error (or of the accuracy floor 1e-10 relative, when the true error is below it).
    ``finest``: the finest level's own value and error (what a pinned mesh reports), else the
    best estimate's."""
    value, bar = ((est.value(name), est.finest_error(name)) if finest
                  else (est.best(name), est.error(name)))
    err = abs(value - exact)
    assert err <= bar, (name, value, exact, err, bar)
    assert bar <= factor * max(err, 1e-10 * abs(exact)), (name, err, bar)
    return err, bar


def _on_curve(sc):
    """Every boundary vertex sits at its curve point; the edges on the curve have both end
    points on it."""
    on = sc.boundary_vertices
    for k, curve in enumerate(sc.boundaries):
        idx = on[sc.vertex_boundary[on] == k]
        np.testing.assert_array_equal(sc.vertices[idx], curve.points(sc.vertex_parameter[idx]))
    eb = sc.edge_boundary
    assert np.all(sc.vertex_boundary[sc.edges[eb >= 0]] == eb[eb >= 0, None])


def test_cup_chains_run_along_the_curve():
    """The cup's crude polygon: two chains, the wall (4 edges on the curve, its 3 inner
    vertices plain) and the free surface; the contact points end both."""
    sc = load_fe(CUP).scene
    chs = mesh.chains(sc)
    assert sorted(len(ch.edges) for ch in chs) == [3, 4]
    wall = next(ch for ch in chs if sc.edge_boundary[ch.edges[0]] >= 0)
    assert set(sc.edge_boundary[list(wall.edges)]) == {0}
    assert {wall.vertices[0], wall.vertices[-1]} == {0, 4}        # the contact points
    spec = mesh.special_vertices(sc)
    assert spec.tolist() == [True, False, False, False, True, False, False]


@pytest.mark.parametrize("old, new, pieces", [
    ("3  0.0 boundary 1", "3  0.0 boundary 1 fixed", [2, 2, 3]),       # a FIXED wall vertex
    ("2 2 3 boundary 1 tension wet", "2 2 3 boundary 1 tension 0.25*wet",
     [1, 1, 2, 3]),                                                    # the tension changes
])
def test_a_wall_vertex_stays_special_where_the_wall_changes(old, new, pieces):
    text = CUP.read_text()
    assert old in text
    sc = load_fe(text.replace(old, new)).scene
    assert sorted(len(ch.edges) for ch in mesh.chains(sc)) == pieces


def test_rebuilt_wall_vertices_are_on_the_curve():
    """Resampling, refining and coarsening the wall chain: new vertices on the curve (at their
    parameters), new edges on it; refining gives the mean parameters, as SE's r
    (split_edges) does; coarsening keeps the old parameters exactly."""
    sc = load_fe(CUP).scene
    for out in (mesh.resample(sc, [7, 5]), mesh.refine(sc), mesh.resample(sc, [16, 3])):
        _on_curve(out)
        wall = [ch for ch in mesh.chains(out) if out.edge_boundary[ch.edges[0]] >= 0]
        assert len(wall) == 1
    # resampled: equal arc-length steps along the old polyline (equal chords on its straight
    # pieces: here 4 equal chords, 8 new edges, two per old edge, at the mean parameters)
    p8 = np.sort(mesh.resample(sc, [8, 3]).vertex_parameter[:9])
    np.testing.assert_allclose(np.diff(p8), 0.2, rtol=1e-12)
    ref = mesh.refine(sc)
    split = split_edges(sc)
    key = lambda s: np.sort(s.vertex_parameter[s.vertex_boundary >= 0])    # noqa: E731
    np.testing.assert_allclose(key(ref), key(split), rtol=0, atol=1e-15)   # round-off
    back = mesh.coarsen(ref)
    np.testing.assert_array_equal(key(back), key(sc))


def test_parameters_that_jump_along_the_curve_are_refused(tmp_path):
    """A closed curve's parameter wrapping between two vertices (6.0 then 0.3 on a circle):
    interpolating it means nothing, so the default solve refuses it by name."""
    text = CUP.read_text().replace("1 -0.8 boundary 1", "1 5.4832 boundary 1")
    path = tmp_path / "wrap.fe"
    path.write_text(text)
    with pytest.raises(FeError) as exc:
        run_file(str(path), out=io.StringIO())
    assert "jumps" in exc.value.message and "BOUNDARY" in exc.value.message


def test_cup_default_solve_from_the_crude_polygon():
    """``lisfem run`` (accuracy 1e-6): energy and pressure against the exact cup drop."""
    E, P = exact_cup_drop()
    _, eng = run_file(str(CUP), out=io.StringIO())
    est = eng.estimate
    assert est.success
    assert est.element_choice.element == "linear"
    e_err, e_bar = _honest(est, "energy", E)            # measured 1.4e-7 (bar 1.7e-7)
    p_err, p_bar = _honest(est, "pressure_body1", P)    # measured 9.8e-8 (bar 1.3e-7)
    assert e_bar <= 1e-6 * E and p_bar <= 1e-6 * P
    sc = eng.scene
    _on_curve(sc)
    wall = [ch for ch in mesh.chains(sc) if sc.edge_boundary[ch.edges[0]] >= 0]
    assert len(wall) == 1 and len(wall[0].edges) >= 64
    r = np.linalg.norm(sc.vertices[sc.boundary_vertices] - [0.0, 1.0], axis=1)
    np.testing.assert_allclose(r, 1.0, atol=1e-14)
    assert abs(eng.volume("body1") - 0.5) < 1e-10


def test_cup_pinned_resolution():
    """``--resolution 64``: the finest level's values with their Richardson estimates."""
    E, P = exact_cup_drop()
    _, eng = run_file(str(CUP), resolution=64, out=io.StringIO())
    est = eng.estimate
    assert est.success
    assert max(mesh.chain_edge_counts(eng.scene)) == 64
    _honest(est, "energy", E, finest=True)              # measured 5.3e-5 (bar 6.6e-5)
    _honest(est, "pressure_body1", P, finest=True)      # measured 2.5e-5 (bar 3.2e-5)
    # the extrapolant (not reported on a pinned mesh) is covered too
    assert abs(est.best("energy") - E) <= est.error("energy")


def test_cup_tighter_accuracy():
    """``--accuracy 1e-7``: the errors fall with the target and stay covered."""
    E, P = exact_cup_drop()
    _, eng = run_file(str(CUP), accuracy=1e-7, out=io.StringIO())
    est = eng.estimate
    assert est.success
    e_err, e_bar = _honest(est, "energy", E)            # measured 8.6e-9 (bar 1.1e-8)
    _honest(est, "pressure_body1", P)                   # measured 7.4e-9 (bar 7.6e-9)
    assert e_bar <= 1e-7 * E


@pytest.mark.parametrize("wet", [-0.3, 0.3])
def test_cup_with_a_changed_parameter(wet):
    """``--set wet=...`` (contact angles 72.5 and 107.5 degrees): solved from the file's
    polygon (made for wet = -0.5), against the exact drop at the new wetting."""
    E, P = exact_cup_drop(wet=wet)
    _, eng = run_file(str(CUP), sets={"wet": wet}, out=io.StringIO())
    est = eng.estimate
    assert est.success
    _honest(est, "energy", E)           # measured 2.1e-7 / 7.9e-7 (bars 2.8e-7 / 1.3e-6)
    _honest(est, "pressure_body1", P)   # measured 1.3e-7 / 1.7e-7 (bars 5.0e-7 / 1.9e-7)
    _on_curve(eng.scene)


FLAT = """// a 2D cap on the line y = 0, parametrised nonlinearly: its base edges lie ON the curve
STRING
SPACE_DIMENSION 2
PARAMETER wet = -0.5
BOUNDARY 1 PARAMETERS 1
X1: p1^3 + p1
X2: 0
vertices
1 -0.8 boundary 1
2 -0.3 boundary 1
3  0.2 boundary 1
4  0.7 boundary 1
5  0.6 0.7
6 -0.5 0.8
edges
1 1 2 boundary 1 tension wet
2 2 3 boundary 1 tension wet
3 3 4 boundary 1 tension wet
4 4 5
5 5 6
6 6 1
faces
1 1 2 3 4 5 6
bodies
1 1 volume 1
"""


def test_cap_on_a_nonlinearly_parametrised_line(tmp_path):
    """Edges on the curve (the wetted base, whose inner vertices only the equal-edge rows
    place: they carry no energy and no area) next to a free curve: the default solve gives the
    exact 2D cap; the base vertices stay on y = 0 at x = p^3 + p."""
    path = tmp_path / "flat.fe"
    path.write_text(FLAT)
    E, P = exact_cap(-0.5, 1.0)
    _, eng = run_file(str(path), out=io.StringIO())
    est = eng.estimate
    assert est.success
    _honest(est, "energy", E)                           # measured 1.9e-7 (bar 2.6e-7)
    _honest(est, "pressure_body1", P)                   # measured 9.5e-8 (bar 1.3e-7)
    sc = eng.scene
    _on_curve(sc)
    on = sc.boundary_vertices
    p = sc.vertex_parameter[on]
    np.testing.assert_allclose(sc.vertices[on, 0], p ** 3 + p, rtol=0, atol=4e-16)
    x = np.sort(sc.vertices[on, 0])
    # the base is the cap's chord: 2 r sin(theta), equally divided
    r = 1 / P
    assert abs((x[-1] - x[0]) - 2 * r * math.sin(math.acos(0.5))) < 1e-3
    np.testing.assert_allclose(np.diff(x), np.diff(x).mean(), rtol=1e-6)


def test_cli_run_of_the_cup_file(tmp_path):
    """``lisfem run FILE --json OUT`` from a fresh interpreter importing this tree: the
    reported energy and pressure with their errors against the exact cup drop."""
    js = tmp_path / "cup.json"
    out = run_python("-m", "lisfem.cli", "run", str(CUP), "--json", str(js), "-q", timeout=600)
    assert out.returncode == 0, out.stderr
    data = json.loads(js.read_text())
    E, P = exact_cup_drop()
    body = data["bodies"]["body1"]
    assert data["success"] and data["accuracy"]["met"]
    for value, bar, exact in ((data["energy"], data["energy_error"], E),
                              (body["pressure"], body["pressure_error"], P)):
        assert abs(value - exact) <= bar <= 5 * abs(value - exact)


def test_arcs_on_boundary_edges_are_refused_by_name():
    with pytest.raises(FeError) as exc:
        run_file(str(CUP), element="arc", out=io.StringIO())
    assert "BOUNDARY" in exc.value.message and "'arc'" in exc.value.message


def test_vertex_averaging_and_short_edge_deletion_keep_the_wall_on_the_curve():
    """SE's ``V`` (average_vertices) leaves a chain along a curve alone; ``t``
    (delete_short) merges its plain vertices into their neighbours, which stay on it."""
    from lisfem.mesh.operations import average_vertices, delete_short
    sc = mesh.refine(mesh.refine(load_fe(CUP).scene))
    on = sc.boundary_vertices
    av = average_vertices(sc)
    np.testing.assert_array_equal(av.vertices[on], sc.vertices[on])
    np.testing.assert_array_equal(av.vertex_parameter, sc.vertex_parameter)
    short = delete_short(sc, 0.25)
    assert short.n_edges < sc.n_edges
    _on_curve(short)
    walls = [ch for ch in mesh.chains(short) if short.edge_boundary[ch.edges[0]] >= 0]
    assert len(walls) == 1 and len(walls[0].edges) < 16


def test_equal_edge_rows_through_the_curve_chain_rule():
    """The equal-edge rows (lisfem.solver.equal_edges) of a scene with a chain along the curve
    and a free chain ending on it: their Jacobian and the Hessian of ``-sigma . rows`` in the
    unknowns (boundary vertices by their parameters) are the central differences of the rows
    and of ``-J^T sigma``."""
    from lisfem.assembly.problem import Problem
    from lisfem.solver.equal_edges import EqualEdges
    sc = mesh.resample(load_fe(CUP).scene, [5, 4])
    prob = Problem(sc)
    eq = EqualEdges(prob)
    assert eq.k == 4 + 3 and len(prob.curve_vertex) == 6
    rng = np.random.default_rng(1)
    X0 = prob.pack(sc.state) + 0.02 * rng.standard_normal(prob.n)
    sigma = rng.standard_normal(eq.k)
    nu = np.zeros(len(prob.body_names))

    def parts(X):
        C = prob.unpack(X)
        lin = prob.linearize(C, nu, np.zeros(0))
        aug = eq.augment(lin, C, sigma)
        m = lin.cons_jac.shape[0]
        J = aug.cons_jac.tocsr()[m:].toarray()
        return eq.values(C), J, aug.hess.toarray() - lin.hess.toarray()

    _, J, H = parts(X0)
    h = 1e-6
    eye = np.eye(prob.n)
    J_fd = np.array([(parts(X0 + h * d)[0] - parts(X0 - h * d)[0]) / (2 * h) for d in eye]).T
    assert np.max(np.abs(J - J_fd)) < 5e-10                 # measured 6.6e-11
    H_fd = np.array([(-(parts(X0 + h * d)[1].T @ sigma) + parts(X0 - h * d)[1].T @ sigma)
                     / (2 * h) for d in eye])
    assert np.max(np.abs(H - H_fd)) < 5e-10                 # measured 1.3e-10 (|H| 1.7)
