"""``lisfem run FILE...``: for each file, load it, run its READ section, then ``--commands`` or the
default solve (:func:`lisfem.evolver.solve_file.run_file`: ``--resolution N`` or the file's
``PARAMETER resolution`` pins the mesh; otherwise, or with ``--accuracy A``, the resolution
keeps doubling until the estimated errors meet the target); write the outputs and print the
summary (what accuracy cost, then every value with its error estimate).

Several files run one after the other in one process (the JAX import and the compiled kernels
are paid once), each with its own summary and outputs: with more than one file, ``--json``,
``--vtk`` and ``--plot`` take a pattern holding ``{name}``, the file's name without its suffix
(``--json out/{name}.json``). A file that fails (input error, not converged, internal error) is
reported on standard error and the next one runs; the exit code is the highest of the files'
codes (0 ok, 1 input or output error, 3 not converged, 4 internal error).

A SOAPFILM file or a Surface Evolver dump is solved by the surface solver
(:mod:`lisfem.cli.surface_run`): its mesh is the coarsest level, ``--refine K`` the number of
1->4 refinements."""

from __future__ import annotations

import argparse
import os
import sys
import time

from lisfem.runtime.compilation_cache import enable_compilation_cache
from lisfem.cli.common import (Progress, accuracy_arg, accuracy_options, add_element,
                               add_limits, add_outputs,
                               add_verbosity, attach_progress, detach_progress,
                               isatty, log_solution, parse_sets,
                               resolution_arg)
from lisfem.cli.errors import is_input_error, is_solve_error, report_bug, solve_error_message
from lisfem.cli.sensitivity import add_sensitivity_arg, run_sensitivities, sensitivity_lines
from lisfem.cli.output import OutputError, check_outputs

#: the output options that take one path per file (``{name}`` with several files)
PER_FILE_OUTPUTS = ("json", "vtk", "plot")


def add_parser(sub):
    from lisfem.evolver.solve_file import DEFAULT_ACCURACY
    r = sub.add_parser("run", help="load .fe datafiles and solve each (or run --commands)")
    r.add_argument("files", nargs="+", metavar="FILE",
                   help="datafiles, run one after the other in this process")
    r.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a PARAMETER (repeatable; applies to every file)")
    r.add_argument("--commands", metavar="CMDS", help='Surface Evolver commands to run '
                   'instead of the default solve, e.g. "gogo; hessian; hessian"')
    g = r.add_mutually_exclusive_group()
    g.add_argument("--resolution", type=resolution_arg, metavar="N", help="pin the mesh: edges "
                   "per curve for the default solve (default: PARAMETER resolution if the file "
                   "has one)")
    g.add_argument("--accuracy", type=accuracy_arg, metavar="A", help="refine until every "
                   "reported quantity's estimated error is at most A relative (overrides "
                   "PARAMETER resolution; the default without one is "
                   f"{DEFAULT_ACCURACY:g})")
    r.add_argument("--refine", type=refine_arg, metavar="K", help="SOAPFILM files only: solve "
                   "the file's mesh, then K times refined 1->4 (each level from the one below; "
                   "0: Newton on the file's mesh alone). Default 2 for a datafile (three "
                   "levels, with error estimates), 0 for a Surface Evolver dump")
    add_element(r, "the file's ELEMENT line; with an accuracy target the cheapest element for "
                "it (measured on short pilots); otherwise straight edges")
    add_limits(r)
    add_sensitivity_arg(r)
    add_outputs(r)
    add_verbosity(r)
    return r


def refine_arg(text):
    """``--refine``: a whole number 0..6 (a usage error otherwise; 6 refinements of a 24-facet
    cube are 98,304 facets)."""
    try:
        k = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of refinements, got "
                                         f"{text!r}") from None
    if not 0 <= k <= 6:
        raise argparse.ArgumentTypeError(f"expected 0 to 6 refinements, got {k}")
    return k


def file_args(args, path: str) -> argparse.Namespace:
    """``args`` for one file: ``file`` set, ``{name}`` in the output paths replaced by the
    file's name without its suffix."""
    name = os.path.splitext(os.path.basename(path))[0]
    one = argparse.Namespace(**vars(args))
    one.file = path
    for opt in PER_FILE_OUTPUTS:
        value = getattr(args, opt, None)
        if value:
            setattr(one, opt, value.replace("{name}", name))
    return one


def check_file_outputs(args) -> None:
    """Before any solve: with several files every output path must hold ``{name}`` and the
    files' names must differ; then each file's paths are checked (:func:`check_outputs`)."""
    if len(args.files) > 1:
        for opt in PER_FILE_OUTPUTS:
            value = getattr(args, opt, None)
            if value and "{name}" not in value:
                raise OutputError(f"--{opt} {value}: with {len(args.files)} files the path "
                                  "must hold {name} (the file's name without its suffix), "
                                  f"e.g. --{opt} out/{{name}}{os.path.splitext(value)[1]}")
        if any(getattr(args, opt, None) for opt in PER_FILE_OUTPUTS):
            names = [os.path.splitext(os.path.basename(p))[0] for p in args.files]
            twice = sorted({n for n in names if names.count(n) > 1})
            if twice:
                raise OutputError(f"several files are named {', '.join(twice)}: their outputs "
                                  "would overwrite each other")
    for path in args.files:
        one = file_args(args, path)
        check_outputs(one)
        if getattr(one, "vtk", None):
            check_vtk_writer(one.vtk)


def check_vtk_writer(path: str) -> None:
    """The ``--vtk`` writer's suffix and optional package, before any solve
    (:func:`lisfem.io.export.check_writer`): an :class:`OutputError` (exit 2, like every other
    output-option error) naming the missing package and the extra that installs it."""
    from lisfem.io.export import check_writer
    try:
        check_writer(path)
    except (ImportError, ValueError) as exc:
        raise OutputError(f"--vtk {path}: {exc}") from None


def run_one(args, out) -> int:
    """Run one file (``args.file``, outputs already resolved by :func:`file_args`); print its
    summary; returns its exit code (0 ok, 1 an output could not be written, 3 not converged:
    the default solve failed, its accuracy target was missed
    (:func:`lisfem.cli.output.target_missed`), or a command script's final state is not an
    equilibrium, :meth:`lisfem.evolver.engine.Engine.judge_final_state`).
    Input errors are raised (the caller reports them)."""
    from lisfem.io import export
    from lisfem.cli.output import summary_lines, write_outputs
    from lisfem.evolver.soapfilm import SurfaceFile
    from lisfem.evolver.solve_file import load, run_file
    model = load(args.file, args.sets, surface=True)
    if isinstance(model, SurfaceFile):          # a SOAPFILM file or a dump: the surface solver
        from lisfem.cli.surface_run import run_surface
        return run_surface(args, model, out)
    progress = Progress(out, isatty(out) and not args.quiet)
    handler = attach_progress(progress)
    t0 = time.perf_counter()
    # the accuracy record of the flags; its target None leaves the file's default solve to
    # choose (PARAMETER resolution, else the default accuracy: solve_file.solve_mode)
    acc = accuracy_options(args)
    try:
        model, engine = run_file(args.file, args.sets, args.commands, args.resolution, out=out,
                                 progress=progress, accuracy=acc.accuracy,
                                 element=args.element, refine=args.refine, model=model,
                                 max_edges=acc.max_edges, max_seconds=acc.max_seconds)
    finally:
        detach_progress(handler)
        progress.done()
    log_solution(engine, time.perf_counter() - t0)
    info = dict(source=os.path.abspath(args.file), input_sha256=export.file_sha256(args.file),
                parameters=model.parameters, commands=args.commands)
    sens = run_sensitivities(args, engine, args.sets)
    if sens is not None:
        info["extra"] = {"sensitivities": sens.asdict(), "sensitivity_methods": dict(sens.methods)}
    lis, failed = write_outputs(args, engine, info, out)
    if not args.quiet:
        for line in summary_lines(engine, lis, args.file):
            print(line, file=out)
        for line in sensitivity_lines(sens) if sens is not None else ():
            print(line, file=out)
    sol = engine.solution
    if getattr(engine, "by_commands", False):
        # a command script: its final state is reported, so it must be an equilibrium
        why = engine.verdict
        if why:
            print(f"lisfem: {args.file}: not converged: the commands ended on a state that is "
                  f"not an equilibrium: {why}", file=sys.stderr)
            return 3
    elif sol is not None and not sol.success:
        if args.quiet:       # the warning was silenced with the summary: say why in one line
            print(f"lisfem: {args.file}: the solve failed: {sol.message}", file=sys.stderr)
        return 3
    else:
        from lisfem.cli.output import target_missed
        est = engine.estimate if getattr(engine, "estimate", None) is not None else None
        missed = target_missed(est) if est is not None and est.success else None
        if missed:      # the values are the best estimates with honest bars, but not the asked
            print(f"lisfem: {args.file}: {missed}", file=sys.stderr)
            return 3
    from lisfem.cli.sensitivity import sensitivity_names
    # derivatives asked for and not given (said on stderr): a failure, exit 1, as on surfaces
    refused = sens is None and bool(sensitivity_names(getattr(args, "sensitivity", None)))
    return 1 if failed or refused else 0


def file_failed(path: str, exc: Exception, verbose: bool) -> int:
    """Report the error of one of several files on standard error (naming the file); returns
    its exit code (1 input error, 3 a solve that did not converge, 4 internal error)."""
    if is_solve_error(exc):
        print(f"lisfem: {path}: {solve_error_message(exc)}", file=sys.stderr)
        return 3
    if is_input_error(exc) or isinstance(exc, MemoryError):
        text = str(exc) if not isinstance(exc, MemoryError) else "out of memory"
        print(f"lisfem: {text if path in text else f'{path}: {text}'}", file=sys.stderr)
        return 1
    print(report_bug(exc, verbose).replace("lisfem: ", f"lisfem: {path}: ", 1),
          file=sys.stderr)
    return 4


#: what each exit code of a file means, for the closing line of a run of several files
OUTCOMES = {0: "ok", 1: "input or output error", 3: "not converged", 4: "internal error"}


def command(args, out) -> int:
    args.sets = parse_sets(args.set)
    check_file_outputs(args)
    enable_compilation_cache()
    codes = []
    for k, path in enumerate(args.files):
        if k and not args.quiet:
            print(file=out)
        try:
            code = run_one(file_args(args, path), out)
        except Exception as exc:   # one of several files: reported, then the next one runs
            if len(args.files) == 1:
                raise
            code = file_failed(path, exc, args.verbose)
        codes.append(code)
    if len(args.files) > 1 and not args.quiet:
        counts = {c: codes.count(c) for c in sorted(set(codes))}
        print(f"\n{len(codes)} files: " + ", ".join(
            f"{n} {OUTCOMES.get(c, f'exit code {c}')}" for c, n in counts.items()), file=out)
    return max(codes)
