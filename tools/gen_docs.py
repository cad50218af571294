"""Regenerate the numbers quoted in README.md and docs/ from small computations, so they cannot drift.

Each generated block sits between ``<!-- BEGIN generated:NAME -->`` and
``<!-- END generated:NAME -->`` in one page; this script recomputes it and rewrites the text
between the markers (nothing else in the page is touched).

    python tools/gen_docs.py              # rewrite every block (about 15 s on 2 cores)
    python tools/gen_docs.py --only lis_2d analytic
    python tools/gen_docs.py --check      # exit 1 and show a diff if a page is out of date
    python tools/gen_docs.py --list

Every block is an accuracy result (errors against exact or independent references, iteration
counts): deterministic on a given machine, printed to 2-4 significant digits. No timings are
generated here (benchmarks: ``benchmarks/`` and docs/benchmarks.md). ``tests/test_docs.py``
regenerates every block and compares it with the page at the page's printed precision
(:func:`mismatch`; the solver's round-off-level final residual and the timings masked, see
:func:`normalise`), so the check holds on any machine; quantities at round-off level are
printed as ``< floor`` (:func:`_small`) with the floor above their noise.
"""

from __future__ import annotations
import lisfem

import argparse
import difflib
import importlib.util
import io
import json
import math
import pathlib
import re
import sys
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

D = np.radians
SYM = (D(40), D(160), D(160), D(15), D(15))
ASYM = (D(40), D(150), D(170), D(15), D(15))
MARK = re.compile(r"<!-- BEGIN generated:(?P<name>[\w-]+) -->\n(?P<body>.*?)<!-- END generated:(?P=name) -->",
                  re.S)


def _deg(x):
    return float(np.degrees(x))


def _order(ns, errs):
    """Least-squares slope of -log|err| against log(n)."""
    return float(-np.polyfit(np.log(ns), np.log(np.abs(errs)), 1)[0])


#: the round-off of the degree-10 Taylor fit's coefficients (lstsq on 60 nodes): the Lambda_2
#: difference came out 4e-11 and 1e-10 on one machine, 7e-11 on another
FIT_NOISE = 1e-9


def _small(x, spec=".0e", floor=1e-12):
    """``x`` formatted, or ``< floor`` when it is at round-off level (which varies by platform)."""
    return f"< {floor:.0e}" if abs(x) < floor else format(x, spec)


def _table(header, rows):
    """A Markdown table: ``header`` a list of column titles, ``rows`` lists of strings."""
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---:" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------- blocks


def block_analytic() -> str:
    """The closed forms of lisfem.lis.analytic against a numerical Taylor fit and the printed root."""
    from numpy.polynomial import Polynomial

    from lisfem.lis import analytic as an
    rows = []
    for name, case in (("symmetric 40/160/160", SYM), ("asymmetric 40/150/170", ASYM)):
        n, xmax = 60, 0.05
        x = xmax * (1 - np.cos(np.pi * (np.arange(n) + 0.5) / n)) / 2   # Chebyshev nodes
        coef = Polynomial.fit(x, an.cos_theta_app_from_xi(x, *case), 10).convert().coef
        ratios = np.geomspace(1e-3, 3.0, 200)
        root = 0.0
        for alpha in (1.0, 2.0):
            printed = np.arccos(an.cos_theta_app(ratios, *case, alpha))
            root = max(root, float(np.max(np.abs(printed - an.theta_app(ratios, *case, alpha)))))
        rows.append([name, f"{_deg(an.theta_app_vanishing(*case)):.4f}",
                     _small(abs(coef[1] - an.lambda_1(*case)), floor=FIT_NOISE),
                     _small(abs(coef[2] - an.lambda_2(*case)), floor=FIT_NOISE),
                     _small(_deg(root))])
    return _table(["case (CB 15/15)", "theta_app^S deg", "Lambda_1 vs fit", "Lambda_2 vs fit",
                   "printed root vs branch-free, deg"], rows)


def _lis2d(case, oil, n):
    import lisfem
    to, tw, tg, cow, cog = case
    s = lisfem.lis_droplet("string", theta_o=to, theta_w=tw, theta_g=tg, theta_ow_cb=cow,
                           theta_og_cb=cog, droplet_volume=1.0, oil_volume=oil, resolution=n)
    sol = lisfem.minimize(s)
    assert sol.success, sol.message
    return sol, lisfem.measure_lis(sol)


def block_lis_2d() -> str:
    """The paper's symmetric 2D case against the exact arc construction, 16 to 256 edges."""
    from lisfem.lis import reference as lis_reference
    ref = lis_reference.lis_2d_exact(*SYM, 1.0, 2e-3)
    ns = (16, 32, 64, 128, 256)
    rows, errs = [], []
    for n in ns:
        sol, m = _lis2d(SYM, 2e-3, n)
        e = _deg(m.theta_app - ref.theta_app)
        ratio = "" if not errs else f"{errs[-1] / e:.2f}"
        errs.append(e)
        rows.append([str(n), f"{e:.3e}", ratio, f"{_deg(m.theta_app - m.theta_app_eq13):.3e}",
                     f"{abs(m.dP_wg / ref.dP_wg - 1):.2e}", f"{abs(m.dP_og / ref.dP_og - 1):.2e}",
                     f"{abs(m.h / ref.h - 1):.2e}", str(sol.nit)])
    out = (f"Symmetric case, droplet area 1, oil area 0.002: exact theta_app = "
           f"{_deg(ref.theta_app):.6f} deg, pressure ratio {ref.pressure_ratio:.6f}.\n\n")
    out += _table(["edges/interface", "theta_app err deg", "ratio to previous",
                   "vs Eq. 13 at measured ratio, deg", "dP_wg rel", "dP_og rel", "h rel",
                   "Newton (all levels)"], rows)
    out += f"\nObserved order {_order(ns, errs):.2f}.\n\n"
    fam = []
    for tw in (145, 150, 170, 175):
        case = (D(40), D(tw), D(320 - tw), D(15), D(15))
        for oil in (1e-4, 1e-2):
            sol, m = _lis2d(case, oil, 128)
            r = lis_reference.lis_2d_exact(*case, 1.0, oil)
            fam.append([f"40/{tw}/{320 - tw}", f"{oil:g}", f"{r.pressure_ratio:.3f}",
                        f"{_deg(m.theta_app - r.theta_app):.2e}",
                        f"{abs(m.dP_og / r.dP_og - 1):.1e}", str(sol.nit)])
    out += "Asymmetric family at the default 128 edges per interface:\n\n"
    out += _table(["Neumann angles deg", "oil area", "exact ratio", "theta_app err deg",
                   "dP_og rel", "Newton"], fam)
    return out


def block_catalogue() -> str:
    """Free circle, 2D sessile drops, triple junction, free sphere and spherical caps."""
    import lisfem
    from lisfem.exact import reference
    rows = []
    for model, label in (("string", "circle"), ("axisymmetric", "sphere")):
        ns, errs = (32, 64, 128, 256), []
        for n in ns:
            sol = lisfem.minimize(lisfem.free_bubble(model, volume=1.0, resolution=n))
            exact = (reference.circle_exact(1.0) if model == "string"
                     else reference.sphere_exact(1.0)).pressure
            errs.append(next(iter(sol.pressures.values())) / exact - 1)
        rows.append([f"free {label}, volume 1", f"{abs(errs[2]):.1e}", f"{abs(errs[3]):.1e}",
                     f"{_order(ns, errs):.2f}"])
    for model, label, exact_of in (("string", "2D", reference.cap_2d_exact),
                                   ("axisymmetric", "3D", reference.cap_3d_exact)):
        for th in (60, 90, 120):
            ns, errs = (32, 64, 128, 256), []
            for n in ns:
                sol = lisfem.minimize(lisfem.sessile_drop(model, volume=1.0, theta_young=D(th),
                                                          resolution=n))
                p = next(iter(sol.pressures.values()))
                errs.append(p / exact_of(1.0, D(th)).pressure - 1)
            rows.append([f"{label} sessile drop, Young angle {th} deg", f"{abs(errs[2]):.1e}",
                         f"{abs(errs[3]):.1e}", f"{_order(ns, errs):.2f}"])
    out = _table(["problem", "pressure rel err, 128 edges", "256 edges", "observed order"], rows)
    g = (1.0, 1.2, 1.5)
    sol = lisfem.minimize(lisfem.triple_junction(g, resolution=1))
    # Neumann: the angle opposite each film satisfies the sine law
    from lisfem.lis.analytic import neumann_from_tensions
    exact = np.sort(np.degrees(neumann_from_tensions(*g)))
    x = np.asarray(sol.x)
    sc = sol.scene
    centre = [v for v in range(len(sc.vertices)) if sum(v in e for e in sc.edges) == 3][0]
    dirs = []
    for e in sc.edges:
        if centre in e:
            other = e[1] if e[0] == centre else e[0]
            dirs.append(math.atan2(*(x[other] - x[centre])[::-1]))
    dirs = np.sort(np.mod(dirs, 2 * np.pi))
    gaps = np.sort(np.degrees(np.diff(np.r_[dirs, dirs[0] + 2 * np.pi])))
    out += (f"\nTriple junction with tensions {g}: the angles between the films differ from "
            f"Neumann's by {_small(np.max(np.abs(gaps - exact)))} deg.\n")
    return out


def block_lis_3d() -> str:
    """The axisymmetric LIS droplet against the Young-Laplace shooting reference."""
    from lisfem.lis import analytic
    from lisfem.lis import reference as lis_reference
    from lisfem.accuracy import solve_with_error
    rows, eq13, factor = [], [], []
    for name, case in (("symmetric", SYM), ("asymmetric", ASYM)):
        to, tw, tg, cow, cog = case
        for oil in (5e-4, 1e-2, 5e-2):
            ref = lis_reference.lis_axisymmetric_reference(*case, 1.0, oil)
            est = solve_with_error(lisfem.lis_droplet(
                "axisymmetric", theta_o=to, theta_w=tw, theta_g=tg, theta_ow_cb=cow,
                theta_og_cb=cog, droplet_volume=1.0, oil_volume=oil, resolution=128), levels=3)
            assert est.success, est.solution.message
            th = est.estimates["theta_app"]
            p = est.estimates["pressure_droplet"]
            rows.append([name, f"{oil:g}", f"{ref.pressure_ratio:.3f}",
                         f"{_deg(th.value - ref.theta_app):.1e}",
                         f"{_deg(th.extrapolated - ref.theta_app):.1e}",
                         f"{_deg(th.extrapolated_error):.1e}",
                         f"{abs(p.value / ref.dP_wg - 1):.1e}"])
            e13 = float(analytic.theta_app(ref.pressure_ratio, *case, 2.0))
            eq13.append(f"{_deg(e13 - ref.theta_app):+.2f}")
            factor.append(abs(e13 - ref.theta_app) / abs(th.extrapolated - ref.theta_app))
    out = _table(["Neumann angles", "oil volume", "exact ratio", "theta_app err deg, 128 edges",
                  "extrapolated (32/64/128)", "its estimate", "dP_wg rel, 128"], rows)
    out += ("\nEq. 13 with alpha = 2 at the reference's exact pressure ratio is off by "
            f"{' / '.join(eq13[:3])} deg (symmetric, the three oil volumes) and "
            f"{' / '.join(eq13[3:])} deg (asymmetric): {min(factor):.0f} to {max(factor):.0f} times "
            "the disagreement between lisfem (extrapolated) and the reference.\n")
    return out


def _test_engine_numbers():
    spec = importlib.util.spec_from_file_location("_se_numbers", ROOT / "tests" / "test_engine.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.SE_FULL_NEWTON


def block_surface_evolver() -> str:
    """lisfem's engine on the files recorded with Surface Evolver 2.70 (tests/fe_files)."""
    from lisfem.evolver.engine import Engine
    from lisfem.evolver import execute, load_fe
    fe = ROOT / "tests" / "fe_files"
    rec = json.loads((fe / "recorded_se.json").read_text())
    full = _test_engine_numbers()
    rows = []
    for name, r in sorted(rec["files"].items()):
        model = load_fe(str(fe / name))
        eng = Engine(model.scene)
        out = io.StringIO()
        execute(model, list(model.read_commands), eng, out)
        e0 = abs(eng.total_energy / r["initial"]["total_energy"] - 1)
        v0 = abs(eng.volume("body1") / r["initial"]["volume"] - 1)
        execute(model, r["evolved"]["commands"], eng, out)
        dflt = eng.total_energy - r["evolved"]["total_energy"]
        if name in full:
            hn = _small(abs(eng.total_energy / full[name]["total_energy"] - 1))
        else:
            hn = "-"
        rows.append([name, _small(max(e0, v0)), _small(dflt, "+.1e"), hn])
    return _table(["file", "initial energy and volume, rel", "energy after the commands minus SE's default",
                   "vs SE with hessian_normal off, rel"], rows)


def readme_cli_commands(text=None) -> list:
    """The ``$ lisfem ...`` lines of README.md's ``console`` blocks, as argument lists."""
    import shlex
    text = (ROOT / "README.md").read_text() if text is None else text
    cmds = []
    for block in re.findall(r"```console\n(.*?)```", text, re.S):
        cmds += [shlex.split(ln[2:])[1:] for ln in block.splitlines() if ln.startswith("$ lisfem ")]
    return cmds


def block_readme_cli() -> str:
    """What README's command-line example prints (run in the repository root)."""
    import contextlib
    import os

    from lisfem.cli import main
    parts = []
    cwd = os.getcwd()
    try:
        os.chdir(ROOT)
        for argv in readme_cli_commands():
            out = io.StringIO()
            with contextlib.redirect_stderr(io.StringIO()):
                code = main(argv, out=out)
            if code != 0:
                raise RuntimeError(f"lisfem {' '.join(argv)} exited with {code}")
            parts.append(out.getvalue())
    finally:
        os.chdir(cwd)
    return "```\n" + "".join(parts) + "```\n"


#: the worked example of docs/studies.md ("Fitting a profile"), run in the repository root
PROFILE_FIT = ["fit", "datafiles/pendant_drop.fe",
               "--profile", "surface=datafiles/pendant_drop_profile.csv",
               "--free", "bond=0.8", "--free", "volume=1.1"]


def block_profile_fit() -> str:
    """What ``lisfem fit`` prints for the pendant drop's synthetic noisy profile (bond 1,
    volume 1, sigma 0.001): the command and its report."""
    return _cli_block(PROFILE_FIT, (2,))


def _cli_block(args, breaks) -> str:
    """A console block of ``lisfem ARGS`` run in the repository's root (standard error
    dropped; a non-zero exit raises): the command, broken into continued lines before the
    argument indices ``breaks``, and what it printed."""
    import contextlib
    import os

    from lisfem.cli import main
    cwd = os.getcwd()
    try:
        os.chdir(ROOT)
        out = io.StringIO()
        with contextlib.redirect_stderr(io.StringIO()):
            code = main(args, out=out)
    finally:
        os.chdir(cwd)
    if code != 0:
        raise RuntimeError(f"lisfem {' '.join(args)} exited with {code}")
    cuts = (0, *breaks, len(args))
    cmd = "$ lisfem " + " \\\n      ".join(" ".join(args[a:b]) for a, b in zip(cuts, cuts[1:]))
    return "```console\n" + cmd + "\n" + out.getvalue() + "```\n"


PROFILE_FIT_PIXELS = ["fit", "datafiles/pendant_drop.fe",
                      "--profile", "surface=datafiles/pendant_drop_pixels.csv",
                      "--frame", "scale=140,x0=315,y0=60,y_down,pixel_size=2e-5,unit=m",
                      "--free", "bond=0.8", "--free", "volume=1.1", "--free", "scale",
                      "--free", "x0"]


def block_profile_fit_pixels() -> str:
    """What ``lisfem fit --frame`` prints for the pendant drop's synthetic profile in an
    image's pixels (150 px per ring radius, sigma 0.15 px): the command and its report."""
    return _cli_block(PROFILE_FIT_PIXELS, (2, 6))


def block_curved_axi() -> str:
    """Axisymmetric LIS droplet with arc generating curves against the Young-Laplace shooting
    reference: errors and observed orders at 4, 8, 16, 32 arcs per interface."""
    import lisfem
    from lisfem.lis import reference as lis_reference
    from lisfem.assembly.problem import Problem
    to, tw, tg, cow, cog = SYM
    ref = lis_reference.lis_axisymmetric_reference(*SYM, 1.0, 0.1, rtol=1e-12)
    rows, prev = [], None
    for m in (4, 8, 16, 32):
        sol = lisfem.minimize(lisfem.lis_droplet(
            "axisymmetric", theta_o=to, theta_w=tw, theta_g=tg, theta_ow_cb=cow,
            theta_og_cb=cog, droplet_volume=1.0, oil_volume=0.1, element="arc", resolution=m),
            tol=1e-13)
        assert sol.success, sol.message
        meas = lisfem.measure_lis(sol)
        err = np.array([abs(_deg(meas.theta_app - ref.theta_app)),
                        abs(sol.pressures["droplet"] / ref.dP_wg - 1),
                        abs(sol.pressures["oil"] / ref.dP_og - 1)])
        order = [""] * 3 if prev is None else [f"{o:.2f}" for o in np.log2(prev / err)]
        prev = err
        rows.append([str(m), str(Problem(sol.scene).n), f"{err[0]:.2e}", order[0],
                     f"{err[1]:.1e}", order[1], f"{err[2]:.1e}", order[2],
                     f"{sol.min_reduced_eigenvalue:.1e}"])
    return _table(["arcs / interface", "unknowns", "theta_app error (deg)", "order", "dP_wg rel",
                   "order", "dP_og rel", "order", "min reduced eig"], rows)


def normalise(text: str) -> str:
    """Text as compared by ``--check`` and the tests: the solver's final residual is at round-off
    level (its digits vary by platform), and the seconds of the CLI's cost table are timings, so
    both are masked; so are ``lisfem fit``'s seconds, its minimiser's stopping test and its
    count of equilibria (round-off decisions at the optimum)."""
    text = re.sub(r"residual \S+\)", "residual *)", text)
    # lisfem fit: its timing, and where and after how many steps the minimiser stopped (at the
    # optimum both are round-off decisions: 12 or 13 equilibria, `ftol` or `xtol`)
    text = re.sub(r"checks, \S+ s$", "checks, * s", text, flags=re.M)
    text = re.sub(r"converged \([^;()]*satisfied\.\)", "converged (*)", text)
    text = re.sub(r"\(\d+ equilibria, \d+ Jacobians\)", "(* equilibria, * Jacobians)", text)
    # the cost table's rows: level, edges, Newton, seconds, errors...
    return re.sub(r"(?m)^(\s+\d+\s+\d+\s+\d+\s+)\d+\.\d+", r"\1*", text)


_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?(?![\w.])")


def _last_digit(token: str) -> float:
    """The value of one unit in the last printed digit of a number token (``9.2e-03``:
    1e-4; ``81.672702``: 1e-6); 0 for an integer (compared exactly)."""
    mant, _, exp = token.lower().partition("e")
    if "." not in mant and not exp:
        return 0.0
    decimals = len(mant.split(".")[1]) if "." in mant else 0
    return 10.0 ** (int(exp or 0) - decimals)


def mismatch(page: str, fresh: str) -> str | None:
    """None when ``fresh`` says what ``page`` says at its printed precision, else the first
    difference: after :func:`normalise`, the text between the numbers must be equal, integers
    (edges, iteration counts) equal, and every other number within one unit of the coarser
    last printed digit of the two (so round-off below the printed digits, which varies by
    machine, never makes a block stale)."""
    a, b = normalise(page), normalise(fresh)
    if _NUMBER.sub("#", a) != _NUMBER.sub("#", b):
        for la, lb in zip(a.splitlines(), b.splitlines()):
            if _NUMBER.sub("#", la) != _NUMBER.sub("#", lb):
                return f"text differs: {la!r} against {lb!r}"
        return "the number of lines differs"
    for x, y in zip(_NUMBER.findall(a), _NUMBER.findall(b)):
        unit = max(_last_digit(x), _last_digit(y))
        if abs(float(x) - float(y)) > unit * (1 + 1e-9):
            return f"{x} against {y} (printed to {unit:g})"
    return None


@dataclass(frozen=True)
class Block:
    name: str
    page: str          # relative to the repository root
    make: Callable[[], str]


BLOCKS = (
    Block("analytic", "docs/validation.md", block_analytic),
    Block("lis_2d", "docs/validation.md", block_lis_2d),
    Block("catalogue", "docs/validation.md", block_catalogue),
    Block("surface_evolver", "docs/validation.md", block_surface_evolver),
    Block("lis_3d", "docs/validation.md", block_lis_3d),
    Block("curved_axi", "docs/curved-elements.md", block_curved_axi),
    Block("readme_cli", "README.md", block_readme_cli),
    Block("profile_fit", "docs/studies.md", block_profile_fit),
    Block("profile_fit_pixels", "docs/studies.md", block_profile_fit_pixels),
)


def generate(name: str) -> str:
    block = next(b for b in BLOCKS if b.name == name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return block.make()


def blocks_in(text: str) -> dict:
    return {m.group("name"): m.group("body") for m in MARK.finditer(text)}


def replace_block(text: str, name: str, body: str) -> str:
    if not body.endswith("\n"):
        body += "\n"
    pat = re.compile(rf"(<!-- BEGIN generated:{re.escape(name)} -->\n).*?(<!-- END generated:{re.escape(name)} -->)",
                     re.S)
    if not pat.search(text):
        raise KeyError(f"no generated block {name!r}")
    return pat.sub(lambda m: m.group(1) + body + m.group(2), text, count=1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="+", metavar="NAME", help="regenerate these blocks only")
    ap.add_argument("--check", action="store_true", help="compare, do not write; exit 1 if stale")
    ap.add_argument("--list", action="store_true", help="list the blocks and their pages")
    a = ap.parse_args(argv)
    if a.list:
        for b in BLOCKS:
            print(f"{b.name:16s} {b.page:22s} {b.make.__doc__}")
        return 0
    names = a.only or [b.name for b in BLOCKS]
    unknown = set(names) - {b.name for b in BLOCKS}
    if unknown:
        ap.error(f"unknown block(s): {', '.join(sorted(unknown))}")
    stale = 0
    for b in BLOCKS:
        if b.name not in names:
            continue
        path = ROOT / b.page
        text = path.read_text()
        new = replace_block(text, b.name, generate(b.name))
        if mismatch(text, new) is None:
            print(f"{b.name}: up to date ({b.page})")
            continue
        if a.check:
            stale += 1
            sys.stdout.writelines(difflib.unified_diff(
                text.splitlines(True), new.splitlines(True), b.page, b.page + " (generated)"))
        else:
            path.write_text(new)
            print(f"{b.name}: rewritten ({b.page})")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
