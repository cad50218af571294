"""Energy, body volumes and level-set rows of a triangulated surface, with exact sparse derivatives.

The surface model's counterpart of :mod:`lisfem.assembly.problem` (one module per model: the
unknowns, kernels and scatter plans of a :class:`~lisfem.model.surface.Surface` differ from a
chain's in every array). Per facet, ``q = (x0, y0, z0, x1, y1, z1, x2, y2, z2)`` in loop order;
the integrands are :mod:`lisfem.model.facets` with ``xp = jax.numpy`` (one source for NumPy and
JAX); their gradients ``(9,)`` and Hessians ``(9, 9)`` come from JAX autodiff under
``jax.jit(jax.vmap(...))`` through :class:`lisfem.runtime.kernels.Kernel` (compiled once per
shape, kept in the on-disk kernel cache), and are scattered into ``scipy.sparse`` with plans
built once per topology. Facet counts are padded to :func:`facet_batch`'s batches sized to
the mesh (each batch compiled once and cached; the contact-line kernels, level-set rows and
constraint edge integrals, to :func:`line_batch`'s); padded facets sit on three dummy
vertices forming a unit right triangle and have zero weights, so their values and
derivatives are exactly zero and finite.

Energy (energy units; lengths in the surface's units)::

    E = sum_f tension_f A_f  +  G sum_b density_b sum_{f in b} s_bf M_f  -  sum_b P_b V_b
        + sum_c sum_{e on c} integral_e w_c . dl  +  sum_{c convex} sum_{e on c, not fixed} gap_e

``A_f`` the facet area, ``M_f`` its contribution to ``integral z dV`` (gravity, ``z`` up),
``V_b = sum_{f in b} s_bf C_f`` the body volume (``C_f`` by Surface Evolver's default field
``(0, 0, z)`` or, with ``symmetric_content``, ``(x, y, z)/3``), ``P_b`` a prescribed pressure,
``w_c`` a constraint's ENERGY field along the edges carrying it (FIXED edges too, as Surface
Evolver 2.70 and :mod:`lisfem.model.surface_integrals` count them), each in its own direction,
``gap_e`` the gap energy of an edge on a ``CONVEX`` constraint (:func:`gap_kernel`), plus the
ENERGY named quantities of ``Surface.terms`` (a FIXED one is a constraint row after the
centroid rows: :meth:`SurfaceProblem._setup_quantities`, :func:`quantity_kernel`). The
volume ``V_b = sum_{f in b} s_bf C_f + sum_c sum_e W_eb integral_e c_c . dl + VOLCONST_b`` adds
a constraint's CONTENT field ``c_c`` along its edges with Surface Evolver's sign rule, ``W_eb =
sum over the body's facets f holding e of s_bf times e's sign in f's loop``. Edge integrals
use Gauss-Legendre with the points of the surface's INTEGRAL_ORDER_1D
(:func:`lisfem.model.surface_integrals.edge_points`: 2 by default, Surface Evolver's rule, so a
non-polynomial integrand gives Surface Evolver's number). Bodies with a target volume are constraint rows;
their multipliers are the pressures ``P_b = dE*/dV_b``. Each (free vertex, equality
constraint) is a row ``g_c(x_v) = 0`` with multiplier ``mu``; the Lagrangian is
``L = E - sum_b nu_b (V_b - V_b^0) - sum_k mu_k g_k`` (Surface Evolver's sign).

Unknowns: the coordinates of the free (not ``fixed``) vertices, ``[x0, y0, z0, x1, ...]`` in
vertex order. The rigid motions that no fixed vertex and no level set stops are exact null
directions (six for a bubble); :meth:`SurfaceProblem.gauge_pins` names as many unknowns whose
pinning removes them (rows of rigid motions in the sparse block would be dense and fill its LU:
measured 14 s per factorisation at 6,144 facets against under 1 s pinned).

Walls (one-sided constraints, ``side = +-1``, Surface Evolver's NONNEGATIVE/NONPOSITIVE): each
(free vertex, wall) pair has the signed value ``c = side f(x_v)``, allowed where ``c >= 0``
(:meth:`SurfaceProblem.wall_values`); the pairs in ``active_walls`` are equality rows like any
level set (their multiplier times ``side`` is the contact force, ``>= 0`` where the wall
pushes), the others are no rows. The active set is chosen by :mod:`lisfem.solver.surface_walls`.
A wall's ENERGY and CONTENT edge integrals count on the edges that carry it, on the wall or
not, as an equality constraint's do (Surface Evolver 2.70's rule, measured: a NONNEGATIVE
constraint's CONTENT on its edges changes ``body[1].volume`` whether their ends hit it or not).
The level-set and edge kernels are compiled per process (a Python formula has no
stable key for the disk cache); the facet kernels are cached on disk.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.sparse as sp

from lisfem.assembly.gram import gram_solve
from lisfem.assembly.problem import Linearization, hessian_plan, kernel_size
from lisfem.model import facets
from lisfem.model.surface import Surface
from lisfem.model.surface_integrals import edge_points
from lisfem.runtime import roundoff
from lisfem.runtime.kernels import Kernel, function_identity, jax, jnp, run_program

#: the dummy vertices of padded facets: a unit right triangle (area 1/2, finite derivatives)
_DUMMY = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


#: the smallest facet batch (:func:`facet_batch`)
FACET_BATCH_MIN = 32


def facet_batch(nf: int) -> int:
    """The batch the facet kernels are evaluated on for ``nf`` facets: the smallest of the
    sizes ``2^k`` and ``3 2^(k-1)`` (32, 48, 64, 96, 128, 192, ...) that holds them, at least
    :data:`FACET_BATCH_MIN`. A kernel's cost is its padded batch's (the fused Hessian kernel
    took 2.5 ms a call on 1,024 facets, 0.3 ms on 32), so a coarse level does not pay for a
    fine one's batch, and the padding is at most a third of the batch; a refinement's levels
    (``4^k`` times a start of 24 facets: 96, 384, 1,536, 6,144) fit their batch exactly.
    Each batch is its own compiled shape, kept in the kernel cache
    (:class:`lisfem.runtime.kernels.Kernel`, per shape), so a mesh that grows past a batch is
    evaluated by the next batch's kernel, never by a smaller one's."""
    n = max(int(nf), FACET_BATCH_MIN)
    p = 1 << (n - 1).bit_length()               # the power of two at or above n
    return 3 * p // 4 if 3 * p // 4 >= n else p


#: the batch of the kernels along a contact line (the level-set rows' vertices, the constraint
#: edge integrals' edges) for up to this many: a line has few (64 edges at 1,536 facets), and a
#: kernel's cost is its padded batch's (the facets' 1024 cost them 0.5 ms a call; 128, 0.03 ms)
LINE_BATCH = 128


def line_batch(k: int) -> int:
    """The batch a contact-line kernel is evaluated on for ``k`` vertices or edges:
    :data:`LINE_BATCH` up to that many, else :func:`~lisfem.assembly.problem.kernel_size`
    (so a problem compiles at most one more shape than with ``kernel_size`` alone)."""
    return LINE_BATCH if k <= LINE_BATCH else kernel_size(k)


def _parts(q):
    return q[0:3], q[3:6], q[6:9]


def _content_function(symmetric: bool):
    return facets.symmetric_content if symmetric else facets.content


def _facet_functions(symmetric: bool, with_gravity: bool):
    """A facet's ``energy(q, tension, w_grav) = tension A + w_grav M`` and ``content(q)`` in
    ``jax.numpy``, ``q`` its three corners (9,): what the facet kernels differentiate."""
    content = _content_function(symmetric)

    def energy(q, tension, w_grav):
        e = tension * facets.area(*_parts(q), xp=jnp)
        if with_gravity:
            e = e + w_grav * facets.moment(*_parts(q), xp=jnp)
        return e

    def cont(q):
        return content(*_parts(q), xp=jnp)

    return energy, cont


@lru_cache(maxsize=None)
def facet_kernel(symmetric: bool, with_gravity: bool) -> Kernel:
    """The fused per-facet kernel: ``(energy, dE/dq, content, dC/dq, d2L/dq2)`` of one facet at
    ``(q, tension, w_grav, w_content)``, with ``energy = tension A + w_grav M`` and the
    Lagrangian ``L = energy - w_content C`` (``w_content = sum_b s_bf nu_b``, prescribed
    pressures included)."""
    energy, cont = _facet_functions(symmetric, with_gravity)

    def lagrangian(q, tension, w_grav, w_content):
        return energy(q, tension, w_grav) - w_content * cont(q)

    def full(q, tension, w_grav, w_content):
        return (energy(q, tension, w_grav), jax.grad(energy)(q, tension, w_grav),
                cont(q), jax.grad(cont)(q),
                jax.hessian(lagrangian)(q, tension, w_grav, w_content))

    return Kernel(jax.vmap(full), key=("surface facet", bool(symmetric), bool(with_gravity)))


@lru_cache(maxsize=None)
def facet_first_kernel(symmetric: bool, with_gravity: bool) -> Kernel:
    """Values and the content gradient only, ``(energy, content, dC/dq)`` per facet: what a
    line search and the volume projection need, without the ``(9, 9)`` Hessians."""
    energy, cont = _facet_functions(symmetric, with_gravity)

    def first(q, tension, w_grav):
        return energy(q, tension, w_grav), cont(q), jax.grad(cont)(q)

    return Kernel(jax.vmap(first), key=("surface facet first", bool(symmetric),
                                        bool(with_gravity)))


def _formula_disk_key(label: str, fn, *extra):
    """A disk-cache key for a kernel of the Python function ``fn`` (a level-set formula, an
    edge integrand): ``(label, identity, *extra)`` where ``fn``'s
    :func:`~lisfem.runtime.kernels.function_identity` is lisfem's own (its code and closure
    values, stable across processes: the builders' closures), else None (compiled per process,
    never stored: a caller's function, one closing over an array, a datafile's formula, which
    is an object, not a plain function). Two functions that differ in any constant or line of
    code get different keys; the shapes are the key's other part."""
    identity, in_package = function_identity(fn)
    return (label, identity, *extra) if in_package else None


@lru_cache(maxsize=None)
def level_set_kernel(formula) -> Kernel:
    """A level-set formula's value, gradient (3,) and Hessian (3, 3) at one vertex
    ``p = (x, y, z)``; kept on disk when the formula has a stable identity
    (:func:`_formula_disk_key`), else compiled per process."""
    def f(p):
        return formula(p[0], p[1], p[2], jnp)

    def full(p):
        return f(p), jax.grad(f)(p), jax.hessian(f)(p)

    return Kernel(jax.vmap(full), key=_formula_disk_key("surface level set", formula))


#: Gauss-Legendre points of the constraint edge integrals when a caller gives none (the
#: assembly uses the surface's :func:`~lisfem.model.surface_integrals.edge_points`)
EDGE_POINTS = 4


@lru_cache(maxsize=None)
def edge_energy_kernel(field, points: int = EDGE_POINTS, derivatives: bool = True) -> Kernel:
    """``integral w . dl`` along one straight edge ``q = (tail, head)`` (6,) of a constraint's
    ENERGY (or CONTENT) field ``w``, with its gradient (6,) and Hessian (6, 6); without
    ``derivatives`` the value alone, what a projection's and a line search's evaluations need
    (on mound.fe's 128-edge batch 0.035 ms a call against the full kernel's 0.092 ms:
    docs/benchmarks.md, "Session 16, second round")."""
    def f(q):
        return facets.edge_vector_integral(field, q[0:3], q[3:6], points=points, xp=jnp)

    def full(q):
        return f(q), jax.grad(f)(q), jax.hessian(f)(q)

    return Kernel(jax.vmap(full if derivatives else f),
                  key=_formula_disk_key("surface edge integral", field, int(points),
                                        bool(derivatives)))


@lru_cache(maxsize=None)
def _distance_functions():
    """``phi``, its gradient and Hessian (compiled) for
    :func:`lisfem.model.surface_centroid.distance_row`."""
    from lisfem.model.surface_centroid import distance_row

    def phi(i):
        return distance_row(i, xp=jnp)

    return jax.jit(lambda i: (phi(i), jax.grad(phi)(i), jax.hessian(phi)(i)))


def _distance_derivatives(integrals):
    """``(phi, dphi (8,), d2phi (8, 8))`` of a centroid distance at its eight integrals; a
    distance 0 (where ``phi`` is not differentiable) is refused."""
    d, g, h = (np.asarray(a, dtype=float) for a in _distance_functions()(
        jnp.asarray(integrals, dtype=jnp.float64)))
    if not float(d) > 0:
        raise ValueError("surface centroid distance: the two centroids coincide (distance "
                         f"{float(d)!r}); the row is not differentiable there")
    return float(d), g, h


@lru_cache(maxsize=None)
def moment_kernel(axis: int) -> Kernel:
    """Per facet ``(M, dM/dq, d2M/dq2, V, dV/dq, d2V/dq2)``: the first moment along ``axis``
    (:func:`lisfem.model.surface_centroid.moment`) and the default-field content, with sign +1
    (the centroid rows and the linear potentials of ``Surface.terms``)."""
    from lisfem.model.surface_centroid import moment

    def m(q):
        return moment(*_parts(q), axis, xp=jnp)

    def v(q):
        return facets.content(*_parts(q), xp=jnp)

    def full(q):
        return m(q), jax.grad(m)(q), jax.hessian(m)(q), v(q), jax.grad(v)(q), jax.hessian(v)(q)

    return Kernel(jax.vmap(full), key=("surface moment", int(axis)))


def gap_kernel(formula, constant: float) -> Kernel:
    """Surface Evolver's gap energy of one edge ``q = (tail, head)`` (6,) on a ``CONVEX``
    constraint ``formula = 0``, with its gradient (6,) and Hessian (6, 6): ``k |S| (|S . n_t| +
    |S . n_h|) / 12``, ``S`` the edge vector, ``n = grad f / |grad f|`` the constraint's unit
    normal at each end, ``k`` the gap constant (energy per area) (the formula
    :func:`lisfem.model.surface_integrals.gap_energies` evaluates in NumPy, measured on Surface
    Evolver 2.70). Smooth wherever no end's ``S . n`` vanishes (an edge tangent to the
    constraint at an end), which a chord of a strictly convex surface never is."""
    k = float(constant)

    def unit_normal(p):
        g = jax.grad(lambda u: formula(u[0], u[1], u[2], jnp))(p)
        return g / jnp.sqrt(jnp.sum(g * g))

    def f(q):
        t, h = q[0:3], q[3:6]
        S = h - t
        ends = jnp.abs(jnp.dot(S, unit_normal(t))) + jnp.abs(jnp.dot(S, unit_normal(h)))
        return k * jnp.sqrt(jnp.sum(S * S)) * ends / 12.0

    def full(q):
        return f(q), jax.grad(f)(q), jax.hessian(f)(q)

    return Kernel(jax.vmap(full), key=None)


@lru_cache(maxsize=None)
def quantity_kernel(method, derivatives: int = 2):
    """A named quantity's method (:class:`lisfem.model.surface_quantities.QuantityMethod`) on
    one facet ``q (9,)`` or edge ``q = (tail, head) (6,)``: its integral with sign +1, gradient
    and Hessian, by JAX autodiff of the method's own NumPy/JAX formula
    (:mod:`lisfem.model.facets`), for a batch ``(k, 9)`` or ``(k, 6)``. A datafile's integrand
    has no name of its own, so the program is kept on disk under the digest of its lowered
    text (:func:`lisfem.runtime.kernels.run_program`: a second run compiles nothing; the
    first compile of a facet method took 6-25 s on the loaded test machine). ``derivatives``
    0, 1 or 2: the outputs ``(value,)``, ``(value, gradient)`` or all three (a line search
    needs values only: measured on qmound.fe, the Hessians at every trial point were half the
    run)."""
    local = method.local(jnp)
    if method.element == "facet":
        def f(q):
            return local(q[0:3], q[3:6], q[6:9])
    else:
        def f(q):
            return local(q[0:3], q[3:6])

    def full(q):
        out = (f(q), jax.grad(f)(q), jax.hessian(f)(q))
        return out[: derivatives + 1]

    batch = jax.vmap(full)
    return lambda q: run_program(batch, q, label=f"surface quantity {derivatives}",
                                 identity=method)


def _unsupported(surface: Surface) -> list:
    """What makes the surface's energy meaningless: a contact energy whose border edges run
    both ways (:func:`lisfem.model.surface_integrals.contact_orientation_problems`)."""
    from lisfem.model.surface_integrals import contact_orientation_problems
    return contact_orientation_problems(surface)


def low_rank_columns(terms, n: int):
    """``(U, lam)`` (``U`` (n, r), ``lam`` (r,)) of low-rank Hessian blocks ``(idx, G, S)``:
    ``G`` (k, len(idx)) gradients on the unknowns ``idx``, ``S`` (k, k) symmetric, the block
    ``G^T S G``; each ``S`` is diagonalised (``S = Q diag(lam) Q^T``, its columns ``G^T Q``),
    exactly zero eigenvalues dropped; None when no block is left (the form
    :mod:`lisfem.solver.low_rank` borders)."""
    cols, lams = [], []
    for idx, G, S in terms:
        S = 0.5 * (np.asarray(S, float) + np.asarray(S, float).T)
        if not np.any(S):
            continue
        w, Q = np.linalg.eigh(S)
        keep = w != 0.0
        U = np.zeros((n, int(keep.sum())))
        U[idx] = np.asarray(G, float).T @ Q[:, keep]
        cols.append(U)
        lams.append(w[keep])
    if not cols:
        return None
    return np.hstack(cols), np.concatenate(lams)


def rigid_velocities(x) -> np.ndarray:
    """``(3k, 6)``: the velocities ``t + w x x`` of points ``x (k, 3)`` per ``(t, w)``."""
    A = np.zeros((3 * len(x), 6))
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1.0
        A[i::3, i] = 1.0
        A[:, 3 + i] = np.cross(e[None, :], x).ravel()
    return A


def _row_basis(rows) -> np.ndarray:
    """An orthonormal basis ``(r, d)`` of the span of ``rows`` ``(k, d)`` (SVD, rank cut 1e-9
    of the largest singular value)."""
    A = np.atleast_2d(np.asarray(rows, dtype=np.float64))
    if not A.size:
        return np.zeros((0, A.shape[1] if A.ndim == 2 else 6))
    _, sv, vt = np.linalg.svd(A, full_matrices=False)
    return vt[: int(np.sum(sv > 1e-9 * sv.max()))]


def screw_motion(x, t, w) -> np.ndarray:
    """Points ``x (k, 3)`` moved by the flow for unit time of the velocity field ``t + w x x``:
    the rotation by ``theta = |w|`` about the axis along ``k = w / theta`` through ``o = w x t /
    theta^2`` and the translation ``t_par = (k . t) k`` along it, written without ``o``
    (stable as ``theta -> 0``): ``x + (R - I) x + sin(theta)/theta t_perp + (1 - cos(theta))/
    theta k x t + t_par``."""
    x = np.asarray(x, dtype=np.float64)
    t, w = np.asarray(t, dtype=np.float64), np.asarray(w, dtype=np.float64)
    theta = float(np.sqrt(w @ w))
    if theta == 0.0:
        return x + t
    k = w / theta
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    rot_minus_i = np.sin(theta) * K + (1.0 - np.cos(theta)) * (K @ K)
    t_par = (k @ t) * k
    shift = (np.sinc(theta / np.pi) * (t - t_par)
             + (2.0 * np.sin(0.5 * theta) ** 2 / theta) * np.cross(k, t) + t_par)
    return x + x @ rot_minus_i.T + shift


def pivoted_columns(modes, groups, k: int, min_pivot) -> list:
    """Up to ``k`` columns of ``modes`` (rows: motions, columns: unknowns) on which the
    motions are independent, taken group by group (each an index array, in order of
    preference) by QR with column pivoting on what the columns chosen before leave
    (``scipy.linalg.qr``); a pivot counts only above ``min_pivot(diag)``, the floor a caller
    sets from the group's pivots. The gauge pins of a surface's free rigid motions."""
    from scipy.linalg import qr
    chosen: list = []
    for group in groups:
        need = k - len(chosen)
        if need <= 0:
            break
        M = modes[:, group]
        if chosen:
            B = np.linalg.qr(modes[:, chosen])[0]
            M = M - B @ (B.T @ M)
        _, r, piv = qr(M, pivoting=True, mode="economic")
        diag = np.abs(np.diag(r))
        floor = min_pivot(diag)
        chosen += [int(group[piv[i]]) for i in range(min(need, len(diag)))
                   if diag[i] > floor and int(group[piv[i]]) not in chosen]
    return chosen


class SurfaceProblem:
    """A surface's topology compiled once: unknowns, padded facet arrays, kernels, scatter plans.

    Create one per topology (mesh); evaluate it at any coordinates ``(N, 3)`` of that topology.

    Parameters
    ----------
    surface : Surface
        The problem and its mesh.
    active_walls : iterable of (vertex, constraint), optional
        The wall pairs held on their wall as equality rows (default none: every wall inactive).

    Raises
    ------
    ValueError
        A contact energy whose edges on the border run both ways (named in the message).
        An ``active_walls`` pair that is not a free vertex on a one-sided constraint.
        A body with neither a target volume nor a prescribed pressure and a density (nothing
        would hold its volume), or no facet at all.
    """

    def __init__(self, surface: Surface, active_walls=()):
        if getattr(surface, "model", None) != "surface":
            raise TypeError(f"SurfaceProblem needs a Surface, got {type(surface).__name__}")
        missing = _unsupported(surface)
        if missing:
            raise ValueError("; ".join(missing))
        if surface.n_facets == 0:
            raise ValueError("the surface has no facets")
        self.surface = surface
        nv, nf = surface.n_vertices, surface.n_facets
        self.nv, self.nf = nv, nf
        self.free = ~np.asarray(surface.fixed, dtype=bool)
        free_idx = np.flatnonzero(self.free)
        dof = -np.ones((nv + 3, 3), dtype=np.int64)          # three dummy vertices at the end
        dof[free_idx] = 3 * np.arange(len(free_idx))[:, None] + np.arange(3)[None, :]
        self.dof = dof
        self.n = 3 * len(free_idx)
        self.nk = facet_batch(nf)
        fv = np.empty((self.nk, 3), dtype=np.int64)
        fv[:nf] = surface.facet_vertices
        fv[nf:] = nv + np.arange(3)[None, :]
        self._fv = fv
        self.tension = np.zeros(self.nk)
        self.tension[:nf] = surface.facet_tension

        # bodies: a target volume is a constraint row, a prescribed pressure the energy -P V
        bodies = surface.bodies
        self.all_body_names = tuple(b.name for b in bodies)
        self.constrained = np.array([j for j, b in enumerate(bodies) if b.pressure is None
                                     and b.target is not None], dtype=np.int64)
        self.body_names = tuple(self.all_body_names[j] for j in self.constrained)
        self.targets = np.array([bodies[j].target for j in self.constrained], dtype=float)
        self.fixed_pressure = np.array([0.0 if b.pressure is None else float(b.pressure)
                                        for b in bodies])
        inc = np.zeros((self.nk, len(bodies)))
        for j, b in enumerate(bodies):
            np.add.at(inc[:, j], np.asarray(b.facets, dtype=np.int64),
                      np.asarray(b.signs, dtype=float))
        self.incidence = inc
        dens = np.array([float(b.density) for b in bodies])
        self.with_gravity = bool(surface.gravity) and bool(np.any(dens))
        self.w_grav = inc @ (surface.gravity * dens) if self.with_gravity else np.zeros(self.nk)
        sym = bool(surface.symmetric_content)
        self._full = facet_kernel(sym, self.with_gravity)
        self._first = facet_first_kernel(sym, self.with_gravity)

        # scatter plans (topology only): flat positions of the free entries of the per-facet
        # gradients (F, 9) and Hessians (F, 9, 9), and their global rows and columns
        fdofs = dof[fv[:nf]].reshape(nf, 9)
        self.facet_dofs = fdofs
        ok = fdofs >= 0
        g_sel = np.flatnonzero(ok)
        g_idx = fdofs.ravel()[g_sel]
        self._g_sel, self._g_idx = roundoff.sum_order(g_sel, g_idx)      # LISFEM_PERTURB
        self._h_sel, self._h_rows, self._h_cols = roundoff.sum_order(*hessian_plan(fdofs))
        self._vjac_plan = []
        for j in range(len(bodies)):
            w9 = np.repeat(inc[:nf, j], 9).reshape(nf, 9)
            sel = np.flatnonzero(ok & (w9 != 0))
            self._vjac_plan.append((sel, fdofs.ravel()[sel], w9.ravel()[sel]))

        # edges (mean length h for the step bound)
        self.edges = np.asarray(surface.edges)

        # level-set rows: one per (free vertex, equality constraint), grouped by constraint;
        # a wall (one-sided constraint) gives a row only for the pairs in ``active_walls``
        self._cons = []
        self.cons_vertices = []                 # (vertex, constraint) per row, in row order
        self.active_walls = frozenset((int(v), int(c)) for v, c in active_walls)
        by_constraint: dict = {}
        wall_pairs = []
        for v, cs in enumerate(surface.vertex_constraints):
            if self.free[v]:
                for c in cs:
                    if surface.constraints[c].side:
                        wall_pairs.append((v, c))
                        if (v, c) not in self.active_walls:
                            continue
                    by_constraint.setdefault(c, []).append(v)
        unknown = self.active_walls - set(wall_pairs)
        if unknown:
            v, c = min(unknown)
            raise ValueError(f"active wall (vertex {v}, constraint {c}) is not a free vertex on "
                             "a one-sided constraint")
        #: every (free vertex, wall) pair, active or not: vertex, constraint and side arrays
        self.wall_vertex = np.array([v for v, _ in wall_pairs], dtype=np.int64)
        self.wall_constraint = np.array([c for _, c in wall_pairs], dtype=np.int64)
        self.wall_side = np.array([surface.constraints[c].side for _, c in wall_pairs],
                                  dtype=float)
        for c, verts in sorted(by_constraint.items()):
            k = len(verts)
            vid = np.full(line_batch(k), verts[0], dtype=np.int64)
            vid[:k] = verts
            d = dof[np.asarray(verts)]                                   # (k, 3)
            r0 = len(self.cons_vertices)
            plan = (np.repeat(np.arange(r0, r0 + k), 3), d.ravel(),
                    np.broadcast_to(d[:, :, None], (k, 3, 3)).ravel(),
                    np.broadcast_to(d[:, None, :], (k, 3, 3)).ravel())
            self._cons.append((level_set_kernel(surface.constraints[c].formula), vid, k, plan))
            self.cons_vertices.extend((v, c) for v in verts)
        self.m = len(self.cons_vertices)

        # constraint edge terms: ENERGY integrals and CONVEX gap energies (energy), CONTENT
        # integrals (the bodies' volumes, weights W (k, B) by Surface Evolver's sign rule)
        self._edge_terms, self._content_terms = [], []
        efixed = np.asarray(surface.edge_fixed, dtype=bool)
        pts = edge_points(surface)
        gap_k = float(surface.metadata.get("gap_constant", 1.0))
        on = [np.array([c in cs for cs in surface.edge_constraints], dtype=bool)
              for c in range(len(surface.constraints))]
        for c, con in enumerate(surface.constraints):
            if con.energy is not None:
                group = self._edge_group(np.flatnonzero(on[c]))
                if group is not None:
                    self._edge_terms.append((edge_energy_kernel(con.energy, pts), *group,
                                             edge_energy_kernel(con.energy, pts, False)))
            if con.convex:
                group = self._edge_group(np.flatnonzero(on[c] & ~efixed))
                if group is not None:
                    # (no values-only gap kernel: gap kernels are compiled per problem)
                    self._edge_terms.append((gap_kernel(con.formula, gap_k), *group, None))
            if con.content is not None:
                edges = np.flatnonzero(on[c])
                group = self._edge_group(edges)
                if group is not None:
                    W = self._content_weights(edges)
                    self._content_terms.append((edge_energy_kernel(con.content, pts), *group, W,
                                                edge_energy_kernel(con.content, pts, False)))
        self.volconst = np.array([float(surface.metadata.get("body_volconst", {}).get(b.name, 0.0))
                                  for b in bodies])

        self._setup_terms(surface)

    def _edge_group(self, edges):
        """``(ends, k, plan)`` of a set of edges (None if empty): their (tail, head) vertices
        padded to a kernel size with a dummy edge, and the scatter plan of their (6,)
        gradients and (6, 6) Hessians over the unknowns."""
        k = len(edges)
        if not k:
            return None
        ends = np.empty((line_batch(k), 2), dtype=np.int64)
        ends[:] = (self.nv, self.nv + 1)                # padded: a dummy edge, weight 0
        ends[:k] = self.edges[edges]
        edofs = self.dof[ends[:k]].reshape(k, 6)
        g_sel = np.flatnonzero(edofs >= 0)
        return ends, k, (g_sel, edofs.ravel()[g_sel], *hessian_plan(edofs))

    def _content_weights(self, edges) -> np.ndarray:
        """``W (k, B)``: each edge's weight in each body's volume, the sum over the body's
        facets holding the edge of the facet's sign in the body times the edge's sign in the
        facet's loop (Surface Evolver's rule, as :func:`lisfem.model.surface_integrals.
        body_volumes`)."""
        pos = {int(e): i for i, e in enumerate(edges)}
        W = np.zeros((len(edges), len(self.surface.bodies)))
        fe, fs = self.surface.facet_edges, self.surface.facet_signs
        for j, b in enumerate(self.surface.bodies):
            for f, sb in zip(b.facets, b.signs):
                for e, se in zip(fe[f], fs[f]):
                    i = pos.get(int(e))
                    if i is not None:
                        W[i, j] += sb * se
        return W

    # -- Surface.terms: centroid rows and linear potentials (issue 34) ------------------------
    def _setup_terms(self, surface):
        """Centroid rows after the volume rows: their names join :attr:`body_names` (their
        multipliers are reported with the pressures) and their targets :attr:`targets`."""
        from lisfem.model.surface_centroid import SurfaceCentroid
        self._centroids, self._potentials = [], []
        self.n_body_rows = len(self.constrained)
        names = list(self.all_body_names)
        for t in getattr(surface, "terms", ()):
            if not hasattr(t, "body") and not hasattr(t, "bodies"):   # a named quantity
                continue
            if hasattr(t, "bodies"):              # SurfaceCentroidDistance: one row, two bodies
                self._centroids.append(self._distance_record(t, names))
                continue
            j = names.index(t.body)
            w = self.incidence[: self.nf, j]
            fs = np.flatnonzero(w != 0)
            rec = (t, fs, w[fs], self.facet_dofs[fs])
            (self._centroids if isinstance(t, SurfaceCentroid) else self._potentials).append(rec)
        if self._centroids:
            self.body_names = self.body_names + tuple(t.name for t, *_ in self._centroids)
            self.targets = np.r_[self.targets, [t.target for t, *_ in self._centroids]]
        self._setup_quantities(surface)

    def _setup_quantities(self, surface):
        """Named quantities (:class:`lisfem.model.surface_quantities.SurfaceQuantity`): per
        method instance its elements, factors ``modulus_q modulus_m orientation`` and scatter
        plan; a FIXED quantity's row follows the centroid rows (its name joins
        :attr:`body_names`, its multiplier is reported with the pressures). INFO_ONLY ones
        are not assembled."""
        from lisfem.model.surface_quantities import quantities
        self._quantities, self._quantity_terms = [], []
        for t in quantities(surface):
            if t.kind == "info_only":
                continue
            self._quantity_terms.append(t)
            for m in t.methods:
                w = m.weights(surface)
                idx = np.flatnonzero(w != 0)
                if not len(idx):
                    continue
                if m.element == "facet":
                    verts = self._fv[idx]
                else:
                    verts = self.edges[idx]
                dofs = self.dof[verts].reshape(len(idx), -1)
                coef = float(t.modulus) * float(m.modulus) * w[idx]
                self._quantities.append((t.name, m, verts, coef, dofs, hessian_plan(dofs)))
        rows = [t for t in self._quantity_terms if t.is_row]
        if rows:
            self.body_names = self.body_names + tuple(t.name for t in rows)
            self.targets = np.r_[self.targets, [t.target for t in rows]]
        self._quantity_rows = bool(rows)

    def _quantity_values(self, coords, derivatives: bool, hessian: bool = True) -> dict:
        """``{name: [Q, gradient (n,), Hessian rows, cols, data]}`` of the assembled quantities
        (gradient only with ``derivatives``, triplets only with ``hessian`` too). Raises
        FloatingPointError naming the quantity where an integrand is not finite."""
        level = 0 if not derivatives else (2 if hessian else 1)
        P = np.concatenate([np.asarray(coords, dtype=np.float64), _DUMMY])
        out = {t.name: [float(t.volconst), np.zeros(self.n) if derivatives else None,
                        [], [], []] for t in self._quantity_terms}
        for name, method, verts, coef, dofs, (hsel, hr, hc) in self._quantities:
            k, width = verts.shape
            vv = np.empty((kernel_size(k), width), dtype=np.int64)
            vv[:] = self.nv + np.arange(width)
            vv[:k] = verts
            outs = quantity_kernel(method, level)(P[vv].reshape(len(vv), 3 * width))
            f, g, h = ([np.asarray(a)[:k] for a in outs] + [None, None])[:3]
            if not np.all(np.isfinite(f)):
                raise FloatingPointError(f"quantity {name}: its integrand is not finite on "
                                         f"{'facet' if width == 3 else 'edge'} vertices "
                                         f"{verts[int(np.flatnonzero(~np.isfinite(f))[0])].tolist()}")
            rec = out[name]
            rec[0] += float(coef @ f)
            if derivatives:
                ok = dofs >= 0
                rec[1] += np.bincount(dofs[ok], weights=(coef[:, None] * g)[ok], minlength=self.n)
            if h is not None:
                rec[2].append(hr)
                rec[3].append(hc)
                rec[4].append((coef[:, None, None] * h).ravel()[hsel])
        return out

    def _moments(self, coords, rec, derivatives, axis=None):
        """``(M, V)`` of a term's body (``M`` along ``axis``, default the term's), with their
        gradients ``(n,)`` and Hessian triplets."""
        t, fs, w, fd = rec
        q = self._q(coords)[fs]
        k = len(fs)
        pad = kernel_size(k)
        qq = np.concatenate([q, np.broadcast_to(_DUMMY.ravel(), (pad - k, 9))])
        axis = t.index if axis is None else axis
        m, gm, hm, v, gv, hv = (np.asarray(a)[:k] for a in moment_kernel(axis)(qq))
        M, V = float(w @ m), float(w @ v)
        if not derivatives:
            return M, V
        ok = fd >= 0
        gM = np.bincount(fd[ok], weights=(w[:, None] * gm)[ok], minlength=self.n)
        gV = np.bincount(fd[ok], weights=(w[:, None] * gv)[ok], minlength=self.n)
        hsel, hr, hc = hessian_plan(fd)
        return M, V, gM, gV, (hr, hc, (w[:, None, None] * hm).ravel()[hsel]), \
            (hr, hc, (w[:, None, None] * hv).ravel()[hsel])

    def _terms_values(self, coords, derivatives=False, with_hessian=True):
        """The potentials' energy, the centroid rows' values ``M / V`` and, with
        ``derivatives``, the potentials' gradient, the rows' Jacobian ``(r, n)`` and, for
        :meth:`linearize`, a function of the rows' multipliers giving the Hessian triplets of
        ``sum_k w_k M_k - sum_k nu_k C_k``."""
        energy, vals = 0.0, []
        grad = np.zeros(self.n) if derivatives else None
        jac, pieces = [], []
        for rec in self._potentials:
            out = self._moments(coords, rec, derivatives)
            energy += rec[0].weight * out[0]
            if derivatives:
                grad += rec[0].weight * out[2]
                pieces.append(("potential", rec[0].weight, out))
        for rec in self._centroids:
            if hasattr(rec[0], "bodies"):         # SurfaceCentroidDistance
                out = self._distance_row(coords, rec, derivatives)
                vals.append(out[0])
                if derivatives:
                    jac.append(out[1])
                    pieces.append(("distance", None, out))
                continue
            out = self._moments(coords, rec, derivatives)
            M, V = out[0], out[1]
            vals.append(M / V)
            if derivatives:
                jac.append(out[2] / V - M / V ** 2 * out[3])
                pieces.append(("centroid", None, out))
        if self._quantity_terms:                  # named quantities: energies, then rows
            qv = self._quantity_values(coords, derivatives, with_hessian)
            for t in self._quantity_terms:
                val, g, hr, hc, hd = qv[t.name]
                if t.is_row:
                    vals.append(val)
                else:
                    energy += val
                if derivatives:
                    if t.is_row:
                        jac.append(g)
                    else:
                        grad += g
                    pieces.append(("quantity row" if t.is_row else "quantity", None,
                                   (hr, hc, hd)))
        vals = np.array(vals, dtype=float)
        if not derivatives:
            return energy, vals
        jac = np.array(jac).reshape(len(vals), self.n)

        def hessian(nu, low_rank=None):
            """Triplets of the terms' Hessian in the Lagrangian, rows' multipliers ``nu``;
            with a list ``low_rank``, the rows' dense low-rank blocks are appended to it as
            ``(idx, G, S)`` (the block ``G^T S G`` on the unknowns ``idx``) instead."""
            rows, cols, data = [], [], []
            k = 0
            for kind, weight, out in pieces:
                if kind in ("quantity", "quantity row"):     # (rows, cols, data) lists
                    c = 1.0
                    if kind == "quantity row":
                        c = -float(nu[k])
                        k += 1
                    rows += out[0]
                    cols += out[1]
                    data += [c * d for d in out[2]]
                    continue
                if kind == "distance":            # (value, jac, Hessian triplets of the row)
                    r, c_, d = out[2](-float(nu[k]), low_rank)
                    k += 1
                    rows += r
                    cols += c_
                    data += d
                    continue
                M, V, gM, gV, hM, hV = out
                if kind == "potential":
                    rows.append(hM[0])
                    cols.append(hM[1])
                    data.append(weight * hM[2])
                    continue
                c = -float(nu[k])
                k += 1
                # d2(M/V) = hM/V - M hV/V^2 - (gM gV' + gV gM')/V^2 + 2 M gV gV'/V^3
                rows += [hM[0], hV[0]]
                cols += [hM[1], hV[1]]
                data += [c / V * hM[2], -c * M / V ** 2 * hV[2]]
                idx = np.flatnonzero((gM != 0) | (gV != 0))
                a, b = gM[idx], gV[idx]
                if low_rank is not None:          # the same block as G^T S G, G = [a; b]
                    low_rank.append((idx, np.vstack([a, b]), c * np.array(
                        [[0.0, -1.0 / V ** 2], [-1.0 / V ** 2, 2 * M / V ** 3]])))
                    continue
                dense = (-(np.outer(a, b) + np.outer(b, a)) / V ** 2
                         + 2 * M / V ** 3 * np.outer(b, b))
                rows.append(np.repeat(idx, len(idx)))
                cols.append(np.tile(idx, len(idx)))
                data.append(c * dense.ravel())
            return rows, cols, data

        return energy, vals, grad, jac, hessian

    def _distance_record(self, t, names):
        """``(term, (term, facets, signs, facet dofs) of each body)``: a centroid distance."""
        recs = []
        for body in t.bodies:
            w = self.incidence[: self.nf, names.index(body)]
            fs = np.flatnonzero(w != 0)
            recs.append((t, fs, w[fs], self.facet_dofs[fs]))
        return (t, *recs)

    def _distance_row(self, coords, rec, derivatives):
        """A centroid distance row ``d = phi(I)``
        (:func:`lisfem.model.surface_centroid.distance_row` of the bodies' eight integrals
        ``I``): ``d`` and, with ``derivatives``, its gradient ``(n,)`` ``sum_k phi_k grad I_k``
        and a function of the Hessian's factor ``c`` (``-nu``) giving the triplets of ``c
        d2 d = c (sum_k phi_k d2 I_k + sum_kl phi_kl grad I_k grad I_l^T)`` (the second sum a
        dense block on the two bodies' unknowns); ``phi``'s derivatives by JAX."""
        outs = [self._moments(coords, r, derivatives, axis=a) for r in rec[1:] for a in range(3)]
        # I = (Mx_a, My_a, Mz_a, V_a, Mx_b, My_b, Mz_b, V_b): V from the x-moment's kernel
        order = [(0, 0), (1, 0), (2, 0), (0, 1), (3, 0), (4, 0), (5, 0), (3, 1)]
        integ = np.array([outs[j][k] for j, k in order])
        d, dphi, d2phi = _distance_derivatives(integ)
        if not derivatives:
            return d, None, None
        grads = np.array([outs[j][2 + k] for j, k in order])          # (8, n)
        hess = [outs[j][4 + k] for j, k in order]                     # 8 triplets
        jac = dphi @ grads

        def hessian(c, low_rank=None):
            rows = [h[0] for h in hess]
            cols = [h[1] for h in hess]
            data = [c * dphi[k] * h[2] for k, h in enumerate(hess)]
            idx = np.flatnonzero(np.any(grads != 0, axis=0))
            g = grads[:, idx]
            if low_rank is not None:              # the block g^T (c d2phi) g, kept apart
                low_rank.append((idx, g, c * d2phi))
                return rows, cols, data
            rows.append(np.repeat(idx, len(idx)))
            cols.append(np.tile(idx, len(idx)))
            data.append(c * (g.T @ d2phi @ g).ravel())
            return rows, cols, data

        return d, jac, hessian

    # -- coordinates -------------------------------------------------------------------------
    def pack(self, coords) -> np.ndarray:
        """The unknowns of vertex coordinates ``coords`` (N, 3): the free rows, flattened."""
        return np.asarray(coords, dtype=np.float64)[self.free].ravel()

    def unpack(self, X, base=None) -> np.ndarray:
        """Vertex coordinates ``(N, 3)`` with unknowns ``X`` (fixed rows from ``base``, default
        the surface's)."""
        out = np.array(self.surface.vertices if base is None else base, dtype=np.float64)
        out[self.free] = np.asarray(X, dtype=np.float64).reshape(-1, 3)
        return out

    def step_lengths(self, d, coords=None) -> np.ndarray:
        """The displacement of each free vertex by the step ``d`` over the unknowns (length
        units; ``coords`` is for problems whose unknowns are not all coordinates,
        :mod:`lisfem.assembly.surface_boundary`)."""
        return np.linalg.norm(np.asarray(d, dtype=np.float64).reshape(-1, 3), axis=1)

    def _q(self, coords):
        P = np.concatenate([np.asarray(coords, dtype=np.float64), _DUMMY])
        return P[self._fv].reshape(self.nk, 9)

    def mean_edge_length(self, coords) -> float:
        """``h``: the mean edge length (length units)."""
        c = np.asarray(coords)
        return float(np.linalg.norm(c[self.edges[:, 1]] - c[self.edges[:, 0]], axis=1).mean())

    def tension_scale(self) -> float:
        """The mean ``|tension|`` of the facets that carry one (energy per area): the unit of
        the Hessian's entries."""
        t = np.abs(self.tension[: self.nf])
        t = t[t > 0]
        return float(t.mean()) if len(t) else 1.0

    # -- evaluation ---------------------------------------------------------------------------
    def values(self, coords, all_bodies: bool = False, derivatives: bool = False):
        """``(energy, volumes)`` at ``coords`` (the prescribed pressures' ``-P V`` included in the
        energy); ``volumes`` of the volume-constrained bodies (``all_bodies``: of every body).
        With ``derivatives``: also the Jacobian ``(B, n)`` of the constrained volumes."""
        e, c, gc = (np.asarray(a)[: self.nf] for a in
                    self._first(self._q(coords), self.tension, self.w_grav))
        vols = self.incidence[: self.nf].T @ c + self.volconst
        energy = float(e.sum()) + self._edge_energy(coords, derivatives=False)[0]
        cv, cjac, _ = self._edge_content(coords, derivatives=derivatives)
        vols = vols + cv
        if len(vols) and np.any(self.fixed_pressure):
            energy -= float(self.fixed_pressure @ vols)
        out = vols if all_bodies else vols[self.constrained]
        if self._centroids or self._potentials or self._quantity_terms:          # Surface.terms
            t = self._terms_values(coords, derivatives, with_hessian=False)
            energy += t[0]
            if not all_bodies:
                out = np.r_[out, t[1]]
            if derivatives:
                jac = self._volume_jacobian(gc)[self.constrained]
                return energy, out, (jac if all_bodies else np.vstack([jac, t[3]]))
        if not derivatives:
            return energy, out
        return energy, out, (self._volume_jacobian(gc) + cjac)[self.constrained]

    def _volume_jacobian(self, gc):
        jac = np.zeros((len(self.all_body_names), self.n))
        flat = gc.ravel()
        for j, (sel, idx, sgn) in enumerate(self._vjac_plan):
            if len(sel):
                jac[j] = np.bincount(idx, weights=flat[sel] * sgn, minlength=self.n)
        return jac

    def _edge_energy(self, coords, derivatives: bool):
        """The constraint edge energies (ENERGY integrals, gap energies): ``(value, gradient
        (n,), Hessian triplets)`` (gradient and triplets None without ``derivatives``)."""
        if not self._edge_terms:
            return 0.0, None, None
        P = np.concatenate([np.asarray(coords, dtype=np.float64), _DUMMY])
        total = 0.0
        grad = np.zeros(self.n) if derivatives else None
        trip = ([], [], [])
        for kern, ends, k, (g_sel, g_idx, h_sel, h_rows, h_cols), value in self._edge_terms:
            q = np.concatenate([P[ends[:, 0]], P[ends[:, 1]]], axis=1)
            if not derivatives and value is not None:        # the values-only kernel
                total += float(np.asarray(value(q))[:k].sum())
                continue
            f, g, h = (np.asarray(a)[:k] for a in kern(q))
            total += float(f.sum())
            if derivatives:
                grad += np.bincount(g_idx, weights=g.ravel()[g_sel], minlength=self.n)
                trip[0].append(h_rows)
                trip[1].append(h_cols)
                trip[2].append(h.ravel()[h_sel])
        return total, grad, trip

    def _edge_content(self, coords, derivatives: bool, nu_all=None):
        """The constraint CONTENT edge integrals' part of every body's volume: ``(volumes
        (B,), Jacobian (B, n), Hessian triplets of -sum_b nu_b V_b)`` (Jacobian zeros and no
        triplets without ``derivatives``; triplets only with multipliers ``nu_all``, one per
        body, prescribed pressures included)."""
        nb = len(self.all_body_names)
        vols, jac, trip = np.zeros(nb), np.zeros((nb, self.n)), ([], [], [])
        if not self._content_terms:
            return vols, jac, trip
        P = np.concatenate([np.asarray(coords, dtype=np.float64), _DUMMY])
        for kern, ends, k, (g_sel, g_idx, h_sel, h_rows, h_cols), W, value in \
                self._content_terms:
            q = np.concatenate([P[ends[:, 0]], P[ends[:, 1]]], axis=1)
            if derivatives:
                f, g, h = (np.asarray(a)[:k] for a in kern(q))
            else:                                            # the values-only kernel
                f = np.asarray(value(q))[:k]
            bad = np.flatnonzero(~np.isfinite(f))
            if len(bad):
                raise FloatingPointError(
                    f"a constraint's CONTENT integrand is not finite on edge "
                    f"{self.edges[ends[bad[0]]].tolist()} (vertices)")
            vols += W.T @ f
            if derivatives:
                for j in range(nb):
                    if np.any(W[:, j]):
                        wg = (W[:, j, None] * g).ravel()[g_sel]
                        jac[j] += np.bincount(g_idx, weights=wg, minlength=self.n)
                if nu_all is not None:
                    omega = W @ np.asarray(nu_all, dtype=float)          # (k,)
                    trip[0].append(h_rows)
                    trip[1].append(h_cols)
                    trip[2].append((-omega[:, None, None] * h).ravel()[h_sel])
        return vols, jac, trip

    def constraint_values(self, coords, derivatives: bool = False):
        """The level-set rows' values ``(m,)`` (:attr:`cons_vertices` order), with their
        Jacobian ``(m, n)`` (CSR) and the per-row Hessians ``(m, 3, 3)`` when
        ``derivatives``."""
        P = np.concatenate([np.asarray(coords, dtype=np.float64), _DUMMY])
        vals, data, hs = [], [], []
        for kern, vid, k, _ in self._cons:
            f, g, h = (np.asarray(a)[:k] for a in kern(P[vid]))
            vals.append(f)
            data.append(g.ravel())
            hs.append(h)
        val = np.concatenate(vals) if vals else np.zeros(0)
        if not derivatives:
            return val
        jac = self._constraint_jacobian(np.concatenate(data) if data else np.zeros(0))
        return val, jac, (np.concatenate(hs) if hs else np.zeros((0, 3, 3)))

    def _constraint_jacobian(self, data) -> sp.csr_matrix:
        """The level-set rows' Jacobian ``(m, n)`` (CSR) from the rows' gradient entries
        ``data`` (the order of the ``_cons`` plans). Its sparsity pattern is the topology's, so
        it is sorted once per problem and each call only permutes ``data`` into it: the same
        matrix (canonical CSR, explicit zeros kept) as ``csr_matrix((data, (rows, cols)))``,
        whose conversion from triplets re-sorts the pattern at every call. Where two entries
        share a place (not for one row per vertex and constraint) that constructor is used,
        since it sums them."""
        plan = getattr(self, "_cjac_plan", None)
        if plan is None:
            cat = (lambda a: np.concatenate(a) if a else np.zeros(0, np.int64))
            rows = cat([pl[0] for _, _, _, pl in self._cons]).astype(np.int64)
            cols = cat([pl[1] for _, _, _, pl in self._cons]).astype(np.int64)
            order = np.lexsort((cols, rows))
            r, c = rows[order], cols[order]
            unique = not np.any((r[1:] == r[:-1]) & (c[1:] == c[:-1]))
            indptr = np.r_[0, np.cumsum(np.bincount(r, minlength=self.m))]
            plan = self._cjac_plan = (unique, order, c, indptr, rows, cols)
        unique, order, c, indptr, rows, cols = plan
        if not unique:
            return sp.csr_matrix((data, (rows, cols)), shape=(self.m, self.n))
        return sp.csr_matrix((np.asarray(data, dtype=float)[order], c.copy(), indptr.copy()),
                             shape=(self.m, self.n))

    @property
    def n_walls(self) -> int:
        """The number of (free vertex, wall) pairs, active or not."""
        return len(self.wall_vertex)

    def wall_values(self, coords) -> tuple:
        """``(c, grad)``: the signed values ``c = side f(x_v)`` ``(W,)`` of every (free vertex,
        wall) pair (:attr:`wall_vertex` order; allowed where ``c >= 0``, length units for a
        distance-like ``f``) and their gradients ``(W, 3)`` in the vertex's coordinates."""
        W = self.n_walls
        c, g = np.zeros(W), np.zeros((W, 3))
        P = np.asarray(coords, dtype=np.float64)
        for con in np.unique(self.wall_constraint):
            sel = np.flatnonzero(self.wall_constraint == con)
            k = len(sel)
            pts = np.empty((kernel_size(k), 3))
            pts[:] = P[self.wall_vertex[sel[0]]]
            pts[:k] = P[self.wall_vertex[sel]]
            f, gr, _ = (np.asarray(a)[:k] for a in
                        level_set_kernel(self.surface.constraints[con].formula)(pts))
            c[sel] = self.wall_side[sel] * f
            g[sel] = self.wall_side[sel, None] * gr
        return c, g

    def wall_rows(self) -> dict:
        """``{(vertex, constraint): row}``: the level-set row of each active wall pair (its
        multiplier ``nu_c[row]`` times the wall's side is the contact force, ``>= 0`` where the
        wall pushes)."""
        return {vc: r for r, vc in enumerate(self.cons_vertices) if vc in self.active_walls}

    def linearize(self, coords, nu_b, nu_c=None) -> Linearization:
        """Energy, volumes, level-set rows, their gradients and the Hessian of the Lagrangian
        ``L = E - nu_b (V - V0) - nu_c g`` at multipliers ``nu_b`` (one per volume-constrained
        body, :attr:`body_names` order) and ``nu_c`` (one per level-set row, default 0), in
        the unknowns."""
        n = self.n
        nu_all = self.fixed_pressure.copy()
        nu_b = np.asarray(nu_b, dtype=float)
        nu_t = nu_b[self.n_body_rows:]                   # the centroid rows' multipliers
        nu_all[self.constrained] = nu_b[: self.n_body_rows]
        w_content = self.incidence @ nu_all if len(nu_all) else np.zeros(self.nk)
        e, ge, c, gc, he = (np.asarray(a)[: self.nf] for a in self._full(
            self._q(coords), self.tension, self.w_grav, w_content))
        grad = np.bincount(self._g_idx, weights=ge.ravel()[self._g_sel], minlength=n)
        cv, cjac_b, ctrip = self._edge_content(coords, derivatives=True, nu_all=nu_all)
        vols = self.incidence[: self.nf].T @ c + self.volconst + cv
        vjac = self._volume_jacobian(gc) + cjac_b
        energy = float(e.sum())
        if len(vols) and np.any(self.fixed_pressure):   # the -P V of prescribed pressures
            energy -= float(self.fixed_pressure @ vols)
            grad = grad - self.fixed_pressure @ vjac
        rows, cols, data = [self._h_rows], [self._h_cols], [he.ravel()[self._h_sel]]
        rows += ctrip[0]
        cols += ctrip[1]
        data += ctrip[2]
        e_edges, g_edges, trip = self._edge_energy(coords, derivatives=True)
        if g_edges is not None:
            energy += e_edges
            grad = grad + g_edges
            rows += trip[0]
            cols += trip[1]
            data += trip[2]
        cons, cjac = np.zeros(0), sp.coo_matrix((0, n))
        if self.m:
            cons, cjac, ch = self.constraint_values(coords, derivatives=True)
            mu = np.zeros(self.m) if nu_c is None else np.asarray(nu_c, dtype=float)
            r0 = 0
            for _, _, k, (_, _, h_rows, h_cols) in self._cons:
                rows.append(h_rows)
                cols.append(h_cols)
                data.append((-mu[r0:r0 + k, None, None] * ch[r0:r0 + k]).ravel())
                r0 += k
            cjac = cjac.tocoo()
        cb = self.constrained
        rvals, rjac = vols[cb], vjac[cb]
        if self._centroids or self._potentials or self._quantity_terms:          # Surface.terms
            te, tv, tg, tj, th = self._terms_values(coords, derivatives=True)
            energy += te
            grad = grad + tg
            r, c_, d = th(nu_t, getattr(self, "_low_rank_terms", None))
            rows += r
            cols += c_
            data += d
            rvals, rjac = np.r_[rvals, tv], np.vstack([rjac, tj])
            hess = sp.coo_matrix((np.concatenate(data), (np.concatenate(rows),
                                                         np.concatenate(cols))), shape=(n, n))
        else:                  # every triplet's place is the topology's: one plan per problem
            hess = self._hessian_csr(rows, cols, np.concatenate(data))
        return Linearization(energy, grad, rvals, rjac, cons, cjac, hess,
                             all_volumes=vols)

    def _hessian_csr(self, rows, cols, data) -> sp.csr_matrix:
        """The Hessian ``(n, n)`` (canonical CSR, explicit zeros kept) of the triplets whose
        rows and columns are the lists ``rows``, ``cols`` of this problem's own scatter plans
        (the facets', the constraint edge terms', the level-set rows': fixed by the topology)
        and whose values are ``data``. The pattern (sorted places, each triplet's place) is
        found once per problem; each call sums ``data`` into it by ``np.bincount`` (in the
        triplets' order, so ``LISFEM_PERTURB``'s permuted plans still permute the sums). The
        same matrix as ``coo_matrix(...).tocsr()``, whose conversion sorts the triplets at
        every call, up to the order of the duplicates' sums (round-off)."""
        n = self.n
        if not n:
            return sp.csr_matrix((0, 0))
        plan = getattr(self, "_hess_plan", None)
        if plan is None or len(plan[0]) != len(data):
            r, c = np.concatenate(rows).astype(np.int64), np.concatenate(cols).astype(np.int64)
            places, slot = np.unique(r * n + c, return_inverse=True)
            indptr = np.r_[0, np.cumsum(np.bincount(places // n, minlength=n))]
            plan = self._hess_plan = (slot.ravel(), places % n, indptr)
        slot, indices, indptr = plan
        vals = np.bincount(slot, weights=data, minlength=len(indices))
        return sp.csr_matrix((vals, indices.copy(), indptr.copy()), shape=(n, n))

    def linearize_low_rank(self, coords, nu_b, nu_c=None) -> Linearization:
        """:meth:`linearize` with the centroid rows' dense low-rank Hessian blocks kept apart:
        ``hess`` is the sparse part and ``low_rank = (U, lam)`` the rest, the Hessian being
        ``hess + U diag(lam) U^T`` (:mod:`lisfem.solver.low_rank`, which keeps the step's
        factorisation sparse and its inertia exact); ``low_rank`` None without such rows."""
        from dataclasses import replace

        self._low_rank_terms = []
        try:
            lin = self.linearize(coords, nu_b, nu_c)
            terms = self._low_rank_terms
        finally:
            self._low_rank_terms = None
        return replace(lin, low_rank=low_rank_columns(terms, self.n))

    def vertex_normals(self, coords) -> np.ndarray:
        """Unit area-weighted vertex normals ``(N, 3)`` (zero at a vertex of no facet)."""
        c = np.asarray(coords, dtype=np.float64)
        fv = self._fv[: self.nf]
        fn = facets.normal(c[fv[:, 0]], c[fv[:, 1]], c[fv[:, 2]], xp=np)
        vn = np.zeros_like(c)
        for k in range(3):
            np.add.at(vn, fv[:, k], fn)
        length = np.linalg.norm(vn, axis=1, keepdims=True)
        return np.divide(vn, length, out=np.zeros_like(vn), where=length > 0)

    def tangential_projector(self, coords) -> sp.csr_matrix:
        """``T`` ``(n, n)``: block diagonal, ``I - n_i n_i^T`` on each free vertex's three
        unknowns (``n_i`` its unit vertex normal): the tangential directions of the surface."""
        nrm = self.vertex_normals(coords)[self.free]
        k = len(nrm)
        blocks = np.eye(3)[None] - nrm[:, :, None] * nrm[:, None, :]
        base = 3 * np.arange(k)
        rows = np.broadcast_to(base[:, None, None] + np.arange(3)[None, :, None], (k, 3, 3))
        cols = np.broadcast_to(base[:, None, None] + np.arange(3)[None, None, :], (k, 3, 3))
        return sp.csr_matrix((blocks.ravel(), (rows.ravel(), cols.ravel())),
                             shape=(self.n, self.n))

    def rigid_modes(self, coords, all_vertices: bool = False) -> np.ndarray:
        """The six rigid motions at ``coords`` as unit rows ``(6, n)`` over the unknowns
        (``all_vertices``: ``(6, 3N)`` over every vertex's coordinates): translations ``e_k``,
        and rotations ``e_k x (x_i - c)`` about the centroid ``c`` of the free vertices."""
        c = np.asarray(coords, dtype=np.float64)
        r = c - c[self.free].mean(axis=0)
        rows = np.zeros((6, len(c), 3))
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1.0
            rows[k, :, k] = 1.0
            rows[3 + k] = np.cross(e[None, :], r)
        rows[:, ~self._moving_part()] = 0.0
        if not all_vertices:
            rows = rows[:, self.free]
        rows = rows.reshape(6, -1)
        return rows / np.linalg.norm(rows, axis=1, keepdims=True)

    def _moving_part(self) -> np.ndarray:
        """Mask of the vertices in the connected components (by edges) that hold a free
        vertex: the rigid motions move these only. A component of fixed vertices alone (a
        datafile's fixed display facet beside the drop, mound.fe) does not stop the drop's
        motions. (Several free components move together here: their relative motions are
        not found.)"""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        cached = getattr(self, "_moving_mask", None)      # topology only: once per problem
        if cached is not None:
            return cached.copy()
        e = self.surface.edges
        g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(self.nv, self.nv))
        _, label = connected_components(g, directed=False)
        self._moving_mask = np.isin(label, np.unique(label[self.free]))
        return self._moving_mask.copy()

    def null_rigid_modes(self, coords) -> np.ndarray:
        """The rigid motions that no fixed vertex and no level-set row stops, as orthonormal
        combinations ``(k, 6)`` of :meth:`rigid_modes` (``k = 6`` for a free surface, 3 for a
        drop on a plane: the translations in it and the rotation about its normal). A motion
        is stopped when it moves a fixed vertex or moves a constrained vertex off its level
        set (to first order), or when it is no symmetry of the problem: each first-order
        candidate is applied as a finite motion (:meth:`_is_symmetry`); if one fails (a drop
        in a spherical tank: the first-order test lets every rotation about the centre and, at
        the equator, the vertical translation pass, but gravity and the integrands keep only
        the rotation about the vertical axis), the motions kept are those spanned by the
        elementary ones that pass (translations along the axes, rotations about the axes
        through the free vertices' centroid and through the origin)."""
        R = self.rigid_modes(coords, all_vertices=True)            # (6, 3N)
        parts = []
        fixed = np.flatnonzero(~self.free)
        if len(fixed):
            parts.append(R[:, (3 * fixed[:, None] + np.arange(3)).ravel()].T)
        if self.m:
            _, C, _ = self.constraint_values(coords, derivatives=True)
            parts.append(C @ R[:, (3 * np.flatnonzero(self.free)[:, None]
                                   + np.arange(3)).ravel()].T)
        if self._centroids or self._quantity_rows:    # a held centroid or quantity stops
            # the motions that move it
            jac = self._terms_values(coords, derivatives=True, with_hessian=False)[3]
            P = jac @ R[:, (3 * np.flatnonzero(self.free)[:, None] + np.arange(3)).ravel()].T
            # a row no rigid motion changes (a centroid distance) stops none: its product is
            # round-off, which the rows' normalisation below would blow up to a unit row
            parts.append(P[np.linalg.norm(P, axis=1) > 1e-9 * np.linalg.norm(jac, axis=1)])
        if not parts:
            return np.eye(6)
        A = np.vstack(parts)
        scale = np.linalg.norm(A, axis=1, keepdims=True)
        A = A / np.where(scale > 0, scale, 1.0)
        _, sv, vt = np.linalg.svd(A)
        rank = int(np.sum(sv > 1e-9 * max(sv.max(initial=0.0), 1.0)))
        null = vt[rank:]
        moving = self._moving_part()
        x0 = np.asarray(coords, dtype=np.float64)
        fit = rigid_velocities(x0[moving])

        # (t, w) of the candidates' velocity fields, by one least-squares solve for all
        candidates = []
        if len(null):
            V = (null @ R).reshape(len(null), -1, 3)[:, moving].reshape(len(null), -1)
            candidates = list(np.linalg.lstsq(fit, V.T, rcond=None)[0].T)
        if self._passed_before(candidates):       # these motions passed at another state
            return null
        # the finite test at a perturbed state (a fixed pseudo-random 1/20 of the mean edge
        # length on every free vertex): a symmetry of the problem holds everywhere, while a
        # symmetric state can hide a near-symmetry's defect to high order (sphere.fe's flat
        # start without gravity: the tilts' defect there is below 1e-9)
        c = x0.copy()
        rng = np.random.default_rng(20261224)
        c[self.free] += 0.05 * self.mean_edge_length(c) * rng.uniform(-1.0, 1.0,
                                                                       (int(self.free.sum()), 3))
        c = self._onto_level_sets(c)       # a symmetry maps the level sets onto themselves
        base: dict = {}             # the perturbed state's values, shared by every candidate
        if all(self._is_symmetry(c, tw, moving, base) for tw in candidates):
            self._passed_screws = getattr(self, "_passed_screws", []) + [_row_basis(candidates)]
            return null
        centre = x0[self.free].mean(axis=0)
        screws = []
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1.0
            screws += [np.r_[e, 0, 0, 0], np.r_[-np.cross(e, centre), e], np.r_[0, 0, 0, e]]
        passing = [tw for tw in screws if self._is_symmetry(c, tw, moving, base)]
        if not passing:
            return np.zeros((0, 6))
        fields = [np.where(moving[:, None], tw[:3] + np.cross(tw[3:], x0), 0.0).ravel()
                  for tw in passing]
        coef = np.linalg.lstsq(R.T, np.array(fields).T, rcond=None)[0]     # (6, p)
        # only what the first-order test lets through, orthonormal
        coef = null.T @ (null @ coef)
        u, sv, _ = np.linalg.svd(coef, full_matrices=False)
        keep = int(np.sum(sv > 1e-9 * max(sv.max(initial=0.0), 1.0)))
        return u[:, :keep].T

    def _passed_before(self, screws) -> bool:
        """Do the candidate motions ``screws`` (``(t, w)`` rows, velocity ``t + w x x``: screws
        in the fixed frame, not of the state) span a space whose every basis motion passed
        :meth:`_is_symmetry` before on this problem (at another state, e.g. the level's start
        when its end is gauged)? Then they pass again: a symmetry of the problem is one at
        every state, which is why the test is made at a perturbed state, and the symmetries'
        velocities form a vector space. Spaces are the same when each basis is within 1e-9 of
        the other's span (round-off is 1e-15; the first-order test's rank cut is 1e-9)."""
        if not len(screws):
            return True
        B = _row_basis(screws)
        return any(P.shape == B.shape and np.linalg.norm(B - (B @ P.T) @ P) <= 1e-9
                   for P in getattr(self, "_passed_screws", ()))

    def _symmetry_base(self, c, base: dict) -> dict:
        """:meth:`_is_symmetry`'s values at the unmoved state ``c`` (the level-set values,
        their Jacobian and scale, the energy and every volume and the energy's scale), computed
        once into ``base`` and reused by the next candidates at the same state (the same
        evaluations, so the same answers)."""
        if "e0" not in base:
            size = float(np.linalg.norm(c.max(axis=0) - c.min(axis=0))) or 1.0
            if self.m:
                base["g0"], C, _ = self.constraint_values(c, derivatives=True)
                base["gscale"] = float(np.max(np.abs(C.data), initial=1.0)) * size
            base["e0"], base["v0"] = self.values(c, all_bodies=True)
            base["escale"] = max(abs(base["e0"]),
                                 self.tension_scale() * float(self.surface.total_area(False)))
        return base

    def _is_symmetry(self, coords, tw, moving, base: dict | None = None) -> bool:
        """Does the rigid motion of velocity ``t + w x x`` (``tw = (t, w)``) of the vertices
        ``moving`` (mask) leave the problem at ``coords`` unchanged? Applied as a finite motion
        (the screw it is the velocity of, scaled to move a vertex by 1/100 of the surface's
        size; a fixed vertex must not move), then brought back onto the level sets by
        rigid motions alone (Gauss-Newton on the constrained vertices' values over the rigid
        motions other than the one tested, which would undo it: a motion tangent to the
        constraints to first order only, e.g. a tilt about a horizontal axis through the one
        vertex on a plane, is corrected so; the vertical translation of a ring on a sphere's
        equator is not): every constrained vertex is on its level sets and the energy and
        every volume are unchanged, each within 1e-9 of its scale (a non-symmetry changes them
        at first or second order in the motion, 1e-4 of their scale or more, and round-off is
        1e-16). ``base``: a dict shared by calls at the same ``coords``
        (:meth:`_symmetry_base`)."""
        c = np.asarray(coords, dtype=np.float64)
        tw = np.asarray(tw, dtype=np.float64)
        size = float(np.linalg.norm(c.max(axis=0) - c.min(axis=0))) or 1.0
        idx = np.flatnonzero(moving)
        v = tw[:3] + np.cross(tw[3:], c[idx])
        vmax = float(np.max(np.linalg.norm(v, axis=1), initial=0.0))
        if vmax == 0.0:
            return True
        eps = 1e-2 * size / vmax
        moved = c.copy()
        moved[idx] = screw_motion(c[idx], eps * tw[:3], eps * tw[3:])
        fixed = ~self.free
        if np.any(np.linalg.norm(moved[fixed] - c[fixed], axis=1) > 1e-9 * size):
            return False
        moved[fixed] = c[fixed]
        mov_free = moving & self.free
        base = self._symmetry_base(c, {} if base is None else base)
        if self.m:
            gscale, g0 = base["gscale"], base["g0"]
            free_idx = np.flatnonzero(self.free)
            u = tw / np.linalg.norm(tw)
            proj = np.eye(6) - np.outer(u, u)       # corrections other than the motion itself
            for _ in range(8):
                g1 = self.constraint_values(moved)
                if np.all(np.abs(g1 - g0) <= 1e-9 * gscale):
                    break
                _, C1, _ = self.constraint_values(moved, derivatives=True)
                M = rigid_velocities(moved[free_idx]).reshape(-1, 3, 6)
                M[~mov_free[free_idx]] = 0.0            # only the moving part moves
                M = M.reshape(-1, 6)
                d = proj @ np.linalg.lstsq(C1 @ M @ proj, -(g1 - g0), rcond=None)[0]
                sel = np.flatnonzero(mov_free)
                moved[sel] = screw_motion(moved[sel], d[:3], d[3:])
            else:
                return False
        e0, v0, escale = base["e0"], base["v0"], base["escale"]
        e1, v1 = self.values(moved, all_bodies=True)
        if abs(e1 - e0) > 1e-9 * escale:
            return False
        return bool(np.all(np.abs(v1 - v0) <= 1e-9 * np.maximum(np.abs(v0), size ** 3)))

    def _onto_level_sets(self, coords, iterations: int = 20) -> np.ndarray:
        """``coords`` with the constrained vertices moved onto their level sets (least-norm
        Gauss-Newton steps ``-C^T (C C^T)^-1 g`` on the rows; fixed vertices stay)."""
        c = np.asarray(coords, dtype=np.float64).copy()
        if not self.m:
            return c
        X = self.pack(c)
        for _ in range(iterations):
            g, C, _ = self.constraint_values(self.unpack(X, c), derivatives=True)
            if not np.any(g):
                break
            C = sp.csr_matrix(C)       # sparse rows: C C^T costs their non-zeros, not m^2 n
            X = X - C.T @ gram_solve(C, g)
        return self.unpack(X, c)

    def gauge_pins(self, coords) -> np.ndarray:
        """The unknowns a step leaves unchanged to remove the rigid motions nothing else stops
        (:meth:`null_rigid_modes`; empty when there are none): for a free surface three
        coordinates of one vertex, two of a second, one of a third (the prototype's gauge),
        chosen among extreme vertices along the axes; otherwise chosen by QR with column
        pivoting on the null motions, coordinates of unconstrained vertices first. Either way
        the set on which the motions are well conditioned (``cond`` at most 1e8). Pinning
        changes no stationary point: the energy and volumes are invariant under these motions,
        so the pinned coordinates' KKT residual vanishes wherever the others' does.

        Raises
        ------
        ValueError
            No well-conditioned choice (a degenerate, e.g. collinear, surface).
        """
        c = np.asarray(coords, dtype=np.float64)
        last = getattr(self, "_pins_at", None)     # the driver asks twice at the same state
        if last is not None and last[0].shape == c.shape and np.array_equal(last[0], c):
            return last[1].copy()
        pins = self._gauge_pins(c)
        self._pins_at = (c.copy(), pins.copy())
        return pins

    def _gauge_pins(self, coords) -> np.ndarray:
        """:meth:`gauge_pins` computed (it keeps the last state's answer)."""
        null = self.null_rigid_modes(coords)
        if not len(null):
            return np.zeros(0, dtype=np.int64)
        modes = null @ self.rigid_modes(coords)                      # (k, n)
        if len(null) < 6:
            best, best_cond = self._partial_pins(coords, modes), np.inf
            if best is not None:
                best_cond = np.linalg.cond(modes[:, best])
        else:
            c = np.asarray(coords, dtype=np.float64)[self.free]
            best, best_cond = None, np.inf
            for k in range(3):
                a, b = int(np.argmax(c[:, k])), int(np.argmin(c[:, k]))
                for j in range(3):
                    if j == k:
                        continue
                    d = int(np.argmax(c[:, j]))
                    if len({a, b, d}) < 3:
                        continue
                    others = [m for m in range(3) if m != k]
                    pins = np.array([3 * a, 3 * a + 1, 3 * a + 2, 3 * b + others[0],
                                     3 * b + others[1], 3 * d + (3 - k - j)])
                    cond = np.linalg.cond(modes[:, pins])
                    if cond < best_cond:
                        best, best_cond = pins, cond
        if best is None or not best_cond <= 1e8:
            raise ValueError(f"no well-conditioned gauge for this surface ({len(null)} free "
                             "rigid motions): is it degenerate?")
        return np.sort(best)

    def _partial_pins(self, coords, modes):
        """Pins for ``k < 6`` free rigid motions: first what the vertex farthest from every
        constrained or fixed vertex can take (for a drop on a plane its top: the two
        translations in the plane), then, by QR with column pivoting on what remains, a
        coordinate of a constrained vertex (for the drop the rotation about the normal: a
        contact vertex's azimuthal coordinate), then of any vertex. The prototype's choice for
        the drop. The solve's path depends on it, measured on mound.fe's open cube: pins on
        side vertices near the contact line made the 45 degree drop's 80-facet level fold and
        fail, and pinning a top corner's coordinate for the rotation made the 90 degree drop
        stall at a residual of 4e-4 (a twist of the contact line against the top that the
        steps did not remove; not diagnosed), where the top and a contact vertex converge."""
        k = len(modes)
        Q = np.linalg.qr(modes.T)[0].T                       # orthonormal rows, same span
        x = np.asarray(coords, dtype=np.float64)
        held = np.zeros(self.nv, dtype=bool)
        held[[v for v, _ in self.cons_vertices]] = True
        held |= ~self.free
        free_idx = np.flatnonzero(self.free)
        plain = [i for i, v in enumerate(free_idx) if not held[v]]
        groups = []
        if plain and held.any():
            d = np.min(np.linalg.norm(x[free_idx[plain]][:, None, :] - x[held][None, :, :],
                                      axis=2), axis=1)
            top = plain[int(np.argmax(d))]
            groups.append(3 * top + np.arange(3))
        on = [i for i, v in enumerate(free_idx) if held[v]]
        if on:     # then the constrained vertices (the prototype's contact vertex)
            groups.append((3 * np.asarray(on)[:, None] + np.arange(3)).ravel())
        groups.append(np.arange(self.n))
        colmax = float(np.linalg.norm(Q, axis=0).max())
        chosen = pivoted_columns(Q, groups, k, lambda diag: 0.2 * colmax)
        return np.array(chosen, dtype=np.int64) if len(chosen) == k else None

    def folded_edges(self, coords) -> np.ndarray:
        """Indices of the edges whose two facets have opposite normals (``n_a . n_b < 0``, a
        fold of more than 90 degrees between neighbours): the mark of a folded mesh."""
        c = np.asarray(coords, dtype=np.float64)
        fv = self._fv[: self.nf]
        fn = facets.normal(c[fv[:, 0]], c[fv[:, 1]], c[fv[:, 2]], xp=np)
        fe = np.asarray(self.surface.facet_edges)
        owner = -np.ones((self.surface.n_edges, 2), dtype=np.int64)
        count = np.zeros(self.surface.n_edges, dtype=np.int64)
        for f in range(self.nf):
            for e in fe[f]:
                if count[e] < 2:
                    owner[e, count[e]] = f
                count[e] += 1
        two = np.flatnonzero(count == 2)
        dots = np.einsum("ij,ij->i", fn[owner[two, 0]], fn[owner[two, 1]])
        return two[dots < 0]

    def min_angle_deg(self, coords) -> float:
        """The smallest facet angle (degrees)."""
        c = np.asarray(coords, dtype=np.float64)
        p = c[self._fv[: self.nf]]
        out = np.inf
        for k in range(3):
            u = p[:, (k + 1) % 3] - p[:, k]
            w = p[:, (k + 2) % 3] - p[:, k]
            cs = np.einsum("ij,ij->i", u, w) / (np.linalg.norm(u, axis=1)
                                                * np.linalg.norm(w, axis=1))
            out = min(out, float(np.degrees(np.arccos(np.clip(cs, -1.0, 1.0))).min()))
        return out


__all__ = ["SurfaceProblem", "facet_batch", "facet_kernel", "facet_first_kernel", "gap_kernel", "rigid_velocities", "low_rank_columns",
           "screw_motion"]
