"""lisfem and Surface Evolver side by side on a 3D drop on a plane (mound.fe at 90 degrees).

The scene: Surface Evolver's example ``mound.fe`` (volume 1, contact angle 90 degrees, no
gravity), whose exact answer is the hemisphere of volume 1 (:func:`lisfem.exact.reference.
cap_3d_exact`: energy = its cap area, independent of both programs). Errors are relative to it.

* Surface Evolver (2.70, the Debian package): ``mound.fe`` itself, its ``re`` (the contact
  edges refined), then per level ``g 5; hessian; hessian`` and ``r`` between levels (its
  ``gogo``'s loop with two Newton steps at every level); each level's facets, total energy and
  ``clock`` (its process's CPU seconds since start, so its start-up and the reading of the file
  are left out) are printed by the command file.
* lisfem: ``lisfem.solve_with_error(sessile_drop("surface", volume=1, theta_young=pi/2),
  accuracy=A, max_edges=...)`` for each target ``A``, warm (the call at the finest target once
  before, so the kernels of every level are compiled; a second process loads them from the
  on-disk cache at about this cost).
  Its columns: the finest level's facets, the Newton iterations summed over the levels, the
  estimate's error bar and its true error, CPU and wall seconds of the call.
* The cost's growth: lisfem's per-level facets, Newton iterations and CPU seconds of the last
  target's run, and the log-log slope of seconds against facets over its last three levels (each
  level is a sparse Newton solve; the slope says how its cost grows).

Times depend on the machine and its load (the CPU columns less than the wall ones); the errors
do not. Usage: ``python benchmarks/bench_se_surface.py [--targets 1e-4 1e-5 1e-6 1e-7 1e-8]
[--levels 6] [--max-edges 40000]``.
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


def se_commands(levels: int) -> str:
    """The command file: ``re``, then ``levels`` levels of ``g 5; hessian; hessian`` with an
    ``r`` before each after the first, each level printing ``L facets energy clock``."""
    report = 'printf "L %d %.17g %.6f\\n", facet_count, total_energy, clock;\n'
    lines = ["re; g 5; hessian; hessian;", report]
    for _ in range(levels - 1):
        lines += ["r; g 5; hessian; hessian;", report]
    return "\n".join(lines) + "\nq\n"


def run_se(levels: int, path: str = MOUND):
    """Surface Evolver's levels: [(facets, energy, cpu seconds since its start)]."""
    out = subprocess.run(["evolver", "-p1", path], input=se_commands(levels),
                         capture_output=True, text=True, timeout=1800).stdout
    rows = []
    for line in out.splitlines():
        if line.startswith("L "):
            _, f, e, c = line.split()
            rows.append((int(f), float(e), float(c)))
    return rows


def lisfem_rows(targets, max_edges: int):
    """lisfem's solve_with_error at each target (warm): dicts of the table's columns, and the
    per-level (facets, seconds) of the finest run."""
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
        c0, w0 = time.process_time(), time.perf_counter()
        est = lisfem.solve_with_error(scene, accuracy=target, max_edges=max_edges)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        sol = est.solution
        rows.append(dict(target=target, met=bool(est.target_met),
                         facets=sol.levels[-1]["facets"] if sol.levels else None,
                         nit=sum(lv["nit"] for lv in sol.levels),
                         energy=est.best("energy"), bar=est.error("energy") / exact,
                         err=abs(est.best("energy") / exact - 1.0), cpu=cpu, wall=wall))
        levels = [(lv["facets"], lv["seconds"], lv["nit"]) for lv in sol.levels]
    return rows, levels


def slope(points):
    """The log-log slope of seconds against facets over the last three levels."""
    pts = [(f, s) for f, s, *_ in points if s > 0][-3:]
    if len(pts) < 2:
        return float("nan")
    (f0, s0), (f1, s1) = pts[0], pts[-1]
    return math.log(s1 / s0) / math.log(f1 / f0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=float, nargs="+", default=[1e-4, 1e-5, 1e-6])
    ap.add_argument("--levels", type=int, default=6, help="Surface Evolver's levels")
    ap.add_argument("--max-edges", type=int, default=40000)
    args = ap.parse_args(argv)
    from lisfem.exact.reference import cap_3d_exact
    exact = cap_3d_exact(1.0, math.pi / 2).energy
    print(f"mound.fe at 90 deg, volume 1: exact energy {exact:.12f} (the hemisphere)\n")
    if shutil.which("evolver") and os.path.exists(MOUND):
        print("Surface Evolver (re; then g 5; hessian; hessian per level, r between):")
        print("| facets | energy | rel. error | CPU s (clock) |")
        print("|---:|---:|---:|---:|")
        for f, e, c in run_se(args.levels):
            print(f"| {f:,} | {e:.12f} | {e / exact - 1:.2e} | {c:.3f} |")
    else:
        print("note: no `evolver` or no mound.fe (Debian packages evolver-nox, evolver-doc): "
              "Surface Evolver's table skipped")
    rows, levels = lisfem_rows(args.targets, args.max_edges)
    print("\nlisfem solve_with_error (warm), sessile_drop('surface'):")
    print("| target | met | finest facets | Newton its | energy | bar (rel.) | true error (rel.) "
          "| CPU s | wall s |")
    print("|---:|:---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['target']:.0e} | {'yes' if r['met'] else 'no'} | {r['facets']:,} | "
              f"{r['nit']} | {r['energy']:.10f} | {r['bar']:.1e} | {r['err']:.1e} | "
              f"{r['cpu']:.2f} | {r['wall']:.2f} |")
    print("\nlisfem's levels of the last run:")
    print("| facets | Newton its | CPU s |")
    print("|---:|---:|---:|")
    for f, s, n in levels:
        print(f"| {f:,} | {n} | {s:.2f} |")
    print(f"log-log slope of seconds against facets (last three levels): {slope(levels):.2f}")


if __name__ == "__main__":
    main()
