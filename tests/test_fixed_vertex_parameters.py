"""A STRING file's PARAMETER in a FIXED vertex's coordinates: the vertex is data, so ``--set``,
sweeps and ``--sensitivity`` must move it (lisfem/evolver/reader.py, solver/continuation.py,
studies/line_sweep.continue_from, solver/sensitivity.with_fixed_vertices_moved).

Before the fix all three kept the vertex where the file's own value put it and reported the
energy at w = 1 for every w, and dE/dw = 0, as converged.

Independent reference: the triple junction of datafiles/triple_junction.fe with its first film's
fixed end at (0, w) is three straight films from one point P; its energy is sum_i gamma_i |P - A_i| at the
point P where the three tensions balance (SciPy's fsolve, to 1e-13), and dE/dw = gamma_1 (w - P_y) / |P - A_1| (the
first film's pull on its end).
"""

import json
from csv import DictReader

import numpy as np
import pytest
from scipy.optimize import fsolve

from helpers import ROOT, run_cli

GAMMA = np.array([1.0, 1.2, 1.5])
TEXT = (ROOT / "datafiles" / "triple_junction.fe").read_text()


def _file(tmp_path, w=1.0):
    text = TEXT.replace("PARAMETER gamma3 = 1.5", f"PARAMETER gamma3 = 1.5\nPARAMETER w = {w!r}")
    text = text.replace("  5  0.000000000000  1.000000000000  fixed",
                        "  5  0.000000000000  w  fixed")
    assert "w  fixed" in text
    path = tmp_path / f"tj_w{w}.fe"
    path.write_text(text)
    return path


def _exact(w):
    c = 0.866025403784                 # the file's fixed ends, to its 12 digits
    A = np.array([[0.0, w], [-c, -0.5], [c, -0.5]])

    def pull(p):                 # the films' tensions balance at the junction
        u = p - A
        return (GAMMA[:, None] * u / np.linalg.norm(u, axis=1)[:, None]).sum(axis=0)

    P = fsolve(pull, [0.2, -0.2], xtol=1e-14)
    assert np.linalg.norm(pull(P)) < 1e-13
    L = np.linalg.norm(P - A, axis=1)
    return float(GAMMA @ L), float(GAMMA[0] * (w - P[1]) / L[0])


def test_the_parameter_is_interim_and_named_by_its_vertex(tmp_path):
    from lisfem.evolver.datafile import load_datafile
    m = load_datafile(_file(tmp_path))
    where = m.scene.metadata["interim_parameters"]["w"]
    assert "fixed vertex 5" in where and "line 25" in where


def test_set_moves_the_fixed_vertex(tmp_path):
    out = tmp_path / "a.json"
    r = run_cli(["run", str(_file(tmp_path)), "--set", "w=1.5", "-q", "--json", str(out)])
    assert r.code == 0, r.err
    E = json.loads(out.read_text())["energy"]
    # straight films: exact on any mesh (measured 2e-16 relative; a round-off floor)
    assert E == pytest.approx(_exact(1.5)[0], rel=1e-12)


def test_sensitivity_moves_the_fixed_vertex(tmp_path):
    out = tmp_path / "s.json"
    r = run_cli(["run", str(_file(tmp_path)), "--sensitivity", "w", "-q", "--json", str(out)])
    assert r.code == 0, r.err
    data = json.loads(out.read_text())
    dE, bar = data["sensitivities"]["energy"]["w"], data["sensitivities"]["energy"]["w_error"]
    assert data["sensitivity_methods"]["w"].startswith("interim")
    exact = _exact(1.0)[1]
    # within its bar (9.8e-9: the levels' and the interim difference's error), measured 5.0e-9
    assert abs(dE - exact) <= bar


def test_a_sweep_moves_the_fixed_vertex_and_arclength_refuses(tmp_path):
    path, csv = _file(tmp_path), tmp_path / "sw.csv"
    r = run_cli(["sweep", str(path), "--set", "w=1.0:1.5:3", "--csv", str(csv), "-q"])
    assert r.code == 0, r.err
    rows = list(DictReader(line for line in csv.read_text().splitlines()
                           if not line.startswith("#")))
    assert [float(x["w"]) for x in rows] == [1.0, 1.25, 1.5]
    for x in rows:
        assert float(x["energy"]) == pytest.approx(_exact(float(x["w"]))[0], rel=1e-12)
    r = run_cli(["sweep", str(path), "--set", "w=1.0:1.5:3", "--arclength", "--csv",
                 str(tmp_path / "a.csv"), "-q"])
    assert r.code == 1 and "moves fixed vertices" in r.err


def test_a_refused_sensitivity_exits_1(tmp_path, monkeypatch):
    # derivatives asked for and not given are a failure (exit 1), with the reason on stderr;
    # before, a string run printed the reason and exited 0
    from lisfem.solver import sensitivity

    def refuse(*a, **k):
        raise sensitivity.SensitivityError("refused for the test")

    monkeypatch.setattr(sensitivity, "with_errors", refuse)
    monkeypatch.setattr(sensitivity, "sensitivities", refuse)
    r = run_cli(["run", str(_file(tmp_path)), "--sensitivity", "gamma1", "-q"])
    assert r.code == 1 and "refused for the test" in r.err


def test_a_fit_moves_the_fixed_vertex(tmp_path):
    # the fit's next equilibrium started from the last one's shape, the vertex left where it
    # was: now a moved fixed vertex solves the rebuilt file (studies/fitting)
    out = tmp_path / "fit.json"
    E, dE = _exact(1.5)
    r = run_cli(["fit", str(_file(tmp_path)), "--data", f"energy={E!r}:0.001", "--free", "w",
                 "--json", str(out), "-q"])
    assert r.code == 0, r.err
    res = json.loads(out.read_text())
    # the energy is exact: w is recovered to the fit's tolerance (measured 2e-16), its 1-sigma
    # error is sigma / (dE/dw)
    assert res["status"] == 0 and res["params"]["w"] == pytest.approx(1.5, abs=1e-9)
    assert res["errors"]["w"] == pytest.approx(0.001 / dE, rel=1e-6)
