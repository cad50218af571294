"""``lisfem run --sensitivity NAME[,NAME...]``: the derivatives of every reported number with
respect to a datafile's PARAMETERs, printed as a table and written to the JSON.

The derivatives are exact for the PARAMETERs the scene declares (implicit differentiation,
:mod:`lisfem.solver.sensitivity`), with level errors after the default solve; the file's model
(its PARAMETERs and a builder that reloads it) is :func:`lisfem.cli.fit.datafile_model`, which
the fits use too. Units: per unit of the file's PARAMETER; angle quantities in degrees in the
printed table, radians in the JSON.
"""

from __future__ import annotations

import math
import sys

from lisfem.cli.fit import datafile_model, is_angle, value_with_error


def add_sensitivity_arg(parser):
    parser.add_argument("--sensitivity", action="append", metavar="NAME[,NAME...]",
                        help="also the derivatives of every reported number with respect to "
                        "these PARAMETERs (exact, by implicit differentiation), with errors")
def sensitivity_names(items):
    out = []
    for item in items or ():
        out.extend(n.strip().lower() for n in item.split(",") if n.strip())
    return list(dict.fromkeys(out))


def run_sensitivities(args, engine, sets):
    """The :class:`~lisfem.solver.sensitivity.Sensitivities` of a finished ``lisfem run`` (with level
    errors after the default solve), or None without ``--sensitivity``."""
    names = sensitivity_names(getattr(args, "sensitivity", None))
    if not names:
        return None
    from lisfem.accuracy.extrapolation import best_levels
    from lisfem.solver.sensitivity import SensitivityError, sensitivities, with_errors
    sol = engine.solution
    if sol is None or not sol.success:
        print(f"lisfem: {args.file}: --sensitivity: no derivatives of a solve that did not "
              f"converge", file=sys.stderr)
        return None
    model = datafile_model(args.file, sets, getattr(args, "resolution", None))
    missing = [n for n in names if n not in model.values]
    if missing:
        raise SystemExit(f"lisfem: --sensitivity: {args.file} has no PARAMETER "
                         f"{', '.join(missing)} (it has {', '.join(sorted(model.values))})")
    est = getattr(engine, "estimate", None)
    try:
        if est is not None and est.success and not getattr(args, "commands", None):
            return with_errors(est, names, builder=model, estimator=best_levels)
        return sensitivities(sol, names, builder=model)
    except SensitivityError as exc:
        print(f"lisfem: {args.file}: --sensitivity: {exc}", file=sys.stderr)
        return None


def sensitivity_lines(sens) -> list:
    """The printed table: one row per quantity, one column per parameter (value ± error)."""
    params = list(sens.parameters)
    lines = ["sensitivities  d(quantity)/d(PARAMETER), per unit of the file's PARAMETER "
             "(angles in degrees)"]
    head = f"  {'quantity':<22}" + "".join(f"{p:>30}" for p in params)
    lines.append(head)
    for q in sens:
        f = math.degrees(1.0) if is_angle(q) else 1.0
        cells = []
        for p in params:
            v, e = sens[q][p] * f, sens.error(q, p) * f
            cells.append(value_with_error(v, e))
        unit = " [deg]" if is_angle(q) else ""
        lines.append(f"  {q + unit:<22}" + "".join(f"{c:>30}" for c in cells))
    methods = getattr(sens, "methods", None) or {}
    interim = [f"{p} {m[len('interim'):].strip()}".strip() for p, m in methods.items()
               if m != "exact"]
    if interim:
        lines.append(f"  interim (central difference of the rebuilt file, not exact): "
                     f"{'; '.join(interim)}")
    lines.append(f"  envelope check (dE*/dp = dL/dp): largest relative gap "
                 f"{max(sens.envelope_gap.values()):.1e}")
    return lines
