"""Surface Evolver's session: the state the command language acts on, as lisfem operations.

:func:`lisfem.evolver.execute` runs parsed ``.fe`` commands against an engine; :class:`Engine` is
lisfem's real one. It holds the current :class:`~lisfem.model.scene.Scene` (scenes are immutable; every
operation replaces it) and the last pressures, and maps the commands onto lisfem:

``g n``
    **lisfem uses Newton's method for** ``g``: up to ``n`` Newton/KKT iterations on the current
    mesh, stopping early at convergence, with the default solve's safeguards
    (:func:`lisfem.solver.newton`: the line search on the l1 merit, the walls' active set, the
    Levenberg shift, the stability check), on Surface Evolver's discrete problem: every
    coordinate free (SE's ``hessian_normal off``). If that does not converge, the equal-edge
    rows of the default solve (:class:`~lisfem.solver.equal_edges.EqualEdges`) take over from the
    same start (far from equilibrium free coordinates can stall, vertices sliding along the
    curve); once those converge, the free-coordinate Newton polishes from there (up to the
    solver's own iteration limit), and if that polish fails the equal-edge equilibrium stands
    (the default solve's discretisation; a warning in the solution says so). If neither
    converges, the run that got further (lower scaled residual) is kept. A free run that hits
    ``n`` while taking full Newton steps (its last two) is finished instead, up to the solver's
    own iteration limit. Surface Evolver's ``g`` is a gradient-descent step, so ``g 10``
    in lisfem usually reaches the discrete equilibrium that takes Surface Evolver hundreds of
    steps.
``hessian``
    One such Newton step (``g 1``); near the solution a full Newton step.
``hessian_seek [s]``
    The same (lisfem's Newton step always has a line search; ``s`` is ignored).
``r``, ``l len``, ``t len``, ``V``
    :func:`lisfem.mesh.split_edges` (every edge but ``NO_REFINE`` ones, index-stable, the new
    vertex inheriting its edge's ``FIXED`` flag and constraints, on the local circle for a plain
    edge, on the constraint for a constrained one), :func:`lisfem.mesh.refine_long` (split every
    edge longer than ``len`` once), :func:`lisfem.mesh.delete_short` (delete edges shorter than
    ``len`` by merging a plain end vertex into the other end) and
    :func:`lisfem.mesh.average_vertices` (tangential vertex averaging; Surface Evolver's ``V``
    also smooths normally).
``u``
    A no-op (equiangulation is inoperative in the string model, as in Surface Evolver).
``v``, ``print``, ``printf``, ``list quantities``
    Volumes, targets and pressures, and the named quantities' values, targets and pressures
    (:meth:`Engine.quantities`; the executor prints them).

Whether the final state is an equilibrium: :meth:`Engine.not_equilibrium` (None, or why not:
the last solve did not converge, the mesh or a target changed after it, or no solve ran); the
CLI exits 3 on it (docs/datafiles.md, "What a command script's exit code means").

Pressures are the Lagrange multipliers of the last Newton solve (``P = dE*/dV``, Surface
Evolver's convention); 0 before the first one, as Surface Evolver reports.

The per-edge attributes the reader records (``Scene.edge_constraints``, ``edge_fixed``,
``edge_no_refine``) are carried by every mesh operation, these and the solver's coarse-to-fine
levels alike (:mod:`lisfem.mesh`).
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

# the mesh operations by their modules (the engine holds no second stack of them)
from lisfem.mesh import operations, resampling, topology
from lisfem.model.scene import Scene

log = logging.getLogger(__name__)


def _full_steps(sol, last: int = 2) -> bool:
    """Were the last ``last`` steps of the Newton run full ones (alpha 1, no restoration),
    i.e. was it converging quadratically when it hit its iteration limit?"""
    steps = [h.get("step") for h in sol.history if "step" in h][-last:]
    return sol.status == 1 and len(steps) == last and all(a == 1.0 for a in steps)


# --- the engine -----------------------------------------------------------------------------

def state_verdict(sol, changed_by, last_solve) -> str | None:
    """Why a command script's state is not a converged equilibrium (None if it is), for either
    model's engine: no solve ran (``sol`` None), the mesh or a target changed after the last
    solve (``changed_by`` names the operation), or the last solve (``last_solve``, its command)
    did not converge (its message and residual)."""
    if sol is None:
        return ("no solve ran (g, hessian or hessian_seek): the state is the file's start"
                if changed_by is None else
                f"no solve ran (g, hessian or hessian_seek) after {changed_by}")
    if changed_by is not None:
        return (f"the state changed ({changed_by}) after the last solve"
                f"{f' ({last_solve})' if last_solve else ''}")
    if not sol.success:
        what = f"the last solve ({last_solve})" if last_solve else "the solve"
        return f"{what} did not converge: {sol.message} (residual {sol.residual:.2e})"
    return None


class Engine:
    """Surface Evolver's commands on a lisfem scene (see the module docstring).

    ``scene``      the current mesh (replaced by every operation)
    ``pressures``  body name -> pressure of the last solve (0 before any)
    ``solution``   the last :class:`~lisfem.solver.Solution` (None before any solve)
    ``nit``        Newton iterations done so far
    ``estimate``   the :class:`~lisfem.accuracy.ErrorEstimate` of the last
                   :meth:`solve_with_error` (None after any other operation)
    ``progress``   optional callable ``progress(text)`` told about each operation (the CLI's
                   terminal display)
    ``options``    the :class:`lisfem.solver.SolverOptions` of every solve (``g`` and
                   ``hessian`` take its tolerances, with SE's free coordinates)
    """

    def __init__(self, scene: Scene, *, progress=None, options=None):
        from lisfem.solver.options import SolverOptions
        self.options = SolverOptions.resolve(options)
        self.scene = scene
        self.pressures = {b.name: (0.0 if b.pressure is None else float(b.pressure))
                          for b in scene.bodies}
        self.solution = None
        self.estimate = None
        self.nit = 0
        self.progress = progress
        self.toggles: dict = {}
        self.parameters: dict = {}
        self._values = None
        self.last_solve = None       # the command of the last solve ("g 20", "hessian", ...)
        self.verdict = None          # judge_final_state(): why the final state is off equilibrium
        self.changed_by = None       # the operation that changed the state after it (or None)

    # -- state ------------------------------------------------------------------------------
    def _set_scene(self, scene: Scene, by: str | None = "a mesh operation"):
        self.scene = scene
        self.estimate = None
        self._values = None
        if by is not None:
            self.changed_by = by

    def _tell(self, text: str):
        log.debug(text)
        if self.progress is not None:
            self.progress(text)

    def _evaluate(self):
        if self._values is None:
            from lisfem.assembly.problem import evaluate
            self._values = evaluate(self.scene)
        return self._values

    def _adopt(self, sol):
        self.solution = sol
        self.estimate = None
        self.nit += sol.nit
        self.pressures.update({k: float(v) for k, v in sol.pressures.items()})
        self._set_scene(sol.scene, by=None)
        self.changed_by = None
        self._values = (float(sol.energy), dict(sol.volumes))
        if not sol.success and sol.status != 1:   # 1 = iteration limit: normal for "g n"
            log.warning("Newton iterations stopped: %s", sol.message)

    def judge_final_state(self) -> str | None:
        """The end of a command script: :meth:`not_equilibrium`, kept in ``self.verdict``; if
        the state changed after a converged solve, ``self.solution`` is marked as no longer
        describing it (``success`` False, status ``STATE_CHANGED``, the reason in its message;
        its residual and levels stay those of the last solve), so the summary and the JSON do
        not report a converged state. Returns the verdict."""
        from dataclasses import replace as _replace
        from lisfem.solver.status import STATE_CHANGED
        self.verdict = why = self.not_equilibrium()
        sol = self.solution
        if why and sol is not None and sol.success:
            self.solution = _replace(sol, success=False, status=STATE_CHANGED,
                                     message=f"not an equilibrium: {why} (the residual is the "
                                             f"last solve's)")
        return why

    def not_equilibrium(self) -> str | None:
        """Why the current state is not a converged equilibrium (None if it is): no solve ran,
        the last solve did not converge (its message and residual), or the mesh or a target
        changed after it (naming the operation). A command script's final state is judged by
        this, whatever its ``g n`` steps did on the way."""
        return state_verdict(self.solution, self.changed_by, self.last_solve)

    # -- protocol -------------------------------------------------------------------------
    def iterate(self, n: int = 1, what: str | None = None):
        """``g n``: up to ``n`` safeguarded Newton iterations (see the module docstring)."""
        if n <= 0 or not self.scene.n_vertices:
            return
        from lisfem.solver.driver import newton
        self.last_solve = what or f"g {n}"
        self._tell(f"{self.last_solve}: Newton on {self.scene.n_vertices} vertices")
        opts = self.options.replace(max_iter=int(n), spacing=False)
        start, seed = self.scene, self._seed()
        sol = newton(start, pressures=seed, options=opts)     # SE's discrete problem
        done = 0
        if not sol.success and _full_steps(sol):
            # it stopped at n while taking full Newton steps (quadratic convergence): finish
            # it with the solver's own iteration limit rather than switch problems
            done += sol.nit
            more = newton(sol.scene, pressures=dict(sol.pressures),
                          options=self.options.replace(spacing=False))
            if more.success:
                sol = more
            else:
                done += more.nit - sol.nit      # sol.nit is counted below
        if not sol.success and self.options.spacing:
            # the safeguard: the default solve's equal-edge rows from the same start
            done += sol.nit
            free, sol = sol, newton(start, pressures=seed, options=opts.replace(
                spacing=True, check_stability=False))
            if sol.success:
                # then every coordinate free from that equilibrium, with the solver's own
                # iteration limit (it completes a converged solve; with n it could stop
                # short, and the next "hessian" would step back and stop short again); if
                # that polish fails, the equal-edge equilibrium stands (the default solve's)
                eq = sol
                done += eq.nit
                sol = newton(eq.scene, pressures=dict(eq.pressures),
                             options=self.options.replace(spacing=False))
                if not sol.success:
                    log.info("%s: the free-coordinate polish of the equal-edge equilibrium "
                             "failed (%s); the equal-edge equilibrium stands", self.last_solve,
                             sol.message)
                    done += sol.nit
                    sol = newton(eq.scene, pressures=dict(eq.pressures),
                                 options=self.options.replace(spacing=True))
                    sol = replace(sol, warnings=sol.warnings + (
                        "the free-coordinate Newton (Surface Evolver's discrete problem) did "
                        "not converge: this is the equilibrium with equal edges on each chain "
                        "(the default solve's discretisation)",))
            elif free.residual <= sol.residual:
                done += sol.nit
                sol = free          # neither converged: the run that got further
                done -= sol.nit
            log.info("%s: free-coordinate Newton stopped (%s, residual %.2e); with the "
                     "equal-edge rows: %s", self.last_solve, free.message, free.residual,
                     sol.message)
        self._adopt(sol)
        self.nit += done                        # the iterations of the runs not adopted

    def _seed(self):
        return None if self.solution is None else dict(self.pressures)

    def hessian(self):
        """``hessian``: one Newton step."""
        self.iterate(1, "hessian")

    def hessian_seek(self, scale=None):
        """``hessian_seek``: one Newton step with a line search (lisfem's step always has one)."""
        self.iterate(1, "hessian_seek")

    def refine(self):
        self._tell("r")
        self._set_scene(operations.split_edges(self.scene), "r")

    def refine_long(self, length: float):
        self._set_scene(operations.refine_long(self.scene, length), f"l {length:g}")

    def delete_short(self, length: float):
        self._set_scene(operations.delete_short(self.scene, length), f"t {length:g}")

    def average(self):
        self._set_scene(operations.average_vertices(self.scene), "V")

    def equiangulate(self):
        """``u``: inoperative in the string model."""

    def recalc(self):
        self._values = None

    def toggle(self, name, state):
        self.toggles[name] = state
        log.info("toggle %s %s has no effect in lisfem", name, "on" if state else "off")

    def set_parameter(self, name, value):
        self.parameters[name] = value

    @property
    def total_energy(self) -> float:
        return float(self._evaluate()[0])

    @property
    def vertex_count(self) -> int:
        return self.scene.n_vertices

    @property
    def edge_count(self) -> int:
        return self.scene.n_edges

    @property
    def total_length(self) -> float:
        V = np.asarray(self.scene.vertices)
        E = self.scene.edges
        return float(np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1).sum())

    def volume(self, body: str) -> float:
        return float(self._evaluate()[1][body])

    def pressure(self, body: str) -> float:
        return float(self.pressures.get(body, 0.0))

    def target(self, body: str) -> float | None:
        """The body's target volume (None for a body with a prescribed pressure)."""
        b = self.scene.body(body)
        return None if b.pressure is not None else float(b.target)

    def set_target(self, body: str, value: float):
        """``set body[n] target v``: a prescribed-pressure body becomes a fixed-volume one."""
        b = self.scene.body(body)
        if b.pressure is not None:
            self._set_scene(replace(self.scene, bodies=tuple(
                replace(x, pressure=None) if x.name == body else x for x in self.scene.bodies)),
                f"a new target of {body}")
        self._set_scene(self.scene.with_targets({body: float(value)}), f"a new target of {body}")

    def quantities(self) -> dict:
        """The named quantities of the datafile (:func:`lisfem.evolver.quantity_terms.quantity_values`):
        name -> ``{"kind", "value", "target", "pressure", "modulus"}``; {} without any."""
        specs = self.scene.metadata.get("quantities")
        if not specs:
            return {}
        from lisfem.evolver.quantity_terms import quantity_values
        return quantity_values(specs, self.scene, self.pressures)

    def set_quantity_target(self, name: str, value: float):
        """``set quantity name target v``: a FIXED area quantity's body gets ``v / modulus``."""
        sp = self.scene.metadata["quantities"][name]
        if sp.kind != "fixed" or sp.body is None:
            raise ValueError(f"quantity {name!r} is not a FIXED quantity")
        self.set_target(sp.body, float(value) / sp.modulus)
        specs = dict(self.scene.metadata["quantities"])
        specs[name] = replace(sp, target=float(value))
        self._set_scene(replace(self.scene, metadata=dict(self.scene.metadata,
                                                           quantities=specs)),
                        f"a new target of quantity {name}")

    # -- lisfem's default ---------------------------------------------------------------------
    def refine_to(self, resolution: int):
        """Refine (on circles) every refinable chain to at least ``resolution`` edges.

        Chains whose edges carry (two-sided) constraints, ``FIXED`` or ``NO_REFINE`` are left
        alone, so their attributes never need inheriting (walls are inherited); each step at
        most doubles a chain (longest edges first).
        """
        sc = self.scene
        while True:
            counts, grow = [], False
            for ch, ok in zip(topology.chains(sc), resampling.refinable_chains(sc)):
                ne = len(ch.edges)
                target = min(2 * ne, max(ne, int(resolution))) if ok else ne
                grow |= target > ne
                counts.append(target)
            if not grow:
                break
            try:
                sc = resampling.refine(sc, counts)
            except ValueError as exc:     # e.g. a curved edge's new vertex at a negative radius
                from lisfem.model.validation import InputError
                raise InputError(
                    f"the curves cannot be refined to {int(resolution)} edges: {exc} (the new "
                    f"vertices follow the curve through the datafile's vertices, which leaves "
                    f"the allowed region there; give a closer initial shape)") from None
        self._set_scene(sc, f"a refinement to {resolution} edges per curve")

    def solve(self, *, resolution: int | None = None, **kw):
        """lisfem's default: refine to ``resolution`` edges per chain (if given), then minimise
        coarse to fine (:func:`lisfem.solver.minimize`, which retries from a finer coarse level
        by itself if a level fails) on that mesh."""
        from lisfem.solver.driver import minimize
        if resolution:
            self.refine_to(resolution)
        before = self.scene
        self._tell(f"solving coarse to fine, {before.n_vertices} vertices")
        sol = minimize(before, **dict(dict(options=self.options), **kw))
        self.solution = None
        self.last_solve = "the default solve"
        self._adopt(sol)
        return sol

    def set_element(self, element: str):
        """Convert the curves to the element ``element`` (``"linear"``, ``"arc"``), same
        edges per curve (:func:`lisfem.mesh.with_element`)."""
        from lisfem.mesh.resampling import chain_edge_counts, with_element
        self._set_scene(with_element(self.scene, element, chain_edge_counts(self.scene)),
                        f"the conversion to element {element}")

    def solve_with_error(self, *, resolution: int | None = None, accuracy=None,
                         element: str | None = None, **kw):
        """:meth:`solve` with error estimates (:func:`lisfem.accuracy.solve_with_error`):
        refine to ``resolution`` (if given), then solve coarse to fine and, with ``accuracy``,
        keep doubling until the estimated errors meet it; with ``accuracy`` and no
        ``element`` the cheapest element for it (:mod:`lisfem.accuracy.element_choice`). The estimate
        is kept in ``self.estimate``; returns it."""
        from lisfem.accuracy.element_choice import solve_with_element as solve_with_error
        if element is not None:
            self.set_element(element)
        if resolution:
            self.refine_to(resolution)
        self._tell(f"solving coarse to fine, {self.scene.n_vertices} vertices"
                   + (f", accuracy {accuracy:g}" if isinstance(accuracy, float) else ""))
        est = solve_with_error(self.scene, accuracy=accuracy, element=element,
                               **dict(dict(options=self.options), **kw))
        self.solution = None
        self.last_solve = "the default solve"
        self._adopt(est.solution)
        self.estimate = est
        return est
