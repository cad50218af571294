"""The force between two 3D LIS drops whose ridges merge, against their separation
(lisfem.lis.pair_surface, issue 34 item 3): the table and figure of docs/forces.md.

The quarter of the pair (two mirror planes, x = s/2 and y = 0) on each level's builder mesh
(``--levels 48,3,1:96,6,2``: n_azimuth, wg_edges, ridge_edges; each the one before at half the
spacing in every direction) from ``bridge_start(..., rays=True)`` (the solved axisymmetric
profile revolved, the plane built at ``--build``, one value per level or one for all, the bridge
lifted, the plane's vertices on rays), followed by continuation in s on that level, each
separation from the converged state nearest it. Per level and separation: the force ``f = 2 sum
mu_plane`` (``plane_force``: the mirror plane's multipliers, the derivative of the converged
energy in s on the mesh), the centroid's ``-2 lambda`` (``pair_force``), the quarter's energy,
the eigenvalue nearest 0 of the reduced Hessian (> 0: a strict minimum; with the centroid row
there is no inertia count). Across the levels: the finest f with its bar (Roache's grid
convergence index of the last two levels, safety factor 3 at order 2: the last difference |f_N -
f_N/2|), and on the finest level the central difference ``4 (E(s+h) - E(s-h)) / 2h`` of the
neighbouring separations' energies (the quarter's energy is a quarter of the pair's). The second
table: ``df/ds`` per level from the sensitivities (``plane_force_derivative``: one linear KKT
solve at each converged state) against the central difference ``(f(s+h) - f(s-h)) / 2h`` of the
converged forces on the same level, and the finest level's value with its bar (Roache's index at
order 1, ``3 |d|``: df/ds converges at first order). With three levels or more a third table
checks the bars: the observed orders of the last three levels and the middle level's two-level
bar against the error they give it (``--levels 32,2,1:64,4,2:128,8,4 --build 1.78``; the table's
own third level at one separation: ``--levels 48,3,1:96,6,2:192,12,4 --build 1.80,1.80,1.78
--separations 1.98``; docs/forces.md).
``--topology``: also the separate ridges on each level (the quarter solved far apart, its
energy the like-for-like one: :func:`separate_state`) and a first table of the merged branch's
energy against theirs with the separation where they cross (:func:`topology_table`; the
branch continued past 2.02 with ``--separations ...,2.10,2.12,2.125,2.13,2.135,2.14 --png ""``,
failed solves then allowed: the branch's end; docs/forces.md "Which topology is lower").

Run: python benchmarks/pair_force_3d.py [--oil 0.1] [--separations 1.97,1.98,...]
     [--levels 48,3,1:96,6,2] [--build 1.80] [--h 0.01] [--topology]
     [--png docs/figures/pair_force_3d.png] [--json out.json] [--from-json out.json]
     (tens of minutes on a loaded 2-core machine)
"""

import argparse
import json
import math
import time

import numpy as np

import lisfem
from lisfem.lis.droplet import PARAMETERS
from lisfem.lis.droplet_surface import GUESS_RESOLUTION, lis_droplet_surface
from lisfem.lis.pair_surface import (bridge_start, lis_drop_mirror, pair_force, plane_force,
                                     plane_force_derivative, quarter, solve_half,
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
    ridge_edges)``: the first from ``bridge_start`` (plane vertices on rays), each next one by
    continuation from the converged state nearest it (``with_separation``); a separation
    whose solve fails gets its row (``ok`` False) and continues nobody."""
    q = bridge_start(revolved_drop(oil, *mesh), separation=separations[0],
                     build_separation=build, rays=True)
    rows, done = [], {}
    for s in separations:
        if done:
            q = with_separation(done[min(done, key=lambda u: abs(u - s))].scene, s)
        t0 = time.time()
        state = solve_half(q, max_iter=80)
        row = dict(s=s, mesh=list(mesh), ok=bool(state.success), facets=state.scene.n_facets,
                   f=plane_force(state) if state.success else None,
                   dfds=plane_force_derivative(state) if state.success else None,
                   f_centroid=pair_force(state), E=float(state.energy),
                   eig=state.min_reduced_eigenvalue, P_droplet=state.pressures["droplet"],
                   P_oil=state.pressures["oil"], message=state.message, nit=state.nit,
                   seconds=round(time.time() - t0))
        log(json.dumps(row))
        rows.append(row)
        if state.success:
            done[s] = state
        elif not done:
            break
    return rows


#: a separation at which, at oil volume 0.1, nothing reaches the mirror plane on any level
#: (the single ridge's outer contact line at x = 1.018 in the axisymmetric model)
FAR = 2.2


def separate_state(oil, mesh, far=FAR):
    """The separate-ridge state on the level ``mesh``: the quarter of two drops ``far`` apart
    (nothing reaches the plane: two single drops that do not interact), solved. A dict: its
    energy ``E`` (4 E is the pair's; the like-for-like single drop is the whole drop unfolded
    from this quarter, with its quad diagonals, not the builder's drop:
    tests/test_pair_surface_topology.py), ``reach`` (the outer contact line's largest x: the
    separate ridges exist for s >= 2 reach on this level), its eigenvalue nearest 0, the force
    (0 by the mesh's symmetry)."""
    state = solve_half(quarter(lis_drop_mirror(revolved_drop(oil, *mesh), separation=far)))
    if not state.success:
        raise SystemExit(f"pair_force_3d: the separate ridges on {mesh} did not converge: "
                         f"{state.message}")
    return dict(mesh=list(mesh), E=float(state.energy), facets=state.scene.n_facets,
                reach=float(np.asarray(state.scene.vertices)[:, 0].max()),
                eig=state.min_reduced_eigenvalue, f=plane_force(state))


def crossing(rows, separate):
    """Where the merged branch's energy ``4 E`` meets the separate ridges' on one level: the
    root of the cubic Hermite interpolant of ``4 (E(s) - E_separate)`` between the first two
    neighbouring converged separations whose differences change sign, its derivative the
    force ``f`` (the exact derivative of the converged energy on the mesh). None if the sign
    does not change."""
    ok = sorted((r for r in rows if r["ok"]), key=lambda r: r["s"])
    for a, b in zip(ok, ok[1:]):
        ya, yb = 4 * (a["E"] - separate["E"]), 4 * (b["E"] - separate["E"])
        if ya * yb > 0:
            continue
        h = b["s"] - a["s"]
        # the Hermite cubic in t = (s - s_a) / h with values ya, yb and slopes h f_a, h f_b
        m0, m1 = h * a["f"], h * b["f"]
        poly = np.polynomial.Polynomial([ya, m0, -3 * ya + 3 * yb - 2 * m0 - m1,
                                         2 * ya - 2 * yb + m0 + m1])
        t = [r.real for r in poly.roots() if abs(r.imag) < 1e-12 and -1e-12 <= r.real <= 1 + 1e-12]
        return a["s"] + h * min(t)
    return None


#: the two-level bar's order for the energy differences: that of the separate ridges' energy
#: against the axisymmetric model's (observed 1.73 on the levels (48, 3, 1), (96, 6, 2):
#: docs/forces.md "Which topology is lower")
ENERGY_ORDER = 1.73


def topology_table(levels, separates):
    """Markdown: per separation the merged branch's energy per pair against the separate
    ridges' on the same level, ``4 (E_merged - E_separate)`` (on a level where the separate
    ridges would overlap, ``s < 2 reach``, the value is in brackets: no separate state there),
    and the finest level's value with Roache's two-level bar at :data:`ENERGY_ORDER`
    (``3 |d| / (2^p - 1)``), where both levels have it; then per level the reach and the
    crossing (:func:`crossing`)."""
    from lisfem.accuracy.surface_levels import OBSERVED_ORDER_SAFETY
    by = [{r["s"]: r for r in rows if r["ok"]} for rows in levels]
    names = [f"{sep['facets']} facets" for sep in separates]
    head = (["s"] + [f"4 (E_merged - E_separate) ({n})" for n in names]
            + ["finest +- bar"])
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in sorted(set().union(*[set(b) for b in by])):
        cells, vals = [_sep(s)], []
        for lv, sep in zip(by, separates):
            if s not in lv:
                cells.append("-")
                vals.append(None)
                continue
            d = 4 * (lv[s]["E"] - sep["E"])
            exists = s >= 2 * sep["reach"]
            cells.append(f"{d:.2e}" if exists else f"({d:.2e})")
            vals.append(d if exists else None)
        if len(vals) > 1 and vals[-1] is not None and vals[-2] is not None:
            bar = OBSERVED_ORDER_SAFETY * abs(vals[-1] - vals[-2]) / (2.0 ** ENERGY_ORDER - 1)
            cells.append(f"{vals[-1]:.2e} +- {bar:.1e}")
        else:
            cells.append("-")
        out.append("| " + " | ".join(cells) + " |")
    out.append("")
    out.append("| level | 4 E_separate | reach (2 reach: the separate ridges touch) | "
               "eigenvalue | crossing s* | last converged s | first failed s |")
    out.append("|---|---|---|---|---|---|---|")
    for rows, sep, n in zip(levels, separates, names):
        good = [r["s"] for r in rows if r["ok"]]
        bad = [r["s"] for r in rows if not r["ok"] and r["s"] > max(good)]
        s_star = crossing(rows, sep)
        out.append(f"| {n} | {4 * sep['E']:.7f} | {sep['reach']:.5f} ({2 * sep['reach']:.4f}) | "
                   f"{sep['eig']:.2e} | {'-' if s_star is None else f'{s_star:.4f}'} | "
                   f"{max(good):g} | {'-' if not bad else f'{min(bad):g}'} |")
    return "\n".join(out)


def _sep(s):
    """A separation for the tables: two decimals, three where it has them (1.965)."""
    return f"{s:.2f}" if round(s, 2) == s else f"{s:.3f}"


#: the order each quantity's two-level bar assumes: f's formal order 2; df/ds converges at
#: first order (observed 0.89 to 0.98 at every separation on the levels (32, 2, 1), (64, 4, 2),
#: (128, 8, 4): docs/forces.md), so its bar at order 2 would understate its error
BAR_ORDER = {"f": 2.0, "dfds": 1.0}


def estimates(levels, key="f"):
    """Per separation converged on the last two levels: ``(value, bar)``, the finest level's
    ``key`` (``"f"`` or ``"dfds"``) and Roache's grid convergence index of two levels (ratio 2)
    at the order :data:`BAR_ORDER` assumes, ``F_s |d| / (2^p - 1)`` with ``F_s`` = 3
    (:data:`lisfem.accuracy.surface_levels.OBSERVED_ORDER_SAFETY`, the factor for an order not
    observed on these levels): ``|d|``, the last difference, for f (p = 2), ``3 |d|`` for df/ds
    (p = 1). Checked on a third level at every separation (:func:`check_table`, docs/forces.md;
    ``tests/test_pair_surface_levels.py`` at one)."""
    from lisfem.accuracy.surface_levels import OBSERVED_ORDER_SAFETY
    by = [{r["s"]: r for r in rows if r["ok"] and r.get(key) is not None} for rows in levels[-2:]]
    out = {}
    for s in sorted(set(by[0]) & set(by[-1])):
        d = by[-1][s][key] - by[0][s][key]
        out[s] = (by[-1][s][key],
                  OBSERVED_ORDER_SAFETY * abs(d) / (2.0 ** BAR_ORDER[key] - 1.0))
    return out


def check_table(levels):
    """Markdown, for three levels or more: per separation converged on the last three and per
    quantity (f, df/ds), the observed order ``p = log2(d1 / d2)`` of the last three levels,
    the middle level's error that they give at that order (``|d2| + |d2| / (2^p - 1)``: the
    change to the finest level and the finest level's own Richardson error) and the middle
    level's two-level bar (:func:`estimates` of the first two of the three) divided by it
    (> 1: the bar covers the error), and the three levels' ``best_estimate``
    (:func:`lisfem.accuracy.extrapolation.best_estimate`, formal order 2: the Richardson value
    where the observed order agrees with it, else the finest value and its wider bar)."""
    from lisfem.accuracy.extrapolation import best_estimate
    if len(levels) < 3:
        return ""
    by = [{r["s"]: r for r in rows if r["ok"] and r.get("dfds") is not None}
          for rows in levels[-3:]]
    head = ["s"]
    for key in BAR_ORDER:
        head += [f"{key} (3 levels)", f"order of {key}", f"bar / error ({key}, middle level)",
                 f"best_estimate of {key}"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in sorted(set(by[0]) & set(by[1]) & set(by[2])):
        cells = [_sep(s)]
        for key in BAR_ORDER:
            v = [lv[s][key] for lv in by]
            d1, d2 = v[1] - v[0], v[2] - v[1]
            p = math.log2(d1 / d2) if d1 * d2 > 0 else math.nan
            err = abs(d2) + abs(d2) / (2.0 ** p - 1.0) if p > 0 else math.nan
            bar = estimates([levels[-3], levels[-2]], key)[s][1]
            best, e, _ = best_estimate(v, 2, 2.0)
            cells += [", ".join(f"{x:.5f}" for x in v), f"{p:.2f}", f"{bar / err:.2f}",
                      f"{best:.5f} +- {e:.5f}"]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def table(levels, h):
    """Markdown: per separation the force from the plane's multipliers on each level, the
    finest value and its bar (:func:`estimates`), on the finest level the central difference
    of the energies at s +- h (where both neighbours converged) less f, the centroid's
    ``-2 lambda`` against f on each level, the finest level's eigenvalue nearest 0 and
    pressures."""
    by = [{r["s"]: r for r in rows if r["ok"]} for rows in levels]
    fine = by[-1]
    est = estimates(levels)
    names = [f"{r['facets']} facets" for r in (next(iter(b.values())) for b in by)]
    head = (["s"] + [f"f ({n})" for n in names] + ["f (finest) +- bar", "difference - f (finest)"]
            + [f"(-2 lambda - f) / f ({n})" for n in names]
            + ["eigenvalue (finest)", "P_droplet (finest)", "P_oil (finest)"])
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in sorted(set().union(*[set(b) for b in by])):
        r = fine.get(s)
        a, b = fine.get(round(s - h, 6)), fine.get(round(s + h, 6))
        fd = None if r is None or a is None or b is None else 4 * (b["E"] - a["E"]) / (2 * h)
        cells = [_sep(s)] + [f"{lv[s]['f']:.5f}" if s in lv else "-" for lv in by]
        cells.append(f"{est[s][0]:.4f} +- {est[s][1]:.4f}" if s in est else "-")
        cells.append("-" if fd is None else f"{fd - r['f']:.1e}")
        cells += [f"{(lv[s]['f_centroid'] - lv[s]['f']) / lv[s]['f']:.2%}" if s in lv else "-"
                  for lv in by]
        cells += ["-"] * 3 if r is None else [f"{r['eig']:.2e}", f"{r['P_droplet']:.5f}",
                                              f"{r['P_oil']:.5f}"]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def slope_table(levels, h):
    """Markdown: per separation ``df/ds`` from the sensitivities on each level, the central
    difference of that level's converged forces at s +- h less it (where both neighbours
    converged), and the finest value with its bar (:func:`estimates` of ``dfds``). Rows from
    a ``--json`` written before ``dfds`` was recorded show "-"."""
    by = [{r["s"]: r for r in rows if r["ok"]} for rows in levels]
    est = estimates(levels, "dfds")
    names = [f"{r['facets']} facets" for r in (next(iter(b.values())) for b in by)]
    head = ["s"]
    for n in names:
        head += [f"df/ds ({n})", f"difference - df/ds ({n})"]
    head.append("df/ds (finest) +- bar")
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in sorted(set().union(*[set(b) for b in by])):
        cells = [_sep(s)]
        for lv in by:
            r = lv.get(s)
            g = None if r is None else r.get("dfds")
            a, b = lv.get(round(s - h, 6)), lv.get(round(s + h, 6))
            fd = None if a is None or b is None else (b["f"] - a["f"]) / (2 * h)
            cells.append("-" if g is None else f"{g:.5f}")
            cells.append("-" if g is None or fd is None else f"{fd - g:.1e}")
        cells.append(f"{est[s][0]:.4f} +- {est[s][1]:.4f}" if s in est else "-")
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def plot(levels, path, h):
    """Left: the force against the separation, the plane's multipliers on each level, the
    finest level's value with its bar, the centroid's -2 lambda on the finest level. Right:
    df/ds from the sensitivities on each level (lines), the central differences of each
    level's converged forces at s +- h (open circles), the finest level's bar."""
    from lisfem.io.figure_style import colors, figure_style, new_figure, save_figure
    by = [{r["s"]: r for r in rows if r["ok"]} for rows in levels]
    est = estimates(levels)
    est_g = estimates(levels, "dfds")
    with figure_style():
        fig = new_figure(8.4, 3.0, 150)
        a, b = fig.subplots(1, 2)
        c = colors(len(by) + 2)
        for k, lv in enumerate(by):
            s = np.array(sorted(lv))
            a.plot(s, [lv[v]["f"] for v in s], "o-", ms=3.0, lw=0.8, color=c[k],
                   label=rf"$2\sum\mu$, {lv[s[0]]['facets']} facets")
            sg = [v for v in s if lv[v].get("dfds") is not None]
            if sg:
                b.plot(sg, [lv[v]["dfds"] for v in sg], "-", lw=0.8, color=c[k],
                       label=f"sensitivities, {lv[s[0]]['facets']} facets")
            sd = [v for v in s if round(v - h, 6) in lv and round(v + h, 6) in lv]
            if sd:
                b.plot(sd, [(lv[round(v + h, 6)]["f"] - lv[round(v - h, 6)]["f"]) / (2 * h)
                            for v in sd], "o", ms=3.5, mfc="none", color=c[k],
                       label=f"$(f(s+h) - f(s-h))/2h$, $h$ = {h:g}")
        s = np.array(sorted(by[-1]))
        a.plot(s, [by[-1][v]["f_centroid"] for v in s], "s", ms=2.5, mfc="none",
               color=c[len(by) - 1], label=r"$-2\lambda$, finest")
        for ax, e in ((a, est), (b, est_g)):
            if e:
                se = np.array(sorted(e))
                ax.errorbar(se, [e[v][0] for v in se], yerr=[e[v][1] for v in se],
                            fmt="none", ecolor="k", capsize=2.5, lw=0.8,
                            label="finest level and its bar")
        a.set_xlabel("centroid separation $s$")
        a.set_ylabel(r"force $f = dE^*_{pair}/ds$")
        a.set_title("two 3D LIS drops, merged ridge ($f > 0$: attraction)", fontsize=8)
        a.legend(fontsize=6.0, loc="best")
        b.set_xlabel("centroid separation $s$")
        b.set_ylabel(r"$df/ds$")
        b.set_title("its derivative from the sensitivities", fontsize=8)
        b.legend(fontsize=6.0, loc="best")
        fig.tight_layout()
    save_figure(fig, path, dpi=150)
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--oil", type=float, default=0.1)
    ap.add_argument("--build", default="1.80",
                    help="the separation bridge_start builds the plane at: one value, or one "
                         "per level (comma-separated)")
    ap.add_argument("--separations", default="1.96,1.97,1.98,1.99,2.0,2.01,2.02,1.965,1.975",
                    help="continuation order (each from the converged state nearest it)")
    ap.add_argument("--levels", default="48,3,1:96,6,2",
                    help="the levels' meshes n_azimuth,wg_edges,ridge_edges, coarse to fine")
    ap.add_argument("--h", type=float, default=0.01, help="the central difference's step")
    ap.add_argument("--png", default="docs/figures/pair_force_3d.png")
    ap.add_argument("--topology", action="store_true",
                    help="also solve the separate ridges on each level and print the merged "
                         "branch's energy against theirs (docs/forces.md, which topology is "
                         "lower)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--from-json", default=None,
                    help="the table and figure from a previous run's --json (no solve)")
    args = ap.parse_args(argv)
    ss = [float(v) for v in args.separations.split(",")]
    meshes = [tuple(int(v) for v in m.split(",")) for m in args.levels.split(":")]
    if args.from_json:
        with open(args.from_json) as fh:
            levels = json.load(fh)
    else:
        builds = [float(v) for v in args.build.split(",")]
        if len(builds) == 1:
            builds *= len(meshes)
        if len(builds) != len(meshes):
            raise SystemExit(f"pair_force_3d: --build gives {len(builds)} values for "
                             f"{len(meshes)} levels")
        levels = [sweep(ss, oil=args.oil, build=b, mesh=m) for b, m in zip(builds, meshes)]
    if args.topology:
        separates = [separate_state(args.oil, m) for m in meshes]
        print(topology_table(levels, separates))
        print()
    print(table(levels, args.h))
    print()
    print(slope_table(levels, args.h))
    if len(levels) >= 3:
        print()
        print(check_table(levels))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(levels, fh, indent=1)
    if args.png:
        plot(levels, args.png, args.h)
    if not all(r["ok"] for rows in levels for r in rows) and not args.topology:
        raise SystemExit("pair_force_3d: a solve failed (see its row)")


if __name__ == "__main__":
    main()
