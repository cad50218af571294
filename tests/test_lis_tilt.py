"""A 2D LIS drop on a tilted plate with heavy lubricant (lisfem.lis.tilted, lisfem.lis.tilt_sweep;
the string model's body potential, lisfem.model.centroid.BodyPotential).

Checked against exact identities and an independent builder, on converged coarse meshes (8 edges
per ridge interface, the paper's Fig. 3 angles, droplet area 1, one ridge's area 0.01, G = 1):

- the held centroid's multiplier is the TOTAL weight along the slope, (rho_d V_d + rho_o V_o)
  G sin(alpha) (translation invariance), and the central difference of the converged energy in
  the held centroid equals it (E* is linear in it);
- on the level plate (and on the tilted one with weightless oil) the whole scene is the half
  scene of lisfem.lis_droplet (mirror line, same mesh, gravity G cos(alpha)) doubled: energy,
  pressures, apparent angle and ridge height;
- weightless oil: the uphill and downhill angles and ridges are equal; heavy oil: the ridge
  drains downhill, the oil is conserved and the downhill apparent angle is the smaller one;
- the error bars of the sweep's levels cover the error measured against four refinements.
"""

from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.exact.measure import angle_through_drop, end_tangent
from lisfem.lis.pair_force import PAPER
from lisfem.lis.tilt_sweep import tilt_sweep
from lisfem.lis.tilted import (lis_droplet_tilted, measure_tilted, pin_contacts,
                               total_weight_along_slope, with_tilt)
from lisfem.model.centroid import BodyPotential, Centroid, body_potential

EPS = np.finfo(float).eps
ROUNDOFF = 300 * EPS
OIL = 0.01
G = 1.0


def solve(alpha_deg, oil_density=1.0, **kw):
    sc = lis_droplet_tilted(**PAPER, oil_volume=OIL, alpha=np.radians(alpha_deg), gravity=G,
                            oil_density=oil_density, resolution=8, **kw)
    sol = lisfem.newton(sc)
    assert sol.success, sol.message
    return sol


def residual_bound(*sols):
    """The identities hold to the KKT residual Newton stopped at (relative, below its tol),
    times the size of the forces (the pressures): 5 times that, or 300 eps (6.7e-14).
    Measured (three runs: plain, --perturb=1e-13:1 and :2): the multiplier minus the weight
    up to 1.2e-14 (the bound 4.6e-13 .. 1.6e-10: Newton stops at residuals 4e-14 .. 1.4e-11);
    the whole scene against the half: energy 2.8e-15 relative, pressures 8.3e-14, angles
    3.1e-14, heights 2.0e-14, ridge areas 2.1e-15 (bounds 4.6e-13 .. 2.5e-12)."""
    res = max(s.residual for s in sols)
    scale = max(max(abs(p) for p in s.pressures.values()) for s in sols)
    return max(5.0 * res * max(scale, 1.0), ROUNDOFF)


@pytest.mark.parametrize("alpha_deg, oil_density", [(20.0, 1.0), (40.0, 1.0), (30.0, 0.0),
                                                    (30.0, 2.5)])
def test_held_force_is_the_total_weight_along_the_slope(alpha_deg, oil_density):
    sol = solve(alpha_deg, oil_density)
    a = np.radians(alpha_deg)
    V_d, V_o = sol.volumes["droplet"], sol.volumes["oil"]
    weight = (1.0 * V_d + oil_density * V_o) * G * np.sin(a)
    assert total_weight_along_slope(sol.scene) == pytest.approx(weight, rel=ROUNDOFF)
    assert abs(sol.pressures["hold"] - weight) <= residual_bound(sol)
    # the central difference of the converged energy in the held centroid: E* is linear in
    # it, so the difference is exact up to the energies' round-off |E| eps / h, their
    # first-order error from the volumes' misfit (sum P dV, Newton's vol_rtol) over 2h, and
    # the multipliers' residual bound
    h = 0.1
    scene = sol.scene
    e, misfit, sols = [], 0.0, [sol]
    for k in (-1, 1):
        terms = tuple(replace(t, target=k * h) if t.name == "hold" else t for t in scene.terms)
        s = lisfem.newton(replace(scene, terms=terms))
        assert s.success, s.message
        e.append(s.energy)
        sols.append(s)
        misfit += sum(abs(s.pressures[b.name] * (s.volumes[b.name] - b.target))
                      for b in scene.bodies)
    assert abs((e[1] - e[0]) / (2 * h) - sol.pressures["hold"]) <= \
        1.5 * abs(e[0]) * EPS / h + misfit / (2 * h) + residual_bound(*sols)


def _half_scene(alpha, oil_density):
    half = lisfem.lis_droplet("string", **PAPER, oil_volume=OIL, resolution=8)
    dens = {"droplet": 1.0, "oil": oil_density}
    half = replace(half, gravity=G * np.cos(alpha),
                   bodies=tuple(replace(b, density=dens[b.name]) for b in half.bodies))
    sol = lisfem.newton(half)
    assert sol.success, sol.message
    return sol


@pytest.mark.parametrize("alpha_deg, oil_density", [(0.0, 1.0), (30.0, 0.0)])
def test_whole_scene_is_the_half_scene_doubled(alpha_deg, oil_density):
    """Where nothing breaks the mirror symmetry (level plate, or weightless oil with the drop's
    slope cancelled by the held centroid) the whole scene is lis_droplet's half scene (its
    mirror line, same start mesh) under gravity G cos(alpha): the energy twice, the pressures
    (the held centroid at 0: no shift), the apparent angle and ridge height on both sides."""
    a = np.radians(alpha_deg)
    whole, half = solve(alpha_deg, oil_density), _half_scene(a, oil_density)
    tol = residual_bound(whole, half)
    assert abs(whole.energy - 2 * half.energy) <= tol * abs(whole.energy)
    for b in ("droplet", "oil"):
        assert abs(whole.pressures[b] - half.pressures[b]) <= tol
    m = measure_tilted(whole)
    V = np.asarray(half.scene.vertices)
    T = half.scene.landmarks["triple"]          # the cap runs apex (0) -> triple (T)
    theta = float(angle_through_drop(end_tangent(V[T], V[T - 1], V[T - 2])))
    geo = tol         # the vertices too (measured: below 300 eps, above)
    for s in ("down", "up"):
        assert abs(m[f"theta_app_{s}"] - theta) <= geo
        assert abs(m[f"h_{s}"] - V[T, 1]) <= geo
        assert abs(m[f"oil_{s}"] - OIL) <= geo


def test_heavy_oil_drains_downhill_and_tilts_the_angles():
    light, heavy = solve(30.0, 0.0), solve(30.0, 1.0)
    ml, mh = measure_tilted(light), measure_tilted(heavy)
    geo = residual_bound(light)     # (measured: angles 3.6e-14, heights 3.2e-15, areas 4e-16)
    assert abs(ml["dtheta_app"]) <= geo and abs(ml["dh"]) <= geo
    assert abs(ml["oil_down"] - ml["oil_up"]) <= geo
    # measured at this mesh: oil 0.01297 / 0.00703, theta 77.17 / 80.66 deg, h 0.1307 / 0.0974
    assert mh["oil_down"] + mh["oil_up"] == pytest.approx(2 * OIL, abs=geo)
    # the direction, not this mesh's numbers (their values are checked against refinement by
    # test_sweep_error_bars_cover_the_error): more oil downhill, a higher downhill ridge and a
    # smaller downhill apparent angle, each far outside the symmetric case's round-off
    assert mh["oil_down"] - mh["oil_up"] > 1e3 * geo
    assert mh["dtheta_app"] < -1e3 * geo and mh["dh"] > 1e3 * geo
    # the drop is held where it was: centroid 0
    assert abs(mh["centroid"]) <= geo


def test_separate_ridges_keep_their_oil():
    sol = solve(30.0, 1.0, oil="separate")
    m = measure_tilted(sol)
    weight = (sol.volumes["droplet"] + sol.volumes["oil_down"] + sol.volumes["oil_up"]) \
        * G * np.sin(np.radians(30.0))
    assert abs(sol.pressures["hold"] - weight) <= residual_bound(sol)
    geo = residual_bound(sol)
    assert abs(m["oil_down"] - OIL) <= geo and abs(m["oil_up"] - OIL) <= geo
    # each ridge's own weight only: an asymmetry of the same sign, smaller than when the
    # ridges share their oil (measured 0.44 deg against 3.49 deg)
    shared = measure_tilted(solve(30.0, 1.0))
    assert 1e3 * geo < -m["dtheta_app"] < -shared["dtheta_app"]


def test_pinned_drop_until_it_would_advance():
    """The inner contacts pinned where the level drop has them: the downhill angle grows and
    the uphill one shrinks (hysteresis), and past a few degrees the downhill oil-droplet
    interface lies on the substrate next to its pin (the drop would advance): the sweep stops
    there, saying so (measured: pinned equilibria up to 4 deg, none at 4.5)."""
    sw = tilt_sweep(np.radians([0.0, 2.0, 6.0]), pinned=True, refinements=1)
    assert [round(float(np.degrees(p.alpha)), 6) for p in sw.points] == [0.0, 2.0]
    assert len(sw.stopped) == 1 and "advance past" in sw.stopped[0]
    p = sw.points[1]
    assert p.force is None
    # at 2 deg (measured: downhill minus uphill 0.98 deg, the centroid at -0.0193): the
    # downhill angle the larger, the drop leaning downhill, both far beyond round-off
    assert p.best("theta_app_down") - p.best("theta_app_up") > 1e-6
    assert p.best("centroid") < -1e-6


def test_body_potential_is_weight_times_first_moment():
    sol = solve(20.0)
    scene = sol.scene
    for b in ("droplet", "oil"):
        term = next(t for t in scene.terms if t.name == f"slope/{b}")
        assert isinstance(term, BodyPotential)
        m, _ = Centroid("c", b, "x", 0.0).moment_and_volume(scene)
        assert term.energy(scene) == pytest.approx(
            scene.body(b).density * G * np.sin(np.radians(20.0)) * m, rel=ROUNDOFF)
    # with_tilt re-tilts the mesh as it is: the potentials and gravity of the new angle
    t40 = with_tilt(scene, np.radians(40.0))
    assert t40.gravity == pytest.approx(G * np.cos(np.radians(40.0)), rel=ROUNDOFF)
    assert sum(t.name.startswith("slope/") for t in t40.terms) == 2


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="axis must be"):
        body_potential("p", "droplet", "w", 1.0)
    with pytest.raises(ValueError, match="not finite"):
        body_potential("p", "droplet", "x", float("nan"))
    with pytest.raises(ValueError, match="needs a body"):
        body_potential("p", "", "x", 1.0)
    sc = lis_droplet_tilted(**PAPER, oil_volume=OIL, alpha=0.1, gravity=G, resolution=4)
    with pytest.raises(ValueError, match="unknown body 'nope'"):
        replace(sc, terms=sc.terms + (body_potential("p", "nope", "x", 1.0),)).physics()
    with pytest.raises(ValueError, match="axis 'z' is not one of the string"):
        replace(sc, terms=sc.terms + (body_potential("p", "droplet", "z", 1.0),)).physics()
    kw = dict(PAPER, oil_volume=OIL, gravity=G, resolution=4)
    with pytest.raises(ValueError, match="alpha"):
        lis_droplet_tilted(**kw, alpha=2.0)
    with pytest.raises(ValueError, match="oil_density"):
        lis_droplet_tilted(**kw, alpha=0.1, oil_density=-1.0)
    with pytest.raises(ValueError, match="oil must be one of"):
        lis_droplet_tilted(**kw, alpha=0.1, oil="pooled")
    with pytest.raises(ValueError, match="pin_contacts: not a lis_droplet_tilted scene"):
        pin_contacts(replace(sc, landmarks={}))
    with pytest.raises(ValueError, match="with_tilt: not a lis_droplet_tilted scene"):
        with_tilt(lisfem.lis_droplet("string", **PAPER, oil_volume=OIL, resolution=4), 0.1)


@pytest.mark.slow
def test_sweep_error_bars_cover_the_error():
    """The sweep's point at 30 deg (levels refined twice: up to 32 edges per ridge interface)
    against four refinements (128): every measure within its bar (measured: error / bar 0.47
    for the angles, 0.16 for the heights, ridge areas, energy and pressures)."""
    coarse = tilt_sweep([np.radians(30.0)], refinements=2).points[0]
    fine = tilt_sweep([np.radians(30.0)], refinements=4).points[0]
    for k in ("theta_app_down", "theta_app_up", "dtheta_app", "h_down", "h_up", "oil_down",
              "energy", "pressure_oil"):
        err = abs(coarse.best(k) - fine.best(k))
        assert err <= coarse.error(k), k
        assert fine.error(k) <= 0.1 * coarse.error(k), k     # the fine bar: 1/16 expected
    assert abs(coarse.force - coarse.weight) <= 1e-9 * coarse.weight
