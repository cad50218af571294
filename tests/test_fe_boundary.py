"""Parametric BOUNDARY curves (lisfem/model/boundary.py, the fe reader): datafiles/cup_drop_boundary.fe
(a 2D drop in a circular cup, its wetted wall a chain of edges on the boundary) agrees with
Surface Evolver's energy on the same topology and converges to the exact circular-arc
equilibrium; unsupported boundary features are refused by name and line. The default
solve of files with edges on a boundary: tests/test_boundary_default_solve.py."""

import io
import math
from pathlib import Path

import numpy as np
import pytest

from lisfem.evolver import execute, load_fe
from lisfem.evolver.engine import Engine
from lisfem.model.integrals import energy

from helpers import evolver_numbers, exact_cup_drop, fe_error

CUP = Path(__file__).resolve().parents[1] / "datafiles" / "cup_drop_boundary.fe"


def _solve(levels):
    m = load_fe(CUP)
    eng = Engine(m.scene)
    out = []
    for k in range(levels):
        execute(m, "g 40", eng, io.StringIO())
        assert eng.solution.success
        out.append(eng.total_energy)
        if k < levels - 1:
            execute(m, "r", eng, io.StringIO())
    return m, eng, out


def test_cup_drop_converges_to_the_exact_arc():
    """Energy error vs the exact continuum minimum falls ~4x per refinement (second order)."""
    exact, _ = exact_cup_drop()
    _, eng, es = _solve(4)
    err = [e - exact for e in es]
    assert abs(eng.volume("body1") - 0.5) < 1e-10
    for a, b in zip(err, err[1:]):
        assert 3.5 < a / b < 4.5                       # measured 4.09, 4.02, 4.005
    assert abs(err[-1]) < 5e-4                          # measured 2.1e-4 at 56 edges
    richardson = (4 * es[-1] - es[-2]) / 3 - exact
    assert abs(richardson) < 2e-6                       # measured 3.9e-7
    # the vertices on the boundary stay on the cup circle
    sc = eng.scene
    on = sc.boundary_vertices
    assert len(on) > 5
    r = np.linalg.norm(sc.vertices[on] - [0.0, 1.0], axis=1)
    np.testing.assert_allclose(r, 1.0, atol=1e-13)


@pytest.mark.evolver
def test_cup_drop_energy_agrees_with_surface_evolver():
    """At load (the same mesh) and at the minimum of each refined topology (SE's g steps until
    converged; SE's r puts plain midpoints on the chord, lisfem's on the local circle: the
    minima of one topology are the same)."""
    m = load_fe(CUP)
    pr = 'printf "E %.17g\\n", total_energy'
    se = evolver_numbers(CUP, "\n".join([pr, "g 3000", pr, "r", "g 30000", pr]))
    assert abs(se[0] - energy(m.scene)) < 1e-13        # measured 0
    _, _, es = _solve(2)
    assert abs(se[1] - es[0]) < 1e-10                  # measured ~1e-14 (SE g converged)
    assert abs(se[2] - es[1]) < 1e-10                  # measured 1.6e-12 (SE after g 26000)


HEAD = "STRING\nSPACE_DIMENSION 2\n"


@pytest.mark.parametrize("decl, words, line", [
    ("BOUNDARY 1 PARAMETERS 2\nX1: p1\nX2: p2\n", "PARAMETERS 2", 3),
    ("BOUNDARY 1 PARAMETERS 1 CONVEX\nX1: p1\nX2: 0\n", "CONVEX", 3),
    ("BOUNDARY 1 PARAMETERS 1\nX1: p1\nX2: 0\nX3: 1\n", "x3 formula", 6),
    ("BOUNDARY 1 PARAMETERS 1\nX1: p1\nX2: 0\nENERGY\nE1: 1\n", "ENERGY integrands", 6),
    ("BOUNDARY 1 PARAMETERS 1\nX1: p1\nX2: 0\nCONTENT\nC1: 1\n", "CONTENT integrands", 6),
])
def test_unsupported_boundary_features_are_refused_by_line(decl, words, line):
    e = fe_error(HEAD + decl + "vertices\n1 0 boundary 1\n")
    assert words in e.message and e.line == line


def test_boundary_in_a_3d_file_is_refused():
    e = fe_error("STRING\nSPACE_DIMENSION 3\nBOUNDARY 1 PARAMETERS 1\nX1: p1\nX2: 0\n")
    assert "SPACE_DIMENSION 3" in e.message and e.line == 3


def test_boundary_vertex_on_a_constraint_and_bad_edges_are_refused():
    base = HEAD + "CONSTRAINT 1 FORMULA y = 0\nBOUNDARY 1 PARAMETERS 1\nX1: p1\nX2: p1^2\n"
    e = fe_error(base + "vertices\n1 0 boundary 1 constraint 1\n2 1 1\nedges\n1 1 2\n")
    assert "cannot also be on a constraint" in e.message and e.line == 8
    e = fe_error(base + "vertices\n1 0 boundary 1\n2 1 1\nedges\n1 1 2 boundary 1\n")
    assert "both end points" in e.message and e.line == 11
    e = fe_error(base + "vertices\n1 0 boundary 2\n")
    assert "boundary 2 is not defined" in e.message and e.line == 8


def test_fixed_boundary_vertex_stays_and_free_one_slides():
    """A free contact vertex on the parabola y = p^2 under a taut edge to a fixed point: the
    edge's length is minimised at the parabola's nearest point to (0, 2) (p = +-sqrt(3/2));
    a FIXED boundary vertex does not move."""
    text = (HEAD + "BOUNDARY 1 PARAMETERS 1\nX1: p1\nX2: p1^2\nvertices\n"
            "1 0.5 boundary 1\n2 0 2 fixed\n3 -0.3 boundary 1 fixed\nedges\n1 1 2\n2 3 2\n")
    m = load_fe(text)
    eng = Engine(m.scene)
    execute(m, "g 20", eng, io.StringIO())
    assert eng.solution.success
    np.testing.assert_allclose(eng.scene.vertex_parameter[0], math.sqrt(1.5), atol=1e-9)
    np.testing.assert_allclose(eng.scene.vertices[2], [-0.3, 0.09], atol=1e-15)
    assert abs(eng.total_energy - (math.sqrt(1.5 + 0.25) + math.hypot(0.3, 1.91))) < 1e-12


SEMI = """STRING
SPACE_DIMENSION 2
BOUNDARY 1 PARAMETERS 1
X1: p1^3 + p1
X2: 0
vertices
1 0.7 boundary 1
2 0.3 0.8
3 -0.4 0.7
4 -0.8 boundary 1
edges
1 1 2
2 2 3
3 3 4
faces
1 1 2 3
bodies
1 1 volume 1
"""


def test_default_solve_with_contact_points_on_a_boundary(tmp_path):
    """Contact points on a nonlinearly parametrised line y = 0 (no wetting energy): the
    default accuracy-driven solve gives the exact semicircle, E = pi r with pi r^2 / 2 = 1,
    within its error bar; both contact points stay on the curve, a diameter apart."""
    from lisfem.evolver.solve_file import run_file
    path = tmp_path / "semi.fe"
    path.write_text(SEMI)
    _, eng = run_file(str(path), out=io.StringIO())
    exact = math.pi * math.sqrt(2 / math.pi)
    est = eng.estimate
    err = abs(est.best("energy") - exact)
    assert err < max(3 * est.error("energy"), 1e-8)     # measured 3.8e-8 (bar 2.4e-7)
    sc = eng.scene
    np.testing.assert_allclose(sc.vertices[sc.boundary_vertices, 1], 0.0, atol=1e-15)
    x = np.sort(sc.vertices[sc.boundary_vertices, 0])    # the drop may translate along y = 0
    assert abs((x[1] - x[0]) / 2 - math.sqrt(2 / math.pi)) < 3e-4   # measured 7e-5 (96 edges)


def _cup_after(commands):
    m = load_fe(CUP)
    eng = Engine(m.scene)
    execute(m, commands, eng, io.StringIO())
    return eng


def test_chain_rule_gradient_and_hessian_match_finite_differences():
    """In the unknowns (the boundary vertices' parameters among them): the Lagrangian's
    gradient and Hessian of :meth:`Problem.linearize` are the central differences of the
    energy and of the gradient (away from equilibrium: the load mesh, nu = 0.3)."""
    from lisfem.assembly.problem import Problem
    sc = load_fe(CUP).scene
    prob = Problem(sc)
    assert prob.n == prob.n_coord - len(prob.curve_vertex) and len(prob.curve_vertex) == 5
    nu = np.array([0.3])
    X0 = prob.pack(sc.state)

    def lag(X):
        e, v, _ = prob.values(prob.unpack(X))
        return e - nu @ (v - 0.5)

    lin = prob.linearize(sc.state, nu, np.zeros(0))
    h = 1e-5
    eye = np.eye(prob.n)
    g_fd = np.array([(lag(X0 + h * d) - lag(X0 - h * d)) / (2 * h) for d in eye])
    g = lin.grad - nu @ lin.volume_jac
    assert np.max(np.abs(g - g_fd)) < 1e-8                  # measured 6e-11

    def grad(X):
        L = prob.linearize(prob.unpack(X), nu, np.zeros(0))
        return L.grad - nu @ L.volume_jac

    H_fd = np.array([(grad(X0 + h * d) - grad(X0 - h * d)) / (2 * h) for d in eye])
    H = lin.hess.toarray()
    assert np.max(np.abs(H - H_fd)) < 1e-7                  # measured 1.3e-10


def test_parameter_derivatives_through_the_chain_rule():
    """kkt_parameter_derivatives of a tension law on a boundary scene: the central difference
    of the gradient in the unknowns."""
    from dataclasses import replace

    from lisfem.assembly.problem import Problem
    from lisfem.solver.parameter_derivatives import kkt_parameter_derivatives
    eng = _cup_after("g 5")
    sc = replace(eng.scene, parameters={"t": 1.3},
                 laws={"tension/default": lambda p, xp: p["t"]}).with_parameters(t=1.3)
    d = kkt_parameter_derivatives(sc, ["t"], pressures=eng.pressures)
    nu = np.array([eng.pressures["body1"]])
    h = 1e-6
    g = [Problem(sc.with_parameters(t=1.3 + s * h)).linearize(sc.state, nu, np.zeros(0)).grad
         for s in (1, -1)]
    fd = (g[0] - g[1]) / (2 * h)
    assert d.d_gradient.shape == (len(fd), 1)
    assert np.max(np.abs(d.d_gradient[:, 0] - fd)) < 1e-8   # measured 1.3e-10


def test_boundary_in_an_axisymmetric_file_is_refused():
    e = fe_error("STRING\nSPACE_DIMENSION 2\nAXISYMMETRIC\nBOUNDARY 1 PARAMETERS 1\nX1: p1\n"
                 "X2: 0\nvertices\n1 0.5 boundary 1\n2 0 1 fixed\nedges\n1 1 2\n")
    assert "string model only" in e.message and e.line == 4
