"""A drop pinned by FIXED contact vertices on a square (mound_90.fe with its contact vertices
and edges fixed, volume 1): the refined starts averaged (lisfem.mesh.triangles.refine_averaged,
Surface Evolver's ``r; V; V; V; V; V``) so that the third level converges.

Checked against: Surface Evolver 2.70 on the same file (its 24- and 96-facet minima, `g` and
`hessian` to convergence, measured); every body's volume kept by the averaging (its volume
rule, exact for flat facets); the levels' inertia (true minima).
"""

import math
from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.evolver.datafile import load_datafile
from lisfem.evolver.solve_surface import prepare_surface
from lisfem.mesh.triangles import refine, refine_averaged
from lisfem.model.surface_integrals import body_volumes
from test_surface_file_interim import _mound_text

#: Surface Evolver 2.70 on the pinned file (measured): 24 facets after `g 50` and six
#: `hessian` steps, 96 after `r; g 1000` and four more (its last step still changed 3e-10)
SE_24, SE_96 = 4.293431341662, 4.168673639943


def _pinned(tmp_path):
    fe = tmp_path / "pinned.fe"
    fe.write_text(_mound_text(pinned=True))
    return prepare_surface(load_datafile(str(fe), parameters={"angle": 90.0, "s": 1.0,
                                                               "vol": 1.0}))[0]


def test_refine_averaged_keeps_the_volume_and_the_fixed_vertices(tmp_path):
    """refine_averaged: the topology of refine, the fixed (contact) vertices where refine puts
    them, the free ones moved (the averaging), the volume that of the refined mesh to 1e-12;
    0 sweeps is refine itself; a negative or fractional count is refused by name."""
    s = _pinned(tmp_path)
    plain, avg = refine(s), refine_averaged(s)
    assert np.array_equal(plain.facet_vertices, avg.facet_vertices)
    fx = np.asarray(plain.fixed)
    assert fx.sum() == 16 and np.array_equal(avg.vertices[fx], plain.vertices[fx])
    assert np.abs(avg.vertices[~fx] - plain.vertices[~fx]).max() > 1e-3
    assert float(body_volumes(avg)[0]) == pytest.approx(float(body_volumes(plain)[0]), rel=1e-12)
    assert np.array_equal(refine_averaged(s, 0).vertices, plain.vertices)
    for bad in (-1, 1.5):
        with pytest.raises(ValueError, match="sweeps"):
            refine_averaged(s, bad)


@pytest.mark.slow
def test_the_pinned_square_converges_on_three_levels(tmp_path):
    """solve_with_error over 24, 96, 384 facets with the averaged refined starts: every level
    converges to a true minimum by inertia; the 24- and 96-facet energies are Surface
    Evolver's (measured 1e-16 and 1.4e-8 relative, the latter Surface Evolver's own last
    change); the level differences shrink at order about 1.5 (measured 0.1248, 0.0430: the
    corners are singular points of the surface), so the extrapolated value lies below the
    finest level (measured 4.1113 +- 6.6e-3; no finer level converges to check the bar: the
    fourth, 1,536 facets, collapses a facet, docs/surface-model.md). About 140 s."""
    s = _pinned(tmp_path)
    s = replace(s, metadata={**s.metadata, "refine": refine_averaged, "refinements": 2})
    est = lisfem.solve_with_error(s)
    sol = est.solution
    assert sol.success, sol.message
    assert [lv["facets"] for lv in sol.levels] == [24, 96, 384]
    assert all(lv["negative_eigenvalues"] == 0 for lv in sol.levels)
    e = [lv["energy"] for lv in sol.levels]
    assert abs(e[0] / SE_24 - 1) < 1e-11
    assert abs(e[1] / SE_96 - 1) < 5e-8                                  # measured 1.4e-8
    d1, d2 = e[0] - e[1], e[1] - e[2]
    assert 0 < d2 < d1 and 1.3 < math.log2(d1 / d2) < 1.8                  # measured 1.54
    assert est.best("energy") < e[2]
