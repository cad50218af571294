"""Parametric BOUNDARY curves in the surface model (cat.fe, Surface Evolver's catenoid between
two rings) and the zero-pressure surface (no body, no level set).

Independent references: Surface Evolver 2.70's dumps of cat.fe after ``r`` (its default,
extrapolated midpoint parameters, and ``interp_bdry_param``: the mean parameter), after ``r; r;
g 50; hessian`` (its Total energy, 15 digits), its gogo2 end energy (printed); the catenoid's
closed form (:func:`lisfem.exact.reference.catenoid_bridge`); finite differences of a
triangle's area.
"""

import math

import numpy as np
import pytest

from helpers import ROOT, run_cli
from lisfem.assembly.surface_problem import SurfaceProblem
from lisfem.evolver.datafile import load_datafile
from lisfem.evolver.solve_surface import run_surface_file
from lisfem.exact.reference import catenoid_bridge
from lisfem.mesh.triangles import refine
from lisfem.model.surface import Surface, SurfaceBoundary
from lisfem.solver import surface_driver
from lisfem.solver.tangential import tension_force_norm

SOAP = ROOT / "tests" / "fe_files" / "soapfilm"
CAT = SOAP / "cat.fe"
#: Surface Evolver's gogo2 end state (printed `total_energy`, 96 facets, not converged there)
SE_GOGO2_ENERGY = 6.43441297295426


def _cat(**parameters):
    return load_datafile(CAT, parameters=parameters or None)


def test_cat_fe_boundary_vertices_are_on_their_rings():
    s = _cat().surface
    R, Z = 1.5088795, 1.0
    on = np.flatnonzero(s.vertex_boundary >= 0)
    assert len(on) == 12 and s.fixed[on].all() and len(s.boundaries) == 2
    p = s.vertex_parameter[on]
    ring = np.where(s.vertex_boundary[on] == 0, Z, -Z)
    expect = np.stack([R * np.cos(p), R * np.sin(p), ring], axis=1)
    assert np.abs(s.vertices[on] - expect).max() < 1e-15 * 10
    assert (s.edge_boundary >= 0).sum() == 12


def _dump_vertices(name):
    m = load_datafile(SOAP / name)
    return m.surface, m


def test_refined_boundary_midpoints_are_at_the_mean_parameter_as_surface_evolvers():
    # lisfem's r on cat.fe against Surface Evolver's r: the same vertex numbering (the
    # boundary midpoints are SE's vertices 19..30). With interp_bdry_param SE uses the mean
    # parameter, as lisfem does: the same coordinates (printed to 15 digits; measured 2e-16)
    # except on the wrapping edge 6 -> 1 (5 pi/3 -> 0), where SE's mean 5 pi/6 lies across the
    # ring and lisfem takes the curve's point nearest the chord's midpoint (-pi/6)
    r = refine(_cat().surface)
    interp, _ = _dump_vertices("cat_r_interp.dmp")
    default, _ = _dump_vertices("cat_r.dmp")
    assert r.n_vertices == interp.n_vertices == default.n_vertices == 60
    mids = np.arange(18, 30)
    assert (r.vertex_boundary[mids] >= 0).all() and r.fixed[mids].all()
    wrap = [23, 29]                                  # SE's vertices 24 and 30
    same = [v for v in mids if v not in wrap]
    assert np.abs(r.vertices[same] - interp.vertices[same]).max() < 1e-13
    assert np.abs(r.vertices[wrap] - interp.vertices[wrap]).max() > 2.0    # across the ring
    assert r.vertex_parameter[wrap] == pytest.approx([-math.pi / 6] * 2, rel=1e-12)
    means = np.array([1, 3, 5, 7, 9, 11]) * math.pi / 6
    assert r.vertex_parameter[18:23] == pytest.approx(means[:5], rel=1e-12)
    # SE's default extrapolates the parameter by a few Gauss-Newton steps from the edge's
    # head and stops short of the arc's midpoint: measured 2.94e-5 in p on every edge
    dp = np.abs(r.vertex_parameter[mids] - default.vertex_parameter[mids])
    assert 2.5e-5 < dp.max() < 3.5e-5
    # the refined rings are regular 12-gons on the circles
    rad = np.hypot(r.vertices[mids, 0], r.vertices[mids, 1])
    assert np.abs(rad - 1.5088795).max() < 1e-14


def test_a_boundary_edge_whose_curve_is_nowhere_near_is_refused():
    # a "curve" that jumps: its point at the mean parameter and the nearest point found are
    # far from the chord: refused by name, never a vertex off the boundary
    def jump(p):
        return ((p, 0.0, 5.0 * (p > 0.4) * (p < 0.6)), (1.0, 0.0, 0.0))

    s = Surface.from_triangles(
        [[0, 0, 0], [1, 0, 0], [0.5, 1, 0]], [[0, 1, 2]], fixed=[True, True, False],
        boundaries=(SurfaceBoundary("b", jump),), vertex_boundary=[0, 0, -1],
        vertex_parameter=[0.0, 1.0, np.nan], edge_fixed=[True, False, False],
        edge_boundary=[0, -1, -1])
    with pytest.raises(ValueError, match="edge 0 on boundary 'b'"):
        refine(s)


def test_a_free_vertex_on_a_boundary_is_refused_by_the_surface():
    # without a JAX-traceable xyz the parameter cannot be differentiated: refused by name
    with pytest.raises(ValueError, match="vertex 0 is free on boundary 'b', which has no "
                                         "JAX-traceable xyz"):
        Surface.from_triangles(
            [[0, 0, 0], [1, 0, 0], [0.5, 1, 0]], [[0, 1, 2]],
            boundaries=(SurfaceBoundary("b", lambda p: ((p, 0, 0), (1, 0, 0))),),
            vertex_boundary=[0, -1, -1], vertex_parameter=[0.0, np.nan, np.nan])


def test_free_boundary_vertex_in_a_file_slides_on_its_curve(tmp_path):
    # a vertex and an edge on a BOUNDARY without FIXED: read as a sliding vertex (its
    # parameter the unknown), the edge free, both on the curve
    text = CAT.read_text().replace("1    0.00  boundary 1   fixed", "1    0.00  boundary 1")
    text = text.replace("1    1  2  boundary 1   fixed", "1    1  2  boundary 1")
    f = tmp_path / "cat_free.fe"
    f.write_text(text)
    s = load_datafile(f).surface
    assert s.sliding_vertices.tolist() == [0]
    assert not s.edge_fixed[0] and s.edge_boundary[0] == 0
    assert s.boundaries[0].xyz is not None


def test_tension_force_norm_is_the_facets_area_gradients():
    # one facet, one free corner: the norm is |tension dA/dx| of that corner, by central
    # differences of the area (independent of the closed form |e| / 2)
    x = np.array([[0, 0, 0], [1.3, 0.2, 0], [0.4, 0.9, 0.5]], float)
    s = Surface.from_triangles(x, [[0, 1, 2]], facet_tension=1.7, fixed=[True, True, False])
    prob = SurfaceProblem(s)

    def area(p):
        y = x.copy()
        y[2] = p
        return 1.7 * 0.5 * np.linalg.norm(np.cross(y[1] - y[0], y[2] - y[0]))

    h = 1e-6
    g = [(area(x[2] + h * e) - area(x[2] - h * e)) / (2 * h) for e in np.eye(3)]
    assert tension_force_norm(prob, x) == pytest.approx(np.linalg.norm(g), rel=1e-8)


def test_a_surface_without_rows_converges_to_a_true_minimum():
    # the residual |g| / (tension forces facet by facet) vanishes at the minimum (|g| / |g|
    # would stay 1): cat.fe at gogo2's parameters refined once; the symmetric state is a
    # saddle, left along its negative eigenvector; the minimum has no negative eigenvalue
    # (LAPACK; zero modes of planar stars aside)
    s = _cat(rmax=1.0, zmax=0.55).surface
    sol = surface_driver.newton(refine(s), max_iter=100)
    assert sol.success, sol.message
    assert sol.residual < 1e-10
    assert sol.levels[-1]["negative_eigenvalues"] == 0
    exact = catenoid_bridge(0.8045778210274719, 1.0)
    assert exact.separation == pytest.approx(1.1, rel=1e-12)
    # the 96-facet minimum is below the catenoid (the discrete area falls short), by about
    # its discretisation error (measured 1.17e-2 relative)
    assert 5e-3 < 1 - sol.energy / exact.area < 2e-2


@pytest.mark.parametrize("script", ["gogo2", "gogo3"])
def test_cat_fe_gogo2_and_gogo3_run_to_the_end_below_surface_evolvers_energy(script):
    # rmax := 1; zmax := 0.55; recalc (the ring vertices follow their parameters); g; u; r;
    # (U;) g 50; g 200: a converged true minimum on 96 facets. The state after g 50 (g 25) is
    # near a saddle ("nearly a saddle point", the file says) and the 96-facet mesh has more
    # than one twisted minimum: which one Newton reaches from there depends on round-off
    # (measured 6.43239211 plain, 6.43822513 with --perturb=1e-13:3 for gogo3), both within
    # 6e-4 relative of Surface Evolver's gogo2 end state 6.434413 (not converged there)
    m = _cat()
    run = run_surface_file(m, commands=script)
    assert run.success, run.verdict
    s = run.final
    on = np.flatnonzero(s.vertex_boundary >= 0)
    # on the new rings (exactly, up to the solver's round-off perturbation mode: 1e-13
    # relative moves measured 2.2e-13 there)
    assert np.abs(np.hypot(s.vertices[on, 0], s.vertices[on, 1]) - 1.0).max() < 1e-11
    assert np.abs(np.abs(s.vertices[on, 2]) - 0.55).max() < 1e-11
    assert s.n_facets == 96
    assert run.solution.energy == pytest.approx(SE_GOGO2_ENERGY, rel=1e-3)
    assert run.solution.min_reduced_eigenvalue > 0


@pytest.mark.slow
@pytest.mark.parametrize("script, word, line", [("gogo", "'o' (vertex popping)", 63),
                                                ("gogo4", "'lagrange' (Lagrange elements", 82)])
def test_cat_fe_unsupported_commands_are_refused_by_name_and_line(script, word, line):
    # the commands before them run first (r; u; g 120; t .05 in gogo: ~15 s here)
    code, out, err = run_cli(["run", str(CAT), "--commands", script])
    assert code != 0
    assert f"cat.fe:{line}:" in err and word in err


def test_cat_dumps_energy_and_surface_evolvers_minimum():
    # the dumps after r; r; g 50; hessian (the file's parameters, and gogo2's): lisfem's
    # energy of SE's vertices (the boundary vertices placed from their parameters) equals the
    # dump's Total energy (measured 2.3e-15 and 1.6e-15)
    for name in ("cat_rrg50h.dmp", "cat_stable_rrg50h.dmp"):
        m = load_datafile(SOAP / name)
        s = m.surface
        energy, _ = SurfaceProblem(s).values(s.vertices)
        assert energy == pytest.approx(m.dump["total_energy"], rel=1e-10, abs=0)


@pytest.mark.slow
def test_newton_on_surface_evolvers_cat_mesh_descends_below_it_and_says_it_did_not_converge():
    # on SE's 384-facet mesh (no flips allowed) the energy keeps falling as a facet
    # degenerates: lisfem ends below SE's 6.50653334 (measured 6.49822 after 50 iterations)
    # and reports not converged (exit 3), never a minimum
    code, out, err = run_cli(["run", str(SOAP / "cat_stable_rrg50h.dmp")])
    assert code == 3
    assert "not converged" in err
    m = load_datafile(SOAP / "cat_stable_rrg50h.dmp")
    run = run_surface_file(m)
    assert not run.success and run.solution.energy < m.dump["total_energy"]


@pytest.mark.slow
def test_cat_fe_at_its_own_parameters_has_no_catenoid_and_is_not_converged():
    # RMAX = 1.5088795 is below the smallest ring radius of a catenoid of half-height 1,
    # 1.50887956 (t tanh t = 1): no catenoid exists, the neck collapses (the file's gogo pops
    # it). lisfem must not report a minimum
    t = 1.1996786402577448
    assert t * math.tanh(t) == pytest.approx(1.0, rel=1e-15 * 10)
    assert 1.5088795 < math.cosh(t) / t
    code, out, err = run_cli(["run", str(CAT)])
    assert code == 3 and "not converged" in err


#: the catenoid of neck 1 through rings of radius cosh(0.55) at z = +-0.55 (gogo4's parameters)
RMAX_NECK1 = math.cosh(0.55)


@pytest.mark.slow
def test_lisfem_run_cat_fe_set_converges_to_the_exact_catenoid_within_its_bar(tmp_path):
    # lisfem run cat.fe --set ZMAX=0.55 --set RMAX=cosh(0.55) --refine 3: 24 -> 1,536 facets
    # (equiangulated levels), the finest mesh's area with its estimated error. Measured:
    # 7.6455555 +- 0.031, the exact area 7.6518122 (error 6.3e-3: the bar 4.9 times it);
    # about 150 s here
    import json
    exact = catenoid_bridge(1.0, RMAX_NECK1)
    assert exact.separation == pytest.approx(1.1, rel=1e-12)
    out = tmp_path / "cat.json"
    code, text, err = run_cli(["run", str(CAT), "--set", "ZMAX=0.55", "--set",
                               f"RMAX={RMAX_NECK1!r}", "--refine", "3", "--json", str(out)])
    assert code == 0, err
    d = json.loads(out.read_text())
    e, bar = d["energy"], d["energy_error"]
    assert abs(e - exact.area) < bar < 8 * abs(e - exact.area)
    assert [lv["facets"] for lv in d["levels"]] == [24, 96, 384, 1536]
    assert d["min_reduced_eigenvalue"] > 0


@pytest.mark.parametrize("path, edge_line, vertex", [
    ("tests/fe_files/soapfilm/cat.fe", "1    1  2  boundary 1   fixed", "2    pi/3  boundary 1   fixed"),
    ("datafiles/cup_drop_boundary.fe", "2 2 3 boundary 1 tension wet", "3  0.0 boundary 1"),
])
def test_a_boundary_edge_with_an_end_off_its_boundary_is_refused_at_the_edge(path, edge_line,
                                                                            vertex, tmp_path):
    """Both models' readers (SOAPFILM and STRING) refuse an edge ON a boundary one of whose
    vertices is not on it, naming the file, the edge's line, the edge, the boundary and the
    vertex (one check, lisfem.evolver.checks.check_boundary_edges)."""
    from lisfem.evolver import FeError
    text = (ROOT / path).read_text()
    assert edge_line in text and vertex in text
    loose = "0 0 0" if "cat" in path else "0.0 0.0"   # the same vertex as a plain point
    vid = vertex.split()[0]
    text = text.replace(vertex, f"{vid} {loose}" + ("   fixed" if "cat" in path else ""), 1)
    bad = tmp_path / "bad.fe"
    bad.write_text(text)
    with pytest.raises(FeError) as exc:
        load_datafile(str(bad))
    msg = str(exc.value)
    line = next(k for k, ln in enumerate(text.splitlines(), 1) if ln.startswith(edge_line[:8]))
    assert f"bad.fe:{line}:" in msg, msg
    assert f"is on boundary 1 but its vertex {vid} is not" in msg, msg
