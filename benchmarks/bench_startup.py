"""Start-up of a whole ``lisfem run`` process against ``python -c "import jax"``.

Each round runs, as separate processes with this checkout first on ``sys.path``:
``python -c "import jax"`` (the reference), ``lisfem run DATAFILE -q`` with a warm cache (a
temporary cache directory primed by one run before the rounds) and ``lisfem run DATAFILE -q``
with an empty cache (a new temporary directory each round). It prints the median wall time of
each and the two ratios to ``import jax`` (issue 14's targets: warm within 1.5x, empty within 3x).
The rounds interleave the three commands, so a machine that gets busier or quieter during the run
affects them alike.

Run: python benchmarks/bench_startup.py [--rounds 5] [--datafile datafiles/lis_droplet_2d.fe]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _env(cache_dir):
    env = dict(os.environ)
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("LISFEM_KERNEL_CACHE", None)
    env["LISFEM_CACHE_DIR"] = cache_dir
    return env


def timed(cmd, env) -> float:
    """Wall time of one process (raises if it fails)."""
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.PIPE)
    return time.perf_counter() - t0


def measure(datafile: str, rounds: int, extra=()):
    run = [sys.executable, "-m", "lisfem.cli", "run", datafile, "-q", *extra]
    ref = [sys.executable, "-c", "import jax"]
    times = {"import jax": [], "warm": [], "empty": []}
    with tempfile.TemporaryDirectory(prefix="lisfem-bench-") as tmp:
        warm_dir = os.path.join(tmp, "warm")
        timed(run, _env(warm_dir))                    # prime the warm cache
        for r in range(rounds):
            times["import jax"].append(timed(ref, _env(warm_dir)))
            times["warm"].append(timed(run, _env(warm_dir)))
            empty = os.path.join(tmp, f"empty{r}")
            times["empty"].append(timed(run, _env(empty)))
            shutil.rmtree(empty, ignore_errors=True)
    return {k: statistics.median(v) for k, v in times.items()}, times


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="rounds (default 5); medians reported")
    ap.add_argument("--datafile", default=os.path.join("datafiles", "lis_droplet_2d.fe"))
    ap.add_argument("--root", help="time the lisfem of another checkout (default: this one)")
    args = ap.parse_args(argv)
    global ROOT
    if args.root:
        ROOT = os.path.abspath(args.root)
        args.datafile = os.path.abspath(args.datafile)
    med, _ = measure(args.datafile, args.rounds)
    print(f"start-up of `lisfem run {args.datafile} -q`, median of {args.rounds} rounds "
          f"({platform.node()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d')})")
    print(f"{'process':<24} {'median s':>9} {'ratio':>6} {'target':>7}")
    print(f"{'python -c import jax':<24} {med['import jax']:>9.3f} {1.0:>6.2f} {'':>7}")
    print(f"{'lisfem run, warm cache':<24} {med['warm']:>9.3f} "
          f"{med['warm'] / med['import jax']:>6.2f} {'1.5':>7}")
    print(f"{'lisfem run, empty cache':<24} {med['empty']:>9.3f} "
          f"{med['empty'] / med['import jax']:>6.2f} {'3.0':>7}")
    return med


if __name__ == "__main__":
    main()
