"""Accuracy versus time: straight against circular-arc generating curves, axisymmetric (3D) LIS
droplet (issue 15, part 2).

For the paper's symmetric case (theta_o 40, theta_w = theta_g 160, CB 15/15 degrees) and an
asymmetric one (theta_w 150, theta_g 170), at a few oil volumes (droplet volume 1), one row per
element and resolution (edges or arcs per interface): unknowns, the theta_app error (deg) and
both pressure errors (relative) against the exact Young-Laplace reference
(lisfem.lis.reference.lis_axisymmetric_reference, rtol 1e-12), the observed order of each error
(log2 of its ratio to the previous row's: each row doubles the resolution; expect 2 for straight
edges, 4 for arcs), Newton iterations (all levels), the smallest reduced-Hessian eigenvalue, and
the solve time cold (first solve of these shapes, JAX compilation included) and warm (the same
solve again). Times are printed, never asserted.

Run: python benchmarks/bench_curved_axi.py [--quick]
"""

import argparse

import numpy as np

import lisfem
from lisfem.lis import reference
from lisfem.assembly.problem import Problem

from bench_curved import solve as solve_lis  # noqa: E402  (benchmarks/, beside this file)

D = np.radians
CASES = {"sym": (D(40), D(160), D(160), D(15), D(15)),
         "asym": (D(40), D(150), D(170), D(15), D(15))}
KEYS = ("theta_o", "theta_w", "theta_g", "theta_ow_cb", "theta_og_cb")


def solve(element, ang, oil, n):
    return solve_lis("axisymmetric", element, dict(zip(KEYS, ang)), oil, n)


def rows(element, ang, oil, ref, resolutions):
    prev = None
    for n in resolutions:
        sol, cold, warm = solve(element, ang, oil, n)
        m = lisfem.measure_lis(sol)
        err = np.array([abs(np.degrees(m.theta_app - ref.theta_app)),
                        abs(m.dP_wg / ref.dP_wg - 1), abs(m.dP_og / ref.dP_og - 1)])
        order = np.log2(prev / err) if prev is not None else np.full(3, np.nan)
        prev = err
        eig = sol.min_reduced_eigenvalue
        print(f"{element:>7} {n:>6} {Problem(sol.scene).n:>8} {err[0]:>10.2e} {order[0]:>5.2f} "
              f"{err[1]:>10.2e} {order[1]:>5.2f} {err[2]:>10.2e} {order[2]:>5.2f} "
              f"{sol.nit:>6} {eig if eig is not None else float('nan'):>9.2e} {cold:>7.3f} "
              f"{warm:>7.3f}", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one case and oil volume, fewer rows")
    args = ap.parse_args()
    cases = [("sym", 0.1)] if args.quick else [("sym", 0.1), ("sym", 0.02), ("sym", 0.5),
                                               ("asym", 0.1)]
    linear = (32, 64, 128) if args.quick else (16, 32, 64, 128, 256)
    arcs = (4, 8, 16) if args.quick else (4, 8, 16, 32)
    for case, oil in cases:
        ang = CASES[case]
        ref = reference.lis_axisymmetric_reference(*ang, droplet_volume=1.0, oil_volume=oil,
                                                   rtol=1e-12)
        print(f"\n{case} case, droplet volume 1, oil volume {oil:g}: theta_app "
              f"{np.degrees(ref.theta_app):.10f} deg, dP_wg {ref.dP_wg:.12g}, "
              f"dP_og {ref.dP_og:.12g}")
        print(f"{'element':>7} {'n':>6} {'unknowns':>8} {'th err deg':>10} {'order':>5} "
              f"{'dP_wg rel':>10} {'order':>5} {'dP_og rel':>10} {'order':>5} {'Newton':>6} "
              f"{'min eig':>9} {'cold s':>7} {'warm s':>7}")
        rows("linear", ang, oil, ref, linear)
        rows("arc", ang, oil, ref, arcs)

    from bench_curved_gravity import gravity_table  # noqa: E402  (benchmarks/, beside this file)
    for drop in ("sessile", "pendant"):
        gravity_table("axisymmetric", args.quick, drop)


if __name__ == "__main__":
    main()
