"""Planar files in 3D coordinates (lisfem/evolver/plane.py): Surface Evolver's popstr.fe runs as a
plane problem, its energy agreeing with Surface Evolver's; 3D-only features are refused by name
and line."""

import io
import math
from pathlib import Path

import numpy as np
import pytest

from lisfem.evolver import FeError, execute, load_fe
from lisfem.evolver.engine import Engine
from lisfem.model.integrals import body_volumes, energy

from helpers import evolver_numbers, fe_error, square_fe

POPSTR = Path("/usr/share/doc/evolver/examples/popstr.fe")
needs_popstr = pytest.mark.skipif(not POPSTR.exists(), reason="no Surface Evolver examples")


def _popstr_moved(tmp_path):
    """popstr.fe with its free vertex moved off the equilibrium (0.5, 0, 0.5)."""
    text = POPSTR.read_text().replace("5   0.5 0.0 0.5", "5   0.3 0.0 0.8")
    assert "0.3 0.0 0.8" in text
    p = tmp_path / "popstr_moved.fe"
    p.write_text(text)
    return p


@needs_popstr
def test_popstr_is_a_plane_problem_and_o_is_refused_by_name():
    m = load_fe(POPSTR)
    assert m.scene.metadata["plane"] == "xz (y = 0)"
    np.testing.assert_array_equal(m.scene.vertices, [[0, 0], [1, 0], [1, 1], [0, 1],
                                                     [0.5, 0.5]])
    eng = Engine(m.scene)
    with pytest.raises(FeError) as exc:
        execute(m, "gogo", eng, io.StringIO())        # gogo := { o; g 5 }
    e = exc.value
    assert "'o' (vertex popping) is not supported" in e.message
    assert (e.line, e.column) == (22, 11) and e.path == str(POPSTR)


@needs_popstr
def test_popstr_gogo_without_o_reaches_the_steiner_point(tmp_path):
    """From a moved free vertex, ``g 5`` (gogo minus o) gives the exact minimum 2 sqrt 2: the
    four edges meet at the centre (the 4-valent vertex is not popped)."""
    m = load_fe(_popstr_moved(tmp_path))
    eng = Engine(m.scene)
    out = io.StringIO()
    execute(m, "g 5; print total_energy", eng, out)
    assert abs(eng.total_energy - 2 * math.sqrt(2)) < 1e-12     # measured 4e-16
    np.testing.assert_allclose(eng.scene.vertices[4], [0.5, 0.5], atol=1e-9)


@needs_popstr
@pytest.mark.evolver
def test_popstr_energy_agrees_with_surface_evolver(tmp_path):
    """The same mesh: Surface Evolver's total energy at load and after ``g 5`` is lisfem's."""
    path = _popstr_moved(tmp_path)
    m = load_fe(path)
    se_start = evolver_numbers(path, 'printf "E %.17g\\n", total_energy')[0]
    assert abs(se_start - energy(m.scene)) < 1e-14                # measured 0 (round-off)
    se_g5 = evolver_numbers(path, 'g 5\nprintf "E %.17g\\n", total_energy')[0]
    eng = Engine(m.scene)
    execute(m, "g 5", eng, io.StringIO())
    assert abs(se_g5 - eng.total_energy) < 1e-12                  # measured 4e-16


def test_xy_plane_file_with_a_body_is_the_plane_file():
    """A 3D file with z = 2 everywhere and the 2D file of its x y: the same scene, the same
    areas and (after solving) the same energy."""
    two_d = square_fe(tail="faces\n1 1 2 3 4\nbodies\n1 1 volume 1.5")
    three_d = two_d.replace("SPACE_DIMENSION 2", "SPACE_DIMENSION 3")
    for a, b in (("1 0 0\n", "1 0 0 2\n"), ("2 1 0\n", "2 1 0 2\n"), ("3 1 1\n", "3 1 1 2\n"),
                 ("4 0 1\n", "4 0 1 2\n")):
        three_d = three_d.replace(a, b, 1)
    s2, s3 = load_fe(two_d).scene, load_fe(three_d).scene
    assert s3.metadata["plane"] == "xy (z = 2)"
    np.testing.assert_array_equal(s2.vertices, s3.vertices)
    assert body_volumes(s3) == body_volumes(s2)


def test_constraints_use_the_planes_coordinates():
    """In the xz plane a constraint ``z = 0.25`` is lisfem's ``y = 0.25``, and the dropped
    ``y`` is the plane's constant."""
    m = load_fe("STRING\nconstraint 1 formula: z = 0.25 + y\nvertices\n1 0 3 0 constraint 1\n"
                "2 1 3 1\nedges\n1 1 2\n")
    assert m.scene.metadata["plane"] == "xz (y = 3)"
    np.testing.assert_allclose(m.scene.vertices[0], [0, 3.25], atol=1e-14)


def test_three_d_only_features_are_refused_by_name_and_line():
    e = fe_error("STRING\nSPACE_DIMENSION 3\nvertices\n1 0 0 0\n2 1 0 0\n3 1 1 1\nedges\n1 1 2\n"
                 "2 2 3\n")
    assert "a space curve" in e.message and "vertex 3" in e.message and e.line == 6
    e = fe_error("STRING\nSPACE_DIMENSION 3\nvertices\n1 0 0\n")
    assert "vertex 1 has 2 coordinates" in e.message and e.line == 4
    e = fe_error("STRING\nSPACE_DIMENSION 2\nMETRIC\n1 0\n0 1\nvertices\n1 0 0\n")
    assert "METRIC" in e.message and e.line == 3
    e = fe_error("STRING\nvertices\n1 0 0 0\n2 1 0 1\nedges\n1 1 2\nfaces\n1 1\nbodies\n"
                 "1 1 volume 1\n")
    assert "xz plane" in e.message and e.line == 10
