"""The force between two 3D LIS drops whose ridges merge, against their separation
(lisfem.lis.pair_surface, issue 34 item 3): the table and figure of docs/forces.md.

The quarter of the pair (two mirror planes, x = s/2 and y = 0) on 48 azimuths from
``bridge_start`` (the solved axisymmetric profile revolved, the plane built at
``--build`` and the bridge lifted), followed by continuation in s on the coarse level; each
separation's coarse state is refined once (``refine_meridians``: 96 azimuths) and solved again.
Per separation and level: the force ``f = -2 lambda`` (``pair_force``), the quarter's energy,
the eigenvalue nearest 0 of the reduced Hessian (> 0: a strict minimum; with the centroid row
there is no inertia count), and the central difference ``4 (E(s+h) - E(s-h)) / 2h`` of the
converged energies of the neighbouring separations (the quarter's energy is a quarter of the
pair's).

Run: python benchmarks/pair_force_3d.py [--oil 0.1] [--png docs/figures/pair_force_3d.png]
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
from lisfem.lis.pair_surface import bridge_start, pair_force, solve_half, with_separation
from lisfem.mesh.meridians import refine_meridians

D = math.radians
FIG3 = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15),
            droplet_volume=1.0)


def revolved_drop(oil, n_azimuth=48):
    """The solved axisymmetric droplet's profile revolved on ``n_azimuth`` meridians."""
    axi = lisfem.newton(lisfem.lis_droplet("axisymmetric", **FIG3, oil_volume=oil,
                                           resolution=GUESS_RESOLUTION), throw=True).scene
    return lis_droplet_surface(axi, resolution=0, parameters=PARAMETERS, n_azimuth=n_azimuth,
                               ridge_edges=1, meridians=True)


def sweep(separations, *, oil, build, levels=2, log=print):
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
                state = solve_half(refine_meridians(state.scene), max_iter=40)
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
    """Markdown: per separation, the force per level, the finest change, and the central
    difference of the energies at s +- h per level (where both neighbours converged)."""
    by = {(r["s"], r["level"]): r for r in rows if r["ok"]}
    ss = sorted({r["s"] for r in rows})
    out = ["| s | f (48 az) | f (96 az) | change | 4 dE/ds (48) | 4 dE/ds (96) | eig (96) |",
           "|---|---|---|---|---|---|---|"]
    for s in ss:
        f = [by.get((s, k), {}).get("f") for k in (0, 1)]
        fd = []
        for k in (0, 1):
            a, b = by.get((round(s - h, 6), k)), by.get((round(s + h, 6), k))
            fd.append(None if a is None or b is None else 4 * (b["E"] - a["E"]) / (2 * h))
        eig = by.get((s, 1), {}).get("eig")
        fmt = (lambda v, p=6: "-" if v is None else f"{v:.{p}f}")
        ch = None if None in f else f[1] - f[0]
        out.append(f"| {s:.2f} | {fmt(f[0])} | {fmt(f[1])} | "
                   f"{'-' if ch is None else f'{ch:.1e}'} | {fmt(fd[0])} | {fmt(fd[1])} | "
                   f"{'-' if eig is None else f'{eig:.2e}'} |")
    return "\n".join(out)


def plot(rows, path, h):
    from lisfem.io.figure_style import colors, figure_style, new_figure, save_figure
    ok = [r for r in rows if r["ok"]]
    with figure_style():
        fig = new_figure(4.2, 3.0, 150)
        a = fig.subplots(1, 1)
        c = colors(3)
        for k, (mark, lab) in enumerate((("o", "48 azimuths"), ("s", "96 azimuths"))):
            s = np.array([r["s"] for r in ok if r["level"] == k])
            f = np.array([r["f"] for r in ok if r["level"] == k])
            a.plot(s, f, mark, ms=3.5, color=c[k], label=f"multiplier, {lab}")
        by = {(r["s"], r["level"]): r["E"] for r in ok}
        sd, fd = [], []
        for (s, k), E in sorted(by.items()):
            if k == 1 and (round(s + h, 6), 1) in by and (round(s - h, 6), 1) in by:
                sd.append(s)
                fd.append(4 * (by[(round(s + h, 6), 1)] - by[(round(s - h, 6), 1)]) / (2 * h))
        if sd:
            a.plot(sd, fd, "k+", ms=6, label="difference of energies, 96 az")
        a.axhline(0.0, color="0.5", lw=0.7, ls="--", label="ridges apart: $f = 0$")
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
    ap.add_argument("--separations", default="1.95,1.96,1.97,1.98,1.99,2.00")
    ap.add_argument("--png", default="docs/figures/pair_force_3d.png")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    ss = [float(v) for v in args.separations.split(",")]
    rows = sweep(ss, oil=args.oil, build=args.build)
    h = round(ss[1] - ss[0], 6)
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
