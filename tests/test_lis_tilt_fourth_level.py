"""The tilted 3D LIS drop's fourth level (6,912 facets) through the held centroid's bordered
Hessian block (lisfem.solver.low_rank), and the bars of three and four levels
(lisfem.lis.tilt_sweep_surface.level_bars) checked against a finer level and, on the level
plate, against the axisymmetric droplet (docs/forces.md "The 3D LIS drop on a tilted plate").

Slow: four levels take about 2 minutes (93-117 s at a load of 12 on 2 cores; 25-60 s on a quiet
machine since the bordered block).
"""

import numpy as np
import pytest

from lisfem.lis.tilt_sweep_surface import (TOL, axisymmetric_level_plate, level_bars,
                                           released_levels)

pytestmark = pytest.mark.slow

#: the measures with an order on these levels (the quadratic theta_app has none)
ORDERED = ("h_down", "h_up", "theta_force_down", "theta_force_up", "dtheta_force")


def _levels(alpha_deg):
    recs = released_levels(np.radians(alpha_deg), 4, release=False)
    assert [r["facets"] for r in recs] == [108, 432, 1728, 6912]
    assert all(r["meridians"] and r["residual_meridians"] < TOL for r in recs)
    return recs


def test_four_tilted_levels_and_the_three_level_bars_hold_the_fourth():
    """At 20 deg: four levels converge; the levels' changes shrink by 2.1-2.5 and then by
    2.8-3.1 (towards the order-2 ratio 4: the first-order look of three levels was
    pre-asymptotic); the three-level bars (the estimator's non-asymptotic ones, three times the
    last change) hold the fourth level at 6.2-9.6 times its miss, and the four-level estimates
    are asymptotic for the heights and force-balance angles; on every level the co-moving planes'
    f is W to the residual's bound and the state a strict minimum by inertia."""
    recs = _levels(20.0)
    names = ORDERED + ("dh", "dtheta_app")
    b3, e3, a3 = level_bars(recs[:3], names)
    b4, e4, a4 = level_bars(recs, names)
    for n in names:
        v = [r["measures"][n] for r in recs]
        d = np.diff(v)
        assert 1.8 < d[0] / d[1] < 2.6, n              # measured 1.90-2.50
        assert 2.6 < d[1] / d[2] < 3.4, n              # measured 2.81-3.13
        miss = abs(v[3] - b3[n])
        assert 5.0 * miss <= e3[n] <= 11.0 * miss, (n, e3[n], miss)  # measured 6.2-9.6
        assert not a3[n]
    for n in ORDERED:
        assert a4[n], n
        assert e4[n] < 0.05 * e3[n], n                 # measured 0.017-0.021 of e3
    # the same levels (Newton to TOL) with the planes moving with the drop: f = W within the
    # KKT residual's Cauchy-Schwarz bound (measured |f - W| / W 1.6e-10 on the first level,
    # whose residual is 9e-11, and 2e-14 to 5e-13 on the others); strict minima by inertia
    for r in recs:
        assert abs(r["f_comoving"] - r["weight"]) <= r["comoving"]["bound"], r["facets"]
        chk = r["check_meridians"]
        assert chk["negative"] == 0 and chk["min_eigenvalue"] > 1e4 * chk["zero_bound"]


def test_four_level_bars_on_the_level_plate_hold_the_axisymmetric_droplet():
    """At 0 deg the four-level estimates of the ridge height and the force-balance angle hold
    the axisymmetric droplet's (solve_with_error to 1e-9) at 3.8 times the miss; the errors of
    the levels against it shrink by 2.4-2.6, 3.2-3.3, 3.7 (order 2 emerging)."""
    recs = _levels(0.0)
    ax, ax_err, _ = axisymmetric_level_plate()
    b4, e4, a4 = level_bars(recs, ("h_down", "theta_force_down"))
    for n, q in (("h_down", "h"), ("theta_force_down", "theta_app")):
        err = [abs(r["measures"][n] - ax[q]) for r in recs]
        ratios = [err[k] / err[k + 1] for k in range(3)]
        assert 2.2 < ratios[0] < 2.8 and 3.0 < ratios[1] < 3.5 and 3.4 < ratios[2] < 4.0, \
            (n, ratios)                                # measured 2.42/2.62, 3.16/3.26, 3.68/3.73
        assert a4[n]
        miss = abs(b4[n] - ax[q])
        assert 3.0 * miss <= e4[n] + ax_err[q] <= 5.0 * miss, (n, e4[n], miss)   # 3.82, 3.84


@pytest.mark.parametrize("alpha_deg", [10.0, 30.0])
def test_comoving_force_is_the_weight_and_every_level_a_strict_minimum(alpha_deg):
    """Four levels (108 to 6,912 facets) solved to 1e-12 at 10 and 30 deg: with the meridian
    planes moving with the held centroid (comoving_force: the same states, each plane's net
    force along x zero) the held centroid's multiplier is the weight along the slope W to
    round-off on every level, within 1e-10 W (measured |f - W| / W: 1.4e-12 at 10 deg and
    1.3e-12 at 30 deg on the fourth level, 1.7e-14 to 5.9e-13 on the first three: the KKT
    residual's component along the translation, 0.13 to 4.0 times the residual |r|; 1e-10 W is
    the issue's round-off criterion, set above these round-off values rather than at 3-5 times
    them, and 1e5 below the fixed planes' miss) and within the Cauchy-Schwarz bound |r| |t|;
    the fixed planes' f misses W by 1.2e-5 to 1.4e-4 relative. Every level is a strict minimum
    by the driver's inertia count on the bordered centroid block (0 negative eigenvalues), its
    eigenvalue nearest 0 (3.6e-3, 3.8e-4, 2.8e-5, 1.9e-6: falling 9-15 times per level) at
    least 1.3e5 times the round-off bound n eps |H|, so the count is not round-off's. 60-80 s
    per tilt on 2 shared cores (30-40 s quiet)."""
    recs = released_levels(np.radians(alpha_deg), 4, tol=1e-12, release=False)
    assert [r["facets"] for r in recs] == [108, 432, 1728, 6912]
    for r in recs:
        assert r["meridians"] and r["residual_meridians"] < 1e-12, r["facets"]
        W, c, chk = r["weight"], r["comoving"], r["check_meridians"]
        err = abs(r["f_comoving"] - W)
        assert err <= 1e-10 * W and err <= c["bound"], (r["facets"], err / W)
        assert abs(r["f_meridians"] / W - 1) > 1e-5, r["facets"]          # 1.2e-5 .. 1.4e-4
        assert chk["negative"] == 0, r["facets"]
        assert chk["min_eigenvalue"] > 1e4 * chk["zero_bound"], r["facets"]
    lam = [r["check_meridians"]["min_eigenvalue"] for r in recs]
    assert all(8.0 < lam[k] / lam[k + 1] < 20.0 for k in range(3)), lam
