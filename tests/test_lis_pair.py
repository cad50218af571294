"""Two 2D LIS drops sharing one lubricant body (lisfem.lis.pair, lisfem.lis.pair_force): the
centroid distance's multiplier is the force between them.

Checked against independent numbers: central differences of the converged energy in the
separation (same mesh; error bar |D(h) - D(2h)| / 3 from two steps in the h^2 regime), the
force's sensitivity against central differences of the force, translation invariance (the
pin's force is 0; with separate ridges the force is 0).
"""

import numpy as np
import pytest

import lisfem
from lisfem.lis.pair import lis_drop_pair, on_substrate, with_separation
from lisfem.lis.pair_force import OIL_VOLUME, PAPER, energy_difference_check

# The solver's KKT tolerance is 1e-10 (SolverOptions.tol); the exact zeros below measure
# 1e-16 .. 5e-15.
EXACT = 1e-10


@pytest.mark.slow
def test_separate_ridges_feel_no_force():
    """Apart, each drop has its own two ridges and only the oil pressure couples them: in 2D
    the energy does not depend on the separation, so the force is 0, and so is the pin's."""
    sol = lisfem.newton(lis_drop_pair(separation=3.0, oil_volume=OIL_VOLUME,
                                      topology="separate", resolution=4, **PAPER))
    assert sol.success, sol.message
    assert not on_substrate(sol)
    assert abs(sol.pressures["d"]) <= EXACT and abs(sol.pressures["pin"]) <= EXACT
    # the two drops are mirror images: equal pressures, held where asked
    assert sol.pressures["left"] == pytest.approx(sol.pressures["right"], rel=EXACT)
    assert sol.volumes["d"] == pytest.approx(3.0, rel=EXACT)
    assert sol.volumes["pin"] == pytest.approx(-1.5, rel=EXACT)


@pytest.mark.slow
@pytest.mark.parametrize("separation", [1.88, 1.96])
def test_bridge_force_is_the_derivative_of_the_energy(separation):
    """The merged bridge at the paper's angles: the multiplier of ``d`` equals the central
    difference of the converged energy, and lisfem.sensitivities' df/ds the central difference
    of the force, within their bars.

    Convergence study (resolution 8, steps 0.01, 0.005, 0.0025): D(h) - f falls by 4.0 per
    halving, 7.4e-5 -> 4.6e-6 (s = 1.88) and 2.7e-4 -> 1.7e-5 (1.96), each 1.00 bar; for df/ds
    7.1e-4 -> 4.4e-5 and 7.5e-3 -> 4.6e-4, each 1.0 bar. The test takes h = 0.005: bar / |f|
    measured 2.3e-5 and 9.1e-5, bar / |df/ds| 5.2e-4 and 1.9e-3."""
    base = lisfem.newton(lis_drop_pair(separation=1.9, oil_volume=OIL_VOLUME, resolution=8,
                                       **PAPER))
    assert base.success and not on_substrate(base), base.message
    sol = lisfem.newton(with_separation(base.scene, separation))
    assert sol.success and not on_substrate(sol), sol.message
    r = energy_difference_check(sol.scene, 0.005)
    assert r["force"] > 0                                   # the bridge pulls the drops together
    assert abs(r["pin"]) <= EXACT                           # translation invariance
    assert r["denergy"] == pytest.approx(r["force"], rel=EXACT)   # dE*/ds by the sensitivities
    assert r["bar"] <= 3e-4 * abs(r["force"])
    assert abs(r["d1"] - r["force"]) <= 1.5 * r["bar"]
    assert r["dforce_bar"] <= 6e-3 * abs(r["dforce"])
    assert abs(r["dforce_fd"] - r["dforce"]) <= 1.5 * r["dforce_bar"]


def test_bad_pair_input_is_named():
    kw = dict(oil_volume=OIL_VOLUME, resolution=4, **PAPER)
    with pytest.raises(ValueError, match="only the 'string' model"):
        lis_drop_pair("axisymmetric", separation=2.0, **kw)
    with pytest.raises(ValueError, match="topology must be one of"):
        lis_drop_pair(separation=2.0, topology="bridge", **kw)
    with pytest.raises(ValueError, match="separation"):
        lis_drop_pair(separation=-1.0, **kw)
    with pytest.raises(ValueError, match="overlap"):
        lis_drop_pair(separation=0.5, **kw)
    with pytest.raises(ValueError, match="overlap"):
        lis_drop_pair(separation=1.5, topology="separate", **kw)
    with pytest.raises(ValueError, match="resolution"):
        lis_drop_pair(separation=2.0, oil_volume=OIL_VOLUME, resolution=1, **PAPER)
    s = lis_drop_pair(separation=2.0, **kw)
    assert np.isclose(with_separation(s, 2.5).terms[0].target, 2.5)
