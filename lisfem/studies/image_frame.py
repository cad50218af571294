"""The image frame of a profile fit: measured points in pixels, a fitted scale and offsets.

A drop's silhouette extracted from an image (as OpenDrop extracts it) is in pixels. An
:class:`ImageFrame` maps the scene's coordinates ``(x, y)`` (its length unit) to the image's
``(X, Y)``:

    X = x0 + scale * x,        Y = y0 + scale * y      (Y = y0 - scale * y when ``y_down``)

``scale`` is pixels per scene length unit (> 0); ``(x0, y0)`` the pixel position of the
scene's origin (the pendant drop: the ring's centre, on the axis; the sessile drop: the axis at
the substrate). Each of ``scale``, ``x0``, ``y0`` (:data:`FRAME_PARAMETERS`) is fitted when it
is a free parameter of :func:`lisfem.studies.fitting.fit` and held at the frame's value
otherwise. ``y_down`` is the usual image convention (rows counted downwards). No rotation: a
camera tilted against gravity is not modelled (level the image first).

A point's residual is its signed distance to the computed interface *in pixels* (``scale``
times the scene distance of the point mapped back, ``q = ((X - x0)/scale, +-(Y - y0)/scale)``)
over its sigma (pixels). Its derivatives in the frame's parameters are exact and need no
solve: with ``n`` the unit vector of the distance's gradient at ``q`` (scene frame) and ``d``
the scene distance, ``dD/dx0 = -n_x``, ``dD/dy0 = -(+-1) n_y`` and ``dD/dscale = d - n . q``.
In the axisymmetric model a point left of the axis (``x < 0``: the silhouette's other side) is
mirrored to ``|x|`` (and ``dD/dx0`` changes sign with it).

Why a frame on the :class:`~lisfem.studies.fitting.Profile` rather than ``scale=``/``offset=``
arguments of the builders: the camera does not change the physics, so the scene is solved once
per shape in its own units and the frame's derivatives are exact and free; a builder in pixels
would solve again for a change of units and differentiate it through the solver.

The apex parametrisation (OpenDrop's): the fit's shape parameters are the builder's (the
pendant drop's ring Bond number and volume, the sessile drop's angle and gravity), and
:func:`apex_quantities` reports, with errors propagated from the fit's covariance, the apex
curvature radius ``R0`` (from the Laplace law at the apex: ``2/R0`` axisymmetric, ``1/R0`` in
2D, equals ``(P - rho g y_apex)/gamma`` with ``P`` the body's pressure multiplier), the Bond
number at the apex ``beta = rho g R0^2 / gamma`` (OpenDrop's), and the capillary length
``l_c = sqrt(gamma / (rho g))``, in the scene's unit, in pixels (``* scale``) and, given the
frame's ``pixel_size``, in its physical ``unit``. Why the ring plane ``y0`` is best given, not
fitted (docs/studies.md): the pendant profile seen from the apex is the same whatever its
extent, so with ``y0`` free the extent (where the ring cuts the profile) is set only by the
last points near the ring and the fit's scale and volume become nearly degenerate with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from lisfem.model.validation import InputError

#: the frame's parameters a fit may free (pixels per length unit; the origin's column and row)
FRAME_PARAMETERS = ("scale", "x0", "y0")


class FrameError(InputError):
    """A frame that cannot map points (a zero or negative scale, a NaN or infinite value)."""


@dataclass(frozen=True)
class ImageFrame:
    """Scene coordinates to pixels (module docstring).

    Parameters
    ----------
    scale : float
        Pixels per scene length unit (> 0); the start value when fitted.
    x0, y0 : float
        Pixel position of the scene's origin; start values when fitted.
    y_down : bool, default False
        The image's rows grow downwards (``Y = y0 - scale * y``).
    pixel_size : float, optional
        The physical length of one pixel (> 0), for the capillary length in ``unit``.
    unit : str, default "m"
        The unit of ``pixel_size``.
    """

    scale: float
    x0: float = 0.0
    y0: float = 0.0
    y_down: bool = False
    pixel_size: float | None = None
    unit: str = "m"

    def __post_init__(self):
        for name in FRAME_PARAMETERS:
            v = getattr(self, name)
            try:
                f = float(v)
            except (TypeError, ValueError):
                raise FrameError(f"image frame: {name} = {v!r} is not a number") from None
            if not math.isfinite(f):
                raise FrameError(f"image frame: {name} = {v!r}: it must be a finite number "
                                 f"(pixels)")
            object.__setattr__(self, name, f)
        if not self.scale > 0:
            raise FrameError(f"image frame: scale = {self.scale!r}: the scale (pixels per "
                             f"length unit) must be positive")
        if self.pixel_size is not None:
            try:
                ps = float(self.pixel_size)
            except (TypeError, ValueError):
                raise FrameError(f"image frame: pixel_size = {self.pixel_size!r} is not a "
                                 f"number") from None
            if not (math.isfinite(ps) and ps > 0):
                raise FrameError(f"image frame: pixel_size = {self.pixel_size!r}: it must be a "
                                 f"positive finite length")
            object.__setattr__(self, "pixel_size", ps)
        if not (isinstance(self.unit, str) and self.unit.strip()):
            raise FrameError(f"image frame: unit = {self.unit!r}: name the pixel size's unit")

    def values(self) -> dict:
        """``{scale, x0, y0}``."""
        return {n: getattr(self, n) for n in FRAME_PARAMETERS}

    def with_values(self, values) -> "ImageFrame":
        """This frame with the :data:`FRAME_PARAMETERS` found in ``values`` (others ignored)."""
        return replace(self, **{n: float(values[n]) for n in FRAME_PARAMETERS if n in values})

    def to_pixels(self, points) -> np.ndarray:
        """Scene points ``(k, 2)`` -> pixels."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        sy = -1.0 if self.y_down else 1.0
        return np.column_stack([self.x0 + self.scale * p[:, 0], self.y0 + sy * self.scale * p[:, 1]])

    def to_scene(self, pixels, mirror: bool = False):
        """Pixels ``(k, 2)`` -> ``(q, m)``: the scene points and, per point, the sign ``m`` of
        ``x`` before mirroring (``mirror``: points at ``x < 0`` go to ``|x|``; else all 1)."""
        P = np.asarray(pixels, dtype=float).reshape(-1, 2)
        sy = -1.0 if self.y_down else 1.0
        q = np.column_stack([(P[:, 0] - self.x0) / self.scale, sy * (P[:, 1] - self.y0) / self.scale])
        m = np.ones(len(q))
        if mirror:
            m = np.where(q[:, 0] < 0, -1.0, 1.0)
            q[:, 0] = np.abs(q[:, 0])
        return q, m

    def distance_derivatives(self, q, m, d, n) -> dict:
        """The pixel distance's derivatives in the frame's parameters at the scene points ``q``
        (mirror signs ``m``, scene distances ``d``, gradient unit vectors ``n``; module
        docstring)."""
        sy = -1.0 if self.y_down else 1.0
        return dict(scale=d - np.sum(n * q, axis=1), x0=-m * n[:, 0], y0=-sy * n[:, 1])


# --- the apex quantities ----------------------------------------------------------------------

#: the apex quantities of :func:`apex_quantities`: name -> (description, length power)
APEX_QUANTITIES = dict(
    bond_apex=("Bond number at the apex rho g R0^2 / gamma (OpenDrop's)", 0),
    apex_radius=("apex curvature radius R0", 1),
    capillary_length=("capillary length sqrt(gamma / (rho g))", 1),
)


def _apex_state(scene, pressure):
    """``(gamma, rho g, y_apex)`` of a one-body drop with gravity (ValueError otherwise)."""
    if len(scene.bodies) != 1:
        raise ValueError(f"the apex quantities need one body (the scene has {len(scene.bodies)})")
    if "apex" not in (scene.landmarks or {}):
        raise ValueError("the apex quantities need the scene's apex landmark")
    body = scene.bodies[0]
    rho_g = float(scene.gravity) * float(body.density)
    if not rho_g > 0:
        raise ValueError("the apex quantities need gravity (the scene has none)")
    tens = np.asarray(scene.tensions, dtype=float)[list(body.edges)]
    if np.ptp(tens) > 1e-12 * np.max(np.abs(tens)) or not tens[0] > 0:
        raise ValueError("the apex quantities need one positive tension along the drop")
    apex = int(scene.landmarks["apex"])
    return float(tens[0]), rho_g, float(np.asarray(scene.vertices)[apex, 1]), apex


def _apex_values(model, gamma, rho_g, pressure, y_apex) -> dict:
    c0 = (pressure - rho_g * y_apex) / gamma
    if not c0 > 0:
        raise ValueError(f"the apex's mean curvature {c0:.6g} is not positive")
    r0 = (2.0 if model == "axisymmetric" else 1.0) / c0
    return dict(bond_apex=rho_g * r0 * r0 / gamma, apex_radius=r0,
                capillary_length=math.sqrt(gamma / rho_g))


def apex_quantities(solution, *, builder_names=(), sensitivities=None, rebuild=None,
                    values=None, frame=None, covariance=None, names=()):
    """The apex quantities (module docstring) at a fit's optimum, with 1-sigma errors.

    ``solution`` the equilibrium; ``builder_names`` the free parameters of the scene,
    ``sensitivities`` their :class:`~lisfem.solver.sensitivity.Sensitivities` (the pressure and
    the state's derivatives: exact), ``rebuild(values)`` the scene at other parameter values
    (for the tension's and gravity's dependence on them: a central difference of the builder,
    no solve; exact for the linear laws of the catalogue and the datafiles), ``values`` the
    parameters at the optimum; ``frame`` the fitted :class:`ImageFrame` (or None);
    ``covariance`` over ``names`` (the fit's order). Returns ``(values, errors, units)``:
    scene-unit names, ``*_px`` with a frame, ``*_<unit>`` with its pixel size; ``units`` maps a
    name to its unit (``"1"`` dimensionless, ``"length"`` the scene's unit, ``"px"``, the
    frame's unit)."""
    scene = solution.scene
    body = scene.bodies[0].name if scene.bodies else None
    pressure = float(dict(solution.pressures)[body])
    gamma, rho_g, y_apex, apex = _apex_state(scene, pressure)
    base = _apex_values(scene.model, gamma, rho_g, pressure, y_apex)
    P = len(names)
    grad = {k: np.zeros(P) for k in base}
    for j, n in enumerate(names):
        if n not in builder_names:
            continue
        dp = float(sensitivities[f"pressure_{body}"][n])
        dy = float(np.asarray(sensitivities.state[n])[apex, 1])
        # gamma's and rho g's own dependence on the parameter: the builder's scene at p +- h
        v = float(values[n])
        h = 1e-6 * max(abs(v), 1.0)
        g = []
        for sgn in (1.0, -1.0):
            sc = rebuild(dict(values, **{n: v + sgn * h}))
            tens = np.asarray(sc.tensions, dtype=float)[list(sc.bodies[0].edges)]
            g.append((float(tens[0]), float(sc.gravity) * float(sc.bodies[0].density)))
        dgam = (g[0][0] - g[1][0]) / (2 * h)
        drg = (g[0][1] - g[1][1]) / (2 * h)
        # the chain rule through the closed forms of _apex_values
        c0 = (2.0 if scene.model == "axisymmetric" else 1.0) / base["apex_radius"]
        dc0 = (dp - drg * y_apex - rho_g * dy) / gamma - c0 * dgam / gamma
        dr0 = -base["apex_radius"] * dc0 / c0
        grad["apex_radius"][j] = dr0
        grad["bond_apex"][j] = base["bond_apex"] * (drg / rho_g + 2 * dr0 / base["apex_radius"]
                                                    - dgam / gamma)
        grad["capillary_length"][j] = 0.5 * base["capillary_length"] * (dgam / gamma
                                                                        - drg / rho_g)
    out, units = dict(base), {"bond_apex": "1", "apex_radius": "length",
                              "capillary_length": "length"}
    if frame is not None:
        s = frame.scale
        js = names.index("scale") if "scale" in names else None
        for k in ("apex_radius", "capillary_length"):
            out[f"{k}_px"] = s * base[k]
            g = s * grad[k]
            if js is not None:
                g = g.copy()
                g[js] += base[k]
            grad[f"{k}_px"] = g
            units[f"{k}_px"] = "px"
            if frame.pixel_size is not None:
                name = f"{k}_{frame.unit}"
                out[name] = frame.pixel_size * out[f"{k}_px"]
                grad[name] = frame.pixel_size * grad[f"{k}_px"]
                units[name] = frame.unit
        out["apex_x_px"], out["apex_y_px"] = (float(x) for x in frame.to_pixels(
            np.asarray(scene.vertices)[apex])[0])
        units["apex_x_px"] = units["apex_y_px"] = "px"
        sy = -1.0 if frame.y_down else 1.0
        gx, gy = np.zeros(P), np.zeros(P)
        for j, n in enumerate(names):
            if n == "x0":
                gx[j] = 1.0
            elif n == "y0":
                gy[j] = 1.0
            elif n == "scale":
                gy[j] = sy * y_apex
            elif n in builder_names:
                gy[j] = sy * s * float(np.asarray(sensitivities.state[n])[apex, 1])
        grad["apex_x_px"], grad["apex_y_px"] = gx, gy
    C = np.zeros((P, P)) if covariance is None else np.asarray(covariance, dtype=float)
    errors = {k: float(math.sqrt(max(grad[k] @ C @ grad[k], 0.0))) for k in out}
    return {k: float(v) for k, v in out.items()}, errors, units

