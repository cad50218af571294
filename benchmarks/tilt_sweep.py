"""Uphill and downhill apparent angles and ridge heights of a 2D LIS drop against the tilt, at
the paper's Fig. 3 angles (lisfem.lis.tilt_sweep): the tables and figure of docs/forces.md.

Three sweeps (G = 1, both densities 1, one ridge's area 0.01; coarse 8 edges per ridge
interface refined three times, levels up to 64): alpha = 0, 5, ..., 40 deg with the held
centroid and the oil shared by both ridges (the study), the same with weightless oil
(oil_density = 0: equal angles, the check), and alpha = 0, 0.5, ... deg with the inner contacts
pinned where the level drop has them (hysteresis), until the drop would advance past a pin.
Prints a Markdown table per sweep (the multiplier f against the weight W along the slope, the
angles, ridge heights and ridge areas with their error bars) and writes the figure.

Run: python benchmarks/tilt_sweep.py [--png docs/figures/tilt_sweep.png] [--json out.json]
"""

import argparse
import json

import numpy as np

from lisfem.lis.tilt_sweep import plot_tilt, tilt_sweep


def table(title, sw):
    print(f"\n### {title}\n")
    print("| alpha | f | f/W - 1 | theta_down | err | theta_up | err | h_down | err | h_up | "
          "err | oil_down | oil_up |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for p in sw.points:
        d = {k: np.degrees(p.best(f"theta_app_{k}")) for k in ("down", "up")}
        de = {k: np.degrees(p.error(f"theta_app_{k}")) for k in ("down", "up")}
        f = "-" if p.force is None else f"{p.force:.12f}"
        rel = "-" if p.force is None or p.weight == 0 else f"{p.force / p.weight - 1:.1e}"
        print(f"| {np.degrees(p.alpha):g} | {f} | {rel} | {d['down']:.4f} | {de['down']:.1e} | "
              f"{d['up']:.4f} | {de['up']:.1e} | {p.best('h_down'):.5f} | "
              f"{p.error('h_down'):.1e} | {p.best('h_up'):.5f} | {p.error('h_up'):.1e} | "
              f"{p.best('oil_down'):.5f} | {p.best('oil_up'):.5f} |")
    for why in sw.stopped:
        print("stopped:", why)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--png", default="docs/figures/tilt_sweep.png")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    alphas = np.radians(np.arange(0.0, 40.1, 5.0))
    held = tilt_sweep(alphas, refinements=3)
    light = tilt_sweep(alphas, oil_density=0.0, refinements=3)
    pinned = tilt_sweep(np.radians(np.arange(0.0, 5.01, 0.5)), pinned=True, refinements=3)
    table("held centroid, heavy oil (rho_o = 1)", held)
    table("held centroid, weightless oil (rho_o = 0)", light)
    table("pinned inner contacts (rho_o = 1)", pinned)
    plot_tilt([("held centroid", held), ("held, weightless oil", light),
               ("pinned inner contacts", pinned)], args.png)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({k: [dict(alpha=p.alpha, values=p.values, errors=p.errors,
                                force=p.force, weight=p.weight) for p in sw.points]
                       for k, sw in (("held", held), ("light", light), ("pinned", pinned))},
                      fh, indent=1)


if __name__ == "__main__":
    main()
