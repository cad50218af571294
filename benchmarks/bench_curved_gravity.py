"""Accuracy versus time with gravity: straight edges against circular arcs (issue 25).

A sessile drop at Bond number ``density g / tension = 2`` (volume 1, Young angle 120 deg) in the
2D string model and the axisymmetric model (``lisfem.exact.catalogue.sessile_drop(gravity=2,
element=...)``), and a pendant drop below a ring of radius 1 at Bond number 1 (volume 1;
``lisfem.exact.catalogue.pendant_drop`` where it exists, its arcs resampled from twice as many straight
edges). One row per element and resolution (edges or arcs on the curve): unknowns,
the errors of the energy and the pressure against the exact drop, each with its observed order
(log2 of the ratio to the previous row's error: each row doubles the resolution; expect 2 for
straight edges, 4 for arcs), Newton iterations, seconds cold (first solve of these shapes,
compilation included) and warm.

The exact drop: the Young-Laplace equation with gravity shot from the apex
(``lisfem.exact.young_laplace.sessile_drop_gravity``) where that module exists; otherwise the
Richardson limit of the arcs' three finest rows (order 4), which the table then checks against
the straight edges' limit (order 2): two independent discretisations. Times are printed, never
asserted. bench_curved.py and bench_curved_axi.py print this table for their model.

Run: python benchmarks/bench_curved_gravity.py [--quick] [--model string|axisymmetric]
"""

import argparse
import math
import time

import numpy as np

import lisfem
from lisfem.assembly.problem import Problem
from lisfem.exact.catalogue import sessile_drop

BOND, THETA, VOLUME = 2.0, math.radians(120.0), 1.0
PENDANT_BOND = 1.0      # rho g R^2 / gamma, ring radius 1


def _build(model, element, n, drop="sessile"):
    if drop == "sessile":
        return sessile_drop(model, volume=VOLUME, theta_young=THETA, gravity=BOND,
                            element=element, resolution=n)
    from lisfem.exact.catalogue import pendant_drop
    from lisfem.mesh import chain_edge_counts, with_element
    lin = pendant_drop(model, bond=PENDANT_BOND, volume=VOLUME,
                       resolution=2 * n if element == "arc" else n)
    return with_element(lin, element, [n] * len(chain_edge_counts(lin))) if element == "arc" \
        else lin


def _solve(model, element, n, drop="sessile"):
    s = _build(model, element, n, drop)
    t0 = time.perf_counter()
    lisfem.minimize(s, tol=1e-13)
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    sol = lisfem.minimize(s, tol=1e-13)
    return sol, cold, time.perf_counter() - t0


def exact(model, drop="sessile"):
    """``(energy, pressure, source)`` of the exact drop (half scene's energy in 2D), or None."""
    try:
        from lisfem.exact import young_laplace
    except ImportError:
        return None
    if drop == "sessile":
        ref = young_laplace.sessile_drop_gravity(model, volume=VOLUME, theta_young=THETA,
                                                 bond=BOND)
    else:
        ref = young_laplace.pendant_drop_exact(model, bond=PENDANT_BOND, volume=VOLUME)
    half = 0.5 if model == "string" else 1.0
    return half * ref.energy, ref.pressure, f"lisfem.exact.young_laplace ({drop})"


def _limit(vals):
    v = np.asarray(vals)
    d1, d2 = v[-2] - v[-3], v[-1] - v[-2]
    p = math.log2(abs(d1 / d2))
    return v[-1] + d2 / (2 ** p - 1), abs(d2) / (2 ** p - 1), p


def gravity_table(model, quick=False, drop="sessile"):
    linear = (32, 64, 128) if quick else (32, 64, 128, 256, 512)
    arcs = ((2, 4, 8) if model == "axisymmetric" else (1, 2, 4)) if quick else \
        ((2, 4, 8, 16, 32) if model == "axisymmetric" else (1, 2, 4, 8, 16))
    if drop == "pendant":
        try:
            from lisfem.exact.catalogue import (pendant_drop)  # noqa: F401  (another engineer's builder)
        except ImportError:
            print(f"\n{model} pendant drop: no lisfem.exact.catalogue.pendant_drop here; skipped")
            return
    runs = {el: [(n, *_solve(model, el, n, drop)) for n in ns]
            for el, ns in (("linear", linear), ("arc", arcs))}
    ref = exact(model, drop)
    lims = {el: [_limit([r[1].energy for r in rs[-3:]]), _limit([r[1].pressures["drop"]
                                                                  for r in rs[-3:]])]
            for el, rs in runs.items()}
    if ref is None:
        E, P = lims["arc"][0][0], lims["arc"][1][0]
        src = "Richardson limit of the arcs' three finest rows"
    else:
        E, P, src = ref
    what = (f"sessile drop with gravity: Bond {BOND:g}, volume {VOLUME:g}, Young angle 120 deg"
            if drop == "sessile" else f"pendant drop below a ring of radius 1: Bond "
            f"{PENDANT_BOND:g}, volume {VOLUME:g}")
    print(f"\n{model} {what}; exact: {src}: energy {E:.13g}, pressure {P:.13g}")
    print(f"{'element':>7} {'n':>5} {'unknowns':>8} {'energy err':>10} {'order':>5} "
          f"{'P rel err':>10} {'order':>5} {'Newton':>6} {'cold s':>7} {'warm s':>7}")
    for el, rs in runs.items():
        prev = None
        for n, sol, cold, warm in rs:
            eE, eP = abs(sol.energy - E), abs(sol.pressures["drop"] / P - 1)
            oE = f"{math.log2(prev[0] / eE):5.2f}" if prev and eE > 0 else f"{'':>5}"
            oP = f"{math.log2(prev[1] / eP):5.2f}" if prev and eP > 0 else f"{'':>5}"
            print(f"{el:>7} {n:>5} {Problem(sol.scene).n:>8} {eE:>10.2e} {oE} {eP:>10.2e} {oP} "
                  f"{sol.nit:>6} {cold:>7.3f} {warm:>7.3f}")
            prev = (eE, eP)
    (le, lee, lpe), (lp, lpp, lpo) = lims["linear"]
    print(f"  straight edges' Richardson limit (order {lpe:.2f}): energy {le:.13g} "
          f"(est. error {lee:.1e}), pressure {lp:.13g} (est. error {lpp:.1e}); "
          f"differences from the exact: {abs(le - E):.1e}, {abs(lp - P):.1e}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer resolutions")
    ap.add_argument("--model", choices=("string", "axisymmetric"), default=None)
    args = ap.parse_args()
    for model in (args.model,) if args.model else ("string", "axisymmetric"):
        for drop in ("sessile", "pendant"):
            gravity_table(model, args.quick, drop)


if __name__ == "__main__":
    main()
