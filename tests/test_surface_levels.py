"""The surface accuracy loop's bars (lisfem.accuracy.surface_levels) on measured levels, against
exact answers: the four-level bar at the extrapolants' own order (extrapolant_order_bar).

Independent references: the exact spherical cap (:func:`lisfem.exact.reference.cap_3d_exact`)
for the drop's levels (docs/surface-model.md table 6 and "The 1e-8 target": the solver's level
energies from mound.fe's ``re`` start), the axisymmetric LIS droplet for the 3D one's levels
(docs/surface-model.md "The fourth level with meridians", benchmarks/lis3d_levels.py), and
closed-form sequences whose limit is known. The measured ratios are in docs/surface-model.md
("Bars of four levels").
"""

import math

import pytest

from lisfem.accuracy.extrapolation import best_levels
from lisfem.accuracy.surface_levels import (OBSERVED_ORDER_SAFETY, ORDER_ABOVE_MARGIN,
                                            extrapolant_order_bar, surface_best_levels)
from lisfem.exact.reference import cap_3d_exact, catenoid_bridge, plates_drop_exact

#: the drop's level energies, 24 to 24,576 facets (volume 1; table 6 and the 1e-8 table)
CAP_LEVELS = {
    90: (3.952381262876, 3.865742680058, 3.845090054673, 3.840003550949, 3.838737847494,
         3.838421864712),
    45: (1.917250707508, 1.883425438296, 1.875257674417, 1.873241619081, 1.872740067957,
         1.872614889960),
}
ED = [2 ** k for k in range(6)]


def _ratio(values, exact, n, rule=surface_best_levels, noise=1e-10):
    best, err, asym = rule([dict(energy=v) for v in values[:n]], [2 ** k for k in range(n)],
                           noise=noise)
    return err["energy"] / abs(best["energy"] - exact), asym["energy"]


@pytest.mark.parametrize("theta, lo, hi, old_lo", [(90, 2.5, 3.5, 4.5), (45, 2.4, 3.4, 3.6)])
def test_four_level_bar_of_the_cap_at_its_extrapolants_order(theta, lo, hi, old_lo):
    """Four levels (24 to 1,536 facets): the extrapolants converge at order 3.72 (90 deg) and
    3.48 (45 deg), so the bar 3 |R_N - R_{N/2}| / (2^q - 1) holds the exact cap at 2.96 and
    2.84 times the true error (measured), where the estimator's order-2 bar of the
    extrapolants is 4.99 and 4.01 times it."""
    exact = cap_3d_exact(1.0, math.radians(theta)).energy
    ratio, asym = _ratio(CAP_LEVELS[theta], exact, 4)
    assert asym and lo < ratio < hi, ratio
    old, _ = _ratio(CAP_LEVELS[theta], exact, 4, rule=best_levels)
    assert old > old_lo, old


@pytest.mark.parametrize("theta", [90, 45])
def test_every_window_of_the_cap_levels_holds_the_exact_cap(theta):
    """Three to six levels: every bar at least the true error and at most about 5 times it
    (measured 5.05, 2.96, 3.86, 2.42 at 90 deg; 4.21, 2.84, 5.10, 2.90 at 45 deg)."""
    exact = cap_3d_exact(1.0, math.radians(theta)).energy
    for n in range(3, 7):
        ratio, _ = _ratio(CAP_LEVELS[theta], exact, n)
        assert 2.0 < ratio < 5.5, (n, ratio)


def _levels(law, n=7):
    """``law(h)`` at h = 1, 1/2, ... (n levels)."""
    return [law(2.0 ** -k) for k in range(n)]


def test_a_clean_h4_term_gets_the_safety_factor_times_its_error():
    """E = 1 + h^2 + 0.5 h^4: the extrapolants' error is exactly a power, so the bar is the
    safety factor times it (the estimator's order-2 bar 6.25 times)."""
    v = _levels(lambda h: 1.0 + h * h + 0.5 * h ** 4, 4)
    bar = extrapolant_order_bar(v, [2.0] * 3)
    true = abs(v[-1] + (v[-1] - v[-2]) / 3 - 1.0)
    assert bar / true == pytest.approx(OBSERVED_ORDER_SAFETY, rel=1e-6)
    assert _ratio(v, 1.0, 4, rule=best_levels)[0] == pytest.approx(6.25, rel=1e-6)


@pytest.mark.parametrize("a, b, c, hi", [(0.1078, 0.0058, -0.0025, 5.0),
                                         (0.0427, 0.0015, -0.0019, 5.0),
                                         (0.1078, 0.0058, 0.0025, math.inf),
                                         (0.0427, 0.0015, 0.0019, math.inf)])
def test_an_h4_log_h_term_is_held_on_every_window(a, b, c, hi):
    """The drop's measured expansion E = E* + a h^2 + b h^4 + c h^4 log h (the 90 and 45 degree
    fits of docs/surface-model.md "The contact line's term"), four to eight levels: every bar
    holds the limit, within 5 times it (measured 3.0-3.9; from five levels the second step's
    values are a pure h^4, so its bar is exactly 3 times their error); with the log term's
    sign flipped the terms cancel on some windows and the bars are wider (up to 34 times,
    measured), but they hold."""
    v = _levels(lambda h: 2.0 + a * h * h + b * h ** 4 + c * h ** 4 * math.log(h), 8)
    for n in range(4, 9):
        ratio, asym = _ratio(v, 2.0, n, noise=1e-16)
        assert 1.0 < ratio < hi, (n, ratio, asym)


def test_the_bar_declines_where_the_order_is_not_between_2_and_4():
    """None for fewer than four values, extrapolants that do not converge or differ by no more
    than the noise floor, an order below 2
    (an h^1.8 term: the estimator's own bar at min(q, 2) is Roache's) or above 4 (they
    straddle the limit: the estimator's guard applies)."""
    r = [2.0] * 3
    assert extrapolant_order_bar([4.0, 3.0, 2.5], r[:2]) is None
    slow = _levels(lambda h: 1.0 + h * h + 0.2 * h ** 1.8, 4)
    assert extrapolant_order_bar(slow, r) is None
    fast = _levels(lambda h: 1.0 + h * h + h ** 6, 4)
    assert extrapolant_order_bar(fast, r) is None
    wobble = [1.0, 0.75, 0.7, 0.71]
    assert extrapolant_order_bar(wobble, r) is None
    clean = _levels(lambda h: 1.0 + h * h + h ** 4, 4)
    assert extrapolant_order_bar(clean, r, None) is None
    assert extrapolant_order_bar(clean, r) is not None
    assert extrapolant_order_bar(clean, r, floor=0.02) is None      # |R_N - R_{N/2}| 1.46e-2


#: the 3D LIS droplet with meridians at Cassie-Baxter 30 deg, 108 to 6,912 facets, and the
#: axisymmetric droplet's values (docs/surface-model.md "The fourth level with meridians")
LIS_CB30 = {"pressure_oil": ((-2.30524959, -2.309255271, -2.319799279, -2.323334875),
                             -2.324586467),
            "b": ((0.8836876596, 0.8658590342, 0.862084808, 0.8612095723), 0.8609244977)}


@pytest.mark.parametrize("name, lo, hi", [("pressure_oil", 4.0, 6.0), ("b", 3.5, 5.5)])
def test_lis_droplet_four_levels_at_cb30(name, lo, hi):
    """P_oil and b at Cassie-Baxter 30 deg: the bars hold the axisymmetric droplet's values at
    5.13 and 4.55 times the difference (measured; 6.84 and 5.69 with the order-2 bar)."""
    values, ax = LIS_CB30[name]
    best, err, asym = surface_best_levels([{name: v} for v in values], ED[:4], noise=1e-10)
    ratio = err[name] / abs(best[name] - ax)
    assert asym[name] and lo < ratio < hi, ratio


def _exact(case):
    kind, name = case.split(".")
    if kind.startswith("plates"):
        ex = plates_drop_exact(1.0, 1.0, math.radians(float(kind[6:])))
        return ex.energy if name == "energy" else ex.pressure
    if kind == "catenoid":
        return catenoid_bridge(0.8).area
    return cap_3d_exact(1.0, math.radians(90.0)).contact_radius


#: measured levels whose h^2 extrapolants converge slightly faster than order 4 (their observed
#: order in the comment): the plates drop (24 to 1,536 facets), the catenoid of neck 0.8 between
#: rings of radius 1 (40 to 2,560 facets, lid included), the drop's wetted radius at 90 degrees
#: (24 to 6,144 facets, mound.fe's re start; the last four levels decide), each with the bar over
#: its true error measured with and without the margin above 4 (docs/surface-model.md, "Bars of
#: four levels")
ABOVE_FOUR = {
    "plates90.energy": ((3.677389902178, 3.576294875429, 3.552653032206, 3.546837793491),
                        3.27, 6.81),                                          # 4.10
    "plates90.pressure": ((1.885777524003, 1.799024856513, 1.77899386233, 1.774082538657),
                          3.28, 6.83),                                        # 4.10
    "plates60.energy": ((2.581837622806, 2.42116353241, 2.383435701759, 2.374144609358),
                        3.31, 6.90),                                          # 4.11
    "plates60.pressure": ((0.8755350609158, 0.7435023503598, 0.7123370878468,
                           0.7046486475932), 3.49, 7.27),                     # 4.16
    "catenoid.energy": ((6.455091564102, 6.525737723844, 6.549031452833, 6.555154386923),
                        3.61, 7.52),                                          # 4.23
    "cap90.contact_radius": ((0.803093809899, 0.7867319940644, 0.7828609437164,
                              0.7819087716343, 0.7816716190893), 3.53, 7.36),  # 4.13
}


@pytest.mark.parametrize("case", sorted(ABOVE_FOUR))
def test_extrapolants_slightly_faster_than_order_4_get_the_order_4_bar(case):
    """Extrapolants whose observed order is within ORDER_ABOVE_MARGIN above 4: the bar is
    Roache's at order 4 on the estimator's guard (the previous difference at order 4), about
    3.3-3.6 times the true error against the exact answer, where the guard with the order-2 bar
    gave 6.8-7.5 (measured)."""
    values, measured, before = ABOVE_FOUR[case]
    exact = _exact(case)
    n = len(values)
    ratio, asym = _ratio(values, exact, n)
    assert asym and measured - 0.3 < ratio < measured + 0.3, ratio
    old, _ = _ratio(values, exact, n, rule=best_levels)
    if n == 4:                   # from five levels the second step is tried as well
        assert before - 0.3 < old < before + 0.3, old


def _from_extrapolant_errors(errors, first=0.1):
    """Values ``v_0 = 1 + first, v_k`` whose h^2 extrapolants ``R_k = v_k + (v_k - v_{k-1}) / 3``
    have the given errors from the limit 1."""
    v = [1.0 + first]
    for e in errors:
        v.append((3.0 * (1.0 + e) + v[-1]) / 4.0)
    return v


def test_a_straddle_above_the_margin_keeps_the_guard():
    """The one straddle measured (axisymmetric theta_app, docs/accuracy.md item 3: extrapolant
    errors -3.6e-4, -7.5e-6, +5.9e-6, order 4.72) is above 4 (1 + ORDER_ABOVE_MARGIN): no
    order bar, the estimator's guard, which holds it (1.5 times); the order-4 bar would fail."""
    v = _from_extrapolant_errors([-3.6e-4, -7.5e-6, 5.9e-6])
    r = [2.0] * 3
    assert 4.0 * (1.0 + ORDER_ABOVE_MARGIN) < math.log2(3.525e-4 / 1.34e-5) < 4.8
    assert extrapolant_order_bar(v, r) is None
    ratio, asym = _ratio(v, 1.0, 4)
    assert asym and 1.3 < ratio < 1.7, ratio
    assert OBSERVED_ORDER_SAFETY * 1.34e-5 / 15.0 < 5.9e-6      # at order 4: 0.45 times


def test_a_one_sided_h6_term_above_order_4_is_held_about_3_times():
    """E = 1 + h^2 + h^4 + c h^6 with c = 0.02 .. 0.3: the extrapolants converge at order
    4.03-4.34 and their error is below |R_N - R_{N/2}| / 15, so the order-4 bar on the guard's
    difference holds it 3.07-4.09 times (measured; the guard with the order-2 bar 6.4-8.5)."""
    for c in (0.02, 0.1, 0.3):
        v = _levels(lambda h: 1.0 + h * h + h ** 4 + c * h ** 6, 4)
        R = [v[k] + (v[k] - v[k - 1]) / 3 for k in (1, 2, 3)]
        q = math.log2((R[1] - R[0]) / (R[2] - R[1]))
        assert 4.0 < q <= 4.0 * (1.0 + ORDER_ABOVE_MARGIN), (c, q)
        ratio, asym = _ratio(v, 1.0, 4, noise=1e-16)
        assert asym and 3.0 < ratio < 4.3, (c, q, ratio)
