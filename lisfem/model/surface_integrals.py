"""The energy and body volumes of a :class:`~lisfem.model.surface.Surface`, in NumPy: the
independent evaluation the surface model's JAX kernels are tested against (as
:mod:`lisfem.model.integrals` is for the 2D scene). Formulas: :mod:`lisfem.model.facets`
(``xp=numpy``); conventions: :mod:`lisfem.model.surface`.

Energy (Surface Evolver's, term by term, :func:`energy_terms`):

* ``tension``: ``sum_f tension_f * area_f`` (density-0 facets carry none; FIXED facets count);
* ``gravity``: ``G * sum_b density_b * sum_(f in b) sign * integral z^2/2 n_z dA`` (``G`` the
  surface's ``gravity``; ``integral z dV`` of each body);
* ``pressure``: ``-sum_b P_b V_b`` over the bodies with a prescribed pressure;
* ``constraint energy``: for every edge that lists a constraint with an ENERGY integrand
  ``w``, ``integral w . dl`` along the edge in its own direction (tail to head), once per
  edge, whatever the facets around it ("integrated over edges lying in the constraint",
  constrnt.htm);
* ``gap``: the gap energy of the edges on a ``CONVEX`` constraint, FIXED edges left out
  (:func:`gap_energies`).
* ``quantities`` (only on a surface with ENERGY named quantities): their sum
  (:mod:`lisfem.model.surface_quantities`).

Body volume (:func:`body_volumes`): the facets' content (``(0, 0, z)`` field, or ``(x, y,
z)/3`` with ``symmetric_content``), plus each constraint's CONTENT integrand ``c``: for every
facet ``f`` of the body (sign ``s_b``), every loop edge of it (sign ``s_e`` in the loop) that
lists the constraint adds ``s_b * s_e * integral c . dl`` (integral in the edge's own
direction; "if the edge is positively oriented on a facet, and the facet is positively
oriented on a body, then the integral is added to the body", constrnt.htm), plus the body's
VOLCONST.

FIXED edges count, in both integrals: the manual says "integrals are not evaluated over edges
that are FIXED", but Surface Evolver 2.70 evaluates them (measured: a box on a plane with an
ENERGY and a CONTENT integrand, tests/fe_files/soap_box_fixed_edge.fe, has the same
``total_energy`` and ``body[1].volume`` with one contact edge FIXED or not, after ``recalc``
too); lisfem follows the program. Edge integrals use Gauss-Legendre with the points that make
Surface Evolver's INTEGRAL_ORDER_1D exact (``metadata["integral_order_1d"]``, default 3: 2
points), so a non-polynomial integrand is integrated as Surface Evolver integrates it
(measured on the same box: an ``x y^4`` component gives Surface Evolver's energy to the last
digit with 2 points, not the exact integral).
"""

from __future__ import annotations

import math

import numpy as np

from lisfem.model import facets as F

#: Surface Evolver's default INTEGRAL_ORDER_1D (polynomial degree integrated exactly)
DEFAULT_ORDER_1D = 3


def edge_points(surface) -> int:
    """Gauss-Legendre points of the edge integrals: exact to the surface's INTEGRAL_ORDER_1D
    (``metadata["integral_order_1d"]``, default 3), ``ceil((order + 1) / 2)``."""
    order = int(surface.metadata.get("integral_order_1d", DEFAULT_ORDER_1D))
    return max(1, math.ceil((order + 1) / 2))


def _corners(surface):
    p = surface.vertices[surface.facet_vertices]            # (F, 3, 3)
    return p[:, 0], p[:, 1], p[:, 2]


def facet_contents(surface) -> np.ndarray:
    """(F,) each facet's volume contribution with sign +1 (the surface's content field)."""
    p0, p1, p2 = _corners(surface)
    if surface.symmetric_content:
        return F.symmetric_content(p0, p1, p2, xp=np)
    return F.content(p0, p1, p2, xp=np)


def edge_integrals(surface, which: str) -> dict:
    """``{constraint index: (E,) array}``: ``integral w . dl`` along every edge, tail to head,
    of the constraint's ``which`` integrand (``"energy"`` or ``"content"``), 0 on the edges
    that do not list it; only the constraints that have such an integrand. Raises
    ValueError naming the constraint and the edge (0-based) where an integral is not finite."""
    out = {}
    e = surface.edges
    q0, q1 = surface.vertices[e[:, 0]], surface.vertices[e[:, 1]]
    pts = edge_points(surface)
    for k, c in enumerate(surface.constraints):
        fld = getattr(c, which)
        if fld is None:
            continue
        on = np.array([k in cs for cs in surface.edge_constraints], bool)
        vals = np.zeros(surface.n_edges)
        if on.any():
            with np.errstate(all="ignore"):
                vals[on] = F.edge_vector_integral(fld, q0[on], q1[on], points=pts, xp=np)
        bad = np.flatnonzero(~np.isfinite(vals))
        if len(bad):
            raise ValueError(f"constraint {c.name}: its {which} integrand is not finite on "
                             f"edge {int(bad[0])} (vertices {e[bad[0]].tolist()})")
        out[k] = vals
    return out


def body_volumes(surface) -> np.ndarray:
    """Volume of each body: facets, constraint CONTENT edge integrals (Surface Evolver's sign
    rule) and VOLCONST (``metadata["body_volconst"]`` by body name), in the order of
    ``surface.bodies``."""
    c = facet_contents(surface)
    content = edge_integrals(surface, "content")
    volconst = surface.metadata.get("body_volconst", {})
    out = []
    for b in surface.bodies:
        idx = np.asarray(b.facets, np.int64)
        sgn = np.asarray(b.signs, float)
        v = float(np.dot(sgn, c[idx]))
        for vals in content.values():
            per_facet = np.sum(surface.facet_signs[idx] * vals[surface.facet_edges[idx]], axis=1)
            v += float(np.dot(sgn, per_facet))
        out.append(v + float(volconst.get(b.name, 0.0)))
    return np.array(out)


def energy_terms(surface) -> dict:
    """The energy by term: ``tension``, ``gravity``, ``pressure`` (``-P V`` of the bodies with a
    prescribed pressure) and ``constraint energy`` (module docstring)."""
    p0, p1, p2 = _corners(surface)
    areas = F.area(p0, p1, p2, xp=np)
    terms = {"tension": float(np.dot(surface.facet_tension, areas))}
    g = 0.0
    if surface.gravity != 0 and any(b.density != 0 for b in surface.bodies):
        m = F.moment(p0, p1, p2, xp=np)
        for b in surface.bodies:
            if b.density != 0:
                g += surface.gravity * b.density * float(
                    np.dot(np.asarray(b.signs, float), m[list(b.facets)]))
    terms["gravity"] = g
    vols = body_volumes(surface) if any(b.pressure is not None for b in surface.bodies) else ()
    terms["pressure"] = float(-sum(b.pressure * v for b, v in zip(surface.bodies, vols)
                                   if b.pressure is not None))
    terms["constraint energy"] = float(sum(v.sum() for v in
                                           edge_integrals(surface, "energy").values()))
    terms["gap"] = float(sum(v.sum() for v in gap_energies(surface).values()))
    from lisfem.model.surface_quantities import quantities
    from lisfem.model.surface_quantities import energy as quantity_energy
    if any(q.in_energy for q in quantities(surface)):
        terms["quantities"] = quantity_energy(surface)
    return terms


def _gradient(formula, x, y, z):
    """The gradient of a constraint formula at points: its own ``gradient(x, y, z)`` in NumPy
    when it has one (the datafile reader's), else ``jax.grad`` (JAX imported only then)."""
    own = getattr(formula, "gradient", None)
    if own is not None:
        return tuple(np.asarray(g, float) for g in own(x, y, z))
    import jax
    import jax.numpy as jnp
    jax.config.update("jax_enable_x64", True)
    f = jax.vmap(jax.grad(lambda p: formula(p[0], p[1], p[2], jnp)))
    g = np.asarray(f(jnp.stack([jnp.asarray(x), jnp.asarray(y), jnp.asarray(z)], axis=1)))
    return g[:, 0], g[:, 1], g[:, 2]


def gap_energies(surface) -> dict:
    """``{constraint index: (E,) array}`` of Surface Evolver's gap energy on the edges that list
    a ``CONVEX`` constraint: ``k |S| (|S . n_tail| + |S . n_head|) / 12``, ``S`` the edge
    vector, ``n`` the constraint's unit normal ``grad f / |grad f|`` at each end, ``k =
    metadata["gap_constant"]`` (default 1). Measured on Surface Evolver 2.70
    (tests/test_soapfilm_reader.py: edges on a sphere at 60, 90 and 120 degrees, and on the
    parabolic cylinder ``z = x^2``, whose two ends differ), not the manual's ``k |S x Q| / 6``
    (energies.htm, ``Q`` the projection on the tail's tangent plane), which it does not
    compute. FIXED edges carry none (measured: the same edge FIXED gives 0), unlike the
    constraint integrals. Raises ValueError where a normal is not defined."""
    k = float(surface.metadata.get("gap_constant", 1.0))
    out = {}
    e = surface.edges
    for ci, c in enumerate(surface.constraints):
        if not getattr(c, "convex", False):
            continue
        on = np.flatnonzero(np.array([ci in cs for cs in surface.edge_constraints], bool)
                            & ~surface.edge_fixed)
        vals = np.zeros(surface.n_edges)
        if len(on):
            t, h = surface.vertices[e[on, 0]], surface.vertices[e[on, 1]]
            S = h - t
            with np.errstate(all="ignore"):
                ends = 0.0
                for p in (t, h):
                    g = np.stack(_gradient(c.formula, p[:, 0], p[:, 1], p[:, 2]), axis=1)
                    n = g / np.linalg.norm(g, axis=1, keepdims=True)
                    ends = ends + np.abs(np.einsum("ij,ij->i", S, n))
                vals[on] = k * np.linalg.norm(S, axis=1) * ends / 12.0
            bad = np.flatnonzero(~np.isfinite(vals))
            if len(bad):
                raise ValueError(f"constraint {c.name}: its gap energy is not finite on edge "
                                 f"{int(bad[0])} (the constraint's gradient vanishes or is not "
                                 f"finite at vertex {int(e[bad[0], 0])} or {int(e[bad[0], 1])})")
        out[ci] = vals
    return out


def energy(surface) -> float:
    """The total energy (the sum of :func:`energy_terms`)."""
    return float(sum(energy_terms(surface).values()))


def contact_orientation_problems(surface) -> list:
    """Constraints whose ENERGY edges on the surface's border run both ways: for each
    constraint with an ENERGY integrand, the edges that carry it and bound one facet (a contact
    line) are compared with the direction their facet runs them; if some are stored along it
    and others against it, the edge integral is not ``integral w . dl`` around the border of the
    wetted region (Green's or Stokes's theorem needs one direction), so the energy is not the
    wetted area's: a message per such constraint, naming it and an edge of each kind (empty
    when all agree). Why it matters (measured): the drop against a wall at 75 degrees built with
    its contact edges stored from the lower to the higher vertex index (2 of its 3 wall edges
    against the line) had energy 2.26 at 16 facets, below the exact 2.598, its contact line
    folded and the walls' active set cycled."""
    fe, fs = np.asarray(surface.facet_edges), np.asarray(surface.facet_signs)
    count = np.bincount(fe.ravel(), minlength=surface.n_edges)
    run = np.zeros(surface.n_edges, dtype=np.int64)
    one = count[fe] == 1
    run[fe[one]] = fs[one]
    out = []
    for c, con in enumerate(surface.constraints):
        if con.energy is None:
            continue
        edges = [e for e, cs in enumerate(surface.edge_constraints) if c in cs and run[e]]
        along = [e for e in edges if run[e] > 0]
        against = [e for e in edges if run[e] < 0]
        if along and against:
            out.append(f"constraint {con.name!r}: its ENERGY edges on the border run both ways "
                       f"(edge {along[0]} as its facet runs it, edge {against[0]} against it), "
                       "so the edge integral is not the wetted area's; store the contact edges "
                       "in one direction around the line")
    return out
