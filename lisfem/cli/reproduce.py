"""``lisfem reproduce FIGURE``: regenerate the paper's validation figures (Figs. 3-7) as CSV and
PNG, converged, with Richardson error estimates (:mod:`lisfem.lis.figures`).

::

    lisfem reproduce {fig3,fig4,fig5,fig6,fig7,all} [--model string|axisymmetric|both]
                     [--out DIR] [--quick] [--resolution N] [--no-png] [--format F]
                     [--doc PATH] [-q | -v]

``--model``: default ``both`` (2D and 3D), or ``string`` with ``--quick``. ``--quick``: fewer
points, 64 edges per interface, still theta_o = 40 deg in fig6 (under a minute warm in 2D).
``--format``: the images' format, ``png`` (default) or vector ``pdf``/``svg``. ``--doc PATH``
(with ``all`` and both models) writes the paper's claims with lisfem's verdicts and numbers
(:mod:`lisfem.lis.paper`) to PATH, e.g. ``docs/paper.md``.
"""

from __future__ import annotations

import logging
import os
import time

from lisfem.runtime.compilation_cache import enable_compilation_cache
from lisfem.cli.common import add_element, add_verbosity, resolution_arg
from lisfem.cli.output import check_output

log = logging.getLogger("lisfem.cli")

CHOICES = ("fig3", "fig4", "fig5", "fig6", "fig7", "all")


def add_parser(sub):
    p = sub.add_parser("reproduce", help="regenerate the paper's Figs. 3-7 (CSV + PNG, converged, "
                       "with error estimates)")
    p.add_argument("figure", choices=CHOICES, metavar="FIGURE",
                   help="fig3, fig4, fig5, fig6, fig7 or all")
    p.add_argument("--model", choices=("string", "axisymmetric", "both"), default=None,
                   help="2D (string), 3D (axisymmetric) or both (default both; string with --quick)")
    p.add_argument("--out", default="figures", metavar="DIR",
                   help="output directory (default figures/)")
    p.add_argument("--quick", action="store_true",
                   help="fewer points and 64 edges per interface (under a minute warm in 2D)")
    p.add_argument("--resolution", type=resolution_arg, default=None, metavar="N",
                   help="edges per interface at the finest level (default 128, 64 with --quick)")
    p.add_argument("--no-png", action="store_true", help="write the CSVs only")
    p.add_argument("--format", choices=("png", "pdf", "svg"), default="png",
                   help="the figures' format: png (default), or vector pdf or svg")
    add_element(p, "linear (straight edges); arc: 16 arcs per interface (8 with --quick)")
    p.add_argument("--doc", default=None, metavar="PATH",
                   help="with 'all' and both models: write the paper's claims with lisfem's "
                        "verdicts and numbers to PATH (e.g. docs/paper.md)")
    add_verbosity(p)
    return p


def command(args, out) -> int:
    from lisfem.model import kinds
    lis = kinds.for_command("reproduce")      # the LIS layer, through the kind registry
    figures, paper = lis.module("figures"), lis.module("paper")

    model = args.model or ("string" if args.quick else "both")
    models = figures.MODELS if model == "both" else (model,)
    names = figures.FIGURES if args.figure == "all" else (args.figure,)
    if args.doc and (args.figure != "all" or len(models) != 2):
        print("lisfem reproduce: --doc needs FIGURE 'all' and both models", file=out)
        return 2
    # every output checked before the computation (minutes for `all`): the folder, and
    # matplotlib for the PNGs, as `lisfem run` checks its outputs
    os.makedirs(args.out, exist_ok=True)
    check_output("--out", os.path.join(args.out, names[0] + ".csv"))
    if not args.no_png or args.doc:
        check_output("--out", os.path.join(args.out, f"{names[0]}.{args.format}"), kind="--plot")
    if args.doc:
        check_output("--doc", args.doc)
    cfg = figures.settings(args.quick, args.resolution, args.element or "linear")
    enable_compilation_cache()
    t0 = time.perf_counter()
    res = figures.reproduce(names, models, args.out, cfg, log=log.info, png=not args.no_png,
                            image_format=args.format)
    seconds = time.perf_counter() - t0
    study = res.pop("_study")
    if not args.quiet:
        for name in names:
            for line in paper.summary(name, res[name]):
                print(line, file=out)
            print(f"  -> {os.path.join(args.out, name + '.csv')}"
                  + ("" if args.no_png else
                     f", {os.path.join(args.out, name + '.' + args.format)}"), file=out)
        print(f"{study.solves} solves ({len(study.cache)} points, {cfg.resolution} edges per "
              f"interface) in {seconds:.1f} s", file=out)
    if args.doc:
        text = paper.document(res, cfg, seconds=seconds, command=_command_line(args))
        with open(args.doc, "w") as f:
            f.write(text)
        # the fig5 plot the docs show, small
        img = os.path.join(os.path.dirname(os.path.abspath(args.doc)), "img")
        os.makedirs(img, exist_ok=True)
        figures.plot(os.path.join(img, "fig5.png"), res["fig5"], dpi=100)
        if not args.quiet:
            print(f"wrote {args.doc}", file=out)
    return 0


def _command_line(args) -> str:
    parts = ["lisfem reproduce", args.figure]
    if args.model:
        parts += ["--model", args.model]
    if args.quick:
        parts.append("--quick")
    if args.resolution:
        parts += ["--resolution", str(args.resolution)]
    if args.element:
        parts += ["--element", args.element]
    if args.out != "figures":
        parts += ["--out", args.out]
    parts += ["--doc", args.doc]
    return " ".join(parts)
