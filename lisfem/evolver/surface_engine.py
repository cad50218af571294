"""Surface Evolver's session on a :class:`~lisfem.model.surface.Surface`: the engine the
interpreter (:mod:`lisfem.evolver.interpreter`) runs a SOAPFILM file's command scripts on.

The surface model's counterpart of :mod:`lisfem.evolver.engine` (the string model's), with the
same protocol and the same exit rule:

* ``g n``: up to ``n`` Newton iterations of :func:`lisfem.solver.surface_driver.newton` (its
  safeguards: the vanishing tangential shift, the step bound and line search), from the current
  vertices and the last pressures; the state is kept whether or not they converged. A run that
  hits ``n`` while taking full Newton steps (its last two) is finished with the solver's own
  iteration limit (the string model's rule: Surface Evolver's ``g`` is a gradient step, so its
  scripts' ``g 5`` and ``hessian`` counts are no Newton budget).
  ``hessian`` and ``hessian_seek`` are one such iteration (lisfem's Newton step is already a
  full Hessian step with a line search); ``hessian_normal`` is accepted as a toggle without
  effect (noted);
* ``r`` (:func:`lisfem.mesh.triangles.refine`), ``refine edges where on_constraint N`` (the
  edges on constraint N only), ``u`` (``equiangulate``), ``V`` (``average_vertices``),
  ``t L`` (``delete_short_edges``), ``w A`` (``remove_thin_facets``): mesh operations; each
  marks the state as changed since the last solve;
* ``name := value`` on a file PARAMETER rebuilds the constraints' formulas and integrands with
  the new value (the file read again with it; the mesh kept), as Surface Evolver recomputes them,
  and the parametric boundaries: each boundary vertex moves to its curve's new point at its
  parameter (:func:`place_on_boundaries`; cat.fe's ``rmax := 1; zmax := 0.55; recalc``);
  ``gravity off`` (``on``) sets the gravity constant to 0 (back to the last one set) and
  ``G v`` to ``v`` (``v = 0``: off), and each rebuilds the constraints' integrands and the named
  quantities' with ``G`` at that value, as Surface Evolver does
  (:func:`~lisfem.evolver.soapfilm.surface_with`; a PARAMETER assignment rebuilds them at the
  current ``G``);
* ``conj_grad`` (a toggle of Surface Evolver's gradient method) has no effect: lisfem's ``g``
  is already Newton's method, as with ``hessian_normal``.

:meth:`SurfaceEngine.judge_final_state` is the string model's rule: a script's final state is
reported as converged only if its last solve converged and nothing changed after it.
"""

from __future__ import annotations

import logging
import re
from dataclasses import replace

import numpy as np

from lisfem.evolver.errors import FeError

log = logging.getLogger("lisfem.cli")

__all__ = ["SurfaceEngine", "fresh_quantities", "place_on_boundaries"]

#: toggles accepted on a surface without effect in lisfem (noted)
NO_EFFECT = frozenset({"hessian_normal", "autorecalc", "gv_binary", "metric_conversion",
                       "autodisplay", "quiet", "conj_grad", "check_increase"})


def _full_steps(sol, last: int = 2) -> bool:
    """Did the run stop at its iteration limit after ``last`` full Newton steps (alpha 1)?
    (Each history record holds the step taken from its iterate; the final record none.)"""
    from lisfem.solver.status import MAX_ITER
    steps = [h.get("step") for h in sol.history[:-1]][-last:]
    return sol.status == MAX_ITER and len(steps) == last and all(a == 1.0 for a in steps)


def place_on_boundaries(surface) -> np.ndarray:
    """The vertices with each boundary vertex moved to its curve's point at its parameter (the
    curves after a PARAMETER changed: Surface Evolver's ``recalc``)."""
    x = np.array(surface.vertices, dtype=np.float64)
    for v in np.flatnonzero(surface.vertex_boundary >= 0).tolist():
        x[v] = surface.boundaries[int(surface.vertex_boundary[v])].point(
            surface.vertex_parameter[v])
    if not np.all(np.isfinite(x)):
        v = int(np.flatnonzero(~np.all(np.isfinite(x), axis=1))[0])
        raise FeError(f"vertex {v}: its boundary is not finite at its parameter "
                      f"{surface.vertex_parameter[v]:g}", surface.metadata.get("source", ""), 0, 0)
    return x


class SurfaceEngine:
    """The session: ``surface`` (the current state), ``solution`` (the last solve's
    :class:`~lisfem.solver.solution.SurfaceSolution`, None before any), ``changed_by`` (the
    operation that changed the state after it), ``notes``."""

    model_name = "surface"

    def __init__(self, model, surface, options=None):
        self.model = model
        self.surface = surface
        self.options = options
        self.parameters = dict(model.parameters)
        self.gravity_constant = float(surface.gravity)   # what ``gravity on`` restores
        self.solution = None
        self.changed_by = None
        self.last_solve = None
        self.verdict = None
        self.by_commands = True
        self.notes: list = []
        self.nit = 0

    # -- solves -------------------------------------------------------------------------------
    def _newton(self, n: int, what: str):
        from lisfem.solver import surface_driver
        if n <= 0:
            return
        # the last solve's pressures start the multipliers (least squares without one)
        pressures = dict(self.solution.pressures) if self.solution is not None else None
        if pressures is not None:
            names = {b.name for b in self.surface.bodies
                     if b.pressure is None and b.target is not None} | _row_terms(self.surface)
            pressures = {k: v for k, v in pressures.items() if k in names}
            if set(pressures) != names:
                pressures = None
        sol = surface_driver.newton(self.surface, options=self.options, pressures=pressures,
                                    max_iter=n)
        if _full_steps(sol):
            # stopped at n while taking full Newton steps (converging quadratically): finished
            # with the solver's own iteration limit, as the string model's engine does
            self.nit += int(sol.nit)
            more = surface_driver.newton(sol.scene, options=self.options,
                                         pressures=dict(sol.pressures) or None)
            if more.success or more.residual < sol.residual:
                sol = more
            else:
                self.nit -= int(sol.nit)
        self.surface = sol.scene
        self.solution = sol
        self.nit += int(sol.nit)
        self.changed_by = None
        self.last_solve = what
        log.info("%s: %s, energy %.12g, residual %.2e", what, sol.message, sol.energy,
                 sol.residual)

    def iterate(self, n: int = 1):
        self._newton(int(n), f"g {int(n)}")

    def hessian(self):
        self._newton(1, "hessian")

    def hessian_seek(self, *_step):
        self._newton(1, "hessian_seek")

    # -- mesh operations ----------------------------------------------------------------------
    def _changed(self, surface, what):
        self.surface = surface
        self.changed_by = what

    def refine(self):
        from lisfem.mesh.triangles import refine
        self._changed(refine(self.surface), "r")

    def refine_edges_on_constraint(self, key, line=0, col=0):
        """``refine edges where on_constraint N``: split the edges that list constraint N."""
        from lisfem.mesh.triangles import refine
        ids = self.model.constraint_ids
        k = ids.get(key, ids.get(str(key).lower()))
        if k is None:
            try:
                k = ids.get(int(float(key)))
            except ValueError:
                k = None
        if k is None:
            raise FeError(f"refine edges where on_constraint {key}: no constraint {key} "
                          f"(known: {', '.join(map(str, ids))})", self.model.source, line, col)
        mask = np.array([k in cs for cs in self.surface.edge_constraints], bool)
        self._changed(refine(self.surface, edges=mask), f"refine edges on constraint {key}")

    def equiangulate(self):
        from lisfem.mesh.triangles import equiangulate
        s, count = equiangulate(self.surface)
        if count:
            self._changed(s, "u")

    def average(self):
        from lisfem.mesh.triangles import average_vertices
        self._changed(average_vertices(self.surface), "V")

    def delete_short(self, length):
        from lisfem.mesh.triangles import delete_short_edges
        s, count = delete_short_edges(self.surface, float(length))
        if count:
            self._changed(s, f"t {length:g}")

    def remove_thin(self, area):
        from lisfem.mesh.triangles import remove_thin_facets
        s, count = remove_thin_facets(self.surface, float(area))
        if count:
            self._changed(s, f"w {area:g}")

    def refine_long(self, length):
        raise FeError("'l' (refine long edges) is not supported on a surface yet",
                      self.model.source, 0, 0)

    # -- parameters and toggles ---------------------------------------------------------------
    def set_parameter(self, name, value):
        if name not in self.parameters or self.parameters[name] == float(value):
            return
        from lisfem.evolver.soapfilm import surface_with
        self.parameters[name] = float(value)
        # the file again at the new values, G at the session's gravity constant (not the
        # file's: after ``gravity off`` it stays 0 in the integrands, as in Surface Evolver)
        again = surface_with(self.model.source, self.parameters, self.surface.gravity)
        s = replace(self.surface, constraints=again.constraints, boundaries=again.boundaries,
                    terms=fresh_quantities(self.surface.terms, again.terms))
        if s.boundaries:
            s = s.with_vertices(place_on_boundaries(s))
        self._changed(s, f"{name} := {float(value):g}")

    def conjugate_gradient_toggle(self, line=0):
        """``U``: Surface Evolver's conjugate-gradient toggle (its gradient method; lisfem's
        ``g`` is Newton): accepted without effect, noted."""
        self.notes.append(f"line {line}: U (conjugate gradient toggle, no effect in lisfem)")

    def toggle(self, name, state):
        if name in NO_EFFECT:
            self.notes.append(f"{name} {'on' if state else 'off'} (no effect in lisfem)")
            return
        if name == "gravity":
            self._regravitate(self.gravity_constant if state else 0.0,
                              f"gravity {'on' if state else 'off'}")
            return
        raise FeError(f"toggle {name!r} is not supported on a surface", self.model.source, 0, 0)

    def set_gravity(self, value):
        """``G v``: the gravity constant set to ``v`` (Surface Evolver 2.70: gravity on with
        that constant; ``G 0`` turns it off, and ``gravity on`` then keeps 0, measured)."""
        self.gravity_constant = float(value)
        self._regravitate(self.gravity_constant, f"G {float(value):g}")

    def _regravitate(self, g: float, what: str):
        """The gravity constant ``g`` on the bodies and as ``G`` in every integrand (the
        constraints' and the named quantities', :func:`~lisfem.evolver.soapfilm.surface_with`),
        as in Surface Evolver."""
        if g == self.surface.gravity:
            return
        from lisfem.evolver.soapfilm import surface_with
        again = surface_with(self.model.source, self.parameters, g)
        terms = fresh_quantities(self.surface.terms, again.terms, keep_targets=True)
        self._changed(replace(self.surface, gravity=g, constraints=again.constraints,
                              terms=terms), what)

    # -- values -------------------------------------------------------------------------------
    @property
    def total_energy(self) -> float:
        from lisfem.model import surface_integrals
        return surface_integrals.energy(self.surface)

    @property
    def g(self) -> float:
        """``G`` in a command's expression: the gravity constant in effect (0 after
        ``gravity off``, as Surface Evolver prints it)."""
        return float(self.surface.gravity)

    @property
    def total_area(self) -> float:
        return float(self.surface.total_area())

    def _body(self, name):
        for j, b in enumerate(self.surface.bodies):
            if b.name == name:
                return j, b
        raise KeyError(name)

    def volume(self, name) -> float:
        from lisfem.model import surface_integrals
        return float(surface_integrals.body_volumes(self.surface)[self._body(name)[0]])

    def target(self, name):
        return self._body(name)[1].target

    def pressure(self, name) -> float:
        if self.solution is None:
            return 0.0
        return float(self.solution.pressures.get(name, 0.0))

    def set_target(self, name, value):
        j, b = self._body(name)
        bodies = list(self.surface.bodies)
        bodies[j] = replace(b, target=float(value))
        self._changed(replace(self.surface, bodies=tuple(bodies)), f"{name} target")

    def quantities(self) -> dict:
        """The named quantities (``name.value``, ``name.pressure``, ``list quantities``):
        name -> ``{"kind", "value", "target", "pressure", "modulus"}``, the value at the
        current vertices, the pressure (a FIXED one's multiplier) from the last solve; {}
        without any."""
        from lisfem.model.surface_quantities import quantities
        out = {}
        for q in quantities(self.surface):
            pressure = None
            if q.kind == "fixed":
                pressure = self.pressure(q.name)
            out[q.name] = {"kind": q.kind, "value": q.value(self.surface), "target": q.target,
                           "pressure": pressure, "modulus": q.modulus}
        return out

    def set_quantity_target(self, name, value):
        """``set quantity name target v`` (``name.target := v``): a FIXED quantity's target."""
        from lisfem.model.surface_quantities import SurfaceQuantity
        terms = tuple(replace(t, target=float(value)) if isinstance(t, SurfaceQuantity)
                      and t.name == name else t for t in self.surface.terms)
        self._changed(replace(self.surface, terms=terms), f"a new target of quantity {name}")

    # -- the exit rule ------------------------------------------------------------------------
    def not_equilibrium(self):
        """Why the current state is not a converged equilibrium (None if it is): the string
        model's rule and words (:func:`lisfem.evolver.engine.state_verdict`)."""
        from lisfem.evolver.engine import state_verdict
        return state_verdict(self.solution, self.changed_by, self.last_solve)

    def judge_final_state(self):
        """:meth:`not_equilibrium`, kept in ``verdict``; the solution is marked not converged
        when the state changed after it (the string model's rule)."""
        from lisfem.solver.status import STATE_CHANGED
        self.verdict = why = self.not_equilibrium()
        if why and self.solution is not None and self.solution.success:
            self.solution = replace(self.solution, success=False, status=STATE_CHANGED,
                                    message=f"not an equilibrium: {why}")
        return why


def fresh_quantities(terms, fresh, keep_targets: bool = False) -> tuple:
    """``terms`` with each named quantity replaced by the one of the re-read file ``fresh``
    (its integrands, target and moduli at the new PARAMETER values; the facets' interface
    labels are the file's, so its attachments still hold). ``keep_targets``: each FIXED
    quantity keeps its current target (a change of ``G`` only: a script's ``set quantity
    ... target`` stands)."""
    from lisfem.model.surface_quantities import SurfaceQuantity
    by_name = {t.name: t for t in fresh if isinstance(t, SurfaceQuantity)}
    out = []
    for t in terms:
        new = by_name.get(t.name, t) if isinstance(t, SurfaceQuantity) else t
        if keep_targets and new is not t and t.target is not None:
            new = replace(new, target=t.target)
        out.append(new)
    return tuple(out)


def _row_terms(surface) -> set:
    """The names of ``Surface.terms`` that are constraint rows (their multipliers are among
    the pressures): centroids, centroid distances, FIXED named quantities."""
    from lisfem.model.surface_centroid import SurfacePotential
    from lisfem.model.surface_quantities import SurfaceQuantity
    return {t.name for t in surface.terms if not isinstance(t, SurfacePotential)
            and (not isinstance(t, SurfaceQuantity) or t.is_row)}


#: ``refine edges where on_constraint N`` (the interpreter's Unsupported text)
REFINE_ON_CONSTRAINT = re.compile(r"^edges?\s+where\s+on_constraint\s+(\S+)\s*$", re.I)
