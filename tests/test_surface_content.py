"""Constraint CONTENT integrals, the CONVEX gap energy and sphere.fe (a liquid in a spherical tank):
lisfem/assembly/surface_problem.py, lisfem/exact/reference.py (``tank_lens_exact``),
lisfem/evolver/solve_surface.py.

Independent references: Surface Evolver 2.70's dump of sphere.fe after its ``gogo``
(tests/fe_files/soapfilm/sphere_gogo.dmp, ``echo 'gogo; dump "sphere_gogo.dmp"; q' | evolver
sphere.fe``) and its ``total_energy`` after ``gravity off`` (printed by ``evolver -p1
sphere_gogo.dmp`` with ``gravity off; recalc; printf "%.17g", total_energy``); central
differences of the assembly's own values; for the exact lens a constrained minimisation of the
energy over every spherical cap in the tank (SciPy), and a central difference in the volume.
"""

import math

import numpy as np
import pytest
from scipy.optimize import minimize as sp_minimize

from helpers import ROOT, held_on_axis
from lisfem.assembly.surface_problem import SurfaceProblem, gap_kernel
from lisfem.evolver.datafile import load_datafile
from lisfem.exact.reference import tank_lens_exact
from lisfem.model import surface_integrals as SI

SOAP = ROOT / "tests" / "fe_files" / "soapfilm"
HALF = 2.0 * math.pi / 3.0            # sphere.fe's volume: half the unit tank


def _caps(z0, s, R, theta):
    """Energy (dry-tank reference) and volume of the liquid under any cap of sagitta ``s``
    on the contact circle at height ``z0`` (no contact-angle condition)."""
    rho2 = R * R - z0 * z0
    E = math.pi * (rho2 + s * s) - math.cos(theta) * 2 * math.pi * R * (R + z0)
    V = math.pi * (R + z0) ** 2 * (2 * R - z0) / 3 + math.pi * s * (3 * rho2 + s * s) / 6
    return E, V


@pytest.mark.parametrize("deg, volume, R", [(45, HALF, 1.0), (90, HALF, 1.0), (120, 1.3, 1.0),
                                            (30, 5.0, 1.4), (150, 0.7, 1.0)])
def test_tank_lens_is_the_least_energy_cap_and_its_pressure_is_dE_dV(deg, volume, R):
    theta = math.radians(deg)
    ex = tank_lens_exact(volume, theta, tank_radius=R)
    assert ex.free_area > 0 and -R < ex.z_contact < R
    # among all caps of that volume (z0 and the sagitta free), the least energy is the lens
    res = sp_minimize(lambda p: _caps(p[0], p[1], R, theta)[0], x0=[0.0, 0.0], method="SLSQP",
                      constraints=[{"type": "eq",
                                    "fun": lambda p: _caps(p[0], p[1], R, theta)[1] - volume}],
                      options=dict(ftol=1e-15, maxiter=500))
    assert res.success
    # measured: 1e-12 .. 4e-11 in the energy (SLSQP's stopping), 1e-7 .. 1e-6 in z0 and the
    # sagitta (a minimum: the position converges as the square root of the energy)
    assert res.fun == pytest.approx(ex.energy, rel=2e-10, abs=2e-10)
    assert res.x[0] == pytest.approx(ex.z_contact, abs=5e-6)
    assert res.x[1] == pytest.approx(ex.sagitta, abs=5e-6)
    # the pressure is the multiplier dE*/dV (central difference of the closed form, h = 1e-5:
    # measured error below 1e-9 relative)
    h = 1e-5
    dE = (tank_lens_exact(volume + h, theta, R).energy
          - tank_lens_exact(volume - h, theta, R).energy) / (2 * h)
    assert dE == pytest.approx(ex.pressure, rel=1e-8, abs=1e-8)
    assert ex.energy_from_equator == pytest.approx(ex.energy + 2 * math.pi * R * R
                                                   * math.cos(theta), rel=1e-15)


def test_tank_lens_half_full_at_90_degrees_is_the_flat_disc():
    ex = tank_lens_exact(HALF, math.pi / 2)
    assert abs(ex.z_contact) < 1e-14 and abs(ex.sagitta) < 1e-14 and abs(ex.pressure) < 1e-14
    assert ex.energy == pytest.approx(math.pi, rel=1e-14)


@pytest.mark.parametrize("bad", [dict(volume=0.0, theta=1.0), dict(volume=5.0, theta=1.0),
                                 dict(volume=1.0, theta=0.0), dict(volume=1.0, theta=math.pi),
                                 dict(volume=1.0, theta=1.0, tank_radius=-1.0)])
def test_tank_lens_refuses_what_has_no_lens(bad):
    with pytest.raises(ValueError):
        tank_lens_exact(**bad)


def test_the_assembly_gives_sphere_fes_dump_total_energy_and_volume():
    # CONTENT with SYMMETRIC_CONTENT and VOLCONST, the non-polynomial ENERGY with G, the gap
    # energy: Surface Evolver's Total energy and /*actual*/ volume (measured 7e-16 and 2e-15)
    m = load_datafile(SOAP / "sphere_gogo.dmp")
    s = m.surface
    energy, vols = SurfaceProblem(s).values(s.vertices, all_bodies=True)
    assert energy == pytest.approx(m.dump["total_energy"], rel=1e-10, abs=0)
    assert vols[0] == pytest.approx(m.dump["actual_volumes"][0], rel=1e-10, abs=0)
    lin = SurfaceProblem(s).linearize(s.vertices, [0.3])
    assert lin.energy == pytest.approx(energy, rel=1e-13) and lin.volumes[0] == vols[0]
    terms = SI.energy_terms(s)
    assert terms["gap"] > 0 and terms["gravity"] > 0     # every part is present


@pytest.mark.slow
def test_gravity_off_sets_g_in_the_integrands_as_surface_evolver_does():
    from dataclasses import replace

    from lisfem.evolver.soapfilm import constraints_with
    m = load_datafile(SOAP / "sphere_gogo.dmp")
    s = m.surface
    off = replace(s, gravity=0.0, constraints=constraints_with(m.source, m.parameters, 0.0))
    e, v = SurfaceProblem(off).values(off.vertices, all_bodies=True)
    # Surface Evolver: gravity off; recalc -> 2.5662223381228113, volume 2.0943951032670549
    # (measured 9e-16 relative here)
    assert e == pytest.approx(2.5662223381228113, rel=1e-10, abs=0)
    assert v[0] == pytest.approx(2.0943951032670549, rel=1e-10, abs=0)


@pytest.mark.slow
def test_content_and_gap_derivatives_against_central_differences():
    m = load_datafile(SOAP / "sphere_gogo.dmp")
    s = m.surface
    prob = SurfaceProblem(s)
    rng = np.random.default_rng(3)
    X0 = prob.pack(s.vertices) + 1e-3 * rng.standard_normal(prob.n)
    nu = np.array([0.7])
    lin = prob.linearize(prob.unpack(X0), nu)
    H = lin.hess.tocsr()
    d = rng.standard_normal(prob.n)
    eps = 1e-5
    lp = prob.linearize(prob.unpack(X0 + eps * d), nu)
    lm = prob.linearize(prob.unpack(X0 - eps * d), nu)
    # measured, relative to |g| |d| (and |J| |d|): energy 5.5e-10, volume 3.0e-12; the
    # Hessian of the Lagrangian 1.9e-8 of |H d|; each falling 100-fold from eps = 1e-4 (the
    # central differences' own error)
    scale = np.linalg.norm(d)
    assert abs((lp.energy - lm.energy) / (2 * eps) - lin.grad @ d) < (
        2e-9 * np.linalg.norm(lin.grad) * scale)
    assert abs((lp.volumes[0] - lm.volumes[0]) / (2 * eps) - lin.volume_jac[0] @ d) < (
        1e-11 * np.linalg.norm(lin.volume_jac[0]) * scale)
    fd = ((lp.grad - lp.volume_jac.T @ nu) - (lm.grad - lm.volume_jac.T @ nu)) / (2 * eps)
    assert np.linalg.norm(fd - H @ d) < 6e-8 * np.linalg.norm(H @ d)


def test_the_gap_kernel_equals_the_numpy_gap_energy():
    m = load_datafile(SOAP / "gap_parabola_fwd.fe")
    s = m.surface
    k = [i for i, c in enumerate(s.constraints) if c.convex][0]
    on = [e for e, cs in enumerate(s.edge_constraints) if k in cs]
    q = np.concatenate([s.vertices[s.edges[on, 0]], s.vertices[s.edges[on, 1]]], axis=1)
    f, _, _ = gap_kernel(s.constraints[k].formula, s.metadata.get("gap_constant", 1.0))(q)
    assert np.asarray(f).sum() == pytest.approx(SI.gap_energies(s)[k].sum(), rel=1e-13)


@pytest.mark.slow
def test_newton_on_sphere_fes_dump_ends_below_surface_evolvers_energy():
    # lisfem run of the dump (its READ section's conj_grad toggle noted without effect):
    # Newton on Surface Evolver's own 512-facet mesh after gogo (no refinement, no flip) ends
    # at that mesh's true minimum below Surface Evolver's state: measured 2.6013340989258 (8
    # Newton iterations) against 2.6017394220762
    from lisfem.evolver.solve_surface import run_surface_file
    m = load_datafile(SOAP / "sphere_gogo.dmp")
    run = run_surface_file(m)
    sol = run.solution
    assert run.mode == "newton" and sol.success, sol.message
    assert sol.levels[0]["negative_eigenvalues"] == 0
    assert sol.scene.n_facets == m.surface.n_facets == 512
    se = m.dump["total_energy"]
    assert sol.energy < se
    assert sol.energy == pytest.approx(SI.energy(sol.scene), rel=1e-12, abs=0)
    assert SI.body_volumes(sol.scene)[0] == pytest.approx(HALF, rel=1e-10, abs=0)


@pytest.fixture(scope="module")
def sphere_default_run():
    from lisfem.evolver.solve_surface import run_surface_file
    return run_surface_file(load_datafile(SOAP / "sphere.fe"))


@pytest.mark.slow
def test_lisfem_run_sphere_fe_converges_coarse_to_fine_from_the_refined_start(
        sphere_default_run):
    # the file's 8 facets hold only a saddle (3 negative eigenvalues, dense eigenvalues agree):
    # the levels start from them refined once, 32 -> 128 -> 512 facets, each a true minimum
    run = sphere_default_run
    sol = run.solution
    assert run.success and run.mode == "estimate", sol.message
    assert any("did not give a minimum" in n and "3 negative" in n for n in run.notes)
    assert [lv["facets"] for lv in sol.levels] == [32, 128, 512]
    assert all(lv["negative_eigenvalues"] == 0 for lv in sol.levels)
    E = [lv["energy"] for lv in sol.levels]
    # measured: 2.719480788509, 2.629585110460, 2.601334098926; successive differences fall
    # 3.18-fold (order 1.67: the coarsest level is not yet asymptotic)
    assert E[0] > E[1] > E[2]
    assert 2.5 < (E[0] - E[1]) / (E[1] - E[2]) < 4.5
    # the 512-facet minimum is below Surface Evolver's gogo state on its own 512 facets
    se = load_datafile(SOAP / "sphere_gogo.dmp").dump["total_energy"]
    assert E[2] < se
    # the finest level's error bar (measured 0.0118, 0.42 of the last step 0.0283: Richardson
    # at the observed order gives 0.0283 / (2^1.67 - 1) = 0.0131)
    assert 0.5 * (E[1] - E[2]) > run.estimate.finest_error("energy") > 0.3 * (E[1] - E[2])


@pytest.mark.slow
def test_sphere_fes_gogo_runs_to_the_end_below_surface_evolver(sphere_default_run):
    # gogo := { g 5; r; g 5; r; g 5; r; g 10; conj_grad; g 20; }: Newton for g (conj_grad a
    # toggle without effect, noted); ends converged on 512 facets, at the minimum of the mesh
    # the default run's finest level has (the same 1->4 refinements, no flip): measured equal
    # to 1e-15, and below Surface Evolver's gogo (2.6017394 against 2.6013341)
    from lisfem.evolver.solve_surface import run_surface_file
    m = load_datafile(SOAP / "sphere.fe")
    run = run_surface_file(m, commands="gogo")
    assert run.success and run.verdict is None, run.verdict
    assert any("conj_grad" in n for n in run.notes)
    final = run.final
    assert final.n_facets == 512
    e = SI.energy(final)
    assert e < load_datafile(SOAP / "sphere_gogo.dmp").dump["total_energy"]
    assert e == pytest.approx(sphere_default_run.solution.energy, rel=1e-10)


def _held_lens(deg):
    """sphere.fe without gravity (tests/fe_files/soapfilm/sphere_g0.fe) at ``angle = deg``,
    refined once, with the free surface's centre vertex held on the axis (level sets ``x = 0``,
    ``y = 0``): without gravity the lens's tilts are symmetries of the continuum but not of the
    chord-evaluated integrands, and the lens wanders (measured: 150 iterations, residual 0.7,
    reported as not converged). By the mesh's symmetry the two rows' multipliers vanish at the
    symmetric state, so they change no stationary point there."""
    from lisfem.mesh.triangles import refine
    s = load_datafile(SOAP / "sphere_g0.fe", parameters={"angle": deg}).surface
    assert s.gravity == 0.0
    return refine(held_on_axis(s))


@pytest.mark.slow
def test_the_lens_at_45_degrees_is_covered_by_its_error_bars():
    import lisfem
    ex = tank_lens_exact(HALF, math.radians(45))
    est = lisfem.solve_with_error(_held_lens(45))
    sol = est.solution
    assert sol.success, sol.message
    assert [lv["facets"] for lv in sol.levels] == [32, 128, 512]
    assert all(lv["negative_eigenvalues"] == 0 for lv in sol.levels)
    # measured energy errors per level 0.1364, 0.0400, 0.0104 (order 1.77, 1.95); pressure
    # 0.0289, 0.0065, 0.0015
    errs = [s.energy - ex.energy_from_equator for s in sol.level_solutions]
    assert errs[0] > errs[1] > errs[2] > 0
    assert 1.7 < math.log2(errs[1] / errs[2]) < 2.2
    # Richardson: 2.5516 +- 0.0031 (true error 5.2e-4, the bar 5.9 times it); pressure
    # -1.86835 +- 0.00038 (true error 1.2e-4, 3.1 times)
    for name, exact in (("energy", ex.energy_from_equator), ("pressure_body1", ex.pressure)):
        true = abs(est.best(name) - exact)
        assert true <= est.error(name) <= 8.0 * true
        # the finest level's own value and bar (1.19 and 1.35 times its true error)
        true_f = abs(est.value(name) - exact)
        assert true_f <= est.finest_error(name) <= 2.0 * true_f


@pytest.mark.slow
def test_the_flat_disc_at_90_degrees_is_reported_as_a_saddle():
    # the discrete problem of sphere.fe's integrands has no minimum at 90 degrees half full:
    # the refined flat disc is stationary (no step) but contact vertices sliding along the
    # equator lower the inscribed polygon's area at fixed volume (dense reduced eigenvalues
    # -0.22 .. -0.032, seven of them): reported as not converged, never as the exact disc
    from lisfem.solver import surface_driver
    sol = surface_driver.newton(_held_lens(90))
    assert not sol.success and "saddle" in sol.message
    assert sol.energy == pytest.approx(math.pi, rel=2e-2)     # measured 3.1273, 4.5e-3 below
