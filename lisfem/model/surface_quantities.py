"""Surface Evolver's named quantities on a triangulated surface: integrals over facets and edges
as energies, constraints (FIXED) or reported values (INFO_ONLY), stored in ``Surface.terms``.

A :class:`SurfaceQuantity` is the sum of its :class:`QuantityMethod` instances, Surface
Evolver's rule: ``Q = modulus * sum_m modulus_m * sum_(elements e) w_e I_m(e) + volconst``,
``w_e`` the element's orientation (+1, or -1 for ``name-`` on an element, for the orientable
methods) and ``I_m(e)`` the method's integral on it:

``facet_vector_integral``
    ``integral q . n dA``, the flux of the vector field ``q`` through the facet, ``n`` its unit
    normal by the right-hand rule of the loop (:func:`lisfem.model.facets.
    facet_vector_integral`); ``q = (0, 0, z)`` gives each facet's volume contribution, so
    over a closed surface the flux is the enclosed volume (divergence theorem).
``facet_scalar_integral``
    ``integral f dA`` (:func:`lisfem.model.facets.facet_scalar_integral`).
``edge_vector_integral``
    ``integral q . dl`` along the edge, tail to head (a constraint's ENERGY integrand is one).
``edge_scalar_integral``
    ``integral f ds`` (arclength).

Facet integrals use :func:`lisfem.model.facets.triangle_rule` exact to degree
``order`` (Surface Evolver's ``INTEGRAL_ORDER_2D``, default 6); edge integrals Gauss-Legendre
exact to ``order`` (``INTEGRAL_ORDER_1D``, default 3: 2 points).

Attachment (where a method applies): ``facets=None`` every facet (``GLOBAL``), else the
facets whose interface (``Surface.facet_interface``, a label every mesh operation carries to
the facets it makes) is a key of the mapping ``{interface name: orientation}``; ``edges=None``
every edge, else the edges that list a constraint named in ``{constraint name: orientation}``
(refinement gives both halves of an edge its constraints).

Kinds and signs: an ``energy`` quantity adds ``Q`` to the energy; a ``fixed`` one holds ``Q =
target`` as a constraint row, whose multiplier ``dE*/d target`` (energy per unit of the
quantity) is reported with the pressures under the quantity's name (Surface Evolver's
``name.pressure``: for a FIXED volume quantity it is the body's pressure, the same sign); an
``info_only`` one is evaluated for the reports only (:func:`values`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from lisfem.model import facets as F

__all__ = ["QuantityMethod", "SurfaceQuantity", "METHODS", "KINDS", "values", "method_values",
           "energy", "quantities"]

#: method -> element ("facet" or "edge") and integrand kind ("vector" or "scalar")
METHODS = {"facet_vector_integral": ("facet", "vector"),
           "facet_scalar_integral": ("facet", "scalar"),
           "edge_vector_integral": ("edge", "vector"),
           "edge_scalar_integral": ("edge", "scalar")}
KINDS = ("energy", "fixed", "info_only")

#: Surface Evolver 2.70's defaults (``print integral_order_2d``, ``integral_order_1d``)
DEFAULT_ORDER_2D = 6
DEFAULT_ORDER_1D = 3


@dataclass(frozen=True, eq=False)
class QuantityMethod:
    """One method instance of a quantity (module docstring).

    method     one of :data:`METHODS`
    integrand  ``f(x, y, z, xp)`` (scalar methods) or ``q(x, y, z, xp) -> (q1, q2, q3)``
               (vector methods), JAX-traceable (it is differentiated twice); ``xp`` the array
               module
    modulus    the instance's factor
    facets     None (every facet) or ``{interface name: orientation +-1}``
    edges      None (every edge) or ``{constraint name: orientation +-1}``
    order      the polynomial degree the rule integrates exactly (default: Surface Evolver's,
               6 on facets, 3 on edges)
    name       the instance's name (for reports), or ""
    """

    method: str
    integrand: Callable
    modulus: float = 1.0
    facets: Mapping | None = None
    edges: Mapping | None = None
    order: int | None = None
    name: str = ""

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"quantity method {self.method!r}: expected one of "
                             f"{', '.join(METHODS)}")
        if not np.isfinite(self.modulus):
            raise ValueError(f"quantity method {self.method!r}: the modulus is not finite")
        for what in ("facets", "edges"):
            m = getattr(self, what)
            if m is not None:
                object.__setattr__(self, what, dict(m))
                if any(s not in (1, -1) for s in m.values()):
                    raise ValueError(f"quantity method {self.method!r}: {what} orientations "
                                     f"must be +1 or -1")
        if self.order is None:
            object.__setattr__(self, "order", DEFAULT_ORDER_2D if self.element == "facet"
                               else DEFAULT_ORDER_1D)

    @property
    def element(self) -> str:
        return METHODS[self.method][0]

    @property
    def vector(self) -> bool:
        return METHODS[self.method][1] == "vector"

    @property
    def edge_points(self) -> int:
        """Gauss-Legendre points exact to :attr:`order` (edge methods)."""
        return max(1, -(-(int(self.order) + 1) // 2))

    def local(self, xp):
        """``I(p0, p1, p2)`` (facet) or ``I(q0, q1)`` (edge) with sign +1, in ``xp``."""
        g, order = self.integrand, int(self.order)
        if self.method == "facet_vector_integral":
            return lambda p0, p1, p2: F.facet_vector_integral(g, p0, p1, p2, order, xp=xp)
        if self.method == "facet_scalar_integral":
            return lambda p0, p1, p2: F.facet_scalar_integral(g, p0, p1, p2, order, xp=xp)
        pts = self.edge_points
        if self.method == "edge_vector_integral":
            return lambda q0, q1: F.edge_vector_integral(g, q0, q1, points=pts, xp=xp)
        return lambda q0, q1: F.edge_scalar_integral(g, q0, q1, points=pts, xp=xp)

    def weights(self, surface) -> np.ndarray:
        """Each facet's (or edge's) orientation in this instance, 0 where it does not apply:
        ``(F,)`` or ``(E,)``. Raises ValueError for an interface or constraint the surface
        does not have."""
        if self.element == "facet":
            if self.facets is None:
                return np.ones(surface.n_facets)
            w = np.zeros(surface.n_facets)
            names = tuple(surface.interface_names)
            for name, sign in self.facets.items():
                if name not in names:
                    raise ValueError(f"quantity method {self.method!r}: the surface has no "
                                     f"interface {name!r}")
                w[np.asarray(surface.facet_interface) == names.index(name)] += sign
            return w
        if self.edges is None:
            return np.ones(surface.n_edges)
        w = np.zeros(surface.n_edges)
        cnames = [c.name for c in surface.constraints]
        for name, sign in self.edges.items():
            if name not in cnames:
                raise ValueError(f"quantity method {self.method!r}: the surface has no "
                                 f"constraint {name!r}")
            k = cnames.index(name)
            w[np.array([k in cs for cs in surface.edge_constraints], bool)] += sign
        return w


@dataclass(frozen=True, eq=False)
class SurfaceQuantity:
    """A named quantity (module docstring): ``kind`` one of :data:`KINDS`; ``target`` the
    value a ``fixed`` one holds; its multiplier (``dE*/d target``) is reported under ``name``
    with the pressures."""

    name: str
    kind: str
    methods: tuple
    target: float | None = None
    modulus: float = 1.0
    volconst: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "methods", tuple(self.methods))
        if self.kind not in KINDS:
            raise ValueError(f"quantity {self.name!r}: kind must be one of {KINDS}, got "
                             f"{self.kind!r}")
        if not self.methods or not all(isinstance(m, QuantityMethod) for m in self.methods):
            raise ValueError(f"quantity {self.name!r}: needs one or more QuantityMethod")
        if self.kind == "fixed" and (self.target is None or not np.isfinite(self.target)):
            raise ValueError(f"quantity {self.name!r}: a fixed quantity needs a finite target")
        if not (np.isfinite(self.modulus) and np.isfinite(self.volconst)):
            raise ValueError(f"quantity {self.name!r}: modulus and volconst must be finite")

    @property
    def is_row(self) -> bool:
        """A constraint row (FIXED, with a nonzero modulus)."""
        return self.kind == "fixed"

    @property
    def in_energy(self) -> bool:
        return self.kind == "energy"

    def value(self, surface) -> float:
        """``Q`` at the surface's coordinates (NumPy)."""
        return float(self.modulus * sum(m.modulus * float(v.sum()) for m, v in
                                        zip(self.methods, method_values(self, surface)))
                     + self.volconst)


def method_values(q: SurfaceQuantity, surface) -> list:
    """Per method of ``q``: the oriented integral on every facet or edge, ``(F,)`` or ``(E,)``
    (0 where it does not apply; NumPy). Raises ValueError naming the quantity and the element
    (0-based) where an integral is not finite."""
    out = []
    p = surface.vertices[surface.facet_vertices]
    e = surface.edges
    for m in q.methods:
        w = m.weights(surface)
        on = np.flatnonzero(w != 0)
        vals = np.zeros(len(w))
        if len(on):
            with np.errstate(all="ignore"):
                if m.element == "facet":
                    vals[on] = w[on] * m.local(np)(p[on, 0], p[on, 1], p[on, 2])
                else:
                    vals[on] = w[on] * m.local(np)(surface.vertices[e[on, 0]],
                                                   surface.vertices[e[on, 1]])
        bad = np.flatnonzero(~np.isfinite(vals))
        if len(bad):
            raise ValueError(f"quantity {q.name}: its {m.method} integrand is not finite on "
                             f"{m.element} {int(bad[0])}")
        out.append(vals)
    return out


def quantities(surface) -> tuple:
    """The :class:`SurfaceQuantity` terms of ``surface.terms``."""
    return tuple(t for t in getattr(surface, "terms", ()) if isinstance(t, SurfaceQuantity))


def values(surface) -> dict:
    """``{name: Q}`` of every quantity of the surface (NumPy)."""
    return {q.name: q.value(surface) for q in quantities(surface)}


def energy(surface) -> float:
    """The ENERGY quantities' part of the energy (NumPy)."""
    return float(sum(q.value(surface) for q in quantities(surface) if q.in_energy))
