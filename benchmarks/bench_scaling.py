"""Scaling: seconds per Newton step and per solve, and peak memory, from 2^8 to 2^17 vertices.

The 2D LIS droplet (the paper's symmetric case, oil area 2e-3), refined from a converged
equilibrium so every size starts in the basin of its minimum. For each size, in a fresh
subprocess (so the peak resident memory is that size's own): one whole ``lisfem.newton``
iteration (warm: the shape compiled first), a whole ``lisfem.newton`` solve from the refined
previous level (as a coarse-to-fine level does), and the peak resident set size (kB/vertex: its
growth over the smallest size, per added vertex). The exponents
are least-squares fits of log(seconds) against log(vertices) over the sizes from 2^12 up (below,
fixed costs dominate). Timings are reported, never asserted.

Usage: ``python benchmarks/bench_scaling.py [--max-power 17] [--plot out.png]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def _one_size(power: int) -> dict:
    """Measure one size (run inside a subprocess)."""
    import lisfem
    from lisfem.mesh import refine

    d = np.radians
    sym = dict(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15), theta_og_cb=d(15))
    s = lisfem.lis_droplet(**sym, droplet_volume=1.0, oil_volume=2e-3, resolution=64)
    sol = lisfem.minimize(s)
    scene = sol.scene
    target = 2 ** power
    while 2 * scene.n_vertices - 1 <= target + 1:
        scene = refine(scene)
        sol = lisfem.newton(scene, pressures=dict(sol.pressures), check_stability=False)
        scene = sol.scene
    # scene is now the converged mesh just below the target; refine once more and time
    fine = refine(scene)
    press = dict(sol.pressures)
    lisfem.newton(fine, max_iter=1, pressures=press, check_stability=False)   # compile
    t0 = time.perf_counter()
    lisfem.newton(fine, max_iter=1, pressures=press, check_stability=False)
    t_step = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = lisfem.newton(fine, pressures=press, check_stability=False)
    t_solve = time.perf_counter() - t0
    rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss     # kilobytes on Linux
    return dict(vertices=fine.n_vertices, step_s=t_step, solve_s=t_solve, nit=out.nit,
                success=bool(out.success), peak_rss_mb=rss_kb / 1024)


def _fit(x, y):
    x, y = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    return float(np.polyfit(x, y, 1)[0]) if len(x) >= 2 else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--min-power", type=int, default=8)
    ap.add_argument("--max-power", type=int, default=17)
    ap.add_argument("--plot", help="write seconds against vertices (log-log) to this PNG")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one is not None:
        print(json.dumps(_one_size(args.one)))
        return
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([os.path.dirname(HERE),
                                                       os.environ.get("PYTHONPATH", "")]))
    rows = []
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_version()};"
          f" {time.strftime('%Y-%m-%d')}")
    print(f"{'vertices':>8} {'step s':>9} {'solve s':>9} {'Newton':>6} {'us/vertex/step':>14} "
          f"{'peak MB':>8} {'kB/vertex':>9}")
    base = None
    for p in range(args.min_power, args.max_power + 1):
        out = subprocess.run([sys.executable, __file__, "--one", str(p)], capture_output=True,
                             text=True, env=env, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(r)
        if base is None:
            base = r       # the smallest size: what the interpreter, JAX and kernels take
            per_vertex = "-"
        else:
            grow = r["peak_rss_mb"] - base["peak_rss_mb"]
            per_vertex = f"{1024 * grow / (r['vertices'] - base['vertices']):.2f}"
        print(f"{r['vertices']:>8} {r['step_s']:>9.4f} {r['solve_s']:>9.4f} {r['nit']:>6} "
              f"{1e6 * r['step_s'] / r['vertices']:>14.2f} {r['peak_rss_mb']:>8.0f} "
              f"{per_vertex:>9}", flush=True)
    big = [r for r in rows if r["vertices"] >= 4096]
    print(f"fitted exponents (>= 4096 vertices): Newton step "
          f"{_fit([r['vertices'] for r in big], [r['step_s'] for r in big]):.2f}, solve "
          f"{_fit([r['vertices'] for r in big], [r['solve_s'] for r in big]):.2f}")
    if args.plot:
        from lisfem.io.figure_style import figure_style, new_figure, save_figure
        with figure_style():          # lisfem's style; no pyplot, the rcParams untouched
            fig = new_figure(5, 3.6)
            ax = fig.subplots()
            n = [r["vertices"] for r in rows]
            ax.loglog(n, [r["step_s"] for r in rows], "o-", label="one Newton step")
            ax.loglog(n, [r["solve_s"] for r in rows], "s-",
                      label="solve from the refined level")
            ax.set_xlabel("vertices")
            ax.set_ylabel("seconds (warm)")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend()
            fig.tight_layout()
        save_figure(fig, args.plot, dpi=120)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
