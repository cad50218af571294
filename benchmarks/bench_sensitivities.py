"""Exact sensitivities against finite differences of re-solved equilibria, and seconds per fit.

The 2D LIS droplet (theta_o = 40, theta_w = theta_g = 160, CB 15 deg, oil area 2e-3), straight
edges: 10 quantities (energy, both pressures, theta_app, h, r, a, b, r_wg, the pressure ratio)
differentiated with respect to 5 parameters (theta_w with theta_g = 2 pi - theta_o - theta_w,
both CB angles, both volumes):

* ``sensitivities``: one KKT factorisation at the equilibrium, one back-substitution per
  parameter, the quantities' exact gradients (warm: the measure's kernel compiled); through
  the builder (``dF/dp`` by the fallback central difference, the scene rebuilt 10 times) and
  with the scene's declared parameters (exact ``dF/dp``; theta_o in place of the pair);
* ``finite differences``: 10 re-solves (p +/- h for each parameter, Newton on the same mesh from
  the equilibrium, the cheapest re-solve there is), h = 1e-4 |p|.

The accuracy column is the largest relative difference from the exact 2D construction's
derivatives (a five-point difference of :func:`lisfem.lis.reference.lis_2d_exact`), at the
resolution of the mesh (so it includes the discretisation error, the same for both) and for
arcs (exact in 2D). Seconds: medians of 7 warm calls and of 3 runs of the 10 re-solves (the
machine is shared). Then the seconds per fit (theta_app and h measured, oil volume and one CB
angle free, from 50% / 5 deg off). Run: ``python benchmarks/bench_sensitivities.py [--quick]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

import lisfem
from lisfem.lis.reference import lis_2d_exact
from lisfem.solver.sensitivity import parameter_model, sensitivities, transplant

d = np.radians
BASE = dict(theta_w=d(160), theta_ow_cb=d(15), theta_og_cb=d(15), droplet_volume=1.0,
            oil_volume=2e-3)
THETA_O = d(40)
QUANTITIES = (("energy", "energy"), ("pressure_droplet", "dP_wg"), ("pressure_oil", "dP_og"),
              ("theta_app", "theta_app"), ("h", "h"), ("r", "r"), ("a", "a"), ("b", "b"),
              ("r_wg", "r_wg"), ("pressure_ratio", "pressure_ratio"))


def builder(resolution, element):
    def build(theta_w, theta_ow_cb, theta_og_cb, droplet_volume, oil_volume):
        return lisfem.lis_droplet("string", theta_o=THETA_O, theta_w=theta_w,
                                  theta_g=2 * math.pi - THETA_O - theta_w,
                                  theta_ow_cb=theta_ow_cb, theta_og_cb=theta_og_cb,
                                  droplet_volume=droplet_volume, oil_volume=oil_volume,
                                  resolution=resolution, element=element)
    return build


def exact_derivatives():
    out = {}
    for p in BASE:
        h = 1e-3 * BASE[p]
        vals = []
        for k in (-2, -1, 1, 2):
            a = dict(BASE)
            a[p] += k * h
            vals.append(lis_2d_exact(THETA_O, a["theta_w"], 2 * math.pi - THETA_O - a["theta_w"],
                                     a["theta_ow_cb"], a["theta_og_cb"], a["droplet_volume"],
                                     a["oil_volume"]))
        for q, f in QUANTITIES:
            v = [getattr(x, f) for x in vals]
            out[(q, p)] = (v[0] - 8 * v[1] + 8 * v[2] - v[3]) / (12 * h)
    return out


def measured(sol):
    m = lisfem.measure_lis(sol).asdict()
    m["energy"] = sol.energy
    m.update({f"pressure_{b}": v for b, v in sol.pressures.items()})
    return m


#: timing repeats (medians: the machine is shared): warm sensitivities, the 10 re-solves
REPEATS, FD_REPEATS = 7, 3


def _median_seconds(fn, repeats):
    """The median wall time of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench(resolution, element, exact, rows):
    build = builder(resolution, element)
    sol = lisfem.minimize(build(**BASE))
    names = [q for q, _ in QUANTITIES]
    t0 = time.perf_counter()
    sens = sensitivities(sol, list(BASE), builder=build, params=BASE, quantities=names)
    cold = time.perf_counter() - t0
    warm = _median_seconds(lambda: sensitivities(sol, list(BASE), builder=build, params=BASE,
                                                 quantities=names), REPEATS)
    sens = sensitivities(sol, list(BASE), builder=build, params=BASE, quantities=names)
    model = parameter_model(sol.scene, build, BASE)

    def differences():
        fd = {}
        for p in BASE:
            h = 1e-4 * BASE[p]
            ms = []
            for s in (-1, 1):
                v = dict(BASE)
                v[p] += s * h
                re = lisfem.newton(transplant(sol.scene, model.build(v)),
                                   pressures=dict(sol.pressures), tol=1e-13)
                ms.append(measured(re))
            for q in names:
                fd[(q, p)] = (ms[1][q] - ms[0][q]) / (2 * h)
        return fd

    fd = differences()
    t_fd = _median_seconds(differences, FD_REPEATS)

    def worst(get):
        return max(abs(get(k) - exact[k]) / abs(exact[k]) for k in exact)

    label = f"{element} {resolution or ''}".strip()
    rows.append((label, "sensitivities (builder)", warm, cold,
                 worst(lambda k: sens[k[0]][k[1]])))
    rows.append((label, "10 re-solves (FD)", t_fd, math.nan, worst(lambda k: fd[k])))
    # the scene's declared parameters (exact dF/dp): theta_o alone in place of the Neumann pair
    # (no exact reference for that: the other four are compared with the re-solves' differences)
    declared = ["theta_o", "theta_ow_cb", "theta_og_cb", "droplet_volume", "oil_volume"]
    ex = sensitivities(sol, declared, quantities=names)
    t_ex = _median_seconds(lambda: sensitivities(sol, declared, quantities=names), REPEATS)
    from lisfem.model.parameters import with_parameters
    gap = 0.0
    for p in declared[1:]:   # theta_o alone: its re-solves have no consistent Neumann angles
        # for measure_lis's predictions, so it is timed, not compared
        h = 1e-4 * sol.scene.parameters[p]
        ms = [measured(lisfem.newton(with_parameters(sol.scene, **{p: sol.scene.parameters[p]
                                                                   + s * h}),
                                     pressures=dict(sol.pressures), tol=1e-13))
              for s in (-1, 1)]
        for q in names:
            f = (ms[1][q] - ms[0][q]) / (2 * h)
            gap = max(gap, abs(ex[q][p] - f) / max(abs(f), 1e-300))
    rows.append((label, "sensitivities (declared)", t_ex, math.nan, gap))


def bench_fit(resolution, element, rows):
    fixed = dict(model="string", theta_o=THETA_O, theta_w=d(160), theta_g=d(160),
                 theta_og_cb=d(15), droplet_volume=1.0, element=element, resolution=resolution)
    ref = lis_2d_exact(THETA_O, d(160), d(160), d(15), d(15), 1.0, 2e-3)
    data = {"theta_app": (ref.theta_app, 1e-4), "h": (ref.h, 1e-4)}
    free = dict(oil_volume=3e-3, theta_ow_cb=d(20))
    lisfem.fit(lisfem.lis_droplet, data, free, fixed)          # warm the kernels
    t0 = time.perf_counter()
    res = lisfem.fit(lisfem.lis_droplet, data, free, fixed)
    secs = time.perf_counter() - t0
    err = max(abs(res.params["oil_volume"] / 2e-3 - 1), abs(res.params["theta_ow_cb"] / d(15) - 1))
    rows.append((f"{element} {resolution or ''}".strip(), f"fit ({res.nfev} equilibria)", secs,
                 math.nan, err))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="arcs and 64 edges only")
    args = ap.parse_args(argv)
    exact = exact_derivatives()
    rows = []
    cases = [(None, "arc"), (64, "linear")] + ([] if args.quick else [(256, "linear")])
    for res, el in cases:
        bench(res, el, exact, rows)
    for res, el in cases[:2]:
        bench_fit(res, el, rows)
    print("10 quantities x 5 parameters, 2D LIS droplet (accuracy: largest relative difference "
          "from the exact construction's derivatives; 'declared': from the re-solves' "
          "differences; fits: from the true parameters)")
    print(f"{'mesh':<12} {'method':<24} {'seconds':>9} {'cold s':>8} {'accuracy':>10}")
    for label, method, s, c, acc in rows:
        cs = "" if math.isnan(c) else f"{c:8.2f}"
        print(f"{label:<12} {method:<24} {s:9.3f} {cs:>8} {acc:10.2e}")


if __name__ == "__main__":
    main()
