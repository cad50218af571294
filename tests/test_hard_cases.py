"""Hard cases that must stay numerically stable, each checked against the exact 2D solution.

The oracle is the exact 2D arc construction (``lisfem.lis.reference.lis_2d_exact``, no Eq. 13) and
Eq. 13 with alpha = 1, which is exact in 2D.
"""

import math

import numpy as np
import pytest

import lisfem
from lisfem.lis import analytic
from lisfem.lis import reference
from lisfem.accuracy import solve_levels, solve_with_error
from lisfem.mesh import edges_cross

d = np.radians
PAPER = dict(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15),
             theta_og_cb=d(15))


def angles(**kw):
    return dict(PAPER, **kw)


def oil_for_ratio(ratio, **a):
    return reference.lis_2d_from_ratio(ratio, **angles(**a)).oil_area


def eq13(ratio, a):
    keys = ("theta_o", "theta_w", "theta_g", "theta_ow_cb", "theta_og_cb")
    return math.acos(float(analytic.cos_theta_app(ratio, *(a[k] for k in keys), 1.0)))


def check_mesh(sol, tol=1e-10):
    """No crossing edges, every constrained vertex on its constraint (on the allowed side of
    its walls), positive edge lengths."""
    s = sol.scene
    V = s.vertices
    assert not edges_cross(V, s.edges)
    L = np.linalg.norm(V[s.edges[:, 1]] - V[s.edges[:, 0]], axis=1)
    assert np.all(L > 0)
    size = float(np.ptp(V, axis=0).max())
    for i, cs in enumerate(s.vertex_constraints):
        for c in cs:
            lv = s.constraints[c]
            g = float(lv.formula(*V[i]))
            if lv.one_sided:
                assert lv.side * g >= -tol * size, (i, lv.name, g)
            else:
                assert abs(g) <= tol * size, (i, lv.name, g)


def solve(res=64, oil=0.002, **a):
    a = angles(**a)
    s = lisfem.lis_droplet(**a, droplet_volume=1.0, oil_volume=oil, resolution=res)
    sol = lisfem.minimize(s)
    assert sol.success, sol.message
    check_mesh(sol)
    return sol, lisfem.measure_lis(sol), reference.lis_2d_exact(**a, droplet_area=1.0,
                                                               oil_area=oil)


# --- vanishing ridges --------------------------------------------------------------------------

# bounds about 3-5x the measured errors at 64 edges per interface (measured: ratio 9.9e-5
# relative; theta_app 1.1e-7 / 1.05e-6 deg off the exact arcs, 2.0e-6 / 2.0e-5 deg off Eq. 13 at
# the measured ratio)
@pytest.mark.parametrize("ratio,tol_exact,tol_eq13", [(1e-3, 5e-7, 1e-5), (1e-2, 4e-6, 8e-5)])
def test_tiny_ridge(ratio, tol_exact, tol_eq13):
    oil = oil_for_ratio(ratio)
    sol, m, ref = solve(oil=oil)
    assert oil < 1e-6 or ratio > 1e-3          # at ratio 1e-3 the ridge holds 5e-8 of the area
    assert abs(m.pressure_ratio - ratio) < 3e-4 * ratio
    assert abs(m.theta_app - m.theta_app_eq13) < d(tol_eq13)
    assert abs(m.theta_app - ref.theta_app) < d(tol_exact)
    # the ridge is resolved as finely as the droplet: 64 edges on each interface
    assert sol.levels[-1]["edges"] == [64, 64, 64]


@pytest.mark.slow
@pytest.mark.parametrize("ratio", [1e-3, 3e-4])
def test_tiny_ridge_after_refinement(ratio):
    # measured at 256 edges: 6.9e-9 / 1.4e-8 deg off exact, 1.2e-7 / 2.1e-8 deg off Eq. 13
    sol, m, ref = solve(res=256, oil=oil_for_ratio(ratio))
    assert abs(m.theta_app - ref.theta_app) < d(5e-8)
    assert abs(m.theta_app - m.theta_app_eq13) < d(5e-7)


# --- large ridges ------------------------------------------------------------------------------

# measured at 64 edges: ratio 6.1e-5 / 3.2e-5 relative; theta_app 6.5e-4 / 2.8e-3 deg off
# exact, 3.4e-5 / 3.1e-3 deg off Eq. 13
@pytest.mark.parametrize("ratio,tol_ratio,tol_exact,tol_eq13",
                         [(2.0, 2.5e-4, 2.5e-3, 1.5e-4), (10.0, 1.5e-4, 1e-2, 1e-2)])
def test_large_ridge(ratio, tol_ratio, tol_exact, tol_eq13):
    sol, m, ref = solve(oil=oil_for_ratio(ratio))
    assert abs(m.pressure_ratio - ratio) < tol_ratio * ratio
    assert abs(m.theta_app - m.theta_app_eq13) < d(tol_eq13)
    assert abs(m.theta_app - ref.theta_app) < d(tol_exact)


# --- Neumann and CB angles near their limits ---------------------------------------------------

@pytest.mark.parametrize("tw,tol", [(142.0, 3e-7), (178.0, 4e-4)])   # measured 5.6e-8, 1.1e-4 deg
def test_neumann_angles_near_their_limits(tw, tol):
    a = angles(theta_w=d(tw), theta_g=d(320 - tw))
    s = lisfem.lis_droplet(**a, droplet_volume=1.0, oil_volume=0.002, resolution=64)
    est = solve_with_error(s)
    assert est.success, est.solution.message
    check_mesh(est.solution)
    ref = reference.lis_2d_exact(**a, droplet_area=1.0, oil_area=0.002)
    r = est.estimates["theta_app"]
    assert abs(r.value - ref.theta_app) <= r.error
    assert abs(r.extrapolated - ref.theta_app) < d(tol)
    assert abs(eq13(ref.pressure_ratio, a) - ref.theta_app) < 1e-9


@pytest.mark.parametrize("cb", [(1.0, 1.0), (1.0, 89.0), (89.0, 1.0)])
def test_cb_angles_near_zero_and_ninety(cb):
    a = angles(theta_ow_cb=d(cb[0]), theta_og_cb=d(cb[1]))
    s = lisfem.lis_droplet(**a, droplet_volume=1.0, oil_volume=0.002, resolution=64)
    est = solve_with_error(s)
    assert est.success, est.solution.message
    check_mesh(est.solution)
    ref = reference.lis_2d_exact(**a, droplet_area=1.0, oil_area=0.002)
    for name, true in (("theta_app", ref.theta_app), ("pressure_ratio", ref.pressure_ratio)):
        r = est.estimates[name]
        assert abs(r.value - true) <= r.error, name
        assert abs(r.extrapolated - true) < 0.1 * abs(r.value - true) + 1e-12, name
    # measured 7.0e-6, 4.1e-6, 1.0e-6 deg
    assert abs(est.estimates["theta_app"].extrapolated - ref.theta_app) < d(3e-5)


# --- Surface Evolver's failures: lisfem's defaults, from the builder's guess -----------------

@pytest.mark.parametrize("tw", [145.0, 150.0])
def test_se_hessian_too_singular_cases(tw):
    # measured at 64 edges: 1.0e-3 / 1.1e-3 deg off exact, 9.5e-4 / 9.8e-4 deg off Eq. 13
    sol, m, ref = solve(theta_w=d(tw), theta_g=d(320 - tw))
    assert abs(m.theta_app - ref.theta_app) < d(4e-3)
    assert abs(m.theta_app - m.theta_app_eq13) < d(4e-3)
    assert sol.nit <= 40


def test_se_tangled_small_ridge_at_170():
    a = dict(theta_w=d(170), theta_g=d(150))
    sol, m, ref = solve(oil=oil_for_ratio(0.1, **a), **a)
    # measured at 64 edges: ratio 3.0e-5 off, theta_app 4.3e-3 deg off exact, 4.8e-3 off Eq. 13
    assert abs(m.pressure_ratio - 0.1) < 1.2e-4
    assert abs(m.theta_app - ref.theta_app) < d(0.01)
    assert abs(m.theta_app - m.theta_app_eq13) < d(0.015)


@pytest.mark.slow
def test_se_small_ridge_after_two_refinements():
    # SE needed the lubricant volume shrunk in steps after two refinements; lisfem refines a
    # tiny ridge to 256 edges per interface directly
    a = dict(theta_w=d(170), theta_g=d(150))
    sol, m, ref = solve(res=256, oil=oil_for_ratio(0.02, **a), **a)
    assert abs(m.theta_app - ref.theta_app) < d(0.001)


# --- no equilibrium: clear errors, no NaN, no endless loop -------------------------------------

def test_ridge_ten_times_the_half_droplet():
    with pytest.raises(ValueError, match="engulf"):
        lisfem.lis_droplet(**PAPER, droplet_volume=1.0, oil_volume=5.0, resolution=16)
    # bypassing the builder: the arc reference finds no equilibrium for this ridge, but only
    # because its arcs may not turn past vertical ("no 2D equilibrium with arcs of the assumed
    # topology"). One exists, found once the solver starts from the guess's own volumes: the
    # oil-droplet arc bulges past vertical under a droplet on a narrow foot (theta_app about
    # 20 deg). Checked independently: every interface an exact circle, the droplet's Laplace
    # pressure gamma_wg / R_wg, nothing through the axis or the substrate, a minimum.
    with pytest.raises(ValueError, match="assumed"):
        reference.lis_2d_exact(**PAPER, droplet_area=1.0, oil_area=5.0)
    s = lisfem.lis_droplet(**PAPER, droplet_volume=1.0, oil_volume=0.5, resolution=16)
    good = lisfem.minimize(s)
    res = solve_levels(good.scene.with_targets({"oil": 5.0}))
    sol = res.solution
    assert sol.success, sol.message
    check_mesh(sol)
    from lisfem.mesh.curve_geometry import fit_circle
    sc = sol.scene
    radii = {}
    for name in ("wg", "ow", "og"):
        P = sc.vertices[np.unique(sc.edges[sc.interface_edges(name)])]
        c, R = fit_circle(P)
        assert np.abs(np.linalg.norm(P - c, axis=1) - R).max() < 1e-12 * R
        radii[name] = R
    # a regular polygon of 16 edges: 6.1e-5 off the circle's Laplace pressure (second order)
    assert sol.pressures["droplet"] == pytest.approx(1.0 / radii["wg"], rel=2e-4)
    assert sc.vertices[:, 0].min() >= 0 and sc.vertices[:, 1].min() >= -1e-12
    assert sol.min_reduced_eigenvalue > 0


def test_no_equilibrium_neumann_triangle_cannot_close():
    with pytest.raises(ValueError, match="theta_w"):
        lisfem.lis_droplet(**angles(theta_w=d(200), theta_g=d(120)), droplet_volume=1.0,
                           oil_volume=0.002, resolution=16)
    with pytest.raises(ValueError, match="sum to 2 pi"):
        lisfem.lis_droplet(**angles(theta_w=d(150)), droplet_volume=1.0, oil_volume=0.002,
                           resolution=16)
    # tensions that violate the triangle inequality (the oil spreads over the droplet)
    s = lisfem.lis_droplet(**PAPER, droplet_volume=1.0, oil_volume=0.002, resolution=16)
    t = s.tensions.copy()
    t[s.interface_edges("ow")] = 0.3
    t[s.interface_edges("og")] = 0.3
    from dataclasses import replace
    bad = replace(s, tensions=t)
    res = solve_levels(bad)
    assert not res.success
    assert "Neumann triangle cannot close" in res.solution.message
    assert np.all(np.isfinite(res.solution.x))
