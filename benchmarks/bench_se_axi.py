"""lisfem and Surface Evolver side by side on the axisymmetric LIS droplet (3D).

The axisymmetric counterpart of :mod:`bench_se` (its helpers do the runs, the read-back and the
measurement): the bundled ``datafiles/lis_droplet_axi.fe`` (droplet volume 1, ridge ring 0.002)
for both programs, measured with the same code (:func:`lisfem.measure_lis` on Surface
Evolver's mesh), errors against the independent Young-Laplace shooting reference
:func:`lisfem.lis.reference.lis_axisymmetric_reference` at ``rtol = 1e-12``.

Surface Evolver has no axisymmetric string model, so :func:`se_axi_datafile` writes the scene
as named quantities of its linear string model (x = r, y = z):

* each interface's surface energy ``gamma 2 pi integral x ds`` (``edge_scalar_integral``,
  exact for straight edges: the conical frustum), the edges' own tension set to 0;
* each body's volume ``pi closed integral x^2 dy`` (``edge_vector_integral``, q2 = pi x^2,
  with the orientation the datafile's faces give each edge: ``name-`` for -1) as a FIXED
  quantity. Along the axis x = 0 and the substrate y = 0 the integrand vanishes, so the
  boundary pieces there need no edges. It equals lisfem's ``-2 pi x y dx`` edge by edge up to
  ``d(pi x^2 y)``, which telescopes to 0 between the ends of each body's edge chain (on the
  axis or the substrate). Each quantity's Lagrange multiplier (``vol_droplet.pressure``) is
  the body's pressure ``dE/dV``, lisfem's convention;
* the wetting energies of the contact vertices (the datafile's constraint ENERGY ``pi x^2``
  terms) as ``vertex_scalar_integral`` energies on those vertices: with constraint energies,
  Surface Evolver 2.70a crashes (segmentation fault) in ``hessian`` after converting them to
  named quantities in the string model;
* the constraints as in the datafile (axis x = 0 for the apex, y = 0 for the contacts, the
  substrate as a NONNEGATIVE wall).

At the same mesh Surface Evolver's total energy is lisfem's (:func:`same_mesh_energy`, equal
to round-off, printed for its finest level; ``tests/test_se_axi.py`` checks it). Its
circular-arc model is not used: ``circular_arc_length`` / ``circular_arc_area`` are planar
length and area, with no axisymmetric counterpart among its methods. Its ``quadratic`` model
(these quantities on parabolic edges) was tried: energy errors of 5e-7 at 4 edges per
interface but theta_app errors of 0.06 / 0.01 deg at 4 / 8 edges, and it diverged at 16.

Schedule (linear model): ``g 2000; hessian; hessian``, then per level
``r; g 2000; hessian; hessian`` (:func:`se_schedule`). It converges, 4x less error per
doubling, through 1024 edges per interface (the finest level run, about 40 s; each level
costs twice the previous). Tried, after the same start: the 2D benchmark's
``r; g 1000; hessian`` converges to 64 edges, but at 128 its energy is further from the
reference than at 64 (a Newton step raised it) and one more ``hessian`` diverges. These
diverged: ``r; g 1000; hessian; hessian`` (with or without a third ``hessian``) at 64 edges,
``r; g 1500; hessian; hessian`` at 256, ``r; g 100; hessian`` at 128, ``r; hessian; hessian``
(no gradient steps) and ``hessian_normal off`` at 16; ``r; g 500; hessian; hessian`` was 27 deg
off at 32. ``hessian_seek`` for ``hessian`` stalled near 0.02 deg, gradient steps alone
(``r; g 3000``) near 0.16 deg; ``r; V; g 1000; hessian`` (vertex averaging) gave the 2D
schedule's numbers; ``g 3000`` or ``g 4000`` per level are 5-7 % more accurate than
``g 2000`` at 1.5-2x its time. Surface Evolver's numbers depend on the schedule: these are for
this one.

Usage: ``python benchmarks/bench_se_axi.py [--max-level 9] [--se-max-level 8] [--plot out.png]``.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import bench_se  # noqa: E402  (the 2D benchmark's helpers)

ROOT = bench_se.ROOT
DATAFILE = os.path.join(ROOT, "datafiles", "lis_droplet_axi.fe")
REF_RTOL = 1e-12

_SECTIONS = ("vertices", "edges", "faces", "bodies", "read")


def se_axi_datafile(text: str) -> str:
    """Surface Evolver's datafile (linear string model, named quantities) of lisfem's
    axisymmetric datafile ``text`` (see the module docstring): quantities ``surf_<interface>``,
    ``vol_<body name>`` (FIXED) and ``wet_c<constraint>`` (the constraint energies, on the
    vertices of that constraint)."""
    sec = {"head": []}
    cur = "head"
    for ln in text.splitlines():
        words = ln.split("//")[0].split()
        if len(words) == 1 and words[0].lower() in _SECTIONS:
            cur = words[0].lower()
            sec[cur] = []
            continue
        sec[cur].append(ln)
    # head: no AXISYMMETRIC; constraint energies become vertex quantities
    head, energies, con, take = [], {}, None, False
    for ln in sec["head"]:
        code = ln.split("//")[0].strip()
        m = re.match(r"(?i)constraint\s+(\d+)", code)
        if m:
            con = int(m.group(1))
        if code.upper() == "AXISYMMETRIC":
            continue
        if code.lower() == "energy:":
            take = True
            continue
        if take:
            energies[con] = re.sub(r"(?i)^e1:\s*", "", code)
            take = False
            continue
        head.append(ln)
    # bodies: face -> (quantity name, target); faces: edge -> [(quantity, sign)]
    vols, target = {}, {}
    for ln in sec.get("bodies", []):
        w = ln.split("//")[0].split()
        if w:
            m = re.search(r"(?i)\bname\s+(\w+)", ln)
            q = "vol_" + (m.group(1) if m else w[0])
            vols[int(w[1])] = q
            target[q] = w[w.index("volume") + 1]
    on_edge = {}
    for ln in sec.get("faces", []):
        w = ln.split("//")[0].split()
        if w and int(w[0]) in vols:
            for e in w[1:]:
                on_edge.setdefault(abs(int(e)), []).append(
                    vols[int(w[0])] + ("-" if int(e) < 0 else ""))
    # edges: tension 0, then the volume quantities, then the surface one (a line must not
    # end in "name-": Surface Evolver would read the next line as the rest of an expression)
    edges, tension = [], {}
    for ln in sec["edges"]:
        code, _, comment = ln.partition("//")
        w = code.split()
        if not w:
            edges.append(ln)
            continue
        iface = w[w.index("interface") + 1]
        tension.setdefault(iface, w[w.index("tension") + 1])
        if w[w.index("tension") + 1] != tension[iface]:
            raise ValueError(f"interface {iface}: edges of different tensions")
        edges.append("  ".join(w[:3] + ["tension 0"] + on_edge.get(int(w[0]), [])
                               + [f"surf_{iface}"]))
    verts = []
    for ln in sec["vertices"]:
        code = ln.split("//")[0]
        m = re.search(r"(?i)\bconstraints?\s+(\d+)", code)
        verts.append(code.rstrip() + (f" wet_c{m.group(1)}" if m and int(m.group(1))
                                      in energies else ""))
    quants = [f"quantity wet_c{c} energy method vertex_scalar_integral\n"
              f"scalar_integrand: {e}" for c, e in energies.items()]
    quants += [f"quantity surf_{i} energy method edge_scalar_integral\n"
               f"scalar_integrand: 2*pi*({t})*x" for i, t in tension.items()]
    quants += [f"quantity {q} fixed = {target[q]} method edge_vector_integral\n"
               "vector_integrand:\nq1: 0\nq2: pi*x^2" for q in vols.values()]
    out = "\n".join(head + quants + ["", "vertices"] + verts + ["", "edges"] + edges
                    + ["", "read", ""])
    return bench_se.se_datafile(out)


#: what :func:`run_se_axi` prints after the schedule (:func:`bench_se.parse_report` reads it)
REPORT = ('printf "PRESSURES %.17g %.17g\\n", vol_droplet.pressure, vol_oil.pressure\n'
          'printf "ENERGY %.17g\\n", total_energy\nlist vertices\nlist edges')


def se_schedule(k: int) -> str:
    """``g 2000; hessian; hessian``, then ``k`` times ``r; g 2000; hessian; hessian`` (the
    module docstring lists the others tried)."""
    return "g 2000; hessian; hessian; " + "r; g 2000; hessian; hessian; " * k


def run_se_axi(path: str, k: int, schedule=se_schedule) -> dict:
    """One Surface Evolver process: ``schedule(k)`` then :data:`REPORT`; the seconds, the
    mesh read back, the pressures and the total energy."""
    seconds, out = bench_se.run_evolver(path, schedule(k) + "\n" + REPORT)
    verts, edges, press = bench_se.parse_report(out)
    m = re.search(r"(?m)^ENERGY (\S+)", out)
    return dict(t=seconds, verts=verts, edges=edges, press=press,
                energy=bench_se._number(m.group(1)) if m else math.nan)


def reference_answer(parameters: dict):
    """The shooting reference at the datafile's parameters (degrees there)."""
    from lisfem.lis import reference
    a = {k: math.radians(parameters[k]) for k in
         ("theta_o", "theta_w", "theta_g", "theta_ow_cb", "theta_og_cb")}
    return reference.lis_axisymmetric_reference(
        **a, droplet_volume=parameters["droplet_volume"],
        oil_volume=parameters["oil_volume"], rtol=REF_RTOL)


def errors(m, energy, ref) -> dict:
    """theta_app error (deg), relative pressure and energy errors against ``ref``; infinite
    where there is no measurement (a diverged run)."""
    if m is None or not math.isfinite(energy):
        return dict(err=math.inf, dp_wg=math.inf, dp_og=math.inf, e=math.inf)
    return dict(err=abs(math.degrees(m.theta_app - ref.theta_app)),
                dp_wg=abs(m.dP_wg / ref.dP_wg - 1), dp_og=abs(m.dP_og / ref.dP_og - 1),
                e=abs(energy / ref.energy - 1))


def same_mesh_energy(template, run) -> float:
    """lisfem's energy (:func:`lisfem.model.integrals.energy`) of Surface Evolver's mesh, with the
    template's wetting terms (the contact vertices keep their ids under refinement)."""
    from dataclasses import replace
    from lisfem.model.integrals import energy
    sc = bench_se.se_scene(template, run["verts"], run["edges"])
    return energy(replace(sc, point_terms=template.point_terms))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-level", type=int, default=9,
                    help="refinements: 4 * 2^k edges per interface, k = 0..max (default 9)")
    ap.add_argument("--se-max-level", type=int, default=8,
                    help="Surface Evolver only up to this level (default 8: 1024 edges per "
                         "interface take it 40 s, each level twice the previous)")
    ap.add_argument("--plot", help="write error against seconds (log-log) to this PNG")
    args = ap.parse_args(argv)
    se_max = min(args.max_level, args.se_max_level)
    sys.path.insert(0, ROOT)
    import lisfem
    from lisfem.evolver import load_fe
    from lisfem.evolver.solve_file import prepare_scene
    from lisfem.mesh import to_arcs

    model = load_fe(DATAFILE)
    template = model.scene
    t0 = time.perf_counter()
    ref = reference_answer(model.parameters)
    t_ref = time.perf_counter() - t0
    print(f"axisymmetric LIS droplet ({os.path.relpath(DATAFILE, ROOT)}); "
          f"{time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores")
    print(f"reference (Young-Laplace shooting, rtol {REF_RTOL:g}, {t_ref:.2f} s): theta_app "
          f"{math.degrees(ref.theta_app):.12f} deg, dP_wg {ref.dP_wg:.12f}, "
          f"dP_og {ref.dP_og:.12f}, energy {ref.energy:.12f}")
    have_se = bench_se.have_evolver()
    tmp = tempfile.mkdtemp(prefix="lisfem-se-axi-")
    se_path = os.path.join(tmp, "lis_droplet_axi_se.fe")
    with open(se_path, "w") as fh:
        fh.write(se_axi_datafile(open(DATAFILE).read()))
    cache = tempfile.mkdtemp(prefix="lisfem-bench-se-axi-")
    print("\nerrors: theta_app in deg; pressures dP_wg, dP_og and the energy relative")
    head = (f"{'edges/iface':>11} | {'SE th err':>9} {'dP_wg':>8} {'dP_og':>8} {'energy':>8} "
            f"{'SE s':>6} | {'lisfem th':>9} {'dP_wg':>8} {'dP_og':>8} {'energy':>8} "
            f"{'warm s':>6} {'proc s':>6}")
    print(head)

    def cells(e):
        return (f"{e['err']:>9.2e} {e['dp_wg']:>8.1e} {e['dp_og']:>8.1e} {e['e']:>8.1e}")

    se_rows, lf_rows, last_se = [], [], None
    for k in range(args.max_level + 1):
        n = 4 * 2 ** k
        se_txt = f"{'-':>9} {'-':>8} {'-':>8} {'-':>8} {'-':>6}"
        if have_se and k <= se_max:
            run = run_se_axi(se_path, k)
            m = bench_se.se_measure(template, run["verts"], run["edges"], run["press"])
            se = dict(n=n, t=run["t"], **errors(m, run["energy"], ref))
            se_rows.append(se)
            last_se = (n, run, m)
            se_txt = f"{cells(se)} {se['t']:>6.2f}"
        sol, t_warm = bench_se.warm_solve(prepare_scene(DATAFILE, resolution=n))
        t_proc, th_proc = bench_se.lisfem_process(n, cache, DATAFILE)
        m = lisfem.measure_lis(sol)
        if abs(th_proc - m.theta_app) > 1e-9:     # the process must give the warm solve's answer
            print(f"note: lisfem run at {n} edges gave theta_app {math.degrees(th_proc)!r} "
                  f"deg, the warm solve {math.degrees(m.theta_app)!r}")
        lf = dict(n=n, t=t_warm, t_proc=t_proc, **errors(m, sol.energy, ref))
        lf_rows.append(lf)
        print(f"{n:>11} | {se_txt} | {cells(lf)} {t_warm:>6.3f} {t_proc:>6.2f}", flush=True)
    if last_se:
        n, run, m = last_se
        print(f"\nSurface Evolver at {n} edges/iface: energy {run['energy']:.12f} (lisfem's "
              f"energy of the same mesh {same_mesh_energy(template, run):.12f}), "
              f"theta_app {math.degrees(m.theta_app):.9f} deg, dP_wg {m.dP_wg:.9f}, "
              f"dP_og {m.dP_og:.9f}" if m else f"\nSurface Evolver at {n} edges/iface: "
              "diverged")
    # lisfem's circular-arc element (m arcs per interface), warm
    arc_rows = []
    print(f"\n{'arcs/iface':>10} {'lisfem arc th':>13} {'dP_wg':>8} {'dP_og':>8} "
          f"{'energy':>8} {'warm s':>7}")
    for m_arcs in (1, 2, 4, 8, 16):
        sc = to_arcs(prepare_scene(DATAFILE, resolution=max(4, 2 * m_arcs)), [m_arcs] * 3)
        sol, t_arc = bench_se.warm_solve(sc, tol=1e-13)
        e = errors(lisfem.measure_lis(sol), sol.energy, ref)
        arc_rows.append(dict(n=m_arcs, t=t_arc, **e))
        print(f"{m_arcs:>10} {e['err']:>13.3e} {e['dp_wg']:>8.1e} {e['dp_og']:>8.1e} "
              f"{e['e']:>8.1e} {t_arc:>7.3f}", flush=True)
    print("\ncheapest time to reach each accuracy in theta_app (seconds; - : not reached)")
    print(f"{'target deg':>10} {'lisfem warm':>11} {'lisfem arc':>10} {'lisfem proc':>11} "
          f"{'SE proc':>8} {'SE/lisfem proc':>14} {'SE/lisfem warm':>14}")

    def f(x):
        return f"{x:.3f}" if x is not None else "-"

    def ratio(a, b):
        return f"{a / b:.1f}" if (a and b) else "-"

    for tgt in bench_se.TARGETS_DEG:
        w = bench_se.cheapest(lf_rows, "err", "t", tgt)
        wa = bench_se.cheapest(arc_rows, "err", "t", tgt)
        p = bench_se.cheapest(lf_rows, "err", "t_proc", tgt)
        e = bench_se.cheapest(se_rows, "err", "t", tgt)
        print(f"{tgt:>10.0e} {f(w):>11} {f(wa):>10} {f(p):>11} {f(e):>8} {ratio(e, p):>14} "
              f"{ratio(e, w):>14}")
    if args.plot:
        series = [(lf_rows, "t", "o-", "lisfem (warm solve)"),
                  (lf_rows, "t_proc", "s-", "lisfem (whole process)"),
                  (arc_rows, "t", "D-", "lisfem, circular arcs (warm solve)")]
        if se_rows:
            series.append((se_rows, "t", "^-", "Surface Evolver 2.70 (whole process)"))
        bench_se.plot_pareto(args.plot, series)


if __name__ == "__main__":
    main()
