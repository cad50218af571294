"""``lisfem sweep FILE --set NAME=START:STOP:COUNT``: a continuation sweep over one PARAMETER
(:func:`lisfem.sweep`), a CSV row per value."""

from __future__ import annotations

import math
import os
import sys

from lisfem.cli.common import (accuracy_arg, add_limits, add_verbosity, enable_compilation_cache,
                               parse_sets, resolution_arg)
from lisfem import export
from lisfem.cli.output import check_output
from lisfem.fe.solve_file import load, prepare_scene
from lisfem.lis.report import SWEEP_DEGREE_COLUMNS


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
    s.add_argument("--force", action="store_true", help="start --csv anew when it was made "
                   "with other settings (instead of refusing to resume it)")
    add_verbosity(s)
    return s


def sweep_values(start, stop, count):
    """``count`` evenly spaced values from ``start`` to ``stop`` (both included)."""
    if count == 1:
        return [start]
    return [start + (stop - start) * i / (count - 1) for i in range(count)]


def csv_cell(v):
    """A summary cell: empty for None, 15 digits for a float."""
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.15g}"
    return str(v)


def command(args, out) -> int:
    """Continuation sweep (:func:`lisfem.sweep`): rows are appended to ``--csv`` as they
    finish, and a rerun skips the values already there."""
    from lisfem.sweeps import sweep
    values, ranges = parse_sets(args.set, allow_range=True)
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

    if args.csv:
        check_output("--csv", args.csv)
    params = load(args.file, values).parameters
    settings = dict(input=os.path.abspath(args.file), input_sha256=export.file_sha256(args.file),
                    parameters={k: v for k, v in params.items() if k != name},
                    resolution=args.resolution, model=load(args.file, values).scene.model)
    res = sweep(build, name, sweep_values(start, stop, count), csv=args.csv, resume=True,
                force=args.force, settings=settings, accuracy=args.accuracy,
                max_edges=args.max_edges, max_seconds=args.max_seconds)
    if not args.quiet:   # a summary in degrees; the CSV has every column (radians)
        deg = SWEEP_DEGREE_COLUMNS
        cols = [name, "success", *deg, "energy", "target_met", "edges", "nit", "seconds"]
        cols = [c for c in cols if any(deg.get(c, c) in r for r in res.rows)]
        print(",".join(cols), file=out)
        for r in res.rows:
            cells = []
            for c in cols:
                v = r.get(deg.get(c, c))
                cells.append(csv_cell(math.degrees(v) if c in deg and isinstance(v, float)
                                      else v))
            print(",".join(cells), file=out)
    return 0 if all(res.success) else 3
