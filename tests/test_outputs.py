"""Results that explain themselves (docs/outputs.md): short reprs of the five result types, the
VTU file (interface names, no degenerate cell at the axis), values with errors as
``uncertainties`` numbers.

The reprs are checked for what they must show (the key numbers, printed by ``numfmt`` from the
object's own fields) and for their length; the VTU's surface against the closed-form area of the
revolved polyline's planar cells; the uncertainties export against the estimates and, for a fit,
against the covariance's own linear algebra."""

import math
import sys

import numpy as np
import pytest

import lisfem
from lisfem.io.export import write_vtk
from lisfem.model import numfmt
from lisfem.studies.fitting import FitResult
from lisfem.studies.line_sweep import SweepResult

d = np.radians
LIS = dict(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15), theta_og_cb=d(15),
           droplet_volume=1.0, oil_volume=2e-3)


@pytest.fixture(scope="module")
def est():
    """The 2D LIS droplet coarse to fine (8, 16, 32 edges), with sensitivities and their errors."""
    return lisfem.solve_with_error(lisfem.lis_droplet("string", **LIS, resolution=32),
                                   sensitivities=["oil_volume", "theta_ow_cb"])


@pytest.fixture(scope="module")
def sweep():
    return lisfem.sweep(lisfem.sessile_drop, "volume", [0.5, 1.0, 1.5],
                        fixed=dict(model="string", resolution=16))


# --- reprs -----------------------------------------------------------------------------------------

def test_solution_repr_is_short_and_shows_the_key_numbers(est):
    sol = est.solution
    text = repr(sol)
    assert len(text.splitlines()) <= 12 and len(text) < 1000     # the dataclass repr: 355 lines
    assert "vertices=" not in text and "Scene(" not in text
    assert text.splitlines()[0].startswith("Solution: string model, 3 interfaces (wg, ow, og)")
    assert "success: True" in text and f"message: {sol.message}" in text
    assert f"energy: {numfmt.plain(sol.energy)}" in text
    for body, p in sol.pressures.items():
        assert f"{body} {numfmt.plain(p)}" in text
    assert f"nit: {sol.nit} over 3 levels (8, 16, 32 edges" in text
    assert str(sol) == text


def test_error_estimate_repr_shows_best_values_with_their_errors(est):
    text = repr(est)
    assert len(text.splitlines()) <= 15 and "Scene(" not in text
    for name in ("energy", "pressure_droplet", "pressure_oil", "theta_app", "h", "r",
                 "pressure_ratio"):
        assert f"{name}: {numfmt.with_error(est.best(name), est.error(name))}" in text
    # an angle in radians (by its name) also in degrees
    deg = numfmt.with_error(math.degrees(est.best("theta_app")),
                            math.degrees(est.error("theta_app")), "\N{DEGREE SIGN}")
    assert f"({deg})" in text
    assert "accuracy: no accuracy target" in text and "levels: 3 (8, 16, 32" in text
    assert "more: " in text           # the other measures are named, not printed


def test_sensitivities_repr_is_a_table_with_errors(est):
    sens = est.sensitivities
    text = repr(sens)
    lines = text.splitlines()
    assert len(lines) <= 16 and "object at 0x" not in text
    assert "d/d oil_volume" in lines[2] and "d/d theta_ow_cb" in lines[2]
    for q in list(sens)[:sens.REPR_ROWS]:
        row = next(ln for ln in lines if q in ln.split())
        for p in ("oil_volume", "theta_ow_cb"):
            assert numfmt.with_error(sens[q][p], sens.error(q, p)) in row
    assert f"and {len(sens) - sens.REPR_ROWS - 4} more" in text
    assert "at: oil_volume 0.002, theta_ow_cb 0.26179939" in text


def test_fit_result_repr_shows_parameters_with_errors():
    # the 2D half drop at 90 degrees: P = 1/R, area pi R^2/2 (fitted volume 0.929 for P = 1.3)
    res = lisfem.fit(lisfem.sessile_drop, {"pressure_drop": (1.3, 0.01)}, free={"volume": 1.0},
                     fixed=dict(model="string", resolution=16))
    assert res.success
    text = repr(res)
    assert len(text.splitlines()) <= 8
    assert f"volume: {numfmt.with_error(res.params['volume'], res.errors['volume'])}" in text
    # against the exact inversion: measured 2.9e-7 off (the model's and the fit's convergence
    # error; the 1-sigma error from the datum is 0.014)
    assert res.params["volume"] == pytest.approx(math.pi / 2 / 1.3 ** 2, abs=1e-6)
    assert f"chi2: {numfmt.plain(res.chi2, digits=3)} with 0 degrees of freedom" in text
    assert "model: accuracy target met, finest 64 edges per interface" in text
    # a constructed result: an angle parameter also in degrees, a missed model target
    fake = FitResult(params={"theta_x": 0.5, "b": 2.0}, errors={"theta_x": 0.01, "b": 0.1},
                     covariance=np.diag([1e-4, 1e-2]), names=("theta_x", "b"),
                     residuals=np.zeros(3), quantities={"q": 1.0, "s": 2.0, "t": 3.0}, chi2=1.5,
                     dof=1, solution=None, status=3, message="model error exceeds sigma",
                     nfev=4, njev=3, model=dict(target_met=False, reason="max_edges", edges=512),
                     model_error_share={"q": 0.7, "s": [0.1, 0.2]})
    text = repr(fake)
    assert "success: False" in text and "(status 3)" in text
    assert "theta_x: 0.500 ± 0.010 (28.65° ± 0.58°)" in text
    assert "accuracy target missed: max_edges, finest 512 edges per interface, largest " \
           "model-error share 0.7" in text


def test_sweep_result_repr_shows_a_short_table(sweep):
    text = repr(sweep)
    lines = text.splitlines()
    assert lines[0] == "SweepResult: volume from 0.5 to 1.5, 3 points, 3 converged"
    assert len(lines) <= 8
    # the first estimated columns: a sessile drop's measures (lisfem.exact.kind), then the
    # energy and the pressure named on the "more" line
    for r in sweep.rows:
        assert numfmt.with_error(r["apex_height"], r["apex_height_error"]) in text
        assert numfmt.with_error(r["contact_radius"], r["contact_radius_error"]) in text
    assert "energy" in lines[-2] and "pressure_drop" in lines[-2]      # the "more" line
    # many rows: the first and last ones, a failed row says so
    rows = [dict(r, volume=r["volume"] + k) for k in range(4) for r in sweep.rows]
    rows[-1] = dict(volume=9.0, success=False, message="did not converge")
    text = repr(SweepResult("volume", tuple(rows)))
    lines = text.splitlines()
    assert lines[0] == "SweepResult: volume from 0.5 to 9, 12 points, 11 converged"
    assert len(lines) <= 4 + SweepResult.REPR_ROWS and "..." in text
    assert "failed: did not converge" in lines[-3]      # the last row, before more, columns
    assert repr(SweepResult("volume", ())) == "SweepResult: volume, 0 points, 0 converged"


# --- VTU ---------------------------------------------------------------------------------------------

def _cell_area(P):
    """Area of a planar polygon in 3D (the corners in order)."""
    s = sum(np.cross(P[i], P[(i + 1) % len(P)]) for i in range(len(P)))
    return 0.5 * np.linalg.norm(s)


@pytest.mark.parametrize("n_theta", [6, 64])
def test_vtu_axisymmetric_has_names_and_no_degenerate_cell(tmp_path, n_theta):
    import meshio
    scene = lisfem.lis_droplet("axisymmetric", **LIS, resolution=8)
    path = tmp_path / "drop.vtu"
    write_vtk(path, scene, n_theta=n_theta)
    m = meshio.read(path)
    names = list(scene.interface_names)
    assert {k: v.tolist() for k, v in m.field_data.items()} == {n: [k] for k, n in enumerate(names)}
    V = np.asarray(scene.vertices)
    E = np.asarray(scene.edges)
    iface = np.asarray(scene.edge_interface)
    axis = V[:, 0] == 0.0
    n_axis_edges = int(np.sum(axis[E[:, 0]] ^ axis[E[:, 1]]))
    assert n_axis_edges >= 1
    cells = m.cells_dict
    assert len(cells["triangle"]) == n_theta * n_axis_edges
    assert len(cells["quad"]) == n_theta * (len(E) - n_axis_edges)
    area = {k: 0.0 for k in range(len(names))}
    smallest = math.inf
    for kind in ("quad", "triangle"):
        conn, index = cells[kind], m.cell_data_dict["interface"][kind]
        assert set(index.tolist()) <= set(range(len(names)))
        for c, k in zip(conn, index):
            P = m.points[c]
            # no two corners of a cell coincide
            assert min(np.linalg.norm(P[i] - P[j]) for i in range(len(c))
                       for j in range(i)) > 0
            a = _cell_area(P)
            smallest = min(smallest, a)
            area[k] += a
    assert smallest > 0
    # each interface's cells: planar trapezoids between the rings, total
    # n (r_a + r_b) sin(pi/n) sqrt(dz^2 + ((r_b - r_a) cos(pi/n))^2) per edge
    s, c = math.sin(math.pi / n_theta), math.cos(math.pi / n_theta)
    for k in range(len(names)):
        (ra, za), (rb, zb) = V[E[iface == k, 0]].T, V[E[iface == k, 1]].T
        exact = np.sum(n_theta * (ra + rb) * s * np.hypot(zb - za, (rb - ra) * c))
        # an identity: measured within 4.6e-15 (round-off of the sums; kept above round-off)
        assert area[k] == pytest.approx(exact, rel=1e-12)
    assert m.cell_data_dict["interface"]["line"].tolist() == iface.tolist()


def test_vtu_string_model_has_the_interface_names(tmp_path):
    import meshio
    scene = lisfem.lis_droplet("string", **LIS, resolution=8)
    write_vtk(tmp_path / "drop.vtu", scene)
    m = meshio.read(tmp_path / "drop.vtu")
    assert {k: v.tolist() for k, v in m.field_data.items()} == {"wg": [0], "ow": [1], "og": [2]}
    assert m.cell_data_dict["interface"]["line"].tolist() == list(scene.edge_interface)
    assert set(m.cells_dict) == {"line"}


# --- uncertainties -----------------------------------------------------------------------------------

def test_error_estimate_to_uncertainties(est):
    pytest.importorskip("uncertainties")
    from lisfem.io.uncertain import to_uncertainties
    u = to_uncertainties(est)
    assert set(u) == set(est.best_values)
    for name, x in u.items():
        assert x.nominal_value == est.best(name) and x.std_dev == est.error(name)
    # propagated onward: independent errors add in quadrature
    y = u["h"] / u["r"]
    rel = math.hypot(est.error("h") / est.best("h"), est.error("r") / est.best("r"))
    assert y.std_dev == pytest.approx(abs(y.nominal_value) * rel, rel=1e-12)
    assert list(to_uncertainties(est, names=["energy"])) == ["energy"]
    with pytest.raises(KeyError, match="no value with an error named 'nope'"):
        to_uncertainties(est, names=["nope"])
    s = to_uncertainties(est.sensitivities)
    assert s["energy"]["oil_volume"].nominal_value == est.sensitivities["energy"]["oil_volume"]
    assert s["energy"]["oil_volume"].std_dev == est.sensitivities.error("energy", "oil_volume")


def test_fit_result_to_uncertainties_keeps_the_correlations():
    pytest.importorskip("uncertainties")
    from lisfem.io.uncertain import to_uncertainties
    cov = np.array([[4e-4, -3e-4], [-3e-4, 9e-4]])
    fake = FitResult(params={"a": 1.0, "b": 2.0}, errors=dict(a=0.02, b=0.03), covariance=cov,
                     names=("a", "b"), residuals=np.zeros(2), quantities={}, chi2=0.0, dof=0,
                     solution=None, status=0, message="converged", nfev=1, njev=1)
    u = to_uncertainties(fake)
    assert u["a"].std_dev == pytest.approx(0.02, rel=1e-12)
    assert (u["a"] + u["b"]).std_dev == pytest.approx(math.sqrt(4e-4 + 9e-4 - 6e-4), rel=1e-12)
    bad = FitResult(**{**fake.__dict__, "covariance": np.full((2, 2), np.nan)})
    with pytest.raises(ValueError, match="covariance is not finite"):
        to_uncertainties(bad)


def test_sweep_and_records_to_uncertainties(sweep):
    pytest.importorskip("uncertainties")
    from uncertainties import unumpy

    from lisfem.io.uncertain import to_uncertainties
    u = to_uncertainties(sweep)
    assert set(u) == {"energy", "pressure_drop", "apex_height", "contact_radius",
                      "theta_contact", "enclosed_volume", "surface_area"}     # lisfem.exact.kind
    np.testing.assert_array_equal(unumpy.nominal_values(u["energy"]), sweep.column("energy"))
    np.testing.assert_array_equal(unumpy.std_devs(u["energy"]), sweep.column("energy_error"))
    record = {"energy": 1.5, "energy_error": 0.25, "model": "string", "n_edges": 8,
              "bodies": {"drop": {"pressure": 2.0, "pressure_error": 0.5, "volume": 1.0}}}
    r = to_uncertainties(record)
    assert set(r) == {"energy", "bodies"} and set(r["bodies"]["drop"]) == {"pressure"}
    assert (r["energy"].nominal_value, r["energy"].std_dev) == (1.5, 0.25)
    with pytest.raises(ValueError, match="negative error"):
        to_uncertainties({"x": 1.0, "x_error": -1.0})
    with pytest.raises(TypeError, match="not list"):
        to_uncertainties([1.0])


def test_uncertainties_missing_names_the_extra(monkeypatch):
    from lisfem.io.uncertain import to_uncertainties
    monkeypatch.setitem(sys.modules, "uncertainties", None)    # import uncertainties fails
    with pytest.raises(ImportError, match=r"pip install 'lisfem\[uncertainties\]'"):
        to_uncertainties({"x": 1.0, "x_error": 0.1})
