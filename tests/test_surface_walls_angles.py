"""Walls at Young angles other than 90 degrees and CONTENT integrals on a wall (surface model).

Independent checks: the half (and quarter) spherical cap of
lisfem.exact.reference.wall_cap_exact (reflection in the walls), the sphere's sector of
wedge_drop_exact (a wedge of 120 degrees, the isoperimetric inequality in convex cones), the
volume by the symmetric field (x, y, z)/3 over the facets alone (the floor and the wall pass
through the origin, so they add nothing to it: no CONTENT integrand needed), the mirror
problem (the floor at 90 degrees and the wall at theta is the same drop turned about the
corner line), Surface Evolver's volume of a SOAPFILM file with a wall's CONTENT, and the
contact angle measured at each plane converging to its Young angle.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.assembly.surface_problem import SurfaceProblem
from lisfem.exact import reference
from lisfem.exact import surface_builders as sb
from lisfem.exact.surface_measure import mean_contact_angle
from lisfem.mesh.start_shapes import reverse_edges
from lisfem.model.surface_integrals import body_volumes, contact_orientation_problems
from lisfem.solver import surface_driver

d = math.radians


def symmetric_volume(s):
    """The body's volume by the field (x, y, z)/3 over the facets alone (no edge CONTENT)."""
    bare = replace(s, symmetric_content=True,
                   constraints=tuple(replace(c, content=None) for c in s.constraints))
    return float(body_volumes(bare)[0])


def test_the_builder_stores_each_contact_line_in_one_direction():
    """The diagnosis of the failed 75 degree drop: its contact edges were stored from the lower
    to the higher vertex index, some along the line and some against it, so the edge integral
    was no wetted area. The builder's lines run one way; one edge turned round is refused by
    name, never solved."""
    s = sb.corner_drop(1.0, resolution=0, theta_floor=d(60), theta_wall=d(75))
    assert contact_orientation_problems(s) == []
    names = [c.name for c in s.constraints]
    assert names == ["z = 0", "x >= 0", "x = 0"]
    wall_line = [e for e, cs in enumerate(s.edge_constraints) if 2 in cs]
    assert len(wall_line) == 6                       # the wall's 3 edges, halved (mound's re)
    bad = reverse_edges(s, wall_line[:1])
    assert "constraint 'x = 0'" in contact_orientation_problems(bad)[0]
    with pytest.raises(ValueError, match="run both ways"):
        SurfaceProblem(bad)
    # the energies at the start: k times each wetted area (the unit square on either plane)
    from lisfem.model.surface_integrals import energy
    e0 = energy(s)
    area = float(np.sum(s.facet_areas()))
    assert e0 == pytest.approx(area - math.cos(d(60)) - math.cos(d(75)), rel=1e-13)


def test_a_drop_against_a_wall_at_75_degrees_level0():
    """The 22-facet drop on the floor at 75 degrees against the wall x >= 0 at 90: converged, a
    true minimum by inertia, above the exact half cap by the measured 1.43e-2 (the levels'
    order 2 is in the slow test); the mirror problem (floor 90, wall 75) has the same energy
    and pressure, and its wall line's vertices stay on the wall."""
    ex = reference.wall_cap_exact(1.0, d(75))
    a = surface_driver.newton(sb.corner_drop(1.0, resolution=0, theta_floor=d(75)))
    b = surface_driver.newton(sb.corner_drop(1.0, resolution=0, theta_wall=d(75)))
    assert a.success and b.success, (a.message, b.message)
    assert a.levels[0]["negative_eigenvalues"] == 0 == b.levels[0]["negative_eigenvalues"]
    assert a.scene.n_facets == 22
    assert 0.0140 < a.energy / ex.energy - 1 < 0.0146                  # measured 1.432e-2
    assert abs(b.energy - a.energy) <= 1e-10 * a.energy
    assert abs(b.pressures["1"] - a.pressures["1"]) <= 1e-8 * a.pressures["1"]
    line = sorted({int(v) for e, cs in enumerate(b.scene.edge_constraints) if 2 in cs
                   for v in b.scene.edges[e]})
    assert np.all(np.abs(b.scene.vertices[line, 0]) <= 1e-12)


def test_content_on_a_tilted_wall_gives_the_volume():
    """The wedge of 120 degrees: the wall sin(w) x - cos(w) z >= 0 is not vertical, so its
    CONTENT (y z, 0, 0) along the contact edges holds part of the volume. At the start (the
    box mapped onto the wedge) and at the 22-facet minimum the assembled volume equals the
    symmetric-field volume of the facets alone (exact for flat facets), and the wall's part is
    not small."""
    s = sb.corner_drop(1.0, resolution=0, wedge=d(120))
    v0 = float(body_volumes(s)[0])
    assert v0 == pytest.approx(symmetric_volume(s), rel=1e-13)
    sol = surface_driver.newton(s)
    assert sol.success, sol.message
    assert sol.levels[0]["negative_eigenvalues"] == 0
    x = sol.scene
    assert symmetric_volume(x) == pytest.approx(1.0, rel=1e-11)
    facets_only = float(body_volumes(replace(x, constraints=tuple(
        replace(c, content=None) for c in x.constraints)))[0])
    assert 0.2 < facets_only - 1.0 < 0.25                  # the wall's part, measured -0.226
    ex = reference.wedge_drop_exact(1.0, d(120))
    assert 0.022 < sol.energy / ex.energy - 1 < 0.026                  # measured 2.38e-2


def test_a_soapfilm_wall_content_counts_as_surface_evolver_counts_it(tmp_path):
    """datafiles/corner_drop.fe with its wall not GLOBAL, on the contact edges 8, 9, 12 only,
    and a CONTENT (0, z, 0): Surface Evolver 2.70 reports body[1].volume 2.2e-16 at load (the
    facets' 1 minus the edge 8->5's 1), and 1 without the CONTENT; lisfem reads the same."""
    import os
    from lisfem.evolver.datafile import load_datafile
    src = open(os.path.join(os.path.dirname(__file__), "..", "datafiles",
                            "corner_drop.fe")).read()
    src = src.replace("constraint 2 global nonnegative", "constraint 2 nonnegative")
    for old in ("5   0.0  0.0 1.0\n", "8   0.0  1.0 1.0\n", "8   8 5\n", "9   1 5\n",
                "12  4 8\n"):
        assert old in src
        src = src.replace(old, old[:-1] + " constraint 2\n")
    plain = load_datafile(src)
    with_content = load_datafile(src.replace("formula: x = 0\n",
                                             "formula: x = 0\ncontent:\nc1: 0\nc2: z\nc3: 0\n"))
    assert float(body_volumes(plain.surface)[0]) == pytest.approx(1.0, rel=1e-14)
    assert abs(float(body_volumes(with_content.surface)[0])) <= 1e-14


@pytest.mark.slow
@pytest.mark.parametrize("scene, exact, ratio", [
    (dict(theta_floor=d(75)), lambda: reference.wall_cap_exact(1.0, d(75)), (3.5, 6.0)),
    (dict(wedge=d(120)), lambda: reference.wedge_drop_exact(1.0, d(120)), (4.5, 7.0)),
])
def test_wall_drops_against_their_exact_answers(scene, exact, ratio):
    """solve_with_error over 22, 88, 352 facets: the bars cover the true errors of the energy
    and the pressure within the stated multiples (measured: the floor at 75 degrees 2.5983176
    +- 1.5e-4, true error 3.1e-5, 4.8 times; the 120 degree wedge 3.3529801 +- 5.8e-4, true
    9.8e-5, 5.9 times; the pressures' bars the same multiples), every level a true minimum,
    the levels' errors at order 2. About 25 s each."""
    ex = exact()
    est = lisfem.solve_with_error(sb.corner_drop(1.0, resolution=2, **scene))
    assert est.solution.success, est.solution.message
    assert all(lv["negative_eigenvalues"] == 0 for lv in est.solution.levels)
    for name, value in (("energy", ex.energy), ("pressure_1", ex.pressure)):
        err = abs(est.best(name) - value)
        assert ratio[0] * err <= est.error(name) <= ratio[1] * err, (name, err, est.error(name))
    e = [lv["energy"] - ex.energy for lv in est.solution.levels]
    assert all(a > 0 for a in e)
    assert 3.7 < e[0] / e[1] < 4.4 and 3.8 < e[1] / e[2] < 4.4


@pytest.mark.slow
def test_both_planes_away_from_90_degrees_converge_to_young():
    """The floor at 75 and the wall at 60 degrees (no closed form): 22, 88, 352 facets, each a
    true minimum; the energy's level differences shrink at order 2 (measured ratio 4.11), and
    the contact angle measured on each plane tends to its Young angle at order 1 (measured on
    the floor 70.46, 72.67, 73.79 deg, on the wall 55.79, 57.83, 58.86 deg; their order-1
    extrapolations 74.90 and 59.88). About 60 s."""
    sol = lisfem.minimize(sb.corner_drop(1.0, resolution=2, theta_floor=d(75),
                                         theta_wall=d(60)))
    assert sol.success, sol.message
    assert all(lv["negative_eigenvalues"] == 0 for lv in sol.levels)
    e = [lv["energy"] for lv in sol.levels]
    assert 3.9 < (e[0] - e[1]) / (e[1] - e[2]) < 4.3
    for name, young in (("z = 0", 75.0), ("x = 0", 60.0)):
        t = [math.degrees(mean_contact_angle(ls.scene, name)) for ls in sol.level_solutions]
        err = [young - a for a in t]
        assert all(x > 0 for x in err)
        assert 1.8 < err[0] / err[1] < 2.1 and 1.8 < err[1] / err[2] < 2.1
        assert abs(2 * t[2] - t[1] - young) < 0.15                  # measured 0.10, 0.12


def plates_drop(volume=1.0, gap=0.5, pressed_tension=1.0):
    """A closed drop squeezed between the plates z = 0 and z = gap: the crude cube of that
    height, its top and bottom faces held on the plates (equality constraints on their
    vertices and edges), those faces' facets of tension ``pressed_tension``."""
    from lisfem.mesh.start_shapes import crude_cube
    from lisfem.model.surface import SurfaceConstraint
    a = math.sqrt(volume / gap)
    s = crude_cube(1.0, target=volume)
    v = np.array(s.vertices) * np.array([a, a, gap]) - np.array([a / 2, a / 2, 0.0])
    s = s.with_vertices(v)
    lo = SurfaceConstraint("z = 0", lambda x, y, z, xp: z)
    hi = SurfaceConstraint("z = gap", lambda x, y, z, xp: z - gap)
    z = v[:, 2]
    where = np.where(z == 0.0, 0, np.where(z == gap, 1, -1))
    vc = tuple(() if w < 0 else (int(w),) for w in where)
    ec = tuple((int(where[a_]),) if where[a_] >= 0 and where[a_] == where[b_] else ()
               for a_, b_ in s.edges)
    ft = where[s.facet_vertices]
    pressed = (ft[:, 0] >= 0) & (ft == ft[:, :1]).all(axis=1)
    return replace(s, constraints=(lo, hi), vertex_constraints=vc, edge_constraints=ec,
                   facet_tension=np.where(pressed, pressed_tension, 1.0))


def test_a_face_pressed_flat_has_its_null_modes_left_out_of_the_count():
    """The 24-facet drop between two plates with its faces on them: the two face centres can
    slide in their plates at no cost (four exact null directions: dense reduced eigenvalues
    below 1e-8 in magnitude, measured 2.5e-16; the others above 1e-3);
    lisfem.solver.pressed finds those two vertices and, with their in-plane rows, the inertia
    count is 0 (a minimum on the complement), as the dense eigenvalues of the same reduced
    Hessian say (the smallest 0.019, measured)."""
    import scipy.linalg as sla
    from lisfem.solver.pressed import pressed_rows, pressed_vertices
    from lisfem.solver.tangential import gauged
    sol = surface_driver.newton(plates_drop())
    assert sol.success, sol.message
    assert sol.levels[0]["negative_eigenvalues"] == 0
    prob = SurfaceProblem(sol.scene)
    x = sol.scene.vertices
    centres = sorted(v for v, _, _ in pressed_vertices(prob, x))
    assert len(centres) == 2 and sorted(np.round(x[centres, 2], 12)) == [0.0, 0.5]
    lin = prob.linearize(x, [sol.pressures["1"]])
    g = gauged(prob, x, lin)
    keep = np.setdiff1d(np.arange(prob.n), prob.gauge_pins(x))
    H = g.hess.toarray()
    A = np.vstack([g.volume_jac, g.cons_jac.toarray()])
    Z = sla.null_space(A)
    lam = np.linalg.eigvalsh(Z.T @ H @ Z)
    assert np.sum(np.abs(lam) < 1e-8) == 4 and lam[np.abs(lam) >= 1e-8].min() > 1e-3
    Zp = sla.null_space(np.vstack([A, pressed_rows(prob, x, keep).toarray()]))
    lam_p = np.linalg.eigvalsh(Zp.T @ H @ Zp)
    assert Zp.shape[1] == Z.shape[1] - 4 and lam_p.min() > 0.01          # measured 0.019


def test_the_60_degree_wedge_on_its_lune_converges_level0():
    """wedge_drop: the 60 degree wedge meshed as a lune about the corner line, its vertices in
    planes through that line (corner_drop's mapped box collapses at the third level, the
    diagnosis in docs/surface-model.md). The 12-facet level converges to a true minimum, its
    volume by the symmetric field over the facets alone is 1 (the wall's CONTENT holds the
    rest of integral z dx dy), 2.32e-2 above the exact sector (measured 2.3223e-2); the
    floor's and the wall's contact vertices stay on their planes."""
    from lisfem.exact.surface_builders import wedge_drop
    ex = reference.wedge_drop_exact(1.0, d(60))
    sol = surface_driver.newton(wedge_drop(1.0, d(60)))
    assert sol.success, sol.message
    assert sol.levels[0]["negative_eigenvalues"] == 0
    x = sol.scene
    assert symmetric_volume(x) == pytest.approx(1.0, rel=1e-11)
    assert 0.0230 < sol.energy / ex.energy - 1 < 0.0234
    v = x.vertices
    wall = math.sin(d(60)) * v[:, 0] - math.cos(d(60)) * v[:, 2]
    assert wall.min() > -1e-12 and np.sum(np.abs(wall) <= 1e-12) == 5      # tips and 3 more
    assert np.sum(np.abs(v[:, 2]) <= 1e-12) == 5


def test_wedge_drop_refuses_a_wedge_off_its_planes():
    """2 pi n_phi / wedge must be an even integer (the floor and the wall among the meridian
    planes): 50 degrees with n_phi 2 (14.4 planes) is refused by name; n_phi 5 (36) is built."""
    from lisfem.exact.surface_builders import wedge_drop
    from lisfem.model.validation import InputError
    with pytest.raises(InputError, match="even integer"):
        wedge_drop(1.0, d(50), n_phi=2)
    assert wedge_drop(1.0, d(50), n_phi=5).n_facets == 2 * 5 + 2 * 2 * 5


@pytest.mark.slow
def test_the_60_degree_wedge_against_its_sector():
    """solve_with_error on wedge_drop at 60 degrees over 12, 48, 192 facets: every level a true
    minimum, the errors at order 2 (measured ratios 3.99, 3.99: 2.322e-2, 5.823e-3, 1.459e-3),
    the bars covering the true errors of the energy and the pressure (measured 2.6613524 +-
    2.0e-5, exact 2.6613401, true error 1.23e-5, 1.63 times; the pressure 1.63 times). About
    80 s on a loaded machine."""
    from lisfem.exact.surface_builders import wedge_drop
    ex = reference.wedge_drop_exact(1.0, d(60))
    est = lisfem.solve_with_error(wedge_drop(1.0, d(60), resolution=2))
    assert est.solution.success, est.solution.message
    assert all(lv["negative_eigenvalues"] == 0 for lv in est.solution.levels)
    e = [lv["energy"] - ex.energy for lv in est.solution.levels]
    assert all(a > 0 for a in e)
    assert 3.9 < e[0] / e[1] < 4.1 and 3.9 < e[1] / e[2] < 4.1
    for name, value in (("energy", ex.energy), ("pressure_1", ex.pressure)):
        err = abs(est.best(name) - value)
        assert 1.3 * err <= est.error(name) <= 2.2 * err, (name, err, est.error(name))


def test_wedge_drop_with_free_vertices_has_no_meridian_planes():
    """wedge_drop(meridians=False): the same lune start, no meridian constraint on any vertex
    or edge and no refine hook, the floor and the GLOBAL wall kept; any wedge is built (no
    planes' count to meet: 50 degrees with n_phi 2)."""
    from lisfem.exact.surface_builders import wedge_drop
    held, free = wedge_drop(1.0, d(60)), wedge_drop(1.0, d(60), meridians=False)
    assert [c.name for c in free.constraints] == [c.name for c in held.constraints][:2]
    assert all(set(vc) <= {0, 1} and 1 in vc for vc in free.vertex_constraints)
    assert all(set(ec) <= {0, 1} for ec in free.edge_constraints)
    assert "refine" not in free.metadata
    assert np.array_equal(free.vertices, held.vertices)
    assert wedge_drop(1.0, d(50), meridians=False).n_facets == 12


@pytest.mark.slow
def test_the_60_degree_wedge_with_free_vertices_against_its_sector():
    """The lune with free vertices (no meridian planes; on the sphere's sector the tangential
    modes are stiff): solve_with_error over 12, 48, 192 facets, every level a true minimum by
    inertia, order 2 (measured ratios 4.05, 4.02: 2.3223e-2, 5.734e-3, 1.425e-3 above the
    sector), every vertex on its side of the wall and the floor's contact line on the floor;
    the bars cover the true errors (measured 2.6613087 +- 9.3e-5, exact 2.6613401, true error
    3.1e-5, 2.98 times; the pressure 1.7742058 +- 6.2e-5, exact 1.7742267, 2.98 times).
    About 25 s."""
    from lisfem.exact.surface_builders import wedge_drop
    ex = reference.wedge_drop_exact(1.0, d(60))
    est = lisfem.solve_with_error(wedge_drop(1.0, d(60), resolution=2, meridians=False))
    assert est.solution.success, est.solution.message
    assert all(lv["negative_eigenvalues"] == 0 for lv in est.solution.levels)
    e = [lv["energy"] - ex.energy for lv in est.solution.levels]
    assert all(a > 0 for a in e)
    assert 3.95 < e[0] / e[1] < 4.15 and 3.95 < e[1] / e[2] < 4.15
    v = est.solution.scene.vertices
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    assert (math.sin(d(60)) * v[:, 0] - math.cos(d(60)) * v[:, 2]).min() > -1e-9 * diag
    assert v[:, 2].min() > -1e-9 * diag
    for name, value in (("energy", ex.energy), ("pressure_1", ex.pressure)):
        err = abs(est.best(name) - value)
        assert 2.3 * err <= est.error(name) <= 3.8 * err, (name, err, est.error(name))
