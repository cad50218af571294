"""Gradients and Hessians of every energy term against central finite differences."""

import numpy as np
import pytest

from lisfem.runtime.kernels import jax, jnp
from lisfem.assembly.problem import Problem
from lisfem.model.elements import AxisymmetricSegment, StringSegment
from lisfem.model.scene import Scene, coordinate_x, disc_area
from lisfem.model.builtin_terms import Body, LevelSet, PointTerm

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
    assert float(StringSegment.measure(p0, p1)) == pytest.approx(5.0, rel=1e-15)
    assert float(StringSegment.content(p0, p1)) == pytest.approx(-3.0 * 3.0, rel=1e-15)
    # a cone: generating segment from the apex (0, h) to (R, 0); volume under it pi R^2 h / 3
    R, h = 2.0, 3.0
    a, b = jnp.array([0.0, h]), jnp.array([R, 0.0])
    assert float(AxisymmetricSegment.content(b, a)) == pytest.approx(np.pi * R * R * h / 3,
                                                                     rel=1e-14)
    assert float(AxisymmetricSegment.measure(a, b)) == pytest.approx(np.pi * R * np.hypot(R, h),
                                                                     rel=1e-14)
    # first moment of that cone: integral of z dV = pi R^2 h^2 / 12
    assert float(AxisymmetricSegment.moment(b, a)) == pytest.approx(np.pi * R * R * h * h / 12,
                                                                    rel=1e-14)


# the integrals along the segment p(t) = p0 + t (p1 - p0), by 6-point Gauss-Legendre (exact for
# the polynomials of degree <= 11 these are): an evaluation independent of lisfem.model.elements
_T, _W = np.polynomial.legendre.leggauss(6)
_T, _W = (_T + 1) / 2, _W / 2


def _quad(p0, p1, integrand):
    x = p0[0] + _T * (p1[0] - p0[0])
    y = p0[1] + _T * (p1[1] - p0[1])
    return float(np.sum(_W * integrand(x, y)))


def _reference(element, term, p0, p1):
    dx, dy = p1[0] - p0[0], p1[1] - p0[1]
    L = np.hypot(dx, dy)
    if element is StringSegment:
        f = {"measure": lambda x, y: L + 0 * x, "content": lambda x, y: -y * dx,
             "moment": lambda x, y: -y * y / 2 * dx}[term]
    else:
        f = {"measure": lambda x, y: 2 * np.pi * x * L,            # integral of 2 pi r ds
             "content": lambda x, y: -2 * np.pi * x * y * dx,      # integral of -2 pi r z dr
             "moment": lambda x, y: -np.pi * x * y * y * dx}[term]  # integral of -pi r z^2 dr
    return _quad(p0, p1, f)


@pytest.mark.parametrize("element", [StringSegment, AxisymmetricSegment])
@pytest.mark.parametrize("term", ["measure", "content", "moment"])
def test_element_integrands_equal_independent_quadrature_to_1e14(element, term):
    """Every integrand, at points where each of its terms matters (signs, x0 or y0 near 0,
    long and short segments), equals Gauss-Legendre quadrature of its definition to 1e-14
    relative: a bias of 1e-7 in any coefficient fails."""
    fn = getattr(element, term)
    rng = np.random.default_rng(13)
    pts = [rng.uniform(-2, 2, 4) for _ in range(40)] + [
        np.array([0.0, 1.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0, 1.0]),
        np.array([0.3, 2.0, 2.5, 0.1]), np.array([1.0, 1.0, 1.0 + 1e-3, 1.0 - 2e-3])]
    for q in pts:
        if element is AxisymmetricSegment:
            q = q.copy()
            q[0], q[2] = abs(q[0]), abs(q[2])     # radii
        p0, p1 = q[:2], q[2:]
        got = float(fn(jnp.asarray(p0), jnp.asarray(p1)))
        want = _reference(element, term, p0, p1)
        scale = _quad(p0, p1, lambda x, y: np.abs(x) * 0 + 1.0) * max(1.0, np.max(np.abs(q))) ** 3
        assert abs(got - want) <= 1e-14 * max(abs(want), 1e-3 * scale), (q, got, want)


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
    from lisfem.assembly import problem as assembly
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


def _reference_lagrangian(scene, nu_b, nu_c):
    """Energy, volumes, constraints and the Lagrangian of a scene, written directly from the
    element integrands and the scene's data (not through lisfem.assembly.problem)."""
    from lisfem.model.elements import element_for
    el = element_for(scene.model)
    E = np.asarray(scene.edges)
    t = jnp.asarray(scene.tensions)

    def parts(X):
        C = X.reshape(-1, 2)
        p0, p1 = C[E[:, 0]], C[E[:, 1]]
        meas = jax.vmap(el.measure)(p0, p1)
        cont = jax.vmap(el.content)(p0, p1)
        mom = jax.vmap(el.moment)(p0, p1)
        energy = jnp.sum(t * meas)
        vols = []
        for b in scene.bodies:
            s = jnp.asarray(b.signs, dtype=float)
            idx = np.asarray(b.edges)
            vols.append(jnp.sum(s * cont[idx]))
            energy = energy + scene.gravity * b.density * jnp.sum(s * mom[idx])
        vols = jnp.stack(vols)
        for pt in scene.point_terms:
            val = sum(w * pt.func(C[i, 0], C[i, 1]) for i, w in zip(pt.vertices, pt.weights))
            if pt.body is None:
                energy = energy + val
            else:
                j = [b.name for b in scene.bodies].index(pt.body)
                vols = vols.at[j].add(val)
        press = jnp.asarray([0.0 if b.pressure is None else b.pressure for b in scene.bodies])
        energy = energy - jnp.sum(press * vols)
        cons = jnp.stack([scene.constraints[c].formula(C[v, 0], C[v, 1])
                          for v, cs in enumerate(scene.vertex_constraints) for c in cs])
        return energy, vols, cons

    free = np.array([b.pressure is None for b in scene.bodies])

    def lagrangian(X):
        e, v, c = parts(X)
        return e - jnp.dot(jnp.asarray(nu_b), v[free]) - jnp.dot(jnp.asarray(nu_c), c)

    return parts, lagrangian, free


@pytest.mark.parametrize("model", ["string", "axisymmetric"])
@pytest.mark.parametrize("prescribed", [False, True])
def test_assembly_equals_an_independent_lagrangian_to_1e13(model, prescribed):
    """The assembled energy, volumes, gradient, volume Jacobian and Lagrangian Hessian equal
    JAX derivatives of the scene's energy written out directly (tight: round-off only, so a
    1e-7 bias in any assembled term fails)."""
    from dataclasses import replace
    scene = _busy_scene(model)
    if prescribed:     # body b at a prescribed pressure: its -P V term
        scene = replace(scene, bodies=(scene.bodies[0], replace(scene.bodies[1], pressure=0.4)))
    prob = Problem(scene)
    C0 = np.asarray(scene.vertices)
    nu_b = np.array([0.8, -1.3])[: len(prob.body_names)]
    nu_c = np.random.default_rng(3).normal(size=prob.m)
    lin = prob.linearize(C0, nu_b, nu_c)
    parts, lag, free = _reference_lagrangian(scene, nu_b, nu_c)
    X = jnp.asarray(C0.ravel())
    e, v, c = (np.asarray(a) for a in parts(X))

    def close(a, b, what):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        assert np.max(np.abs(a - b)) <= 1e-13 * max(1.0, np.max(np.abs(b))), what

    close(lin.energy, e, "energy")
    close(lin.all_volumes, v, "volumes")
    close(lin.cons, c, "constraints")
    close(lin.cons_jac.toarray(), jax.jacobian(lambda X: parts(X)[2])(X), "constraint Jacobian")
    e2, v2, _ = prob.values(C0, all_bodies=True)
    close(e2, e, "values() energy")
    close(v2, v, "values() volumes")
    close(lin.grad, jax.grad(lambda X: parts(X)[0])(X), "gradient")
    close(lin.volume_jac, jax.jacobian(lambda X: parts(X)[1][free])(X), "volume Jacobian")
    close(lin.hess.toarray(), jax.hessian(lag)(X), "Lagrangian Hessian")
