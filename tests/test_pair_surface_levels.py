"""Two 3D LIS drops with a merged ridge on two levels (lisfem.lis.pair_surface, issue 34
item 3): the quarter of the pair from ``bridge_start(..., rays=True)`` on the builder's meshes
(48, 3, 1) and (96, 6, 2) (n_azimuth, wg_edges, ridge_edges: the second at half the spacing in
every direction), oil volume 0.1 per drop, the paper's Fig. 3 angles, s = 1.96, 1.97, 1.98 by
continuation. All slow (the fine level's first solve is 50-60 Newton steps; measured on 2
cores under a load of about 15: the two-level fixture 12 minutes, the three-level one 13).

- The second level converges to a strict minimum with its bridge (without rays it stalled
  at every separation tried: docs/forces.md).
- On both levels the plane's multipliers are the derivative of the converged energy in s: the
  central difference D = 4 (E(s+h) - E(s-h)) / 2h exceeds f = plane_force by its own h^2 term,
  f'' h^2 / 6, with f'' the second difference of the forces (an independent quantity: the
  multipliers, not the energies).
- The centroid's -2 lambda exceeds f by 2 R (the meridian frame's reaction along x,
  docs/forces.md "Which multiplier is the force"), a discretisation error that falls by 4 from
  the first level to the second (h^2).
- The bar against the next finer level: on three levels (32, 2, 1), (64, 4, 2), (128, 8, 4) at
  s = 1.98, the two-level bar of the middle one (benchmarks/pair_force_3d.py) against the
  change to the third (the third level's solve is about 11 minutes on the loaded machine).
"""

import math

import pytest

import lisfem
from lisfem.lis.droplet import PARAMETERS
from lisfem.lis.droplet_surface import GUESS_RESOLUTION, below_substrate, lis_droplet_surface
from lisfem.lis.pair_surface import (MIRROR, beyond_mirror, bridge_start, pair_force, plane_force,
                                     solve_half, with_separation)

pytestmark = pytest.mark.slow

D = math.radians
FIG3 = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15),
            droplet_volume=1.0, oil_volume=0.1)
SEPARATIONS = (1.96, 1.97, 1.98)
MESHES = ((48, 3, 1), (96, 6, 2))


def _level(mesh, separations=SEPARATIONS, build=1.80):
    axi = lisfem.newton(lisfem.lis_droplet("axisymmetric", **FIG3, resolution=GUESS_RESOLUTION),
                        throw=True).scene
    n, wg, ridge = mesh
    drop = lis_droplet_surface(axi, resolution=0, parameters=PARAMETERS, n_azimuth=n,
                               wg_edges=wg, ridge_edges=ridge, meridians=True)
    out = {}
    q = bridge_start(drop, separation=separations[0], build_separation=build, rays=True)
    for s in separations:
        if out:
            q = with_separation(out[round(s - 0.01, 6)].scene, s)
        sol = solve_half(q, max_iter=80)
        assert sol.success, (mesh, s, sol.message)
        out[s] = sol
    return out


@pytest.fixture(scope="module")
def levels():
    return [_level(m) for m in MESHES]


def test_second_level_is_a_strict_minimum_with_a_bridge(levels):
    import numpy as np
    for s, sol in levels[1].items():
        sc = sol.scene
        assert sc.n_facets > 4 * levels[0][s].scene.n_facets - 40
        assert sol.min_reduced_eigenvalue > 0
        k = [c.name for c in sc.constraints].index(MIRROR)
        on = np.array([k in cs for cs in sc.vertex_constraints])
        x = np.asarray(sc.vertices)
        assert np.sum(on & (x[:, 2] > 0)) >= 8 and x[on, 2].max() > 0.1
        assert below_substrate(sc) > 0.01 and beyond_mirror(sc) < -0.005


def test_plane_force_is_the_energys_derivative_on_both_levels(levels):
    """D - f = f'' h^2 / 6 at s = 1.97, h = 0.01 (D from the energies, f'' from the forces).
    Measured: D - f = 2.374e-5 and 7.319e-5 on the two levels, f'' h^2 / 6 = 2.372e-5 and
    7.312e-5; what is left (the h^4 terms) 2e-8 and 7e-8, bound 3e-7."""
    h = 0.01
    for lv in levels:
        f = {s: plane_force(sol) for s, sol in lv.items()}
        d = 4 * (lv[1.98].energy - lv[1.96].energy) / (2 * h)
        term = (f[1.98] - 2 * f[1.97] + f[1.96]) / 6
        assert 1e-5 < d - f[1.97] < 1e-4
        assert abs(d - f[1.97] - term) < 3e-7


def test_centroid_gap_falls_as_h_squared(levels):
    """(-2 lambda - f) / f = 2 R / f: measured 2.91-2.95% on the first level, 0.738-0.754% on
    the second (ratios 3.91-3.93, h^2: 4); bounds 3.5 to 4.5."""
    for s in SEPARATIONS:
        gap = [(pair_force(lv[s]) - plane_force(lv[s])) / plane_force(lv[s]) for lv in levels]
        assert gap[0] > gap[1] > 0
        assert 3.5 < gap[0] / gap[1] < 4.5


@pytest.fixture(scope="module")
def three_levels():
    """s = 1.98 on each level from its own bridge_start, built at 1.78 (every level then cuts
    the meridians up to 28.125 deg and none beyond 30, the corner lying near 28.5 deg)."""
    return [_level(m, (1.98,), build=1.78)[1.98] for m in ((32, 2, 1), (64, 4, 2), (128, 8, 4))]


def test_the_bar_against_the_next_finer_level(three_levels):
    """f = 0.206551, 0.189497, 0.184438 on the three levels (113, 481, 1985 facets; observed
    order 1.75). The bar of the middle level's f from the first two, Roache's index with
    safety 3 at order 2 (|d| = 0.01705, as benchmarks/pair_force_3d.py gives the table's), is
    3.37 times the change to the third level (0.00506) and 2.4 times the middle level's error
    that the three levels give (0.0072 at the observed order): bounds, the change below the bar
    and above a fifth of it; the order between 1.5 and 2.5. The third level is a strict
    minimum (eigenvalue nearest 0: 1.6e-4)."""
    f = [plane_force(sol) for sol in three_levels]
    assert three_levels[-1].min_reduced_eigenvalue > 0
    bar = 3.0 * abs(f[1] - f[0]) / 3.0
    change = abs(f[2] - f[1])
    assert f[0] > f[1] > f[2] > 0
    assert bar / 5 < change < bar
    assert 1.5 < math.log2((f[0] - f[1]) / (f[1] - f[2])) < 2.5
