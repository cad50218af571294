"""lisfem and Surface Evolver side by side: accuracy against time on the 2D LIS droplet.

The same scene for both (the bundled ``datafiles/lis_droplet_2d.fe``: the paper's symmetric case,
oil area 0.002), measured with the same code (:func:`lisfem.measure_lis`: circle fit of the
droplet-gas interface), errors against the exact 2D solution (:mod:`lisfem.reference`, circular
arcs, independent of both solvers). Surface Evolver gets the datafile with lisfem's extensions
(INTERFACE, LANDMARK, NAME, the READ section) removed and a refine-then-Newton schedule of its
linear string model:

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

Usage: ``python benchmarks/bench_se.py [--max-level 5] [--plot out.png]``.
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


def se_datafile(text: str) -> str:
    """The datafile without lisfem's extensions (Surface Evolver rejects them)."""
    text = re.sub(r"\s+landmark \w+", "", text)
    text = re.sub(r"\s+interface \w+", "", text)
    text = re.sub(r"\s+name \w+", "", text)
    return text.split("\nread")[0] + "\n"


def se_schedule(k: int) -> str:
    return "g 2000; hessian; hessian; " + "r; g 1000; hessian; " * k


def run_se(path: str, k: int):
    """Run Surface Evolver; returns (seconds, vertices {id: xy}, edges [(tail, head)],
    pressures (droplet, oil))."""
    cmds = (se_schedule(k) + "\n"
            'printf "PRESSURES %.17g %.17g\\n", body[1].pressure, body[2].pressure\n'
            "list vertices\nlist edges\nq\n")
    t0 = time.perf_counter()
    out = subprocess.run(["evolver", path], input=cmds, capture_output=True, text=True,
                         timeout=600).stdout
    seconds = time.perf_counter() - t0
    verts, edges, section = {}, [], None
    press = None
    for ln in out.splitlines():
        if ln.startswith("PRESSURES"):
            press = tuple(map(float, ln.split()[1:3]))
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
    return seconds, verts, edges, press


def se_scene(template, verts, edges):
    """A lisfem Scene of Surface Evolver's mesh: interfaces found by walking from the triple
    point of ``template`` (the lisfem scene of the same file) to the apex and the contacts."""
    from lisfem.scene import Body, Scene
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
        path, prev, cur, e = [k0], T, nb, k0
        while cur not in ends.values():
            e, nxt = next((k, w) for k, w in adj[cur] if k != e)
            path.append(e)
            prev, cur = cur, nxt
        name = next(n for n, v in ends.items() if v == cur)
        iface[path] = names.index(name)
    tens = {n: float(template.tensions[template.interface_edges(n)[0]]) for n in names}
    drop = np.flatnonzero(iface <= 1)
    oil = np.flatnonzero(iface >= 1)
    return Scene(model="string", vertices=V, edges=E,
                 tensions=np.array([tens[names[i]] for i in iface]),
                 fixed=np.zeros(len(V), bool), vertex_constraints=tuple(() for _ in V),
                 bodies=(Body("droplet", tuple(drop), (1,) * len(drop), 0.5),
                         Body("oil", tuple(oil), (1,) * len(oil), 0.002)),
                 edge_interface=iface, interface_names=names, landmarks=dict(lm),
                 metadata=dict(template.metadata))


def lisfem_process(n: int, cache: str):
    """The whole ``lisfem run FILE --resolution n`` process: (seconds, theta_app rad)."""
    with tempfile.TemporaryDirectory() as tmp:
        js = os.path.join(tmp, "out.json")
        env = dict(os.environ, LISFEM_CACHE_DIR=cache,
                   PYTHONPATH=os.pathsep.join([ROOT, os.environ.get("PYTHONPATH", "")]))
        cmd = [sys.executable, "-m", "lisfem.cli", "run", DATAFILE, "--resolution", str(n),
               "-q", "--json", js]
        subprocess.run(cmd, env=env, check=True, capture_output=True)     # warm the cache
        t0 = time.perf_counter()
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        seconds = time.perf_counter() - t0
        lis = json.load(open(js))["lis"]
        return seconds, math.radians(lis["theta_app_deg"])


def cheapest(rows, key_err, key_t, target):
    ok = [r for r in rows if r[key_err] <= target]
    return min((r[key_t] for r in ok), default=None)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-level", type=int, default=5,
                    help="refinements: 4 * 2^k edges per interface, k = 0..max (default 5)")
    ap.add_argument("--plot", help="write error against seconds (log-log) to this PNG")
    args = ap.parse_args(argv)
    sys.path.insert(0, ROOT)
    import lisfem
    from lisfem import reference
    from lisfem.fe import load_fe

    model = load_fe(DATAFILE)
    a = {k: math.radians(model.parameters[k]) for k in
         ("theta_o", "theta_w", "theta_g", "theta_ow_cb", "theta_og_cb")}
    exact = reference.lis_2d_exact(**a, droplet_area=model.parameters["droplet_volume"],
                                   oil_area=model.parameters["oil_volume"])
    print(f"2D LIS droplet ({os.path.relpath(DATAFILE, ROOT)}), exact theta_app "
          f"{math.degrees(exact.theta_app):.9f} deg; {time.strftime('%Y-%m-%d')}, "
          f"{os.cpu_count()} cores")
    have_se = shutil.which("evolver") is not None
    if not have_se:
        print("note: no `evolver` on the PATH (Debian package evolver-nox): Surface Evolver "
              "columns skipped")
    cache = tempfile.mkdtemp(prefix="lisfem-bench-se-")
    se_rows, lf_rows = [], []
    print(f"\n{'edges/iface':>11} {'SE err deg':>11} {'SE s':>7} {'lisfem err':>11} "
          f"{'lisfem warm s':>13} {'lisfem proc s':>13}")
    tmp = tempfile.mkdtemp(prefix="lisfem-se-")
    se_path = os.path.join(tmp, "lis_droplet_2d_se.fe")
    with open(se_path, "w") as fh:
        fh.write(se_datafile(open(DATAFILE).read()))
    for k in range(args.max_level + 1):
        n = 4 * 2 ** k
        se = None
        if have_se:
            t_se, verts, edges, press = run_se(se_path, k)
            sc = se_scene(model.scene, verts, edges)
            m = lisfem.measure_lis(SimpleNamespace(scene=sc, pressures=dict(
                droplet=press[0], oil=press[1])))
            se = dict(n=n, err=abs(math.degrees(m.theta_app - exact.theta_app)), t=t_se)
            se_rows.append(se)
        from lisfem.fe.driver import prepare_scene
        scene = prepare_scene(DATAFILE, resolution=n)
        lisfem.minimize(scene)                     # compile this resolution's shapes
        t0 = time.perf_counter()
        sol = lisfem.minimize(scene)
        t_warm = time.perf_counter() - t0
        err = abs(math.degrees(lisfem.measure_lis(sol).theta_app - exact.theta_app))
        t_proc, th_proc = lisfem_process(n, cache)
        lf = dict(n=n, err=err, t=t_warm, t_proc=t_proc)
        lf_rows.append(lf)
        se_txt = f"{se['err']:>11.3e} {se['t']:>7.3f}" if se else f"{'-':>11} {'-':>7}"
        print(f"{n:>11} {se_txt} {err:>11.3e} {t_warm:>13.3f} {t_proc:>13.3f}", flush=True)
    print("\ncheapest time to reach each accuracy in theta_app (seconds; - : not reached)")
    print(f"{'target deg':>10} {'lisfem warm':>11} {'lisfem proc':>11} {'SE proc':>9} "
          f"{'SE/lisfem proc':>14}")
    for tgt in TARGETS_DEG:
        w = cheapest(lf_rows, "err", "t", tgt)
        p = cheapest(lf_rows, "err", "t_proc", tgt)
        e = cheapest(se_rows, "err", "t", tgt) if se_rows else None
        ratio = f"{e / p:.2f}" if (e and p) else "-"

        def f(x):
            return f"{x:.3f}" if x is not None else "-"

        print(f"{tgt:>10.0e} {f(w):>11} {f(p):>11} {f(e):>9} {ratio:>14}")
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(5.2, 3.8))
        ax.loglog([r["t"] for r in lf_rows], [r["err"] for r in lf_rows], "o-",
                  label="lisfem (warm solve)")
        ax.loglog([r["t_proc"] for r in lf_rows], [r["err"] for r in lf_rows], "s-",
                  label="lisfem (whole process)")
        if se_rows:
            ax.loglog([r["t"] for r in se_rows], [r["err"] for r in se_rows], "^-",
                      label="Surface Evolver 2.70 (whole process)")
        ax.set_xlabel("seconds")
        ax.set_ylabel("theta_app error (deg)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
