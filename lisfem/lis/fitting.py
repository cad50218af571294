"""The LIS kind's checks of a fit (:func:`lisfem.studies.fitting.fit`, through the kind's
``check_fit`` and ``fit_note`` hooks, :mod:`lisfem.model.kinds`).

Two things no LIS fit can do: move one Neumann angle alone (they sum to 2 pi, and
:func:`~lisfem.lis.droplet.lis_droplet` takes each by itself), and reach a measured apparent
angle above the vanishing-ridge angle ``theta_app^S`` (Eq. 2) while the angles that fix it are
held: every ridge lowers the apparent angle below it. Angles in radians; the texts give degrees.
"""

from __future__ import annotations

import math

import numpy as np

from lisfem.lis import analytic
from lisfem.lis.droplet import lis_droplet
from lisfem.lis.names import ANGLE_NAMES, NEUMANN_ANGLES, angles_of

#: how far (in sigmas) a measured theta_app must lie above theta_app^S to be out of reach
REACH_SIGMAS = 5


def vanishing_ridge_angle(metadata) -> float | None:
    """``theta_app^S`` (radians, Eq. 2) of a scene's angles, or None when one is missing."""
    angles = angles_of(metadata)
    if angles is None:
        return None
    return float(np.arccos(analytic.cos_theta_app_vanishing(*angles)))


def check_fit(scene, data, free, builder) -> str | None:
    """Why the fit of ``free`` to ``data`` (name -> ``(value, sigma)``) cannot succeed, or None:
    a Neumann angle free with :func:`lis_droplet` as the builder, or a measured ``theta_app``
    more than :data:`REACH_SIGMAS` sigma above ``theta_app^S`` with none of the five angles
    free."""
    neumann = [n for n in free if n in NEUMANN_ANGLES]
    if neumann and getattr(builder, "__name__", "") == lis_droplet.__name__:
        return (f"{', '.join(neumann)} cannot be fitted alone: the Neumann angles sum to 2 pi; "
                f"pass a builder that changes two of them together")
    measured = data.get("theta_app")
    if not isinstance(measured, tuple) or any(k in free for k in ANGLE_NAMES):
        return None
    ts = vanishing_ridge_angle(scene.metadata)
    value, sigma = measured
    if ts is not None and value - REACH_SIGMAS * sigma > ts:
        return (f"the measured theta_app = {math.degrees(value):.6g} deg lies above theta_app^S "
                f"= {math.degrees(ts):.6g} deg, the vanishing-ridge angle (Eq. 2) of these "
                f"angles: every ridge lowers the apparent angle below it, so no oil volume can "
                f"give the measurement (free a Cassie-Baxter angle, or check the data)")
    return None


def fit_note(scene, data) -> str | None:
    """For a fit whose data are out of reach: ``theta_app^S`` at the fit beside the measured
    ``theta_app`` (None without a measured ``theta_app``)."""
    ts = vanishing_ridge_angle(scene.metadata)
    if "theta_app" not in data or ts is None:
        return None
    return (f"theta_app^S (vanishing ridge, Eq. 2) at the fit is {math.degrees(ts):.6g} deg, "
            f"the measured theta_app {math.degrees(data['theta_app'][0]):.6g} deg")
