"""lisfem and Surface Evolver side by side on a 3D drop on a plane (mound.fe at 90 degrees).

The scene: Surface Evolver's example ``mound.fe`` (volume 1, contact angle 90 degrees, no
gravity), whose exact answer is the hemisphere of volume 1 (:func:`lisfem.exact.reference.
cap_3d_exact`: energy = its cap area, independent of both programs). Errors are relative to it.

* Surface Evolver (2.70, the Debian package) runs ``mound.fe`` itself by two recipes
  (:data:`RECIPES`), each ``re`` (the contact edges refined) and six levels with ``r`` between:
  ``loop`` is ``g 5; hessian; hessian`` at every level (its ``gogo``'s loop with two Newton
  steps per level, this benchmark's recipe since session 11); ``fast`` is ``g 5; hessian`` at
  every level but the last and ``g 1; hessian`` at the last, the fastest command sequence found
  that reaches the same 3.55e-5 at 24,580 facets (session 14; ``hessian`` needs one ``g`` after
  each ``r`` to set the pressure). Every command is followed by a ``printf`` of ``clock``
  (Surface Evolver's CPU seconds since its process started), so the table has both the
  cumulative CPU seconds from the start (start-up and the reading of the file, the ``clock``
  before the first command, included: about 0.01 s) and each level's own (the clock
  difference across that level's commands, its ``r`` included). Each recipe is run
  ``--se-repeats`` times; the table shows the fastest run and the spread.
* lisfem: ``lisfem.solve_with_error(sessile_drop("surface", volume=1, theta_young=pi/2),
  accuracy=A, max_edges=...)`` for each target ``A``, warm (the call at the finest target once
  before, so the kernels of every level are compiled; a second process loads them from the
  on-disk cache at about this cost), ``--repeats`` times; CPU seconds of this process
  (``time.process_time``) for the whole call, its start (building the coarse mesh), every
  level, the level-to-level refinement and the extrapolation included.
  Its columns: the finest level's facets, the Newton iterations summed over the levels, the
  estimate's error bar and its true error, CPU seconds (fastest and all runs) and wall seconds.
* The cost's growth: lisfem's per-level facets, Newton iterations and CPU seconds of the last
  target's run, and the log-log slope of seconds against facets over its last three levels (each
  level is a sparse Newton solve; the slope says how its cost grows).

Both programs' CPU seconds are taken in the same run, one after the other; the machine's load
(printed: the 1-minute load average) inflates both, so only the same run's numbers are
compared. The errors do not depend on it. Usage: ``python benchmarks/bench_se_surface.py
[--targets 1e-4 1e-5 1e-6 1e-7 1e-8] [--levels 6] [--se-repeats 3] [--repeats 3]
[--max-edges 40000]``; ``--phases``: lisfem's call alone, its CPU seconds per phase
(:func:`phase_table`).
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

MOUND = "/usr/share/doc/evolver/examples/mound.fe"

#: Surface Evolver's command sequences: the first level's commands (after ``re``), every
#: further level's (after ``r``) and the last level's (after ``r``)
RECIPES = {
    "loop": ("g 5; hessian; hessian", "g 5; hessian; hessian", "g 5; hessian; hessian"),
    "fast": ("g 5; hessian", "g 5; hessian", "g 1; hessian"),
}


def se_commands(levels: int, recipe: str = "loop") -> str:
    """The command file of ``recipe`` (:data:`RECIPES`) over ``levels`` levels: every command
    followed by ``C <level> <command> <facets> <energy> <clock>``, every level's end by
    ``L <facets> <energy> <clock>``, and the clock before the first command as ``C 0 start``."""
    first, per, last = RECIPES[recipe]

    def cmd(level, c):
        tag = c.replace(" ", "_")
        return (f'{c}; printf "C {level} {tag} %d %.17g %.6f\\n", facet_count, total_energy, '
                'clock;')

    lines = ['printf "C 0 start %d %.17g %.6f\\n", facet_count, total_energy, clock;']
    for lv in range(1, levels + 1):
        seq = ["re"] if lv == 1 else ["r"]
        seq += (first if lv == 1 else last if lv == levels else per).split("; ")
        lines += [cmd(lv, c) for c in seq]
        lines.append('printf "L %d %.17g %.6f\\n", facet_count, total_energy, clock;')
    return "\n".join(lines) + "\nq\n"


def parse_se(out: str):
    """``(levels, commands)`` from Surface Evolver's output of :func:`se_commands`: levels
    ``[(facets, energy, cumulative clock, the level's own clock)]`` and commands
    ``[(level, command, facets, energy, clock)]``."""
    commands, levels = [], []
    for line in out.splitlines():
        parts = line.split()
        if line.startswith("C ") and len(parts) == 6:
            commands.append((int(parts[1]), parts[2].replace("_", " "), int(parts[3]),
                             float(parts[4]), float(parts[5])))
        elif line.startswith("L ") and len(parts) == 4:
            levels.append((int(parts[1]), float(parts[2]), float(parts[3])))
    rows, prev = [], commands[0][4] if commands else 0.0
    for f, e, c in levels:
        rows.append((f, e, c, c - prev))
        prev = c
    return rows, commands


def run_se(levels: int, path: str = MOUND, recipe: str = "loop"):
    """Surface Evolver's levels by ``recipe``: :func:`parse_se`'s ``(levels, commands)``.

    Raises
    ------
    RuntimeError
        Surface Evolver printed fewer levels than asked (its output's tail in the message).
    """
    out = subprocess.run(["evolver", "-p1", path], input=se_commands(levels, recipe),
                         capture_output=True, text=True, timeout=1800).stdout
    rows, commands = parse_se(out)
    if len(rows) != levels:
        raise RuntimeError(f"Surface Evolver ({recipe}) printed {len(rows)} of {levels} "
                           f"levels; its output ends: {out[-400:]!r}")
    return rows, commands


def load_average() -> float:
    """The 1-minute load average (nan where the system does not tell)."""
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


def lisfem_rows(targets, max_edges: int, repeats: int = 1):
    """lisfem's solve_with_error at each target (warm), ``repeats`` calls each: dicts of the
    table's columns (``cpu`` the fastest call's CPU seconds, ``cpus`` every call's), and the
    per-level (facets, seconds, Newton iterations) of the last call.

    Raises
    ------
    RuntimeError
        Two calls of one target gave different energies (the calls must be the same solve).
    """
    import types

    import lisfem
    from lisfem.accuracy import surface_levels
    from lisfem.exact.reference import cap_3d_exact
    from lisfem.solver import surface_driver

    # the levels' "seconds" in CPU seconds of this process (the drivers time them by
    # perf_counter: wall seconds, which a shared machine's load inflates many times over)
    cpu_clock = types.SimpleNamespace(perf_counter=time.process_time)
    surface_driver.time = surface_levels.time = cpu_clock
    exact = cap_3d_exact(1.0, math.pi / 2).energy
    scene = lisfem.sessile_drop("surface", volume=1.0, theta_young=math.pi / 2)
    rows, levels = [], []
    # compile once: the finest target's levels include every shape of the others'
    lisfem.solve_with_error(scene, accuracy=min(targets), max_edges=max_edges)
    for target in targets:
        cpus, walls, energies = [], [], set()
        for _ in range(max(1, repeats)):
            c0, w0 = time.process_time(), time.perf_counter()
            est = lisfem.solve_with_error(scene, accuracy=target, max_edges=max_edges)
            cpus.append(time.process_time() - c0)
            walls.append(time.perf_counter() - w0)
            energies.add(est.best("energy"))
        if len(energies) != 1:
            raise RuntimeError(f"target {target:g}: the repeated calls gave different energies "
                               f"{sorted(energies)}")
        sol = est.solution
        rows.append(dict(target=target, met=bool(est.target_met),
                         facets=sol.levels[-1]["facets"] if sol.levels else None,
                         nit=sum(lv["nit"] for lv in sol.levels),
                         energy=est.best("energy"), bar=est.error("energy") / exact,
                         err=abs(est.best("energy") / exact - 1.0), cpu=min(cpus), cpus=cpus,
                         wall=min(walls)))
        levels = [(lv["facets"], lv["seconds"], lv["nit"]) for lv in sol.levels]
    return rows, levels


def se_tables(levels: int, repeats: int, exact: float):
    """Print each recipe's levels (the fastest of ``repeats`` runs, by its last level's
    cumulative clock) and the per-command clocks of that run; return ``{recipe: (finest
    facets, finest relative error, [cumulative CPU s of every run])}``."""
    summary = {}
    for name in RECIPES:
        runs = [run_se(levels, recipe=name) for _ in range(max(1, repeats))]
        best_rows, best_cmds = min(runs, key=lambda r: r[0][-1][2])
        totals = [r[0][-1][2] for r in runs]
        first, per, last = RECIPES[name]
        print(f"\nSurface Evolver, recipe {name!r} (re; {first} | r; {per} | last level: r; "
              f"{last}): fastest of {len(runs)} runs (last level's cumulative CPU s: "
              + ", ".join(f"{t:.3f}" for t in totals) + ")")
        print("| facets | energy | rel. error | CPU s, cumulative from start | CPU s, this level |")
        print("|---:|---:|---:|---:|---:|")
        for f, e, c, own in best_rows:
            print(f"| {f:,} | {e:.12f} | {e / exact - 1:.2e} | {c:.3f} | {own:.3f} |")
        print(f"start-up (clock before the first command): {best_cmds[0][4]:.3f} s; "
              "the finest level's commands: " + ", ".join(
                  f"{cmd} {clk - prev:.3f} s" for (lv, cmd, _, _, clk), (_, _, _, _, prev)
                  in zip(best_cmds[1:], best_cmds[:-1]) if lv == levels))
        summary[name] = (best_rows[-1][0], best_rows[-1][1] / exact - 1.0, totals)
    return summary


def slope(points):
    """The log-log slope of seconds against facets over the last three levels."""
    pts = [(f, s) for f, s, *_ in points if s > 0][-3:]
    if len(pts) < 2:
        return float("nan")
    (f0, s0), (f1, s1) = pts[0], pts[-1]
    return math.log(s1 / s0) / math.log(f1 / f0)


#: the phases of lisfem's call that ``--phases`` times: (label, module, owner class or None,
#: function name); inclusive CPU seconds, so nested phases overlap (the gauge pins are inside
#: the Newton iterations at a level's start and inside the end-of-level checks at its end)
PHASES = (
    ("Newton iterations (tangential._run)", "lisfem.solver.tangential", None, "_run"),
    ("inertia factorisations (bordered_factor)", "lisfem.solver.inertia", None,
     "bordered_factor"),
    ("linearisations (SurfaceProblem.linearize)", "lisfem.assembly.surface_problem",
     "SurfaceProblem", "linearize"),
    ("projections (project_with_energy)", "lisfem.solver.tangential", None,
     "project_with_energy"),
    ("step solves (ReducedKKT.try_solve)", "lisfem.solver.reduced_kkt", "ReducedKKT",
     "try_solve"),
    ("gauge pins (SurfaceProblem._gauge_pins)", "lisfem.assembly.surface_problem",
     "SurfaceProblem", "_gauge_pins"),
    ("  of which finite symmetry tests (_is_symmetry)", "lisfem.assembly.surface_problem",
     "SurfaceProblem", "_is_symmetry"),
    ("end-of-level inertia count", "lisfem.solver.tangential", None,
     "negative_eigenvalue_count"),
    ("end-of-level eigenvalue nearest 0", "lisfem.solver.tangential", None,
     "true_minimum_check"),
    ("measuring each level (measured_values)", "lisfem.accuracy.surface_levels", None,
     "measured_values"),
)


def phase_table(target: float, max_edges: int, repeats: int = 3):
    """lisfem's warm call at ``target`` timed per phase (:data:`PHASES`): ``(rows, total)``,
    rows ``(label, CPU s per call, calls per call)`` averaged over ``repeats`` calls after a
    warm-up call, ``total`` the whole call's CPU seconds (the mean). The timers wrap the
    functions (module attributes, so their callers' lookups find them); their own cost is a
    few microseconds a call."""
    import functools
    import importlib

    import lisfem
    from lisfem.solver import reduced_kkt

    acc = {label: [0, 0.0] for label, *_ in PHASES}
    undo = []

    def timed(label, f):
        @functools.wraps(f)
        def w(*a, **k):
            c0 = time.process_time()
            try:
                return f(*a, **k)
            finally:
                acc[label][0] += 1
                acc[label][1] += time.process_time() - c0
        return w

    for label, modname, owner, name in PHASES:
        mod = importlib.import_module(modname)
        obj = getattr(mod, owner) if owner else mod
        if not hasattr(obj, name):
            continue
        f = getattr(obj, name)
        undo.append((obj, name, f))
        setattr(obj, name, timed(label, f))
        if name == "bordered_factor" and hasattr(reduced_kkt, name):   # imported by name
            undo.append((reduced_kkt, name, reduced_kkt.bordered_factor))
            reduced_kkt.bordered_factor = getattr(obj, name)
    try:
        scene = lisfem.sessile_drop("surface", volume=1.0, theta_young=math.pi / 2)
        lisfem.solve_with_error(scene, accuracy=target, max_edges=max_edges)
        for v in acc.values():
            v[:] = [0, 0.0]
        c0 = time.process_time()
        for _ in range(max(1, repeats)):
            lisfem.solve_with_error(scene, accuracy=target, max_edges=max_edges)
        total = (time.process_time() - c0) / max(1, repeats)
    finally:
        for obj, name, f in reversed(undo):
            setattr(obj, name, f)
    r = max(1, repeats)
    return [(label, t / r, n / r) for label, (n, t) in acc.items()], total


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=float, nargs="+", default=[1e-4, 1e-5, 1e-6])
    ap.add_argument("--levels", type=int, default=6, help="Surface Evolver's levels")
    ap.add_argument("--se-repeats", type=int, default=3, help="runs of each Surface Evolver "
                    "recipe")
    ap.add_argument("--repeats", type=int, default=3, help="warm lisfem calls per target")
    ap.add_argument("--max-edges", type=int, default=40000)
    ap.add_argument("--phases", action="store_true", help="only lisfem's call at the first "
                    "target, its CPU seconds per phase (no Surface Evolver)")
    args = ap.parse_args(argv)
    if args.phases:
        rows, total = phase_table(args.targets[0], args.max_edges, args.repeats)
        print(f"lisfem's warm call at {args.targets[0]:g}, per phase (mean of "
              f"{max(1, args.repeats)} calls; load average {load_average():.2f}):")
        print("| phase | CPU s | calls |")
        print("|---|---:|---:|")
        print(f"| the whole call | {total:.3f} | 1 |")
        for label, t, n in rows:
            print(f"| {label} | {t:.3f} | {n:g} |")
        return
    from lisfem.exact.reference import cap_3d_exact
    exact = cap_3d_exact(1.0, math.pi / 2).energy
    print(f"mound.fe at 90 deg, volume 1: exact energy {exact:.12f} (the hemisphere); "
          f"load average at the start {load_average():.2f}")
    summary = {}
    if shutil.which("evolver") and os.path.exists(MOUND):
        summary = se_tables(args.levels, args.se_repeats, exact)
    else:
        print("note: no `evolver` or no mound.fe (Debian packages evolver-nox, evolver-doc): "
              "Surface Evolver's table skipped")
    rows, levels = lisfem_rows(args.targets, args.max_edges, args.repeats)
    print(f"\nlisfem solve_with_error (warm, fastest of {max(1, args.repeats)} calls), "
          "sessile_drop('surface'):")
    print("| target | met | finest facets | Newton its | energy | bar (rel.) | true error (rel.) "
          "| CPU s | CPU s, every call | wall s |")
    print("|---:|:---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['target']:.0e} | {'yes' if r['met'] else 'no'} | {r['facets']:,} | "
              f"{r['nit']} | {r['energy']:.10f} | {r['bar']:.1e} | {r['err']:.1e} | "
              f"{r['cpu']:.2f} | {' '.join(f'{c:.2f}' for c in r['cpus'])} | "
              f"{r['wall']:.2f} |")
    print("\nlisfem's levels of the last run:")
    print("| facets | Newton its | CPU s |")
    print("|---:|---:|---:|")
    for f, s, n in levels:
        print(f"| {f:,} | {n} | {s:.2f} |")
    print(f"log-log slope of seconds against facets (last three levels): {slope(levels):.2f}")
    print(f"load average at the end {load_average():.2f}")
    for r in rows:
        for name, (facets, err, totals) in summary.items():
            if r["bar"] <= err:
                print(f"same run: lisfem's {r['target']:.0e} call (bar {r['bar']:.1e} <= "
                      f"Surface Evolver's {err:.2e} at {facets:,} facets) took {r['cpu']:.2f} "
                      f"CPU s, Surface Evolver's {name!r} recipe {min(totals):.3f} s "
                      f"(ratio {r['cpu'] / min(totals):.2f})")


if __name__ == "__main__":
    main()
