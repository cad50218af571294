"""The ``lisfem`` command line (``main(argv=None)``, argparse subcommands).

::

    lisfem run FILE [--set NAME=VALUE ...] [--commands "CMDS"] [--resolution N]
                    [--json OUT] [--vtk OUT.vtu] [--plot OUT.png] [-q | -v]
    lisfem check FILE [--set NAME=VALUE ...]
    lisfem sweep FILE --set NAME=START:STOP:COUNT [--set NAME=VALUE ...] [--csv OUT]
                      [--force] [--resolution N] [-q | -v]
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
    # -v: every Newton step too (the solver logs them at DEBUG)
    level = logging.DEBUG if verbose else (logging.ERROR if quiet else logging.WARNING)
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
    t0 = time.perf_counter()
    model = load_fe(path, parameters=sets or None)
    log.info("loaded %s in %.2f s: %s model, %d vertices, %d edges, %d bodies", path,
             time.perf_counter() - t0, model.scene.model, model.scene.n_vertices,
             model.scene.n_edges, len(model.scene.bodies))
    return model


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
        log.info("running the commands %r", commands)
        execute(model, commands, engine, out)
    else:
        res = _resolution(model, resolution)
        log.info("default solve: %s", f"refine to {res} edges per curve ("
                 f"{'--resolution' if resolution else 'PARAMETER resolution'})" if res
                 else "on the file's own mesh (no --resolution, no PARAMETER resolution)")
        engine.solve(resolution=res, start=file_start(path, model, sets))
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
        from lisfem.lis import summary_lines as lis_lines
        L.extend(lis_lines(lis))
    return L


class OutputError(Exception):
    """An output path that cannot be written (checked before the solve)."""


def _mesh_suffixes():
    try:
        import meshio
    except ImportError:
        return None
    return set(getattr(meshio, "extension_to_filetypes", {}) or ())


def check_output(option: str, path: str) -> None:
    """Raise :class:`OutputError` unless ``path`` can be written by ``option`` (``--json``,
    ``--vtk``, ``--plot``, ``--csv``): its folder exists and is writable, it is not a folder,
    an existing file is writable, the suffix is one the writer knows, the writer is installed."""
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
    if option == "--vtk":
        known = _mesh_suffixes()
        if known is None:
            raise OutputError(f"{option} {path}: needs meshio (pip install meshio)")
        name = os.path.basename(path).lower()
        if not any(name.endswith(k) for k in known):
            raise OutputError(f"{option} {path}: unknown mesh format {suffix or '(no suffix)'!r}"
                              f"; use .vtu (or another meshio suffix: .vtk, .xdmf, .msh, ...)")
    elif option == "--plot":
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
        if path:
            check_output("--" + opt, path)


def _write_outputs(args, engine, model_info, out):
    """Write --json, --vtk, --plot; a failing write is reported in one line and the others are
    still written. Returns ``(lis, failed)``."""
    from lisfem import export
    from lisfem.lis import lis_block
    lis = lis_block(engine.scene, engine.pressures)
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
            vols = {b.name: engine.volume(b.name) for b in engine.scene.bodies}
            data = export.result_dict(engine.scene, energy=engine.total_energy,
                                      pressures=engine.pressures, volumes=vols, solution=sol,
                                      nit=engine.nit, measures={"lis": lis}, **model_info)
            export.write_json(args.json, data)
        attempt("--json", args.json, write_json)
    if args.vtk:
        attempt("--vtk", args.vtk, lambda: export.write_vtk(args.vtk, engine.scene))
    if args.plot:
        mirror = bool(lis) and engine.scene.model == "string"
        attempt("--plot", args.plot, lambda: export.save_plot(
            args.plot, engine.scene, mirror=mirror,
            title=os.path.basename(str(model_info.get("source") or ""))))
    return lis, failed


def _log_solution(engine, seconds):
    """-v: the levels, Newton iterations and time of the last solve."""
    sol = engine.solution
    if sol is None:
        return
    for k, lv in enumerate(getattr(sol, "levels", ()) or ()):
        log.info("level %d: edges %s, %s Newton iterations, residual %s", k,
                 lv.get("edges"), lv.get("nit"),
                 f"{lv['residual']:.2e}" if isinstance(lv.get("residual"), float) else "n/a")
    log.info("solve: %s in %.2f s (%d Newton iterations)", sol.message, seconds, engine.nit)


def cmd_run(args, out) -> int:
    sets = _parse_sets(args.set)
    check_outputs(args)
    progress = Progress(out, _isatty(out) and not args.quiet)
    enable_compilation_cache()
    handler = _attach_progress(progress)
    t0 = time.perf_counter()
    try:
        model, engine = run_file(args.file, sets, args.commands, args.resolution, out=out,
                                 progress=progress)
    finally:
        _detach_progress(handler)
        progress.done()
    _log_solution(engine, time.perf_counter() - t0)
    from lisfem import export
    info = dict(source=os.path.abspath(args.file), input_sha256=export.file_sha256(args.file),
                parameters=model.parameters, commands=args.commands)
    lis, failed = _write_outputs(args, engine, info, out)
    if not args.quiet:
        for line in summary_lines(engine, lis, args.file):
            print(line, file=out)
    sol = engine.solution
    if sol is not None and not args.commands and not sol.success:
        if args.quiet:       # the warning was silenced with the summary: say why in one line
            print(f"lisfem: {args.file}: the solve failed: {sol.message}", file=sys.stderr)
        return 3
    return 1 if failed else 0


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
    from lisfem.sweeps import sweep
    values, ranges = _parse_sets(args.set, allow_range=True)
    if len(ranges) != 1:
        print("lisfem: sweep needs exactly one --set NAME=START:STOP:COUNT", file=sys.stderr)
        return 2
    (name, (start, stop, count)), = ranges.items()
    enable_compilation_cache()
    # report a bad file before any solve (every value of the range: a bad end is found now)
    for v in sorted({start, stop}):
        prepare_scene(args.file, {**values, name: v}, args.resolution)

    def build(**kw):
        return prepare_scene(args.file, {**values, **kw}, args.resolution)

    from lisfem import export
    if args.csv:
        check_output("--csv", args.csv)
    params = _load(args.file, values).parameters
    settings = dict(input=os.path.abspath(args.file), input_sha256=export.file_sha256(args.file),
                    parameters={k: v for k, v in params.items() if k != name},
                    resolution=args.resolution, model=_load(args.file, values).scene.model)
    res = sweep(build, name, _sweep_values(start, stop, count), csv=args.csv, resume=True,
                force=args.force, settings=settings)
    if not args.quiet:   # a summary in degrees; the CSV has every column (radians)
        from lisfem.lis.report import SWEEP_DEGREE_COLUMNS as deg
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
    from lisfem import validation
    params = dict(theta_o=args.theta_o, theta_w=args.theta_w, theta_g=args.theta_g,
                  theta_ow_cb=args.theta_ow_cb, theta_og_cb=args.theta_og_cb)
    # the angles in the user's unit (degrees) before the builder checks them in radians
    validation.neumann(args.theta_o, args.theta_w, args.theta_g, degrees=True)
    for k in ("theta_ow_cb", "theta_og_cb"):
        validation.open_angle(k, params[k], degrees=True)
    check_outputs(args)
    enable_compilation_cache()
    from lisfem import export
    from lisfem.engine import Engine
    from lisfem.lis import lis_droplet
    t0 = time.perf_counter()
    scene = lis_droplet(args.model, **{k: math.radians(v) for k, v in params.items()},
                               droplet_volume=args.droplet_volume,
                               oil_volume=args.oil_volume, resolution=args.resolution)
    log.info("built the %s LIS droplet in %.2f s: %d edges per interface, %d vertices",
             args.model, time.perf_counter() - t0, args.resolution, scene.n_vertices)
    progress = Progress(out, _isatty(out) and not args.quiet)
    handler = _attach_progress(progress)
    t0 = time.perf_counter()
    try:
        engine = Engine(scene, progress=progress)
        engine.solve()
    finally:
        _detach_progress(handler)
        progress.done()
    _log_solution(engine, time.perf_counter() - t0)
    inputs = dict(model=args.model, **params, droplet_volume=args.droplet_volume,
                  oil_volume=args.oil_volume, resolution=args.resolution)
    info = dict(source="lisfem lis", input_sha256=export.sha256_of(inputs), parameters=inputs,
                commands=None)
    lis, failed = _write_outputs(args, engine, info, out)
    if not args.quiet:
        for line in summary_lines(engine, lis, "lis"):
            print(line, file=out)
    if not engine.solution.success:
        return 3
    return 1 if failed else 0


def _isatty(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


# --- argument parsing -----------------------------------------------------------------------

def _resolution_arg(text):
    """``--resolution``: a whole number >= 2 within the memory bound (usage error otherwise)."""
    from lisfem import validation
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of edges, got {text!r}")
    try:
        return validation.resolution(value, name="--resolution")
    except (TypeError, ValueError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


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
    r.add_argument("--resolution", type=_resolution_arg, metavar="N", help="edges per curve for the "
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
    s.add_argument("--resolution", type=_resolution_arg, metavar="N")
    s.add_argument("--force", action="store_true", help="start --csv anew when it was made "
                   "with other settings (instead of refusing to resume it)")
    verbosity(s)

    lp = sub.add_parser("lis", help="solve the LIS droplet built in Python (angles in degrees)")
    lp.add_argument("--model", choices=("string", "axisymmetric"), default="string")
    for k, v in LIS_DEFAULTS.items():
        lp.add_argument("--" + k.replace("_", "-"), type=float, default=v, dest=k,
                        metavar="DEG" if k.startswith("theta") else "V",
                        help=f"default {v:g}")
    lp.add_argument("--resolution", type=_resolution_arg, default=128, metavar="N",
                    help="edges per interface (default 128)")
    outputs(lp)
    verbosity(lp)
    return p


class Terminated(BaseException):
    """SIGTERM, turned into an exception so it is handled like Ctrl-C."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _install_sigterm():
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        return None
    try:
        return signal.signal(signal.SIGTERM, _on_sigterm)
    except (ValueError, OSError):   # pragma: no cover - not the main interpreter
        return None


def _restore_sigterm(previous):
    if previous is not None:
        import signal
        signal.signal(signal.SIGTERM, previous)


def _report_bug(exc, verbose) -> str:
    """Write the traceback of an internal error to a file; returns the message for the user."""
    import tempfile
    import traceback
    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    where = None
    try:
        fd, where = tempfile.mkstemp(prefix="lisfem-error-", suffix=".txt")
        with os.fdopen(fd, "w") as fh:
            fh.write(f"lisfem {' '.join(sys.argv)}\n\n{text}")
    except OSError:
        where = None
    if verbose:
        print(text, file=sys.stderr, end="")
    first = str(exc).splitlines()[0] if str(exc) else ""
    msg = (f"lisfem: internal error (a bug in lisfem, please report it): "
           f"{type(exc).__name__}{': ' + first if first else ''}")
    if where:
        msg += f"\nlisfem: the details (traceback) are in {where}"
    elif not verbose:
        msg += "\nlisfem: run again with -v to see the traceback"
    return msg


def main(argv=None, out=None) -> int:
    """Entry point; returns the exit code (the console script passes it to ``sys.exit``).

    Exit codes: 0 success, 1 input or output error, 2 usage error, 3 not converged, 4 internal
    error (a bug: the traceback goes to a file named in the message), 130 interrupted (Ctrl-C),
    143 terminated (SIGTERM)."""
    out = out if out is not None else sys.stdout
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    verbose = getattr(args, "verbose", False)
    _configure_logging(verbose, getattr(args, "quiet", False))
    handler = {"run": cmd_run, "check": cmd_check, "sweep": cmd_sweep, "lis": cmd_lis}
    previous = _install_sigterm()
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
    except Terminated:
        print("lisfem: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except OutputError as exc:
        print(f"lisfem: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        return _report_error(exc, verbose)
    finally:
        _restore_sigterm(previous)


def _is_input_error(exc) -> bool:
    """lisfem's own errors about the input (reported as ``lisfem: file:line: message``)."""
    from lisfem.fe.errors import FeError
    from lisfem.validation import InputError, InputTypeError
    kinds = [FeError, InputError, InputTypeError, OSError]
    jx = sys.modules.get("lisfem._jax")
    if jx is not None:
        kinds.append(jx.Float64Error)
    return isinstance(exc, tuple(kinds))


def _report_error(exc, verbose) -> int:
    if _is_input_error(exc):
        print(f"lisfem: {exc}", file=sys.stderr)
        return 1
    if isinstance(exc, MemoryError):
        print("lisfem: out of memory (try a smaller --resolution)", file=sys.stderr)
        return 1
    print(_report_bug(exc, verbose), file=sys.stderr)
    return 4


if __name__ == "__main__":
    sys.exit(main())
