"""Newton/KKT for triangulated surfaces: the exact Hessian with a vanishing tangential shift.

One mesh, every coordinate of every free vertex an unknown. A vertex that slides within the
surface changes the area only at second order in the mesh distortion, so the Hessian is nearly
singular in the tangential directions (the softest reduced eigenvalue falls as h^4); far from
equilibrium plain Newton lets vertices slide into folded facets (docs/surface-model.md, "The
tangential modes (measured)"). Each step here solves the bordered KKT system

    [ H + mu_k T + lev I   C^T   J^T ] [ d   ]   [ -g        ]
    [ C                    0     0   ] [ w_c ] = [ -c        ]
    [ J                    0     0   ] [ w_b ]   [ -(V - V0) ]

``H`` the exact Hessian of the Lagrangian ``L = E - nu (V - V0) - mu c`` (:mod:`lisfem.assembly.
surface_problem`), ``C`` the level-set rows' Jacobian (values ``c``), ``T`` the per-vertex
tangential projector ``I - n n^T`` (unit area-weighted vertex normals),
``mu_k = mu0 * tension * min(1, r_k)^2`` with ``r_k`` the relative KKT residual (``mu0 = 1`` in
units of the facet tension, as measured; the power :data:`SHIFT_POWER` = 2: with ``min(1, r_k)``
the shift kept the tangential modes' rate linear, 13-24 steps per level of a drop), ``J`` the
body volumes' Jacobian; the new multipliers are ``nu = -w_b``, ``mu = -w_c``. The rigid motions nothing else stops (six for a bubble) are
removed by leaving as many unknowns out of the step
(:meth:`~lisfem.assembly.surface_problem.SurfaceProblem.gauge_pins`),
which changes no stationary point (but the path can depend on the choice: docs/surface-model.md,
"What is implemented"); a solve whose pinned steps fail is made again with every step
orthogonal to the rigid motions (:func:`_orthogonal_gauge`, :data:`ORTHOGONAL_RESCUE`: no
choice left, so the same for the drop turned, moved or renumbered; docs/surface-model.md,
"The Newton step's gauge"). Only the
matrix is shifted, never the gradient, so the fixed points are exactly the stationary points of
the full discrete energy, and the shift vanishes with the residual (the last steps are Newton's).

Globalisation (the contact-line recipe, docs/surface-model.md "Table 6"): the shift is chosen
by the INERTIA of the shifted bordered matrix (:mod:`lisfem.solver.inertia`): while the shifted
Hessian has a negative eigenvalue on the rows' tangent space, an extra tangential shift
``tau T`` is raised (from ``1e-4`` of the mean Hessian diagonal, times 4, up to
:data:`TANGENTIAL_MAX` times it; at a level's first step this schedule is searched by
bisection, :func:`first_convex_shift`, the same shift with fewer factorisations), then a
Levenberg shift ``lev I`` (from ``1e-3`` of it, times 4), so each step minimises a convex model also at a saddle, and the soft tangential modes are
damped first. (Choosing the shift by the curvature of the unshifted Hessian along the step,
as the first prototype did, cannot leave a saddle: as ``lev`` grows the step tends to
``-g/lev``, whose curvature is negative there; measured, the shift ratcheted to 1e9 and the
solve stalled.) Where the inertia cannot be counted (:func:`~lisfem.solver.inertia.
reduced_negative_count`, or its one-factorisation form, returns None) the step's part ``d_t``
in the rows' tangent space must have positive curvature ``d_t.H d_t``. Always the step must descend on the Lagrangian; no
vertex moves more than ``h/2`` per step (``h`` the mean edge length); backtracking on the
energy at the target volumes (each trial point projected back onto the volumes by least-norm
corrections); a step that had to be shortened keeps a shift for the next iteration; both shifts
are divided by 4 at the next iteration, except that after a full step the model without the
extra tangential shift is tried first (:data:`TRY_UNSHIFTED`; measured: a refined level started
with ``tau`` near 2 and its division by 4 took ten steps to vanish). The inertia is
counted at every step (measured: counting it only where the step's curvature refused the step,
in Newton's phase, lost cat.fe's rowless catenoid, which then stalled at a residual of 3e-2).
The count's factorisation also solves the step (:data:`ONE_FACTORISATION`,
:mod:`lisfem.solver.reduced_kkt`; :class:`~lisfem.solver.bordered.BorderedKKT` where that
solution's residual on the whole system is not small enough, or the count has rows the step
has not: pressed faces), so each shift tried costs one sparse factorisation, not two; a trial
point's projection onto the volumes gives its energy (:func:`project_with_energy`).

Termination on the FULL KKT residual over all free coordinates,
``r = |g - J^T nu_ls| / |g|`` with least-squares pressures ``nu_ls``, below ``tol``, and every
volume within ``vol_rtol`` of its target (a surface with no rows at all, no volume and no
level set, has ``r = |g| / F`` with ``F`` the tension forces facet by facet,
:func:`tension_force_norm`: ``|g|`` vanishes at its minimum); the pinned unknowns are part of ``r`` (their residual
vanishes with the others' by the invariance, and ``r`` checks that it does).
A stationary state with folded facets (neighbours with opposite normals) is reported as
inadmissible, never as converged. Whether it is a minimum is checked by the driver
(:func:`negative_eigenvalue_count`, then :func:`true_minimum_check`).
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
import scipy.sparse as sp

from lisfem.assembly.gram import gram_solve
from lisfem.assembly.problem import Linearization
from lisfem.assembly.surface_problem import SurfaceProblem
from lisfem.runtime import roundoff
from lisfem.solver.bordered import BorderedKKT, SingularKKT
from lisfem.solver.inertia import ShiftedInertia, reduced_negative_count
from lisfem.solver.low_rank import (augmented_step_matrix, diagonal, hessian_operator,
                                    low_rank_min_eigenvalue, low_rank_negative_count,
                                    pad_columns, restrict, step_inertia)
from lisfem.solver.options import SolverOptions
from lisfem.solver.pressed import (centre_null_stars, flat_star_rows, pressed_rows,
                                   pressed_vertices)
from lisfem.solver.reduced_kkt import FALLBACKS, ReducedKKT
from lisfem.solver.solution import NewtonResult
from lisfem.solver.stability import reduced_min_eigenvalue
from lisfem.solver.status import CONVERGED, INADMISSIBLE, LINE_SEARCH, MAX_ITER, NON_FINITE

log = logging.getLogger("lisfem.solver")

#: shift retries per iteration (tangential, then Levenberg) and halvings per line search
LEVENBERG_TRIES = 60
HALVINGS = 12
#: the extra tangential shift's ceiling, in units of the mean Hessian diagonal
TANGENTIAL_MAX = 1e2
#: the vanishing tangential shift's power of the residual: ``mu_k = mu0 tension min(1, r_k)^p``
#: (on surfaces with rows; 1 on a rowless surface)
SHIFT_POWER = 2.0
#: a solve whose pinned steps fail (both step solvers) is made again from the same start with
#: every step in the orthogonal gauge (:func:`_orthogonal_gauge`), where free rigid motions
#: are pinned: its outcome does not depend on the pins, so not on where the drop sits, how it
#: is turned or how its vertices are numbered (docs/surface-model.md, "The Newton step's
#: gauge"); it is a rescue, not the default, because the pinned steps converge where it
#: does not (measured: the 45 degree cap's 1,536-facet level)
ORTHOGONAL_RESCUE = True
#: hold the in-plane directions of flat stars of free vertices in the Newton step
#: (:func:`lisfem.solver.pressed.flat_star_rows`), leave those null in the Lagrangian out of
#: the true-minimum tests, and centre their vertices at a converged state
#: (:func:`lisfem.solver.pressed.centre_null_stars`)
HOLD_FLAT_STARS = True
#: after a full step, try the model without the extra tangential shift first (the inertia says;
#: on surfaces with rows only)
TRY_UNSHIFTED = True


def _length_scale(coords) -> float:
    """The diagonal of the bounding box (length units): the scale of level-set errors."""
    c = np.asarray(coords)
    return float(np.linalg.norm(c.max(axis=0) - c.min(axis=0))) or 1.0


def constraint_errors(prob: SurfaceProblem, coords, vols, cons) -> float:
    """The largest error of the rows: each volume relative to its target (absolute for a
    target of 0), each level-set value relative to the surface's size."""
    err = 0.0
    if len(prob.targets):
        scale = np.where(prob.targets != 0, np.abs(prob.targets), 1.0)
        err = float(np.max(np.abs(np.asarray(vols) - prob.targets) / scale))
    if len(cons):
        err = max(err, float(np.max(np.abs(cons))) / _length_scale(coords))
    return err


def _rows(prob: SurfaceProblem, coords, with_energy: bool = False):
    """``(F, A, vols)``: the rows' residuals ``[V - V0; g]``, their Jacobian ``[J; C]`` (sparse
    CSR: the volume rows are dense, a level-set row touches one vertex) and the volumes; with
    ``with_energy`` also the energy there."""
    energy, vols, J = prob.values(coords, derivatives=True)
    F, A = [vols - prob.targets], [sp.csr_matrix(np.atleast_2d(J).reshape(-1, prob.n))]
    if prob.m:
        cons, C, _ = prob.constraint_values(coords, derivatives=True)
        F.append(cons)
        A.append(sp.csr_matrix(C))
    if with_energy:
        return np.concatenate(F), sp.vstack(A, format="csr"), vols, energy
    return np.concatenate(F), sp.vstack(A, format="csr"), vols


def _gram(A) -> np.ndarray:
    """``A A^T`` (dense, rows x rows) of the sparse rows ``A``: a sparse product, so that its
    cost follows the rows' non-zeros (a dense product of the level-set rows costs rows^2 n and
    depends on the BLAS threads' contention)."""
    return np.asarray((A @ A.T).todense())


#: the largest vertex coordinate a solve starts from: squares and products of coordinates
#: (areas, Gram matrices of the rows, rigid-motion fits) stay far from overflow below it
MAX_COORDINATE = 1e100


def project_volumes(prob: SurfaceProblem, coords, max_iter: int = 30) -> np.ndarray:
    """``coords`` moved onto the target volumes and the level sets by least-norm corrections
    ``dX = -A^T (A A^T)^-1 F`` (Newton on the rows ``F = [V - V0; g]``, ``A`` their Jacobian;
    fixed vertices do not move), until every row's error (:func:`constraint_errors`) is below
    1e-15 or stops falling (at most ``max_iter``)."""
    if not len(prob.targets) and not prob.m:
        return np.asarray(coords, dtype=np.float64)
    return project_with_energy(prob, coords, max_iter)[0]


def project_with_energy(prob: SurfaceProblem, coords, max_iter: int = 30):
    """``(coords, energy)``: :func:`project_volumes` and the energy at the projected state
    (:meth:`SurfaceProblem.values`: the rows' last evaluation there gives it, so a line
    search's trial costs no extra energy evaluation; computed anew only where the corrections
    ran out of iterations)."""
    if not len(prob.targets) and not prob.m:
        c = np.asarray(coords, dtype=np.float64)
        return c, prob.values(c)[0]
    X = prob.pack(coords)
    last = np.inf
    for _ in range(max_iter):
        c = prob.unpack(X, coords)
        F, A, vols, energy = _rows(prob, c, with_energy=True)
        err = constraint_errors(prob, c, vols, F[len(prob.targets):])
        if err < 1e-15 or err >= last:
            return c, energy
        last = err
        X = X - A.T @ gram_solve(A, F)
    c = prob.unpack(X, coords)
    return c, prob.values(c)[0]


def volume_error(prob: SurfaceProblem, vols) -> float:
    """The largest volume error relative to its target (absolute for a target of 0)."""
    return constraint_errors(prob, None, vols, ())


def tension_force_norm(prob: SurfaceProblem, coords) -> float:
    """The root-sum-square of the tension forces facet by facet on the free coordinates (force
    units, energy/length): each facet ``f`` pulls its corner ``k`` with
    ``tension_f * dA_f/dx_k``, of length ``|tension_f| * |e_k| / 2`` (``e_k`` the side
    opposite the corner), and this is ``sqrt(sum_f sum_(k free) (tension_f |e_k| / 2)^2)``.

    It is the scale of the residual of a surface with no rows (no volume, no level set:
    cat.fe's zero-pressure catenoid), where ``|g|`` itself vanishes at the minimum, so
    ``|g| / |g|`` is 1 there. The facets' forces on a vertex cancel only in their sum, never
    one by one, so this scale does not vanish at a minimum; it is of the size of ``|g|`` far
    from equilibrium (and of the pressure forces ``|J^T nu|`` of a scene with a body), so the
    test ``|g| / tension_force_norm < tol`` asks the same relative balance of forces."""
    s = prob.surface
    c = np.asarray(coords, dtype=np.float64)
    fv = s.facet_vertices
    p = c[fv]                                            # (F, 3, 3)
    opp = np.stack([p[:, (k + 2) % 3] - p[:, (k + 1) % 3] for k in range(3)], axis=1)
    force2 = (0.5 * np.asarray(s.facet_tension)[:, None]) ** 2 * np.sum(opp ** 2, axis=2)
    free = np.asarray(prob.free, dtype=bool)[fv]
    return float(np.sqrt(np.sum(force2[free])))


def kkt_residual(lin: Linearization, scale: float | None = None):
    """``(r, nu_b, nu_c)``: the relative KKT residual ``|g - J^T nu_b - C^T nu_c| / |g|`` over
    every free coordinate, at the least-squares multipliers (pressures ``nu_b``, level-set
    multipliers ``nu_c``: their best fit at this state). With no rows at all (no multipliers)
    the residual is ``g`` itself and ``|g| / |g|`` is 1; the denominator is then ``scale``
    (:func:`tension_force_norm`, which does not vanish at the minimum) when it is given. Scenes
    with rows keep ``|g|``: their test is unchanged."""
    g, J = lin.grad, lin.volume_jac
    nb, m = J.shape[0], lin.cons_jac.shape[0]
    A = sp.vstack([sp.csr_matrix(J), sp.csr_matrix(lin.cons_jac)], format="csr") if m \
        else sp.csr_matrix(J)
    nu = gram_solve(A, A @ g) if A.shape[0] else np.zeros(0)
    gn = float(np.linalg.norm(g))
    res = g - A.T @ nu if A.shape[0] else g
    if not A.shape[0] and scale is not None:
        gn = float(scale)
    return (float(np.linalg.norm(res)) / gn if gn > 0 else 0.0), nu[:nb], nu[nb:]


#: one factorisation per step (:mod:`lisfem.solver.reduced_kkt`): the inertia's factors solve
#: the step where its residual is small enough (False: BorderedKKT at every step, as before)
ONE_FACTORISATION = True


def _step_inertia(Hk, M, Jk, Ck, Cn, fast=True):
    """The inertia counter of a step: :class:`~lisfem.solver.reduced_kkt.ReducedKKT` (it also
    solves the step) where ``fast`` (:func:`run`, :data:`ONE_FACTORISATION`) and the inertia's
    rows are the KKT system's, else :class:`~lisfem.solver.inertia.ShiftedInertia` on ``Cn`` (the level-set rows plus the
    pressed faces' rows, which the step does not have)."""
    if fast and Cn.shape[0] == Ck.shape[0]:
        return ReducedKKT(Hk, M, Jk, Ck)
    return ShiftedInertia(Hk, M, Jk, Cn)


def _step_solve(inertia, neg, K, Ck, Jk, rhs):
    """``(kkt, z)``: the step's KKT solution from the inertia's factors where they give it
    (:meth:`~lisfem.solver.reduced_kkt.ReducedKKT.try_solve`: a counted inertia and a small
    residual on the whole system), else from :class:`~lisfem.solver.bordered.BorderedKKT`
    (raises :class:`~lisfem.solver.bordered.SingularKKT`)."""
    if neg is not None and isinstance(inertia, ReducedKKT):
        z = inertia.try_solve(rhs, K)
        if z is not None:
            return inertia, z
    kkt = BorderedKKT(K, Ck, Jk)
    return kkt, kkt.solve(rhs)


def _linearizer(prob):
    """``(linearize, low)``: :meth:`SurfaceProblem.linearize_low_rank` and True where the
    surface asks for its centroid rows' dense blocks to be kept apart
    (``metadata["low_rank_centroids"]``, :mod:`lisfem.solver.low_rank`), else
    ``prob.linearize`` and False (also for a problem whose unknowns are not the coordinates,
    :class:`~lisfem.assembly.surface_boundary.BoundarySurfaceProblem`: its inner problem's
    blocks are in coordinates)."""
    if isinstance(prob, SurfaceProblem) and prob.surface.metadata.get("low_rank_centroids"):
        return prob.linearize_low_rank, True
    return prob.linearize, False


def _low_rank_step_solve(inertia, neg, K, Ck, Jk, rhs, lrk, Hk):
    """:func:`_step_solve` on the augmented system (:mod:`lisfem.solver.low_rank`: ``K``
    the shifted sparse matrix, ``lrk`` its term, ``Hk`` the unshifted one for the extra
    pivots' scale); ``z`` is returned without the extra unknowns."""
    n, r = K.shape[0], len(lrk[1])
    Ka = augmented_step_matrix(K, lrk, Hk)
    ra = np.r_[rhs[:n], np.zeros(r), rhs[n:]]
    kkt, z = _step_solve(inertia, neg, Ka, pad_columns(sp.csr_matrix(Ck), r),
                         pad_columns(Jk, r), ra)
    return kkt, np.r_[z[:n], z[n + r:]]


def _tangential_schedule(tx: float, tx_resume: float, scale: float) -> list:
    """The extra tangential shifts the step's search tries after ``tx``, in order: the
    resumed shift ``tx_resume`` after 0 (when it is positive), then times 4 from ``1e-4`` of
    ``scale`` (the mean Hessian diagonal), up to the first at or above :data:`TANGENTIAL_MAX`
    times ``scale`` (where the Levenberg shift takes over). The same values, computed the same
    way, as the one-by-one search of :func:`run` before session 15."""
    out = []
    while tx < TANGENTIAL_MAX * scale:
        tx = tx_resume if (tx == 0.0 and tx_resume > 0.0) else max(4.0 * tx, 1e-4 * scale)
        out.append(tx)
    return out


def first_convex_shift(inertia, mu: float, lev: float, schedule) -> float:
    """The first shift ``tx`` of ``schedule`` at which ``inertia.count(mu + tx, lev)`` is 0
    (the shifted Hessian positive definite on the rows' tangent space), else the schedule's
    last; found by testing the first and bisecting the rest.

    The count cannot grow with ``tx``: ``T`` (the tangential projector) is positive
    semidefinite, so ``H + (mu + tx) T`` only grows with ``tx`` (Weyl's monotonicity) and the
    number of its negative eigenvalues on a fixed subspace only falls. So the first zero of
    the schedule is the one a search of every shift in order finds, with about ``log2`` of its
    counts (a refined level's first step: 5 factorisations, not 9). Round-off near a zero
    eigenvalue could break the order; the shift returned is then still one whose own count
    says convex (the caller counts it again; a count above 0 is the caller's to handle, as
    before). A count of None (no inertia) stops the search where the one-by-one search would
    have stopped: from there the shifts are tried in order."""
    def count(j):
        return inertia.count(mu + schedule[j], lev)

    if not schedule:
        return 0.0
    if not count(0):
        return schedule[0]
    lo, hi = 1, len(schedule) - 1      # the first zero is in schedule[lo:hi + 1], or none
    found = None
    while lo <= hi:
        mid = (lo + hi) // 2
        c = count(mid)
        if c is None:      # not countable there: one by one from lo, as the search was
            return next((schedule[j] for j in range(lo, len(schedule)) if not count(j)),
                        schedule[-1])
        if c == 0:
            found, hi = mid, mid - 1
        else:
            lo = mid + 1
    return schedule[found if found is not None else -1]


def run(prob: SurfaceProblem, coords, nu_b=None, *, options: SolverOptions | None = None,
        tangential_shift: bool = True, mu0: float = 1.0, history: list | None = None,
        level: int = 0, stop_if=None) -> NewtonResult:
    """Newton/KKT iterations on one surface mesh (module docstring).

    With :data:`ONE_FACTORISATION` the steps are solved by the inertia's factors first
    (:mod:`lisfem.solver.reduced_kkt`); where that solve does not converge (any status but
    converged, a stop by ``stop_if`` excepted) the solve is made again from the same start
    with every step by :class:`~lisfem.solver.bordered.BorderedKKT` (the path of
    ``ONE_FACTORISATION = False``), and that result is returned (its ``history`` only;
    ``reduced_kkt.FALLBACKS["level_retries"]`` counts them). Why: the two step solvers agree to
    round-off in backward error, but a KKT matrix whose soft tangential modes make it
    ill-conditioned gives steps that differ up to 1e-3 relative in those modes (measured on
    mound.fe at 60 degrees), and a hard solve's path (a facet collapsing or not) can turn on
    them; so a solve the fast path loses is the default path's, not a new failure. Where the
    surface has free rigid motions (gauge pins) and that solve fails too, it is made once more
    from the same start with every step orthogonal to the rigid motions
    (:data:`ORTHOGONAL_RESCUE`, :func:`_orthogonal_gauge`), and that result is returned where
    it converges: a step that holds no choice of pins, so the same for the drop moved or
    turned on its plane or its vertices renumbered.

    Parameters
    ----------
    prob : SurfaceProblem
        The mesh's compiled problem.
    coords : (N, 3) array of float
        The start (moved onto the target volumes and level sets first).
    nu_b : array, optional
        Starting pressures (:attr:`SurfaceProblem.body_names` order); default least squares.
    options : SolverOptions, optional
        ``tol`` (relative full KKT residual), ``vol_rtol`` (volumes, and level-set values
        relative to the surface's size), ``max_iter``; ``spacing`` is not used (surfaces have
        no equal-edge rows).
    tangential_shift : bool, default True
        Add ``mu_k T`` to the matrix (False: the plain exact-Hessian step, ``full``).
    mu0 : float, default 1.0
        The tangential shift's size at a residual of 1 or more, in units of the facet tension.
    history : list, optional
        Receives one record per iteration (level, iteration, energy, residual, volume_error,
        step, shift).
    level : int, default 0
        The level number written into ``history``.
    stop_if : callable, optional
        ``stop_if(coords) -> bool`` after each accepted step: True ends the iterations there
        (status MAX_ITER; the walls' active set, :mod:`lisfem.solver.surface_walls`, stops a
        step that carried a vertex through a wall).

    Returns
    -------
    NewtonResult
        ``coords`` (N, 3), ``nu_b`` the least-squares pressures at the end, ``nu_c`` the
        level-set multipliers, ``lin`` the linearisation there (at those multipliers), ``kkt``
        the last factorisation.
    """
    kw = dict(options=options, tangential_shift=tangential_shift, mu0=mu0, level=level,
              stop_if=stop_if)
    attempt: list = []
    if not ONE_FACTORISATION:
        out, stopped, _ = _run(prob, coords, nu_b, history=attempt, fast=False, **kw)
    else:
        out, stopped, used = _run(prob, coords, nu_b, history=attempt, fast=True, **kw)
        if not (out.status == CONVERGED or stopped or not used):
            FALLBACKS["level_retries"] = FALLBACKS.get("level_retries", 0) + 1
            log.info("level %d: the one-factorisation solve ended %s after %d steps; solved "
                     "again with BorderedKKT steps from the same start", level, out.status,
                     out.nit)
            attempt = []
            out, stopped, _ = _run(prob, coords, nu_b, history=attempt, fast=False, **kw)
    # the orthogonal gauge's step (:func:`_orthogonal_gauge`) works on the sparse Hessian:
    # not on a surface whose centroid blocks are kept apart (:func:`_linearizer`)
    # (nor after a refused or non-finite state: no gauge there, and nothing to rescue)
    if out.status not in (CONVERGED, NON_FINITE) and not stopped and ORTHOGONAL_RESCUE \
            and isinstance(prob, SurfaceProblem) and not _linearizer(prob)[1] \
            and len(prob.gauge_pins(coords)):
        third: list = []
        alt, stopped, _ = _run(prob, coords, nu_b, history=third, fast=True, orthogonal=True,
                               **kw)
        log.info("level %d: the pinned solve ended %s; solved again in the orthogonal gauge "
                 "from the same start: %s after %d steps", level, out.status, alt.status,
                 alt.nit)
        if alt.status == CONVERGED or stopped:
            out, attempt = alt, third
    if out.status == CONVERGED and HOLD_FLAT_STARS and isinstance(prob, SurfaceProblem) \
            and out.lin is not None and out.lin.low_rank is None:
        # vertices on exact null modes (flat stars at a zero net content weight) moved to
        # their neighbours' mean at no cost, and the state solved again from there: the mesh
        # of a continuum of equal minima chosen by its geometry, not by the path
        keep = np.setdiff1d(np.arange(prob.n), prob.gauge_pins(out.coords))
        centred, moved = centre_null_stars(prob, out.coords, out.lin, keep)
        if moved:
            again: list = []
            alt, _, _ = _run(prob, centred, out.nu_b, history=again, fast=True, **kw)
            log.info("level %d: %d vertices on null modes centred; solved again: %s after %d "
                     "steps", level, moved, alt.status, alt.nit)
            if alt.status == CONVERGED:
                out = replace(alt, nit=out.nit + alt.nit)
                attempt = attempt + again
    if history is not None:
        history.extend(attempt)
    return out


def _run(prob: SurfaceProblem, coords, nu_b=None, *, options: SolverOptions | None = None,
         tangential_shift: bool = True, mu0: float = 1.0, history: list | None = None,
         level: int = 0, stop_if=None, fast: bool = True, orthogonal: bool = False):
    """:func:`run`'s iterations: ``(result, stopped, used)``, ``stopped`` True where
    ``stop_if`` ended them, ``used`` True where a step was solved by the inertia's factors
    (``fast``: :func:`_step_inertia`); ``orthogonal``: every step in the orthogonal gauge
    (:func:`_orthogonal_gauge`)."""
    opts = options or SolverOptions()
    history = [] if history is None else history
    start = np.array(coords, dtype=np.float64)
    if not np.all(np.isfinite(start)) or np.max(np.abs(start), initial=0.0) > MAX_COORDINATE:
        # products of such coordinates overflow (the rows' Gram matrix, the rigid motions'
        # fits), and LAPACK's least squares on inf/NaN need not return: refused at the start
        return NewtonResult(coords=start, nu_b=None, nu_c=None, status=NON_FINITE, nit=0,
                            lin=None, kkt=None, residual=np.inf, volume_error=np.inf,
                            problems=(f"a vertex coordinate is not finite or above "
                                      f"{MAX_COORDINATE:g} in magnitude (largest "
                                      f"{np.max(np.abs(start)):g}): its products overflow",)), \
            False, False
    coords = project_volumes(prob, roundoff.initial_guess(start))
    nu = None if nu_b is None else np.asarray(nu_b, dtype=float)
    mu_c = None
    n, nb = prob.n, len(prob.targets)
    # the step's gauge: the unknowns `pins` left out of the step (gauge_pins' coordinates)
    pins = prob.gauge_pins(coords)
    keep = np.setdiff1d(np.arange(n), pins)                      # the step's unknowns
    # orthogonal: the step made orthogonal to the rigid motions the pins remove (motions
    # about the free vertices' centroid, _orthogonal_gauge), so the pins' choice drops out
    null = prob.null_rigid_modes(coords) if orthogonal and len(pins) else None
    identity = sp.identity(len(keep), format="csr")
    lev_prev = tan_prev = 0.0
    full_prev = False                   # the previous step was accepted at full length
    # the schedule of SHIFT_POWER and TRY_UNSHIFTED on surfaces with rows (volumes or level
    # sets); a rowless surface (cat.fe's catenoid) keeps the power 1 and the plain division
    # (measured: with both, cat.fe --refine 3 stalled at 96 facets)
    rows = bool(nb or prob.m)
    status = MAX_ITER
    kkt = None
    r, nu_ls, mu_ls, verr = np.inf, None, None, np.inf
    E_here = None
    it = 0
    stopped = used = False
    linearize, low = _linearizer(prob)          # low: the centroids' low-rank blocks apart
    for it in range(opts.max_iter + 1):
        if nu is None or mu_c is None:
            _, nu0, mu0_c = kkt_residual(linearize(coords, np.zeros(nb)))
            nu = nu0 if nu is None else nu
            mu_c = mu0_c
        lin = linearize(coords, nu, mu_c)
        if not (np.isfinite(lin.energy) and np.all(np.isfinite(lin.grad))
                and np.all(np.isfinite(lin.volume_jac))):
            status = NON_FINITE
            break
        r, nu_ls, mu_ls = kkt_residual(lin, tension_force_norm(prob, coords)
                                       if not (nb or prob.m) else None)
        verr = constraint_errors(prob, coords, lin.volumes, lin.cons)
        record = dict(level=level, iteration=it, energy=lin.energy, residual=r,
                      volume_error=verr, step=0.0, shift=0.0)
        history.append(record)
        if r < opts.tol and verr < opts.vol_rtol:
            status = CONVERGED
            break
        if it == opts.max_iter:
            break
        g, J = lin.grad, lin.volume_jac
        C = lin.cons_jac.tocsr()
        H = lin.hess.tocsr()
        Hk, gk, Jk, Ck = H[keep][:, keep], g[keep], J[:, keep], C[:, keep]
        # flat stars of free vertices on nothing else whose in-plane directions are null in
        # this state's Lagrangian too: held in the step, rows after the level sets'
        # (lisfem.solver.pressed.flat_star_rows; unheld, the step's component along them is
        # left to round-off and the vertex drifts until a facet collapses); only where null,
        # so that a flat start of a drop (a cube's top, H e != 0 at a nonzero pressure) keeps
        # its path; not on a BoundarySurfaceProblem, whose unknowns include curve parameters
        Fk = flat_star_rows(prob, coords, g, J, keep, hess=H) \
            if HOLD_FLAT_STARS and isinstance(prob, SurfaceProblem) else None
        nf_rows = 0 if Fk is None else Fk.shape[0]
        if nf_rows:
            Ck = sp.vstack([Ck, Fk]).tocsr()
            C = sp.vstack([C, sp.csr_matrix((Fk.data, keep[Fk.indices], Fk.indptr),
                                            shape=(nf_rows, n))]).tocsr()
        # faces pressed flat on a plane: their in-plane null modes out of the inertia counts
        # (lisfem.solver.pressed)
        Pk = pressed_rows(prob, coords, keep) if prob.m else None
        Cn = sp.vstack([Ck, Pk]).tocsr() if Pk is not None and Pk.shape[0] else Ck
        lrk = restrict(lin.low_rank, keep) if low else None
        # the Hessian's scale (the shifts' unit); in the orthogonal gauge from every vertex's
        # trace, which no pin and no turn of the axes changes (never with low-rank blocks:
        # the rescue is not run on them)
        scale = (float(np.abs(Hk.diagonal() + diagonal(lrk, len(keep))).mean()) if null is None
                 else float(np.abs(H.diagonal().reshape(-1, 3).sum(axis=1)).mean() / 3.0)) \
            or 1.0
        if tangential_shift:
            M = prob.tangential_projector(coords)[keep][:, keep]
            mu = mu0 * prob.tension_scale() * min(1.0, r) ** (SHIFT_POWER if rows else 1.0)
        else:
            M, mu = None, 0.0
        lev = lev_prev / 4.0 if lev_prev > 1e-6 * scale else 0.0
        tx_resume = tan_prev / 4.0 if (M is not None and tan_prev > 1e-6 * scale) else 0.0
        # after a full step the unshifted model is tried first (TRY_UNSHIFTED): where the
        # inertia says it is convex, the step is Newton's; else the schedule resumes
        tx = 0.0 if (TRY_UNSHIFTED and rows and full_prev and lev == 0.0) else tx_resume
        h = prob.mean_edge_length(coords)
        rhs = np.r_[-gk, -lin.cons, np.zeros(nf_rows), prob.targets - lin.volumes]
        # the energy at this state: the accepted trial's (the same evaluation), else computed
        E0 = E_here if E_here is not None else prob.values(coords)[0]
        X0 = prob.pack(coords)
        accepted = capped = False
        inertia = None                              # the rows' reduction, once per iteration
        for _ in range(LEVENBERG_TRIES):
            # the shift is chosen by the inertia: the shifted matrix must be positive definite
            # on the rows' tangent space (a convex model, also at a saddle); unknown inertia
            # falls back to the curvature along the step below
            if inertia is None:
                inertia = _step_inertia(Hk, M, Jk, Ck, Cn, fast) if lrk is None else \
                    step_inertia(Hk, M, Jk, Ck, Cn, lrk, fast)
            neg = inertia.count(mu + tx if M is not None else 0.0, lev)
            if neg and null is None and it == 0 and M is not None \
                    and tx < TANGENTIAL_MAX * scale:
                # a level's first step (no shift to resume from: the one that needs the
                # largest, nine counts one by one on a refined mound): the schedule's next
                # tangential shifts searched by bisection (the count falls as the shift
                # grows); its choice is counted again from the memo. Later steps, which
                # mostly take the first or second shift tried, search one by one as before.
                tx = first_convex_shift(inertia, mu, lev, _tangential_schedule(
                    tx, tx_resume, scale))
                neg = inertia.count(mu + tx, lev)
            if neg and null is None:
                tx, lev = _raised(tx, lev, tx_resume, M is not None, scale)
                continue
            # the shifted matrix (built once the inertia has accepted the shift)
            K = Hk if M is None or mu + tx == 0 else Hk + (mu + tx) * M
            if lev:
                K = K + lev * identity
            try:
                kkt, z = _step_solve(inertia, neg, K, Ck, Jk, rhs) if lrk is None else \
                    _low_rank_step_solve(inertia, neg, K, Ck, Jk, rhs, lrk, Hk)
                used = used or isinstance(kkt, ReducedKKT)
                ok = bool(np.all(np.isfinite(z)))
                d_pins = None
                if ok and null is not None:
                    z, d_pins, dneg = _orthogonal_gauge(
                        kkt, z, K, Ck, Jk, H, prob.tangential_projector(coords)
                        if M is not None else None, mu + tx if M is not None else 0.0, lev,
                        C, J, g, null @ prob.rigid_modes(coords), keep, pins)
                    ok = d_pins is not None and bool(np.all(np.isfinite(z)))
                    if neg is not None and (not ok or neg + dneg > 0):
                        # the model's negative eigenvalues on the orthogonal gauge's space
                        # (the pinned count corrected): more shift, as for a pinned step
                        tx, lev = _raised(tx, lev, tx_resume, M is not None, scale)
                        continue
                    neg = None if neg is None else neg + dneg
                elif neg:
                    ok = False
            except SingularKKT:
                ok = False
            if ok:
                d = np.zeros(n)
                d[keep] = z[: len(keep)]
                if d_pins is not None:
                    d[pins] = d_pins
                mu_new = -z[len(keep): len(keep) + prob.m]
                nu_new = -z[len(keep) + prob.m + nf_rows:]
                curv = 1.0
                if neg is None:
                    # curvature along the step's part in the rows' tangent space (the part
                    # that restores a volume can have any curvature: scaling a sphere up at
                    # its pressure lowers A - P V)
                    A = sp.vstack([sp.csr_matrix(J), C], format="csr") if C.shape[0] \
                        else sp.csr_matrix(J)
                    dt = d - A.T @ gram_solve(A, A @ d) \
                        if A.shape[0] else d
                    Hd = H @ dt if lin.low_rank is None else \
                        hessian_operator(H, lin.low_rank) @ dt
                    curv = float(dt @ Hd) if np.any(dt) else 1.0
                desc = float(g @ d - (nu_new @ (J @ d) if nb else 0.0)
                             - (mu_new @ (C[: prob.m] @ d) if prob.m else 0.0))
                ok = curv > 0 and desc < 0
            if ok:
                big = float(prob.step_lengths(d, coords).max())
                alpha = min(1.0, 0.5 * h / big) if big > 0 else 1.0
                capped = alpha < 1.0
                slope = float(g @ d)
                for _ in range(HALVINGS):
                    trial, Et = project_with_energy(prob, prob.unpack(X0 + alpha * d, coords))
                    if np.isfinite(Et) and (Et <= E0 + 1e-4 * alpha * min(slope, 0.0)
                                            or (r < 1e-6 and alpha == 1.0)):
                        accepted = True
                        break
                    alpha *= 0.5
                    capped = True
            if accepted:
                break
            lev = max(4.0 * lev, 1e-3 * scale)
        # a step that had to be shortened raises the shift for the next iteration
        lev_prev = max(4.0 * lev, 1e-3 * scale) if (accepted and capped) else lev
        tan_prev = tx
        full_prev = accepted and not capped
        record.update(step=alpha if accepted else 0.0, shift=lev)
        log.debug("it %d r %.3e mu %.2e tx %.2e lev %.2e neg %s", it, r, mu, tx, lev, neg)
        if not accepted:
            status = LINE_SEARCH
            break
        coords, E_here = trial, Et
        nu, mu_c = nu_new, mu_new
        if stop_if is not None and stop_if(coords):
            r, nu_ls, mu_ls = kkt_residual(linearize(coords, nu, mu_c))
            stopped = True
            break
    problems = ()
    lin_end = None
    if status != NON_FINITE:
        lin_end = linearize(coords, nu_ls if nu_ls is not None else nu,
                            mu_ls if mu_ls is not None else mu_c)
    if status == CONVERGED:
        folded = prob.folded_edges(coords)
        if len(folded):
            status = INADMISSIBLE
            problems = (f"{len(folded)} edges fold the mesh (their two facets have opposite "
                        f"normals, e.g. edge {int(folded[0])})",)
    return NewtonResult(coords=coords, nu_b=nu_ls, nu_c=mu_ls, status=status, nit=it,
                        lin=lin_end, kkt=None if low else kkt, residual=r, volume_error=verr,
                        problems=problems), stopped, used


def _raised(tx, lev, tx_resume, tangential, scale):
    """The shifts after a model with negative curvature: the extra tangential shift resumed or
    raised first (up to :data:`TANGENTIAL_MAX` times ``scale``), then the Levenberg shift."""
    if tx == 0.0 and tx_resume > 0.0:
        return tx_resume, lev
    if tangential and tx < TANGENTIAL_MAX * scale:
        return max(4.0 * tx, 1e-4 * scale), lev     # damp the tangential modes first
    return tx, max(4.0 * lev, 1e-3 * scale)


def _orthogonal_gauge(kkt, z, K, Ck, Jk, H, T, t, lev, C, J, g, modes, keep, pins):
    """The step of the pinned system ``z = [d_k, w_c, w_b]`` (``kkt`` its factors, ``K`` its
    shifted matrix on ``keep``) turned into the step orthogonal to the rigid motions ``modes``
    ``(k, n)``: the same model (``H + t T + lev I``, the rows) minimised with the pinned
    unknowns free and the rows ``R d = 0`` (``R`` orthonormal ``modes``) instead, so that no
    choice of pins is left in it. The ``2k`` new unknowns (the pins' step, the new rows'
    multipliers) are eliminated through the pinned factors (``2k`` more solves) and a dense
    ``(2k, 2k)`` Schur complement ``S``. Returns ``(z, d_pins, neg)``: ``z`` the kept part,
    ``d_pins`` the pinned unknowns' step (None where ``S`` is singular), ``neg`` the number of
    negative eigenvalues of the model on the orthogonal gauge's space minus those on the
    pinned one's (Haynsworth's inertia additivity: ``neg(S) - k``, possibly negative)."""
    R = np.linalg.qr(np.asarray(modes, dtype=np.float64).T)[0].T         # (k, n) orthonormal
    k = len(pins)
    n = H.shape[0]
    E_p = sp.csr_matrix((np.ones(k), (pins, np.arange(k))), shape=(n, k))
    cols = H @ E_p
    if T is not None and t:
        cols = cols + t * (T @ E_p)
    cols = np.asarray(cols.todense()) + lev * E_p.toarray()           # (n, k): K's pin columns
    K_kp, K_pp = cols[keep], cols[pins]
    m, nb = Ck.shape[0], Jk.shape[0]
    Cp = np.asarray(C[:, pins].todense()) if m else np.zeros((0, k))
    Jp = np.asarray(J[:, pins]).reshape(nb, k)
    B = np.zeros((len(z), 2 * k))
    B[: len(keep), :k] = K_kp
    B[len(keep): len(keep) + m, :k] = Cp
    B[len(keep) + m:, :k] = Jp
    B[: len(keep), k:] = R[:, keep].T
    cache: dict = {}
    Y = np.column_stack([_solve_with(kkt, K, Ck, Jk, B[:, j], cache) for j in range(2 * k)])
    E = np.zeros((2 * k, 2 * k))
    E[:k, :k] = K_pp
    E[:k, k:] = R[:, pins].T
    E[k:, :k] = R[:, pins]
    f = np.r_[-np.asarray(g)[pins], np.zeros(k)]
    S = E - B.T @ Y
    try:
        u = np.linalg.solve(S, f - B.T @ z)
    except np.linalg.LinAlgError:
        return z, None, 0
    lam = np.linalg.eigvalsh(0.5 * (S + S.T))
    return z - Y @ u, u[:k], int(np.sum(lam < 0)) - k


def _solve_with(kkt, K, Ck, Jk, rhs, cache: dict):
    """``kkt``'s solution for another right-hand side (the factors of the step's shift K);
    where the inertia's factors do not give it, a BorderedKKT of ``K``, made once per
    ``cache``."""
    if isinstance(kkt, ReducedKKT):
        z = kkt.try_solve(rhs, K)
        if z is not None:
            return z
        if "bordered" not in cache:
            cache["bordered"] = BorderedKKT(K, Ck, Jk)
        return cache["bordered"].solve(rhs)
    return kkt.solve(rhs)


def gauged(prob: SurfaceProblem, coords, lin: Linearization) -> Linearization:
    """``lin`` without the gauge's pinned unknowns (:meth:`SurfaceProblem.gauge_pins`): the
    tangent space of :func:`~lisfem.solver.stability.reduced_min_eigenvalue` is then the
    volumes' tangent space with the rigid motions removed. (Rigid motions are null directions
    of the Hessian of the Lagrangian at a stationary point, so the reduced Hessian is positive
    definite on this space exactly when it is on the complement of the rigid motions; its
    eigenvalues are those of the pinned metric, as in the prototype's table 3.)"""
    last = getattr(prob, "_gauged_at", None)   # the end-of-level checks ask twice
    if last is not None and last[0] is lin and _same_state(last[1], coords):
        return last[2]
    keep = np.setdiff1d(np.arange(prob.n), prob.gauge_pins(coords))
    H = lin.hess.tocsr()[keep][:, keep].tocoo()
    C = lin.cons_jac.tocsr()[:, keep].tocoo()
    out = Linearization(lin.energy, lin.grad[keep], lin.volumes, lin.volume_jac[:, keep],
                        lin.cons, C, H, all_volumes=lin.all_volumes,
                        low_rank=restrict(lin.low_rank, keep))
    prob._gauged_at = (lin, np.array(coords, dtype=np.float64), out)
    return out


def _same_state(a, b) -> bool:
    """Are the coordinates ``a`` and ``b`` the same state, bit for bit?"""
    b = np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a, b)


def true_minimum_check(prob: SurfaceProblem, result: NewtonResult):
    """The smallest eigenvalue of the Hessian of the Lagrangian on the tangent space of the
    volume rows, gauge removed (:func:`gauged`;
    :func:`~lisfem.solver.stability.reduced_min_eigenvalue`: exact up to 400 unknowns,
    shift-invert Lanczos through the bordered factorisation above), at the result's end state
    and pressures; None if it cannot be computed. Positive at a strict minimum of the discrete
    energy."""
    if result.lin is None:
        return None
    lin = gauged(prob, result.coords, result.lin)
    F = _null_flat_rows(prob, result)
    if F is not None:
        lin = replace(lin, cons=np.r_[lin.cons, np.zeros(F.shape[0])],
                      cons_jac=sp.vstack([lin.cons_jac, F]).tocoo())
    return reduced_min_eigenvalue(lin) if lin.low_rank is None else \
        low_rank_min_eigenvalue(lin)


def _null_flat_rows(prob: SurfaceProblem, result: NewtonResult):
    """The rows (over the gauge's kept unknowns) of the flat stars' in-plane directions that
    are null in the end state's Lagrangian too (:func:`lisfem.solver.pressed.flat_star_rows`
    with its Hessian): exact null directions of the energy and the rows, which the true-minimum
    tests leave out as they leave out pressed faces' (their eigenvalues are round-off of either
    sign); None where there are none, or where the Hessian has low-rank blocks (not checked
    there: nothing is left out)."""
    lin = result.lin
    if lin is None or lin.low_rank is not None or not HOLD_FLAT_STARS \
            or not isinstance(prob, SurfaceProblem):
        return None
    last = getattr(prob, "_null_flat_at", None)   # both end-of-level checks ask
    if last is not None and last[0] is lin and _same_state(last[1], result.coords):
        return last[2]
    keep = np.setdiff1d(np.arange(prob.n), prob.gauge_pins(result.coords))
    F = flat_star_rows(prob, result.coords, lin.grad, lin.volume_jac, keep, hess=lin.hess)
    F = F if F.shape[0] else None
    prob._null_flat_at = (lin, np.array(result.coords, dtype=np.float64), F)
    return F


def negative_eigenvalue_count(prob: SurfaceProblem, result: NewtonResult):
    """The number of negative eigenvalues of the Hessian of the Lagrangian on the tangent space
    of the volume and level-set rows, gauge removed (:func:`gauged`), at the result's end state
    and multipliers, by the inertia of the bordered matrix
    (:func:`lisfem.solver.inertia.reduced_negative_count`); None when it cannot be counted.
    0 at a true minimum; ``n > 0``: a saddle with ``n`` descent directions. Unlike the
    eigenvalue nearest 0 (:func:`true_minimum_check`) it cannot miss a negative eigenvalue."""
    if result.lin is None:
        return None
    lin = gauged(prob, result.coords, result.lin)
    C = lin.cons_jac
    if prob.m and pressed_vertices(prob, result.coords):
        # faces pressed flat on a plane: their exact null modes left out
        keep = np.setdiff1d(np.arange(prob.n), prob.gauge_pins(result.coords))
        P = pressed_rows(prob, result.coords, keep)
        C = sp.vstack([C, P]).tocsr() if P.shape[0] else C
    F = _null_flat_rows(prob, result)
    if F is not None:                        # flat stars' exact null modes left out
        C = sp.vstack([C, F]).tocsr()
    if lin.low_rank is not None:
        return low_rank_negative_count(lin.hess, lin.low_rank, lin.volume_jac, C)
    return reduced_negative_count(lin.hess, lin.volume_jac, C)


__all__ = ["run", "tension_force_norm", "negative_eigenvalue_count", "project_volumes",
           "project_with_energy", "kkt_residual", "volume_error", "constraint_errors", "true_minimum_check",
           "gauged", "first_convex_shift"]
