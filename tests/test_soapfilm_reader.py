"""SOAPFILM datafiles and Surface Evolver dumps read into a Surface (lisfem.evolver.soapfilm),
and their NumPy energy and volumes (lisfem.model.surface_integrals), against Surface Evolver 2.70.

The numbers written here were measured by running ``evolver FILE`` on the files of
tests/fe_files/soapfilm/ (made as its README says) with
``printf "C %d %d %d %d\\n", vertex_count, edge_count, facet_count, body_count;
printf "E %.17g\\n", total_energy; printf "V %.17g\\n", body[1].volume`` right after reading
(or after the script, for the dumps); ``test_counts_and_energies_match_surface_evolver_live``
measures them again where ``evolver`` is installed.
"""

import random
import re

import numpy as np
import pytest

from helpers import ROOT, evolver_numbers, line_of, mutant, run_cli, run_python
from lisfem.evolver import FeError, load_fe
from lisfem.evolver.datafile import load_datafile
from lisfem.evolver.soapfilm import SurfaceFile, XpFunction
from lisfem.model import surface_integrals as SI

SOAP = ROOT / "tests" / "fe_files" / "soapfilm"

#: file -> (vertices, edges, facets, bodies, total_energy, body[1].volume) from Surface Evolver
#: after reading (``C``, ``E``, ``V`` lines above; None: no body)
READ = {
    "cube.fe": (14, 36, 24, 1, 6.0, 1.0),
    "sphere.fe": (10, 16, 8, 1, 2.9428090415820636, 2.0943951023931953),
    "gap_sphere.fe": (3, 3, 1, 0, 0.23570226039551578, None),
    "gap_parabola_fwd.fe": (3, 3, 1, 0, 0.17055575786723093, None),
    "gap_parabola_rev.fe": (3, 3, 1, 0, 0.17055575786723093, None),
    "gap_parabola_fixed.fe": (3, 3, 1, 0, 0.0, None),
    "mound.fe": (18, 40, 24, 1, 5.0, 1.0),
    "cat.fe": (18, 42, 24, 0, 18.106553999999999, None),
    "split_faces.fe": (9, 19, 12, 0, 4.0, None),
    "soap_box.fe": (13, 32, 20, 1, 8.3694444444444436, 1.0),
    "soap_box_fixed_edge.fe": (13, 32, 20, 1, 8.3694444444444436, 1.0),
    "soap_box_pressure.fe": (13, 32, 20, 1, 6.3694444444444436, 1.0),
    "soap_box_reversed_edges.fe": (13, 32, 20, 1, 5.3805555555555564, 1.0),
}

#: dump -> (vertices, edges, facets, total_energy, body[1].volume, body[1].pressure): Surface
#: Evolver's ``printf`` after the script that made the dump (tests/fe_files/soapfilm/README.md)
DUMPS = {
    "mound_gogo.dmp": (214, 600, 388, 3.8467589036770962, 1.0000000000000013,
                       2.5638223778121878),
    "mound_gogo2.dmp": (214, 600, 388, 1.8758930817297723, 1.0000000001479878,
                        1.2525278732318119),
    "cube_gogo.dmp": (194, 576, 384, 4.8544598148767486, 1.0000000000036628, None),
    "sphere_gogo.dmp": (290, 800, 512, 2.6017394220762391, 2.0943951032670496,
                        -1.8370721497632299),
}

#: the relative tolerance against Surface Evolver's 17-digit numbers and the dumps' 15-digit
#: ones: the measured differences are at most 2e-15 (the dumps' coordinates are rounded to 15
#: digits); the reader is not perturbed by --perturb, and 1e-13 stays off the round-off level
REL = 1e-13


def read(name, **kw):
    m = load_datafile(SOAP / name, **kw)
    assert isinstance(m, SurfaceFile)
    return m


@pytest.mark.parametrize("name", sorted(READ))
def test_files_read_with_surface_evolvers_counts_energy_and_volume(name):
    nv, ne, nf, nb, energy, volume = READ[name]
    s = read(name).surface
    assert (s.n_vertices, s.n_edges, s.n_facets, len(s.bodies)) == (nv, ne, nf, nb)
    assert SI.energy(s) == pytest.approx(energy, rel=REL, abs=0 if energy else 1e-300)
    if volume is not None:
        assert SI.body_volumes(s)[0] == pytest.approx(volume, rel=REL)


@pytest.mark.parametrize("angle, energy", [(60, 0.083333333333333301),
                                           (90, 0.23570226039551578),
                                           (120, 0.43301270189221919)])
def test_gap_energy_of_a_convex_constraint_is_surface_evolvers(angle, energy):
    """One edge on the CONVEX unit sphere (gap_sphere.fe, Surface Evolver's total_energy at
    each angle): ``|S| (|S . n_tail| + |S . n_head|) / 12``, here ``|S| |S . n| / 6``; the
    manual's ``|S x Q| / 6`` would give 0.0722, 0.1667, 0.2165."""
    s = read("gap_sphere.fe", parameters={"ang": angle}).surface
    assert s.constraints[0].convex and s.metadata["gap_constant"] == 1.0
    assert SI.energy_terms(s)["gap"] == pytest.approx(energy, rel=REL)


def test_gap_energy_of_a_plain_formula_uses_jax_for_its_normal():
    """A constraint made in Python (no ``gradient`` of its own): the normal comes from
    ``jax.grad``; the edge of gap_sphere.fe at 90 degrees, Surface Evolver's 0.2357..."""
    from lisfem.model.surface import Surface, SurfaceConstraint
    sphere = SurfaceConstraint("sphere", lambda x, y, z, xp: xp.sqrt(x * x + y * y + z * z) - 1,
                               convex=True)
    s = Surface.from_triangles([[1, 0, 0], [0, 1, 0], [0, 0, 0.3]], [[0, 1, 2]],
                               facet_tension=0.0, constraints=(sphere,),
                               edge_constraints=((0,), (), ()))
    assert SI.energy(s) == pytest.approx(0.23570226039551578, rel=REL)


def test_sphere_fe_reads_its_tank_wall_and_g_in_its_integrands():
    """sphere.fe: CONVEX, SYMMETRIC_CONTENT, VOLCONST and ``G`` (the gravity constant) in its
    ENERGY integrands; the volume is its half sphere's 2 pi / 3 (with the VOLCONST)."""
    m = read("sphere.fe")
    s = m.surface
    assert s.symmetric_content and [c.convex for c in s.constraints] == [True, False]
    assert s.metadata["body_volconst"] == {"body1": pytest.approx(2 * np.pi / 3, rel=1e-15)}
    assert SI.body_volumes(s)[0] == pytest.approx(2 * np.pi / 3, rel=1e-14)
    g1 = s.constraints[0].energy                                  # G = 1, the default
    g2 = load_datafile((SOAP / "sphere.fe").read_text().replace(
        "SYMMETRIC_CONTENT", "SYMMETRIC_CONTENT\ngravity_constant 2")).surface.constraints[0].energy
    p = (np.array([0.6]), np.array([0.0]), np.array([-0.8]))
    # e2's terms with G at (0.6, 0, -0.8) (x^2 + y^2 = 0.36, r = 1, RHO = 1):
    # x (gstuff - G/8 z^2 + gapstuff) = G 0.6/8 (0.8^4/0.36 - 0.64 + 0.64)
    d = g2(*p, np)[1] - g1(*p, np)[1]
    np.testing.assert_allclose(d, 0.6 / 8 * 0.8 ** 4 / 0.36, rtol=1e-14)


@pytest.mark.parametrize("name", sorted(DUMPS))
def test_dump_energy_of_its_vertices_is_its_total_energy(name):
    """The energy of the dump's very vertices equals its ``// Total energy`` and Surface
    Evolver's (17 digits) to 1e-13 relative (measured: at most 1.8e-15); the volume equals the
    body's ``/*actual*/`` and ``body[1].volume``; the pressure is read as the start pressure."""
    nv, ne, nf, energy, volume, pressure = DUMPS[name]
    m = read(name)
    s = m.surface
    assert (s.n_vertices, s.n_edges, s.n_facets) == (nv, ne, nf)
    e = SI.energy(s)
    assert e == pytest.approx(m.dump["total_energy"], rel=REL)
    assert e == pytest.approx(energy, rel=REL)
    v = SI.body_volumes(s)
    assert v[0] == pytest.approx(volume, rel=REL)
    assert v[0] == pytest.approx(m.dump["actual_volumes"][0], rel=REL)
    if pressure is not None:
        assert s.metadata["body_start_pressure"]["body1"] == pytest.approx(pressure, rel=REL)


def test_the_45_degree_dump_has_its_contact_energy():
    """mound.fe after gogo2 (45 degrees): the contact energy ``-(WALLT y) dx`` along the
    contact line is -cos(45 deg) times the wetted area (Green's theorem), which the shoelace
    formula of the contact line's polygon gives independently; the design's numbers: area
    4.72877022711, contact -2.85287714538."""
    s = read("mound_gogo2.dmp").surface
    t = SI.energy_terms(s)
    assert t["tension"] == pytest.approx(4.72877022711, rel=1e-11)
    assert t["constraint energy"] == pytest.approx(-2.85287714538, rel=1e-11)
    on = np.array([0 in cs for cs in s.edge_constraints])
    p, q = s.vertices[s.edges[on, 0]], s.vertices[s.edges[on, 1]]
    assert np.all(p[:, 2] == 0) and np.all(q[:, 2] == 0)
    wetted = 0.5 * np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1])      # contact line: CCW
    assert wetted > 0
    assert t["constraint energy"] == pytest.approx(-np.cos(np.radians(45)) * wetted, rel=REL)


def test_a_square_face_is_split_into_four_about_its_centre_as_surface_evolver_does():
    """split_faces.fe against Surface Evolver's dump of it right after reading: the same
    vertices (the centre at the mean of the face's vertices), edges and facet loops, in Surface
    Evolver's order; the new vertex and edges carry the face's CONSTRAINT and FIXED, not the
    constraints the face's vertices share (face 1: all four on constraint 1, centre on none)."""
    mine, se = read("split_faces.fe"), read("split_faces_read.dmp")
    a, b = mine.surface, se.surface
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.edges, b.edges)
    np.testing.assert_array_equal(a.facet_edges, b.facet_edges)
    np.testing.assert_array_equal(a.facet_signs, b.facet_signs)
    assert a.vertex_constraints == b.vertex_constraints
    assert a.edge_constraints == b.edge_constraints
    np.testing.assert_array_equal(a.fixed, b.fixed)
    np.testing.assert_array_equal(a.edge_fixed, b.edge_fixed)
    np.testing.assert_array_equal(a.edge_no_refine, b.edge_no_refine)
    np.testing.assert_array_equal(a.facet_tension, b.facet_tension)
    np.testing.assert_array_equal(a.facet_fixed, b.facet_fixed)
    assert a.metadata["facet_original"] == b.metadata["facet_original"]
    assert a.metadata["facet_color"] == b.metadata["facet_color"]
    # the square face 1: four triangles about (0.5, 0.5, 0), each of area 1/4, tension 2
    tri = list(mine.face_ids[1])
    assert len(tri) == 4
    c = mine.vertex_ids[7]
    np.testing.assert_array_equal(a.vertices[c], [0.5, 0.5, 0.0])
    assert all(c in a.facet_vertices[k] for k in tri)
    np.testing.assert_allclose(a.facet_areas()[tri], 0.25, rtol=1e-15)
    assert set(a.facet_tension[tri]) == {2.0}
    assert a.vertex_constraints[c] == ()           # its vertices share constraint 1
    fixed_centre = mine.vertex_ids[9]              # face 3: FIXED, CONSTRAINT 1
    assert a.fixed[fixed_centre] and a.vertex_constraints[fixed_centre] == (0,)


def test_mound_read_is_surface_evolvers_read():
    """mound.fe and Surface Evolver's dump right after reading it: the same surface, with the
    display facet's split (FIXED, NO_REFINE, density 0) carried to its triangles."""
    a, b = read("mound.fe").surface, read("mound_read.dmp").surface
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.facet_edges, b.facet_edges)
    np.testing.assert_array_equal(a.facet_signs, b.facet_signs)
    np.testing.assert_array_equal(a.facet_tension, b.facet_tension)
    np.testing.assert_array_equal(a.edge_fixed, b.edge_fixed)
    np.testing.assert_array_equal(a.fixed, b.fixed)
    assert a.vertex_constraints == b.vertex_constraints
    assert a.bodies[0].facets == b.bodies[0].facets and a.bodies[0].signs == b.bodies[0].signs
    assert a.metadata["facet_original"] == b.metadata["facet_original"]
    assert np.count_nonzero(a.facet_tension == 0) == 4 and a.facet_no_refine.sum() == 4


def test_constraint_fields_are_the_files_expressions_in_numpy_and_jax():
    """mound.fe's table top ``x3 = 0`` and its ENERGY ``e1: -(WALLT*y)``, WALLT = -cos(angle)
    at angle = 90 (a PARAMETER), as xp-generic callables; PARAMETERs bound at load."""
    import jax.numpy as jnp
    m = read("mound.fe", parameters={"angle": 60})
    c = m.surface.constraints[0]
    assert isinstance(c.formula, XpFunction)
    x, y, z = np.array([0.3, 1.0]), np.array([2.0, -1.0]), np.array([0.5, 0.0])
    np.testing.assert_array_equal(c.formula(x, y, z, np), z)
    w = c.energy(x, y, z, np)
    np.testing.assert_allclose(w[0], np.cos(np.pi / 3) * y, rtol=1e-15)
    assert np.all(w[1] == 0) and np.all(w[2] == 0)
    wj = c.energy(jnp.asarray(x), jnp.asarray(y), jnp.asarray(z), jnp)
    np.testing.assert_allclose(np.asarray(wj[0]), w[0], rtol=1e-15)
    assert c.content is None and c.side == 0


def test_symmetric_content_gravity_and_body_attributes():
    text = ("SYMMETRIC_CONTENT\ngravity_constant 3\n" + _tetra_body("volume 0.5 density 2 "
            "volconst 0.25 lagrange_multiplier 1.5"))
    s = load_datafile(text).surface
    assert s.symmetric_content and s.gravity == 3
    b = s.bodies[0]
    assert (b.target, b.density, b.pressure) == (0.5, 2.0, None)
    assert s.metadata["body_volconst"] == {"body1": 0.25}
    assert s.metadata["body_start_pressure"] == {"body1": 1.5}
    # the unit right tetrahedron (volume 1/6, integral z dV = 1/24), plus VOLCONST
    assert SI.body_volumes(s)[0] == pytest.approx(1 / 6 + 0.25, rel=1e-14)
    assert SI.energy_terms(s)["gravity"] == pytest.approx(3 * 2 / 24, rel=1e-14)


def _tetra_body(attrs):
    return ("vertices\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n"
            "edges\n1 1 2\n2 2 3\n3 3 1\n4 1 4\n5 2 4\n6 3 4\n"
            "faces\n1 -3 -2 -1\n2 1 5 -4\n3 2 6 -5\n4 3 4 -6\n"
            f"bodies\n1 1 2 3 4 {attrs}\n")


def test_a_global_constraint_holds_every_vertex_but_its_energy_no_edge():
    """GLOBAL puts every vertex (the split's centre too) on the constraint; its ENERGY counts on
    no edge that does not list it: Surface Evolver 2.70 gives this square film on ``z = 0``
    with ``e2: x`` the energy 1 (its area; ``integral x dy`` around it would add 1)."""
    text = ("constraint 1 global\nformula: z = 0\nenergy:\ne1: 0\ne2: x\ne3: 0\n"
            "vertices\n1 0 0 0\n2 1 0 0\n3 1 1 0\n4 0 1 0\n"
            "edges\n1 1 2\n2 2 3\n3 3 4\n4 4 1\nfaces\n1 1 2 3 4\n")
    s = load_datafile(text).surface
    assert s.vertex_constraints == ((0,),) * 5 and s.edge_constraints == ((),) * 8
    assert SI.energy(s) == pytest.approx(1.0, rel=REL)


def test_one_sided_constraints_are_walls():
    text = ("constraint 1 nonnegative\nformula: z\nconstraint floor nonpositive\nformula: x - 2\n"
            "vertices\n1 0 0 0 constraint 1 floor\n2 1 0 0\n3 0 1 0\n"
            "edges\n1 1 2 constraint 1\n2 2 3\n3 3 1\nfaces\n1 1 2 3\n")
    m = load_datafile(text)
    s = m.surface
    assert [c.side for c in s.constraints] == [1, -1]
    assert [c.name for c in s.constraints] == ["1", "floor"]
    assert s.vertex_constraints[0] == (0, 1) and s.edge_constraints[0] == (0,)
    assert m.constraint_ids == {1: 0, "floor": 1}


def test_cat_boundary_rings_are_placed_on_their_curves():
    """cat.fe's vertices are given by their parameter on two rings (x3 = +-ZMAX)."""
    m = read("cat.fe")
    s = m.surface
    ring = s.vertices[:12]
    np.testing.assert_allclose(np.hypot(ring[:, 0], ring[:, 1]), 1.5088795, rtol=1e-15)
    np.testing.assert_array_equal(ring[:6, 2], 1.0)
    np.testing.assert_array_equal(ring[6:, 2], -1.0)
    assert s.fixed[:12].all() and not s.fixed[12:].any()
    assert s.metadata["edge_boundary"][:12] == (1,) * 6 + (2,) * 6


def test_read_section_commands_are_parsed_where_the_parser_can():
    """mound.fe's procedures are parsed; cube.fe's gogo2 (``max(vertex, ...)``, an aggregate
    the parser does not read) is left out with a note naming its line, not replaced by the
    empty forward declaration a dump writes before it."""
    assert sorted(read("mound.fe").commands) == ["gogo", "gogo2", "gogo3", "gogo4", "gogo5",
                                                 "re"]
    for name, line in (("cube.fe", 46), ("cube_gogo.dmp", 1251)):
        m = read(name)
        assert "gogo" in m.commands and "gogo2" not in m.commands
        assert any(n.startswith(f"{line}: READ command not parsed") for n in m.notes)


@pytest.mark.parametrize("text, words, line", [
    ("QUADRATIC\n" + _tetra_body("volume 1"), "QUADRATIC", 1),
    ("vertices\n1 0 0 0\n2 1 0 0\n3 0 1 0\nedges\n1 1 2 tension 2\n", "edge TENSION", 6),
    ("vertices\n1 0 0\n", "z", 2),
    ("vertices\n1 0 0 0 wibble\n", "unknown vertex attribute 'wibble'", 2),
    ("constraint 1\nformula: z\nvertices\n1 0 0 0\n2 1 0 0\nedges\n1 1 2 constraint -1\n",
     "negative constraint number", 7),
    ("quantity q energy method edge_length global\n" + _tetra_body("volume 1"),
     "named quantities", 1),
    (_tetra_body("volume 1").replace("1 -3 -2 -1\n", "1 -3 -2 -1 phase 2\n"), "PHASE",
     "phase"),
    (_tetra_body("volume 1 pressure 2"), "both VOLUME and PRESSURE", "pressure"),
    ("SPACE_DIMENSION 2\nSOAPFILM\n", "SOAPFILM in a file that declared a curve problem", 2),
    ("SOAPFILM\nSPACE_DIMENSION 2\n", "SPACE_DIMENSION 2 in the SOAPFILM model", 2),
    ("SOAPFILM\nSURFACE_DIMENSION 1\n", "SURFACE_DIMENSION 1 in a file that declared SOAPFILM",
     2),
    ("SOAPFILM\nSTRING\n", "STRING in a file that declared SOAPFILM", 2),
    ("define edge attribute ang real\nconstraint 1\nformula: z = 0\nenergy:\ne1: -cos(ang)*y"
     "\ne2: 0\ne3: 0\n" + _tetra_body("volume 1"), "'ang' in a constraint energy integrand is "
     "the edge attribute the file DEFINEs", 5),
])
def test_unsupported_input_is_refused_by_name_and_line(text, words, line):
    if isinstance(line, str):          # the line of that word
        line = line_of(text, line)[0]
    with pytest.raises(FeError) as info:
        load_datafile(text)
    e = info.value
    assert words in e.message and (e.path, e.line) == ("<string>", line), str(e)


def test_an_unknown_edge_and_an_open_loop_are_refused_at_their_line():
    base = "vertices\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 1 1 0\nedges\n1 1 2\n2 2 3\n3 3 1\n4 2 4\n"
    with pytest.raises(FeError) as info:
        load_datafile(base + "faces\n1 1 2 7\n")
    e = info.value
    assert "face 1: edge 7 is not defined" in e.message and (e.line, e.column) == (12, 7)
    with pytest.raises(FeError) as info:
        load_datafile(base + "faces\n1 1 2\n")                 # two edges
    assert "expected a closed loop of at least 3 edges" in info.value.message
    with pytest.raises(FeError) as info:
        load_datafile(base + "faces\n1 1 4 -3\n")              # 1->2, 2->4, then 1->3
    e = info.value
    assert "edges do not chain" in e.message and (e.line, e.column) == (12, 8)
    with pytest.raises(FeError) as info:
        load_datafile(base + "5 3 4\nfaces\n1 1 2 5\n")        # 1->2->3->4: not back to 1
    e = info.value
    assert "face 1: the loop does not close: its last edge 5 ends at vertex 4 but edge 1 " \
           "starts at vertex 1" in e.message and (e.line, e.column) == (13, 7)


def test_convex_stays_refused_in_the_string_model():
    with pytest.raises(FeError) as info:
        load_fe("STRING\nconstraint 1 convex\nformula: y\n")
    assert "CONVEX constraints (gap energy) are not supported" in info.value.message
    assert (info.value.line, info.value.column) == (2, 14)


@pytest.mark.parametrize("top, words, where", [
    ("constraint 1 convex\nformula: y\n", "CONVEX constraints", (1, 14)),
    ("constraint 1\nformula: y - G\n", "undefined parameter 'G'", (2, 14)),
    ("boundary 1 parameters 1\nx1: p1\nx2: 0\nx3: 1\n", "x3 formula", (1, 1)),
])
def test_soapfilm_features_read_before_a_late_string_keyword_are_refused(top, words, where):
    """Before STRING the model is open (SOAPFILM reads CONVEX, X3 and G); a STRING below
    them makes it a curve file, which refuses them as before."""
    with pytest.raises(FeError) as info:
        load_fe(top + "STRING\nSPACE_DIMENSION 2\nvertices\n1 0 0\n")
    assert words in info.value.message and (info.value.line, info.value.column) == where


def test_a_free_vertex_on_a_boundary_and_a_constraint_is_refused():
    # a free boundary vertex slides along its curve (its parameter the unknown); one also on a
    # level set is refused, naming the vertex and its line
    text = (SOAP / "cat.fe").read_text().replace(
        "2    pi/3  boundary 1   fixed", "2    pi/3  boundary 1 constraint 1").replace(
        "vertices   //", "constraint 1\nformula: z = 1\n\nvertices   //")
    with pytest.raises(FeError) as info:
        load_datafile(text)
    assert "vertex 2 is free on BOUNDARY 1 and on a constraint" in info.value.message
    assert info.value.line == line_of(text, "2    pi/3  boundary 1")[0]


def test_load_fe_and_lisfem_run_refuse_a_soapfilm_file_clearly(tmp_path):
    with pytest.raises(FeError) as info:
        load_fe(SOAP / "mound.fe")
    assert "load_fe reads string-model files only" in info.value.message
    # lisfem run solves SOAPFILM files (tests/test_soapfilm_run.py); a wall's CONTENT counts
    # on the edges listed with it (tests/test_surface_walls_angles.py), but on a GLOBAL wall,
    # where Surface Evolver counts it on no edge, it is refused by the reader, naming the file,
    # the line and the constraint
    wall = tmp_path / "mound_wall.fe"
    wall.write_text((SOAP / "mound.fe").read_text().replace(
        "constraint 1   /* the table top */",
        "constraint 2 global nonnegative\nformula: x3 + 10\ncontent:\nc1: 0\nc2: 0\nc3: x\n\n"
        "constraint 1   /* the table top */"))
    code, out, err = run_cli(["run", str(wall), "-q"])
    assert code == 1 and "constraint 2: ENERGY or CONTENT integrands on a GLOBAL one-sided" in err
    assert "mound_wall.fe:11:" in err and "Traceback" not in err


def test_lisfem_check_prints_what_was_read_and_the_energy():
    code, out, _ = run_cli(["check", str(SOAP / "mound_gogo2.dmp")])
    assert code == 0
    assert "surface model (SOAPFILM, a dump), 214 vertices, 600 edges, 388 facets, 1 bodies, " \
           "1 constraints" in out
    m = re.search(r"energy at load (\S+) \(tension (\S+), gravity (\S+), pressure (\S+), "
                  r"constraint energy (\S+), gap (\S+)\)", out)
    assert m and float(m.group(1)) == pytest.approx(1.8758930817297723, rel=REL)
    assert float(m.group(5)) == pytest.approx(-2.85287714538, rel=1e-11)
    assert re.search(r"relative difference \S+e-1[5-9]", out)
    assert "body body1: 384 facets, volume at load 1.00000000014799" in out
    assert "constraint 1: level set, energy integrand, on 32 vertices and 32 edges" in out
    code, out, _ = run_cli(["check", str(SOAP / "sphere.fe")])
    assert code == 0 and "constraint 1: level set, CONVEX (gap energy), energy integrand, " \
                         "content integrand, on 4 vertices and 4 edges" in out
    code, out, _ = run_cli(["check", str(SOAP / "cube.fe")])
    assert code == 0 and "46: READ command not parsed (not run): expected an expression" in out


def test_check_of_a_soapfilm_file_does_not_import_jax():
    """sphere.fe (gap energy: its normals by the expression's own derivative) and a dump."""
    files = [str(SOAP / "sphere.fe"), str(SOAP / "mound_gogo2.dmp")]
    code = ("import sys; from lisfem.cli import main; "
            f"rc = main(['check', *{files!r}]); "
            "assert rc == 0; assert 'jax' not in sys.modules, 'jax imported'")
    r = run_python("-c", code, timeout=120)
    assert r.returncode == 0, r.stderr


def test_an_integrand_not_finite_at_load_is_an_error_naming_it(tmp_path):
    text = ("constraint 1\nformula: z = 0\nenergy:\ne1: log(y)\ne2: 0\ne3: 0\n"
            "vertices\n1 0 0 0 constraint 1\n2 1 0 0 constraint 1\n3 0 1 0\n"
            "edges\n1 1 2 constraint 1\n2 2 3\n3 3 1\nfaces\n1 1 2 3\n")
    s = load_datafile(text).surface
    with pytest.raises(ValueError, match="constraint 1: its energy integrand is not finite "
                                         "on edge 0"):
        SI.energy(s)
    path = tmp_path / "log.fe"
    path.write_text(text)
    code, out, _ = run_cli(["check", str(path)])
    assert code == 1 and "cannot be evaluated: constraint 1" in out


def test_string_files_are_still_read_by_the_string_reader():
    """A file that declares a curve problem stays in the string model; one that declares
    nothing is Surface Evolver's default, SOAPFILM."""
    m = load_datafile("STRING\nvertices\n1 0 0 0 fixed\n2 1 0 0 fixed\nedges\n1 1 2\n")
    assert m.scene.model == "string"
    m = load_datafile("vertices\n1 0 0 0 fixed\n2 1 0 0 fixed\n3 0 1 0\n"
                      "edges\n1 1 2\n2 2 3\n3 3 1\nfaces\n1 1 2 3\n")
    assert isinstance(m, SurfaceFile) and m.surface.total_area() == pytest.approx(0.5)


def test_mutated_soapfilm_files_raise_only_feerror():
    """The reader's contract on damaged input: a Surface or an FeError naming the file and
    line, never another exception (300 mutants of the fixtures, seed 7)."""
    sources = [(SOAP / n).read_text() for n in ("mound.fe", "cube.fe", "cat.fe",
                                                "soap_box.fe", "split_faces.fe")]
    rng = random.Random(7)
    words = ["-", "{", "}", ":=", "\n", "x", "z", "vertices", "edges", "faces", "bodies", "read",
             "constraint 1", "constraint 9", "fixed", "volume", "tension", "pressure",
             "energy:", "content:", "e2:", "c1:", "boundary 1", "SOAPFILM", "STRING", "99",
             "-1", "0", "1e308", "color red", "original"]
    outcomes = {"ok": 0, "FeError": 0}
    for _ in range(300):
        text = mutant(sources, words, rng)
        try:
            m = load_datafile(text)
        except FeError as exc:
            assert str(exc).startswith("<string>:"), str(exc)
            outcomes["FeError"] += 1
            continue
        outcomes["ok"] += 1
        if isinstance(m, SurfaceFile):
            try:
                values = [SI.energy(m.surface), *SI.body_volumes(m.surface)]
            except ValueError as exc:        # an integrand not finite there: said, by name
                assert "integrand is not finite on edge" in str(exc), str(exc)
                continue
            assert np.all(np.isfinite(values)), text
    assert outcomes["ok"] > 0 and outcomes["FeError"] > 0


@pytest.mark.evolver
@pytest.mark.parametrize("name", sorted(READ))
def test_counts_and_energies_match_surface_evolver_live(name):
    """The numbers of READ, measured again with the installed Surface Evolver."""
    cmd = ('printf "E %d\\n", vertex_count; printf "E %d\\n", edge_count; '
           'printf "E %d\\n", facet_count; printf "E %d\\n", body_count; '
           'printf "E %.17g\\n", total_energy')
    nv, ne, nf, nb, energy, _ = READ[name]
    got = evolver_numbers(SOAP / name, cmd)
    assert got[:4] == [nv, ne, nf, nb]
    assert got[4] == pytest.approx(energy, rel=REL)
    s = read(name).surface
    assert SI.energy(s) == pytest.approx(got[4], rel=REL)
