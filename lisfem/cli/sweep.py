"""``lisfem sweep FILE --set NAME=START:STOP:COUNT [--set NAME2=...]``: a continuation sweep
over one PARAMETER, or a grid of several (:func:`lisfem.sweep`, :mod:`lisfem.studies.grid`), a CSV row
per point; ``--jobs``/``--scheduler`` run a grid's lines in parallel, ``--arclength`` follows a
branch through folds (:mod:`lisfem.studies.arclength`), ``--plot`` draws the result."""

from __future__ import annotations

import math
import os
import sys

from lisfem.runtime.compilation_cache import enable_compilation_cache
from lisfem.cli.common import (accuracy_arg, accuracy_options, add_element, add_limits,
                               add_verbosity, parse_sets, resolution_arg)
from lisfem.io import export
from lisfem.cli.output import check_output, column_names, file_unit_parameters
from lisfem.model.units import FILE_UNIT
from lisfem.evolver.solve_file import load, prepare_scene
from lisfem.model.numfmt import pair, plain


def add_parser(sub):
    s = sub.add_parser("sweep", help="continuation sweep over one parameter, a CSV row each")
    s.add_argument("file", metavar="FILE")
    s.add_argument("--set", action="append", metavar="NAME=START:STOP:COUNT|NAME=VALUE",
                   required=True)
    s.add_argument("--csv", metavar="OUT", help="append rows here (values already in the "
                   "file are skipped, so an interrupted sweep resumes)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--resolution", type=resolution_arg, metavar="N")
    g.add_argument("--accuracy", type=accuracy_arg, metavar="A", help="refine every point until "
                   "its reported quantities' estimated errors are at most A relative")
    add_limits(s)
    add_element(s, "linear (straight edges)")
    s.add_argument("--force", action="store_true", help="start --csv anew when it was made "
                   "with other settings (instead of refusing to resume it)")
    s.add_argument("--jobs", type=int, default=None, metavar="N", help="worker processes "
                   "for a grid's lines (default: every core)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="run a grid's lines on this "
                   "dask.distributed scheduler (pip install 'lisfem[distributed]')")
    s.add_argument("--arclength", action="store_true", help="pseudo-arclength continuation "
                   "from START towards STOP, through folds (one parameter)")
    s.add_argument("--plot", metavar="OUT.png", help="line plot with error bars (one "
                   "parameter) or labelled heat map with its error map (two); .pdf/.svg: vector")
    add_verbosity(s)
    return s


class FileBuilder:
    """A picklable builder for worker processes: the scene of ``path`` with ``sets`` and the
    swept values (:func:`lisfem.evolver.solve_file.prepare_scene`), taken by their column names
    (``theta_ow_cb_deg`` for the PARAMETER ``theta_ow_cb`` in degrees: :func:`column_names`)."""

    def __init__(self, path, sets, resolution, names=None):
        self.path, self.sets, self.resolution = os.path.abspath(path), dict(sets), resolution
        self.names = dict(names or {})       # column name -> PARAMETER

    def __call__(self, **kw):
        kw = {self.names.get(k, k): v for k, v in kw.items()}
        return prepare_scene(self.path, {**self.sets, **kw}, self.resolution)

    def __repr__(self):
        return f"FileBuilder({self.path!r})"


def file_units(params) -> dict:
    """The sweep settings' ``units`` entry (:func:`lisfem.studies.sweep_csv.units_block`): the
    angle-named PARAMETERs whose unit only the file knows (``theta_young``), as a column, a
    fixed one, a grid's; ``{}`` for a file without (the settings then stay as before)."""
    out = {}
    for n in file_unit_parameters(params):
        for path in (n, f"settings.parameters.{n}", f"grid.{n}", f"fixed.{n}"):
            out[path] = FILE_UNIT
    return out


def sweep_values(start, stop, count):
    """``count`` evenly spaced values from ``start`` to ``stop`` (both included)."""
    if count == 1:
        return [start]
    return [start + (stop - start) * i / (count - 1) for i in range(count)]


def csv_cell(v):
    """A summary cell without an error estimate: empty for None, a float to
    :data:`lisfem.model.numfmt.DEFAULT_DIGITS` significant digits."""
    if v is None:
        return ""
    if isinstance(v, float):
        return plain(v)
    return str(v)


def error_column(col: str, cols) -> str | None:
    """The console column holding ``col``'s error (``theta_app_deg`` ->
    ``theta_app_deg_error``: ``<name>_error`` in the unit of ``<name>``, :mod:`lisfem.model.units`),
    if shown."""
    if not col.endswith("_error"):
        err = col + "_error"
        return err if err in cols else None
    return None


def summary_cells(row: dict, cols, deg: dict) -> list:
    """One console line's cells (degrees): a value with its error column rounded to the
    error's second significant digit (:func:`lisfem.model.numfmt.pair`), the error to two digits
    (rounded up), other numbers to the default digits, seconds to 0.01 s. The CSV file keeps
    every digit (radians). ``deg``: console column (degrees) -> CSV column (radians)."""

    def get(c):
        v = row.get(deg.get(c, c))
        return math.degrees(v) if c in deg and isinstance(v, float) else v

    cells = {c: csv_cell(get(c)) for c in cols}
    for c in cols:
        e = error_column(c, cols)
        if e is not None and isinstance(get(c), float) and isinstance(get(e), float):
            cells[c], cells[e] = pair(get(c), get(e))
    if isinstance(row.get("seconds"), float) and "seconds" in cells:
        cells["seconds"] = f"{row['seconds']:.2f}"
    return [cells[c] for c in cols]


def command(args, out) -> int:
    """Continuation sweep (:func:`lisfem.sweep`): rows are appended to ``--csv`` as they
    finish, and a rerun skips the values already there."""
    from lisfem.studies.line_sweep import sweep_line
    values, ranges = parse_sets(args.set, allow_range=True)
    if not ranges:
        print("lisfem: sweep needs at least one --set NAME=START:STOP:COUNT", file=sys.stderr)
        return 2
    if args.arclength and args.accuracy is not None:
        print("lisfem: --arclength follows the branch on the file's mesh (its folds get their "
              "errors from three meshes); it takes no --accuracy", file=sys.stderr)
        return 2
    if args.arclength and len(ranges) != 1:
        print("lisfem: --arclength follows one parameter: give one --set NAME=START:STOP:COUNT",
              file=sys.stderr)
        return 2
    from lisfem.evolver.soapfilm import SurfaceFile
    if isinstance(load(args.file, values, surface=True), SurfaceFile):
        return surface_command(args, out, values, ranges)
    if len(ranges) > 1 or args.scheduler or args.jobs not in (None, 1):
        return grid_command(args, out, values, ranges)
    (name, (start, stop, count)), = ranges.items()
    enable_compilation_cache()
    params, columns = _checked_inputs(args, values, ranges)
    to_param = {c: n for n, c in columns.items()}

    def build(**kw):      # a closure (its name is in the CSV's settings, matched on resume)
        kw = {to_param.get(k, k): v for k, v in kw.items()}
        return prepare_scene(args.file, {**values, **kw}, args.resolution)

    col = columns.get(name, name)
    settings = dict(input=os.path.abspath(args.file), input_sha256=export.file_sha256(args.file),
                    parameters={columns[k]: v for k, v in params.items() if k != name},
                    resolution=args.resolution, model=load(args.file, values).scene.model,
                    **({"element": args.element} if args.element else {}))
    if file_units(params):
        settings["units"] = file_units(params)
    if args.arclength:
        res = sweep_line(build, col, [start, stop], method="arclength", csv=args.csv,
                         settings=settings, element=args.element)
        for f in res.folds:
            print(f"fold: {col} = {f.value:.10g} ± {f.error:.2g}", file=out)
    else:
        res = sweep_line(build, col, sweep_values(start, stop, count), csv=args.csv,
                         resume=True, force=args.force, settings=settings,
                         options=accuracy_options(args), element=sweep_element(args))
    if args.plot:
        from lisfem.io.sweep_plot import plot_sweep
        plot_sweep(res, args.plot)
    if not args.quiet:   # a summary in degrees; the CSV has every column (radians)
        deg = degree_columns()
        cols = [col, "success", *deg, "energy", "target_met", "edges", "nit", "seconds"]
        cols = [c for c in cols if any(deg.get(c, c) in r for r in res.rows)]
        print(",".join(cols), file=out)
        for r in res.rows:
            print(",".join(summary_cells(r, cols, deg)), file=out)
    return sweep_exit(res)


def sweep_element(args):
    """``--element`` for :func:`lisfem.sweep`'s ``element``; without it, with ``--accuracy``,
    ``"auto"`` (the cheapest element for the target, as ``lisfem run --accuracy`` chooses);
    else None (the file's own edges)."""
    if args.element:
        return args.element
    return "auto" if args.accuracy is not None else None


def degree_columns() -> dict:
    """The problem kinds' columns shown in degrees (summary name -> row key)."""
    from lisfem.model.kinds import registered
    deg = {}
    for kind in registered():
        deg.update(kind.degree_columns)
    return deg


def _checked_inputs(args, values, ranges):
    """Report a bad file, a bad end of a range or an unwritable ``--csv`` before any solve; the
    file's parameters and their column names (``<name>_deg`` for degrees)."""
    for name, (start, stop, _) in ranges.items():
        for v in sorted({start, stop}):
            prepare_scene(args.file, {**values, name: v}, args.resolution)
    if args.csv:
        check_output("--csv", args.csv)
    params = load(args.file, values).parameters
    return params, column_names(params, params)


def grid_command(args, out, values, ranges) -> int:
    """A grid (or a one-parameter sweep on workers): :func:`lisfem.studies.grid.sweep_grid`."""
    from lisfem.studies.grid import sweep_grid
    enable_compilation_cache()
    params, columns = _checked_inputs(args, values, ranges)
    settings = dict(input=os.path.abspath(args.file), input_sha256=export.file_sha256(args.file),
                    parameters={columns[k]: v for k, v in params.items() if k not in ranges},
                    resolution=args.resolution)
    if file_units(params):
        settings["units"] = file_units(params)
    grid = {columns.get(n, n): sweep_values(*r) for n, r in ranges.items()}
    client = None
    if args.scheduler:
        try:
            from distributed import Client
        except ImportError:
            print("lisfem: --scheduler needs dask.distributed: pip install 'lisfem[distributed]'",
                  file=sys.stderr)
            return 2
        client = Client(args.scheduler)
    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
    try:
        res = sweep_grid(FileBuilder(args.file, values, args.resolution,
                                     {c: n for n, c in columns.items()}), grid, csv=args.csv,
                         force=args.force, settings=settings, jobs=jobs, client=client,
                         progress=not args.quiet, options=accuracy_options(args),
                         element=sweep_element(args))
    finally:
        if client is not None:
            client.close()
    if args.plot:
        from lisfem.io.sweep_plot import plot_sweep
        plot_sweep(res, args.plot)
    if not args.quiet:
        deg = degree_columns()
        names = list(grid)
        cols = [*names, "success", *deg, "energy", "edges", "seconds"]
        cols = [c for c in cols if any(deg.get(c, c) in r for r in res.rows)]
        print(",".join(cols), file=out)
        for r in res.rows:
            print(",".join(csv_cell(math.degrees(r[deg[c]]) if c in deg and
                                    isinstance(r.get(deg[c]), float) else r.get(c))
                           for c in cols), file=out)
    return sweep_exit(res)


class SurfaceFileBuilder:
    """The Surface of a SOAPFILM file with PARAMETER values (the file re-read, its READ
    section applied: :func:`lisfem.evolver.solve_surface.prepare_surface`), refined by
    :func:`~lisfem.evolver.solve_surface.default_refinements` in each point's levels."""

    def __init__(self, path, sets):
        self.path, self.sets = os.path.abspath(path), dict(sets)

    def __call__(self, **kw):
        from dataclasses import replace
        from lisfem.evolver.solve_surface import default_refinements, prepare_surface
        model = load(self.path, {**self.sets, **kw}, surface=True)
        surface, _ = prepare_surface(model)
        return replace(surface, metadata=dict(surface.metadata,
                                              refinements=default_refinements(model)))

    def __repr__(self):
        return f"SurfaceFileBuilder({self.path!r})"


def surface_command(args, out, values, ranges) -> int:
    """``lisfem sweep`` on a SOAPFILM file: each point the surface accuracy loop
    (:func:`lisfem.solve_with_error`), continued from the previous point's coarsest level at
    the new value (the surface loop of :mod:`lisfem.studies.line_sweep`: a PARAMETER with a
    law by the laws, :func:`lisfem.model.surface_parameters.with_parameters`; one without,
    the re-read file's data). Several ``--set`` ranges are a grid
    (:func:`lisfem.studies.grid.sweep_grid`, lines along the first; one process unless
    ``--jobs N``). The columns are the PARAMETERs in the file's units. Exit 3 if a point
    failed, 2 for what a surface sweep does not take."""
    refused = [opt for opt, on in (("--resolution",
               args.resolution is not None), ("--element", args.element),
               ("--scheduler", args.scheduler)) if on]
    if refused:
        print(f"lisfem: {args.file}: {', '.join(refused)} not supported when sweeping a SOAPFILM "
              "file (a triangulated surface: levels by 1->4 refinement)", file=sys.stderr)
        return 2
    enable_compilation_cache()
    build = SurfaceFileBuilder(args.file, values)
    for name, (start, stop, _) in ranges.items():
        for v in sorted({start, stop}):
            build(**{name: v})          # a bad file or value is reported before any solve
    if args.csv:
        check_output("--csv", args.csv)
    params = load(args.file, values, surface=True).parameters
    settings = dict(input=os.path.abspath(args.file), input_sha256=export.file_sha256(args.file),
                    parameters={k: v for k, v in params.items() if k not in ranges},
                    model="surface")
    if args.arclength:
        return surface_arclength_command(args, out, build, ranges, settings)
    if len(ranges) == 1:
        from lisfem.studies.line_sweep import sweep_line
        (name, (start, stop, count)), = ranges.items()
        res = sweep_line(build, name, sweep_values(start, stop, count), csv=args.csv,
                         resume=True, force=args.force, settings=settings,
                         options=accuracy_options(args))
    else:
        from lisfem.studies.grid import sweep_grid
        grid = {n: sweep_values(*r) for n, r in ranges.items()}
        res = sweep_grid(build, grid, csv=args.csv, force=args.force, settings=settings,
                         jobs=args.jobs if args.jobs is not None else 1,
                         progress=not args.quiet, options=accuracy_options(args))
    if args.plot:
        from lisfem.io.sweep_plot import plot_sweep
        plot_sweep(res, args.plot)
    if not args.quiet:
        best = any("energy_best" in r for r in res.rows)
        e = "energy_best" if best else "energy"
        names = list(ranges)
        cols = [*names, "success", "start", e, f"{e}_error", "facets", "nit", "seconds"]
        print(",".join(c.replace("energy_best", "energy") for c in cols), file=out)
        for r in res.rows:
            row = dict(r)
            if not best and "energy" in r:          # the finest mesh's value and its error
                row["energy_error"] = r.get("energy_error")
            print(",".join(summary_cells(row, cols, {})), file=out)
        for r in res.rows:
            if not r.get("success"):
                at = ", ".join(f"{n} = {plain(r[n])}" for n in names)
                print(f"{at}: {r.get('message')}", file=out)
    return sweep_exit(res)


def surface_arclength_command(args, out, build, ranges, settings) -> int:
    """``lisfem sweep FILE.fe --set NAME=START:STOP:COUNT --arclength``: the branch of a
    SOAPFILM file followed in one PARAMETER with a law (:mod:`lisfem.studies.surface_arclength`)
    from START towards STOP (COUNT is not used: the step is controlled) on the file's levels
    (its mesh refined as ``lisfem run`` refines it: three levels by default), the finest
    level's points printed and written to ``--csv`` as found, each fold with its value
    extrapolated over the levels. Exit 2 for what the branch does not take (a PARAMETER without
    a law, walls, vertices sliding on a BOUNDARY: named on stderr), 3 if the first point does
    not converge."""
    from lisfem.studies.line_sweep import sweep_line
    (name, (start, stop, _)), = ranges.items()
    levels = int(build(**{name: start}).metadata.get("refinements", 1)) + 1
    try:
        res = sweep_line(build, name, [start, stop], method="arclength", csv=args.csv,
                         settings=settings, levels=levels)
    except ValueError as exc:
        print(f"lisfem: {args.file}: --arclength: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"lisfem: {args.file}: --arclength: {exc}", file=sys.stderr)
        return 3
    if args.plot:
        from lisfem.io.sweep_plot import plot_sweep
        plot_sweep(res, args.plot)
    if not args.quiet:
        cols = [name, "energy", *sorted(k for k in res.rows[0] if k.startswith("pressure_")),
                "min_eigenvalue", "dparameter_ds", "facets"]
        print(",".join(cols), file=out)
        for r in res.rows:
            print(",".join(summary_cells(r, cols, {})), file=out)
    for f in res.folds:
        levels_txt = ", ".join(f"{v:.6g}" for v in f.levels)
        print(f"fold: {name} = {f.value:.10g} ± {f.error:.2g} (by level: {levels_txt})",
              file=out)
    return 0


def sweep_exit(res) -> int:
    """The sweep's exit code: 3 when a point did not converge, or when a point converged but
    missed its accuracy target (``target_met`` false in its row: stderr counts them and names
    the first), else 0. Every finished row is in the CSV either way."""
    if not all(res.success):
        return 3
    missed = [r for r in res.rows if str(r.get("target_met", "")).lower() in ("false", "0")]
    if missed:
        first = missed[0]
        why = first.get("accuracy_reason") or "see accuracy_reason in the CSV"
        print(f"lisfem: sweep: {len(missed)} of {len(res.rows)} points missed the accuracy "
              f"target (target_met false in their rows; the first: {why})", file=sys.stderr)
        return 3
    return 0
