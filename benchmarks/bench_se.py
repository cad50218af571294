"""lisfem and Surface Evolver side by side: accuracy against time on the 2D LIS droplet.

The same scene for both (the bundled ``datafiles/lis_droplet_2d.fe``: the paper's symmetric case,
oil area 0.002), measured with the same code (:func:`lisfem.measure_lis`: circle fit of the
droplet-gas interface), errors against the exact 2D solution (:mod:`lisfem.lis.reference`, circular
arcs, independent of both solvers). Surface Evolver gets the datafile with lisfem's extensions
(INTERFACE, LANDMARK, NAME, the READ section) removed and a refine-then-Newton schedule of its
linear string model (and, in a second column, its circular-arc model: ``quadratic`` with
``circular_arc_length`` / ``circular_arc_area``):

    g 2000; hessian; hessian; then k times (r; g 1000; hessian)

(its gradient descent is slow on the crude 4-edge start, whose ridge edges are 50x shorter than
the droplet's, and its Newton step diverges from there. Of the schedules tried -- more Newton
steps per level, ``hessian_normal off``, ``hessian_seek``, gradient steps only -- this one
converged furthest; the others stalled near 0.03-0.2 deg or diverged at 32 edges per
interface. Surface Evolver's numbers depend on the schedule: these are for this one). Its mesh is read back with ``list vertices`` / ``list edges``, the three interfaces are
found by walking from the triple point, and the pressures come from ``body[i].pressure``.
Times: the whole ``evolver`` process; for lisfem the whole ``lisfem run FILE --resolution N``
process (warm compilation cache) and the solve alone in a warm process. Skipped, with a note,
when no ``evolver`` is on the PATH (Debian package ``evolver-nox``).

Usage: ``python benchmarks/bench_se.py [--max-level 5] [--plot out.png] [--sweep 20]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from types import SimpleNamespace

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DATAFILE = os.path.join(ROOT, "datafiles", "lis_droplet_2d.fe")
TARGETS_DEG = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)


def se_datafile(text: str, arcs: bool = False) -> str:
    """The datafile without lisfem's extensions (Surface Evolver rejects them); ``arcs``: with
    Surface Evolver's circular-arc length and area methods (the run switches to its quadratic
    model first, see :func:`se_schedule`)."""
    text = re.sub(r"\s+landmark \w+", "", text)
    text = re.sub(r"\s+interface \w+", "", text)
    text = re.sub(r"\s+name \w+", "", text)
    if arcs:
        text = text.replace("SPACE_DIMENSION 2", 'SPACE_DIMENSION 2\nLENGTH_METHOD_NAME '
                            '"circular_arc_length"\nAREA_METHOD_NAME "circular_arc_area"', 1)
    return text.split("\nread")[0] + "\n"


def se_schedule(k: int, arcs: bool = False) -> str:
    return (("quadratic; " if arcs else "") + "g 2000; hessian; hessian; "
            + "r; g 1000; hessian; " * k)


def run_se(path: str, k: int, arcs: bool = False):
    """Run Surface Evolver; returns (seconds, vertices {id: xy}, edges [(tail, head)],
    pressures (droplet, oil)). In the quadratic model the edge midpoints are vertices too; they
    are left out of the mesh read back (the circle fits use the vertices, which lie on the
    arcs)."""
    seconds, out = run_evolver(path, se_schedule(k, arcs) + "\n" + REPORT)
    return (seconds, *parse_report(out))


def run_evolver(path: str, commands: str, timeout: float = 600):
    """The whole ``evolver path`` process fed ``commands`` (then ``q``): (seconds, stdout)."""
    t0 = time.perf_counter()
    out = subprocess.run(["evolver", path], input=commands + "\nq\n", capture_output=True,
                         text=True, timeout=timeout).stdout
    return time.perf_counter() - t0, out


#: Surface Evolver commands printing what :func:`parse_report` reads
REPORT = ('printf "PRESSURES %.17g %.17g\\n", body[1].pressure, body[2].pressure\n'
          "list vertices\nlist edges")


def parse_report(text: str):
    """``(vertices {id: xy}, edges [(tail, head)], pressures (droplet, oil))`` from the output
    of :data:`REPORT`; vertices on no edge (the quadratic model's midpoints) are left out."""
    verts, edges, section, press = {}, [], None, (math.nan, math.nan)
    for ln in text.splitlines():
        if ln.startswith("PRESSURES"):
            press = tuple(map(_number, ln.split()[1:3]))
        elif "Id" in ln and "X" in ln:
            section = "v"
        elif "Id" in ln and "endpoints" in ln:
            section = "e"
        parts = ln.split()
        if len(parts) >= 3 and parts[0].isdigit():
            if section == "v":
                verts[int(parts[0])] = (float(parts[1]), float(parts[2]))
            elif section == "e":
                edges.append((int(parts[1]), int(parts[2])))
    used = {v for e in edges for v in e}
    return {v: xy for v, xy in verts.items() if v in used}, edges, press


def _number(text: str) -> float:
    """A number Surface Evolver printed; its ``(NaN)`` (a diverged run) becomes nan."""
    try:
        return float(text.strip("()"))
    except ValueError:
        return math.nan


def se_scene(template, verts, edges):
    """A lisfem Scene of Surface Evolver's mesh: interfaces found by walking from the triple
    point of ``template`` (the lisfem scene of the same file, string or axisymmetric) to the
    apex and the contacts; the model, tensions and bodies (targets, and each interface's sign
    in a body) are the template's. Surface Evolver keeps an edge's orientation when it splits
    it, so its edges run as the template's do."""
    from lisfem.model.scene import Scene
    from lisfem.model.builtin_terms import Body
    ids = sorted(verts)
    index = {v: i for i, v in enumerate(ids)}
    V = np.array([verts[v] for v in ids])
    E = np.array([(index[a], index[b]) for a, b in edges])
    lm = template.landmarks
    ends = {"wg": lm["apex"], "ow": lm["contact_ow"], "og": lm["contact_og"]}
    T = lm["triple"]          # the original vertices keep their ids (1-based in SE)
    adj = {}
    for k, (a, b) in enumerate(E):
        adj.setdefault(a, []).append((k, b))
        adj.setdefault(b, []).append((k, a))
    iface = np.full(len(E), -1)
    names = ("wg", "ow", "og")
    for k0, nb in adj[T]:
        path, cur, e = [k0], nb, k0
        while cur not in ends.values():
            e, cur = next((k, w) for k, w in adj[cur] if k != e)
            path.append(e)
        name = next(n for n, v in ends.items() if v == cur)
        iface[path] = names.index(name)
    first = {n: int(template.interface_edges(n)[0]) for n in names}
    tens = {n: float(template.tensions[first[n]]) for n in names}
    bodies = []
    for b in template.bodies:
        by_edge = {int(e): s for e, s in zip(b.edges, b.signs)}
        by_iface = {names.index(n): by_edge[e] for n, e in first.items() if e in by_edge}
        mine = [k for k, i in enumerate(iface) if i in by_iface]
        bodies.append(Body(b.name, tuple(mine), tuple(by_iface[iface[k]] for k in mine),
                           b.target))
    return Scene(model=template.model, vertices=V, edges=E,
                 tensions=np.array([tens[names[i]] for i in iface]),
                 fixed=np.zeros(len(V), bool), vertex_constraints=tuple(() for _ in V),
                 bodies=tuple(bodies),
                 edge_interface=iface, interface_names=names, landmarks=dict(lm),
                 metadata=dict(template.metadata))


def lisfem_process(n: int, cache: str, datafile: str = DATAFILE):
    """The whole ``lisfem run datafile --resolution n`` process: (seconds, theta_app rad)."""
    with tempfile.TemporaryDirectory() as tmp:
        js = os.path.join(tmp, "out.json")
        env = dict(os.environ, LISFEM_CACHE_DIR=cache,
                   PYTHONPATH=os.pathsep.join([ROOT, os.environ.get("PYTHONPATH", "")]))
        cmd = [sys.executable, "-m", "lisfem.cli", "run", datafile, "--resolution", str(n),
               "-q", "--json", js]
        subprocess.run(cmd, env=env, check=True, capture_output=True)     # warm the cache
        t0 = time.perf_counter()
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        seconds = time.perf_counter() - t0
        lis = json.load(open(js))["lis"]
        return seconds, math.radians(lis["theta_app_deg"])


def sweep_comparison(points: int, se_arc_path: str, se_path: str, exact_of):
    """A ``points``-point oil-volume sweep: one ``lisfem sweep`` process (straight edges at 16
    and 128 per interface; the extrapolated column as its answer) against one Surface Evolver
    process per point (linear model at 128 edges, arc model at 8). Prints the worst theta_app
    error over the sweep and the total seconds of each."""
    import lisfem
    values = np.geomspace(1e-4, 2e-2, points)
    print(f"\n{points}-point oil-volume sweep, oil area {values[0]:g} .. {values[-1]:g}")
    print(f"{'method':>52} {'worst err deg':>13} {'seconds':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in (16, 128):
            csv = os.path.join(tmp, f"sweep{n}.csv")
            env = dict(os.environ, PYTHONPATH=os.pathsep.join([ROOT, os.environ.get(
                "PYTHONPATH", "")]))
            cmd = [sys.executable, "-m", "lisfem.cli", "sweep", DATAFILE, "--set",
                   f"oil_volume={float(values[0])!r}:{float(values[-1])!r}:{points}",
                   "--resolution", str(n),
                   "--csv", csv, "-q"]
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            secs = time.perf_counter() - t0
            rows = lisfem.read_sweep_csv(csv)
            for key, label in (("theta_app", "finest"), ("theta_app_extrapolated",
                                                          "extrapolated")):
                worst = max(abs(math.degrees(float(r[key]) - exact_of(float(r["oil_volume"]))))
                            for r in rows)
                print(f"{f'lisfem sweep (1 process), {n} edges/iface, {label}':>52} {worst:>13.3e} "
                      f"{secs:>8.2f}")
        if shutil.which("evolver") is None:
            print("(no evolver on the PATH: Surface Evolver rows skipped)")
            return
        template = load_template()
        for path, k, arcs, label in ((se_path, 5, False, "SE linear, 128 edges/iface"),
                                     (se_arc_path, 1, True, "SE circular arcs, 8 edges/iface")):
            # one Surface Evolver process per point, each from the file's crude start
            text = open(path).read()
            errs, total = [], 0.0
            for v in values:
                p = os.path.join(tmp, "point.fe")
                with open(p, "w") as fh:
                    fh.write(re.sub(r"PARAMETER oil_volume = \S+",
                                    f"PARAMETER oil_volume = {float(v)!r}", text))
                t_se, verts, edges, press = run_se(p, k, arcs)
                total += t_se
                errs.append(_se_error(template, verts, edges, press, exact_of(v)))
            ok = [e for e in errs if math.isfinite(e)]
            note = "" if len(ok) == len(errs) else f", {len(errs) - len(ok)} diverged"
            worst = max(ok) if ok else math.inf
            print(f"{label + f' ({points} processes{note})':>52} {worst:>13.3e} {total:>8.2f}")
            # continuing from point to point (set body[2] target), as an SE user sweeping by
            # hand would: one process walking down from the file's oil volume, one walking up
            start = float(re.search(r"PARAMETER oil_volume = (\S+)", text).group(1))
            down = [v for v in values if v <= start][::-1]
            up = [v for v in values if v > start]
            errs, t_se = [], 0.0
            for leg in (down, up):
                if leg:
                    t, blocks = run_se_sweep(path, k, arcs, leg)
                    t_se += t
                    errs += [_se_error(template, *b, exact_of(v)) for b, v in zip(blocks, leg)]
            ok = [e for e in errs if math.isfinite(e)]
            note = "" if len(ok) == len(errs) else f", {len(errs) - len(ok)} diverged"
            worst = max(ok) if ok else math.inf
            print(f"{label + f' (2 processes, continued{note})':>52} {worst:>13.3e} "
                  f"{t_se:>8.2f}")


def _se_error(template, verts, edges, press, exact):
    m = se_measure(template, verts, edges, press)
    return math.inf if m is None else abs(math.degrees(m.theta_app - exact))


def se_measure(template, verts, edges, press):
    """:func:`lisfem.measure_lis` of Surface Evolver's mesh (:func:`se_scene`) with its
    pressures (droplet, oil); None where it diverged (no LIS shape to measure)."""
    import lisfem
    try:
        sc = se_scene(template, verts, edges)
        return lisfem.measure_lis(SimpleNamespace(scene=sc, pressures=dict(droplet=press[0],
                                                                            oil=press[1])))
    except (ValueError, StopIteration, KeyError, TypeError):     # SE diverged: no LIS shape
        return None


def run_se_sweep(path, k, arcs, values):
    """One Surface Evolver process: the schedule at the file's volume, then for each value
    ``set body[2] target v; g 200; hessian x3``; returns (seconds, [(verts, edges, press)])."""
    cmds = [se_schedule(k, arcs)]
    for i, v in enumerate(values):
        cmds.append(f"set body[2] target {float(v)!r}; g 200; hessian; hessian; hessian")
        cmds.append(f'printf "POINT {i}\\n"')
        cmds.append(REPORT)
    seconds, out = run_evolver(path, "\n".join(cmds), timeout=1200)
    # the printed markers, not their echo
    blocks = [parse_report(chunk) for chunk in re.split(r"(?m)^POINT \d+$", out)[1:]]
    while len(blocks) < len(values):
        blocks.append(({}, [], (math.nan, math.nan)))
    return seconds, blocks


def warm_solve(scene, **kw):
    """``lisfem.minimize(scene, **kw)`` in a warm process: (Solution, seconds of a second
    solve; the first compiles this resolution's shapes)."""
    import lisfem
    lisfem.minimize(scene, **kw)
    t0 = time.perf_counter()
    sol = lisfem.minimize(scene, **kw)
    return sol, time.perf_counter() - t0


def have_evolver() -> bool:
    """Whether an ``evolver`` binary is on the PATH; prints the note when it is not."""
    if shutil.which("evolver") is None:
        print("note: no `evolver` on the PATH (Debian package evolver-nox): Surface Evolver "
              "columns skipped")
        return False
    return True


def load_template():
    from lisfem.evolver import load_fe
    return load_fe(DATAFILE).scene


def cheapest(rows, key_err, key_t, target):
    ok = [r for r in rows if r[key_err] <= target]
    return min((r[key_t] for r in ok), default=None)


def plot_pareto(path, series):
    """theta_app error against seconds (log-log) to the PNG ``path``; ``series``: (rows, key of
    the seconds, matplotlib format, label), the rows' ``err`` their errors (rows that diverged,
    an infinite error, are left out)."""
    from lisfem.io.figure_style import figure_style, new_figure, save_figure
    with figure_style():              # lisfem's style; no pyplot, the rcParams untouched
        fig = new_figure(5.2, 3.8)
        ax = fig.subplots()
        for rows, key, fmt, label in series:
            ok = [r for r in rows if math.isfinite(r["err"])]
            ax.loglog([r[key] for r in ok], [r["err"] for r in ok], fmt, label=label)
        ax.set_xlabel("seconds")
        ax.set_ylabel(r"error of $\theta_{\rm app}$ ($^\circ$)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
    save_figure(fig, path, dpi=120)
    print(f"wrote {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-level", type=int, default=5,
                    help="refinements: 4 * 2^k edges per interface, k = 0..max (default 5)")
    ap.add_argument("--plot", help="write error against seconds (log-log) to this PNG")
    ap.add_argument("--sweep", type=int, default=20, metavar="POINTS",
                    help="points of the oil-volume sweep comparison (0: skip; default 20)")
    args = ap.parse_args(argv)
    sys.path.insert(0, ROOT)
    import lisfem
    from lisfem.lis import reference
    from lisfem.evolver import load_fe

    model = load_fe(DATAFILE)
    a = {k: math.radians(model.parameters[k]) for k in
         ("theta_o", "theta_w", "theta_g", "theta_ow_cb", "theta_og_cb")}
    exact = reference.lis_2d_exact(**a, droplet_area=model.parameters["droplet_volume"],
                                   oil_area=model.parameters["oil_volume"])
    print(f"2D LIS droplet ({os.path.relpath(DATAFILE, ROOT)}), exact theta_app "
          f"{math.degrees(exact.theta_app):.9f} deg; {time.strftime('%Y-%m-%d')}, "
          f"{os.cpu_count()} cores")
    have_se = have_evolver()
    cache = tempfile.mkdtemp(prefix="lisfem-bench-se-")
    se_rows, lf_rows, se_arc_rows = [], [], []
    print(f"\n{'edges/iface':>11} {'SE err deg':>11} {'SE s':>7} {'SE arc err':>11} "
          f"{'SE arc s':>8} {'lisfem err':>11} {'lisfem warm s':>13} {'lisfem proc s':>13}")
    tmp = tempfile.mkdtemp(prefix="lisfem-se-")
    se_path = os.path.join(tmp, "lis_droplet_2d_se.fe")
    se_arc_path = os.path.join(tmp, "lis_droplet_2d_se_arcs.fe")
    with open(se_path, "w") as fh:
        fh.write(se_datafile(open(DATAFILE).read()))
    with open(se_arc_path, "w") as fh:
        fh.write(se_datafile(open(DATAFILE).read(), arcs=True))

    def se_error(path, k, arcs):
        t_se, verts, edges, press = run_se(path, k, arcs)
        return dict(n=4 * 2 ** k, t=t_se,
                    err=_se_error(model.scene, verts, edges, press, exact.theta_app))
    for k in range(args.max_level + 1):
        n = 4 * 2 ** k
        se = se_arc = None
        if have_se:
            se = se_error(se_path, k, False)
            se_rows.append(se)
            se_arc = se_error(se_arc_path, k, True)
            se_arc_rows.append(se_arc)
        from lisfem.evolver.solve_file import prepare_scene
        sol, t_warm = warm_solve(prepare_scene(DATAFILE, resolution=n))
        err = abs(math.degrees(lisfem.measure_lis(sol).theta_app - exact.theta_app))
        t_proc, th_proc = lisfem_process(n, cache)
        lf = dict(n=n, err=err, t=t_warm, t_proc=t_proc)
        lf_rows.append(lf)
        se_txt = f"{se['err']:>11.3e} {se['t']:>7.3f}" if se else f"{'-':>11} {'-':>7}"
        se_arc_txt = (f"{se_arc['err']:>11.3e} {se_arc['t']:>8.3f}" if se_arc
                      else f"{'-':>11} {'-':>8}")
        print(f"{n:>11} {se_txt} {se_arc_txt} {err:>11.3e} {t_warm:>13.3f} {t_proc:>13.3f}",
              flush=True)
    # lisfem's circular-arc element (the same file's scene as arcs, m per interface)
    from lisfem.evolver.solve_file import prepare_scene
    from lisfem.mesh import to_arcs
    arc_rows = []
    print(f"\n{'arcs/iface':>10} {'lisfem arc err':>14} {'warm s':>7}")
    for m_arcs in (1, 2, 4):
        sol, t_arc = warm_solve(to_arcs(prepare_scene(DATAFILE, resolution=2 * m_arcs), None),
                                tol=1e-13)
        err = abs(math.degrees(lisfem.measure_lis(sol).theta_app - exact.theta_app))
        arc_rows.append(dict(n=m_arcs, err=max(err, 1e-15), t=t_arc))
        print(f"{m_arcs:>10} {err:>14.3e} {t_arc:>7.3f}", flush=True)
    print("\ncheapest time to reach each accuracy in theta_app (seconds; - : not reached)")
    print(f"{'target deg':>10} {'lisfem warm':>11} {'lisfem arc':>10} {'lisfem proc':>11} "
          f"{'SE proc':>9} {'SE arc proc':>11} {'SE/lisfem proc':>14}")
    for tgt in TARGETS_DEG:
        w = cheapest(lf_rows, "err", "t", tgt)
        wa = cheapest(arc_rows, "err", "t", tgt)
        p = cheapest(lf_rows, "err", "t_proc", tgt)
        e = cheapest(se_rows, "err", "t", tgt) if se_rows else None
        ea = cheapest(se_arc_rows, "err", "t", tgt) if se_arc_rows else None
        best_se = min((x for x in (e, ea) if x is not None), default=None)
        ratio = f"{best_se / p:.2f}" if (best_se and p) else "-"

        def f(x):
            return f"{x:.3f}" if x is not None else "-"

        print(f"{tgt:>10.0e} {f(w):>11} {f(wa):>10} {f(p):>11} {f(e):>9} {f(ea):>11} "
              f"{ratio:>14}")
    if args.plot:
        series = [(lf_rows, "t", "o-", "lisfem (warm solve)"),
                  (lf_rows, "t_proc", "s-", "lisfem (whole process)"),
                  (arc_rows, "t", "D-", "lisfem, circular arcs (warm solve)")]
        if se_rows:
            series += [(se_rows, "t", "^-", "Surface Evolver 2.70 (whole process)"),
                       (se_arc_rows, "t", "v-", "Surface Evolver, circular-arc model")]
        plot_pareto(args.plot, series)
    if args.sweep:
        def exact_of(oil):
            return reference.lis_2d_exact(**a, droplet_area=model.parameters["droplet_volume"],
                                          oil_area=oil).theta_app
        sweep_comparison(args.sweep, se_arc_path, se_path, exact_of)


if __name__ == "__main__":
    main()
