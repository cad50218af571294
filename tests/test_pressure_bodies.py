"""Bodies with a prescribed pressure (Surface Evolver's body PRESSURE): energy -P V, no volume
constraint."""

import json
import os

import numpy as np
import pytest

import lisfem
import lisfem.mesh
from lisfem.cli import main

FILE = os.path.join(os.path.dirname(__file__), "fe_files", "meniscus.fe")


def test_meniscus_matches_surface_evolver(capsys):
    """Recorded with Surface Evolver 2.70: `gogo; hessian_normal off; hessian x3` gives energy
    1.91359660604132 and volume 0.36062044615927 at 16 edges (its default normal-only hessian
    stops at 1.91359666881809, 6e-8 above); lisfem's commands move every coordinate."""
    from lisfem.evolver.solve_file import run_file
    from lisfem.evolver import parse_commands
    model, engine = run_file(FILE, commands=parse_commands("gogo; hessian; hessian"))
    assert engine.scene.n_edges == 16
    assert engine.total_energy == pytest.approx(1.91359660604132, abs=1e-12)
    assert engine.volume("body1") == pytest.approx(0.36062044615927, abs=1e-12)
    assert engine.pressure("body1") == 0.5
    assert engine.target("body1") is None


def test_meniscus_converges_to_the_exact_arc():
    """Radius tension/pressure = 2 through (+-1, 0): area R^2/2 (pi/3 - sin(pi/3)), energy
    L - P A with L = 2 pi / 3, both at second order."""
    model = lisfem.load_fe(FILE)
    area = 2.0 * (np.pi / 3 - np.sin(np.pi / 3))
    energy = 2 * np.pi / 3 - 0.5 * area
    errs = []
    scene = model.scene
    for _ in range(5):                 # 8 to 128 edges
        scene = lisfem.mesh.refine(scene)
        sol = lisfem.minimize(scene, refine_levels=False)
        assert sol.success, sol.message
        assert sol.pressures["body1"] == 0.5
        errs.append((sol.volumes["body1"] / area - 1, sol.energy / energy - 1))
        scene = sol.scene
    errs = np.abs(np.array(errs))
    assert errs[-1].max() < 1e-4
    assert np.all(errs[:-1] / errs[1:] > 3.5)     # second order: 4x per doubling


def test_volume_and_pressure_together_is_an_error(tmp_path):
    bad = open(FILE).read().replace("pressure 0.5", "volume 0.3 pressure 0.5")
    with pytest.raises(lisfem.FeError, match="both VOLUME and PRESSURE"):
        lisfem.load_fe(bad)


def test_json_marks_prescribed_pressure(tmp_path):
    out = tmp_path / "m.json"
    assert main(["run", FILE, "-q", "--json", str(out)]) == 0
    body = json.loads(out.read_text())["bodies"]["body1"]
    assert body["prescribed_pressure"] is True and body["target"] is None
    assert body["pressure"] == 0.5
