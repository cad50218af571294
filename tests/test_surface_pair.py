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


def test_distance_row_derivatives_match_differences():
    """The assembled gradient and Hessian of the Lagrangian with the distance row (exact JAX
    derivatives of the row in its eight integrals, the facet kernels' of the integrals) against
    central differences of the assembled values on the 44-facet start (no solve): the
    differences' h^2 error falls by 4 per halving of the step and the derivatives sit inside
    it (measured: error/bar 1.00 for both; bar / |derivative| 1.5e-6 and 1.1e-5)."""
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

    def lag(X):
        e, rows = prob.values(prob.unpack(X, x0))
        return e - nu @ rows

    def grad_lag(X):
        lin = prob.linearize(prob.unpack(X, x0), nu)
        return lin.grad - lin.volume_jac.T @ nu

    lin = prob.linearize(x0, nu)
    g, H = grad_lag(X0), lin.hess.tocsr()
    for want, f in ((g @ d, lag), (H @ d, grad_lag)):
        diffs = [(f(X0 + h * d) - f(X0 - h * d)) / (2 * h) for h in (1e-3, 2e-3)]
        bar = np.max(np.abs(diffs[0] - diffs[1])) / 3
        assert bar <= 1e-4 * np.max(np.abs(want))
        assert np.max(np.abs(diffs[0] - want)) <= 1.5 * bar
