"""Named parameters as kernel inputs: the laws that turn a scene's parameters into the
coefficients of its terms, and the derivatives of the KKT residual with respect to them.

A scene carries ``parameters`` (name -> float, e.g. ``theta_o`` in radians or
``droplet_volume``) and ``laws`` (coefficient address -> function). A law is called as
``law(p, xp)``: ``p`` maps every parameter name to a scalar, ``xp`` is ``numpy`` or
``jax.numpy``; it must be traceable by JAX (arithmetic and ``xp`` functions only). Addresses:

==========================  ================================================================
``tension/<interface>``     the line tension of every edge of that interface
``weights/<point term>``    the weights of a :class:`~lisfem.model.builtin_terms.PointTerm` (a scalar is
                            broadcast to its vertices)
``target/<name>``           a body's target volume, or a constraint term's target
``pressure/<body>``         a body's prescribed pressure
``density/<body>``          a body's density
``gravity``                 the gravitational acceleration
``modulus/<term>``          a generic term's coefficient (:mod:`lisfem.model.terms`)
==========================  ================================================================

Every term's value is linear in its coefficients, and the coefficients are runtime arguments
of the compiled kernels (:mod:`lisfem.assembly.problem`): :func:`with_parameters` returns the same mesh
with new coefficients, and solving it compiles nothing new. :func:`coefficient_jacobian` is
``jax.jacfwd`` of the laws (exact); :func:`lisfem.solver.parameter_derivatives.kkt_parameter_derivatives`
combines it with the assembly into the partial derivatives of the solver's KKT residual, the input of implicit
differentiation. A builder sets both the coefficients and the laws (so a scene as built needs
no evaluation); the datafile reader wires a file's PARAMETERs the same way (the laws then
evaluate the file's expressions).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Mapping, Sequence

import numpy as np

KINDS = ("tension", "weights", "target", "pressure", "density", "gravity", "modulus")

__all__ = ["KINDS", "check_laws", "coefficients", "apply_coefficients", "with_parameters",
           "coefficient_jacobian"]


def split(address: str) -> tuple:
    """``"tension/wg"`` -> ``("tension", "wg")``; ``"gravity"`` -> ``("gravity", "")``."""
    kind, _, name = address.partition("/")
    return kind, name


def _owners(scene) -> set:
    """The coefficient addresses a law may set in ``scene``: every term's
    :attr:`~lisfem.model.terms.Term.coefficient_names` (:meth:`lisfem.model.scene.Scene.physics`)."""
    return {a for t in scene.physics().terms for a in t.coefficient_names}


def check_laws(scene) -> None:
    """Raise ``ValueError`` naming a law whose address names nothing in ``scene``, or a
    parameter that is not a finite number."""
    for k, v in scene.parameters.items():
        if not isinstance(k, str) or not np.isfinite(v):
            raise ValueError(f"parameter {k!r} = {v!r}: parameters are named finite numbers")
    if not scene.laws:
        return
    owners = _owners(scene)
    for address, law in scene.laws.items():
        kind, name = split(address)
        if kind not in KINDS:
            raise ValueError(f"law {address!r}: unknown coefficient kind {kind!r}; expected one "
                             f"of {KINDS}")
        if address not in owners:
            raise ValueError(f"law {address!r}: the scene has no {kind} named {name!r}")
        if not callable(law):
            raise ValueError(f"law {address!r} is not a function of the parameters")


def coefficients(scene, parameters: Mapping | None = None, xp=np) -> dict:
    """address -> the law's value at ``parameters`` (default the scene's; a partial mapping
    overrides the scene's values by name)."""
    p = dict(scene.parameters)
    if parameters:
        unknown = set(parameters) - set(p)
        if unknown:
            raise KeyError(f"unknown parameters {sorted(unknown)}; the scene declares "
                           f"{sorted(p)}")
        p.update(parameters)
    return {a: law(p, xp) for a, law in scene.laws.items()}


def apply_coefficients(scene, values: Mapping):
    """The scene with the coefficients ``values`` (address -> value) set in the terms that own
    them (:meth:`lisfem.model.terms.Physics.with_coefficients`)."""
    return scene.with_physics(scene.physics().with_coefficients(values))


def with_parameters(scene, **values):
    """The same mesh and state with the named parameters changed and every coefficient
    re-evaluated by its law. ``metadata`` entries named like a parameter (builders record
    their arguments there) are updated too, or by ``metadata["parameter_metadata"](p)`` where
    the scene has that function (a datafile's PARAMETERs in degrees, its metadata in radians)."""
    unknown = set(values) - set(scene.parameters)
    if unknown:
        raise KeyError(f"unknown parameters {sorted(unknown)}; the scene declares "
                       f"{sorted(scene.parameters)}")
    p = dict(scene.parameters, **{k: float(v) for k, v in values.items()})
    out = apply_coefficients(scene, {a: np.asarray(v, dtype=float)
                                     for a, v in coefficients(scene, p).items()})
    meta = dict(scene.metadata)
    if callable(meta.get("parameter_metadata")):     # e.g. a datafile's degrees -> radians
        meta.update(meta["parameter_metadata"](p))
    else:
        meta.update({k: v for k, v in p.items() if k in meta})
    return replace(out, parameters=p, metadata=meta)


def coefficient_jacobian(scene, names: Sequence[str]) -> dict:
    """address -> ``d coefficient / d parameters``, shape ``coefficient.shape + (len(names),)``,
    exact (``jax.jacfwd`` of the laws at the scene's parameters).

    One compiled program (:func:`lisfem.runtime.kernels.run_program`), shared by the scenes of
    one builder and loaded from disk by a later process: keyed by the laws' code and closure
    values (:func:`~lisfem.runtime.kernels.function_identity`) when they are lisfem's own (the
    builders' and the datafile reader's: no tracing at all once compiled), else by the program
    they lower to,
    not the laws run eagerly operation by operation (one small compilation per operation in
    every process, and JAX's dispatch per operation in every call)."""
    from lisfem.runtime.kernels import function_identity, jax, jnp, run_program
    names = list(names)
    unknown = set(names) - set(scene.parameters)
    if unknown:
        raise KeyError(f"unknown parameters {sorted(unknown)}; the scene declares "
                       f"{sorted(scene.parameters)}")
    keys = list(scene.parameters)
    laws_ = dict(scene.laws)
    at = [keys.index(n) for n in names]

    def jacobian(values):
        base = {k: values[i] for i, k in enumerate(keys)}

        def laws(vec):
            p = dict(base)
            p.update({n: vec[i] for i, n in enumerate(names)})
            return {a: jnp.asarray(law(p, jnp), dtype=jnp.float64) for a, law in laws_.items()}

        return jax.jacfwd(laws)(values[jnp.asarray(at, dtype=int)])

    values = np.array([float(scene.parameters[k]) for k in keys], dtype=float)
    idents = [(a, *function_identity(law)) for a, law in laws_.items()]
    ident = (None if any(i is None for _, i, _ in idents)
             else (tuple((a, i) for a, i, _ in idents), tuple(keys), tuple(names)))
    stable = ident is not None and all(inside for _, _, inside in idents)
    jac = run_program(jacobian, values, label="coefficient_jacobian", identity=ident,
                      stable=stable)
    return {a: np.asarray(v) for a, v in jac.items()}
