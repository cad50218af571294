"""The force between two 3D LIS drops whose ridges merge, against their separation
(lisfem.lis.pair_surface, issue 34 item 3): the table and figure of docs/forces.md.

The quarter of the pair (two mirror planes, x = s/2 and y = 0) on 48 azimuths from
``bridge_start`` (the solved axisymmetric profile revolved, the plane built at
``--build`` and the bridge lifted), followed by continuation in s, each separation from the
converged state nearest it (``--mesh 96,6,2``: the builder's mesh at half the spacing, instead
of a refinement, docs/forces.md).
Per separation: the force ``f = 2 sum mu_plane`` (``plane_force``: the mirror plane's
multipliers, exact on the mesh), the centroid's ``-2 lambda`` (``pair_force``), the quarter's energy,
the eigenvalue nearest 0 of the reduced Hessian (> 0: a strict minimum; with the centroid row
there is no inertia count), and the central difference ``4 (E(s+h) - E(s-h)) / 2h`` of the
converged energies of the neighbouring separations (the quarter's energy is a quarter of the
pair's).

Run: python benchmarks/pair_force_3d.py [--oil 0.1] [--separations 1.95,1.94,1.93,1.96,...]
     [--mesh 48,3,1] [--h 0.01]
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
from lisfem.lis.pair_surface import (bridge_start, pair_force, plane_force, solve_half,
                                     with_separation)

D = math.radians
FIG3 = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15),
            droplet_volume=1.0)


def revolved_drop(oil, n_azimuth=48, wg_edges=3, ridge_edges=1):
    """The solved axisymmetric droplet's profile revolved on ``n_azimuth`` meridians."""
    axi = lisfem.newton(lisfem.lis_droplet("axisymmetric", **FIG3, oil_volume=oil,
                                           resolution=GUESS_RESOLUTION), throw=True).scene
    return lis_droplet_surface(axi, resolution=0, parameters=PARAMETERS, n_azimuth=n_azimuth,
                               wg_edges=wg_edges, ridge_edges=ridge_edges, meridians=True)


def sweep(separations, *, oil, build, mesh=(48, 3, 1), log=print):
    """Rows (dicts) per separation on the builder's mesh ``mesh = (n_azimuth, wg_edges,
    ridge_edges)``: the first from ``bridge_start``, each next one by continuation from the
    converged state nearest it (``with_separation``); a separation whose solve fails gets its
    row (``ok`` False) and continues nobody."""
    q = bridge_start(revolved_drop(oil, *mesh), separation=separations[0],
                     build_separation=build)
    rows, done = [], {}
    for s in separations:
        if done:
            q = with_separation(done[min(done, key=lambda u: abs(u - s))].scene, s)
        t0 = time.time()
        state = solve_half(q, max_iter=60)
        row = dict(s=s, ok=bool(state.success), facets=state.scene.n_facets,
                   f=plane_force(state) if state.success else None,
                   f_centroid=pair_force(state), E=float(state.energy),
                   eig=state.min_reduced_eigenvalue, P_droplet=state.pressures["droplet"],
                   P_oil=state.pressures["oil"], message=state.message,
                   seconds=round(time.time() - t0))
        log(json.dumps(row))
        rows.append(row)
        if state.success:
            done[s] = state
        elif not done:
            break
    return rows


def table(rows, h):
    """Markdown, the coarse level: per separation the force from the plane's multipliers, the
    central difference of the energies at s +- h (where both neighbours converged) and its
    excess over f (the difference's h^2 term), the centroid's -2 lambda and its gap, the
    eigenvalue nearest 0, the pressures."""
    by = {r["s"]: r for r in rows if r["ok"]}
    out = ["| s | f = 2 sum mu_plane | 4 dE/ds (difference) | difference - f | -2 lambda | "
           "(-2 lambda - f) / f | eigenvalue | P_droplet | P_oil |",
           "|---|---|---|---|---|---|---|---|---|"]
    for s in sorted(by):
        r = by[s]
        a, b = by.get(round(s - h, 6)), by.get(round(s + h, 6))
        fd = None if a is None or b is None else 4 * (b["E"] - a["E"]) / (2 * h)
        dd = "-" if fd is None else f"{fd - r['f']:.1e}"
        out.append(f"| {s:.2f} | {r['f']:.5f} | {'-' if fd is None else f'{fd:.5f}'} | {dd} | "
                   f"{r['f_centroid']:.5f} | {(r['f_centroid'] - r['f']) / r['f']:.1%} | "
                   f"{r['eig']:.2e} | {r['P_droplet']:.5f} | {r['P_oil']:.5f} |")
    return "\n".join(out)


def plot(rows, path, h):
    """The force against the separation: the multiplier and the difference of energies."""
    from lisfem.io.figure_style import colors, figure_style, new_figure, save_figure
    by = {r["s"]: r for r in rows if r["ok"]}
    s = np.array(sorted(by))
    with figure_style():
        fig = new_figure(4.2, 3.0, 150)
        a = fig.subplots(1, 1)
        c = colors(2)
        a.plot(s, [by[v]["f"] for v in s], "o", ms=3.5, color=c[0],
               label=rf"plane's multipliers $2\sum\mu$ ({by[s[0]]['facets']} facets)")
        a.plot(s, [by[v]["f_centroid"] for v in s], "s", ms=2.5, mfc="none", color=c[1],
               label=r"centroid's multiplier $-2\lambda$ (meridians share the load)")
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
    ap.add_argument("--separations",
                    default="1.95,1.94,1.93,1.96,1.97,1.98,1.99,2.0,2.02,2.04",
                    help="continuation order (each from the converged state nearest it)")
    ap.add_argument("--mesh", default="48,3,1", help="n_azimuth,wg_edges,ridge_edges")
    ap.add_argument("--h", type=float, default=0.01, help="the central difference's step")
    ap.add_argument("--png", default="docs/figures/pair_force_3d.png")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    ss = [float(v) for v in args.separations.split(",")]
    mesh = tuple(int(v) for v in args.mesh.split(","))
    rows = sweep(ss, oil=args.oil, build=args.build, mesh=mesh)
    h = args.h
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
