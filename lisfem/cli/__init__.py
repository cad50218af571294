"""The ``lisfem`` command line (``main(argv=None)``, argparse subcommands).

::

    lisfem run FILE... [--set NAME=VALUE ...] [--commands "CMDS"]
                       [--resolution N | --accuracy A] [--max-edges N] [--max-seconds S]
                       [--json OUT] [--vtk OUT.vtu] [--plot OUT.png] [-q | -v]
    lisfem check FILE... [--set NAME=VALUE ...]
    lisfem sweep FILE --set NAME=START:STOP:COUNT [--set NAME=VALUE ...] [--csv OUT]
                      [--force] [--resolution N] [-q | -v]
    lisfem lis [--model string|axisymmetric] [--theta-o 40 --theta-w 160 --theta-g 160
               --theta-ow-cb 15 --theta-og-cb 15] [--droplet-volume 1 --oil-volume 0.002]
               [--resolution N] [--json OUT] [--vtk OUT] [--plot OUT] [-q | -v]
    lisfem reproduce {fig3..fig7,all} [--model string|axisymmetric|both] [--out DIR]
                     [--quick] [--resolution N] [--no-png] [--doc PATH] [-q | -v]
    lisfem fit FILE [--data NAME=VALUE:SIGMA ...] [--profile INTERFACE=POINTS.csv[:SIGMA] ...]
               --free NAME[=START] ... [--set NAME=VALUE ...] [--resolution N] [--json OUT]
               [-q | -v]
    lisfem --version

``python -m lisfem`` is the same command (:mod:`lisfem.__main__`).

``run`` loads a Surface Evolver STRING-model datafile (:mod:`lisfem.evolver`), runs the top-level
commands of its READ section (as Surface Evolver does on load), then either the ``--commands``
(Surface Evolver's command language; ``g`` is Newton in lisfem, see :mod:`lisfem.evolver.engine`) or, by
default, lisfem's own solve coarse to fine: to ``--resolution`` edges per curve, or the file's
``PARAMETER resolution`` if it has one; otherwise (or with ``--accuracy A``) the resolution keeps
doubling until every reported number's estimated error is at most ``A`` relative (default
:data:`lisfem.evolver.solve_file.DEFAULT_ACCURACY`, 1e-6). It prints a summary with an error estimate
for every number; for LIS scenes (interfaces wg/ow/og, landmarks triple/contact_ow/contact_og)
also theta_app, h, r, the pressure ratio and the Eq. 13 prediction (degrees on the command
line). Several files run one after the other in one process, each reported
(:mod:`lisfem.cli.run`).

``--json -`` (``run``, ``lis``, ``fit``) writes the JSON to standard output and the printed
report to stderr. Every output names its units (:mod:`lisfem.model.units`: an angle in radians unless
its name has ``_deg``; a datafile's LIS angle PARAMETER, given in degrees, is ``<name>_deg``).

``run --sensitivity NAME[,NAME...]`` adds the derivatives of every reported number with respect
to those PARAMETERs (:mod:`lisfem.cli.sensitivity`); ``fit`` fits PARAMETERs to measurements
(:mod:`lisfem.cli.fit`).

One module per subcommand (:mod:`lisfem.cli.run`, ``check``, ``sweep``, ``lis``, ``reproduce``,
``fit``: each with ``add_parser(sub)`` and ``command(args, out)``; ``run``'s ``--sensitivity``
in :mod:`lisfem.cli.sensitivity`), argument helpers and the progress line in
:mod:`lisfem.cli.common`, outputs in :mod:`lisfem.cli.output`, the top-level
error handler in
:mod:`lisfem.cli.errors`. Solving a datafile is the library :mod:`lisfem.evolver.solve_file`
(``run_file``, ``prepare_scene`` are re-exported here).

``check`` reports reader errors as ``file:line:col: message`` without solving and without
importing JAX. Exit codes (of every subcommand): 0 success, 1 input error (a datafile, a value,
a file that cannot be read or written after the solve), 2 usage error (including an output path
that cannot be written, checked before any solve), 3 the solve did not converge or its
equilibrium is inadmissible, 4 internal error (a bug: the traceback goes to a file named in the
message), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM). With several files, the highest
of the files' codes.

JAX's persistent compilation cache is enabled (``~/.cache/lisfem/jax``, or ``$LISFEM_CACHE_DIR``)
because compiling, not solving, dominates a typical run. A progress line is shown only when
standard output is a terminal. The console script is :func:`console_main`: :func:`main`, then
the process exits without the interpreter's teardown (see its docstring).
"""

from __future__ import annotations

import argparse
import atexit
import os
import sys

from lisfem.runtime import startup as _imports
from lisfem.cli import check, fit, lis, reproduce, run, sweep
from lisfem.cli.common import configure_logging
from lisfem.cli.errors import run_handled
from lisfem.evolver.solve_file import file_start, prepare_scene, run_file

__all__ = ["main", "console_main", "build_parser", "run_file", "prepare_scene", "file_start"]

#: subcommand name -> its module (``add_parser``, ``command``)
SUBCOMMANDS = {"run": run, "check": check, "sweep": sweep, "lis": lis, "reproduce": reproduce,
               "fit": fit}


def lisfem_version() -> str:
    """The installed distribution's version (:mod:`importlib.metadata`), or ``lisfem.__version__``
    when lisfem runs from a source tree that is not installed."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("lisfem")
    except PackageNotFoundError:
        import lisfem
        return getattr(lisfem, "__version__", "unknown")


class _VersionAction(argparse.Action):
    """``--version``: prints ``lisfem VERSION`` and exits 0; the version is looked up only then
    (importlib.metadata is not on every command's start-up path)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="print lisfem's version and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"lisfem {lisfem_version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The ``lisfem`` argument parser with every subcommand."""
    p = argparse.ArgumentParser(
        prog="lisfem", description="Surface Evolver's core for curves and axisymmetric "
        "surfaces: run .fe datafiles, sweep parameters, solve LIS droplets.")
    p.add_argument("--version", action=_VersionAction)
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module in SUBCOMMANDS.values():
        module.add_parser(sub)
    return p


def main(argv=None, out=None) -> int:
    """Entry point; returns the exit code (see the module docstring; :func:`console_main`
    exits the process with it)."""
    out = out if out is not None else sys.stdout
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    if getattr(args, "json", None) == "-":     # the JSON on stdout, the printed report on stderr
        args.json_stream, out = out, sys.stderr
    verbose = getattr(args, "verbose", False)
    configure_logging(verbose, getattr(args, "quiet", False))
    module = SUBCOMMANDS[args.command]
    return run_handled(module.command, args, out, verbose)


def exit_now(code: int):
    """End the process with ``code`` as the interpreter would (non-daemon threads joined, the
    atexit handlers run: logging's flush, JAX's, dask's and multiprocessing's clean-ups,
    temporary files; the standard streams flushed) but without its teardown: freeing every
    module and object of JAX, SciPy and NumPy one by one grows with everything imported
    (docs/benchmarks.md, the teardown row) and changes nothing outside it (the OS reclaims the memory; every output file is closed by
    then)."""
    import threading
    for thread in threading.enumerate():
        if thread is not threading.current_thread() and not thread.daemon:
            thread.join()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):     # a closed pipe: nothing more can be said
            pass
    os._exit(code)


def console_main():
    """The ``lisfem`` console script, ``python -m lisfem`` and ``python -m lisfem.cli``:
    :func:`main` with the
    command line, then :func:`exit_now`. Before it, the process is marked as lisfem's own
    (:func:`lisfem.runtime.startup.start_command_line_process`: the NumPy submodules SciPy's import
    touches but no solve uses become lazy; JAX is imported with the collector paused)."""
    _imports.start_command_line_process()
    try:
        code = main()
    except SystemExit as exc:      # pragma: no cover - main returns its codes
        code = exc.code if isinstance(exc.code, int) else 1
    exit_now(code)
