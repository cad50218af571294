"""The problem kinds of the catalogue's drops: ``sessile_drop``, ``pendant_drop``,
``free_bubble`` and ``liquid_bridge`` (:mod:`lisfem.model.kinds`), their measures
(:mod:`lisfem.exact.measure`) with error bars in ``solve_with_error``, the JSON block and summary lines of ``lisfem run``, the
sweeps' columns and the sensitivities (:mod:`lisfem.exact.differentiable`).

Declared in ``lisfem.PROBLEM_KINDS`` and loaded by the registry on first use; importing this
module registers nothing by itself. A scene is of a kind by its ``metadata["kind"]`` (the
builders write it) or, read from a datafile, by its landmarks (:func:`lisfem.exact.measure.
kind_name`).

The accuracy target: ``accuracy=A`` still applies to the energy and the pressures only
(``targeted=()``), as before these kinds existed, so a target meets the same tolerances on the
same levels; every measure gets its error bar all the same, and ``accuracy={"apex_height":
tol}`` targets one by name.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

from lisfem.model import kinds
from lisfem.model.numfmt import with_error
from lisfem.exact.measure import (BRIDGE, BUBBLE, PENDANT, SESSILE, kind_name,
                                  measure_bridge, measure_bubble, measure_pendant,
                                  measure_sessile)

#: kind -> its measured names, in the order of the summary; each gets sweep columns
#: ``<name>_extrapolated``, ``<name>_error``, ``<name>_extrapolated_error``
ESTIMATED = {SESSILE: ("apex_height", "contact_radius", "theta_contact", "enclosed_volume",
                       "surface_area"),
             PENDANT: ("height", "equatorial_diameter", "neck_diameter", "shape_factor",
                       "enclosed_volume", "surface_area"),
             BUBBLE: ("radius", "enclosed_volume", "surface_area"),
             BRIDGE: ("neck_radius", "enclosed_volume", "surface_area")}

#: what each measured name means, for the summary lines
LABELS = {"apex_height": "apex height above the substrate",
          "contact_radius": "contact-line radius (2D: half-width)",
          "theta_contact": "at the contact line, through the drop",
          "enclosed_volume": "the body's (2D: whole area)",
          "surface_area": "the interface's (2D: whole length)",
          "height": "ring plane to apex",
          "equatorial_diameter": "d_e, at the equator (2D: width)",
          "neck_diameter": "at the ring", "shape_factor": "S = d_s/d_e, d_s at height d_e",
          "radius": "least-squares circle of the curve",
          "neck_radius": "narrowest between the rings (2D: half-width)"}

#: angles of the measures that also get a ``*_deg`` entry (JSON, summary, sweep summary)
ANGLES = ("theta_contact",)

DEGREE_COLUMNS = {"theta_contact_deg": "theta_contact",
                  "theta_contact_deg_error": "theta_contact_error",
                  "theta_contact_extrapolated_deg": "theta_contact_extrapolated",
                  "theta_contact_extrapolated_deg_error": "theta_contact_extrapolated_error"}


def block(measure):
    """The kind's ``report(scene, pressures, estimate)``: the measures as a dict (the angle
    also in degrees, ``*_deg``), each estimated one with ``<key>_error`` (same unit); with an
    accuracy target the best estimates (``estimate.best``), on a pinned mesh the finest level's
    values with their errors (``estimate.finest_error``). None when a pressure is not finite."""
    def report(scene, pressures, estimate=None):
        if not all(math.isfinite(float(p)) for p in dict(pressures).values()):
            return None
        m = measure(SimpleNamespace(scene=scene, pressures=dict(pressures))).asdict()
        return kinds.report_with_errors(m, estimate, ANGLES)
    return report


def summary(names):
    """The kind's ``summary_lines(block)``: one line per measure, ``value ± error`` (the angle
    in degrees)."""
    def lines(b: dict) -> list:
        out = []
        for n in names:
            key, unit = (n + "_deg", "\N{DEGREE SIGN}") if n in ANGLES else (n, "")
            if key not in b:
                continue
            out.append(f"  {n:<20} {with_error(b[key], b.get(key + '_error'), unit)}   "
                       f"({LABELS[n]})")
        return out
    return lines


def _kind(name, measure, plot):
    return kinds.ProblemKind(
        name=name, matches=lambda scene: kind_name(scene) == name, measure=measure,
        estimated=ESTIMATED[name], targeted=(), report_key=name, report=block(measure),
        summary_lines=summary(ESTIMATED[name]),
        degree_columns=DEGREE_COLUMNS if name == SESSILE else {},
        modules={"sensitivity": "lisfem.exact.differentiable"}, plot_quantities=plot)


SESSILE_KIND = _kind(SESSILE, measure_sessile, ("apex_height",))
PENDANT_KIND = _kind(PENDANT, measure_pendant, ("shape_factor", "height"))
BUBBLE_KIND = _kind(BUBBLE, measure_bubble, ("radius",))
BRIDGE_KIND = _kind(BRIDGE, measure_bridge, ("neck_radius",))


_MEASURES = {SESSILE: measure_sessile, PENDANT: measure_pendant, BUBBLE: measure_bubble,
             BRIDGE: measure_bridge}


def measure_drop(solution):
    """The measures of a catalogue drop's solution, by the scene's kind (docs/models.md,
    "Measures of the catalogue's drops"; :mod:`lisfem.exact.measure`).

    Parameters
    ----------
    solution : Solution
        A solution of :func:`lisfem.sessile_drop`, :func:`lisfem.pendant_drop`,
        :func:`lisfem.free_bubble` or :func:`lisfem.liquid_bridge` (or a datafile's sessile or pendant drop: the landmarks
        ``apex`` and ``contact``), or anything with ``scene`` and ``pressures``.

    Returns
    -------
    SessileMeasures, PendantMeasures, BubbleMeasures or BridgeMeasures
        Lengths in scene units, angles in radians, 2D quantities those of the whole drop;
        ``asdict()`` gives them as a dict. Error bars come from :func:`lisfem.solve_with_error`,
        which calls this for every level.

    Raises
    ------
    ValueError
        A scene of another kind, or one without the landmarks its kind needs.
    """
    name = kind_name(solution.scene)
    if name is None:
        raise ValueError("not a sessile drop, pendant drop, free bubble or liquid bridge "
                         "scene (no "
                         "metadata kind from a catalogue builder, nor the landmarks apex and "
                         "contact on one body)")
    return _MEASURES[name](solution)
