"""The distance between two surface bodies' centroids as a constraint, its multiplier a force
(lisfem.model.surface_centroid.SurfaceCentroidDistance; the scene lisfem.exact.double_bubble).

Checked against: the exact free double bubble (energy, pressures, the free distance 5R/4 where
the force is 0), central differences of the assembled row (its JAX gradient and Hessian), and
central differences of the converged energy in the held distance (the force is dE*/dd).
"""

from dataclasses import replace

import numpy as np
import pytest

import lisfem
from helpers import check_lagrangian_derivatives
from lisfem.exact.double_bubble import double_bubble, exact, with_separation
from lisfem.model.surface_centroid import SurfaceCentroidDistance

EPS = np.finfo(float).eps


def test_distance_value_and_its_invariance():
    """On the start (two unit cubes side by side) the centroids are at x = -1/2 and 1/2: the
    distance is 1; a rigid motion of the whole surface leaves it unchanged."""
    s = double_bubble(resolution=0)
    t = s.terms[0]
    assert t.value(s) == pytest.approx(1.0, rel=10 * EPS)
    assert np.allclose(t.centroids(s), [[-0.5, 0, 0], [0.5, 0, 0]], rtol=0, atol=10 * EPS)
    a = 0.7
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    moved = s.with_vertices(np.asarray(s.vertices) @ rot.T + [0.3, -1.1, 2.5])
    assert t.value(moved) == pytest.approx(1.0, rel=100 * EPS)


def test_bad_distance_terms_are_named():
    s = double_bubble(resolution=0)
    with pytest.raises(ValueError, match="two distinct bodies, got 'a' twice"):
        SurfaceCentroidDistance("d", "a", "a", 1.0)
    with pytest.raises(ValueError, match="finite positive length"):
        SurfaceCentroidDistance("d", "a", "b", 0.0)
    with pytest.raises(ValueError, match="finite positive length"):
        SurfaceCentroidDistance("d", "a", "b", float("nan"))
    with pytest.raises(ValueError, match="unknown body 'c'"):
        replace(s, terms=(SurfaceCentroidDistance("d", "a", "c", 1.0),))
    with pytest.raises(ValueError, match="used twice"):
        replace(s, terms=(SurfaceCentroidDistance("a", "a", "b", 1.0),))
    with pytest.raises(ValueError, match="no centroid distance 'd'"):
        with_separation(replace(s, terms=()), 1.0)
    with pytest.raises(ValueError, match="volume must be a finite positive"):
        double_bubble(volume=-1.0)


def test_coincident_centroids_are_refused():
    """The row is not differentiable where the centroids coincide: refused, never NaN (the
    eight integrals of two bodies with the same centroid (1, 2, 3))."""
    from lisfem.assembly.surface_problem import _distance_derivatives
    with pytest.raises(ValueError, match="centroids coincide"):
        _distance_derivatives([1.0, 2.0, 3.0, 1.0, 2.0, 4.0, 6.0, 2.0])
    d, g, h = _distance_derivatives([1.0, 2.0, 3.0, 1.0, 2.0, 4.0, 7.0, 2.0])
    assert d == pytest.approx(0.5, rel=10 * EPS) and np.all(np.isfinite(h))


@pytest.mark.slow
def test_distance_row_derivatives_match_differences():
    """The assembled gradient and Hessian of the Lagrangian with the distance row (exact JAX
    derivatives of the row in its eight integrals, the facet kernels' of the integrals) against
    central differences of the assembled values on the 44-facet start (no solve): the
    differences' h^2 error falls by 4 per halving of the step and the derivatives sit inside
    it (measured: error/bar 1.00005 and 1.00004; bar / |derivative| 6.1e-6 and 1.0e-5)."""
    from lisfem.assembly.surface_problem import SurfaceProblem
    s = double_bubble(resolution=0)
    rng = np.random.default_rng(7)
    x0 = np.asarray(s.vertices, dtype=float) + 0.05 * rng.uniform(-1, 1, (s.n_vertices, 3))
    s = s.with_vertices(x0)
    prob = SurfaceProblem(s)
    X0 = prob.pack(x0)
    assert prob.body_names == ("a", "b", "d")
    nu = np.array([1.3, -0.8, 2.1])          # the two volume rows' and the distance row's
    d = rng.standard_normal(len(X0))

    check_lagrangian_derivatives(prob, x0, nu, d)


@pytest.mark.slow
@pytest.mark.parametrize("separation", [0.78, 0.98])
def test_held_distance_force_is_the_energy_derivative(separation):
    """Bubbles of volumes 1 and 1.5 (a curved wall: a strict minimum, the reduced Hessian's
    smallest eigenvalue positive), held 0.78 (pushed together: f < 0) and 0.98 (pulled apart:
    f > 0) apart, on the 176-facet level: the multiplier equals the central difference of the
    converged energy in the held distance, on that mesh, within the difference's own bar
    |D(h) - D(2h)| / 3 (h = 0.005; measured: f = -0.94181 and 0.54841, bar / |f| 2.7e-4 and
    1.8e-4, error / bar -0.9999 and -1.0000, the difference's error falling by 4.0003 and
    4.0004 per halving)."""
    sol = lisfem.minimize(double_bubble(resolution=1, separation=separation, volume_b=1.5))
    assert sol.success, sol.message
    assert sol.scene.n_facets == 176 and sol.levels[-1]["min_reduced_eigenvalue"] > 0
    f = sol.pressures["d"]
    assert f * (separation - 0.88) > 0                   # attract when pulled, repel when pushed
    h = 0.005
    e = {}
    for k in (-2, -1, 1, 2):
        s = lisfem.newton(with_separation(sol.scene, separation + k * h), tol=1e-12)
        assert s.success, s.message
        e[k] = s.energy
    d1, d2 = (e[1] - e[-1]) / (2 * h), (e[2] - e[-2]) / (4 * h)
    bar = abs(d1 - d2) / 3
    assert bar <= 1e-3 * abs(f)
    assert abs(d1 - f) <= 1.5 * bar
    assert abs((d2 - f) / (d1 - f) - 4.0) <= 0.005


@pytest.mark.slow
def test_free_double_bubble_is_exact():
    """The equal double bubble (volume 1 each) held at the exact free distance 5R/4 (levels of
    44, 176 and 704 facets, solve_with_error): the energy and both pressures match the exact
    standard double bubble within their bars, and the force is 0 within its bar (measured:
    energy 9.138754 +- 3.5e-3 against 9.139422, pressures 3.046158 +- 1.8e-3 against 3.046474,
    force 3.4e-3 +- 2.5e-2; the levels' energy errors 0.441, 0.104, 0.0254: order 2)."""
    ex = exact()
    est = lisfem.solve_with_error(double_bubble(resolution=2))
    sol = est.solution
    assert sol.success, sol.message
    assert [lv["facets"] for lv in sol.levels] == [44, 176, 704]
    err = [lv["energy"] - ex["energy"] for lv in sol.levels]
    assert all(e > 0 for e in err) and abs(np.log2(err[1] / err[2]) - 2.0) < 0.05   # 2.03
    for name, want in (("energy", ex["energy"]), ("pressure_a", ex["pressure"]),
                       ("pressure_b", ex["pressure"])):
        true = abs(est.best(name) - want)
        assert true <= est.error(name) < 10 * true, name      # bars 5.2 and 5.7 x the errors
    assert abs(est.best("pressure_d")) <= est.error("pressure_d") < 0.1     # bar 0.025
    assert abs(sol.scene.terms[0].value(sol.scene) - ex["separation"]) <= 1e-11 * ex["separation"]
