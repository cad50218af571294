"""Uphill and downhill apparent angles and ridge heights of the 3D LIS drop (surface model)
against the tilt, at the paper's Fig. 3 angles (lisfem.lis.tilted_surface): the table and
figure of docs/forces.md ("The 3D LIS drop on a tilted plate").

The scene: droplet volume 1, oil (ridge) volume 0.02, G = 1, both densities 1, vertices in
their meridian planes (12 azimuths, 3 cap rings, 1 ridge ring: 108, 432, 1,728 facets). Each
tilt is solved from the builder's start by lisfem.solve_with_error (three levels) with
measure_tilted_surface; per level the measures and the held centroid's multiplier f (against
the total weight along the slope W) are written to the JSON file after every tilt (a long run
keeps what it has). Prints a Markdown table of the best values and bars.

Run: python benchmarks/tilt_sweep_3d.py [--alphas 0 15 30] [--json out.json]
         [--png docs/figures/tilt_sweep_3d.png]
     python benchmarks/tilt_sweep_3d.py --plot-only --json out.json   (the figure from a run)
"""

import argparse
import json
import math
import time

import numpy as np

import lisfem
from lisfem.accuracy.noise import measured_values
from lisfem.solver import surface_driver
from lisfem.lis.pair_force import PAPER
from lisfem.lis.tilted_surface import SIDES, lis_droplet_tilted_surface, \
    measure_tilted_surface, total_weight_along_slope_surface

SCENE = dict(oil_volume=0.02, gravity=1.0, droplet_density=1.0, oil_density=1.0)
NAMES = tuple(f"{q}_{s}" for q in ("theta_app", "h", "r", "a", "b") for s in SIDES) \
    + ("dtheta_app", "dh", "energy", "pressure_droplet", "pressure_oil", "pressure_hold")


def point(alpha, levels=3):
    """One tilt: ``levels`` levels; with three, lisfem.solve_with_error's best values and bars,
    with fewer, lisfem.minimize's levels only (no bars)."""
    s = lis_droplet_tilted_surface(**PAPER, **SCENE, alpha=alpha)
    t = time.perf_counter()
    W = total_weight_along_slope_surface(s)
    if levels < 3:
        sol = surface_driver.minimize(s, refinements=levels - 1)
        lv = [dict(facets=x.scene.n_facets, nit=int(x.nit), residual=float(x.residual),
                   success=bool(x.success), f=float(x.pressures["hold"]),
                   measures=dict(measured_values(x, measure_tilted_surface)))
              for x in sol.level_solutions]
        return dict(alpha=float(alpha), success=bool(sol.success), message=str(sol.message),
                    weight=W, seconds=time.perf_counter() - t, levels=lv, best={}, error={})
    e = lisfem.solve_with_error(s, measure=measure_tilted_surface)
    levels = [dict(facets=sol.scene.n_facets, nit=int(sol.nit), residual=float(sol.residual),
                   success=bool(sol.success), f=float(sol.pressures["hold"]),
                   measures={k: float(v) for k, v in lm.items()})
              for sol, lm in zip(e.solution.level_solutions, e.level_measures)]
    ok = bool(e.success)
    return dict(alpha=float(alpha), success=ok, message=str(e.solution.message), weight=W,
                seconds=time.perf_counter() - t, levels=levels,
                best={k: float(e.best(k)) for k in NAMES} if ok else {},
                error={k: float(e.error(k)) for k in NAMES} if ok else {})


def table(points):
    print("| alpha | f/W - 1 per level | theta_down | err | theta_up | err | h_down | err | "
          "h_up | err |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for p in points:
        if not p["success"]:
            print(f"| {math.degrees(p['alpha']):g} | failed: {p['message']} |")
            continue
        rel = ", ".join("-" if p["weight"] == 0 else f"{lv['f'] / p['weight'] - 1:.1e}"
                        for lv in p["levels"])
        if not p["best"]:          # fewer than three levels: each level's values, no bars
            for lv in p["levels"]:
                m = lv["measures"]
                print(f"| {math.degrees(p['alpha']):g} ({lv['facets']} facets) | "
                      f"{lv['f'] / p['weight'] - 1 if p['weight'] else 0:.1e} | "
                      f"{math.degrees(m['theta_app_down']):.4f} | - | "
                      f"{math.degrees(m['theta_app_up']):.4f} | - | {m['h_down']:.5f} | - | "
                      f"{m['h_up']:.5f} | - |")
            continue
        b, r = p["best"], p["error"]
        print(f"| {math.degrees(p['alpha']):g} | {rel} | {math.degrees(b['theta_app_down']):.4f}"
              f" | {math.degrees(r['theta_app_down']):.1e} | "
              f"{math.degrees(b['theta_app_up']):.4f} | {math.degrees(r['theta_app_up']):.1e} | "
              f"{b['h_down']:.5f} | {r['h_down']:.1e} | {b['h_up']:.5f} | {r['h_up']:.1e} |")


def plot(points, path, dpi=150):
    """The apparent angles (a) and ridge heights (b) per level against the tilt, in lisfem's
    style; the extrapolated values with their bars where every point has them."""
    from lisfem.io.figure_style import colors, figure_style, new_figure, save_figure

    pts = [p for p in points if p["success"]]
    deg = np.degrees([p["alpha"] for p in pts])
    with figure_style():
        fig = new_figure(7.0, 2.9, dpi)
        ax = fig.subplots(1, 2)
        c = colors(2)
        for j, (s, word) in enumerate((("down", "downhill"), ("up", "uphill"))):
            for k, (q, scale) in enumerate(((f"theta_app_{s}", 180 / math.pi), (f"h_{s}", 1.0))):
                nl = min(len(p["levels"]) for p in pts)
                for lv, (mark, line) in zip(range(nl), (("v", ":"), ("^", "--"), ("s", "-"))):
                    ax[k].plot(deg, [scale * p["levels"][lv]["measures"][q] for p in pts],
                               mark + line, color=c[j], ms=3.0, mfc="none", lw=0.8,
                               label=f"{word}, {pts[0]['levels'][lv]['facets']} facets")
                if all(p["best"] for p in pts):
                    ax[k].errorbar(deg, [scale * p["best"][q] for p in pts],
                                   [scale * p["error"][q] for p in pts], fmt="o-",
                                   color=c[j], ms=3.2, lw=0.9, capsize=1.5,
                                   label=f"{word}, extrapolated")
        ax[0].set_xlabel(r"tilt $\alpha$ (deg)")
        ax[0].set_ylabel(r"apparent angle $\theta_{app}$ (deg)")
        ax[0].set_title("(a) apparent angles, mirror plane")
        ax[0].legend(fontsize=5.5, loc="best")
        ax[1].set_xlabel(r"tilt $\alpha$ (deg)")
        ax[1].set_ylabel("ridge height $h$ (triple line)")
        ax[1].set_title("(b) ridge heights")
        fig.tight_layout()
    save_figure(fig, path, dpi=dpi)
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--alphas", type=float, nargs="+", default=[0.0, 15.0, 30.0],
                    help="tilts in degrees")
    ap.add_argument("--json", default=None)
    ap.add_argument("--png", default=None)
    ap.add_argument("--levels", type=int, default=3, help="levels per tilt (3: with bars)")
    ap.add_argument("--plot-only", action="store_true")
    args = ap.parse_args(argv)
    if args.plot_only:
        with open(args.json) as fh:
            points = json.load(fh)
    else:
        points = []
        for a in args.alphas:
            points.append(point(math.radians(a), args.levels))
            if args.json:
                with open(args.json, "w") as fh:
                    json.dump(points, fh, indent=1)
            print(f"alpha {a:g} deg: {points[-1]['success']} in {points[-1]['seconds']:.0f} s",
                  flush=True)
    table(points)
    if args.png:
        plot(points, args.png)


if __name__ == "__main__":
    main()
