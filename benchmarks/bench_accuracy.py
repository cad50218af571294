"""What an accuracy target costs, and how honest the error estimates are.

For random physically valid parameter sets (seeded; the sampler of ``tests/test_robust_start.py``:
Neumann angles 8-172 deg summing to 360, Cassie-Baxter angles 2-85 deg, 2D pressure ratios
2e-3..5, 3D oil/droplet volume ratios 1e-4..0.05) and the exact catalogue (circle, 2D cap,
sphere, 3D cap), ``lisfem.solve_with_error(scene, accuracy=A)`` is run for several ``A``; each
row reports, for the quantity named, the accuracy asked, the accuracy reached (true relative
error of ``best()`` against the exact solution: ``lisfem.lis.reference``), the estimate
(``error()`` relative), their ratio estimate/true (must be >= 1: an honest estimate), the finest
edges per interface and the seconds of the call (compilation included for the first of a mesh
size). Times are printed, never asserted.

    python benchmarks/bench_accuracy.py             # 8 2D sets, 3 3D sets, A = 1e-6, 1e-8, 1e-10
    python benchmarks/bench_accuracy.py --quick     # 3 2D sets, 1 3D set, A = 1e-6, 1e-8
    python benchmarks/bench_accuracy.py --sets 40   # the study of docs/accuracy.md
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
import warnings


sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import lisfem  # noqa: E402
from lisfem.exact import reference  # noqa: E402
from lisfem.lis import reference as lis_reference  # noqa: E402
from lisfem.accuracy import solve_with_error  # noqa: E402

LIS_QUANTITIES = (("theta_app", "theta_app"), ("pressure_droplet", "dP_wg"),
                  ("pressure_oil", "dP_og"), ("h", "h"), ("r", "r"),
                  ("pressure_ratio", "pressure_ratio"), ("energy", "energy"))


def random_sets(model, count, seed):
    """``(angles in radians, oil volume, reference)`` sets (:func:`lisfem.lis.reference.random_lis_sets`)."""
    return [({k: math.radians(v) for k, v in deg.items()}, oil, ref)
            for deg, oil, ref in lis_reference.random_lis_sets(model, count, seed, rtol=1e-13)]


def lis_truth(ref, model):
    """name -> exact value of the estimated LIS quantities (the 2D energy of the half scene;
    the 3D reference has no energy)."""
    out = {}
    for name, attr in LIS_QUANTITIES:
        v = getattr(ref, attr, None)
        if v is not None and not (model == "axisymmetric" and name == "energy"):
            out[name] = float(v)
    return out


def catalogue_cases():
    """``(label, scene, name -> exact value)`` of the exact catalogue."""
    t = math.radians(60)
    c2 = reference.cap_2d_exact(1.0, t)
    c3 = reference.cap_3d_exact(1.0, t)
    ci = reference.circle_exact(math.pi)
    sp = reference.sphere_exact(1.0)
    # the half scenes hold half the area (2D sessile drop; the energy is of the half too)
    return [
        ("circle", lisfem.free_bubble("string", volume=math.pi, resolution=16),
         dict(pressure_bubble=ci.pressure, energy=ci.energy)),
        ("cap_2d 60deg", lisfem.sessile_drop("string", volume=1.0, theta_young=t, resolution=16),
         dict(pressure_drop=c2.pressure, energy=c2.energy / 2)),
        ("sphere", lisfem.free_bubble("axisymmetric", volume=1.0, resolution=16),
         dict(pressure_bubble=sp.pressure)),
        ("cap_3d 60deg", lisfem.sessile_drop("axisymmetric", volume=1.0, theta_young=t,
                                             resolution=16),
         dict(pressure_drop=c3.pressure, energy=c3.energy)),
    ]


def run_case(scene, truth, accuracy, **kw):
    """One solve; rows (name, asked, reached, estimate, ratio, edges, seconds, met)."""
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lisfem.SaddleWarning)
        est = solve_with_error(scene, accuracy=accuracy, **kw)
    secs = time.perf_counter() - t0
    if not est.success:
        return [], est
    rows = []
    for name, true in truth.items():
        if name not in est.best_values:
            continue
        scale = abs(true) or 1.0
        reached = abs(est.best(name) - true) / scale
        estimate = est.error(name) / scale
        rows.append((name, accuracy, reached, estimate,
                     estimate / reached if reached > 0 else math.inf,
                     max(est.edges), secs, est.target_met))
    return rows, est


def body_names_of(scene):
    return [b.name for b in scene.bodies]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--sets", type=int, default=None, help="2D random sets (3D: a quarter)")
    ap.add_argument("--accuracy", type=float, action="append")
    args = ap.parse_args(argv)
    n2 = args.sets or (3 if args.quick else 8)
    n3 = max(1, n2 // 4) if args.sets else (1 if args.quick else 3)
    accs = args.accuracy or ([1e-6, 1e-8] if args.quick else [1e-6, 1e-8, 1e-10])
    cases = []
    for label, sc, truth in catalogue_cases():
        cases.append((label, sc, truth))
    for model, count, seed in (("string", n2, 1), ("axisymmetric", n3, 3)):
        for k, (r, oil, ref) in enumerate(random_sets(model, count, seed)):
            sc = lisfem.lis_droplet(model, **r, droplet_volume=1.0, oil_volume=oil,
                                    resolution=16)
            cases.append((f"lis {'2d' if model == 'string' else '3d'} #{k}", sc,
                          lis_truth(ref, model)))
    print(f"{'case':<14} {'quantity':<17} {'asked':>7} {'reached':>9} {'estimate':>9} "
          f"{'est/true':>9} {'edges':>6} {'seconds':>8}  met")
    worst = {}
    for acc in accs:
        for label, sc, truth in cases:
            rows, est = run_case(sc, truth, acc)
            if not rows:
                print(f"{label:<14} failed: {est.solution.message}")
                continue
            for name, asked, reached, estimate, ratio, edges, secs, met in rows:
                print(f"{label:<14} {name:<17} {asked:7.0e} {reached:9.2e} {estimate:9.2e} "
                      f"{ratio:9.3g} {edges:6d} {secs:8.2f}  {'yes' if met else 'NO'}")
                key = (acc, name)
                worst[key] = min(worst.get(key, math.inf), ratio)
    print("\nsmallest estimate/true ratio per accuracy and quantity (>= 1 is honest):")
    for (acc, name), ratio in sorted(worst.items()):
        print(f"  {acc:7.0e} {name:<17} {ratio:9.3g}")
    bad = [k for k, v in worst.items() if v < 1]
    print("DISHONEST:" if bad else "every estimate bounds the true error", bad or "")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
