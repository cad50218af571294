"""The 2D minimiser against exact problems: circle, sessile drop, triple junction."""

import warnings

import numpy as np
import pytest

import lisfem
from lisfem.exact import reference
from lisfem.mesh.curve_geometry import fit_circle
from lisfem.solver import SaddleWarning, SolveError


def observed_order(res, err):
    return -np.polyfit(np.log(res), np.log(np.abs(err)), 1)[0]


def test_free_circle_pressure_energy_and_order():
    area = 2.0
    exact = reference.circle_exact(area, 1.5)
    errs = []
    for n in (64, 128, 256):
        sol = lisfem.minimize(lisfem.free_bubble(volume=area, tension=1.5, resolution=n))
        assert sol.success, sol.message
        assert sol.volumes["bubble"] == pytest.approx(area, rel=1e-12)
        c, R = fit_circle(sol.x)
        assert np.ptp(np.linalg.norm(sol.x - c, axis=1)) < 1e-9  # a regular polygon on a circle
        errs.append(sol.pressures["bubble"] / exact.pressure - 1)
        assert sol.energy == pytest.approx(exact.energy, rel=2 * abs(errs[-1]) + 1e-12)
    assert abs(errs[-1]) < 1e-4
    assert observed_order([64, 128, 256], errs) > 1.9


@pytest.mark.parametrize("theta_deg", [60.0, 120.0])
def test_sessile_drop_2d_young_angle_and_pressure(theta_deg):
    theta = np.radians(theta_deg)
    exact = reference.cap_2d_exact(1.0, theta, 1.0)
    errs, angle_errs = [], []
    for n in (32, 64, 128):
        sol = lisfem.minimize(lisfem.sessile_drop(volume=1.0, theta_young=theta, resolution=n))
        assert sol.success, sol.message
        assert sol.volumes["drop"] == pytest.approx(0.5, rel=1e-12)
        c, R = fit_circle(sol.x)
        contact = sol.x[sol.scene.landmarks["contact"]]
        assert contact[1] == pytest.approx(0.0, abs=1e-14)
        # angle through the drop at the contact: the circle's centre height gives cos(theta)
        angle_errs.append(np.degrees(np.arccos(-c[1] / R)) - theta_deg)
        errs.append(sol.pressures["drop"] / exact.pressure - 1)
    assert abs(errs[-1]) < 1e-4
    assert abs(angle_errs[-1]) < 5e-3  # degrees; second order, 1.1e-3 at 120 deg
    assert observed_order([32, 64, 128], errs) > 1.8
    assert observed_order([32, 64, 128], angle_errs) > 1.8


def test_triple_junction_meets_at_neumann_angles():
    tensions = (1.0, 1.3, 0.8)
    # one edge per film: straight films with interior vertices have an exactly null tangential
    # mode (README, "Known limitations")
    sol = lisfem.minimize(lisfem.triple_junction(tensions, resolution=1))
    assert sol.success, sol.message
    J = sol.scene.landmarks["junction"]
    X = sol.x
    dirs = []
    for k in range(3):
        e = sol.scene.edges[sol.scene.interface_edges(f"film{k}")]
        nb = [b if a == J else a for a, b in e if J in (a, b)][0]
        v = X[nb] - X[J]
        dirs.append(v / np.linalg.norm(v))
    force = sum(t * d for t, d in zip(tensions, dirs))
    assert np.linalg.norm(force) < 2e-10  # the convergence tolerance (scaled residual 1e-10)
    # law of cosines of the tension triangle: angle between films i, j
    t = np.array(tensions)
    for i, j, k in ((0, 1, 2), (1, 2, 0), (0, 2, 1)):
        cos_ij = (t[k] ** 2 - t[i] ** 2 - t[j] ** 2) / (2 * t[i] * t[j])
        assert dirs[i] @ dirs[j] == pytest.approx(cos_ij, abs=1e-9)


def test_free_bubble_axisymmetric_is_a_sphere():
    V = 4 * np.pi / 3
    sol = lisfem.minimize(lisfem.free_bubble("axisymmetric", volume=V, resolution=128))
    assert sol.success
    exact = reference.sphere_exact(V, 1.0)
    assert sol.volumes["bubble"] == pytest.approx(V, rel=1e-12)
    assert sol.pressures["bubble"] == pytest.approx(exact.pressure, rel=1e-4)


def test_failure_is_a_status_not_an_exception_unless_asked():
    s = lisfem.free_bubble(volume=1.0, resolution=16)
    sol = lisfem.minimize(s, max_iter=1)
    assert not sol.success
    assert sol.status == 1 and "maximum" in sol.message
    assert np.all(np.isfinite(sol.x))
    with pytest.raises(SolveError, match="maximum number of Newton iterations"):
        lisfem.minimize(s, max_iter=1, throw=True)


def test_saddle_is_reported():
    """With a negative tension the circle of fixed area is a maximum of the energy: Newton
    still finds it (it is stationary) but the result must say it is not a minimum."""
    base = lisfem.minimize(lisfem.free_bubble(volume=1.0, resolution=32))
    from dataclasses import replace
    flipped = replace(base.scene, tensions=-np.asarray(base.scene.tensions))
    with pytest.warns(SaddleWarning):
        sol = lisfem.newton(flipped)
    assert sol.success
    assert sol.min_reduced_eigenvalue < 0
    assert any("saddle" in w for w in sol.warnings)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = lisfem.newton(base.scene)
    # the circle's rotation is an exact symmetry: a zero eigenvalue, not a saddle
    assert ok.min_reduced_eigenvalue > -1e-9 * abs(sol.min_reduced_eigenvalue)
    assert not ok.warnings


def test_solution_is_frozen_and_reusable_factorisation():
    sol = lisfem.minimize(lisfem.free_bubble(volume=1.0, resolution=16))
    with pytest.raises(Exception):
        sol.energy = 0.0
    n = sol.kkt.n + sol.kkt.m + sol.kkt.nb
    z = sol.kkt.solve(np.ones(n))
    assert z.shape == (n,) and np.all(np.isfinite(z))


@pytest.mark.parametrize("bad, match", [
    (dict(theta_o=np.radians(40), theta_w=np.radians(190), theta_g=np.radians(130)), "pi|range|\\(0"),
    (dict(theta_o=np.radians(40), theta_w=np.radians(160), theta_g=np.radians(150)), "2 ?pi|sum"),
])
def test_builder_rejects_impossible_neumann_angles(bad, match):
    with pytest.raises(ValueError, match=match):
        lisfem.lis_droplet(**bad, theta_ow_cb=0.3, theta_og_cb=0.3, droplet_volume=1.0,
                           oil_volume=1e-3)


def test_scene_validation_errors():
    with pytest.raises(ValueError, match="negative radius"):
        lisfem.Scene(model="axisymmetric", vertices=[[-1.0, 0], [1, 1]], edges=[[0, 1]],
                     tensions=1.0, fixed=False, vertex_constraints=((), ()))
    with pytest.raises(ValueError, match="does not exist"):
        lisfem.Scene(model="string", vertices=[[0.0, 0], [1, 1]], edges=[[0, 2]],
                     tensions=1.0, fixed=False, vertex_constraints=((), ()))
    with pytest.raises(ValueError, match="unknown model"):
        lisfem.Scene(model="torus", vertices=[[0.0, 0], [1, 1]], edges=[[0, 1]],
                     tensions=1.0, fixed=False, vertex_constraints=((), ()))


def test_gravity_sessile_drop_first_law_and_flattening():
    """With gravity the drop flattens, and its pressure is still dE*/dV (central differences of
    re-solved equilibria), an independent check of the gravity term's multiplier."""
    from dataclasses import replace

    def drop(volume, g):
        s = lisfem.sessile_drop(volume=volume, theta_young=np.radians(100), resolution=32)
        body = replace(s.bodies[0], density=1.0)
        return lisfem.minimize(replace(s, bodies=(body,), gravity=g))

    flat, round_ = drop(1.0, 2.0), drop(1.0, 0.0)
    assert flat.success and round_.success
    apex = flat.scene.landmarks["apex"]
    assert flat.x[apex, 1] < 0.97 * round_.x[apex, 1]
    dv = 1e-4
    e = [drop(1.0 + k * dv, 2.0).energy for k in (-1, 1)]
    # the half scene holds half the area: dE_half / dV_half with V_half = V / 2
    assert (e[1] - e[0]) / dv == pytest.approx(flat.pressures["drop"], rel=1e-6)


@pytest.mark.parametrize("change, match", [
    (dict(bodies=(lisfem.Body("b", (0, 3), (1, 1), 1.0),)), "body 'b' refers to an edge"),
    (dict(bodies=(lisfem.Body("b", (0, 1), (1, 2), 1.0),)), "body 'b': edge signs"),
    (dict(point_terms=(lisfem.PointTerm("p", (0, 5), (1.0, 1.0), lambda x, y: x),)),
     "point term 'p' refers to a vertex"),
    (dict(vertex_constraints=((), (0,), ())), "vertex 1 refers to constraint 0"),
])
def test_scene_validation_names_the_bad_reference(change, match):
    base = dict(model="string", vertices=[[0.0, 0], [1, 0], [0, 1]], edges=[[0, 1], [1, 2]],
                tensions=1.0, fixed=False, vertex_constraints=((), (), ()))
    with pytest.raises(ValueError, match=match):
        lisfem.Scene(**{**base, **change})


def test_floor_stall_accepts_only_a_state_stuck_at_round_off():
    from lisfem.solver.termination import FloorStall, Residuals

    def res(r, floor=1e-9, vol_ok=True, cerr=0.0):
        return Residuals(r, 0.0, cerr, floor, max(1e-10, floor), vol_ok)

    st = FloorStall()
    # near the floor, not halving: the fourth such iterate is a stall
    assert [st.update(res(r), 1e-10) for r in (3e-9, 2.5e-9, 4e-9, 3.1e-9)] == \
        [False, False, False, True]
    st = FloorStall()
    # still halving: no stall; volumes off: the count restarts
    assert not any(st.update(res(r), 1e-10) for r in (8e-9, 3.9e-9, 1.9e-9, 0.9e-9))
    st = FloorStall()
    seq = [res(3e-9), res(3e-9), res(3e-9, vol_ok=False), res(3e-9), res(3e-9)]
    assert not any(st.update(r, 1e-10) for r in seq)
    # far above the floor never stalls
    st = FloorStall()
    assert not any(st.update(res(1e-6), 1e-10) for _ in range(6))
