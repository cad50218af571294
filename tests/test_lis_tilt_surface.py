"""The 3D LIS drop (surface model) on a tilted plate with heavy lubricant
(lisfem.lis.tilted_surface).

Checked on the converged coarsest mesh (12 azimuths, 108 facets; the paper's Fig. 3 angles,
droplet volume 1, oil volume 0.02, G = 1, both densities 1) against exact identities and an
independent builder:

- with the meridian planes released (free vertices), the held centroid's multiplier is the
  total weight along the slope (rho_d V_d + rho_o V_o) G sin(alpha) (translation invariance),
  at two tilts; with the planes (fixed in space) it is not: they share the load (measured
  f/W - 1 = 5e-5 to 7e-5 on this mesh);
- on the level plate the tilted builder's state is lis_droplet("surface", meridians=True) with
  the same gravity and densities on the same mesh (energy, pressures, vertices), its centroid
  force 0 and its uphill and downhill measures equal;
- on a tilted plate the oil drains downhill: the downhill ridge is the higher and its apparent
  angle the smaller, as in the 2D study (lisfem.lis.tilted), whose asymmetry is larger here;
- the force-balance angle on the level plate is the symmetric droplet's at every triple vertex;
  three tilted levels (to 1,728 facets) converge and each two-level bar holds the third level.
"""

from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.lis.pair_force import PAPER
from lisfem.lis.tilted import lis_droplet_tilted, measure_tilted
from lisfem.lis.tilted_surface import (lis_droplet_tilted_surface, measure_tilted_surface,
                                       release_meridians, total_weight_along_slope_surface,
                                       with_tilt_surface)

EPS = np.finfo(float).eps
ROUNDOFF = 300 * EPS
OIL = 0.02
G = 1.0


def build(alpha_deg, **kw):
    return lis_droplet_tilted_surface(**PAPER, oil_volume=OIL, alpha=np.radians(alpha_deg),
                                      gravity=G, **kw)


def solve(surface, **kw):
    sol = lisfem.newton(surface, **kw)
    assert sol.success, sol.message
    return sol


def residual_bound(*sols):
    """An identity of the KKT system holds to the residual Newton stopped at (relative), times
    the size of the forces (the pressures): 5 times that, or 300 eps (6.7e-14)."""
    res = max(s.residual for s in sols)
    scale = max(max(abs(p) for p in s.pressures.values()) for s in sols)
    return max(5.0 * res * max(scale, 1.0), ROUNDOFF)


def test_builder_terms_and_weight():
    s = build(30.0)
    assert s.gravity == pytest.approx(G * np.cos(np.radians(30.0)), rel=ROUNDOFF)
    dens = {b.name: b.density for b in s.bodies}
    assert dens == {"droplet": 1.0, "oil": 1.0}
    slopes = {t.name: t.weight for t in s.terms if t.name.startswith("slope/")}
    assert slopes == pytest.approx({"slope/droplet": 0.5, "slope/oil": 0.5}, rel=ROUNDOFF)
    assert total_weight_along_slope_surface(s) == pytest.approx((1.0 + OIL) * 0.5, rel=ROUNDOFF)
    level = with_tilt_surface(s, 0.0)
    assert level.gravity == G and total_weight_along_slope_surface(level) == 0.0
    assert release_meridians(s).metadata["meridians"] is False
    assert not any(c.name == "meridians" for c in release_meridians(s).constraints)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="alpha"):
        build(95.0)
    with pytest.raises(ValueError, match="oil_density"):
        build(10.0, oil_density=-1.0)
    with pytest.raises(ValueError, match="n_azimuth = 9 must be even"):
        build(10.0, n_azimuth=9)
    plain = lisfem.lis_droplet("surface", **PAPER, oil_volume=OIL)
    with pytest.raises(ValueError, match="not a lis_droplet_tilted_surface"):
        with_tilt_surface(plain, 0.1)
    with pytest.raises(ValueError, match="no meridian constraint"):
        release_meridians(release_meridians(build(10.0)))
    with pytest.raises(ValueError, match="meridian plane"):
        measure_tilted_surface(build(10.0, meridians=False, n_azimuth=9))


@pytest.mark.slow
@pytest.mark.parametrize("alpha_deg", [20.0, 35.0])
def test_released_force_is_the_total_weight_along_the_slope(alpha_deg):
    held = solve(build(alpha_deg))
    W = total_weight_along_slope_surface(held.scene)
    # with the meridian planes (fixed in space) the held centroid carries only part of the
    # load: measured f/W - 1 = 6.2e-5 at 20 deg, a discretisation error, far above round-off
    assert 1e-6 < abs(held.pressures["hold"] / W - 1) < 1e-3
    free = solve(release_meridians(held.scene), tol=1e-12)
    assert abs(free.pressures["hold"] - W) <= residual_bound(free)
    # released, the drop keeps its asymmetry (the vertices slide azimuthally only)
    assert free.energy < held.energy


def _level_plate_and_plain_droplet():
    """The tilted builder at alpha = 0 and lis_droplet("surface", meridians=True) with the
    same gravity and densities, each solved on its coarsest mesh, and the residual bound of
    their comparison."""
    tilted = solve(build(0.0))
    plain = lisfem.lis_droplet("surface", **PAPER, oil_volume=OIL, meridians=True)
    plain = replace(plain, gravity=G, bodies=tuple(replace(b, density=1.0)
                                                     for b in plain.bodies))
    ref = solve(plain)
    return tilted, ref, residual_bound(tilted, ref)


@pytest.mark.slow
def test_level_plate_is_the_plain_droplet_and_symmetric():
    tilted, ref, tol = _level_plate_and_plain_droplet()
    assert abs(tilted.energy - ref.energy) <= tol * abs(ref.energy)
    for b in ("droplet", "oil"):
        assert abs(tilted.pressures[b] - ref.pressures[b]) <= tol
    assert abs(tilted.pressures["hold"]) <= tol
    assert np.abs(np.asarray(tilted.scene.vertices) - np.asarray(ref.scene.vertices)).max() <= tol
    m = measure_tilted_surface(tilted)
    for q in ("theta_app", "h", "r", "a", "b"):
        assert abs(m[f"{q}_down"] - m[f"{q}_up"]) <= tol, q
    assert abs(m["centroid"]) <= tol


@pytest.mark.slow
def test_heavy_oil_tilts_the_drop_as_in_2d():
    m3 = measure_tilted_surface(solve(build(30.0)))
    s2 = lisfem.newton(lis_droplet_tilted(**PAPER, oil_volume=0.01, alpha=np.radians(30.0),
                                          gravity=G, resolution=8))
    assert s2.success, s2.message
    m2 = measure_tilted(s2)
    # the same direction: the downhill ridge rises, its apparent angle falls (measured on these
    # meshes: 3D dtheta -1.43 deg, dh 0.0116; 2D -3.49 deg, 0.033)
    for m in (m3, m2):
        assert m["dtheta_app"] < -1e-3 and m["dh"] > 1e-3
    # the 2D ridges (a straight contact line) tilt more than the 3D ring
    assert m2["dtheta_app"] < m3["dtheta_app"] and m2["dh"] > m3["dh"]


def test_refinement_with_the_apex_off_the_axis():
    """A tilted state's apex (the one vertex on no constraint) leaves the axis; the meridian
    refinement then takes each apex edge's midpoint onto its other end's azimuth (the apex has
    no plane) instead of refusing the mesh (the mean with the apex's azimuth is off every
    plane)."""
    from lisfem.solver.surface_driver import refine_level
    s = build(20.0)
    apex = [v for v, cs in enumerate(s.vertex_constraints) if not cs]
    assert len(apex) == 1
    x = np.array(s.vertices)
    x[apex[0], :2] += (0.004, 0.003)          # as the 108-facet solve at 20 deg moves it
    r = refine_level(s.with_vertices(x))
    e = np.asarray(s.edges)
    ends = [(j, int(b if a == apex[0] else a)) for j, (a, b) in enumerate(e) if apex[0] in (a, b)]
    assert len(ends) == 12
    y = np.asarray(r.vertices)
    for j, other in ends:
        mid = y[s.n_vertices + j]
        turn = np.angle(np.exp(1j * (np.arctan2(mid[1], mid[0]) - np.arctan2(x[other, 1],
                                                                           x[other, 0]))))
        assert abs(turn) <= 1e-12, j


def test_mirror_release_keeps_the_mirror_meridians_only():
    from lisfem.lis.tilted_surface import MIRROR, mirror_vertices
    s = build(20.0)
    m = release_meridians(s, mirror=True)
    names = [c.name for c in m.constraints]
    assert "meridians" not in names and names[-1] == MIRROR and m.metadata["mirror"] is True
    on = [v for v, cs in enumerate(m.vertex_constraints) if names.index(MIRROR) in cs]
    assert on == list(mirror_vertices(s))
    x = np.asarray(s.vertices)
    # the uphill and downhill meridians: 5 vertices each (3 cap rings' ends, triple line,
    # two contacts... every meridian vertex but the apex), all on y = 0
    assert len(on) == 10 and np.all(np.abs(x[on, 1]) <= 1e-12)
    assert sorted(np.sign(x[on, 0])) == [-1.0] * 5 + [1.0] * 5
    e = np.asarray(m.edges)
    both = [j for j, (a, b) in enumerate(e) if a in on and b in on]
    assert [j for j, cs in enumerate(m.edge_constraints) if names.index(MIRROR) in cs] == both
    # free vertices elsewhere: only the substrate's rows remain on the others
    assert release_meridians(s).metadata["mirror"] is False


def _zero_bound(check):
    """The eigensolver's round-off floor: n eps times the Hessian's size."""
    return check["unknowns"] * EPS * check["scale"]


@pytest.mark.slow
def test_free_release_has_a_zero_mode_the_mesh_turning_along_the_shape():
    """With every vertex free the released state has an eigenvalue at round-off: the mesh turning
    about the vertical axis along the drop's shape. Two contact vertices held off their places
    by such a turn (y moved by 0.03 of a turn of 0.034 rad about the droplet's centroid) give
    another equilibrium of the same energy, the same pressures and both bodies' centroids
    where they were (but for a translation across the slope): a family, not a strict minimum (measured: energy equal to 1e-15 for turns up to
    20 deg)."""
    from lisfem.lis.tilted_surface import strict_minimum_check
    from lisfem.model.surface import SurfaceConstraint
    from lisfem.model.surface_centroid import SurfaceCentroid
    held = solve(build(20.0))
    free = solve(release_meridians(held.scene), tol=1e-12)
    chk = strict_minimum_check(free)
    # the zero eigenvalue's sign is round-off's (measured -4.9e-16 plain, and counted negative
    # under --perturb=1e-13:3): the inertia cannot call this state a strict minimum
    assert chk["negative"] in (0, 1) and abs(chk["min_eigenvalue"]) <= _zero_bound(chk)
    sc = free.scene
    x = np.asarray(sc.vertices)
    c = [SurfaceCentroid("c", "droplet", a, 0.0).value(sc) for a in "xy"]
    contact = [v for v, cs in enumerate(sc.vertex_constraints) if cs]
    down = min(contact, key=lambda v: x[v, 0])
    up = max(contact, key=lambda v: x[v, 0])
    turn = 0.034
    cons, vc = list(sc.constraints), list(sc.vertex_constraints)
    for v in (down, up):
        y0 = c[1] + (x[v, 0] - c[0]) * np.sin(turn) + (x[v, 1] - c[1]) * np.cos(turn)
        vc[v] = tuple(vc[v]) + (len(cons),)
        cons.append(SurfaceConstraint(f"turn{v}", lambda X, Y, Z, xp, y0=y0: Y - y0))
    turned = solve(replace(sc, constraints=tuple(cons), vertex_constraints=tuple(vc)), tol=1e-12)
    tol = residual_bound(free, turned)
    assert abs(turned.energy - free.energy) <= tol * abs(free.energy)
    for k in ("droplet", "oil", "hold"):
        assert abs(turned.pressures[k] - free.pressures[k]) <= tol
    def cen(s, b, a):
        return SurfaceCentroid("c", b, a, 0.0).value(s)

    # the bodies where they were (the family also translates across the slope, a symmetry)
    for b in ("droplet", "oil"):
        for a in "xz":
            assert abs(cen(turned.scene, b, a) - cen(sc, b, a)) <= tol
    assert abs((cen(turned.scene, "oil", "y") - cen(turned.scene, "droplet", "y"))
               - (cen(sc, "oil", "y") - cen(sc, "droplet", "y"))) <= tol
    moved = np.abs(np.asarray(turned.scene.vertices) - x).max()
    assert moved > 0.01           # the mesh did turn (by about 0.03 at the contact line)


@pytest.mark.slow
def test_phase_pinned_release_is_a_strict_minimum_with_f_equal_to_w_on_two_levels():
    """The released state (free vertices) with its two zero modes gauged (pin_phase: the
    downhill and uphill triple vertices held at their y) at 20 deg on 108 and 432 facets,
    released and pinned in one solve from the meridian state: the gauge moves nothing (the
    rows' reactions at round-off: measured 1e-15 and 2e-15 on 108 facets), the state is a strict minimum (no
    negative eigenvalue by inertia, the one nearest 0 far above round-off: measured 1.6e-3 on
    108 facets), and f = W to the residual bound. Solved to 1e-12 (these two levels reach it;
    the sweep's TOL, 1e-10, is for its third level's round-off floor of 5e-12), so the bound is
    at round-off, a million times below the meridian state's miss."""
    from lisfem.lis.tilt_sweep_surface import released_levels
    recs = released_levels(np.radians(20.0), 2, tol=1e-12)
    assert [r["facets"] for r in recs] == [108, 432]
    for r in recs:
        assert r["released"], r["message"]
        bound = max(5.0 * r["residual"] * max(max(abs(p) for p in r["pressures"].values()), 1.0),
                    ROUNDOFF)
        assert abs(r["f"] - r["weight"]) <= bound, r["facets"]
        # the meridian state's planes share the load: f differs from W by far more
        assert abs(r["f_meridians"] - r["weight"]) > 1e6 * bound, r["facets"]
        chk = r["check"]
        assert chk["negative"] == 0, r["facets"]
        assert chk["min_eigenvalue"] > 1e6 * _zero_bound(chk), r["facets"]
        assert max(abs(v) for v in r["reactions"]) <= bound, r["facets"]
        assert r["energy_released"] < r["energy"]


def test_comoving_planes_carry_the_whole_weight_on_the_meridian_state():
    """At 20 deg on 108 facets (the meridian state solved to 1e-12): with the meridian planes
    moving with the held centroid (comoving_force: the same state, each plane's net force along
    x zero) the held centroid's multiplier is W to round-off (measured |f - W| / W = 8.1e-15,
    the test's 1e-10 the issue's round-off criterion; the Cauchy-Schwarz bound |r| |t| of the
    KKT residual 3.5e-13 W), while the fixed planes' f misses W by 6.24e-5 relative (their
    share of the load, which comoving_force adds back); that f is the central difference of the
    converged energy in the held centroid (to 1.45e-9 relative at h = 1e-3).
    The state is a strict minimum by the driver's inertia count on the bordered centroid block
    (0 negative eigenvalues), its eigenvalue nearest 0 (3.6e-3) 1e10 times the round-off bound
    (1.8e-13), so the count is not round-off's; a dense Bunch-Kaufman count of the assembled
    Hessian (strict_minimum_check) agrees, and its eigenvalue nearest 0 too (to 1.9e-13 relative)."""
    from types import SimpleNamespace

    from lisfem.lis.tilted_surface import (comoving_force, meridian_minimum_check,
                                           strict_minimum_check)
    s = build(20.0)
    s = replace(s, metadata=dict(s.metadata, low_rank_centroids=True))
    held = solve(s, tol=1e-12)
    W = total_weight_along_slope_surface(held.scene)
    c = comoving_force(held)
    assert abs(c["f"] - W) <= c["bound"] and abs(c["f"] - W) <= 1e-10 * W
    assert abs(c["f_meridians"] - held.pressures["hold"]) <= c["bound"]
    assert abs(c["f_meridians"] / W - 1) > 1e-5         # the fixed planes: 6.24e-5
    # the fixed planes' f is the converged energy's derivative in the held centroid (central
    # difference, h = 1e-3: measured 1.45e-9 relative, falling as h^2), so their share is real
    from lisfem.model.surface_centroid import SurfaceCentroid
    h, E = 1e-3, []
    for sign in (1.0, -1.0):
        moved = replace(held.scene, terms=tuple(
            SurfaceCentroid("hold", "droplet", "x", sign * h) if t.name == "hold" else t
            for t in held.scene.terms))
        E.append(solve(moved, tol=1e-12, pressures=dict(held.pressures)).energy)
    fd = (E[0] - E[1]) / (2 * h)
    assert abs(fd - c["f_meridians"]) <= 5e-9 * c["f_meridians"]
    chk = meridian_minimum_check(held)
    assert chk["negative"] == 0
    assert chk["min_eigenvalue"] > 1e6 * chk["zero_bound"]
    # the driver's sparse bordered count against a dense Bunch-Kaufman of the whole Hessian
    dense = strict_minimum_check(held)
    assert dense["negative"] == 0
    # (measured 1.9e-13 relative: two computations of one eigenvalue, so a bound above round-off)
    assert abs(dense["min_eigenvalue"] - chk["min_eigenvalue"]) <= 1e-10 * chk["min_eigenvalue"]
    with pytest.raises(ValueError, match="meridian"):
        comoving_force(SimpleNamespace(scene=build(20.0, meridians=False)))
    with pytest.raises(ValueError, match="not a lis_droplet_tilted_surface"):
        comoving_force(SimpleNamespace(scene=lisfem.lis_droplet(
            "surface", **PAPER, oil_volume=OIL)))


def test_level_bars_extrapolate_in_h_squared_over_the_measured_levels():
    """level_bars on records whose measure is exactly 1 + 0.3 h^2 (h halving per level): the
    estimate is 1 to round-off; a level without measures (a failed one) is left out."""
    from lisfem.lis.tilt_sweep_surface import level_bars
    recs = [dict(facets=108 * 4 ** k, meridians=True, energy=2.0 - 0.5 * 4.0 ** -k,
                 measures={"h_down": 1.0 + 0.3 * 4.0 ** -k}) for k in range(3)]
    best, err, _ = level_bars(recs, ("h_down", "energy"))
    assert abs(best["h_down"] - 1.0) <= 10 * EPS and abs(best["energy"] - 2.0) <= 10 * EPS
    assert err["h_down"] >= 0.0
    failed = recs + [dict(facets=108 * 64, meridians=False, released=False, message="x")]
    assert level_bars(failed, ("h_down",))[0] == level_bars(recs, ("h_down",))[0]
    assert level_bars(recs[:1], ("h_down",)) == ({}, {}, {})


@pytest.mark.slow
def test_force_balance_angle_on_the_level_plate_is_the_symmetric_droplets():
    """force_angles_tilted at alpha = 0 (the tilted builder: its pressure field has the held
    centroid's term, multiplier 0, and zero slope weights) is theta_app_force of
    lis_droplet("surface", meridians=True) with the same gravity and densities, solved on the
    same mesh, at every triple vertex, to the residual bound; the uphill and downhill values
    are equal (measured 1.4568348 rad, 83.47 deg, on 108 facets; differences 1e-14)."""
    from lisfem.lis.measure_surface import measure_lis_surface
    from lisfem.lis.tilted_surface import FORCE_MEASURES, force_angles_tilted
    tilted, ref, tol = _level_plate_and_plain_droplet()
    fa = force_angles_tilted(tilted)
    sym = measure_lis_surface(ref).theta_app_force
    assert len(fa["angles"]) == len(sym.values) == 12
    assert np.abs(np.sort(fa["angles"]) - np.sort(sym.values)).max() <= tol
    assert abs(fa["theta_force_down"] - fa["theta_force_up"]) <= tol
    assert abs(fa["theta_force_mean"] - sym.mean) <= tol
    m = measure_tilted_surface(tilted)
    assert all(m[k] == fa[k] for k in FORCE_MEASURES)
    assert "theta_force_down" not in measure_tilted_surface(tilted.scene)


@pytest.mark.slow
def test_three_tilted_levels_converge_and_the_two_level_bars_hold_the_third():
    """At 10 deg the meridian states of 108, 432 and 1,728 facets converge (the third used to
    stall: its KKT residual reaches 2.4e-9 in 5 steps and then a round-off floor of 4-5e-12,
    above the former tolerance 1e-12; tilt_sweep_surface.TOL is 1e-10). The levels' changes
    shrink by about 2 (h, dh, the force-balance angles: first order on these levels, so the
    h^2 estimator flags them not asymptotic), and each two-level bar holds the third level's
    miss, at 5.7 to 7.5 times it (measured; the estimator's non-asymptotic bar is three times
    the last change, which then falls by ~2.1). The quadratic theta_app is left out: its
    changes fall by 60-160 (1.24 deg, then 0.008 and 0.022), no order at all. The meridian
    planes' share of the load falls at the third level (f / W - 1: 6.6e-5, 1.4e-4, 4.6e-5)."""
    from lisfem.lis.tilt_sweep_surface import TOL, level_bars, released_levels
    recs = released_levels(np.radians(10.0), 3, release=False)
    assert [r["facets"] for r in recs] == [108, 432, 1728]
    assert all(r["meridians"] and r["residual_meridians"] < TOL for r in recs)
    rel = [r["f_meridians"] / r["weight"] - 1 for r in recs]
    assert 0 < rel[2] < 0.5 * rel[1]                                 # 4.6e-5 < 0.5 * 1.4e-4
    names = ("h_down", "h_up", "dh", "theta_force_down", "theta_force_up", "dtheta_force",
             "dtheta_app")
    best, err, asym = level_bars(recs[:2], names)
    for n in names:
        miss = abs(recs[2]["measures"][n] - best[n])
        assert 3.0 * miss <= err[n] <= 8.0 * miss, (n, err[n], miss)   # measured 5.7-7.5
        d = [recs[k + 1]["measures"][n] - recs[k]["measures"][n] for k in (0, 1)]
        assert 1.8 < d[0] / d[1] < 2.7, n                             # measured 1.90-2.51
    three = level_bars(recs, names)[2]
    assert not any(three.values())                                   # not claimed asymptotic
    # downhill the ridge is the higher and the angle the smaller, on every level
    for r in recs:
        m = r["measures"]
        assert m["dh"] > 0 and m["dtheta_app"] < 0 and m["dtheta_force"] < 0
