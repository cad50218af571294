"""A 2-parameter grid on every core and on a dask cluster, beside Surface Evolver per point.

The grid: ``datafiles/lis_droplet_2d.fe`` over oil area (the line parameter, continued point to
point) times the Cassie-Baxter angle theta_ow_cb (one line per value), ``--n`` values each
(default 20 x 20 = 400 points), at ``--resolution`` edges per interface (default 16). The same
grid is solved three times in this run: ``jobs=1`` (one process), ``jobs=2`` (two spawned
worker processes; the speed-up is measured against the first row, in the same run) and on a
``dask.distributed.LocalCluster`` of 2 worker processes. Each row reports points per second
(whole grid, worker start-up included) and the accuracy: the worst error of the reported
theta_app (the Richardson-extrapolated column) against the exact 2D solution
(:func:`lisfem.lis.reference.lis_2d_exact`, circular arcs), and whether the three runs' rows are
identical. Surface Evolver: one ``evolver`` process per point from the file's crude start
(:mod:`bench_se`'s schedule at 16 edges per interface), timed on a sample of ``--se-sample``
points and extrapolated to the grid.

Usage: ``python benchmarks/bench_grid.py [--n 20] [--resolution 16] [--se-sample 8]``.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, HERE)
DATAFILE = os.path.join(ROOT, "datafiles", "lis_droplet_2d.fe")
ANGLES = dict(theta_o=40.0, theta_w=160.0, theta_g=160.0, theta_og_cb=15.0)  # the file's


def exact_theta(oil, cb_ow):
    from lisfem.lis.reference import lis_2d_exact
    d = math.radians
    return lis_2d_exact(d(ANGLES["theta_o"]), d(ANGLES["theta_w"]), d(ANGLES["theta_g"]),
                        d(cb_ow), d(ANGLES["theta_og_cb"]), 1.0, oil).theta_app


def worst_error(rows):
    return max(abs(math.degrees(r["theta_app_extrapolated"]
                                - exact_theta(r["oil_volume"], r["theta_ow_cb"])))
               for r in rows)


def same(a, b):
    for ra, rb in zip(a, b):
        for k, v in ra.items():
            if k == "seconds":
                continue
            w = rb.get(k)
            if not (v == w or (isinstance(v, float) and isinstance(w, float)
                               and math.isnan(v) and math.isnan(w))):
                return False
    return len(a) == len(b)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--resolution", type=int, default=16)
    ap.add_argument("--se-sample", type=int, default=8)
    args = ap.parse_args()
    import lisfem
    from lisfem.runtime.compilation_cache import enable_compilation_cache
    from lisfem.cli.sweep import FileBuilder
    enable_compilation_cache()
    grid = {"oil_volume": [float(v) for v in np.geomspace(1e-3, 1e-2, args.n)],
            "theta_ow_cb": [float(v) for v in np.linspace(10.0, 30.0, args.n)]}
    total = args.n * args.n
    build = FileBuilder(DATAFILE, {}, args.resolution)
    lisfem.sweep(build, {"oil_volume": grid["oil_volume"][:2], "theta_ow_cb": [10.0]})  # warm
    print(f"{total}-point grid: oil area {grid['oil_volume'][0]:g}..{grid['oil_volume'][-1]:g} "
          f"x theta_ow_cb 10..30 deg, {args.resolution} edges per interface, "
          f"{os.cpu_count()} cores")
    print(f"{'run':>40} {'seconds':>8} {'points/s':>9} {'speed-up':>8} {'worst err deg':>13}"
          f" {'= jobs 1':>8}")
    base = None
    results = {}
    runs = [("lisfem, jobs=1", dict(jobs=1)), ("lisfem, jobs=2", dict(jobs=2))]
    try:
        import distributed
        runs.append(("lisfem, dask LocalCluster (2 processes)", dict(dask=True)))
    except ImportError:
        distributed = None
        print("(dask.distributed not installed: the LocalCluster row is skipped)")
    for label, kw in runs:
        t0 = time.perf_counter()
        if kw.get("dask"):
            with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                          dashboard_address=None) as cl, \
                    distributed.Client(cl) as client:
                res = lisfem.sweep(build, grid, client=client)
        else:
            res = lisfem.sweep(build, grid, jobs=kw["jobs"])
        secs = time.perf_counter() - t0
        base = base or secs
        results[label] = res
        ok = [r for r in res.rows if r.get("success")]
        eq = same(results["lisfem, jobs=1"].rows, res.rows)
        print(f"{label:>40} {secs:>8.1f} {total / secs:>9.2f} {base / secs:>8.2f} "
              f"{worst_error(ok):>13.2e} {str(eq):>8}"
              + (f"  ({total - len(ok)} failed)" if len(ok) < total else ""))
    if shutil.which("evolver") is None:
        print("(no evolver on the PATH: the Surface Evolver row is skipped)")
        return
    from bench_se import run_se, se_datafile, se_measure, load_template
    template = load_template()
    text = se_datafile(open(DATAFILE).read())
    rng = np.random.default_rng(0)
    pts = [(grid["oil_volume"][i], grid["theta_ow_cb"][j])
           for i, j in rng.integers(0, args.n, size=(args.se_sample, 2))]
    k = int(round(math.log2(args.resolution / 4)))      # the file has 4 edges per interface
    t_se, errs = 0.0, []
    with tempfile.TemporaryDirectory() as tmp:
        for oil, cb in pts:
            p = os.path.join(tmp, "point.fe")
            t = re.sub(r"PARAMETER oil_volume = \S+", f"PARAMETER oil_volume = {oil!r}", text)
            t = re.sub(r"PARAMETER theta_ow_cb = \S+", f"PARAMETER theta_ow_cb = {cb!r}", t)
            with open(p, "w") as fh:
                fh.write(t)
            secs, verts, edges, press = run_se(p, k)
            t_se += secs
            m = se_measure(template, verts, edges, press)
            errs.append(math.inf if m is None else
                        abs(math.degrees(m.theta_app - exact_theta(oil, cb))))
    per = t_se / len(pts)
    ok = [e for e in errs if math.isfinite(e)]
    note = f", {len(errs) - len(ok)} of {len(errs)} diverged" if len(ok) < len(errs) else ""
    print(f"{'SE, 1 process per point (extrapolated)':>40} {per * total:>8.1f} "
          f"{1 / per:>9.2f} {base / (per * total):>8.2f} "
          f"{(max(ok) if ok else math.inf):>13.2e} {'-':>8}  (sample of {len(pts)}{note})")


if __name__ == "__main__":
    main()
