"""Circular-arc edges (string model): exact circles with a handful of unknowns (issue 15)."""

import numpy as np
import pytest

import lisfem
from lisfem.lis import analytic
from lisfem.model import integrals
from lisfem.runtime.kernels import jax, jnp
from lisfem.solver.admissibility import admissibility
from lisfem.model.elements import StringArc, arc_points, arc_turning, element_for
from lisfem.mesh import coarsen, refine, resample, to_arcs
from lisfem.exact.reference import cap_2d_exact
from lisfem.lis.reference import lis_2d_exact, lis_2d_from_ratio

from helpers import square_fe

d = np.radians
PAPER = (d(40), d(160), d(160), d(15), d(15))
ASYM = [(d(60), d(150), d(150), d(20), d(30)), (d(50), d(170), d(140), d(10), d(25)),
        (d(80), d(120), d(160), d(30), d(15))]
RATIOS = (1e-3, 1e-2, 0.1, 1.0, 2.0, 10.0)
KEYS = ("theta_o", "theta_w", "theta_g", "theta_ow_cb", "theta_og_cb")


def test_formulas_against_dense_polygon_and_finite_derivatives():
    p0, p1 = np.array([[0.0, 0.0], [1.0, 2.0]]), np.array([[1.0, 0.0], [3.0, 1.0]])
    phi = np.array([1.3, -2.5])
    P = arc_points(p0, p1, phi, np.linspace(0, 1, 400001))
    for i in range(2):
        Q = P[i]
        L = np.sum(np.linalg.norm(np.diff(Q, axis=0), axis=1))
        A = np.sum(-0.5 * (Q[1:, 1] + Q[:-1, 1]) * (Q[1:, 0] - Q[:-1, 0]))
        assert abs(StringArc.measure(p0[i], p1[i], phi[i:i + 1]) - L) < 1e-10
        assert abs(StringArc.content(p0[i], p1[i], phi[i:i + 1]) - A) < 1e-10
        assert abs(arc_turning(p0[i], Q[1234], p1[i]) - phi[i]) < 1e-12
    q = jnp.array([0.1, 0.2, 1.3, 0.4, 0.0])
    for f in (lambda q: StringArc.measure(q[:2], q[2:4], q[4:], jnp),
              lambda q: StringArc.content(q[:2], q[2:4], q[4:], jnp)):
        for phi0 in (0.0, 1e-3, 0.2):
            h = jax.hessian(f)(q.at[4].set(phi0))
            assert np.all(np.isfinite(np.asarray(h)))
    assert element_for("string", "arc") is StringArc
    with pytest.raises(ValueError):
        element_for("axisymmetric", "quadratic")


def _lis(th, oil, m=1):
    return lisfem.lis_droplet(**dict(zip(KEYS, th)), droplet_volume=1.0, oil_volume=oil,
                              element="arc", resolution=m)


def _check_lis(th, oil, ratio=None, m=1):
    sol = lisfem.minimize(_lis(th, oil, m), tol=1e-13)
    assert sol.success, sol.message
    assert sol.min_reduced_eigenvalue is not None and sol.min_reduced_eigenvalue > 0
    meas = lisfem.measure_lis(sol)
    ref = lis_2d_exact(*th, droplet_area=1.0, oil_area=oil)
    assert abs(np.degrees(meas.theta_app - ref.theta_app)) < 1e-9
    eq13 = analytic.theta_app(meas.pressure_ratio, *th, 1.0)
    assert abs(np.degrees(meas.theta_app - eq13)) < 1e-9
    assert abs(sol.pressures["droplet"] / ref.dP_wg - 1) < 1e-12
    assert abs(sol.pressures["oil"] / ref.dP_og - 1) < 1e-12
    if ratio is not None:
        assert abs(meas.pressure_ratio / ratio - 1) < 1e-9
    return sol


@pytest.mark.parametrize("ratio", RATIOS)
def test_lis_paper_case_exact_with_three_arcs(ratio):
    oil = lis_2d_from_ratio(ratio, *PAPER, droplet_area=1.0).oil_area
    sol = _check_lis(PAPER, oil, ratio)
    assert sol.scene.n_edges == 3 and sol.nit <= 12


@pytest.mark.parametrize("th", ASYM, ids=["a", "b", "c"])
@pytest.mark.parametrize("ratio", (1e-2, 1.0, 10.0))
def test_lis_asymmetric_exact(th, ratio):
    try:
        oil = lis_2d_from_ratio(ratio, *th, droplet_area=1.0).oil_area
    except ValueError:
        pytest.skip("no equilibrium of the assumed topology")
    _check_lis(th, oil, ratio)


def test_lis_several_arcs_per_interface_no_sliding_mode():
    """Interior vertices of an interface: the equal-chord rows remove the slide along the arc;
    the reduced Hessian stays positive definite, the answer stays exact."""
    _check_lis(PAPER, 0.01, m=3)
    # without the equal-chord rows the slide is an exact null mode
    sc = lisfem.minimize(_lis(PAPER, 0.01, 3), tol=1e-13).scene
    sol = lisfem.newton(sc, spacing=False, tol=1e-13)
    assert sol.min_reduced_eigenvalue is None or abs(sol.min_reduced_eigenvalue) < 1e-8


@pytest.mark.parametrize("theta", [0.5, 1.2, 2.5])
def test_sessile_drop_one_arc(theta):
    sc = to_arcs(lisfem.sessile_drop(volume=1.0, theta_young=theta, resolution=2), [1])
    sol = lisfem.minimize(sc, tol=1e-13)
    ref = cap_2d_exact(1.0, theta)
    assert sol.success and sol.scene.n_edges == 1
    assert abs(sol.pressures["drop"] / ref.pressure - 1) < 1e-12
    assert abs(sol.energy - 0.5 * ref.energy) < 1e-12 * ref.energy     # half scene
    assert sol.min_reduced_eigenvalue > 0


@pytest.mark.parametrize("n", [2, 3, 5])
def test_free_circle_few_arcs(n):
    sc = to_arcs(lisfem.free_bubble(volume=np.pi, resolution=2 * n), [n])
    sol = lisfem.minimize(sc, tol=1e-13)
    assert sol.success
    assert abs(sol.pressures["bubble"] - 1) < 1e-12
    assert abs(sol.energy - 2 * np.pi) < 1e-12
    R = np.linalg.norm(sol.x - sol.x.mean(axis=0), axis=1)
    assert np.allclose(R, 1.0, atol=1e-12)


def test_refine_coarsen_resample_preserve_the_arcs():
    sol = lisfem.minimize(_lis(PAPER, 0.05), tol=1e-13)
    sc = sol.scene
    e0, v0 = integrals.energy(sc), integrals.body_volumes(sc)
    for other in (refine(sc), refine(refine(sc)), coarsen(refine(refine(sc)), 4),
                  resample(refine(sc), [1, 1, 1])):
        assert other.element == "arc"
        assert abs(integrals.energy(other) - e0) < 1e-13
        for k, v in integrals.body_volumes(other).items():
            assert abs(v - v0[k]) < 1e-13
    fine = lisfem.minimize(refine(refine(sc)), tol=1e-13)
    assert abs(fine.pressures["oil"] / sol.pressures["oil"] - 1) < 1e-12
    assert fine.min_reduced_eigenvalue > 0


def test_arc_through_the_substrate_is_inadmissible_and_recovers():
    sc = to_arcs(lisfem.sessile_drop(volume=1.0, theta_young=1.2, resolution=2), [1])
    bad = sc.with_state(np.r_[sc.vertices, [[-5.0, 0.0]]])     # bulges far below y = 0
    msgs = admissibility(bad)
    assert msgs and "bulges through wall" in msgs[0]
    sol = lisfem.newton(bad, tol=1e-13)
    assert sol.success and not admissibility(sol.scene)
    assert abs(sol.pressures["drop"] / cap_2d_exact(1.0, 1.2).pressure - 1) < 1e-12


def test_linear_scenes_unchanged_by_the_element_field():
    sc = lisfem.sessile_drop(volume=1.0, theta_young=1.2, resolution=8)
    assert sc.element == "linear" and sc.edge_dofs.shape == (8, 0)
    assert sc.state is sc.vertices


ARC_FE = square_fe(header='QUADRATIC\nLENGTH_METHOD_NAME "circular_arc_length"\n'
                          'AREA_METHOD_NAME "circular_arc_area"',
                   tail="faces\n1 1 2 3 4\nbodies\n1 1 volume 1")


def test_fe_quadratic_circular_arc_selects_the_arc_element():
    model = lisfem.load_fe(ARC_FE)
    sc = model.scene
    assert sc.element == "arc" and np.all(sc.edge_dofs == 0)
    sol = lisfem.minimize(sc, tol=1e-13)
    assert abs(sol.pressures[sc.bodies[0].name] - np.sqrt(np.pi)) < 1e-12
    assert abs(sol.energy - 2 * np.sqrt(np.pi)) < 1e-12
    with pytest.raises(lisfem.FeError, match="QUADRATIC"):
        lisfem.load_fe(ARC_FE.replace('LENGTH_METHOD_NAME "circular_arc_length"\n', ""))
    with pytest.raises(lisfem.FeError, match="QUADRATIC"):
        lisfem.load_fe(ARC_FE.replace("QUADRATIC\n", ""))


def test_split_edges_halves_the_arcs():
    from lisfem.mesh import split_edges
    sc = lisfem.minimize(_lis(PAPER, 0.05), tol=1e-13).scene
    sp = split_edges(sc)
    assert sp.n_edges == 6 and sp.element == "arc"
    assert abs(integrals.energy(sp) - integrals.energy(sc)) < 1e-13
    v0, v1 = integrals.body_volumes(sc), integrals.body_volumes(sp)
    assert all(abs(v0[k] - v1[k]) < 1e-13 for k in v0)
