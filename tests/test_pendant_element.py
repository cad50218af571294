"""``lisfem.pendant_drop(element=...)``: the default straight edges and circular arcs, each
against the exact pendant drop (lisfem.exact.young_laplace.pendant_drop_exact, a shooting solution)."""

import pytest

import lisfem
from lisfem.exact import young_laplace as yl

# (model, element, resolution, apex tolerance): about 3x the apex depth's error measured at
# bond 1, volume 2 (axisymmetric linear 64: 3.8e-4, arc 32: 8.3e-8; 2D linear 64: 7.7e-5,
# arc 32: 5.0e-9)
CASES = [("axisymmetric", "linear", None, 1.2e-3), ("axisymmetric", "arc", 32, 3e-7),
         ("string", "linear", None, 2.5e-4), ("string", "arc", 32, 2e-8)]


@pytest.mark.parametrize("model,element,resolution,apex_tol", CASES)
def test_pendant_drop_element_matches_the_exact_drop(model, element, resolution, apex_tol):
    s = lisfem.pendant_drop(model, bond=1.0, volume=2.0, resolution=resolution,
                            element=element)
    assert s.element == element
    assert len(s.edges) == (64 if resolution is None else resolution)
    est = lisfem.solve_with_error(s)
    ref = yl.pendant_drop_exact(model, bond=1.0, volume=2.0)
    assert est.success
    p = est.estimates["pressure_drop"]
    # the error estimate bounds the true error (measured |error|/estimate: 0.07 .. 0.8)
    assert abs(p.value - ref.pressure) <= p.error
    assert abs(p.extrapolated - ref.pressure) <= p.error
    assert abs(est.solution.x[0, 1] + ref.height) <= apex_tol


def test_pendant_drop_rejects_an_unknown_element():
    with pytest.raises(ValueError, match="element"):
        lisfem.pendant_drop("axisymmetric", element="quadratic-spline")
