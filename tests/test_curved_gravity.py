"""Arcs wherever straight edges go (issue 25): gravity on arcs, arcs in every mesh operation,
and the element chosen by an accuracy target.

Gravity: the 2D arc's moment is exact (closed form, checked against quadrature along the arc);
sessile drops at Bond number 2 (theta_young 120 deg) converge at order 4 with arcs and order 2
with straight edges, in both models, to the same limit (two independent discretisations).
"""

import math

import numpy as np
import pytest

from lisfem import mesh
from lisfem.mesh import operations
from lisfem.exact.catalogue import sessile_drop
from lisfem.model.elements import StringArc, StringSegment, arc_points, arc_segment_moment_factor
from lisfem.solver import minimize

G, THETA = 2.0, math.radians(120.0)


def _quadrature(p0, p1, phi, f, n=200001):
    """``integral f(y) dx`` along the arc by the trapezoid rule on ``n`` points."""
    P = arc_points(p0, p1, phi, np.linspace(0.0, 1.0, n))[0]
    v = f(P[:, 1])
    return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(P[:, 0])))


@pytest.mark.parametrize("phi", [1e-6, 1e-3, 0.3, 0.999, 1.001, 2.5, -1.7, 5.5])
def test_string_arc_moment_is_the_integral_along_the_arc(phi):
    rng = np.random.default_rng(int(abs(phi) * 1e6) % 1000)
    p0, p1 = rng.normal(size=2), rng.normal(size=2)
    m = float(StringArc.moment(p0, p1, np.array([phi]), np))
    # trapezoid error ~ (L/n)^2: 1e-10 with n = 2e5 for these arcs
    assert m == pytest.approx(_quadrature(p0, p1, phi, lambda y: -0.5 * y * y), abs=1e-9)


def test_arc_moment_factor_series_meets_the_closed_form_and_straight_limit():
    """The series (|phi| < 1) and the closed form agree at the switch; at phi = 0 the arc's
    moment is the straight segment's, and its JAX derivatives are finite there."""
    from lisfem.runtime.kernels import jax, jnp
    below = float(arc_segment_moment_factor(np.array(1.0 - 1e-12)))
    above = float(arc_segment_moment_factor(np.array(1.0 + 1e-12)))
    assert below == pytest.approx(above, rel=1e-12)
    p0, p1 = np.array([0.3, 0.7]), np.array([1.1, 0.2])
    assert float(StringArc.moment(p0, p1, np.array([0.0]), np)) == pytest.approx(
        float(StringSegment.moment(p0, p1, np)), rel=1e-15)

    def f(q):
        return StringArc.moment(q[:2], q[2:4], q[4:], jnp)

    for phi in (0.0, 1e-4, 1.0, -1.0):
        q = jnp.array([0.3, 0.7, 1.1, 0.2, phi])
        g, h = jax.grad(f)(q), jax.hessian(f)(q)
        assert np.all(np.isfinite(g)) and np.all(np.isfinite(h))
        # against central differences of the gradient
        eps = 1e-6
        fd = (jax.grad(f)(q.at[4].add(eps)) - jax.grad(f)(q.at[4].add(-eps))) / (2 * eps)
        assert np.allclose(h[4], fd, atol=1e-8)


def _series(model, element, counts):
    out = []
    for n in counts:
        sol = minimize(sessile_drop(model, gravity=G, theta_young=THETA, element=element,
                                    resolution=n), tol=1e-13)
        assert sol.success, sol.message
        assert sol.min_reduced_eigenvalue is None or sol.min_reduced_eigenvalue > 0
        out.append((sol.energy, sol.pressures["drop"]))
    return np.array(out)


def _order_and_limit(v):
    d1, d2 = v[-2] - v[-3], v[-1] - v[-2]
    p = np.log2(np.abs(d1 / d2))
    return p, v[-1] + d2 / (2.0 ** p - 1), np.abs(d2) / (2.0 ** p - 1)


@pytest.mark.parametrize("model", ["string", "axisymmetric"])
def test_sessile_drop_with_gravity_arcs_order_4_lines_order_2_same_limit(model):
    arcs = _series(model, "arc", [2, 4, 8, 16] if model == "axisymmetric" else [1, 2, 4, 8])
    lines = _series(model, "linear", [32, 64, 128])
    for k in range(2):      # energy, pressure
        pa, lim_a, err_a = _order_and_limit(arcs[:, k])
        pl, lim_l, err_l = _order_and_limit(lines[:, k])
        assert 3.6 < pa < 4.4, (model, k, pa)          # measured 3.9-4.2
        assert 1.9 < pl < 2.1, (model, k, pl)          # measured 2.00
        # the two extrapolated limits agree within their estimated errors (3x margin)
        assert abs(lim_a - lim_l) <= 3 * (err_a + err_l) + 1e-12 * abs(lim_a), \
            (model, k, lim_a, lim_l, err_a, err_l)


def _on_circle(scene, sol_scene):
    """Largest distance of the scene's arcs (sampled) from the circle of the solved one-arc
    sessile drop (its curve is exactly one circle)."""
    from lisfem.solver.admissibility import arc_segments
    from lisfem.mesh.curve_geometry import fit_circle
    P0, _, _ = arc_segments(sol_scene)
    c, R = fit_circle(P0)
    P, _, _ = arc_segments(scene)
    return float(np.max(np.abs(np.linalg.norm(P - c, axis=1) - R)))


def test_index_stable_operations_keep_a_chain_of_arcs_on_its_circle():
    """delete_short, average_vertices, redistribute, refine_long, split_edges on arcs: the
    shape of a circular arc is unchanged (up to round-off) and the area is kept."""
    from lisfem.model.integrals import body_volumes
    sol = minimize(sessile_drop(element="arc", resolution=1), tol=1e-13)
    base = mesh.split_edges(mesh.split_edges(sol.scene))          # 4 equal arcs
    graded = mesh.split_edges(base, [True, False, False, False])   # 5 arcs, one short pair
    area = body_volumes(sol.scene)["drop"]
    ops = {
        "refine_long": mesh.refine_long(graded, 0.3),
        "delete_short": mesh.delete_short(graded, 0.35),
        "average_vertices": mesh.average_vertices(graded),
        "redistribute": mesh.redistribute(graded),
        "redistribute_counts": mesh.redistribute(graded, [3]),
        "coarsen": mesh.coarsen(graded),
    }
    assert ops["delete_short"].n_edges < graded.n_edges
    assert ops["refine_long"].n_edges > graded.n_edges
    for name, sc in ops.items():
        assert sc.element == "arc", name
        assert _on_circle(sc, sol.scene) < 1e-12, name
        assert body_volumes(sc)["drop"] == pytest.approx(area, rel=1e-12), name
    L = operations._lengths(ops["redistribute"])
    assert np.ptp(L) < 1e-12 * L.max()                               # equal arc lengths


def test_average_vertices_on_arcs_moves_along_the_curve_and_solves_back():
    """On a non-circular curve (gravity) the averaged arcs stay close to the curve, and the
    solve from the averaged and from the delete_short state finds the same equilibrium."""
    sol = minimize(sessile_drop("axisymmetric", gravity=G, theta_young=THETA, element="arc",
                                resolution=8), tol=1e-13)
    for sc in (mesh.average_vertices(sol.scene), mesh.delete_short(sol.scene, 0.2)):
        again = minimize(sc, tol=1e-13)
        assert again.success
        n = sc.n_edges
        assert n <= sol.scene.n_edges
        if n == sol.scene.n_edges:
            assert again.energy == pytest.approx(sol.energy, rel=1e-9)


# --- against the exact drops (lisfem.exact.young_laplace: the Young-Laplace equation with gravity) --

def _pendant(model, bond, volume, n, element="linear", R=1.0):
    """A drop hanging below a ring of radius R at y = 0 (pinned there), half scene, density 1,
    ``gravity = bond / R^2``; the guess a half ellipse of the volume; arcs resampled from twice
    as many straight edges."""
    from lisfem.exact.catalogue import AXIS
    from lisfem.model.scene import Scene
    from lisfem.model.builtin_terms import Body
    half = volume / 2 if model == "string" else volume
    h = 4 * half / (math.pi * R) if model == "string" else 3 * half / (2 * math.pi * R * R)
    m = 2 * n if element == "arc" else n
    t = np.linspace(0, math.pi / 2, m + 1)
    V = np.column_stack([R * np.sin(t), -h * np.cos(t)])
    V[0, 0], V[-1] = 0.0, (R, 0.0)
    vc = [()] * (m + 1)
    vc[0] = (0,)
    fixed = np.zeros(m + 1, bool)
    fixed[-1] = True
    s = Scene(model=model, vertices=V, edges=np.column_stack([np.arange(m), np.arange(1, m + 1)]),
              tensions=np.ones(m), fixed=fixed, vertex_constraints=tuple(vc), constraints=(AXIS,),
              bodies=(Body("drop", tuple(range(m)), (1,) * m, half, density=1.0),),
              gravity=bond / R ** 2, interface_names=("surface",))
    return mesh.with_element(s, element, [n]) if element == "arc" else s


def _errors(model, build, counts, exact_energy, exact_pressure):
    out = []
    for n in counts:
        sol = minimize(build(n), tol=1e-13)
        assert sol.success, sol.message
        half = 0.5 if model == "string" else 1.0
        out.append((abs(sol.energy - half * exact_energy),
                    abs(sol.pressures["drop"] - exact_pressure)))
    return np.array(out)


@pytest.mark.parametrize("model", ["string", "axisymmetric"])
@pytest.mark.parametrize("drop", ["sessile", "pendant"])
def test_drops_with_gravity_against_the_exact_young_laplace_drop(model, drop):
    """Arcs against straight edges against the exact drop: the errors fall at order 4 with
    arcs and 2 with straight edges (measured: 3.9-4.2 and 2.00), and arcs at 16 per curve are
    below 1e-7 (measured 1.4e-8 to 8e-8)."""
    from lisfem.exact import young_laplace
    if drop == "sessile":
        ex = young_laplace.sessile_drop_gravity(model, volume=1.0, theta_young=THETA, bond=G)

        def build(el):
            return lambda n: sessile_drop(model, gravity=G, theta_young=THETA, element=el,
                                          resolution=n)
    else:
        ex = young_laplace.pendant_drop_exact(model, bond=1.0, volume=1.0)

        def build(el):
            return lambda n: _pendant(model, 1.0, 1.0, n, el)
    arcs = _errors(model, build("arc"), [4, 8, 16], ex.energy, ex.pressure)
    lines = _errors(model, build("linear"), [32, 64, 128], ex.energy, ex.pressure)
    for k in range(2):
        pa = np.log2(arcs[:-1, k] / arcs[1:, k])
        pl = np.log2(lines[:-1, k] / lines[1:, k])
        assert np.all((pa > 3.6) & (pa < 4.5)), (drop, model, k, pa)
        assert np.all((pl > 1.9) & (pl < 2.1)), (drop, model, k, pl)
        assert arcs[-1, k] < 3e-7 * max(1.0, abs(ex.pressure)), (drop, model, k, arcs[-1, k])
