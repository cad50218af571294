"""Cold start of every capability, from Python and the command line, as whole processes.

For each capability (``minimize``, ``solve_with_error``, ``sensitivities``, ``fit``, ``sweep``
with 1 and 2 jobs, ``lisfem run``, ``lisfem lis``) and each LIS droplet (2D and axisymmetric),
three numbers side by side: the FIRST process (empty kernel folders: everything is compiled),
the SECOND process (the folders the first one filled), and WARM (the same call again in the
second process). Beside them ``python -c "import jax"``, README's two Python examples as whole
processes and the command line's ``lisfem run`` of the same scenes. Each process runs with
fresh folders for lisfem's kernels (``LISFEM_KERNEL_CACHE_DIR``) and JAX's cache of the command
line (``LISFEM_CACHE_DIR``), in a temporary directory: the caller's folders are not touched.

Rounds are interleaved (each round runs every process once); the table shows medians over the
rounds of the wall time of the whole process (``process``), of the timed call inside it
(``call``: the capability itself, after imports and building its scene) and of the call again
(``warm``); CPU seconds beside the wall times (a process: user + system of it and its
children, all threads; a call: the calling process only, so a sweep's worker processes count in
the process column alone), and the load average before and after. Timings are reported, never checked. Run:
``python benchmarks/bench_cold_start.py [--rounds 3] [--only NAME,...] [--list]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# the scene of each model: README's droplet (degrees here, radians in the snippets)
LIS = ("theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15), theta_og_cb=d(15), "
       "droplet_volume=1.0, oil_volume=2e-3")

# a Python snippet per capability: it defines call() (the capability, timed twice) after
# importing lisfem and building what the call needs (not timed as the call)
_PRELUDE = """\
import json, os, sys, time
t_start = time.perf_counter()
import numpy as np
import lisfem
d = np.radians
model = "{model}"
"""

_TAIL = """
c0, t0 = time.process_time(), time.perf_counter()
call()
c1, t1 = time.process_time(), time.perf_counter()
call()
c2, t2 = time.process_time(), time.perf_counter()
print("BENCH " + json.dumps(dict(call=t1 - t0, warm=t2 - t1, call_cpu=c1 - c0, warm_cpu=c2 - c1,
                                 before=t0 - t_start)))
sys.stdout.flush()
os._exit(0)   # the same exit as the command line's (no interpreter teardown in the timing)
"""

# the fit's and the sweeps' fixed parameters (all but the two they vary)
_FIXED = """
fixed = dict(model=model, theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_og_cb=d(15),
             droplet_volume=1.0)"""


def _sweep_call(jobs: int) -> str:
    """The sweep snippet's call(): a 2 x 2 grid (jobs > 1 runs its lines in worker processes)."""
    return f"""
def call():
    lisfem.sweep(lisfem.lis_droplet, {{"oil_volume": [2e-3, 3e-3],
                                      "theta_ow_cb": [d(15), d(20)]}}, fixed=fixed, jobs={jobs})
"""


SNIPPETS = {
    "minimize": f"""
scene = lisfem.lis_droplet(model, {LIS})
def call():
    lisfem.minimize(scene)
""",
    "solve_with_error": f"""
scene = lisfem.lis_droplet(model, {LIS})
def call():
    lisfem.solve_with_error(scene)
""",
    "sensitivities": f"""
sol = lisfem.minimize(lisfem.lis_droplet(model, {LIS}))
def call():
    lisfem.sensitivities(sol, wrt=["oil_volume", "theta_ow_cb"])
""",
    "fit": _FIXED + """
data = json.loads(os.environ["BENCH_FIT_DATA"])
def call():
    lisfem.fit(lisfem.lis_droplet, {k: tuple(v) for k, v in data.items()},
               dict(oil_volume=3e-3, theta_ow_cb=d(20)), fixed)
""",
    "sweep, jobs 1": _FIXED + _sweep_call(1),
    "sweep, jobs 2": _FIXED + _sweep_call(2),
    "lisfem run": """
from lisfem.cli import main
def call():
    assert main(["run", "datafiles/{datafile}", "-q"]) == 0
""",
    "lisfem lis": """
from lisfem.cli import main
def call():
    assert main(["lis", "--model", model, "-q"]) == 0
""",
}
DATAFILES = {"string": "lis_droplet_2d.fe", "axisymmetric": "lis_droplet_axi.fe"}

# README's two Python examples, whole (the second without printing), and the CLI beside them
README_1 = f"""
import numpy as np
import lisfem
d = np.radians
scene = lisfem.lis_droplet("string", {LIS}, resolution=128)
sol = lisfem.minimize(scene)
m = lisfem.measure_lis(sol)
est = lisfem.solve_with_error(scene)
str(est)
"""
README_2 = f"""
import numpy as np
import lisfem
d = np.radians
arcs = lisfem.lis_droplet("string", {LIS}, element="arc")
sens = lisfem.sensitivities(lisfem.minimize(arcs), wrt=["oil_volume", "theta_ow_cb"])
sens["theta_app"]["oil_volume"], sens["pressure_oil"]["theta_ow_cb"]
"""
WHOLE = {   # name -> argv after the interpreter
    'python -c "import jax"': ["-c", "import jax"],
    "README example 1 (2D: minimize, measure, solve_with_error)": ["-c", README_1],
    "lisfem run datafiles/lis_droplet_2d.fe -q (the same scene)":
        ["-m", "lisfem.cli", "run", "datafiles/lis_droplet_2d.fe", "-q"],
    "README example 2 (2D arcs: minimize, sensitivities)": ["-c", README_2],
    "lisfem run ... --element arc --sensitivity oil_volume,theta_ow_cb -q (the same)":
        ["-m", "lisfem.cli", "run", "datafiles/lis_droplet_2d.fe", "--element", "arc",
         "--sensitivity", "oil_volume,theta_ow_cb", "-q"],
}


def _run(argv, env):
    """One process: ``(wall s, CPU s of the child, its BENCH record or None)``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, *argv], cwd=ROOT, env=env, capture_output=True,
                       text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if p.returncode != 0:
        raise SystemExit(f"bench_cold_start: {' '.join(argv)[:80]!r} failed "
                         f"(exit {p.returncode}):\n{p.stderr[-2000:]}")
    rec = None
    for line in p.stdout.splitlines():
        if line.startswith("BENCH "):
            rec = json.loads(line[6:])
    return wall, cpu, rec


def _env(folder: Path):
    env = dict(os.environ)
    env.pop("LISFEM_KERNEL_CACHE", None)
    env.update(PYTHONPATH=os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]),
               LISFEM_KERNEL_CACHE_DIR=str(folder / "kernels"),
               LISFEM_CACHE_DIR=str(folder / "jax"))
    return env


def fit_data(model: str) -> dict:
    """theta_app and h of the droplet at the true parameters (oil 2e-3, CB 15 deg), measured
    here once, as the fits' data (1e-4 uncertainty)."""
    code = (f"import json, numpy as np, lisfem\nd = np.radians\n"
            f"m = lisfem.measure_lis(lisfem.minimize(lisfem.lis_droplet('{model}', {LIS})))\n"
            f"print('BENCH ' + json.dumps(dict(theta_app=[m.theta_app, 1e-4], h=[m.h, 1e-4])))")
    with tempfile.TemporaryDirectory() as tmp:
        return _run(["-c", code], _env(Path(tmp)))[2]


def cases(only=None):
    """``(label, model or None, argv, kind)``; kind "call" (a snippet) or "whole"."""
    out = []
    for name, body in SNIPPETS.items():
        for model in ("string", "axisymmetric"):
            code = (_PRELUDE.format(model=model)
                    + body.replace("{datafile}", DATAFILES[model]) + _TAIL)
            out.append((name, model, ["-c", code], "call"))
    for name, argv in WHOLE.items():
        out.append((name, None, argv, "whole"))
    if only:
        out = [c for c in out if any(o in c[0] for o in only)]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (default 3)")
    ap.add_argument("--only", default="", help="comma-separated parts of case names")
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    args = ap.parse_args(argv)
    todo = cases([o for o in args.only.split(",") if o])
    if args.list:
        for label, model, _, _ in todo:
            print(label, model or "")
        return
    data = {}
    if any(label == "fit" for label, *_ in todo):
        data = {m: fit_data(m) for m in ("string", "axisymmetric")}
    load0 = os.getloadavg()
    t_begin = time.time()
    res = {}          # (label, model) -> list of dicts per round
    for r in range(args.rounds):
        for label, model, av, kind in todo:
            with tempfile.TemporaryDirectory() as tmp:
                env = _env(Path(tmp))
                if model is not None:
                    env["BENCH_FIT_DATA"] = json.dumps(data.get(model, {}))
                first = _run(av, env)
                second = _run(av, env)
            res.setdefault((label, model), []).append((first, second))
            print(f"round {r + 1}: {label} {model or ''}: first {first[0]:.2f} s, second "
                  f"{second[0]:.2f} s", file=sys.stderr, flush=True)
    load1 = os.getloadavg()

    def med(values):
        values = [v for v in values if v is not None and not math.isnan(v)]
        return statistics.median(values) if values else math.nan

    print(f"bench_cold_start: {args.rounds} interleaved rounds, medians; "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime(t_begin))}, "
          f"{os.cpu_count()} CPUs, load average {load0[0]:.1f} before, {load1[0]:.1f} after")
    print("wall s (CPU s): process = the whole process; call = the capability inside it; "
          "warm = the call again")
    head = (f"{'capability':<18} {'model':<13} {'1st process':>14} {'1st call':>14} "
            f"{'2nd process':>14} {'2nd call':>14} {'warm':>14} {'2nd/warm CPU':>12}")
    print(head)

    def cell(w, c):
        return f"{w:6.2f} ({c:5.2f})" if w < 100 else f"{w:6.1f} ({c:5.1f})"

    for label, model, _, kind in todo:
        if kind != "call":
            continue
        rows = res[(label, model)]
        fw, fc = med([a[0] for a, _ in rows]), med([a[1] for a, _ in rows])
        sw, sc = med([b[0] for _, b in rows]), med([b[1] for _, b in rows])
        f_call, f_cpu = (med([a[2][k] for a, _ in rows]) for k in ("call", "call_cpu"))
        s_call, s_cpu = (med([b[2][k] for _, b in rows]) for k in ("call", "call_cpu"))
        warm, warm_cpu = (med([b[2][k] for _, b in rows]) for k in ("warm", "warm_cpu"))
        print(f"{label:<18} {model:<13} {cell(fw, fc):>14} {cell(f_call, f_cpu):>14} "
              f"{cell(sw, sc):>14} {cell(s_call, s_cpu):>14} {cell(warm, warm_cpu):>14} "
              f"{s_cpu / warm_cpu if warm_cpu > 0.005 else math.nan:12.1f}")
    print()
    print(f"{'whole process':<82} {'1st':>14} {'2nd':>14}")
    for label, model, _, kind in todo:
        if kind != "whole":
            continue
        rows = res[(label, model)]
        fw, fc = med([a[0] for a, _ in rows]), med([a[1] for a, _ in rows])
        sw, sc = med([b[0] for _, b in rows]), med([b[1] for _, b in rows])
        print(f"{label:<82} {cell(fw, fc):>14} {cell(sw, sc):>14}")


if __name__ == "__main__":
    main()
