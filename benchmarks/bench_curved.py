"""Accuracy versus time: straight edges against circular-arc edges, 2D LIS droplet (issue 15).

For the paper's symmetric case (theta_o 40, theta_w = theta_g 160, CB 15/15 degrees) at several
pressure ratios (the oil area from the exact construction, lisfem.lis.reference.lis_2d_from_ratio),
one row per element and resolution: unknowns, theta_app error (deg) against the exact arc
construction (lisfem.lis.reference.lis_2d_exact) and against Eq. 13 at the measured pressure ratio,
pressure errors (relative), Newton iterations (all levels), the smallest reduced-Hessian
eigenvalue, and the solve time cold (first solve of these shapes, JAX compilation included) and
warm (the same solve again). Straight edges converge at second order in the edge length; arcs are
exact (round-off) at one arc per interface.

Run: python benchmarks/bench_curved.py [--quick]
"""

import argparse
import time

import numpy as np

import lisfem
from lisfem.lis import analytic
from lisfem.lis import reference
from lisfem.assembly.problem import Problem

D = np.radians
SYM = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15))


def solve(model, element, angles, oil, n):
    """The LIS droplet solved twice: ``(Solution, cold seconds, warm seconds)`` (arcs to
    ``tol=1e-13``, since they are exact to round-off; straight edges to the default 1e-10)."""
    s = lisfem.lis_droplet(model, **angles, droplet_volume=1.0, oil_volume=oil,
                           element=element, resolution=n)
    tol = 1e-13 if element == "arc" else 1e-10
    t0 = time.perf_counter()
    lisfem.minimize(s, tol=tol)
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    sol = lisfem.minimize(s, tol=tol)
    return sol, cold, time.perf_counter() - t0


def row(element, n, oil, ex):
    sol, cold, warm = solve("string", element, SYM, oil, n)
    m = lisfem.measure_lis(sol)
    e13 = np.degrees(m.theta_app - analytic.theta_app(m.pressure_ratio, *SYM.values(), 1))
    eex = np.degrees(m.theta_app - ex.theta_app)
    eig = sol.min_reduced_eigenvalue
    print(f"{element:>7} {n:>6} {Problem(sol.scene).n:>8} {abs(eex):>11.2e} {abs(e13):>11.2e} "
          f"{abs(m.dP_wg / ex.dP_wg - 1):>10.2e} {abs(m.dP_og / ex.dP_og - 1):>10.2e} "
          f"{sol.nit:>6} {eig if eig is not None else float('nan'):>9.2e} {cold:>7.3f} "
          f"{warm:>7.3f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two ratios, fewer resolutions")
    args = ap.parse_args()
    ratios = (1e-2, 1.0) if args.quick else (1e-3, 1e-2, 0.1, 1.0, 2.0, 10.0)
    linear = (32, 128) if args.quick else (32, 128, 512)
    arcs = (1, 4) if args.quick else (1, 2, 8)
    for ratio in ratios:
        oil = reference.lis_2d_from_ratio(ratio, *SYM.values(), droplet_area=1.0).oil_area
        ex = reference.lis_2d_exact(*SYM.values(), droplet_area=1.0, oil_area=oil)
        print(f"\npressure ratio {ratio:g}: droplet area 1, oil area {oil:.6g}")
        print(f"{'element':>7} {'edges':>6} {'unknowns':>8} {'th err ex':>11} {'th err eq13':>11} "
              f"{'dP_wg rel':>10} {'dP_og rel':>10} {'Newton':>6} {'min eig':>9} {'cold s':>7} "
              f"{'warm s':>7}")
        for n in linear:
            row("linear", n, oil, ex)
        for n in arcs:
            row("arc", n, oil, ex)

    from bench_curved_gravity import gravity_table  # noqa: E402  (benchmarks/, beside this file)
    for drop in ("sessile", "pendant"):
        gravity_table("string", args.quick, drop)


if __name__ == "__main__":
    main()
