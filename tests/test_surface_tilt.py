"""A surface sessile drop on a tilted plate with its centroid along the slope held
(lisfem.exact.tilted_drop; the surface model's centroid rows, lisfem.model.surface_centroid).

Checked against exact identities of the KKT system, on a converged coarse level (96 facets,
Young's angle 90 deg, G = 1, density 1, volume 1): the multiplier is the weight along the
slope, G V sin(alpha); the held drop is the level-plate drop under G cos(alpha) (same energy
and pressure up to the slope's exact shifts, same contact angles); the central difference of
the converged energy in the held centroid is the multiplier (E* is linear in it).
"""

from dataclasses import replace

import numpy as np
import pytest

import lisfem
from helpers import check_lagrangian_derivatives
from lisfem.exact.tilted_drop import contact_angles, tilted_drop
from lisfem.model.surface_centroid import SurfaceCentroid, SurfacePotential, moment

EPS = np.finfo(float).eps
# Newton to a KKT residual of 1e-12 (measured 1.9e-14 .. 2.3e-14 at the end in one run,
# up to 3.5e-12 relative in the pressure shift in one CI run here): the identities hold to the
# residual reached; the tests allow 5 times that in the forces, 300 eps = 6.7e-14 at least.
ROUNDOFF = 300 * EPS
TOL = 1e-12
G = 1.0


@pytest.fixture(scope="module")
def level_drop():
    base = lisfem.minimize(lisfem.sessile_drop("surface", volume=1.0,
                                               theta_young=np.radians(90.0), resolution=1))
    assert base.success, base.message
    return base.scene


@pytest.mark.slow
@pytest.mark.parametrize("alpha_deg", [20.0, 40.0])
def test_held_centroid_force_is_the_weight_along_the_slope(level_drop, alpha_deg):
    alpha = np.radians(alpha_deg)
    scene = tilted_drop(level_drop, alpha=alpha, gravity=G)
    name = scene.bodies[0].name
    c = scene.terms[0].target
    sol = lisfem.newton(scene, tol=TOL)
    level = lisfem.newton(replace(scene, terms=()), tol=TOL)     # gravity G cos(alpha), level
    assert sol.success and level.success, (sol.message, level.message)
    V = sol.volumes[name]
    weight = G * V * np.sin(alpha)
    # the multipliers are least-squares fits to the gradient at the state where Newton stopped
    # (relative KKT residual below TOL, anywhere below it): each is exact up to that residual
    # times the size of the forces (the pressures), not up to round-off; the identities are
    # checked to 5 times that bound (or 300 eps, whichever is larger)
    res = max(sol.residual, level.residual)
    force = 5.0 * res * max(abs(sol.pressures[name]), abs(level.pressures[name]), 1.0)

    def close(got, want):
        return abs(got - want) <= max(ROUNDOFF * abs(want), force)

    assert close(sol.pressures["centroid_x"], weight)
    # the reaction cancels the slope: the level drop's energy and pressure, shifted exactly
    # (the energies are stationary values: their error is second order in the residual)
    assert sol.energy - level.energy == pytest.approx(weight * c, rel=ROUNDOFF)
    assert close(sol.pressures[name] - level.pressures[name], G * np.sin(alpha) * c)
    # uphill and downhill contact angles equal each other and the level drop's (radians;
    # measured differences 1.6e-15 .. 6.2e-14; the angles themselves are 86.07 and 86.14 deg
    # for Young's 90 deg: a flat facet's angle is first order in the mesh size)
    # (measured up to 1.05e-12 between the tilted and the level drop in one CI run here: two
    # Newton runs stop at different residuals below TOL, and the vertices carry that error
    # divided by the small reduced eigenvalues; 5e-12 allows about 5 times the worst seen)
    up, lv = contact_angles(sol.scene), contact_angles(level.scene)
    assert abs(up["uphill"] - up["downhill"]) <= 5e-12
    assert abs(up["mean"] - lv["mean"]) <= 5e-12 and abs(up["uphill"] - lv["uphill"]) <= 5e-12
    # the force is the derivative of the converged energy in the held centroid (E* is linear
    # in it: the difference is exact up to the energies' round-off, |E| eps / h)
    h = 0.01
    e = [lisfem.newton(replace(scene, terms=(replace(scene.terms[0], target=c + k * h),
                                             scene.terms[1])), tol=TOL).energy for k in (-1, 1)]
    assert abs((e[1] - e[0]) / (2 * h) - sol.pressures["centroid_x"]) <= \
        1.5 * abs(e[0]) * EPS / h + force


def test_moment_integrands_are_exact():
    """The facet moments of the unit cube [0,1]^3 with its bottom face open (the plane z = 0
    adds nothing): V = 1, integral x dV = integral y dV = integral z dV = 1/2."""
    from lisfem.mesh.start_shapes import open_cube
    cube = open_cube(1.0, angle_deg=None, target=1.0)
    b = cube.bodies[0].name
    V = np.asarray(cube.vertices)
    for axis, want in (("x", 0.5), ("y", 0.5), ("z", 0.5)):
        c = SurfaceCentroid("c", b, axis, 0.0)
        # the cube's own corner may sit elsewhere: compare with its vertices' box
        lo, hi = V[:, "xyz".index(axis)].min(), V[:, "xyz".index(axis)].max()
        assert c.value(cube) == pytest.approx(lo + want * (hi - lo), rel=ROUNDOFF)
    p = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 2.0], [0.0, 1.0, 3.0]])
    # one facet: integral x z n_z dA with n_z dA = 1/2, x z linear-times-linear
    assert moment(p[0], p[1], p[2], 0) == pytest.approx(0.5 * (1 / 12) * (2 + 1 * 6), rel=ROUNDOFF)


def test_bad_surface_terms_are_named():
    level_drop = lisfem.sessile_drop("surface", volume=1.0, resolution=0)
    with pytest.raises(ValueError, match="axis must be one of"):
        SurfaceCentroid("c", "1", "w", 0.0)
    with pytest.raises(ValueError, match="not finite"):
        SurfacePotential("p", "1", "x", float("nan"))
    with pytest.raises(ValueError, match="unknown body 'nope'"):
        replace(level_drop, terms=(SurfaceCentroid("c", "nope", "x", 0.0),))
    with pytest.raises(ValueError, match="used twice"):
        replace(level_drop, terms=(SurfaceCentroid("c", level_drop.bodies[0].name, "x", 0.0),
                                   SurfacePotential("c", level_drop.bodies[0].name, "x", 1.0)))
    with pytest.raises(ValueError, match="alpha"):
        tilted_drop(level_drop, alpha=2.0, gravity=1.0)


@pytest.mark.slow
def test_centroid_row_derivatives_match_differences():
    """The assembled gradient and Hessian of the Lagrangian with a centroid row and a potential
    (exact JAX derivatives) against central differences of the assembled values (the 24-facet
    start, no solve): the differences' h^2 error falls by 4 per halving of the step and the
    derivatives sit inside it (measured: error/bar 1.0005 for the gradient, 1.0002 for the
    Hessian; bar / |derivative| 7.9e-6 and 3.4e-5)."""
    from lisfem.assembly.surface_problem import SurfaceProblem
    s = lisfem.sessile_drop("surface", volume=1.0, resolution=0)
    b = s.bodies[0].name
    s = replace(s, terms=(SurfaceCentroid("cx", b, "x", 0.3), SurfaceCentroid("cz", b, "z", 0.4),
                          SurfacePotential("slope", b, "y", 0.7)))
    prob = SurfaceProblem(s)
    x0 = np.asarray(s.vertices, dtype=float)
    X0 = prob.pack(x0)
    nu = np.array([1.3, -0.8, 2.1])          # the volume row's and the two centroid rows'
    assert len(prob.targets) == 3 and prob.body_names[1:] == ("cx", "cz")
    rng = np.random.default_rng(3)
    d = rng.standard_normal(len(X0))

    check_lagrangian_derivatives(prob, x0, nu, d)


@pytest.mark.slow
def test_pinned_contact_line_tilts_the_angles(level_drop):
    """The drop settled on the level plate under G = 1, its contact line pinned on the circle of
    its mean contact radius (pinned_tilted_drop), then tilted: on the 96-facet mesh the angles
    are equal on the level plate (to round-off: the vertices carry the residual) and at
    20 deg the downhill one is the larger (measured 92.30 against 77.74 deg; 94.30 and 79.31
    at 6,144 facets, docs/forces.md); the pinned vertices stay on the circle."""
    from lisfem.exact.tilted_drop import pinned_tilted_drop
    settled = lisfem.newton(tilted_drop(level_drop, alpha=0.0, gravity=G), tol=TOL)
    assert settled.success, settled.message
    angles = {}
    for a in (0.0, 20.0):
        scene = pinned_tilted_drop(settled.scene, alpha=np.radians(a), gravity=G)
        assert not scene.terms[0].name.startswith("centroid")
        sol = lisfem.newton(scene, tol=TOL)
        assert sol.success, sol.message
        angles[a] = contact_angles(sol.scene)
        on = scene.fixed & ~np.asarray(level_drop.fixed, bool)
        moved = np.abs(np.asarray(sol.scene.vertices)[on] - np.asarray(scene.vertices)[on]).max()
        assert moved <= 5e-13      # (0; under --perturb=1e-13 measured 1.1e-13: the start)
        r = np.hypot(*(np.asarray(scene.vertices)[on, :2]
                       - np.asarray(scene.vertices)[on, :2].mean(axis=0)).T)
        assert np.ptp(r) <= 1e-12 and r[0] == pytest.approx(scene.metadata["pinned_radius"])
    # (measured 2.4e-14 .. 8.9e-14 rad in three runs, plain and perturbed; 5e-13 allows ~5x)
    assert abs(angles[0.0]["uphill"] - angles[0.0]["downhill"]) <= 5e-13
    up, down = np.degrees(angles[20.0]["uphill"]), np.degrees(angles[20.0]["downhill"])
    assert 77.0 < up < 78.5 and 91.5 < down < 93.0
    with pytest.raises(ValueError, match="no edge lies on constraint 3"):
        pinned_tilted_drop(settled.scene, alpha=0.1, gravity=G, constraint=3)
