"""The partial derivatives of the solver's KKT residual with respect to a scene's named
parameters, at a fixed state and fixed multipliers: the input of implicit differentiation
(sensitivities, fits). The laws (:mod:`lisfem.model.parameters`) are differentiated by
``jax.jacfwd``; the assembly (:func:`coefficient_derivative`) turns the
coefficients' derivatives into the residual's, with the same compiled kernels.
"""

from __future__ import annotations

import itertools

from dataclasses import dataclass, replace
from typing import Mapping, Sequence

import numpy as np

from lisfem.assembly.problem import Problem
from lisfem.model.parameters import coefficient_jacobian, split

__all__ = ["ParameterDerivatives", "kkt_parameter_derivatives", "coefficient_derivative"]


@dataclass(frozen=True)
class ParameterDerivatives:
    """Partial derivatives of the KKT residual with respect to named parameters, at a fixed
    state and fixed multipliers, in the solver's packed variables (:class:`lisfem.assembly.problem.
    Problem`: ``X = pack(state)``).

    The residual is ``r = (grad_X L, V - V0, g)`` with the Lagrangian
    ``L = E - sum_b nu_b (V_b - V0_b) - sum_k mu_k g_k`` (:mod:`lisfem.assembly.problem`).

    names         the parameters, in column order
    d_gradient    ``(n, k)``: d(grad_X L)/dp (energy gradient and multiplier terms)
    d_constraints ``(B, k)``: d(V_b - V0_b)/dp for the global constraints, in the order of
                  ``constraint_names`` (the Problem's ``body_names``)
    d_levelsets   ``(m, k)``: d g/dp of the level-set rows (zero: level sets take no
                  coefficients)
    d_energy      ``(k,)``: dE/dp at the fixed state (the energy alone, no multiplier terms)
    """

    names: tuple
    d_gradient: np.ndarray
    d_constraints: np.ndarray
    d_levelsets: np.ndarray
    constraint_names: tuple
    d_energy: np.ndarray = None


def kkt_parameter_derivatives(scene, names: Sequence[str], *, pressures: Mapping | None = None,
                              problem=None, jacobian: Mapping | None = None
                              ) -> ParameterDerivatives:
    """``d r / d p`` of the KKT residual at ``scene``'s state and the multipliers
    ``pressures`` (name -> value, as in ``Solution.pressures``; missing ones are 0) for the
    parameters ``names`` (see :class:`ParameterDerivatives`). Exact: the laws are
    differentiated by ``jax.jacfwd`` and every term is linear in its coefficients, so the
    assembly evaluated with the coefficients' derivatives in place of their values is the
    derivative (the same compiled kernels). ``problem``: a :class:`lisfem.assembly.problem.Problem` of
    this scene's topology to reuse; ``jacobian``: :func:`lisfem.model.parameters.
    coefficient_jacobian` of this scene in ``names``, if the caller has it."""
    prob = problem if problem is not None else Problem(scene)
    names = tuple(names)
    jac = jacobian if jacobian is not None else coefficient_jacobian(scene, names)
    press = dict(pressures or {})
    nu = np.array([float(press.get(b, 0.0)) for b in prob.body_names])
    cols_g, cols_c, d_e = [], [], []
    for j in range(len(names)):
        dc = {a: v[..., j] for a, v in jac.items()}
        g, c, e = coefficient_derivative(prob, scene.state, nu, dc, with_energy=True)
        cols_g.append(g)
        cols_c.append(c)
        d_e.append(e)
    k = len(names)
    return ParameterDerivatives(
        names=names, d_gradient=np.column_stack(cols_g) if k else np.zeros((prob.n, 0)),
        d_constraints=np.column_stack(cols_c) if k else np.zeros((len(prob.body_names), 0)),
        d_levelsets=np.zeros((prob.m, k)), constraint_names=prob.body_names,
        d_energy=np.array(d_e, dtype=float))


def coefficient_derivative(prob, coords, nu_b, dcoef, with_energy: bool = False):
    """For a :class:`lisfem.assembly.problem.Problem` ``prob`` (its index maps and compiled kernels):
    ``(d grad_X L, d(V - V0))`` at ``coords`` and fixed multipliers ``nu_b`` (of the
    global constraints, ``body_names`` order) when the coefficients move by ``dcoef``
    (address -> derivative, :mod:`lisfem.model.parameters`; level-set multipliers do not
    enter: level sets take no coefficients). Every term is linear in its coefficients, so
    this is the kernels evaluated with the derivatives in place of the coefficients (the
    products, gravity times a density and a prescribed pressure times a content, by the
    product rule). ``with_energy``: a third item, ``dE/dp`` of the energy at ``coords`` (as
    :meth:`~lisfem.assembly.problem.Problem.values` counts it: edge terms, energy point terms
    and integrals, minus each prescribed pressure times its body's content)."""
    scene, n = prob.scene, prob.n_coord     # coordinate dofs: T^T maps them to the unknowns
    nu_all = prob.all_multipliers(np.asarray(nu_b, dtype=float))
    nbodies = prob.incidence.shape[1]
    d_tension = np.zeros(prob.ne_pad)
    d_grav = 0.0
    d_dens = np.zeros(nbodies)
    d_press = np.zeros(len(prob.all_body_names))
    d_target = np.zeros(len(prob.all_body_names))
    d_weights, d_modulus = {}, {}
    for address, value in dcoef.items():
        kind, name = split(address)
        if kind == "tension":
            k = scene.interface_names.index(name)
            d_tension[: scene.n_edges][scene.edge_interface == k] = float(value)
        elif kind == "gravity":
            d_grav = float(value)
        elif kind == "density":
            d_dens[prob.all_body_names.index(name)] = float(value)
        elif kind == "pressure":
            d_press[prob.all_body_names.index(name)] = float(value)
        elif kind == "target":
            d_target[prob.all_body_names.index(name)] = float(value)
        elif kind == "weights":
            d_weights[name] = np.asarray(value, dtype=float)
        elif kind == "modulus":
            d_modulus[name] = float(value)
    dens = np.array([b.density for b in scene.bodies]) if nbodies else np.zeros(0)
    d_wg = (prob.incidence @ (d_grav * dens + scene.gravity * d_dens) if nbodies
            else np.zeros(prob.ne_pad))
    grad = np.zeros(n)
    dvol = np.zeros(len(prob.all_body_names))
    d_energy = 0.0
    if np.any(d_tension) or np.any(d_wg):
        d_energy, g = prob.edge_energy_gradient(coords, d_tension, d_wg, with_value=True)
        grad += g
    if np.any(d_press):     # -P V of prescribed-pressure bodies: -dP grad V
        grad -= d_press @ _volume_jacobians(prob, prob.state(coords))
        if with_energy:
            d_energy -= float(d_press @ prob.values(coords, all_bodies=True)[1])
    # point terms, then edge integrals (the order of the sums as before): an energy term
    # (index < 0) adds its gradient; a constraint's adds its value and its multiplier's term
    for idx, f, g in itertools.chain(prob.point_terms_with_weights(coords, d_weights),
                                     prob.edge_integrals_with_moduli(coords, d_modulus)):
        if idx < 0:
            grad += g
            d_energy += float(f)
        else:
            dvol[idx] += f
            grad -= nu_all[idx] * g
    cb = prob.constrained
    if prob.n_coord != prob.n:            # boundary-curve vertices (lisfem.model.boundary)
        grad = prob.coordinate_jacobian(coords).T @ grad
    if with_energy:
        d_energy -= float(prob.fixed_pressure @ dvol)     # -P dV of prescribed-pressure bodies
        return grad, dvol[cb] - d_target[cb], d_energy
    return grad, dvol[cb] - d_target[cb]

def _volume_jacobians(prob, coords):
    """``(all global constraints, n)``: every global constraint's gradient at ``coords``
    (prescribed-pressure bodies too: from the same scene with their pressures dropped)."""
    lin = prob.linearize(coords, np.zeros(len(prob.body_names)), np.zeros(prob.m))
    vjac_all = np.zeros((len(prob.all_body_names), prob.n))
    vjac_all[prob.constrained] = lin.volume_jac
    # prescribed-pressure bodies: their volume gradients, from a Problem without pressures
    free = [j for j in range(len(prob.all_body_names)) if j not in set(prob.constrained)]
    if free:
        sc = prob.scene
        # (their pressure laws go too: a law must name a coefficient the scene has)
        alt = Problem(replace(sc, bodies=tuple(replace(b, pressure=None) for b in sc.bodies),
                              laws={a: law for a, law in (sc.laws or {}).items()
                                    if not a.startswith("pressure/")}))
        lin2 = alt.linearize(coords, np.zeros(len(alt.body_names)), np.zeros(alt.m))
        for j in free:
            vjac_all[j] = lin2.volume_jac[alt.body_names.index(prob.all_body_names[j])]
    return vjac_all
