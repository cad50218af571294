"""``lisfem run`` on a SOAPFILM file or a Surface Evolver dump: the solve
(:func:`lisfem.evolver.solve_surface.run_surface_file`), its printed summary and its ``--json``.

Reported values follow the string model's rule (:func:`lisfem.cli.output.reported`): with an
accuracy target the best estimates (Richardson-extrapolated where the levels are asymptotic)
with their errors; with levels but no target the finest mesh's values with their estimated
errors; on the file's mesh alone (``--refine 0``) the mesh's values without an error (the
discrete minimum of that mesh, not an estimate of the continuum one). Exit codes: 0 converged
(and, with ``--accuracy``, the target met), 3 not converged (the summary says which level failed
and why) or an accuracy target missed (a cap such as ``--max-edges`` or ``--max-seconds``
reached, the noise floor, a finer level that did not converge: standard error names the
quantities, their estimated errors and tolerances, and the reason; the values reported are the
best estimates with their bars, as when it is met).
"""

from __future__ import annotations

import os
import sys

from lisfem.model.numfmt import plain, with_error

__all__ = ["reported", "summary_lines", "json_record", "run_surface", "surface_file_sensitivities"]


def reported(run) -> dict:
    """``energy``, ``energy_error``, ``pressures``, ``pressure_errors`` (body -> value) of a
    :class:`~lisfem.evolver.solve_surface.SurfaceRun` (module docstring)."""
    sol, est = run.solution, run.estimate
    if run.final is not None:        # after --commands: the final state's own values (NumPy)
        from lisfem.model import surface_integrals
        pressures = dict(sol.pressures) if sol is not None else {}
        return dict(energy=surface_integrals.energy(run.final), energy_error=None,
                    pressures=pressures, pressure_errors={},
                    volumes=dict(zip((b.name for b in run.final.bodies),
                                     surface_integrals.body_volumes(run.final).tolist())))
    out = dict(energy=float(sol.energy), energy_error=None, pressures=dict(sol.pressures),
               pressure_errors={}, volumes=dict(sol.volumes))
    if est is None or not sol.success:
        return out
    if est.accuracy is not None:
        val, err, have = est.best, est.error, est.best_values
    else:
        val, err, have = est.value, est.finest_error, est.estimates
    if "energy" in have:
        out.update(energy=val("energy"), energy_error=err("energy"))
    for b in list(out["pressures"]):
        key = f"pressure_{b}"
        if key in have:
            out["pressures"][b] = val(key)
            out["pressure_errors"][b] = err(key)
    return out


def _mode_text(run) -> str:
    if run.mode == "commands":
        return "the commands (--commands)"
    n = len(run.solution.levels)
    if run.mode == "newton":
        return "Newton on the file's mesh (no refinement)"
    text = (f"{run.refinements} refinement(s) 1->4, {n} level(s) "
            f"({' -> '.join(str(lv['facets']) for lv in run.solution.levels)} facets)")
    if run.estimate is not None and run.estimate.accuracy is not None:
        est = run.estimate
        text += (f"; accuracy target {est.accuracy:g} " +
                 ("met" if est.target_met else f"missed: {est.reason}"))
    return text


def summary_lines(run, name: str = "") -> list[str]:
    """The printed summary: the mesh, the solve, the energy, each body's volume, target and
    pressure, the true-minimum check and, for a dump, Surface Evolver's energy beside."""
    sol, f = run.solution, run.file
    s = run.final if run.final is not None else sol.scene
    rep = reported(run)
    head = f"{name}: " if name else ""
    L = [f"{head}surface model (SOAPFILM{', a dump' if f.dump else ''}), {s.n_facets} facets, "
         f"{s.n_vertices} vertices, {s.n_edges} edges (the file: {run.start.n_facets} facets)"]
    L.append(f"  solve         {_mode_text(run)}")
    if getattr(run, "walked", ""):
        L.append(f"  start         {run.walked}")
    if sol is not None:
        nit = run.nit if run.nit is not None else sol.nit
        L.append(f"  solver        {sol.message} ({nit} Newton iterations, residual "
                 f"{sol.residual:.2e}, volume error {sol.volume_error:.1e})")
        for w in sol.warnings:
            L.append(f"  warning       {w}")
    if run.verdict:
        L.append(f"  final state   not an equilibrium: {run.verdict}")
    L.append(f"  energy        {with_error(rep['energy'], rep['energy_error'])}"
             + ("" if sol is None or rep["energy"] == sol.energy or run.final is not None
       else f"   (finest mesh {plain(sol.energy)})"))
    if s.bodies:
        L.append(f"  {'body':<12}  {'volume':>14}  {'target':>14}  pressure")
        for b in s.bodies:
            target = plain(b.target) if b.pressure is None else "(pressure)"
            L.append(f"  {b.name:<12}  {plain(rep['volumes'].get(b.name, float('nan'))):>14}  "
                     f"{target:>14}  {with_error(rep['pressures'].get(b.name, 0.0), rep['pressure_errors'].get(b.name))}")
    qrows = _quantity_rows(s, rep)
    if qrows:
        L.append(f"  {'quantity':<12}  {'kind':<9}  {'value':>14}  {'target':>14}  multiplier")
        for r in qrows:
            mult = ("" if r["multiplier"] is None else
                    with_error(r["multiplier"], r["multiplier_error"]))
            target = "" if r["target"] is None else plain(r["target"])
            L.append(f"  {r['name']:<12}  {r['kind']:<9}  {plain(r['value']):>14}  "
                     f"{target:>14}  {mult}")
    eig = sol.min_reduced_eigenvalue if sol is not None else None
    if run.success:
        L.append("  minimum       " + ("not checked" if eig is None else
                                       f"smallest reduced-Hessian eigenvalue {eig:.3e}"))
    se = f.dump.get("total_energy") if f.dump else None
    if se is not None:
        L.append(f"  dump          Surface Evolver's energy of the file's mesh {plain(se)}; "
                 f"lisfem's minus it {rep['energy'] - se:.3e}")
    return L


def _quantity_rows(s, rep) -> list:
    """The named quantities of the final surface ``s``: name, kind, value (on that mesh,
    NumPy), target and, for a FIXED one, its multiplier ``dE*/d target`` with its error (from
    ``rep``, :func:`reported`: the pressures' table, where it is reported)."""
    from lisfem.model.surface_quantities import quantities
    out = []
    for q in quantities(s):
        out.append(dict(name=q.name, kind=q.kind, value=q.value(s), target=q.target,
                        multiplier=rep["pressures"].get(q.name) if q.is_row else None,
                        multiplier_error=rep["pressure_errors"].get(q.name)))
    return out


def json_record(run, info: dict) -> dict:
    """Every number of the run as a JSON-ready dict (``info``: source, input_sha256, ...)."""
    sol, f = run.solution, run.file
    s = run.final if run.final is not None else sol.scene
    rep = reported(run)
    est = run.estimate
    bodies = [dict(name=b.name, volume=rep["volumes"].get(b.name), target=b.target,
                   prescribed_pressure=b.pressure, pressure=rep["pressures"].get(b.name),
                   pressure_error=rep["pressure_errors"].get(b.name),
                   mesh_pressure=sol.pressures.get(b.name) if sol is not None else None)
              for b in s.bodies]
    acc = None
    if est is not None:
        acc = dict(target=est.accuracy, met=bool(est.target_met) if est.accuracy is not None
                   else None, reason=est.reason, tolerances=dict(est.targets),
                   missed={k: dict(error=e, tolerance=t) for k, (e, t) in est.missed.items()},
                   seconds=est.seconds, best_values=dict(est.best_values),
                   best_errors=dict(est.best_errors),
                   level_measures=[dict(m) for m in est.level_measures],
                   level_errors=[dict(h["errors"]) for h in est.history])
    return dict(
        info, model="surface", dump=bool(f.dump),
        dump_total_energy=f.dump.get("total_energy") if f.dump else None,
        mode=run.mode, refinements=run.refinements, success=run.success,
        verdict=run.verdict, **({} if sol is None else dict(
            status=int(sol.status), message=sol.message,
            nit=int(run.nit if run.nit is not None else sol.nit),
            residual=sol.residual, volume_error=sol.volume_error,
            min_reduced_eigenvalue=sol.min_reduced_eigenvalue, warnings=list(sol.warnings))),
        facets=s.n_facets, vertices=s.n_vertices, edges=s.n_edges,
        file_facets=run.start.n_facets,
        energy=rep["energy"], energy_error=rep["energy_error"],
        mesh_energy=sol.energy if sol is not None else None, bodies=bodies,
        quantities=_quantity_rows(s, rep),
        levels=[dict(lv) for lv in sol.levels] if sol is not None else [], accuracy=acc,
        notes=list(run.notes), walked=run.walked or None)


def run_surface(args, model, out) -> int:
    """Solve one SOAPFILM file (``args`` of ``lisfem run``, ``model`` its SurfaceFile), print
    the summary, write ``--json``; returns the exit code (0, 1 an output failed, 3 not
    converged, or an accuracy target missed: :func:`lisfem.cli.output.target_missed`).
    ``--vtk``/``--plot``/``--sensitivity`` are refused before the solve."""
    from lisfem.cli.output import json_target
    from lisfem.evolver.errors import FeError
    from lisfem.evolver.solve_file import run_file
    from lisfem.io import export
    for opt in ("vtk", "plot"):   # refused before any solve
        if getattr(args, opt, None):
            raise FeError(f"--{opt} is not available for SOAPFILM (surface model) files yet",
                          args.file, *model.model_at)
    _, run = run_file(args.file, args.sets, args.commands, args.resolution, out=out,
                      accuracy=args.accuracy, element=args.element,
                      refine=getattr(args, "refine", None), model=model,
                      max_edges=getattr(args, "max_edges", None),
                      max_seconds=getattr(args, "max_seconds", None))
    sens = surface_file_sensitivities(args, model, run)
    from lisfem.cli.sensitivity import sensitivity_names
    # derivatives asked for and not given (said on stderr): a failure, exit 1
    failed = sens is None and bool(sensitivity_names(getattr(args, "sensitivity", None)))
    if args.json:
        info = dict(source=os.path.abspath(args.file),
                    input_sha256=export.file_sha256(args.file), parameters=model.parameters,
                    commands=args.commands)
        record = json_record(run, info)
        if sens is not None:
            record.update(sensitivities=sens.asdict(),
                          sensitivity_methods=dict(sens.methods))
        try:
            export.write_json(json_target(args), record)
        except OSError as exc:
            print(f"lisfem: --json {args.json}: cannot write ({exc.strerror})", file=sys.stderr)
            failed = True
    if not args.quiet:
        for line in summary_lines(run, args.file):
            print(line, file=out)
        if sens is not None:
            from lisfem.cli.sensitivity import sensitivity_lines
            for line in sensitivity_lines(sens):
                print(line, file=out)
    if not run.success:
        why = run.verdict or run.solution.message
        print(f"lisfem: {args.file}: not converged: {why}", file=sys.stderr)
        return 3
    from lisfem.cli.output import target_missed
    missed = target_missed(run.estimate)
    if missed:
        print(f"lisfem: {args.file}: {missed}", file=sys.stderr)
        return 3
    return 1 if failed else 0


def surface_file_sensitivities(args, model, run):
    """``--sensitivity`` on a SOAPFILM file: the derivatives of the solution's energy,
    pressures and measures in the file's PARAMETERs (in the file's units). A PARAMETER the
    surface declares (its coefficient laws, :mod:`lisfem.evolver.surface_laws`) is exact
    (:func:`lisfem.solver.surface_sensitivity.surface_sensitivities`), on every level of an
    estimate with the levels' error bars
    (:func:`~lisfem.solver.surface_sensitivity.surface_with_errors`); any other
    (``metadata["interim_parameters"]``: in a level set, a CONTENT integrand, ...) by
    :func:`_interim`. None without ``--sensitivity`` or when the solve failed or ran
    ``--commands`` (said on stderr). Raises SystemExit naming a PARAMETER the file does not
    have."""
    from lisfem.cli.sensitivity import sensitivity_names
    names = sensitivity_names(getattr(args, "sensitivity", None))
    if not names:
        return None
    missing = [n for n in names if n not in model.parameters]
    if missing:
        raise SystemExit(f"lisfem: --sensitivity: {args.file} has no PARAMETER "
                         f"{', '.join(missing)} (it has {', '.join(sorted(model.parameters))})")
    sol = run.solution
    if run.final is not None or sol is None or not run.success:
        print(f"lisfem: {args.file}: --sensitivity: no derivatives of a solve that did not "
              f"converge (or of a --commands script's final state)", file=sys.stderr)
        return None
    from lisfem.solver.sensitivity import SensitivityError
    exact = [n for n in names if n in sol.scene.parameters]
    interim = [n for n in names if n not in exact]
    parts = []
    try:
        if exact:
            parts.append(_exact(run, exact))
        if interim:
            part = _interim(args, model, run, interim)
            if part is None:
                return None
            parts.append(part)
    except SensitivityError as exc:
        print(f"lisfem: {args.file}: --sensitivity: {exc}", file=sys.stderr)
        return None
    return parts[0] if len(parts) == 1 else _merged(parts)


def _exact(run, names):
    from lisfem.solver.surface_sensitivity import surface_sensitivities, surface_with_errors
    est = run.estimate
    if est is not None and est.success:
        from lisfem.accuracy.surface_levels import surface_best_levels
        return surface_with_errors(est, names, estimator=surface_best_levels)
    return surface_sensitivities(run.solution, names)


def _merged(parts):
    """One :class:`~lisfem.solver.sensitivity.Sensitivities` of the exact and the interim
    parameters' (the same solution, the same quantities)."""
    from lisfem.solver.sensitivity import Sensitivities
    a = parts[0]
    values = {q: {} for q in a}
    errors = {q: {} for q in a}
    params, state, gaps, methods = {}, {}, {}, {}
    for s in parts:
        for q in values:
            values[q].update(s[q])
            errors[q].update(s.errors.get(q, {}))
        params.update(s.parameters)
        state.update(s.state)
        gaps.update(s.envelope_gap)
        methods.update(s.methods)
    return Sensitivities(values, params, state, gaps, a.min_eigenvalue,
                         "; ".join(s.method for s in parts), errors=errors, methods=methods)


def _interim(args, model, run, names):
    """The PARAMETERs without laws: the file re-read at ``p +/- h`` (``h = 1e-5 |p|``, 1e-5 at
    0), its data put on each level's mesh (:func:`lisfem.model.surface_parameters.with_data_of`,
    its fixed vertices moved by :func:`lisfem.mesh.fixed_vertices.with_fixed_vertices_of`) and the whole KKT residual differenced there
    (:func:`lisfem.solver.surface_sensitivity.interim_sensitivities`), on every level of the
    estimate with the levels' error bars (:func:`~lisfem.solver.surface_sensitivity.
    surface_with_errors`; the finest solution alone without an estimate)."""
    from lisfem.evolver.solve_file import load
    from lisfem.evolver.solve_surface import prepare_surface
    from lisfem.mesh.fixed_vertices import with_fixed_vertices_of
    from lisfem.model.surface_parameters import with_data_of
    from lisfem.solver.sensitivity import PARAMETER_STEP, SensitivityError
    from lisfem.solver.surface_sensitivity import interim_sensitivities, surface_with_errors
    sets = dict(args.sets or {})
    fresh = {}
    for n in names:
        v = float(model.parameters[n])
        h = PARAMETER_STEP * abs(v) if v else PARAMETER_STEP
        fresh[n] = ([prepare_surface(load(args.file, {**sets, n: v + sg * h}, surface=True))[0]
                     for sg in (-1, 1)], 2 * h, v, h)

    def scenes_of(x):
        scenes = {}
        for n, (pair, dp, v, h) in fresh.items():
            moved = []
            for sg, f in zip((-1, 1), pair):
                m = with_data_of(x.scene, f, reference=run.start)
                if m is None:
                    raise SensitivityError(
                        f"--sensitivity {n}: the file's data at {n} = {v + sg * h:g} cannot "
                        f"be put on the solution's mesh (its facet tensions change within an "
                        f"interface)")
                try:
                    m = with_fixed_vertices_of(m, f, run.start)
                except ValueError as exc:
                    raise SensitivityError(f"--sensitivity {n}: {exc}") from None
                moved.append(m)
            scenes[n] = (moved[0], moved[1], dp)
        return scenes

    def compute(x, quantities):
        return interim_sensitivities(x, scenes_of(x), quantities)

    est = run.estimate
    if est is not None and est.success:
        from lisfem.accuracy.surface_levels import surface_best_levels
        out = surface_with_errors(est, names, estimator=surface_best_levels, compute=compute)
    else:
        out = compute(run.solution, None)
    where = run.start.metadata.get("interim_parameters", {})
    out.methods.update({n: f"interim (the file re-read at p +/- h; used in {where[n]})"
                        for n in names if n in where})
    return out
