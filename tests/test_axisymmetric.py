"""The axisymmetric (3D) model: exact checks, convergence orders, and the LIS droplet against an
independent Young-Laplace shooting solution (``lisfem.lis.reference.lis_axisymmetric_reference``).

Eq. 13 with alpha = 2 is only an approximation in 3D (docs/paper-corrections.md, "3D is not Eq. 13"): it is never
an oracle here. The 3D solver is validated by convergence under refinement and against the exact
reference; Eq. 13 is only compared, to document how far off the paper's approximation is.

Resolutions: every builder defaults to 128 edges (on the generating curve for ``free_bubble`` and
``sessile_drop``, per interface for ``lis_droplet``). The fast tier solves LIS droplets at 64 edges per
interface and extrapolates from the solver's last three levels (16/32/64); the slow tier repeats
at 128 (32/64/128).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

import lisfem
from lisfem.lis import analytic
from lisfem.exact import reference
from lisfem.lis import reference as lis_reference
from lisfem.accuracy import solve_levels, solve_with_error
from lisfem.mesh.curve_geometry import fit_circle

D = np.radians
SYM = (D(40), D(160), D(160), D(15), D(15))
ASYM = (D(40), D(150), D(170), D(15), D(15))
CASES = {"sym": SYM, "asym": ASYM}
# oil volumes (droplet volume 1): exact pressure ratios sym 0.095 / 0.495 / 1.43,
# asym 0.071 / 0.369 / 1.08
OILS = (5e-4, 1e-2, 5e-2)


def order_fit(ns, errs):
    """Least-squares slope of -log|err| against log(n)."""
    return -np.polyfit(np.log(ns), np.log(np.abs(errs)), 1)[0]


def lis_scene(ang, oil, n):
    to, tw, tg, cow, cog = ang
    return lisfem.lis_droplet("axisymmetric", theta_o=to, theta_w=tw, theta_g=tg,
                              theta_ow_cb=cow, theta_og_cb=cog, droplet_volume=1.0,
                              oil_volume=oil, resolution=n)


@functools.lru_cache(maxsize=None)
def lis_estimate(case, oil, n):
    est = solve_with_error(lis_scene(CASES[case], oil, n), levels=3)
    assert est.success, est.solution.message
    return est


@functools.lru_cache(maxsize=None)
def lis_ref(case, oil):
    return lis_reference.lis_axisymmetric_reference(*CASES[case], 1.0, oil)


# --- exact checks ----------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def sphere(n=None):
    kw = {} if n is None else dict(resolution=n)
    sol = lisfem.minimize(lisfem.free_bubble("axisymmetric", volume=1.0, **kw))
    assert sol.success, sol.message
    return sol


# measured: 2.5e-5 at 128 edges, 6.3e-6 at 256 (second order); bounds 4x
@pytest.mark.parametrize("n,tol", [pytest.param(None, 1e-4, id="default-128"),
                                   pytest.param(256, 2.5e-5, id="256")])
def test_free_sphere_pressure_energy_volume(n, tol):
    """Free bubble of volume 1 (pole to pole on the axis): a sphere, P = 2 gamma/R."""
    sol = sphere(n)
    assert sol.scene.n_edges == (128 if n is None else n)
    ex = reference.sphere_exact(1.0)
    assert sol.volumes["bubble"] == pytest.approx(1.0, rel=1e-12)
    assert sol.pressures["bubble"] == pytest.approx(ex.pressure, rel=tol)
    assert sol.energy == pytest.approx(ex.energy, rel=tol)


def test_free_sphere_convergence_order():
    ex = reference.sphere_exact(1.0)
    ns = (16, 32, 64)
    ep = [sphere(n).pressures["bubble"] / ex.pressure - 1 for n in ns]
    ee = [sphere(n).energy / ex.energy - 1 for n in ns]
    assert order_fit(ns, ep) >= 1.8
    assert order_fit(ns, ee) >= 1.8
    # the vertices approach the sphere at second order too (fitted radius)
    assert order_fit(ns, [fit_circle(sphere(n).x)[1] / ex.radius - 1 for n in ns]) >= 1.8
    # P = dE*/dV with E homogeneous of degree 2 and V of degree 3: 2E = 3PV exactly, also for
    # the discrete minimiser, whatever its discretisation error
    for n in ns:
        s = sphere(n)
        assert 2 * s.energy == pytest.approx(3 * s.pressures["bubble"] * s.volumes["bubble"],
                                             rel=1e-10)


def cap_angle(sol):
    """Young angle of the circle fitted to the generating curve (centre below the substrate for
    theta < 90 deg): cos(theta) = -y_c / R."""
    c, R = fit_circle(sol.x)
    return float(np.arccos(-c[1] / R)), c, R


@functools.lru_cache(maxsize=None)
def cap(theta_deg, n=None):
    kw = {} if n is None else dict(resolution=n)
    s = lisfem.sessile_drop("axisymmetric", volume=1.0, theta_young=D(theta_deg), **kw)
    sol = lisfem.minimize(s)
    assert sol.success, sol.message
    return sol


# measured at 128 edges (60 / 90 / 120 deg): pressure and energy 4.5e-6 / 6.3e-6 / 9.9e-6, angle
# 9.1e-6 / 1.6e-5 / 3.1e-5 relative; bounds about 4x
@pytest.mark.parametrize("theta_deg,tol_p,tol_angle", [(60, 2e-5, 4e-5), (90, 2.5e-5, 7e-5),
                                                       (120, 4e-5, 1.2e-4)])
def test_sessile_cap_at_default_resolution(theta_deg, tol_p, tol_angle):
    """A sessile drop without lubricant is a spherical cap with the Young angle (measured by a
    circle fit of the generating curve), the right pressure and volume: 1e-4 at the default 128
    edges (at 64 the 120-deg cap's angle is 1.27e-4 off, the sphere's pressure 1.007e-4)."""
    th = D(theta_deg)
    sol = cap(theta_deg)
    assert sol.scene.n_edges == 128
    ex = reference.cap_3d_exact(1.0, th)
    assert sol.volumes["drop"] == pytest.approx(1.0, rel=1e-12)
    assert sol.pressures["drop"] == pytest.approx(ex.pressure, rel=tol_p)
    assert sol.energy == pytest.approx(ex.energy, rel=tol_p)
    assert cap_angle(sol)[0] == pytest.approx(th, rel=tol_angle)


@pytest.mark.parametrize("theta_deg", [60, 90, 120])
def test_sessile_cap_convergence_order(theta_deg):
    th = D(theta_deg)
    ex = reference.cap_3d_exact(1.0, th)
    ns = (16, 32, 64)
    sols = [cap(theta_deg, n) for n in ns]
    assert order_fit(ns, [s.pressures["drop"] / ex.pressure - 1 for s in sols]) >= 1.8
    assert order_fit(ns, [s.energy / ex.energy - 1 for s in sols]) >= 1.8
    assert order_fit(ns, [cap_angle(s)[0] / th - 1 for s in sols]) >= 1.8
    assert order_fit(ns, [cap_angle(s)[2] / ex.radius - 1 for s in sols]) >= 1.8
    contact = [s.x[s.scene.landmarks["contact"], 0] / ex.contact_radius - 1 for s in sols]
    assert order_fit(ns, contact) >= 1.8


# --- the LIS droplet against the exact Young-Laplace reference ---------------------------------

def _lis_params():
    out = []
    for case in CASES:
        for oil in OILS:
            out.append(pytest.param(case, oil, 64, id=f"{case}-{oil:g}-64"))
            out.append(pytest.param(case, oil, 128, id=f"{case}-{oil:g}-128",
                                    marks=pytest.mark.slow))
    return out


#: bounds at about 4x the errors measured at 64 edges per interface (worst over OILS, per case;
#: measured: sym / asym) -- extrapolated theta_app 2.7e-4 / 1.8e-4 deg; finest-level pressures
#: 2.5e-5 / 1.8e-5 (droplet) and 1.0e-4 / 4.4e-5 (oil) relative; extrapolated pressures
#: 1.6e-8 / 1.2e-8 (droplet) and 7.3e-8 / 3.3e-8 (oil); extrapolated energy 1.6e-8 / 1.2e-8;
#: pressure ratio 7.7e-5 / 2.6e-5; extrapolated r, h, a, b 9.1e-8 / 8.3e-8. Finer meshes
#: (128, slow) are held to the same bounds.
LIS_TOL = {
    "sym": dict(theta_ext_deg=1.1e-3, p_drop=1e-4, p_oil=4e-4, p_drop_ext=7e-8, p_oil_ext=3e-7,
                energy_ext=7e-8, ratio=3e-4, geometry_ext=4e-7),
    "asym": dict(theta_ext_deg=7e-4, p_drop=7e-5, p_oil=1.8e-4, p_drop_ext=5e-8,
                 p_oil_ext=1.4e-7, energy_ext=5e-8, ratio=1.1e-4, geometry_ext=3.5e-7),
}


@pytest.mark.parametrize("case, oil, n", _lis_params())
def test_lis_theta_app_and_pressures_match_young_laplace_reference(case, oil, n):
    est = lis_estimate(case, oil, n)
    ref = lis_ref(case, oil)
    tol = LIS_TOL[case]
    th = est.estimates["theta_app"]
    assert th.asymptotic          # observed order within 25% of 2
    err_ext = math.degrees(abs(th.extrapolated - ref.theta_app))
    err_fine = math.degrees(abs(th.value - ref.theta_app))
    assert err_ext < tol["theta_ext_deg"]
    # the finest level's error estimate is honest and not loose (measured true/estimate 0.74-0.77)
    assert 0.5 * math.degrees(th.error) <= err_fine <= math.degrees(th.error)
    for key, exact, t_fine, t_ext in (
            ("pressure_droplet", ref.dP_wg, tol["p_drop"], tol["p_drop_ext"]),
            ("pressure_oil", ref.dP_og, tol["p_oil"], tol["p_oil_ext"])):
        e = est.estimates[key]
        assert e.value == pytest.approx(exact, rel=t_fine)
        assert e.extrapolated == pytest.approx(exact, rel=t_ext)
    assert est.estimates["energy"].extrapolated == pytest.approx(ref.energy, rel=tol["energy_ext"])
    assert est.measures["pressure_ratio"] == pytest.approx(ref.pressure_ratio, rel=tol["ratio"])
    # triple line and ridge foot
    for key in ("r", "h", "a", "b"):
        assert est.estimates[key].extrapolated == pytest.approx(getattr(ref, key),
                                                                rel=tol["geometry_ext"])


def test_lis_converges_at_second_order():
    """Observed order of theta_app, the pressures and the energy over 16/32/64."""
    est = lis_estimate("sym", 1e-2, 64)
    for key in ("theta_app", "pressure_droplet", "pressure_oil", "energy"):
        assert est.estimates[key].order >= 1.8, key


@pytest.mark.parametrize("case", list(CASES))
def test_theta_app_tends_to_vanishing_ridge_angle(case):
    """As the ridge vanishes, theta_app -> theta_app^S (Eq. 2), monotonically, and the gap
    closes like the ridge height (~ sqrt of the ring's volume)."""
    ang = CASES[case]
    ts = float(analytic.theta_app_vanishing(*ang))
    oils = (1e-2, 1e-3, 1e-4, 1e-5)
    gaps = []
    for oil in oils:
        # solve_levels: minimize's schedule, retried from a finer coarse level if the first
        # fails (before f4ea72c minimize stalled at 8 edges for asym at 1e-4 and 1e-5)
        sol = solve_levels(lis_scene(ang, oil, 32)).solution
        assert sol.success, sol.message
        m = lisfem.measure_lis(sol)
        assert m.theta_app_s == pytest.approx(ts, abs=1e-14)
        gaps.append(ts - m.theta_app)
    gaps = np.array(gaps)
    assert np.all(gaps > 0)                       # the ridge lowers the angle
    assert np.all(np.diff(gaps) < 0)              # and less so as it shrinks
    slope = np.polyfit(np.log(oils), np.log(gaps), 1)[0]
    assert 0.4 < slope < 0.6                      # gap ~ V_o^(1/2) -> 0


def test_energy_identities():
    """2E = 3 sum(dP V) (scaling) and the first law dE = dP_wg dV_w + dP_og dV_o, by central
    differences of the converged energy against the target volumes."""
    sol = lisfem.minimize(lis_scene(SYM, 1e-2, 32))
    assert sol.success
    P, V = sol.pressures, sol.volumes
    assert 2 * sol.energy == pytest.approx(3 * (P["droplet"] * V["droplet"]
                                                + P["oil"] * V["oil"]), rel=2e-13)  # 4e-14
    for body in ("droplet", "oil"):
        h = 1e-4 * V[body]
        e = []
        for s in (+1, -1):
            moved = sol.scene.with_targets({body: V[body] + s * h})
            r = lisfem.newton(moved, pressures=P)
            assert r.success, r.message
            e.append(r.energy)
        dE = (e[0] - e[1]) / (2 * h)
        # measured 7.2e-10 (droplet) and 1.8e-9 (oil): the O(h^2) of the central difference
        assert dE == pytest.approx(P[body], rel={"droplet": 3e-9, "oil": 8e-9}[body]), body


@pytest.mark.parametrize("case", list(CASES))
def test_eq13_alpha2_is_off_by_more_than_the_solver_and_reference_disagree(case):
    """At a pressure ratio ~0.4-0.5 lisfem (extrapolated) and the Young-Laplace reference agree
    to ~1e-3 deg; Eq. 13 with alpha = 2 at the same ratio is off by tenths of a degree."""
    est = lis_estimate(case, 1e-2, 64)
    ref = lis_ref(case, 1e-2)
    th = est.estimates["theta_app"]
    mutual = abs(th.extrapolated - ref.theta_app) + th.extrapolated_error
    eq13 = float(analytic.theta_app(ref.pressure_ratio, *CASES[case], 2.0))
    assert abs(eq13 - ref.theta_app) > 50 * mutual
    # the measured Eq. 13 field is Eq. 13 at the measured ratio, written out here (A, B, C of
    # the paper's appendix) rather than through the analytic module measure_lis itself calls
    o, w, g, cow, cog = CASES[case]
    ratio, alpha = est.measures["pressure_ratio"], 2.0
    k = 1.0 + ratio / alpha
    A = math.sin(g) * math.cos(w) + k * math.sin(w) * math.cos(g)
    B = -math.sin(g) * math.sin(w) * ratio / alpha
    C = math.sin(g) * math.cos(cow) - k * math.sin(w) * math.cos(cog)
    c13 = (A * C + B * math.sqrt(A * A + B * B - C * C)) / (A * A + B * B)
    assert est.measures["theta_app_eq13"] == pytest.approx(math.acos(c13), abs=1e-12)
