"""Terms (lisfem.model.terms) and parameters as kernel inputs (lisfem.model.parameters).

Checked against independent numbers: closed forms of edge integrals on straight edges, the
exact pressure of a circle, the built-in tension and body on the same discrete problem (another
code path), the builder re-run at the new parameter values, and central finite differences of
the KKT residual."""

from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.runtime import kernels as _jax
from lisfem.model import integrals
from lisfem.assembly.problem import Problem, evaluate
from lisfem.solver.continuation import scene_path
from lisfem.solver.parameter_derivatives import kkt_parameter_derivatives
from lisfem.model.parameters import coefficient_jacobian
from lisfem.studies.line_sweep import continue_from
from lisfem.model.terms import EdgeIntegral

D = np.radians
LIS = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15),
           droplet_volume=1.0, oil_volume=2e-3)


def length_integrand(x, y, dx, dy):
    """``ds``: a unit line tension as an edge integral."""
    return (dx * dx + dy * dy) ** 0.5


def area_integrand(x, y, dx, dy):
    """``-y dx``: the enclosed area of a counter-clockwise curve."""
    return -y * dx


def graded_integrand(x, y, dx, dy):
    """A line tension ``1 + x/2`` varying along x (the docs' worked example)."""
    return (1.0 + 0.5 * x) * (dx * dx + dy * dy) ** 0.5


def _bubble(n=32, **kw):
    return lisfem.free_bubble(resolution=n, **kw)


def test_edge_integral_closed_form_and_numpy_agree():
    s = _bubble(12)
    s = replace(s, terms=(EdgeIntegral("graded", graded_integrand, order=2),))
    V, E = s.vertices, s.edges
    L = np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)
    xm = 0.5 * (V[E[:, 0], 0] + V[E[:, 1], 0])
    exact = float(np.sum(L * (1.0 + 0.5 * xm)))        # linear integrand: the midpoint rule
    assert s.terms[0].value(s) == pytest.approx(exact, rel=1e-14)
    e_np = integrals.energy(s)
    e_jax, _ = evaluate(s)
    assert e_np == pytest.approx(float(np.dot(s.tensions, L)) + exact, rel=1e-13)
    assert e_jax == pytest.approx(e_np, rel=1e-13)


def test_edge_integral_gradient_matches_finite_differences():
    s = replace(_bubble(8), terms=(EdgeIntegral("graded", graded_integrand, order=3),),
                tensions=0.0)
    prob = Problem(s)
    lin = prob.linearize(s.state, np.zeros(1), np.zeros(prob.m))
    X = prob.pack(s.state)
    h = 1e-6
    fd = np.array([(prob.values(prob.unpack(X + h * e))[0] - prob.values(prob.unpack(X - h * e))[0])
                   / (2 * h) for e in np.eye(len(X))])
    assert np.max(np.abs(fd - lin.grad)) < 1e-8 * np.max(np.abs(lin.grad))


def test_tension_as_edge_integral_solves_like_the_builtin_one():
    base = _bubble()
    mine = replace(base, tensions=0.0, terms=(EdgeIntegral("tension", length_integrand, order=1),))
    a, b = lisfem.minimize(base), lisfem.minimize(mine)
    assert a.success and b.success
    assert b.energy == pytest.approx(a.energy, rel=1e-11)
    assert b.pressures["bubble"] == pytest.approx(a.pressures["bubble"], rel=1e-9)
    # and the pressure is the circle's 1/R up to the discretisation error (~1e-3 at 32 edges)
    assert b.pressures["bubble"] == pytest.approx(1.0, rel=3e-3)


def test_constraint_term_reports_its_multiplier_as_a_pressure():
    base = _bubble()
    area = EdgeIntegral("area", area_integrand, role="constraint", target=np.pi, order=1)
    mine = replace(base, bodies=(), terms=(area,), laws={})
    a, b = lisfem.minimize(base), lisfem.minimize(mine)
    assert b.success, b.message
    assert b.volumes["area"] == pytest.approx(np.pi, rel=1e-11)
    assert b.pressures["area"] == pytest.approx(a.pressures["bubble"], rel=1e-9)
    assert b.energy == pytest.approx(a.energy, rel=1e-11)


def test_a_term_must_name_existing_interfaces_and_be_valid():
    with pytest.raises(ValueError, match="unknown interfaces"):
        replace(_bubble(8), terms=(EdgeIntegral("t", length_integrand, interfaces=("nope",)),))
    with pytest.raises(ValueError, match="finite target"):
        EdgeIntegral("t", area_integrand, role="constraint")
    with pytest.raises(ValueError, match="role"):
        EdgeIntegral("t", area_integrand, role="content")
    with pytest.raises(ValueError, match="share names"):
        replace(_bubble(8), terms=(EdgeIntegral("bubble", area_integrand, role="constraint",
                                                target=1.0),))
    with pytest.raises(ValueError, match="no tension named"):
        replace(_bubble(8), laws={"tension/nope": lambda p, xp: 1.0})


def test_terms_are_carried_through_refinement_and_continuation():
    s = replace(_bubble(8), terms=(EdgeIntegral("graded", graded_integrand, order=2),))
    fine = lisfem.mesh.refine(s, [16])
    assert fine.terms == s.terms and fine.n_edges == 16
    other = replace(s, terms=(replace(s.terms[0], modulus=3.0),))
    path = scene_path(s, other)
    assert path(0.25).terms[0].modulus == pytest.approx(1.5)
    moved = continue_from(fine, other)
    assert moved.terms[0].modulus == 3.0 and moved.n_edges == 16


# --- parameters --------------------------------------------------------------------------

@pytest.mark.parametrize("model", ["string", "axisymmetric"])
def test_with_parameters_gives_the_builders_coefficients(model):
    s = lisfem.lis_droplet(model, **LIS, resolution=8)
    new = dict(LIS, theta_o=D(50), theta_w=D(150), theta_g=D(160), theta_ow_cb=D(25),
               droplet_volume=1.3, oil_volume=5e-3)
    want = lisfem.lis_droplet(model, **new, resolution=8)
    got = s.with_parameters(**{k: new[k] for k in new})
    assert np.allclose(got.tensions, want.tensions, rtol=1e-14, atol=0)
    for p, q in zip(got.point_terms, want.point_terms):
        assert np.allclose(p.weights, q.weights, rtol=1e-14, atol=0)
    assert [b.target for b in got.bodies] == pytest.approx([b.target for b in want.bodies],
                                                           rel=1e-15)
    assert got.metadata["theta_ow_cb"] == new["theta_ow_cb"]
    assert np.array_equal(got.vertices, s.vertices)
    with pytest.raises(KeyError, match="unknown parameters"):
        s.with_parameters(theta_x=1.0)


def test_a_parameter_change_compiles_nothing():
    s = lisfem.lis_droplet(**LIS, resolution=8)
    first = lisfem.newton(s)
    assert first.success
    compiled, keys = _jax.stats.compiled, set(_jax.stats.keys)
    moved = first.scene.with_parameters(theta_ow_cb=D(20), oil_volume=2.5e-3)
    again = lisfem.newton(moved, pressures=dict(first.pressures))
    assert again.success
    assert again.volumes["oil"] == pytest.approx(2.5e-3, rel=1e-10)
    assert _jax.stats.compiled == compiled and set(_jax.stats.keys) == keys


def test_coefficient_jacobian_is_the_sine_law_derivative():
    s = lisfem.lis_droplet(**LIS, resolution=4)
    jac = coefficient_jacobian(s, ["theta_o", "theta_g"])
    o, g = LIS["theta_o"], LIS["theta_g"]
    # gamma_ow = sin(g)/sin(o): d/do = -sin(g) cos(o)/sin(o)^2, d/dg = cos(g)/sin(o)
    assert jac["tension/ow"] == pytest.approx([-np.sin(g) * np.cos(o) / np.sin(o) ** 2,
                                               np.cos(g) / np.sin(o)], rel=1e-14)
    assert jac["target/droplet"] == pytest.approx([0.0, 0.0], abs=0)


def _residual(scene, pressures):
    prob = Problem(scene)
    nu = np.array([pressures[b] for b in prob.body_names])
    lin = prob.linearize(scene.state, nu, np.zeros(prob.m))
    return np.r_[lin.grad - nu @ lin.volume_jac, lin.volumes - prob.targets]


def _check_fd(scene, pressures, names, h=1e-6):
    d = kkt_parameter_derivatives(scene, names, pressures=pressures)
    analytic = np.vstack([d.d_gradient, d.d_constraints])
    for j, name in enumerate(names):
        p = scene.parameters[name]
        fd = (_residual(scene.with_parameters(**{name: p + h}), pressures)
              - _residual(scene.with_parameters(**{name: p - h}), pressures)) / (2 * h)
        scale = max(np.max(np.abs(fd)), 1e-300)
        assert np.max(np.abs(fd - analytic[:, j])) < 1e-7 * scale, name
        assert np.max(np.abs(analytic[:, j])) > 0, name
    assert d.d_levelsets.shape[1] == len(names)


def test_kkt_parameter_derivatives_match_finite_differences_lis():
    sol = lisfem.minimize(lisfem.lis_droplet(**LIS, resolution=8))
    assert sol.success
    _check_fd(sol.scene, dict(sol.pressures), list(LIS))


def test_kkt_parameter_derivatives_with_gravity_and_terms():
    s = lisfem.sessile_drop(volume=1.0, theta_young=1.2, resolution=8)
    s = replace(s, gravity=0.7, bodies=(replace(s.bodies[0], density=1.3),),
                terms=(EdgeIntegral("graded", graded_integrand, modulus=0.2, order=2),),
                parameters=dict(s.parameters, g=0.7, rho=1.3, k=0.2),
                laws=dict(s.laws, gravity=lambda p, xp: 1.0 * p["g"],
                          **{"density/drop": lambda p, xp: 1.0 * p["rho"],
                             "modulus/graded": lambda p, xp: 1.0 * p["k"]}))
    sol = lisfem.minimize(s)
    assert sol.success
    _check_fd(sol.scene, dict(sol.pressures), ["g", "rho", "k", "theta_young", "volume"])


def test_physics_round_trip_and_mismatch():
    s = lisfem.lis_droplet(**LIS, resolution=8)
    same = s.with_physics(s.physics())
    assert np.array_equal(same.tensions, s.tensions) and same.parameters == s.parameters
    with pytest.raises(ValueError, match="interfaces differ"):
        _bubble(8).with_physics(s.physics())


def test_docs_worked_example():
    """The worked example of docs/architecture.md ("a new energy term") as written there."""
    import pathlib
    import re
    text = (pathlib.Path(__file__).resolve().parents[1] / "docs" / "architecture.md").read_text()
    block = re.search(r"### Worked example.*?```python\n(.*?)```", text, re.S).group(1)
    ns: dict = {}
    exec(compile(block, "architecture.md", "exec"), ns)
    flat = ns["graded_drop"](slope=0.0)
    ref = lisfem.minimize(lisfem.sessile_drop(theta_young=1.0, resolution=32))
    got = lisfem.minimize(flat)
    assert got.success and got.energy == pytest.approx(ref.energy, rel=1e-11)
    assert got.pressures["drop"] == pytest.approx(ref.pressures["drop"], rel=1e-9)
    graded = lisfem.minimize(ns["graded_drop"](slope=0.2))
    assert graded.success, graded.message
    assert graded.energy > ref.energy          # x >= 0: the tension only grows
    _check_fd(graded.scene, dict(graded.pressures), ["gamma0", "slope", "volume"])


def test_mesh_operations_carry_a_terms_vertices():
    """Term.carry gets the old -> new vertex map from the operations that renumber."""
    from dataclasses import dataclass

    @dataclass(frozen=True, eq=False)
    class Marked(EdgeIntegral):
        vertex: int = 0

        def carry(self, vertex_map):
            return replace(self, vertex=int(vertex_map[self.vertex]))

    s = replace(_bubble(16), landmarks=dict(mark=5),
                terms=(Marked("m", length_integrand, modulus=0.0, vertex=5),))
    for op in (lambda sc: lisfem.mesh.resample(sc, [8]),
               lambda sc: lisfem.mesh.delete_short(sc, 0.5),
               lambda sc: lisfem.mesh.refine(sc, [32])):
        out = op(s)
        assert out.n_vertices != s.n_vertices
        assert out.terms[0].vertex == out.landmarks["mark"]
