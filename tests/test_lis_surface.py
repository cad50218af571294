"""lis_droplet("surface"): the LIS droplet as three triangulated interfaces on a triple line.

Fast: the builder's topology (triple-line edges on three facets, one of each interface; contact
edges counter-clockwise on their constraints), its energy against an independent sum (tensions
times areas plus the wetting weights times the contact polygons' areas), equiangulation never
flipping a triple-line edge, refinement keeping the triple line. Slow: the solves (a true
minimum on every level, volumes met) and the cross-model check against the axisymmetric model.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.lis.droplet_surface import INNER, OUTER, below_substrate
from lisfem.lis.measure_surface import fit_sphere, measure_lis_surface, ring_vertices
from lisfem.mesh.triangles import edge_facets, equiangulate, min_angle_deg, refine
from lisfem.model import surface_integrals
from lisfem.runtime import roundoff
from lisfem.solver import surface_driver

D = math.radians
#: the paper's Fig. 3 angles (lisfem.lis.figures: symmetric(40), CB 15 deg, droplet volume 1);
#: oil volume 0.02 gives the pressure ratio 0.7615 (inside Fig. 3's 0.02 .. 1)
FIG3 = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15),
            droplet_volume=1.0, oil_volume=0.02)


def build(**kw):
    return lisfem.lis_droplet("surface", **{**FIG3, **kw})


def _polygon_area(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_topology_triple_line_and_contact_lines():
    s = build(n_azimuth=8)
    ef = edge_facets(s)
    fi = np.asarray(s.facet_interface)
    counts = np.array([len(f) for f in ef])
    three = np.flatnonzero(counts == 3)
    assert len(three) == 8                      # the triple loop
    for e in three:
        assert sorted(fi[[f for f, _ in ef[e]]].tolist()) == [0, 1, 2]   # wg, ow, og
    assert set(counts.tolist()) == {1, 2, 3}    # boundary edges: the two contact lines
    names = [c.name for c in s.constraints]
    for name in (INNER, OUTER):
        c = names.index(name)
        on = [e for e, cs in enumerate(s.edge_constraints) if c in cs]
        assert len(on) == 8 and all(counts[e] == 1 for e in on)
        # counter-clockwise seen from above: every edge turns positively about the z axis
        p = s.vertices[s.edges[on]]
        assert np.all(p[:, 0, 0] * p[:, 1, 1] - p[:, 0, 1] * p[:, 1, 0] > 0)
        assert np.all(p[:, :, 2] == 0.0)


def test_energy_and_volumes_independent_sums():
    s = build(n_azimuth=10, wg_edges=2, ridge_edges=2)
    m = s.metadata
    area = s.facet_areas()
    fi = np.asarray(s.facet_interface)
    tens = {0: m["gamma_wg"], 1: m["gamma_ow"], 2: m["gamma_og"]}
    expect = sum(tens[i] * area[fi == i].sum() for i in range(3))
    rings = ring_vertices(s)
    for key, w in (("contact_ow", m["gamma_ow"] * math.cos(m["theta_ow_cb"])),
                   ("contact_og", -m["gamma_og"] * math.cos(m["theta_og_cb"]))):
        p = s.vertices[rings[key]]
        order = np.argsort(np.arctan2(p[:, 1], p[:, 0]))
        expect += w * _polygon_area(p[order])
    got = surface_integrals.energy(s)
    assert got == pytest.approx(expect, rel=1e-12)
    # the volumes: the plane z = 0 closing each body adds nothing to the field (0, 0, z) nor
    # to (x, y, z)/3 (the origin is on it), so the two fields' volumes agree without it
    vol = surface_integrals.body_volumes(s)
    other = replace(s, symmetric_content=True).body_volumes()
    assert np.all(vol > 0)
    assert np.allclose(vol, other, rtol=1e-12, atol=0)


def _book(n_leaves, interfaces=None):
    """Leaves (triangles) about the edge (-1, 0, 0) -> (1, 0, 0), their apexes near its
    midpoint: each pair's opposite angles sum to far more than pi."""
    from lisfem.model.surface import Surface
    apex = [(0.0, 0.1, 0.0), (0.0, -0.1, 0.0), (0.0, 0.0, 0.1)][:n_leaves]
    v = np.array([(-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)] + apex)
    tri = [(0, 1, 2), (1, 0, 3), (0, 1, 4)][:n_leaves]
    fi = np.arange(n_leaves) if interfaces is None else interfaces
    return Surface.from_triangles(v, tri, facet_interface=fi,
                                  interface_names=("wg", "ow", "og"))


def test_equiangulate_never_flips_a_triple_line_edge():
    flipped, count = equiangulate(_book(2, [0, 0]))   # the control: one interface, it flips
    assert count == 1
    for book in (_book(3), _book(3, [0, 0, 0])):    # three leaves: never, whatever interface
        flipped, count = equiangulate(book)
        assert count == 0 and np.array_equal(flipped.edges, book.edges)


def test_refine_keeps_the_triple_line():
    s = build(n_azimuth=8)
    r = refine(s)
    ef = edge_facets(r)
    fi = np.asarray(r.facet_interface)
    three = [e for e, f in enumerate(ef) if len(f) == 3]
    assert len(three) == 16
    for e in three:
        assert sorted(fi[[f for f, _ in ef[e]]].tolist()) == [0, 1, 2]
    rings = ring_vertices(r)
    assert len(rings["triple"]) == 16
    assert len(rings["contact_ow"]) == len(rings["contact_og"]) == 16
    assert np.all(r.vertices[rings["contact_ow"], 2] == 0.0)
    assert np.all(r.vertices[rings["contact_og"], 2] == 0.0)


def test_measures_on_an_exact_cap():
    """The sphere fit and the angles on the start, whose wg rings lie on the guess's sphere."""
    s = build(n_azimuth=12, wg_edges=4)
    ms = measure_lis_surface(s)
    c, R = fit_sphere(s.vertices[np.unique(s.facet_vertices[np.asarray(s.facet_interface) == 0])])
    assert ms.r_wg == R
    # the guess's cap: the vanishing-ridge sphere, all rings on it
    pts = s.vertices[np.unique(s.facet_vertices[np.asarray(s.facet_interface) == 0])]
    assert np.ptp(np.linalg.norm(pts - c, axis=1)) < 1e-10     # exact but for round-off
    assert ms.theta_app.spread < 1e-9 and ms.h.spread < 1e-10 and ms.r.spread < 1e-10
    cos_t = (ms.h.mean - c[2]) / R
    assert ms.theta_app.mean == pytest.approx(math.acos(cos_t), rel=1e-10)
    assert below_substrate(s) > 0


def test_bad_input_is_refused():
    with pytest.raises(TypeError, match="n_azimuth only apply to model='surface'"):
        lisfem.lis_droplet("axisymmetric", **FIG3, n_azimuth=8)
    with pytest.raises(ValueError, match="n_azimuth must be an integer >= 3"):
        build(n_azimuth=2)
    with pytest.raises(ValueError, match="element must be one of"):
        build(element="arc")
    with pytest.raises(ValueError):
        build(theta_o=D(50))                    # the Neumann angles do not sum to 360


@pytest.mark.slow
def test_coarsest_level_is_a_true_minimum_with_both_volumes():
    """The 108-facet start solved: converged, no negative eigenvalue (inertia), both volumes
    met, every free vertex above the substrate, pressures of the axisymmetric signs. Every
    vertex free (``meridians=False``; the default holds the contact lines' azimuths)."""
    s = build(meridians=False)
    sol = surface_driver.minimize(s, refinements=0)
    assert sol.success, sol.message
    lv = sol.levels[0]
    assert lv["negative_eigenvalues"] == 0
    vol = surface_integrals.body_volumes(sol.scene)
    assert vol == pytest.approx([FIG3["droplet_volume"], FIG3["oil_volume"]], rel=1e-11)
    assert below_substrate(sol.scene) > 0
    assert sol.pressures["droplet"] > 0 > sol.pressures["oil"]


@pytest.mark.slow
def test_two_levels_true_minima_energy_towards_the_axisymmetric_droplet():
    """Levels of 108 and 432 facets (flips by equiangulation between solves): true minima,
    volumes met, every free vertex above the plane; the energy above the axisymmetric droplet's
    3.6840135295 by 4.95e-2 and 1.71e-2 (ratio 0.346: the one-ring ridge is not yet in the
    asymptotic range, docs/surface-model.md "The LIS droplet in 3D"); the theta_app spread
    around the triple line is 1.2e-12 rad on the 12-fold symmetric start's level, 6.0e-7 on
    the next."""
    ax = lisfem.solve_with_error(lisfem.lis_droplet("axisymmetric", **FIG3, resolution=16),
                                 accuracy=1e-7)
    assert ax.solution.success
    e_axi = ax.best("energy")
    sol = surface_driver.minimize(build(meridians=False), refinements=1)    # every vertex free
    assert sol.success, sol.message
    diffs = []
    for lv, ls in zip(sol.levels, sol.level_solutions):
        assert lv["negative_eigenvalues"] == 0
        vol = surface_integrals.body_volumes(ls.scene)
        assert vol == pytest.approx([FIG3["droplet_volume"], FIG3["oil_volume"]], rel=1e-11)
        assert below_substrate(ls.scene) > 0
        diffs.append(ls.energy - e_axi)
    assert [ls.scene.n_facets for ls in sol.level_solutions] == [108, 432]
    assert 0 < diffs[1] < diffs[0] < 0.06                    # measured 4.95e-2, 1.71e-2
    assert 0.25 < diffs[1] / diffs[0] < 0.40                 # measured 0.346
    m0, m1 = (measure_lis_surface(ls.scene) for ls in sol.level_solutions)
    assert m0.theta_app.spread < 1e-9                        # measured 1.2e-12
    assert m1.theta_app.spread < 3e-6                        # measured 6.0e-7
    assert abs(m1.theta_app.mean - ax.best("theta_app")) < 0.03     # measured 8.8e-3 rad


def _azimuths(s):
    v = np.asarray(s.vertices)
    return np.arctan2(v[:, 1], v[:, 0])


def test_meridians_hold_each_vertex_and_place_each_midpoint():
    """``meridians=True``: every vertex but the apex and every edge carry the meridian
    constraint, zero on the start; refine_meridians (the surface's metadata["refine"]) keeps
    every vertex's azimuth and puts each midpoint on its parent edge's mean azimuth, a multiple
    of 2 pi / (2 n); the contact vertices stay on z = 0; below_substrate ignores the meridian
    constraint."""
    from lisfem.lis.droplet_surface import MERIDIANS, refine_meridians
    from lisfem.mesh.triangles import constraint_values
    from lisfem.solver.surface_driver import refine_level
    n = 8
    s = build(n_azimuth=n, meridians=True)
    default = build(n_azimuth=n)                     # the default: every vertex in its plane
    assert default.metadata["meridians"] is True and default.vertex_constraints == \
        s.vertex_constraints and default.edge_constraints == s.edge_constraints
    names = [c.name for c in s.constraints]
    m = names.index(MERIDIANS)
    apex = s.landmarks["apex"]
    assert all((m in cs) == (v != apex) for v, cs in enumerate(s.vertex_constraints))
    assert all(m in cs for cs in s.edge_constraints)
    assert s.metadata["refine"] is refine_meridians
    val, grad = constraint_values(s.constraints[m], np.delete(s.vertices, apex, axis=0))
    # zero on the start but for the round-off perturbation mode's relative shift eps of each
    # coordinate (--perturb): to first order |f| <= sqrt(3) eps |grad f| |x|
    pert = roundoff.settings()
    eps = pert[0] if pert else 0.0
    pts = np.delete(s.vertices, apex, axis=0)
    bound = 1e-14 + math.sqrt(3) * eps * np.linalg.norm(grad, axis=1) * np.linalg.norm(pts, axis=1)
    assert np.all(np.abs(val) < bound) and np.min(np.linalg.norm(grad, axis=1)) > 1
    r = refine_level(s)
    assert r.metadata["meridian_azimuths"] == 2 * n
    k = np.delete(_azimuths(r), r.landmarks["apex"]) / (2 * np.pi / (2 * n))
    assert np.max(np.abs(k - np.round(k))) < 1e-12
    assert np.allclose(_azimuths(r)[:s.n_vertices][np.arange(s.n_vertices) != apex],
                       np.delete(_azimuths(s), apex), rtol=0, atol=1e-13)
    pts = np.delete(r.vertices, r.landmarks["apex"], axis=0)
    val, grad = constraint_values(r.constraints[m], pts)
    bound = 1e-13 + math.sqrt(3) * eps * np.linalg.norm(grad, axis=1) * np.linalg.norm(pts, axis=1)
    assert np.all(np.abs(val) < bound)
    rings = ring_vertices(r)
    assert len(rings["triple"]) == 2 * n
    assert np.all(r.vertices[rings["contact_og"], 2] == 0.0)
    assert below_substrate(r) == pytest.approx(
        min(r.vertices[v, 2] for v, cs in enumerate(r.vertex_constraints)
            if not {0, 1}.intersection(cs)), abs=0)
    with pytest.raises(ValueError, match="meridians must be True, False or 'contact'"):
        build(meridians=1)


def test_contact_meridians_hold_only_the_contact_lines():
    """``meridians="contact"``: the meridian constraint on the two contact lines' vertices and
    edges only (every other vertex, the triple line's too, free); no flips between levels
    (``metadata["equiangulate"]`` False); refine_meridians keeps each contact vertex's azimuth
    and puts each contact midpoint on its edge's mean azimuth, the other midpoints staying the
    chords' midpoints."""
    from lisfem.lis.droplet_surface import CONTACT, INNER, MERIDIANS, OUTER
    from lisfem.solver.surface_driver import refine_level
    n = 8
    s = build(n_azimuth=n, meridians=CONTACT)
    names = [c.name for c in s.constraints]
    m, lines = names.index(MERIDIANS), {names.index(INNER), names.index(OUTER)}
    for cs in s.vertex_constraints + s.edge_constraints:
        assert (m in cs) == bool(lines.intersection(cs))
    assert sum(m in cs for cs in s.vertex_constraints) == 2 * n
    assert sum(m in cs for cs in s.edge_constraints) == 2 * n
    assert s.metadata["meridians"] == CONTACT and s.metadata["equiangulate"] is False
    r = refine_level(s)
    assert r.metadata["meridian_azimuths"] == 2 * n
    rings = ring_vertices(r)
    for key in ("contact_ow", "contact_og"):
        k = _azimuths(r)[rings[key]] / (2 * np.pi / (2 * n))
        assert len(k) == 2 * n and np.max(np.abs(k - np.round(k))) < 1e-12
    held = [v for v, cs in enumerate(r.vertex_constraints) if m in cs]
    assert sorted(held) == sorted(np.r_[rings["contact_ow"], rings["contact_og"]].tolist())
    e = np.asarray(s.edges)
    free = [j for j, cs in enumerate(s.edge_constraints) if not cs]
    mid = 0.5 * (s.vertices[e[free, 0]] + s.vertices[e[free, 1]])
    assert np.array_equal(r.vertices[s.n_vertices + np.asarray(free)], mid)


@pytest.mark.slow
def test_contact_lines_held_a_gauge_the_free_mesh_agrees():
    """The contact lines held (``meridians="contact"``) against every vertex free (``meridians=False``,
    without flips, ``metadata["equiangulate"] = False``) at the Fig. 3 parameters, levels 108 to
    1,728 facets: both true minima on every level, and their difference (the azimuthal
    reactions at the contact vertices) falls far faster than the discretisation error, so the
    held azimuths are a gauge of the lines' parametrisation (docs/surface-model.md "The default:
    meridian planes"). Measured: energy 3.47e-3, 6.84e-6, 2.99e-9 apart (falling by 507 and
    2,287) while the levels' energies change by 4.0e-2 and 9.7e-3 (by 4); theta_app 3.8e-3,
    7.5e-6, 7.6e-8 rad apart, the oil's pressure 8.1e-2, 1.2e-3, 1.1e-5. About 1 min."""
    out = {}
    for mer in ("contact", False):
        s = build(meridians=mer)
        s = replace(s, metadata={**s.metadata, "equiangulate": False})
        sol = surface_driver.minimize(s, refinements=2)
        assert sol.success, (mer, sol.message)
        assert all(lv["negative_eigenvalues"] == 0 for lv in sol.levels)
        out[mer] = [(ls.energy, measure_lis_surface(ls).theta_app.mean, ls.pressures["oil"])
                    for ls in sol.level_solutions]
    held, free = out["contact"], out[False]
    diff = [[abs(a - b) for a, b in zip(f, h)] for f, h in zip(free, held)]
    change = [abs(held[k + 1][0] - held[k][0]) for k in range(2)]     # 4.0e-2, 9.7e-3
    assert 2e-3 < diff[0][0] < 5e-3                                     # 3.47e-3: 108 facets
    assert diff[1][0] < 2e-5 and diff[2][0] < 1.5e-8                    # 6.84e-6, 2.99e-9
    assert diff[2][0] < 5e-6 * change[1]                                # 3.1e-7 of it
    assert diff[1][1] < 3e-5 and diff[2][1] < 4e-7                      # 7.5e-6, 7.6e-8 rad
    assert diff[1][2] < 5e-3 and diff[2][2] < 5e-5                      # 1.2e-3, 1.1e-5


def test_refine_meridians_puts_each_midpoint_on_its_edges_mean_azimuth():
    """Each refined midpoint lies on its parent edge's mean azimuth (the mean of its ends' on the
    meridian constraint), its radius and height the chord midpoint's, on meshes whose chords'
    midpoints lie far off it (6 azimuths, then 12: Newton onto r sin(N phi / 2) could land on
    another plane, as it did at oil volume 0.1: docs/surface-model.md)."""
    from lisfem.lis.droplet_surface import MERIDIANS
    from lisfem.solver.surface_driver import refine_level
    s = build(n_azimuth=6, meridians=True, oil_volume=0.1)
    for _ in range(2):
        r = refine_level(s)
        m = [c.name for c in s.constraints].index(MERIDIANS)
        e = np.asarray(s.edges)
        x = s.vertices
        on = np.array([m in cs for cs in s.vertex_constraints])
        phi = np.arctan2(x[:, 1], x[:, 0])
        want = []
        for a, b in e:
            ends = [phi[v] for v in (a, b) if on[v]]
            want.append(math.atan2(sum(math.sin(t) for t in ends),
                                   sum(math.cos(t) for t in ends)))
        y = r.vertices[s.n_vertices:]
        assert len(y) == len(e)
        got = np.arctan2(y[:, 1], y[:, 0])
        assert np.max(np.abs(np.angle(np.exp(1j * (got - np.array(want)))))) < 1e-12
        mid = 0.5 * (x[e[:, 0]] + x[e[:, 1]])
        assert np.allclose(np.hypot(y[:, 0], y[:, 1]), np.hypot(mid[:, 0], mid[:, 1]),
                           rtol=0, atol=1e-14)
        assert np.allclose(y[:, 2], mid[:, 2], rtol=0, atol=1e-15)
        s = r


@pytest.mark.slow
def test_meridians_three_levels_energy_against_the_axisymmetric_droplet():
    """meridians=True at the Fig. 3 parameters: the levels of 108, 432 and 1,728 facets are
    true minima (inertia) with both volumes met, and solve_with_error's energy, 3.6842342 +-
    4.5e-4, holds the axisymmetric droplet's 3.6840135 (difference 2.2e-4: the bar is 2.0
    times it; every midpoint on its edge's mean azimuth since refine_meridians rotates it
    there, before which the third level differed: 3.6843589 +- 4.0e-4). The energy's
    differences shrink by 3.77. Only the energy is claimed on three levels: the estimator flags
    P_oil, theta_app and h as not yet asymptotic, and the bars of P_droplet and r are too
    small (2.6x, 2.3x; docs/surface-model.md "The fourth level with meridians", where four
    levels' bars hold every quantity: benchmarks/lis3d_levels.py). theta_app's spread around
    the triple line is round-off on the 12-fold symmetric level and 2.4e-8, 3.4e-8 rad on the
    next two. About 2 min of wall time at a load of 20 (16 min before the sparse Gram solves)."""
    ax = lisfem.solve_with_error(lisfem.lis_droplet("axisymmetric", **FIG3, resolution=16),
                                 accuracy=1e-7)
    assert ax.solution.success
    est = lisfem.solve_with_error(build(meridians=True),
                                  measure=lambda sol: measure_lis_surface(sol.scene).scalars())
    sol = est.solution
    assert sol.success, sol.message
    assert [lv["facets"] for lv in sol.levels] == [108, 432, 1728]
    assert all(lv["negative_eigenvalues"] == 0 for lv in sol.levels)
    for ls in sol.level_solutions:
        vol = surface_integrals.body_volumes(ls.scene)
        assert vol == pytest.approx([FIG3["droplet_volume"], FIG3["oil_volume"]], rel=1e-11)
        assert below_substrate(ls.scene) > 0
    e = [lm["energy"] for lm in est.level_measures]
    d = np.diff(e)
    assert 3.6 < d[0] / d[1] < 4.0                                   # measured 3.77
    diff = est.best("energy") - ax.best("energy")
    bar = est.error("energy") + ax.error("energy")
    assert abs(diff) <= bar                                          # 2.21e-4 <= 4.49e-4
    assert bar < 3 * abs(diff)                                       # measured 2.03
    assert est.asymptotic["energy"]
    assert not est.asymptotic["pressure_oil"]                        # not claimed
    spreads = [lm["theta_app_spread"] for lm in est.level_measures]
    assert spreads[0] < 1e-12 and max(spreads[1:]) < 1e-7             # 2.4e-8, 3.4e-8


@pytest.mark.slow
def test_meridians_four_levels_every_bar_holds_the_axisymmetric_droplet():
    """meridians=True at the Fig. 3 parameters, four levels (108 to 6,912 facets; the accuracy
    loop stopped by max_edges after the fourth): every converged level a true minimum, and for
    the energy, both pressures, theta_app, h, r, a and b the sum of the two error bars holds the
    surface-minus-axisymmetric difference and is at most five times it (measured ratios 3.65,
    1.24, 4.52, 4.63, 3.82, 1.24, 3.26, 4.32; docs/surface-model.md "The fourth level with
    meridians", benchmarks/lis3d_levels.py). 14 s at a load of 1, about 3 min at a load of 20."""
    ax = lisfem.solve_with_error(lisfem.lis_droplet("axisymmetric", **FIG3, resolution=16),
                                 accuracy=1e-9)
    assert ax.solution.success
    est = lisfem.solve_with_error(build(meridians=True), accuracy=1e-9, max_edges=20000,
                                  measure=lambda sol: measure_lis_surface(sol.scene).scalars())
    sol = est.solution
    assert sol.success, sol.message
    assert [lv["facets"] for lv in sol.levels] == [108, 432, 1728, 6912]
    assert all(lv["negative_eigenvalues"] == 0 for lv in sol.levels[:3])
    assert sol.min_reduced_eigenvalue > 0                            # the finest: 2.1e-6
    for ls in sol.level_solutions:
        vol = surface_integrals.body_volumes(ls.scene)
        assert vol == pytest.approx([FIG3["droplet_volume"], FIG3["oil_volume"]], rel=1e-11)
        assert below_substrate(ls.scene) > 0
    for name in ("energy", "pressure_droplet", "pressure_oil", "theta_app", "h", "r", "a", "b"):
        diff = abs(est.best(name) - ax.best(name))
        bar = est.error(name) + ax.error(name)
        assert diff <= bar <= 5 * diff, (name, diff, bar)


@pytest.mark.slow
@pytest.mark.parametrize("cb_deg", [20, 30])
def test_default_four_levels_at_cassie_baxter_angles_every_bar_holds(cb_deg):
    """The default (``meridians=True``) at Cassie-Baxter angles of 20 and 30 deg (the Fig. 3
    Neumann angles, oil volume 0.02), where ``meridians="contact"``'s third (20 deg) and fourth
    (30 deg) levels collapse (docs/surface-model.md "The default: meridian planes"): four
    levels (108 to 6,912 facets) are true minima, and for the energy, both pressures, both
    theta_app measures, h, r, a and b the sum of the bars holds the axisymmetric droplet's
    value within 5.5 times the difference (measured at 20 deg 3.57, 1.24, 5.02, 4.41, 4.25,
    4.22, 1.24, 3.84, 3.75; at 30 deg 3.59, 1.24, 5.13, 3.45, 4.91, 4.90, 1.24, 4.29, 4.55).
    64 s at a load of 12."""
    kw = dict(theta_ow_cb=D(cb_deg), theta_og_cb=D(cb_deg))
    ax = lisfem.solve_with_error(lisfem.lis_droplet("axisymmetric", **{**FIG3, **kw},
                                                    resolution=16), accuracy=1e-9)
    assert ax.solution.success
    est = lisfem.solve_with_error(build(**kw), accuracy=1e-9, max_edges=20000,
                                  measure=lambda sol: measure_lis_surface(sol).scalars())
    sol = est.solution
    assert sol.success, sol.message
    assert sol.scene.metadata["meridians"] is True
    assert [lv["facets"] for lv in sol.levels] == [108, 432, 1728, 6912]
    assert all(lv["negative_eigenvalues"] == 0 for lv in sol.levels[:3])
    assert sol.min_reduced_eigenvalue > 0
    for ls in sol.level_solutions:
        vol = surface_integrals.body_volumes(ls.scene)
        assert vol == pytest.approx([FIG3["droplet_volume"], FIG3["oil_volume"]], rel=1e-11)
        assert below_substrate(ls.scene) > 0
    for name in ("energy", "pressure_droplet", "pressure_oil", "theta_app", "theta_app_force",
                 "h", "r", "a", "b"):
        axname = "theta_app" if name == "theta_app_force" else name
        diff = abs(est.best(name) - ax.best(axname))
        bar = est.error(name) + ax.error(axname)
        assert diff <= bar <= 5.5 * diff, (name, diff, bar)


def _contact_levels(facets=(108, 432, 1728, 6912), ridge_edges=1, **kw):
    """solve_with_error on ``meridians="contact"``, four levels (``facets``; stopped by
    max_edges after the fourth), and the axisymmetric reference (resolution 16, accuracy 1e-9)."""
    from lisfem.lis.droplet_surface import CONTACT
    ax = lisfem.solve_with_error(lisfem.lis_droplet("axisymmetric", **{**FIG3, **kw},
                                                    resolution=16), accuracy=1e-9)
    assert ax.solution.success
    est = lisfem.solve_with_error(build(meridians=CONTACT, ridge_edges=ridge_edges, **kw),
                                  accuracy=1e-9, max_edges=30000,
                                  measure=lambda sol: measure_lis_surface(sol).scalars())
    sol = est.solution
    assert sol.success, sol.message
    assert [lv["facets"] for lv in sol.levels] == list(facets)
    assert all(lv["negative_eigenvalues"] == 0 for lv in sol.levels[:3])
    assert sol.min_reduced_eigenvalue > 0
    assert all(lv.get("flips", 0) == 0 for lv in sol.levels)       # the refined meshes kept
    for ls in sol.level_solutions:
        vol = surface_integrals.body_volumes(ls.scene)
        assert vol == pytest.approx([FIG3["droplet_volume"], kw.get("oil_volume",
                                                                    FIG3["oil_volume"])],
                                    rel=1e-11)
        assert below_substrate(ls.scene) > 0
        assert min_angle_deg(ls.scene) > 8                  # measured 10.8 to 11.4, 13.5 to 13.9
    return ax, est, [measure_lis_surface(ls).scalars() for ls in sol.level_solutions]


@pytest.mark.slow
def test_contact_meridians_four_free_levels_theta_app_and_its_spread():
    """meridians="contact" at the Fig. 3 parameters (every vertex free but the contact lines'):
    four levels (108 to 6,912 facets) are true minima with both volumes met, no flips and no
    facet thinner than 8 deg. theta_app's mean (the fitted sphere's and the force balance's)
    holds the axisymmetric droplet's 1.4552973 within the sum of the bars (measured: the bars
    7.9 and 7.7 times the differences 4.4e-5 and 3.4e-5: loose, not too small), its error
    falling by 3.1, 3.1, 3.6 (sphere) and 3.4, 3.4, 3.8 (force), towards the estimator's order
    2; so does the energy's bar (1.24 times). theta_app's spread around the triple line is
    round-off on the 12-fold symmetric coarsest level and falls by 4.2 and 4.7 (force balance:
    observed orders 2.1, 2.2, the mean's order 2) and by 20 and 3.4 (the fitted sphere's: 6.3e-7,
    3.2e-8, 9.3e-9 rad). About 3 min at a load of 18 (docs/surface-model.md "Free vertices on
    four levels")."""
    ax, est, lm = _contact_levels()
    for name, axname in (("theta_app", "theta_app"), ("theta_app_force", "theta_app"),
                         ("energy", "energy")):
        diff = abs(est.best(name) - ax.best(axname))
        bar = est.error(name) + ax.error(axname)
        assert diff <= bar <= 10 * diff, (name, diff, bar)           # 7.86, 7.66, 1.24
    # the cross-model check of h, r and the pressures: every bar holds the axisymmetric
    # value (measured ratios bar / difference 9.12, 1.24, 2.92, 1.14: h's loose, as theta_app's)
    for name, top in (("h", 12), ("r", 5), ("pressure_droplet", 5), ("pressure_oil", 5)):
        diff = abs(est.best(name) - ax.best(name))
        bar = est.error(name) + ax.error(name)
        assert diff <= bar <= top * diff, (name, diff, bar)
    th = ax.best("theta_app")
    for name, lo, hi in (("theta_app", 2.8, 4.0), ("theta_app_force", 3.1, 4.0)):
        err = [x[name] - th for x in lm]
        assert all(e > 0 for e in err)
        ratios = [err[k] / err[k + 1] for k in range(3)]
        assert all(lo < q < hi for q in ratios), (name, ratios)     # 3.09 3.09 3.64; 3.41 3.40 3.78
    sp = [x["theta_app_force_spread"] for x in lm]
    assert sp[0] < 1e-12
    assert 3.5 < sp[1] / sp[2] < 5.5 and 3.5 < sp[2] / sp[3] < 5.5, sp   # 4.18, 4.70
    sp = [x["theta_app_spread"] for x in lm]
    assert sp[0] < 1e-12 and sp[1] / sp[2] > 10 and 2.5 < sp[2] / sp[3] < 4.5, sp  # 20.0, 3.41


@pytest.mark.slow
def test_contact_meridians_four_free_levels_at_oil_volume_0_1_with_two_ridge_rings():
    """meridians="contact" at oil volume 0.1 (CB 15 deg), which needs two rings per ridge
    interface (with one its third level collapses halfway up the ow interface,
    docs/surface-model.md "Free vertices on four levels"): four levels (156 to 9,984 facets) are
    true minima; theta_app's finest value (the estimator finds it not asymptotic), the force
    balance's and the energy hold the axisymmetric values within bars of 1.13, 1.23 and 1.25
    times the differences (1.6e-4, 3.3e-4 rad, 6.5e-4); the errors of theta_app fall by 4.6,
    3.4, 3.7, and its spread by 11.0 then 4.07 (fitted sphere), 7.4 then 5.3 (force balance).
    About 1 min at a load of 20."""
    ax, est, lm = _contact_levels(facets=(156, 624, 2496, 9984), ridge_edges=2, oil_volume=0.1)
    for name, axname in (("theta_app", "theta_app"), ("theta_app_force", "theta_app"),
                         ("energy", "energy")):
        diff = abs(est.best(name) - ax.best(axname))
        bar = est.error(name) + ax.error(axname)
        assert diff <= bar <= 5 * diff, (name, diff, bar)            # 1.13, 1.23, 1.25
    # h, r and the pressures (the cross-model check): every bar holds the axisymmetric
    # value; h's and r's within 1.22-1.26 times the difference, the pressures' loose (18.7, 17.9)
    for name, top in (("h", 5), ("r", 5), ("pressure_droplet", 24), ("pressure_oil", 24)):
        diff = abs(est.best(name) - ax.best(name))
        bar = est.error(name) + ax.error(name)
        assert diff <= bar <= top * diff, (name, diff, bar)
    err = [x["theta_app"] - ax.best("theta_app") for x in lm]
    ratios = [err[k] / err[k + 1] for k in range(3)]
    assert all(3.0 < q < 5.0 for q in ratios), ratios                # 4.64, 3.37, 3.70
    for name, lo, hi in (("theta_app_spread", 3.2, 5.0), ("theta_app_force_spread", 4.0, 6.5)):
        sp = [x[name] for x in lm]
        assert sp[0] < 1e-12 and sp[1] > sp[2] and lo < sp[2] / sp[3] < hi, (name, sp)  # 4.07, 5.27
