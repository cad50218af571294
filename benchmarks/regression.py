"""Accuracy and cost regression suite: what each case reaches at a fixed resolution.

Each case solves one scene with ``lisfem.minimize`` and records its errors against the exact
references of :mod:`lisfem.exact.reference` and :mod:`lisfem.lis.reference` (relative pressure errors, relative energy error, apparent
angle error in degrees), the Newton iterations over all levels, and the number of compiled kernels
it uses (distinct kernel/shape pairs: what a new process compiles or loads for it). Timings are
printed, never checked.

    python benchmarks/regression.py            # run every case, print the table
    python benchmarks/regression.py --check    # ... and fail (exit 1) if any is worse than
                                               #     benchmarks/baseline.json beyond the margins
    python benchmarks/regression.py --quick --check   # the subset CI runs (well under a minute)
    python benchmarks/regression.py --write    # record the current values as the baseline

Margins (stored in baseline.json): an error may grow by 10% (plus 1e-13 absolute, the float64
floor of these quantities); Newton iterations by 1; kernel count not at all. A case that improves
passes; rewrite the baseline with ``--write`` to lock the improvement in.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))   # time and check this checkout's lisfem

import lisfem  # noqa: E402
from lisfem.runtime import kernels as _jax  # noqa: E402
from lisfem.exact import reference
from lisfem.lis import reference as lis_reference

BASELINE = os.path.join(HERE, "baseline.json")
MARGINS = {"error_rel": 0.10, "error_abs": 1e-13, "nit": 1, "kernels": 0}
D = np.radians
SYM = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15))


def _rel(a, b):
    return abs(a / b - 1.0)


def lis_2d(resolution, oil=2e-3):
    s = lisfem.lis_droplet(**SYM, droplet_volume=1.0, oil_volume=oil, resolution=resolution)
    sol = lisfem.minimize(s)
    m = lisfem.measure_lis(sol)
    ex = lis_reference.lis_2d_exact(*SYM.values(), droplet_area=1.0, oil_area=oil)
    return sol, {"theta_app_deg": abs(np.degrees(m.theta_app - ex.theta_app)),
                 "dP_wg_rel": _rel(m.dP_wg, ex.dP_wg), "dP_og_rel": _rel(m.dP_og, ex.dP_og)}


def lis_axi(resolution, oil=2e-3):
    s = lisfem.lis_droplet("axisymmetric", **SYM, droplet_volume=1.0, oil_volume=oil,
                           resolution=resolution)
    sol = lisfem.minimize(s)
    m = lisfem.measure_lis(sol)
    ex = lis_reference.lis_axisymmetric_reference(*SYM.values(), droplet_volume=1.0, oil_volume=oil)
    return sol, {"theta_app_deg": abs(np.degrees(m.theta_app - ex.theta_app)),
                 "dP_wg_rel": _rel(m.dP_wg, ex.dP_wg), "dP_og_rel": _rel(m.dP_og, ex.dP_og)}


def bubble(model, resolution):
    s = lisfem.free_bubble(model, resolution=resolution)
    sol = lisfem.minimize(s)
    ex = (reference.circle_exact(np.pi) if model == "string" else reference.sphere_exact(np.pi))
    return sol, {"pressure_rel": _rel(sol.pressures["bubble"], ex.pressure),
                 "energy_rel": _rel(sol.energy, ex.energy)}


def sessile(model, resolution, theta=60.0):
    s = lisfem.sessile_drop(model, resolution=resolution, theta_young=D(theta))
    sol = lisfem.minimize(s)
    if model == "string":   # the half scene of the whole 2D drop
        ex, energy = reference.cap_2d_exact(1.0, D(theta)), 2 * sol.energy
    else:
        ex, energy = reference.cap_3d_exact(1.0, D(theta)), sol.energy
    return sol, {"pressure_rel": _rel(sol.pressures["drop"], ex.pressure),
                 "energy_rel": _rel(energy, ex.energy)}


# name: (function, arguments, in the quick subset)
CASES = {
    "lis2d_n16": (lis_2d, (16,), True),
    "lis2d_n64": (lis_2d, (64,), True),
    "lis2d_n128": (lis_2d, (128,), True),
    "lis2d_n512": (lis_2d, (512,), False),
    "lis2d_n128_oil0.01": (lis_2d, (128, 1e-2), False),
    "bubble2d_n64": (bubble, ("string", 64), True),
    "sessile2d_n64": (sessile, ("string", 64), True),
    "bubble3d_n64": (bubble, ("axisymmetric", 64), True),
    "sessile3d_n64": (sessile, ("axisymmetric", 64), True),
    "sessile3d_n256": (sessile, ("axisymmetric", 256), False),
    "lisaxi_n64": (lis_axi, (64,), False),
}


def run_case(name):
    fn, args, _ = CASES[name]
    _jax.stats.keys = set()
    t0 = time.perf_counter()
    sol, errors = fn(*args)
    seconds = time.perf_counter() - t0
    if not sol.success:
        raise RuntimeError(f"{name}: the solve failed: {sol.message}")
    return {"errors": {k: float(v) for k, v in errors.items()}, "nit": int(sol.nit),
            "kernels": len(_jax.stats.keys), "seconds": seconds}


def compare(name, got, base, margins):
    """The ways ``got`` is worse than ``base`` beyond the margins (empty: it passes)."""
    bad = []
    for k, b in base["errors"].items():
        g = got["errors"].get(k)
        if g is None:
            bad.append(f"{name}: {k} no longer measured")
        elif not g <= b * (1 + margins["error_rel"]) + margins["error_abs"]:
            bad.append(f"{name}: {k} {g:.3e} > baseline {b:.3e}")
    for k in ("nit", "kernels"):
        if got[k] > base[k] + margins[k]:
            bad.append(f"{name}: {k} {got[k]} > baseline {base[k]} + {margins[k]}")
    return bad


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="fail if worse than the baseline")
    ap.add_argument("--quick", action="store_true", help="only the quick subset (CI)")
    ap.add_argument("--write", action="store_true", help="record the values as the baseline")
    ap.add_argument("--baseline", default=BASELINE)
    args = ap.parse_args(argv)
    names = [n for n, c in CASES.items() if c[2] or not args.quick]
    base = {}
    margins = MARGINS
    if os.path.exists(args.baseline):
        with open(args.baseline) as f:
            data = json.load(f)
        base, margins = data["cases"], data.get("margins", MARGINS)
    failures, results = [], {}
    t_all = time.perf_counter()
    print(f"{'case':<20} {'error':<14} {'value':>10} {'baseline':>10} {'Newton':>6} "
          f"{'kernels':>7} {'s':>6}")
    for name in names:
        r = results[name] = run_case(name)
        b = base.get(name)
        for i, (k, v) in enumerate(r["errors"].items()):
            bv = b["errors"].get(k) if b else None
            head = (f"{name:<20}" if i == 0 else " " * 20)
            tail = (f" {r['nit']:>6} {r['kernels']:>7} {r['seconds']:>6.2f}" if i == 0 else "")
            print(f"{head} {k:<14} {v:>10.3e} {'-' if bv is None else f'{bv:.3e}':>10}{tail}")
        if args.check:
            if b is None:
                failures.append(f"{name}: not in the baseline (run --write)")
            else:
                failures += compare(name, r, b, margins)
    print(f"{len(names)} cases in {time.perf_counter() - t_all:.1f} s")
    if args.write:
        cases = dict(base)
        cases.update({n: {k: v for k, v in r.items() if k != "seconds"}
                      for n, r in results.items()})
        with open(args.baseline, "w") as f:
            json.dump({"margins": margins, "cases": cases}, f, indent=1, sort_keys=True)
            f.write("\n")
        print(f"baseline written: {args.baseline}")
    if args.check:
        if failures:
            print("REGRESSION:\n  " + "\n  ".join(failures))
            return 1
        print(f"regression check passed ({len(names)} cases within the margins of "
              f"{os.path.relpath(args.baseline)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
