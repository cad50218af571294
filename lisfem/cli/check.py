"""``lisfem check FILE...``: report reader errors as ``file:line:col: message`` without solving
and without importing JAX; for a file that reads, what it holds and its energy and volumes at
load (a SOAPFILM file or dump: :func:`check_surface`)."""

from __future__ import annotations

import logging

import numpy as np

from lisfem.model import integrals, surface_integrals
from lisfem.cli.common import add_verbosity, parse_sets
from lisfem.evolver.errors import FeError
from lisfem.evolver.soapfilm import SurfaceFile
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
        model = load(path, sets, surface=True)
    except FeError as exc:
        print(str(exc), file=out)
        return 1
    if isinstance(model, SurfaceFile):
        return check_surface(path, model, out)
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


def check_surface(path: str, model, out) -> int:
    """What a SOAPFILM file (or dump) holds, and its energy by term and its body volumes at
    load (:mod:`lisfem.model.surface_integrals`); a dump's own total energy and volumes beside
    them. Returns 0, or 1 when the energy or a volume cannot be evaluated (said on ``out``)."""
    s = model.surface
    print(f"{path}: ok: surface model (SOAPFILM{', a dump' if model.dump else ''}), "
          f"{s.n_vertices} vertices, {s.n_edges} edges, {s.n_facets} facets, "
          f"{len(s.bodies)} bodies, {len(s.constraints)} constraints, "
          f"{len(model.commands)} user commands", file=out)
    try:
        terms = surface_integrals.energy_terms(s)
        vols = surface_integrals.body_volumes(s)
    except ValueError as exc:            # an integrand not finite at the vertices read
        print(f"{path}: the energy at load cannot be evaluated: {exc}", file=out)
        return 1
    total = sum(terms.values())
    if not np.isfinite(total) or not np.all(np.isfinite(vols)):
        print(f"{path}: the energy or a volume at load is not finite", file=out)
        return 1
    parts = ", ".join(f"{k} {v:.15g}" for k, v in terms.items())
    print(f"  energy at load {total:.15g} ({parts})", file=out)
    if "total_energy" in model.dump:
        ref = model.dump["total_energy"]
        rel = abs(total - ref) / abs(ref) if ref else abs(total)
        print(f"  the dump's total energy {ref:.15g} (relative difference {rel:.1e})", file=out)
    actual = model.dump.get("actual_volumes", [])
    start = s.metadata.get("body_start_pressure", {})
    for i, (b, v) in enumerate(zip(s.bodies, vols)):
        what = ("free volume" if b.target is None and b.pressure is None else
                f"target {b.target:.15g}" if b.pressure is None
                else f"prescribed pressure {b.pressure:.15g}")
        extra = f", the dump's {actual[i]:.15g}" if i < len(actual) else ""
        lm = f", lagrange_multiplier {start[b.name]:.15g}" if b.name in start else ""
        print(f"  body {b.name}: {len(b.facets)} facets, volume at load {v:.15g}{extra}, "
              f"{what}{lm}", file=out)
    for k, c in enumerate(s.constraints):
        nv = sum(k in cs for cs in s.vertex_constraints)
        ne = sum(k in cs for cs in s.edge_constraints)
        kind = {0: "level set", 1: "NONNEGATIVE wall", -1: "NONPOSITIVE wall"}[c.side]
        kind += ", CONVEX (gap energy)" if c.convex else ""
        fields = "".join(f", {w} integrand" for w in ("energy", "content") if getattr(c, w))
        print(f"  constraint {c.name}: {kind}{fields}, on {nv} vertices and {ne} edges",
              file=out)
    from lisfem.model.surface_quantities import quantities
    qstart = s.metadata.get("quantity_start_pressure", {})
    for q in quantities(s):
        try:
            val = f"{q.value(s):.15g}"
        except ValueError as exc:
            print(f"{path}: the quantity at load cannot be evaluated: {exc}", file=out)
            return 1
        kind = (f"FIXED = {q.target:.15g}" if q.kind == "fixed" else q.kind.upper())
        where = "; ".join(f"{m.method} " + ("GLOBAL" if (m.facets if m.element == "facet"
                                                        else m.edges) is None else
                                            "on " + ", ".join(
                                                (m.facets or m.edges).keys()))
                          for m in q.methods)
        lm = (f", lagrange_multiplier {qstart[q.name]:.15g}" if q.name in qstart else "")
        print(f"  quantity {q.name}: {kind}, value at load {val} ({where}){lm}", file=out)
    for note in model.notes:
        if "READ command not parsed" in note:    # a command the user may mean to run
            print(f"  {note}", file=out)
        log.info("%s:%s", path, note)
    return 0


def command(args, out) -> int:
    """Every file checked, each reported; exit code 0 when every file reads, 1 otherwise."""
    sets = parse_sets(args.set)
    return max(check_one(path, sets, out) for path in args.files)
