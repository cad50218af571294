"""df/ds of the 3D pair force from the sensitivities (issue 34 item 3,
lisfem.lis.pair_surface.plane_force_derivative): the quarter of the pair on the coarse level
of docs/forces.md's table (the builder's mesh (48, 3, 1), 217 facets, from
``bridge_start(..., rays=True)`` at s = 1.96 built at 1.80, then continuation), oil volume 0.1
per drop, the paper's Fig. 3 angles. About 16 s (measured on 2 shared cores).

``df/ds`` (one linear KKT solve at the converged state) is checked against the central
differences of the converged forces ``f = plane_force`` at the neighbouring separations, which
use no derivative: D(h) = (f(s+h) - f(s-h)) / 2h exceeds df/ds by its own h^2 term, f''' h^2 / 6,
with f''' the second difference of the sensitivities (h = 0.01 and h/2 = 0.005 at s = 1.97:
ratio 4). The finer level (913 facets) is checked the same way in
tests/test_pair_surface_levels.py (slow).
"""


import pytest

from lisfem.lis.pair_surface import plane_force_derivative
from lisfem.solver.sensitivity import SensitivityError

from helpers import pair_quarters_continued, pair_slope_checks


@pytest.fixture(scope="module")
def coarse():
    return pair_quarters_continued((48, 3, 1), (1.96, 1.97, 1.98, 1.965, 1.975))


def test_df_ds_is_the_forces_derivative_on_the_coarse_level(coarse):
    """Measured at s = 1.97: df/ds = -1.0819158; D - df/ds = 2.9290e-4 at h = 0.01 and
    7.3272e-5 at h/2 (ratio 3.9974, h^2: 4); the h^2 term g'' h^2 / 6 = 2.9272e-4 and
    7.3263e-5, what is left 1.8e-7 and 9e-9 (the h^4 terms, ratio 20); the Richardson value
    6.4e-8 from df/ds. Bounds: the ratio within 0.01 of 4, the rest below 8e-7 at h and 5e-8
    at h/2, the Richardson value within 3e-7."""
    g, e1, e2, term1, term2, rich = pair_slope_checks(coarse)
    assert g < 0                                   # the attraction weakens with s
    assert e1 > 0 and e2 > 0
    assert abs(e1 / e2 - 4.0) < 0.01
    assert abs(e1 - term1) < 8e-7
    assert abs(e2 - term2) < 5e-8
    assert abs(rich) < 3e-7


def test_df_ds_refuses_an_unconverged_state(coarse):
    """An unconverged solve has no derivative: SensitivityError, not a number."""
    from dataclasses import replace
    bad = replace(coarse[1.97], success=False, message="stopped")
    with pytest.raises(SensitivityError, match="did not converge"):
        plane_force_derivative(bad)
