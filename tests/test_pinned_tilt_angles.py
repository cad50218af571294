"""The plain 3D drop with its contact line pinned on a tilted plate
(lisfem.exact.tilted_drop.pinned_tilted_drop): the uphill and downhill contact angles from the
force balance with error bars, checked against a finer level (docs/forces.md "In 3D: a drop
held on a tilted plate"). On the level plate they are checked against the exact Young-Laplace
drop in tests/test_surface_contact_angle.py. Slow: minutes per tilt.
"""

from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.accuracy.noise import noise_floor
from lisfem.accuracy.surface_levels import surface_best_levels
from lisfem.exact.tilted_drop import pinned_angles, pinned_tilted_drop, tilted_drop
from lisfem.solver.options import SolverOptions


def _pinned(alpha_deg):
    base = lisfem.minimize(lisfem.sessile_drop("surface", volume=1.0,
                                               theta_young=np.radians(90.0), resolution=1))
    level = lisfem.newton(tilted_drop(base.scene, alpha=0.0, gravity=1.0))
    assert base.success and level.success
    return pinned_tilted_drop(level.scene, alpha=np.radians(alpha_deg), gravity=1.0)


@pytest.mark.slow
def test_four_level_bars_at_10_deg_hold_the_five_level_estimates():
    """At 10 deg, 96 to 24,576 facets (each level a true minimum): the bars of the four-level
    estimates (uphill 83.7556 +- 0.029, downhill 91.3770 +- 0.021, the mean 87.5331 +- 0.046
    deg: the finest values, the estimator finding them not asymptotic) and of the five-level
    ones (83.7386 +- 0.0071, 91.3620 +- 0.0063, 87.49652 +- 1e-4, the mean's extrapolated)
    hold their differences (0.0170, 0.0150, 0.0366 deg) at 2.1, 1.8 and 1.3 times. Downhill
    minus uphill 7.62 deg. About 4 min on a quiet machine, 13 min at a load of 20."""
    sc = _pinned(10.0)
    est = lisfem.solve_with_error(replace(sc, metadata=dict(sc.metadata, refinements=4)),
                                  measure=pinned_angles)
    sol = est.solution
    assert sol.success, sol.message
    assert [lv["facets"] for lv in sol.levels] == [96, 384, 1536, 6144, 24576]
    assert all(lv["negative_eigenvalues"] == 0 for lv in sol.levels)
    lm = [pinned_angles(s) for s in sol.level_solutions]
    resid = [float(s.residual) for s in sol.level_solutions]
    b4, e4, _ = surface_best_levels(lm[:4], [1, 2, 4, 8],
                                    noise=noise_floor(SolverOptions().tol, resid[:4]))
    for name in ("theta_uphill", "theta_downhill", "theta_contact"):
        diff = abs(b4[name] - est.best(name))
        bar = e4[name] + est.error(name)
        assert diff <= bar <= 3 * diff, (name, np.degrees([diff, bar]))
    up, down = np.degrees(lm[-1]["theta_uphill"]), np.degrees(lm[-1]["theta_downhill"])
    assert 83.5 < up < 84.0 and 91.2 < down < 91.6      # 83.739 and 91.362
