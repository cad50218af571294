"""The ``lisfem`` command line (``main(argv=None)``, argparse subcommands).

::

    lisfem run FILE [--set NAME=VALUE ...] [--commands "CMDS"] [--resolution N]
                    [--json OUT] [--vtk OUT.vtu] [--plot OUT.png] [-q | -v]
    lisfem check FILE [--set NAME=VALUE ...]
    lisfem sweep FILE --set NAME=START:STOP:COUNT [--set NAME=VALUE ...] [--csv OUT]
                      [--force] [--resolution N] [-q | -v]
    lisfem lis [--model string|axisymmetric] [--theta-o 40 --theta-w 160 --theta-g 160
               --theta-ow-cb 15 --theta-og-cb 15] [--droplet-volume 1 --oil-volume 0.002]
               [--resolution N] [--json OUT] [--vtk OUT] [--plot OUT] [-q | -v]
    lisfem reproduce {fig3..fig7,all} [--model string|axisymmetric|both] [--out DIR]
                     [--quick] [--resolution N] [--no-png] [--doc PATH] [-q | -v]

``run`` loads a Surface Evolver STRING-model datafile (:mod:`lisfem.fe`), runs the top-level
commands of its READ section (as Surface Evolver does on load), then either the ``--commands``
(Surface Evolver's command language; ``g`` is Newton in lisfem, see
:mod:`lisfem.fe.session`) or, by default, lisfem's own solve: refine every free curve to ``--resolution`` edges (default: the
file's ``PARAMETER resolution`` if it has one, else its own mesh) and minimise coarse to fine.
It prints a summary; for LIS scenes (interfaces wg/ow/og, landmarks triple/contact_ow/contact_og)
also theta_app, h, r, the pressure ratio and the Eq. 13 prediction (degrees on the command line).

One module per subcommand (:mod:`lisfem.cli.run`, ``check``, ``sweep``, ``lis``, ``reproduce``: each with
``add_parser(sub)`` and ``command(args, out)``), argument helpers and the progress line in
:mod:`lisfem.cli.common`, outputs in :mod:`lisfem.cli.output`, the top-level error handler in
:mod:`lisfem.cli.errors`. Solving a datafile is the library :mod:`lisfem.fe.solve_file`
(``run_file``, ``prepare_scene`` are re-exported here).

``check`` reports reader errors as ``file:line:col: message`` (exit code 1) without solving and
without importing JAX. Exit codes: 0 success, 1 input error, 2 usage error, 3 the solve did not
converge.

JAX's persistent compilation cache is enabled (``~/.cache/lisfem/jax``, or ``$LISFEM_CACHE_DIR``)
because compiling, not solving, dominates a typical run. A progress line is shown only when
standard output is a terminal.
"""

from __future__ import annotations

import argparse
import sys

from lisfem.cli import check, lis, reproduce, run, sweep
from lisfem.cli.common import configure_logging
from lisfem.cli.errors import run_handled
from lisfem.fe.solve_file import file_start, prepare_scene, run_file

__all__ = ["main", "build_parser", "run_file", "prepare_scene", "file_start"]

#: subcommand name -> its module (``add_parser``, ``command``)
SUBCOMMANDS = {"run": run, "check": check, "sweep": sweep, "lis": lis, "reproduce": reproduce}


def build_parser() -> argparse.ArgumentParser:
    """The ``lisfem`` argument parser with every subcommand."""
    p = argparse.ArgumentParser(
        prog="lisfem", description="Surface Evolver's core for curves and axisymmetric "
        "surfaces: run .fe datafiles, sweep parameters, solve LIS droplets.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module in SUBCOMMANDS.values():
        module.add_parser(sub)
    return p


def main(argv=None, out=None) -> int:
    """Entry point; returns the exit code (the console script passes it to ``sys.exit``).

    Exit codes: 0 success, 1 input or output error, 2 usage error, 3 not converged, 4 internal
    error (a bug: the traceback goes to a file named in the message), 130 interrupted (Ctrl-C),
    143 terminated (SIGTERM)."""
    out = out if out is not None else sys.stdout
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    verbose = getattr(args, "verbose", False)
    configure_logging(verbose, getattr(args, "quiet", False))
    module = SUBCOMMANDS[args.command]
    return run_handled(module.command, args, out, verbose)
