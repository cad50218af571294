"""The active set of one-sided constraints (walls) in the Newton/KKT iteration."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from lisfem.assembly.problem import Linearization, Problem


class WallActiveSet:
    """The active set of the one-sided constraints (walls, ``LevelSet.side != 0``).

    Every (vertex, wall) pair has the signed value ``c = s g(x_v)``, allowed where ``c >= 0``.
    A pair is *active* while its vertex presses against the wall: it then carries the
    equality row ``c = 0`` in the KKT system, whose multiplier ``mu`` is the contact force
    (``grad E = mu grad c``, so ``mu >= 0`` at a contact). The line search projects a vertex
    that a step would carry through a wall back onto it, and the pair becomes active; a pair
    whose multiplier turns negative (the vertex pulls away) is released. This is the
    Newton/KKT form of Surface Evolver's one-sided constraints (which project a vertex back
    onto a ``NONNEGATIVE`` constraint after each gradient step).
    """

    def __init__(self, prob: Problem, scale: float, coords):
        self.prob = prob
        W = prob.n_walls
        self.movable = prob.free[prob.wall_vertex] if W else np.zeros(0, bool)
        if W and prob.m:
            # a vertex whose level set is parallel to the wall (a contact point on the
            # substrate), or that is pinned by two level sets, is held by those: its walls are
            # only checked (admissibility), never activated (the rows would be dependent)
            gc = prob.constraint_gradients(coords)
            gw = prob.wall_values(coords)[1]
            rows: dict = {}
            for r, (v, _c) in enumerate(prob.cons_vertices):
                rows.setdefault(v, []).append(r)
            for i, v in enumerate(prob.wall_vertex):
                rs = rows.get(int(v), [])
                if len(rs) >= 2:
                    self.movable[i] = False
                elif rs:
                    a, b = gc[rs[0]], gw[i]
                    cross = abs(a[0] * b[1] - a[1] * b[0])
                    if cross <= 1e-6 * np.linalg.norm(a) * np.linalg.norm(b):
                        self.movable[i] = False
        self.active = np.zeros(W, bool)
        self.mu = np.zeros(W)
        self.released = np.zeros(W, np.int64)   # how often each pair was released
        self.scale = scale

    @property
    def k(self) -> int:
        return int(self.active.sum())

    def values(self, coords):
        """Signed values of the active pairs (their constraint rows)."""
        if not self.k:
            return np.zeros(0)
        return self.prob.wall_values(coords, derivatives=False)[0][self.active]

    def project(self, coords, only_inactive: bool = True):
        """``(coords, hit)``: every movable vertex on the wrong side of one of its walls moved
        back onto it (Newton along the wall's gradient); ``hit`` marks the pairs moved."""
        hit = np.zeros(len(self.active), bool)
        if not len(hit):
            return coords, hit
        C = coords
        allowed = self.movable & (~self.active if only_inactive else True)
        for _ in range(20):
            c, g, _h = self.prob.wall_values(C)
            bad = allowed & (c < 0)
            if not bad.any():
                break
            if not hit.any():
                C = np.array(C, dtype=np.float64)
            hit |= bad
            # on the wall to round-off: a step of -c along the gradient, per pair
            step = -(c[bad] / np.maximum(np.sum(g[bad] ** 2, axis=1), 1e-300))[:, None] * g[bad]
            np.add.at(C, self.prob.wall_vertex[bad], step)
            # a vertex exactly on the wall reads c = 0: nudge by round-off to the allowed side
            c2 = self.prob.wall_values(C, derivatives=False)[0]
            under = bad & (c2 < 0) & (np.abs(c2) <= 1e-14 * self.scale)
            if under.any():
                gn = g[under] / np.linalg.norm(g[under], axis=1)[:, None]
                np.add.at(C, self.prob.wall_vertex[under], -c2[under, None] * gn)
        return C, hit

    def augment(self, lin, coords):
        """``lin`` with the active pairs' rows appended to the level-set rows."""
        if not self.k:
            return lin
        prob, a = self.prob, np.flatnonzero(self.active)
        c, g, h = (arr[a] for arr in prob.wall_values(coords))
        d = prob.wall_dofs[a]                    # (k, 2), free by construction
        k, n = len(a), lin.grad.shape[0]
        cat = np.concatenate
        cj = lin.cons_jac.tocoo()
        m = cj.shape[0]
        jac = sp.coo_matrix((cat([cj.data, g.ravel()]),
                             (cat([cj.row, m + np.repeat(np.arange(k), 2)]),
                              cat([cj.col, d.ravel()]))), shape=(m + k, n))
        Hc = lin.hess.tocoo()
        hb = (-self.mu[a, None, None] * h).ravel()
        rows = np.broadcast_to(d[:, :, None], (k, 2, 2)).ravel()
        cols = np.broadcast_to(d[:, None, :], (k, 2, 2)).ravel()
        H = sp.coo_matrix((cat([Hc.data, hb]), (cat([Hc.row, rows]), cat([Hc.col, cols]))),
                          shape=(n, n))
        return Linearization(lin.energy, lin.grad, lin.volumes, lin.volume_jac,
                             cat([lin.cons, c]), jac, H, all_volumes=lin.all_volumes)

    def activate(self, hit):
        new = hit & ~self.active
        self.active |= hit
        self.mu[new] = 0.0
        return bool(new.any())

    def release(self, mu_active, threshold, limit: int | None = 3):
        """Release the active pairs whose multiplier (``mu_active``, in active order) is below
        ``-threshold``; returns whether any was released. During the iterations a pair released
        ``limit`` times stays (against cycling between the wall and the step); the convergence
        test passes ``limit=None``: a state with a vertex pulled off its wall is never accepted
        as a minimum."""
        a = np.flatnonzero(self.active)
        self.mu[a] = mu_active
        neg = mu_active < -threshold
        out = a[neg if limit is None else neg & (self.released[a] < limit)]
        if not len(out):
            return False
        self.active[out] = False
        self.mu[out] = 0.0
        self.released[out] += 1
        return True

    def contacts(self) -> tuple:
        """One record per active pair: vertex, constraint name, force (its multiplier)."""
        sc = self.prob.scene
        return tuple(dict(vertex=int(self.prob.wall_vertex[i]),
                          constraint=sc.constraints[self.prob.wall_constraint[i]].name,
                          force=float(self.mu[i])) for i in np.flatnonzero(self.active))
