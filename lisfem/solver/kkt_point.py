"""One KKT point: a state of one mesh with its multipliers, and the KKT system there.

The KKT conditions of the solver's problem (:mod:`lisfem.assembly.problem`: Lagrangian
``L = E - nu_b . (V - V0) - nu_c . g``) at a state ``C`` (:attr:`lisfem.model.scene.Scene.state`
rows) with multipliers

    nu_b   (B,)  of the global constraints (bodies' volumes first), ``Problem.body_names``
                 order; for a body its pressure (energy per volume)
    nu_c   (m + k + w,)  of the level-set rows (``Problem.m``), then the equal-edge rows
                 (:class:`lisfem.solver.equal_edges.EqualEdges`, ``k``), then the active walls
                 (:class:`lisfem.solver.walls.WallActiveSet`, ``w``; their contact forces)

are ``grad L = 0``, ``g = 0`` (every row of ``nu_c``) and ``V = V0``. A :class:`KKTPoint` holds
the problem, the state and the multipliers (given, or least squares, exact at a KKT point),
the linearisation with the solver's rows appended (:meth:`linearization`), the residual of
these conditions (:meth:`residual`), the reduced Hessian's smallest eigenvalue, and the
factorised KKT matrix ``K = [[H, C^T, J^T], [C, 0, 0], [J, 0, 0]]``
(:class:`lisfem.solver.bordered.BorderedKKT`, factored on first use) for new right-hand sides
(:meth:`solve`). Sensitivities (:mod:`lisfem.solver.sensitivity`, at a converged solution) and
pseudo-arclength continuation (:mod:`lisfem.studies.arclength`, at every branch point) use it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["KKTPoint", "solution_constraints"]


class KKTPoint:
    """The KKT conditions at ``state`` of ``prob``'s mesh (see the module docstring).

    ``equal_edges``: the :class:`~lisfem.solver.equal_edges.EqualEdges` rows (their ``k``
    multipliers follow the level sets' in ``nu_c``); ``walls``: a
    :class:`~lisfem.solver.walls.WallActiveSet` whose active pairs are held (None: no wall
    rows). ``nu_b``/``nu_c`` None: least-squares multipliers (minimise ``|grad L|``), and the
    walls' ``mu`` set from them.
    """

    def __init__(self, prob, state, *, equal_edges, walls=None, nu_b=None, nu_c=None):
        self.prob = prob
        self.state = np.asarray(state, dtype=float)
        self.equal_edges = equal_edges
        self.walls = walls
        #: the fixed rows of ``nu_c``: level sets, then equal edges (the walls' follow)
        self.m_fixed = prob.m + equal_edges.k
        if nu_b is None or nu_c is None:
            nu_b, nu_c = self._least_squares()
            if walls is not None:
                walls.mu[walls.active] = nu_c[self.m_fixed:]
        self.nu_b = np.asarray(nu_b, dtype=float)
        self.nu_c = np.asarray(nu_c, dtype=float)
        self._lin = None
        self._kkt = None
        self._min_eig = ()

    def _least_squares(self):
        from lisfem.solver.kkt_step import initial_multipliers, projector
        prob, C = self.prob, self.state
        lin0 = self.equal_edges.augment(
            prob.linearize(C, np.zeros(len(prob.targets)), np.zeros(prob.m)), C,
            np.zeros(self.equal_edges.k))
        if self.walls is not None:
            lin0 = self.walls.augment(lin0, C)
        return initial_multipliers(lin0, projector(lin0))

    @property
    def mu(self) -> np.ndarray:
        """The active walls' multipliers (contact forces), in active order."""
        return self.nu_c[self.m_fixed:]

    @property
    def n(self) -> int:
        """The number of unknowns (``Problem.n``)."""
        return self.prob.n

    def linearization(self, prob=None, state=None):
        """The :class:`~lisfem.assembly.problem.Linearization` at this state and multipliers,
        with the equal-edge and active-wall rows appended; ``prob``: another Problem of the
        same mesh (other physical data; its walls with this point's active set and forces);
        ``state``: this state with its fixed vertices moved (other data, same free values)."""
        if prob is None and state is None:
            if self._lin is None:
                self._lin = self._linearize(self.prob, self.walls)
            return self._lin
        prob = self.prob if prob is None else prob
        C = self.state if state is None else np.asarray(state, dtype=float)
        walls = None
        if self.walls is not None:
            from lisfem.solver.walls import WallActiveSet
            walls = WallActiveSet(prob, self.walls.scale, C)
            walls.active[:] = self.walls.active
            walls.mu[walls.active] = self.mu
        return self._linearize(prob, walls, C)

    def _linearize(self, prob, walls, C=None):
        C = self.state if C is None else C
        m = self.prob.m
        lin = self.equal_edges.augment(prob.linearize(C, self.nu_b, self.nu_c[:m]), C,
                                       self.nu_c[m:self.m_fixed])
        return walls.augment(lin, C) if walls is not None else lin

    @property
    def lin(self):
        """:meth:`linearization` of this point's own problem."""
        return self.linearization()

    def lagrangian_gradient(self, lin=None) -> np.ndarray:
        """``grad L = grad E - J_V^T nu_b - J_c^T nu_c`` (n,), of ``lin`` (default
        :attr:`lin`)."""
        lin = self.lin if lin is None else lin
        return lin.grad - lin.volume_jac.T @ self.nu_b - lin.cons_jac.T @ self.nu_c

    def residual(self, prob=None, targets=None, state=None):
        """``(F, lagrangian, energy)``: the KKT residual ``F = [grad L; g; V - V0]`` (the order
        of :meth:`solve`'s right-hand side) of ``prob`` (default this point's; same mesh) at
        this state and these multipliers, the Lagrangian and the energy. ``targets``: ``V0``
        (default ``prob.targets``); ``state``: this state with its fixed vertices moved."""
        prob = self.prob if prob is None else prob
        lin = self.linearization(None if prob is self.prob else prob, state)
        cvol = lin.volumes - (prob.targets if targets is None else targets)
        F = np.r_[self.lagrangian_gradient(lin), lin.cons, cvol]
        lag = lin.energy - self.nu_b @ cvol - self.nu_c @ lin.cons
        return F, float(lag), float(lin.energy)

    @property
    def min_eigenvalue(self):
        """The smallest eigenvalue of the reduced Hessian (on the constraints' tangent space,
        :func:`lisfem.solver.stability.reduced_min_eigenvalue`; None if it cannot be
        computed)."""
        if self._min_eig == ():
            from lisfem.solver.stability import reduced_min_eigenvalue
            self._min_eig = reduced_min_eigenvalue(self.lin)
        return self._min_eig

    @property
    def kkt(self):
        """The factorised KKT matrix (:class:`~lisfem.solver.bordered.BorderedKKT`), factored
        on first use; raises :class:`~lisfem.solver.bordered.SingularKKT`."""
        if self._kkt is None:
            from lisfem.solver.bordered import BorderedKKT
            lin = self.lin
            self._kkt = BorderedKKT(lin.hess, lin.cons_jac, lin.volume_jac)
        return self._kkt

    def solve(self, dF):
        """``(dX, d nu_c, d nu_b)`` of ``K dz = -dF`` (one back-substitution; ``dF`` in
        :meth:`residual`'s order): the first-order change of the KKT point when the residual
        moves by ``dF``."""
        z = self.kkt.solve(-np.asarray(dF, dtype=float))
        n, mc = self.n, len(self.nu_c)
        return z[:n], -z[n:n + mc], -z[n + mc:]


def solution_constraints(solution, spacing: bool | None = None):
    """``(prob, equal_edges, walls, (L, F))`` of a converged solution: its Problem, the
    equal-edge rows as its solve used them (``spacing`` None: its last attempt's), the walls
    holding the vertices of its contacts, and the length and force scales
    (:func:`lisfem.solver.kkt_step.scales`)."""
    from lisfem.assembly.problem import Problem
    from lisfem.solver.equal_edges import EqualEdges
    from lisfem.solver.kkt_step import scales
    from lisfem.solver.walls import WallActiveSet

    if spacing is None:
        tries = getattr(solution, "attempts", ()) or ()
        spacing = bool(tries[-1].get("spacing", True)) if tries else True
    scene = solution.scene
    prob = Problem(scene)
    C = np.asarray(scene.state, dtype=float)
    L, F, _ = scales(scene)
    held = {c["vertex"] for c in solution.contacts}
    walls = WallActiveSet(prob, L, C)
    walls.active[:] = np.isin(prob.wall_vertex, list(held)) & walls.movable
    return prob, EqualEdges(prob, enabled=spacing), walls, (L, F)
