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
  angle the smaller, as in the 2D study (lisfem.lis.tilted), whose asymmetry is larger here.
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


@pytest.mark.slow
def test_level_plate_is_the_plain_droplet_and_symmetric():
    tilted = solve(build(0.0))
    plain = lisfem.lis_droplet("surface", **PAPER, oil_volume=OIL, meridians=True)
    plain = replace(plain, gravity=G, bodies=tuple(replace(b, density=1.0)
                                                     for b in plain.bodies))
    ref = solve(plain)
    tol = residual_bound(tilted, ref)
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
