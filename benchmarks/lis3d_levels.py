"""The 3D LIS droplet held in its meridian planes (lis_droplet("surface", meridians=True))
against the axisymmetric droplet: four levels (108 to 6,912 facets) and the cross-model check
with both error bars, for docs/surface-model.md ("The fourth level with meridians").

Each parameter set (``--sets``): ``fig3`` the paper's Fig. 3 angles (theta_o 40, theta_w =
theta_g = 160 deg, Cassie-Baxter 15 deg, droplet volume 1, oil volume 0.02); ``cb30`` the same
with Cassie-Baxter angles of 30 deg (``cb20``: 20 deg); ``oil01`` with oil volume 0.1. The surface droplet is
solved by ``lisfem.solve_with_error`` (levels by 1->4 refinement, Richardson in h^2, the second
step from five levels) with a target it cannot meet (1e-9: the levels are far from it, and it is above the solver's noise floor of 1e-10) and ``max_edges`` stopping it after the
fourth level; the reference is ``lis_droplet("axisymmetric", resolution=16)`` through
``solve_with_error(accuracy=1e-9)`` (its bars about 1e-9). Printed: each level's facets,
Newton iterations, seconds and values, then per quantity the surface estimate and its bar, the
axisymmetric value and its bar, their difference, the ratio (sum of the bars) / |difference|
(>= 1: the bars hold it; the claim needs it within about 3-5) and the estimator's own
asymptotic flag.

``--meridians contact`` solves ``lis_droplet("surface", meridians="contact")`` instead: only the
contact lines' vertices held in their meridian planes, every other vertex free, no flips
(docs/surface-model.md "Free vertices on four levels"); the spreads of both theta_app measures
around the triple line are printed per level with their ratios (level to level) and observed
orders ``log2`` of them.

Run: python benchmarks/lis3d_levels.py [--sets fig3,cb30,oil01] [--max-edges 20000]
[--meridians all|contact] [--ridge-edges 1]
(with the Gram solves of lisfem.assembly.gram the 6,912-facet level takes minutes, not hours)
"""

import argparse
import math
import time

import lisfem
from lisfem.lis.measure_surface import measure_lis_surface

D = math.radians
BASE = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15),
            theta_og_cb=D(15), droplet_volume=1.0, oil_volume=0.02)
SETS = {"fig3": {}, "cb30": dict(theta_ow_cb=D(30), theta_og_cb=D(30)),
        "cb20": dict(theta_ow_cb=D(20), theta_og_cb=D(20)),
        "oil01": dict(oil_volume=0.1)}
#: surface measure -> axisymmetric measure (angles in radians in both)
NAMES = {"energy": "energy", "pressure_droplet": "pressure_droplet",
         "pressure_oil": "pressure_oil", "theta_app": "theta_app", "h": "h", "r": "r",
         "a": "a", "b": "b", "theta_app_force": "theta_app"}


def measure(sol):
    return measure_lis_surface(sol).scalars()      # with theta_app_force (the force balance)


def run(tag, max_edges, meridians=True, ridge_edges=1):
    kw = {**BASE, **SETS[tag]}
    t0 = time.perf_counter()
    ax = lisfem.solve_with_error(lisfem.lis_droplet("axisymmetric", **kw, resolution=16),
                                 accuracy=1e-9)
    print(f"## {tag}: axisymmetric reference {time.perf_counter() - t0:.0f} s, "
          f"success {ax.solution.success}", flush=True)
    t0 = time.perf_counter()
    est = lisfem.solve_with_error(lisfem.lis_droplet("surface", **kw, meridians=meridians,
                                                     ridge_edges=ridge_edges),
                                  accuracy=1e-9, max_edges=max_edges, measure=measure,
                                  levels=4)
    sol = est.solution
    print(f"surface: {time.perf_counter() - t0:.0f} s, success {sol.success} "
          f"({sol.message}); stop: {est.reason}", flush=True)
    if not sol.success:            # the first pass failed: its levels, no estimates
        for lv, ls in zip(sol.levels, sol.level_solutions):
            print(f"level of {lv['facets']} facets: converged {ls.success}, {lv['nit']} Newton "
                  f"iterations, energy {ls.energy:.10g}, residual {float(ls.residual):.1e}, "
                  f"negative eigenvalues {lv.get('negative_eigenvalues')}", flush=True)
        return False
    print("| facets | Newton its | seconds | neg. eig. | residual | " + " | ".join(NAMES) +
          " | theta_app spread (rad) | lowest z |")
    print("|" + "---:|" * (len(NAMES) + 7))
    for k, ls in enumerate(sol.level_solutions):
        lv = dict(measure(ls), energy=ls.energy, **{f"pressure_{b}": p
                                                    for b, p in ls.pressures.items()})
        h = est.history[k]
        neg = sol.levels[k].get("negative_eigenvalues")
        vals = " | ".join(f"{lv[n]:.10g}" for n in NAMES)
        print(f"| {h['facets']} | {h['nit']} | {h['seconds']:.0f} | {neg} | "
              f"{float(ls.residual):.1e} | {vals} | {lv['theta_app_spread']:.2e} | "
              f"{lv['lowest_z']:.4f} |", flush=True)
    print("min reduced eigenvalue (finest level):", sol.min_reduced_eigenvalue)
    for key in ("theta_app_spread", "theta_app_force_spread"):
        sp = [measure(ls)[key] for ls in sol.level_solutions]
        rat = [a / b if b else math.inf for a, b in zip(sp[:-1], sp[1:])]
        print(f"{key}: " + ", ".join(f"{v:.3e}" for v in sp) + "; ratios "
              + ", ".join(f"{q:.2f}" for q in rat) + "; orders "
              + ", ".join(f"{math.log2(q):.2f}" if 0 < q < math.inf else "-" for q in rat))
    print("| quantity | surface | bar | axisymmetric | bar | difference | bars / |diff| | "
          "asymptotic |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for n, m in NAMES.items():
        b, e = est.best(n), est.error(n)
        a, ea = ax.best(m), ax.error(m)
        d = b - a
        ratio = (e + ea) / abs(d) if d else math.inf
        print(f"| {n} | {b:.10g} | {e:.2e} | {a:.10g} | {ea:.1e} | {d:.2e} | {ratio:.2f} | "
              f"{est.asymptotic.get(n)} |", flush=True)
    return True


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sets", default="fig3,cb30,oil01")
    ap.add_argument("--max-edges", type=int, default=20000)
    ap.add_argument("--meridians", choices=("all", "contact"), default="all")
    ap.add_argument("--ridge-edges", type=int, default=1)
    args = ap.parse_args(argv)
    failed = [tag for tag in args.sets.split(",")
              if not run(tag, args.max_edges, True if args.meridians == "all" else "contact",
                         args.ridge_edges)]
    if failed:
        raise SystemExit(f"lis3d_levels: the surface solve failed for {', '.join(failed)}")


if __name__ == "__main__":
    main()
