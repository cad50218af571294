"""A plain 3D sessile drop (no lubricant) with its contact line pinned on a tilted plate
(lisfem.exact.tilted_drop.pinned_tilted_drop): uphill and downhill contact angles against the
tilt, with error bars, for docs/forces.md.

The drop: sessile_drop("surface"), volume 1, Young's angle 90 deg, settled on the level plate
under G = 1 (density 1) on its 96-facet mesh; its contact line is then pinned on the circle of
its mean contact radius and the plate tilted. Each tilt is solved coarse to fine (96, 384,
1,536, 6,144 facets); the contact angles (per contact edge, its facet's angle: first order in
the mesh size) are printed per level, with the order-1 Richardson extrapolation over the last
three levels (lisfem.accuracy.extrapolation.richardson) and its observed order. On the level
plate the pinned drop is axisymmetric: the exact Young-Laplace drop of volume 1 and Bond number 1
with that contact radius (lisfem.exact.young_laplace, the Young angle found by Brent's method)
gives the exact angle, which the extrapolation is checked against (it misses it: the
extrapolation is no error bar yet, docs/forces.md).

Run: python benchmarks/tilt_pinned_3d.py [--alphas 0,10,20,30] (about 5 minutes per tilt)
"""

import argparse
import math

import numpy as np
from scipy.optimize import brentq

import lisfem
from lisfem.accuracy.extrapolation import richardson
from lisfem.exact.tilted_drop import contact_angles, pinned_tilted_drop, tilted_drop
from lisfem.exact.young_laplace import sessile_drop_gravity
from lisfem.solver.surface_driver import minimize


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--alphas", default="0,10,20,30")
    ap.add_argument("--refinements", type=int, default=3)
    args = ap.parse_args(argv)
    base = lisfem.minimize(lisfem.sessile_drop("surface", volume=1.0,
                                               theta_young=np.radians(90.0), resolution=1))
    level = lisfem.newton(tilted_drop(base.scene, alpha=0.0, gravity=1.0))
    if not (base.success and level.success):
        raise SystemExit(f"the level drop failed: {base.message} / {level.message}")
    print("| alpha | side | angle per level (deg) | order-1 extrapolation | its bar | observed "
          "order |")
    print("|---|---|---|---|---|---|")
    R = None
    for a in (float(x) for x in args.alphas.split(",")):
        sc = pinned_tilted_drop(level.scene, alpha=np.radians(a), gravity=1.0)
        R = sc.metadata["pinned_radius"]
        sol = minimize(sc, refinements=args.refinements)
        if not sol.success:
            print(f"| {a:g} | failed: {sol.message} |")
            continue
        ca = [contact_angles(s.scene) for s in sol.level_solutions]
        for k in ("uphill", "downhill"):
            v = np.degrees([c[k] for c in ca])
            r = richardson(v, 2, order=1)
            print(f"| {a:g} | {k} | {', '.join(f'{x:.3f}' for x in v)} | {r.extrapolated:.3f} | "
                  f"{r.extrapolated_error:.1e} | {r.order:.2f} |", flush=True)
    print("facets per level:", [lv["facets"] for lv in sol.levels])
    th = brentq(lambda t: sessile_drop_gravity("axisymmetric", volume=1.0, theta_young=t,
                                               bond=1.0).contact_radius - R, 0.5, 2.5,
                xtol=1e-14)
    print(f"pinned radius {R:.6f}; exact angle on the level plate (Young-Laplace) "
          f"{math.degrees(th):.4f} deg")


if __name__ == "__main__":
    main()
