"""Half of a symmetric pair of 3D LIS drops: one drop next to its mirror plane
(lisfem.lis.pair_surface, issue 34 item 3).

Fast: the builder's clipped mesh (every vertex on or short of the plane, the corners on both the
substrate and the plane, the contact edges counter-clockwise), its energy against an independent
sum (tensions times areas plus the wetting weights times the clipped contact region's area,
closed along the plane) and its oil volume against an independent field ((x - s/2, 0, 0): no
flux through the substrate nor the plane), bad input (plane_force refuses an unconverged
solve). Slow: far apart the half scene is the
single drop (same energy and pressures) and the force is 0.
"""

import math

import numpy as np
import pytest

import lisfem
from lisfem.lis.droplet_surface import INNER, MERIDIANS, OUTER
from lisfem.lis.measure_surface import ring_vertices
from lisfem.lis.pair_surface import (CENTROID, MIRROR, beyond_mirror, lis_drop_mirror,
                                     pair_force, solve_half, with_separation)
from lisfem.mesh.triangles import edge_facets
from lisfem.model import surface_integrals

from helpers import unfold_quarter

D = math.radians
FIG3 = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15),
            droplet_volume=1.0, oil_volume=0.02)


def drop(**kw):
    return lisfem.lis_droplet("surface", **{**FIG3, "resolution": 0, "meridians": True, **kw})


def _shoelace(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _constraint(s, name):
    return [c.name for c in s.constraints].index(name)


@pytest.mark.parametrize("n_azimuth", [12, 24])
def test_clipped_mesh(n_azimuth):
    d = drop(n_azimuth=n_azimuth)
    h = lis_drop_mirror(d, separation=1.66)
    p = h.metadata["mirror_x"]
    assert p == 0.83
    k = _constraint(h, MIRROR)
    on = np.array([k in cs for cs in h.vertex_constraints])
    corners = np.flatnonzero(on & np.array([_constraint(h, OUTER) in cs
                                            for cs in h.vertex_constraints]))
    assert len(corners) == 2 and np.all(h.vertices[corners, 2] == 0.0)
    assert on.sum() == h.metadata["clipped"] > 2
    assert np.all(h.vertices[on, 0] == p)
    assert beyond_mirror(h) < 0
    # the plane vertices left their meridians; nobody else did
    mer = _constraint(h, MERIDIANS)
    assert not any(mer in h.vertex_constraints[i] for i in np.flatnonzero(on))
    assert sum(mer in cs for cs in h.vertex_constraints) == d.n_vertices - 1 - (on.sum() - 2)
    # the triple line is whole; the outer contact line an arc ending at the corners
    ef = edge_facets(h)
    assert sum(len(f) == 3 for f in ef) == n_azimuth
    for name in (INNER, OUTER):
        c = _constraint(h, name)
        edges = [e for e, cs in enumerate(h.edge_constraints) if c in cs]
        q = h.vertices[h.edges[edges]]
        assert np.all(q[:, 0, 0] * q[:, 1, 1] - q[:, 0, 1] * q[:, 1, 0] > 0)
        assert all(len(ef[e]) == 1 for e in edges)
    plane_edges = [e for e, cs in enumerate(h.edge_constraints) if k in cs]
    assert len(plane_edges) == on.sum() - 1             # a chain from corner to corner
    assert all(len(ef[e]) == 1 for e in plane_edges)
    assert h.terms[0].name == CENTROID and h.terms[0].target == 0.0


def test_energy_and_volume_independent_sums():
    h = lis_drop_mirror(drop(n_azimuth=24, ridge_edges=2), separation=1.66)
    m, p = h.metadata, h.metadata["mirror_x"]
    area = h.facet_areas()
    fi = np.asarray(h.facet_interface)
    tens = {0: m["gamma_wg"], 1: m["gamma_ow"], 2: m["gamma_og"]}
    expect = sum(tens[i] * area[fi == i].sum() for i in range(3))
    rings = ring_vertices(h)
    for key, w in (("contact_ow", m["gamma_ow"] * math.cos(m["theta_ow_cb"])),
                   ("contact_og", -m["gamma_og"] * math.cos(m["theta_og_cb"]))):
        q = h.vertices[rings[key]]
        # by azimuth from the plane round to the plane: the clipped region closes along x = p
        order = np.argsort(np.mod(np.arctan2(q[:, 1], q[:, 0]), 2 * np.pi))
        expect += w * _shoelace(q[order])
    assert surface_integrals.energy(h) == pytest.approx(expect, rel=1e-12)
    # the oil's volume by the field (x - p, 0, 0), tangent to both the substrate and the plane
    x = h.vertices[h.facet_vertices]
    nx = 0.5 * np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])[:, 0]
    flux = (x[:, :, 0].mean(axis=1) - p) * nx
    oil = [b for b in h.bodies if b.name == "oil"][0]
    vol = float(sum(s * flux[f] for f, s in zip(oil.facets, oil.signs)))
    got = dict(zip([b.name for b in h.bodies], surface_integrals.body_volumes(h)))["oil"]
    assert got == pytest.approx(vol, rel=1e-12)
    # unclipped far apart: the drop's own mesh and energy
    d = drop()
    far = lis_drop_mirror(d, separation=2.0)
    assert far.metadata["clipped"] == 0
    assert np.array_equal(far.vertices, d.vertices)
    assert surface_integrals.energy(far) == surface_integrals.energy(d)


def test_bad_input_is_refused():
    d = drop()
    with pytest.raises(ValueError, match="finite positive length"):
        lis_drop_mirror(d, separation=-1.0)
    with pytest.raises(ValueError, match="the drops would touch"):
        lis_drop_mirror(d, separation=1.5)
    with pytest.raises(ValueError, match="before refining"):
        lis_drop_mirror(lisfem.mesh.triangles.refine(d), separation=1.66)
    h = lis_drop_mirror(d, separation=1.66)
    moved = with_separation(h, 1.7)
    k = _constraint(moved, MIRROR)
    on = np.array([k in cs for cs in moved.vertex_constraints])
    assert np.all(moved.vertices[on, 0] == 0.85) and moved.metadata["mirror_x"] == 0.85
    assert np.array_equal(moved.vertices[~on], h.vertices[~on])
    assert moved.constraints[k].formula(0.85, 0.3, 0.1, np) == 0.0
    with pytest.raises(ValueError, match="lies beyond it"):
        with_separation(h, 1.4)


@pytest.mark.slow
def test_far_apart_is_the_single_drop_with_no_force():
    """The ridge short of the plane (s = 2: 0.13 between the outer contact line and the plane
    at the start): the half scene is the single drop (its energy and pressures, both solved
    on the coarsest mesh, 108 facets) and the force is 0 (the mesh is symmetric under
    x -> -x). Bounds: the solver's identity floor (1e-12 relative), not the measured
    differences (1e-15 .. 1e-14)."""
    d = drop()
    single = lisfem.newton(d)
    half = solve_half(lis_drop_mirror(d, separation=2.0))
    assert single.success and half.success, (single.message, half.message)
    assert half.min_reduced_eigenvalue > 0
    assert beyond_mirror(half.scene) < -0.05
    assert half.energy == pytest.approx(single.energy, rel=1e-12)
    for body in ("droplet", "oil"):
        assert half.pressures[body] == pytest.approx(single.pressures[body], rel=1e-12)
    assert abs(pair_force(half)) < 1e-12 * abs(half.pressures["droplet"])


def test_solve_half_refuses_a_drop_through_its_image(monkeypatch):
    """A converged state with a vertex beyond the mirror plane is not a half pair: refused."""
    from lisfem.solver.status import INADMISSIBLE
    h = lis_drop_mirror(drop(), separation=2.0)
    cheat = h.with_vertices(np.where(np.arange(h.n_vertices)[:, None] == 0,
                                     h.vertices + [1.0, 0.0, 0.0], h.vertices))
    def newton(surface, **kw):
        import dataclasses

        from lisfem.solver.solution import SurfaceSolution
        names = [f.name for f in dataclasses.fields(SurfaceSolution)]
        vals = dict(x=cheat.vertices, scene=cheat, energy=0.0, success=True, status=0,
                    message="converged", nit=0, history=(), pressures={}, volumes={},
                    residual=0.0, volume_error=0.0, min_reduced_eigenvalue=1.0)
        return SurfaceSolution(**{k: v for k, v in vals.items() if k in names})

    monkeypatch.setattr(lisfem, "newton", newton)
    sol = solve_half(h)
    assert not sol.success and sol.status == INADMISSIBLE
    assert "beyond it" in sol.message and "crosses its image" in sol.message


def _mirror_pairs(s, axis):
    """For each vertex the index of its mirror image (coordinate ``axis`` negated) among the
    vertices, or -1."""
    x = np.asarray(s.vertices, float)
    img = x.copy()
    img[:, axis] *= -1
    d = np.linalg.norm(x[None, :, :] - img[:, None, :], axis=2)
    j = np.argmin(d, axis=1)
    return np.where(d[np.arange(len(x)), j] < 1e-12, j, -1)


@pytest.mark.parametrize("separation", [2.0, 1.72])
def test_quarter_halves_the_half_scene(separation):
    """The quarter (the half scene cut by y = 0): energy and volumes half the half scene's
    (the cut adds nothing: independent of the builder's sums), volume targets halved, every
    vertex on y = 0 held there (by its meridian plane or by the mirror y = 0), the mesh
    symmetric under x -> -x (vertex for vertex and facet for facet) away from the clipped
    ridge, and the force's factor 2."""
    from lisfem.lis.pair_surface import MIRROR_Y, quarter
    h = lis_drop_mirror(drop(n_azimuth=24, ridge_edges=2), separation=separation)
    q = quarter(h)
    assert q.metadata["quarter"]
    if separation == 2.0:       # unclipped: both halves (y > 0, y < 0) of planar quads
        assert surface_integrals.energy(q) == pytest.approx(
            0.5 * surface_integrals.energy(h), rel=1e-13)
        assert np.allclose(surface_integrals.body_volumes(q),
                           0.5 * np.asarray(surface_integrals.body_volumes(h)), rtol=1e-13)
    # the energy as tensions times areas plus the wetting weights times the contact regions'
    # areas, each closed along y = 0 (and the outer one along the plane: the point (p, 0))
    m, p = q.metadata, q.metadata["mirror_x"]
    area = q.facet_areas()
    fi = np.asarray(q.facet_interface)
    expect = sum(m[f"gamma_{k}"] * area[fi == i].sum() for i, k in enumerate(("wg", "ow", "og")))
    rings = ring_vertices(q)
    for key, w in (("contact_ow", m["gamma_ow"] * math.cos(m["theta_ow_cb"])),
                   ("contact_og", -m["gamma_og"] * math.cos(m["theta_og_cb"]))):
        pts = q.vertices[[i for i in rings[key] if q.vertices[i, 2] == 0.0]]
        pts = pts[np.argsort(np.arctan2(pts[:, 1], pts[:, 0]))]
        if pts[0, 1] > 0:
            pts = np.r_[pts, [[p, 0.0, 0.0]]]
        expect += w * _shoelace(pts)
    assert surface_integrals.energy(q) == pytest.approx(expect, rel=1e-12)
    vols = dict(zip([b.name for b in q.bodies], surface_integrals.body_volumes(q)))
    x = q.vertices[q.facet_vertices]
    nx = 0.5 * np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])[:, 0]
    flux = (x[:, :, 0].mean(axis=1) - p) * nx          # (x - p, 0, 0): tangent to z = 0, y = 0
    oil = [b for b in q.bodies if b.name == "oil"][0]
    assert vols["oil"] == pytest.approx(sum(g * flux[f] for f, g in zip(oil.facets, oil.signs)),
                                        rel=1e-12)
    assert [b.target for b in q.bodies] == [0.5, 0.01]
    x = np.asarray(q.vertices)
    assert x[:, 1].min() == 0.0
    ky, km = _constraint(q, MIRROR_Y), _constraint(q, MERIDIANS)
    on_y = x[:, 1] == 0.0
    held = np.array([ky in cs or km in cs for cs in q.vertex_constraints])
    assert np.array_equal(on_y, on_y & held)
    assert on_y.sum() == 2 * (3 + 2 * 2) + 1         # azimuths 0 and pi of 7 rings, the apex
    assert not any(ky in cs and km in cs for cs in q.vertex_constraints)
    # symmetric under x -> -x except near the plane x = s/2
    m = _mirror_pairs(q, 0)
    far = np.abs(x[:, 0]) < 0.6 * h.metadata["mirror_x"]
    assert np.all(m[far] >= 0)
    facets = {tuple(sorted(f)) for f in np.asarray(q.facet_vertices).tolist()}
    for f in np.asarray(q.facet_vertices).tolist():
        if np.all(np.abs(x[f, 0]) < 0.5 * h.metadata["mirror_x"]):
            assert tuple(sorted(m[f])) in facets
    with pytest.raises(ValueError, match="divisible by 4"):
        quarter(lis_drop_mirror(drop(n_azimuth=14), separation=2.0))
    with pytest.raises(ValueError, match="not a half scene"):
        quarter(q)


@pytest.mark.slow
def test_quarter_far_apart_is_its_unfolded_drop_with_no_force():
    """Far apart (s = 2, 12 azimuths, 54 facets): the quarter solved with its two mirror planes
    and the whole drop unfolded from it (its image in y = 0 added, no mirror) solved alone give
    the same state: twice the energy, the same pressures (1e-12 relative, the identity floor),
    and the force is 0 on both (the quarter's mesh is symmetric under x -> -x)."""
    from lisfem.lis.pair_surface import quarter
    q = quarter(lis_drop_mirror(drop(), separation=2.0))
    whole = unfold_quarter(q)
    assert surface_integrals.energy(whole) == pytest.approx(2 * surface_integrals.energy(q),
                                                            rel=1e-13)
    a, b = solve_half(q), solve_half(whole)
    assert a.success and b.success, (a.message, b.message)
    assert a.min_reduced_eigenvalue > 0 and b.min_reduced_eigenvalue > 0
    assert 2 * a.energy == pytest.approx(b.energy, rel=1e-12)
    for body in ("droplet", "oil"):
        assert a.pressures[body] == pytest.approx(b.pressures[body], rel=1.5e-11)
    for sol in (a, b):
        assert abs(pair_force(sol)) < 1e-12 * abs(sol.pressures["droplet"])


def test_plane_vertices_held_in_their_meridians():
    """plane_meridians=True: the cut meridians' ends stay on their meridian planes as well as
    on the mirror plane (the corners only on the plane and the substrate), and with_separation
    moves them along their meridians (azimuths kept to round-off)."""
    d = drop(n_azimuth=24)
    h = lis_drop_mirror(d, separation=1.66, plane_meridians=True)
    k, mer = _constraint(h, MIRROR), _constraint(h, MERIDIANS)
    on = np.array([k in cs for cs in h.vertex_constraints])
    held = np.array([mer in cs for cs in h.vertex_constraints])
    corners = on & (h.vertices[:, 2] == 0.0)
    assert corners.sum() == 2 and not np.any(held[corners])
    assert np.all(held[on & ~corners]) and (on & ~corners).sum() == h.metadata["clipped"] - 2
    x = h.vertices[on & ~corners]
    step = 2 * np.pi / 24
    az = np.arctan2(x[:, 1], x[:, 0])
    assert np.allclose(az / step, np.round(az / step), rtol=0, atol=1e-12)
    moved = with_separation(h, 1.7)
    y = moved.vertices[on & ~corners]
    assert np.all(y[:, 0] == 0.85)
    assert np.allclose(np.arctan2(y[:, 1], y[:, 0]), az, rtol=0, atol=1e-14)
    assert np.array_equal(moved.vertices[corners, 1], h.vertices[corners, 1])


def test_refine_pair_holds_every_plane_vertex_on_a_vertical_line():
    """bridge_start's quarter refined by refine_pair: every vertex on the mirror plane above
    the substrate is also held in a vertical plane through the z axis (a meridian, or its own
    'plane meridian' at its azimuth, which it lies on), so none is free to slide in the plane;
    the corners stay on the plane and the substrate only."""
    from lisfem.lis.pair_surface import bridge_start, refine_pair
    q = bridge_start(drop(n_azimuth=24), separation=1.70, build_separation=1.62)
    r = refine_pair(q)
    assert r.n_vertices == q.n_vertices + q.n_edges
    k, mer = _constraint(r, MIRROR), _constraint(r, MERIDIANS)
    x = np.asarray(r.vertices)
    extra = 0
    for i, cs in enumerate(r.vertex_constraints):
        if k not in cs:
            continue
        if x[i, 2] == 0.0:
            assert _constraint(r, OUTER) in cs and len(cs) == 2
            continue
        assert len(cs) == 2
        other = [c for c in cs if c != k][0]
        if other != mer:
            extra += 1
            assert r.constraints[other].name == f"plane meridian {i}"
            assert abs(r.constraints[other].formula(*x[i], np)) < 1e-15
    assert extra >= 1


def test_plane_force_refuses_an_unconverged_solve():
    """The plane's multipliers of a solve that did not converge are no derivative: refused."""
    from types import SimpleNamespace

    from lisfem.lis.pair_surface import plane_force
    bad = SimpleNamespace(success=False, message="line search failed", scene=None)
    with pytest.raises(ValueError, match="did not converge"):
        plane_force(bad)


def test_hold_on_rays_puts_the_plane_vertices_on_rays_with_no_x_row():
    """bridge_start(..., rays=True): every vertex on the mirror plane above the substrate and
    off y = 0 is held on its ray from (s/2, 0, 0) (which it lies on: z cos psi = y sin psi), not
    in its meridian, and the ray's gradient has no x component (no load along x); the edges
    from it have no meridian; the top (on y = 0) and the corners are as before. refine_pair
    puts each new plane vertex on its own ray and every new vertex on some constraint."""
    from lisfem.lis.pair_surface import RAYS, bridge_start, hold_on_rays, refine_pair
    q0 = bridge_start(drop(n_azimuth=24), separation=1.70, build_separation=1.62)
    q = bridge_start(drop(n_azimuth=24), separation=1.70, build_separation=1.62, rays=True)
    assert np.array_equal(q.vertices, q0.vertices) and q.metadata["plane_rays"]
    k, mer = _constraint(q, MIRROR), _constraint(q, MERIDIANS)
    x = np.asarray(q.vertices)
    rays = 0
    for i, cs in enumerate(q.vertex_constraints):
        if k not in cs or x[i, 2] == 0.0 or x[i, 1] == 0.0:
            assert cs == q0.vertex_constraints[i]
            continue
        (other,) = [c for c in cs if c != k]
        con = q.constraints[other]
        assert con.name == f"{RAYS} {i}" and mer not in cs
        assert abs(con.formula(*x[i], np)) < 1e-15
        assert con.formula(x[i, 0] + 1.0, x[i, 1], x[i, 2], np) == con.formula(*x[i], np)
        rays += 1
        for e, (a, b) in enumerate(np.asarray(q.edges)):
            if i in (a, b):
                assert mer not in q.edge_constraints[e]
    assert rays >= 1
    with pytest.raises(ValueError, match="no plane vertex"):
        hold_on_rays(q)
    r = refine_pair(q)
    xr = np.asarray(r.vertices)
    for i in range(q.n_vertices, r.n_vertices):
        cs = r.vertex_constraints[i]
        assert cs, f"new vertex {i} is free"
        if k in cs and xr[i, 2] > 0 and xr[i, 1] > 0:
            (other,) = [c for c in cs if c != k]
            assert r.constraints[other].name == f"{RAYS} {i}"
        elif k not in cs and r.constraints[cs[-1]].name == f"plane meridian {i}":
            assert len(cs) == 1 and abs(r.constraints[cs[0]].formula(*xr[i], np)) < 1e-15
