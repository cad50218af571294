"""Axis and legend labels for lisfem's figures: a quantity's output name as matplotlib mathtext,
with its unit (:mod:`lisfem.model.units`). Plain strings; no matplotlib import.

``symbol(name)``        the name's mathtext symbol: ``theta_app`` -> ``\\theta_{\\rm app}``,
                        ``delta_cos_theta_app`` -> ``\\Delta\\cos\\theta_{\\rm app}``,
                        ``h_over_r_wg`` -> ``h/r_{\\rm wg}``; a name whose first word is not a
                        letter, a Greek letter, ``cos``/``sin``/``tan`` or ``delta`` stays words
                        (``energy``, ``pressure drop``). A problem kind may name its own symbols
                        (``ProblemKind.labels``, :mod:`lisfem.model.kinds`); they win.
``axis_label(name)``    ``$symbol$`` and the unit an axis shows: an angle (radians or ``_deg``)
                        in degrees, ``($^\\circ$)``; other quantities are in the problem's own
                        units, which have no name (none shown)
``in_degrees(name)``    is the quantity shown in degrees (an angle in radians, converted)
``value_text(name, v)``  ``$\\theta_{\\rm o} = 10^\\circ$`` (legend entries, titles)
``number(v)``           ``2.1\\times10^{-5}`` (mathtext, no ``$``)

The words ``_deg`` (a unit) and ``_error`` (an error of the quantity: ``\\delta`` in front) are
read off the name as :mod:`lisfem.model.units` reads them.
"""

from __future__ import annotations

from typing import Mapping

from lisfem.model.units import DEGREE, RADIAN, angle_unit

GREEK = ("alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta", "iota", "kappa",
         "lambda", "mu", "nu", "xi", "pi", "rho", "sigma", "tau", "phi", "chi", "psi", "omega")
TRIG = ("cos", "sin", "tan")
DEGREE_SIGN = r"^\circ"


def _atom(words: list) -> str:
    """One symbol: a base letter (or Greek letter) and its subscript words."""
    base, sub = words[0], [w for w in words[1:] if w]
    head = "\\" + base if base in GREEK else base
    if not sub:
        return head
    return head + "_{\\rm " + ",".join(sub) + "}"


def _is_math(word: str) -> bool:
    return len(word) == 1 or word in GREEK or word in TRIG


def symbol(name: str, symbols: Mapping | None = None) -> str:
    """The mathtext body (no ``$``) for ``name``, or the plain words when it is not a symbol
    (see the module docstring); ``symbols`` (name -> mathtext body) are looked up first, for
    the whole name and for the name without its ``_deg`` and ``_error`` words."""
    symbols = dict(symbols or {})
    if name in symbols:
        return symbols[name]
    words = [w for w in str(name).split("_") if w != "deg"]
    error = bool(words) and words[-1] == "error"
    if error:
        words = words[:-1]
    key = "_".join(words)
    if key in symbols:
        body = symbols[key]
        return f"\\delta({body})" if error else body
    if not words or not _is_math(words[0]) and words[0] != "delta":
        text = " ".join(words)
        return ("error of " + text) if error else text
    out, i, prefix = [], 0, ""
    while i < len(words):
        w = words[i]
        if w == "delta":
            prefix += "\\Delta "
            i += 1
            continue
        if w in TRIG:
            prefix += "\\" + w + " "
            i += 1
            continue
        if w == "over":
            out.append("/")
            i += 1
            continue
        j = i + 1                     # the subscript words run to the next "over"
        while j < len(words) and words[j] != "over":
            j += 1
        out.append(prefix + _atom(words[i:j]))
        prefix = ""
        i = j
    body = "".join(out).replace(" /", "/")
    return f"\\delta({body})" if error else body


def is_math(text: str) -> bool:
    """Is ``text`` a symbol (mathtext) rather than plain words."""
    return "\\" in text or "_" in text or len(text) == 1 or "/" in text


def number(value: float, digits: int = 2) -> str:
    """``value`` as mathtext (no ``$``) to ``digits`` significant digits, powers of ten as
    ``2.1\\times10^{-5}``."""
    import math
    if not math.isfinite(value):
        return str(value)
    text = f"{value:.{digits}g}"
    if "e" not in text:
        return text
    mant, exp = text.split("e")
    exp = str(int(exp))
    return f"10^{{{exp}}}" if mant in ("1", "1.0") else f"{mant}\\times10^{{{exp}}}"


def in_degrees(name: str) -> bool:
    """Is ``name`` shown in degrees (an angle in radians is converted for the plot)."""
    return angle_unit(name) == RADIAN


def unit_text(name: str) -> str:
    """The unit an axis of ``name`` shows (mathtext), or ``""`` (problem's own units)."""
    return f"(${DEGREE_SIGN}$)" if angle_unit(name) in (RADIAN, DEGREE) else ""


def axis_label(name: str, symbols: Mapping | None = None) -> str:
    """``$symbol$ (unit)`` for an axis or colour bar of ``name`` (angles in degrees)."""
    s = symbol(name, symbols)
    text = f"${s}$" if is_math(s) else s
    unit = unit_text(name)
    return f"{text} {unit}" if unit else text


def value_text(name: str, value: float, symbols: Mapping | None = None,
               digits: int = 4) -> str:
    """``$symbol = value$`` with a degree sign for an angle; ``value`` in the name's unit
    (radians converted to degrees)."""
    import math
    s = symbol(name, symbols)
    unit = angle_unit(name)
    v = math.degrees(value) if unit == RADIAN else value
    num = f"{v:.{digits}g}"
    if unit is not None:
        num += DEGREE_SIGN
    if is_math(s):
        return f"${s} = {num}$"
    return f"{s} = ${num}$"
