"""Terms: the pieces of the energy and the constraints, and what each one knows.

A scene's total energy is a sum of terms, and its global constraints are terms with a target.
Every term knows

* its **value** on one element (an edge, or a vertex), written once for NumPy and JAX (the
  ``xp`` argument, as in :mod:`lisfem.model.elements`), so the assembly's compiled kernels and the
  NumPy evaluation of :mod:`lisfem.model.integrals` run the same code;
* its **role**: ``"energy"`` (added to the energy), or ``"constraint"`` (its value is held at
  ``target``; the Lagrange multiplier is reported with the bodies' pressures under the term's
  name, Surface Evolver's convention ``P = dE*/dV``: ``dE*/d target``);
* its **coefficients**: the numbers it multiplies (a tension, a wetting weight, a modulus, a
  target). A term's value is *linear* in its coefficients; how they depend on the scene's named
  parameters is a *law* (:mod:`lisfem.model.parameters`), a JAX-traceable function, so one compiled
  kernel serves every parameter value and ``jax.jacfwd`` of the laws gives the exact derivatives
  of the coefficients;
* how it is **blended** between two scenes (parameter continuation, :meth:`blend`) and whether
  two scenes' terms can be blended at all (:meth:`compatible`);
* how it is **carried** through mesh operations (:meth:`carry`): a term that selects edges does
  so by interface name (``Scene.edge_interface`` is carried by every split, merge and deletion,
  so nothing needs remapping); a term that names vertices gets the old -> new vertex map.

The built-in terms are terms of this protocol too (:mod:`lisfem.model.builtin_terms`): the line
tension (``LineTension``), gravity (``Gravity``), the volumes (:class:`~lisfem.model.builtin_terms.Body`, a
constraint with a target or a prescribed pressure), the vertex terms
(:class:`~lisfem.model.builtin_terms.PointTerm`, energy, body content or a constraint of their own) and the
level sets (:class:`~lisfem.model.builtin_terms.LevelSet`, one constraint row per vertex). The scene *stores*
them in their own fields, the form its builders write and the fused edge kernel of
:mod:`lisfem.assembly.problem` reads: ``Scene.tensions`` (per edge), ``Scene.gravity`` (with the
bodies' densities), ``Scene.bodies``, ``Scene.point_terms``, ``Scene.constraints``; the line
tension and gravity terms are views of the first two. The generic terms, ``Scene.terms``, are
the extension point: :class:`EdgeIntegral` is any integral along the edges of a JAX-traceable
integrand of position and tangent. :meth:`lisfem.model.scene.Scene.physics` lists all of them in one
tuple (:class:`Physics`, in the order :data:`ORDER`), and every use of a scene's physical data
(continuation, sweeps, the laws, the NumPy evaluation) loops over it.

Surface Evolver's named quantities map onto these (the datafile reader's job):
``edge_scalar_integral f(x, y)`` is ``EdgeIntegral`` with the integrand ``f(x, y) sqrt(dx^2 +
dy^2)``; ``edge_vector_integral (Fx, Fy)`` is ``Fx dx + Fy dy``; ``edge_general_integral``
is the integrand itself (homogeneous of degree 1 in the tangent); ``vertex_scalar_integral`` is
a :class:`~lisfem.model.builtin_terms.PointTerm` (the generic vertex term, also named
``lisfem.model.builtin_terms.VertexTerm``). ``energy`` quantities have role ``"energy"``, ``fixed``
ones role ``"constraint"`` with their target; ``modulus`` is the coefficient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

ROLES = ("energy", "constraint")

__all__ = ["Term", "EdgeIntegral", "Physics", "ORDER", "ROLES", "blend_value", "same_function"]


def blend_value(x0: float, x1: float, t: float, geometric: bool = False) -> float:
    """``x0`` at ``t = 0`` to ``x1`` at ``t = 1``: linearly, or (``geometric`` and both of one
    sign) geometrically, so a volume that changes by decades changes by one factor per step."""
    if geometric and x0 * x1 > 0:
        return math.copysign(abs(x0) ** (1 - t) * abs(x1) ** t, x1)
    return (1 - t) * x0 + t * x1


def same_function(f, g) -> bool:
    """Whether two integrands are the same (identical, or equal datafile formulas)."""
    return f is g or f == g


def same_coefficient(a, b) -> bool:
    """Whether two coefficient values (numbers, tuples of weights, arrays) are equal."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) == np.shape(b) and np.array_equal(a, b)
    return a == b


def edge_arguments(scene, edges=None) -> tuple:
    """The element functions' edge arguments (NumPy): end points, and the edges' dofs if the
    element is curved (``edges``: indices, default every edge)."""
    e = np.arange(scene.n_edges) if edges is None else np.asarray(edges, dtype=int)
    V = scene.vertices
    out = (V[scene.edges[e, 0]], V[scene.edges[e, 1]])
    return out + ((scene.edge_dofs[e],) if scene.n_edge_dofs else ())


def call_numpy(func, x, y):
    """``func(x, y)`` on NumPy arrays (a datafile formula's NumPy version where it has one)."""
    f = getattr(func, "numpy", None)
    with np.errstate(all="ignore"):
        return np.asarray(f(x, y) if f is not None else func(x, y), dtype=float)


class Term:
    """The protocol every term follows, built-in or generic (see the module docstring).

    Subclasses are frozen dataclasses with at least ``name``, ``role`` and ``target``; the
    protocol itself takes no constructor arguments.

    ``storage``            the :class:`~lisfem.model.scene.Scene` field that holds terms of this
                           kind (``"terms"`` for generic terms); ``label`` names the kind in
                           messages (``"bodies differ"``)
    ``coefficients()``     address -> value of every coefficient it owns (``"modulus/<name>"``,
                           ``"target/<name>"``, ..., see :mod:`lisfem.model.parameters`);
                           ``coefficient_names`` the addresses a law may set
    ``with_coefficient(address, value)``  the term with one coefficient replaced (a bare kind,
                           ``"modulus"``, means this term's own)
    ``compatible(other)``  why ``other`` cannot be blended with this term or put on its mesh
                           (None: it can)
    ``blend(other, t)``    the term between this one (t = 0) and ``other`` (t = 1)
    ``only_targets_differ(other)``  whether ``other`` differs from it at most in targets
    ``carry(vertex_map, edge_map=None)``  the term after a mesh operation that renumbered the
                           vertices (``vertex_map[old] = new`` or -1 for a deleted vertex) and,
                           where given, the edges (``edge_map``, the same)
    ``stored(scene)``      what goes into ``scene``'s storage field for this term, with
                           ``scene``'s mesh data (a tuple of terms for the tuple fields);
                           ``mesh_data()`` the mesh indices it holds
    ``check(scene)``       raise ``ValueError`` naming what is wrong for this scene
    ``energy(scene)``, ``value(scene)``   its energy and its value at the scene's coordinates
                           (NumPy, :mod:`lisfem.model.integrals`)

    Parameters
    ----------
    None
        The protocol has no fields; a subclass documents its own.
    """

    name: str
    role: str = "energy"
    target: float | None = None
    storage = "terms"
    label = "terms"

    @property
    def global_constraint(self) -> bool:
        """Whether its value is reported by name with the volumes (a body, or a constraint
        with a target)."""
        return self.role == "constraint"

    def coefficients(self) -> dict:
        out = {f"modulus/{self.name}": self.modulus}
        if self.role == "constraint":
            out[f"target/{self.name}"] = self.target
        return out

    @property
    def coefficient_names(self) -> tuple:
        return tuple(self.coefficients())

    def _own(self, address: str) -> str:
        """The kind of an address this term owns (``KeyError`` if it owns none)."""
        kind, _, name = address.partition("/")
        if (name and name != self.name) or (name and address not in self.coefficient_names):
            raise KeyError(f"term {self.name!r} has no coefficient {address!r}")
        return kind

    def with_coefficient(self, address: str, value) -> "Term":
        kind = self._own(address)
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

    def only_targets_differ(self, other) -> bool:
        a, b = self.coefficients(), other.coefficients()
        return all(k in b and same_coefficient(v, b[k]) for k, v in a.items()
                   if not k.startswith("target/"))

    def carry(self, vertex_map, edge_map=None) -> "Term":
        return self

    def stored(self, scene) -> tuple:
        return (self,)

    def mesh_data(self) -> tuple:
        """The mesh indices it holds (a body's edges, a point term's vertices): two scenes
        of one mesh hold the same (:func:`lisfem.solver.continuation.scene_path`)."""
        return ()

    def check(self, scene) -> None:
        pass

    def energy(self, scene) -> float:
        return self.value(scene) if self.role == "energy" else 0.0

    def value(self, scene) -> float:
        raise NotImplementedError(f"term {self.name!r} has no NumPy value")


@dataclass(frozen=True, eq=False)
class EdgeIntegral(Term):
    """``modulus * sum over the selected edges of integral_0^1 f(x(t), y(t), x'(t), y'(t)) dt``.

    Written homogeneous of degree 1 in ``(dx, dy)`` the integral does not depend on the
    parameterisation (Surface Evolver's edge integrals). Units: the integrand's (an energy per
    unit length times a length).

    Parameters
    ----------
    name : str
        The term's name (a constraint's multiplier is reported under it in
        ``Solution.pressures``: ``dE*/d target``).
    integrand : callable
        ``integrand(x, y, dx, dy)``: a JAX-traceable function of the position on the edge and its
        tangent per unit parameter (for a straight edge ``(dx, dy) = p1 - p0``; for a circular arc
        the arc's own tangent). It must also run on NumPy arrays (arithmetic, or the functions of
        ``lisfem.model.elements.array_module(x)``); a datafile formula's NumPy version (its
        ``numpy`` attribute) is used when it has one.
    modulus : float, default 1.0
        The factor in front of the sum (coefficient ``"modulus/<name>"``).
    role : {"energy", "constraint"}, default "energy"
        An energy term, or a constraint holding the integral at ``target``.
    target : float, optional
        The constraint's value (``role="constraint"``).
    order : int, default 4
        Gauss-Legendre nodes per straight edge (exact for an integrand polynomial of degree
        ``2 order - 1`` in ``t``); circular arcs use the element's own nodes.
    interfaces : tuple of str, optional
        The names of the interfaces whose edges it runs over (None: every edge); selecting by
        interface is what lets mesh operations carry it unchanged.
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
        from lisfem.model.elements import array_module, axi_arc_nodes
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

    def value(self, scene) -> float:
        """The term's value (NumPy): the per-edge moduli times the element values."""
        w = self.edge_weights(scene)
        if not np.any(w):
            return 0.0
        args = edge_arguments(scene)
        with np.errstate(all="ignore"):
            vals = self.element_value(*(args if len(args) == 3 else args + (None,)), xp=np)
        return float(np.dot(w, np.asarray(vals, dtype=float)))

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

#: The fixed order of :attr:`Physics.terms`, by storage field: the line tension, gravity, the
#: bodies, the point terms, the level sets, then the generic terms (each in the scene's order).
ORDER = ("tensions", "gravity", "bodies", "point_terms", "constraints", "terms")
_TUPLES = ("bodies", "point_terms", "constraints", "terms")


@dataclass(frozen=True, eq=False)
class Physics:
    """Everything of a scene that is not its mesh: the one list of a scene's physical data,
    used by continuation (:func:`lisfem.solver.continuation.scene_path`), sweeps
    (:func:`lisfem.studies.line_sweep.continue_from`) and the parameters' laws
    (:func:`lisfem.model.parameters.apply_coefficients`).

    terms        every term, built-in ones included, in the order :data:`ORDER`: the
                 ``LineTension`` and ``Gravity`` views of ``Scene.tensions`` and
                 ``Scene.gravity``, the bodies, point terms and level sets, the generic terms
                 (their mesh data, the body edges and point-term vertices, is the scene's own
                 in :meth:`apply_to`)
    parameters, laws, metadata   as in :class:`~lisfem.model.scene.Scene`
    interfaces, landmarks    the names the data refers to (for :meth:`mismatch`)

    Every method is a loop over the term protocol (:class:`Term`); a new kind of term needs
    no change here.
    """

    terms: tuple
    parameters: dict
    laws: dict
    metadata: dict
    interfaces: tuple
    landmarks: frozenset

    @classmethod
    def of(cls, scene, per_edge: bool = False) -> "Physics":
        """The scene's data (``per_edge``: the line tension per edge even where it could be
        given per interface: two scenes of one mesh, see :func:`lisfem.solver.continuation`)."""
        return cls(terms=scene.stored_terms(per_edge), parameters=dict(scene.parameters),
                   laws=dict(scene.laws), metadata=dict(scene.metadata),
                   interfaces=tuple(scene.interface_names), landmarks=frozenset(scene.landmarks))

    def of_kind(self, storage: str) -> tuple:
        """The terms stored in one scene field (``"bodies"``, ``"terms"``, ...)."""
        return tuple(t for t in self.terms if t.storage == storage)

    @property
    def line_tension(self):
        """The :class:`~lisfem.model.builtin_terms.LineTension` view."""
        return self.of_kind("tensions")[0]

    @property
    def gravity(self):
        """The :class:`~lisfem.model.builtin_terms.Gravity` view."""
        return self.of_kind("gravity")[0]

    def mismatch(self, other: "Physics") -> str | None:
        """Why ``other``'s data cannot be put on this one's scene or blended with it (None:
        it can): the names must agree (interfaces, landmarks, the terms of each kind) and
        each term be :meth:`Term.compatible` with its counterpart."""
        if self.interfaces != other.interfaces:
            return "the interfaces differ"
        if self.landmarks != other.landmarks:
            return "landmarks differ"
        for storage in ORDER:
            a, b = self.of_kind(storage), other.of_kind(storage)
            if [t.name for t in a] != [t.name for t in b]:
                return f"{(a or b)[0].label} differ"
        for a, b in zip(self.terms, other.terms):
            why = a.compatible(b)
            if why:
                return why
        return None

    def same_constraints(self, other: "Physics") -> bool:
        """Whether the level sets are the same (formulas and sides): they cannot be blended."""
        a, b = self.of_kind("constraints"), other.of_kind("constraints")
        return len(a) == len(b) and all(p.same_as(q) for p, q in zip(a, b))

    def blend(self, other: "Physics", t: float) -> "Physics":
        """The data between this (t = 0) and ``other`` (t = 1), see
        :mod:`lisfem.solver.continuation`: every term by its :meth:`Term.blend` (coefficients
        linearly, targets geometrically); parameters linearly (a record: the coefficients are
        blended, not re-evaluated); laws and metadata ``other``'s."""
        if t >= 1.0:
            return other
        params = {k: blend_value(self.parameters[k], v, t) if k in self.parameters else v
                  for k, v in other.parameters.items()}
        return replace(other, terms=tuple(a.blend(b, t) for a, b in zip(self.terms, other.terms)),
                       parameters=params)

    def only_targets_differ(self, other: "Physics") -> bool:
        """Whether ``other`` differs from this data at most in the targets (of bodies and
        constraint terms): every term's :meth:`Term.only_targets_differ`."""
        return len(self.terms) == len(other.terms) and all(
            a.only_targets_differ(b) for a, b in zip(self.terms, other.terms))

    def with_coefficients(self, values) -> "Physics":
        """This data with the coefficients ``values`` (address -> value) set in the terms
        that own them (:meth:`Term.with_coefficient`)."""
        terms = list(self.terms)
        owner = {a: i for i, t in enumerate(terms) for a in t.coefficient_names}
        for address, value in values.items():
            if address not in owner:
                raise KeyError(f"no coefficient {address!r} in the scene")
            i = owner[address]
            terms[i] = terms[i].with_coefficient(address, value)
        return replace(self, terms=tuple(terms))

    def apply_to(self, scene):
        """``scene``'s mesh and state with this data (by name: the bodies keep ``scene``'s
        edges and signs, the point terms its vertices). Raises ``ValueError`` naming what does
        not match."""
        per_edge = self.line_tension.per_interface is None
        why = scene.physics(per_edge).mismatch(self)
        if why:
            raise ValueError(f"cannot put this physical data on the scene: {why}")
        fields = {name: () for name in _TUPLES}
        for term in self.terms:
            if term.storage in _TUPLES:
                fields[term.storage] += tuple(term.stored(scene))
            else:
                fields[term.storage] = term.stored(scene)
        return replace(scene, **fields, parameters=self.parameters, laws=self.laws,
                       metadata=self.metadata)
