"""``lisfem check FILE...``: report reader errors as ``file:line:col: message`` without solving
and without importing JAX."""

from __future__ import annotations

import logging

from lisfem.model import integrals
from lisfem.cli.common import add_verbosity, parse_sets
from lisfem.evolver.errors import FeError
from lisfem.evolver.solve_file import load

log = logging.getLogger("lisfem.cli")


def add_parser(sub):
    c = sub.add_parser("check", help="report reader errors without solving")
    c.add_argument("files", nargs="+", metavar="FILE")
    c.add_argument("--set", action="append", metavar="NAME=VALUE")
    add_verbosity(c)
    return c


def check_one(path: str, sets: dict, out) -> int:
    """Read one file and print what it holds (or its reader error); returns its exit code: 0
    when it reads, 1 otherwise."""
    try:
        model = load(path, sets)
    except FeError as exc:
        print(str(exc), file=out)
        return 1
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
    return 0


def command(args, out) -> int:
    """Every file checked, each reported; exit code 0 when every file reads, 1 otherwise."""
    sets = parse_sets(args.set)
    return max(check_one(path, sets, out) for path in args.files)
