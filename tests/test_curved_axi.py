"""Circular-arc generating curves (axisymmetric model): spheres exact at any count, the LIS
droplet at fourth order (issue 15, part 2)."""

import numpy as np
import pytest

import lisfem
from lisfem.model import integrals
from lisfem.runtime.kernels import jax, jnp
from lisfem.solver.admissibility import admissibility
from lisfem.model.elements import AxisymmetricArc, AxisymmetricSegment, arc_points, element_for
from lisfem.mesh import coarsen, refine, to_arcs
from lisfem.exact.reference import cap_3d_exact, sphere_exact
from lisfem.lis.reference import lis_axisymmetric_reference

d = np.radians
PAPER = dict(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15),
             theta_og_cb=d(15))
FUNCS = ("measure", "content", "moment")


def test_straight_arc_is_the_straight_segment():
    rng = np.random.default_rng(1)
    p0, p1 = rng.random((50, 2)) + 0.1, rng.random((50, 2)) + 0.1
    for f in FUNCS:
        a = getattr(AxisymmetricArc, f)(p0, p1, np.zeros((50, 1)))
        b = getattr(AxisymmetricSegment, f)(p0, p1)
        assert np.max(np.abs(a - b)) < 1e-14
    assert element_for("axisymmetric", "arc") is AxisymmetricArc


def test_formulas_against_dense_polygon_and_sphere():
    p0, p1 = np.array([0.5, 0.1]), np.array([1.5, 1.2])
    for phi in (1.3, -2.5, 3.0, 0.02):
        Q = arc_points(p0, p1, phi, np.linspace(0, 1, 20001))[0]
        for f in FUNCS:     # the polygon's error is O(h^2): Richardson with half the points
            fine = np.sum(getattr(AxisymmetricSegment, f)(Q[:-1], Q[1:]))
            coarse = np.sum(getattr(AxisymmetricSegment, f)(Q[:-2:2], Q[2::2]))
            val = getattr(AxisymmetricArc, f)(p0, p1, np.array([phi]))
            assert abs(val - (4 * fine - coarse) / 3) < 1e-12 * max(1.0, abs(val))
    # a semicircle about the axis is the unit sphere; two quarter arcs too
    s0, s1, eq = np.array([0.0, -1.0]), np.array([0.0, 1.0]), np.array([1.0, 0.0])
    assert abs(AxisymmetricArc.measure(s0, s1, np.array([np.pi])) - 4 * np.pi) < 1e-13
    assert abs(AxisymmetricArc.content(s0, s1, np.array([np.pi])) - 4 * np.pi / 3) < 1e-13
    half = np.array([np.pi / 2])
    assert abs(AxisymmetricArc.measure(s0, eq, half) + AxisymmetricArc.measure(eq, s1, half)
               - 4 * np.pi) < 1e-13


@pytest.mark.parametrize("f", FUNCS)
def test_derivatives_finite_and_smooth_near_straight(f):
    fn = getattr(AxisymmetricArc, f)

    def g(q):
        return fn(q[:2], q[2:4], q[4:], jnp)

    q = jnp.array([0.3, 0.2, 1.3, 0.9, 0.0])
    hs = []
    for phi in (0.0, 1e-3, 0.1999999, 0.2000001, 0.5):    # 0.2: where the sinc series ends
        h = np.asarray(jax.hessian(g)(q.at[4].set(phi)))
        assert np.all(np.isfinite(h))
        hs.append(h)
    assert np.max(np.abs(hs[2] - hs[3])) < 1e-6
    # the Hessian against central differences of the gradient
    grad = jax.grad(g)
    q0, eps = q.at[4].set(0.7), 1e-5
    num = np.column_stack([(np.asarray(grad(q0.at[i].add(eps))) -
                            np.asarray(grad(q0.at[i].add(-eps)))) / (2 * eps) for i in range(5)])
    assert np.max(np.abs(num - np.asarray(jax.hessian(g)(q0)))) < 1e-7


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_free_sphere_exact_at_any_count(n):
    sc = to_arcs(lisfem.free_bubble("axisymmetric", volume=1.0, resolution=max(4, 2 * n)), [n])
    assert sc.element == "arc" and sc.n_edges == n
    sol = lisfem.minimize(sc, tol=1e-13)
    ref = sphere_exact(1.0)
    assert sol.success, sol.message
    assert abs(sol.pressures["bubble"] / ref.pressure - 1) < 1e-12
    assert abs(sol.energy / ref.energy - 1) < 1e-12
    V = sol.scene.vertices
    c = np.mean(V[np.abs(V[:, 0]) < 1e-12, 1])          # the poles' midpoint
    assert np.allclose(np.hypot(V[:, 0], V[:, 1] - c), ref.radius, atol=1e-12)


@pytest.mark.parametrize("theta", [0.5, 1.2, 2.5])
@pytest.mark.parametrize("n", [1, 3])
def test_sessile_cap_exact(theta, n):
    sc = to_arcs(lisfem.sessile_drop("axisymmetric", volume=1.0, theta_young=theta,
                                     resolution=2 * n), [n])
    sol = lisfem.minimize(sc, tol=1e-13)
    ref = cap_3d_exact(1.0, theta)
    assert sol.success, sol.message
    assert abs(sol.pressures["drop"] / ref.pressure - 1) < 1e-12
    assert abs(sol.energy / ref.energy - 1) < 1e-12
    assert sol.min_reduced_eigenvalue is not None and sol.min_reduced_eigenvalue > 0
    assert not admissibility(sol.scene)


def test_lis_fourth_order_and_1e6_deg():
    ref = lis_axisymmetric_reference(*PAPER.values(), droplet_volume=1.0, oil_volume=0.1,
                                     rtol=1e-12)
    errs = []
    for m in (4, 8, 16, 32):
        sol = lisfem.minimize(lisfem.lis_droplet("axisymmetric", **PAPER, droplet_volume=1.0,
                                                 oil_volume=0.1, element="arc", resolution=m),
                              tol=1e-13)
        assert sol.success, sol.message
        assert sol.scene.element == "arc" and sol.scene.n_edges == 3 * m
        assert sol.min_reduced_eigenvalue is not None and sol.min_reduced_eigenvalue > 0
        assert not admissibility(sol.scene)
        meas = lisfem.measure_lis(sol)
        errs.append([abs(np.degrees(meas.theta_app - ref.theta_app)),
                     abs(sol.pressures["droplet"] / ref.dP_wg - 1),
                     abs(sol.pressures["oil"] / ref.dP_og - 1)])
    errs = np.array(errs)
    order = np.log2(errs[:-1] / errs[1:])
    print("errors (theta_app deg, dP_wg rel, dP_og rel):\n", errs, "\norders:\n", order)
    assert np.all(order >= 3.8)
    assert errs[1, 0] < 1e-6 and errs[-1, 0] < 1e-8


def test_lis_no_sliding_mode_without_equal_chords():
    """Several arcs per interface: the equal-chord rows remove the slide of interior vertices
    along the curve (here the curve is not a circle, so the mode is only nearly null)."""
    sc = lisfem.lis_droplet("axisymmetric", **PAPER, droplet_volume=1.0, oil_volume=0.1,
                            element="arc", resolution=4)
    sol = lisfem.minimize(sc, tol=1e-13)
    assert sol.min_reduced_eigenvalue > 1e-3
    free = lisfem.newton(sol.scene, spacing=False, tol=1e-13)
    assert free.min_reduced_eigenvalue is None or free.min_reduced_eigenvalue < sol.min_reduced_eigenvalue


def test_refine_coarsen_preserve_the_curve():
    sol = lisfem.minimize(lisfem.lis_droplet("axisymmetric", **PAPER, droplet_volume=1.0,
                                             oil_volume=0.1, element="arc", resolution=4),
                          tol=1e-13)
    sc = sol.scene
    e0, v0 = integrals.energy(sc), integrals.body_volumes(sc)
    for other in (refine(sc), refine(refine(sc))):
        assert other.element == "arc"
        assert abs(integrals.energy(other) - e0) < 1e-12
        for k, v in integrals.body_volumes(other).items():
            assert abs(v - v0[k]) < 1e-12
    back = coarsen(refine(sc), 2)
    assert abs(integrals.energy(back) - e0) < 1e-6


def test_arc_through_the_axis_is_inadmissible_and_rejected():
    from lisfem.assembly.problem import Problem
    from lisfem.solver.line_search import valid_step

    sc = to_arcs(lisfem.sessile_drop("axisymmetric", volume=1.0, theta_young=1.2,
                                     resolution=2), [1])
    bad = sc.with_state(np.r_[sc.vertices, [[2.5, 0.0]]])     # bulges through r = 0
    msgs = admissibility(bad)
    assert any("through the axis" in m for m in msgs), msgs
    prob = Problem(sc)
    old_len = np.linalg.norm(np.diff(sc.vertices, axis=0), axis=1)
    assert valid_step(prob, sc.state, sc.with_state(np.r_[sc.vertices, [[-1.0, 0.0]]]).state,
                      old_len, False)
    assert not valid_step(prob, sc.state, bad.state, old_len, False)
    # a start bent the other way (admissible) converges to the cap
    sol = lisfem.newton(sc.with_state(np.r_[sc.vertices, [[-1.0, 0.0]]]), tol=1e-13)
    assert sol.success and not admissibility(sol.scene)
    assert abs(sol.pressures["drop"] / cap_3d_exact(1.0, 1.2).pressure - 1) < 1e-12
