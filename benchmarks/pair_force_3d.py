"""The force between two 3D LIS drops whose ridges merge, against their separation
(lisfem.lis.pair_surface, issue 34 item 3): the table and figure of docs/forces.md.

The quarter of the pair (two mirror planes, x = s/2 and y = 0) on 48 azimuths from
``bridge_start`` (the solved axisymmetric profile revolved, the plane built at
``--build`` and the bridge lifted), followed by continuation in s on the coarse level
(``--levels 2`` also refines each coarse state once, ``refine_pair``, 96 azimuths: those
solves did not converge in session 13, docs/forces.md).
Per separation and level: the force ``f = -2 lambda`` (``pair_force``), the quarter's energy,
the eigenvalue nearest 0 of the reduced Hessian (> 0: a strict minimum; with the centroid row
there is no inertia count), and the central difference ``4 (E(s+h) - E(s-h)) / 2h`` of the
converged energies of the neighbouring separations (the quarter's energy is a quarter of the
pair's).

Run: python benchmarks/pair_force_3d.py [--oil 0.1] [--separations 1.95,1.94,1.93]
     [--png docs/figures/pair_force_3d.png]
     [--json out.json]   (tens of minutes on a loaded 2-core machine)
"""

import argparse
import json
import math
import time

import numpy as np

import lisfem
from lisfem.lis.droplet import PARAMETERS
from lisfem.lis.droplet_surface import GUESS_RESOLUTION, lis_droplet_surface
from lisfem.lis.pair_surface import (bridge_start, pair_force, refine_pair, solve_half,
                                     with_separation)

D = math.radians
FIG3 = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15),
            droplet_volume=1.0)


def revolved_drop(oil, n_azimuth=48):
    """The solved axisymmetric droplet's profile revolved on ``n_azimuth`` meridians."""
    axi = lisfem.newton(lisfem.lis_droplet("axisymmetric", **FIG3, oil_volume=oil,
                                           resolution=GUESS_RESOLUTION), throw=True).scene
    return lis_droplet_surface(axi, resolution=0, parameters=PARAMETERS, n_azimuth=n_azimuth,
                               ridge_edges=1, meridians=True)


def sweep(separations, *, oil, build, levels=1, log=print):
    """Rows (dicts) per separation and level; stops at the first coarse solve that fails."""
    q = bridge_start(revolved_drop(oil), separation=separations[0], build_separation=build)
    rows = []
    for s in separations:
        q = with_separation(q, s)
        sol = solve_half(q, max_iter=60)
        state = sol
        for level in range(levels):
            if level:
                t0 = time.time()
                state = solve_half(refine_pair(state.scene), max_iter=40)
            else:
                t0 = time.time()
            row = dict(s=s, level=level, ok=bool(state.success), facets=state.scene.n_facets,
                       f=pair_force(state), E=float(state.energy),
                       eig=state.min_reduced_eigenvalue, P_droplet=state.pressures["droplet"],
                       P_oil=state.pressures["oil"], message=state.message,
                       seconds=round(time.time() - t0))
            log(json.dumps(row))
            rows.append(row)
            if not state.success:
                break
        if not sol.success:
            break
        q = sol.scene
    return rows


def table(rows, h):
    """Markdown, the coarse level: per separation the force from the multiplier, the central
    difference of the energies at s +- h (where both neighbours converged) and their gap, the
    eigenvalue nearest 0, the pressures."""
    by = {r["s"]: r for r in rows if r["ok"] and r["level"] == 0}
    out = ["| s | f = -2 lambda | 4 dE/ds (difference) | gap | eigenvalue | P_droplet | P_oil |",
           "|---|---|---|---|---|---|---|"]
    for s in sorted(by):
        r = by[s]
        a, b = by.get(round(s - h, 6)), by.get(round(s + h, 6))
        fd = None if a is None or b is None else 4 * (b["E"] - a["E"]) / (2 * h)
        gap = "-" if fd is None else f"{(r['f'] - fd) / r['f']:.1%}"
        out.append(f"| {s:.2f} | {r['f']:.5f} | {'-' if fd is None else f'{fd:.5f}'} | {gap} | "
                   f"{r['eig']:.2e} | {r['P_droplet']:.5f} | {r['P_oil']:.5f} |")
    return "\n".join(out)


def plot(rows, path, h):
    """The force against the separation: the multiplier and the difference of energies."""
    from lisfem.io.figure_style import colors, figure_style, new_figure, save_figure
    by = {r["s"]: r for r in rows if r["ok"] and r["level"] == 0}
    s = np.array(sorted(by))
    with figure_style():
        fig = new_figure(4.2, 3.0, 150)
        a = fig.subplots(1, 1)
        c = colors(2)
        a.plot(s, [by[v]["f"] for v in s], "o", ms=3.5, color=c[0],
               label=r"multiplier $-2\lambda$ (48 azimuths)")
        sd = [v for v in s if round(v - h, 6) in by and round(v + h, 6) in by]
        fd = [4 * (by[round(v + h, 6)]["E"] - by[round(v - h, 6)]["E"]) / (2 * h) for v in sd]
        if sd:
            a.plot(sd, fd, "k+", ms=6, label="difference of energies $4\\,\\Delta E/\\Delta s$")
        a.set_xlabel("centroid separation $s$")
        a.set_ylabel(r"force $f = dE^*_{pair}/ds$")
        a.set_title("two 3D LIS drops, merged ridge ($f > 0$: attraction)", fontsize=8)
        a.legend(fontsize=6.0, loc="best")
        fig.tight_layout()
    save_figure(fig, path, dpi=150)
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--oil", type=float, default=0.1)
    ap.add_argument("--build", type=float, default=1.80)
    ap.add_argument("--separations", default="1.95,1.96,1.97,1.98,1.99,2.0,2.02,2.04",
                    help="continuation order (the close side: 1.95,1.94,1.93)")
    ap.add_argument("--levels", type=int, default=1,
                    help="2: also refine once (96 azimuths; did not converge in session 13)")
    ap.add_argument("--png", default="docs/figures/pair_force_3d.png")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    ss = [float(v) for v in args.separations.split(",")]
    rows = sweep(ss, oil=args.oil, build=args.build, levels=args.levels)
    h = round(abs(ss[1] - ss[0]), 6)
    print(table(rows, h))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    if args.png:
        plot(rows, args.png, h)
    if not all(r["ok"] for r in rows):
        raise SystemExit("pair_force_3d: a solve failed (see its row)")


if __name__ == "__main__":
    main()
