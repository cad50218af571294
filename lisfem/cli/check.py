"""``lisfem check FILE...``: report reader errors as ``file:line:col: message`` without solving
and without importing JAX."""

from __future__ import annotations

import logging

from lisfem import integrals
from lisfem.cli.common import add_verbosity, parse_sets
from lisfem.fe import FeError
from lisfem.fe.solve_file import load

log = logging.getLogger("lisfem.cli")


def add_parser(sub):
    c = sub.add_parser("check", help="report reader errors without solving")
    c.add_argument("files", nargs="+", metavar="FILE")
    c.add_argument("--set", action="append", metavar="NAME=VALUE")
    add_verbosity(c)
    return c


def command(args, out) -> int:
    """Exit code 0 when every file reads, 1 otherwise."""
    sets = parse_sets(args.set)
    status = 0
    for path in args.files:
        try:
            model = load(path, sets)
        except FeError as exc:
            print(str(exc), file=out)
            status = 1
            continue
        sc = model.scene
        vols = integrals.body_volumes(sc)
        print(f"{path}: ok: {sc.model} model, {sc.n_vertices} vertices, {sc.n_edges} edges, "
              f"{len(sc.bodies)} bodies, {len(model.commands)} user commands", file=out)
        print(f"  energy at load {integrals.energy(sc):.15g}", file=out)
        for b in sc.bodies:
            what = (f"target {b.target:.15g}" if b.pressure is None
                    else f"prescribed pressure {b.pressure:.15g}")
            print(f"  body {b.name}: volume at load {vols[b.name]:.15g}, {what}", file=out)
        for note in model.notes:
            log.info("%s:%s", path, note)
    return status
