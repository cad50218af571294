"""The built-in terms: line tension, gravity, volumes, vertex terms and level sets.

Each is a term of the protocol of :mod:`lisfem.model.terms` (coefficients, compatibility, blending,
carrying, checks, NumPy values; the per-element values of the edge terms are the
:mod:`lisfem.model.elements` formulas with the ``xp`` argument, called by the fused edge kernel of
:mod:`lisfem.assembly.problem` too). The scene stores them in its own fields, the form its builders
write and that kernel reads: :class:`LineTension` is the view of ``Scene.tensions`` (per edge),
:class:`Gravity` of ``Scene.gravity`` (the densities stay on the bodies); :class:`Body`,
:class:`PointTerm` and :class:`LevelSet` are stored as themselves in ``Scene.bodies``,
``Scene.point_terms`` and ``Scene.constraints`` (and importable from :mod:`lisfem.model.scene`).
One concept: the terms every scene may hold without declaring a generic one.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from lisfem.model.terms import Term, blend_value, call_numpy, edge_arguments, same_function

__all__ = ["LineTension", "Gravity", "Body", "PointTerm", "VertexTerm", "PointTermPair",
           "LevelSet"]


# --- the edge terms stored as per-edge and per-scene numbers ------------------------------

@dataclass(frozen=True, eq=False)
class LineTension(Term):
    """``sum over edges of tension * measure`` (length in 2D, swept area axisymmetric).

    The term view of ``Scene.tensions``, the per-edge storage the fused edge kernel reads. Units:
    energy per unit length (2D) or per unit area (axisymmetric).

    Parameters
    ----------
    per_interface : dict or None
        Interface name -> tension when every interface with edges has one tension (the data is
        then mesh-independent and carried by interface name); else None.
    interfaces : tuple of str, default ()
        The scene's interface names (the coefficient addresses ``"tension/<interface>"``).
    per_edge : (E,) array of float, optional
        With ``per_interface`` None: the tensions of one mesh (mesh operations carry them in
        ``Scene.tensions``).
    edge_interface : (E,) array of int, optional
        Each edge's interface index, with ``per_edge``.
    """

    per_interface: dict | None
    interfaces: tuple = ()
    per_edge: np.ndarray | None = None
    edge_interface: np.ndarray | None = None
    name = "tension"
    storage = "tensions"
    label = "line tensions"

    @classmethod
    def of(cls, scene, per_edge: bool = False) -> "LineTension":
        """The scene's line tension, per interface where possible (``per_edge``: always per
        edge, for two scenes of one mesh)."""
        by_iface = None if per_edge else {}
        for k, name in enumerate(scene.interface_names if by_iface is not None else ()):
            t = np.unique(scene.tensions[scene.edge_interface == k])
            if len(t) > 1:
                by_iface = None
                break
            if len(t):
                by_iface[name] = float(t[0])
        if by_iface is not None and scene.n_edges and (
                scene.edge_interface.max() >= len(scene.interface_names)):
            by_iface = None
        names = tuple(scene.interface_names)
        if by_iface is not None:
            return cls(by_iface, names)
        return cls(None, names, np.array(scene.tensions), np.array(scene.edge_interface))

    @staticmethod
    def element_value(element, ends, xp=None):
        """Tension 1 on one edge (or all: leading axes): the element's measure."""
        return element.measure(*ends, xp)

    def coefficients(self) -> dict:
        if self.per_interface is not None:
            return {f"tension/{k}": v for k, v in self.per_interface.items()}
        return {f"tension/{n}": tuple(self.per_edge[self.edge_interface == k].tolist())
                for k, n in enumerate(self.interfaces)}

    @property
    def coefficient_names(self) -> tuple:
        return tuple(f"tension/{n}" for n in self.interfaces)

    def with_coefficient(self, address: str, value) -> "LineTension":
        kind, _, name = address.partition("/")
        if kind != "tension" or name not in self.interfaces:
            raise KeyError(f"the line tension has no coefficient {address!r}")
        if self.per_interface is not None:
            if name not in self.per_interface:       # an interface without edges
                return self
            return replace(self, per_interface=dict(self.per_interface, **{name: float(value)}))
        t = np.array(self.per_edge)
        t[self.edge_interface == self.interfaces.index(name)] = float(value)
        return replace(self, per_edge=t)

    def compatible(self, other) -> str | None:
        if type(other) is not type(self):
            return "the line tensions differ"
        if (self.per_interface is None) != (other.per_interface is None):
            return "an interface has several tensions at one end only"
        if self.per_interface is not None and set(self.per_interface) != set(other.per_interface):
            return "the interfaces with edges differ"
        return None

    def blend(self, other, t: float) -> "LineTension":
        if t >= 1.0:
            return other
        if self.per_interface is not None:
            return replace(other, per_interface={k: blend_value(v, other.per_interface[k], t)
                                                 for k, v in self.per_interface.items()})
        return replace(other, per_edge=(1 - t) * np.asarray(self.per_edge)
                       + t * np.asarray(other.per_edge))

    def only_targets_differ(self, other) -> bool:
        if (self.per_interface is None) != (other.per_interface is None):
            return False
        if self.per_interface is not None:
            return self.per_interface == other.per_interface
        return np.array_equal(self.per_edge, other.per_edge)

    def stored(self, scene) -> np.ndarray:
        """``scene``'s per-edge tensions with this data (by interface name)."""
        if self.per_interface is not None:
            tensions = np.array(scene.tensions)
            for k, name in enumerate(scene.interface_names):
                if name in self.per_interface:
                    tensions[scene.edge_interface == k] = self.per_interface[name]
            return tensions
        tensions = np.asarray(self.per_edge)
        if tensions.shape != (scene.n_edges,):
            raise ValueError("cannot put this physical data on the scene: per-edge "
                             "tensions of another mesh")
        return tensions

    def check(self, scene) -> None:
        if not np.all(np.isfinite(self.stored(scene))):
            raise ValueError("an edge tension is not finite")

    def value(self, scene) -> float:
        from lisfem.model.elements import element_of
        el = element_of(scene)
        return float(np.dot(self.stored(scene), self.element_value(el, edge_arguments(scene))))


@dataclass(frozen=True, eq=False)
class Gravity(Term):
    """``g * sum over bodies of density * integral y dV`` (the elements' ``moment``).

    The term view of ``Scene.gravity``; 0 is off. The densities stay on the bodies
    (:class:`~lisfem.model.builtin_terms.Body`, coefficient ``"density/<body>"``): a density is the
    body's material, it travels with the body's edges and targets through every mesh operation
    and ``Scene(bodies=...)`` declares it there.

    Parameters
    ----------
    g : float, default 0.0
        The acceleration (energy per unit mass and height).
    densities : tuple of float, default ()
        A read-only copy of the bodies' densities (in their order) for
        :meth:`only_targets_differ`: without gravity a changed density changes nothing.
    """

    g: float = 0.0
    densities: tuple = ()
    name = "gravity"
    storage = "gravity"
    label = "gravity"

    @classmethod
    def of(cls, scene) -> "Gravity":
        return cls(float(scene.gravity), tuple(b.density for b in scene.bodies))

    @staticmethod
    def element_value(element, ends, xp=None):
        """``g * density = 1`` on one edge of a body (or all: leading axes): the moment."""
        return element.moment(*ends, xp)

    def coefficients(self) -> dict:
        return {"gravity": self.g}

    def with_coefficient(self, address: str, value) -> "Gravity":
        if address != "gravity":
            raise KeyError(f"gravity has no coefficient {address!r}")
        return replace(self, g=float(value))

    def compatible(self, other) -> str | None:
        return None if type(other) is type(self) else "gravity differs"

    def blend(self, other, t: float) -> "Gravity":
        return other if t >= 1.0 else replace(other, g=blend_value(self.g, other.g, t))

    def only_targets_differ(self, other) -> bool:
        return self.g == other.g and (not self.g or self.densities == other.densities)

    def stored(self, scene) -> float:
        return self.g

    def check(self, scene) -> None:
        if not np.isfinite(self.g):
            raise ValueError("gravity is not finite")

    def value(self, scene) -> float:
        if not self.g:
            return 0.0
        from lisfem.model.elements import element_of
        el = element_of(scene)
        e = 0.0
        for b in scene.bodies:
            if b.density and len(b.edges):
                m = self.element_value(el, edge_arguments(scene, b.edges))
                e += self.g * b.density * float(np.dot(np.asarray(b.signs, dtype=float), m))
        return e


# --- the terms the scene stores as themselves -------------------------------------------------

@dataclass(frozen=True, eq=False)
class LevelSet(Term):
    """A constraint on the vertices that declare it: ``formula(x, y) = 0``, or a wall.

    A vertex on a wall moves freely on its allowed side; the solver holds it on the level set
    while it presses against it (an active-set KKT row whose multiplier is the contact force) and
    releases it when it pulls away. A state with a vertex on the wrong side is never reported as
    converged.

    As a term (:mod:`lisfem.model.terms`): one constraint row per declaring vertex, no
    coefficients; which vertices declare it is mesh data (``Scene.vertex_constraints``). It is not
    blended: a path needs the same level sets at both ends (:meth:`same_as`), and data put on
    another mesh takes the new ones.

    Parameters
    ----------
    name : str
        The constraint's name.
    formula : callable
        ``formula(x, y)``, JAX-traceable (it is differentiated twice). Module-level functions are
        compiled once and reused across scenes; closures compile once per scene.
    side : {0, 1, -1}, default 0
        0: an equality, the vertex stays on the level set. +1 (Surface Evolver's
        ``NONNEGATIVE``): a one-sided constraint (a *wall*), ``formula >= 0``; -1
        (``NONPOSITIVE``): ``formula <= 0``.
    """

    name: str
    formula: Callable
    side: int = 0
    role = "constraint"
    storage = "constraints"
    label = "constraints"

    def __post_init__(self):
        if self.side not in (-1, 0, 1):
            raise ValueError(f"constraint {self.name!r}: side must be -1, 0 or +1, "
                             f"got {self.side!r}")

    @property
    def one_sided(self) -> bool:
        return self.side != 0

    @property
    def global_constraint(self) -> bool:
        return False

    def coefficients(self) -> dict:
        return {}

    def same_as(self, other: "LevelSet") -> bool:
        """The same constraint (side and formula)."""
        return self.side == other.side and same_function(self.formula, other.formula)

    def blend(self, other, t: float) -> "LevelSet":
        return other

    def energy(self, scene) -> float:
        return 0.0


@dataclass(frozen=True, eq=False)
class PointTerm(Term):
    """A sum over vertices ``sum_i weights[i] * func(x_i, y_i)``.

    As a term (:mod:`lisfem.model.terms`): coefficients ``"weights/<name>"`` (and
    ``"target/<name>"`` for a constraint); carried by the vertex map; its vertices are mesh data.

    Parameters
    ----------
    name : str
        The term's name.
    vertices : tuple of int
        The vertex indices it sums over.
    weights : tuple of float
        One weight per vertex.
    func : callable
        ``func(x, y)``, JAX-traceable.
    body : str, optional
        None: an energy term (for example a wetting energy ``coefficient * x``). A body's name: a
        content term added to that body's volume (Surface Evolver's constraint ``CONTENT``
        integrands in the string model).
    target : float, optional
        A constraint held at this value.
    """

    name: str
    vertices: tuple
    weights: tuple
    func: Callable
    body: str | None = None
    target: float | None = None
    storage = "point_terms"
    label = "point terms"

    @property
    def role(self) -> str:
        """``"content"`` (adds to ``body``), ``"constraint"`` (held at ``target``, its
        multiplier reported under ``name`` with the pressures) or ``"energy"``."""
        return "content" if self.body is not None else (
            "energy" if self.target is None else "constraint")

    def coefficients(self) -> dict:
        out = {f"weights/{self.name}": tuple(self.weights)}
        if self.target is not None:
            out[f"target/{self.name}"] = self.target
        return out

    def with_coefficient(self, address: str, value) -> "PointTerm":
        kind = self._own(address)
        if kind == "weights":
            w = np.broadcast_to(np.asarray(value, dtype=float), (len(self.vertices),))
            return replace(self, weights=tuple(map(float, w)))
        if kind == "target" and self.target is not None:
            return replace(self, target=float(value))
        raise KeyError(f"point term {self.name!r} has no coefficient {kind!r}")

    def compatible(self, other) -> str | None:
        if isinstance(other, PointTermPair):
            other = other.second
        if type(other) is not type(self) or (other.name, len(other.vertices), other.body,
                                             other.target is None) != (
                self.name, len(self.vertices), self.body, self.target is None):
            return "point terms differ"
        if self.target is not None and not same_function(self.func, other.func):
            return "a constraint point term changes its function"
        return None

    def blend(self, other: "PointTerm", t: float) -> "Term":
        """The term between this one (t = 0) and ``other`` (t = 1): one term with blended
        weights when the functions are the same, else a :class:`PointTermPair` of both with
        scaled weights (so no new kernel is compiled along the path)."""
        if t >= 1.0:
            return other
        w0, w1 = np.asarray(self.weights, float), np.asarray(other.weights, float)
        tg = None if other.target is None else (1 - t) * self.target + t * other.target
        if same_function(self.func, other.func):
            return replace(other, weights=tuple((1 - t) * w0 + t * w1), target=tg)
        return PointTermPair(replace(self, weights=tuple((1 - t) * w0)),  # (energy: compatible())
                             replace(other, weights=tuple(t * w1), target=tg))

    def only_targets_differ(self, other) -> bool:
        return Term.only_targets_differ(self, other) and self.func == other.func

    def carry(self, vertex_map, edge_map=None) -> "PointTerm":
        return replace(self, vertices=tuple(int(vertex_map[v]) for v in self.vertices))

    def mesh_data(self) -> tuple:
        return tuple(self.vertices)

    def stored(self, scene) -> tuple:
        """This term with ``scene``'s vertices of the same name (its own where it has none)."""
        mesh = {p.name: p.vertices for p in scene.point_terms}
        return (replace(self, vertices=mesh.get(self.name, self.vertices)),)

    def check(self, scene) -> None:
        if len(self.vertices) != len(self.weights):
            raise ValueError(f"point term {self.name!r}: vertices and weights differ in length")
        pv = np.asarray(self.vertices)
        if pv.size and (pv.min() < 0 or pv.max() >= scene.n_vertices):
            raise ValueError(f"point term {self.name!r} refers to a vertex that does not exist")
        if self.body is not None and self.body not in [b.name for b in scene.bodies]:
            raise ValueError(f"point term {self.name!r} adds content to unknown body "
                             f"{self.body!r}")
        if self.target is not None and (self.body is not None or not np.isfinite(self.target)):
            raise ValueError(f"point term {self.name!r}: a constraint needs a finite target "
                             "and no body")

    @staticmethod
    def vertex_value(func, x, y, xp=None):
        """Weight 1 at vertices ``(x, y)`` (NumPy or JAX arrays): ``func(x, y)``."""
        return call_numpy(func, x, y) if xp is None or xp is np else func(x, y)

    def value_at(self, vertices) -> float:
        """``sum_i weights[i] * func(x_i, y_i)`` at the ``(N, 2)`` coordinates (NumPy)."""
        idx = np.asarray(self.vertices, dtype=int)
        if idx.size == 0:
            return 0.0
        vals = np.broadcast_to(self.vertex_value(self.func, vertices[idx, 0], vertices[idx, 1]),
                               idx.shape)
        return float(np.dot(np.asarray(self.weights, dtype=float), vals))

    def value(self, scene) -> float:
        return self.value_at(scene.vertices)


VertexTerm = PointTerm     # the generic vertex term (lisfem.model.terms)


@dataclass(frozen=True, eq=False)
class PointTermPair(Term):
    """Two point terms of one name that stand for one along a continuation path (the blend of
    two with different functions, :meth:`PointTerm.blend`); stored as both."""

    first: PointTerm
    second: PointTerm
    storage = "point_terms"
    label = "point terms"

    # the pair stands for its second term (the end's): its name, role and target
    name = property(lambda self: self.second.name)
    role = property(lambda self: self.second.role)
    target = property(lambda self: self.second.target)

    def coefficients(self) -> dict:
        return self.second.coefficients()

    def compatible(self, other) -> str | None:
        return self.second.compatible(other.second if isinstance(other, PointTermPair)
                                      else other)

    def stored(self, scene) -> tuple:
        return self.first.stored(scene) + self.second.stored(scene)


@dataclass(frozen=True, eq=False)
class Body(Term):
    """A body bounded by oriented edges.

    As a term (:mod:`lisfem.model.terms`): a volume constraint (or the energy ``-P V``) with the
    coefficients ``"target/<name>"``, ``"density/<name>"`` and, prescribed, ``"pressure/<name>"``;
    its edges and signs are mesh data, carried by the edge map.

    Parameters
    ----------
    name : str
        The body's name (its pressure is reported under it).
    edges : tuple of int
        Edge indices of its boundary.
    signs : tuple of int
        +1 or -1 per edge: its orientation on the boundary.
    target : float, optional
        The prescribed volume (area in 2D).
    density : float, default 0.0
        Mass per unit volume; only matters with gravity.
    pressure : float, optional
        A prescribed pressure instead of a prescribed volume (Surface Evolver's body
        ``PRESSURE``): the energy gets ``-pressure * volume`` and no volume constraint is imposed;
        ``target`` is then only informational.
    """

    name: str
    edges: tuple
    signs: tuple
    target: float
    density: float = 0.0
    pressure: float | None = None
    storage = "bodies"
    label = "bodies"

    @property
    def role(self) -> str:
        """``"constraint"`` (a prescribed volume) or ``"energy"`` (a prescribed pressure)."""
        return "constraint" if self.pressure is None else "energy"

    @property
    def global_constraint(self) -> bool:
        return True

    def coefficients(self) -> dict:
        out = {f"target/{self.name}": self.target, f"density/{self.name}": self.density}
        if self.pressure is not None:
            out[f"pressure/{self.name}"] = self.pressure
        return out

    def with_coefficient(self, address: str, value) -> "Body":
        kind = self._own(address)
        if kind not in ("target", "density", "pressure") or (
                kind == "pressure" and self.pressure is None):
            raise KeyError(f"body {self.name!r} has no coefficient {kind!r}")
        return replace(self, **{kind: float(value)})

    def compatible(self, other) -> str | None:
        if type(other) is not type(self) or other.name != self.name:
            return "bodies differ"
        if (self.pressure is None) != (other.pressure is None):
            return "a body has a prescribed pressure at one end only"
        return None

    def blend(self, other: "Body", t: float) -> "Body":
        """``other``'s body with the data blended from this one (t = 0): the target
        geometrically when both are of one sign, density and pressure linearly."""
        return replace(other, target=blend_value(self.target, other.target, t, True),
                       density=blend_value(self.density, other.density, t),
                       pressure=None if other.pressure is None
                       else blend_value(self.pressure, other.pressure, t))

    def only_targets_differ(self, other) -> bool:
        return self.pressure == other.pressure    # (densities: the gravity term's)

    def carry(self, vertex_map, edge_map=None) -> "Body":
        if edge_map is None:
            return self
        kept = [(int(edge_map[k]), s) for k, s in zip(self.edges, self.signs)
                if edge_map[k] >= 0]
        return replace(self, edges=tuple(p[0] for p in kept), signs=tuple(p[1] for p in kept))

    def mesh_data(self) -> tuple:
        return tuple(self.edges), tuple(self.signs)

    def stored(self, scene) -> tuple:
        """This body with ``scene``'s edges and signs of the body of its name."""
        mesh = scene.body(self.name)
        return (replace(self, edges=mesh.edges, signs=mesh.signs),)

    def check(self, scene) -> None:
        if len(self.edges) != len(self.signs):
            raise ValueError(f"body {self.name!r}: edges and signs differ in length")
        ed, sg = np.asarray(self.edges), np.asarray(self.signs)
        if ed.size and (ed.min() < 0 or ed.max() >= scene.n_edges):
            raise ValueError(f"body {self.name!r} refers to an edge that does not exist")
        if sg.size and not np.all((sg == 1) | (sg == -1)):
            raise ValueError(f"body {self.name!r}: edge signs must be +1 or -1")
        if not np.isfinite(self.target):
            raise ValueError(f"body {self.name!r} has a non-finite target volume")
        if self.pressure is not None and not np.isfinite(self.pressure):
            raise ValueError(f"body {self.name!r} has a non-finite prescribed pressure")

    @staticmethod
    def element_value(element, ends, xp=None):
        """Sign +1 on one edge (or all: leading axes): the element's content."""
        return element.content(*ends, xp)

    def value(self, scene) -> float:
        """The signed volume: its edges' content plus its content point terms."""
        from lisfem.model.elements import element_of
        s = np.asarray(self.signs, dtype=float)
        el = element_of(scene)
        total = float(np.dot(s, self.element_value(el, edge_arguments(scene, self.edges)))) \
            if len(s) else 0.0
        return total + sum(pt.value(scene) for pt in scene.point_terms if pt.body == self.name)

    def energy(self, scene) -> float:
        """``-P V`` with a prescribed pressure, else 0."""
        return -(self.pressure * self.value(scene)) if self.pressure is not None else 0.0
