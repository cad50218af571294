"""The core's hooks (lisfem.model.kinds) and the LIS layer that fills them."""

import math
from dataclasses import replace

import lisfem
from lisfem.model import kinds
from lisfem.exact.catalogue import free_bubble, triple_junction
from lisfem.model.diagnosis import diagnose

from helpers import run_python

D = math.radians


def plain_bubble(**kw):
    """A free bubble of no registered kind (the catalogue's bubble has its own, ``free_bubble``):
    for the kinds these tests register by hand."""
    s = free_bubble(**kw)
    return replace(s, metadata={**s.metadata, "kind": "test_plain"})


def _lis(**kw):
    a = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15),
             theta_og_cb=D(15), droplet_volume=1.0, oil_volume=0.002, resolution=8)
    return lisfem.lis.lis_droplet(**{**a, **kw})


def test_the_lis_layer_registers_its_kind():
    kind = kinds.kind_of(_lis())
    assert kind is lisfem.lis.PROBLEM_KIND and kind.measure is lisfem.measure_lis
    assert kinds.kind_of(triple_junction()) is None
    assert kinds.kind_of(free_bubble(resolution=8)).name == "free_bubble"     # lisfem.exact


def test_a_registered_kind_fills_the_diagnosis():
    kind = kinds.register(kinds.ProblemKind(
        name="test_bubble", matches=lambda s: s.metadata.get("kind") == "test_plain",
        diagnose=lambda s: ["planted"]))
    try:
        assert diagnose(plain_bubble(resolution=8)) == ["planted"]
    finally:
        kinds._KINDS.pop(kind.name)
    assert diagnose(plain_bubble(resolution=8)) == []


def test_lis_diagnosis_names_a_missing_vanishing_ridge_angle():
    sc = _lis()
    assert diagnose(sc) == []
    bad = replace(sc, metadata={**sc.metadata, "theta_ow_cb": D(170), "theta_og_cb": D(10)})
    (why,) = diagnose(bad)
    assert "cos(theta_app^S)" in why and "Eq. 2" in why


def test_a_hand_built_lis_scene_gets_its_kind_in_a_fresh_process():
    """Registration is explicit (lisfem.PROBLEM_KINDS), not a side effect of importing
    lisfem.lis: a scene built by hand, with no import of the LIS layer, is measured."""
    code = """
import sys
import numpy as np
from lisfem.model.scene import Scene
from lisfem.model.builtin_terms import Body
from lisfem.model import kinds
assert not any(m.startswith("lisfem.lis") for m in sys.modules), sorted(sys.modules)
# a scene with the LIS interfaces and landmarks (the kind's matches), built by hand
v = np.array([[0, 1], [1, 0], [1.5, 0], [2, 0]], float)
s = Scene(model="string", vertices=v, edges=[(0, 1), (1, 2), (1, 3)], tensions=1.0,
          fixed=np.zeros(4, bool), vertex_constraints=((),) * 4, edge_interface=[0, 1, 2],
          interface_names=("wg", "ow", "og"),
          landmarks=dict(triple=1, contact_ow=2, contact_og=3))
k = kinds.kind_of(s)
print(k.name, k.measure.__module__, k.report_key)
"""
    out = run_python("-c", code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["lis_droplet", "lisfem.lis.measure", "lis"]


def test_a_subcommand_finds_the_kind_that_serves_it():
    assert kinds.for_command("lis") is lisfem.lis.PROBLEM_KIND
    assert kinds.for_command("reproduce") is lisfem.lis.PROBLEM_KIND
    try:
        kinds.for_command("no_such_command")
    except KeyError as exc:
        assert "no_such_command" in str(exc) and "'lis'" in str(exc)
    else:
        raise AssertionError("for_command found a kind for an unknown subcommand")


def test_a_kinds_plot_quantities_and_fit_check_reach_the_core():
    """The hooks of a kind registered by hand: its plot quantities are preferred by the sweep
    plot, and its ``check_fit`` stops a fit with its text (the core names no quantity)."""
    import pytest
    from lisfem.studies.fitting import FitError, fit
    from lisfem.io.sweep_plot import preferred
    seen = []

    def check(scene, data, free, builder):
        seen.append((sorted(data), tuple(free), builder))
        return "planted reason"

    kind = kinds.register(kinds.ProblemKind(
        name="test_bubble", matches=lambda s: s.metadata.get("kind") == "test_plain",
        check_fit=check, plot_quantities=("test_quantity",)))
    try:
        order = preferred()
        assert "test_quantity" in order and order.index("test_quantity") < order.index("energy")
        with pytest.raises(FitError, match="planted reason"):
            fit(plain_bubble, {"energy": (6.0, 0.1)}, free={"volume": 3.0},
                fixed=dict(resolution=8))
        assert seen == [(["energy"], ("volume",), plain_bubble)]
    finally:
        kinds._KINDS.pop(kind.name)
    assert "test_quantity" not in preferred()
