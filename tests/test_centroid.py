"""Centroid constraints (lisfem.model.centroid): the multiplier is a force, f = dE*/d target.

Checked against independent numbers: exact answers of free bubbles (translation invariance:
force 0; gravity on a body whose centroid is held: force = weight g rho V exactly, and the
pressure moves by exactly g rho c), central differences of the converged energy in the target
(error bars from two steps in the h^2 regime of a convergence study), the unconstrained drop
(force 0 at its own centroid), and the parameter derivative of the force (d weight / d g = rho V).
"""

from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.model.builtin_terms import Body, LevelSet
from lisfem.model.centroid import Centroid, CentroidDistance

G, RHO = 0.7, 1.3
# The solver's KKT tolerance is 1e-10 (SolverOptions.tol); a multiplier is determined to about
# that, and the measured errors of the exact cases below are 1e-15 .. 1e-13 (relative).
EXACT = 1e-10


def _pinned_bubble(cx, cy, g=0.0, n=48):
    """A free 2D bubble with both centroid coordinates held and vertex 0 on the line y = cy
    (the circle's rotation, the one motion the centroids leave free; the line goes through the
    exact circle's rightmost point, so its force is zero)."""
    b = lisfem.free_bubble(resolution=n)
    line = LevelSet("pin", lambda x, y: y - cy)
    verts = np.array(b.vertices)
    verts[:, 0] += cx
    verts[:, 1] += cy
    vc = ((0,),) + tuple(b.vertex_constraints[1:])
    return replace(b, vertices=verts, constraints=(line,), vertex_constraints=vc,
                   gravity=g, bodies=(replace(b.bodies[0], density=RHO),),
                   terms=(Centroid("cx", "bubble", "x", cx), Centroid("cy", "bubble", "y", cy)))


@pytest.mark.parametrize("cx, cy", [(0.3, -0.2), (-0.4, 0.5)])
def test_free_bubble_forces_are_zero_and_the_weight(cx, cy):
    free = lisfem.newton(_pinned_bubble(cx, cy))
    heavy = lisfem.newton(_pinned_bubble(cx, cy, g=G))
    assert free.success and heavy.success, (free.message, heavy.message)
    A = np.pi
    weight = G * RHO * A
    # translation invariance: no force along x, nor along y without gravity
    assert abs(free.pressures["cx"]) <= EXACT and abs(free.pressures["cy"]) <= EXACT
    assert abs(heavy.pressures["cx"]) <= EXACT
    # with gravity the energy is E0 + g rho A cy on the constraint set: f = weight, and the
    # pressure dE*/dV (centroid held) moves by g rho cy
    assert heavy.pressures["cy"] == pytest.approx(weight, rel=EXACT)
    assert heavy.pressures["bubble"] - free.pressures["bubble"] == pytest.approx(
        G * RHO * cy, abs=EXACT)
    assert heavy.energy - free.energy == pytest.approx(weight * cy, abs=EXACT)
    # the reported values are the centroids (on the volume constraint)
    assert heavy.volumes["cx"] == pytest.approx(cx, abs=EXACT)
    assert heavy.volumes["cy"] == pytest.approx(cy, abs=EXACT)
    assert abs(heavy.pressures["pin"] if "pin" in heavy.pressures else 0.0) <= EXACT


def _axi_bubble(cz, g, element="linear"):
    b = lisfem.free_bubble("axisymmetric", volume=1.0, resolution=32 if element == "linear"
                           else 4, element=element)
    verts = np.array(b.vertices)
    verts[:, 1] += cz
    return replace(b, vertices=verts, gravity=g, bodies=(replace(b.bodies[0], density=RHO),),
                   terms=(Centroid("cz", "bubble", "z", cz),))


@pytest.mark.parametrize("cz, element", [(0.0, "linear"), (0.7, "linear"), (0.7, "arc")])
def test_axisymmetric_bubble_force_is_the_weight(cz, element):
    free = lisfem.newton(_axi_bubble(cz, 0.0, element))
    heavy = lisfem.newton(_axi_bubble(cz, G, element))
    assert free.success and heavy.success, (free.message, heavy.message)
    assert abs(free.pressures["cz"]) <= EXACT
    assert heavy.pressures["cz"] == pytest.approx(G * RHO * 1.0, rel=EXACT)
    assert heavy.pressures["bubble"] - free.pressures["bubble"] == pytest.approx(
        G * RHO * cz, abs=EXACT)
    assert heavy.volumes["cz"] == pytest.approx(cz, abs=EXACT)
    if element == "arc":      # circular arcs hold the sphere exactly: P = 2 / R + g rho c
        R = (3 / (4 * np.pi)) ** (1 / 3)
        assert heavy.pressures["bubble"] == pytest.approx(2 / R + G * RHO * cz, rel=EXACT)


def _drop(model):
    s = lisfem.sessile_drop(model, volume=1.0, theta_young=1.2, resolution=32, gravity=1.0,
                            density=1.0)
    base = lisfem.minimize(s)
    assert base.success, base.message
    return base


def _solve(scene, axis, c):
    sol = lisfem.newton(replace(scene, terms=(Centroid("c", scene.bodies[0].name, axis, c),)))
    assert sol.success, sol.message
    return sol


def _central(scene, axis, c, h):
    return (_solve(scene, axis, c + h).energy - _solve(scene, axis, c - h).energy) / (2 * h)


@pytest.mark.parametrize("model, axis, factors", [
    ("string", "y", (0.9, 1.15)),
    pytest.param("axisymmetric", "z", (0.9, 1.15), marks=pytest.mark.slow)])
def test_force_is_the_derivative_of_the_energy(model, axis, factors):
    """A sessile drop under gravity with its centroid height held: the multiplier equals the
    central difference of the converged energy (same mesh) in the target.

    Convergence study (resolution 32, steps 0.04, 0.02, 0.01, 0.005 x h0): D(h) - f falls by 4.0
    per halving (the h^2 regime) from 5e-3 to 8e-5 (string) and 2e-2 to 3e-4 (axisymmetric).
    The test uses h = 0.01 h0 with the error bar |D(h) - D(2h)| / 3 (measured: the bar is
    2e-4 .. 6.3e-4 of |f|, the error 1.00 bar, Richardson's error 8e-5 .. 5.3e-4 bar)."""
    base = _drop(model)
    scene = base.scene
    h0 = Centroid("c", scene.bodies[0].name, axis, 0.0).value(scene)
    # at the unconstrained drop's own centroid the constraint does no work
    at_h0 = _solve(scene, axis, h0)
    assert abs(at_h0.pressures["c"]) <= EXACT
    assert at_h0.energy == pytest.approx(base.energy, abs=EXACT)
    for k in factors:
        c = k * h0
        f = _solve(scene, axis, c).pressures["c"]
        h = 0.01 * h0
        d1, d2 = _central(scene, axis, c, h), _central(scene, axis, c, 2 * h)
        bar = abs(d1 - d2) / 3
        assert bar <= 1e-3 * abs(f)          # the step is in the h^2 regime, the bar is small
        assert abs(d1 - f) <= 1.5 * bar
        # Richardson's extrapolation removes the h^2 term: far closer still
        assert abs((4 * d1 - d2) / 3 - f) <= 2e-3 * bar      # measured: <= 5.3e-4 bar


def test_force_sensitivity_is_the_weights_derivative():
    """For the axisymmetric bubble f = g rho V and P = P0 + g rho c exactly, so by
    lisfem.sensitivities through the laws gravity = g and target/cz = h: d f / d g = rho V,
    d f / d h = 0, d P / d h = g rho, d P / d g = rho c."""
    cz = 0.4
    s = _axi_bubble(cz, G)
    s = replace(s, parameters=dict(s.parameters, g=G, h=cz),
                laws=dict(s.laws, gravity=lambda p, xp: 1.0 * p["g"],
                          **{"target/cz": lambda p, xp: 1.0 * p["h"]}))
    sol = lisfem.newton(s)
    assert sol.success, sol.message
    sens = lisfem.sensitivities(sol, ["g", "h"])
    assert sens["pressure_cz"]["g"] == pytest.approx(RHO * 1.0, rel=EXACT)
    assert abs(sens["pressure_cz"]["h"]) <= EXACT
    assert sens["pressure_bubble"]["h"] == pytest.approx(G * RHO, rel=EXACT)
    assert sens["pressure_bubble"]["g"] == pytest.approx(RHO * cz, rel=EXACT)


def test_bad_centroid_terms_are_named():
    b = lisfem.free_bubble(resolution=16)
    with pytest.raises(ValueError, match="axis"):
        Centroid("c", "bubble", "w", 0.0)
    with pytest.raises(ValueError, match="not finite"):
        Centroid("c", "bubble", "x", float("nan"))
    with pytest.raises(ValueError, match="unknown body 'nope'"):
        replace(b, terms=(Centroid("c", "nope", "x", 0.0),))
    with pytest.raises(ValueError, match="axis 'z'"):
        replace(b, terms=(Centroid("c", "bubble", "z", 0.0),))
    with pytest.raises(ValueError, match="two distinct bodies"):
        CentroidDistance("d", ("bubble", "bubble"), "x", 1.0)


def _two_bubbles(d, g=G, n=24):
    """Bubble b (area 2, density 0.5) at distance d above bubble a (area pi, density RHO):
    both x centroids, a's height and the distance b - a held; one vertex of each on a
    horizontal line through its centroid (their rotations)."""
    one = lisfem.free_bubble(resolution=n)
    V = np.array(one.vertices)
    m = len(V)
    verts = np.r_[V, np.sqrt(2 / np.pi) * V + [0.2, d]]
    return lisfem.Scene(
        model="string", interface_names=("surface",), vertices=verts,
        edges=np.r_[one.edges, one.edges + m], tensions=np.ones(2 * m),
        fixed=np.zeros(2 * m, bool),
        constraints=(LevelSet("pa", lambda x, y: y), LevelSet("pb", lambda x, y: y - d)),
        vertex_constraints=((0,),) + ((),) * (m - 1) + ((1,),) + ((),) * (m - 1),
        bodies=(Body("a", tuple(range(m)), (1,) * m, np.pi, density=RHO),
                Body("b", tuple(range(m, 2 * m)), (1,) * m, 2.0, density=0.5)),
        gravity=g, parameters=dict(g=g), laws=dict(gravity=lambda p, xp: 1.0 * p["g"]),
        terms=(CentroidDistance("d", ("b", "a"), "y", d), Centroid("ca", "a", "y", 0.0),
               Centroid("cax", "a", "x", 0.0), Centroid("cbx", "b", "x", 0.2)))


@pytest.mark.parametrize("d", [3.0, 4.5])
def test_distance_force_is_the_upper_bodys_weight(d):
    """Held at distance d above a, b's weight is the distance force; a's height holds both
    weights; d f / d g = density_b V_b (sensitivities through the law gravity = g)."""
    sol = lisfem.newton(_two_bubbles(d))
    assert sol.success, sol.message
    w_a, w_b = G * RHO * np.pi, G * 0.5 * 2.0
    assert sol.pressures["d"] == pytest.approx(w_b, rel=EXACT)
    assert sol.pressures["ca"] == pytest.approx(w_a + w_b, rel=EXACT)
    assert abs(sol.pressures["cax"]) <= EXACT and abs(sol.pressures["cbx"]) <= EXACT
    assert sol.volumes["d"] == pytest.approx(d, abs=EXACT)
    sens = lisfem.sensitivities(sol, ["g"])
    assert sens["pressure_d"]["g"] == pytest.approx(0.5 * 2.0, rel=EXACT)


@pytest.mark.slow
def test_distance_force_is_the_derivative_of_the_energy_lis():
    """The LIS droplet (2D): the vertical distance from the oil ridge's centroid to the drop's,
    held. At its own value the force is 0; at 0.97 and 1.03 of it the multiplier equals the
    central difference of the converged energy (same mesh). Convergence study (steps 0.02 ..
    0.0025 d0): D(h) - f falls by 4.0 per halving, from 5e-4 to 7e-6 (0.97) and 7e-4 to 1.2e-5
    (1.03); the test takes h = 0.005 d0 with the bar |D(h) - D(2h)| / 3."""
    from lisfem.lis import body_names
    D = np.radians
    base = lisfem.minimize(lisfem.lis_droplet(
        theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15),
        droplet_volume=1.0, oil_volume=2e-3, resolution=8))
    assert base.success, base.message
    scene = base.scene
    pair = body_names(scene)

    def solve(c):
        sol = lisfem.newton(replace(scene, terms=(CentroidDistance("d", pair, "y", c),)))
        assert sol.success, sol.message
        return sol

    d0 = CentroidDistance("d", pair, "y", 0.0).value(scene)
    at = solve(d0)
    assert abs(at.pressures["d"]) <= EXACT
    assert at.energy == pytest.approx(base.energy, abs=EXACT)
    for k in (0.97, 1.03):
        c, h = k * d0, 0.005 * d0
        f = solve(c).pressures["d"]
        d1 = (solve(c + h).energy - solve(c - h).energy) / (2 * h)
        d2 = (solve(c + 2 * h).energy - solve(c - 2 * h).energy) / (4 * h)
        bar = abs(d1 - d2) / 3
        assert bar <= 1e-3 * abs(f)
        assert abs(d1 - f) <= 1.5 * bar
