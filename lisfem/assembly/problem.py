"""Energy, volumes and constraints of a scene, with exact derivatives, assembled sparsely.

One concept, the assembly of a scene's terms into values and exact sparse derivatives (over
600 lines: the index arrays, the compiled kernels and their scatter belong together).

Layer: kernels + assembly. Each term is a per-element function (``lisfem.model.elements`` for edges,
user formulas for point terms and level sets); its gradient and Hessian come from JAX autodiff
(``jax.grad``/``jax.hessian``, no hand-written derivatives) evaluated over all elements with
``jax.vmap`` under ``jax.jit``; the element Hessians are scattered into a ``scipy.sparse`` matrix.
Only the terms the scene declares are compiled and evaluated: no bodies, no content kernel
values are used; no gravity, the moment term has weight zero and is skipped at trace time.

Shapes are padded to power-of-two buckets (padded elements have zero weight and sit on a dummy
segment of length 1, so their values, gradients and Hessians are exactly zero and finite), so a
refinement or a sweep compiles a handful of shapes, not one per mesh.

Unknowns are the coordinates of the free (non-fixed) vertices, flattened ``[x0, y0, x1, y1, ...]``,
then, for curved elements (``Scene.element = "arc"``), each edge's own dofs (its turning angle)
unless the edge is FIXED, then the curve parameter of each free vertex on a boundary curve
(:mod:`lisfem.model.boundary`). The kernels see coordinates only: internally such a vertex has two
coordinate dofs after all others (``Problem.n_coord`` of them in all), and :meth:`Problem.linearize`
maps the derivatives to the parameters by the chain rule. The solver iterates on :attr:`Scene.state` (vertex rows, then one row
per edge holding its dofs); :meth:`Problem.pack` / :meth:`Problem.unpack` map it to the unknowns.
The Lagrangian is ``L = E - sum_b nu_b (V_b - V_b^0) - sum_k mu_k g_k``; with this sign the
multiplier of a volume constraint is the pressure ``P_b = dE*/dV_b``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.sparse as sp

from lisfem.runtime import roundoff
from lisfem.runtime.kernels import Kernel, jax, jnp
from lisfem.model.elements import carries_dofs, element_for
from lisfem.model.elements import length as segment_length
from lisfem.model.scene import Scene
from lisfem.model.builtin_terms import Body
from lisfem.model.builtin_terms import Gravity, LineTension

_MIN_BUCKET = 64
_KERNEL_MIN = 1024


def bucket(n: int) -> int:
    """The padded size for ``n`` elements: the next power of two, at least 64."""
    return max(_MIN_BUCKET, 1 << max(0, int(n - 1).bit_length()))


def kernel_size(n: int) -> int:
    """The batch a kernel is evaluated on for ``n`` elements: :func:`bucket`, at least 1024.

    One shape serves every coarse-to-fine level up to 1024 elements, so a default solve traces
    and compiles each kernel once (a compilation costs many thousand times more than evaluating
    a padded batch of 1024 elements). The NumPy side works on the first ``bucket(n)`` rows as before."""
    return max(_KERNEL_MIN, bucket(n))


def _pad_rows(a: np.ndarray, size: int) -> np.ndarray:
    """``a`` with zero rows appended up to ``size`` rows."""
    if len(a) >= size:
        return a
    out = np.zeros((size,) + a.shape[1:], dtype=a.dtype)
    out[: len(a)] = a
    return out


# --- compiled kernels (cached per element type / formula, and by JAX per shape) -------------

@lru_cache(maxsize=None)
def _edge_kernels(model: str, with_gravity: bool, element: str = "linear"):
    """The fused edge kernel of the built-in edge terms (line tension, gravity, the bodies'
    content: their ``element_value``, :mod:`lisfem.model.terms`): energy, content, their gradients
    and the Lagrangian's Hessian of one edge, ``q = (x0, y0, x1, y1)`` for straight edges and
    ``(x0, y0, x1, y1, dofs...)`` for a curved element (its own degrees of freedom after the
    end points)."""
    el = element_for(model, element)
    curved = el.n_dofs > 0

    def parts(q):         # the element formulas' arguments: end points, then any own dofs
        return (q[:2], q[2:4], q[4:]) if curved else (q[:2], q[2:])

    def energy(q, tension, w_grav):
        e = tension * LineTension.element_value(el, parts(q), jnp)
        if with_gravity:
            e = e + w_grav * Gravity.element_value(el, parts(q), jnp)
        return e

    def content(q):
        return Body.element_value(el, parts(q), jnp)

    def lagrangian(q, tension, w_grav, w_content):
        return energy(q, tension, w_grav) - w_content * content(q)

    def full(q, tension, w_grav, w_content):
        return (energy(q, tension, w_grav), jax.grad(energy)(q, tension, w_grav),
                content(q), jax.grad(content)(q),
                jax.hessian(lagrangian)(q, tension, w_grav, w_content))

    key = ("edge", model, element, with_gravity) if curved else ("edge", model, with_gravity)
    return Kernel(jax.vmap(full), key=key)


@lru_cache(maxsize=None)
def _length_kernel():
    """Edge length with its gradient and Hessian (for the solver's spacing constraints)."""
    def length(q):
        return segment_length(q[:2], q[2:], jnp)

    def full(q):
        return length(q), jax.grad(length)(q), jax.hessian(length)(q)

    return Kernel(jax.vmap(full), key=("length",))


@lru_cache(maxsize=None)
def _integral_kernels(term_kind, integrand, order: int, element: str):
    """An edge-integral term's kernel: ``coef * I(q)`` of one edge, its gradient and Hessian
    (``q`` as in :func:`_edge_kernels`; ``coef`` the term's modulus on that edge, a runtime
    argument). ``term_kind`` builds the term again (the cache key is its integrand)."""
    term = term_kind(name="", integrand=integrand, order=order)
    curved = carries_dofs(element)

    def value(q, coef):
        if curved:
            return coef * term.element_value(q[:2], q[2:4], q[4:], jnp)
        return coef * term.element_value(q[:2], q[2:4], None, jnp)

    def full(q, coef):
        return value(q, coef), jax.grad(value)(q, coef), jax.hessian(value)(q, coef)

    key = _formula_key(integrand)
    kind = (term_kind.__module__, term_kind.__qualname__)    # what element_value does with it
    return Kernel(jax.vmap(full),
                  key=None if key is None else ("integral", element, order) + kind + key)


def _formula_key(func):
    """A key naming what ``func`` computes across processes, or ``None`` (compiled in each
    process, never stored): datafile formulas (:class:`lisfem.evolver.expr.Formula`) have one
    (their text, coordinates and parameter values); so do module-level functions of lisfem's
    own package (:func:`_module_function_key`: the builders' substrate and wetting functions);
    other Python functions do not."""
    ident = getattr(func, "_identity", None)
    if ident is None or type(func).__name__ != "Formula":
        return _module_function_key(func)
    try:
        return ("formula", repr(ident()))
    except Exception:
        return None


def _module_function_key(func):
    """``("function", module, qualified name)`` for a plain function defined at the top level
    of a module of lisfem's package, else ``None``.

    Safe because every kernel-cache key also holds the digest of every source file of the
    package (:func:`lisfem.runtime.kernels._host_fingerprint`): an edit of the function, or of
    anything it calls in the package, changes the key. Refused (``None``): closures, lambdas and
    nested functions (``<`` in the qualified name), functions with default arguments, a
    function that is no longer what its module holds under that name (rebound or patched), and
    every function outside the package: a user's module, or what it reads (globals, other
    modules), is not under the key, so its kernels are compiled in each process."""
    import sys
    import types

    if not isinstance(func, types.FunctionType):
        return None
    mod, qual = getattr(func, "__module__", None), getattr(func, "__qualname__", "")
    if not mod or not (mod == "lisfem" or mod.startswith("lisfem.")) or "<" in qual:
        return None
    if func.__closure__ or func.__defaults__ or func.__kwdefaults__:
        return None
    obj = sys.modules.get(mod)
    for part in qual.split("."):
        obj = getattr(obj, part, None)
    if obj is not func:
        return None
    return ("function", mod, qual)


@lru_cache(maxsize=None)
def _ratio_kernel(phi):
    """``phi(I)``, its gradient and Hessian in the ``K`` integrals ``I`` (a row that is a
    function of a few edge integrals, :meth:`Problem._ratio_rows`)."""
    def full(i):
        return phi(i), jax.grad(phi)(i), jax.hessian(phi)(i)

    return jax.jit(full)


@lru_cache(maxsize=None)
def _point_kernels(func):
    def f(p):
        return func(p[0], p[1])

    def full(p):
        return f(p), jax.grad(f)(p), jax.hessian(f)(p)

    key = _formula_key(func)
    return Kernel(jax.vmap(full), key=None if key is None else ("point",) + key)


def hessian_plan(dofs: np.ndarray):
    """For element Hessians ``(E, k, k)`` over the dofs ``(E, k)`` (-1: fixed): the flat
    positions of the free entries, and their rows and columns in the global matrix."""
    E, k = dofs.shape
    ok = dofs >= 0
    sel = np.flatnonzero(ok[:, :, None] & ok[:, None, :])
    rows = np.broadcast_to(dofs[:, :, None], (E, k, k)).ravel()[sel]
    cols = np.broadcast_to(dofs[:, None, :], (E, k, k)).ravel()[sel]
    return sel, rows, cols


def _call(kernel, n: int, *args):
    """The kernel's outputs at ``args`` (rows padded to its batch), cut to their first ``n``
    rows, as NumPy arrays."""
    return tuple(np.asarray(a)[:n] for a in kernel(*args))


def _pad_index(idx: np.ndarray, size: int, fill: int) -> np.ndarray:
    out = np.full(size, fill, dtype=np.int64)
    out[: len(idx)] = idx
    return out


@dataclass
class Linearization:
    """Values and first/second derivatives at one state (free-dof space, length ``n``)."""

    energy: float
    grad: np.ndarray          # (n,) dE/dX
    volumes: np.ndarray       # (B,) volumes of the volume-constrained bodies
    volume_jac: np.ndarray    # (B, n) their dV_b/dX, dense (B is small)
    cons: np.ndarray          # (m,) level-set values g_k at the constrained vertices
    cons_jac: sp.coo_matrix   # (m, n)
    hess: sp.coo_matrix       # (n, n) Hessian of the Lagrangian at the given multipliers
    # (both COO with repeated entries, one per element contribution, summed by every sparse
    # operation: converting to CSR here, and again when the solver appends its own terms and
    # the KKT matrix is assembled, cost more than the factorisation of a small system)
    all_volumes: np.ndarray | None = None   # every body's volume (prescribed-pressure ones too)
    # ``(U (n, r), lam (r,))`` or None: where set, ``hess`` is only the sparse part and the
    # Hessian is ``hess + U diag(lam) U^T`` (lisfem.solver.low_rank; only
    # SurfaceProblem.linearize_low_rank sets it, for the surface solver's steps and checks)
    low_rank: tuple | None = None


class Problem:
    """A scene's topology compiled once: index maps, padded arrays, kernels.

    Create one per topology (mesh); evaluate it at any coordinates of that topology.
    """

    def __init__(self, scene: Scene):
        self.scene = scene
        nv = scene.n_vertices
        ne = scene.n_edges
        on_curve = np.asarray(scene.vertex_boundary) >= 0
        self.free = ~scene.fixed & ~on_curve
        # curved elements: the state has one more row per edge, its dofs (Scene.state); they
        # are unknowns after the vertex coordinates (fixed only on a FIXED edge)
        self.nd = scene.n_edge_dofs
        self.nv = nv
        # boundary vertices: one state row each, (p, 0), after the edge rows
        self.on_curve = np.flatnonzero(on_curve)
        self.p_row0 = nv + (ne if self.nd else 0)
        nrows = self.p_row0 + len(self.on_curve)
        self.n_rows = nrows
        # dof index of coordinate (v, c) of the state; -1 for fixed vertices
        dof = -np.ones((nrows + 2, 2), dtype=np.int64)
        free_idx = np.flatnonzero(self.free)
        dof[free_idx, 0] = 2 * np.arange(len(free_idx))
        dof[free_idx, 1] = 2 * np.arange(len(free_idx)) + 1
        self.n = 2 * len(free_idx)
        if self.nd:
            self.dof_free = ~np.asarray(scene.edge_fixed, dtype=bool)
            fe = np.flatnonzero(self.dof_free)
            dof[nv + fe, 0] = self.n + np.arange(len(fe))
            self.n += len(fe)
        # free boundary vertices: their coordinates are internal dofs after all the others
        # (n_coord in all); the unknowns hold their parameters there instead (n in all)
        self.n_plain = self.n
        j_free = np.flatnonzero(~scene.fixed[self.on_curve])
        self.curve_vertex = self.on_curve[j_free]           # free boundary vertices
        self.curve_p_row = self.p_row0 + j_free             # their parameter rows
        nbf = len(self.curve_vertex)
        dof[self.curve_vertex, 0] = self.n + 2 * np.arange(nbf)
        dof[self.curve_vertex, 1] = self.n + 2 * np.arange(nbf) + 1
        self.n_coord = self.n + 2 * nbf
        self.n = self.n_coord
        self.dof = dof
        self._dummy = (nrows, nrows + 1)  # two dummy vertices (0,0), (1,0) for padded edges

        # --- edges
        self.ne_pad = bucket(ne)
        # the kernels' batch (>= ne_pad; rows past it: dummy). Curved elements: their own
        # bucket, not the shared 1024 floor (their kernels cost ~100x a straight edge's, and an
        # arc scene has few edges)
        self.nk = kernel_size(ne) if not scene.n_edge_dofs else bucket(ne)
        self.e0 = _pad_index(scene.edges[:, 0], self.ne_pad, nrows)
        self.e1 = _pad_index(scene.edges[:, 1], self.ne_pad, nrows + 1)
        self._k0 = _pad_index(self.e0, self.nk, nrows)
        self._k1 = _pad_index(self.e1, self.nk, nrows + 1)
        if self.nd:                      # the state row of each edge's dofs (dummy: zeros)
            self.ed_row = _pad_index(nv + np.arange(ne), self.ne_pad, nrows)
            self._kd = _pad_index(self.ed_row, self.nk, nrows)
        self.tension = np.zeros(self.ne_pad)
        self.tension[:ne] = scene.tensions
        self._k_tension = _pad_rows(self.tension, self.nk)
        nb = len(scene.bodies)
        # bodies with a prescribed volume carry a constraint and a multiplier; bodies with a
        # prescribed pressure P add -P V to the energy (their "multiplier" is fixed at P)
        # the global constraints: bodies, then constraint point terms and constraint terms
        # (their "volumes" are the terms' values, their multipliers reported by name)
        glob = scene.global_constraints()
        self.all_body_names = tuple(b.name for b in glob)
        self.constrained = np.array([j for j, b in enumerate(glob)
                                     if getattr(b, "pressure", None) is None], dtype=np.int64)
        self.body_names = tuple(self.all_body_names[j] for j in self.constrained)
        self.targets = np.array([glob[j].target for j in self.constrained], dtype=float)
        self.fixed_pressure = np.array([0.0 if getattr(b, "pressure", None) is None
                                        else b.pressure for b in glob])
        inc = np.zeros((self.ne_pad, nb))  # signed edge-body incidence
        for j, b in enumerate(scene.bodies):
            for k, s in zip(b.edges, b.signs):
                inc[k, j] += s
        self.incidence = inc
        self.with_gravity = bool(scene.gravity) and any(b.density for b in scene.bodies)
        dens = np.array([b.density for b in scene.bodies]) if nb else np.zeros(0)
        self.w_grav = inc @ (scene.gravity * dens) if self.with_gravity else np.zeros(self.ne_pad)
        self._k_w_grav = _pad_rows(self.w_grav, self.nk)
        self._edge_full = _edge_kernels(scene.model, self.with_gravity,
                                        scene.element if self.nd else "linear")
        edofs = np.concatenate([dof[self.e0], dof[self.e1]], axis=1)  # (Ep, 4)
        self._edge_dofs = edofs          # the end points' dofs (the chords, equal edges)
        if self.nd:                      # the kernels' q: end points, then the edge's dofs
            edofs = np.concatenate([edofs, dof[self.ed_row, : self.nd]], axis=1)
        wq = edofs.shape[1]
        # scatter plans (topology only, so built once): flat positions of the free entries of
        # the per-edge gradients (Ep, wq) and Hessians (Ep, wq, wq), and where they go
        ok = edofs >= 0
        self._g_sel = np.flatnonzero(ok)
        self._g_idx = edofs.ravel()[self._g_sel]
        self._h_sel, self._h_rows, self._h_cols = hessian_plan(edofs)
        self._g_sel, self._g_idx = roundoff.sum_order(self._g_sel, self._g_idx)   # LISFEM_PERTURB
        self._h_sel, self._h_rows, self._h_cols = roundoff.sum_order(self._h_sel, self._h_rows,
                                                                     self._h_cols)
        self._vjac_plan = []      # per body: flat positions in the (Ep, wq) content gradients,
        for j in range(nb):       # their dofs and the signed incidence of their edge
            w4 = np.repeat(inc[:, j], wq).reshape(-1, wq)
            sel = np.flatnonzero(ok & (w4 != 0))
            self._vjac_plan.append((sel, edofs.ravel()[sel], w4.ravel()[sel]))

        # --- point terms: (kernel, padded vertex idx, weights, body index or -1)
        self._points = []
        for pt in scene.point_terms:
            npad = bucket(len(pt.vertices))
            vid = _pad_index(np.asarray(pt.vertices, dtype=np.int64), npad, pt.vertices[0])
            kvid = _pad_index(vid, kernel_size(npad), pt.vertices[0])
            w = np.zeros(npad)
            w[: len(pt.weights)] = pt.weights
            bidx = (-1 if pt.body is None and pt.target is None
                    else self.all_body_names.index(pt.name if pt.body is None else pt.body))
            d = dof[vid]                                   # (k, 2)
            g_sel = np.flatnonzero(d >= 0)
            plan = (g_sel, d.ravel()[g_sel], *hessian_plan(d))
            self._points.append((_point_kernels(pt.func), kvid, w, bidx, plan))
        self._point_names = tuple(pt.name for pt in scene.point_terms)

        # --- generic edge terms (lisfem.model.terms.EdgeIntegral): kernel, padded modulus per edge,
        # global-constraint index or -1 (energy)
        # (a term with ``ratio_pieces``, lisfem.model.centroid, is a row phi(I_1, ..., I_K) of
        # edge integrals: self._ratios, its Hessian with phi's dense part)
        self._integrals = []
        self._ratios = []
        element = scene.element if self.nd else "linear"
        for term in scene.terms:
            gidx = -1 if term.role == "energy" else self.all_body_names.index(term.name)
            if hasattr(term, "ratio_pieces"):
                pieces, phi = term.ratio_pieces(scene)
                self._ratios.append((gidx, [
                    (_integral_kernels(type(p), p.integrand, int(p.order), element),
                     _pad_rows(np.r_[w, np.zeros(self.ne_pad - ne)], self.nk))
                    for p, w in pieces], _ratio_kernel(phi)))
                continue
            coef = _pad_rows(np.r_[term.edge_weights(scene), np.zeros(self.ne_pad - ne)],
                             self.nk)
            kern = _integral_kernels(type(term), term.integrand, int(term.order), element)
            self._integrals.append((kern, coef, gidx, term.name))

        # --- level-set constraints on free vertices: one row per (vertex, constraint)
        rows, walls = {}, {}
        one_sided = [lv.one_sided for lv in scene.constraints]
        for v, cs in enumerate(scene.vertex_constraints):
            for c in cs:
                if one_sided[c]:
                    walls.setdefault(c, []).append(v)
                elif self.free[v]:
                    rows.setdefault(c, []).append(v)
        self._cons = []
        self.cons_vertices = []  # (vertex, constraint) per row, in row order
        for c, verts in sorted(rows.items()):
            npad = bucket(len(verts))
            vid = _pad_index(np.asarray(verts), kernel_size(npad), verts[0])
            d = dof[np.asarray(verts)]         # (k, 2), all free by construction
            k = len(verts)
            r0 = len(self.cons_vertices)
            plan = (np.repeat(np.arange(r0, r0 + k), 2), d.ravel(),
                    np.broadcast_to(d[:, :, None], (k, 2, 2)).ravel(),
                    np.broadcast_to(d[:, None, :], (k, 2, 2)).ravel())
            self._cons.append((_point_kernels(scene.constraints[c].formula), vid, k, plan))
            self.cons_vertices.extend((v, c) for v in verts)
        self.m = len(self.cons_vertices)

        # --- walls (one-sided level sets): every (vertex, wall) pair, fixed vertices included;
        # the solver decides which pairs are active (held on the wall by a KKT row)
        self._walls = []
        wv, wc = [], []
        for c, verts in sorted(walls.items()):
            npad = bucket(len(verts))
            vid = _pad_index(np.asarray(verts), kernel_size(npad), verts[0])
            self._walls.append((_point_kernels(scene.constraints[c].formula), vid, len(verts)))
            wv.extend(verts)
            wc.extend([c] * len(verts))
        self.wall_vertex = np.array(wv, dtype=np.int64)        # (W,) vertex of each pair
        self.wall_constraint = np.array(wc, dtype=np.int64)    # (W,) its constraint index
        self.wall_side = np.array([scene.constraints[c].side for c in wc], dtype=float)
        self.wall_dofs = dof[self.wall_vertex] if wv else np.zeros((0, 2), np.int64)
        self.n = self.n_plain + nbf           # the unknowns (coordinate dofs: n_coord)

    # -- coordinates ---------------------------------------------------------------------------
    def pack(self, coords: np.ndarray) -> np.ndarray:
        """The unknowns of a state (:attr:`Scene.state`): the free vertex coordinates
        ``[x0, y0, x1, y1, ...]``, then (curved elements) the free edge dofs, then the
        parameters of the free boundary vertices."""
        C = self.state(coords)
        nv = self.nv
        parts = [C[:nv][self.free].ravel()]
        if self.nd:
            parts.append(C[nv:nv + self.scene.n_edges, : self.nd][self.dof_free].ravel())
        if len(self.curve_vertex):
            parts.append(C[self.curve_p_row, 0])
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def unpack(self, X: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """The state with unknowns ``X`` (fixed entries from ``base``, default the scene's);
        boundary vertices are placed at their curve points."""
        out = np.array(self.scene.state if base is None else self.state(base), dtype=np.float64)
        X = np.asarray(X)
        nv, nf = self.nv, 2 * int(self.free.sum())
        out[:nv][self.free] = X[:nf].reshape(-1, 2)
        if self.nd:
            ne = self.scene.n_edges
            block = out[nv:nv + ne, : self.nd]
            block[self.dof_free] = X[nf: self.n_plain].reshape(-1, self.nd)
            out[nv:nv + ne, : self.nd] = block
        if len(self.on_curve):
            out[self.curve_p_row, 0] = X[self.n_plain:]
            out[self.on_curve] = self._curve_points(out)[0]
        return out

    def _curve_points(self, S):
        """``(X, dX, d2X)`` of every boundary vertex (:attr:`on_curve` order) at state ``S``."""
        sc = self.scene
        p = S[self.p_row0: self.p_row0 + len(self.on_curve), 0]
        vb = sc.vertex_boundary[self.on_curve]
        out = [np.zeros((len(p), 2)) for _ in range(3)]
        for k, curve in enumerate(sc.boundaries):
            sel = np.flatnonzero(vb == k)
            if len(sel):
                for o, a in zip(out, curve.derivatives(p[sel])):
                    o[sel] = a
        return out

    def state(self, coords) -> np.ndarray:
        """``coords`` as a full state: vertex coordinates alone (N, 2) get the scene's edge
        dofs (curved elements) and boundary parameters appended; a state is returned as it
        is."""
        C = np.asarray(coords, dtype=np.float64)
        if self.n_rows > self.nv and len(C) == self.nv:
            C = np.concatenate([C, self.scene.state[self.nv:]])
        return C

    def _padded_coords(self, coords):
        return np.concatenate([self.state(coords), [[0.0, 0.0], [1.0, 0.0]]], axis=0)

    def _edge_q(self, P):
        """The edge kernels' input rows from padded state ``P``."""
        q = [P[self._k0], P[self._k1]]
        if self.nd:
            q.append(P[self._kd, : self.nd])
        return np.concatenate(q, axis=1)

    # -- evaluation ----------------------------------------------------------------------------
    def _all_rows(self, body_values):
        """The bodies' values extended by zeros for the other global constraints."""
        out = np.zeros(len(self.all_body_names))
        out[: len(body_values)] = body_values
        return out

    def _nu_full(self, nu_b):
        """Multipliers of all bodies: the given ones, and the prescribed pressures."""
        nu = self.fixed_pressure.copy()
        nu[self.constrained] = nu_b
        return nu

    def values(self, coords: np.ndarray, all_bodies: bool = False):
        """``(energy, volumes, constraint values)`` at vertex coordinates ``coords`` (N, 2).

        ``volumes``: of the volume-constrained bodies (``all_bodies=True``: of every body).
        Uses the same compiled kernels as :meth:`linearize` (one compilation per shape instead
        of two; compilation, not arithmetic, dominates at these sizes).
        """
        P = self._padded_coords(coords)
        q = self._edge_q(P)
        zero = np.zeros(self.nk)
        e, _, c, _, _ = _call(self._edge_full, self.ne_pad, q, self._k_tension, self._k_w_grav,
                              zero)
        energy = float(e.sum())
        vols = self._all_rows(self.incidence.T @ c)
        for kern, coef, gidx, _ in self._integrals:
            f = float(np.asarray(kern(q, coef)[0])[: self.ne_pad].sum())
            if gidx < 0:
                energy += f
            else:
                vols[gidx] += f
        for gidx, integ, phi in self._ratios:
            vals = np.array([float(np.asarray(kern(q, coef)[0])[: self.ne_pad].sum())
                             for kern, coef in integ])
            vols[gidx] += float(phi(vals)[0])
        for full, vid, w, bidx, _ in self._points:
            f = np.asarray(full(P[vid])[0])[: len(w)] @ w
            if bidx < 0:
                energy += float(f)
            else:
                vols[bidx] += f
        out = [np.asarray(full(P[vid])[0])[:k] for full, vid, k, _ in self._cons]
        cons = np.concatenate(out) if out else np.zeros(0)
        energy -= float(self.fixed_pressure @ vols) if len(vols) else 0.0
        return energy, (vols if all_bodies else vols[self.constrained]), cons

    def constraint_gradients(self, coords: np.ndarray) -> np.ndarray:
        """Gradients ``(m, 2)`` of the level-set rows (in the order of ``cons_vertices``) with
        respect to their vertex's coordinates."""
        P = self._padded_coords(coords)
        out = [np.asarray(full(P[vid])[1])[:k] for full, vid, k, _ in self._cons]
        return np.concatenate(out) if out else np.zeros((0, 2))

    @property
    def n_walls(self) -> int:
        return len(self.wall_vertex)

    def wall_values(self, coords: np.ndarray, derivatives: bool = True):
        """Signed wall values ``s g`` (>= 0 on the allowed side) of every (vertex, wall) pair,
        with their gradients ``(W, 2)`` and Hessians ``(W, 2, 2)`` in the vertex's coordinates
        (``derivatives=False``: the values only)."""
        P = self._padded_coords(coords)
        f, g, h = [], [], []
        for full, vid, k in self._walls:
            out = [np.asarray(a)[:k] for a in full(P[vid])]
            f.append(out[0])
            g.append(out[1])
            h.append(out[2])
        if not f:
            return (np.zeros(0),) if not derivatives else (np.zeros(0), np.zeros((0, 2)),
                                                           np.zeros((0, 2, 2)))
        s = self.wall_side
        vals = s * np.concatenate(f)
        if not derivatives:
            return (vals,)
        return vals, s[:, None] * np.concatenate(g), s[:, None, None] * np.concatenate(h)

    def edge_lengths(self, coords: np.ndarray):
        """Edge lengths ``(E,)``, their gradients ``(E, 4)`` and Hessians ``(E, 4, 4)`` with
        respect to ``(x0, y0, x1, y1)``, and the dof indices ``(E, 4)`` (-1 for fixed)."""
        P = self._padded_coords(coords)
        q = np.concatenate([P[self._k0], P[self._k1]], axis=1)
        L, g, h = _call(_length_kernel(), self.scene.n_edges, q)
        return L, g, h, self._edge_dofs[: self.scene.n_edges]

    def linearize(self, coords: np.ndarray, nu_b: np.ndarray, nu_c: np.ndarray) -> Linearization:
        """Energy, volumes, constraints, their gradients, and the Lagrangian Hessian (in the
        unknowns: boundary vertices by their parameters, :meth:`_to_parameters`)."""
        lin = self._linearize_coordinates(coords, nu_b, nu_c)
        if len(self.curve_vertex):
            lin = self._to_parameters(lin, coords, nu_b, nu_c)
        return lin

    def _to_parameters(self, lin, coords, nu_b, nu_c) -> Linearization:
        """``lin`` (coordinate dofs, :attr:`n_coord`) in the unknowns: the chain rule through
        ``x = curve(p)`` for the free boundary vertices. ``T = dx/dX`` (identity on the other
        dofs); gradient ``T^T g``, Jacobians ``J T``, Hessian ``T^T H T + diag(dL/dx . x'')``
        with ``L`` the Lagrangian (so its multipliers' curvature of the curve is included)."""
        n0, n = self.n_plain, self.n
        T, D2 = self._chain(coords)
        k = len(self.curve_vertex)
        dL = lin.grad - (nu_b @ lin.volume_jac if len(nu_b) else 0.0)
        if lin.cons_jac.shape[0]:
            dL = dL - lin.cons_jac.T @ np.asarray(nu_c)
        dLc = np.asarray(dL)[n0:].reshape(k, 2)
        curv = sp.coo_matrix((np.sum(dLc * D2, axis=1), (n0 + np.arange(k), n0 + np.arange(k))),
                             shape=(n, n))
        hess = (T.T @ lin.hess.tocsr() @ T).tocoo()
        hess = sp.coo_matrix((np.r_[hess.data, curv.data], (np.r_[hess.row, curv.row],
                                                            np.r_[hess.col, curv.col])),
                             shape=(n, n))
        return Linearization(lin.energy, T.T @ lin.grad, lin.volumes,
                             np.asarray(lin.volume_jac @ T), lin.cons,
                             (lin.cons_jac.tocsr() @ T).tocoo(), hess,
                             all_volumes=lin.all_volumes)

    def coordinate_jacobian(self, coords) -> sp.csr_matrix:
        """``T = dx/dX`` ``(n_coord, n)``: the coordinate dofs' derivatives with respect to the
        unknowns at ``coords`` (the identity without boundary-curve vertices); a derivative
        ``g`` in coordinates is ``T^T g`` in the unknowns."""
        return self._chain(coords)[0]

    def curve_chain_rule(self, coords):
        """``(T, x'')``: :meth:`coordinate_jacobian` ``T`` ``(n_coord, n)`` at ``coords`` and
        the second derivatives ``d2x/dp2`` ``(k, 2)`` of the ``k`` free boundary-curve vertices
        (:attr:`curve_vertex` order): what a constraint added in the coordinates needs to be
        taken to the unknowns (its Hessian gains ``dL/dx . x''`` on their diagonal)."""
        return self._chain(coords)

    @property
    def end_point_dofs(self) -> np.ndarray:
        """``(E, 4)``: the dofs of each edge's end points ``(x0, y0, x1, y1)`` (-1: fixed),
        scene edge order."""
        return self._edge_dofs[: self.scene.n_edges]

    def all_multipliers(self, nu_b) -> np.ndarray:
        """``(all global constraints,)`` (:attr:`all_body_names` order): the multipliers
        ``nu_b`` of the constrained ones (:attr:`body_names` order) and the prescribed
        pressures of the others."""
        return self._nu_full(nu_b)

    # -- the terms with other coefficients (linear in them: the derivative in a coefficient) --
    def edge_energy_gradient(self, coords, tension, w_grav, with_value: bool = False):
        """``(n_coord,)``: the gradient in the coordinate dofs of the built-in edge energy with
        per-edge tensions ``tension`` and gravity weights ``w_grav`` (``(ne_pad,)`` each,
        energy per length and per (weight x content)) in place of the scene's, at ``coords``
        (the gravity kernel is used when ``w_grav`` is nonzero even if the scene has none);
        with ``with_value``, ``(energy, gradient)``."""
        P = self._padded_coords(coords)
        q = self._edge_q(P)
        kern = self._edge_full if (self.with_gravity or not np.any(w_grav)) else \
            _edge_kernels(self.scene.model, True, self.scene.element if self.nd else "linear")
        zero = np.zeros(self.nk)
        e, ge, _, _, _ = _call(kern, self.ne_pad, q, _pad_rows(tension, self.nk),
                               _pad_rows(w_grav, self.nk), zero)
        g = np.bincount(self._g_idx, weights=ge.ravel()[self._g_sel], minlength=self.n_coord)
        return (float(e.sum()), g) if with_value else g

    def point_terms_with_weights(self, coords, weights) -> list:
        """For each point term named in ``weights`` (name -> weights, one per vertex of the
        term) with those in place of its own, scene order: ``(index, value, gradient)``, its
        global constraint's index in :attr:`all_body_names` (-1: an energy term), its value
        ``sum_v w_v f(x_v)`` and its gradient ``(n_coord,)`` at ``coords``."""
        P = self._padded_coords(coords)
        out = []
        for (full, vid, w, bidx, (g_sel, g_idx, _, _, _)), name in zip(self._points,
                                                                      self._point_names):
            if name not in weights:
                continue
            dw = np.zeros(len(w))
            dw[: len(self.scene.point_terms[self._point_names.index(name)].vertices)] = \
                weights[name]
            f, g, _ = _call(full, len(w), P[vid])
            gw = np.bincount(g_idx, weights=(g * dw[:, None]).ravel()[g_sel],
                             minlength=self.n_coord)
            out.append((bidx, f @ dw, gw))
        return out

    def edge_integrals_with_moduli(self, coords, moduli) -> list:
        """For each edge-integral term named in ``moduli`` (name -> modulus, on the edges the
        term covers) with it in place of its own, scene order: ``(index, value, gradient)`` as
        in :meth:`point_terms_with_weights`."""
        q = self._edge_q(self._padded_coords(coords))
        out = []
        for kern, coef, gidx, name in self._integrals:
            if name not in moduli:
                continue
            f, g, _ = _call(kern, self.ne_pad, q, (coef != 0) * moduli[name])
            gi = np.bincount(self._g_idx, weights=g.ravel()[self._g_sel], minlength=self.n_coord)
            out.append((gidx, float(f.sum()), gi))
        return out

    def _chain(self, coords):
        """``(T, d2x/dp2 (k, 2))`` at ``coords`` (:meth:`coordinate_jacobian`)."""
        n0, nc, n = self.n_plain, self.n_coord, self.n
        j = np.searchsorted(self.on_curve, self.curve_vertex)
        _, D1, D2 = (a[j] for a in self._curve_points(self.state(coords)))
        k = len(self.curve_vertex)
        rows = np.r_[np.arange(n0), n0 + 2 * np.arange(k), n0 + 2 * np.arange(k) + 1]
        cols = np.r_[np.arange(n0), n0 + np.arange(k), n0 + np.arange(k)]
        vals = np.r_[np.ones(n0), D1[:, 0], D1[:, 1]]
        return sp.csr_matrix((vals, (rows, cols)), shape=(nc, n)), D2

    def _linearize_coordinates(self, coords, nu_b, nu_c) -> Linearization:
        """:meth:`linearize` in the coordinate dofs (:attr:`n_coord`)."""
        n = self.n_coord
        P = self._padded_coords(coords)
        q = self._edge_q(P)
        nu_all = self._nu_full(nu_b)
        nbodies = self.incidence.shape[1]
        w_content = (self.incidence @ nu_all[:nbodies] if nbodies else np.zeros(self.ne_pad))
        e, ge, c, gc, he = _call(self._edge_full, self.ne_pad, q, self._k_tension,
                                 self._k_w_grav, _pad_rows(w_content, self.nk))
        grad = np.bincount(self._g_idx, weights=ge.ravel()[self._g_sel], minlength=n)
        nb = len(self.all_body_names)
        vols = self._all_rows(self.incidence.T @ c)
        vjac = np.zeros((nb, n))
        gcf = gc.ravel()
        for j, (sel, idx, sgn) in enumerate(self._vjac_plan):
            if len(sel):
                vjac[j] = np.bincount(idx, weights=gcf[sel] * sgn, minlength=n)
        rows, cols, data = [self._h_rows], [self._h_cols], [he.ravel()[self._h_sel]]
        energy = float(e.sum())
        for kern, coef, gidx, _ in self._integrals:
            f, g, h = _call(kern, self.ne_pad, q, coef)
            gi = np.bincount(self._g_idx, weights=g.ravel()[self._g_sel], minlength=n)
            if gidx < 0:
                energy += float(f.sum())
                grad += gi
                scale = 1.0
            else:
                vols[gidx] += float(f.sum())
                vjac[gidx] += gi
                scale = -nu_all[gidx]
            rows.append(self._h_rows)
            cols.append(self._h_cols)
            data.append(scale * h.ravel()[self._h_sel])

        for gidx, integ, phi in self._ratios:
            vals, grads = [], []
            for kern, coef in integ:
                f, g, h = _call(kern, self.ne_pad, q, coef)
                vals.append(float(f.sum()))
                grads.append(np.bincount(self._g_idx, weights=g.ravel()[self._g_sel],
                                         minlength=n))
                rows.append(self._h_rows)
                cols.append(self._h_cols)
                data.append(h.ravel()[self._h_sel])     # scaled below by -nu dphi_k
            p, dp, d2p = (np.asarray(a, dtype=float) for a in phi(np.array(vals)))
            for k in range(len(integ)):
                data[len(data) - len(integ) + k] = -nu_all[gidx] * dp[k] * \
                    data[len(data) - len(integ) + k]
            G = np.array(grads)                         # (K, n)
            vols[gidx] += float(p)
            vjac[gidx] += dp @ G
            u = np.flatnonzero(np.any(G != 0, axis=0))  # phi's dense part on these dofs
            B = G[:, u]
            rows.append(np.repeat(u, len(u)))
            cols.append(np.tile(u, len(u)))
            data.append((-nu_all[gidx] * (B.T @ d2p @ B)).ravel())

        for full, vid, w, bidx, (g_sel, g_idx, h_sel, h_rows, h_cols) in self._points:
            f, g, h = _call(full, len(w), P[vid])
            gw = (g * w[:, None]).ravel()[g_sel]
            if bidx < 0:
                energy += float(f @ w)
                grad += np.bincount(g_idx, weights=gw, minlength=n)
                coef = w
            else:
                vols[bidx] += f @ w
                vjac[bidx] += np.bincount(g_idx, weights=gw, minlength=n)
                coef = -nu_all[bidx] * w
            rows.append(h_rows)
            cols.append(h_cols)
            data.append((h * coef[:, None, None]).ravel()[h_sel])

        cons, crow, ccol, cval = [], [], [], []
        r0 = 0
        for full, vid, k, (c_rows, c_cols, h_rows, h_cols) in self._cons:
            f, g, h = (np.asarray(a)[:k] for a in full(P[vid]))
            cons.append(f)
            crow.append(c_rows)
            ccol.append(c_cols)
            cval.append(g.ravel())
            mu = nu_c[r0: r0 + k]
            rows.append(h_rows)
            cols.append(h_cols)
            data.append((-mu[:, None, None] * h).ravel())
            r0 += k
        cons = np.concatenate(cons) if cons else np.zeros(0)
        cjac = sp.coo_matrix(
            (np.concatenate(cval) if cval else np.zeros(0),
             (np.concatenate(crow) if crow else np.zeros(0, int),
              np.concatenate(ccol) if ccol else np.zeros(0, int))), shape=(self.m, n))
        hess = sp.coo_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(n, n))
        if np.any(self.fixed_pressure):   # the -P V energy of prescribed-pressure bodies
            energy -= float(self.fixed_pressure @ vols)
            grad -= self.fixed_pressure @ vjac
        cb = self.constrained
        return Linearization(energy, grad, vols[cb], vjac[cb], cons, cjac, hess, all_volumes=vols)


def evaluate(scene: Scene):
    """Energy and body volumes of a scene at its current coordinates (no solve).

    Returns ``(energy, {body name: volume})``.
    """
    prob = Problem(scene)
    e, v, _ = prob.values(scene.state, all_bodies=True)
    return e, dict(zip(prob.all_body_names, map(float, v)))
