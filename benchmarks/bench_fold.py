"""The pendant drop's largest volume (the fold) by pseudo-arclength continuation, against the
shooting reference.

For Bond numbers 1, 2 and 4 (ring radius 1, axisymmetric model), ``lisfem.sweep(pendant_drop,
"volume", [0.8 V*, 1.2 V*], method="arclength")`` follows the branch through its fold on
``--resolution`` edges (and on 1/2 and 1/4 of it for the error estimate). The table shows the
fold's value with its estimated error, the exact largest volume from
:func:`lisfem.exact.young_laplace.pendant_drop_fold` (Young-Laplace shooting, independent of the
solver), whether the estimate covers the difference, and the smallest eigenvalue of the reduced
Hessian at the branch points just before and just after the fold (its sign change).

Usage: ``python benchmarks/bench_fold.py [--resolution 64]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--bonds", default="1,2,4")
    args = ap.parse_args()
    import lisfem
    from lisfem.exact import young_laplace as yl
    print(f"pendant drop, axisymmetric, ring radius 1, {args.resolution} edges (levels "
          f"{args.resolution // 4}, {args.resolution // 2}, {args.resolution})")
    print(f"{'Bond':>5} {'V_fold lisfem':>15} {'est. error':>10} {'V_max shooting':>15} "
          f"{'|diff|':>9} {'covered':>7} {'min eig before':>14} {'min eig after':>14} "
          f"{'points':>6} {'seconds':>7}")
    for bond in (float(b) for b in args.bonds.split(",")):
        exact = yl.pendant_drop_fold("axisymmetric", bond=bond).volume
        t0 = time.perf_counter()
        res = lisfem.sweep(lisfem.pendant_drop, "volume", [0.8 * exact, 1.2 * exact],
                           fixed=dict(model="axisymmetric", bond=bond,
                                      resolution=args.resolution), method="arclength")
        secs = time.perf_counter() - t0
        if not res.folds:
            print(f"{bond:>5g}  no fold found ({len(res.rows)} points)")
            continue
        f = res.folds[0]
        v = res.column("volume")
        eig = res.column("min_eigenvalue")
        k = int(np.argmax(v))
        diff = abs(f.value - exact)
        print(f"{bond:>5g} {f.value:>15.10f} {f.error:>10.2e} {exact:>15.10f} {diff:>9.2e} "
              f"{str(diff <= f.error):>7} {eig[k - 1]:>14.4e} {eig[k + 1]:>14.4e} "
              f"{len(res.rows):>6} {secs:>7.1f}")
        print("      fold by level: " + ", ".join(f"{n} edges {x:.8f}" for n, x in
                                                  zip(f.edges, f.levels)))


if __name__ == "__main__":
    main()
