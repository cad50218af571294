"""Start-up of a whole ``lisfem run`` process, its dependencies' import times, and the processes
to compare it with.

Every number is a median over ``--rounds`` rounds; each round runs every command once, as a
separate process, interleaved, so a machine that gets busier or quieter during the run affects
them alike (prefer the ratios, which are taken within the same run). Per process it records the
wall time and the CPU time (user + system of the child, all threads).

1. **Dependency import times**: ``python -X importtime -c "import M"`` for each heavy module
   (numpy, scipy.sparse.linalg, ml_dtypes, jaxlib, jax, meshio, ``lisfem``, ``lisfem.cli``);
   the cumulative in-process import time of M, which includes what M imports (jax includes
   numpy and ml_dtypes), with the installed version. A dependency release that makes an import
   slower (as ml_dtypes 0.7.0 did: +0.8 s) shows here first. Two more rows import them as
   lisfem's console entry does (``lisfem.runtime.startup``): numpy + scipy.sparse.linalg with
   ``numpy.f2py`` and ``numpy.testing`` deferred, and jax (with the numpy it imports) without
   its ROCm-plugin scan and with the garbage collector paused.
2. **Processes**: ``python -c "import numpy, scipy.sparse.linalg"`` (the floor the target is
   set against; the next row is the same imports as lisfem's console entry makes them),
   ``python -c "import jax"``, ``lisfem run DATAFILE -q`` with a warm cache (a
   temporary cache directory primed before the rounds) and with an empty one (a new directory
   each round), Surface Evolver's whole process for the same file in its circular-arc model
   (``bench_se``: 8 edges per interface, exact to round-off; skipped without ``evolver``), and
   ``lisfem run`` of 10 copies of the file in one process against 10 processes (warm).

``--before ROOT`` times another checkout's ``lisfem run`` in the same rounds (the "before"
rows; its ``lisfem`` package is copied to a temporary folder first, so nothing is written into
ROOT), ``--before REV`` that of a git revision of this checkout (e.g. ``main``);
``--before-path DIR`` / ``--path DIR`` put a directory first on ``PYTHONPATH`` for the before /
this checkout's processes (e.g. a ``pip install --target`` of another ml_dtypes, to compare
dependency versions without changing the environment).

Bytecode: lisfem's processes keep their compiled bytecode (``__pycache__``), as an installed
package has it, even where ``PYTHONDONTWRITEBYTECODE`` is set (it is on the project machine);
one more row runs a copy of this checkout without bytecode, as such a machine runs it.

Run: python benchmarks/bench_startup.py [--rounds 5] [--datafile datafiles/lis_droplet_2d.fe]
                                        [--before ROOT] [--before-path DIR] [--path DIR]
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

#: modules whose import time is printed (``python -X importtime``): module -> distribution
DEPENDENCIES = {
    "numpy": "numpy",
    "scipy.sparse.linalg": "scipy",
    "ml_dtypes": "ml_dtypes",
    "jaxlib._jax": "jaxlib",
    "jax": "jax",
    "meshio": "meshio",
    "lisfem": None,
    "lisfem.cli": None,
}
#: the floor's imports as the console entry makes them (numpy.f2py and numpy.testing lazy)
FLOOR_AS_LISFEM = ("from lisfem.runtime.startup import defer_unused_numpy_submodules as d; d(); "
                   "import numpy, scipy.sparse.linalg")
#: the same imports as lisfem's console entry makes them (lisfem.runtime.startup): label -> (code, the
#: modules whose depth-0 cumulative times are added up)
AS_LISFEM_IMPORTS = {
    "numpy + scipy, as lisfem": (FLOOR_AS_LISFEM, ("numpy", "scipy.sparse.linalg")),
    "jax, as lisfem": ("from lisfem.runtime import startup as _imports; _imports.start_command_line_process(); "
                       "_imports.import_jax()", ("numpy", "jax")),
}
N_FILES = 10


class Side:
    """One checkout with its ``PYTHONPATH`` (this one = "after", ``--before`` = "before")."""

    def __init__(self, name, root, path=None):
        self.name, self.root, self.path = name, root, path

    def env(self, cache_dir=None, bytecode=True):
        """The processes' environment. ``bytecode``: let Python keep lisfem's compiled
        bytecode (``__pycache__``), as an installed package has it; this machine sets
        ``PYTHONDONTWRITEBYTECODE=1``, which makes every process compile lisfem's sources."""
        env = dict(os.environ)
        parts = [p for p in (self.path, self.root, env.get("PYTHONPATH")) if p]
        env["PYTHONPATH"] = os.pathsep.join(parts)
        env.pop("LISFEM_KERNEL_CACHE", None)
        if bytecode:
            env.pop("PYTHONDONTWRITEBYTECODE", None)
        else:
            env["PYTHONDONTWRITEBYTECODE"] = "1"
        if cache_dir is not None:
            env["LISFEM_CACHE_DIR"] = cache_dir
        return env


def copy_package(root, dest) -> str:
    """``root/lisfem`` copied to ``dest/lisfem`` without bytecode (the copy's processes write
    theirs there, never into ``root``); ``root`` that is not a folder is a git revision of this
    checkout (``git archive``). Returns ``dest``."""
    if os.path.isdir(root):
        shutil.copytree(os.path.join(root, "lisfem"), os.path.join(dest, "lisfem"),
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        return dest
    os.makedirs(dest)
    archive = subprocess.run(["git", "-C", ROOT, "archive", root, "lisfem"], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", dest], input=archive, check=True)
    return dest


def describe(root) -> str:
    """A checkout folder, or a revision with its commit."""
    if os.path.isdir(root):
        return root
    rev = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", root], check=True,
                         capture_output=True, text=True).stdout.strip()
    return f"{root} ({rev})"


def timed(cmd, env, cwd, stdin=None) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of one process; raises if it fails."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, env=env, input=stdin, text=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr[-2000:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def import_time(module: str, env, cwd, code: str | None = None, modules=None) -> float:
    """Cumulative in-process import time of ``module`` (seconds, ``-X importtime``); with
    ``code``, the sum over ``modules`` of their depth-0 times in a process that runs ``code``."""
    code = code or f"import {module}"
    modules = modules or (module,)
    p = subprocess.run([sys.executable, "-X", "importtime", "-c", code], cwd=cwd,
                       env=env, capture_output=True, text=True, check=True)
    found = {}
    for line in p.stderr.splitlines():
        m = re.match(r"import time:\s+\d+ \|\s+(\d+) \| (\S.*)$", line)   # depth 0 only
        if m and m.group(2).strip() in modules:
            found[m.group(2).strip()] = int(m.group(1)) * 1e-6
    if set(found) != set(modules):
        raise RuntimeError(f"no import time for {set(modules) - set(found)}")
    return sum(found.values())


def versions(env) -> dict:
    code = ("import importlib.metadata as m\nfor d in %r:\n    try: print(d, m.version(d))\n"
            "    except Exception: print(d, '-')" % sorted({d for d in DEPENDENCIES.values() if d}))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout
    return dict(ln.split() for ln in out.splitlines())


def _evolver_job(datafile, tmp):
    """(command, stdin) of Surface Evolver's whole process on ``datafile`` in its circular-arc
    model (bench_se's datafile and schedule, one refinement: 8 edges per interface), or None."""
    if shutil.which("evolver") is None:
        return None
    sys.path.insert(0, HERE)
    import bench_se
    path = os.path.join(tmp, "se_arc.fe")
    with open(datafile) as f:
        text = bench_se.se_datafile(f.read(), arcs=True)
    with open(path, "w") as f:
        f.write(text)
    return ["evolver", path], bench_se.se_schedule(1, arcs=True) + "\nq\n"


def measure(datafile: str, rounds: int, after: Side, before: Side | None = None):
    """Every round: each command once, interleaved; every process runs in its side's folder
    (``python -c`` and ``-m`` put the working folder first on ``sys.path``). Returns
    ({row: [(wall, cpu), ...]}, {side: {module: [seconds, ...]}}, sides)."""
    py = sys.executable
    times: dict[str, list] = {}
    with tempfile.TemporaryDirectory(prefix="lisfem-bench-") as tmp:
        if before is not None:     # a copy: its processes' bytecode is written there
            before = Side(before.name, copy_package(before.root, os.path.join(tmp, "before")),
                          before.path)
        # this checkout without bytecode, as every process on this machine runs it by default
        plain = Side(after.name, copy_package(after.root, os.path.join(tmp, "plain")),
                     after.path)
        sides = [after] + ([before] if before else [])
        imports = {s.name: {m: [] for m in (*DEPENDENCIES, *AS_LISFEM_IMPORTS)} for s in sides}
        copies = []
        for i in range(N_FILES):
            copies.append(os.path.join(tmp, f"file{i:02d}.fe"))
            shutil.copyfile(datafile, copies[-1])
        se = _evolver_job(datafile, tmp)
        warm = {s.name: os.path.join(tmp, f"warm-{s.name}") for s in sides}

        def run(*files):
            return [py, "-m", "lisfem.cli", "run", *files, "-q"]

        # (row, side, command, environment or "empty", stdin)
        jobs = [("python -c 'import numpy, scipy.sparse.linalg'", after,
                 [py, "-c", "import numpy, scipy.sparse.linalg"], after.env(), None),
                ("the same, as lisfem imports them", after, [py, "-c", FLOOR_AS_LISFEM],
                 after.env(), None),
                ("python -c 'import jax'", after, [py, "-c", "import jax"], after.env(), None)]
        for s in sides:
            timed(run(datafile), s.env(warm[s.name]), s.root)     # prime the warm cache
            jobs.append((f"lisfem run, warm cache ({s.name})", s, run(datafile),
                         s.env(warm[s.name]), None))
            jobs.append((f"lisfem run, empty cache ({s.name})", s, run(datafile), "empty", None))
        jobs.append(("lisfem run, warm, no .pyc (after)", plain, run(datafile),
                     plain.env(warm["after"], bytecode=False), None))
        if se is not None:
            jobs.append(("Surface Evolver, arc model", after, se[0], after.env(), se[1]))
        jobs.append((f"lisfem run of {N_FILES} files, 1 process", after, run(*copies),
                     after.env(warm["after"]), None))
        for r in range(rounds):
            for s in sides:
                for m in DEPENDENCIES:
                    imports[s.name][m].append(import_time(m, s.env(), s.root))
                for label, (code, modules) in AS_LISFEM_IMPORTS.items():
                    # this checkout's only: another one may have no lisfem.runtime.startup
                    t = import_time(label, s.env(), s.root, code, modules) if s is after \
                        else float("nan")
                    imports[s.name][label].append(t)
            for name, side, cmd, env, stdin in jobs:
                if env == "empty":
                    empty = os.path.join(tmp, f"empty-{side.name}-{r}")
                    t = timed(cmd, side.env(empty), side.root)
                    shutil.rmtree(empty, ignore_errors=True)
                else:
                    t = timed(cmd, env, side.root, stdin)
                times.setdefault(name, []).append(t)
            ts = [timed(run(c), after.env(warm["after"]), after.root) for c in copies]
            times.setdefault(f"lisfem run of {N_FILES} files, {N_FILES} processes", []).append(
                (sum(w for w, _ in ts), sum(c for _, c in ts)))
    return times, imports, sides


def report(times, imports, rounds, datafile, sides) -> dict:
    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v))
           for k, v in times.items()}
    print(f"start-up, medians of {rounds} interleaved rounds ({platform.node()}, "
          f"{os.cpu_count()} cores, {platform.processor() or platform.machine()}, Python "
          f"{platform.python_version()}, {time.strftime('%Y-%m-%d %H:%M')}); datafile "
          f"{os.path.relpath(datafile, ROOT)}")
    print()
    vers = {s.name: versions(s.env()) for s in sides}
    head = "".join(f" {s.name + ' s':>10} {'version':>9}" for s in sides)
    print(f"{'import (in-process, cumulative)':<32}{head}")
    for m, dist in (*DEPENDENCIES.items(), *((k, None) for k in AS_LISFEM_IMPORTS)):
        cells = "".join(f" {statistics.median(imports[s.name][m]):>10.3f} "
                        f"{vers[s.name].get(dist, '') if dist else '':>9}" for s in sides)
        print(f"{m:<32}{cells}")
    print()
    floor = med["python -c 'import numpy, scipy.sparse.linalg'"][0]
    jax = med["python -c 'import jax'"][0]
    print(f"{'process':<40} {'wall s':>7} {'CPU s':>7} {'/ numpy+scipy':>13} {'/ jax':>6}")
    for name, (wall, cpu) in med.items():
        print(f"{name:<40} {wall:>7.3f} {cpu:>7.3f} {wall / floor:>13.2f} {wall / jax:>6.2f}")
    many = med[f"lisfem run of {N_FILES} files, 1 process"][0]
    each = med[f"lisfem run of {N_FILES} files, {N_FILES} processes"][0]
    print(f"\n{N_FILES} files: one process {many:.2f} s, {N_FILES} processes {each:.2f} s "
          f"({each / many:.1f}x); target for one warm run: within 2.5x numpy+scipy")
    return {k: w for k, (w, _) in med.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="rounds (default 5); medians reported")
    ap.add_argument("--datafile", default=os.path.join("datafiles", "lis_droplet_2d.fe"))
    ap.add_argument("--before", metavar="ROOT|REV", help="also time the lisfem of another "
                    "checkout, or of a git revision of this one")
    ap.add_argument("--before-path", metavar="DIR", help="first on PYTHONPATH for --before")
    ap.add_argument("--path", metavar="DIR", help="first on PYTHONPATH for this checkout")
    args = ap.parse_args(argv)
    datafile = os.path.abspath(os.path.join(ROOT, args.datafile)
                               if not os.path.isabs(args.datafile) else args.datafile)
    after = Side("after", ROOT, args.path)     # (ROOT is absolute)
    before = None
    if args.before:
        before = Side("before", args.before if not os.path.isdir(args.before) else
                      os.path.abspath(args.before), args.before_path)
        print(f"before: {describe(args.before)}; after: {ROOT} ({describe('HEAD')})")
    times, imports, sides = measure(datafile, args.rounds, after, before)
    return report(times, imports, args.rounds, datafile, sides)


if __name__ == "__main__":
    main()
