"""Sensitivities on triangulated surfaces (lisfem.solver.surface_sensitivity) and sweeps over a
surface scene's parameter (lisfem.studies.line_sweep's surface loop).

Checked against: exact identities of the discrete problem (they hold on every mesh, so at the
solver's residual: a bubble's and a cap's scaling in the volume and the tension, the envelope
theorem's dE/dtheta = tension sin(theta) A_w), central differences of converged energies and
pressures on the same mesh (their own error measured from two steps), the spherical cap's
closed form (extrapolated over the levels, within the error bar), and solves of the same
mesh with other tangential shifts.
"""

import math

import numpy as np
import pytest
from helpers import soapfilm_cube

import lisfem
from lisfem.exact.surface_measure import wetted_area
from lisfem.model.surface_parameters import (check_laws, derivative_surface,
                                             with_parameters)
from lisfem.solver import surface_driver
from lisfem.solver.sensitivity import SensitivityError

THETA = math.radians(60.0)


@pytest.fixture(scope="module")
def bubble():
    return lisfem.minimize(lisfem.free_bubble("surface", volume=1.3, tension=0.7,
                                              resolution=0))


@pytest.fixture(scope="module")
def cap():
    return lisfem.minimize(lisfem.sessile_drop("surface", volume=1.0, theta_young=THETA,
                                               resolution=0))


def rel(a, b):
    return abs(a - b) / abs(b)


def test_bubble_scaling_identities(bubble):
    """On any closed mesh E*(V, gamma) = gamma c V^(2/3): dE/dV = P = 2E/(3V), dE/dgamma =
    E/gamma, dP/dV = -P/(3V), dP/dgamma = P/gamma (continuum: P = 2 gamma/R, R ~ V^(1/3))."""
    sol = bubble
    assert sol.success
    s = lisfem.sensitivities(sol, ["volume", "tension"])
    E, P, V, g = sol.energy, sol.pressures["bubble"], 1.3, 0.7
    # the identities hold at the solver's residual, above a round-off floor: measured 1.2e-14
    # at a residual of 2.4e-12; in the suite's round-off perturbation mode (1e-13 relative) up
    # to 5.2e-13, hence the floor
    tol = 0.02 * sol.residual + 2e-12
    assert rel(s["energy"]["volume"], 2 * E / (3 * V)) < tol
    assert rel(s["energy"]["tension"], E / g) < tol
    assert rel(s["pressure_bubble"]["volume"], -P / (3 * V)) < tol
    assert rel(s["pressure_bubble"]["tension"], P / g) < tol
    assert max(s.envelope_gap.values()) < tol
    assert s.methods == {"volume": "exact", "tension": "exact"}


def test_cap_exact_identities(cap):
    """The drop on a plane: the envelope theorem's dE/dtheta = tension sin(theta) A_w at the
    fixed state (A_w the wetted polygon), and the scaling in V: dE/dV = P = 2E/(3V), dP/dV =
    -P/(3V), d(apex, radius)/dV = (apex, radius)/(3V); the shape does not depend on the
    tension."""
    sol = cap
    assert sol.success
    s = lisfem.sensitivities(sol, ["volume", "theta_young", "tension"])
    E, P = sol.energy, sol.pressures["1"]
    m = lisfem.exact.surface_measure.surface_sessile(sol)
    Aw = wetted_area(sol.scene)
    # at the solver's residual, above a round-off floor: measured 4e-13 .. 8e-13 at a residual
    # of 3.5e-11, and 1.4e-13 at 1.9e-13 (the residual Newton reaches since the r^2 shift): the
    # floor is the KKT solve's round-off (its condition number times eps), and the suite's
    # round-off perturbation mode (1e-13 relative) moves these by up to ~5e-13
    tol = 0.1 * sol.residual + 2e-12
    assert rel(s["energy"]["theta_young"], math.sin(THETA) * Aw) < 1e-13     # 0 measured
    assert rel(s["energy"]["volume"], 2 * E / 3) < tol
    assert rel(s["pressure_1"]["volume"], -P / 3) < tol
    assert rel(s["apex_height"]["volume"], m["apex_height"] / 3) < tol
    assert rel(s["contact_radius"]["volume"], m["contact_radius"] / 3) < tol
    assert rel(s["energy"]["tension"], E) < 1e-13
    assert abs(s["apex_height"]["tension"]) < tol
    assert max(s.envelope_gap.values()) < tol


def _converged_differences(sol, name, h):
    """Central differences of the energy and pressure of Newton solves on the same mesh at
    ``p +/- h`` (from the converged state)."""
    out = [lisfem.newton(with_parameters(sol.scene, **{name: sol.scene.parameters[name] + sg * h}),
                         pressures=dict(sol.pressures)) for sg in (1, -1)]
    assert all(o.success for o in out)
    return ((out[0].energy - out[1].energy) / (2 * h),
            (out[0].pressures["1"] - out[1].pressures["1"]) / (2 * h))


@pytest.mark.parametrize("name", ["theta_young", pytest.param("volume", marks=pytest.mark.slow)])
def test_cap_against_converged_differences(cap, name):
    """The adjoint derivatives equal central differences of converged equilibria within the
    differences' own error: it is O(h^2) (measured: x4 from h to 2h), so CD(2h) - CD(h) is 3
    times the error of CD(h), and that is the tolerance."""
    s = lisfem.sensitivities(cap, [name])
    h = 1e-4
    e1, p1 = _converged_differences(cap, name, h)
    e2, p2 = _converged_differences(cap, name, 2 * h)
    assert abs(s["energy"][name] - e1) <= abs(e2 - e1)
    assert abs(s["pressure_1"][name] - p1) <= abs(p2 - p1)
    # and the differences do resolve the derivative (not a vacuous bound)
    assert abs(e2 - e1) < 1e-6 * abs(e1) and abs(p2 - p1) < 1e-5 * abs(p1)


@pytest.mark.slow
def test_independent_of_the_tangential_shift(cap):
    """Solves of the same mesh from a perturbed start with tangential shifts mu0 = 0.25 and 4
    reach the same minimum and the same derivatives (the shift is no part of the KKT system:
    they differ by what the residuals leave)."""
    base = lisfem.sensitivities(cap, ["volume", "theta_young"])
    s = cap.scene
    rng = np.random.default_rng(7)
    V = np.array(s.vertices)
    on_plane = np.array([len(c) > 0 for c in s.vertex_constraints])
    V[~s.fixed] += 1e-3 * rng.standard_normal(V[~s.fixed].shape)
    V[on_plane, 2] = 0.0
    for mu0 in (0.25, 4.0):
        r = surface_driver.newton(s.with_vertices(V), mu0=mu0, pressures=dict(cap.pressures))
        assert r.success and r.nit > 1
        d = lisfem.sensitivities(r, ["volume", "theta_young"])
        for q in ("energy", "pressure_1", "apex_height", "contact_radius"):
            for p in ("volume", "theta_young"):
                # measured 1.5e-12 .. 2.8e-12 with the base's residual 3.5e-11, 1.4e-13 at
                # 1.9e-13 (the r^2 shift's residuals): above the KKT solve's round-off floor
                # (2e-12, as the identities above)
                assert rel(d[q][p], base[q][p]) < 0.3 * max(cap.residual, r.residual) + 2e-12, \
                    (mu0, q, p)


def test_refusals(cap):
    with pytest.raises(SensitivityError, match="no parameter 'gravity'"):
        lisfem.sensitivities(cap, ["gravity"])
    with pytest.raises(SensitivityError, match="no derivative of surface_area"):
        lisfem.sensitivities(cap, ["volume"], quantities=["surface_area"])
    failed = lisfem.newton(cap.scene.with_vertices(cap.scene.vertices * 1.1), max_iter=1)
    assert not failed.success
    with pytest.raises(SensitivityError, match="did not converge"):
        lisfem.sensitivities(failed, ["volume"])
    from dataclasses import replace
    no_laws = replace(cap, scene=replace(cap.scene, laws={}))
    with pytest.raises(SensitivityError, match="no laws"):
        lisfem.sensitivities(no_laws, ["volume"])


def test_laws_checked_and_derivative_surface(cap):
    s = cap.scene
    from dataclasses import replace
    with pytest.raises(ValueError, match="no target named 'nobody'"):
        check_laws(replace(s, laws={"target/nobody": lambda p, xp: p["volume"]}))
    D, rates = derivative_surface(s, "volume")
    assert rates == {"1": 1.0} and not np.any(D.facet_tension) and D.gravity == 0.0
    # with_parameters changes the coefficients on the same mesh, and drops the stages
    t = s.with_parameters(volume=2.0, tension=3.0)
    assert t.bodies[0].target == 2.0 and np.all(t.facet_tension == 3.0)
    assert "continuation" not in t.metadata and t.metadata["volume"] == 2.0
    assert np.array_equal(t.vertices, s.vertices)


@pytest.mark.slow
def test_cap_theta_derivative_against_closed_form():
    """dE*/dtheta of the spherical cap, ``tension pi R^2 sin^3(theta)`` with ``V = pi R^3
    (1 - cos)^2 (2 + cos) / 3``, and dP/dV = -P/(3V): extrapolated over four levels (24 ..
    1,536 facets), each within its error bar."""
    est = lisfem.solve_with_error(lisfem.sessile_drop("surface", volume=1.0, theta_young=THETA,
                                                      resolution=3),
                                  sensitivities=["theta_young", "volume"])
    s = est.sensitivities
    c = math.cos(THETA)
    R = (3.0 / (math.pi * (1 - c) ** 2 * (2 + c))) ** (1 / 3)
    exact = math.pi * R ** 2 * math.sin(THETA) ** 3
    P = 2.0 / R
    for q, p, want in (("energy", "theta_young", exact), ("pressure_1", "volume", -P / 3),
                       ("energy", "volume", P)):
        err = s.error(q, p)
        assert abs(s[q][p] - want) <= err, (q, p, s[q][p], want, err)
        assert err < 5e-5 * abs(want)        # measured bars 8e-6 .. 1.1e-5, errors 2e-6


def test_sweep_failures_are_rows(tmp_path):
    """A point whose builder raises and one whose solve fails are rows with success False and
    the message, written to the CSV as they finish."""
    csv = tmp_path / "s.csv"
    res = lisfem.sweep(lisfem.sessile_drop, "theta_young", [0.0, math.radians(60)],
                       fixed=dict(model="surface", resolution=0), csv=csv, max_iter=1)
    assert [r["success"] for r in res.rows] == [False, False]
    assert "theta_young" in res.rows[0]["message"]
    assert res.rows[1]["message"] and res.rows[1]["start"] == "builder"
    text = csv.read_text()
    assert text.count("\nFalse") == 0 and text.count(",False,") == 2
    with pytest.raises(ValueError, match="method='natural' or 'arclength'"):
        lisfem.sweep(lisfem.sessile_drop, "theta_young", [1.0, 1.2],
                     fixed=dict(model="surface"), method="bisection")


@pytest.mark.slow
def test_surface_sweep_continuation_and_resume(tmp_path):
    """A sweep in the Young angle: every point converged from the previous one's coarsest
    level, its energy within its error bar of the exact cap, and a resumed sweep takes the
    finished rows from the CSV."""
    csv = tmp_path / "s.csv"
    vals = [math.radians(a) for a in (90, 75)]
    res = lisfem.sweep(lisfem.sessile_drop, "theta_young", vals,
                       fixed=dict(model="surface", resolution=1), csv=csv)
    assert all(res.success)
    assert [r["start"] for r in res.rows] == ["builder", "continuation"]
    for r, th in zip(res.rows, vals):
        c = math.cos(th)
        R = (3.0 / (math.pi * (1 - c) ** 2 * (2 + c))) ** (1 / 3)
        E = math.pi * R ** 2 * (1 - c) ** 2 * (2 + c)
        assert abs(r["energy_extrapolated"] - E) <= r["energy_extrapolated_error"]
        assert r["facets"] == 384
    again = lisfem.sweep(lisfem.sessile_drop, "theta_young", vals + [math.radians(60)],
                         fixed=dict(model="surface", resolution=1), csv=csv)
    assert [r["seconds"] for r in again.rows[:2]] == [r["seconds"] for r in res.rows]
    # the resumed rows carry no equilibrium to continue from: the new point is the builder's
    assert again.rows[2]["success"] and again.rows[2]["start"] == "builder"


@pytest.mark.slow
def test_gravity_and_density_envelope():
    """A drop with gravity: dE*/dG = density M_z and dE*/drho = G M_z at the fixed state
    (M_z = integral z dV, the energy is linear in G rho), and dP/dG against converged
    differences on the same mesh (tolerance: CD(2h) - CD(h), 3x the differences' error)."""
    from lisfem.model.surface_centroid import SurfaceCentroid
    G, rho = 0.5, 1.5
    sol = lisfem.minimize(lisfem.sessile_drop("surface", volume=1.0, theta_young=THETA,
                                              gravity=G, density=rho, resolution=0))
    assert sol.success
    s = lisfem.sensitivities(sol, ["gravity", "density"])
    Mz = SurfaceCentroid("c", "1", "z", 0.0).value(sol.scene) * sol.volumes["1"]
    # measured: 0 .. 1.5e-16 (the same sums, at round-off)
    assert rel(s["energy"]["gravity"], rho * Mz) < 1e-13
    assert rel(s["energy"]["density"], G * Mz) < 1e-13
    assert rel(s["pressure_1"]["gravity"] * G, s["pressure_1"]["density"] * rho) < 1e-13
    h = 1e-2      # large enough that the O(h^2) error dominates the solves' residual

    def cd(hh):
        out = [lisfem.newton(with_parameters(sol.scene, gravity=G + sg * hh),
                             pressures=dict(sol.pressures)) for sg in (1, -1)]
        assert all(o.success for o in out)
        return (out[0].pressures["1"] - out[1].pressures["1"]) / (2 * hh)

    p1, p2 = cd(h), cd(2 * h)
    assert abs(s["pressure_1"]["gravity"] - p1) <= abs(p2 - p1)
    assert abs(p2 - p1) < 1e-3 * abs(p1)


@pytest.mark.slow
def test_centroid_target_and_potential():
    """A drop held at centroid x = c under a potential w integral x dV (gravity along a
    tilted plate): E* = E0 + w V c exactly, so dE*/dc = w V (the centroid force), dE*/dw =
    V c, d force/dc = 0, d force/dw = V."""
    from dataclasses import replace
    from lisfem.model.surface_centroid import SurfaceCentroid, SurfacePotential
    d = lisfem.sessile_drop("surface", volume=1.0, theta_young=THETA, resolution=0)
    c, w = 0.05, 0.3
    d = replace(d, terms=(SurfaceCentroid("cx", "1", "x", c), SurfacePotential("push", "1", "x", w)),
                parameters=dict(d.parameters, cx=c, push=w),
                laws=dict(d.laws, **{"target/cx": lambda p, xp: 1.0 * p["cx"],
                                     "weight/push": lambda p, xp: 1.0 * p["push"]}))
    sol = lisfem.minimize(d)
    assert sol.success
    s = lisfem.sensitivities(sol, ["cx", "push"])
    f = sol.pressures["cx"]
    # measured: 6e-14 (the force, the residual), 4e-16 .. 9e-16 (its derivatives)
    assert rel(f, w) < 3e-13                      # the force holding it: w V, V = 1
    assert rel(s["energy"]["cx"], w) < 3e-13
    assert rel(s["energy"]["push"], c) < 1e-13
    assert abs(s["pressure_cx"]["cx"]) < 1e-13
    assert rel(s["pressure_cx"]["push"], 1.0) < 1e-13


CUBE_FE = soapfilm_cube("// a cube of volume vol relaxing to a sphere\nPARAMETER vol = 1\n", "volume vol")


@pytest.mark.slow
def test_cli_sweep_of_a_soapfilm_parameter(tmp_path):
    """``lisfem sweep FILE.fe --set vol=...`` on a SOAPFILM file: each point's extrapolated
    energy within its error bar of the sphere ``(36 pi)^(1/3) V^(2/3)``, the second point
    continued from the first, every row in the CSV."""
    from helpers import run_cli
    fe = tmp_path / "cube.fe"
    fe.write_text(CUBE_FE)
    csv = tmp_path / "out.csv"
    code, out, err = run_cli(["sweep", str(fe), "--set", "vol=1:2:2", "--csv", str(csv)])
    assert code == 0, err
    import pandas as pd
    df = pd.read_csv(csv, comment="#")
    assert list(df["vol"]) == [1.0, 2.0] and list(df["start"]) == ["builder", "continuation"]
    exact = (36 * math.pi) ** (1 / 3) * df["vol"] ** (2 / 3)
    assert (abs(df["energy_extrapolated"] - exact) <= df["energy_extrapolated_error"]).all()
    assert "vol,success,start,energy" in out
    code, _, err = run_cli(["sweep", str(fe), "--set", "vol=1:2:2", "--set", "vol2=1:2:2"])
    assert code == 1 and "no such PARAMETER" in err and "vol2" in err
    code, _, err = run_cli(["sweep", str(fe), "--set", "vol=1:2:2", "--scheduler", "x:1"])
    assert code == 2 and "--scheduler not supported" in err


@pytest.mark.slow
def test_cli_run_sensitivity_of_a_soapfilm_parameter(tmp_path):
    """``lisfem run FILE.fe --sensitivity vol``: ``vol`` (the body's VOLUME) has a law
    (lisfem.evolver.surface_laws), so its derivatives are exact on every level and
    extrapolated with error bars: within them of the sphere's ``dE/dV = P = 2 E / (3 V)`` and
    ``dP/dV = -P / (3 V)``, ``E = (36 pi)^(1/3) V^(2/3)`` (measured errors 2.6e-4 and 6.7e-5,
    bars 9.6e-4 and 2.5e-4; the interim path: tests/test_surface_file_laws.py)."""
    import json
    from helpers import run_cli
    fe = tmp_path / "cube.fe"
    fe.write_text(CUBE_FE)
    out_json = tmp_path / "out.json"
    code, out, err = run_cli(["run", str(fe), "--set", "vol=1.3", "--sensitivity", "vol",
                              "--json", str(out_json)])
    assert code == 0, err
    d = json.loads(out_json.read_text())
    s = d["sensitivities"]
    V = 1.3
    P = 2 * (36 * math.pi) ** (1 / 3) * V ** (2 / 3) / (3 * V)
    for q, exact in (("energy", P), ("pressure_body1", -P / (3 * V))):
        assert abs(s[q]["vol"] - exact) <= s[q]["vol_error"] < 2e-3 * abs(exact), q
    assert d["sensitivity_methods"]["vol"] == "exact"
    assert "pressure_body1" in out
    code, _, err = run_cli(["run", str(fe), "--sensitivity", "nothing"])
    assert code != 0 and "no PARAMETER nothing" in err


def test_drop_in_a_corner_with_active_walls():
    """A drop in a corner (the wall x >= 0 active on its contact vertices: rows of the KKT
    system): the scaling identities dE/dV = 2E/(3V) and dP/dV = -P/(3V) hold on the mesh (the
    planes pass through the origin; measured 1e-15)."""
    from dataclasses import replace
    from lisfem.exact import surface_builders as sb
    s = sb.corner_drop(1.0, walls=1, resolution=1)
    s = replace(s, parameters={"volume": 1.0},
                laws={"target/1": lambda p, xp: 1.0 * p["volume"]})
    sol = lisfem.minimize(s)
    assert sol.success and sol.levels[-1]["wall_forces"]
    d = lisfem.sensitivities(sol, ["volume"])
    E, P = sol.energy, sol.pressures["1"]
    assert rel(d["energy"]["volume"], 2 * E / 3) < 1e-13
    assert rel(d["pressure_1"]["volume"], -P / 3) < 1e-13
