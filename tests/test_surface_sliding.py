"""Free vertices on parametric boundaries in the surface model: the curve parameter as the unknown
(lisfem/assembly/surface_boundary.py).

Independent references: central differences of the energy in the unknowns; the curves' own
points and parameters; the exact helicoid's area (closed form below) for a film whose edge
vertices slide along two straight rods; Surface Evolver 2.70 on cat_free.fe (cat.fe with its ring
vertices free) and its dump after ``hessian`` (cat_stable_hessian.dmp); energies along an
eigenvector (a saddle is seen in the energy values, not only in the Hessian).
"""

import math
import re
import subprocess
from dataclasses import replace

import numpy as np
import pytest

from helpers import ROOT, run_cli
from lisfem.assembly.surface_boundary import BoundarySurfaceProblem, surface_problem
from lisfem.assembly.surface_problem import SurfaceProblem
from lisfem.evolver.datafile import load_datafile
from lisfem.exact.reference import catenoid_bridge
from lisfem.mesh.triangles import refine
from lisfem.model.surface import Surface, SurfaceBoundary
from lisfem.solver import surface_driver
from lisfem.solver.tangential import tension_force_norm

SOAP = ROOT / "tests" / "fe_files" / "soapfilm"
#: the catenoid of neck 1 through rings of radius cosh(0.55) at z = +-0.55 (gogo4's parameters)
RMAX = math.cosh(0.55)


def _cat_free(refinements=1):
    s = load_datafile(SOAP / "cat_free.fe", parameters=dict(ZMAX=0.55, RMAX=RMAX)).surface
    for _ in range(refinements):
        s = refine(s)
    return s


def test_cat_free_fe_reads_every_ring_vertex_as_sliding():
    s = load_datafile(SOAP / "cat_free.fe").surface
    assert s.sliding_vertices.tolist() == list(range(12))
    assert not s.edge_fixed[s.edge_boundary >= 0].any()
    assert isinstance(surface_problem(s), BoundarySurfaceProblem)
    assert isinstance(surface_problem(load_datafile(SOAP / "cat.fe").surface), SurfaceProblem)


def test_sliding_unknowns_gradient_and_hessian_match_central_differences():
    # 96 facets, every ring vertex sliding (one unknown each: 24 parameters, 36 interior
    # vertices x 3); at a random state off the equilibrium. Step 1e-4: the differences'
    # truncation error (measured 1.8e-8 on the gradient, 6.7e-7 on the Hessian, |g| 0.67 and
    # |H| 4.2; both fall 11-fold at the step 3e-5, as h^2) is far above round-off (1e-12),
    # so the bound is machine-independent
    s = _cat_free()
    P = surface_problem(s)
    assert (P.n, P.inner.n) == (132, 180)
    rng = np.random.default_rng(7)
    X = P.pack(s.vertices) + 0.05 * rng.standard_normal(P.n)
    lin = P.linearize(P.unpack(X), np.zeros(0))
    eps = 1e-4
    E = [P.values(P.unpack(X + eps * e))[0] - P.values(P.unpack(X - eps * e))[0]
         for e in np.eye(P.n)]
    g_fd = np.array(E) / (2 * eps)
    cols = np.union1d(P._sl_y, np.arange(0, P.n, 5))      # every parameter, some coordinates
    H_fd = np.array([(P.linearize(P.unpack(X + eps * e), np.zeros(0)).grad
                      - P.linearize(P.unpack(X - eps * e), np.zeros(0)).grad) / (2 * eps)
                     for e in np.eye(P.n)[cols]])
    H = lin.hess.toarray()
    assert np.abs(g_fd - lin.grad).max() < 7e-8
    assert np.abs(H_fd - H[cols]).max() < 2.7e-6
    assert np.abs(H - H.T).max() < 1e-14 * np.abs(H).max() * 10


def test_sliding_vertices_stay_on_their_curves_and_refine_at_their_mean_parameter():
    s = _cat_free()
    P = surface_problem(s)
    X = P.pack(s.vertices)
    k = P.sliding
    X[P._sl_y] += np.linspace(-0.1, 0.1, len(k))          # slide every ring vertex
    c = P.unpack(X)
    moved = s.with_vertices(c)                             # the parameters follow
    p = moved.vertex_parameter[k]
    assert np.abs(p - X[P._sl_y]).max() < 1e-13
    ring_z = np.where(s.vertex_boundary[k] == 0, 0.55, -0.55)
    expect = np.stack([RMAX * np.cos(p), RMAX * np.sin(p), ring_z], axis=1)
    assert np.abs(c[k] - expect).max() < 1e-15 * 10
    assert np.abs(P.pack(c) - X).max() == 0.0               # pack finds the parameters
    # a state that was never unpacked (round-off moves off the curve): its nearest points
    off = c + 1e-13 * np.random.default_rng(1).standard_normal(c.shape)
    assert np.abs(P.pack(off)[P._sl_y] - X[P._sl_y]).max() < 1e-12     # measured 2.8e-13
    # refinement: each free ring edge's new vertex sits at its ends' mean parameter
    r = refine(moved)
    new = np.arange(moved.n_vertices, r.n_vertices)
    on = new[r.vertex_boundary[new] >= 0]
    assert len(on) == 24 and not r.fixed[on].any()
    for v in on.tolist():
        e = [i for i in range(moved.n_edges) if r.edges[i, 1] == v][0]
        a, b = moved.edges[e]
        mean = 0.5 * (moved.vertex_parameter[a] + moved.vertex_parameter[b])
        if abs(moved.vertex_parameter[a] - moved.vertex_parameter[b]) < math.pi:  # no wrap
            assert r.vertex_parameter[v] == pytest.approx(mean, abs=1e-15)
        assert np.abs(r.vertices[v] - r.boundaries[r.vertex_boundary[v]].point(
            r.vertex_parameter[v])).max() < 1e-15 * 10


def test_bunched_sliding_vertices_are_named():
    s = _cat_free(0)
    P = surface_problem(s)
    assert P.bunching(s.vertices) is None                 # the file's equispaced rings
    X = P.pack(s.vertices)
    X[P._sl_y[1]] = X[P._sl_y[0]] + 1e-3                   # vertex 1 slides onto vertex 0
    assert P.bunching(P.unpack(X)).startswith(
        "sliding vertices 0 and 1 on boundary '1' have bunched (1.16e-03 apart")


def test_a_sliding_vertex_off_its_curve_is_refused():
    s = _cat_free(0)
    P = surface_problem(s)
    c = s.vertices.copy()
    c[0, 2] += 1e-3
    with pytest.raises(ValueError, match="vertex 0 is 1.000e-03 from its boundary '1'"):
        P.pack(c)


def test_free_ring_vertices_on_a_circle_make_the_equispaced_ring_a_saddle():
    # The catenoid's discrete minimum with pinned rings (96 facets) is not a minimum once the
    # ring vertices may slide: sliding two neighbours towards each other shrinks the ring's
    # inscribed polygon, and the film spanning it, faster than the mesh resists. The energy
    # itself falls on both sides along the Hessian's lowest eigenvector (measured: eigenvalue
    # -0.48, 99.7 % of the vector on the ring parameters), so no free-ring catenoid exists on
    # these meshes (Surface Evolver's vertices pair up, test below)
    fixed = surface_driver.minimize(load_datafile(SOAP / "cat.fe", parameters=dict(
        ZMAX=0.55, RMAX=RMAX)).surface, refinements=1)
    assert fixed.success and fixed.levels[-1]["facets"] == 96
    s = fixed.scene
    s = replace(s, fixed=np.zeros(s.n_vertices, bool), edge_fixed=np.zeros(s.n_edges, bool))
    P = surface_problem(s)
    lin = P.linearize(s.vertices, np.zeros(0))
    w, V = np.linalg.eigh(lin.hess.toarray())
    assert w[0] < -0.4
    v = V[:, 0]
    assert np.linalg.norm(v[P._sl_y]) > 0.99
    X0 = P.pack(s.vertices)
    E0 = P.values(s.vertices)[0]
    for sign in (1, -1):
        assert P.values(P.unpack(X0 + sign * 0.02 * v))[0] < E0 - 1e-5


@pytest.mark.slow
def test_lisfem_run_of_the_free_ring_catenoid_is_not_converged():
    # the ring vertices bunch (above): lisfem must not report a minimum; exit 3
    code, out, err = run_cli(["run", str(SOAP / "cat_free.fe"), "--set", "ZMAX=0.55", "--set",
                              f"RMAX={RMAX!r}", "--refine", "1"])
    assert code == 3 and "not converged" in err
    assert re.search(r"sliding vertices \d+ and \d+ on boundary '[12]' have bunched", err)


@pytest.mark.slow
@pytest.mark.evolver
def test_surface_evolver_pairs_up_free_ring_vertices_below_the_catenoids_area():
    # Surface Evolver 2.70, `r; r; g 2000` on cat_free.fe (384 facets): 7.4748, 2.3 % below
    # the exact catenoid's 7.6518; ring vertices coincide (parameters within 1e-3 of each other,
    # against 2 pi / 24 = 0.26 equispaced)
    cmd = ("rmax := cosh(0.55); zmax := 0.55; recalc; r; r; g 2000; "
           'printf "E %.15g\\n", total_energy; '
           'foreach vertex vv where on_boundary 1 do printf "P %.15g\\n", vv.p1;\nq\n')
    out = subprocess.run(["evolver", "-p1", str(SOAP / "cat_free.fe")], input=cmd,
                         capture_output=True, text=True, timeout=300).stdout
    energy = float(re.findall(r"(?m)^E (\S+)$", out)[0])
    p = np.sort(np.mod([float(x) for x in re.findall(r"(?m)^P (\S+)$", out)], 2 * math.pi))
    exact = catenoid_bridge(1.0, RMAX).area
    assert len(p) == 24 and energy < 0.99 * exact
    assert np.diff(p).min() < 1e-3


def test_surface_evolvers_hessian_end_state_balances_only_the_normal_forces():
    # cat_stable_hessian.dmp: SE's `rmax := 1; zmax := 0.55; recalc; r; r; g 50; hessian;
    # g 5000; hessian; hessian` (SE: converged, eigenprobe 0 negative). SE's hessian moves
    # vertices along their normals only (hessian_normal, its default): there the normal
    # forces balance (measured |g_n| / F = 3.1e-11) but the tangential ones do not
    # (|g_t| / F = 4.7e-4; SE's own central difference at vertex 184, 2.2455e-4 in y, is
    # lisfem's). So SE's state is no stationary point of the discrete energy, and Newton on
    # the full energy descends below it as facets degenerate (cat_stable_rrg50h.dmp in
    # test_surface_boundary: reported not converged, which is right)
    m = load_datafile(SOAP / "cat_stable_hessian.dmp")
    s = m.surface
    P = SurfaceProblem(s)
    lin = P.linearize(s.vertices, np.zeros(0))
    assert lin.energy == pytest.approx(m.dump["total_energy"], rel=1e-14)
    g = lin.grad.reshape(-1, 3)
    n = P.vertex_normals(s.vertices)[P.free]
    gn = np.einsum("ij,ij->i", g, n)
    F = tension_force_norm(P, s.vertices)
    assert np.linalg.norm(gn) / F < 1.5e-10
    assert np.linalg.norm(g - gn[:, None] * n) / F > 4e-4
    v = m.vertex_ids[184]
    assert lin.grad[P.free[:v].sum() * 3 + 1] == pytest.approx(2.245484e-04, rel=1e-5)
    sol = surface_driver.newton(s, max_iter=20)
    assert not sol.success and sol.energy < m.dump["total_energy"] - 1e-4


# --- a film whose edge slides along straight rods: the helicoid ---------------------------------
#: the helicoid x = r cos t, y = r sin t, z = C t, r in [R0, R1], t in [0, TH]
C, R0, R1, TH = 1.0, 0.5, 1.5, math.pi / 2


def helicoid_area():
    """``TH * integral_R0^R1 sqrt(r^2 + C^2) dr`` (closed form)."""
    def F(r):
        return 0.5 * (r * math.sqrt(r * r + C * C) + C * C * math.asinh(r / C))
    return TH * (F(R1) - F(R0))


def _rod(theta):
    c, s, z = math.cos(theta), math.sin(theta), C * theta

    def curve(p):
        return (p * c, p * s, z), (c, s, 0.0)

    def xyz(p):
        return (p * c, p * s, z + 0.0 * p)

    return SurfaceBoundary(f"rod {theta:.4f}", curve, xyz=xyz)


def _helix(r):
    def curve(t):
        return (r * math.cos(t), r * math.sin(t), C * t), (-r * math.sin(t), r * math.cos(t), C)

    def xyz(t):
        import jax.numpy as jnp
        return (r * jnp.cos(t), r * jnp.sin(t), C * t)

    return SurfaceBoundary(f"helix {r:g}", curve, xyz=xyz)


def helicoid_frame(sliding=True, nr=3, nt=3, bend=1.6, refinements=2):
    """The helicoid's frame: two helices (r = R0, R1; fixed vertices, refined on the curves) and
    two straight rods (t = 0, TH) whose inner vertices slide (``sliding``) or are fixed. The
    start is the helicoid itself on an uneven grid along the rods (``r = R0 + (R1 - R0)
    s^bend``), each quad split into four about its centre. The rods' first and last edges end
    on a helix, so they are on no curve: fixed (their midpoints are the chord's, on the rod)."""
    s_ = np.linspace(0, 1, nr + 1)
    r = R0 + (R1 - R0) * s_ ** bend
    t = np.linspace(0, TH, nt + 1)
    idx = np.zeros((nr + 1, nt + 1), int)
    pts, vb, vp, fixed = [], [], [], []
    for i in range(nr + 1):
        for j in range(nt + 1):
            idx[i, j] = len(pts)
            pts.append((r[i] * math.cos(t[j]), r[i] * math.sin(t[j]), C * t[j]))
            if i in (0, nr):
                vb.append(2 if i == 0 else 3), vp.append(t[j]), fixed.append(True)
            elif j in (0, nt):
                vb.append(0 if j == 0 else 1), vp.append(r[i]), fixed.append(not sliding)
            else:
                vb.append(-1), vp.append(np.nan), fixed.append(False)
    tri = []
    for i in range(nr):
        for j in range(nt):
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            pts.append(tuple(np.mean([pts[a], pts[b], pts[c], pts[d]], axis=0)))
            vb.append(-1), vp.append(np.nan), fixed.append(False)
            m = len(pts) - 1
            tri += [(a, b, m), (b, c, m), (c, d, m), (d, a, m)]
    s = Surface.from_triangles(np.array(pts), tri)
    vb, fixed, e = np.array(vb), np.array(fixed), s.edges
    eb = np.where(vb[e[:, 0]] == vb[e[:, 1]], vb[e[:, 0]], -1)
    ends = np.sort(vb[e], axis=1)
    corner = (ends[:, 0] >= 0) & (ends[:, 0] <= 1) & (ends[:, 1] >= 2)
    return replace(s, boundaries=(_rod(0.0), _rod(TH), _helix(R0), _helix(R1)),
                   vertex_boundary=vb, vertex_parameter=np.array(vp), fixed=fixed,
                   edge_boundary=np.where(corner, -1, eb),
                   edge_fixed=(fixed[e[:, 0]] & fixed[e[:, 1]]) | corner,
                   metadata=dict(refinements=refinements))


def test_the_helicoid_frame_is_the_exact_helicoid_at_its_start():
    s = helicoid_frame()
    assert len(s.sliding_vertices) == 4 and s.n_facets == 36
    r, t = np.hypot(s.vertices[:, 0], s.vertices[:, 1]), s.vertices[:, 2] / C
    on_grid = np.isfinite(s.vertex_parameter)
    assert np.abs(s.vertices[on_grid, 0] - r[on_grid] * np.cos(t[on_grid])).max() < 1e-15 * 10
    assert helicoid_area() == pytest.approx(2.2452160446, rel=1e-10)


@pytest.mark.slow
def test_a_film_sliding_along_straight_rods_converges_to_the_exact_helicoid_within_its_bar():
    # levels 36, 144, 576 facets (equiangulated), the rods' inner vertices sliding: relative
    # errors -3.1e-2, -7.8e-3, -2.0e-3 (h^2), each level a true minimum; the extrapolated area
    # 2.2451822 +- 1.27e-4 against the exact 2.2452160 (error 3.4e-5: the bar 3.7 times it);
    # the rod vertices move (their parameters change by 0.05 or more); about 70 s here
    import lisfem
    exact = helicoid_area()
    start = helicoid_frame()
    est = lisfem.solve_with_error(start)
    best, bar = est.best("energy"), est.error("energy")
    assert abs(best - exact) <= bar <= 5 * abs(best - exact)
    sol = est.solution
    assert sol.success and all(lv["negative_eigenvalues"] == 0 for lv in sol.levels)
    errs = [lv["energy"] / exact - 1 for lv in sol.levels]
    assert all(3.5 < e0 / e1 < 4.5 for e0, e1 in zip(errs, errs[1:]))
    k = start.sliding_vertices
    assert np.abs(sol.scene.vertex_parameter[k] - start.vertex_parameter[k]).max() > 0.05


def test_the_free_rings_rotation_is_their_one_free_rigid_motion_and_a_row_pins_one_parameter():
    # cat_free.fe (24 facets): the rotation about the rings' common axis moves every ring
    # vertex along its circle and changes nothing (a finite rotation of a perturbed state
    # keeps energy and rings): the one free rigid motion; in the unknowns every parameter
    # moves by the same angle, and an interior vertex by the rotation's velocity (-y, x, 0).
    # The five others move a ring vertex off its circle. Without rows nothing is pinned (the
    # tangential shift holds the exact zero); with a volume row one parameter is pinned
    from lisfem.model.surface import SurfaceBody
    s = _cat_free(0)
    P = surface_problem(s)
    modes = P.free_rigid_modes(s.vertices)
    assert modes.shape == (1, P.n)
    m = modes[0] / modes[0][P._sl_y[0]]
    assert np.abs(m[P._sl_y] - 1.0).max() < 1e-15 * 10               # measured 4.4e-16
    inner = np.setdiff1d(np.arange(P.n), P._sl_y).reshape(-1, 3)
    x = s.vertices[np.setdiff1d(np.flatnonzero(~s.fixed), P.sliding)]
    assert np.abs(m[inner] - np.stack([-x[:, 1], x[:, 0], 0 * x[:, 0]], axis=1)).max() \
        < 1e-15 * 10
    assert len(P.gauge_pins(s.vertices)) == 0
    body = SurfaceBody("tube", tuple(range(s.n_facets)), (1,) * s.n_facets, target=1.0)
    with_row = surface_problem(replace(s, bodies=(body,)))
    pins = with_row.gauge_pins(s.vertices)
    assert len(pins) == 1 and pins[0] in set(with_row._sl_y.tolist())
