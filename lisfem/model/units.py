"""Units carried by names: the one rule every lisfem output (CSV, JSON, xarray) follows.

- An angle-valued name without ``deg`` among its ``_``-separated words is in **radians**
  (``theta_app``, ``theta_app_error``, ``theta_app_minus_eq13``, ``theta_ow_cb``).
- ``<name>_deg`` is the same quantity in **degrees** (``theta_app_deg``; a datafile's LIS angle
  PARAMETER swept from the command line, ``theta_ow_cb_deg``, as the file declares it).
- An error ``<name>_error`` is in the unit of ``<name>``: ``theta_app_deg_error`` in degrees,
  ``theta_app_extrapolated_error`` in radians.
- Angle-valued names have a word ``theta`` not preceded by ``cos``/``sin``/``tan``
  (``cos_theta_app`` is a number, not an angle). Every other quantity is in the problem's own
  units (none imposed; tensions relative to ``gamma_wg = 1`` in the LIS builders).

The outputs also say it in a units block (:func:`angle_units`): the sweep CSV's ``# units:``
line, the JSON's top-level ``units`` entry (dotted key paths), the xarray variables'
``attrs["units"]``. Unit names are those of UDUNITS/CF conventions (``radian``, ``degree``).
One exception, named in the units block: an angle-named datafile PARAMETER that no problem kind
declares keeps its name and the file's unit, :data:`FILE_UNIT` (the LIS angles are declared in
degrees, so they are ``<name>_deg``).
Hand-written (a few lines); a units library (pint) would carry units on values, not on names.
"""

from __future__ import annotations

from typing import Iterable, Mapping

RADIAN = "radian"
DEGREE = "degree"
#: the unit of an angle-named datafile PARAMETER that no problem kind declares (``theta_young``
#: of a sessile-drop file): as the file writes it, which lisfem cannot know
FILE_UNIT = "as in the datafile"
#: the suffix of a name in degrees
DEG = "_deg"

_TRIG = ("cos", "sin", "tan")

#: the rule in one line (the xarray Dataset's ``attrs["units_rule"]``)
UNITS_RULE = ("angles in radians; a name with _deg in degrees; <name>_error in the unit of "
              "<name>; other quantities in the problem's own units")


def angle_unit(name: str) -> str | None:
    """``"radian"`` or ``"degree"`` for an angle-valued name (its last dotted part), else None."""
    words = str(name).rsplit(".", 1)[-1].split("_")
    for i, w in enumerate(words):
        if w == "theta":
            if i > 0 and words[i - 1] in _TRIG:
                return None
            return DEGREE if "deg" in words else RADIAN
    return None


def degree_name(name: str) -> str:
    """The name of ``name``'s copy in degrees (``theta_app`` -> ``theta_app_deg``)."""
    return name + DEG


def angle_units(names: Iterable[str]) -> dict:
    """``{name: unit}`` for the angle-valued names among ``names`` (in their order)."""
    out = {}
    for n in names:
        u = angle_unit(n)
        if u is not None:
            out[n] = u
    return out


def json_units(data: Mapping, prefix: str = "", skip=("mesh", "units"),
               inherited: str | None = None) -> dict:
    """``{key path: unit}`` for every angle-valued number (or list of numbers, or null) of a
    nested JSON record: keys joined by ``.``, a list of records as ``[]``
    (``accuracy.level_errors[].theta_app``). A key under an angle's key holds that angle's
    unit (``data.theta_app.value``). The top-level keys ``skip`` are left out."""
    out = {}
    for k, v in data.items():
        if not prefix and k in skip:
            continue
        path = f"{prefix}{k}"
        unit = angle_unit(k) or inherited
        if isinstance(v, Mapping):
            out.update(json_units(v, path + ".", skip, unit))
        elif isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
            for x in v:
                out.update(json_units(x, path + "[].", skip, unit))
        elif unit is not None and (v is None or isinstance(v, (int, float, list))
                                   and not isinstance(v, bool)):
            out[path] = unit
    return out


def derivative_units(block: Mapping, prefix: str, file_parameters=()) -> dict:
    """``{path: unit}`` for a derivatives block ``{quantity: {parameter: d quantity / d
    parameter, <parameter>_error: its error}}`` at ``prefix`` where an angle is involved:
    ``"radian/degree"``, ``"unit of h per degree"`` (a quantity in the problem's own units),
    ``"radian per unit of oil_volume"`` (a parameter in the problem's own units, or one of
    ``file_parameters``: an angle-named datafile PARAMETER in the file's unit, :data:`FILE_UNIT`)."""
    out = {}
    for q, row in block.items():
        if not isinstance(row, Mapping):
            continue
        uq = angle_unit(q)
        for p in row:
            base = p[: -len("_error")] if p.endswith("_error") else p
            up = None if base in file_parameters else angle_unit(base)
            if uq is None and up is None and base not in file_parameters:
                continue
            if uq is not None and up is not None:
                unit = f"{uq}/{up}"
            elif up is not None:
                unit = f"unit of {q} per {up}"
            else:
                unit = f"{uq or 'unit of ' + q} per unit of {base}"
            out[f"{prefix}{q}.{p}"] = unit
    return out
