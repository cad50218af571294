"""The surface model's assembly (lisfem.assembly.surface_problem): the per-facet kernels against
lisfem.model.facets' NumPy values and against central finite differences, the assembled
gradients, volume Jacobians and Hessians against finite differences of the assembled values, and
the refusals.

Finite differences use the step ``EPS = 1e-4`` so that their truncation error (~EPS^2 times the
third derivatives, measured 1e-10 .. 1e-8 here) dominates their round-off (~1e-16 / EPS = 1e-12)
by far; each tolerance sits 3-5x above the error measured with it (quoted beside it).
"""

import numpy as np
import pytest

from lisfem.assembly.problem import kernel_size
from lisfem.assembly.surface_problem import SurfaceProblem, facet_first_kernel, facet_kernel
from lisfem.model import facets
from lisfem.model.surface import Surface, SurfaceBody, SurfaceConstraint

EPS = 1e-4


def icosahedron(radius=1.0):
    t = (1.0 + 5 ** 0.5) / 2.0
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]])
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]])
    return radius * v / np.linalg.norm(v, axis=1, keepdims=True), f


def _random_facets(n=40, seed=3):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 9)) + np.array([0, 0, 1.0] * 3)


def _args(q, tension=1.3, w_grav=0.7, w_content=0.4):
    nk = kernel_size(len(q))
    pad = np.zeros((nk, 9))
    pad[: len(q)] = q
    pad[len(q):] = [0, 0, 0, 1, 0, 0, 0, 1, 0]
    return pad, np.full(nk, tension), np.full(nk, w_grav), np.full(nk, w_content)


@pytest.mark.parametrize("symmetric", [False, True])
def test_facet_kernel_values_are_the_numpy_formulas(symmetric):
    q = _random_facets()
    pad, t, wg, wc = _args(q)
    e, _, c, _, _ = (np.asarray(a)[: len(q)] for a in facet_kernel(symmetric, True)(pad, t, wg, wc))
    p0, p1, p2 = q[:, 0:3], q[:, 3:6], q[:, 6:9]
    content = facets.symmetric_content if symmetric else facets.content
    # the same expressions in NumPy and JAX: equal up to round-off (measured <= 4e-16 relative);
    # 1e-12 is far above that and far below any wrong formula (an O(1) difference)
    np.testing.assert_allclose(e, 1.3 * facets.area(p0, p1, p2) + 0.7 * facets.moment(p0, p1, p2),
                               rtol=1e-12)
    np.testing.assert_allclose(c, content(p0, p1, p2), rtol=1e-12, atol=1e-14)
    e1, c1, _ = (np.asarray(a)[: len(q)] for a in facet_first_kernel(symmetric, True)(pad, t, wg))
    np.testing.assert_allclose(e1, e, rtol=1e-12)
    np.testing.assert_allclose(c1, c, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("symmetric", [False, True])
def test_facet_kernel_derivatives_against_central_differences(symmetric):
    q = _random_facets(12)
    kern = facet_kernel(symmetric, True)
    pad, t, wg, wc = _args(q)
    _, ge, _, gc, hl = (np.asarray(a)[: len(q)] for a in kern(pad, t, wg, wc))
    fd_ge, fd_gc, fd_h = np.zeros_like(ge), np.zeros_like(gc), np.zeros_like(hl)
    for k in range(9):
        dq = np.zeros(9)
        dq[k] = EPS
        plus = [np.asarray(a)[: len(q)] for a in kern(*_args(q + dq))]
        minus = [np.asarray(a)[: len(q)] for a in kern(*_args(q - dq))]
        fd_ge[:, k] = (plus[0] - minus[0]) / (2 * EPS)
        fd_gc[:, k] = (plus[2] - minus[2]) / (2 * EPS)
        # the Lagrangian's gradient is ge - w_content gc
        fd_h[:, :, k] = ((plus[1] - 0.4 * plus[3]) - (minus[1] - 0.4 * minus[3])) / (2 * EPS)
    # measured, relative to the largest entry: energy gradient 8.1e-9, Hessian 7.1e-8; the
    # content is linear in each single coordinate, so its central difference is exact but for
    # round-off (measured 2.3e-12 ~ 1e-16 / EPS): 1e-10 bounds that round-off, any formula
    # error would be O(1)
    assert np.abs(fd_ge - ge).max() < 3e-8 * np.abs(ge).max()
    assert np.abs(fd_gc - gc).max() < 1e-10 * np.abs(gc).max()
    assert np.abs(fd_h - hl).max() < 2.5e-7 * np.abs(hl).max()


def _bubble(radius=0.8, **kw):
    v, f = icosahedron(radius)
    v = v + np.array([0.1, -0.2, 0.3])
    v = v + 0.03 * np.random.default_rng(5).normal(size=v.shape)
    bodies = kw.pop("bodies", (SurfaceBody("b", range(len(f)), (1,) * len(f), target=1.0,
                                           density=2.0),))
    return Surface.from_triangles(v, f, bodies=bodies, **kw)


@pytest.mark.parametrize("symmetric", [False, True])
def test_assembled_values_match_the_surface_geometry(symmetric):
    s = _bubble(symmetric_content=symmetric, facet_tension=np.linspace(0.5, 1.5, 20))
    prob = SurfaceProblem(s)
    e, vols = prob.values(s.vertices, all_bodies=True)
    np.testing.assert_allclose(e, s.total_area(), rtol=1e-12)     # no gravity: G = 0
    np.testing.assert_allclose(vols, s.body_volumes(), rtol=1e-12)
    lin = prob.linearize(s.vertices, [0.0])
    np.testing.assert_allclose(lin.energy, e, rtol=1e-12)
    np.testing.assert_allclose(lin.volumes, vols, rtol=1e-12)


def test_gravity_and_prescribed_pressure_in_the_energy():
    v, f = icosahedron(0.8)
    body = SurfaceBody("b", range(20), (1,) * 20, density=2.0, pressure=1.5)
    s = Surface.from_triangles(v + [0, 0, 1.0], f, bodies=(body,), gravity=0.5)
    prob = SurfaceProblem(s)
    p = s.vertices[s.facet_vertices]
    moment = facets.moment(p[:, 0], p[:, 1], p[:, 2]).sum()
    expected = s.total_area() + 0.5 * 2.0 * moment - 1.5 * s.body_volumes()[0]
    np.testing.assert_allclose(prob.values(s.vertices)[0], expected, rtol=1e-12)
    assert len(prob.targets) == 0                # a prescribed pressure is no constraint row
    # integral z dV of the body = V z_centroid for this convex body: positive, above z = 0
    assert moment > 0


@pytest.mark.parametrize("gravity", [0.0, 0.8])
def test_assembled_derivatives_against_central_differences(gravity):
    s = _bubble(gravity=gravity)
    prob = SurfaceProblem(s)
    X = prob.pack(s.vertices)
    nu = np.array([0.9])
    lin = prob.linearize(s.vertices, nu)
    H = lin.hess.toarray()
    fd_g, fd_j, fd_h = np.zeros(prob.n), np.zeros(prob.n), np.zeros((prob.n, prob.n))
    for k in range(prob.n):
        dX = np.zeros(prob.n)
        dX[k] = EPS
        ep, vp, _ = prob.values(prob.unpack(X + dX), derivatives=True)
        em, vm, _ = prob.values(prob.unpack(X - dX), derivatives=True)
        fd_g[k] = (ep - em) / (2 * EPS)
        fd_j[k] = (vp[0] - vm[0]) / (2 * EPS)
        lp = prob.linearize(prob.unpack(X + dX), nu)
        lm = prob.linearize(prob.unpack(X - dX), nu)
        fd_h[:, k] = ((lp.grad - nu[0] * lp.volume_jac[0])
                      - (lm.grad - nu[0] * lm.volume_jac[0])) / (2 * EPS)
    # measured, relative to the largest entry: gradient 3.5e-9 (G = 0) and 2.7e-9, Hessian
    # 5.8e-9 and 4.9e-9; the volume Jacobian 3.5e-12 (exact central difference but for
    # round-off, as in the kernel test: 1e-10 bounds the round-off)
    assert np.abs(fd_g - lin.grad).max() < 1.5e-8 * np.abs(lin.grad).max()
    assert np.abs(fd_j - lin.volume_jac[0]).max() < 1e-10 * np.abs(lin.volume_jac).max()
    assert np.abs(fd_h - H).max() < 2.5e-8 * np.abs(H).max()


def test_fixed_vertices_are_not_unknowns_and_no_gauge():
    s = _bubble(fixed=np.arange(12) < 2)
    prob = SurfaceProblem(s)
    assert prob.n == 3 * 10
    assert len(prob.gauge_pins(s.vertices)) == 0
    free = SurfaceProblem(_bubble())
    x = free.surface.vertices
    modes = free.rigid_modes(x)
    assert modes.shape == (6, 36) and np.linalg.matrix_rank(modes) == 6
    pins = free.gauge_pins(x)
    # six unknowns on which the rigid motions are independent: pinning them removes all six
    assert len(set(pins.tolist())) == 6
    assert np.linalg.matrix_rank(modes[:, pins]) == 6
    # the energy and volume gradients are orthogonal to the rigid motions (invariance): the
    # translations exactly up to round-off, the rotations too (measured 1e-16 of |g|)
    lin = free.linearize(x, [0.0])
    for row in (lin.grad, lin.volume_jac[0]):
        assert np.abs(modes @ row).max() < 1e-12 * np.linalg.norm(row)


def test_kernels_have_disk_cache_keys():
    # a key makes the kernel cache store the compiled executable (lisfem.runtime.kernels)
    for sym in (False, True):
        for grav in (False, True):
            assert facet_kernel(sym, grav).key == ("surface facet", sym, grav)
            assert facet_first_kernel(sym, grav).key == ("surface facet first", sym, grav)


def test_constraints_are_refused_by_name():
    v, f = icosahedron()
    plane = SurfaceConstraint("floor", lambda x, y, z, xp: z + 2.0)
    s = Surface.from_triangles(v, f, constraints=(plane,),
                               vertex_constraints=[(0,)] + [()] * 11)
    with pytest.raises(NotImplementedError, match="'floor'"):
        SurfaceProblem(s)


def test_folded_edges_and_angles():
    v, f = icosahedron()
    s = Surface.from_triangles(v, f)
    prob = SurfaceProblem(s)
    assert len(prob.folded_edges(v)) == 0
    assert abs(prob.min_angle_deg(v) - 60.0) < 1e-9       # equilateral facets
    w = v.copy()
    w[0] = -2.0 * w[0]                                     # a vertex pushed through the centre
    assert len(prob.folded_edges(w)) > 0
