"""Surface Evolver expression grammar: precedence, associativity, atoms, compilation."""

import math

import numpy as np
import pytest

from lisfem.evolver import FeError, load_fe
from lisfem.evolver.expr import compile_formula, const_eval, parse_text


def ev(text, **env):
    return const_eval(parse_text(text), {k.lower(): v for k, v in env.items()})


@pytest.mark.parametrize("text, value", [
    ("2^3^2", 64.0),             # ^ is LEFT associative in SE
    ("2**3**2", 64.0),
    ("-2^2", -4.0),              # ^ binds tighter than unary minus
    ("2^-1", 0.5),
    ("1+2*3", 7.0),
    ("(1+2)*3", 9.0),
    ("7 % 4", 3.0),
    ("7 imod 4", 3.0),
    ("7 idiv 2", 3.0),
    ("10 - 4 - 3", 3.0),
    ("12 / 3 / 2", 2.0),
    ("4 = 1", 3.0),              # '=' is a low-precedence minus
    ("1 + 2 = 1 + 1", 1.0),
    ("2 > 1 ? 5 : 6", 5.0),
    ("0 ? 5 : 6", 6.0),
    ("1 < 2 && 2 < 1", 0.0),
    ("1 < 2 or 2 < 1", 1.0),
    ("not 0", 1.0),
    ("!1", 0.0),
    ("pi", math.pi),
    ("PI/2", math.pi / 2),
    ("sqrt(16) + abs(-2) + sqr(3)", 15.0),
    ("atan2(1, 1)*4", math.pi),
    ("pow(2, 10)", 1024.0),
    ("minimum(3, 4) + maximum(3, 4)", 7.0),
    ("acos(2)", 0.0),            # SE clamps acos/asin arguments to [-1, 1]
    ("ceil(1.2) + floor(1.8)", 3.0),
    ("exp(log(3))", 3.0),
    (".5 + 23. + 5e-1 + 0.7D2", 94.0),
    ("0x1F + 101b", 36.0),
])
def test_constant_values(text, value):
    assert ev(text) == pytest.approx(value, rel=1e-14, abs=1e-14)


def test_parameters_are_case_insensitive():
    assert ev("2*Steep + steep", steep=1.5) == 4.5


def test_undefined_name_is_fe_error_with_position():
    with pytest.raises(FeError) as exc:
        ev("1 + wobble")
    assert exc.value.line == 1 and exc.value.column == 5
    assert "undefined parameter 'wobble'" in str(exc.value)


@pytest.mark.parametrize("text", ["1 +", "(1 + 2", "sqrt(1, 2)", "foo(3)", "*2", "atan2(1)"])
def test_malformed_expressions(text):
    with pytest.raises(FeError):
        ev(text)


def test_arithmetic_errors_are_fe_errors():
    with pytest.raises(FeError):
        ev("1/0")
    with pytest.raises(FeError):
        ev("sqrt(-1)")
    with pytest.raises(FeError):
        ev("10^400")


def test_compiled_formula_numpy_jax_and_gradient():
    import jax

    f = compile_formula(parse_text("STEEP*x + x*y = SHARP"), {"steep": 0.5, "sharp": 0.1})
    assert f.numpy(2.0, 3.0) == pytest.approx(0.5 * 2 + 6 - 0.1)
    assert float(f(2.0, 3.0)) == pytest.approx(6.9)
    gx, gy = jax.grad(f, argnums=(0, 1))(2.0, 3.0)
    assert float(gx) == pytest.approx(3.5) and float(gy) == pytest.approx(2.0)
    assert jax.numpy.asarray(gx).dtype == np.float64
    val, grad = f.value_and_grad(2.0, 3.0)          # plain-Python forward mode
    assert val == pytest.approx(6.9) and grad == pytest.approx([3.5, 2.0])


def test_formula_coordinates_x1_x2_and_vectorised():
    f = compile_formula(parse_text("x1^2 + x2^2 = 4"), {})
    xs = np.array([0.0, 2.0, 1.0])
    ys = np.array([2.0, 0.0, 1.0])
    np.testing.assert_allclose(f.numpy(xs, ys), [0.0, 0.0, -2.0])
    np.testing.assert_allclose(np.asarray(f(xs, ys)), [0.0, 0.0, -2.0])


def test_formula_with_unknown_name_is_rejected_at_compile_time():
    with pytest.raises(FeError, match="undefined parameter 'zz'"):
        compile_formula(parse_text("x + zz"), {})


def test_conditional_formula_gradient():
    import jax

    f = compile_formula(parse_text("x > 0 ? x^2 : -x"), {})
    assert float(jax.grad(f)(3.0, 0.0)) == pytest.approx(6.0)
    assert float(jax.grad(f)(-3.0, 0.0)) == pytest.approx(-1.0)


# --- the "longest legal expression" rule on vertex lines, as SE 2.70 reads them -----------

@pytest.mark.parametrize("coords, xy", [
    # each case checked against `evolver` (print vertex[1].x, vertex[1].y)
    ("2 -1", (2, -1)),
    ("2 - 1 5", (1, 5)),
    ("2 -1+3", (2, 2)),
    ("2 - -1 4", (3, 4)),
    ("2 + 1 7", (3, 7)),
    ("2 -pi", (2, -math.pi)),
    ("2*3 -1", (6, -1)),
    ("2, -1", (2, -1)),
    ("(1+1) (3)", (2, 3)),
])
def test_consecutive_coordinates(coords, xy):
    m = load_fe(f"STRING\nSPACE_DIMENSION 2\nvertices\n1 {coords}\n2 0 0\nedges\n1 1 2\n")
    assert tuple(m.scene.vertices[0]) == pytest.approx(xy)


def test_constant_formula_is_differentiable_and_vectorised():
    import jax

    f = compile_formula(parse_text("2*pi"), {})
    assert float(jax.grad(f)(1.0, 2.0)) == 0.0
    assert np.asarray(jax.vmap(f)(np.zeros(3), np.zeros(3))).shape == (3,)
    assert f.numpy(np.zeros(4), np.zeros(4)).shape == (4,)
