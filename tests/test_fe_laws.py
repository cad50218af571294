"""A datafile's PARAMETERs as scene parameters with coefficient laws (lisfem.evolver.laws).

Checked against independent numbers: the interim central difference of the KKT residual with
the file re-read at p +/- h (another code path: the reader's constant evaluation, not the laws),
and the LIS builder (lisfem.lis_droplet, its own hand-written laws) at the same values."""

import io
import json
import math
import pathlib

import numpy as np
import pytest

import lisfem
from lisfem.runtime import kernels as _jax
from lisfem.cli import main
from lisfem.cli.fit import datafile_model
from lisfem.evolver.datafile import load_fe
from lisfem.evolver.solve_file import prepare_scene
from lisfem.model.parameters import with_parameters
from lisfem.solver.sensitivity import (SensitivityError, residual_parameter_derivatives,
                                       sensitivities)

ROOT = pathlib.Path(__file__).resolve().parents[1]
FILES = {"string": str(ROOT / "datafiles" / "lis_droplet_2d.fe"),
         "axisymmetric": str(ROOT / "datafiles" / "lis_droplet_axi.fe")}
# the Neumann angles are tied (they sum to 360 degrees): one alone cannot move
FREE = ["theta_ow_cb", "theta_og_cb", "droplet_volume", "oil_volume"]


@pytest.fixture(scope="module", params=sorted(FILES))
def solved(request):
    path = FILES[request.param]
    sol = lisfem.minimize(prepare_scene(path, resolution=32))
    assert sol.success
    return request.param, path, sol


def test_bundled_files_declare_their_physical_parameters(solved):
    _model, path, sol = solved
    sc = sol.scene
    assert set(sc.parameters) == {"theta_o", "theta_w", "theta_g", *FREE}
    assert "resolution" not in sc.parameters
    assert sc.metadata["interim_parameters"] == {}
    assert {"tension/ow", "tension/og", "target/droplet", "target/oil"} <= set(sc.laws)


def test_exact_equals_interim(solved):
    # the laws differentiated by JAX against the central difference of the file re-read at
    # p +/- 1e-5 |p| (measured at 32 edges: 1e-12 .. 9e-11 relative)
    _model, path, sol = solved
    exact = residual_parameter_derivatives(None, sol, FREE, method="exact")
    interim = residual_parameter_derivatives(datafile_model(path, resolution=32), sol, FREE,
                                             method="interim")
    for j, p in enumerate(FREE):
        a, b = exact.residual[:, j], interim.residual[:, j]
        assert np.max(np.abs(a - b)) <= 1e-8 * np.max(np.abs(b)), p
        assert exact.lagrangian[j] == pytest.approx(interim.lagrangian[j], rel=1e-8), p
    S = sensitivities(sol, FREE, builder=datafile_model(path, resolution=32))
    assert S.methods == {p: "exact" for p in FREE}


def test_with_parameters_on_a_datafile_scene_compiles_nothing():
    sol = lisfem.minimize(prepare_scene(FILES["string"], resolution=8))
    assert sol.success
    compiled, keys = _jax.stats.compiled, set(_jax.stats.keys)
    moved = with_parameters(sol.scene, theta_ow_cb=20.0, oil_volume=2.5e-3)
    assert moved.metadata["theta_ow_cb"] == pytest.approx(math.radians(20.0), rel=1e-15)
    again = lisfem.newton(moved, pressures=dict(sol.pressures))
    assert again.success
    assert again.volumes["oil"] == pytest.approx(2.5e-3, rel=1e-10)
    assert _jax.stats.compiled == compiled and set(_jax.stats.keys) == keys
    # the same values read from the file give the same coefficients
    fresh = prepare_scene(FILES["string"], sets={"theta_ow_cb": 20.0, "oil_volume": 2.5e-3},
                          resolution=8)
    assert np.allclose(moved.tensions, fresh.tensions, rtol=1e-14, atol=0)
    assert [b.target for b in moved.bodies] == pytest.approx([b.target for b in fresh.bodies],
                                                             rel=1e-14)
    here = {p.name: p for p in moved.point_terms}
    for p in fresh.point_terms:
        q = here[p.name]
        assert q.weights[0] * q.func.numpy(np.array([0.7]), np.array([0.0]))[0] == pytest.approx(
            p.weights[0] * p.func.numpy(np.array([0.7]), np.array([0.0]))[0], rel=1e-13)


# the half sessile drop of datafiles/sessile_drop_2d.fe with its substrate height a PARAMETER
CONSTRAINT_PARAMETER = """
STRING
SPACE_DIMENSION 2
PARAMETER base = 0
PARAMETER wet = 0.5
PARAMETER volume = 1
constraint 1
formula: x = 0
constraint 2
formula: y = base
energy:
e1: -wet*x
vertices
  1  0.000000000000  0.720239439113  constraint 1
  2  0.312357432647  0.668669018268
  3  0.591561328290  0.519431426846
  4  0.807977057758  0.288366704149
  5  0.938634311573  0.000000000000  constraint 2
edges
  1    1   2  tension 1
  2    2   3  tension 1
  3    3   4  tension 1
  4    4   5  tension 1
faces
1  -4 -3 -2 -1
bodies
1  1  volume volume/2  name drop
"""


def test_a_parameter_in_a_constraint_formula_is_not_exact():
    m = load_fe(CONSTRAINT_PARAMETER)
    sc = m.scene
    assert set(sc.parameters) == {"wet", "volume"}
    assert "base" in sc.metadata["interim_parameters"]
    assert "formula" in sc.metadata["interim_parameters"]["base"]
    sol = lisfem.minimize(sc)
    assert sol.success
    with pytest.raises(SensitivityError, match="base is used in the formula"):
        residual_parameter_derivatives(None, sol, ["base", "wet"], method="exact")
    # by a builder of the file: exact for wet, interim (and said so) for base
    from lisfem.solver.sensitivity import ParameterModel
    model = ParameterModel(build=lambda v: load_fe(CONSTRAINT_PARAMETER, v).scene,
                           values={"base": 0.0, "wet": 0.5, "volume": 1.0}, declared=True)
    S = sensitivities(sol, ["wet", "base"], builder=model)
    assert S.methods["wet"] == "exact"
    assert S.methods["base"].startswith("interim") and "formula" in S.methods["base"]
    # the energy's derivative in the wetting weight is -x summed at the contacts (envelope)
    contact = [i for i, c in enumerate(sol.scene.vertex_constraints) if 1 in c]
    assert len(contact) == 1
    assert S["energy"]["wet"] == pytest.approx(-sol.scene.vertices[contact[0], 0], rel=1e-9)


@pytest.mark.parametrize("model,resolution", [("string", 64), ("axisymmetric", 32)])
def test_run_sensitivity_agrees_with_the_builder(tmp_path, model, resolution):
    js = tmp_path / "out.json"
    out = io.StringIO()
    code = main(["run", FILES[model], "--resolution", str(resolution), "--sensitivity",
                 ",".join(FREE), "--json", str(js)], out=out)
    assert code == 0, out.getvalue()
    rec = json.loads(js.read_text())
    assert rec["sensitivity_methods"] == {p: "exact" for p in FREE}
    cli = rec["sensitivities"]
    r = math.radians
    est = lisfem.solve_with_error(
        lisfem.lis_droplet(model, theta_o=r(40), theta_w=r(160), theta_g=r(160),
                           theta_ow_cb=r(15), theta_og_cb=r(15), droplet_volume=1.0,
                           oil_volume=0.002, resolution=resolution),
        sensitivities=FREE)
    S = est.sensitivities
    per_degree = {"theta_ow_cb": r(1), "theta_og_cb": r(1)}
    compared = 0
    for q in ("theta_app", "h", "r", "pressure_oil", "pressure_droplet"):
        if q not in cli or q not in S:
            continue
        for p in FREE:
            b = S[q][p] * per_degree.get(p, 1.0)
            err = (S.error(q, p) * per_degree.get(p, 1.0) + cli[q][f"{p}_error"]
                   + 1e-9 * abs(b))
            assert abs(cli[q][p] - b) <= err, (q, p, cli[q][p], b, err)
            # the same discrete problem by two paths (the file's laws, the builder's): measured
            # 5e-15 .. 1.1e-10 relative, the derivatives' noise floor is 1e-8
            assert abs(cli[q][p] - b) <= 1e-8 * abs(b), (q, p, cli[q][p], b)
            compared += 1
    assert compared >= 12


def test_run_sensitivity_says_which_parameters_are_interim(tmp_path):
    fe = tmp_path / "raised.fe"
    fe.write_text(CONSTRAINT_PARAMETER)
    js = tmp_path / "out.json"
    out = io.StringIO()
    code = main(["run", str(fe), "--resolution", "16", "--sensitivity", "base,wet",
                 "--json", str(js)], out=out)
    assert code == 0, out.getvalue()
    assert "interim (central difference of the rebuilt file, not exact): base" in out.getvalue()
    rec = json.loads(js.read_text())
    assert rec["sensitivity_methods"]["wet"] == "exact"
    assert rec["sensitivity_methods"]["base"].startswith("interim")
    # raising the substrate translates the drop: its energy does not change (the interim
    # difference, to its own round-off)
    assert abs(rec["sensitivities"]["energy"]["base"]) <= 1e-8
