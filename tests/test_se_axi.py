"""Surface Evolver's named-quantity model of the axisymmetric LIS droplet
(``benchmarks/bench_se_axi.py``) is the scene lisfem solves. Skipped without ``evolver``."""

import math
import re
import sys
from pathlib import Path

import pytest

from helpers import load_script

pytestmark = pytest.mark.evolver


def _bench():
    mod = load_script("benchmarks/bench_se_axi.py")
    return mod, sys.modules["bench_se"]


@pytest.fixture(scope="module")
def se(tmp_path_factory):
    mod, bench_se = _bench()
    from lisfem.evolver import load_fe
    path = tmp_path_factory.mktemp("se") / "lis_droplet_axi_se.fe"
    path.write_text(mod.se_axi_datafile(Path(mod.DATAFILE).read_text()))
    return mod, bench_se, str(path), load_fe(mod.DATAFILE).scene


def test_se_energy_and_volumes_of_the_start_are_lisfems(se):
    _, bench_se, path, template = se
    from lisfem.model.integrals import body_volumes, energy
    _, out = bench_se.run_evolver(path, 'printf "V %.17g %.17g %.17g\\n", vol_droplet.value, '
                                        'vol_oil.value, total_energy')
    v_drop, v_oil, e = map(float, re.search(r"(?m)^V (.*)$", out).group(1).split())
    vols = body_volumes(template)
    # measured: 2e-16, 1e-18, 1.3e-15 (round-off)
    assert abs(v_drop - vols["droplet"]) < 1e-15
    assert abs(v_oil - vols["oil"]) < 5e-18
    assert abs(e - energy(template)) < 5e-15


def test_se_at_32_edges_agrees_with_lisfem(se):
    mod, bench_se, path, template = se
    import lisfem
    from lisfem.evolver.solve_file import prepare_scene
    run = mod.run_se_axi(path, 3)                       # 32 edges per interface
    # the same mesh: lisfem's energy of it is Surface Evolver's (measured 1.3e-15)
    assert abs(run["energy"] - mod.same_mesh_energy(template, run)) < 5e-15
    m = bench_se.se_measure(template, run["verts"], run["edges"], run["press"])
    sol = lisfem.minimize(prepare_scene(mod.DATAFILE, resolution=32))
    ml = lisfem.measure_lis(sol)
    # lisfem at 32 edges per interface: the two differ by their vertex distributions
    # (measured: dP_wg 1.05e-4, dP_og 3.8e-5, energy 7.6e-6 relative; theta_app 0.027 deg)
    assert abs(m.dP_wg / ml.dP_wg - 1) < 3e-4
    assert abs(m.dP_og / ml.dP_og - 1) < 1.5e-4
    assert abs(run["energy"] / sol.energy - 1) < 3e-5
    assert abs(math.degrees(m.theta_app - ml.theta_app)) < 0.08
