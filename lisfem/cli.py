"""The ``lisfem`` command line (``main(argv=None)``, argparse subcommands).

::

    lisfem run FILE [--set NAME=VALUE ...] [--commands "CMDS"] [--resolution N]
                    [--json OUT] [--vtk OUT.vtu] [--plot OUT.png] [-q | -v]
    lisfem check FILE [--set NAME=VALUE ...]
    lisfem sweep FILE --set NAME=START:STOP:COUNT [--set NAME=VALUE ...] [--csv OUT]
                      [--resolution N] [-q | -v]
    lisfem lis [--model string|axisymmetric] [--theta-o 40 --theta-w 160 --theta-g 160
               --theta-ow-cb 15 --theta-og-cb 15] [--droplet-volume 1 --oil-volume 0.002]
               [--resolution N] [--json OUT] [--vtk OUT] [--plot OUT] [-q | -v]

``run`` loads a Surface Evolver STRING-model datafile (:mod:`lisfem.fe`), runs the top-level
commands of its READ section (as Surface Evolver does on load), then either the ``--commands``
(Surface Evolver's command language; ``g`` is Newton in lisfem, see :mod:`lisfem.engine`) or, by
default, lisfem's own solve: refine every free curve to ``--resolution`` edges (default: the
file's ``PARAMETER resolution`` if it has one, else its own mesh) and minimise coarse to fine.
It prints a summary; for LIS scenes (interfaces wg/ow/og, landmarks triple/contact_ow/contact_og)
also theta_app, h, r, the pressure ratio and the Eq. 13 prediction (degrees on the command line).

``check`` reports reader errors as ``file:line:col: message`` (exit code 1) without solving and
without importing JAX. Exit codes: 0 success, 1 input error, 2 usage error, 3 the solve did not
converge.

JAX's persistent compilation cache is enabled (``~/.cache/lisfem/jax``, or ``$LISFEM_CACHE_DIR``)
because compiling, not solving, dominates a typical run. A progress line is shown only when
standard output is a terminal.
"""

from __future__ import annotations

import argparse
import io
import logging
import math
import os
import sys
import time

log = logging.getLogger("lisfem.cli")

LIS_DEFAULTS = dict(theta_o=40.0, theta_w=160.0, theta_g=160.0, theta_ow_cb=15.0,
                    theta_og_cb=15.0, droplet_volume=1.0, oil_volume=0.002)


# --- set-up ---------------------------------------------------------------------------------

def enable_compilation_cache():
    """Turn on JAX's persistent compilation cache (and float64)."""
    import jax
    jax.config.update("jax_enable_x64", True)
    path = os.environ.get("LISFEM_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "lisfem", "jax")
    try:
        os.makedirs(path, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
        try:
            jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
        except AttributeError:
            pass
    except OSError as exc:     # a read-only home: run without the cache
        log.info("JAX compilation cache disabled: %s", exc)


class Progress:
    """A one-line status display on a terminal; silent otherwise."""

    def __init__(self, stream, enabled: bool):
        self.stream = stream
        self.enabled = enabled
        self.t0 = time.monotonic()
        self.width = 0

    def __call__(self, text: str):
        if not self.enabled:
            return
        line = f"[{time.monotonic() - self.t0:6.1f} s] {text}"[:100]
        self.stream.write("\r" + line.ljust(self.width))
        self.stream.flush()
        self.width = len(line)

    def done(self):
        if self.enabled and self.width:
            self.stream.write("\r" + " " * self.width + "\r")
            self.stream.flush()
            self.width = 0


class _SolverProgress(logging.Handler):
    """Feeds the solver's per-iteration debug records to a Progress display."""

    def __init__(self, progress):
        super().__init__(logging.DEBUG)
        self.progress = progress

    def emit(self, record):
        if record.name == "lisfem.solver" and record.args and len(record.args) >= 3:
            lv, it, E = record.args[:3]
            self.progress(f"level {lv} iteration {it}  E = {E:.12g}")


def _attach_progress(progress):
    if not progress.enabled:
        return None
    h = _SolverProgress(progress)
    lg = logging.getLogger("lisfem.solver")
    lg.addHandler(h)
    if lg.getEffectiveLevel() > logging.DEBUG:
        lg.setLevel(logging.DEBUG)
        lg.propagate = False
        h._restore = True
    return h


def _detach_progress(h):
    if h is not None:
        lg = logging.getLogger("lisfem.solver")
        lg.removeHandler(h)
        if getattr(h, "_restore", False):
            lg.setLevel(logging.NOTSET)
            lg.propagate = True


def _parse_sets(items, allow_range=False):
    values, ranges = {}, {}
    for item in items or ():
        if "=" not in item:
            raise SystemExit(f"lisfem: --set expects NAME=VALUE, got {item!r}")
        name, val = item.split("=", 1)
        name = name.strip().lower()
        if allow_range and ":" in val:
            parts = val.split(":")
            try:
                if len(parts) != 3:
                    raise ValueError
                start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
                if count < 1:
                    raise ValueError
            except ValueError:
                raise SystemExit(f"lisfem: --set {item!r}: expected NAME=START:STOP:COUNT "
                                 f"with a whole COUNT >= 1") from None
            ranges[name] = (start, stop, count)
            continue
        try:
            values[name] = float(val)
        except ValueError:
            raise SystemExit(f"lisfem: --set {item!r}: the value is not a number") from None
    return (values, ranges) if allow_range else values


def _configure_logging(verbose: bool, quiet: bool):
    level = logging.INFO if verbose else (logging.ERROR if quiet else logging.WARNING)
    root = logging.getLogger("lisfem")
    if not any(getattr(h, "_lisfem_cli", False) for h in root.handlers):
        h = logging.StreamHandler(sys.stderr)
        h.setFormatter(logging.Formatter("lisfem: %(levelname)s: %(message)s"))
        h._lisfem_cli = True
        root.addHandler(h)
    root.setLevel(level)


# --- loading and solving --------------------------------------------------------------------

def _load(path, sets):
    from lisfem.fe import load_fe
    return load_fe(path, parameters=sets or None)


def _load_and_read(path, sets, out, progress=None):
    """Load the file and run its READ section, as Surface Evolver does on load.

    Returns ``(model, engine, quit)``, ``quit`` true if the READ section ran ``quit``."""
    from lisfem.engine import Engine
    from lisfem.fe import execute
    model = _load(path, sets)
    engine = Engine(model.scene, progress=progress)
    quit_ = execute(model, list(model.read_commands), engine, out)
    return model, engine, quit_


def _resolution(model, resolution):
    """``--resolution`` if given, else the file's ``PARAMETER resolution`` (None: own mesh)."""
    if resolution is None:
        r = model.parameters.get("resolution")
        resolution = int(r) if r else None
    return resolution


def run_file(path, sets=None, commands=None, resolution=None, out=None, progress=None):
    """Load, run the READ section, then ``commands`` or the default solve.

    Returns ``(model, engine)``; ``engine.solution`` is the last solve.
    """
    from lisfem.fe import execute
    out = out if out is not None else sys.stdout
    model, engine, quit_ = _load_and_read(path, sets, out, progress)
    if quit_:
        return model, engine
    if commands:
        execute(model, commands, engine, out)
    else:
        engine.solve(resolution=_resolution(model, resolution),
                     start=file_start(path, model, sets))
    return model, engine


def file_start(path, model, sets):
    """The datafile's scene at its own PARAMETER values, when ``sets`` changed any of them
    (None otherwise): the vertices are a guess for those values, so the solve starts there and
    walks the parameters to the requested ones (``minimize(..., start=)``)."""
    if not sets:
        return None
    from lisfem.engine import Engine
    from lisfem.fe import execute
    own = _load(path, None)
    changed = {k for k, v in model.parameters.items() if own.parameters.get(k) != v}
    if not changed - {"resolution"}:
        return None
    eng = Engine(own.scene)
    if execute(own, list(own.read_commands), eng, io.StringIO()):
        return None
    return eng.scene


def _fmt(v, unit=""):
    if v is None:
        return "n/a"
    return f"{v:.10g}{unit}"


def summary_lines(engine, lis: dict | None, name: str = "") -> list[str]:
    sc = engine.scene
    sol = engine.solution
    L = []
    head = f"{name}: " if name else ""
    L.append(f"{head}{sc.model} model, {sc.n_vertices} vertices, {sc.n_edges} edges")
    if sol is not None:
        L.append(f"  solver        {sol.message} ({engine.nit} Newton iterations, "
                 f"residual {sol.residual:.2e})")
        for w in sol.warnings:
            L.append(f"  warning       {w}")
    L.append(f"  energy        {engine.total_energy:.15g}")
    if sc.bodies:
        L.append(f"  {'body':<12}  {'volume':>22}  {'target':>22}  {'pressure':>22}")
        for b in sc.bodies:
            target = f"{b.target:22.15g}" if b.pressure is None else f"{'(pressure)':>22}"
            L.append(f"  {b.name:<12}  {engine.volume(b.name):22.15g}  {target}  "
                     f"{engine.pressure(b.name):22.15g}")
    if lis:
        deg = "\N{DEGREE SIGN}"
        L.append(f"  theta_app     {_fmt(lis['theta_app_deg'], deg)}   (circle fit of the "
                 f"droplet-gas interface)")
        L.append(f"  Eq. 13        {_fmt(lis['theta_app_eq13_deg'], deg)}   at the measured "
                 f"pressure ratio (alpha = {lis['alpha']:g}"
                 f"{'; exact in 2D' if lis['alpha'] == 1 else '; an approximation in 3D'})")
        L.append(f"  theta_app^S   {_fmt(lis['theta_app_s_deg'], deg)}   (vanishing ridge, Eq. 2)")
        L.append(f"  h             {_fmt(lis['h'])}   (triple-point height)")
        L.append(f"  r             {_fmt(lis['r'])}   (triple-point radius)")
        L.append(f"  -dP_wg/dP_og  {_fmt(lis['pressure_ratio'])}   (pressure ratio)")
    return L


def _write_outputs(args, engine, model_info, out):
    from lisfem import export
    lis = export.lis_measures(engine.scene, engine.pressures) if engine.scene.bodies else None
    if args.json:
        sol = engine.solution
        vols = {b.name: engine.volume(b.name) for b in engine.scene.bodies}
        data = export.result_dict(engine.scene, energy=engine.total_energy,
                                  pressures=engine.pressures, volumes=vols, solution=sol,
                                  nit=engine.nit, **model_info)
        export.write_json(args.json, data)
    if args.vtk:
        export.write_vtk(args.vtk, engine.scene)
    if args.plot:
        mirror = bool(lis) and engine.scene.model == "string"
        export.save_plot(args.plot, engine.scene, mirror=mirror,
                         title=os.path.basename(str(model_info.get("source") or "")))
    return lis


def cmd_run(args, out) -> int:
    from lisfem.fe import FeError
    sets = _parse_sets(args.set)
    progress = Progress(out, _isatty(out) and not args.quiet)
    enable_compilation_cache()
    handler = _attach_progress(progress)
    try:
        model, engine = run_file(args.file, sets, args.commands, args.resolution, out=out,
                                 progress=progress)
    except FeError as exc:
        progress.done()
        print(f"lisfem: {exc}", file=sys.stderr)
        return 1
    finally:
        _detach_progress(handler)
    progress.done()
    from lisfem import export
    info = dict(source=os.path.abspath(args.file), input_sha256=export.file_sha256(args.file),
                parameters=model.parameters, commands=args.commands)
    lis = _write_outputs(args, engine, info, out)
    if not args.quiet:
        for line in summary_lines(engine, lis, args.file):
            print(line, file=out)
    sol = engine.solution
    if sol is not None and not args.commands and not sol.success:
        if args.quiet:       # the warning was silenced with the summary: say why in one line
            print(f"lisfem: {args.file}: the solve failed: {sol.message}", file=sys.stderr)
        return 3
    return 0


def cmd_check(args, out) -> int:
    from lisfem.fe import FeError
    from lisfem import integrals as femeasure
    sets = _parse_sets(args.set)
    status = 0
    for path in args.files:
        try:
            model = _load(path, sets)
        except FeError as exc:
            print(str(exc), file=out)
            status = 1
            continue
        sc = model.scene
        vols = femeasure.body_volumes(sc)
        print(f"{path}: ok: {sc.model} model, {sc.n_vertices} vertices, {sc.n_edges} edges, "
              f"{len(sc.bodies)} bodies, {len(model.commands)} user commands", file=out)
        print(f"  energy at load {femeasure.energy(sc):.15g}", file=out)
        for b in sc.bodies:
            what = (f"target {b.target:.15g}" if b.pressure is None
                    else f"prescribed pressure {b.pressure:.15g}")
            print(f"  body {b.name}: volume at load {vols[b.name]:.15g}, {what}", file=out)
        for note in model.notes:
            log.info("%s:%s", path, note)
    return status


def _sweep_values(start, stop, count):
    if count == 1:
        return [start]
    return [start + (stop - start) * i / (count - 1) for i in range(count)]


def prepare_scene(path, sets=None, resolution=None):
    """The scene ``lisfem run`` would solve: loaded, READ section run, refined to the
    resolution (``--resolution`` or the file's ``PARAMETER resolution``)."""
    model, engine, _ = _load_and_read(path, sets, io.StringIO())
    resolution = _resolution(model, resolution)
    if resolution:
        engine.refine_to(resolution)
    return engine.scene


def cmd_sweep(args, out) -> int:
    """Continuation sweep (:func:`lisfem.sweep`): rows are appended to ``--csv`` as they
    finish, and a rerun skips the values already there."""
    from lisfem.fe import FeError
    from lisfem.sweeps import sweep
    values, ranges = _parse_sets(args.set, allow_range=True)
    if len(ranges) != 1:
        print("lisfem: sweep needs exactly one --set NAME=START:STOP:COUNT", file=sys.stderr)
        return 2
    (name, (start, stop, count)), = ranges.items()
    enable_compilation_cache()
    try:   # report a bad file before any solve
        prepare_scene(args.file, {**values, name: start}, args.resolution)
    except FeError as exc:
        print(f"lisfem: {exc}", file=sys.stderr)
        return 1

    def build(**kw):
        return prepare_scene(args.file, {**values, **kw}, args.resolution)

    res = sweep(build, name, _sweep_values(start, stop, count), csv=args.csv, resume=True)
    if not args.quiet:   # a summary in degrees; the CSV has every column (radians)
        deg = {"theta_app_deg": "theta_app", "theta_app_error_deg": "theta_app_error",
               "theta_app_extrapolated_deg": "theta_app_extrapolated",
               "theta_app_extrapolated_error_deg": "theta_app_extrapolated_error",
               "theta_app_eq13_deg": "theta_app_eq13"}
        cols = [name, "success", *deg, "energy", "nit", "seconds"]
        cols = [c for c in cols if any(deg.get(c, c) in r for r in res.rows)]
        print(",".join(cols), file=out)
        for r in res.rows:
            cells = []
            for c in cols:
                v = r.get(deg.get(c, c))
                cells.append(_csv_cell(math.degrees(v) if c in deg and isinstance(v, float)
                                       else v))
            print(",".join(cells), file=out)
    return 0 if all(res.success) else 3


def _csv_cell(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.15g}"
    return str(v)


def cmd_lis(args, out) -> int:
    enable_compilation_cache()
    from lisfem import export, scenes
    from lisfem.engine import Engine
    params = dict(theta_o=args.theta_o, theta_w=args.theta_w, theta_g=args.theta_g,
                  theta_ow_cb=args.theta_ow_cb, theta_og_cb=args.theta_og_cb)
    try:
        scene = scenes.lis_droplet(args.model, **{k: math.radians(v) for k, v in params.items()},
                                   droplet_volume=args.droplet_volume,
                                   oil_volume=args.oil_volume, resolution=args.resolution)
    except ValueError as exc:
        print(f"lisfem: {exc}", file=sys.stderr)
        return 1
    progress = Progress(out, _isatty(out) and not args.quiet)
    handler = _attach_progress(progress)
    try:
        engine = Engine(scene, progress=progress)
        engine.solve()
    finally:
        _detach_progress(handler)
        progress.done()
    inputs = dict(model=args.model, **params, droplet_volume=args.droplet_volume,
                  oil_volume=args.oil_volume, resolution=args.resolution)
    info = dict(source="lisfem lis", input_sha256=export.sha256_of(inputs), parameters=inputs,
                commands=None)
    lis = _write_outputs(args, engine, info, out)
    if not args.quiet:
        for line in summary_lines(engine, lis, "lis"):
            print(line, file=out)
    return 0 if engine.solution.success else 3


def _isatty(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


# --- argument parsing -----------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="lisfem", description="Surface Evolver's core for curves and axisymmetric "
        "surfaces: run .fe datafiles, sweep parameters, solve LIS droplets.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    def verbosity(sp):
        g = sp.add_mutually_exclusive_group()
        g.add_argument("-q", "--quiet", action="store_true", help="print no summary")
        g.add_argument("-v", "--verbose", action="store_true", help="log what lisfem does")

    def outputs(sp):
        sp.add_argument("--json", metavar="OUT", help="write every number as JSON")
        sp.add_argument("--vtk", metavar="OUT.vtu", help="write the mesh (meshio format by "
                        "suffix; axisymmetric: also the revolved surface)")
        sp.add_argument("--plot", metavar="OUT.png", help="plot the interfaces (matplotlib)")

    r = sub.add_parser("run", help="load a .fe datafile and solve it (or run --commands)")
    r.add_argument("file", metavar="FILE")
    r.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a PARAMETER (repeatable)")
    r.add_argument("--commands", metavar="CMDS", help='Surface Evolver commands to run '
                   'instead of the default solve, e.g. "gogo; hessian; hessian"')
    r.add_argument("--resolution", type=int, metavar="N", help="edges per curve for the "
                   "default solve (default: PARAMETER resolution, else the file's mesh)")
    outputs(r)
    verbosity(r)

    c = sub.add_parser("check", help="report reader errors without solving")
    c.add_argument("files", nargs="+", metavar="FILE")
    c.add_argument("--set", action="append", metavar="NAME=VALUE")
    verbosity(c)

    s = sub.add_parser("sweep", help="continuation sweep over one parameter, a CSV row each")
    s.add_argument("file", metavar="FILE")
    s.add_argument("--set", action="append", metavar="NAME=START:STOP:COUNT|NAME=VALUE",
                   required=True)
    s.add_argument("--csv", metavar="OUT", help="append rows here (values already in the "
                   "file are skipped, so an interrupted sweep resumes)")
    s.add_argument("--resolution", type=int, metavar="N")
    verbosity(s)

    lp = sub.add_parser("lis", help="solve the LIS droplet built in Python (angles in degrees)")
    lp.add_argument("--model", choices=("string", "axisymmetric"), default="string")
    for k, v in LIS_DEFAULTS.items():
        lp.add_argument("--" + k.replace("_", "-"), type=float, default=v, dest=k,
                        metavar="DEG" if k.startswith("theta") else "V",
                        help=f"default {v:g}")
    lp.add_argument("--resolution", type=int, default=128, metavar="N",
                    help="edges per interface (default 128)")
    outputs(lp)
    verbosity(lp)
    return p


def main(argv=None, out=None) -> int:
    """Entry point; returns the exit code (the console script passes it to ``sys.exit``)."""
    out = out if out is not None else sys.stdout
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    _configure_logging(getattr(args, "verbose", False), getattr(args, "quiet", False))
    handler = {"run": cmd_run, "check": cmd_check, "sweep": cmd_sweep, "lis": cmd_lis}
    try:
        return handler[args.command](args, out)
    except SystemExit as exc:
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
            return 2
        return int(exc.code or 0)
    except KeyboardInterrupt:
        print("lisfem: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
