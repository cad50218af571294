"""The surface Newton's shift schedule (lisfem/solver/tangential.py: SHIFT_POWER and
TRY_UNSHIFTED) against the schedule it replaced: the same true minima on
every level of a drop's coarse-to-fine solve, in fewer steps, each level checked by inertia."""

import math

import pytest

import lisfem
from lisfem.solver import surface_driver, tangential


def _drop(theta_deg):
    return lisfem.sessile_drop("surface", volume=1.0, theta_young=math.radians(theta_deg))


def _solve(monkeypatch, theta_deg, old: bool):
    with monkeypatch.context() as m:
        if old:        # the schedule before: shift ~ r, the extra shift only divided by 4
            m.setattr(tangential, "SHIFT_POWER", 1.0)
            m.setattr(tangential, "TRY_UNSHIFTED", False)
        return surface_driver.minimize(_drop(theta_deg), refinements=2)


@pytest.mark.parametrize("theta_deg", [90, pytest.param(45, marks=pytest.mark.slow)])
def test_the_schedule_reaches_the_same_true_minima_in_fewer_steps(monkeypatch, theta_deg):
    new = _solve(monkeypatch, theta_deg, old=False)
    old = _solve(monkeypatch, theta_deg, old=True)
    assert new.success and old.success
    for a, b in zip(new.levels, old.levels):
        assert a["facets"] == b["facets"]
        assert a["negative_eigenvalues"] == 0 and b["negative_eigenvalues"] == 0
        # both converged to a relative KKT residual below 1e-10 on the same mesh: one minimum
        # (measured: equal to 4e-16 relative; the bound is the facet sum's round-off, F eps
        # ~ 1e-13, ten times over, as the energy's error from the residual is ~ r^2)
        assert abs(a["energy"] / b["energy"] - 1.0) < 1e-12
    for (pa, va), (pb, vb) in zip(sorted(new.pressures.items()), sorted(old.pressures.items())):
        # the multiplier's error is of the residual's order: measured 1.9e-12 (90 deg) and
        # 4.6e-12 (45 deg) relative
        assert pa == pb and abs(va / vb - 1.0) < 2e-11
    steps_new = [lv["nit"] for lv in new.levels]
    steps_old = [lv["nit"] for lv in old.levels]
    assert sum(steps_new) < sum(steps_old)
    # measured: 12, 7, 7 (90 deg) and 31, 6, 6 (45 deg) against 13, 12, 16 and 41, 9, 10 (old)
    assert max(steps_new[1:]) <= 8
