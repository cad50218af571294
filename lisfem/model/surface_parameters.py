"""Named parameters of a triangulated surface: the laws that turn ``Surface.parameters`` into
its coefficients, the same mesh at other values, and the surface of the coefficients'
derivatives (the input of exact sensitivities, :mod:`lisfem.solver.surface_sensitivity`).

The surface model's counterpart of :mod:`lisfem.model.parameters` (a
:class:`~lisfem.model.surface.Surface` has no ``physics()``: its coefficients are arrays and
closures of its own). ``Surface.laws`` maps a coefficient address to a law of the parameters
``p`` (name -> scalar); every law must be traceable by JAX (arithmetic and ``xp`` functions):

==========================  ================================================================
``tension/<interface>``     ``law(p, xp)``: the tension of every facet of that interface
``target/<name>``           ``law(p, xp)``: a body's target volume, or a
                            :class:`~lisfem.model.surface_centroid.SurfaceCentroid`'s target
``density/<body>``          ``law(p, xp)``: a body's density
``pressure/<body>``         ``law(p, xp)``: a body's prescribed pressure
``gravity``                 ``law(p, xp)``: Surface Evolver's ``gravity_constant`` G
``weight/<potential>``      ``law(p, xp)``: a :class:`~lisfem.model.surface_centroid.
                            SurfacePotential`'s weight
``energy/<constraint>``     ``law(p, x, y, z, xp) -> (w1, w2, w3)``: the constraint's ENERGY
                            integrand (any smooth dependence on ``p``, e.g. a contact
                            energy ``tension cos(theta) y``)
==========================  ================================================================

The energy is linear in every one of these coefficients (facet tension times area, ``G density
integral z dV``, ``-P V``, ``integral w . dl``, ``weight integral x dV``), so the energy of the
same mesh with each coefficient replaced by its derivative in one parameter
(:func:`derivative_surface`; the laws differentiated by ``jax.jvp``, the integrand's
derivative a JAX function of ``x`` too) is the exact explicit derivative ``dE/dp`` at a fixed
state, and its gradient is ``d(grad E)/dp``. Level-set formulas, CONTENT integrands, VOLCONSTs,
fixed vertices and the CONVEX gap constant take no laws: a SOAPFILM file's PARAMETER there is
differentiated from the file re-read at ``p +/- h`` (:func:`with_data_of` puts its data on a
mesh, :func:`lisfem.mesh.fixed_vertices.with_fixed_vertices_of` its fixed vertices;
:func:`lisfem.solver.surface_sensitivity.interim_sensitivities`).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Mapping

import numpy as np

__all__ = ["SCALAR_KINDS", "FIELD_KINDS", "check_laws", "with_parameters", "derivative_surface",
           "coefficient_rates", "with_data_of"]

#: coefficient kinds whose law is ``law(p, xp)`` (a scalar)
SCALAR_KINDS = ("tension", "target", "density", "pressure", "gravity", "weight")
#: coefficient kinds whose law is ``law(p, x, y, z, xp)`` (a vector field)
FIELD_KINDS = ("energy",)


def _split(address: str) -> tuple:
    kind, _, name = address.partition("/")
    return kind, name


def check_laws(surface) -> None:
    """Raise ``ValueError`` naming a law whose address names nothing in ``surface``, an unknown
    kind, or a parameter that is not a finite number."""
    from lisfem.model.surface_centroid import SurfaceCentroid, SurfacePotential
    for k, v in surface.parameters.items():
        if not isinstance(k, str) or not np.isfinite(v):
            raise ValueError(f"parameter {k!r} = {v!r}: parameters are named finite numbers")
    bodies = {b.name for b in surface.bodies}
    cents = {t.name for t in surface.terms if isinstance(t, SurfaceCentroid)}
    pots = {t.name for t in surface.terms if isinstance(t, SurfacePotential)}
    names = {"tension": set(surface.interface_names), "target": bodies | cents,
             "density": bodies, "pressure": {b.name for b in surface.bodies
                                             if b.pressure is not None},
             "gravity": {""}, "weight": pots,
             "energy": {c.name for c in surface.constraints if c.energy is not None}}
    for address, law in (surface.laws or {}).items():
        kind, name = _split(address)
        if kind not in names:
            raise ValueError(f"surface law {address!r}: unknown coefficient kind {kind!r}; "
                             f"expected one of {SCALAR_KINDS + FIELD_KINDS}")
        if name not in names[kind]:
            raise ValueError(f"surface law {address!r}: the surface has no {kind} named "
                             f"{name!r}")
        if not callable(law):
            raise ValueError(f"surface law {address!r} is not a function of the parameters")


class _Field:
    """A field law bound to parameter values: ``(x, y, z, xp) -> law(p, x, y, z, xp)``."""

    def __init__(self, law, p):
        self.law, self.p = law, dict(p)

    def __call__(self, x, y, z, xp):
        return self.law(self.p, x, y, z, xp)


class _FieldRate:
    """The derivative in parameter ``name`` of a field law at ``p``, as a field (``jax.jvp``
    in the parameter; exact, traceable under the assembly's ``jit``)."""

    def __init__(self, law, p, name):
        self.law, self.p, self.name = law, dict(p), name

    def __call__(self, x, y, z, xp):
        from lisfem.runtime.kernels import jax, jnp

        def f(t):
            q = dict(self.p)
            q[self.name] = t
            return tuple(jnp.asarray(w, dtype=jnp.float64) + 0.0 * x
                         for w in self.law(q, x, y, z, jnp))

        return jax.jvp(f, (jnp.float64(self.p[self.name]),), (jnp.float64(1.0),))[1]


def _scalar_rate(law, p, name) -> float:
    from lisfem.runtime.kernels import jax, jnp

    def f(t):
        q = dict(p)
        q[name] = t
        return jnp.asarray(law(q, jnp), dtype=jnp.float64)

    return float(jax.jvp(f, (jnp.float64(p[name]),), (jnp.float64(1.0),))[1])


def _apply(surface, scalars: Mapping, fields: Mapping, *, rates: bool = False):
    """The surface with the coefficients ``scalars`` (address -> float) and the ENERGY
    integrands ``fields`` (constraint name -> field) set; ``rates``: the derivative surface
    (every coefficient without an entry is 0, gravity 1 with the densities ``d(G rho)/dp``,
    no gap energies)."""
    from lisfem.model.surface_centroid import SurfaceCentroid, SurfacePotential
    s = surface
    tension = np.zeros(s.n_facets) if rates else np.array(s.facet_tension, dtype=float)
    for k, name in enumerate(s.interface_names):
        if f"tension/{name}" in scalars:
            tension[np.asarray(s.facet_interface) == k] = scalars[f"tension/{name}"]
    G = float(scalars.get("gravity", s.gravity if not rates else 0.0))
    bodies = []
    for b in s.bodies:
        target = scalars.get(f"target/{b.name}", b.target)
        if rates:
            # d(G rho)/dp = dG rho + G drho: the derivative surface's gravity is 1
            dens = (G * b.density + s.gravity * scalars.get(f"density/{b.name}", 0.0))
            pres = None if b.pressure is None else float(scalars.get(f"pressure/{b.name}", 0.0))
        else:
            dens = float(scalars.get(f"density/{b.name}", b.density))
            pres = b.pressure if b.pressure is None else float(
                scalars.get(f"pressure/{b.name}", b.pressure))
        bodies.append(replace(b, target=None if target is None else float(target),
                              density=float(dens), pressure=pres))
    cons = []
    for c in s.constraints:
        if c.name in fields:
            cons.append(replace(c, energy=fields[c.name], convex=False if rates else c.convex))
        elif rates:
            cons.append(replace(c, energy=None, convex=False))
        else:
            cons.append(c)
    terms = []
    for t in s.terms:
        if isinstance(t, SurfacePotential):
            w = scalars.get(f"weight/{t.name}", 0.0 if rates else t.weight)
            terms.append(replace(t, weight=float(w)))
        elif isinstance(t, SurfaceCentroid) and f"target/{t.name}" in scalars:
            terms.append(replace(t, target=float(scalars[f"target/{t.name}"])))
        else:
            terms.append(t)
    gravity = (1.0 if any(b.density for b in bodies) else 0.0) if rates else G
    return replace(s, facet_tension=tension, bodies=tuple(bodies), constraints=tuple(cons),
                   terms=tuple(terms), gravity=gravity)


def with_parameters(surface, **values):
    """The same mesh and state with the named parameters changed and every coefficient that
    has a law re-evaluated (``metadata`` entries named like a parameter are updated too). The
    builder's continuation stages (``metadata["continuation"]``, a path from its crude start
    to its own values) no longer lead to the new values and are dropped: the surface is a
    warm start from its own state. Raises ``KeyError`` for a parameter the surface does not
    declare."""
    import numpy as xp
    unknown = set(values) - set(surface.parameters)
    if unknown:
        raise KeyError(f"unknown parameters {sorted(unknown)}; the surface declares "
                       f"{sorted(surface.parameters)}")
    check_laws(surface)
    p = dict(surface.parameters, **{k: float(v) for k, v in values.items()})
    scalars, fields = {}, {}
    for address, law in (surface.laws or {}).items():
        kind, name = _split(address)
        if kind in FIELD_KINDS:
            fields[name] = _Field(law, p)
        else:
            scalars[address] = float(law(p, xp))
    out = _apply(surface, scalars, fields)
    meta = {k: v for k, v in surface.metadata.items() if k != "continuation"}
    meta.update({k: v for k, v in p.items() if k in meta})
    return replace(out, parameters=p, metadata=meta)


def coefficient_rates(surface, name: str) -> tuple:
    """``(scalars, fields)``: the derivative in parameter ``name`` of every scalar coefficient
    (address -> float) and every ENERGY integrand (constraint name -> field), at the surface's
    parameters (``jax.jvp`` of the laws: exact)."""
    if name not in surface.parameters:
        raise KeyError(f"unknown parameter {name!r}; the surface declares "
                       f"{sorted(surface.parameters)}")
    check_laws(surface)
    p = {k: float(v) for k, v in surface.parameters.items()}
    scalars, fields = {}, {}
    for address, law in (surface.laws or {}).items():
        kind, cname = _split(address)
        if kind in FIELD_KINDS:
            fields[cname] = _FieldRate(law, p, name)
        else:
            scalars[address] = _scalar_rate(law, p, name)
    return scalars, fields


def derivative_surface(surface, name: str):
    """``(D, target_rates)``: the same mesh and state with every coefficient replaced by its
    derivative in parameter ``name`` (module docstring: the energy of ``D`` at any state is
    the exact ``dE/dp`` there, its gradient ``d(grad E)/dp``), and ``d target/dp`` by body or
    centroid name (the rows' derivatives). Coefficients without a law have derivative 0."""
    scalars, fields = coefficient_rates(surface, name)
    rates = {a[len("target/"):]: v for a, v in scalars.items() if a.startswith("target/")}
    return _apply(surface, scalars, fields, rates=True), rates


def with_data_of(base, fresh, reference=None):
    """``base``'s mesh and state with ``fresh``'s physical data (a sweep's next point on the
    previous point's mesh, when the surfaces have no laws: a SOAPFILM file re-read at the new
    PARAMETER values), or None where the data cannot be mapped: other constraint, body,
    interface or term names, or (on another number of facets) a facet tension that varies
    within an interface of ``fresh``.
    Taken from ``fresh``: the constraints (formulas and integrands), the bodies' targets,
    densities and prescribed pressures, the facet tensions (facet by facet on a mesh of as many
    facets, such as a file's mesh with edges flipped; else the tension of each interface),
    gravity, the terms' targets and weights, the parameters and laws, and the metadata entries of the data
    (``body_volconst``, ``gap_constant``, those named like a parameter). ``reference``: the
    surface ``base``'s data came from (e.g. the file at the solution's values), on ``fresh``'s
    facets: where ``fresh``'s facet tensions equal its, ``base``'s are kept (a refined mesh
    whose interface holds several tensions, when the parameter changes none)."""
    if (len(base.constraints) != len(fresh.constraints)
            or any(a.name != b.name or a.side != b.side
                   for a, b in zip(base.constraints, fresh.constraints))
            or [b.name for b in base.bodies] != [b.name for b in fresh.bodies]
            or tuple(base.interface_names) != tuple(fresh.interface_names)
            or [t.name for t in base.terms] != [t.name for t in fresh.terms]):
        return None
    tension = np.array(base.facet_tension, dtype=float)
    ft, fi = np.asarray(fresh.facet_tension, float), np.asarray(fresh.facet_interface)
    same_facets = base.n_facets == fresh.n_facets and np.array_equal(
        np.asarray(base.facet_interface), fi)
    unchanged = (reference is not None and reference.n_facets == fresh.n_facets
                 and np.array_equal(np.asarray(reference.facet_tension, float), ft))
    for k in range(0 if same_facets or unchanged else len(fresh.interface_names)):
        t = ft[fi == k]
        if len(t) and np.ptp(t) > 1e-14 * max(float(np.max(np.abs(t))), 1e-300):
            return None
        if len(t):
            tension[np.asarray(base.facet_interface) == k] = t[0]
    if same_facets and not unchanged:   # the same facets (a file's mesh, flipped): by facet
        tension = ft.copy()
    bodies = tuple(replace(b, target=f.target, density=f.density, pressure=f.pressure)
                   for b, f in zip(base.bodies, fresh.bodies))
    meta = {k: v for k, v in base.metadata.items() if k != "continuation"}
    for k in ("body_volconst", "gap_constant", *fresh.parameters):
        if k in fresh.metadata:
            meta[k] = fresh.metadata[k]
    return replace(base, facet_tension=tension, bodies=bodies,
                   constraints=tuple(fresh.constraints), gravity=float(fresh.gravity),
                   terms=tuple(fresh.terms), parameters=dict(fresh.parameters),
                   laws=dict(fresh.laws or {}), metadata=meta)

