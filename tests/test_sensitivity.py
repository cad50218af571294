"""Exact sensitivities (lisfem.solver.sensitivity): against the exact 2D construction, the 3D
Young-Laplace reference and central differences of re-solved equilibria; the envelope
theorem; the interim dF/dp; the degenerate cases."""

import math

import numpy as np
import pytest

import lisfem
from lisfem.lis.reference import lis_2d_exact, lis_axisymmetric_reference
from lisfem.solver.sensitivity import (SensitivityError, KKTPoint, parameter_model,
                                       residual_parameter_derivatives, sensitivities, transplant)

d = np.radians
KW = dict(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15), theta_og_cb=d(15),
          droplet_volume=1.0, oil_volume=2e-3)
ORDER = ("theta_o", "theta_w", "theta_g", "theta_ow_cb", "theta_og_cb", "droplet_volume",
         "oil_volume")
#: solver quantity -> reference field
PAIRS = (("theta_app", "theta_app"), ("h", "h"), ("r", "r"), ("a", "a"), ("b", "b"),
         ("energy", "energy"), ("pressure_droplet", "dP_wg"), ("pressure_oil", "dP_og"),
         ("pressure_ratio", "pressure_ratio"), ("r_wg", "r_wg"))
PARAMS = ("oil_volume", "theta_ow_cb", "droplet_volume", "theta_og_cb")


def ref_derivative(make, p, field, rel_step=1e-3):
    """Five-point central difference of an exact reference in parameter p (truncation
    ~h^4 ~ 1e-12, round-off ~1e-13/h relative)."""
    h = rel_step * KW[p]
    vals = []
    for k in (-2, -1, 1, 2):
        a = dict(KW)
        a[p] = KW[p] + k * h
        vals.append(getattr(make(**a), field))
    return (vals[0] - 8 * vals[1] + 8 * vals[2] - vals[3]) / (12 * h)


def exact_2d(**a):
    return lis_2d_exact(*(a[k] for k in ORDER))


@pytest.fixture(scope="module")
def arc_2d():
    sol = lisfem.minimize(lisfem.lis_droplet("string", element="arc", **KW))
    assert sol.success
    return sol, sensitivities(sol, PARAMS)


def test_arc_2d_matches_exact_construction(arc_2d):
    # arcs: the discrete 2D equilibrium is the exact one; measured agreement <= 1e-9 relative
    _, S = arc_2d
    for p in PARAMS:
        for q, field in PAIRS:
            fd = ref_derivative(exact_2d, p, field)
            assert abs(S[q][p] - fd) <= 2e-8 * abs(fd) + 1e-11, (q, p, S[q][p], fd)


def test_envelope_theorem(arc_2d):
    # dE*/dp from dL/dp at fixed (x, nu) against the chain rule grad E . dx/dp + dE/dp
    _, S = arc_2d
    for p in PARAMS:
        assert S.envelope_gap[p] < 1e-8, (p, S.envelope_gap[p])


def test_energy_derivative_of_a_volume_is_the_pressure(arc_2d):
    # dE*/dV_oil = P_oil (Lagrange multiplier), and the half scene holds half the droplet
    sol, S = arc_2d
    assert S["energy"]["oil_volume"] == pytest.approx(sol.pressures["oil"], rel=1e-9)
    assert S["energy"]["droplet_volume"] == pytest.approx(0.5 * sol.pressures["droplet"],
                                                          rel=1e-9)


def test_interim_parameter_derivative_agrees_with_the_exact_one(arc_2d):
    # dF/dp: the exact one (the scene's declared parameters, kkt_parameter_derivatives) against
    # the interim central difference at the fixed state with the scene rebuilt by its builder
    # (measured: agreement ~1e-11 of each column's size; halving the step twice changes the
    # interim one by < 1e-10)
    from lisfem.lis import differentiable
    sol, _ = arc_2d
    pt = KKTPoint(sol)
    builder = differentiable.parameter_model(sol.scene)
    exact = residual_parameter_derivatives(None, sol, PARAMS, point=pt, method="exact")
    assert exact.method.startswith("exact")
    a = residual_parameter_derivatives(builder, sol, PARAMS, point=pt, step=1e-5,
                                       method="interim")
    b = residual_parameter_derivatives(builder, sol, PARAMS, point=pt, step=2.5e-6,
                                       method="interim")
    for j in range(len(PARAMS)):
        col = np.linalg.norm(exact.residual[:, j])
        assert np.linalg.norm(a.residual[:, j] - exact.residual[:, j]) <= 1e-9 * col
        assert np.linalg.norm(a.residual[:, j] - b.residual[:, j]) <= 1e-9 * col
        assert a.energy[j] == pytest.approx(exact.energy[j], rel=1e-9, abs=1e-12)
        assert a.lagrangian[j] == pytest.approx(exact.lagrangian[j], rel=1e-9, abs=1e-12)


def test_linear_256_edges_with_level_errors():
    # straight edges, 256 per interface: the derivatives extrapolated over the levels agree
    # with the exact construction to 1e-6 relative, within their own error estimates
    # (measured: agreement 1e-10 .. 1.2e-8, estimates 1e-9 .. 8e-8)
    est = lisfem.solve_with_error(lisfem.lis_droplet("string", resolution=256, **KW),
                                  sensitivities=["oil_volume", "theta_ow_cb"])
    S = est.sensitivities
    for p in ("oil_volume", "theta_ow_cb"):
        for q, field in PAIRS:
            fd = ref_derivative(exact_2d, p, field)
            gap = abs(S[q][p] - fd)
            assert gap <= 1e-6 * abs(fd), (q, p, S[q][p], fd)
            assert gap <= S.error(q, p) + 1e-10 * abs(fd), (q, p, gap, S.error(q, p))


def test_matches_finite_differences_of_resolved_equilibria():
    # independent of the implicit differentiation: re-solve the same mesh at p +/- h (Newton
    # from the equilibrium) and difference every quantity (measured agreement 1e-9 .. 1e-7)
    sol = lisfem.minimize(lisfem.lis_droplet("string", resolution=32, **KW))
    S = sensitivities(sol, ["oil_volume", "theta_ow_cb"])
    model = parameter_model(sol.scene)
    for p in ("oil_volume", "theta_ow_cb"):
        h = 1e-4 * KW[p]
        vals = []
        for s in (-1, 1):
            v = dict(model.values)
            v[p] += s * h
            sc = transplant(sol.scene, model.build(v))
            re = lisfem.newton(sc, pressures=dict(sol.pressures), tol=1e-13)
            assert re.success
            m = lisfem.measure_lis(re).asdict()
            m["energy"] = re.energy
            m.update({f"pressure_{b}": P for b, P in re.pressures.items()})
            vals.append(m)
        for q in S:
            fd = (vals[1][q] - vals[0][q]) / (2 * h)
            assert abs(S[q][p] - fd) <= 1e-6 * abs(fd) + 1e-9, (q, p, S[q][p], fd)


@pytest.mark.slow
def test_axisymmetric_matches_young_laplace():
    # 3D, arc generating curves; derivatives extrapolated over the levels against a five-point
    # difference of the shooting reference (rtol 1e-12); measured agreement 5e-11 .. 3e-9
    # relative (~2 min here, most of it compiling)
    est = lisfem.solve_with_error(
        lisfem.lis_droplet("axisymmetric", element="arc", resolution=16, **KW),
        sensitivities=["oil_volume"])
    S = est.sensitivities

    def ref(**a):
        return lis_axisymmetric_reference(*(a[k] for k in ORDER), rtol=1e-12)

    for q, field in PAIRS[:3] + PAIRS[5:9]:
        fd = ref_derivative(ref, "oil_volume", field)
        assert abs(S[q]["oil_volume"] - fd) <= 1e-4 * abs(fd), (q, S[q]["oil_volume"], fd)


def test_unknown_parameter_is_named(arc_2d):
    sol, _ = arc_2d
    with pytest.raises(SensitivityError, match="no parameter 'gravity'.*oil_volume"):
        sensitivities(sol, ["gravity"])


def test_unconverged_solution_is_refused():
    sc = lisfem.lis_droplet("string", resolution=16, **KW)
    bad = lisfem.newton(sc, max_iter=1)
    assert not bad.success
    with pytest.raises(SensitivityError, match="did not converge"):
        sensitivities(bad, ["oil_volume"])


def test_sessile_drop_declared_and_builder_parameters():
    import dataclasses
    from lisfem.exact.reference import cap_2d_exact
    make = lambda volume, theta_young: lisfem.sessile_drop(   # noqa: E731
        "string", volume=volume, theta_young=theta_young, resolution=64)
    sol = lisfem.minimize(make(1.0, 1.2))
    body = next(iter(sol.pressures))
    # declared parameters (exact dF/dp): dE*/dV = P/2 (the half scene holds half the drop),
    # dP/dtheta against the exact cap (64 edges: discretisation ~1e-4 relative)
    S = sensitivities(sol, ["volume", "theta_young"])
    assert S.method.startswith("exact")
    assert S["energy"]["volume"] == pytest.approx(0.5 * sol.pressures[body], rel=1e-9)
    h = 1e-4
    fd = (cap_2d_exact(1.0, 1.2 + h).pressure - cap_2d_exact(1.0, 1.2 - h).pressure) / (2 * h)
    assert S[f"pressure_{body}"]["theta_young"] == pytest.approx(fd, rel=1e-3)
    # the same through its builder (the interim central difference): agree to 1e-8
    B = sensitivities(sol, ["volume", "theta_young"], builder=make,
                      params={"volume": 1.0, "theta_young": 1.2})
    assert B.method.startswith("interim")
    for q in S:
        for p in ("volume", "theta_young"):
            assert B[q][p] == pytest.approx(S[q][p], rel=1e-8, abs=1e-12), (q, p)
    # a scene that declares no parameters and has no builder: refused by name
    bare = dataclasses.replace(sol, scene=dataclasses.replace(sol.scene, parameters={}, laws={}))
    with pytest.raises(SensitivityError, match="builder="):
        sensitivities(bare, ["volume"])


def test_saddle_is_refused(monkeypatch, arc_2d):
    # a reduced Hessian that is not positive definite (forced here) is refused by name
    import lisfem.solver.stability as stability
    sol, _ = arc_2d
    monkeypatch.setattr(stability, "reduced_min_eigenvalue", lambda lin: -1.0)
    with pytest.raises(SensitivityError, match="saddle"):
        sensitivities(sol, ["oil_volume"])
    monkeypatch.setattr(stability, "reduced_min_eigenvalue", lambda lin: 0.0)
    with pytest.raises(SensitivityError, match="fold"):
        sensitivities(sol, ["oil_volume"])


def test_wall_contacts_at_zero_force_are_refused(arc_2d):
    # a contact record with zero force: the wall is about to release
    import dataclasses
    sol, _ = arc_2d
    v = sol.scene.landmarks["triple"]
    fake = dataclasses.replace(sol, contacts=({"vertex": v, "constraint": "wall",
                                               "force": 0.0},))
    sc = sol.scene
    wall_verts = [i for i, cs in enumerate(sc.vertex_constraints)
                  if any(sc.constraints[c].one_sided for c in cs)]
    if v not in wall_verts:
        pytest.skip("the triple point carries no wall in this scene")
    with pytest.raises(SensitivityError, match="release|active"):
        sensitivities(fake, ["oil_volume"])


def test_fig6_local_slope_matches_exact():
    # the exact local slope d cos(theta_app)/d ratio of a fig6 point (sensitivities to the oil
    # volume, extrapolated over the levels) against the exact construction at the solved ratio
    # (measured 1e-7 relative at 64 edges; the estimate ~6e-7)
    from lisfem.lis.figures import local_slopes
    from lisfem.lis.reference import lis_2d_from_ratio
    kw = dict(KW, oil_volume=lis_2d_from_ratio(0.004, *(KW[k] for k in ORDER[:5])).oil_area)
    est = lisfem.solve_with_error(lisfem.lis_droplet("string", resolution=64, **kw))
    x = est.best("pressure_ratio")
    ls = local_slopes(est)
    h = 1e-4 * x
    c = [math.cos(lis_2d_from_ratio(x + k * h, *(KW[k2] for k2 in ORDER[:5])).theta_app)
         for k in (-2, -1, 1, 2)]
    exact = (c[0] - 8 * c[1] + 8 * c[2] - c[3]) / (12 * h)
    gap = abs(ls["local_slope_cos_theta_app"] - exact)
    assert gap <= 1e-5 * abs(exact)
    assert gap <= ls["local_slope_cos_theta_app_error"]


def _energy_difference(scene, names):
    """dE/dp at the scene's state by a central difference of ``Problem.values`` along the exact
    coefficient derivative (the energy is at most quadratic along it: exact up to round-off)."""
    from lisfem.assembly.problem import Problem
    from lisfem.model.parameters import apply_coefficients, coefficient_jacobian, coefficients

    jac = coefficient_jacobian(scene, names)
    c0 = {a: np.asarray(v, dtype=float) for a, v in coefficients(scene).items()}
    out = []
    for j in range(len(names)):
        t = 1e-3
        sm, sp_ = (apply_coefficients(scene, {a: c0[a] + s * t * jac[a][..., j] for a in c0})
                   for s in (-1, 1))
        out.append((Problem(sp_).values(scene.state)[0] - Problem(sm).values(scene.state)[0])
                   / (2 * t))
    return np.array(out)


def test_energy_parameter_derivative_from_the_assembly():
    """dE/dp at a fixed state from the assembly with the coefficients' derivatives
    (kkt_parameter_derivatives' d_energy, what sensitivities' energy row uses) against a central
    difference of the energy itself, for the products: gravity times a density (a sessile drop
    with gravity) and a prescribed pressure times the content (a bubble held at a pressure,
    whose pressure law the volume gradients' helper scene used to reject); measured to agree to
    6e-13 relative (the difference's round-off, ~1e-16 / step)."""
    from dataclasses import replace
    from lisfem.solver.parameter_derivatives import kkt_parameter_derivatives

    drop = lisfem.sessile_drop("string", theta_young=1.0, gravity=1.0, density=2.0)
    drop = replace(drop, parameters={**drop.parameters, "g": 1.0, "rho": 2.0},
                   laws={**drop.laws, "gravity": lambda p, xp: 1.0 * p["g"],
                         "density/drop": lambda p, xp: 1.0 * p["rho"]})
    bubble = lisfem.free_bubble("string")
    (body,) = bubble.bodies
    bubble = replace(bubble, bodies=(replace(body, pressure=0.7),),
                     parameters={**bubble.parameters, "P": 0.7},
                     laws={**bubble.laws, f"pressure/{body.name}": lambda p, xp: 1.0 * p["P"]})
    for scene, names in ((drop, ["g", "rho", "tension", "theta_young"]), (bubble, ["P", "tension"])):
        got = kkt_parameter_derivatives(scene, names).d_energy
        ref = _energy_difference(scene, names)
        assert np.all(np.abs(ref) > 1e-3), ref
        assert np.allclose(got, ref, rtol=2e-12, atol=0), (got, ref)
