"""lisfem.exact.triple_line_angle: the angle of an interface at a triple line from the discrete
force balance (the Neumann triangle) at each triple vertex.

Fast: the interfaces' forces add up to JAX's exact gradient of the Lagrangian (tensions,
pressures, gravity, a potential and a held centroid) at every triple vertex; on exact spherical
caps the angle and the tension converge at order 2 to the cap's; refusals; the wiring into
measure_lis_surface. Slow: the symmetric 3D LIS droplet's four levels against the axisymmetric
droplet's theta_app (docs/surface-model.md "The apparent angle at the triple line").
"""

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

import lisfem
from lisfem.exact.triple_line_angle import (triple_line_angles, triple_line_forces,
                                            triple_line_vertices)
from lisfem.lis.measure_surface import fit_sphere, measure_lis_surface
from lisfem.model.surface_centroid import SurfaceCentroid, SurfacePotential

D = math.radians
FIG3 = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15),
            droplet_volume=1.0, oil_volume=0.02)


def build(**kw):
    return lisfem.lis_droplet("surface", **{**FIG3, **kw})


def test_triple_line_is_one_ordered_loop():
    s = build(n_azimuth=8)
    verts, nbrs = triple_line_vertices(s)
    assert sorted(verts.tolist()) == sorted(s.metadata["rings"]["triple"])
    for k, v in enumerate(verts):                   # consecutive along the loop
        assert verts[(k + 1) % len(verts)] in nbrs[k] and verts[k - 1] in nbrs[k]


def test_forces_add_up_to_the_exact_gradient_of_the_lagrangian():
    """sum_i F_i L_v is dL/dx_v (JAX) at each triple vertex, with gravity, a potential and a
    held centroid in L: the hat-function shares of every pressure field are exact."""
    import lisfem.runtime.kernels  # noqa: F401  (float64 in JAX)
    import jax
    import jax.numpy as jnp

    from lisfem.model import facets
    from lisfem.model.surface_centroid import moment
    s0 = build(n_azimuth=8)
    s = replace(s0, gravity=0.7,
                bodies=(replace(s0.bodies[0], density=1.3), replace(s0.bodies[1], density=0.4)),
                terms=(SurfacePotential("slope", "droplet", "x", 0.3),
                       SurfaceCentroid("hold", "oil", "y", 0.0)))
    pres = {"droplet": 2.4, "oil": -3.1, "hold": 0.8}
    fv = np.asarray(s.facet_vertices)
    gam = jnp.asarray(np.broadcast_to(np.asarray(s.facet_tension, float), (s.n_facets,)))
    sg = np.zeros((2, s.n_facets))
    for i, b in enumerate(s.bodies):
        sg[i, list(b.facets)] = b.signs
    sg = jnp.asarray(sg)
    P = jnp.array([pres["droplet"], pres["oil"]])
    rho = jnp.array([b.density for b in s.bodies])

    def lagrangian(x):
        p0, p1, p2 = x[fv[:, 0]], x[fv[:, 1]], x[fv[:, 2]]
        V = sg @ facets.content(p0, p1, p2, jnp)
        M = [sg @ moment(p0, p1, p2, k, jnp) for k in range(3)]
        return (gam @ facets.area(p0, p1, p2, jnp) - P @ V + s.gravity * rho @ M[2]
                + 0.3 * M[0][0] - pres["hold"] * M[1][1] / V[1])

    g = np.asarray(jax.grad(lagrangian)(jnp.asarray(s.vertices, float)))
    r = triple_line_forces(SimpleNamespace(scene=s, pressures=pres))
    total = sum(r["forces"].values()) * r["weights"][:, None]
    assert set(r["forces"]) == {"wg", "ow", "og"}
    assert np.abs(total - g[r["vertices"]]).max() < 1e-12 * np.abs(g[r["vertices"]]).max()


def _cap_angle(n, m):
    """The force-balance angle and tension of wg on the builder's start with the cap's vertices
    projected onto the sphere fitted to them (exact on it; m | 64 puts them on it already)."""
    s = build(n_azimuth=n, wg_edges=m)
    wg = np.unique(np.asarray(s.facet_vertices)[np.asarray(s.facet_interface) == 0])
    c, R = fit_sphere(s.vertices[wg])
    V = np.array(s.vertices, float)
    d = V[wg] - c
    V[wg] = c + R * d / np.linalg.norm(d, axis=1)[:, None]
    s = replace(s, vertices=V)
    r = triple_line_angles(SimpleNamespace(scene=s, pressures={"droplet": 2.0 / R, "oil": 0.0}))
    exact = math.acos((V[r["vertices"][0], 2] - c[2]) / R)
    return r, exact


def test_exact_caps_converge_at_order_two():
    """On exact caps (16 x 8 rings, then 32 x 16, 64 x 32, 128 x 64) the angle's error falls
    by 3.07, 3.61, 3.82 (errors 2.1e-3, 6.9e-4, 1.9e-4, 5.0e-5 rad: order 2 with an h^3 term)
    and the wg tension's (1 expected) by 3.85, 3.96, 3.99; the angle is the same at every
    triple vertex (the mesh's rotations)."""
    errs, terr = [], []
    for n, m in ((16, 8), (32, 16), (64, 32), (128, 64)):
        r, exact = _cap_angle(n, m)
        errs.append(r["mean"] - exact)
        terr.append(np.linalg.norm(r["forces"]["wg"], axis=1).mean() - 1.0)
        assert r["spread"] < 1e-12 and abs(r["weighted_mean"] - r["mean"]) < 1e-12
    ratios = [errs[k] / errs[k + 1] for k in range(3)]
    tr = [terr[k] / terr[k + 1] for k in range(3)]
    assert 2.9 < ratios[0] < ratios[1] < ratios[2] < 4.1, (errs, ratios)
    assert all(3.7 < q < 4.1 for q in tr), (terr, tr)


def test_bad_input_is_refused():
    s = build(n_azimuth=6)
    with pytest.raises(ValueError, match="no pressure for body 'oil'"):
        triple_line_angles(SimpleNamespace(scene=s, pressures={"droplet": 1.0}))
    with pytest.raises(ValueError, match="no interface 'wall'"):
        triple_line_angles(SimpleNamespace(scene=s, pressures={"droplet": 1.0, "oil": 1.0}),
                           interface="wall")
    with pytest.raises(ValueError, match="not inner triple-line vertices"):
        triple_line_forces(SimpleNamespace(scene=s, pressures={"droplet": 1.0, "oil": 1.0}),
                           vertices=[s.landmarks["apex"]])
    with pytest.raises(ValueError, match="normal must be"):
        triple_line_angles(SimpleNamespace(scene=s, pressures={"droplet": 1.0, "oil": 1.0}),
                           normal=(0.0, 0.0, 0.0))
    bubble = lisfem.free_bubble("surface")
    with pytest.raises(ValueError, match="no triple line"):
        triple_line_vertices(bubble)


def test_measure_lis_surface_reports_the_force_angle_beside_the_sphere_fit():
    s = build(n_azimuth=12, wg_edges=3)
    pres = {"droplet": 2.5, "oil": -3.2}
    assert measure_lis_surface(s).theta_app_force is None
    assert "theta_app_force" not in measure_lis_surface(s).scalars()
    m = measure_lis_surface(s, pressures=pres)
    r = triple_line_angles(SimpleNamespace(scene=s, pressures=pres))
    assert m.theta_app_force.mean == pytest.approx(r["mean"], abs=1e-14)
    assert len(m.theta_app_force.values) == 12 and np.all(np.diff(m.theta_app_force.azimuth) > 0)
    m2 = measure_lis_surface(SimpleNamespace(scene=s, pressures=pres))   # a solution
    assert m2.scalars() == m.scalars()
    assert m.scalars()["theta_app_force_spread"] == m.theta_app_force.spread


@pytest.mark.slow
def test_lis_droplet_four_levels_force_angle_against_the_axisymmetric_droplet():
    """meridians=True at the Fig. 3 parameters, 108 to 6,912 facets: the force-balance
    theta_app's estimate, 1.4553564 +- 2.3e-4 (asymptotic), holds the axisymmetric droplet's
    1.4552973 (difference 5.9e-5: the bars 3.9 times it), where the fitted sphere's is the
    finest level's 1.455839 +- 2.5e-3; the error falls by 2.61, 3.25, 3.73 (order 2 not
    reached before the fourth level, like h's); the interfaces' forces balance normal to the
    meridian planes; the spread (0 on the axisymmetric droplet) falls by 4.0, 3.6. About 2 min
    at a load of 8."""
    ax = lisfem.solve_with_error(lisfem.lis_droplet("axisymmetric", **FIG3, resolution=16),
                                 accuracy=1e-9)
    assert ax.solution.success

    def measure(sol):
        out = measure_lis_surface(sol).scalars()
        r = triple_line_forces(sol)
        tot = sum(r["forces"].values())
        out["radial_balance"] = float(np.abs(np.einsum("ij,ij->i", tot, r["points"])).max())
        out["vertical_balance"] = float(np.abs(tot[:, 2]).max())
        return out

    est = lisfem.solve_with_error(build(meridians=True), accuracy=1e-9, max_edges=20000,
                                  measure=measure)
    sol = est.solution
    assert sol.success, sol.message
    assert [lv["facets"] for lv in sol.levels] == [108, 432, 1728, 6912]
    lm = [measure(ls) for ls in sol.level_solutions]               # all four levels
    assert max(x["vertical_balance"] for x in lm) < 1e-10          # the solver's residual
    assert max(x["radial_balance"] for x in lm) < 1e-10
    diff = abs(est.best("theta_app_force") - ax.best("theta_app"))
    bar = est.error("theta_app_force") + ax.error("theta_app")
    assert est.asymptotic["theta_app_force"]
    assert diff <= bar <= 5 * diff, (diff, bar)                     # 5.9e-5, 2.3e-4
    err = [x["theta_app_force"] - ax.best("theta_app") for x in lm]
    ratios = [err[k] / err[k + 1] for k in range(3)]
    assert 2.4 < ratios[0] < ratios[1] < ratios[2] < 4.2, ratios    # 2.61, 3.25, 3.73
    sp = [x["theta_app_force_spread"] for x in lm]
    assert sp[0] < 1e-12 and 3.3 < sp[1] / sp[2] < 4.3 and 3.3 < sp[2] / sp[3] < 4.3
