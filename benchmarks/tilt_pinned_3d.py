"""A plain 3D sessile drop (no lubricant) with its contact line pinned on a tilted plate
(lisfem.exact.tilted_drop.pinned_tilted_drop): uphill and downhill contact angles against the
tilt, with error bars, for docs/forces.md.

The drop: sessile_drop("surface"), volume 1, Young's angle 90 deg, settled on the level plate
under G = 1 (density 1) on its 96-facet mesh; its contact line is then pinned on the circle of
its mean contact radius and the plate tilted. Each tilt is solved coarse to fine (96, 384,
1,536, 6,144 facets) by lisfem.solve_with_error with the measure
lisfem.exact.tilted_drop.pinned_angles: the uphill and downhill angles from the discrete force
balance at the contact vertices of largest and smallest x (second order in the mesh size,
lisfem.exact.surface_contact_angle), each with the loop's error bar, beside the facet angles
(first order) of the finest level. On the level plate the pinned drop is axisymmetric: the
exact Young-Laplace drop of volume 1 and Bond number 1 with that contact radius
(lisfem.exact.young_laplace, the Young angle found by Brent's method) gives the exact angle,
which the bars are checked against.

Run: python benchmarks/tilt_pinned_3d.py [--alphas 0,10,20,30] [--refinements 3] (about 5 minutes per tilt;
docs/forces.md has 5, 10, 15 and 20 deg, and a fifth level at 10 deg)
"""

import argparse
import math
from dataclasses import replace

import numpy as np
from scipy.optimize import brentq

import lisfem
from lisfem.exact.tilted_drop import contact_angles, pinned_angles, pinned_tilted_drop, tilted_drop
from lisfem.exact.young_laplace import sessile_drop_gravity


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
    print("| alpha | side | force angle per level (deg) | best | its bar | facet angle, finest |")
    print("|---|---|---|---|---|---|")
    R = None
    for a in (float(x) for x in args.alphas.split(",")):
        sc = pinned_tilted_drop(level.scene, alpha=np.radians(a), gravity=1.0)
        R = sc.metadata["pinned_radius"]
        est = lisfem.solve_with_error(
            replace(sc, metadata=dict(sc.metadata, refinements=args.refinements)),
            measure=pinned_angles)
        sol = est.solution
        if not sol.success:
            print(f"| {a:g} | failed: {sol.message} |")
            continue
        fa = contact_angles(sol.level_solutions[-1].scene)
        for k in ("uphill", "downhill"):
            v = [math.degrees(pinned_angles(s)[f"theta_{k}"]) for s in sol.level_solutions]
            print(f"| {a:g} | {k} | {', '.join(f'{x:.4f}' for x in v)} | "
                  f"{math.degrees(est.best(f'theta_{k}')):.4f} | "
                  f"{math.degrees(est.error(f'theta_{k}')):.1e} | "
                  f"{math.degrees(fa[k]):.3f} |", flush=True)
    print("facets per level:", [lv["facets"] for lv in est.solution.levels])
    th = brentq(lambda t: sessile_drop_gravity("axisymmetric", volume=1.0, theta_young=t,
                                               bond=1.0).contact_radius - R, 0.5, 2.5,
                xtol=1e-14)
    print(f"pinned radius {R:.6f}; exact angle on the level plate (Young-Laplace) "
          f"{math.degrees(th):.4f} deg")


if __name__ == "__main__":
    main()
