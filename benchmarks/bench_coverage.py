"""Do the error bars cover the truth on any machine? Coverage of ``solve_with_error``'s estimates
under the round-off perturbation mode (:mod:`lisfem.runtime.roundoff`).

For the random LIS sets of ``tests/test_accuracy.py`` (2D: the first ``--sets2d`` (12) of
:func:`lisfem.lis.reference.random_lis_sets` seed 1, exact answers) and ``bench_accuracy.py`` (3D:
seed 3, ``--sets3d`` (6), the Young-Laplace shooting reference at ``rtol=1e-13``), every
accuracy ``A`` of ``--accuracy`` and every perturbation seed of ``--seeds``
(``LISFEM_PERTURB=EPS:SEED``; seed
``-1`` runs unperturbed), ``solve_with_error(scene, accuracy=A)`` is run and every estimated
quantity's ``error()`` is compared with its true error ``|best() - exact|``. One JSON line per
(set, accuracy, seed) goes to ``--out`` as it finishes (an interrupted run resumes: the lines
already there are skipped); ``--report`` prints the Markdown tables of docs/accuracy.md from
such a file: per model, accuracy and seed the number of estimates, how many fall below their
true error (must be 0), the smallest and the median ratio estimate/true error.

    python benchmarks/bench_coverage.py --out /tmp/coverage.jsonl            # the study (~1 h)
    python benchmarks/bench_coverage.py --report /tmp/coverage.jsonl         # its tables
    python benchmarks/bench_coverage.py --quick --out /tmp/q.jsonl           # 3 + 1 sets

An estimate "at the noise floor" is one at its solve's noise floor (the relative estimate that
several quantities of the solve share: the residual floor is one number for all) or below it (a
quantity's own measured floor): there the true error is below what the solver resolves, and the
ratio says how far below; the last column is the median of the others. A true error of exactly 0 gives
the ratio inf (left out of the medians).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import numpy as np  # noqa: E402

import lisfem  # noqa: E402
from lisfem.lis import reference  # noqa: E402
from lisfem.runtime import roundoff
from lisfem.accuracy import solve_with_error  # noqa: E402

QUANTITIES = (("theta_app", "theta_app"), ("pressure_droplet", "dP_wg"),
              ("pressure_oil", "dP_og"), ("h", "h"), ("r", "r"),
              ("pressure_ratio", "pressure_ratio"), ("energy", "energy"))
ACCURACIES = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)


def cases(n2, n3):
    """``(model, index, angles in radians, oil volume, name -> exact value)``."""
    out = []
    for model, count, seed in (("string", n2, 1), ("axisymmetric", n3, 3)):
        for k, (deg, oil, ref) in enumerate(reference.random_lis_sets(model, count, seed,
                                                                      rtol=1e-13)):
            truth = {n: float(getattr(ref, a)) for n, a in QUANTITIES
                     if getattr(ref, a, None) is not None
                     and not (model == "axisymmetric" and n == "energy")}
            out.append((model, k, {n: math.radians(v) for n, v in deg.items()}, oil, truth))
    return out


def run_one(model, angles, oil, truth, accuracy):
    t0 = time.perf_counter()
    sc = lisfem.lis_droplet(model, **angles, droplet_volume=1.0, oil_volume=oil, resolution=16)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lisfem.SaddleWarning)
        est = solve_with_error(sc, accuracy=accuracy, levels=4)
    rec = dict(success=bool(est.success), met=bool(est.target_met),
               seconds=time.perf_counter() - t0, edges=list(est.edges), quantities={})
    if not est.success:
        return rec
    for name, exact in truth.items():
        if name not in est.best_values:
            continue
        rec["quantities"][name] = dict(
            exact=exact, best=est.best(name), error=est.error(name),
            true_error=abs(est.best(name) - exact), asymptotic=bool(est.asymptotic[name]),
            levels=[m[name] for m in est.level_measures])
    return rec


def study(args):
    done = set()
    if os.path.exists(args.out):
        with open(args.out) as f:
            for line in f:
                r = json.loads(line)
                done.add((r["model"], r["set"], r["accuracy"], r["seed"]))
    all_cases = cases(args.sets2d, args.sets3d)
    with open(args.out, "a") as f:
        for acc in args.accuracy:
            for seed in args.seeds:
                if seed < 0:
                    os.environ.pop(roundoff.ENV, None)
                else:
                    os.environ[roundoff.ENV] = f"{args.eps:g}:{seed}"
                for model, k, angles, oil, truth in all_cases:
                    if (model, k, acc, seed) in done:
                        continue
                    rec = run_one(model, angles, oil, truth, acc)
                    rec.update(model=model, set=k, accuracy=acc, seed=seed, eps=args.eps)
                    f.write(json.dumps(rec) + "\n")
                    f.flush()
                    worst = min((q["error"] / q["true_error"] if q["true_error"] else math.inf
                                 for q in rec["quantities"].values()), default=math.nan)
                    print(f"{model:<12} #{k:<2} A={acc:.0e} seed={seed:<2} "
                          f"edges={max(rec['edges'] or [0]):<5} {rec['seconds']:6.1f} s "
                          f"smallest est/true {worst:.3g}", flush=True)


def _ratio(q):
    return q["error"] / q["true_error"] if q["true_error"] > 0 else math.inf


def _relative_estimate(q):
    return q["error"] / max(abs(x) for x in q["levels"])


def _solve_floor(rec):
    """The relative noise floor of one solve: the relative estimate (error / max|levels|)
    that two or more of its quantities share (the residual floor is one number for every
    quantity), or None."""
    counts = {}
    for q in rec["quantities"].values():
        key = float(f"{_relative_estimate(q):.4g}")
        counts[key] = counts.get(key, 0) + 1
    shared = [k for k, c in counts.items() if c >= 2]
    return max(shared) if shared else None


def _at_floor(q, floor) -> bool:
    """Whether the estimate sits at its noise floor (the solve's shared floor, or below it:
    a per-quantity measured floor) rather than at a discretisation estimate."""
    return floor is not None and _relative_estimate(q) <= 1.001 * floor


def report(path):
    rows = [json.loads(line) for line in open(path)]
    groups = {}
    for r in rows:
        floor = _solve_floor(r)
        for name, q in r["quantities"].items():
            groups.setdefault((r["model"], r["accuracy"], r["seed"]), []).append(
                (name, _ratio(q), r, _at_floor(q, floor)))
    print("| model | accuracy | seed | sets | estimates | below true error | smallest est/true "
          "| median est/true | at the noise floor | median est/true above it |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for (model, acc, seed), items in sorted(groups.items()):
        ratios = [x for _, x, _, _ in items]
        finite = [x for x in ratios if math.isfinite(x)]
        above = [x for _, x, _, f in items if not f and math.isfinite(x)]
        nsets = len({r["set"] for _, _, r, _ in items})
        print(f"| {'2D' if model == 'string' else '3D'} | {acc:.0e} | "
              f"{'none' if seed < 0 else seed} | {nsets} | {len(ratios)} | "
              f"{sum(x < 1 for x in ratios)} | {min(ratios):.2f} | "
              f"{np.median(finite) if finite else math.inf:.1f} | "
              f"{sum(f for *_, f in items)} | "
              f"{np.median(above) if above else math.nan:.1f} |")
    for label, keep in (("2D", "string"), ("3D", "axisymmetric"), ("all", None)):
        items = [it for (model, _, _), v in groups.items() if keep in (None, model) for it in v]
        if not items:
            continue
        ratios = [x for _, x, _, _ in items]
        finite = [x for x in ratios if math.isfinite(x)]
        above = [x for _, x, _, f in items if not f and math.isfinite(x)]
        print(f"| **{label}** | all | all | | {len(ratios)} | {sum(x < 1 for x in ratios)} | "
              f"{min(ratios):.2f} | {np.median(finite):.1f} | {sum(f for *_, f in items)} | "
              f"{np.median(above) if above else math.nan:.1f} |")
    print()
    per = {}
    for (model, _, _), items in groups.items():
        for name, x, _, _ in items:
            per.setdefault((model, name), []).append(x)
    print("| model | quantity | estimates | below true error | smallest est/true | "
          "median est/true |")
    print("|---|---|---:|---:|---:|---:|")
    for (model, name), ratios in sorted(per.items()):
        finite = [x for x in ratios if math.isfinite(x)]
        print(f"| {'2D' if model == 'string' else '3D'} | {name} | {len(ratios)} | "
              f"{sum(x < 1 for x in ratios)} | {min(ratios):.2f} | "
              f"{np.median(finite) if finite else math.inf:.1f} |")
    bad = [(r["model"], r["set"], r["accuracy"], r["seed"], name, round(x, 3))
           for (_, _, _), items in groups.items() for name, x, r, _ in items if x < 1]
    failed = [(r["model"], r["set"], r["accuracy"], r["seed"]) for r in rows if not r["success"]]
    total = sum(len(v) for v in groups.values())
    print(f"\n{total} estimates over {len(rows)} solves; "
          + (f"{len(bad)} below their true error: {bad}" if bad else
             "every estimate covers its true error")
          + (f"; failed solves: {failed}" if failed else ""))
    return 1 if bad or failed else 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", help="JSON lines written here (resumed if present)")
    ap.add_argument("--report", metavar="FILE", help="print the tables of a finished --out")
    ap.add_argument("--quick", action="store_true", help="3 2D sets, 1 3D set, A=1e-5, 1e-8")
    ap.add_argument("--sets2d", type=int, default=None)
    ap.add_argument("--sets3d", type=int, default=None)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--eps", type=float, default=1e-13)
    ap.add_argument("--accuracy", type=float, nargs="+", default=None)
    args = ap.parse_args(argv)
    if args.report:
        return report(args.report)
    if not args.out:
        ap.error("--out or --report is needed")
    if args.sets2d is None:
        args.sets2d = 3 if args.quick else 12
    if args.sets3d is None:
        args.sets3d = 1 if args.quick else 6
    args.accuracy = args.accuracy or ([1e-5, 1e-8] if args.quick else list(ACCURACIES))
    study(args)
    return report(args.out)


if __name__ == "__main__":
    sys.exit(main())
