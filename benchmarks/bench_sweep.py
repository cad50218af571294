"""Sweep the symmetric paper case over 20 oil volumes two ways: accuracy against time.

1. continuation: ``lisfem.sweep`` (each point from the previous equilibrium, coarsened to N/4,
   re-solved and refined to N/2 and N, solving at every level). Its answer for a point is the
   Richardson-extrapolated ``theta_app`` of the three levels (the sweep's
   ``theta_app_extrapolated`` column, with an error estimate ``theta_app_extrapolated_error``).
2. direct: every point solved once at N edges per interface from the builder's guess with
   ``minimize(scene, coarse=N)`` (a single level: ``level_counts`` has one entry). Its answer
   is the ``theta_app`` of that solve; it has no error estimate.
3. for reference, every point solved independently with the default coarse-to-fine schedule.

Each method runs at several resolutions N. Errors are against the exact 2D solution at the given
volumes (``lisfem.lis.reference.lis_2d_exact``: circular arcs, Eq. 13 with alpha = 1), worst over
the sweep. The summary pairs each continuation resolution with the cheapest direct resolution
that is at least as accurate (equal accuracy), and also compares the two at equal resolution.
Seconds exclude compilation: a warm-up solve of each mesh shape runs first. The saddle check
is off in every method (``check_stability=False``): ``minimize`` checks a single-level solve on
its own mesh, densely up to 1500 unknowns (80 ms a point at 128 edges, nothing from 256 on), and
the continuation on a level of at most 256 unknowns, which would make the rows incomparable.

    python benchmarks/bench_sweep.py            # 20 volumes; continuation 32..256, direct 128..4096
    python benchmarks/bench_sweep.py --quick    # 6 volumes; continuation 32..64, direct 32..256

4. the same sweep from the bundled datafile (``lisfem sweep``'s way: the file re-read per value),
   both ways at N, where the start is the file's crude polygon instead of the exact arcs.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import lisfem
from lisfem.lis import reference
from lisfem.mesh import chain_edge_counts, level_counts
from lisfem.studies.line_sweep import sweep_line

d = np.radians
deg = np.degrees
ANGLES = dict(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15),
              theta_og_cb=d(15))


def continue_sweep(build, oils, exact, method, edges):
    """The line sweep (``lisfem.sweep``'s one-parameter path) over the oil volumes (after a
    warm-up), as a table row."""
    sweep_line(build, "oil_volume", oils[:2], check_stability=False)       # warm-up
    t0 = time.perf_counter()
    out = sweep_line(build, "oil_volume", oils, check_stability=False)
    seconds = time.perf_counter() - t0
    rows = out.rows
    raw = np.array([r["theta_app"] - e.theta_app for r, e in zip(rows, exact)])
    ext = np.array([r["theta_app_extrapolated"] - e.theta_app for r, e in zip(rows, exact)])
    est = np.array([r["theta_app_extrapolated_error"] for r in rows])
    return dict(method=method, edges=edges, seconds=seconds,
                nit=sum(r["nit"] for r in rows), ok=all(r["success"] for r in rows),
                raw=np.abs(raw).max(), answer=np.abs(ext).max(),
                covered=bool(np.all(np.abs(ext) <= est)), estimate=est.max())


def solve_each(build, oils, exact, method, edges, **minimize_kw):
    """Every point solved on its own by ``minimize(build(oil), **minimize_kw)``, as a table
    row; the seconds spent in ``build`` are returned with it."""
    minimize_kw.setdefault("check_stability", False)
    lisfem.minimize(build(float(oils[0])), **minimize_kw)                    # warm-up
    t0 = time.perf_counter()
    err, nit, ok, t_build = [], 0, True, 0.0
    for o, e in zip(oils, exact):
        tb = time.perf_counter()
        s = build(float(o))
        t_build += time.perf_counter() - tb
        sol = lisfem.minimize(s, **minimize_kw)
        nit += sol.nit
        ok &= sol.success
        err.append(lisfem.measure_lis(sol).theta_app - e.theta_app)
    seconds = time.perf_counter() - t0
    worst = float(np.abs(err).max())
    return dict(method=method, edges=edges, seconds=seconds, nit=nit, ok=ok, raw=worst,
                answer=worst), t_build


def builder(res):
    fixed = dict(ANGLES, droplet_volume=1.0, resolution=res)
    return lambda oil_volume: lisfem.lis_droplet(**fixed, oil_volume=oil_volume)


def continuation(oils, exact, res):
    return continue_sweep(builder(res), oils, exact, "continuation", res)


def direct(oils, exact, res):
    s = builder(res)(float(oils[0]))
    assert len(level_counts(chain_edge_counts(s), res)) == 1      # one level: a direct solve
    return solve_each(builder(res), oils, exact, "direct", res, coarse=res)[0]


def independent(oils, exact, res):
    return solve_each(builder(res), oils, exact, "independent default", res)[0]


def datafile_rows(path, oils, exact, res):
    """The same sweep driven from a datafile (``lisfem sweep``'s builder: the file re-read and
    refined to ``res`` per value). Its start is a crude polygon refined on circles, not the
    exact arcs: the case where a direct solve must find the shape from a poor guess."""
    from lisfem.evolver.solve_file import prepare_scene

    def build(oil_volume):
        return prepare_scene(path, {"oil_volume": oil_volume}, res)

    cont = continue_sweep(build, oils, exact, "continuation (.fe)", res)
    dirs, t_build = solve_each(build, oils, exact, "direct (.fe)", res, coarse=res)
    return [cont, dirs], t_build


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="6 volumes, N = 64")
    ap.add_argument("--resolution", type=int, default=None,
                    help="N: the finest continuation resolution (default 256; quick 64)")
    ap.add_argument("--points", type=int, default=None, help="oil volumes (default 20; quick 6)")
    ap.add_argument("--max-direct", type=int, default=None,
                    help="finest direct resolution (default 16 N; quick 4 N)")
    ap.add_argument("--datafile", default=None,
                    help="also sweep this .fe file's oil_volume both ways at N (default: the "
                         "bundled datafiles/lis_droplet_2d.fe; 'none' skips it)")
    args = ap.parse_args(argv)
    res = args.resolution or (64 if args.quick else 256)
    npts = args.points or (6 if args.quick else 20)
    top = args.max_direct or (4 * res if args.quick else 16 * res)
    # pressure ratios from about 0.03 to 1 (the paper's range)
    oils = np.geomspace(2e-5, 2e-2, npts)
    warnings.simplefilter("ignore")
    exact = [reference.lis_2d_exact(**ANGLES, droplet_area=1.0, oil_area=o) for o in oils]

    # three levels N/4, N/2, N need N >= 4 x 8 (the sweep's coarsest level)
    cont_res = [r for r in (res // 8, res // 4, res // 2, res) if r >= 32]
    dir_res = []
    r = res // 2
    while r <= top:
        dir_res.append(r)
        r *= 2
    cont = [continuation(oils, exact, r) for r in cont_res]
    dirs = [direct(oils, exact, r) for r in dir_res]
    indep = independent(oils, exact, res)
    fe_rows, t_build = [], 0.0
    if (args.datafile or "").lower() != "none":
        from pathlib import Path
        path = args.datafile or Path(__file__).parents[1] / "datafiles" / "lis_droplet_2d.fe"
        fe_rows, t_build = datafile_rows(path, oils, exact, res)

    print(f"symmetric paper case, {npts} oil volumes {oils[0]:.1e}..{oils[-1]:.1e} "
          f"(pressure ratio {exact[0].pressure_ratio:.3f}..{exact[-1].pressure_ratio:.3f}); "
          "errors: worst over the sweep against the exact 2D solution, deg")
    hdr = (f"{'method':<22}{'edges':>6}{'all ok':>7}{'seconds':>9}{'Newton':>8}"
           f"{'finest err':>12}{'answer err':>12}{'estimate':>10}{'covers':>8}")
    print(hdr)
    print("-" * len(hdr))
    for row in cont + dirs + [indep] + fe_rows:
        est = f"{deg(row['estimate']):>10.1e}" if "estimate" in row else f"{'-':>10}"
        cov = f"{str(row['covered']):>8}" if "covered" in row else f"{'-':>8}"
        print(f"{row['method']:<22}{row['edges']:>6d}{str(row['ok']):>7}{row['seconds']:>9.2f}"
              f"{row['nit']:>8d}{deg(row['raw']):>12.2e}{deg(row['answer']):>12.2e}{est}{cov}")
    print("finest err: theta_app at N edges; answer err: what the method reports (continuation:"
          " Richardson-extrapolated from N/4, N/2, N;\ndirect: the N-edge value); estimate: the "
          "largest error estimate of the extrapolated values, covers: every estimate >= its true "
          "error.")

    print("\nat equal accuracy (the cheapest direct resolution at least as accurate as the "
          "continuation's answer):")
    for c in cont:
        good = [r for r in dirs if r["answer"] <= c["answer"]]
        if good:
            best = min(good, key=lambda r: r["seconds"])
            q = best["seconds"] / c["seconds"]
            verdict = (f"the continuation takes {q:.1f}x less time" if q >= 1 else
                       f"the direct solves take {1 / q:.1f}x less time")
            print(f"  continuation at {c['edges']:>4}: {deg(c['answer']):.1e} deg in "
                  f"{c['seconds']:.2f} s; direct needs {best['edges']} edges "
                  f"({deg(best['answer']):.1e} deg) and {best['seconds']:.2f} s: {verdict}")
        else:
            last = dirs[-1]
            q = last["seconds"] / c["seconds"]
            more = (f": already {q:.1f}x the time" if q >= 1 else
                    "; finer direct solves were not run")
            print(f"  continuation at {c['edges']:>4}: {deg(c['answer']):.1e} deg in "
                  f"{c['seconds']:.2f} s; direct solves up to {last['edges']} edges do not reach "
                  f"it (best {deg(last['answer']):.1e} deg in {last['seconds']:.2f} s{more})")
    c, dd = cont[-1], next((r for r in dirs if r["edges"] == res), None)
    if dd is not None:
        print(f"at equal resolution ({res} edges) the continuation takes "
              f"{c['seconds'] / dd['seconds']:.2f}x the time of the direct solves "
              f"({c['seconds']:.2f} s vs {dd['seconds']:.2f} s; finest-level errors "
              f"{deg(c['raw']):.1e} vs {deg(dd['raw']):.1e} deg): the builder's arc guess is "
              "nearly exact in 2D, so one direct Newton solve needs only ~2 steps, while the "
              "continuation solves three levels;\nwhat it buys for that is an answer "
              f"{dd['answer'] / c['answer']:.0f}x more accurate and an error estimate per point.")
    print(f"independent default solves at {res} edges: {indep['seconds']:.2f} s, the continuation "
          f"{c['seconds'] / indep['seconds']:.2f}x that.")
    if fe_rows:
        fc, fd = fe_rows
        print(f"from the datafile's crude guess at {res} edges: continuation {fc['seconds']:.2f} s "
              f"({fc['nit']} Newton), direct {fd['seconds']:.2f} s ({fd['nit']} Newton; "
              f"{t_build:.2f} s of each is re-reading the file per value), answers "
              f"{deg(fc['answer']):.1e} vs {deg(fd['answer']):.1e} deg.")


if __name__ == "__main__":
    main()
