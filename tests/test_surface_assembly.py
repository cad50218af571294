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


def test_fixed_vertices_are_not_unknowns_and_the_gauge_pins_what_remains():
    s = _bubble(fixed=np.arange(12) < 3)            # three vertices not on one line
    prob = SurfaceProblem(s)
    assert prob.n == 3 * 9
    assert len(prob.gauge_pins(s.vertices)) == 0
    # two fixed vertices leave the rotation about the line through them: one pin
    two = SurfaceProblem(_bubble(fixed=np.arange(12) < 2))
    assert len(two.null_rigid_modes(two.surface.vertices)) == 1
    assert len(two.gauge_pins(two.surface.vertices)) == 1
    # one vertex on a plane: its row stops one rigid motion, five remain
    v, f = icosahedron(0.8)
    plane = SurfaceConstraint("low", lambda x, y, z, xp: z - v[:, 2].min())
    low = int(np.argmin(v[:, 2]))
    s3 = Surface.from_triangles(v, f, constraints=(plane,),
                                vertex_constraints=[(0,) if i == low else () for i in range(12)])
    p3 = SurfaceProblem(s3)
    assert p3.m == 1 and len(p3.null_rigid_modes(v)) == 5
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


def test_rigid_modes_passed_at_one_state_are_not_tested_again_at_another():
    """null_rigid_modes' finite symmetry test is made once per problem for the same space of
    motions: the drop on a plane (two translations in it, the rotation about its normal) at
    its start, then at a state turned about the vertical and shifted along the plane, then
    at a state whose free vertices are perturbed: the motions are found at every state (as a
    fresh problem finds them there, with its own test), the test is made only at the first."""
    import math

    import lisfem

    surface = lisfem.sessile_drop("surface", volume=1.0, theta_young=math.pi / 2)
    prob = SurfaceProblem(surface)
    calls = []
    real = prob._is_symmetry
    prob._is_symmetry = lambda *a, **k: calls.append(1) or real(*a, **k)
    x = surface.vertices
    a = 0.3
    turn = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    moved = x @ turn.T + np.array([0.2, -0.1, 0.0])
    rng = np.random.default_rng(5)
    bumpy = x + 0.02 * rng.uniform(-1, 1, x.shape) * np.array([1, 1, 0])   # stays on z = 0
    tested = []
    for state in (x, moved, bumpy):
        null = prob.null_rigid_modes(state)
        tested.append(len(calls))
        fresh = SurfaceProblem(surface).null_rigid_modes(state)
        assert null.shape == fresh.shape == (3, 6)
        # the same space of motions (orthonormal rows: the projectors agree)
        assert np.abs(null.T @ null - fresh.T @ fresh).max() < 1e-9
    assert tested == [3, 3, 3]


def test_kernels_have_disk_cache_keys():
    # a key makes the kernel cache store the compiled executable (lisfem.runtime.kernels)
    for sym in (False, True):
        for grav in (False, True):
            assert facet_kernel(sym, grav).key == ("surface facet", sym, grav)
            assert facet_first_kernel(sym, grav).key == ("surface facet first", sym, grav)


def test_walls_and_content_integrals_are_refused_by_name():
    # walls are implemented now (tests/test_surface_walls.py): a wall pair is no row until
    # it is active; CONTENT integrals are assembled on walls too (Surface Evolver's rule: on
    # the edges that carry the wall, tests/test_surface_walls_angles.py); what is refused by
    # name is a contact energy whose border edges run both ways
    v, f = icosahedron()
    wall = SurfaceConstraint("floor", lambda x, y, z, xp: z + 2.0, side=1)
    s = Surface.from_triangles(v, f, constraints=(wall,),
                               vertex_constraints=[(0,)] + [()] * 11)
    prob = SurfaceProblem(s)
    assert prob.m == 0 and prob.n_walls == 1
    c, g = prob.wall_values(v)
    assert c[0] == pytest.approx(v[0, 2] + 2.0, rel=1e-15) and tuple(g[0]) == (0.0, 0.0, 1.0)
    assert SurfaceProblem(s, active_walls=[(0, 0)]).m == 1
    with pytest.raises(ValueError, match="active wall"):
        SurfaceProblem(s, active_walls=[(1, 0)])
    from lisfem.mesh.start_shapes import open_cube, reverse_edges
    drop = open_cube(1.0, 60.0)
    SurfaceProblem(drop)                          # mound.fe's contact edges: one direction
    bottom = [e for e, cs in enumerate(drop.edge_constraints) if cs]
    with pytest.raises(ValueError, match="constraint 'z = 0': its ENERGY edges on the border "
                                         "run both ways"):
        SurfaceProblem(reverse_edges(drop, bottom[:1]))


def test_folded_edges_and_angles():
    v, f = icosahedron()
    s = Surface.from_triangles(v, f)
    prob = SurfaceProblem(s)
    assert len(prob.folded_edges(v)) == 0
    assert abs(prob.min_angle_deg(v) - 60.0) < 1e-9       # equilateral facets
    w = v.copy()
    w[0] = -2.0 * w[0]                                     # a vertex pushed through the centre
    assert len(prob.folded_edges(w)) > 0


def _constrained_bubble():
    """The perturbed bubble with a curved level set (a sphere, nonzero Hessian) on four
    vertices and its ENERGY field on six edges (values off the level set: only derivatives are
    checked)."""
    def ball(x, y, z, xp):
        return x * x + 2.0 * y * y + z * z - 1.0

    def field(x, y, z, xp):
        return (-0.7 * y, x * z, y * y)

    s = _bubble()
    con = SurfaceConstraint("ball", ball, energy=field)
    return Surface.from_triangles(
        s.vertices, s.facet_vertices, bodies=s.bodies, constraints=(con,),
        vertex_constraints=[(0,) if i < 4 else () for i in range(s.n_vertices)],
        edge_constraints=[(0,) if e < 6 else () for e in range(s.n_edges)])


def test_constraint_rows_and_edge_energy_against_central_differences():
    s = _constrained_bubble()
    prob = SurfaceProblem(s)
    assert prob.m == 4
    X = prob.pack(s.vertices)
    nu, mu = np.array([0.9]), np.array([0.3, -0.5, 0.8, 0.2])
    lin = prob.linearize(s.vertices, nu, mu)
    C = lin.cons_jac.toarray()
    H = lin.hess.toarray()

    def lagrangian_grad(l):
        return l.grad - nu[0] * l.volume_jac[0] - l.cons_jac.toarray().T @ mu

    fd_g, fd_c, fd_h = np.zeros(prob.n), np.zeros((4, prob.n)), np.zeros((prob.n, prob.n))
    for k in range(prob.n):
        dX = np.zeros(prob.n)
        dX[k] = EPS
        xp_, xm_ = prob.unpack(X + dX), prob.unpack(X - dX)
        fd_g[k] = (prob.values(xp_)[0] - prob.values(xm_)[0]) / (2 * EPS)
        fd_c[:, k] = (prob.constraint_values(xp_) - prob.constraint_values(xm_)) / (2 * EPS)
        fd_h[:, k] = (lagrangian_grad(prob.linearize(xp_, nu, mu))
                      - lagrangian_grad(prob.linearize(xm_, nu, mu))) / (2 * EPS)
    # measured, relative to the largest entry: gradient 2.6e-9, Hessian 2.8e-9; the level set
    # is quadratic (its central differences exact but for round-off, measured 2.7e-13: 1e-10
    # bounds the round-off)
    assert np.abs(fd_g - lin.grad).max() < 1e-8 * np.abs(lin.grad).max()
    assert np.abs(fd_c - C).max() < 1e-10 * np.abs(C).max()
    assert np.abs(fd_h - H).max() < 1e-8 * np.abs(H).max()
    # the edge energy is in the energy: the sum over the six edges of integral w . dl, by
    # Simpson's rule (exact here: w . dl is a quadratic in the edge parameter), independent of
    # the kernel's Gauss-Legendre rule; equal but for round-off (1e-12 bounds it)
    x = s.vertices
    edge_sum = 0.0
    for a, b in s.edges[:6]:
        vals = []
        for t in (0.0, 0.5, 1.0):
            p = x[a] + t * (x[b] - x[a])
            vals.append(np.dot([-0.7 * p[1], p[0] * p[2], p[1] ** 2], x[b] - x[a]))
        edge_sum += (vals[0] + 4 * vals[1] + vals[2]) / 6.0
    plain = SurfaceProblem(_bubble()).values(x)[0]
    assert abs(edge_sum) > 0.01
    assert abs(prob.values(x)[0] - plain - edge_sum) < 1e-12 * plain


def test_hessian_pattern_found_once_serves_every_state():
    """The Hessian's sparsity pattern is found at a problem's first linearisation and each
    later one only sums its values into it (``SurfaceProblem._hessian_csr``). At a second
    state (every vertex moved by 0.05) the Hessian (facets, the level set's rows and the edge
    energy) is canonical CSR on the first one's pattern, and its product with random
    directions is the central difference of the Lagrangian's gradient there. Measured, three
    directions: 8.0e-8 of the largest entry of the product (seeds 3-5 of the state: up to
    1.1e-7; truncation EPS^2 along a direction of length ~10; bound 4e-7)."""
    s = _constrained_bubble()
    prob = SurfaceProblem(s)
    nu, mu = np.array([0.9]), np.array([0.3, -0.5, 0.8, 0.2])
    first = prob.linearize(s.vertices, nu, mu).hess
    rng = np.random.default_rng(2)
    x1 = s.vertices + 0.05 * rng.normal(size=s.vertices.shape)
    lin = prob.linearize(x1, nu, mu)
    H = lin.hess
    assert H.format == "csr" and H.has_canonical_format
    assert np.array_equal(H.indptr, first.indptr) and np.array_equal(H.indices, first.indices)

    def lagrangian_grad(l):
        return l.grad - nu[0] * l.volume_jac[0] - l.cons_jac.toarray().T @ mu

    X = prob.pack(x1)
    for _ in range(3):
        d = rng.normal(size=prob.n)
        fd = (lagrangian_grad(prob.linearize(prob.unpack(X + EPS * d), nu, mu))
              - lagrangian_grad(prob.linearize(prob.unpack(X - EPS * d), nu, mu))) / (2 * EPS)
        Hd = H @ d
        assert np.abs(fd - Hd).max() < 4e-7 * np.abs(Hd).max()


_SURFACE_SOLVER = """
import json
import lisfem
from lisfem.runtime import kernels as _jax
sol = lisfem.minimize(lisfem.free_bubble("surface", resolution=1))
print(json.dumps(dict(energy=sol.energy.hex(), x=[float(a).hex() for a in sol.x.ravel()],
                      pressure=sol.pressures["bubble"].hex(), success=sol.success,
                      compiled=_jax.stats.compiled, loaded=_jax.stats.loaded)))
"""


@pytest.mark.slow
def test_surface_kernels_come_from_the_disk_cache_bit_for_bit(tmp_path):
    """Two fresh processes solve the bubble: the first compiles the facet kernels and stores
    them, the second loads every one (none compiled) and gets the same numbers bit for bit."""
    import json
    from helpers import run_python

    script = tmp_path / "solve.py"
    script.write_text(_SURFACE_SOLVER)
    env = dict(LISFEM_KERNEL_CACHE_DIR=str(tmp_path / "kernels"), LISFEM_KERNEL_CACHE="1")

    def run():
        p = run_python(str(script), env=env)
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout.strip().splitlines()[-1])

    first, second = run(), run()
    assert first["success"] and first["compiled"] > 0 and first["loaded"] == 0
    assert second["compiled"] == 0 and second["loaded"] == first["compiled"]
    assert {k: first[k] for k in ("energy", "x", "pressure")} == \
        {k: second[k] for k in ("energy", "x", "pressure")}


def _triangle_soup(n, rng):
    """``(3 n, 3)`` corners of ``n`` separate, well-shaped triangles (a unit right triangle
    each, perturbed by 0.1 and moved about)."""
    base = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    tri = base[None] + 0.1 * rng.normal(size=(n, 3, 3)) + rng.normal(size=(n, 1, 3))
    return tri.reshape(3 * n, 3)


def test_facet_batch_follows_the_mesh_across_batch_boundaries():
    """The facet kernels run on a batch sized to the mesh (``facet_batch``: 32, 48, 64, 96, ...),
    one compiled shape per batch. Problems of 33, 31, 96, 32 and again 33 facets (one past a
    batch's size, one below it, at it; growing and shrinking; batches 48, 32, 96, of which the
    solves' 24- and 96-facet levels use 32 and 96) are evaluated in that order: each energy is
    the NumPy sum of its facet areas and each derivative the central difference of the
    assembled energy, on the LAST facet too, so a kernel left over from a smaller batch (its
    facets past the old batch dropped) or a larger one would fail. Measured (seeds 11-15):
    energies within 2.2e-16 relative of the NumPy sums (1e-12 is the module's round-off bound
    for sums of areas); gradients within 1.4e-9 of the largest entry, Hessian-vector products
    within 2.7e-7 of theirs (truncation EPS^2; bounds 6e-9 and 1e-6)."""
    from lisfem.assembly.surface_problem import FACET_BATCH_MIN, facet_batch

    assert [facet_batch(n) for n in (1, 32, 33, 48, 49, 96, 97, 1536, 1537)] == \
        [FACET_BATCH_MIN, 32, 48, 48, 64, 96, 128, 1536, 2048]
    rng = np.random.default_rng(11)
    for n in (33, 31, 96, 32, 33):
        v = _triangle_soup(n, rng)
        f = np.arange(3 * n).reshape(n, 3)
        s = Surface.from_triangles(v, f)
        prob = SurfaceProblem(s)
        assert prob.nk == facet_batch(n) >= n
        p = v[f]
        area = facets.area(p[:, 0], p[:, 1], p[:, 2]).sum()
        np.testing.assert_allclose(prob.values(v)[0], area, rtol=1e-12)
        lin = prob.linearize(v, np.zeros(0))
        np.testing.assert_allclose(lin.energy, area, rtol=1e-12)
        X = prob.pack(v)
        d = rng.normal(size=prob.n)
        for k in (0, prob.n - 1):            # the first facet's unknown and the last one's
            dX = np.zeros(prob.n)
            dX[k] = EPS
            fd = (prob.values(prob.unpack(X + dX))[0]
                  - prob.values(prob.unpack(X - dX))[0]) / (2 * EPS)
            assert abs(fd - lin.grad[k]) < 6e-9 * np.abs(lin.grad).max()
        fd_h = (prob.linearize(prob.unpack(X + EPS * d), np.zeros(0)).grad
                - prob.linearize(prob.unpack(X - EPS * d), np.zeros(0)).grad) / (2 * EPS)
        Hd = lin.hess @ d
        assert np.abs(fd_h - Hd).max() < 1e-6 * np.abs(Hd).max()


def test_edge_and_level_set_kernels_are_keyed_by_their_formula():
    """The constraint edge integrands' and level-set formulas' kernels are kept on disk under
    their formula's identity (code and closure values, lisfem.runtime.kernels.
    function_identity): the same builder twice gives one key, another contact angle (another
    constant in the integrand's closure) another key and other numbers, the values-only kernel
    its own key; a formula outside the package or closing over an array gets none (compiled
    per process, never stored), as does a datafile's formula (an object, not a function)."""
    from math import radians

    from helpers import ROOT

    import lisfem
    from lisfem.assembly.surface_problem import edge_energy_kernel, level_set_kernel

    def plane(deg):
        s = lisfem.sessile_drop("surface", theta_young=radians(deg))
        return s.constraints[0]

    a, b, c = plane(60), plane(60), plane(120)
    assert a.energy is not b.energy                                   # two builder calls
    ka, kb, kc = (edge_energy_kernel(p.energy, 4) for p in (a, b, c))
    assert ka.key is not None and ka.key == kb.key and ka.key != kc.key
    assert edge_energy_kernel(a.energy, 4, False).key not in (None, ka.key)
    assert edge_energy_kernel(a.energy, 3).key != ka.key               # another rule
    assert level_set_kernel(a.formula).key == level_set_kernel(c.formula).key is not None
    # the integrand -tension (-cos theta) y dx on the edge (0, 1, 0) -> (1, 1, 0) integrates
    # to cos(theta) (constant along the edge: Gauss-Legendre exact but for round-off, measured
    # 0 for both kernels; 1e-12 bounds the round-off of a 4-point sum)
    q = np.zeros((8, 6))
    q[:, 1], q[:, 3], q[:, 4] = 1.0, 1.0, 1.0
    for p, kern, deg in ((a, ka, 60), (c, kc, 120)):
        for f in (np.asarray(edge_energy_kernel(p.energy, 4, False)(q)),
                  np.asarray(kern(q)[0])):
            assert f == pytest.approx(np.cos(radians(deg)), rel=1e-12)
    arr = np.array([1.0])
    assert level_set_kernel(lambda x, y, z, xp: z - arr[0]).key is None   # an array: no key
    assert level_set_kernel(lambda x, y, z, xp: z).key is None           # not the package's
    from lisfem.evolver.datafile import load_datafile
    dump = load_datafile(ROOT / "tests" / "fe_files" / "soapfilm" / "sphere_gogo.dmp").surface
    assert level_set_kernel(dump.constraints[0].formula).key is None      # a datafile's object


_SESSILE_SOLVER = """
import json, math, sys
import lisfem
from lisfem.runtime import kernels as _jax
from lisfem.solver import surface_driver
drop = lisfem.sessile_drop("surface", theta_young=math.radians(float(sys.argv[1])))
sol = surface_driver.minimize(drop, refinements=1)
print(json.dumps(dict(energy=sol.energy.hex(), x=[float(a).hex() for a in sol.x.ravel()],
                      success=sol.success, compiled=_jax.stats.compiled,
                      loaded=_jax.stats.loaded)))
"""


@pytest.mark.slow
def test_contact_kernels_from_the_disk_cache_are_never_another_angles(tmp_path):
    """A sessile surface drop (its plane's level set and contact-energy integrand are kernels
    keyed by their formula) solved in fresh processes: the second at the same angle loads every
    kernel (none compiled) and gets the first's numbers bit for bit; another angle compiles its
    own contact-energy kernels (the cached ones hold the other angle's constant) and gets the
    numbers of a process with an empty cache, bit for bit."""
    import json
    from helpers import run_python

    script = tmp_path / "solve.py"
    script.write_text(_SESSILE_SOLVER)

    def run(deg, folder):
        env = dict(LISFEM_KERNEL_CACHE_DIR=str(tmp_path / folder), LISFEM_KERNEL_CACHE="1")
        p = run_python(str(script), str(deg), env=env)
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout.strip().splitlines()[-1])

    first, second = run(70, "k"), run(70, "k")
    # (the first process may load what it stored itself: equal formulas, one key)
    assert first["success"] and first["compiled"] > 0
    assert second["compiled"] == 0 and second["loaded"] == first["compiled"] + first["loaded"]
    assert (first["energy"], first["x"]) == (second["energy"], second["x"])
    other, fresh = run(110, "k"), run(110, "empty")
    assert other["success"] and 0 < other["compiled"] < first["compiled"]
    assert (other["energy"], other["x"]) == (fresh["energy"], fresh["x"])
    assert other["energy"] != first["energy"]
