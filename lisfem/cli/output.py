"""The outputs of ``lisfem run`` and ``lisfem lis``: paths checked before the solve, the JSON,
VTK and plot files, the printed summary."""

from __future__ import annotations

import logging
import math
import os
import sys
import time

from lisfem.io import export
from lisfem.evolver.quantity_terms import quantity_lines, reported_quantities
from lisfem.model.kinds import kind_of, registered
from lisfem.model.numfmt import error_only, plain, with_error
from lisfem.model.units import FILE_UNIT, RADIAN, angle_unit, degree_name, derivative_units

log = logging.getLogger("lisfem.cli")


class OutputError(Exception):
    """An output path that cannot be written (checked before the solve)."""


def _mesh_suffixes():
    try:
        import meshio
    except ImportError:
        return None
    return set(getattr(meshio, "extension_to_filetypes", {}) or ())


def check_output(option: str, path: str, kind: str | None = None) -> None:
    """Raise :class:`OutputError` unless ``path`` can be written by ``option`` (``--json``,
    ``--vtk``, ``--plot``, ``--csv``): its folder exists and is writable, it is not a folder,
    an existing file is writable, the suffix is one the writer knows, the writer is installed.
    ``kind`` (``"--vtk"`` or ``"--plot"``): the writer's checks for an option of another name
    (``lisfem reproduce --out`` writes PNGs)."""
    full = os.path.abspath(path)
    folder = os.path.dirname(full)
    if os.path.isdir(full):
        raise OutputError(f"{option} {path}: is a folder, expected a file name")
    if not os.path.isdir(folder):
        raise OutputError(f"{option} {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: the folder {folder} is not writable")
    if os.path.exists(full) and not os.access(full, os.W_OK):
        raise OutputError(f"{option} {path}: the file exists and is not writable")
    suffix = os.path.splitext(path)[1].lower()
    kind = kind or option
    if kind == "--vtk":
        known = _mesh_suffixes()
        if known is None:
            raise OutputError(f"{option} {path}: needs meshio (pip install meshio)")
        name = os.path.basename(path).lower()
        if not any(name.endswith(k) for k in known):
            raise OutputError(f"{option} {path}: unknown mesh format {suffix or '(no suffix)'!r}"
                              f"; use .vtu (or another meshio suffix: .vtk, .xdmf, .msh, ...)")
    elif kind == "--plot":
        try:
            from matplotlib.backend_bases import FigureCanvasBase
        except ImportError:
            raise OutputError(f"{option} {path}: needs matplotlib, which is not installed "
                              f"(pip install matplotlib)") from None
        kinds = FigureCanvasBase.get_supported_filetypes()
        if suffix[1:] not in kinds:
            raise OutputError(f"{option} {path}: unknown image format {suffix or '(no suffix)'!r}"
                              f"; use one of {', '.join('.' + k for k in sorted(kinds))}")


def check_outputs(args) -> None:
    """Every output option of ``args`` checked before any solve (see :func:`check_output`)."""
    for opt in ("json", "vtk", "plot"):
        path = getattr(args, opt, None)
        if path and not (opt == "json" and path == "-"):
            check_output("--" + opt, path)


def json_target(args):
    """Where ``--json`` writes: the file name, or for ``--json -`` the command's standard
    output (``args.json_stream``, set by :func:`lisfem.cli.main`, which then sends the printed
    report to stderr so that stdout holds only the JSON)."""
    if args.json == "-":
        return getattr(args, "json_stream", None) or sys.stdout
    return args.json


def degree_parameters(params) -> set:
    """The datafile PARAMETERs that a problem kind reads in degrees (the LIS angles): those its
    ``datafile_parameters`` hook turns into radians for ``scene.metadata``."""
    from lisfem.model.kinds import registered
    values = {k: float(v) for k, v in params.items()
              if isinstance(v, (int, float)) and not isinstance(v, bool)}
    out = set()
    for kind in registered():
        if kind.datafile_parameters is not None:
            out |= set(kind.datafile_parameters(values)[0]) & set(values)
    return out


def column_names(names, params) -> dict:
    """PARAMETER -> its name in the CSV and the settings: ``<name>_deg`` for a PARAMETER in
    degrees (:func:`degree_parameters`; the values stay as given on the command line), the
    name itself otherwise, so that a name without ``_deg`` is in radians (:mod:`lisfem.model.units`)
    in the CLI's output as in ``lisfem.sweep``'s."""
    deg = degree_parameters(params)
    return {n: degree_name(n) if n in deg else n for n in names}


def file_unit_parameters(params) -> list:
    """The angle-named PARAMETERs (``theta_young``) that no problem kind declares: their unit
    is the datafile's own, which lisfem cannot know (:data:`lisfem.model.units.FILE_UNIT`); they keep
    their names, and the units blocks say so."""
    deg = degree_parameters(params)
    return [n for n in params if n not in deg and angle_unit(n) is not None]


def reported(engine) -> dict:
    """The values ``lisfem run`` reports for the engine's last solve, with their errors:
    ``energy``, ``energy_error``, ``pressures`` and ``pressure_errors`` (body -> value), and
    ``estimate`` (the :class:`~lisfem.accuracy.ErrorEstimate` or None). With an accuracy
    target the values are the best estimates (:meth:`~lisfem.accuracy.ErrorEstimate.best`);
    on a pinned mesh the finest level's values with their estimated errors; after
    ``--commands`` the engine's values without errors."""
    est = engine.estimate if engine.estimate is not None and engine.estimate.success else None
    energy, pressures = engine.total_energy, dict(engine.pressures)
    out = dict(energy=energy, energy_error=None, pressures=pressures, pressure_errors={},
               estimate=est)
    if est is None:
        return out
    if est.accuracy is not None:
        val, err = est.best, est.error
        have = est.best_values
    else:
        val, err = est.value, est.finest_error
        have = est.estimates
    if "energy" in have:
        out.update(energy=val("energy"), energy_error=err("energy"))
    for b in pressures:
        key = f"pressure_{b}"
        if key in have:
            pressures[b] = val(key)
            out["pressure_errors"][b] = err(key)
    return out




def cost_lines(est, columns=None) -> list[str]:
    """The table of what accuracy cost: per level edges, Newton steps, seconds and the
    estimated errors of the main quantities after that level, then the outcome. The errors are
    those of the values reported: with an accuracy target the best estimates' (extrapolated
    over the levels so far), on a pinned mesh those of each level's own values. ``columns``
    (measured name -> label: the problem kind's ``cost_columns``, :mod:`lisfem.model.kinds`)
    names the quantities, an angle shown in degrees (:mod:`lisfem.model.units`); without it the
    energy and the first two pressures."""
    if est is None or not est.history:
        return []
    pinned = est.accuracy is None
    if columns:
        main = [(k, label, math.degrees if angle_unit(k) == RADIAN else None)
                for k, label in columns.items()]
    else:
        main = [("energy", "energy", None)] + [
            (k, k[len("pressure_"):] + " pressure", None)
            for k in est.measures if k.startswith("pressure_")][:2]
    main = [m for m in main if m[0] in est.measures]
    head = f"  {'level':>5} {'edges':>7} {'Newton':>6} {'seconds':>8}" + "".join(
        f" {'err ' + label:>18}" for _, label, _ in main)
    L = [f"  {line}" for line in (est.element_choice.lines() if est.element_choice else [])]
    L += ["  what accuracy cost (estimated errors after each level" + (
        ", of that level's own values):" if pinned else "):"), head]
    for k, h in enumerate(est.history):
        cells = []
        errors = h.get("finest_errors", {}) if pinned else h["errors"]
        for key, _, conv in main:
            e = errors.get(key)
            cells.append(f" {error_only(None if e is None else conv(e) if conv else e):>18}")
        secs = h.get("seconds")
        secs = f"{secs:8.2f}" if isinstance(secs, float) and math.isfinite(secs) else f"{'':>8}"
        L.append(f"  {k:>5} {max(h['edges']):>7} {h['nit']:>6} {secs}" + "".join(cells))
    if est.accuracy is not None:
        L.append(f"  accuracy      {est.summary()} (target {est.accuracy:g} relative, "
                 f"{est.seconds:.2f} s)" if isinstance(est.accuracy, float)
                 else f"  accuracy      {est.summary()} ({est.seconds:.2f} s)")
    else:
        L.append("  accuracy      mesh pinned (--resolution or PARAMETER resolution): "
                 "the values of the finest level, with their estimated errors")
    return L


def kind_report(scene, pressures, estimate=None):
    """``(key, block)``: the JSON block of the scene's problem kind and its key
    (:mod:`lisfem.model.kinds` ``report``, e.g. ``"lis"``), or ``(None, None)``."""
    kind = kind_of(scene)
    if kind is None or kind.report is None:
        return None, None
    return kind.report_key or kind.name, kind.report(scene, pressures, estimate=estimate)


def summary_lines(engine, lis: dict | None, name: str = "") -> list[str]:
    """The printed summary of the engine's last solve (with the problem kind's block when
    ``lis``, e.g. the LIS measurements, printed by the kind's ``summary_lines`` hook): after
    the default solve, what accuracy cost (:func:`cost_lines`) and every value with
    ``± error`` (:mod:`lisfem.model.numfmt`: two digits of error, the value to the same place; a
    value without an estimate to ``numfmt.DEFAULT_DIGITS`` significant digits)."""
    sc = engine.scene
    sol = engine.solution
    rep = reported(engine)
    L = []
    head = f"{name}: " if name else ""
    plane = f", plane {sc.metadata['plane']} of a 3D file" if sc.metadata.get("plane") else ""
    L.append(f"{head}{sc.model} model{plane}, {sc.n_vertices} vertices, {sc.n_edges} edges")
    if sol is not None:
        L.append(f"  solver        {sol.message} ({engine.nit} Newton iterations, "
                 f"residual {sol.residual:.2e})")
        for w in sol.warnings:
            L.append(f"  warning       {w}")
    kind = kind_of(sc) if lis else None
    L.extend(cost_lines(rep["estimate"], kind.cost_columns if kind is not None else None))
    L.append(f"  energy        {with_error(rep['energy'], rep['energy_error'])}")
    if sc.bodies:
        L.append(f"  {'body':<12}  {'volume':>14}  {'target':>14}  pressure")
        for b in sc.bodies:
            target = plain(b.target) if b.pressure is None else "(pressure)"
            err = rep["pressure_errors"].get(b.name)
            L.append(f"  {b.name:<12}  {plain(engine.volume(b.name)):>14}  {target:>14}  "
                     f"{with_error(rep['pressures'].get(b.name, 0.0), err)}")
    L.extend(quantity_lines(reported_quantities(engine, rep["pressures"],
                                                rep["pressure_errors"])))
    if kind is not None and kind.summary_lines is not None:
        L.extend(kind.summary_lines(lis))
    return L


def target_missed(est) -> str | None:
    """Why a converged solve's accuracy target was not met (None: met, or no target): the
    estimate's one-line summary, naming each missed quantity's estimated error and tolerance
    and the reason the refinement stopped. ``lisfem run`` exits 3 on it, in every model."""
    if est is None or est.accuracy is None or est.target_met:
        return None
    target = (", ".join(f"{k} {v:g}" for k, v in est.accuracy.items())
              if isinstance(est.accuracy, dict) else f"{est.accuracy:g} relative")
    return f"{est.summary()} (target {target})"


def accuracy_block(est) -> dict | None:
    """The JSON ``accuracy`` entry: the target, whether it was met, by how much it was missed
    and why, the tolerances, and the estimated errors after every level."""
    if est is None:
        return None
    from lisfem.accuracy.loop import reported_names
    names = reported_names(est.solution.scene, est.measures)
    return dict(target=est.accuracy if not isinstance(est.accuracy, dict) else dict(est.accuracy),
                mode="target" if est.accuracy is not None else "pinned",
                met=bool(est.target_met) if est.accuracy is not None else None,
                missed_by=est.missed_by if est.accuracy is not None else None,
                reason=est.reason, tolerances=dict(est.targets),
                missed={k: dict(error=e, tolerance=t) for k, (e, t) in est.missed.items()},
                seconds=est.seconds, edges=list(est.edges),
                level_errors=[{k: h["errors"][k] for k in names if k in h["errors"]}
                              for h in est.history],
                level_finest_errors=[{k: h["finest_errors"][k] for k in names
                                      if k in h.get("finest_errors", {})}
                                     for h in est.history],
                element=est.element_choice.asdict() if est.element_choice else None)


def write_outputs(args, engine, model_info, out):
    """Write --json, --vtk, --plot; a failing write is reported in one line and the others are
    still written. Returns ``(lis, failed)``."""
    rep = reported(engine)
    est = rep["estimate"]
    info = dict(model_info)
    if isinstance(info.get("parameters"), dict):    # a PARAMETER in degrees as <name>_deg
        names = column_names(info["parameters"], info["parameters"])
        own = file_unit_parameters(info["parameters"])
        info["parameters"] = {names[k]: v for k, v in info["parameters"].items()}
        extra = dict(info.get("extra") or {})
        extra["units"] = {f"parameters.{k}": FILE_UNIT for k in own}
        info["extra"] = extra
        if isinstance(extra, dict) and isinstance(extra.get("sensitivities"), dict):
            # derivatives per unit of the file's PARAMETER: per degree as <name>_deg
            def renamed(p):
                base = p[: -len("_error")] if p.endswith("_error") else p
                return names.get(base, base) + p[len(base):]
            sens = {q: {renamed(p): v for p, v in row.items()}
                    for q, row in extra["sensitivities"].items()}
            methods = extra.get("sensitivity_methods")
            info["extra"] = dict(extra, sensitivities=sens, **(
                {"sensitivity_methods": {names.get(p, p): m for p, m in methods.items()}}
                if isinstance(methods, dict) else {}),
                units=dict(extra["units"], **derivative_units(sens, "sensitivities.", own)))
    key, lis = kind_report(engine.scene, engine.pressures, estimate=est)
    # every kind's key is in the JSON (null when the scene is not of that kind): one schema
    blocks = {k.report_key: None for k in registered() if k.report_key}
    failed = 0

    def attempt(option, path, write):
        nonlocal failed
        t0 = time.perf_counter()
        try:
            write()
        except Exception as exc:    # the result is kept: report, go on with the others
            failed += 1
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else \
                f"{type(exc).__name__}: {exc}"
            print(f"lisfem: {option} {path}: cannot write: {why}", file=sys.stderr)
            log.debug("writing %s failed", option, exc_info=True)
        else:
            log.info("wrote %s %s in %.2f s", option, path, time.perf_counter() - t0)

    if args.json:
        def write_json():
            sol = engine.solution
            q = reported_quantities(engine, rep["pressures"], rep["pressure_errors"])
            quantities = {"quantities": q} if q else {}
            vols = {b.name: engine.volume(b.name) for b in engine.scene.bodies}
            data = export.result_dict(engine.scene, energy=rep["energy"],
                                      pressures=rep["pressures"], volumes=vols, solution=sol,
                                      nit=engine.nit,
                                      measures=dict(blocks, **({key: lis} if key else {}),
                                                    **quantities),
                                      energy_error=rep["energy_error"],
                                      pressure_errors=rep["pressure_errors"],
                                      accuracy=accuracy_block(est), **info)
            export.write_json(json_target(args), data)
        attempt("--json", args.json, write_json)
    if args.vtk:
        attempt("--vtk", args.vtk, lambda: export.write_vtk(args.vtk, engine.scene))
    if args.plot:
        from lisfem.io.scene_plot import save_scene
        attempt("--plot", args.plot, lambda: save_scene(args.plot, engine.scene))
    return lis, failed
