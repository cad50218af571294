"""Gradients and Hessians of every energy term against central finite differences."""

import numpy as np
import pytest

from lisfem._jax import jax, jnp
from lisfem.assembly import Problem
from lisfem.elements import AxisymmetricSegment, StringSegment
from lisfem.scene import Body, LevelSet, PointTerm, Scene, coordinate_x, disc_area

RNG = np.random.default_rng(7)


def fd_grad(f, q, h=1e-6):
    g = np.zeros_like(q)
    for i in range(len(q)):
        e = np.zeros_like(q)
        e[i] = h
        g[i] = (f(q + e) - f(q - e)) / (2 * h)
    return g


def fd_hess(grad, q, h=1e-6):
    H = np.zeros((len(q), len(q)))
    for i in range(len(q)):
        e = np.zeros_like(q)
        e[i] = h
        H[:, i] = (grad(q + e) - grad(q - e)) / (2 * h)
    return H


@pytest.mark.parametrize("element", [StringSegment, AxisymmetricSegment])
@pytest.mark.parametrize("term", ["measure", "content", "moment"])
def test_element_integrands_gradient_and_hessian(element, term):
    fn = getattr(element, term)

    def f(q):
        return float(fn(jnp.asarray(q[:2]), jnp.asarray(q[2:])))

    g_jax = jax.grad(lambda q: fn(q[:2], q[2:]))
    h_jax = jax.hessian(lambda q: fn(q[:2], q[2:]))
    for _ in range(3):
        q = RNG.uniform(0.2, 1.5, 4)
        np.testing.assert_allclose(np.asarray(g_jax(q)), fd_grad(f, q), rtol=1e-7, atol=1e-8)
        np.testing.assert_allclose(np.asarray(h_jax(q)),
                                   fd_hess(lambda x: np.asarray(g_jax(x)), q), rtol=1e-6, atol=1e-7)


def test_element_integrands_exact_values():
    """Exact segment integrals: length, frustum area, trapezoid area, cone volume."""
    p0, p1 = jnp.array([0.0, 1.0]), jnp.array([3.0, 5.0])
    assert float(StringSegment.measure(p0, p1)) == pytest.approx(5.0)
    assert float(StringSegment.content(p0, p1)) == pytest.approx(-3.0 * 3.0)  # -(1+5)/2 * 3
    # a cone: generating segment from the apex (0, h) to (R, 0); volume under it pi R^2 h / 3
    R, h = 2.0, 3.0
    a, b = jnp.array([0.0, h]), jnp.array([R, 0.0])
    assert float(AxisymmetricSegment.content(b, a)) == pytest.approx(np.pi * R * R * h / 3)
    assert float(AxisymmetricSegment.measure(a, b)) == pytest.approx(np.pi * R * np.hypot(R, h))
    # first moment of that cone: integral of z dV = pi R^2 h^2 / 12
    assert float(AxisymmetricSegment.moment(b, a)) == pytest.approx(np.pi * R * R * h * h / 12)


def _busy_scene(model):
    """A scene with every kind of term: tensions, two bodies, point energy and content,
    a curved level set, and gravity."""
    t = np.linspace(0.2, 2.8, 9)
    verts = np.column_stack([1.5 + np.cos(t), 0.8 + np.sin(t)]) * [1, 1.2]
    verts = verts + RNG.normal(0, 0.02, verts.shape)
    edges = np.column_stack([np.arange(8), np.arange(1, 9)])
    circle = LevelSet("circle", lambda x, y: (x - 1.5) ** 2 + (y - 0.8) ** 2 - 1.0)
    vc = [()] * 9
    vc[0] = (0,)
    bodies = (Body("a", tuple(range(5)), (1,) * 5, 1.0, density=2.0),
              Body("b", tuple(range(3, 8)), (-1,) * 5, 0.5, density=0.5))
    wet = coordinate_x if model == "string" else disc_area
    points = (PointTerm("wet", (8,), (0.7,), wet),
              PointTerm("content", (2, 4), (0.3, -0.2), lambda x, y: x * y * y, body="b"))
    return Scene(model=model, vertices=verts, edges=edges, tensions=RNG.uniform(0.5, 2, 8),
                 fixed=np.zeros(9, bool), vertex_constraints=tuple(vc), constraints=(circle,),
                 bodies=bodies, point_terms=points, gravity=9.81)


@pytest.mark.parametrize("model", ["string", "axisymmetric"])
def test_assembled_derivatives_match_finite_differences(model):
    """Energy gradient, volume Jacobian, constraint Jacobian and the sparse Lagrangian
    Hessian of a whole scene against central differences of the assembled values."""
    scene = _busy_scene(model)
    prob = Problem(scene)
    C0 = np.asarray(scene.vertices)
    X0 = prob.pack(C0)
    nu_b = np.array([0.8, -1.3])
    nu_c = RNG.normal(size=prob.m)
    lin = prob.linearize(C0, nu_b, nu_c)

    def vals(X):
        return prob.values(prob.unpack(X, C0))

    np.testing.assert_allclose(lin.grad, fd_grad(lambda X: vals(X)[0], X0), rtol=1e-7, atol=1e-8)
    for j in range(2):
        np.testing.assert_allclose(lin.volume_jac[j], fd_grad(lambda X: vals(X)[1][j], X0),
                                   rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(lin.cons_jac.toarray()[0], fd_grad(lambda X: vals(X)[2][0], X0),
                               rtol=1e-7, atol=1e-8)

    def lag_grad(X):
        li = prob.linearize(prob.unpack(X, C0), nu_b, nu_c)
        return li.grad - li.volume_jac.T @ nu_b - li.cons_jac.T @ nu_c

    np.testing.assert_allclose(lin.hess.toarray(), fd_hess(lag_grad, X0), rtol=1e-6, atol=1e-6)


def test_gravity_is_compiled_only_when_declared():
    s = _busy_scene("string")
    assert Problem(s).with_gravity
    from dataclasses import replace
    assert not Problem(replace(s, gravity=0.0)).with_gravity


def test_padding_contributes_nothing():
    """Padded (masked) edges and points add exactly zero: same energy at two bucket sizes."""
    from lisfem import assembly
    s = _busy_scene("string")
    e1, v1, c1 = Problem(s).values(np.asarray(s.vertices))
    old = assembly._MIN_BUCKET
    try:
        assembly._MIN_BUCKET = 512
        e2, v2, c2 = Problem(s).values(np.asarray(s.vertices))
    finally:
        assembly._MIN_BUCKET = old
    assert e1 == pytest.approx(e2, rel=1e-15)
    np.testing.assert_allclose(v1, v2, rtol=1e-15)
