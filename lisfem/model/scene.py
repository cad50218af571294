"""The declarative scene: what a problem *is*, independent of how it is solved.

A :class:`Scene` is a mesh plus terms (:mod:`lisfem.model.terms`): vertices and edges, the line
tension of each edge, bodies (volume constraints), level-set constraints, point terms, gravity
and generic terms (edge integrals), with the named parameters their coefficients come from
(:mod:`lisfem.model.parameters`). :class:`Body`, :class:`PointTerm` and :class:`LevelSet` are terms
(:class:`lisfem.model.terms.Term`, defined in :mod:`lisfem.model.builtin_terms`) stored in their
own fields; the line tension and gravity are stored as ``Scene.tensions`` and ``Scene.gravity``
and seen as terms through :meth:`Scene.physics`.
The solver assembles exactly the terms a scene declares and nothing else; there is no
LIS-specific code here.

Coordinates
    ``model="string"``: points ``(x, y)`` in the plane; energies are per unit depth.
    ``model="axisymmetric"``: points ``(r, z)`` of a generating curve in the half plane
    ``r >= 0``, revolved about the ``z`` axis (``r = 0``); energies and volumes are those of the
    swept surface and solid.

Signs
    A body's volume is the signed content of its oriented boundary edges, positive for a
    counter-clockwise boundary (2D area ``= integral of -y dx``, Surface Evolver's ``edge_area``
    convention; it vanishes along ``y = 0`` and along vertical lines, so a boundary that is closed
    by the substrate or the axis need not list those pieces). Pressures are Lagrange multipliers
    ``P_i = dE*/dV_i`` (Surface Evolver's convention).

Scenes are immutable; mesh operations return new scenes. Vertex and edge indices are stable
under refinement: new vertices and edges are appended, so indices held by point terms and
landmarks stay valid.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

from lisfem.model.builtin_terms import Body, Gravity, LineTension

MODELS = ("string", "axisymmetric")


# --- level-set constraints and point terms ---------------------------------------------------

def substrate_y0(x, y):
    """Level set of the substrate ``y = 0``."""
    return y


def axis_x0(x, y):
    """Level set of the symmetry line / axis ``x = 0``."""
    return x


def coordinate_x(x, y):
    """``x``: wetted length to a contact point at ``x`` (2D, from the mirror line)."""
    return x


def disc_area(x, y):
    """``pi x^2``: area of the wetted disc of radius ``x`` (axisymmetric)."""
    return np.pi * x * x


@dataclass(frozen=True, eq=False)
class Scene:
    """A declarative problem. Arrays are read-only numpy arrays.

    The terms' storage: ``tensions``, ``gravity``, ``bodies``, ``point_terms`` and
    ``constraints`` hold the built-in terms (:class:`~lisfem.model.builtin_terms.LineTension`,
    :class:`~lisfem.model.builtin_terms.Gravity`, :class:`Body`, :class:`PointTerm`,
    :class:`LevelSet`) in the form the fused edge kernel of :mod:`lisfem.assembly.problem` reads
    (per-edge arrays, per-body densities); ``terms`` holds the generic ones. :meth:`physics` is
    the term view of all of them (one tuple, :data:`lisfem.model.terms.ORDER`) and
    :meth:`with_physics` writes a view back.

    :attr:`state` is what the solver iterates on: the vertex coordinates, then (curved elements)
    one row per edge holding its dofs (padded with zeros to two columns), then one row ``(p, 0)``
    per boundary vertex (in vertex order).

    Parameters
    ----------
    model : {"string", "axisymmetric"}
        The model (see the module docstring for the meaning of the coordinates).
    vertices : (N, 2) array of float
        Vertex coordinates.
    edges : (E, 2) array of int
        Vertex indices (tail, head).
    tensions : (E,) array of float
        Line tension of each edge (energy per unit length, or per unit area).
    fixed : (N,) array of bool
        Fixed vertices are not unknowns.
    vertex_constraints : tuple
        N tuples of indices into ``constraints``.
    constraints : tuple of LevelSet, default ()
    bodies : tuple of Body, default ()
    point_terms : tuple of PointTerm, default ()
    gravity : float, default 0.0
        Gravitational acceleration g (energy ``g * density * integral y dV``); 0 is off.
    edge_interface : (E,) array of int, optional
        Index into ``interface_names`` of each edge's interface.
    interface_names : tuple of str, default ()
        Names of the interfaces, e.g. ``("wg", "ow", "og")``.
    landmarks : mapping, optional
        Named vertices, e.g. ``{"triple": 7}``.
    metadata : mapping, optional
        Free-form information (builder parameters); the core never reads it, a problem kind's
        hooks may (:mod:`lisfem.model.kinds`).
    edge_constraints : tuple, default ()
        E tuples of indices into ``constraints``: the constraints an edge carries (Surface
        Evolver's edge ``CONSTRAINT``), inherited by the vertices that splitting the edge creates.
        This and the next four are attributes the mesh operations (:mod:`lisfem.mesh`) carry; the
        solver does not read them.
    edge_fixed : (E,) array of bool, optional
        An edge ``FIXED`` in Surface Evolver's sense (the vertices that splitting it creates are
        fixed; edge deletion leaves it alone).
    edge_no_refine : (E,) array of bool, optional
        Surface Evolver's ``NO_REFINE`` (never split).
    vertex_attributes : mapping, optional
        Name -> tuple of N values (a datafile's extra vertex attributes); new vertices get ``()``.
    edge_attributes : mapping, optional
        Name -> tuple of E values (extra edge attributes); new edges take their parent's value.
    element : {"linear", "arc"}, default "linear"
        The edge element (:mod:`lisfem.model.elements`): straight edges, or circular-arc edges
        (in the axisymmetric model circular-arc generating curves).
    edge_dofs : (E, k) array of float, optional
        The degrees of freedom each edge carries besides its end points (k = the element's
        ``n_dofs``: 0 for straight edges; for arcs the turning angle ``phi`` in radians, positive
        for a left turn from tail to head).
    terms : tuple, default ()
        Generic terms (:class:`lisfem.model.terms.EdgeIntegral`, ...): more energy, or
        constraints with a target (multiplier reported by name).
    parameters : mapping, optional
        Name -> float: the named parameters the scene was made for (a builder's angles and
        volumes, a datafile's PARAMETERs).
    laws : mapping, optional
        Coefficient address (``"tension/wg"``, ``"target/droplet"``, ...) -> JAX-traceable
        ``law(p, xp)`` giving that coefficient from the parameters; :meth:`with_parameters`
        re-evaluates them.
    boundaries : tuple, default ()
        :class:`lisfem.model.boundary.BoundaryCurve` parametric curves.
    vertex_boundary : (N,) array of int, optional
        Index into ``boundaries`` of the curve a vertex sits on, -1 for none.
    vertex_parameter : (N,) array of float, optional
        The vertex's curve parameter (the vertex is at ``curve(p)``).
    edge_boundary : (E,) array of int, optional
        The curve an edge lies on (its split vertices go there), -1 for none.

    Raises
    ------
    ValueError
        An unknown model or element, an edge naming a missing vertex or joining a vertex to
        itself, or arrays of inconsistent shapes.
    """

    model: str
    vertices: np.ndarray
    edges: np.ndarray
    tensions: np.ndarray
    fixed: np.ndarray
    vertex_constraints: tuple
    constraints: tuple = ()
    bodies: tuple = ()
    point_terms: tuple = ()
    gravity: float = 0.0
    edge_interface: np.ndarray | None = None
    interface_names: tuple = ()
    landmarks: Mapping = field(default_factory=dict)
    metadata: Mapping = field(default_factory=dict)
    edge_constraints: tuple = ()
    edge_fixed: np.ndarray | None = None
    edge_no_refine: np.ndarray | None = None
    vertex_attributes: Mapping = field(default_factory=dict)
    edge_attributes: Mapping = field(default_factory=dict)
    element: str = "linear"
    edge_dofs: np.ndarray | None = None
    terms: tuple = ()
    parameters: Mapping = field(default_factory=dict)
    laws: Mapping = field(default_factory=dict)
    boundaries: tuple = ()
    vertex_boundary: np.ndarray | None = None
    vertex_parameter: np.ndarray | None = None
    edge_boundary: np.ndarray | None = None

    def __post_init__(self):
        if self.model not in MODELS:
            raise ValueError(f"unknown model {self.model!r}; expected one of {MODELS}")
        v = np.array(self.vertices, dtype=np.float64).reshape(-1, 2)
        e = np.array(self.edges, dtype=np.int64).reshape(-1, 2)
        t = np.broadcast_to(np.asarray(self.tensions, dtype=np.float64), (len(e),)).copy()
        f = np.broadcast_to(np.asarray(self.fixed, dtype=bool), (len(v),)).copy()
        ei = (np.zeros(len(e), dtype=np.int64) if self.edge_interface is None
              else np.asarray(self.edge_interface, dtype=np.int64).copy())
        ef, nr = (np.zeros(len(e), dtype=bool) if a is None else np.array(a, dtype=bool)
                  for a in (self.edge_fixed, self.edge_no_refine))
        for name, arr in (("vertices", v), ("edges", e), ("tensions", t), ("fixed", f),
                          ("edge_interface", ei), ("edge_fixed", ef), ("edge_no_refine", nr)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        vc = tuple(tuple(int(c) for c in cs) for cs in self.vertex_constraints)
        object.__setattr__(self, "vertex_constraints", vc)
        ec = (tuple(tuple(int(c) for c in cs) for cs in self.edge_constraints)
              if any(self.edge_constraints) else ((),) * len(e))
        object.__setattr__(self, "edge_constraints", ec)
        for name in ("vertex_attributes", "edge_attributes"):
            object.__setattr__(self, name, {k: tuple(x) for k, x in getattr(self, name).items()})
        object.__setattr__(self, "landmarks", dict(self.landmarks))
        object.__setattr__(self, "metadata", dict(self.metadata))
        object.__setattr__(self, "terms", tuple(self.terms))
        object.__setattr__(self, "parameters", {k: float(v) for k, v in self.parameters.items()})
        object.__setattr__(self, "laws", dict(self.laws))
        from lisfem.model.elements import element_for
        k = element_for(self.model, self.element).n_dofs      # raises on an unknown element
        ed = (np.zeros((len(e), k)) if self.edge_dofs is None
              else np.array(self.edge_dofs, dtype=np.float64).reshape(len(e), k))
        ed.setflags(write=False)
        object.__setattr__(self, "edge_dofs", ed)
        object.__setattr__(self, "boundaries", tuple(self.boundaries))
        for name, n, dt, fill in (("vertex_boundary", len(v), np.int64, -1),
                                  ("vertex_parameter", len(v), np.float64, 0.0),
                                  ("edge_boundary", len(e), np.int64, -1)):
            a = getattr(self, name)
            if a is not None and not self.boundaries and np.size(a) != n:
                a = None      # no curves: a mesh operation's replace() keeps the defaults
            a = np.full(n, fill, dtype=dt) if a is None else np.array(a, dtype=dt).reshape(-1)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        self.validate()

    # -- checks ----------------------------------------------------------------------------
    def validate(self):
        """Raise ``ValueError`` naming the first inconsistency found."""
        n, m = len(self.vertices), len(self.edges)
        self._validate_vertices()
        if m and (self.edges.min() < 0 or self.edges.max() >= n):
            raise ValueError("an edge refers to a vertex that does not exist")
        if m and np.any(self.edges[:, 0] == self.edges[:, 1]):
            bad = int(np.argwhere(self.edges[:, 0] == self.edges[:, 1])[0, 0])
            raise ValueError(f"edge {bad} joins a vertex to itself")
        if self.edge_dofs.shape[0] != m:
            raise ValueError("edge_dofs must have one row per edge")
        if not np.all(np.isfinite(self.edge_dofs)):
            raise ValueError("an edge's element dof is not finite")
        from lisfem.model.elements import element_for
        bad = element_for(self.model, self.element).check_dofs(self.edge_dofs)
        if bad:
            raise ValueError(bad)
        if not np.all(np.isfinite(self.tensions)):
            raise ValueError("an edge tension is not finite")
        if len(self.vertex_constraints) != n:
            raise ValueError("vertex_constraints must have one entry per vertex")
        self._check_constraint_refs("vertex", self.vertex_constraints)
        names = [b.name for b in self.bodies]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate body names in {names}")
        for term in tuple(self.bodies) + tuple(self.point_terms) + tuple(self.terms):
            term.check(self)
        glob = names + [c.name for c in self.global_constraints()[len(self.bodies):]]
        if len(set(glob)) != len(glob):
            raise ValueError(f"bodies and constraint terms share names: {glob} (their "
                             "multipliers are reported by name)")
        from lisfem.model.parameters import check_laws
        check_laws(self)
        if len(self.edge_interface) != m:
            raise ValueError("edge_interface must have one entry per edge")
        for name in ("edge_fixed", "edge_no_refine", "edge_constraints"):
            if len(getattr(self, name)) != m:
                raise ValueError(f"{name} must have one entry per edge")
        if any(self.edge_constraints):
            self._check_constraint_refs("edge", self.edge_constraints)
        for kind, count in (("vertex", n), ("edge", m)):
            for k, vals in getattr(self, f"{kind}_attributes").items():
                if len(vals) != count:
                    raise ValueError(f"{kind} attribute {k!r} must have one entry per {kind}")
        for k, v in self.landmarks.items():
            if not 0 <= v < n:
                raise ValueError(f"landmark {k!r} refers to vertex {v}, which does not exist")
        self._validate_boundaries()

    def _check_constraint_refs(self, kind: str, rows) -> None:
        """Every index in ``rows`` (one tuple per vertex or edge) names a level set."""
        nc = len(self.constraints)
        for i, cs in enumerate(rows):
            if cs and not all(0 <= c < nc for c in cs):
                c = next(c for c in cs if not 0 <= c < nc)
                raise ValueError(f"{kind} {i} refers to constraint {c}, which does not exist")

    def _validate_boundaries(self):
        nb, vb, eb = len(self.boundaries), self.vertex_boundary, self.edge_boundary
        if len(vb) != self.n_vertices or len(self.vertex_parameter) != self.n_vertices:
            raise ValueError("vertex_boundary and vertex_parameter must have one entry per "
                             "vertex")
        if len(eb) != self.n_edges:
            raise ValueError("edge_boundary must have one entry per edge")
        for name, a in (("vertex", vb), ("edge", eb)):
            if a.size and (a.min() < -1 or a.max() >= nb):
                raise ValueError(f"a {name} refers to a boundary curve that does not exist")
        if not nb:
            return
        if self.model != "string":
            raise ValueError("boundary curves exist in the string model only")
        if not np.all(np.isfinite(self.vertex_parameter)):
            raise ValueError("a boundary vertex's parameter is not finite")
        for i in np.flatnonzero(vb >= 0).tolist():
            if self.vertex_constraints[i]:
                raise ValueError(f"vertex {i} is on a boundary curve and on a constraint: "
                                 "expected one of them")
        for i in np.flatnonzero(eb >= 0).tolist():
            a, b = self.edges[i]
            if vb[a] != eb[i] or vb[b] != eb[i]:
                raise ValueError(f"edge {i} is on boundary {eb[i]} but its end points are "
                                 "not both on it")

    def _validate_vertices(self):
        """The checks that depend on the coordinates (all of them, for :meth:`with_vertices`)."""
        V = self.vertices
        if not np.all(np.isfinite(V)):
            bad = int(np.argwhere(~np.isfinite(V))[0, 0])
            raise ValueError(f"vertex {bad} has a non-finite coordinate")
        scale = max(1.0, float(np.max(np.abs(V)))) if len(V) else 1.0
        if self.model == "axisymmetric" and np.any(V[:, 0] < -1e-12 * scale):
            bad = int(np.argmin(V[:, 0]))
            raise ValueError(f"axisymmetric vertex {bad} has a negative radius {V[bad, 0]:g}")

    # -- convenience -----------------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    def body(self, name: str) -> Body:
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(f"no body named {name!r}; bodies are {[b.name for b in self.bodies]}")

    def with_vertices(self, vertices) -> "Scene":
        """The same scene with new coordinates (same topology).

        Only the coordinates are validated (the rest is unchanged and was checked when this
        scene was made; the full check walks every vertex's constraints in Python)."""
        v = np.array(vertices, dtype=np.float64)
        if v.shape != self.vertices.shape:
            raise ValueError(f"with_vertices: expected coordinates of shape "
                             f"{self.vertices.shape}, got {v.shape}")
        v.setflags(write=False)
        out = object.__new__(Scene)
        out.__dict__.update(self.__dict__)
        object.__setattr__(out, "vertices", v)
        object.__setattr__(out, "landmarks", dict(self.landmarks))
        for name in ("vertex_attributes", "edge_attributes"):
            object.__setattr__(out, name, dict(getattr(self, name)))
        object.__setattr__(out, "metadata", dict(self.metadata))
        out._validate_vertices()
        return out

    @property
    def n_edge_dofs(self) -> int:
        """Degrees of freedom per edge besides its end points (0: straight edges)."""
        return self.edge_dofs.shape[1]

    @property
    def state(self) -> np.ndarray:
        """``(N + E, 2)`` for curved elements (vertex coordinates, then each edge's dofs padded
        to two columns), else the ``(N, 2)`` vertex coordinates: what the solver iterates on."""
        k = self.n_edge_dofs
        on = self.boundary_vertices
        if not k and not len(on):
            return self.vertices
        rows = np.zeros((self.n_edges if k else 0, 2))
        if k:
            rows[:, :k] = self.edge_dofs
        prow = np.zeros((len(on), 2))
        prow[:, 0] = self.vertex_parameter[on]
        return np.concatenate([self.vertices, rows, prow])

    @property
    def boundary_vertices(self) -> np.ndarray:
        """Indices of the vertices on a boundary curve (their state rows' order)."""
        return np.flatnonzero(self.vertex_boundary >= 0)

    def with_state(self, state) -> "Scene":
        """The same scene at a :attr:`state` (coordinates, and the edges' dofs if curved)."""
        k = self.n_edge_dofs
        on = self.boundary_vertices
        if not k and not len(on):
            return self.with_vertices(state)
        S = np.asarray(state, dtype=np.float64)
        n = self.n_vertices
        ne = self.n_edges if k else 0
        if S.shape != (n + ne + len(on), 2):
            raise ValueError(f"with_state: expected a state of shape {(n + ne + len(on), 2)}, "
                             f"got {S.shape}")
        out = self.with_vertices(S[:n])
        if len(on):
            vp = np.array(self.vertex_parameter)
            vp[on] = S[n + ne:, 0]
            if not np.all(np.isfinite(vp)):
                raise ValueError("a boundary vertex's parameter is not finite")
            vp.setflags(write=False)
            object.__setattr__(out, "vertex_parameter", vp)
        if not k:
            return out
        ed = np.array(S[n:n + ne, :k])
        if not np.all(np.isfinite(ed)):
            raise ValueError("an edge's element dof is not finite")
        ed.setflags(write=False)
        object.__setattr__(out, "edge_dofs", ed)
        return out

    def with_targets(self, targets: Mapping[str, float]) -> "Scene":
        """The same scene with new target volumes for the named bodies (or targets of the
        named constraint terms)."""
        unknown = set(targets) - {c.name for c in self.global_constraints()}
        if unknown:
            raise KeyError(f"unknown bodies {sorted(unknown)}")
        def new(x):
            return replace(x, target=float(targets[x.name])) if x.name in targets else x
        return replace(self, bodies=tuple(map(new, self.bodies)),
                       point_terms=tuple(new(p) if p.target is not None else p
                                         for p in self.point_terms),
                       terms=tuple(new(t) if t.role == "constraint" else t for t in self.terms))

    # -- terms, physics and parameters -------------------------------------------------------
    def global_constraints(self) -> tuple:
        """The objects with a target whose multiplier is reported by name: the bodies, then
        the constraint point terms, then the constraint terms (:mod:`lisfem.model.terms`)."""
        return (self.bodies + tuple(p for p in self.point_terms if p.target is not None)
                + tuple(t for t in self.terms if t.role == "constraint"))

    def physics(self, per_edge: bool = False):
        """Everything of the scene that is not the mesh (:class:`lisfem.model.terms.Physics`): the
        terms with their coefficients, the parameters and their laws, the metadata
        (``per_edge``: the line tension per edge even where it could be given per interface)."""
        from lisfem.model.terms import Physics
        return Physics.of(self, per_edge)

    def stored_terms(self, per_edge: bool = False) -> tuple:
        """Every term the scene holds, in the order :data:`lisfem.model.terms.ORDER`: the
        :class:`~lisfem.model.builtin_terms.LineTension` and :class:`~lisfem.model.builtin_terms.Gravity`
        views of ``tensions`` and ``gravity``, the bodies, point terms, level sets and the
        generic terms."""
        return ((LineTension.of(self, per_edge), Gravity.of(self)) + tuple(self.bodies)
                + tuple(self.point_terms) + tuple(self.constraints) + tuple(self.terms))

    def with_physics(self, physics) -> "Scene":
        """This mesh and state with ``physics`` (from this scene or another with the same
        names, see :meth:`lisfem.model.terms.Physics.mismatch`)."""
        return physics.apply_to(self)

    def with_parameters(self, **values) -> "Scene":
        """The same mesh with the named parameters changed and the coefficients their laws
        give (:func:`lisfem.model.parameters.with_parameters`); recompiles no kernel."""
        from lisfem.model.parameters import with_parameters
        return with_parameters(self, **values)

    def interface_edges(self, name: str) -> np.ndarray:
        """Indices of the edges of the named interface."""
        k = self.interface_names.index(name)
        return np.flatnonzero(self.edge_interface == k)

    def vertex_degree(self) -> np.ndarray:
        return np.bincount(self.edges.ravel(), minlength=self.n_vertices)

    def equality_constraints(self, v: int) -> tuple:
        """Indices of the equality (two-sided) level sets vertex ``v`` declares."""
        return tuple(c for c in self.vertex_constraints[v] if not self.constraints[c].one_sided)

    def walls(self, v: int) -> tuple:
        """Indices of the one-sided level sets (walls) vertex ``v`` declares."""
        return tuple(c for c in self.vertex_constraints[v] if self.constraints[c].one_sided)
