"""What every ``lisfem`` subcommand shares: argument helpers, logging, the progress line."""

from __future__ import annotations

import argparse
import logging
import sys

from lisfem.runtime.progress import StatusLine

log = logging.getLogger("lisfem.cli")


# the solver's status line (a terminal only; the caller passes ``enabled``: not ``-q``, and the
# stream a terminal): the library's :class:`lisfem.runtime.progress.StatusLine`
Progress = StatusLine


class _SolverProgress(logging.Handler):
    """Feeds the solver's per-iteration debug records to a Progress display."""

    def __init__(self, progress):
        super().__init__(logging.DEBUG)
        self.progress = progress

    def emit(self, record):
        if record.name == "lisfem.solver" and record.args and len(record.args) >= 3:
            lv, it, E = record.args[:3]
            self.progress(f"level {lv} iteration {it}  E = {E:.12g}")


def attach_progress(progress):
    """Show the solver's iterations on ``progress`` (a handler to pass to detach_progress)."""
    if not progress.enabled:
        return None
    h = _SolverProgress(progress)
    lg = logging.getLogger("lisfem.solver")
    lg.addHandler(h)
    if lg.getEffectiveLevel() > logging.DEBUG:
        lg.setLevel(logging.DEBUG)
        lg.propagate = False
        h._restore = True
    return h


def detach_progress(h):
    if h is not None:
        lg = logging.getLogger("lisfem.solver")
        lg.removeHandler(h)
        if getattr(h, "_restore", False):
            lg.setLevel(logging.NOTSET)
            lg.propagate = True


def parse_sets(items, allow_range=False):
    """``--set NAME=VALUE`` items as ``{name: value}``; with ``allow_range`` also
    ``NAME=START:STOP:COUNT`` items, returned apart: ``(values, ranges)``."""
    values, ranges = {}, {}
    for item in items or ():
        if "=" not in item:
            raise SystemExit(f"lisfem: --set expects NAME=VALUE, got {item!r}")
        name, val = item.split("=", 1)
        name = name.strip().lower()
        if allow_range and ":" in val:
            parts = val.split(":")
            try:
                if len(parts) != 3:
                    raise ValueError
                start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
                if count < 1:
                    raise ValueError
            except ValueError:
                raise SystemExit(f"lisfem: --set {item!r}: expected NAME=START:STOP:COUNT "
                                 f"with a whole COUNT >= 1") from None
            ranges[name] = (start, stop, count)
            continue
        try:
            values[name] = float(val)
        except ValueError:
            raise SystemExit(f"lisfem: --set {item!r}: the value is not a number") from None
    return (values, ranges) if allow_range else values


def configure_logging(verbose: bool, quiet: bool):
    # -v: every Newton step too (the solver logs them at DEBUG)
    level = logging.DEBUG if verbose else (logging.ERROR if quiet else logging.WARNING)
    root = logging.getLogger("lisfem")
    if not any(getattr(h, "_lisfem_cli", False) for h in root.handlers):
        h = logging.StreamHandler(sys.stderr)
        h.setFormatter(logging.Formatter("lisfem: %(levelname)s: %(message)s"))
        h._lisfem_cli = True
        root.addHandler(h)
    root.setLevel(level)


def isatty(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def log_solution(engine, seconds):
    """-v: the levels, Newton iterations and time of the last solve."""
    sol = engine.solution
    if sol is None:
        return
    for k, lv in enumerate(getattr(sol, "levels", ()) or ()):
        log.info("level %d: edges %s, %s Newton iterations, residual %s", k,
                 lv.get("edges"), lv.get("nit"),
                 f"{lv['residual']:.2e}" if isinstance(lv.get("residual"), float) else "n/a")
    log.info("solve: %s in %.2f s (%d Newton iterations)", sol.message, seconds, engine.nit)


def resolution_arg(text):
    """``--resolution``: a whole number >= 2 within the memory bound (usage error otherwise)."""
    from lisfem.model import validation
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of edges, got {text!r}")
    try:
        return validation.resolution(value, name="--resolution")
    except (TypeError, ValueError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def accuracy_arg(text):
    """``--accuracy``: a relative tolerance, a number in (0, 1) (usage error otherwise)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a relative tolerance such as 1e-8, got "
                                         f"{text!r}") from None
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"--accuracy must lie between 0 and 1 (relative), got "
                                         f"{text}")
    return value


def add_limits(sp):
    """``--max-edges``, ``--max-seconds``: the caps of an accuracy target."""
    from lisfem.accuracy.options import DEFAULT_MAX_EDGES
    sp.add_argument("--max-edges", type=resolution_arg, metavar="N", default=None,
                    help="with an accuracy target: never refine beyond N edges per curve "
                    "(a SOAPFILM file: N mesh edges) "
                    f"(default {DEFAULT_MAX_EDGES})")
    sp.add_argument("--max-seconds", type=float, metavar="S", default=None,
                    help="with an accuracy target: start no finer level after S seconds")


def accuracy_options(args):
    """The :class:`lisfem.AccuracyOptions` of ``--accuracy``, ``--max-edges`` and
    ``--max-seconds`` (a flag not given keeps the record's default: no target, the default
    cap, no time limit): the one place the command line builds the record."""
    from lisfem.accuracy.options import AccuracyOptions
    given = {k: getattr(args, k, None) for k in ("accuracy", "max_edges", "max_seconds")}
    return AccuracyOptions(**{k: v for k, v in given.items() if v is not None})


def add_verbosity(sp):
    """``-q`` / ``-v`` on the subcommand parser ``sp``."""
    g = sp.add_mutually_exclusive_group()
    g.add_argument("-q", "--quiet", action="store_true", help="print no summary")
    g.add_argument("-v", "--verbose", action="store_true", help="log what lisfem does")


def add_outputs(sp):
    """``--json``, ``--vtk``, ``--plot`` on the subcommand parser ``sp``."""
    sp.add_argument("--json", metavar="OUT", help="write every number as JSON")
    sp.add_argument("--vtk", metavar="OUT.vtu", help="write the mesh (meshio format by "
                    "suffix; axisymmetric: also the revolved surface)")
    sp.add_argument("--plot", metavar="OUT.png", help="plot the scene: the whole drop, its "
                    "interfaces named (matplotlib; .pdf/.svg: vector)")


def add_element(sp, default_text="with --accuracy: the cheapest element for the target "
                "(measured on short pilots); otherwise straight edges"):
    """``--element linear|arc``: the curves' element (:mod:`lisfem.model.elements`)."""
    from lisfem.model.elements import element_names
    sp.add_argument("--element", choices=element_names(), default=None,
                    help="the element of every curve: linear (straight edges) or arc "
                    f"(circular arcs; in 3D arc generating curves). Default: {default_text}")
