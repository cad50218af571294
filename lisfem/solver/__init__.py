"""Newton's method on the KKT system of a scene, and the default coarse-to-fine minimiser.

The solver in its parts, one module each:

==================  =========================================================================
``driver``          :func:`newton` (the mesh as given) and :func:`minimize` (coarse to fine,
                    retries, parameter continuation from a ``start`` scene)
``iteration``       the Newton loop on one mesh over the parts below (typed state
                    :class:`~lisfem.solver.iteration.IterState`)
``kkt_step``        the descent: least-squares multipliers, least-norm corrections, the KKT
                    step with its Levenberg shift and curvature test
``line_search``     backtracking on the l1 merit (:class:`~lisfem.solver.line_search.Merit`),
                    iterates kept admissible
``termination``     scaled residuals with their round-off floors
                    (:class:`~lisfem.solver.termination.Residuals`)
``equal_edges``     the equal-edge rows that remove tangential sliding
``walls``           the active set of one-sided constraints
``stability``       the saddle check (:func:`check_stability`)
``options``         :class:`SolverOptions`, the options every entry point passes down
``solution``        :class:`Solution` and its one constructor
``status``          status codes and messages
==================  =========================================================================

Unknowns are the free vertex coordinates; the multiplier of a volume constraint is the body's
pressure ``P_b = dE*/dV_b`` (Surface Evolver's convention). Tangential sliding: moving vertices
along their curve is a null (straight curves) or near-null (curved: the softest reduced-Hessian
eigenvalue falls as N^-3) direction, and far from equilibrium it lets vertices cluster. lisfem
handles it on purpose with equal-edge constraints (:class:`~lisfem.solver.equal_edges.EqualEdges`):
each chain keeps its edges equal in length, one KKT row per plain vertex. In the 2D string model
the unconstrained discrete minimiser of a chain of one tension already has equal edges
(regular-polygon arcs), so the answer is unchanged and only the conditioning and the iteration
count improve (2-3 Newton steps per level); in the axisymmetric model (and with gravity) the
equal-spacing discretisation is selected, second-order accurate like any other.
``spacing=False`` frees every coordinate (Surface Evolver's ``hessian_normal off``; the engine's
``g`` and ``hessian`` use it). The KKT matrix is equilibrated (Ruiz scaling, which also handles
the 100x shorter edges of tiny ridges) and factored with pivoting.
"""

from lisfem.solver.driver import minimize, newton
from lisfem.solver.options import SolverOptions
from lisfem.solver.solution import NewtonResult, Solution
from lisfem.solver.stability import check_stability
from lisfem.solver.status import (CONVERGED, INADMISSIBLE, LINE_SEARCH, MAX_ITER, MESSAGES,
                                  NON_FINITE, SINGULAR, SaddleWarning, SolveError)

__all__ = ["minimize", "newton", "SolverOptions", "Solution", "NewtonResult", "check_stability", "SaddleWarning",
           "SolveError", "CONVERGED", "MAX_ITER", "LINE_SEARCH", "SINGULAR", "NON_FINITE",
           "INADMISSIBLE", "MESSAGES"]
