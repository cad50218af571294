"""Uphill and downhill apparent angles and ridge heights of the 3D LIS drop (surface model)
against the tilt, at the paper's Fig. 3 angles, with error bars from the levels
(lisfem.lis.tilt_sweep_surface): the table and figure of docs/forces.md ("The 3D LIS drop on a
tilted plate").

The scene: droplet volume 1, oil (ridge) volume 0.02, G = 1, both densities 1, 12 azimuths,
3 cap rings, 1 ridge ring (108, 432, 1,728, 6,912 facets with --levels 4: the held centroid's
block bordered, lisfem.solver.low_rank). Each tilt: released_levels (the meridian
state per level, from the builder's start, refined by the meridian rule; --release also
releases each level and gauges its zero modes: f = W, the strict-minimum test; it converges on
the first two levels only); every level also prints its held centroid's multiplier with the
meridian planes moving with the drop (f = W to round-off) and its true-minimum verdict by
inertia (negative eigenvalues, the one nearest 0, n eps |H|); the records
are written to the JSON file after every level (a long run keeps what it has). Prints, per
tilt, each level's measures (the quadratic theta_app and the force-balance angle theta_force
at the mirror plane's triple vertices, the ridge heights) and the Richardson estimates with
their bars (level_bars), and the check of each k-level bar against level k + 1; --axisymmetric
also checks the level plate's estimates against the axisymmetric droplet
(axisymmetric_level_plate). Newton's tolerance is tilt_sweep_surface.TOL (1e-10) unless
--tol (the f = W table of docs/forces.md: --tol 1e-12).

Run: python benchmarks/tilt_sweep_3d.py [--alphas 0 10 20] [--levels 4] [--release] [--tol 1e-12]
         [--axisymmetric] [--json out.json] [--png docs/figures/tilt_sweep_3d.png]
     python benchmarks/tilt_sweep_3d.py --plot-only --json a.json b.json --png ...
"""

import argparse
import json
import math

import numpy as np

from lisfem.lis.tilt_sweep_surface import TOL, level_bars, released_levels

#: the axisymmetric level-plate reference (lisfem.lis.tilt_sweep_surface.axisymmetric_level_plate)
#: once --axisymmetric computed it
AXI = []

SHOWN = ("theta_app_down", "theta_app_up", "h_down", "h_up", "dtheta_app", "dh",
         "theta_force_down", "theta_force_up", "dtheta_force")


def _scale(name):
    return 180.0 / math.pi if "theta" in name else 1.0


def bar_check(levels, name, k=2):
    """``(bar from the first k levels, |level k+1 - their estimate|)`` of ``name``, or None
    without k + 1 converged levels."""
    if len(levels) < k + 1 or not all("measures" in lv for lv in levels[:k + 1]):
        return None
    b, e, _ = level_bars(levels[:k], (name,))
    return e[name], abs(levels[k]["measures"][name] - b[name])


def table(points):
    print("| alpha | facets | f/W - 1 (meridians) | " + " | ".join(SHOWN) + " |")
    print("|---:|---:|---:|" + "---:|" * len(SHOWN))
    for p in points:
        a = math.degrees(p["alpha"])
        for lv in p["levels"]:
            if "measures" not in lv:
                print(f"| {a:g} | {lv['facets']} | failed: {lv.get('message')} |")
                continue
            m = lv["measures"]
            rel = "-" if lv["weight"] == 0 else f"{lv['f_meridians'] / lv['weight'] - 1:.2e}"
            print(f"| {a:g} | {lv['facets']} | {rel} | "
                  + " | ".join(f"{_scale(n) * m[n]:.5f}" for n in SHOWN) + " |")
        best, err, asym = level_bars(p["levels"])
        if best:
            print(f"| {a:g} | best | | " + " | ".join(
                f"{_scale(n) * best[n]:.5f} +- {_scale(n) * err[n]:.1e}"
                f"{'' if asym.get(n) else ' (n.a.)'}" for n in SHOWN) + " |")
        for k in (2, 3):
            checks = {n: bar_check(p["levels"], n, k) for n in SHOWN}
            if all(c is not None for c in checks.values()):
                print(f"| {a:g} | {k}-level bar / next level's miss | | " + " | ".join(
                    f"{_scale(n) * c[0]:.1e} / {_scale(n) * c[1]:.1e}"
                    for n, c in checks.items()) + " |")
        if p["alpha"] == 0 and AXI:
            ax = AXI[0]
            print(f"| 0 | axisymmetric theta_app {math.degrees(ax[0]['theta_app']):.6f} +- "
                  f"{math.degrees(ax[1]['theta_app']):.1e} deg, h {ax[0]['h']:.7f} +- "
                  f"{ax[1]['h']:.1e} |")
            if best:
                for n, q in (("theta_app_down", "theta_app"), ("theta_force_down", "theta_app"),
                             ("h_down", "h")):
                    miss = abs(best[n] - ax[0][q])
                    print(f"  {n}: best {_scale(n) * best[n]:.5f} +- {_scale(n) * err[n]:.1e}, "
                          f"|best - axisymmetric| {_scale(n) * miss:.1e}, bar / miss "
                          f"{(err[n] + ax[1][q]) / miss if miss else float('inf'):.2f}")
        for lv in p["levels"]:
            c = lv.get("comoving")
            k = lv.get("check_meridians")
            if c is not None and k is not None and lv["weight"]:
                lam = k["min_eigenvalue"]
                print(f"  moving planes {lv['facets']}: (f - W) / W = "
                      f"{(lv['f_comoving'] - lv['weight']) / lv['weight']:.1e} (bound "
                      f"{c['bound'] / lv['weight']:.1e}), negative {k['negative']}, nearest 0 "
                      f"{'-' if lam is None else f'{lam:.2e}'}, n eps |H| {k['zero_bound']:.1e}")
        for lv in p["levels"]:
            if lv.get("released"):
                c = lv["check"]
                print(f"  released {lv['facets']}: f - W = {lv['f'] - lv['weight']:.1e}, "
                      f"residual {lv['residual']:.1e}, negative {c['negative']}, "
                      f"min eigenvalue {c['min_eigenvalue']:.2e}, gauge reactions "
                      f"{max(abs(v) for v in lv['reactions']):.1e}")


def plot(points, path, dpi=150):
    """Uphill and downhill apparent angles, the quadratic's (a) and the force balance's (b),
    and ridge heights (c) against the tilt: each level's values (every tilt's first levels),
    and the estimate with its bar where the tilt has three levels or more."""
    from lisfem.io.figure_style import colors, figure_style, new_figure, save_figure

    pts = sorted((p for p in points if p["levels"] and "measures" in p["levels"][0]),
                 key=lambda p: p["alpha"])
    deg = np.degrees([p["alpha"] for p in pts])
    with figure_style():
        fig = new_figure(9.6, 3.0, dpi)
        ax = fig.subplots(1, 3)
        c = colors(2)
        nl = min(sum("measures" in lv for lv in p["levels"]) for p in pts)
        for j, (s, word) in enumerate((("down", "downhill"), ("up", "uphill"))):
            for k, q in enumerate((f"theta_app_{s}", f"theta_force_{s}", f"h_{s}")):
                sc = _scale(q)
                for lv, (mark, line) in zip(range(nl), (("v", ":"), ("^", "--"), ("s", "-"),
                                                        ("D", "-."))):
                    ax[k].plot(deg, [sc * p["levels"][lv]["measures"][q] for p in pts],
                               mark + line, color=c[j], ms=3.0, mfc="none", lw=0.7,
                               label=f"{word}, {pts[0]['levels'][lv]['facets']} facets")
                # the estimate and its bar where a tilt has three levels (two give no order)
                three = [(d, level_bars(p["levels"], (q,))) for d, p in zip(deg, pts)
                         if sum("measures" in lv for lv in p["levels"]) >= 3]
                if three:
                    ax[k].errorbar([d for d, _ in three], [sc * b[0][q] for _, b in three],
                                   [sc * b[1][q] for _, b in three], fmt="o", color=c[j],
                                   ms=3.2, lw=0.9, capsize=2.0,
                                   label=f"{word}, estimate and bar")
        for k, (ylab, title) in enumerate(((r"$\theta_{app}$ (deg)", "(a) quadratic at the triple vertex"),
                                           (r"$\theta_{app}$ (deg)", "(b) force balance"),
                                           ("ridge height $h$", "(c) ridge heights"))):
            ax[k].set_xlabel(r"tilt $\alpha$ (deg)")
            ax[k].set_ylabel(ylab)
            ax[k].set_title(title)
        ax[0].legend(fontsize=4.5, loc="best")
        fig.tight_layout()
    save_figure(fig, path, dpi=dpi)
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--alphas", type=float, nargs="+", default=[0.0, 10.0, 20.0, 30.0],
                    help="tilts in degrees")
    ap.add_argument("--levels", type=int, default=3)
    ap.add_argument("--release", action="store_true",
                    help="release each level too (f = W, the strict-minimum test)")
    ap.add_argument("--tol", type=float, default=TOL,
                    help="Newton's relative KKT tolerance (the tests of f = W use 1e-12)")
    ap.add_argument("--json", nargs="+", default=None)
    ap.add_argument("--png", default=None)
    ap.add_argument("--plot-only", action="store_true")
    ap.add_argument("--axisymmetric", action="store_true",
                    help="check alpha = 0 against the axisymmetric droplet (a minute)")
    args = ap.parse_args(argv)
    if args.axisymmetric:
        from lisfem.lis.tilt_sweep_surface import axisymmetric_level_plate
        AXI.append(axisymmetric_level_plate())
    if args.plot_only:
        points = [p for f in args.json for p in json.load(open(f))]
    else:
        points = []
        for a in args.alphas:
            p = dict(alpha=math.radians(a), levels=[])
            points.append(p)

            def keep(rec, p=p, a=a):
                p["levels"].append(rec)
                if args.json:
                    with open(args.json[0], "w") as fh:
                        json.dump(points, fh, indent=1, default=str)
                print(f"alpha {a:g} deg, {rec['facets']} facets: {rec.get('seconds', 0):.0f} s",
                      flush=True)

            released_levels(math.radians(a), args.levels, on_level=keep, release=args.release,
                            tol=args.tol)
    points.sort(key=lambda p: p["alpha"])
    table(points)
    if args.png:
        plot(points, args.png)


if __name__ == "__main__":
    main()
