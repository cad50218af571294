"""``lisfem lis``: solve the LIS droplet built in Python (:func:`lisfem.lis.lis_droplet`), angles
in degrees on the command line. ``--resolution``/``--accuracy`` as ``lisfem run``: a pinned mesh
reports its finest level with the errors estimated from its coarse-to-fine levels; otherwise
(``--accuracy A``, default ``1e-6``) the resolution keeps doubling until every reported
quantity's estimated error is at most ``A`` relative. Every value is printed with its error."""

from __future__ import annotations

import logging
import math
import time

from lisfem.io import export
from lisfem.model import kinds, validation
from lisfem.cli.common import (Progress, accuracy_arg, add_element, add_limits, add_outputs,
                               add_verbosity, attach_progress, detach_progress,
                               enable_compilation_cache, isatty, log_solution, resolution_arg)
from lisfem.cli.output import check_outputs, summary_lines, write_outputs
from lisfem.evolver.engine import Engine
from lisfem.evolver.solve_file import DEFAULT_ACCURACY

log = logging.getLogger("lisfem.cli")

#: edges per interface of the built droplet when the resolution is not pinned (the accuracy
#: target's first pass refines it to at least 64, as ``lisfem run`` does a datafile's polygon)
START_RESOLUTION = 16

#: the paper's symmetric case (degrees; volumes as :func:`lisfem.lis.lis_droplet` takes them)
LIS_DEFAULTS = dict(theta_o=40.0, theta_w=160.0, theta_g=160.0, theta_ow_cb=15.0,
                    theta_og_cb=15.0, droplet_volume=1.0, oil_volume=0.002)


def add_parser(sub):
    lp = sub.add_parser("lis", help="solve the LIS droplet built in Python (angles in degrees)")
    lp.add_argument("--model", choices=("string", "axisymmetric"), default="string")
    for k, v in LIS_DEFAULTS.items():
        lp.add_argument("--" + k.replace("_", "-"), type=float, default=v, dest=k,
                        metavar="DEG" if k.startswith("theta") else "V",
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
    """Exit code 0 converged, 1 an output failed, 3 not converged."""
    params = dict(theta_o=args.theta_o, theta_w=args.theta_w, theta_g=args.theta_g,
                  theta_ow_cb=args.theta_ow_cb, theta_og_cb=args.theta_og_cb)
    # the angles in the user's unit (degrees) before the builder checks them in radians
    validation.neumann(args.theta_o, args.theta_w, args.theta_g, degrees=True)
    for k in ("theta_ow_cb", "theta_og_cb"):
        validation.open_angle(k, params[k], degrees=True)
    check_outputs(args)
    enable_compilation_cache()
    t0 = time.perf_counter()
    lis_droplet = kinds.get("lis_droplet").builder     # the LIS layer, through the registry
    accuracy = None if args.resolution else (args.accuracy or DEFAULT_ACCURACY)
    built = args.resolution or START_RESOLUTION
    scene = lis_droplet(args.model, **{k: math.radians(v) for k, v in params.items()},
                        droplet_volume=args.droplet_volume, oil_volume=args.oil_volume,
                        resolution=built)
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
    inputs = dict(model=args.model, **params, droplet_volume=args.droplet_volume,
                  oil_volume=args.oil_volume, resolution=args.resolution, accuracy=accuracy,
                  **({"element": args.element} if args.element else {}))
    info = dict(source="lisfem lis", input_sha256=export.sha256_of(inputs), parameters=inputs,
                commands=None)
    lis, failed = write_outputs(args, engine, info, out)
    if not args.quiet:
        for line in summary_lines(engine, lis, "lis"):
            print(line, file=out)
    if not engine.solution.success:
        return 3
    return 1 if failed else 0
