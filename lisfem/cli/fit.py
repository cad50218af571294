"""``lisfem fit FILE``: fit a datafile's PARAMETERs to measurements (``lisfem run
--sensitivity``, the derivatives, is :mod:`lisfem.cli.sensitivity`).

::

    lisfem fit FILE [--data theta_app=VALUE:SIGMA ...] [--profile INTERFACE=POINTS.csv[:SIGMA] ...]
                    [--frame scale=S,x0=X,y0=Y[,y_down][,pixel_size=P[,unit=U]]]
                    --free NAME[=START] [--free ...] [--set NAME=VALUE ...]
                    [--resolution N] [--max-edges N] [--json OUT] [-q | -v]

``--profile`` fits measured points of one interface (:mod:`lisfem.io.profile_csv`: columns x,
y and optionally sigma): each point's residual is its distance to the solved interface over
its sigma (:class:`lisfem.studies.fitting.Profile`), in the file's length unit. The sigma is
the file's ``sigma`` column or the ``:SIGMA`` after the file name (one of the two). In the
axisymmetric model a point's x is its radius: points at x < 0 (the meridian's other side, as
an image shows it) are mirrored to |x|. At least one ``--data`` or ``--profile``.

``--frame`` says the profiles' points (and sigmas) are an image's pixels
(:mod:`lisfem.studies.image_frame`): ``scale`` pixels per length unit of the file, ``(x0, y0)``
the pixel position of the file's origin, ``y_down`` for rows counted downwards, ``pixel_size``
(and its ``unit``, default m) for physical lengths. ``--free scale``, ``--free x0``, ``--free
y0`` fit them (START defaults to the frame's value); the others are held. The fit then reports
the apex quantities (Bond number at the apex, apex radius, capillary length in the file's unit,
in pixels and in ``unit``) with errors; mirroring is then by the fitted axis ``x0``.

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
    r.add_argument("--data", action="append", metavar="NAME=VALUE:SIGMA",
                   help="a measured quantity with its 1-sigma uncertainty (repeatable; angles "
                   "in degrees)")
    r.add_argument("--profile", action="append", metavar="INTERFACE=POINTS.csv[:SIGMA]",
                   help="measured points of an interface: a CSV file with a header naming x, "
                   "y and optionally sigma (else give :SIGMA); each point's distance to the "
                   "interface is fitted (repeatable)")
    r.add_argument("--frame", metavar="scale=S,x0=X,y0=Y[,y_down][,pixel_size=P[,unit=U]]",
                   help="the profiles are in an image's pixels: S pixels per length unit, the "
                   "file's origin at pixel (X, Y); --free scale/x0/y0 fits them")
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


def parse_frame(text):
    """``--frame scale=S,x0=X,y0=Y[,y_down][,pixel_size=P[,unit=U]]`` -> an
    :class:`~lisfem.studies.image_frame.ImageFrame` (None without the option). A malformed
    item is a usage error; a value the frame refuses (a zero scale, a NaN) its
    :class:`~lisfem.studies.image_frame.FrameError` (exit 1), naming the value."""
    from lisfem.studies.image_frame import ImageFrame
    if text is None:
        return None
    keys = dict(scale=float, x0=float, y0=float, pixel_size=float, unit=str)
    got: dict = {}
    for item in (t.strip() for t in text.split(",")):
        if item in ("y_down", "y-down"):
            got["y_down"] = True
            continue
        name, eq, value = item.partition("=")
        name = name.strip().lower().replace("-", "_")
        if not eq or name not in keys:
            raise SystemExit(f"lisfem: --frame {text!r}: {item!r} is not one of scale=S, x0=X, "
                             f"y0=Y, y_down, pixel_size=P, unit=U")
        if name in got:
            raise SystemExit(f"lisfem: --frame {text!r}: {name} given twice")
        try:
            got[name] = keys[name](value.strip())
        except ValueError:
            raise SystemExit(f"lisfem: --frame {text!r}: {name} = {value.strip()!r} is not a "
                             f"number") from None
    if "scale" not in got:
        raise SystemExit(f"lisfem: --frame {text!r}: give the scale (pixels per length unit; "
                         f"its start value when --free scale)")
    return ImageFrame(**got)


def _parse_free(items, values, frame=None):
    from lisfem.studies.image_frame import FRAME_PARAMETERS
    out = {}
    for item in items or ():
        name, _, start = item.partition("=")
        name = name.strip().lower()
        if frame is not None and name in FRAME_PARAMETERS:
            if name in values:
                raise SystemExit(f"lisfem: --free {name}: both a PARAMETER of the file and a "
                                 f"--frame parameter")
            try:
                out[name] = float(start) if start else getattr(frame, name)
            except ValueError:
                raise SystemExit(f"lisfem: --free {item!r}: START is not a number") from None
            continue
        if name not in values:
            extra = (", or a --frame parameter scale, x0, y0" if frame is not None else
                     "; scale, x0, y0 need --frame")
            raise SystemExit(f"lisfem: --free {name!r}: the file has no such PARAMETER (it has "
                             f"{', '.join(sorted(values))}{extra})")
        try:
            out[name] = float(start) if start else float(values[name])
        except ValueError:
            raise SystemExit(f"lisfem: --free {item!r}: START is not a number") from None
    return out


def _split_profile(item):
    """``INTERFACE=PATH[:SIGMA]`` -> ``(interface, path, sigma or None)`` (usage error
    otherwise). A ``:SIGMA`` suffix is taken only when it is a number, so a path with a colon
    still reads."""
    name, eq, rest = item.partition("=")
    name = name.strip()
    if not eq or not name or not rest.strip():
        raise SystemExit(f"lisfem: --profile expects INTERFACE=POINTS.csv[:SIGMA], got {item!r}")
    path, colon, tail = rest.rpartition(":")
    if colon:
        try:
            sigma = float(tail)
        except ValueError:
            return name, rest, None
        if not (math.isfinite(sigma) and sigma > 0):
            raise SystemExit(f"lisfem: --profile {item!r}: SIGMA must be a positive number")
        return name, path, sigma
    return name, rest, None


def parse_profiles(items, model_name, interfaces, frame=None):
    """The ``--profile`` items as ``{interface: (Profile, source)}``: each file read
    (:func:`lisfem.io.profile_csv.read_profile_csv`, errors naming file and line), its sigma
    from the file or the command line, the axisymmetric model's points at x < 0 mirrored.
    ``source`` records the file for the JSON."""
    from lisfem.io import export
    from lisfem.io.profile_csv import read_profile_csv
    from lisfem.studies.fitting import Profile
    import numpy as np

    out = {}
    for item in items or ():
        name, path, sigma = _split_profile(item)
        if name not in interfaces:
            raise SystemExit(f"lisfem: --profile {item!r}: the file has no interface {name!r} "
                             f"(it has {', '.join(interfaces) or 'none named'})")
        if name in out:
            raise SystemExit(f"lisfem: --profile {name}: given twice (put the points in one "
                             f"file)")
        pts = read_profile_csv(path)
        if pts.sigma is not None and sigma is not None:
            raise SystemExit(f"lisfem: --profile {item!r}: {path} has a sigma column and the "
                             f"command line gives :{sigma:g}; give one of the two")
        if pts.sigma is None and sigma is None:
            raise SystemExit(f"lisfem: --profile {item!r}: {path} has no sigma column: add one, "
                             f"or give the points' 1-sigma uncertainty as {name}={path}:SIGMA")
        points = pts.points.copy()
        mirrored = 0
        if model_name == "axisymmetric" and frame is None:   # a frame mirrors by its axis
            mirrored = int(np.count_nonzero(points[:, 0] < 0))
            points[:, 0] = np.abs(points[:, 0])
        sg = pts.sigma if pts.sigma is not None else sigma
        source = dict(file=os.path.abspath(path), sha256=export.file_sha256(path),
                      points=len(points), mirrored=mirrored,
                      sigma=sg.tolist() if isinstance(sg, np.ndarray) else sg)
        out[name] = (Profile(name, points, sg, frame=frame), source)
    return out


def _check_counts(data, profiles, free, path):
    """Usage error when the data are fewer than the free parameters, naming each source."""
    n = len(data) + sum(len(p.points) for p, _ in profiles.values())
    if n >= len(free):
        return
    parts = [f"{len(data)} --data"] if data else []
    parts += [f"{len(p.points)} point{'s' if len(p.points) != 1 else ''} in {src['file']}"
              for p, src in profiles.values()]
    raise SystemExit(f"lisfem: {path}: {len(free)} free parameters ({', '.join(free)}) but only "
                     f"{n} data ({', '.join(parts)}): the fit is underdetermined")


def command(args, out) -> int:
    from lisfem.evolver.solve_file import load
    from lisfem.io import export
    from lisfem.studies.fitting import FitError, fit
    from lisfem.solver.sensitivity import SensitivityError
    from lisfem.studies.image_frame import FRAME_PARAMETERS
    import numpy as np

    if not args.data and not args.profile:
        raise SystemExit("lisfem fit: nothing to fit to: give --data NAME=VALUE:SIGMA or "
                         "--profile INTERFACE=POINTS.csv (or both)")
    sets = parse_sets(args.set)
    data = _parse_data(args.data)
    own = load(args.file, sets).scene
    frame = parse_frame(args.frame)
    if frame is not None and not args.profile:
        raise SystemExit("lisfem fit: --frame maps --profile points; give a --profile")
    profiles = parse_profiles(args.profile, own.model, tuple(own.interface_names), frame)
    clash = sorted(set(data) & set(profiles))
    if clash:
        raise SystemExit(f"lisfem: {', '.join(clash)}: both a --data name and a --profile "
                         f"interface")
    enable_compilation_cache()
    model = datafile_model(args.file, sets, args.resolution)
    free = _parse_free(args.free, model.values, frame)
    _check_counts(data, profiles, free, args.file)
    measured = dict(data, **{k: p for k, (p, _) in profiles.items()})
    try:
        res = fit(model, measured, free, max_edges=args.max_edges)
    except (FitError, SensitivityError) as exc:
        print(f"lisfem: {args.file}: {exc}", file=sys.stderr)
        return 1
    if frame is not None and own.model == "axisymmetric":    # mirrored by the fitted axis
        fitted = frame.with_values(res.params)
        for prof, src in profiles.values():
            src["mirrored"] = int(np.count_nonzero(fitted.to_scene(prof.points)[0][:, 0] < 0))
    if not args.quiet:
        for line in fit_lines(res, data, args.file, profiles):
            print(line, file=out)
    if args.json:
        rec = res.asdict()
        rec.update(input=os.path.abspath(args.file), input_sha256=export.file_sha256(args.file),
                   data={k: dict(value=v, sigma=s) for k, (v, s) in data.items()},
                   parameters=dict(model.values))
        if profiles:
            summary = profile_summaries(res, profiles)
            rec["profiles"] = {k: dict(src, **summary[k]) for k, (_, src) in profiles.items()}
        if frame is not None:
            rec["frame"] = dict(frame.with_values(res.params).values(), y_down=frame.y_down,
                                pixel_size=frame.pixel_size, unit=frame.unit,
                                free=[n for n in res.names if n in FRAME_PARAMETERS])
        rec = degree_keys(rec, model.values)
        if frame is not None:
            rec["units"].update(frame_units(res, frame))
        export.write_json(json_target(args), rec)
    return 0 if res.success else 3


def frame_units(res, frame) -> dict:
    """The ``units`` entries of a framed fit's JSON: the frame's parameters, the profiles'
    distances (pixels) and each apex quantity (``"1"`` a pure number, ``"length"`` the file's
    length unit)."""
    out = {"frame.scale": "px per length unit", "frame.x0": "px", "frame.y0": "px",
           "frame.pixel_size": f"{frame.unit} per px"}
    for k in ("params", "errors"):
        out.update({f"{k}.scale": "px per length unit", f"{k}.x0": "px", f"{k}.y0": "px"})
    for k, u in res.derived_units.items():
        out[f"derived.{k}"] = out[f"derived_errors.{k}"] = u
    out["profiles.*.distances"] = out["profiles.*.rms_distance"] = "px"
    return {k: v for k, v in out.items()
            if not k.startswith(("params.", "errors.")) or k.split(".")[1] in res.names}


def profile_summaries(res, profiles) -> dict:
    """What the fit did with each profile: its points' signed distances to the interface at
    the optimum (the model's correction included, in the file's length unit), their rms, the
    weighted rms (rms of distance over total sigma: about 1 when the sigmas are right), and the
    largest model error and its share of the variance. The fit's residuals hold the scalar data
    first, then each profile's points in the order given (:mod:`lisfem.studies.fitting`)."""
    import numpy as np
    out, start = {}, len(res.quantities)
    for name, (prof, _) in profiles.items():
        sig = prof.sigmas()
        n = len(sig)
        w = np.asarray(res.residuals[start:start + n], dtype=float)
        start += n
        m = np.asarray(res.model_errors.get(name, np.zeros(n)), dtype=float)
        dist = w * np.sqrt(sig ** 2 + m ** 2)
        rec = dict(distances=dist.tolist(), rms_distance=float(np.sqrt(np.mean(dist ** 2))),
                   weighted_rms=float(np.sqrt(np.mean(w ** 2))))
        if name in res.model_error_share:
            share = np.asarray(res.model_error_share[name], dtype=float)
            rec.update(max_model_error=float(m.max()), max_model_error_share=float(share.max()))
        out[name] = rec
    return out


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


def fit_lines(res, data, source, profiles=None) -> list:
    """The printed report of a fit: status, each parameter with its 1-sigma error, the
    correlations, chi2, each datum fitted against measured, each profile's residuals, the
    model check."""
    profiles = profiles or {}
    lines = [f"{source}: fit of {', '.join(res.names)} to {', '.join([*data, *profiles])}",
             f"  status        {res.message} ({res.nfev} equilibria, {res.njev} Jacobians)"]
    for n in res.names:
        lines.append(f"  {n:<13} {value_with_error(res.params[n], res.errors[n])}   (1 sigma)")
    for i, a in enumerate(res.names):
        for j, b in enumerate(res.names[:i]):
            c = res.covariance[i, j] / math.sqrt(res.covariance[i, i] * res.covariance[j, j])
            lines.append(f"  correlation   {a} / {b}: {c:+.4f}")
    for k, v in res.derived.items():      # the apex quantities of an image frame's fit
        u = res.derived_units.get(k, "")
        lines.append(f"  {k:<19} {value_with_error(v, res.derived_errors.get(k, math.nan))}"
                     + ("" if u in ("", "1") else f" {u}"))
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
    summary = profile_summaries(res, profiles) if profiles else {}
    for k, (prof, src) in profiles.items():
        rec = summary[k]
        n = src["points"]
        px = " px" if prof.frame is not None else ""
        lines.append(f"  {k:<13} profile of {n} point{'s' if n != 1 else ''} "
                     f"({os.path.basename(src['file'])}"
                     + (f", {src['mirrored']} mirrored from x < 0" if src["mirrored"] else "")
                     + f"): rms distance {plain(rec['rms_distance'], digits=3)}{px}, "
                     f"rms distance/sigma {plain(rec['weighted_rms'], digits=3)}")
        if "max_model_error" in rec:
            lines.append(f"  {'':<13} model error up to "
                         f"{plain(rec['max_model_error'], digits=2)}{px}"
                         f" ({100 * rec['max_model_error_share']:.2g}% of a point's variance "
                         f"at most)")
    if res.model:
        how = ", ".join(f"{k} {w}" for w, ks in (("extrapolated", res.model["extrapolated"]),
                                                 ("finest level", res.model["finest"]))
                        for k in ks)
        lines.append(f"  model check   {res.model['edges']} edges per curve"
                     + (f" ({how})" if how else "")
                     + f", {res.model['corrections']} checks, {res.model['seconds']:.2g} s")
    return lines
