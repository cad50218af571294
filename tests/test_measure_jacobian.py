"""The LIS measures' closed-form gradients (lisfem.lis.measure_jacobian) against the same function
differentiated by JAX (lisfem.lis.differentiable, method="autodiff"): every gradient, and the
sensitivities that chain them, on the 2D linear, the 2D arc and the axisymmetric droplet.

Both are exact; they differ by round-off only, amplified by the conditioning of the circle
through three points of the small oil ridge (r_ow_fit3, r_og_fit3): measured at most 8.2e-13 of
a gradient's largest entry and of a sensitivity row's largest value (the axisymmetric drop,
plain and under LISFEM_PERTURB=1e-13 with seeds 1-3; the others 2e-13), so the tolerance is
3e-12 (TOL), about 4x that."""

import numpy as np
import pytest

import lisfem
from lisfem.lis import differentiable
from lisfem.lis.differentiable import QUANTITIES, measure_gradients

d = np.radians
KW = dict(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15), theta_og_cb=d(15),
          droplet_volume=1.0, oil_volume=2e-3)
TOL = 3e-12
#: the 2D linear droplet in the default suite; the arc and axisymmetric ones (each compiles its
#: autodiff kernel, ~10 s) are slow here, and their sensitivities are compared below by default
SCENES = (("string", "linear"), pytest.param("string", "arc", marks=pytest.mark.slow),
          pytest.param("axisymmetric", "linear", marks=pytest.mark.slow))

_solutions = {}


def solution(model, element):
    if (model, element) not in _solutions:
        sol = lisfem.minimize(lisfem.lis_droplet(model, element=element, **KW))
        assert sol.success
        _solutions[(model, element)] = sol
    return _solutions[(model, element)]


def _rel(a, b):
    """The largest difference of two arrays relative to the largest entry of the first."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = np.abs(a).max()
    return float(np.abs(a - b).max() / scale) if scale > 0 else float(np.abs(b).max())


@pytest.mark.parametrize("model,element", SCENES)
def test_closed_form_gradients_equal_autodiff(model, element):
    sol = solution(model, element)
    va, sa, pa, ta = measure_gradients(sol, with_tensions=True, method="autodiff")
    vc, sc, pc, tc = measure_gradients(sol, with_tensions=True)
    assert va == vc                  # both report measure_lis's values
    for q in QUANTITIES:
        assert sc[q].shape == sa[q].shape
        assert _rel(sa[q], sc[q]) < TOL, q
        assert _rel(list(pa[q].values()), list(pc[q].values())) < TOL, q
        assert _rel(ta[q], tc[q]) < TOL, q
    # the gradients are not trivial: the angle depends on the state, a pressure radius on the
    # pressures and the tensions
    assert np.abs(sc["theta_app"]).max() > 0 and np.abs(sc["r_ow_lsq"]).max() > 0
    assert all(v != 0 for v in pc["r_ow_pressure"].values()) and tc["r_ow_pressure"][1] != 0


@pytest.mark.parametrize("model,element", [("string", "arc"), ("axisymmetric", "linear")])
def test_sensitivities_equal_the_autodiff_path(monkeypatch, model, element):
    """lisfem.sensitivities with the closed forms (the default) and with the JAX kernel."""
    sol = solution(model, element)
    wrt = ["oil_volume", "theta_ow_cb", "theta_o"]
    closed = lisfem.sensitivities(sol, wrt=wrt).asdict()
    plain = differentiable.measure_gradients
    monkeypatch.setattr(differentiable, "measure_gradients",
                        lambda *a, **k: plain(*a, **k, method="autodiff"))
    auto = lisfem.sensitivities(sol, wrt=wrt).asdict()
    assert closed.keys() == auto.keys() and len(closed) > 10
    for q, row in auto.items():
        scale = max(abs(v) for v in row.values())
        for p, v in row.items():
            assert abs(closed[q][p] - v) <= TOL * scale, (q, p, closed[q][p], v)


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match="method must be"):
        measure_gradients(solution("string", "linear"), method="finite")


@pytest.mark.slow
def test_arc_points_pullback_equals_jax_vjp_on_flat_and_bent_arcs():
    """The arc points' transposed Jacobian (PathJacobian.pullback) against JAX's vjp of the
    same points (differentiable._Path.points), with some arcs flat (turning 0 and 1e-9: the
    flat-arc branch) and the rest bent. The same formulas on the same inputs: measured 4.5e-16
    of the largest entry; the bound, 1e-14, leaves room for another CPU's or XLA's fused
    multiply-adds and is far below any error of a derivative."""
    import jax

    from lisfem.lis.measure_jacobian import PathJacobian
    from lisfem.mesh.curve_geometry import interface_path

    scene = lisfem.lis_droplet("string", element="arc", resolution=16, **KW)
    path = differentiable._Path(scene, interface_path(scene, "wg", scene.landmarks["triple"]))
    S = np.array(scene.state, dtype=float)
    rows = path.edge_rows
    assert len(rows) >= 4 and np.abs(S[rows, 0]).min() > 1e-3      # bent arcs
    S[rows[0], 0], S[rows[2], 0] = 0.0, -1e-9
    jac = PathJacobian(path, S, differentiable.PER_EDGE)
    G = np.random.default_rng(0).normal(size=(2,) + jac.points.shape)
    got = jac.pullback(G)
    _, vjp = jax.vjp(path.points, S)
    for i in range(2):
        want = np.asarray(vjp(G[i])[0])
        assert _rel(want, got[i]) < 1e-14
