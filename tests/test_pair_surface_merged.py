"""Two 3D LIS drops whose ridges merge (lisfem.lis.pair_surface, issue 34 item 3): the
quarter of the pair (mirror planes x = s/2 and y = 0) from ``bridge_start``, 48 azimuths,
oil volume 0.1 per drop, the paper's Fig. 3 angles. All slow (each solve tens of seconds).

- The merged ridge converges to a strict minimum (eigenvalue nearest 0 of the reduced
  Hessian > 0: with the centroid row there is no inertia count), with a bridge on the plane
  (its vertices above the substrate) and the triple line short of the plane; the drops attract
  (f > 0), and less as they move apart.
- The multiplier is the derivative of the converged energy in the held centroid (an identity
  of the KKT system on the mesh: central difference, its h^2 term measured by halving h).
- The multiplier against the central difference of the energy in the separation: with
  meridian planes fixed in space the two differ on a mesh by a discretisation error (the
  meridian rows share the load), which the refinement reduces.
- The mirror plane's multipliers (``plane_force``) are the derivative of the converged energy
  in the separation on the mesh: the central differences at h and h/2 fall onto them as h^2.
"""

import math

import numpy as np
import pytest

import lisfem
from lisfem.lis.droplet import PARAMETERS
from lisfem.lis.droplet_surface import GUESS_RESOLUTION, below_substrate, lis_droplet_surface
from lisfem.lis.pair_surface import (CENTROID, MIRROR, beyond_mirror, bridge_start, pair_force,
                                     plane_force, solve_half, with_separation)

D = math.radians
FIG3 = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15),
            droplet_volume=1.0, oil_volume=0.1)


def revolved(n_azimuth=48):
    axi = lisfem.newton(lisfem.lis_droplet("axisymmetric", **FIG3, resolution=GUESS_RESOLUTION),
                        throw=True).scene
    return lis_droplet_surface(axi, resolution=0, parameters=PARAMETERS, n_azimuth=n_azimuth,
                               ridge_edges=1, meridians=True)


@pytest.fixture(scope="module")
def merged():
    """Converged quarters at s = 1.96, 1.965, 1.97, 1.975, 1.98 by continuation from the
    bridge start (each from the converged state nearest it)."""
    out = {1.96: solve_half(bridge_start(revolved(), separation=1.96, build_separation=1.80))}
    assert out[1.96].success, out[1.96].message
    for s in (1.97, 1.98, 1.965, 1.975):
        near = min(out, key=lambda t: abs(t - s))
        sol = solve_half(with_separation(out[near].scene, s))
        assert sol.success, (s, sol.message)
        out[s] = sol
    return dict(sorted(out.items()))


@pytest.mark.slow
def test_merged_ridge_is_a_strict_minimum_with_a_bridge(merged):
    fs = []
    for s, sol in ((s, merged[s]) for s in (1.96, 1.97, 1.98)):
        sc = sol.scene
        assert sol.min_reduced_eigenvalue > 0
        k = [c.name for c in sc.constraints].index(MIRROR)
        on = np.array([k in cs for cs in sc.vertex_constraints])
        x = np.asarray(sc.vertices)
        assert np.sum(on & (x[:, 2] > 0)) >= 4            # the bridge: lifted plane vertices
        assert x[on, 2].max() > 0.1                       # its top (the ridge's is 0.158)
        assert below_substrate(sc) > 0.01 and beyond_mirror(sc) < -0.01
        fs.append(pair_force(sol))
    assert fs[0] > fs[1] > fs[2] > 0.1


@pytest.mark.slow
def test_multiplier_is_the_energys_derivative_in_the_held_centroid(merged):
    """lambda = dE*/dc on the mesh: the central difference of the converged energy in the
    centroid target c at step d and d/2 (its h^2 term falls by 4: the bar is |D(d) - D(d/2)|/3).
    Measured: D - lambda = -1.09e-5, -2.71e-6, -6.8e-7 at d = 0.004, 0.002, 0.001 (ratios 4.0),
    so D(d/2) is 1.0 bar from lambda; bound 3 bars."""
    from dataclasses import replace

    from lisfem.model.surface_centroid import SurfaceCentroid
    sol = merged[1.97]
    lam = sol.pressures[CENTROID]

    def energy(c):
        q = replace(sol.scene, terms=(SurfaceCentroid(CENTROID, "droplet", "x", c),))
        e = solve_half(q)
        assert e.success, e.message
        return e.energy

    d1, d2 = [(energy(d) - energy(-d)) / (2 * d) for d in (0.004, 0.002)]
    bar = abs(d1 - d2) / 3
    assert abs(d2 - lam) < 3 * bar + 1e-9 * abs(lam)


@pytest.mark.slow
def test_force_against_the_energys_difference_in_the_separation(merged):
    """f(1.97) against 4 (E(1.98) - E(1.96)) / 0.02 (the quarter's energy is E_pair / 4): on
    48 azimuths they differ by 2.9% of f (measured; 2.0% with the apex free in x; the difference's own h^2 term, f'' h^2 / 6
    with f'' about 1.9 from the forces at neighbouring s, is 1.5e-4 of
    it), a discretisation error of the meridian planes fixed in space, which share the load with
    the centroid row; bound 5%. (The finer level, 96 azimuths, did not converge with the plane's
    vertices in their meridians; with them on rays it does, and the gap falls as h^2:
    tests/test_pair_surface_levels.py.)"""
    f = pair_force(merged[1.97])
    fd = 4 * (merged[1.98].energy - merged[1.96].energy) / 0.02
    assert f > 0 and fd > 0
    assert abs(f - fd) < 0.05 * f


@pytest.mark.slow
def test_plane_force_is_the_energys_derivative_in_the_separation(merged):
    """plane_force(1.97) = 2 sum mu_plane = 4 dE*/ds on the mesh (envelope theorem; meridians
    kept): the central differences D(h) = 4 (E(s+h) - E(s-h)) / 2h at h = 0.01 and 0.005 fall
    onto it as h^2 (measured D - f = 3.14e-5, 7.86e-6: ratio 4.0, and 1.25e-4 at h = 0.02), so
    with the bar |D(h) - D(h/2)| / 3 (7.85e-6) D(h/2) is 1.0 bar from f (bound 3 bars) and the
    Richardson value (4 D(h/2) - D(h)) / 3 is 1.1e-8 from it (0.0014 bar; bound 0.005 bar: the h^4 term).
    The centroid's -2 lambda is 3.0% above it (the meridians' share of the load)."""
    f = plane_force(merged[1.97])
    D = {h: 4 * (merged[round(1.97 + h, 6)].energy - merged[round(1.97 - h, 6)].energy) / (2 * h)
         for h in (0.01, 0.005)}
    bar = abs(D[0.01] - D[0.005]) / 3
    assert 0 < D[0.005] - f < 3 * bar
    assert abs((4 * D[0.005] - D[0.01]) / 3 - f) < 0.005 * bar
    assert 0.02 < (pair_force(merged[1.97]) - f) / f < 0.04
