"""Is an equilibrium a minimum? The smallest eigenvalue of the reduced Hessian.

The solver reports a non-positive-definite reduced Hessian as a warning (a saddle, not a
minimum), as Surface Evolver does; :func:`check_stability` is the same check as a public
post-processing step on any :class:`~lisfem.solver.Solution`.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp

from lisfem.solver.bordered import BorderedKKT, SingularKKT
from lisfem.solver.status import SaddleWarning

DENSE_LIMIT = 400    # unknowns: exact dense check up to this size, Lanczos above


def reduced_min_eigenvalue(lin, dense_limit: int = DENSE_LIMIT):
    """Smallest eigenvalue of the Hessian of the Lagrangian on the constraints' tangent space
    (the constraints include the equal-edge rows, which remove the near-null sliding modes).

    Up to ``dense_limit`` unknowns: exact (null-space basis by QR, then ``eigvalsh``). Above:
    the three eigenvalues nearest zero by shift-invert Lanczos (``scipy.sparse.linalg.eigsh``)
    on the reduced inverse, each application one solve with the bordered KKT factorisation
    (``x`` of ``K [x; y] = [v; 0]`` is ``Z (Z^T H Z)^-1 Z^T v``): linear in the mesh, where the
    dense check is cubic. It finds the soft modes a
    physical instability has; an unstable eigenvalue larger in magnitude than three stable ones
    would be missed. ``None`` if the check cannot be made (dependent constraints, no
    convergence). The coarse-to-fine minimiser checks the level it reports (its finest), never
    a coarser one: a coarse level can be a saddle where the refined answer is a minimum, and
    the other way round.
    """
    H = lin.hess
    n = H.shape[0]
    if n == 0:
        return None
    if n > dense_limit:
        return _reduced_min_eig_lanczos(lin)
    # small dense algebra: with other processes on the cores, multithreaded BLAS spins (many
    # times slower beside a running benchmark, docs/benchmarks.md); one thread is as fast here.
    # (threadpoolctl imported here: a default run's finest level takes the Lanczos branch)
    with _controller().limit(limits=1):
        return _reduced_min_eig_dense(H, lin)


_CONTROLLER = []


def _controller():
    """One ``threadpoolctl.ThreadpoolController`` per process: it finds the loaded BLAS/OpenMP
    libraries once (``threadpool_limits(1)`` scans them again at every call, ~1-4 ms)."""
    if not _CONTROLLER:
        from threadpoolctl import ThreadpoolController
        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0]


def _reduced_min_eig_lanczos(lin, k: int = 3):
    n = lin.hess.shape[0]
    m = lin.cons_jac.shape[0] + lin.volume_jac.shape[0]
    if n - m < k + 2:
        return None
    try:
        K = BorderedKKT(lin.hess, lin.cons_jac, lin.volume_jac)
    except SingularKKT:
        return None
    return nearest_zero_by_lanczos(K, n, m, k)


def nearest_zero_by_lanczos(K, n: int, extra: int, k: int = 3):
    """The smallest of the ``k`` eigenvalues nearest zero of the reduced Hessian whose
    bordered system ``K`` (a :class:`~lisfem.solver.bordered.BorderedKKT`: ``n`` unknowns
    first, then ``extra`` further unknowns and rows) is factored: shift-invert Lanczos
    (scipy's ``eigsh``), each application ``x`` of ``K [x; 0] = [v; 0]``; None where ARPACK
    does not converge or every eigenvalue is infinite."""
    import scipy.sparse.linalg as spla

    zeros = np.zeros(extra)
    op = spla.LinearOperator((n, n), dtype=float,
                             matvec=lambda v: K.solve(np.r_[np.ravel(v), zeros])[:n])
    try:
        nu = spla.eigsh(op, k=k, which="LM", tol=1e-8, v0=np.ones(n),
                        return_eigenvectors=False)
    except (spla.ArpackNoConvergence, spla.ArpackError):
        return None
    nu = nu[np.abs(nu) > 0]
    return float(np.min(1.0 / nu)) if len(nu) else None


def _reduced_min_eig_dense(H, lin):
    n = H.shape[0]
    A = sp.vstack([sp.csr_matrix(lin.volume_jac), lin.cons_jac]).toarray()
    if A.shape[0]:
        # null-space basis from a complete QR of A^T (cheaper than an SVD; A has full row rank
        # unless constraints repeat, which the rank test catches)
        Q, R = np.linalg.qr(A.T, mode="complete")
        dr = np.abs(np.diag(R)) if R.size else np.zeros(0)
        rank = int(np.sum(dr > 1e-12 * (dr.max() if dr.size else 1.0)))
        Z = Q[:, rank:]
    else:
        Z = np.eye(n)
    if Z.shape[1] == 0:
        return None
    return float(np.linalg.eigvalsh(Z.T @ (H @ Z)).min())


def saddle_message(min_eig, lin, stacklevel: int = 3):
    """The saddle warning's text if ``min_eig`` is clearly negative (relative to the largest
    Hessian entry), else None; the warning is also raised as :class:`SaddleWarning`."""
    hscale = float(abs(lin.hess.tocsr()).max()) if lin.hess.nnz else 1.0
    if min_eig is None or min_eig >= -1e-9 * hscale:
        return None
    text = (f"the reduced Hessian is not positive definite (smallest eigenvalue "
            f"{min_eig:.3e}): the equilibrium is a saddle, not a minimum")
    warnings.warn(text, SaddleWarning, stacklevel=stacklevel + 1)
    return text


def check_stability(sol, *, spacing: bool = True):
    """The saddle check of a converged Solution, computed afresh at its final state.

    Multipliers by least squares (exact at a KKT point); the walls that hold a vertex at the end
    stay active. A saddle also warns (:class:`SaddleWarning`).

    Parameters
    ----------
    sol : Solution
        A converged solution.
    spacing : bool, default True
        As in :func:`lisfem.newton` (the equal-edge rows remove the near-null sliding modes).

    Returns
    -------
    min_eig : float or None
        The smallest reduced-Hessian eigenvalue (None when it cannot be computed).
    message : str or None
        The saddle message, or None at a minimum.
    """
    from lisfem.assembly.problem import Problem
    from lisfem.solver.equal_edges import EqualEdges
    from lisfem.solver.kkt_step import initial_multipliers, projector
    from lisfem.solver.walls import WallActiveSet

    prob = Problem(sol.scene)
    C = sol.scene.state
    walls = WallActiveSet(prob, 1.0, C)
    held = {c["vertex"] for c in sol.contacts}
    walls.active[:] = np.isin(prob.wall_vertex, list(held)) & walls.movable
    eq = EqualEdges(prob, enabled=spacing)
    lin0 = walls.augment(eq.augment(prob.linearize(C, np.zeros(len(prob.targets)),
                                                   np.zeros(prob.m)), C, np.zeros(eq.k)), C)
    nu_b, nu_c = initial_multipliers(lin0, projector(lin0))
    m_fix = prob.m + eq.k
    walls.mu[walls.active] = nu_c[m_fix:]
    lin = walls.augment(eq.augment(prob.linearize(C, nu_b, nu_c[:prob.m]), C, nu_c[prob.m:m_fix]),
                        C)
    min_eig = reduced_min_eigenvalue(lin)
    return min_eig, saddle_message(min_eig, lin)
