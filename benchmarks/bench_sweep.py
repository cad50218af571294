"""Sweep the symmetric paper case over 20 oil volumes two ways and compare.

1. continuation: ``lisfem.sweep`` (each point from the previous equilibrium, coarsened,
   re-solved and refined level by level; Richardson estimates come with it);
2. direct: every point solved at the fine resolution from the builder's guess with
   ``minimize(scene, coarse=<fine>)`` (a single level: ``level_counts`` has one entry), and,
   for reference, every point solved independently with the default coarse-to-fine schedule;
3. the continuation at a quarter of the resolution, judged by its Richardson-extrapolated
   values, against direct solves at four times the resolution, which reach about the same
   accuracy (equal accuracy, not equal resolution).

Prints total seconds (compilation excluded: a warm-up solve of each shape runs first),
Newton iterations, and the worst and final theta_app error against Eq. 13 (alpha = 1, exact in
2D) at the measured ratio, and against the exact 2D reference at the given volumes.

    python benchmarks/bench_sweep.py            # 20 volumes, 256 edges per interface
    python benchmarks/bench_sweep.py --quick    # 6 volumes, 64 edges per interface
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import lisfem
from lisfem import reference, scenes
from lisfem.mesh import chain_edge_counts, level_counts
from lisfem.sweeps import sweep

d = np.radians
ANGLES = dict(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15),
              theta_og_cb=d(15))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="6 volumes at 64 edges per interface")
    ap.add_argument("--resolution", type=int, default=None)
    ap.add_argument("--points", type=int, default=None)
    args = ap.parse_args(argv)
    res = args.resolution or (64 if args.quick else 256)
    npts = args.points or (6 if args.quick else 20)
    # pressure ratios from about 0.03 to 1 (the paper's range)
    oils = np.geomspace(2e-5, 2e-2, npts)
    fixed = dict(ANGLES, droplet_volume=1.0, resolution=res)
    warnings.simplefilter("ignore")
    exact = [reference.lis_2d_exact(**ANGLES, droplet_area=1.0, oil_area=o) for o in oils]

    # warm-up: compile every shape both methods use
    s0 = scenes.lis_droplet(**fixed, oil_volume=float(oils[0]))
    lisfem.minimize(s0)
    lisfem.minimize(s0, coarse=res)
    sweep(scenes.lis_droplet, "oil_volume", oils[:2], fixed=fixed)

    t0 = time.perf_counter()
    cont = sweep(scenes.lis_droplet, "oil_volume", oils, fixed=fixed)
    t_cont = time.perf_counter() - t0
    err_c = np.array([r["theta_app_minus_eq13"] for r in cont.rows])
    ref_c = np.array([r["theta_app"] - e.theta_app for r, e in zip(cont.rows, exact)])
    ext_c = np.array([r["theta_app_extrapolated"] - e.theta_app for r, e in zip(cont.rows, exact)])
    nit_c = sum(r["nit"] for r in cont.rows)
    ok_c = all(r["success"] for r in cont.rows)

    t0 = time.perf_counter()
    err_d, ref_d, nit_d, ok_d = [], [], 0, True
    for o, e in zip(oils, exact):
        s = scenes.lis_droplet(**fixed, oil_volume=float(o))
        assert len(level_counts(chain_edge_counts(s), res)) == 1
        sol = lisfem.minimize(s, coarse=res)
        nit_d += sol.nit
        ok_d &= sol.success
        m = lisfem.measure_lis(sol)
        err_d.append(m.theta_app - m.theta_app_eq13)
        ref_d.append(m.theta_app - e.theta_app)
    t_dir = time.perf_counter() - t0
    err_d, ref_d = np.array(err_d), np.array(ref_d)

    # every point solved independently with the default schedule (coarse to fine from the
    # builder's guess, no continuation): what a user without sweeps would run
    t0 = time.perf_counter()
    ref_def, ok_def, nit_def = [], True, 0
    for o, e in zip(oils, exact):
        sol = lisfem.minimize(scenes.lis_droplet(**fixed, oil_volume=float(o)))
        ok_def &= sol.success
        nit_def += sol.nit
        ref_def.append(lisfem.measure_lis(sol).theta_app - e.theta_app)
    t_def = time.perf_counter() - t0
    ref_def = np.array(ref_def)

    # the same continuation at a quarter of the resolution, judged by its extrapolated values:
    # what accuracy per second buys when the error estimate is used
    low = max(8, res // 4)
    fixed_low = dict(fixed, resolution=low)
    sweep(scenes.lis_droplet, "oil_volume", oils[:2], fixed=fixed_low)   # warm-up
    t0 = time.perf_counter()
    cont_low = sweep(scenes.lis_droplet, "oil_volume", oils, fixed=fixed_low)
    t_low = time.perf_counter() - t0
    ext_low = np.array([r["theta_app_extrapolated"] - e.theta_app
                        for r, e in zip(cont_low.rows, exact)])
    nit_low = sum(r["nit"] for r in cont_low.rows)
    ok_low = all(r["success"] for r in cont_low.rows)

    # direct solves at four times the resolution: the accuracy the extrapolated continuation
    # at a quarter of it reaches
    hi = 4 * res
    fixed_hi = dict(fixed, resolution=hi)
    lisfem.minimize(scenes.lis_droplet(**fixed_hi, oil_volume=float(oils[0])), coarse=hi)
    t0 = time.perf_counter()
    ref_hi, ok_hi, nit_hi = [], True, 0
    for o, e in zip(oils, exact):
        sol = lisfem.minimize(scenes.lis_droplet(**fixed_hi, oil_volume=float(o)), coarse=hi)
        ok_hi &= sol.success
        nit_hi += sol.nit
        ref_hi.append(lisfem.measure_lis(sol).theta_app - e.theta_app)
    t_hi = time.perf_counter() - t0
    ref_hi = np.array(ref_hi)

    deg = np.degrees
    print(f"symmetric paper case, {npts} oil volumes {oils[0]:.1e}..{oils[-1]:.1e} "
          f"(ratio {exact[0].pressure_ratio:.3f}..{exact[-1].pressure_ratio:.3f}), "
          f"{res} edges per interface")
    hdr = (f"{'method':<28}{'all ok':>7}{'seconds':>9}{'Newton':>8}"
           f"{'worst |err13| deg':>19}{'final err13 deg':>17}{'worst |err ref| deg':>21}")
    print(hdr)
    print("-" * len(hdr))
    print(f"{'continuation (sweep)':<28}{str(ok_c):>7}{t_cont:>9.2f}{nit_c:>8d}"
          f"{deg(np.abs(err_c).max()):>19.2e}{deg(err_c[-1]):>17.2e}{deg(np.abs(ref_c).max()):>21.2e}")
    print(f"{'  + Richardson extrapolated':<28}{'':>7}{'':>9}{'':>8}{'':>19}{'':>17}"
          f"{deg(np.abs(ext_c).max()):>21.2e}")
    print(f"{'independent default solves':<28}{str(ok_def):>7}{t_def:>9.2f}{nit_def:>8d}"
          f"{'':>19}{'':>17}{deg(np.abs(ref_def).max()):>21.2e}")
    print(f"{'direct at fine resolution':<28}{str(ok_d):>7}{t_dir:>9.2f}{nit_d:>8d}"
          f"{deg(np.abs(err_d).max()):>19.2e}{deg(err_d[-1]):>17.2e}{deg(np.abs(ref_d).max()):>21.2e}")
    print(f"{f'continuation at {low}, extrap.':<28}{str(ok_low):>7}{t_low:>9.2f}{nit_low:>8d}"
          f"{'':>19}{'':>17}{deg(np.abs(ext_low).max()):>21.2e}")
    print(f"{f'direct at {hi}':<28}{str(ok_hi):>7}{t_hi:>9.2f}{nit_hi:>8d}"
          f"{'':>19}{'':>17}{deg(np.abs(ref_hi).max()):>21.2e}")
    print(f"\nagainst independent default (coarse-to-fine) solves at {res} edges the continuation "
          f"takes {t_cont / t_def:.2f}x the time ({t_cont:.2f} s vs {t_def:.2f} s), with an error "
          "estimate per point.")
    print(f"at equal resolution ({res} edges): continuation / direct time "
          f"{t_cont / t_dir:.2f}x ({t_cont:.2f} s vs {t_dir:.2f} s), Newton iterations {nit_c} vs "
          f"{nit_d}, finest-level accuracy equal (the builder's arc guess is nearly exact in 2D, "
          "so a direct Newton solve needs only ~2 steps; the continuation pays for its levels).")
    print(f"at comparable accuracy: the continuation at {low} edges, extrapolated, is within "
          f"{deg(np.abs(ext_low).max()):.2e} deg of the exact angle in {t_low:.2f} s; direct "
          f"solves need {hi} edges for {deg(np.abs(ref_hi).max()):.2e} deg and take "
          f"{t_hi:.2f} s (all ok: {ok_hi}, {nit_hi} Newton): at comparable accuracy "
          f"({'better' if np.abs(ext_low).max() <= np.abs(ref_hi).max() else 'worse'} by "
          f"{max(np.abs(ext_low).max(), np.abs(ref_hi).max()) / min(np.abs(ext_low).max(), np.abs(ref_hi).max()):.2f}x) "
          f"the continuation takes {t_hi / t_low:.2f}x less time, and says how accurate it is.")

if __name__ == "__main__":
    main()
