"""A drop pressed between two parallel plates (surface model): the open tube of
lisfem.exact.surface_builders.plates_drop against lisfem.exact.reference.plates_drop_exact.

Independent checks: the cylinder's closed form at 90 degrees (area 2 pi R H, pressure 1/R,
R from the volume); away from 90 degrees the Young-Laplace bridge integrated by scipy (its
pressure against the finite difference dE/dV); the start's volume by the symmetric field
(x, y, z)/3 over the facets and the top plate's polygon (no CONTENT integrand); the start's
contact energies against the shoelace areas of the rims; the diagnosis of why free vertices
fail (the symmetric equilibrium is a saddle of the free problem: its reduced Hessian's
eigenvalues, dense).
"""

import math
from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.assembly.surface_problem import SurfaceProblem
from lisfem.exact import reference
from lisfem.exact import surface_builders as sb
from lisfem.mesh.meridians import MERIDIANS
from lisfem.model.surface_integrals import body_volumes, energy
from lisfem.solver import surface_driver

d = math.radians


def rim_area(s, c):
    """The shoelace area of the rim on constraint ``c`` (its edges, as a closed polygon)."""
    E = np.asarray(s.edges)[[c in ec for ec in s.edge_constraints]]
    a, b = s.vertices[E[:, 0]], s.vertices[E[:, 1]]
    return abs(0.5 * float(np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1])))


def test_the_exact_bridge_is_the_cylinder_at_90_degrees_and_its_pressure_is_dE_dV():
    """At 90 degrees plates_drop_exact is the cylinder's closed form; at 89.99 degrees the
    integrated bridge meets it (to the first order in the angle: measured 1e-5 relative); at 60
    degrees its pressure equals the centred difference of its energy in the volume (measured
    3.7e-8 relative, the difference's own error) and the profile's first integral closes the
    contact radius."""
    R = math.sqrt(1.0 / math.pi)
    c = reference.plates_drop_exact(1.0, 1.0, d(90))
    assert (c.mid_radius, c.pressure, c.energy) == (R, 1.0 / R, 2.0 * math.pi * R)
    near = reference.plates_drop_exact(1.0, 1.0, d(89.99))
    assert abs(near.pressure / c.pressure - 1) < 2e-4 and abs(near.energy / c.energy - 1) < 2e-4
    b = reference.plates_drop_exact(1.0, 1.0, d(60))
    h = 1e-5
    dE = (reference.plates_drop_exact(1.0 + h, 1.0, d(60)).energy
          - reference.plates_drop_exact(1.0 - h, 1.0, d(60)).energy) / (2 * h)
    assert abs(dE / b.pressure - 1) < 2e-7
    # r cos(psi) - p r^2 / 2 is constant: from the mid-plane (psi 0) to the plate (pi/2 - theta)
    p = b.pressure
    lhs = b.contact_radius * math.sin(d(60)) - 0.5 * p * b.contact_radius ** 2
    assert lhs == pytest.approx(b.mid_radius - 0.5 * p * b.mid_radius ** 2, abs=1e-9)
    assert b.mid_radius < R < b.contact_radius                          # a neck at 60 degrees


def test_the_start_holds_its_volume_and_its_wetted_areas():
    """The staggered tube's volume from the facets plus the top rim's CONTENT equals the
    symmetric field's (x, y, z)/3 over the facets plus the top plate's polygon (exact for flat
    facets); its energy at 60 degrees is the area minus cos(60) times both rims' shoelace
    areas; every vertex and edge carries the meridian constraint, zero on the start."""
    s = sb.plates_drop(1.0, 1.0, d(60))
    assert s.n_facets == 24
    bare = replace(s, symmetric_content=True,
                   constraints=tuple(replace(c, content=None) for c in s.constraints))
    sym = float(body_volumes(bare)[0]) + 1.0 * rim_area(s, 1) / 3.0
    assert float(body_volumes(s)[0]) == pytest.approx(sym, rel=1e-13)
    area = float(np.sum(s.facet_areas()))
    assert energy(s) == pytest.approx(area - 0.5 * (rim_area(s, 0) + rim_area(s, 1)), rel=1e-13)
    k = [c.name for c in s.constraints].index(MERIDIANS)
    assert all(k in vc for vc in s.vertex_constraints)
    assert all(k in ec for ec in s.edge_constraints)


@pytest.fixture(scope="module")
def cylinder24():
    """The 24-facet drop between the plates at 90 degrees, solved (shared: about 10 s)."""
    return surface_driver.newton(sb.plates_drop(1.0, 1.0))


def test_the_coarsest_cylinder_converges_to_a_true_minimum(cylinder24):
    """The 24-facet drop between the plates at 90 degrees: converged, a true minimum by
    inertia, 3.74e-2 above the cylinder's area (measured 3.7373e-2; the levels' order 2 and the
    error bars are in the slow test), the pressure 6.39e-2 above 1/R."""
    ex = reference.plates_drop_exact(1.0, 1.0, d(90))
    sol = cylinder24
    assert sol.success, sol.message
    assert sol.levels[0]["negative_eigenvalues"] == 0
    assert 0.0372 < sol.energy / ex.energy - 1 < 0.0376
    assert 0.0635 < sol.pressures["1"] / ex.pressure - 1 < 0.0645           # measured 6.39e-2


def test_free_vertices_make_the_cylinder_a_saddle(cylinder24):
    """The diagnosis: without the meridian constraint the tube's symmetric equilibrium (the
    24-facet solution above, each vertex on a mirror plane of the mesh, so stationary in the
    free problem too: reduced gradient 9e-16 of the gradient, measured) is a saddle: the dense
    Hessian of the Lagrangian on the volume's and plates' tangent space, gauge removed, has two
    negative eigenvalues (measured -4.32e-3 and -1.74e-3, the next +3.8e-2; tangential
    modes), so Newton on free vertices leaves it and collapses facets (measured: smallest angle
    0 after 100 iterations at 24 and at 96 facets)."""
    import scipy.linalg as sla
    from lisfem.solver.tangential import gauged
    sol = cylinder24
    assert sol.success, sol.message
    free = _without_meridians(sol.scene)
    prob = SurfaceProblem(free)
    x = free.vertices
    lin = gauged(prob, x, prob.linearize(x, [sol.pressures["1"]]))
    A = np.vstack([lin.volume_jac, lin.cons_jac.toarray()])
    Z = sla.null_space(A)
    grad = lin.grad - sol.pressures["1"] * lin.volume_jac[0]
    assert np.abs(Z.T @ grad).max() < 1e-9 * np.abs(lin.grad).max()
    lam = np.linalg.eigvalsh(Z.T @ lin.hess.toarray() @ Z)
    assert np.sum(lam < -1e-4) == 2, lam[:4]


@pytest.mark.slow
@pytest.mark.parametrize("theta, ratio", [(90, (5.5, 8.0)), (60, (5.5, 8.5))])
def test_plates_drop_against_the_exact_bridge(theta, ratio):
    """solve_with_error over 24, 96, 384 facets at 90 and 60 degrees: every level converges to
    a true minimum, the levels' errors shrink at order 2, and the bars cover the true errors of
    the energy and the pressure (measured at 90 degrees 3.5447724 +- 9.1e-4, true error
    1.35e-4, 6.7 times; pressure 6.7 times; at 60 degrees 2.3708598 +- 1.36e-3, true 2.0e-4,
    6.8 times, pressure 7.0 times: above the 3-5 of the corner drops, so the bars are
    conservative here). About 100 s and 120 s on a loaded machine."""
    ex = reference.plates_drop_exact(1.0, 1.0, d(theta))
    est = lisfem.solve_with_error(sb.plates_drop(1.0, 1.0, d(theta), resolution=2))
    assert est.solution.success, est.solution.message
    assert all(lv["negative_eigenvalues"] == 0 for lv in est.solution.levels)
    e = [lv["energy"] - ex.energy for lv in est.solution.levels]
    assert all(a > 0 for a in e)
    assert 4.0 < e[0] / e[1] < 4.4 and 3.9 < e[1] / e[2] < 4.2
    for name, value in (("energy", ex.energy), ("pressure_1", ex.pressure)):
        err = abs(est.best(name) - value)
        assert ratio[0] * err <= est.error(name) <= ratio[1] * err, (name, err, est.error(name))


def test_free_vertices_builder_has_no_meridians_and_no_continuation():
    """plates_drop(meridians=False): the staggered tube's vertices free (no meridian constraint
    on any vertex or edge, no refine hook) and no continuation in the angle (its 90 degree
    stage is the saddle above); the same start mesh as with meridians."""
    held = sb.plates_drop(1.0, 1.0, d(120))
    free = sb.plates_drop(1.0, 1.0, d(120), meridians=False)
    assert MERIDIANS not in [c.name for c in free.constraints]
    assert "refine" not in free.metadata and free.metadata["continuation"] == ()
    assert len(held.metadata["continuation"]) == 2
    assert np.array_equal(free.vertices, held.vertices) and free.n_facets == 24
    assert energy(free) == pytest.approx(energy(held), rel=1e-14)


def _without_meridians(s):
    """The scene ``s`` without its meridian constraint (the builder appends it last), its
    vertices free of it."""
    k = [c.name for c in s.constraints].index(MERIDIANS)
    return replace(s, constraints=s.constraints[:k],
                   vertex_constraints=tuple(tuple(c for c in vc if c != k)
                                            for vc in s.vertex_constraints),
                   edge_constraints=tuple(tuple(c for c in ec if c != k)
                                          for ec in s.edge_constraints), metadata={})


def _free_reduced_eigenvalues(sol):
    """The dense eigenvalues of the Hessian of the Lagrangian of ``sol``'s scene without its
    meridian constraint, on the tangent space of the volume and the plates (gauge removed),
    and the reduced gradient relative to the gradient (the held state is stationary in the
    free problem: each vertex on a mirror plane of the mesh)."""
    import scipy.linalg as sla
    from lisfem.solver.tangential import gauged
    free = _without_meridians(sol.scene)
    prob = SurfaceProblem(free)
    p = sol.pressures["1"]
    lin = gauged(prob, free.vertices, prob.linearize(free.vertices, [p]))
    Z = sla.null_space(np.vstack([lin.volume_jac, lin.cons_jac.toarray()]))
    g = np.abs(Z.T @ (lin.grad - p * lin.volume_jac[0])).max() / np.abs(lin.grad).max()
    return np.linalg.eigvalsh(Z.T @ lin.hess.toarray() @ Z), g


@pytest.mark.slow
@pytest.mark.parametrize("theta, negative", [(60, 2), (100, 0)])
def test_the_free_saddle_is_the_straight_or_necked_tube(theta, negative):
    """The diagnosis across angles: at the 24-facet equilibrium held in the meridian planes
    the free problem's smallest reduced eigenvalues are (measured) -0.144 and -0.033 at 60
    degrees (a neck), -4.2e-3 and -1.5e-3 at 90 (the cylinder), and +1.08e-2 at 100,
    +1.5e-2 at 105, +2.3e-2 at 110, +2.0e-2 at 120 (a barrel): the tangential (ring twist)
    modes fall where the meridian is straight or necked and are stiff where it bulges. The
    exact cylinder is stable (gap 1 < pi R = 1.77), so the saddle is the discretisation's."""
    sol = surface_driver.minimize(sb.plates_drop(1.0, 1.0, d(theta), resolution=0))
    assert sol.success, sol.message
    lam, g = _free_reduced_eigenvalues(sol)
    assert g < 1e-9
    assert np.sum(lam < 0) == negative, lam[:4]
    if negative:
        assert lam[negative - 1] < -0.02                   # measured -0.0327
    else:
        assert lam[0] > 5e-3                               # measured +1.08e-2


@pytest.mark.slow
def test_free_vertices_converge_on_an_obtuse_drop_against_the_exact_bridge():
    """Free vertices at 120 degrees (a drop pressed between non-wetting plates, bulging):
    solve_with_error over 24, 96, 384 facets, every level a true minimum by inertia, no flip,
    smallest angle about 51 degrees, order 2 (measured ratios 4.19, 4.05), and the bars cover
    the true errors (measured: energy 4.3923481 +- 7.1e-4, exact 4.3924545, true error 1.06e-4,
    6.7 times; pressure 2.7000374 +- 6.1e-4, exact 2.7001130, 8.1 times). About 50 s."""
    ex = reference.plates_drop_exact(1.0, 1.0, d(120))
    est = lisfem.solve_with_error(sb.plates_drop(1.0, 1.0, d(120), resolution=2,
                                                 meridians=False))
    assert est.solution.success, est.solution.message
    assert all(lv["negative_eigenvalues"] == 0 for lv in est.solution.levels)
    assert all(lv["min_angle"] > 45 for lv in est.solution.levels)
    e = [lv["energy"] - ex.energy for lv in est.solution.levels]
    assert all(a > 0 for a in e)
    assert 4.1 < e[0] / e[1] < 4.3 and 3.95 < e[1] / e[2] < 4.15
    for name, value, ratio in (("energy", ex.energy, (5.5, 8.0)),
                               ("pressure_1", ex.pressure, (6.5, 9.5))):
        err = abs(est.best(name) - value)
        assert ratio[0] * err <= est.error(name) <= ratio[1] * err, (name, err, est.error(name))
