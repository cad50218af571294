"""Numbers printed to the digits they have: a value with its error in one conventional form.

A value with an error estimate is printed as ``value ± error`` with the error to
:data:`ERROR_DIGITS` (2) significant digits, rounded *up* (a printed error is never smaller than
the estimate), and the value rounded to the same decimal place::

    with_error(1.24763813854133, 9.5e-06)    ->  '1.2476381 ± 0.0000095'
    with_error(81.6727022, 2.4e-05, "°")     ->  '81.672702° ± 0.000024°'
    with_error(3.2e-9, 4.1e-12)              ->  '(3.2000 ± 0.0041)e-09'

Fixed-point notation is used while the larger of ``|value|`` and the error is in
``[1e-4, 1e6)`` and the error's last digit is no finer than ``1e-15``; otherwise both share one
power of ten, as in the last example. A value with no error estimate (a volume, a target,
the engine's values after ``--commands``) is printed to :data:`DEFAULT_DIGITS` (8) significant
digits: ``plain(0.500000000000001) -> '0.5'``. This is a convention, not a claim that the
discretisation is that accurate; only a value with ``± error`` says how many digits are known.

The text reports (``lisfem run``, ``lisfem lis``, ``lisfem sweep``'s console lines, the docs'
generated blocks) use this module, and so do the short reprs of the results (``Solution``,
``ErrorEstimate``, ``Sensitivities``, ``FitResult``, ``SweepResult``): it sits in ``model/``, beside
:mod:`lisfem.model.units`, so that every stage can print through it. JSON and CSV files keep
full precision (``repr``).
Pure string formatting; exact decimal rounding with the standard library's :mod:`decimal`.
"""

from __future__ import annotations

import decimal
import math

#: significant digits of a printed error
ERROR_DIGITS = 2
#: significant digits of a printed value that has no error estimate
DEFAULT_DIGITS = 8

PM = "\N{PLUS-MINUS SIGN}"
_FIXED_RANGE = (1e-4, 1e6)
_FINEST_FIXED = -15


def plain(value, unit: str = "", digits: int = DEFAULT_DIGITS) -> str:
    """``value`` to ``digits`` significant digits (``"n/a"`` for None; ints as they are)."""
    if value is None:
        return "n/a"
    if isinstance(value, (int,)) and not isinstance(value, bool):
        return f"{value}{unit}"
    v = float(value)
    if not math.isfinite(v):
        return f"{v}{unit}"
    text = f"{v:.{digits}g}"
    return ("0" if text == "-0" else text) + unit


def _decimal(x: float) -> decimal.Decimal:
    return decimal.Decimal(repr(float(x)))


def error_place(error: float, digits: int = ERROR_DIGITS) -> tuple:
    """``(rounded error as a Decimal, q)``: ``error`` rounded up to ``digits`` significant
    digits, its last digit at ``10**q``."""
    e = _decimal(error)
    q = e.adjusted() - (digits - 1)
    r = e.quantize(decimal.Decimal(1).scaleb(q), rounding=decimal.ROUND_CEILING)
    if r.adjusted() > e.adjusted():          # 9.96 -> 10: one digit coarser
        q += 1
        r = e.quantize(decimal.Decimal(1).scaleb(q), rounding=decimal.ROUND_CEILING)
    return r, q


def pair(value, error, digits: int = ERROR_DIGITS) -> tuple:
    """``(value text, error text)`` in fixed-point notation, the error rounded up to ``digits``
    significant digits and the value to the same decimal place (the cells of a table or CSV
    summary). No usable error (None, nan, inf, 0): ``(plain(value), plain(error))``."""
    if value is None or error is None or not math.isfinite(float(value)) \
            or not math.isfinite(float(error)) or not float(error) > 0:
        return plain(value), plain(error)
    r, q = error_place(float(error), digits)
    step = decimal.Decimal(1).scaleb(q)
    v = _decimal(value).quantize(step, rounding=decimal.ROUND_HALF_EVEN)
    places = max(-q, 0)
    vt = f"{v:.{places}f}"
    if float(v) == 0:
        vt = vt.lstrip("-")
    return vt, f"{r:.{places}f}"


def with_error(value, error, unit: str = "", digits: int = ERROR_DIGITS) -> str:
    """``value ± error`` (see the module docstring); ``plain(value)`` when ``error`` is None,
    and ``plain(value) ± error`` when the error is not a positive finite number."""
    if value is None:
        return "n/a"
    if error is None:
        return plain(value, unit)
    v, e = float(value), float(error)
    if not math.isfinite(v) or not math.isfinite(e) or not e > 0:
        return f"{plain(v, unit)} {PM} {plain(e, unit)}"
    _, q = error_place(e, digits)
    top = max(abs(v), e)
    if _FIXED_RANGE[0] <= top < _FIXED_RANGE[1] and q >= _FINEST_FIXED:
        vt, et = pair(v, e, digits)
        return f"{vt}{unit} {PM} {et}{unit}"
    k = math.floor(math.log10(top))
    scale = 10.0 ** k
    vt, et = pair(v / scale, e / scale, digits)
    return f"({vt} {PM} {et})e{k:+03d}{unit}"


def error_only(error, digits: int = ERROR_DIGITS) -> str:
    """An error by itself (a table of estimated errors): ``digits`` significant digits,
    rounded up, in ``e`` notation (``9.2e-03``); ``-`` for None."""
    if error is None:
        return "-"
    e = float(error)
    if not math.isfinite(e) or not e > 0:
        return plain(e)
    r, _ = error_place(e, digits)
    return f"{float(r):.{digits - 1}e}"


# --- short reprs of results ----------------------------------------------------------------------

def quantity(name: str, value, error=None) -> str:
    """A named quantity as a result's repr prints it: :func:`with_error` (``plain`` without an
    error), and an angle in radians (by its name, :func:`lisfem.model.units.angle_unit`) also
    in degrees: ``'1.5053077 ± 0.0000011 (86.248020° ± 0.000063°)'``; a ``*_deg`` name gets
    the degree sign."""
    from lisfem.model.units import DEGREE, RADIAN, angle_unit
    unit = angle_unit(name)
    if unit == DEGREE:
        return with_error(value, error, "\N{DEGREE SIGN}")
    text = with_error(value, error)
    if unit == RADIAN and value is not None and math.isfinite(float(value)):
        deg = with_error(math.degrees(float(value)),
                         None if error is None else math.degrees(float(error)), "\N{DEGREE SIGN}")
        text += f" ({deg})"
    return text


def record(title: str, items) -> str:
    """A result's repr as SciPy prints ``OptimizeResult``: the title line, then one
    ``key: text`` line per ``(key, text)`` item, the keys right-aligned (items whose text is
    None are left out; a text of several lines is indented under its first)."""
    items = [(str(k), str(v)) for k, v in items if v is not None]
    width = max((len(k) for k, _ in items), default=0) + 2
    lines = [title]
    for k, v in items:
        first, *rest = v.split("\n")
        lines.append(f"{k:>{width}}: {first}")
        lines.extend(" " * (width + 2) + r for r in rest)
    return "\n".join(lines)


def table(rows) -> str:
    """Rows of texts (the first the header) as left-aligned columns two spaces apart."""
    rows = [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in rows if i < len(r)) for i in range(max(map(len, rows)))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows)


def names_list(names, limit: int = 6) -> str:
    """``'a, b, c and 4 more'``: at most ``limit`` names, then how many are left out."""
    names = list(names)
    head = ", ".join(names[:limit])
    return head + (f" and {len(names) - limit} more" if len(names) > limit else "")
