"""The round-off-sensitive test files under many seeds of the perturbation mode.

CI (``.ci/run``) runs one seed of 1-1000 a day; this runs the same files (tests/test_accuracy.py,
test_lis2d.py, test_docs.py, test_numfmt.py, test_solver.py; not slow) once per seed under
``pytest --perturb=EPS:SEED`` (:mod:`lisfem.runtime.roundoff`), one pytest process after another, and
prints a table: seed, passed, failed (failed + errors), seconds (wall time of the process, which
depends on how busy the machine is; nothing is judged by it). ``--jobs N`` runs N seeds at a
time (each process is independent; the table stays in seed order). The failing tests' IDs are listed
under the table. Exits 1 if any seed failed or no test ran, so it can gate a change.

    python benchmarks/bench_seeds.py --seeds 4-23          # 20 seeds
    python benchmarks/bench_seeds.py --seeds 7,42,101 --eps 1e-13 --files tests/test_accuracy.py

Each seed takes about a minute on two quiet cores. Run from the repository root; set
``LISFEM_CACHE_DIR`` as for any run (the processes inherit the environment).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import re
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: the files .ci/run runs in the perturbation mode
FILES = ("tests/test_accuracy.py", "tests/test_lis2d.py", "tests/test_docs.py",
         "tests/test_numfmt.py", "tests/test_solver.py")


def parse_seeds(text: str) -> list[int]:
    """``"4-23"``, ``"7,42,101"`` or a mix (``"1-3,42"``) -> a list of seeds."""
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        a, sep, b = part.partition("-")
        try:
            lo = int(a)
            hi = int(b) if sep else lo
        except ValueError:
            raise SystemExit(f"--seeds: {part!r} is not a seed or a range A-B") from None
        if lo < 0 or hi < lo:
            raise SystemExit(f"--seeds: {part!r} is not a non-negative range")
        out.extend(range(lo, hi + 1))
    if not out:
        raise SystemExit("--seeds: no seed given")
    return out


def _count(text: str, word: str) -> int:
    m = re.findall(rf"(\d+) {word}", text)
    return int(m[-1]) if m else 0


def run_seed(seed: int, eps: str, files, marker: str) -> dict:
    """One pytest process under ``--perturb=EPS:SEED``: passed, failed, seconds, failing IDs."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", marker,
           f"--perturb={eps}:{seed}", *files]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    secs = time.perf_counter() - t0
    text = proc.stdout + proc.stderr
    summary = [ln for ln in text.splitlines() if re.search(r"\d+ (passed|failed|error)", ln)]
    last = summary[-1] if summary else ""
    passed = _count(last, "passed")
    failed = _count(last, "failed") + _count(last, "errors?")
    ids = [ln.split(" ", 1)[1].split(" - ")[0] for ln in text.splitlines()
           if ln.startswith(("FAILED ", "ERROR "))]
    if proc.returncode != 0 and failed == 0:
        failed = 1          # pytest itself failed (collection, usage): count it, show its tail
        ids = ids or [text.strip().splitlines()[-1] if text.strip() else f"rc {proc.returncode}"]
    return dict(seed=seed, passed=passed, failed=failed, seconds=secs, ids=ids,
                rc=proc.returncode)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="4-23", help="seeds: A-B ranges and/or a comma list")
    ap.add_argument("--eps", default="1e-13", help="relative size of the perturbation")
    ap.add_argument("--files", nargs="+", default=list(FILES), help="test files")
    ap.add_argument("-m", dest="marker", default="not slow", help="pytest marker expression")
    ap.add_argument("--jobs", type=int, default=1,
                    help="seeds run at the same time (each is one pytest process)")
    args = ap.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    rows = []
    print(f"perturbation eps={args.eps}; files: {' '.join(args.files)}; -m {args.marker!r}",
          flush=True)
    print(f"{'seed':>6} {'passed':>7} {'failed':>7} {'seconds':>8}", flush=True)
    with concurrent.futures.ThreadPoolExecutor(max(1, args.jobs)) as pool:
        futures = [pool.submit(run_seed, seed, args.eps, args.files, args.marker)
                   for seed in seeds]
        for fut in futures:          # in the order of the seeds
            r = fut.result()
            rows.append(r)
            print(f"{r['seed']:>6} {r['passed']:>7} {r['failed']:>7} {r['seconds']:>8.0f}",
                  flush=True)
    bad = [r for r in rows if r["failed"] or r["passed"] == 0]
    print(f"{len(rows) - len(bad)} of {len(rows)} seeds passed")
    for r in bad:
        print(f"seed {r['seed']}: " + ("; ".join(r["ids"]) or "no test ran"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
