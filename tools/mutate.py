#!/usr/bin/env python
"""Mutation check: plant small biases in the element formulas and the assembly, run the tests,
list the mutants that survive (developer tooling; not part of the default ``pytest`` run).

    python tools/mutate.py                 # every mutant, the fast test subset
    python tools/mutate.py --list          # the mutants only
    python tools/mutate.py --only content  # mutants whose name contains "content"
    python tools/mutate.py --tests tests   # the whole suite per mutant (slow)

Each mutant multiplies one expression by ``(1 + 1e-7)`` (``--bias``):

* element formulas (``lisfem/model/elements.py``): every ``measure``/``content``/``moment`` return
  value as a whole, and every numeric coefficient and ``pi`` inside them;
* assembly terms (``lisfem/assembly/problem.py``): the tension, gravity and content kernels, the
  Lagrangian's content term (the Hessian only), point terms, the assembled energy, volumes,
  gradient, volume Jacobian, and the prescribed-pressure term.

The repository is copied to a temporary folder once; each mutant is applied to the copy, the
tests run there (``python -m pytest -x -q``, so the copy's ``lisfem`` is the one imported), and
the file is restored. Exit code 1 if an element-formula mutant survives.
"""

from __future__ import annotations

import argparse
import ast
import os
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), os.pardir))

#: the fast subset: exact kernel values, independent assembly, exact solutions
FAST_TESTS = ["tests/test_kernels.py", "tests/test_pressure_bodies.py",
              "tests/test_axisymmetric.py", "tests/test_solver.py", "tests/test_curved.py",
              "tests/test_curved_axi.py"]

#: mutants known to be equivalent (no observable change of any result): reported apart
EQUIVALENT = {
    "assembly: spacing length kernel": "a uniform scale of every edge length leaves the "
                                       "equal-spacing constraints L_i = L_j unchanged",
}


def element_mutants(bias):
    """``(name, path, start, end, replacement)`` for every element formula and coefficient."""
    path = "lisfem/model/elements.py"
    src = open(os.path.join(ROOT, path)).read()
    tree = ast.parse(src)
    lines = src.splitlines(keepends=True)
    offs = [0]
    for ln in lines:
        offs.append(offs[-1] + len(ln))

    def span(node):
        return (offs[node.lineno - 1] + node.col_offset,
                offs[node.end_lineno - 1] + node.end_col_offset)

    out = []
    for cls in tree.body:
        if not isinstance(cls, ast.ClassDef):
            continue
        for fn in cls.body:
            if not isinstance(fn, ast.FunctionDef) or fn.name not in ("measure", "content",
                                                                      "moment"):
                continue
            ret = next((n for n in ast.walk(fn) if isinstance(n, ast.Return)), None)
            if ret is None or ret.value is None:      # a formula the element does not have
                continue
            a, b = span(ret.value)
            out.append((f"element: {cls.name}.{fn.name} (whole)", path, a, b,
                        f"({src[a:b]}) * (1 + {bias!r})"))
            k = 0
            index = {id(n.slice) for n in ast.walk(ret.value) if isinstance(n, ast.Subscript)}
            for node in ast.walk(ret.value):
                if id(node) in index:      # p0[1]: an index, not a coefficient
                    continue
                is_num = isinstance(node, ast.Constant) and isinstance(node.value, (int, float))
                is_pi = isinstance(node, ast.Attribute) and node.attr == "pi"
                if is_num or is_pi:
                    a, b = span(node)
                    k += 1
                    out.append((f"element: {cls.name}.{fn.name} coefficient #{k} "
                                f"({src[a:b]})", path, a, b, f"({src[a:b]} * (1 + {bias!r}))"))
    return out


ASSEMBLY = [   # (name, exact text in lisfem/assembly/problem.py, its biased replacement)
    ("assembly: tension * measure", "e = tension * el.measure(*parts(q), jnp)",
     "e = tension * el.measure(*parts(q), jnp) * (1 + {b})"),
    ("assembly: gravity moment", "e = e + w_grav * el.moment(*parts(q), jnp)",
     "e = e + w_grav * el.moment(*parts(q), jnp) * (1 + {b})"),
    ("assembly: content kernel", "return el.content(*parts(q), jnp)",
     "return el.content(*parts(q), jnp) * (1 + {b})"),
    ("assembly: Lagrangian content term (Hessian)", "- w_content * content(q)",
     "- w_content * content(q) * (1 + {b})"),
    ("assembly: point-term kernel", "        return func(p[0], p[1])",
     "        return func(p[0], p[1]) * (1 + {b})"),
    ("assembly: spacing length kernel", "return segment_length(q[:2], q[2:], jnp)",
     "return segment_length(q[:2], q[2:], jnp) * (1 + {b})"),
    ("assembly: values() energy", "zero)\n        energy = float(e.sum())",
     "zero)\n        energy = float(e.sum()) * (1 + {b})"),
    ("assembly: values() volumes", "vols = self.incidence.T @ c\n        for full, vid, w, bidx, _ in",
     "vols = self.incidence.T @ c * (1 + {b})\n        for full, vid, w, bidx, _ in"),
    ("assembly: linearize() energy", "[he.ravel()[self._h_sel]]\n        energy = float(e.sum())",
     "[he.ravel()[self._h_sel]]\n        energy = float(e.sum()) * (1 + {b})"),
    ("assembly: linearize() volumes", "nb = len(self.all_body_names)\n        vols = self.incidence.T @ c\n",
     "nb = len(self.all_body_names)\n        vols = self.incidence.T @ c * (1 + {b})\n"),
    ("assembly: gradient", "grad = np.bincount(self._g_idx, weights=ge.ravel()[self._g_sel], "
     "minlength=n)", "grad = np.bincount(self._g_idx, weights=ge.ravel()[self._g_sel], "
     "minlength=n) * (1 + {b})"),
    ("assembly: volume Jacobian", "weights=gcf[sel] * sgn, minlength=n)",
     "weights=gcf[sel] * sgn, minlength=n) * (1 + {b})"),
    ("assembly: point energy", "energy += float(f @ w)", "energy += float(f @ w) * (1 + {b})"),
    ("assembly: point content", "vols[bidx] += f @ w", "vols[bidx] += f @ w * (1 + {b})"),
    ("assembly: prescribed-pressure energy", "energy -= float(self.fixed_pressure @ vols)\n"
     "            grad", "energy -= float(self.fixed_pressure @ vols) * (1 + {b})\n"
     "            grad"),
    ("assembly: prescribed-pressure gradient", "grad -= self.fixed_pressure @ vjac",
     "grad -= self.fixed_pressure @ vjac * (1 + {b})"),
]


def assembly_mutants(bias):
    path = "lisfem/assembly/problem.py"
    src = open(os.path.join(ROOT, path)).read()
    out = []
    for name, old, new in ASSEMBLY:
        n = src.count(old)
        if n != 1:
            raise SystemExit(f"mutate.py: {name}: the text {old!r} occurs {n} times in {path} "
                             f"(expected once); update ASSEMBLY")
        a = src.index(old)
        out.append((name, path, a, a + len(old), new.format(b=repr(bias))))
    return out


def run(copy, tests, timeout):
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    t0 = time.monotonic()
    try:
        p = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                            *tests], cwd=copy, env=env, capture_output=True, text=True,
                           timeout=timeout)
    except subprocess.TimeoutExpired:
        return "killed (timeout)", time.monotonic() - t0
    if p.returncode == 0:
        return "SURVIVED", time.monotonic() - t0
    if p.returncode == 1:
        failed = [ln.split(" ")[1] for ln in p.stdout.splitlines() if ln.startswith("FAILED ")]
        return f"killed by {failed[0] if failed else 'a failure'}", time.monotonic() - t0
    return f"killed (pytest exit {p.returncode}: {p.stdout.strip().splitlines()[-1:]})", \
        time.monotonic() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bias", type=float, default=1e-7, help="relative bias (default 1e-7)")
    ap.add_argument("--tests", nargs="+", default=FAST_TESTS, help="pytest arguments")
    ap.add_argument("--only", help="run the mutants whose name contains this text")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--timeout", type=float, default=600, help="seconds per mutant")
    args = ap.parse_args(argv)
    mutants = element_mutants(args.bias) + assembly_mutants(args.bias)
    if args.only:
        mutants = [m for m in mutants if args.only in m[0]]
    if args.list:
        for m in mutants:
            print(m[0])
        return 0
    copy = tempfile.mkdtemp(prefix="lisfem-mutate-")
    try:
        for item in ("lisfem", "tests", "datafiles", "pyproject.toml", "README.md"):
            src = os.path.join(ROOT, item)
            if os.path.isdir(src):
                shutil.copytree(src, os.path.join(copy, item),
                                ignore=shutil.ignore_patterns("__pycache__"))
            elif os.path.exists(src):
                shutil.copy2(src, copy)
        status, _ = run(copy, args.tests, args.timeout)
        if status != "SURVIVED":
            print(f"mutate.py: the tests fail without any mutant ({status}); fix them first")
            return 2
        survivors = []
        for name, path, a, b, new in mutants:
            target = os.path.join(copy, path)
            original = open(target).read()
            try:
                with open(target, "w") as fh:
                    fh.write(original[:a] + new + original[b:])
                status, secs = run(copy, args.tests, args.timeout)
            finally:
                with open(target, "w") as fh:
                    fh.write(original)
            print(f"{status:<60} {secs:6.1f} s  {name}", flush=True)
            if status == "SURVIVED":
                survivors.append(name)
        print()
        print(f"{len(mutants)} mutants, {len(survivors)} survived"
              + (":" if survivors else ""))
        for name in survivors:
            note = EQUIVALENT.get(name)
            print(f"  {name}" + (f"   (equivalent: {note})" if note else ""))
        bad = [s for s in survivors if s.startswith("element:")]
        return 1 if bad else 0
    finally:
        shutil.rmtree(copy, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
