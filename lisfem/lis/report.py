"""The LIS block of lisfem's outputs: the JSON ``lis`` entry, the summary lines, the sweep's
LIS columns.

Angles are in radians in every record; ``*_deg`` keys (JSON) and the summary lines are in
degrees; ``<key>_error`` is in the unit of ``<key>`` (:mod:`lisfem.model.units`).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

from lisfem.lis.measure import measure_lis
from lisfem.lis.names import is_lis_scene
from lisfem.model.kinds import report_with_errors
from lisfem.model.numfmt import with_error

#: angles of :class:`~lisfem.lis.measure.LISMeasures` that also get a ``*_deg`` entry
ANGLES = ("theta_app", "theta_app_edge", "theta_app_s", "theta_app_eq13", "theta_app_linear",
          "theta_app_quadratic")

#: measured quantities whose Richardson extrapolation gets sweep columns
ESTIMATED = ("theta_app", "pressure_ratio", "h", "r")

#: the estimated errors of the printed "what accuracy cost" table: measured name -> label
#: (theta_app shown in degrees)
COST_COLUMNS = {"theta_app": "theta_app [deg]", "pressure_ratio": "ratio"}

#: the quantities a sweep plot shows by default, the first the rows have
PLOT_QUANTITIES = ("theta_app", "h", "pressure_ratio")

#: sweep summary column (degrees) -> sweep CSV column (radians); the errors follow the rule of
#: :mod:`lisfem.model.units` (``<name>_error`` in the unit of ``<name>``: ``theta_app_deg_error``)
SWEEP_DEGREE_COLUMNS = {"theta_app_deg": "theta_app", "theta_app_deg_error": "theta_app_error",
                        "theta_app_extrapolated_deg": "theta_app_extrapolated",
                        "theta_app_extrapolated_deg_error": "theta_app_extrapolated_error",
                        "theta_app_eq13_deg": "theta_app_eq13",
                        "theta_app_best_deg": "theta_app_best",
                        "theta_app_best_deg_error": "theta_app_best_error"}


def lis_block(scene, pressures, estimate=None) -> dict | None:
    """:func:`~lisfem.lis.measure_lis` as a dict (angles also in degrees, ``*_deg``), or None
    when the scene is not an LIS droplet (no wg/ow/og interfaces and landmarks, or fewer than
    two bodies), or whose pressures are not finite (a failed solve: nothing to measure).

    ``estimate`` (an :class:`~lisfem.accuracy.ErrorEstimate` of the solve): every quantity
    it estimates gets a sibling ``<key>_error`` (same units; ``theta_app_deg_error`` in degrees);
    with an accuracy target the values are its best estimates (``estimate.best``), on a pinned
    mesh the finest level's with their errors (``estimate.finest_error``)."""
    if not is_lis_scene(scene) or len(scene.bodies) < 2:
        return None
    if not all(math.isfinite(float(p)) for p in dict(pressures).values()):
        return None
    m = measure_lis(SimpleNamespace(scene=scene, pressures=dict(pressures))).asdict()
    return report_with_errors(m, estimate, ANGLES, skip=("alpha",))


def _fmt(v, unit="", err=None):
    return with_error(v, err, unit)    # n/a for None; plain digits without an estimate


def summary_lines(lis: dict) -> list:
    """The summary lines of an LIS block (:func:`lis_block`), angles in degrees, each value
    with ``± error`` when the block has its ``<key>_error`` (:mod:`lisfem.model.numfmt`), else to
    ``numfmt.DEFAULT_DIGITS`` significant digits."""
    deg = "\N{DEGREE SIGN}"

    def f(key, unit=""):
        return _fmt(lis[key], unit, lis.get(key + "_error"))

    return [
        f"  theta_app     {f('theta_app_deg', deg)}   (circle fit of the "
        f"droplet-gas interface)",
        f"  Eq. 13        {f('theta_app_eq13_deg', deg)}   at the measured "
        f"pressure ratio (alpha = {lis['alpha']:g}"
        f"{'; exact in 2D' if lis['alpha'] == 1 else '; an approximation in 3D'})",
        f"  theta_app^S   {_fmt(lis['theta_app_s_deg'], deg)}   (vanishing ridge, Eq. 2)",
        f"  h             {f('h')}   (triple-point height)",
        f"  r             {f('r')}   (triple-point radius)",
        f"  -dP_wg/dP_og  {f('pressure_ratio')}   (pressure ratio)",
    ]


def sweep_columns(row: dict, scene) -> dict:
    """``theta_app_minus_eq13`` for 2D scenes (where Eq. 13 is exact), when both are measured."""
    if scene.model == "string" and row.get("theta_app_eq13") is not None:
        return {"theta_app_minus_eq13": row["theta_app"] - row["theta_app_eq13"]}
    return {}
