"""Outputs of the surface model (issue 33 item 6, lisfem/io/surface_export.py): the VTU of
triangles read back with meshio, the JSON of a SurfaceSolution and of solve_with_error's estimate
(numbers with error bars, the levels), the 3D view read from the matplotlib Figure, and the 2D
entry points' dispatch. The solutions: the free bubble from the crude cube (24, 96, 384 facets)
and mound.fe's open cube at 90 degrees (20, 80 facets)."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.io import export, scene_plot, surface_export as se

from helpers import run_python

meshio = pytest.importorskip("meshio")


def sphere(volume):
    """Exact area (= energy, tension 1) and pressure 2/R of the sphere of ``volume``."""
    R = (3.0 * volume / (4.0 * math.pi)) ** (1.0 / 3.0)
    return 4.0 * math.pi * R ** 2, 2.0 / R


def hemisphere(volume):
    """Exact energy of the 90 degree cap on a plane: the free area 2 pi R^2 (the wetted area's
    energy is 0 at 90 degrees)."""
    R = (3.0 * volume / (2.0 * math.pi)) ** (1.0 / 3.0)
    return 2.0 * math.pi * R ** 2


@pytest.fixture(scope="module")
def bubble_estimate():
    return lisfem.solve_with_error(lisfem.free_bubble("surface", resolution=1))


@pytest.fixture(scope="module")
def mound():
    from lisfem.mesh.start_shapes import open_cube
    sol = lisfem.minimize(replace(open_cube(angle_deg=90.0), metadata={"refinements": 1}))
    assert sol.success, sol.message
    return sol


def _boundary_vertices(triangles):
    """Vertices on edges that belong to one triangle only (the open surface's rim)."""
    count = {}
    for t in np.asarray(triangles).tolist():
        for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            key = (min(a, b), max(a, b))
            count[key] = count.get(key, 0) + 1
    return sorted({v for e, c in count.items() if c == 1 for v in e})


# ----------------------------------------------------------------------------- VTU


def test_vtu_of_the_bubble_reads_back(tmp_path, bubble_estimate):
    sol = bubble_estimate.solution
    path = tmp_path / "bubble.vtu"
    export.write_vtk(path, sol)                     # the 2D entry point dispatches here
    m = meshio.read(path)
    s = sol.scene
    assert [c.type for c in m.cells] == ["triangle"]
    tri = m.cells[0].data
    assert tri.shape == (384, 3)
    assert np.array_equal(tri, s.facet_vertices)
    assert np.array_equal(m.points, s.vertices)     # binary VTU: the float64 bits themselves
    assert np.array_equal(m.cell_data["interface"][0], np.zeros(384))
    assert np.array_equal(m.cell_data["tension"][0], np.ones(384))
    assert np.array_equal(m.cell_data["body_side"][0], np.ones(384))
    assert np.array_equal(m.cell_data["body_side_bubble"][0], np.ones(384))
    assert np.array_equal(m.point_data["fixed"], np.zeros(s.n_vertices))
    assert np.array_equal(m.point_data["constraint_mask"], np.zeros(s.n_vertices))
    assert {k: v.tolist() for k, v in m.field_data.items()} == {"surface": [0]}
    # the triangles as read enclose the body's volume with outward normals (the tetrahedra to
    # the origin, another formula than the solver's z n_z field; measured difference 0, the
    # bound allows for round-off)
    p = m.points[tri]
    vol = np.einsum("fi,fi->f", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0
    assert abs(vol - sol.volumes["bubble"]) < 1e-13 * math.pi


def test_vtu_of_the_drop_marks_the_contact_line(tmp_path, mound):
    path = tmp_path / "mound.vtu"
    se.save(path, mound)
    m = meshio.read(path)
    tri = m.cells[0].data
    assert tri.shape == (80, 3)
    rim = _boundary_vertices(tri)                   # from the triangles alone
    assert len(rim) == 8
    on = np.flatnonzero(m.point_data["constraint_mask"] & 1).tolist()
    assert on == rim
    assert np.flatnonzero(m.point_data["n_constraints"]).tolist() == rim
    assert np.max(np.abs(m.points[rim, 2])) < 1e-9  # on the plane z = 0
    assert m.field_data["constraint z = 0"].tolist() == [0]
    assert np.array_equal(m.cell_data["body_side_1"][0], np.ones(80))


# ----------------------------------------------------------------------------- JSON


def test_json_of_the_estimate_has_errors_that_cover_the_sphere(tmp_path, bubble_estimate):
    est = bubble_estimate
    path = tmp_path / "bubble.json"
    se.save(path, est)
    d = json.loads(path.read_text())
    E, P = sphere(math.pi)
    b = d["bodies"]["bubble"]
    assert d["estimated"] is True and d["success"] is True
    # measured: energy 10.372399 +- 3.4e-3 (true error 9.1e-4), pressure 2.2010915 +- 7.2e-4
    # (true error 1.9e-4): the bars cover the truth and are 3.7 times it (2A = 3PV)
    for value, error, exact in ((d["energy"], d["energy_error"], E),
                                (b["pressure"], b["pressure_error"], P)):
        assert abs(value - exact) <= error <= 6.0 * abs(value - exact)
    assert abs(b["volume"] - math.pi) <= b["volume_error"] <= 1e-12 * math.pi
    assert b["target"] == pytest.approx(math.pi, rel=1e-15)
    assert [lv["facets"] for lv in d["levels"]] == [24, 96, 384]
    assert d["accuracy"]["level_facets"] == [24, 96, 384]
    assert d["accuracy"]["level_errors"][-1]["energy"] == d["energy_error"]
    assert d["estimates"]["energy"]["finest"] == d["levels"][-1]["energy"]
    # the bubble kind's measures on a surface (lisfem.exact.surface_measure): volume and area
    assert set(d["estimates"]) == {"energy", "pressure_bubble", "enclosed_volume",
                                   "surface_area"}
    # the finest level's own error bar covers the truth too
    fin = d["estimates"]["energy"]
    assert abs(fin["finest"] - E) <= fin["finest_error"]
    assert d["units"] == {}                          # no angle in this record
    assert len(d["mesh"]["facets"]) == 384 and len(d["mesh"]["vertices"]) == d["n_vertices"]
    assert d["area"] == pytest.approx(d["levels"][-1]["energy"], rel=1e-14)  # tension 1


def test_json_of_a_solution_has_no_made_up_errors(tmp_path, mound):
    d = se.surface_result_dict(mound)
    assert d["estimated"] is False
    assert d["energy"] == mound.energy and d["energy_error"] is None
    body = d["bodies"]["1"]
    assert body["pressure_error"] is None            # one solve: no estimate, not a zero
    assert abs(body["volume"] - 1.0) <= body["volume_error"] + 1e-300
    assert body["volume_error"] <= 1e-12
    assert [lv["facets"] for lv in d["levels"]] == [20, 80]
    # an inscribed polyhedron is admissible: every level above the exact cap
    assert all(lv["energy"] > hemisphere(1.0) for lv in d["levels"])
    assert [lv["pressures"]["1"] for lv in d["levels"]][-1] == body["pressure"]
    assert d["parameters"] == {"angle": 90.0}
    path = tmp_path / "mound.json"
    export.write_json(path, export.result_dict(mound.scene, energy=mound.energy,
                                               pressures=dict(mound.pressures),
                                               solution=mound))
    back = json.loads(path.read_text())
    assert back["units"] == {"parameters.angle": "degree"}
    assert back["energy"] == d["energy"] and back["levels"] == d["levels"]


def test_json_of_a_bare_surface_is_refused(tmp_path):
    s = lisfem.free_bubble("surface", resolution=1)
    with pytest.raises(TypeError, match="SurfaceSolution"):
        export.result_dict(s, energy=1.0, pressures={})
    with pytest.raises(TypeError, match="SurfaceSolution"):
        se.save(tmp_path / "x.json", s)
    with pytest.raises(TypeError, match="Surface"):
        se.surface_of(lisfem.free_bubble("string", resolution=8))


# ----------------------------------------------------------------------------- figures


def _two_interfaces(sol):
    """The bubble's mesh with its upper facets named "top", the rest "bottom"."""
    s = sol.scene
    up = s.vertices[s.facet_vertices][:, :, 2].mean(axis=1) > 0
    return replace(s, facet_interface=up.astype(int), interface_names=("bottom", "top"))


def test_figure_has_title_legend_and_equal_axes(bubble_estimate):
    import matplotlib
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    before = dict(matplotlib.rcParams)
    s = _two_interfaces(bubble_estimate.solution)
    ax = se.plot_surface(s, names={"top": "upper half"})
    assert dict(matplotlib.rcParams) == before
    assert ax.get_title() == "Free bubble, 3D surface model, 384 facets\nvolume = $3.142$, " \
                             "tension = $1$"
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["bottom", "upper half"]
    polys = [c for c in ax.collections if isinstance(c, Poly3DCollection)]
    faces = {c.get_label(): len(c.get_facecolor()) for c in polys}
    top = int(np.sum(s.facet_interface == 1))
    assert faces == {"bottom": 384 - top, "upper half": top} and 0 < top < 384
    spans = [np.ptp(lim) for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())]
    # equal axes: the three spans are 2 * half of one number (mid +- half: equal up to the
    # subtractions' round-off, 1e-16 relative)
    assert spans[1] == pytest.approx(spans[0], rel=1e-12)
    assert spans[2] == pytest.approx(spans[0], rel=1e-12)
    aspect = np.asarray(ax.get_box_aspect())
    assert aspect[0] == aspect[1] == aspect[2]
    one = se.plot_surface(bubble_estimate.solution)
    assert one.get_legend() is None                  # one interface: nothing to tell apart


@pytest.mark.parametrize("suffix", [".png", ".pdf", ".svg"])
def test_figure_files(tmp_path, mound, suffix):
    path = tmp_path / f"mound{suffix}"
    scene_plot.save_scene(path, mound)               # the 2D entry point dispatches here
    head = path.read_bytes()[:8]
    assert {".png": head.startswith(b"\x89PNG"), ".pdf": head.startswith(b"%PDF"),
            ".svg": b"<?xml" in head or b"<svg" in head}[suffix]
    if suffix == ".svg":
        text = path.read_text()
        assert "Surface, 3D surface model, 80 facets" in text     # text kept as text


def test_figure_errors(tmp_path, mound):
    with pytest.raises(ValueError, match="unknown image format|unknown mesh format"):
        se.save(tmp_path / "x.nope", mound)
    from lisfem.io.figure_style import new_figure
    flat = new_figure().subplots()
    with pytest.raises(ValueError, match="3D axes"):
        se.plot_surface(mound, flat)


def test_clean_process_agg_no_pyplot(tmp_path):
    """A fresh interpreter: the view is written, pyplot never imported."""
    out = tmp_path / "bubble.png"
    code = ("import sys, lisfem\n"
            "from lisfem.io.surface_export import save_surface\n"
            "save_surface(sys.argv[1], lisfem.free_bubble('surface', resolution=0))\n"
            "print('pyplot' if 'matplotlib.pyplot' in sys.modules else 'no-pyplot')")
    res = run_python("-c", code, str(out), check=True)
    assert res.stdout.split() == ["no-pyplot"]
    assert out.read_bytes().startswith(b"\x89PNG")


def test_json_accuracy_block_with_a_target():
    """With ``accuracy=1e-3`` the three levels already meet it (energy error 3.4e-3 against a
    tolerance of 1.04e-2): the record says so, with the tolerances used."""
    est = lisfem.solve_with_error(lisfem.free_bubble("surface", resolution=1), accuracy=1e-3)
    d = se.surface_result_dict(est, mesh=False)
    acc = d["accuracy"]
    assert acc["mode"] == "target" and acc["target"] == 1e-3 and acc["met"] is True
    assert acc["reason"] is None and acc["missed"] == {}
    assert acc["tolerances"]["energy"] == pytest.approx(1e-3 * abs(d["energy"]), rel=1e-12)
    assert d["energy_error"] <= acc["tolerances"]["energy"]
    assert "mesh" not in d
