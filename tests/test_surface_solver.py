"""Newton for triangulated surfaces (lisfem.solver.tangential, lisfem.solver.surface_driver):
a closed surface at fixed volume 1, whose exact minimiser is the sphere
(``E* = (36 pi)^(1/3)``, ``P* = 2/R``), solved to the true discrete minimum of its mesh.

Checked against what does not come from the solver: the exact sphere (observed order 2 of the
energy and pressure errors), the exact identity ``2A = 3PV`` of a stationary closed mesh (Euler's
relation for the homogeneous area and volume, bounded by the residual through Cauchy-Schwarz),
the path independence of the minimum (two random perturbations), the mesh's quality on the
coarse-to-fine path from a crude cube (no folds) and the smallest reduced eigenvalue (a strict
minimum). The meshes are built here (icosahedron, cube, midpoint refinement), independently of
lisfem's mesh operations.
"""

import math

import numpy as np
import pytest

import lisfem
from lisfem.model.surface import Surface, SurfaceBody
from lisfem.solver.status import MAX_ITER, SolveError

R_EXACT = (3.0 / (4.0 * math.pi)) ** (1.0 / 3.0)
E_EXACT = (36.0 * math.pi) ** (1.0 / 3.0)
P_EXACT = 2.0 / R_EXACT


def icosahedron():
    t = (1.0 + 5 ** 0.5) / 2.0
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]])
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]])
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def midpoint_refine(v, f):
    """Each triangle into four at its edge midpoints (shared edges once)."""
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    uniq, inv = np.unique(e, axis=0, return_inverse=True)
    inv = inv.ravel() + len(v)
    m = len(f)
    a, b, c = inv[:m], inv[m:2 * m], inv[2 * m:]
    nf = np.concatenate([np.stack([f[:, 0], a, c], 1), np.stack([a, f[:, 1], b], 1),
                         np.stack([c, b, f[:, 2]], 1), np.stack([a, b, c], 1)])
    return np.concatenate([v, 0.5 * (v[uniq[:, 0]] + v[uniq[:, 1]])]), nf


def icosphere(level, radius=R_EXACT):
    v, f = icosahedron()
    for _ in range(level):
        v, f = midpoint_refine(v, f)
        v = v / np.linalg.norm(v, axis=1, keepdims=True)
    return radius * v, f


def crude_cube():
    """The unit cube about the origin, each square into four triangles about its centre."""
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    index = {tuple(p.astype(int)): i for i, p in enumerate(corners)}
    verts, tris = list(corners), []
    for axis in range(3):
        a, b = [d for d in range(3) if d != axis]
        for side in (0, 1):
            quad = []
            for u, w in ((0, 0), (1, 0), (1, 1), (0, 1)):
                p = [0, 0, 0]
                p[axis], p[a], p[b] = side, u, w
                quad.append(index[tuple(p)])
            verts.append(corners[quad].mean(axis=0))
            tris += [[quad[k], quad[(k + 1) % 4], len(verts) - 1] for k in range(4)]
    v, f = np.array(verts) - 0.5, np.array(tris)
    inward = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])) < 0
    f[inward] = f[inward][:, [0, 2, 1]]
    return v, f


def bubble(v, f, volume=1.0):
    return Surface.from_triangles(v, f, bodies=(
        SurfaceBody("bubble", range(len(f)), (1,) * len(f), target=volume),))


def euler_bound(sol):
    """``|2A - 3PV| <= |X| |g - P J|``: at any state, ``X . grad A = 2A`` and ``X . grad V =
    3V`` (area and volume homogeneous of degrees 2 and 3), so ``2A - 3PV = X . (g - P J)``."""
    from lisfem.assembly.surface_problem import SurfaceProblem
    prob = SurfaceProblem(sol.scene)
    lin = prob.linearize(sol.x, [sol.pressures["bubble"]])
    res = lin.grad - sol.pressures["bubble"] * lin.volume_jac[0]
    return float(np.linalg.norm(prob.pack(sol.x)) * np.linalg.norm(res))


@pytest.fixture(scope="module")
def spheres():
    """The converged icospheres of levels 1 and 2 (80 and 320 facets), started from the
    projected icosphere of radius R."""
    return {L: lisfem.newton(bubble(*icosphere(L))) for L in (1, 2)}


def _check_true_minimum(sol, facets):
    assert sol.success, sol.message
    assert sol.scene.n_facets == facets
    assert sol.residual < 1e-10                       # the full KKT residual, every coordinate
    assert sol.volume_error < 1e-12
    assert sol.min_reduced_eigenvalue is not None and sol.min_reduced_eigenvalue > 0
    assert not sol.warnings
    A, P, V = sol.energy, sol.pressures["bubble"], sol.volumes["bubble"]
    # the exact identity of a stationary closed mesh, to within its Cauchy-Schwarz bound (plus
    # the round-off of evaluating it, 1e-13 of 2A)
    assert abs(2 * A - 3 * P * V) <= euler_bound(sol) + 1e-13 * 2 * A


def test_icosphere_levels_1_2_true_minimum_and_order(spheres):
    for L, sol in spheres.items():
        _check_true_minimum(sol, 20 * 4 ** L)
    e = {L: (s.energy - E_EXACT) / E_EXACT for L, s in spheres.items()}
    p = {L: (s.pressures["bubble"] - P_EXACT) / P_EXACT for L, s in spheres.items()}
    # measured: energy errors 1.562e-2, 3.844e-3 (order 2.02), the pressure's the same (2A = 3PV
    # at V = 1 makes P/P* = A/E*)
    assert e[1] > e[2] > 0
    assert abs(math.log2(e[1] / e[2]) - 2.0) < 0.1
    assert abs(math.log2(p[1] / p[2]) - 2.0) < 0.1
    assert 0.01 < e[1] < 0.02 and 0.003 < e[2] < 0.005      # 1.56e-2, 3.84e-3


@pytest.mark.slow
def test_icosphere_level_3_order_2(spheres):
    sol3 = lisfem.newton(bubble(*icosphere(3)))
    _check_true_minimum(sol3, 1280)
    e2 = spheres[2].energy - E_EXACT
    e3 = sol3.energy - E_EXACT
    # measured order 2.006 (errors 3.844e-3, 9.569e-4 relative)
    assert abs(math.log2(e2 / e3) - 2.0) < 0.1
    p2 = spheres[2].pressures["bubble"] - P_EXACT
    p3 = sol3.pressures["bubble"] - P_EXACT
    assert abs(math.log2(p2 / p3) - 2.0) < 0.1


@pytest.mark.parametrize("seed", [11, 12])
def test_path_independence(spheres, seed):
    """Perturb the converged 320-facet mesh by 0.05 h at random and solve again: the same
    minimum (measured: energy differences 0 and 1.8e-16 relative, residuals 3e-12 and 6e-12)."""
    sol = spheres[2]
    x = sol.x
    h = float(np.linalg.norm(x[sol.scene.edges[:, 1]] - x[sol.scene.edges[:, 0]], axis=1).mean())
    rng = np.random.default_rng(seed)
    again = lisfem.newton(sol.scene.with_vertices(x + 0.05 * h * rng.standard_normal(x.shape)))
    _check_true_minimum(again, 320)
    assert again.nit > 1                                  # it had something to do
    assert abs(again.energy - sol.energy) < 1e-12 * sol.energy
    assert abs(again.pressures["bubble"] - sol.pressures["bubble"]) < 1e-10 * P_EXACT


def _coarse_to_fine_cube(levels):
    v, f = crude_cube()
    out = []
    for L in range(levels + 1):
        if L:
            v, f = midpoint_refine(v, f)
        sol = lisfem.newton(bubble(v, f))
        out.append(sol)
        v = sol.x
    return out


def _check_cube_levels(sols):
    from lisfem.assembly.surface_problem import SurfaceProblem
    for L, sol in enumerate(sols):
        _check_true_minimum(sol, 24 * 4 ** L)
        prob = SurfaceProblem(sol.scene)
        assert len(prob.folded_edges(sol.x)) == 0
        # measured smallest facet angles 48.9, 45.6, 45.1, 45.0 degrees: never folding towards 0
        assert prob.min_angle_deg(sol.x) > 40.0


def test_crude_cube_coarse_to_fine_levels_0_2():
    """Design doc table 1b: from the crude cube, solve, refine 1->4, solve again; every level
    converges to a true minimum without folds (E - E* measured 2.765e-1, 6.598e-2, 1.618e-2)."""
    sols = _coarse_to_fine_cube(2)
    _check_cube_levels(sols)
    err = [s.energy - E_EXACT for s in sols]
    assert err[0] > err[1] > err[2] > 0
    # not the sphere's mesh family on the first levels: order 2.07 between levels 1 and 2
    assert abs(math.log2(err[1] / err[2]) - 2.0) < 0.15


@pytest.mark.slow
def test_crude_cube_coarse_to_fine_level_3():
    sols = _coarse_to_fine_cube(3)
    _check_cube_levels(sols)
    err = [s.energy - E_EXACT for s in sols]
    # measured 1.618e-2, 4.023e-3: order 2.008
    assert abs(math.log2(err[2] / err[3]) - 2.0) < 0.1


def test_not_converged_is_reported():
    s = bubble(*crude_cube())
    sol = lisfem.newton(s, max_iter=1)
    assert not sol.success and sol.status == MAX_ITER
    assert "maximum number of Newton iterations" in sol.message
    assert sol.residual > 1e-3                              # measured 0.32
    assert sol.min_reduced_eigenvalue is None               # no minimum check on a failure
    with pytest.raises(SolveError, match="maximum number of Newton iterations"):
        lisfem.newton(s, max_iter=1, throw=True)


def test_without_tangential_shift_same_minimum(spheres):
    """The plain exact-Hessian step (``tangential_shift=False``) from the same start reaches
    the same discrete minimum: the shift changes the path, never the fixed point."""
    from lisfem.solver import surface_driver
    plain = surface_driver.newton(bubble(*icosphere(1)), tangential_shift=False)
    _check_true_minimum(plain, 80)
    assert abs(plain.energy - spheres[1].energy) < 1e-12 * E_EXACT


@pytest.fixture(scope="module")
def unit_cube_bubble():
    """``lisfem.minimize`` on ``free_bubble("surface")`` at volume 1, tension 1, 2 refinements
    (24, 96, 384 facets)."""
    return lisfem.minimize(lisfem.free_bubble("surface", volume=1.0, resolution=2))


def test_free_bubble_surface_coarse_to_fine(unit_cube_bubble):
    sol = unit_cube_bubble
    assert [lv["facets"] for lv in sol.levels] == [24, 96, 384]
    assert len(sol.level_solutions) == 3
    for lv, level_sol in zip(sol.levels, sol.level_solutions):
        _check_true_minimum(level_sol, lv["facets"])
        assert lv["min_angle"] > 40.0                   # measured 48.9, 45.6, 45.1
    _check_true_minimum(sol, 384)
    err = [(lv["energy"] - E_EXACT) / E_EXACT for lv in sol.levels]
    # measured 5.72e-2, 1.364e-2, 3.345e-3: order 2.07, 2.03
    assert err[0] > err[1] > err[2] > 0
    assert abs(math.log2(err[1] / err[2]) - 2.0) < 0.1
    assert sol.nit == sum(lv["nit"] for lv in sol.levels)


def test_free_bubble_surface_scales_exactly(unit_cube_bubble):
    """The scaled problem (volume 2, tension 0.7) starts from the scaled cube, so its discrete
    minima are the unit ones scaled: E = t V^(2/3) E_1 and P = t V^(-1/3) P_1 on every level.
    Measured 1.6e-16 and 1.4e-16 relative (round-off); the bounds are those the solver's
    tolerance allows (a residual below 1e-10 moves the pressure by up to ~1e-10, the energy by
    its square)."""
    V, t = 2.0, 0.7
    sol = lisfem.minimize(lisfem.free_bubble("surface", volume=V, tension=t, resolution=2))
    one = unit_cube_bubble
    assert sol.success
    assert abs(sol.energy - t * V ** (2 / 3) * one.energy) < 1e-11 * sol.energy
    P1 = one.pressures["bubble"]
    assert abs(sol.pressures["bubble"] - t * V ** (-1 / 3) * P1) < 1e-10 * P1
    assert abs(sol.volumes["bubble"] - V) < 1e-12 * V


def test_minimize_reports_the_failing_level():
    s = lisfem.free_bubble("surface", resolution=2)
    sol = lisfem.minimize(s, max_iter=2)
    assert not sol.success and len(sol.levels) == 1 and sol.scene.n_facets == 24
    with pytest.raises(SolveError, match="level 1, 24 facets"):
        lisfem.minimize(s, max_iter=2, throw=True)
    with pytest.raises(ValueError, match="resolution"):
        lisfem.free_bubble("surface", resolution=-1)
    with pytest.raises(ValueError, match="element"):
        lisfem.free_bubble("surface", element="arc")


def test_solve_with_error_on_a_surface_brackets_the_sphere():
    """Richardson in h^2 over the levels 24, 96, 384 facets: the error bars hold the exact
    sphere's energy and pressure and are not loose (measured: true errors 4.2e-4 and 2.8e-4,
    error bars 3.7 times those)."""
    est = lisfem.solve_with_error(lisfem.free_bubble("surface", volume=1.0, resolution=2))
    assert est.success and len(est.history) == 3
    assert [h["facets"] for h in est.history] == [24, 96, 384]
    for name, exact in (("energy", E_EXACT), ("pressure_bubble", P_EXACT)):
        assert est.asymptotic[name]
        true = abs(est.best(name) - exact)
        assert true <= est.error(name) <= 10 * true
        assert abs(est.estimates[name].order - 2.0) < 0.15          # measured 2.08
        assert abs(est.value(name) - exact) <= est.finest_error(name)


@pytest.mark.slow
def test_solve_with_error_on_a_surface_meets_a_target():
    """``accuracy=1e-5`` from the crude cube: the loop refines to 6,144 facets (9,216 edges)
    and stops with the target met; the error bars hold the exact answers and the finest level
    is a true minimum. Measured: the second Richardson step (five levels) gives true errors of
    1.5e-9 relative, bars 31 times those (4.6e-8 relative: the guard against a cancellation
    between the last extrapolants takes the coarser difference; the first step alone had 3.6e-7
    and bars 6.2 times that)."""
    est = lisfem.solve_with_error(lisfem.free_bubble("surface", volume=1.0), accuracy=1e-5,
                                  max_edges=10000)
    assert est.success and est.target_met and est.reason is None
    assert [h["facets"] for h in est.history] == [24, 96, 384, 1536, 6144]
    for name, exact in (("energy", E_EXACT), ("pressure_bubble", P_EXACT)):
        true = abs(est.best(name) - exact)
        assert true <= est.error(name) <= 1e-5 * abs(exact)
        assert est.error(name) <= 40 * true
    assert est.solution.scene.n_facets == 6144
    assert est.solution.min_reduced_eigenvalue > 0
    # the cap is honoured: with max_edges below 9,216 it stops at 1,536 facets and says why
    capped = lisfem.solve_with_error(lisfem.free_bubble("surface", volume=1.0), accuracy=1e-5)
    assert not capped.target_met and "max_edges=8192" in capped.reason


def test_regular_icosahedron_from_a_volume_far_off():
    """The icosahedron inscribed in the sphere of volume 1 holds 0.61 of it: the start is
    projected onto the volume (scaling, where A - P V has negative curvature: the step's
    curvature test looks at its tangential part only) and then stationary by symmetry. Exact:
    the regular icosahedron of volume 1, edge ``a = (12 / (5 (3 + sqrt 5)))^(1/3)``, area
    ``5 sqrt(3) a^2``, pressure ``2A / 3``."""
    v, f = icosphere(0)
    sol = lisfem.newton(bubble(v, f))
    a = (12.0 / (5.0 * (3.0 + math.sqrt(5.0)))) ** (1.0 / 3.0)
    area = 5.0 * math.sqrt(3.0) * a * a
    _check_true_minimum(sol, 20)
    # the solver's tolerances bound the difference (residual 1e-10, volume 1e-12 relative)
    assert abs(sol.energy - area) < 1e-11 * area
    assert abs(sol.pressures["bubble"] - 2.0 * area / 3.0) < 1e-10 * area


# --- a drop on the plane z = 0 (level-set rows and the constraint's contact energy) --------

def cap_exact(theta_deg, volume=1.0):
    """The spherical cap of ``volume`` at Young angle ``theta``: ``(E, P)``, ``E`` the cap's
    area minus ``cos(theta)`` times the wetted area (the contact energy of mound.fe)."""
    c = math.cos(math.radians(theta_deg))
    R = (3.0 * volume / (math.pi * (1 - c) ** 2 * (2 + c))) ** (1.0 / 3.0)
    h = R * (1 - c)
    wetted = math.pi * (R * math.sin(math.radians(theta_deg))) ** 2
    return 2 * math.pi * R * h - c * wetted, 2 / R


def _check_drop(sol, facets):
    assert sol.success, sol.message
    assert sol.scene.n_facets == facets
    assert sol.residual < 1e-10 and sol.volume_error < 1e-12
    assert sol.min_reduced_eigenvalue is not None and sol.min_reduced_eigenvalue > 0
    on = np.array([bool(cs) for cs in sol.scene.vertex_constraints])
    assert np.abs(sol.x[on, 2]).max() < 1e-12               # the contact line on z = 0
    from lisfem.assembly.surface_problem import SurfaceProblem
    prob = SurfaceProblem(sol.scene)
    assert len(prob.folded_edges(sol.x)) == 0
    # scaling about a point of the plane keeps the plane: 2E = 3PV at a stationary state, to
    # within |X| |g - P J - C^T mu| plus the rows' own part sum mu_k z_k (zero on the plane)
    from lisfem.solver.tangential import kkt_residual
    P = sol.pressures["1"]
    lin = prob.linearize(sol.x, [P])
    _, nu, mu = kkt_residual(lin)
    res = lin.grad - nu[0] * lin.volume_jac[0] - lin.cons_jac.toarray().T @ mu
    bound = np.linalg.norm(prob.pack(sol.x)) * np.linalg.norm(res) \
        + abs(mu @ sol.x[[v for v, _ in prob.cons_vertices], 2])
    assert abs(2 * sol.energy - 3 * P * sol.volumes["1"]) <= bound + 1e-13 * sol.energy


def _mound(angle, refinements):
    from lisfem.mesh.start_shapes import open_cube
    from lisfem.solver import surface_driver
    return surface_driver.minimize(open_cube(angle_deg=angle), refinements=refinements)


def test_drop_on_a_plane_90_degrees():
    """mound.fe's open cube at 90 degrees, coarse to fine to 80 facets: true minima on the
    plane, above the exact cap (an inscribed polyhedron is an admissible shape), the
    prototype's table 6 energies (4.035662024673, 3.880081703749)."""
    sol = _mound(90.0, 1)
    E, _ = cap_exact(90.0)
    for lv, level_sol in zip(sol.levels, sol.level_solutions):
        _check_drop(level_sol, lv["facets"])
    err = [(lv["energy"] - E) / E for lv in sol.levels]
    # measured 5.141e-2, 1.088e-2
    assert err[0] > err[1] > 0
    assert 0.04 < err[0] < 0.06 and 0.009 < err[1] < 0.013


def test_drop_on_a_plane_90_degrees_order_2():
    sol = _mound(90.0, 2)
    E, P = cap_exact(90.0)
    _check_drop(sol, 320)
    err = [(lv["energy"] - E) / E for lv in sol.levels]
    # measured 1.088e-2, 2.601e-3: order 2.06; the pressure's error equals the energy's
    assert abs(math.log2(err[1] / err[2]) - 2.0) < 0.15
    assert abs((sol.pressures["1"] - P) / P - err[2]) < 1e-3 * err[2]


def test_drop_on_a_plane_45_degrees_coarse():
    """45 degrees, coarse to fine to 80 facets: true minima above the exact cap (measured
    energies 1.985579118327 and 1.894698354676, the prototype's table 6, 6.0e-2 and 1.18e-2
    above the cap). The gauge's pins are on the top vertex (pinned vertices near the contact
    line made the 80-facet level fail). The 320-facet level stalls as the prototype's does."""
    sol = _mound(45.0, 1)
    E, _ = cap_exact(45.0)
    for lv, level_sol in zip(sol.levels, sol.level_solutions):
        _check_drop(level_sol, lv["facets"])
    err = [(lv["energy"] - E) / E for lv in sol.levels]
    assert 0.05 < err[0] < 0.07 and 0.010 < err[1] < 0.014


@pytest.mark.slow
def test_solve_with_error_on_a_surface_meets_1e_8():
    """``accuracy=1e-8`` from the crude cube (docs/surface-model.md, "The 1e-8 target"): six
    levels, 24 to 24,576 facets, the target met by the second Richardson step. Measured: the
    energy 4.835975862138 +- 4.8e-9 (the bar the solver's noise floor, ten times the finest
    residual: 9.9e-10 relative), true error 1.8e-11 relative; the pressure likewise (1.7e-11);
    the first step alone: bars 1.4e-7 relative, true errors 2.2e-8."""
    est = lisfem.solve_with_error(lisfem.free_bubble("surface", volume=1.0), accuracy=1e-8,
                                  max_edges=40000)
    assert est.success and est.target_met and est.reason is None
    assert [h["facets"] for h in est.history] == [24, 96, 384, 1536, 6144, 24576]
    for name, exact in (("energy", E_EXACT), ("pressure_bubble", P_EXACT)):
        true = abs(est.best(name) - exact)
        assert true <= est.error(name) <= 1e-8 * abs(exact)
        assert true < 1e-10 * abs(exact)
