"""``lisfem fit FILE``: fit a datafile's PARAMETERs to measurements (``lisfem run
--sensitivity``, the derivatives, is :mod:`lisfem.cli.sensitivity`).

::

    lisfem fit FILE --data theta_app=VALUE:SIGMA [--data h=VALUE:SIGMA ...]
                    --free NAME[=START] [--free ...] [--set NAME=VALUE ...]
                    [--resolution N] [--max-edges N] [--json OUT] [-q | -v]

Units: the parameters in the file's own units (its LIS angle PARAMETERs in degrees); measured
angles (every angle-named quantity, :mod:`lisfem.model.units`: ``theta_app``, ``theta_app_edge``)
in degrees on the command line and in the printed report, radians in the JSON (as every lisfem
record). In the JSON a PARAMETER in degrees is
keyed ``<name>_deg`` (``params.theta_ow_cb_deg``), and its ``units`` entry names the unit of
every angle-valued key (:mod:`lisfem.model.units`). The derivatives in the JSON are per unit
of the parameter, in radians for angle quantities.

``fit`` prints and writes (``model_errors``, ``model_error_share``, ``model``) the forward
model's own error per datum (:mod:`lisfem.studies.fitting`); a fit whose status is not 0 (not
converged, out of reach, or a model error above a datum's sigma) exits 3.
"""

from __future__ import annotations

import math
import os
import sys

from lisfem.runtime.compilation_cache import enable_compilation_cache
from lisfem.cli.common import add_verbosity, parse_sets, resolution_arg
from lisfem.cli.output import column_names, file_unit_parameters, json_target
from lisfem.model.numfmt import plain, with_error
from lisfem.model.units import FILE_UNIT, RADIAN, angle_unit


def is_angle(name: str) -> bool:
    """A measured quantity that is an angle: radians in every record, degrees on the command line
    and in the printed tables (the rule of :mod:`lisfem.model.units`: an angle-named quantity
    without ``deg``)."""
    return angle_unit(name) == RADIAN


def datafile_model(path, sets=None, resolution=None):
    """The :class:`~lisfem.solver.sensitivity.ParameterModel` of a datafile: its PARAMETERs (with
    ``sets`` applied) and a builder that loads it with new values, runs its READ section and
    refines it as ``lisfem run`` would (:func:`lisfem.evolver.solve_file.prepare_scene`). The
    PARAMETERs the scene declares (the coefficient laws of :mod:`lisfem.evolver.laws`) are
    differentiated exactly; the builder serves the others (interim) and the fits' rebuilds."""
    from lisfem.evolver.solve_file import load, prepare_scene
    from lisfem.solver.sensitivity import ParameterModel

    own = load(path, sets)
    values = {k: float(v) for k, v in own.parameters.items()
              if isinstance(v, (int, float)) and k != "resolution"}

    def build(v):
        return prepare_scene(path, sets=dict(v), resolution=resolution)

    # declared: the loaded scene's exact PARAMETERs (lisfem.evolver.laws) get the exact dF/dp,
    # the others the interim central difference of the file rebuilt by ``build``
    return ParameterModel(build=build, values=values, declared=True,
                          note=f" (the PARAMETERs of {os.path.basename(str(path))})")


# --- lisfem fit ------------------------------------------------------------------------------

def add_parser(sub):
    r = sub.add_parser("fit", help="fit a datafile's PARAMETERs to measured quantities")
    r.add_argument("file", metavar="FILE")
    r.add_argument("--data", action="append", required=True, metavar="NAME=VALUE:SIGMA",
                   help="a measured quantity with its 1-sigma uncertainty (repeatable; angles "
                   "in degrees)")
    r.add_argument("--free", action="append", required=True, metavar="NAME[=START]",
                   help="a PARAMETER to fit, starting from START (default: the file's value)")
    r.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a fixed PARAMETER (repeatable)")
    r.add_argument("--resolution", type=resolution_arg, metavar="N",
                   help="edges per curve (default: PARAMETER resolution, else the file's mesh)")
    r.add_argument("--max-edges", type=_max_edges_arg, metavar="N",
                   help="cap of the forward model's refinement when its error is checked "
                   "(edges per curve; default 8192)")
    r.add_argument("--json", metavar="OUT", help="write the fit as JSON")
    add_verbosity(r)
    return r


def _max_edges_arg(text):
    """``--max-edges``: a whole number >= 2 (usage error otherwise)."""
    import argparse
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of edges, got {text!r}") \
            from None
    if value < 2:
        raise argparse.ArgumentTypeError(f"--max-edges must be at least 2, got {value}")
    return value


def _parse_data(items):
    out = {}
    for item in items or ():
        if "=" not in item or ":" not in item.split("=", 1)[1]:
            raise SystemExit(f"lisfem: --data expects NAME=VALUE:SIGMA, got {item!r}")
        name, rest = item.split("=", 1)
        name = name.strip().lower()
        try:
            value, sigma = (float(x) for x in rest.split(":"))
        except ValueError:
            raise SystemExit(f"lisfem: --data {item!r}: VALUE and SIGMA must be numbers") \
                from None
        if not sigma > 0:
            raise SystemExit(f"lisfem: --data {item!r}: SIGMA must be positive")
        if is_angle(name):
            value, sigma = math.radians(value), math.radians(sigma)
        out[name] = (value, sigma)
    return out


def _parse_free(items, values):
    out = {}
    for item in items or ():
        name, _, start = item.partition("=")
        name = name.strip().lower()
        if name not in values:
            raise SystemExit(f"lisfem: --free {name!r}: the file has no such PARAMETER (it has "
                             f"{', '.join(sorted(values))})")
        try:
            out[name] = float(start) if start else float(values[name])
        except ValueError:
            raise SystemExit(f"lisfem: --free {item!r}: START is not a number") from None
    return out


def command(args, out) -> int:
    from lisfem.io import export
    from lisfem.studies.fitting import FitError, fit
    from lisfem.solver.sensitivity import SensitivityError

    sets = parse_sets(args.set)
    data = _parse_data(args.data)
    enable_compilation_cache()
    model = datafile_model(args.file, sets, args.resolution)
    free = _parse_free(args.free, model.values)
    try:
        res = fit(model, data, free, max_edges=args.max_edges)
    except (FitError, SensitivityError) as exc:
        print(f"lisfem: {args.file}: {exc}", file=sys.stderr)
        return 1
    if not args.quiet:
        for line in fit_lines(res, data, args.file):
            print(line, file=out)
    if args.json:
        rec = res.asdict()
        rec.update(input=os.path.abspath(args.file), input_sha256=export.file_sha256(args.file),
                   data={k: dict(value=v, sigma=s) for k, (v, s) in data.items()},
                   parameters=dict(model.values))
        export.write_json(json_target(args), degree_keys(rec, model.values))
    return 0 if res.success else 3


def degree_keys(rec: dict, values) -> dict:
    """``rec`` with the file's PARAMETERs in degrees (the LIS angles) keyed ``<name>_deg`` in
    ``params``, ``errors``, ``fixed``, ``parameters`` and ``names``: a key without ``_deg`` is
    in radians (:mod:`lisfem.model.units`), as the measured ``data`` and ``quantities`` are; an
    angle-named PARAMETER no problem kind declares keeps its name and the ``units`` entry says
    its unit is the file's (:data:`lisfem.model.units.FILE_UNIT`)."""
    names = column_names(values, values)
    out = dict(rec)
    for k in ("params", "errors", "fixed", "parameters"):
        if isinstance(out.get(k), dict):
            out[k] = {names.get(n, n): v for n, v in out[k].items()}
    if isinstance(out.get("names"), list):
        out["names"] = [names.get(n, n) for n in out["names"]]
    own = file_unit_parameters(values)       # angle-named, in the file's unit (theta_young)
    out["units"] = {f"{k}.{n}": FILE_UNIT for k in ("params", "errors", "fixed", "parameters")
                    if isinstance(out.get(k), dict) for n in own if n in out[k]}
    return out


def value_with_error(value, error) -> str:
    """``value ± error`` to the digits the error gives (:mod:`lisfem.model.numfmt`); the value
    alone when the error is not finite."""
    return with_error(value, error) if math.isfinite(error) else plain(value)


def fit_lines(res, data, source) -> list:
    lines = [f"{source}: fit of {', '.join(res.names)} to {', '.join(data)}",
             f"  status        {res.message} ({res.nfev} equilibria, {res.njev} Jacobians)"]
    for n in res.names:
        lines.append(f"  {n:<13} {value_with_error(res.params[n], res.errors[n])}   (1 sigma)")
    for i, a in enumerate(res.names):
        for j, b in enumerate(res.names[:i]):
            c = res.covariance[i, j] / math.sqrt(res.covariance[i, i] * res.covariance[j, j])
            lines.append(f"  correlation   {a} / {b}: {c:+.4f}")
    lines.append(f"  chi2          {res.chi2:.4g} for {res.dof} degrees of freedom")
    for k, (v, s) in data.items():
        f = math.degrees(1.0) if is_angle(k) else 1.0
        q = res.quantities.get(k)
        unit = "°" if is_angle(k) else ""
        lines.append(f"  {k:<13} fitted {plain(q * f, unit)}, measured "
                     f"{with_error(v * f, s * f, unit)}")
        if k in res.model_errors:     # the forward model's own error (lisfem.studies.fitting)
            lines.append(f"  {'':<13} model error {plain(res.model_errors[k] * f, unit)} "
                         f"({100 * res.model_error_share[k]:.2g}% of the variance)")
    if res.model:
        how = ", ".join(f"{k} {w}" for w, ks in (("extrapolated", res.model["extrapolated"]),
                                                 ("finest level", res.model["finest"]))
                        for k in ks)
        lines.append(f"  model check   {res.model['edges']} edges per curve ({how}), "
                     f"{res.model['corrections']} checks, {res.model['seconds']:.2g} s")
    return lines
