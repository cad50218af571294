"""The paper's closed forms for the apparent contact angle of a droplet on a liquid-infused surface.

Pure NumPy (no JAX: this module must import fast). Every function broadcasts over NumPy arrays
and returns NumPy floats/arrays; angles are in radians. Equation numbers follow the label map of
docs/paper-corrections.md (Eq. 1 ``eq:Young``, Eq. 2 ``eq:cosqappvm``, Eq. 3 ``eq:cosqCB``, Eq. 4
``eq:fullsolutiongeom``, Eq. 5 ``eq:neumann``, Eq. 6 ``eq:rratio``, Eq. 11 ``eq:geometric``,
Eq. 12 ``eq:fullsolution``, Eq. 13 ``eq:cosqappFS``, Eq. 14 ``eq:geometrictheta``, Eq. 17
``eq:xi``, ``eq:secondorder1/2`` for Lambda_1/Lambda_2).

Conventions
    Phases: droplet ``w``, lubricant (oil) ``o``, gas ``g``. Neumann angles ``theta_o``,
    ``theta_w``, ``theta_g`` are the angles occupied by each phase at the oil-droplet-gas triple
    point; each lies in ``(0, pi)`` and they sum to ``2 pi`` (checked by
    :func:`validate_neumann`).
    ``pressure_ratio = -dP_wg/dP_og >= 0`` (``dP_og < 0`` for a concave ridge), with
    Surface Evolver's pressures ``dP_wg`` (droplet) and ``dP_og`` (oil) relative to the gas.
    ``alpha = 1`` in 2D, ``alpha = 2`` in 3D (axisymmetric); other positive values are accepted.
    Tensions: only ratios enter the angle formulas; wherever a scale is needed ``gamma_wg = 1``
    unless given.
    ``theta_ow_cb`` and ``theta_og_cb`` are the Cassie-Baxter angles of the lubricant on the
    composite substrate, measured through the lubricant, under the droplet and under the gas.
    ``theta_app`` is measured through the droplet, between the droplet-gas interface and the
    substrate plane, at the triple point.

Errors
    Invalid inputs (a Neumann angle outside ``(0, pi)``, angles not summing to ``2 pi``, a negative
    pressure ratio, a non-positive ``alpha``, non-finite values) and parameters for which no
    equilibrium exists raise :class:`ValueError`; no function returns NaN for them. With array
    inputs one bad element makes the whole call raise.

Paper corrections applied here (see docs/paper-corrections.md): Eq. 14 has its sign
corrected (``Delta theta_app ~ -h/r``); in Eq. 13 the coefficient ``B`` keeps its sign
(``B <= 0``), which selects the physical root, and :func:`theta_app` uses the branch-free form
``theta_app = atan2(b, a) + arccos(c / hypot(a, b))``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "NEUMANN_SUM_TOL",
    "validate_neumann",
    "tensions_from_neumann",
    "neumann_from_tensions",
    "effective_tension",
    "cos_theta_cb",
    "cos_theta_app_young",
    "cos_theta_app_vanishing",
    "theta_app_vanishing",
    "xi",
    "radius_ratio",
    "cos_theta_app",
    "theta_app",
    "cos_theta_app_from_xi",
    "theta_app_from_xi",
    "full_solution_coefficients",
    "lambda_1",
    "lambda_2",
    "cos_theta_app_linear",
    "cos_theta_app_quadratic",
    "ridge_height",
    "cos_theta_app_geometric",
    "delta_theta_app",
    "PressureRadii",
    "pressure_radii",
]

#: Tolerance on ``theta_o + theta_w + theta_g - 2 pi`` accepted by :func:`validate_neumann`.
NEUMANN_SUM_TOL = 1e-9

# Round-off allowance before a quantity that must be in [-1, 1] (or >= 0) is declared out of range.
_ROUNDOFF = 1e-12


# ----------------------------------------------------------------------------- helpers


def _arr(x, name):
    a = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {x!r}")
    return a


def _out(x):
    """0-d arrays become NumPy scalars; everything else is returned as is."""
    x = np.asarray(x)
    return x[()] if x.ndim == 0 else x


def _first_bad(values, mask):
    v = np.broadcast_to(values, np.broadcast(values, mask).shape)
    m = np.broadcast_to(mask, v.shape)
    return float(v[m].flat[0])


def _check_angle_range(**angles):
    for name, value in angles.items():
        a = _arr(value, name)
        bad = ~((a > 0.0) & (a < np.pi))
        if np.any(bad):
            raise ValueError(
                f"Neumann angle {name} must lie strictly in (0, pi) radians, got "
                f"{_first_bad(a, bad)!r} rad ({np.degrees(_first_bad(a, bad)):.6g} deg)"
            )


def _check_ratio(pressure_ratio):
    r = _arr(pressure_ratio, "pressure_ratio")
    if np.any(r < 0.0):
        raise ValueError(
            "pressure_ratio = -dP_wg/dP_og must be >= 0 (a droplet above ambient pressure over a "
            f"concave ridge), got {_first_bad(r, r < 0.0)!r}"
        )
    return r


def _check_alpha(alpha):
    a = _arr(alpha, "alpha")
    if np.any(a <= 0.0):
        raise ValueError(f"alpha must be positive (1 in 2D, 2 in 3D), got {alpha!r}")
    return a


def _check_xi(x):
    x = _arr(x, "xi")
    if np.any(x < 0.0):
        raise ValueError(f"xi must be >= 0 (it is r_og/r_wg), got {_first_bad(x, x < 0.0)!r}")
    return x


# ----------------------------------------------------------------------------- Neumann triangle


def validate_neumann(theta_o, theta_w, theta_g):
    """Check Neumann angles: each in ``(0, pi)`` and ``theta_o + theta_w + theta_g = 2 pi``.

    The sum is accepted within :data:`NEUMANN_SUM_TOL`. Raises :class:`ValueError` with the
    offending value otherwise; returns the three angles as float arrays (broadcast together).
    """
    _check_angle_range(theta_o=theta_o, theta_w=theta_w, theta_g=theta_g)
    o, w, g = np.broadcast_arrays(*(np.asarray(t, dtype=float) for t in (theta_o, theta_w, theta_g)))
    dev = o + w + g - 2.0 * np.pi
    bad = np.abs(dev) > NEUMANN_SUM_TOL
    if np.any(bad):
        s = _first_bad(o + w + g, bad)
        raise ValueError(
            "Neumann angles must sum to 2 pi: theta_o + theta_w + theta_g = "
            f"{s!r} rad ({np.degrees(s):.9g} deg), off by {s - 2 * np.pi:.3g} rad"
        )
    return o, w, g


def tensions_from_neumann(theta_o, theta_w, theta_g, gamma_wg=1.0):
    """Interfacial tensions from the Neumann angles by the sine law, Eq. 5 (``eq:neumann``).

    ``sin(theta_g)/gamma_ow = sin(theta_o)/gamma_wg = sin(theta_w)/gamma_og``; the scale is set by
    ``gamma_wg`` (1 unless given). Returns ``(gamma_ow, gamma_wg, gamma_og)``, broadcast together
    (the order of every tension triple in lisfem, also :func:`lisfem.lis.reference.neumann_tensions`).
    """
    o, w, g = validate_neumann(theta_o, theta_w, theta_g)
    gwg = _arr(gamma_wg, "gamma_wg")
    if np.any(gwg <= 0.0):
        raise ValueError(f"gamma_wg must be positive, got {gamma_wg!r}")
    scale = gwg / np.sin(o)
    gow = scale * np.sin(g)
    gog = scale * np.sin(w)
    gow, gwg, gog = np.broadcast_arrays(gow, gwg, gog)
    return _out(gow), _out(np.array(gwg)), _out(gog)


def neumann_from_tensions(gamma_ow, gamma_wg, gamma_og):
    """Neumann angles ``(theta_o, theta_w, theta_g)`` from the three tensions (inverse of Eq. 5).

    The tensions form a closed triangle (force balance); each Neumann angle is ``pi`` minus the
    interior angle of that triangle opposite the tension it pairs with in the sine law:
    ``theta_o`` with ``gamma_wg``, ``theta_w`` with ``gamma_og``, ``theta_g`` with ``gamma_ow``.
    Raises :class:`ValueError` unless all tensions are positive and satisfy the strict triangle
    inequality (otherwise no triple point is stable: one phase spreads between the other two).
    """
    ow = _arr(gamma_ow, "gamma_ow")
    wg = _arr(gamma_wg, "gamma_wg")
    og = _arr(gamma_og, "gamma_og")
    ow, wg, og = np.broadcast_arrays(ow, wg, og)
    if np.any((ow <= 0) | (wg <= 0) | (og <= 0)):
        raise ValueError("tensions must be positive")
    bad = (ow >= wg + og) | (wg >= ow + og) | (og >= ow + wg)
    if np.any(bad):
        i = np.flatnonzero(bad.ravel())[0]
        raise ValueError(
            "tensions violate the triangle inequality (no Neumann triangle, one phase spreads): "
            f"gamma_ow={ow.ravel()[i]!r}, gamma_wg={wg.ravel()[i]!r}, gamma_og={og.ravel()[i]!r}"
        )

    def opposite(a, b, c):  # interior angle opposite side a, law of cosines
        return np.arccos(np.clip((b * b + c * c - a * a) / (2.0 * b * c), -1.0, 1.0))

    theta_o = np.pi - opposite(wg, ow, og)
    theta_w = np.pi - opposite(og, ow, wg)
    theta_g = np.pi - opposite(ow, wg, og)
    return _out(theta_o), _out(theta_w), _out(theta_g)


# ----------------------------------------------------------------------------- vanishing ridge


def effective_tension(f_s, gamma_alpha_s, gamma_alpha_o):
    """Effective substrate tension ``f_s gamma_as + (1 - f_s) gamma_ao`` (text before Eq. 2)."""
    f = _arr(f_s, "f_s")
    return _out(f * _arr(gamma_alpha_s, "gamma_alpha_s") + (1.0 - f) * _arr(gamma_alpha_o, "gamma_alpha_o"))


def cos_theta_cb(f_s, theta_young):
    """Cassie-Baxter angle of the lubricant on the composite substrate, Eq. 3 (``eq:cosqCB``).

    ``cos(theta_oa^CB) = f_s cos(theta_oa) + (1 - f_s)``, with ``theta_young`` the Young angle of
    the lubricant on the solid surrounded by phase ``a``, and ``f_s`` the exposed solid fraction.
    Returns the cosine.
    """
    f = _arr(f_s, "f_s")
    if np.any((f < 0.0) | (f > 1.0)):
        raise ValueError(f"f_s is a solid fraction and must lie in [0, 1], got {f_s!r}")
    return _out(f * np.cos(_arr(theta_young, "theta_young")) + (1.0 - f))


def cos_theta_app_young(gamma_gs_eff, gamma_ws_eff, gamma_wg):
    """Vanishing-ridge apparent angle from effective tensions, Eq. 1 (``eq:Young``).

    ``cos(theta_app^S) = (gamma_gs^eff - gamma_ws^eff) / gamma_wg``. Returns the cosine as is
    (it may fall outside ``[-1, 1]``: total wetting or non-wetting).
    """
    return _out((_arr(gamma_gs_eff, "gamma_gs_eff") - _arr(gamma_ws_eff, "gamma_ws_eff"))
                / _arr(gamma_wg, "gamma_wg"))


def _cos_s(o, w, g, cow, cog):
    # Eq. 2 with Eq. 5: gamma_og/gamma_wg = sin(theta_w)/sin(theta_o), gamma_ow/gamma_wg = sin(theta_g)/sin(theta_o)
    return (np.sin(w) * np.cos(cog) - np.sin(g) * np.cos(cow)) / np.sin(o)


def cos_theta_app_vanishing(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb):
    """Vanishing-ridge apparent angle, Eq. 2 (``eq:cosqappvm``), tensions from Eq. 5.

    ``cos(theta_app^S) = (gamma_og/gamma_wg) cos(theta_og^CB) - (gamma_ow/gamma_wg) cos(theta_ow^CB)``.
    Returns the cosine as is (it may fall outside ``[-1, 1]``, where :func:`theta_app_vanishing`
    raises).
    """
    o, w, g = validate_neumann(theta_o, theta_w, theta_g)
    cow = _arr(theta_ow_cb, "theta_ow_cb")
    cog = _arr(theta_og_cb, "theta_og_cb")
    return _out(_cos_s(o, w, g, cow, cog))


def theta_app_vanishing(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb):
    """``theta_app^S`` in ``[0, pi]`` from Eq. 2; :class:`ValueError` if ``|cos| > 1`` (no equilibrium)."""
    c = np.asarray(cos_theta_app_vanishing(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb))
    bad = np.abs(c) > 1.0 + _ROUNDOFF
    if np.any(bad):
        raise ValueError(
            "no equilibrium exists for these parameters in the vanishing-ridge limit: "
            f"cos(theta_app^S) = {_first_bad(c, bad)!r} is outside [-1, 1]"
        )
    return _out(np.arccos(np.clip(c, -1.0, 1.0)))


# ----------------------------------------------------------------------------- finite ridge


def xi(pressure_ratio, theta_o, theta_w, alpha):
    """The small parameter of the expansion, Eq. 17 (``eq:xi``).

    ``xi = -(gamma_og/gamma_wg)(1/alpha)(dP_wg/dP_og) = (gamma_og/gamma_wg) pressure_ratio / alpha``
    with ``gamma_og/gamma_wg = sin(theta_w)/sin(theta_o)``; it equals ``r_og/r_wg``.
    """
    _check_angle_range(theta_o=theta_o, theta_w=theta_w)
    r = _check_ratio(pressure_ratio)
    a = _check_alpha(alpha)
    return _out(np.sin(np.asarray(theta_w, float)) / np.sin(np.asarray(theta_o, float)) * r / a)


def radius_ratio(pressure_ratio, theta_o, theta_w, theta_g, alpha):
    """Ridge radius ratio, Eq. 6 (``eq:rratio``).

    ``r_og/r_ow = (gamma_og/gamma_ow)(1 - (1/alpha) dP_wg/dP_og) = (gamma_og/gamma_ow)(1 + pressure_ratio/alpha)``
    with ``gamma_og/gamma_ow = sin(theta_w)/sin(theta_g)``. Exact in 2D; in 3D it neglects the
    azimuthal curvature of the ridge interfaces.
    """
    o, w, g = validate_neumann(theta_o, theta_w, theta_g)
    r = _check_ratio(pressure_ratio)
    a = _check_alpha(alpha)
    return _out(np.sin(w) / np.sin(g) * (1.0 + r / a))


def full_solution_coefficients(pressure_ratio, theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb, alpha):
    """``(A, B, C)`` of Eq. 13 (``eq:A``, ``eq:B``, ``eq:C``), so that Eq. 12 reads ``A cos + B sin = C``.

    With ``(1/alpha) dP_wg/dP_og = -pressure_ratio/alpha``: ``B = -sin(theta_g) sin(theta_w)
    pressure_ratio/alpha <= 0``. Equivalently (``eq:Anew``-``eq:Cnew``, exact):
    ``A = -sin(theta_o)(1 - xi cos theta_g)``, ``B = -xi sin(theta_o) sin(theta_g)``,
    ``C = -sin(theta_o)(cos theta_app^S + xi cos theta_og^CB)``.
    """
    o, w, g = validate_neumann(theta_o, theta_w, theta_g)
    rho = _check_ratio(pressure_ratio) / _check_alpha(alpha)
    cow = _arr(theta_ow_cb, "theta_ow_cb")
    cog = _arr(theta_og_cb, "theta_og_cb")
    k = 1.0 + rho  # = 1 - (1/alpha) dP_wg/dP_og
    A = np.sin(g) * np.cos(w) + k * np.sin(w) * np.cos(g)
    B = -np.sin(g) * np.sin(w) * rho
    C = np.sin(g) * np.cos(cow) - k * np.sin(w) * np.cos(cog)
    A, B, C = np.broadcast_arrays(A, B, C)
    return _out(A), _out(B), _out(C)


def _no_equilibrium(what, value):
    return ValueError(
        f"no equilibrium exists for these parameters: {what} ({value!r}); the full solution "
        "Eq. 13 has no real root with 0 < theta_app < pi"
    )


def cos_theta_app(pressure_ratio, theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb, alpha):
    """Full solution for ``cos(theta_app)``, Eq. 13 (``eq:cosqappFS``), the physical root.

    ``cos(theta_app) = (A C + B sqrt(A^2 + B^2 - C^2)) / (A^2 + B^2)`` with ``A, B, C`` of
    :func:`full_solution_coefficients`, ``B`` keeping its sign (``B <= 0``); the companion
    ``sin(theta_app) = (B C - A sqrt(...)) / (A^2 + B^2)`` must be positive. Exact in 2D
    (``alpha = 1``), an approximation in 3D (``alpha = 2``). Raises :class:`ValueError` when the
    square root is of a negative number or ``sin(theta_app) <= 0`` (no equilibrium).
    """
    A, B, C = (np.asarray(v) for v in full_solution_coefficients(
        pressure_ratio, theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb, alpha))
    n2 = A * A + B * B
    D = n2 - C * C
    bad = D < -_ROUNDOFF * n2
    if np.any(bad):
        raise _no_equilibrium("A^2 + B^2 - C^2 < 0", _first_bad(D, bad))
    sq = np.sqrt(np.maximum(D, 0.0))
    cos_t = (A * C + B * sq) / n2
    sin_t = (B * C - A * sq) / n2
    bad = sin_t <= 0.0
    if np.any(bad):
        raise _no_equilibrium("sin(theta_app) <= 0", _first_bad(sin_t, bad))
    return _out(np.clip(cos_t, -1.0, 1.0))


def _theta_from_abc(a, b, c):
    R = np.hypot(a, b)
    q = c / R
    bad = np.abs(q) > 1.0 + _ROUNDOFF
    if np.any(bad):
        raise _no_equilibrium("|c / hypot(a, b)| > 1", _first_bad(q, bad))
    t = np.arctan2(b, a) + np.arccos(np.clip(q, -1.0, 1.0))
    bad = ~((t > 0.0) & (t < np.pi))
    if np.any(bad):
        raise _no_equilibrium("theta_app outside (0, pi)", _first_bad(t, bad))
    return t


def _abc(x, o, w, g, cow, cog):
    a = 1.0 - x * np.cos(g)
    b = x * np.sin(g)
    c = _cos_s(o, w, g, cow, cog) + x * np.cos(cog)
    return a, b, c


def theta_app_from_xi(xi, theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb):
    """``theta_app`` from Eq. 12 written in ``xi = r_og/r_wg`` (Eq. 17; docs/paper-corrections.md, 4).

    Eq. 12 reads ``a cos(theta) + b sin(theta) = c`` with ``a = 1 - xi cos(theta_g)``,
    ``b = xi sin(theta_g)``, ``c = cos(theta_app^S) + xi cos(theta_og^CB)``, so
    ``theta_app = atan2(b, a) + arccos(c / hypot(a, b))`` (no branch question). Raises
    :class:`ValueError` when ``|c / hypot(a, b)| > 1`` or the angle leaves ``(0, pi)``.
    Useful in 3D with a measured ``r_og/r_wg``.
    """
    o, w, g = validate_neumann(theta_o, theta_w, theta_g)
    x = _check_xi(xi)
    cow = _arr(theta_ow_cb, "theta_ow_cb")
    cog = _arr(theta_og_cb, "theta_og_cb")
    return _out(_theta_from_abc(*_abc(x, o, w, g, cow, cog)))


def cos_theta_app_from_xi(xi, theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb):
    """``cos`` of :func:`theta_app_from_xi` (Eq. 13 in the variable ``xi``)."""
    return _out(np.cos(theta_app_from_xi(xi, theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb)))


def theta_app(pressure_ratio, theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb, alpha):
    """Apparent angle of the full solution, Eq. 12/13, by the branch-free form (docs/paper-corrections.md, 4).

    ``theta_app = atan2(b, a) + arccos(c / hypot(a, b))`` with ``xi`` from Eq. 17 and ``a, b, c``
    as in :func:`theta_app_from_xi`; same root as :func:`cos_theta_app`. Raises
    :class:`ValueError` when no equilibrium exists.
    """
    x = xi(pressure_ratio, theta_o, theta_w, alpha)
    return theta_app_from_xi(x, theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb)


# ----------------------------------------------------------------------------- expansions


def lambda_1(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb):
    """Linear coefficient in ``xi``, ``eq:secondorder1`` (= the slope of ``eq:linear``).

    ``Lambda_1 = cos(theta_app^S + theta_g) + cos(theta_og^CB)``.
    """
    ts = np.asarray(theta_app_vanishing(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb))
    return _out(np.cos(ts + np.asarray(theta_g, float)) + np.cos(np.asarray(theta_og_cb, float)))


def lambda_2(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb):
    """Quadratic coefficient in ``xi``, ``eq:secondorder2``.

    ``Lambda_2 = Lambda_1 sin(theta_app^S + theta_g) / sin(theta_app^S)``; raises
    :class:`ValueError` when ``sin(theta_app^S) = 0``.
    """
    ts = np.asarray(theta_app_vanishing(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb))
    s = np.sin(ts)
    if np.any(s <= 0.0):
        raise ValueError("Lambda_2 is undefined when theta_app^S is 0 or pi (sin(theta_app^S) = 0)")
    g = np.asarray(theta_g, float)
    l1 = np.cos(ts + g) + np.cos(np.asarray(theta_og_cb, float))
    return _out(l1 * np.sin(ts + g) / s)


def cos_theta_app_linear(pressure_ratio, theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb, alpha):
    """Linear expansion ``cos(theta_app^S) + Lambda_1 xi`` (``eq:linear``), ``xi`` from Eq. 17."""
    x = np.asarray(xi(pressure_ratio, theta_o, theta_w, alpha))
    ts = np.asarray(theta_app_vanishing(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb))
    l1 = np.asarray(lambda_1(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb))
    return _out(np.cos(ts) + l1 * x)


def cos_theta_app_quadratic(pressure_ratio, theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb, alpha):
    """Quadratic expansion ``cos(theta_app^S) + Lambda_1 xi + Lambda_2 xi^2`` (``eq:secondorder``)."""
    x = np.asarray(xi(pressure_ratio, theta_o, theta_w, alpha))
    lin = np.asarray(cos_theta_app_linear(pressure_ratio, theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb, alpha))
    l2 = np.asarray(lambda_2(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb))
    return _out(lin + l2 * x * x)


# ----------------------------------------------------------------------------- geometry


def ridge_height(r_ow, r_og, theta_app, theta_w, theta_g, theta_ow_cb, theta_og_cb):
    """Ridge height in its two forms, Eq. 4 (``eq:fullsolutiongeom``); returns ``(h_from_ow, h_from_og)``.

    ``h = r_ow [cos(theta_ow^CB) - cos(theta_w - theta_app)]
        = r_og [cos(theta_og^CB) + cos(theta_app + theta_g)]``.
    Both interfaces are circular arcs (exact in 2D); the two forms agree exactly when
    ``theta_app`` solves Eq. 12 with ``r_og/r_ow`` from Eq. 6.
    """
    t = _arr(theta_app, "theta_app")
    h_ow = _arr(r_ow, "r_ow") * (np.cos(_arr(theta_ow_cb, "theta_ow_cb")) - np.cos(_arr(theta_w, "theta_w") - t))
    h_og = _arr(r_og, "r_og") * (np.cos(_arr(theta_og_cb, "theta_og_cb")) + np.cos(t + _arr(theta_g, "theta_g")))
    return _out(h_ow), _out(h_og)


def cos_theta_app_geometric(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb, h, r_wg):
    """Geometric interpretation, Eq. 11 (``eq:geometric``): ``cos(theta_app^S) + h / r_wg``.

    ``h`` is the ridge height and ``r_wg`` the droplet-gas radius of curvature.
    """
    c0 = np.asarray(cos_theta_app_vanishing(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb))
    return _out(c0 + _arr(h, "h") / _arr(r_wg, "r_wg"))


def delta_theta_app(h, r):
    """Rotation of the apparent angle by the ridge, Eq. 14 (``eq:geometrictheta``), sign corrected.

    ``Delta theta_app = theta_app - theta_app^S ~ -h / r`` (first order in ``h/r``), with ``r`` the
    radius (2D: half-width) of the triple line, ``r = r_wg sin(theta_app)``. The paper prints
    ``+h/r``; the ridge reduces the angle, as its text says (docs/paper-corrections.md, 3).
    """
    return _out(-_arr(h, "h") / _arr(r, "r"))


class PressureRadii(NamedTuple):
    """Radii implied by the pressures; a tuple ``(r_wg, r_og, r_ow)`` that also accepts ``["r_wg"]``."""

    r_wg: object
    r_og: object
    r_ow: object

    def __getitem__(self, key):
        if isinstance(key, str):
            if key not in self._fields:
                raise KeyError(key)
            return getattr(self, key)
        return tuple.__getitem__(self, key)

    def keys(self):
        return self._fields


def pressure_radii(dP_wg, dP_og, gamma_ow, gamma_wg, gamma_og, alpha):
    """Radii of curvature from the Laplace pressures (docs/models.md, "Measurements").

    ``r_wg = alpha gamma_wg / dP_wg`` (exact: circle in 2D, sphere in 3D),
    ``r_og = -gamma_og / dP_og`` and ``r_ow = gamma_ow / (dP_wg - dP_og)`` (exact in 2D; in 3D the
    paper's in-plane approximations, neglecting azimuthal curvature). Pressures follow Surface
    Evolver (``dP_og < 0`` for a concave ridge). A zero pressure jump gives an infinite radius
    (flat interface). Returns :class:`PressureRadii` ``(r_wg, r_og, r_ow)``.
    """
    pw = _arr(dP_wg, "dP_wg")
    po = _arr(dP_og, "dP_og")
    a = _check_alpha(alpha)
    with np.errstate(divide="ignore"):
        r_wg = a * _arr(gamma_wg, "gamma_wg") / pw
        r_og = np.where(po == 0.0, np.inf, -_arr(gamma_og, "gamma_og") / po)
        r_ow = np.where(pw == po, np.inf, _arr(gamma_ow, "gamma_ow") / (pw - po))
    return PressureRadii(_out(r_wg), _out(r_og), _out(r_ow))
