"""Terms: the pieces of the energy and the constraints, and what each one knows.

A scene's total energy is a sum of terms, and its global constraints are terms with a target.
Every term knows

* its **value** on one element (an edge, or a vertex), written once for NumPy and JAX (the
  ``xp`` argument, as in :mod:`lisfem.elements`), so the assembly's compiled kernels and the
  NumPy evaluation of :mod:`lisfem.integrals` run the same code;
* its **role**: ``"energy"`` (added to the energy), or ``"constraint"`` (its value is held at
  ``target``; the Lagrange multiplier is reported with the bodies' pressures under the term's
  name, Surface Evolver's convention ``P = dE*/dV``: ``dE*/d target``);
* its **coefficients**: the numbers it multiplies (a tension, a wetting weight, a modulus, a
  target). A term's value is *linear* in its coefficients; how they depend on the scene's named
  parameters is a *law* (:mod:`lisfem.parameters`), a JAX-traceable function, so one compiled
  kernel serves every parameter value and ``jax.jacfwd`` of the laws gives the exact derivatives
  of the coefficients;
* how it is **blended** between two scenes (parameter continuation, :meth:`blend`) and whether
  two scenes' terms can be blended at all (:meth:`compatible`);
* how it is **carried** through mesh operations (:meth:`carry`): a term that selects edges does
  so by interface name (``Scene.edge_interface`` is carried by every split, merge and deletion,
  so nothing needs remapping); a term that names vertices gets the old -> new vertex map.

The scene's built-in terms keep their own fields (they are the common case and share one fused
edge kernel): the line tension (``Scene.tensions``, per edge), gravity (``Scene.gravity`` and the
bodies' densities), the volumes (:class:`~lisfem.scene.Body`, a constraint with a target or a
prescribed pressure), the vertex terms (:class:`~lisfem.scene.PointTerm`, energy, body content
or a constraint of their own) and the level sets (:class:`~lisfem.scene.LevelSet`, one
constraint row per vertex). The generic terms, ``Scene.terms``, are the extension point:
:class:`EdgeIntegral` is any integral along the edges of a JAX-traceable integrand of position
and tangent. :meth:`lisfem.scene.Scene.physics` lists all of them.

Surface Evolver's named quantities map onto these (the datafile reader's job):
``edge_scalar_integral f(x, y)`` is ``EdgeIntegral`` with the integrand ``f(x, y) sqrt(dx^2 +
dy^2)``; ``edge_vector_integral (Fx, Fy)`` is ``Fx dx + Fy dy``; ``edge_general_integral``
is the integrand itself (homogeneous of degree 1 in the tangent); ``vertex_scalar_integral`` is
a :class:`~lisfem.scene.PointTerm` (the generic vertex term, also named
``lisfem.scene.VertexTerm``). ``energy`` quantities have role ``"energy"``, ``fixed``
ones role ``"constraint"`` with their target; ``modulus`` is the coefficient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

ROLES = ("energy", "constraint")

__all__ = ["Term", "EdgeIntegral", "Physics", "ROLES", "blend_value", "same_function"]


def blend_value(x0: float, x1: float, t: float, geometric: bool = False) -> float:
    """``x0`` at ``t = 0`` to ``x1`` at ``t = 1``: linearly, or (``geometric`` and both of one
    sign) geometrically, so a volume that changes by decades changes by one factor per step."""
    if geometric and x0 * x1 > 0:
        return math.copysign(abs(x0) ** (1 - t) * abs(x1) ** t, x1)
    return (1 - t) * x0 + t * x1


def same_function(f, g) -> bool:
    """Whether two integrands are the same (identical, or equal datafile formulas)."""
    return f is g or f == g


class Term:
    """The protocol of a generic term (see the module docstring). Subclasses are frozen
    dataclasses with at least ``name``, ``role`` and ``target``.

    ``coefficient_names``  the coefficient addresses a law may set (``"modulus/<name>"``,
                           ``"target/<name>"``), see :mod:`lisfem.parameters`
    ``with_coefficient(kind, value)``  the term with one coefficient replaced
    ``compatible(other)``  why ``other`` cannot be blended with this term (None: it can)
    ``blend(other, t)``    the term between this one (t = 0) and ``other`` (t = 1)
    ``carry(vertex_map)``  the term after a mesh operation that renumbered the vertices
                           (``vertex_map[old] = new`` or -1 for a deleted vertex)
    ``check(scene)``       raise ``ValueError`` naming what is wrong for this scene
    """

    name: str
    role: str = "energy"
    target: float | None = None

    @property
    def coefficient_names(self) -> tuple:
        names = (f"modulus/{self.name}",)
        return names + ((f"target/{self.name}",) if self.role == "constraint" else ())

    def with_coefficient(self, kind: str, value) -> "Term":
        if kind == "modulus":
            return replace(self, modulus=float(value))
        if kind == "target" and self.role == "constraint":
            return replace(self, target=float(value))
        raise KeyError(f"term {self.name!r} has no coefficient {kind!r}")

    def compatible(self, other) -> str | None:
        if type(other) is not type(self) or other.name != self.name:
            return f"term {self.name!r} differs"
        if other.role != self.role:
            return f"term {self.name!r} changes its role"
        return None

    def blend(self, other, t: float) -> "Term":
        return other if t >= 1.0 else self

    def carry(self, vertex_map) -> "Term":
        return self

    def check(self, scene) -> None:
        pass


@dataclass(frozen=True, eq=False)
class EdgeIntegral(Term):
    """``modulus * sum over the selected edges of integral_0^1 f(x(t), y(t), x'(t), y'(t)) dt``.

    ``integrand(x, y, dx, dy)``: a JAX-traceable function of the position on the edge and its
    tangent per unit parameter (for a straight edge ``(dx, dy) = p1 - p0``; for a circular arc
    the arc's own tangent). It must also run on NumPy arrays (arithmetic, or the functions of
    ``lisfem.elements.array_module(x)``); a datafile formula's NumPy version (its ``numpy``
    attribute) is used when it has one. Written homogeneous of degree 1 in ``(dx, dy)`` the
    integral does not depend on the parameterisation (Surface Evolver's edge integrals).
    Units: the integrand's (an energy per unit length times a length).

    ``order``: Gauss-Legendre nodes per straight edge (exact for an integrand polynomial of
    degree ``2 order - 1`` in ``t``); circular arcs use the element's own nodes.
    ``interfaces``: the names of the interfaces whose edges it runs over (None: every edge);
    selecting by interface is what lets mesh operations carry it unchanged.
    ``role="constraint"``: the integral is held at ``target``; its multiplier is reported under
    ``name`` in ``Solution.pressures`` (``dE*/d target``).
    """

    name: str
    integrand: Callable
    modulus: float = 1.0
    role: str = "energy"
    target: float | None = None
    order: int = 4
    interfaces: tuple | None = None

    def __post_init__(self):
        if self.role not in ROLES:
            raise ValueError(f"term {self.name!r}: role must be one of {ROLES}, got {self.role!r}")
        if self.role == "constraint" and (self.target is None or not np.isfinite(self.target)):
            raise ValueError(f"term {self.name!r}: a constraint needs a finite target")
        if not isinstance(self.order, (int, np.integer)) or not 1 <= self.order <= 64:
            raise ValueError(f"term {self.name!r}: order must be an integer in 1..64, "
                             f"got {self.order!r}")
        if not np.isfinite(self.modulus):
            raise ValueError(f"term {self.name!r}: the modulus is not finite")
        if self.interfaces is not None:
            object.__setattr__(self, "interfaces", tuple(self.interfaces))

    def check(self, scene) -> None:
        if self.interfaces is not None:
            unknown = [n for n in self.interfaces if n not in scene.interface_names]
            if unknown:
                raise ValueError(f"term {self.name!r} runs over unknown interfaces {unknown}; "
                                 f"the scene's are {list(scene.interface_names)}")

    def edge_weights(self, scene) -> np.ndarray:
        """``(E,)``: the modulus on the selected edges, 0 elsewhere (the kernel coefficient)."""
        if self.interfaces is None:
            return np.full(scene.n_edges, float(self.modulus))
        ks = [scene.interface_names.index(n) for n in self.interfaces]
        return np.where(np.isin(scene.edge_interface, ks), float(self.modulus), 0.0)

    def element_value(self, p0, p1, dofs=None, xp=None):
        """The integral over one edge (or all edges: leading axes) with modulus 1."""
        from lisfem.elements import array_module, axi_arc_nodes
        xp = xp or array_module(p0, p1)
        f = self.integrand
        if xp is np and getattr(f, "numpy", None) is not None:
            f = f.numpy
        if dofs is not None and dofs.shape[-1]:
            x, y, dx, dy = axi_arc_nodes(p0, p1, dofs[..., 0], xp)
            _, a = np.polynomial.legendre.leggauss(x.shape[-1])
            w = 0.5 * a
        else:
            g, a = np.polynomial.legendre.leggauss(int(self.order))
            t, w = 0.5 * (g + 1.0), 0.5 * a
            d = p1 - p0
            dx = d[..., 0][..., None] * xp.ones_like(xp.asarray(t))
            dy = d[..., 1][..., None] * xp.ones_like(xp.asarray(t))
            x = p0[..., 0][..., None] + t * d[..., 0][..., None]
            y = p0[..., 1][..., None] + t * d[..., 1][..., None]
        return xp.sum(f(x, y, dx, dy) * w, axis=-1)

    def compatible(self, other) -> str | None:
        why = Term.compatible(self, other)
        if why:
            return why
        if not same_function(self.integrand, other.integrand) or self.order != other.order \
                or self.interfaces != other.interfaces:
            return f"term {self.name!r}: the integrand or its edges differ"
        return None

    def blend(self, other, t: float) -> "EdgeIntegral":
        if t >= 1.0:
            return other
        return replace(other, modulus=blend_value(self.modulus, other.modulus, t),
                       target=None if other.target is None
                       else blend_value(self.target, other.target, t, geometric=True))


# --- a scene's physical data -----------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Physics:
    """Everything of a scene that is not its mesh: the one list of a scene's physical data,
    used by continuation (:func:`lisfem.continuation.scene_path`) and sweeps
    (:func:`lisfem.sweeps.continue_from`).

    tensions     interface name -> tension when every interface has one tension (then the
                 data is mesh-independent), else the per-edge array
    bodies, point_terms, constraints, terms   the scene's terms (their mesh data, the body
                 edges and point-term vertices, is the scene's own in :meth:`apply_to`)
    gravity, parameters, laws, metadata       as in :class:`~lisfem.scene.Scene`
    interfaces, landmarks    the names the data refers to (for :meth:`mismatch`)
    """

    tensions: object
    bodies: tuple
    point_terms: tuple
    constraints: tuple
    terms: tuple
    gravity: float
    parameters: dict
    laws: dict
    metadata: dict
    interfaces: tuple
    landmarks: frozenset

    @classmethod
    def of(cls, scene) -> "Physics":
        by_iface = {}
        for k, name in enumerate(scene.interface_names):
            t = np.unique(scene.tensions[scene.edge_interface == k])
            if len(t) > 1:
                by_iface = None
                break
            if len(t):
                by_iface[name] = float(t[0])
        if by_iface is not None and scene.n_edges and (
                scene.edge_interface.max() >= len(scene.interface_names)):
            by_iface = None
        return cls(tensions=np.array(scene.tensions) if by_iface is None else by_iface,
                   bodies=scene.bodies, point_terms=scene.point_terms,
                   constraints=scene.constraints, terms=scene.terms, gravity=scene.gravity,
                   parameters=dict(scene.parameters), laws=dict(scene.laws),
                   metadata=dict(scene.metadata), interfaces=tuple(scene.interface_names),
                   landmarks=frozenset(scene.landmarks))

    def mismatch(self, other: "Physics") -> str | None:
        """Why ``other``'s data cannot be put on this one's scene or blended with it (None:
        it can): the names must agree (interfaces, bodies, point terms with their vertex
        counts, constraints, terms, landmarks) and the tensions be given per interface."""
        if self.interfaces != other.interfaces:
            return "the interfaces differ"
        if [b.name for b in self.bodies] != [b.name for b in other.bodies]:
            return "bodies differ"
        if any((x.pressure is None) != (y.pressure is None)
               for x, y in zip(self.bodies, other.bodies)):
            return "a body has a prescribed pressure at one end only"
        if [(p.name, len(p.vertices), p.body, p.target is None) for p in self.point_terms] != \
                [(p.name, len(p.vertices), p.body, p.target is None) for p in other.point_terms]:
            return "point terms differ"
        if any(p.target is not None and not same_function(p.func, q.func)
               for p, q in zip(self.point_terms, other.point_terms)):
            return "a constraint point term changes its function"
        if [c.name for c in self.constraints] != [c.name for c in other.constraints]:
            return "constraints differ"
        if self.landmarks != other.landmarks:
            return "landmarks differ"
        if [t.name for t in self.terms] != [t.name for t in other.terms]:
            return "terms differ"
        for a, b in zip(self.terms, other.terms):
            why = a.compatible(b)
            if why:
                return why
        if isinstance(self.tensions, dict) != isinstance(other.tensions, dict):
            return "an interface has several tensions at one end only"
        if isinstance(self.tensions, dict) and set(self.tensions) != set(other.tensions):
            return "the interfaces with edges differ"
        return None

    def same_constraints(self, other: "Physics") -> bool:
        """Whether the level sets are the same (formulas and sides): they cannot be blended."""
        return len(self.constraints) == len(other.constraints) and all(
            p.side == q.side and same_function(p.formula, q.formula)
            for p, q in zip(self.constraints, other.constraints))

    def blend(self, other: "Physics", t: float) -> "Physics":
        """The data between this (t = 0) and ``other`` (t = 1), see
        :mod:`lisfem.continuation`: coefficients (tensions, densities, gravity, pressures,
        weights, moduli) linearly, targets geometrically; parameters linearly (a record: the
        coefficients are blended, not re-evaluated); laws, constraints and metadata
        ``other``'s."""
        if t >= 1.0:
            return other
        if isinstance(self.tensions, dict):
            tens = {k: blend_value(v, other.tensions[k], t) for k, v in self.tensions.items()}
        else:
            tens = (1 - t) * np.asarray(self.tensions) + t * np.asarray(other.tensions)
        points = []
        for p0, p1 in zip(self.point_terms, other.point_terms):
            points.extend(p0.blend(p1, t))
        params = {k: blend_value(self.parameters[k], v, t) if k in self.parameters else v
                  for k, v in other.parameters.items()}
        return replace(other, tensions=tens,
                       bodies=tuple(b0.blend(b1, t) for b0, b1 in zip(self.bodies, other.bodies)),
                       point_terms=tuple(points),
                       terms=tuple(a.blend(b, t) for a, b in zip(self.terms, other.terms)),
                       gravity=blend_value(self.gravity, other.gravity, t), parameters=params)

    def only_targets_differ(self, other: "Physics") -> bool:
        """Whether ``other`` differs from this data at most in the targets (of bodies and
        constraint terms): tensions, pressures, weights, functions, gravity, moduli equal."""
        if isinstance(self.tensions, dict) != isinstance(other.tensions, dict):
            return False
        if isinstance(self.tensions, dict):
            if self.tensions != other.tensions:
                return False
        elif not np.array_equal(self.tensions, other.tensions):
            return False
        if self.gravity != other.gravity:
            return False
        if any(p.pressure != f.pressure or (p.density != f.density and self.gravity)
               for p, f in zip(self.bodies, other.bodies)):
            return False
        if any(getattr(a, "modulus", None) != getattr(b, "modulus", None)
               for a, b in zip(self.terms, other.terms)):
            return False
        return all(p.weights == f.weights and p.func == f.func
                   for p, f in zip(self.point_terms, other.point_terms))

    def apply_to(self, scene):
        """``scene``'s mesh and state with this data (by name: the bodies keep ``scene``'s
        edges and signs, the point terms its vertices). Raises ``ValueError`` naming what does
        not match."""
        why = Physics.of(scene).mismatch(self) if not self._blended_points(scene) else None
        if why:
            raise ValueError(f"cannot put this physical data on the scene: {why}")
        if isinstance(self.tensions, dict):
            tensions = np.array(scene.tensions)
            for k, name in enumerate(scene.interface_names):
                if name in self.tensions:
                    tensions[scene.edge_interface == k] = self.tensions[name]
        else:
            tensions = np.asarray(self.tensions)
            if tensions.shape != (scene.n_edges,):
                raise ValueError("cannot put this physical data on the scene: per-edge "
                                 "tensions of another mesh")
        mesh_b = {b.name: b for b in scene.bodies}
        bodies = tuple(replace(b, edges=mesh_b[b.name].edges, signs=mesh_b[b.name].signs)
                       for b in self.bodies)
        mesh_p = {p.name: p.vertices for p in scene.point_terms}
        points = tuple(replace(p, vertices=mesh_p.get(p.name, p.vertices))
                       for p in self.point_terms)
        return replace(scene, tensions=tensions, bodies=bodies, point_terms=points,
                       constraints=self.constraints, terms=self.terms, gravity=self.gravity,
                       parameters=self.parameters, laws=self.laws, metadata=self.metadata)

    def _blended_points(self, scene) -> bool:
        """A blend with two point terms per name (functions that differ along a path): the
        names then repeat, and only the mesh data is matched."""
        names = [p.name for p in self.point_terms]
        return len(set(names)) != len(names)
