"""Two 3D LIS drops with a merged ridge on two levels (lisfem.lis.pair_surface, issue 34
item 3): the quarter of the pair from ``bridge_start(..., rays=True)`` on the builder's meshes
(48, 3, 1) and (96, 6, 2) (n_azimuth, wg_edges, ridge_edges: the second at half the spacing in
every direction), oil volume 0.1 per drop, the paper's Fig. 3 angles, s = 1.96, 1.97, 1.98
(and 1.965, 1.975) by continuation. All slow (the fine level's first solve is 50-60 Newton
steps; measured on 2 cores under a load of about 15: the two-level fixture 12 minutes, the
three-level one 13; session 16, a load of about 6 and the half steps 1.965, 1.975 added:
110 s and 151 s, the file 4.6 minutes).

- The second level converges to a strict minimum with its bridge (without rays it stalled
  at every separation tried: docs/forces.md).
- On both levels the plane's multipliers are the derivative of the converged energy in s: the
  central difference D = 4 (E(s+h) - E(s-h)) / 2h exceeds f = plane_force by its own h^2 term,
  f'' h^2 / 6, with f'' the second difference of the forces (an independent quantity: the
  multipliers, not the energies).
- The centroid's -2 lambda exceeds f by 2 R (the meridian frame's reaction along x,
  docs/forces.md "Which multiplier is the force"), a discretisation error that falls by 4 from
  the first level to the second (h^2).
- df/ds from the sensitivities (plane_force_derivative) is the derivative of the converged
  forces on the finer level (tests/test_pair_surface_slope.py: the coarse one, fast), and its
  two-level bar (at order 1: df/ds converges at first order) is checked on three levels.
- The bar against the next finer level: on three levels (32, 2, 1), (64, 4, 2), (128, 8, 4) at
  s = 1.98, the two-level bar of the middle one (benchmarks/pair_force_3d.py) against the
  change to the third (the third level's solve is about 11 minutes on the loaded machine).
"""

import math

import pytest

from lisfem.lis.droplet_surface import below_substrate
from lisfem.lis.pair_surface import (MIRROR, beyond_mirror, pair_force, plane_force,
                                     plane_force_derivative)

from helpers import pair_quarters_continued, pair_slope_checks

pytestmark = pytest.mark.slow

SEPARATIONS = (1.96, 1.97, 1.98)
#: the continuation's order: SEPARATIONS, then the half steps for df/ds's check
ORDER = SEPARATIONS + (1.965, 1.975)
MESHES = ((48, 3, 1), (96, 6, 2))


def _level(mesh, separations=ORDER, build=1.80):
    return pair_quarters_continued(mesh, separations, build)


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


def test_df_ds_is_the_forces_derivative_on_the_finer_level(levels):
    """As tests/test_pair_surface_slope.py on the coarse level, at s = 1.97 on the 913-facet
    level. Measured: df/ds = -1.3700667; D - df/ds = 9.2878e-4 at h = 0.01 and 2.3230e-4 at
    h/2 (ratio 3.9982); the h^2 term from the sensitivities 9.2840e-4 and 2.3228e-4, what is
    left 3.8e-7 and 2.3e-8 (the h^4 terms); the Richardson value 1.4e-7 from df/ds. Bounds:
    the ratio within 0.008 of 4, the rest below 1.5e-6 at h and 1e-7 at h/2, the Richardson
    value within 6e-7."""
    g, e1, e2, term1, term2, rich = pair_slope_checks(levels[1])
    assert g < 0 and e1 > 0 and e2 > 0
    assert abs(e1 / e2 - 4.0) < 0.008
    assert abs(e1 - term1) < 1.5e-6
    assert abs(e2 - term2) < 1e-7
    assert abs(rich) < 6e-7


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


def test_the_df_ds_bar_against_the_next_finer_level(three_levels):
    """df/ds from the sensitivities on the same three levels at s = 1.98: -1.12510, -1.33870,
    -1.45091 (observed order 0.93: first order, where f's is 1.75). The middle level's error
    that the three give at that order is 0.2364 (the change 0.1122 and the finest level's own
    0.1242); the two-level bar at order 1 (benchmarks/pair_force_3d.py, 3 |d| = 0.6408) is
    2.71 times it (at order 2, |d| = 0.2136, it would be 0.90 times it: too small). Bounds: the
    order between 0.7 and 1.2, the bar between 1 and 4 times the error."""
    g = [plane_force_derivative(sol) for sol in three_levels]
    d1, d2 = g[1] - g[0], g[2] - g[1]
    assert d1 < 0 and d2 < 0
    order = math.log2(d1 / d2)
    assert 0.7 < order < 1.2
    error = abs(d2) + abs(d2) / (2.0 ** order - 1.0)
    bar = 3.0 * abs(d1) / (2.0 ** 1 - 1.0)
    assert error < bar < 4 * error
