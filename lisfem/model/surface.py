"""The surface model's scene: triangulated surfaces in 3D (Surface Evolver's SOAPFILM model).

A :class:`Surface` is plain data, as a :class:`~lisfem.model.scene.Scene` is for the string and
axisymmetric models: vertices in space, explicit edges, oriented triangular facets given as
signed edge loops, bodies bounded by oriented facets, level-set constraints (with Surface
Evolver's edge ENERGY and CONTENT integrands), gravity. The numerical kernels that turn it into
energies, gradients and Hessians live in :mod:`lisfem.assembly`; this module holds the data, its
validation and NumPy geometry (areas, normals, volumes) for checks and reports.

Conventions
    Coordinates ``(x, y, z)``, ``z`` up (gravity pulls towards ``-z``).

    Facet ``f`` is the loop of edges ``facet_edges[f] = (e0, e1, e2)`` run in the directions
    ``facet_signs[f]`` (+1: tail to head as stored, -1: reversed); the head of each oriented edge
    is the tail of the next. Its vertices ``facet_vertices[f] = (v0, v1, v2)`` are the tails of
    the oriented edges, and its normal is ``(x1 - x0) x (x2 - x0)`` (right-hand rule).

    A body is a set of facets with signs: +1 when the facet's normal points out of the body.
    Its volume is, by the divergence theorem, ``sum sign_f * integral_f z n_z dA`` (Surface
    Evolver's default field ``(0, 0, z)``; for a flat facet ``(z0 + z1 + z2)/3`` times its
    signed area projected on the xy plane), or with ``symmetric_content`` the field
    ``(x, y, z)/3`` (a tetrahedron to the origin per facet). The two agree on a closed body.
    A constraint's ``content`` integrand adds ``integral c . dl`` along the edges that lie on it
    (the part of a body's boundary that is the constraint's surface, not modelled by facets).
    Pressures are multipliers ``P = dE*/dV`` (Surface Evolver's convention), as in the other
    models.

    A constraint's ``energy`` integrand ``w`` adds ``integral w . dl`` along each edge on the
    constraint, in the edge's own direction (FIXED edges too: Surface Evolver 2.70 counts them,
    whatever its manual says; :mod:`lisfem.model.surface_integrals`). For the plane ``z = 0`` and
    ``w = (-k y, 0, 0)`` that is ``k`` times the wetted area enclosed by a contact line running
    counter-clockwise seen from above (Green's theorem), so ``k = -cos(theta_young)`` is Young's
    wetting energy per unit area.

Scenes are immutable; mesh operations return new surfaces. New vertices, edges and facets are
appended, so indices held by landmarks stay valid under refinement.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Mapping

import numpy as np

MODEL = "surface"


@dataclass(frozen=True, eq=False)
class SurfaceConstraint:
    """A level-set constraint ``formula(x, y, z) = 0`` (or a wall), with Surface Evolver's
    edge integrands.

    Parameters
    ----------
    name : str
        The constraint's name (a datafile's constraint number as a string).
    formula : callable
        ``formula(x, y, z, xp)``: JAX-traceable (it is differentiated twice); ``xp`` is the array
        module (``numpy`` or ``jax.numpy``).
    side : {0, 1, -1}, default 0
        0: an equality; +1 (``NONNEGATIVE``): a wall ``formula >= 0``; -1 (``NONPOSITIVE``):
        ``formula <= 0``.
    energy : callable, optional
        ``energy(x, y, z, xp) -> (w1, w2, w3)``: the vector integrand of ``integral w . dl``
        along the edges on this constraint (energy units).
    content : callable, optional
        ``content(x, y, z, xp) -> (c1, c2, c3)``: the vector integrand of ``integral c . dl``
        added to the volume of each body whose facets' edges lie on this constraint (Surface
        Evolver's sign rule: the edge lies positively on a facet that lies positively on the
        body).
    convex : bool, default False
        Surface Evolver's ``CONVEX``: each edge on the constraint carries a gap energy,
        ``gap_constant * |S| (|S . n_tail| + |S . n_head|) / 12`` as Surface Evolver 2.70
        computes it (``S`` the edge vector, ``n`` the constraint's unit normal at each end;
        FIXED edges carry none; the constant is the surface's ``metadata["gap_constant"]``,
        default 1; :mod:`lisfem.model.surface_integrals`).
    """

    name: str
    formula: Callable
    side: int = 0
    energy: Callable | None = None
    content: Callable | None = None
    convex: bool = False

    def __post_init__(self):
        if self.side not in (0, 1, -1):
            raise ValueError(f"constraint {self.name!r}: side must be 0, 1 or -1, not {self.side!r}")


@dataclass(frozen=True, eq=False)
class SurfaceBody:
    """A body bounded by oriented facets.

    Parameters
    ----------
    name : str
        The body's name (its pressure is reported under it).
    facets : tuple of int
        Facet indices of its boundary.
    signs : tuple of int
        +1 when the facet's normal points out of the body, -1 into it.
    target : float, optional
        The prescribed volume; None with a prescribed ``pressure`` or a free volume.
    density : float, default 0.0
        Mass per unit volume (energy ``gravity * density * integral z dV``).
    pressure : float, optional
        A prescribed pressure (energy ``-pressure * volume``, no volume constraint).
    """

    name: str
    facets: tuple
    signs: tuple
    target: float | None = None
    density: float = 0.0
    pressure: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "facets", tuple(int(f) for f in self.facets))
        object.__setattr__(self, "signs", tuple(int(s) for s in self.signs))
        if len(self.facets) != len(self.signs):
            raise ValueError(f"body {self.name!r}: {len(self.facets)} facets but "
                             f"{len(self.signs)} signs")
        if any(s not in (1, -1) for s in self.signs):
            raise ValueError(f"body {self.name!r}: facet signs must be +1 or -1")


@dataclass(frozen=True, eq=False)
class SurfaceBoundary:
    """A parametric curve in space (Surface Evolver's ``BOUNDARY n PARAMETERS 1``).

    Parameters
    ----------
    name : str
        The boundary's name (a datafile's boundary number as a string).
    curve : callable
        ``curve(p) -> ((x, y, z), (dx/dp, dy/dp, dz/dp))`` at one parameter value ``p``
        (plain floats; length units, and length per unit of ``p``).

    xyz : callable, optional
        ``xyz(p) -> (x, y, z)``: the same curve, JAX-traceable in ``p`` (an array,
        elementwise). Needed for free vertices on the curve: their unknown is the parameter,
        and the assembly differentiates ``xyz`` twice (:mod:`lisfem.assembly.surface_boundary`).

    A vertex on it sits at ``curve(p)`` for its parameter (``Surface.vertex_parameter``); an
    edge on it (``Surface.edge_boundary``) is refined at the curve's point of the mean of its
    ends' parameters (:func:`lisfem.mesh.triangles.refine`). A fixed vertex on a boundary stays
    at its point; a free one slides along the curve (its parameter is the solver's unknown, as
    Surface Evolver's boundary vertices carry ``p1``).
    """

    name: str
    curve: Callable
    xyz: Callable | None = None

    def point(self, p) -> np.ndarray:
        """``curve(p)`` as a (3,) array."""
        return np.asarray(self.curve(float(p))[0], dtype=np.float64).reshape(3)

    def parameter_near(self, point, p0, steps: int = 60) -> float:
        """The parameter of the curve's point nearest ``point`` (3,), by Gauss-Newton from
        ``p0`` (quadratic for a point on the curve), iterated to round-off; NaN where a
        derivative vanishes or the curve is not finite."""
        x = np.asarray(point, dtype=np.float64).reshape(3)
        p = float(p0)
        for _ in range(steps):
            xv, dx = (np.asarray(u, dtype=np.float64).reshape(3) for u in self.curve(p))
            dd = float(dx @ dx)
            if not (dd > 0 and np.all(np.isfinite(xv))):
                return float("nan")
            step = float(dx @ (x - xv)) / dd
            p += step
            if abs(step) <= 4 * np.finfo(float).eps * max(1.0, abs(p)):
                break
        return p


def _frozen(a, dtype, shape=None):
    arr = np.array(a, dtype=dtype)
    if shape is not None:
        arr = arr.reshape(shape)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Surface:
    """A triangulated surface problem (module docstring for the conventions).

    Parameters
    ----------
    vertices : (N, 3) array of float
        Vertex coordinates ``(x, y, z)``.
    edges : (E, 2) array of int
        Vertex indices (tail, head).
    facet_edges : (F, 3) array of int
        The edges of each facet's loop.
    facet_signs : (F, 3) array of int
        +1 or -1 per loop edge: run as stored or reversed.
    facet_tension : (F,) array of float, default 1
        Energy per unit area of each facet (0: a display facet, no energy).
    fixed : (N,) array of bool, default False
        Fixed vertices are not unknowns.
    vertex_constraints : tuple, default ()
        N tuples of indices into ``constraints`` (empty: no vertex is constrained).
    constraints : tuple of SurfaceConstraint, default ()
    bodies : tuple of SurfaceBody, default ()
    gravity : float, default 0.0
        Surface Evolver's ``gravity_constant`` G (energy ``G * density * integral z dV``).
    facet_interface : (F,) array of int, optional
        Index into ``interface_names`` of each facet's interface (default 0).
    interface_names : tuple of str, default ("surface",)
    edge_constraints : tuple, default ()
        E tuples of indices into ``constraints``: where a refined edge's midpoint goes.
    edge_fixed, edge_no_refine : (E,) array of bool, optional
        Surface Evolver's edge ``FIXED`` (its midpoint is fixed; its constraint integrals
        still count, as in Surface Evolver 2.70) and ``NO_REFINE``.
    facet_fixed, facet_no_refine : (F,) array of bool, optional
        Surface Evolver's facet ``FIXED`` and ``NO_REFINE``.
    symmetric_content : bool, default False
        Volumes with the field ``(x, y, z)/3`` instead of ``(0, 0, z)``.
    boundaries : tuple of SurfaceBoundary, default ()
    vertex_boundary : (N,) array of int, optional
        Index into ``boundaries`` of each vertex's curve (-1: none, the default); a free one
        slides along its curve (its boundary needs ``xyz``; no constraint on it).
    vertex_parameter : (N,) array of float, optional
        Each boundary vertex's curve parameter (NaN for the others).
    edge_boundary : (E,) array of int, optional
        Index into ``boundaries`` of each edge's curve (-1: none); both its ends on that curve
        (a free one, whose midpoint is free, needs the boundary's ``xyz``).
    landmarks, metadata, parameters : mapping, optional
        Named vertices; free-form information; the named parameters the scene was made for.
    terms : tuple, default ()
        Centroid constraints and linear potentials on bodies
        (:mod:`lisfem.model.surface_centroid`).
    laws : mapping, default {}
        Coefficient address -> law of the ``parameters`` (:mod:`lisfem.model.surface_parameters`:
        how the tensions, targets, gravity and constraint energies depend on them; what
        sensitivities differentiate and sweeps vary).
    """

    vertices: np.ndarray
    edges: np.ndarray
    facet_edges: np.ndarray
    facet_signs: np.ndarray
    facet_tension: np.ndarray | float = 1.0
    fixed: np.ndarray | bool = False
    vertex_constraints: tuple = ()
    constraints: tuple = ()
    bodies: tuple = ()
    gravity: float = 0.0
    facet_interface: np.ndarray | None = None
    interface_names: tuple = ("surface",)
    edge_constraints: tuple = ()
    edge_fixed: np.ndarray | None = None
    edge_no_refine: np.ndarray | None = None
    facet_fixed: np.ndarray | None = None
    facet_no_refine: np.ndarray | None = None
    symmetric_content: bool = False
    boundaries: tuple = ()
    vertex_boundary: np.ndarray | None = None
    vertex_parameter: np.ndarray | None = None
    edge_boundary: np.ndarray | None = None
    landmarks: Mapping = field(default_factory=dict)
    metadata: Mapping = field(default_factory=dict)
    parameters: Mapping = field(default_factory=dict)
    terms: tuple = ()
    laws: Mapping = field(default_factory=dict)

    model = MODEL

    def __post_init__(self):
        v = _frozen(self.vertices, np.float64, (-1, 3))
        e = _frozen(self.edges, np.int64, (-1, 2))
        fe = _frozen(self.facet_edges, np.int64, (-1, 3))
        fs = _frozen(self.facet_signs, np.int64, (-1, 3))
        n, ne, nf = len(v), len(e), len(fe)
        if fs.shape != fe.shape:
            raise ValueError(f"facet_signs has shape {fs.shape}, facet_edges {fe.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("vertices: not every coordinate is finite")
        if ne and (e.min() < 0 or e.max() >= n):
            raise ValueError(f"edges name vertices outside 0..{n - 1}")
        if ne and np.any(e[:, 0] == e[:, 1]):
            k = int(np.flatnonzero(e[:, 0] == e[:, 1])[0])
            raise ValueError(f"edge {k} joins vertex {int(e[k, 0])} to itself")
        if nf and (fe.min() < 0 or fe.max() >= ne):
            raise ValueError(f"facet_edges name edges outside 0..{ne - 1}")
        if nf and not np.all(np.abs(fs) == 1):
            raise ValueError("facet_signs must be +1 or -1")
        vals = {"vertices": v, "edges": e, "facet_edges": fe, "facet_signs": fs}
        vals["facet_tension"] = _frozen(np.broadcast_to(
            np.asarray(self.facet_tension, dtype=np.float64), (nf,)), np.float64)
        vals["fixed"] = _frozen(np.broadcast_to(np.asarray(self.fixed, dtype=bool), (n,)), bool)
        vals["facet_interface"] = _frozen(
            np.zeros(nf, np.int64) if self.facet_interface is None else self.facet_interface,
            np.int64, (nf,))
        for name, size in (("edge_fixed", ne), ("edge_no_refine", ne), ("facet_fixed", nf),
                           ("facet_no_refine", nf)):
            a = getattr(self, name)
            vals[name] = _frozen(np.zeros(size, bool) if a is None else a, bool, (size,))
        for name, size, dtype, empty in (("vertex_boundary", n, np.int64, -1),
                                          ("vertex_parameter", n, np.float64, np.nan),
                                          ("edge_boundary", ne, np.int64, -1)):
            a = getattr(self, name)
            vals[name] = _frozen(np.full(size, empty, dtype) if a is None else a, dtype, (-1,))
            if len(vals[name]) != size:
                raise ValueError(f"{name} has {len(vals[name])} entries for {size} "
                                 f"{'vertices' if size == n else 'edges'}")
        for name, a in vals.items():
            object.__setattr__(self, name, a)
        object.__setattr__(self, "boundaries", tuple(self.boundaries))
        self._check_boundaries(vals)
        vc = tuple(tuple(int(c) for c in cs) for cs in self.vertex_constraints) or ((),) * n
        ec = tuple(tuple(int(c) for c in cs) for cs in self.edge_constraints) or ((),) * ne
        if len(vc) != n:
            raise ValueError(f"vertex_constraints has {len(vc)} entries for {n} vertices")
        if len(ec) != ne:
            raise ValueError(f"edge_constraints has {len(ec)} entries for {ne} edges")
        nc = len(self.constraints)
        for what, table in (("vertex", vc), ("edge", ec)):
            for i, cs in enumerate(table):
                if any(c < 0 or c >= nc for c in cs):
                    raise ValueError(f"{what} {i} names a constraint outside 0..{nc - 1}")
        object.__setattr__(self, "vertex_constraints", vc)
        object.__setattr__(self, "edge_constraints", ec)
        object.__setattr__(self, "interface_names", tuple(self.interface_names))
        if nf and (vals["facet_interface"].min() < 0
                   or vals["facet_interface"].max() >= len(self.interface_names)):
            raise ValueError("facet_interface names an interface outside interface_names")
        for b in self.bodies:
            if any(f < 0 or f >= nf for f in b.facets):
                raise ValueError(f"body {b.name!r} names a facet outside 0..{nf - 1}")
        # the loops must close: the head of each oriented edge is the tail of the next
        if nf:
            tails, heads = self._oriented_ends()
            bad = np.flatnonzero(np.any(heads != np.roll(tails, -1, axis=1), axis=1))
            if len(bad):
                f = int(bad[0])
                raise ValueError(f"facet {f}: edges {fe[f].tolist()} with signs {fs[f].tolist()} "
                                 "do not form a closed loop")
        fv = tails if nf else np.zeros((0, 3), np.int64)
        object.__setattr__(self, "_facet_vertices", _frozen(fv, np.int64, (-1, 3)))
        if self.terms:
            from lisfem.model.surface_centroid import check_terms
            object.__setattr__(self, "terms", tuple(self.terms))
            check_terms(self)

    def _check_boundaries(self, vals):
        vb, vp, eb = vals["vertex_boundary"], vals["vertex_parameter"], vals["edge_boundary"]
        nb = len(self.boundaries)
        for what, a in (("vertex_boundary", vb), ("edge_boundary", eb)):
            if len(a) and (a.min() < -1 or a.max() >= nb):
                raise ValueError(f"{what} names a boundary outside 0..{nb - 1}")
        on = vb >= 0
        if np.any(on & ~np.isfinite(vp)):
            raise ValueError(f"vertex {int(np.flatnonzero(on & ~np.isfinite(vp))[0])} is on a "
                             "boundary but its parameter is not finite")
        for v in np.flatnonzero(on & ~vals["fixed"]).tolist():
            if self.boundaries[vb[v]].xyz is None:
                raise ValueError(f"vertex {v} is free on boundary {self.boundaries[vb[v]].name!r}"
                                 ", which has no JAX-traceable xyz: a free boundary vertex's "
                                 "parameter is an unknown, differentiated through xyz")
            if len(self.vertex_constraints) > v and len(self.vertex_constraints[v]):
                raise ValueError(f"vertex {v} is free on boundary {self.boundaries[vb[v]].name!r}"
                                 " and on a constraint: a free boundary vertex on a level set or "
                                 "wall is not supported")
        for e in np.flatnonzero(eb >= 0).tolist():
            b = eb[e]
            if not vals["edge_fixed"][e] and self.boundaries[b].xyz is None:
                raise ValueError(f"edge {e} is on boundary {self.boundaries[b].name!r} but not "
                                 "fixed, and the boundary has no JAX-traceable xyz (its "
                                 "midpoint would be a free boundary vertex)")
            if not all(vb[w] == b for w in vals["edges"][e]):
                raise ValueError(f"edge {e} is on boundary {self.boundaries[b].name!r} but its "
                                 "ends are not both on it")

    def _oriented_ends(self):
        e = self.edges[self.facet_edges]                       # (F, 3, 2)
        forward = self.facet_signs > 0
        tails = np.where(forward, e[..., 0], e[..., 1])
        heads = np.where(forward, e[..., 1], e[..., 0])
        return tails, heads

    @classmethod
    def from_triangles(cls, vertices, triangles, **fields) -> "Surface":
        """A surface from vertex triples (each in the order of its normal): one edge per
        unordered vertex pair, stored from the lower to the higher index the first time it is
        met, with the signs the loops need. ``fields`` are the other fields."""
        tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        index: dict = {}
        edges, fe, fs = [], np.zeros_like(tri), np.zeros_like(tri)
        for f, (a, b, c) in enumerate(tri.tolist()):
            for k, (p, q) in enumerate(((a, b), (b, c), (c, a))):
                key = (min(p, q), max(p, q))
                if key not in index:
                    index[key] = len(edges)
                    edges.append(key)
                fe[f, k] = index[key]
                fs[f, k] = 1 if p < q else -1
        return cls(vertices=vertices, edges=np.array(edges, np.int64).reshape(-1, 2),
                   facet_edges=fe, facet_signs=fs, **fields)

    # --- sizes and derived topology ---------------------------------------------------------

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    @property
    def n_facets(self) -> int:
        return len(self.facet_edges)

    @property
    def facet_vertices(self) -> np.ndarray:
        """(F, 3) vertex indices of each facet, in loop order (normal by the right-hand rule)."""
        return self._facet_vertices

    def with_vertices(self, vertices) -> "Surface":
        """The same surface with new vertex coordinates; each free vertex on a boundary gets the
        parameter of its curve's point nearest its new position (Gauss-Newton from its old
        parameter), so that refinement's mean parameters follow the vertices as they slide."""
        vertices = np.asarray(vertices, dtype=np.float64)
        slide = np.flatnonzero((self.vertex_boundary >= 0) & ~self.fixed)
        if not len(slide):
            return replace(self, vertices=vertices)
        par = np.array(self.vertex_parameter, dtype=np.float64)
        for v in slide.tolist():
            par[v] = self.boundaries[int(self.vertex_boundary[v])].parameter_near(
                vertices[v], par[v])
        return replace(self, vertices=vertices, vertex_parameter=par)

    @property
    def sliding_vertices(self) -> np.ndarray:
        """Indices of the free vertices on a parametric boundary (their unknown is the
        parameter)."""
        return np.flatnonzero((self.vertex_boundary >= 0) & ~self.fixed)

    def with_parameters(self, **values) -> "Surface":
        """The same mesh with the named parameters changed and the coefficients their laws
        give (:func:`lisfem.model.surface_parameters.with_parameters`)."""
        from lisfem.model.surface_parameters import with_parameters
        return with_parameters(self, **values)

    # --- NumPy geometry (checks and reports; the solver uses the assembly's kernels) -------

    def facet_normals(self) -> np.ndarray:
        """(F, 3) area-weighted normals ``(x1 - x0) x (x2 - x0) / 2`` (length = facet area)."""
        p = self.vertices[self.facet_vertices]
        return 0.5 * np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])

    def facet_areas(self) -> np.ndarray:
        """(F,) facet areas."""
        return np.linalg.norm(self.facet_normals(), axis=1)

    def facet_contents(self) -> np.ndarray:
        """(F,) each facet's volume contribution with sign +1: ``integral z n_z dA`` (default)
        or ``integral (x, y, z)/3 . n dA`` (``symmetric_content``); exact for flat facets."""
        p = self.vertices[self.facet_vertices]
        nrm = self.facet_normals()
        if self.symmetric_content:
            return np.einsum("fi,fi->f", p.mean(axis=1), nrm) / 3.0
        return p[:, :, 2].mean(axis=1) * nrm[:, 2]

    def body_volumes(self) -> np.ndarray:
        """Volume of each body from its facets alone (constraint ``content`` integrands are
        edge terms, added by the assembly)."""
        c = self.facet_contents()
        return np.array([float(np.dot(np.asarray(b.signs, float), c[list(b.facets)]))
                         for b in self.bodies])

    def total_area(self, tension_weighted: bool = True) -> float:
        """Sum of facet areas, times their tensions when ``tension_weighted``."""
        a = self.facet_areas()
        return float(np.dot(self.facet_tension, a) if tension_weighted else a.sum())
