"""Equal-edge constraints along every chain: the solver's answer to tangential sliding."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from lisfem.assembly.problem import Linearization, Problem, hessian_plan
from lisfem.mesh.topology import chains


class EqualEdges:
    """Equal-edge constraints along every chain: the solver's answer to sliding.

    Sliding vertices along their curve is a null direction of the Hessian where a curve is
    straight and a near-null one where it is curved (the softest eigenvalue falls as N^-3), and
    far from equilibrium it can cluster vertices (next to the axis, in the axisymmetric model).
    Each chain therefore keeps its edges equal in length: one constraint ``L_a - L_b = 0`` per
    plain vertex (consecutive edges a, b), treated like a level set (its own KKT row and
    multiplier, its curvature in the Hessian of the Lagrangian). In the 2D string model with one
    tension per chain the unconstrained discrete minimiser already has equal edges (its arcs
    are regular polygons), so these constraints change nothing there but the conditioning; in
    the axisymmetric model they select the equal-spacing discretisation, which is second-order
    accurate like any other. (Graded meshes, from ``refine_long`` for instance, are solved with
    ``spacing=False``.)
    """

    def __init__(self, prob: Problem, enabled: bool = True):
        # boundary-curve vertices (lisfem.model.boundary) are unknowns by their parameter: the
        # rows are made in the coordinates, then taken to the unknowns by the chain rule
        # (augment); a chain along a curve has rows too, its vertices moving on it
        self.chain_rule = prob.n_coord != prob.n
        moves = prob.free.copy()
        moves[prob.curve_vertex] = True
        a, b = [], []
        for ch in (chains(prob.scene) if enabled else ()):
            if len(ch.edges) > 1 and moves[list(ch.vertices[1:-1] if not ch.closed
                                                else ch.vertices[1:])].any():
                a.extend(ch.edges[:-1])
                b.extend(ch.edges[1:])
        self.a = np.array(a, dtype=np.int64)
        self.b = np.array(b, dtype=np.int64)
        self.k = len(a)
        self.n = prob.n
        self.prob = prob
        if self.k:   # scatter plans (topology only): Jacobian rows, then the edges' Hessians
            dofs = prob.end_point_dofs
            k = self.k
            rows = np.concatenate([np.repeat(np.arange(k), 4), np.repeat(np.arange(k), 4)])
            cols = np.concatenate([dofs[self.a].ravel(), dofs[self.b].ravel()])
            self._j_ok = cols >= 0
            self._j_rows, self._j_cols = rows[self._j_ok], cols[self._j_ok]
            self._h_edges = np.unique(np.concatenate([self.a, self.b]))
            self._h_sel, self._h_rows, self._h_cols = hessian_plan(dofs[self._h_edges])

    def values(self, coords):
        e = self.prob.scene.edges
        L = np.linalg.norm(coords[e[:, 1]] - coords[e[:, 0]], axis=1)
        return L[self.a] - L[self.b]

    def augment(self, lin, coords, sigma):
        """``lin`` with these constraints appended to the level-set rows (multipliers sigma)."""
        if not self.k:
            return lin
        L, g, h, _ = self.prob.edge_lengths(coords)
        k, n = self.k, self.n
        nc = self.prob.n_coord
        cat = np.concatenate
        vals = cat([g[self.a].ravel(), -g[self.b].ravel()])[self._j_ok]
        own = sp.coo_matrix((vals, (self._j_rows, self._j_cols)), shape=(k, nc))
        # Hessian of -sigma . (L_a - L_b): sum_e w_e H(L_e)
        w = (np.bincount(self.b, weights=sigma, minlength=len(L))
             - np.bincount(self.a, weights=sigma, minlength=len(L)))
        e = self._h_edges
        hb = (h[e] * w[e, None, None]).ravel()[self._h_sel]
        own_h = sp.coo_matrix((hb, (self._h_rows, self._h_cols)), shape=(nc, nc))
        if self.chain_rule:     # x = curve(p): J T and T^T H T + (dL/dx . x'') on the diagonal
            T, D2 = self.prob.curve_chain_rule(coords)
            n0 = self.prob.n_plain
            dL = -(own.T @ np.asarray(sigma, dtype=float))[n0:].reshape(-1, 2)
            i = n0 + np.arange(len(dL))
            own_h = (T.T @ own_h.tocsr() @ T).tocoo()
            own_h = sp.coo_matrix((cat([own_h.data, np.sum(dL * D2, axis=1)]),
                                   (cat([own_h.row, i]), cat([own_h.col, i]))), shape=(n, n))
            own = (own.tocsr() @ T).tocoo()
        cj = lin.cons_jac.tocoo()
        m = cj.shape[0]
        jac = sp.coo_matrix((cat([cj.data, own.data]), (cat([cj.row, m + own.row]),
                                                        cat([cj.col, own.col]))),
                            shape=(m + k, n))
        Hc = lin.hess.tocoo()
        H = sp.coo_matrix((cat([Hc.data, own_h.data]), (cat([Hc.row, own_h.row]),
                                                        cat([Hc.col, own_h.col]))),
                          shape=(n, n))
        return Linearization(lin.energy, lin.grad, lin.volumes, lin.volume_jac,
                             cat([lin.cons, L[self.a] - L[self.b]]), jac, H,
                             all_volumes=lin.all_volumes)
