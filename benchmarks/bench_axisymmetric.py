"""Accuracy versus time for the axisymmetric (3D) LIS droplet against the exact Young-Laplace
reference (``lisfem.lis.reference.lis_axisymmetric_reference``).

For the paper's symmetric case and an asymmetric one (theta_w = 150, theta_g = 170 deg), at a few
oil volumes, prints per resolution (edges per interface): vertices, theta_app error (deg) vs the
reference, pressure errors (relative), the measured pressure ratio, Newton iterations (all
levels), the cold solve time (the first solve at this resolution in the process: includes JAX
compilation of any new shape bucket) and the warm time (the same solve again), then the
Richardson-extrapolated theta_app error from the finest solve's last three levels
(``lisfem.accuracy.solve_with_error``) with its own error estimate. Times are printed, never
asserted.

Run: python benchmarks/bench_axisymmetric.py [--quick]
"""

import argparse
import math
import time

import numpy as np

t_import = time.perf_counter()
import lisfem  # noqa: E402
from lisfem.lis import reference  # noqa: E402
from lisfem.accuracy import solve_with_error  # noqa: E402

D = np.radians
CASES = {"sym": (D(40), D(160), D(160), D(15), D(15)),
         "asym": (D(40), D(150), D(170), D(15), D(15))}


def scene(ang, oil, n):
    to, tw, tg, cow, cog = ang
    return lisfem.lis_droplet("axisymmetric", theta_o=to, theta_w=tw, theta_g=tg,
                              theta_ow_cb=cow, theta_og_cb=cog, droplet_volume=1.0,
                              oil_volume=oil, resolution=n)


def table(case, oil, resolutions):
    ang = CASES[case]
    t0 = time.perf_counter()
    ref = reference.lis_axisymmetric_reference(*ang, 1.0, oil)
    t_ref = time.perf_counter() - t0
    print(f"\n{case}: droplet volume 1, oil volume {oil:g}; reference theta_app "
          f"{math.degrees(ref.theta_app):.6f} deg, ratio {ref.pressure_ratio:.4f} "
          f"(Young-Laplace shooting, {t_ref:.2f} s)")
    print(f"{'edges/if':>8} {'verts':>6} {'theta err deg':>13} {'dP_wg rel':>10} "
          f"{'dP_og rel':>10} {'ratio':>7} {'Newton':>6} {'levels nit':>18} {'cold s':>7} "
          f"{'warm s':>7}")
    for n in resolutions:
        s = scene(ang, oil, n)
        t0 = time.perf_counter()
        lisfem.minimize(s)
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        sol = lisfem.minimize(s)
        warm = time.perf_counter() - t0
        if not sol.success:
            print(f"{n:>8} {s.n_vertices:>6}  FAILED: {sol.message}")
            continue
        m = lisfem.measure_lis(sol)
        nits = ",".join(str(lv["nit"]) for lv in sol.levels)
        print(f"{n:>8} {s.n_vertices:>6} {math.degrees(m.theta_app - ref.theta_app):>13.3e} "
              f"{m.dP_wg / ref.dP_wg - 1:>10.2e} {m.dP_og / ref.dP_og - 1:>10.2e} "
              f"{m.pressure_ratio:>7.4f} {sol.nit:>6} {nits:>18} {cold:>7.3f} {warm:>7.3f}")
    n = resolutions[-1]
    t0 = time.perf_counter()
    est = solve_with_error(scene(ang, oil, n), levels=3)
    t_est = time.perf_counter() - t0
    if not est.success:
        print(f"  Richardson: solve failed ({est.solution.message})")
        return
    th = est.estimates["theta_app"]
    pw, po = est.estimates["pressure_droplet"], est.estimates["pressure_oil"]
    eq13 = est.measures["theta_app_eq13"]
    print(f"  Richardson from {'/'.join(str(e) for e in est.edges)} edges: theta_app error "
          f"{math.degrees(th.extrapolated - ref.theta_app):+.2e} deg (estimate "
          f"{math.degrees(th.extrapolated_error):.1e}; finest {math.degrees(th.value - ref.theta_app):+.2e},"
          f" estimate {math.degrees(th.error):.1e}; observed order {th.order:.2f}); "
          f"dP_wg {pw.extrapolated / ref.dP_wg - 1:+.1e}, dP_og {po.extrapolated / ref.dP_og - 1:+.1e}"
          f" rel; {t_est:.2f} s")
    print(f"  Eq. 13 (alpha = 2) at the measured ratio: {math.degrees(eq13):.4f} deg, "
          f"{math.degrees(eq13 - ref.theta_app):+.4f} deg from the exact value")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer resolutions and cases")
    args = ap.parse_args(argv)
    print(f"import lisfem: {time.perf_counter() - t_import:.2f} s (JAX loads on the first solve)")
    if args.quick:
        resolutions, oils, cases = (16, 32, 64), (1e-2,), ("sym",)
    else:
        resolutions, oils, cases = (16, 32, 64, 128, 256), (5e-4, 1e-2, 5e-2), ("sym", "asym")
    for case in cases:
        for oil in oils:
            table(case, oil, resolutions)


if __name__ == "__main__":
    main()
