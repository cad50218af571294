"""Each bundled datafile runs from the CLI and gives the numbers of the Python builder solved at
the same resolution (the same discrete problem: agreement to rounding), and the exact answers
their headers promise (within the discretisation error where the answer is a continuum one)."""

import json
import os

import numpy as np
import pytest

import lisfem
from lisfem.lis import analytic
from lisfem.cli import main
from lisfem.evolver.engine import Engine

DATA = os.path.join(os.path.dirname(__file__), os.pardir, "datafiles")
d = np.radians
LIS = dict(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15), theta_og_cb=d(15))

BUILDERS = {
    "lis_droplet_2d": lambda: lisfem.lis_droplet("string", **LIS, droplet_volume=1,
                                                 oil_volume=0.002, resolution=128),
    "lis_droplet_axi": lambda: lisfem.lis_droplet("axisymmetric", **LIS, droplet_volume=1,
                                                  oil_volume=0.002, resolution=128),
    "sessile_drop_2d": lambda: lisfem.sessile_drop("string", volume=1, theta_young=d(60),
                                                   resolution=64),
    "sessile_drop_axi": lambda: lisfem.sessile_drop("axisymmetric", volume=1,
                                                    theta_young=d(60), resolution=64),
    "free_bubble": lambda: lisfem.free_bubble("string", volume=np.pi, resolution=64),
    "triple_junction": lambda: lisfem.triple_junction((1.0, 1.2, 1.5), resolution=4),
}


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("df")
    out = {}
    for name in BUILDERS:
        path = tmp / f"{name}.json"
        # triple_junction.fe has no PARAMETER resolution: pin its own mesh (4 edges a film),
        # which the builder makes; the default would be the accuracy target (docs/accuracy.md)
        pin = ["--resolution", "4"] if name == "triple_junction" else []
        assert main(["run", os.path.join(DATA, name + ".fe"), "-q", "--json", str(path),
                     *pin]) == 0
        out[name] = json.loads(path.read_text())
    return out


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_datafile_equals_python_builder(results, name):
    got = results[name]
    eng = Engine(BUILDERS[name]())
    sol = eng.solve()
    assert sol.success and got["success"]
    assert got["n_vertices"] == eng.scene.n_vertices
    assert got["energy"] == pytest.approx(sol.energy, rel=1e-11, abs=1e-13)
    names = [b.name for b in eng.scene.bodies]
    assert list(got["bodies"]) == names
    for b in names:
        assert got["bodies"][b]["pressure"] == pytest.approx(sol.pressures[b], rel=1e-9)
        assert got["bodies"][b]["volume"] == pytest.approx(sol.volumes[b], rel=1e-11)
    if got["lis"]:
        from lisfem.lis import measure_lis
        m = measure_lis(sol)
        assert got["lis"]["theta_app"] == pytest.approx(m.theta_app, abs=1e-9)
        assert got["lis"]["h"] == pytest.approx(m.h, rel=1e-8)
        assert got["lis"]["pressure_ratio"] == pytest.approx(m.pressure_ratio, rel=1e-9)
        assert got["lis"]["theta_app_eq13"] == pytest.approx(m.theta_app_eq13, abs=1e-9)


def test_lis_2d_matches_eq13(results):
    # 2D: Eq. 13 (alpha = 1) is exact; the gap is the O(N^-2) discretisation error at N = 128
    lis = results["lis_droplet_2d"]["lis"]
    assert lis["theta_app_s_deg"] == pytest.approx(90.0, abs=1e-9)
    # measured at N = 128: theta_app - Eq. 13 at the measured ratio -8.0e-5 deg
    assert abs(lis["theta_app_deg"] - lis["theta_app_eq13_deg"]) < 4e-4
    # against the exact equilibrium (lisfem.lis.reference: 86.247764 deg), not lisfem's own output;
    # measured error at N = 128: 8.5e-7 deg
    from lisfem.lis import reference
    exact = reference.lis_2d_exact(*LIS.values(), droplet_area=1.0, oil_area=0.002)
    assert np.degrees(exact.theta_app) == pytest.approx(86.247764, abs=5e-7)
    assert lis["theta_app_deg"] == pytest.approx(np.degrees(exact.theta_app), abs=4e-6)
    assert lis["pressure_ratio"] == pytest.approx(exact.pressure_ratio, rel=1e-4)
    assert lis["alpha"] == 1 and results["lis_droplet_axi"]["lis"]["alpha"] == 2
    assert list(results["lis_droplet_2d"]["bodies"]) == ["droplet", "oil"]


def test_exact_answers_in_headers(results):
    # bubble: regular 64-gon of area pi (exact discrete answer)
    n = 64
    b = results["free_bubble"]
    assert b["energy"] == pytest.approx(2 * np.sqrt(n * np.tan(np.pi / n) * np.pi), rel=1e-12)
    assert b["bodies"]["bubble"]["pressure"] == pytest.approx(
        np.sqrt(n * np.tan(np.pi / n) / np.pi), rel=1e-10)
    # sessile drops: circular arc / spherical cap at 60 deg, O(N^-2) off at N = 64
    t = np.pi / 3
    R2 = np.sqrt(1 / (t - np.sin(t) * np.cos(t)))
    s2 = results["sessile_drop_2d"]
    # measured relative errors at N = 64: 1.9e-5 (2D), 1.8e-5 (axisymmetric)
    assert s2["bodies"]["drop"]["pressure"] == pytest.approx(1 / R2, rel=8e-5)
    assert s2["energy"] == pytest.approx(R2 * (t - np.sin(t) * np.cos(t)), rel=8e-5)
    c = np.cos(t)
    R3 = (3 / (np.pi * (2 - 3 * c + c ** 3))) ** (1 / 3)
    s3 = results["sessile_drop_axi"]
    assert s3["bodies"]["drop"]["pressure"] == pytest.approx(2 / R3, rel=7e-5)
    assert s3["energy"] == pytest.approx(np.pi * R3 ** 2 * (2 * (1 - c) - c * np.sin(t) ** 2),
                                         rel=7e-5)
    # triple junction: straight films at the Neumann angles (exact at any resolution)
    tj = results["triple_junction"]
    V = np.array(tj["mesh"]["vertices"])
    J = V[tj["mesh"]["landmarks"]["junction"]]
    ends = V[np.array(tj["mesh"]["fixed"])]        # (0, 1), (-sqrt3/2, -1/2), (sqrt3/2, -1/2)
    np.testing.assert_allclose(ends, [[np.cos(a), np.sin(a)] for a in np.radians([90, 210, 330])],
                               atol=1e-12)
    u = (ends - J) / np.linalg.norm(ends - J, axis=1)[:, None]
    g = np.array([1.0, 1.2, 1.5])
    for i, (j, k) in enumerate([(1, 2), (2, 0), (0, 1)]):
        want = np.arccos((g[i] ** 2 - g[j] ** 2 - g[k] ** 2) / (2 * g[j] * g[k]))
        assert np.arccos(u[j] @ u[k]) == pytest.approx(want, abs=1e-9)
    assert tj["energy"] == pytest.approx(np.sum(g * np.linalg.norm(ends - J, axis=1)), rel=1e-13)


def test_lis_angles_reach_metadata():
    from lisfem.evolver import load_fe
    sc = load_fe(os.path.join(DATA, "lis_droplet_axi.fe")).scene
    for k, v in LIS.items():
        assert sc.metadata[k] == pytest.approx(v, rel=1e-15)
    g_ow, g_wg, g_og = analytic.tensions_from_neumann(LIS["theta_o"], LIS["theta_w"],
                                                      LIS["theta_g"])
    for name, gam in (("wg", g_wg), ("ow", g_ow), ("og", g_og)):
        assert np.allclose(sc.tensions[sc.interface_edges(name)], gam, rtol=1e-14)
