"""The .fe reader: scenes from genuine and small Surface Evolver datafiles, conventions, errors."""

import json
import math
import os

import numpy as np
import pytest

from lisfem.evolver import FeError, load_fe
from lisfem.model.integrals import body_volumes, energy

from helpers import fe_error, line_of

HERE = os.path.dirname(__file__)
FILES = os.path.join(HERE, "fe_files")
RECORDED = json.load(open(os.path.join(FILES, "recorded_se.json")))


@pytest.mark.parametrize("name", sorted(RECORDED["files"]))
def test_initial_energy_and_volume_match_surface_evolver(name):
    """Unrefined, unevolved: SE's `print total_energy` and `body[1].volume` on load."""
    rec = RECORDED["files"][name]["initial"]
    m = load_fe(os.path.join(FILES, name))
    assert energy(m.scene) == pytest.approx(rec["total_energy"], rel=1e-13)
    assert body_volumes(m.scene)["body1"] == pytest.approx(rec["volume"], rel=1e-13)
    assert m.scene.body("body1").target == pytest.approx(rec["target"], rel=1e-13)
    assert m.scene.n_vertices == rec["vertex_count"]


def test_slidestr_structure():
    m = load_fe(os.path.join(FILES, "slidestr.fe"))
    s = m.scene
    assert s.model == "string"
    assert m.parameters == {"steep": 0.5, "sharp": 0.1}
    assert s.gravity == 1.0                       # GRAVITY_CONSTANT defaults to 1 in SE
    assert s.body("body1").density == 1.0
    assert m.body_ids == {1: "body1"}
    assert m.vertex_ids == {k: k - 1 for k in range(1, 8)}
    assert s.fixed.tolist() == [False] * 4 + [True] * 3
    assert s.vertex_constraints[0] == (0,) and s.vertex_constraints[4] == (1,)
    # projected onto STEEP*x + x*y = SHARP at load, exactly as SE's `list vertices` shows
    np.testing.assert_allclose(s.vertices[0], [0.037037037037037, 2.2], rtol=1e-13)
    np.testing.assert_allclose(s.vertices[5], [0.15619358191984, 0.140231171926902], rtol=1e-12)
    np.testing.assert_allclose(s.vertices[6], [1.36704340253203, -0.426849433006457],
                               rtol=1e-12)
    # the facet 1 2 3 is not closed: its content comes from constraint 1 at its two ends
    (pt,) = s.point_terms
    assert pt.body == "body1" and pt.vertices == (0, 1) and pt.weights == (1.0, -1.0)
    assert tuple(s.edge_fixed) == (False, False, False, True, True)
    assert s.edge_constraints[3] == (1,)
    assert set(m.commands) == {"gogo"} and m.read_commands == ()


def test_parameter_override_changes_projection_and_content():
    a = load_fe(os.path.join(FILES, "slidestr.fe"))
    b = load_fe(os.path.join(FILES, "slidestr.fe"), parameters={"SHARP": 0.2})
    assert b.parameters["sharp"] == 0.2
    assert b.scene.vertices[0, 0] == pytest.approx(0.2 / 2.7)
    assert body_volumes(a.scene)["body1"] != body_volumes(b.scene)["body1"]


def test_unknown_parameter_override_is_an_error():
    with pytest.raises(FeError, match="no such PARAMETER"):
        load_fe(os.path.join(FILES, "bubble.fe"), parameters={"nonesuch": 1})


def test_sessile_drop_constraint_energy_convention():
    m = load_fe(os.path.join(FILES, "sessile2d.fe"))
    s = m.scene
    e1, e2 = s.point_terms
    assert e1.body is None and e1.vertices == (0,) and e1.weights == (1.0,)
    assert e2.body is None and e2.vertices == (8,) and e2.weights == (1.0,)
    # wetting energy -cos(60 deg) * (xR - xL) = -1 for contact points at x = +-1
    wet = energy(s) - float(np.dot(s.tensions, np.hypot(*np.diff(s.vertices, axis=0).T)))
    assert wet == pytest.approx(-1.0, abs=1e-12)
    assert [type(c).__name__ for c in m.read_commands] == ["Toggle"]


# --- conventions measured with `evolver` (see lisfem/evolver/datafile.py docstring) -----------

HEAD = """STRING
SPACE_DIMENSION 2
constraint 1
formula: y = 0
{extra}
vertices
1 1 0 constraint 1 {v1}
2 0 1 {v2}
3 -1 0 {v3}
4 3 0 constraint 1
edges
1 1 2
2 2 3
"""


def _energy_file(edges, v1=""):
    return HEAD.format(extra="energy:\ne1: x + 5", v1=v1, v2="", v3="constraint 1") \
        .replace("edges\n1 1 2\n2 2 3\n", "edges\n" + edges)


@pytest.mark.parametrize("edges, v1, se_energy", [
    # (edges, vertex-1 flags, SE 2.70 `print total_energy`)
    ("1 2 1\n2 2 3\n", "", 20.8284271247462),
    ("1 1 2\n2 2 3\n3 4 2\n", "", 20.8284271247462 + math.sqrt(10)),
    ("1 1 2\n2 2 3\n", "fixed", 20.8284271247462),
])
def test_constraint_energy_every_vertex_weight_one(edges, v1, se_energy):
    m = load_fe(_energy_file(edges, v1))
    assert energy(m.scene) == pytest.approx(se_energy, rel=1e-13)


@pytest.mark.parametrize("face, body, v2, v3, se_volume", [
    # SE 2.70 `print body[1].volume` with c1: x + 5 on constraint 1 (y = 0)
    ("1 2", "1", "", "", -5.0),
    ("1 2", "1", "", "constraint 1", -1.0),
    ("-2 -1", "1", "", "constraint 1", 1.0),
    ("1 2", "-1", "", "constraint 1", 1.0),
    ("1 2", "1", "constraint 1", "constraint 1", -2.0),   # vertex 2 projected to (0, 0)
    ("1 2", "1", "", "constraint 1 fixed", -1.0),
])
def test_constraint_content_head_plus_tail_minus(face, body, v2, v3, se_volume):
    text = HEAD.format(extra="content:\nc1: x + 5", v1="", v2=v2, v3=v3)
    text += f"faces\n1 {face}\nbodies\n1 {body} volume 1\n"
    m = load_fe(text)
    assert body_volumes(m.scene)["body1"] == pytest.approx(se_volume, abs=1e-13)


# --- lexical features ----------------------------------------------------------------------

def test_comments_defines_splices_case_and_separators():
    text = """// a comment
    string /* block
    comment */ Space_Dimension 2
    #define WIDTH 2*half
    parameter half = 0.5
    Constraint 1 Formula: y = 0
    VERTICES
    1, WIDTH, 0; constraint 1   // commas and semicolons are white space
    2 \\
      0 1
    3 -WIDTH 0 CONSTRAINT 1
    Edges
    1 1 2 TENSION 2
    2 2 3 density 3
    FACETS
    1 1 2
    bodies
    1 1 volume 1.5 density 0
    read
    hessian_normal off; { g 10; V } 40
    """
    m = load_fe(text)
    np.testing.assert_allclose(m.scene.vertices, [[1, 0], [0, 1], [-1, 0]])
    np.testing.assert_allclose(m.scene.tensions, [2, 3])
    assert m.scene.gravity == 0.0     # no body has a density
    assert [type(c).__name__ for c in m.read_commands] == ["Toggle", "Block"]


def test_global_constraint_applies_to_all_vertices():
    m = load_fe("STRING\nSPACE_DIMENSION 2\nconstraint 1 global\nformula: x^2 + y^2 = 4\n"
                "vertices\n1 1 0\n2 0 3\nedges\n1 1 2\n")
    np.testing.assert_allclose(np.hypot(*m.scene.vertices.T), [2, 2], rtol=1e-14)
    assert m.scene.vertex_constraints == ((0,), (0,))


def test_volconst_and_interfaces_and_landmarks():
    m = load_fe("STRING\nSPACE_DIMENSION 2\nvertices\n1 0 0 landmark left\n2 1 0\n3 1 1\n"
                "edges\n1 1 2 interface wg\n2 2 3 interface og\n3 3 1\nfaces\n1 1 2 3\n"
                "bodies\n1 1 volume 2 volconst 0.25\n")
    assert body_volumes(m.scene)["body1"] == pytest.approx(0.5 + 0.25)
    assert m.scene.interface_names == ("wg", "og", "default")
    assert m.scene.edge_interface.tolist() == [0, 1, 2]
    assert m.scene.landmarks == {"left": 0}


AXI = """// lisfem extension: an axisymmetric spherical cap generating curve
AXISYMMETRIC
PARAMETER RR = 1
constraint 1 formula: x = 0     // the axis
constraint 2 formula: y = 0     // the substrate
  energy: e1: -0.5*pi*x^2       // (sigma_SL - sigma_SV) * wetted disc area
vertices
1 RR 0 constraint 2
2 RR*cos(pi/4) RR*sin(pi/4)
3 0 RR constraint 1
edges
1 1 2
2 2 3
faces
1 1 2
bodies
1 1 volume 2*pi/3
"""


def test_axisymmetric_extension():
    m = load_fe(AXI)
    s = m.scene
    assert s.model == "axisymmetric"
    # swept area of the two frusta + wetting energy
    r, z = s.vertices.T
    frusta = sum(math.pi * (r[i] + r[i + 1]) * math.hypot(r[i + 1] - r[i], z[i + 1] - z[i])
                 for i in range(2))
    assert energy(s) == pytest.approx(frusta - 0.5 * math.pi)
    assert body_volumes(s)["body1"] > 0


def test_axisymmetric_negative_radius():
    with pytest.raises(FeError) as exc:
        load_fe(AXI.replace("3 0 RR constraint 1", "3 -0.5 RR"))
    e = exc.value
    assert (e.line, e.column) == (10, 3) and "negative radius" in e.message


# --- errors: one message with file, line, column and what was expected ----------------------

BUB = open(os.path.join(FILES, "bubble.fe")).read()


@pytest.mark.parametrize("old, new, needle, words", [
    ("SPACE_DIMENSION 2", "SPACE_DIMENSION 2\nFROBNICATE 3", "FROBNICATE", "unknown keyword"),
    ("4  4 1", "4  4 9", "9", "vertex 9 is not defined"),
    ("3  3 4\n", "3  3 4\n3  4 1\n", "3  4 1", "duplicate edge number 3"),
    ("2  1 0", "1  1 0", "1  1 0", "duplicate vertex number 1"),
    ("1  1 2 3 4", "1  1 3 2 4", "3 2 4", "do not chain"),
    ("1  1 2 3 4", "1  1 2 3 7", "7", "edge 7 is not defined"),
    ("1  1  volume 1", "1  volume 1", "1  volume 1", "needs a face"),
    ("3  1 1", "3  1 abc", "abc", "non-numeric y coordinate"),
    ("3  1 1", "3  1 1 + wobble", "wobble", "undefined parameter 'wobble'"),
    ("1  1  volume 1", "1  1  volume 2*w", "w", "undefined parameter 'w'"),
    ("1  1  volume 1", "1  1  volume 1 pressure 2", "pressure", "both VOLUME and PRESSURE"),
    ("1  1  volume 1", "1  2  volume 1", "2  volume", "face 2 is not defined"),
    ("SPACE_DIMENSION 2", "SURFACE_DIMENSION 2", "2", "SURFACE_DIMENSION 2 is not supported"),
    ("SPACE_DIMENSION 2", "SPACE_DIMENSION 4", "4", "SPACE_DIMENSION 4 is not supported"),
    ("3  1 1", "3  1 1 2", "2", "2 coordinates"),
    ("1  1 2\n", "1  1 2 tension\n", "\n", "tension value"),
])
def test_error_messages(old, new, needle, words):
    text = BUB.replace(old, new, 1)
    assert text != BUB
    e = fe_error(text)
    assert words in e.message, e.message
    assert e.path == "<string>"
    assert str(e).startswith(f"<string>:{e.line}:{e.column}: ")
    if needle != "\n":
        new_line = text.splitlines()[e.line - 1]
        line_no, _ = line_of(text, new.splitlines()[-1] if "\n" not in needle else needle)
        assert needle in new_line
        assert e.line == line_no


def test_error_positions_exact(tmp_path):
    p = tmp_path / "bad.fe"
    p.write_text("STRING\nSPACE_DIMENSION 2\nvertices\n1 0 0\n2 1 0\nedges\n1 1 2\n2 2 5\n")
    with pytest.raises(FeError) as exc:
        load_fe(str(p))
    e = exc.value
    assert (e.path, e.line, e.column) == (str(p), 8, 5)
    assert str(e) == f"{p}:8:5: vertex 5 is not defined: expected a vertex number from the " \
                     f"VERTICES section"


def test_formula_that_does_not_parse():
    e = fe_error("STRING\nSPACE_DIMENSION 2\nconstraint 1\nformula: x^2 + * y\nvertices\n1 0 0\n")
    assert (e.line, e.column) == (4, 16) and "expected an expression" in e.message
    e = fe_error("STRING\nSPACE_DIMENSION 2\nconstraint 1\nformula: x + qq\nvertices\n1 0 0\n")
    assert (e.line, e.column) == (4, 14) and "undefined parameter 'qq'" in e.message


def test_undefined_constraint_and_unsupported_features():
    e = fe_error("STRING\nSPACE_DIMENSION 2\nvertices\n1 0 0 constraint 4\n")
    assert (e.line, e.column) == (4, 18) and "constraint 4 is not defined" in e.message
    for text, words in [("SOAPFILM\n", "SOAPFILM"), ("STRING\nquantity q energy method x\n",
                                                       "METHOD x is not supported"),
                        ("STRING\nconstraint 1 nonnegative formula: y\nenergy:\ne1: x\n", "one-sided"),
                        ("STRING\nvertices\n1 0 0\n2 1 0\nedges\n1 1 2\nfaces\n1 1\nbodies\n1 1\n",
                         "neither VOLUME nor PRESSURE")]:
        assert words in fe_error(text).message


def test_missing_file():
    with pytest.raises(FeError, match="cannot read file"):
        load_fe("/nonexistent/dir/x.fe")


def test_three_coordinates_without_space_dimension_are_se_default():
    """Surface Evolver's default SPACE_DIMENSION is 3 (its popstr.fe example): a file with
    three coordinates per vertex in one coordinate plane is read as a plane problem
    (tests/test_fe_plane.py); one vertex with a missing z is an error at that vertex."""
    m = load_fe("STRING\nvertices\n1 0 0 0 fixed\n2 1 0 0 fixed\nedges\n1 1 2\n")
    assert m.scene.metadata["plane"] == "xy (z = 0)"
    e = fe_error("STRING\nvertices\n1 0 0 0 fixed\n2 1 0 fixed\nedges\n1 1 2\n")
    assert "vertex 2 has 2 coordinates" in e.message and (e.line, e.column) == (4, 7)
