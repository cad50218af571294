"""A drop on a plane in the surface model (issue 33, step 5): the contact line, the true-minimum
test by inertia, the shift chosen by inertia, ``sessile_drop("surface")``.

Exact answers: :func:`lisfem.exact.reference.cap_3d_exact` (the spherical cap). The measured
numbers quoted here are docs/surface-model.md's ("A drop on a plane"), which the prototype
benchmarks/proto_surface_contact.py measured independently (its own kernels and solver): the
same energies to 12 digits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp

import lisfem
from lisfem.exact.catalogue import sessile_drop
from lisfem.exact.reference import cap_3d_exact
from lisfem.solver import surface_driver
from lisfem.solver.inertia import reduced_negative_count


def _dense_reduced_negatives(K, A):
    """Negative eigenvalues of K on the null space of A, densely (the independent check)."""
    Q, _ = np.linalg.qr(A.T, mode="complete")
    Z = Q[:, A.shape[0]:]
    return int(np.sum(np.linalg.eigvalsh(Z.T @ K @ Z) < 0))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_inertia_count_matches_dense_eigenvalues(seed):
    """Random symmetric K (sparse pattern of a mesh: 3x3 vertex blocks coupled to neighbours),
    one dense global row and per-vertex level-set rows: the count equals the dense one."""
    rng = np.random.default_rng(seed)
    nv = 40
    n = 3 * nv
    K = np.zeros((n, n))
    for i in range(nv):
        for j in (i, (i + 1) % nv, (i + 7) % nv):
            B = rng.standard_normal((3, 3))
            K[3 * i:3 * i + 3, 3 * j:3 * j + 3] += B
            K[3 * j:3 * j + 3, 3 * i:3 * i + 3] += B.T
    K += 2.0 * np.eye(n)
    J = rng.standard_normal((1, n))
    rows = []
    for i in range(0, nv, 3):                  # a level set on every third vertex
        r = np.zeros(n)
        r[3 * i:3 * i + 3] = rng.standard_normal(3)
        rows.append(r)
    C = np.array(rows)
    expect = _dense_reduced_negatives(K, np.vstack([J, C]))
    assert 0 < expect < n
    assert reduced_negative_count(sp.csc_matrix(K), J, sp.csr_matrix(C)) == expect


def _wetted_radius(sol):
    """sqrt(wetted area / pi): the polygon of the contact edges (counter-clockwise)."""
    s = sol.scene
    e = s.edges[np.array([bool(cs) for cs in s.edge_constraints])]
    x = sol.x
    area = 0.5 * np.sum(x[e[:, 0], 0] * x[e[:, 1], 1] - x[e[:, 1], 0] * x[e[:, 0], 1])
    return math.sqrt(area / math.pi)


def _check_levels(sol, exact):
    """Every level: converged, a true minimum by inertia, contact line on the plane, the rest
    above it. Returns the relative errors of energy, pressure and wetted radius per level."""
    assert sol.success, sol.message
    out = []
    for lv, ls in zip(sol.levels, sol.level_solutions):
        assert ls.success, ls.message
        assert lv["negative_eigenvalues"] == 0
        assert lv["min_reduced_eigenvalue"] > 0
        on = np.array([bool(cs) for cs in ls.scene.vertex_constraints])
        assert np.abs(ls.x[on, 2]).max() < 1e-12
        assert ls.x[~on, 2].min() > 0.0                        # no wall needed
        out.append(((ls.energy - exact.energy) / exact.energy,
                    (ls.pressures["1"] - exact.pressure) / exact.pressure,
                    (_wetted_radius(ls) - exact.contact_radius) / exact.contact_radius))
    return np.array(out)


# measured relative errors (energy, wetted radius) at 24, 96, 384 facets, docs/surface-model.md
MEASURED = {90.0: ((2.97e-2, 2.75e-2), (7.15e-3, 6.58e-3), (1.76e-3, 1.62e-3)),
            45.0: ((2.39e-2, 1.30e-2), (5.80e-3, 3.17e-3), (1.43e-3, 7.84e-4))}


@pytest.mark.slow
@pytest.mark.parametrize("theta", [90.0, 45.0])
def test_drop_converges_to_the_cap(theta):
    """24 -> 96 -> 384 facets: true minima, errors as measured (within 10%), observed order
    2 in the energy and the wetted radius, the pressure's error equal to the energy's (the
    scaling identity 2E = 3PV: not an independent check, but a check of the multiplier)."""
    exact = cap_3d_exact(1.0, math.radians(theta))
    sol = surface_driver.minimize(
        sessile_drop("surface", volume=1.0, theta_young=math.radians(theta), resolution=2))
    assert [lv["facets"] for lv in sol.levels] == [24, 96, 384]
    err = _check_levels(sol, exact)
    for (e, a), row in zip(MEASURED[theta], err):
        assert 0.9 * e < row[0] < 1.1 * e
        assert 0.9 * a < abs(row[2]) < 1.1 * a
        assert abs(row[1] - row[0]) < 1e-6 * row[0]
    order = np.log2(err[:-1, 0] / err[1:, 0])
    assert np.all(np.abs(order - 2.0) < 0.1), order      # measured 2.02-2.06
    order_a = np.log2(np.abs(err[:-1, 2] / err[1:, 2]))
    assert np.all(np.abs(order_a - 2.0) < 0.15), order_a
    if theta != 90.0:
        assert [s for s, _ in sol.levels[0]["continuation"]] == ["90 deg", "75 deg", "60 deg"]


def test_drop_90_degrees_coarse():
    """The fast check: 24 and 96 facets at 90 degrees."""
    exact = cap_3d_exact(1.0, math.pi / 2)
    sol = surface_driver.minimize(sessile_drop("surface", volume=1.0, resolution=1))
    err = _check_levels(sol, exact)
    for (e, a), row in zip(MEASURED[90.0], err):
        assert 0.9 * e < row[0] < 1.1 * e and 0.9 * a < abs(row[2]) < 1.1 * a
    assert "continuation" not in sol.levels[0]


@pytest.mark.slow
@pytest.mark.parametrize("theta", [90.0, 45.0])
def test_error_bar_covers_the_exact_energy(theta):
    """solve_with_error on 24, 96, 384 facets: the bar covers the exact energy and is not
    far above the true error (measured bar / error: 5.05 at 90 deg, 4.2 at 45 deg)."""
    exact = cap_3d_exact(1.0, math.radians(theta))
    est = lisfem.solve_with_error(
        sessile_drop("surface", volume=1.0, theta_young=math.radians(theta), resolution=2))
    assert est.solution.success
    true = abs(est.best("energy") - exact.energy)
    bar = est.error("energy")
    assert true < bar < 6.0 * true


@pytest.mark.slow
def test_far_start_is_right_or_honestly_not_converged():
    """The 90-degree start solved at 30 degrees with no continuation (24 and 96 facets): either
    converged to true minima that agree with the continuation's coarse level and approach the
    cap at order 2, or reported as not converged."""
    theta = math.radians(30.0)
    exact = cap_3d_exact(1.0, theta)
    s = sessile_drop("surface", volume=1.0, theta_young=theta, resolution=1)
    sol = surface_driver.minimize(s, continuation=())
    if not sol.success:
        assert sol.message and sol.status != 0
        return
    err = _check_levels(sol, exact)
    ref = surface_driver.minimize(s, refinements=0)           # by continuation
    assert ref.success and ref.levels[0]["negative_eigenvalues"] == 0
    assert abs(sol.levels[0]["energy"] - ref.energy) < 1e-9 * ref.energy
    # measured 2.31e-2, 5.62e-3: order 2.04
    assert abs(math.log2(err[0, 0] / err[1, 0]) - 2.0) < 0.1


def _pressure_drop():
    """The 24-facet drop at 90 degrees solved at its volume, then given its own pressure as a
    prescribed one (no volume row): the same state is stationary for ``E - P V`` and a saddle,
    a maximum in the breathing mode (``a R^2 - P b R^3`` at fixed ``P``)."""
    from dataclasses import replace

    from lisfem.model.surface import SurfaceBody

    ref = surface_driver.newton(sessile_drop("surface", volume=1.0, resolution=0))
    assert ref.success and ref.levels[0]["negative_eigenvalues"] == 0
    b = ref.scene.bodies[0]
    P = ref.pressures["1"]
    return replace(ref.scene, bodies=(SurfaceBody(b.name, b.facets, b.signs, target=None,
                                                  pressure=P),))


def test_saddle_is_reported_not_converged():
    """A stationary saddle (residual at round-off) is not a result: success False, the message
    names the count; the count agrees with dense eigenvalues of the reduced Hessian."""
    from lisfem.assembly.surface_problem import SurfaceProblem
    from lisfem.solver import tangential

    s = _pressure_drop()
    sol = surface_driver.newton(s)
    assert not sol.success
    assert "saddle" in sol.message and "1 negative eigenvalue " in sol.message, sol.message
    assert sol.levels[0]["negative_eigenvalues"] == 1
    assert sol.residual < 1e-10
    prob = SurfaceProblem(s)
    _, _, mu = tangential.kkt_residual(prob.linearize(sol.x, np.zeros(0)))
    lin = tangential.gauged(prob, sol.x, prob.linearize(sol.x, np.zeros(0), mu))
    assert _dense_reduced_negatives(lin.hess.toarray(), lin.cons_jac.toarray()) == 1
    with pytest.raises(lisfem.SolveError, match="saddle"):
        surface_driver.newton(s, throw=True)


def test_sessile_drop_surface_input_errors():
    with pytest.raises(ValueError, match="gravity"):
        sessile_drop("surface", gravity=float("nan"))
    with pytest.raises(ValueError, match="density"):
        sessile_drop("surface", gravity=1.0, density=0.0)
    with pytest.raises(ValueError, match="resolution"):
        sessile_drop("surface", resolution=-1)
    with pytest.raises(ValueError, match="theta_young"):
        sessile_drop("surface", theta_young=0.0)
    s = sessile_drop("surface", volume=2.0, theta_young=math.radians(60.0), tension=1.5)
    # the open cube of volume 2 (the perturbation mode moves vertices by up to 1e-13 relative)
    assert s.n_facets == 24 and abs(float(s.body_volumes()[0]) - 2.0) < 2e-12
    on = np.array([bool(cs) for cs in s.vertex_constraints])
    assert on.sum() == 8 and np.all(s.vertices[on, 2] == 0.0)    # relative: 0 stays 0
    assert [lab for lab, _ in s.metadata["continuation"]] == ["90 deg", "75 deg"]


@pytest.mark.slow
def test_cube_start_is_never_a_false_minimum():
    """mound.fe's cube without its ``re`` at 45 degrees (docs/surface-model.md Table 6: the
    320-facet level once stalled at a saddle that the eigenvalue nearest 0 called a minimum).
    Measured now: 20 and 80 facets true minima, the 320-facet level descends from the saddle
    into a fold and ends not converged. Whatever the path, a level reported converged must be a
    true minimum by inertia, unfolded, above the cap."""
    from lisfem.mesh.start_shapes import open_cube

    exact = cap_3d_exact(1.0, math.radians(45.0))
    sol = surface_driver.minimize(open_cube(angle_deg=45.0), refinements=2)
    assert sol.levels[0]["facets"] == 20
    for lv, ls in zip(sol.levels, sol.level_solutions):
        if ls.success:
            assert lv["negative_eigenvalues"] == 0 and lv["min_angle"] > 1.0
            assert ls.energy > exact.energy
        else:
            assert ls.status != 0 and ls.message
    assert sol.success == all(ls.success for ls in sol.level_solutions)
