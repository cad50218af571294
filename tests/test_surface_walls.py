"""Walls (one-sided constraints) in the surface model: lisfem.solver.surface_walls.

Independent checks: the quarter and eighth sphere of lisfem.exact.reference.corner_drop_exact
(a drop in a corner, 90 degrees on every plane), the spherical cap without the wall, and the
translation invariance along the wall's normal (the wall forces sum to 0).
"""

import os
from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.assembly.surface_problem import SurfaceProblem
from lisfem.exact import catalogue, reference
from lisfem.exact import surface_builders as sb
from lisfem.mesh.start_shapes import open_box
from lisfem.model.surface import SurfaceConstraint
from lisfem.solver import surface_driver, surface_walls

DATA = os.path.join(os.path.dirname(__file__), "..", "datafiles")


def with_wall(s, con):
    """``s`` with the wall ``con`` on every vertex and edge (Surface Evolver's GLOBAL)."""
    k = len(s.constraints)
    return replace(s, constraints=s.constraints + (con,),
                   vertex_constraints=tuple(tuple(c) + (k,) for c in s.vertex_constraints),
                   edge_constraints=tuple(tuple(c) + (k,) for c in s.edge_constraints))


def test_open_box_start():
    s = open_box(1.0, walls=("left",))
    assert (s.n_vertices, s.n_facets) == (12, 16)
    assert [c.side for c in s.constraints] == [0, 1]
    assert all(1 in cs for cs in s.vertex_constraints)            # the wall is global
    s2 = open_box(1.0, walls=("left", "front"))
    assert (s2.n_vertices, s2.n_facets) == (10, 12)               # the unused corner dropped
    with pytest.raises(ValueError, match="walls"):
        open_box(1.0, walls=("top",))


def test_corner_drop_level0_holds_its_contact_line_and_balances():
    """The 16-facet quarter sphere: converged, a true minimum on the active set, the contact
    line's 4 vertices on the wall; every other vertex inside. The energy and volume are
    invariant under a translation along x, and the floor rows have no x part, so the wall
    forces sum to the x part of the KKT residual: |sum mu| <= sqrt(n) |g| r."""
    s = sb.corner_drop(1.0, walls=1, resolution=0)
    sol = surface_driver.newton(s)
    assert sol.success, sol.message
    lv = sol.levels[0]
    assert lv["negative_eigenvalues"] == 0
    forces = lv["wall_forces"]
    assert sorted(v for v, _ in forces) == [0, 2, 4, 6] and lv["wall_pairs"] == 12
    x = sol.scene.vertices
    assert np.all(np.abs(x[[0, 2, 4, 6], 0]) <= 1e-12)          # the rows to vol_rtol
    inside = np.setdiff1d(np.arange(12), [0, 2, 4, 6])
    assert x[inside, 0].min() > 0.1
    prob = SurfaceProblem(s)
    g = prob.linearize(x, [sol.pressures["1"]]).grad
    bound = np.sqrt(len(g)) * np.linalg.norm(g) * sol.residual
    assert abs(sum(forces.values())) <= bound
    # measured: the floor corners' multipliers -0.344, the top corners' +0.344 (the contact
    # line is held, not released: surface_walls docstring)
    assert max(forces.values()) > 0.3 and min(forces.values()) < -0.3


@pytest.mark.slow
@pytest.mark.parametrize("walls, ratio", [(1, (3.0, 6.0)), (2, (2.0, 4.0))])
def test_corner_drop_against_the_quarter_and_eighth_sphere(walls, ratio):
    """solve_with_error from the open box (16 / 12 facets, 2 refinements): measured, one wall
    3.0463284 +- 6.3e-4 (true error 1.45e-4, the bar 4.3 times it), two walls 2.4179404 +-
    1.3e-4 (true 4.75e-5, 2.8 times); the pressure's bars the same multiples. ~15 s each."""
    ex = reference.corner_drop_exact(1.0, walls)
    est = lisfem.solve_with_error(sb.corner_drop(1.0, walls=walls, resolution=2))
    assert est.solution.success, est.solution.message
    assert all(lv["negative_eigenvalues"] == 0 for lv in est.solution.levels)
    for name, exact in (("energy", ex.energy), ("pressure_1", ex.pressure)):
        err = abs(est.best(name) - exact)
        assert ratio[0] * err <= est.error(name) <= ratio[1] * err, (name, err, est.error(name))
    # the levels converge at order 2 towards the exact energy from above
    e = [lv["energy"] - ex.energy for lv in est.solution.levels]
    assert all(a > 0 for a in e)
    assert 3.8 < e[0] / e[1] < 4.4 and 3.8 < e[1] / e[2] < 4.4


def test_corner_drop_exact_closed_forms():
    q = reference.corner_drop_exact(1.0, 1)
    assert q.radius == pytest.approx((3.0 / np.pi) ** (1 / 3), rel=1e-15)
    assert q.energy == pytest.approx(np.pi * q.radius ** 2, rel=1e-15)
    # dE/dV = P (Laplace), by a central difference of the closed form
    for w in (0, 1, 2):
        h = 1e-4
        d = (reference.corner_drop_exact(1 + h, w).energy
             - reference.corner_drop_exact(1 - h, w).energy) / (2 * h)
        assert d == pytest.approx(reference.corner_drop_exact(1.0, w).pressure, rel=1e-7)
    # no wall: the 90 degree cap
    assert reference.corner_drop_exact(1.0, 0).energy == pytest.approx(
        reference.cap_3d_exact(1.0, np.pi / 2).energy, rel=1e-14)
    with pytest.raises(ValueError):
        reference.corner_drop_exact(1.0, 3)


def test_an_inactive_wall_changes_nothing():
    """A drop on z = 0 whose vertices are also held above z >= 0 by a wall: the contact
    vertices are on the plane (their wall is only checked), the others stay above it, so the
    levels are the cap's without the wall (same meshes, same energies) and above the exact
    cap by the measured discretisation errors."""
    drop = catalogue.sessile_drop("surface", volume=1.0, resolution=1)
    walled = with_wall(drop, SurfaceConstraint("z >= 0", lambda x, y, z, xp: z, side=1))
    a, b = lisfem.minimize(drop), lisfem.minimize(walled)
    assert a.success and b.success, (a.message, b.message)
    ex = reference.cap_3d_exact(1.0, np.pi / 2).energy
    for la, lb in zip(a.levels, b.levels):
        assert lb["wall_forces"] == {} and lb["wall_pairs"] > 0
        assert abs(lb["energy"] - la["energy"]) <= 1e-10 * la["energy"]
        assert lb["negative_eigenvalues"] == 0
    # measured: 2.97e-2 and 7.15e-3 relative above the exact cap (24 and 96 facets)
    rel = [lb["energy"] / ex - 1 for lb in b.levels]
    assert 0.027 < rel[0] < 0.032 and 0.0065 < rel[1] < 0.0085


@pytest.mark.slow
def test_an_inactive_wall_with_error_bars():
    """(c) through solve_with_error (20 to 320 facets): the walled cap's estimate against the
    exact cap; measured 3.83821 +- 5.6e-4, the true error 1.11e-4 (the bar 5.05 times it)."""
    drop = catalogue.sessile_drop("surface", volume=1.0, resolution=2)
    walled = with_wall(drop, SurfaceConstraint("z >= 0", lambda x, y, z, xp: z, side=1))
    est = lisfem.solve_with_error(walled)
    assert est.solution.success
    ex = reference.cap_3d_exact(1.0, np.pi / 2)
    err = abs(est.best("energy") - ex.energy)
    assert 3.0 * err <= est.error("energy") <= 5.5 * err


def test_a_start_through_the_wall_is_projected():
    """The open box moved 0.3 through its wall x >= 0: the 4 contact vertices (x = -0.3) are
    projected onto the wall and held there; the solve ends at the same 16-facet minimum as
    the box on the wall (the same discrete problem; a different path)."""
    s = sb.corner_drop(1.0, walls=1, resolution=0)
    ref = surface_driver.newton(s)
    shifted = s.with_vertices(s.vertices - np.array([0.3, 0.0, 0.0]))
    sol = surface_driver.newton(shifted)
    assert sol.success, sol.message
    assert sol.scene.vertices[:, 0].min() >= -1e-12              # on the wall to vol_rtol
    assert abs(sol.energy - ref.energy) <= 1e-9 * ref.energy
    assert sorted(v for v, _ in sol.levels[0]["wall_forces"]) == [0, 2, 4, 6]


def test_a_start_through_a_wall_it_cannot_reach_is_refused():
    """Contact vertices held on z = 0 by an equality cannot be projected onto a wall z >= 0.1
    (parallel to their plane): refused naming vertex and wall, never solved."""
    drop = catalogue.sessile_drop("surface", volume=1.0, resolution=0)
    walled = with_wall(drop, SurfaceConstraint("z >= 0.1", lambda x, y, z, xp: z - 0.1, side=1))
    with pytest.raises(ValueError, match=r"through wall 'z >= 0.1'"):
        lisfem.newton(walled)


def test_contact_line_pairs():
    s = sb.corner_drop(1.0, walls=2, resolution=0)
    prob = SurfaceProblem(s)
    line = surface_walls.contact_line_pairs(prob, s.vertices)
    names = [s.constraints[c].name for c in prob.wall_constraint[line]]
    x = s.vertices[prob.wall_vertex[line]]
    # the contact lines on the walls: on each wall's plane, none on the floor alone
    for n, p in zip(names, x):
        assert p[0 if n == "x >= 0" else 1] == 0.0
    assert len(line) == 2 * s.n_vertices and line.sum() == 6   # 3 vertices on each wall


def test_the_corner_drop_datafile_runs(tmp_path):
    """datafiles/corner_drop.fe (SOAPFILM, a NONNEGATIVE GLOBAL wall) is read, not refused, and
    `lisfem run --refine 1` solves it to the builder's 64-facet level (the same start),
    6.0e-3 above the exact quarter sphere."""
    import json
    from lisfem.cli import main
    out = tmp_path / "out.json"
    rc = main(["run", os.path.join(DATA, "corner_drop.fe"), "--refine", "1", "--json",
               str(out)])
    assert rc == 0
    rec = json.loads(out.read_text())
    assert rec["success"] and rec["facets"] == 64
    ref = lisfem.minimize(sb.corner_drop(1.0, walls=1, resolution=1))
    assert ref.success
    assert abs(rec["energy"] - ref.energy) <= 1e-10 * ref.energy
    ex = reference.corner_drop_exact(1.0, 1).energy
    assert 0.0055 < rec["energy"] / ex - 1 < 0.0065                 # measured 6.00e-3


def test_the_release_decision_spares_the_contact_line():
    """On the 16-facet quarter sphere with its 4 contact-line pairs held, the floor corners
    pull (multipliers -0.344, tests above): the release test flags exactly them, and the
    contact-line mask keeps them held."""
    s = sb.corner_drop(1.0, walls=1, resolution=0)
    ref = surface_driver.newton(s)
    pairs = [(v, 1) for v in (0, 2, 4, 6)]
    prob = SurfaceProblem(s, active_walls=pairs)
    from lisfem.solver import tangential
    out = tangential.run(prob, ref.scene.vertices, [ref.pressures["1"]])
    assert out.converged
    is_active = np.array([(int(v), int(c)) in prob.active_walls
                          for v, c in zip(prob.wall_vertex, prob.wall_constraint)])
    pull = surface_walls._pulling(prob, out, is_active)
    assert sorted(prob.wall_vertex[pull].tolist()) == [0, 2]
    line = surface_walls.contact_line_pairs(prob, out.coords)
    assert not (pull & ~line).any()
