"""``lisfem lis``: solve the LIS droplet built in Python (:func:`lisfem.lis.lis_droplet`), angles
in degrees on the command line. The options, their defaults, their checks and the builder are
the problem kind's that serves ``lis`` (:func:`lisfem.model.kinds.for_command`: its
``command_defaults``, ``check_arguments`` and ``builder``), so this module names none of them. ``--resolution``/``--accuracy`` as ``lisfem run``: a pinned mesh
reports its finest level with the errors estimated from its coarse-to-fine levels; otherwise
(``--accuracy A``, default ``1e-6``) the resolution keeps doubling until every reported
quantity's estimated error is at most ``A`` relative. Every value is printed with its error."""

from __future__ import annotations

import logging
import math
import time
import sys

from lisfem.io import export
from lisfem.model import kinds
from lisfem.model.units import RADIAN, angle_unit
from lisfem.runtime.compilation_cache import enable_compilation_cache
from lisfem.cli.common import (Progress, accuracy_arg, add_element, add_limits, add_outputs,
                               add_verbosity, attach_progress, detach_progress,
                               isatty, log_solution, resolution_arg)
from lisfem.cli.output import check_outputs, summary_lines, target_missed, write_outputs
from lisfem.evolver.engine import Engine
from lisfem.evolver.solve_file import DEFAULT_ACCURACY

log = logging.getLogger("lisfem.cli")

#: edges per interface of the built droplet when the resolution is not pinned (the accuracy
#: target's first pass refines it to at least 64, as ``lisfem run`` does a datafile's polygon)
START_RESOLUTION = 16

#: the subcommand (the problem kind that lists it in ``commands`` serves it)
COMMAND = "lis"


def _is_angle(name: str) -> bool:
    """An angle-named builder keyword (:mod:`lisfem.model.units`): degrees on the command line,
    radians for the builder."""
    return angle_unit(name) == RADIAN


def add_parser(sub):
    lp = sub.add_parser(COMMAND, help="solve the LIS droplet built in Python (angles in degrees)")
    lp.add_argument("--model", choices=("string", "axisymmetric"), default="string")
    # the kind's builder options (the registry loads the kind: a few tens of ms, no JAX)
    for k, v in kinds.for_command(COMMAND).command_defaults.items():
        lp.add_argument("--" + k.replace("_", "-"), type=float, default=v, dest=k,
                        metavar="DEG" if _is_angle(k) else "V",
                        help=f"default {v:g}")
    g = lp.add_mutually_exclusive_group()
    g.add_argument("--resolution", type=resolution_arg, metavar="N", help="pin the mesh: "
                   "edges per interface, the errors estimated from its coarse-to-fine levels")
    g.add_argument("--accuracy", type=accuracy_arg, metavar="A", help="refine until every "
                   "reported quantity's estimated error is at most A relative (the default: "
                   f"{DEFAULT_ACCURACY:g})")
    add_limits(lp)
    add_element(lp)
    add_outputs(lp)
    add_verbosity(lp)
    return lp


def command(args, out) -> int:
    """Exit code 0 converged, 1 an output failed, 3 not converged or the accuracy target
    missed (:func:`lisfem.cli.output.target_missed`)."""
    kind = kinds.for_command(COMMAND)          # the LIS layer, through the registry
    values = {k: getattr(args, k) for k in kind.command_defaults}
    # the values in the user's units (angles in degrees) before the builder checks them
    if kind.check_arguments is not None:
        kind.check_arguments(values)
    check_outputs(args)
    enable_compilation_cache()
    t0 = time.perf_counter()
    accuracy = None if args.resolution else (args.accuracy or DEFAULT_ACCURACY)
    built = args.resolution or START_RESOLUTION
    scene = kind.builder(args.model, **{k: math.radians(v) if _is_angle(k) else v
                                        for k, v in values.items()}, resolution=built)
    log.info("built the %s LIS droplet in %.2f s: %d edges per interface, %d vertices",
             args.model, time.perf_counter() - t0, built, scene.n_vertices)
    progress = Progress(out, isatty(out) and not args.quiet)
    handler = attach_progress(progress)
    t0 = time.perf_counter()
    try:
        engine = Engine(scene, progress=progress)
        limits = dict(max_edges=args.max_edges, max_seconds=args.max_seconds)
        engine.solve_with_error(accuracy=accuracy, element=args.element,
                                **({k: v for k, v in limits.items() if v is not None}
                                   if accuracy is not None else {}))
    finally:
        detach_progress(handler)
        progress.done()
    log_solution(engine, time.perf_counter() - t0)
    inputs = dict(model=args.model, **values, resolution=args.resolution, accuracy=accuracy,
                  **({"element": args.element} if args.element else {}))
    info = dict(source="lisfem lis", input_sha256=export.sha256_of(inputs), parameters=inputs,
                commands=None)
    lis, failed = write_outputs(args, engine, info, out)
    if not args.quiet:
        for line in summary_lines(engine, lis, "lis"):
            print(line, file=out)
    if not engine.solution.success:
        return 3
    est = engine.estimate
    missed = target_missed(est) if est is not None and est.success else None
    if missed:      # the best estimates with honest bars are reported, but not the asked accuracy
        print(f"lisfem: lis: {missed}", file=sys.stderr)
        return 3
    return 1 if failed else 0
