"""Status codes and messages of a solve, and the solver's warning and error types."""

from __future__ import annotations

CONVERGED, MAX_ITER, LINE_SEARCH, SINGULAR, NON_FINITE, INADMISSIBLE = 0, 1, 2, 3, 4, 5
#: not a solver outcome: a command script changed the mesh or a target after its last
#: converged solve, so that solve no longer describes the state (lisfem.evolver.engine)
STATE_CHANGED = 6

MESSAGES = {
    CONVERGED: "converged",
    MAX_ITER: "maximum number of Newton iterations reached",
    LINE_SEARCH: "line search failed: no step decreases the merit function",
    SINGULAR: "KKT system singular even with a large Levenberg shift",
    NON_FINITE: "non-finite energy, volume or derivative",
    INADMISSIBLE: "stationary but not admissible",
    STATE_CHANGED: "the state changed after the last solve",
}


def status_message(status: int, problems=()) -> str:
    """The status text, with what makes a stationary state inadmissible (``problems``)."""
    text = MESSAGES[status]
    if problems:
        text += ": " + "; ".join(problems)
    return text


class SaddleWarning(UserWarning):
    """The reduced Hessian at the end of a solve is not positive definite.

    Parameters
    ----------
    message : str
        Names the smallest eigenvalue (a :class:`UserWarning`).
    """


class SolveError(RuntimeError):
    """Raised by ``minimize(..., throw=True)`` when the solve does not converge.

    Parameters
    ----------
    message : str
        The solver's message, the level, the residual and the volume error.
    """
