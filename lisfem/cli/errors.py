"""The top-level error handler of ``lisfem``: exit codes, SIGTERM, internal errors reported as
bugs with the traceback in a file."""

from __future__ import annotations

import os
import sys

from lisfem.cli.output import OutputError


class Terminated(BaseException):
    """SIGTERM, turned into an exception so it is handled like Ctrl-C."""


def _on_sigterm(signum, frame):
    raise Terminated()


def install_sigterm():
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        return None
    try:
        return signal.signal(signal.SIGTERM, _on_sigterm)
    except (ValueError, OSError):   # pragma: no cover - not the main interpreter
        return None


def restore_sigterm(previous):
    if previous is not None:
        import signal
        signal.signal(signal.SIGTERM, previous)


def report_bug(exc, verbose) -> str:
    """Write the traceback of an internal error to a file; returns the message for the user."""
    import tempfile
    import traceback
    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    where = None
    try:
        fd, where = tempfile.mkstemp(prefix="lisfem-error-", suffix=".txt")
        with os.fdopen(fd, "w") as fh:
            fh.write(f"lisfem {' '.join(sys.argv)}\n\n{text}")
    except OSError:
        where = None
    if verbose:
        print(text, file=sys.stderr, end="")
    first = str(exc).splitlines()[0] if str(exc) else ""
    msg = (f"lisfem: internal error (a bug in lisfem, please report it): "
           f"{type(exc).__name__}{': ' + first if first else ''}")
    if where:
        msg += f"\nlisfem: the details (traceback) are in {where}"
    elif not verbose:
        msg += "\nlisfem: run again with -v to see the traceback"
    return msg


def is_input_error(exc) -> bool:
    """lisfem's own errors about the input (reported as ``lisfem: file:line: message``)."""
    from lisfem.evolver.errors import FeError
    from lisfem.model.validation import InputError, InputTypeError
    kinds = [FeError, InputError, InputTypeError, OSError]
    jx = sys.modules.get("lisfem.runtime.kernels")
    if jx is not None:
        kinds.append(jx.Float64Error)
    return isinstance(exc, tuple(kinds))


def is_solve_error(exc) -> bool:
    """A solve that did not converge, raised rather than returned (:class:`lisfem.SolveError`,
    e.g. no element's pilot converged): exit code 3, like a returned failure."""
    st = sys.modules.get("lisfem.solver.status")
    return st is not None and isinstance(exc, st.SolveError)


def solve_error_message(exc) -> str:
    return f"the solve did not converge: {exc}"


def report_error(exc, verbose) -> int:
    """Print the message of ``exc`` on standard error; returns the exit code: 1 input error
    (or out of memory), 3 a solve that did not converge, 4 internal error."""
    if is_solve_error(exc):
        print(f"lisfem: {solve_error_message(exc)}", file=sys.stderr)
        return 3
    if is_input_error(exc):
        print(f"lisfem: {exc}", file=sys.stderr)
        return 1
    if isinstance(exc, MemoryError):
        print("lisfem: out of memory (try a smaller --resolution)", file=sys.stderr)
        return 1
    print(report_bug(exc, verbose), file=sys.stderr)
    return 4


def run_handled(command, args, out, verbose: bool) -> int:
    """``command(args, out)`` with every error turned into an exit code (see
    :func:`lisfem.cli.main`) and a message on standard error."""
    previous = install_sigterm()
    try:
        return command(args, out)
    except SystemExit as exc:
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
            return 2
        return int(exc.code or 0)
    except KeyboardInterrupt:
        print("lisfem: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("lisfem: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except OutputError as exc:
        print(f"lisfem: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        return report_error(exc, verbose)
    finally:
        restore_sigterm(previous)
