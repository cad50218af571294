"""Numbers printed to the digits they have (lisfem.model.numfmt): two digits of error rounded up, the
value to the same decimal place, a stated default for values without an estimate."""

import math

import pytest

from lisfem.model import numfmt
from lisfem.model.numfmt import PM, error_only, pair, plain, with_error


@pytest.mark.parametrize("value,error,text", [
    (1.24763813854133, 9.5e-06, f"1.2476381 {PM} 0.0000095"),
    (1.24763813854133, 9.41e-06, f"1.2476381 {PM} 0.0000095"),     # rounded up, never down
    (-2.25258365936036, 7.9e-05, f"-2.252584 {PM} 0.000079"),
    (1.2, 9.96e-6, f"1.200000 {PM} 0.000010"),                    # 9.96 -> 10: one digit less
    (0.001, 0.0023, f"0.0010 {PM} 0.0023"),                       # error larger than the value
    (81.6727022, 2.4e-05, f"81.672702\N{DEGREE SIGN} {PM} 0.000024\N{DEGREE SIGN}"),
    (3.2e-9, 4.1e-12, f"(3.2000 {PM} 0.0041)e-09"),               # a shared power of ten
    (1234567.3, 123.4, f"(1.23457 {PM} 0.00013)e+06"),
    (12.5, 3.0, f"12.5 {PM} 3.0"),
])
def test_value_with_error(value, error, text):
    unit = "\N{DEGREE SIGN}" if "\N{DEGREE SIGN}" in text else ""
    assert with_error(value, error, unit) == text


def test_the_printed_interval_contains_the_estimate():
    # the printed error is at least the estimate, and the printed value is within half a unit
    for value, error in [(math.pi, 1.234e-7), (-math.e * 1e3, 0.0456), (0.7071, 9.99e-5)]:
        v, e = pair(value, error)
        unit = 10.0 ** -len(e.split(".")[1]) if "." in e else 1.0
        assert float(e) >= error and float(e) < error + unit * 1.0000001
        assert abs(float(v) - value) <= unit / 2 * 1.0000001
        assert len(e.replace(".", "").lstrip("0")) == numfmt.ERROR_DIGITS


def test_values_without_an_estimate_get_the_default_digits():
    assert plain(0.500000000000001) == "0.5"
    assert plain(1.2025864653541) == "1.2025865"
    assert plain(90.0, "\N{DEGREE SIGN}") == "90\N{DEGREE SIGN}"
    assert plain(None) == "n/a" and plain(128) == "128"
    assert with_error(0.500000000000001, None) == "0.5"
    assert with_error(None, 1e-3) == "n/a"
    assert with_error(2.0, math.nan) == f"2 {PM} nan"     # never a silent drop of the error


def test_errors_alone():
    assert error_only(9.24e-3) == "9.3e-03" and error_only(2.5e-8) == "2.5e-08"
    assert error_only(None) == "-"
