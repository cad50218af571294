"""The core's hooks (lisfem.kinds) and the LIS layer that fills them."""

import math
from dataclasses import replace

import lisfem
from lisfem import kinds
from lisfem.catalogue import free_bubble
from lisfem.diagnosis import diagnose

D = math.radians


def _lis(**kw):
    a = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15),
             theta_og_cb=D(15), droplet_volume=1.0, oil_volume=0.002, resolution=8)
    return lisfem.lis.lis_droplet(**{**a, **kw})


def test_the_lis_layer_registers_its_kind():
    kind = kinds.kind_of(_lis())
    assert kind is lisfem.lis.PROBLEM_KIND and kind.measure is lisfem.measure_lis
    assert kinds.kind_of(free_bubble(resolution=8)) is None


def test_a_registered_kind_fills_the_diagnosis():
    kind = kinds.register(kinds.ProblemKind(
        name="test_bubble", matches=lambda s: s.metadata.get("kind") == "free_bubble",
        diagnose=lambda s: ["planted"]))
    try:
        assert diagnose(free_bubble(resolution=8)) == ["planted"]
    finally:
        kinds._KINDS.pop(kind.name)
    assert diagnose(free_bubble(resolution=8)) == []


def test_lis_diagnosis_names_a_missing_vanishing_ridge_angle():
    sc = _lis()
    assert diagnose(sc) == []
    bad = replace(sc, metadata={**sc.metadata, "theta_ow_cb": D(170), "theta_og_cb": D(10)})
    (why,) = diagnose(bad)
    assert "cos(theta_app^S)" in why and "Eq. 2" in why
