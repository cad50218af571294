"""``lisfem run FILE``: load a datafile, run its READ section, then ``--commands`` or the default
solve (:func:`lisfem.fe.solve_file.run_file`: ``--resolution N`` or the file's ``PARAMETER
resolution`` pins the mesh; otherwise, or with ``--accuracy A``, the resolution keeps doubling
until the estimated errors meet the target); write the outputs and print the summary (what
accuracy cost, then every value with its error estimate)."""

from __future__ import annotations

import os
import sys
import time

from lisfem import export
from lisfem.cli.common import (Progress, accuracy_arg, add_limits, add_outputs, add_verbosity,
                               attach_progress, detach_progress, enable_compilation_cache,
                               isatty, log_solution, parse_sets, resolution_arg)
from lisfem.cli.output import check_outputs, summary_lines, write_outputs
from lisfem.fe.solve_file import DEFAULT_ACCURACY, run_file


def add_parser(sub):
    r = sub.add_parser("run", help="load a .fe datafile and solve it (or run --commands)")
    r.add_argument("file", metavar="FILE")
    r.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a PARAMETER (repeatable)")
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
    add_limits(r)
    add_outputs(r)
    add_verbosity(r)
    return r


def command(args, out) -> int:
    sets = parse_sets(args.set)
    check_outputs(args)
    progress = Progress(out, isatty(out) and not args.quiet)
    enable_compilation_cache()
    handler = attach_progress(progress)
    t0 = time.perf_counter()
    try:
        model, engine = run_file(args.file, sets, args.commands, args.resolution, out=out,
                                 progress=progress, accuracy=args.accuracy,
                                 max_edges=args.max_edges, max_seconds=args.max_seconds)
    finally:
        detach_progress(handler)
        progress.done()
    log_solution(engine, time.perf_counter() - t0)
    info = dict(source=os.path.abspath(args.file), input_sha256=export.file_sha256(args.file),
                parameters=model.parameters, commands=args.commands)
    lis, failed = write_outputs(args, engine, info, out)
    if not args.quiet:
        for line in summary_lines(engine, lis, args.file):
            print(line, file=out)
    sol = engine.solution
    if sol is not None and not args.commands and not sol.success:
        if args.quiet:       # the warning was silenced with the summary: say why in one line
            print(f"lisfem: {args.file}: the solve failed: {sol.message}", file=sys.stderr)
        return 3
    return 1 if failed else 0
