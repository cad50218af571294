"""Random physically valid LIS parameter sets, each solved as the CLI does: from the bundled
datafile's crude start with the parameters changed by ``--set``.

Independent references: the exact 2D arc solution and the axisymmetric Young-Laplace shooting
solution (``lisfem.lis.reference``; neither uses the solver or Eq. 13). Each set: Neumann angles in
8-172 deg summing to 360, Cassie-Baxter angles in 2-85 deg; 2D pressure ratios 2e-3-5 (the oil
area that gives it, from the reference); 3D oil/droplet volume ratios 1e-4-0.05. A quick subset
runs by default; the issue's 40 + 20 sets are marked slow.

Accuracy: every result within 0.01 deg of the reference. 2D uses the file's default 128 edges
per interface (worst measured 7.6e-3 deg over 120 sets); 3D uses 256 (at 128 the
discretisation error alone reaches 1.1e-2 deg for some sets; robustness is what is tested here,
the default accuracy is the business of the error estimates).
"""

import math
import os

import numpy as np
import pytest

import lisfem
from lisfem.lis import reference
from lisfem.solver.admissibility import admissibility
from lisfem.evolver.solve_file import run_file

from helpers import no_saddle_warnings

DATA = os.path.join(os.path.dirname(__file__), "..", "datafiles")


def _sets(model, count, seed):
    """``(--set values, exact theta_app)`` from :func:`lisfem.lis.reference.random_lis_sets`."""
    return [(dict(deg, oil_volume=oil), ref.theta_app)
            for deg, oil, ref in reference.random_lis_sets(model, count, seed)]


def _check(model, sets, exact):
    path = os.path.join(DATA, "lis_droplet_2d.fe" if model == "string" else "lis_droplet_axi.fe")
    if model == "axisymmetric":
        sets = dict(sets, resolution=256)
    with no_saddle_warnings():
        _, eng = run_file(path, sets, out=open(os.devnull, "w"))
    sol = eng.solution
    assert sol.success, (sets, sol.message)
    # admissible, checked here independently of the solver's own check
    assert sol.x[:, 1].min() >= -1e-12 * np.ptp(sol.x)
    assert not admissibility(sol.scene)
    err = math.degrees(abs(lisfem.measure_lis(sol).theta_app - exact))
    assert err < 0.01, (sets, err)


QUICK_2D = _sets("string", 40, 1)[:6]
QUICK_3D = _sets("axisymmetric", 20, 3)[:2]


@pytest.mark.parametrize("sets,exact", QUICK_2D)
def test_random_2d_sets_quick(sets, exact):
    _check("string", sets, exact)


@pytest.mark.parametrize("sets,exact", QUICK_3D)
def test_random_axisymmetric_sets_quick(sets, exact):
    _check("axisymmetric", sets, exact)


@pytest.mark.slow
@pytest.mark.parametrize("sets,exact", _sets("string", 40, 1)[6:])
def test_random_2d_sets(sets, exact):
    _check("string", sets, exact)


@pytest.mark.slow
@pytest.mark.parametrize("sets,exact", _sets("axisymmetric", 20, 3)[2:])
def test_random_axisymmetric_sets(sets, exact):
    _check("axisymmetric", sets, exact)
