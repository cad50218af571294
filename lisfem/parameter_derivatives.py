"""The partial derivatives of the solver's KKT residual with respect to a scene's named
parameters, at a fixed state and fixed multipliers: the input of implicit differentiation
(sensitivities, fits). The laws (:mod:`lisfem.parameters`) are differentiated by
``jax.jacfwd``; the assembly (:meth:`lisfem.assembly.Problem.coefficient_derivative`) turns the
coefficients' derivatives into the residual's, with the same compiled kernels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from lisfem.assembly import Problem
from lisfem.parameters import coefficient_jacobian

__all__ = ["ParameterDerivatives", "kkt_parameter_derivatives"]


@dataclass(frozen=True)
class ParameterDerivatives:
    """Partial derivatives of the KKT residual with respect to named parameters, at a fixed
    state and fixed multipliers, in the solver's packed variables (:class:`lisfem.assembly.
    Problem`: ``X = pack(state)``).

    The residual is ``r = (grad_X L, V - V0, g)`` with the Lagrangian
    ``L = E - sum_b nu_b (V_b - V0_b) - sum_k mu_k g_k`` (:mod:`lisfem.assembly`).

    names         the parameters, in column order
    d_gradient    ``(n, k)``: d(grad_X L)/dp (energy gradient and multiplier terms)
    d_constraints ``(B, k)``: d(V_b - V0_b)/dp for the global constraints, in the order of
                  ``constraint_names`` (the Problem's ``body_names``)
    d_levelsets   ``(m, k)``: d g/dp of the level-set rows (zero: level sets take no
                  coefficients)
    """

    names: tuple
    d_gradient: np.ndarray
    d_constraints: np.ndarray
    d_levelsets: np.ndarray
    constraint_names: tuple


def kkt_parameter_derivatives(scene, names: Sequence[str], *, pressures: Mapping | None = None,
                              problem=None) -> ParameterDerivatives:
    """``d r / d p`` of the KKT residual at ``scene``'s state and the multipliers
    ``pressures`` (name -> value, as in ``Solution.pressures``; missing ones are 0) for the
    parameters ``names`` (see :class:`ParameterDerivatives`). Exact: the laws are
    differentiated by ``jax.jacfwd`` and every term is linear in its coefficients, so the
    assembly evaluated with the coefficients' derivatives in place of their values is the
    derivative (the same compiled kernels). ``problem``: a :class:`lisfem.assembly.Problem` of
    this scene's topology to reuse."""
    prob = problem if problem is not None else Problem(scene)
    names = tuple(names)
    jac = coefficient_jacobian(scene, names)
    press = dict(pressures or {})
    nu = np.array([float(press.get(b, 0.0)) for b in prob.body_names])
    cols_g, cols_c = [], []
    for j in range(len(names)):
        dc = {a: v[..., j] for a, v in jac.items()}
        g, c = prob.coefficient_derivative(scene.state, nu, dc)
        cols_g.append(g)
        cols_c.append(c)
    k = len(names)
    return ParameterDerivatives(
        names=names, d_gradient=np.column_stack(cols_g) if k else np.zeros((prob.n, 0)),
        d_constraints=np.column_stack(cols_c) if k else np.zeros((len(prob.body_names), 0)),
        d_levelsets=np.zeros((prob.m, k)), constraint_names=prob.body_names)
