"""Newton/KKT iterations on one mesh: the loop over the parts.

Each iteration: linearise (with the equal-edge rows and the active walls), test for
termination (:mod:`~lisfem.solver.termination`), take the KKT step
(:mod:`~lisfem.solver.kkt_step`), search along it (:mod:`~lisfem.solver.line_search`) and update
the multipliers. After each good step the Levenberg shift is lowered again and it is zero near
convergence, so the final iterations are exact Newton steps (quadratic convergence). Once the
residual is below ``tol`` only the constraints are restored (least-norm correction). A
stationary state is reported as converged only if it is admissible
(:func:`lisfem.solver.admissibility.admissibility`).
"""

from __future__ import annotations

import copy
import logging
from dataclasses import dataclass, replace

import numpy as np

from lisfem.runtime import roundoff
from lisfem.solver.admissibility import admissibility
from lisfem.assembly.problem import Problem
from lisfem.solver.equal_edges import EqualEdges
from lisfem.solver.kkt_step import (initial_multipliers, kkt_step, lazy, min_norm_step, projector,
                                    scales)
from lisfem.solver.line_search import Merit, line_search
from lisfem.solver.options import SolverOptions
from lisfem.solver.solution import NewtonResult
from lisfem.solver.status import (CONVERGED, INADMISSIBLE, LINE_SEARCH, MAX_ITER, NON_FINITE,
                                  SINGULAR)
from lisfem.solver.termination import FloorStall, residuals
from lisfem.solver.walls import WallActiveSet

log = logging.getLogger("lisfem.solver")


@dataclass
class IterState:
    """What the Newton loop carries from one iteration to the next.

    X            packed free coordinates; ``base`` the full coordinates (fixed vertices)
    nu_b         volume multipliers (pressures); ``nu_c`` level-set then equal-edge multipliers
    walls        the wall active set (its own multipliers)
    shift        Levenberg shift; ``rho`` l1 penalty weights (None: to be chosen)
    kkt          last KKT factorisation; ``proj`` lazy projector for this point
    untangled    the current point is known to have no crossing edges
    """

    X: np.ndarray
    base: np.ndarray
    nu_b: np.ndarray | None
    nu_c: np.ndarray | None
    walls: WallActiveSet
    shift: float = 0.0
    rho: np.ndarray | None = None
    kkt: object = None
    proj: object = None
    untangled: bool = False


def run(prob: Problem, coords, nu_b, nu_c, *, level, history, options=None, probe: int = 0,
        tol=None, vol_rtol=None, max_iter=None, spacing=None) -> NewtonResult:
    """Newton iterations on ``prob`` from ``coords`` (multipliers ``nu_b``, ``nu_c`` or None
    for a least-squares start) with the :class:`~lisfem.solver.options.SolverOptions`
    ``options`` (``tol``, ``vol_rtol``, ``max_iter``, ``spacing``; the keywords of the same
    names override them); appends one record per iteration to ``history``. ``probe``:
    after convergence, that many more full Newton steps are taken from the converged state
    (:func:`roundoff_probe`); the states they reach are returned in ``probes``, the result is
    the converged state."""
    opts = SolverOptions.resolve(options, tol=tol, vol_rtol=vol_rtol, max_iter=max_iter,
                                 spacing=spacing)
    tol, vol_rtol, max_iter, spacing = opts.tol, opts.vol_rtol, opts.max_iter, opts.spacing
    scene = prob.scene
    L, F, vscale = scales(scene)
    m = prob.m
    targets = prob.targets
    base = roundoff.initial_guess(np.array(coords, dtype=np.float64))   # LISFEM_PERTURB
    walls = WallActiveSet(prob, L, base)
    start, hit = walls.project(base, only_inactive=False)   # a start through a wall: onto it
    walls.activate(hit)
    st = IterState(X=prob.pack(start), base=base, nu_b=nu_b, nu_c=nu_c, walls=walls)
    edges = scene.edges
    status = MAX_ITER
    lin = None
    res = None
    it = 0
    spacing = EqualEdges(prob, enabled=spacing)
    proj0 = None                   # projector factorised at this point for the multipliers
    m_fix = m + spacing.k          # level-set rows, then spacing rows, then active wall rows
    need_multipliers = nu_b is None or nu_c is None or len(nu_c) != m_fix
    mu_floor = 1e-9 * F            # a wall multiplier below -mu_floor releases its vertex
    problems = ()
    probes = ()
    stall = FloorStall()
    for it in range(max_iter + 1):
        C = prob.unpack(st.X, base)
        if need_multipliers:
            lin0 = walls.augment(spacing.augment(
                prob.linearize(C, np.zeros(len(targets)), np.zeros(m)), C,
                np.zeros(spacing.k)), C)
            proj0 = projector(lin0)      # the constraints' Jacobian does not depend on the
            nb0, nc0 = initial_multipliers(lin0, proj0)    # multipliers: reused below
            st.nu_b = nb0 if st.nu_b is None or len(st.nu_b) != len(targets) else st.nu_b
            st.nu_c = nc0[:m_fix]
            walls.mu[walls.active] = np.maximum(nc0[m_fix:], 0.0)
            need_multipliers = False
        lin_base = spacing.augment(prob.linearize(C, st.nu_b, st.nu_c[:m]), C, st.nu_c[m:])
        lin = walls.augment(lin_base, C)
        vals = [lin.energy, lin.grad, lin.volumes, lin.cons, lin.hess.data]
        if not all(np.all(np.isfinite(v)) for v in vals):
            status = NON_FINITE
            break
        cvol = lin.volumes - targets
        nu_call = np.r_[st.nu_c, walls.mu[walls.active]]
        res = residuals(lin, C, st.nu_b, nu_call, cvol, L=L, F=F, vscale=vscale, tol=tol,
                        vol_rtol=vol_rtol)
        history.append(dict(level=level, iteration=it, energy=lin.energy, residual=res.residual,
                            volume_error=res.volume_error, constraint_error=res.constraint_error,
                            shift=st.shift, residual_floor=res.residual_floor,
                            active_walls=walls.k))
        log.debug("level %d it %d E=%.15g res=%.3e verr=%.3e walls=%d", level, it, lin.energy,
                  res.residual, res.volume_error, walls.k)
        stalled = stall.update(res, tol)
        if stalled:
            history[-1]["stalled_at_floor"] = True
        if res.converged(tol) or stalled:
            if walls.k and walls.release(walls.mu[walls.active], mu_floor, limit=None):
                st.rho = None       # a vertex pulls away from its wall: not yet a minimum
                proj0 = None
                continue
            try:
                problems = tuple(admissibility(scene.with_state(C)))
            except ValueError as exc:      # not a shape at all (a negative radius)
                problems = (str(exc),)
            status = CONVERGED if not problems else INADMISSIBLE
            if probe and status == CONVERGED:
                probes = roundoff_probe(prob, st, spacing, lin, lin_base, C, cvol, probe,
                                        L=L, F=F, vscale=vscale, mu_floor=mu_floor)
            break
        if it == max_iter:
            break
        cvec = np.r_[lin.cons, cvol]
        st.proj = lazy(lambda lin=lin: projector(lin)) if proj0 is None else (lambda p=proj0: p)
        proj0 = None
        if st.rho is not None and len(st.rho) != len(cvec):
            st.rho = None           # the active set changed: new penalty weights
        if res.stationary:
            # stationary already: only the constraints are off. Restore them with the least-norm
            # correction, which (unlike a Newton step) is blind to exact null modes such as the
            # rotation of a free bubble
            history[-1]["step"] = "restore"
            Cn, hit = walls.project(prob.unpack(st.X + min_norm_step(lin, st.proj, cvec), base))
            st.X = prob.pack(Cn)
            walls.activate(hit)
            st.untangled = False    # not checked: the next line search tests the start again
            continue
        step = kkt_step(st, lin, lin_base, C, cvol, L=L, F=F, vscale=vscale, local=res.local,
                        mu_floor=mu_floor)
        if step is None:
            status = SINGULAR
            break
        lin, st.rho = step.lin, step.rho
        m_all = m_fix + walls.k
        old_len = np.linalg.norm(C[edges[:, 1]] - C[edges[:, 0]], axis=1)
        merit = Merit(phi0=lin.energy + st.rho @ np.abs(step.cvec), dphi=step.dphi, rho=st.rho,
                      cvec=step.cvec, cscale=step.cscale, local=res.local)
        found = line_search(prob, spacing, walls, st.X, step.d, base, C, old_len, lin, step.proj,
                            merit, False if st.untangled else None)
        st.untangled = found.checked
        if found.X is None:
            if st.shift < 1e6:  # try again with a larger shift before giving up
                st.shift = max(1e-8 if res.local else 1e-6, 100 * st.shift)
                continue
            status = LINE_SEARCH
            break
        alpha, nu_new = found.alpha, step.nu
        history[-1]["step"] = alpha
        st.X = found.X
        st.nu_c = st.nu_c + alpha * (nu_new[:m_fix] - st.nu_c)
        a = np.flatnonzero(walls.active)
        walls.mu[a] = walls.mu[a] + alpha * (nu_new[m_fix:m_all] - walls.mu[a])
        st.nu_b = st.nu_b + alpha * (nu_new[m_all:] - st.nu_b)
        if walls.activate(found.hit):
            st.rho = None
        st.shift = 0.0 if st.shift < 1e-12 else st.shift / 10
    C = prob.unpack(st.X, base)
    return NewtonResult(coords=C, nu_b=st.nu_b, nu_c=st.nu_c, status=status, nit=it, lin=lin,
                        kkt=st.kkt, residual=np.inf if res is None else res.residual,
                        volume_error=np.inf if res is None else res.volume_error,
                        contacts=walls.contacts(), problems=problems, probes=probes)


def roundoff_probe(prob, st: IterState, spacing, lin, lin_base, C, cvol, steps, *, L, F,
                   vscale, mu_floor) -> tuple:
    """``steps`` full Newton steps (no line search; walls held; a Levenberg shift
    only where the KKT matrix is singular, e.g. a free bubble's translation) from the converged
    state ``st`` at ``C``; returns one record per state reached: ``coords``, ``nu_b``,
    ``energy``. At convergence each step moves the state by what remains of the Newton
    correction plus the float64 round-off of the residual it solves; the scatter of a measured
    quantity over these states samples its round-off noise (:func:`lisfem.accuracy.
    roundoff_noise` takes PROBE_SAFETY = 30 times it as the quantity's error floor: on a tiny
    ridge the level-to-level error of its pressure reached several times the scatter). ``st`` is left as it was; a singular step ends the probe."""
    walls = copy.copy(st.walls)
    walls.active, walls.mu, walls.released = (st.walls.active.copy(), st.walls.mu.copy(),
                                              st.walls.released.copy())
    ps = replace(st, walls=walls, shift=0.0, rho=None, kkt=None)
    m, m_fix = prob.m, len(st.nu_c)
    out = []
    for _ in range(steps):
        step = kkt_step(ps, lin, lin_base, C, cvol, L=L, F=F, vscale=vscale, local=True,
                        mu_floor=mu_floor, max_tries=3)
        if step is None:
            break
        nu = step.nu
        ps.X = ps.X + step.d
        ps.nu_c = nu[:m_fix]
        walls.mu[walls.active] = nu[m_fix:m_fix + walls.k]
        ps.nu_b = nu[m_fix + walls.k:]
        C = prob.unpack(ps.X, ps.base)
        lin_base = spacing.augment(prob.linearize(C, ps.nu_b, ps.nu_c[:m]), C, ps.nu_c[m:])
        lin = walls.augment(lin_base, C)
        cvol = lin.volumes - prob.targets
        out.append(dict(coords=C, nu_b=np.array(ps.nu_b), energy=float(lin.energy)))
    return tuple(out)
