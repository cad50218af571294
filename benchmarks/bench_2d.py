"""Accuracy versus time for the 2D LIS droplet (the paper's symmetric case), and Newton-step scaling.

Prints two tables:
1. resolution (edges per interface), vertices, theta_app error (deg) vs Eq. 13 at the measured
   pressure ratio (exact in 2D), pressure errors vs the exact arc construction
   (lisfem.lis.reference.lis_2d_exact), Newton iterations (all levels), and the solve time cold (first
   solve at these shapes, including JAX compilation) and warm (the same solve again);
2. seconds per Newton step (linearise + factor + solve) from about 400 to 100 000 vertices.

Run: python benchmarks/bench_2d.py [--quick]
"""

import argparse
import time

import numpy as np

import lisfem
from lisfem.lis import analytic
from lisfem.lis import reference
from lisfem.assembly.problem import Problem
from lisfem.solver.bordered import BorderedKKT
from lisfem.mesh import refine

D = np.radians
SYM = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15))


def accuracy_table(resolutions, oil):
    ex = reference.lis_2d_exact(*SYM.values(), droplet_area=1.0, oil_area=oil)
    print(f"symmetric case, droplet area 1, oil area {oil:g} (exact pressure ratio "
          f"{ex.pressure_ratio:.4f})")
    print(f"{'edges/iface':>11} {'vertices':>8} {'theta err deg':>13} {'dP_wg rel':>10} "
          f"{'dP_og rel':>10} {'Newton':>6} {'cold s':>7} {'warm s':>7}")
    for n in resolutions:
        s = lisfem.lis_droplet(**SYM, droplet_volume=1.0, oil_volume=oil, resolution=n)
        t0 = time.perf_counter()
        lisfem.minimize(s)
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        sol = lisfem.minimize(s)
        warm = time.perf_counter() - t0
        m = lisfem.measure_lis(sol)
        err = np.degrees(m.theta_app - analytic.theta_app(m.pressure_ratio, *SYM.values(), 1))
        print(f"{n:>11} {s.n_vertices:>8} {err:>13.3e} {m.dP_wg / ex.dP_wg - 1:>10.2e} "
              f"{m.dP_og / ex.dP_og - 1:>10.2e} {sol.nit:>6} {cold:>7.3f} {warm:>7.3f}")


def step_scaling(max_vertices):
    print("\nseconds per Newton step, warm: the kernels and the bordered KKT solve alone, and one")
    print("whole lisfem.newton iteration (set-up of the topology, spacing rows, least-norm")
    print("projector, line search) on a refined equilibrium")
    print(f"{'vertices':>8} {'linearise s':>11} {'KKT s':>8} {'newton(1) s':>11} {'per vertex us':>13}")
    s = lisfem.lis_droplet(**SYM, droplet_volume=1.0, oil_volume=2e-3, resolution=64)
    sol = lisfem.minimize(s)
    scene = sol.scene
    nu_b = np.array([sol.pressures["droplet"], sol.pressures["oil"]])
    while scene.n_vertices < 256:
        scene = refine(scene)
    while scene.n_vertices <= max_vertices:
        prob = Problem(scene)
        C = np.asarray(scene.vertices)
        nu_c = np.zeros(prob.m)
        prob.linearize(C, nu_b, nu_c)  # compile this shape
        reps = 3
        t0 = time.perf_counter()
        for _ in range(reps):
            lin = prob.linearize(C, nu_b, nu_c)
        t_lin = (time.perf_counter() - t0) / reps
        t0 = time.perf_counter()
        for _ in range(reps):
            kkt = BorderedKKT(lin.hess, lin.cons_jac, lin.volume_jac)
            kkt.solve(np.r_[-lin.grad, -lin.cons, -(lin.volumes - prob.targets)])
        t_kkt = (time.perf_counter() - t0) / reps
        press = dict(sol.pressures)
        lisfem.newton(scene, max_iter=1, pressures=press, check_stability=False)
        t0 = time.perf_counter()
        lisfem.newton(scene, max_iter=1, pressures=press, check_stability=False)
        t_it = time.perf_counter() - t0
        print(f"{scene.n_vertices:>8} {t_lin:>11.4f} {t_kkt:>8.4f} {t_it:>11.4f} "
              f"{1e6 * t_it / scene.n_vertices:>13.2f}")
        scene = refine(scene)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer resolutions, up to 16k vertices")
    ap.add_argument("--oil", type=float, default=2e-3, help="oil area (default 2e-3)")
    args = ap.parse_args(argv)
    res = [16, 32, 64, 128] if args.quick else [16, 32, 64, 128, 256, 512]
    accuracy_table(res, args.oil)
    step_scaling(16384 if args.quick else 100000)


if __name__ == "__main__":
    main()
