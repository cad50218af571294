"""Element formulas have one source: the NumPy evaluation and the JAX kernels run the same code."""

from dataclasses import replace

import numpy as np
import pytest

import lisfem
from lisfem.model import integrals
from lisfem.runtime.kernels import jnp
from lisfem.assembly.problem import evaluate
from lisfem.model.elements import ELEMENTS, Element, array_module

RNG = np.random.default_rng(3)
d = np.radians


@pytest.mark.parametrize("model", sorted(ELEMENTS))
@pytest.mark.parametrize("term", ["measure", "content", "moment"])
def test_numpy_over_all_edges_equals_jax_per_edge(model, term):
    fn = getattr(ELEMENTS[model], term)
    P0, P1 = RNG.uniform(0.1, 2.0, (2, 20, 2))
    vec = fn(P0, P1)                                    # NumPy, all edges at once
    assert isinstance(vec, np.ndarray) and vec.shape == (20,)
    one = [float(fn(jnp.asarray(a), jnp.asarray(b))) for a, b in zip(P0, P1)]
    np.testing.assert_allclose(vec, one, rtol=1e-15, atol=0)


def test_array_module_and_element_room_for_own_dofs():
    assert array_module(np.zeros(2)) is np and array_module(jnp.zeros(2)) is jnp
    for el in ELEMENTS.values():
        assert issubclass(el, Element) and el.n_dofs == 0    # straight: end points only


@pytest.mark.parametrize("scene", [
    lisfem.lis_droplet(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15),
                       theta_og_cb=d(15), droplet_volume=1.0, oil_volume=0.002, resolution=8),
    lisfem.sessile_drop("axisymmetric", volume=1.0, theta_young=1.2, resolution=8),
    lisfem.free_bubble("axisymmetric", resolution=8),
], ids=["lis", "sessile-axi", "bubble-axi"])
@pytest.mark.parametrize("gravity", [0.0, 2.5])
def test_numpy_totals_equal_the_assembly(scene, gravity):
    if gravity:
        scene = replace(scene, gravity=gravity,
                        bodies=tuple(replace(b, density=1.0 + j) for j, b in
                                     enumerate(scene.bodies)))
    e, vols = evaluate(scene)
    assert integrals.energy(scene) == pytest.approx(e, rel=1e-13, abs=1e-14)
    got = integrals.body_volumes(scene)
    for k, v in vols.items():
        assert got[k] == pytest.approx(v, rel=1e-13, abs=1e-14)


def test_fe_measure_is_retired():
    import importlib.util
    assert importlib.util.find_spec("lisfem.evolver.measure") is None


def _element_name_comparisons(path):
    """``(line, text)`` of every comparison in a source file with an element name (a string
    constant that names an element, alone or in a tuple/list/set literal)."""
    import ast

    from lisfem.model.elements import element_names
    names = set(element_names())

    def names_in(node):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            return node.value in names
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            return any(names_in(x) for x in node.elts)
        return False

    text = path.read_text()
    out = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Compare) and any(names_in(x)
                                                 for x in [node.left, *node.comparators]):
            out.append((node.lineno, ast.get_source_segment(text, node)))
        if isinstance(node, ast.match_case) and names_in(getattr(node.pattern, "value", None)):
            out.append((node.pattern.lineno, "case"))
    return out


def test_no_module_outside_the_elements_compares_an_element_name():
    """Elements own their geometry (issue 20): no module but lisfem/model/elements.py branches on an
    element's name; the rest asks the element class (:func:`lisfem.model.elements.element_of`)."""
    import pathlib

    import lisfem
    root = pathlib.Path(lisfem.__file__).parent
    found = {str(p.relative_to(root)): hits for p in sorted(root.rglob("*.py"))
             if p.name != "elements.py" and (hits := _element_name_comparisons(p))}
    assert not found, f"element-name branches outside lisfem/model/elements.py: {found}"


def test_the_source_walk_finds_element_name_comparisons(tmp_path):
    """The walk above can fail: it finds each form of comparison in a planted file."""
    bad = tmp_path / "bad.py"
    bad.write_text('if scene.element == "arc":\n    pass\n'
                   'x = element in ("linear", "arc")\n'
                   'y = "linear" != e\n'
                   'z = scene.model == "string"\n')
    assert [line for line, _ in _element_name_comparisons(bad)] == [1, 3, 4]
