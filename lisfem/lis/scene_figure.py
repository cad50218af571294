"""What a figure of an LIS droplet shows: the interfaces' names in the paper's words, the
quantities' symbols, the title, and the wetting ridge's box for the scene plot's inset (the
``scene_figure`` and ``labels`` hooks of :mod:`lisfem.model.kinds`, drawn by
:mod:`lisfem.io.scene_plot`)."""

from __future__ import annotations

import math

import numpy as np

from lisfem.lis.names import ANGLE_NAMES, angles_of

#: interface -> legend name (the paper's wording: the lubricant is the oil, the droplet water)
DISPLAY_NAMES = {"wg": "droplet-gas (wg)", "ow": "lubricant-droplet (ow)",
                 "og": "lubricant-gas (og)"}

#: quantity -> mathtext symbol, where the generic reading of the name (:mod:`lisfem.io.labels`)
#: is not the paper's
LABELS = {
    "pressure_ratio": r"-\Delta P_{\rm wg}/\Delta P_{\rm og}",
    "theta_ow_cb": r"\theta_{\rm ow}^{\rm CB}", "theta_og_cb": r"\theta_{\rm og}^{\rm CB}",
    "theta_app_s": r"\theta_{\rm app}^{\rm S}",
    "delta_theta_app": r"\Delta\theta_{\rm app}",
    "droplet_volume": r"V_{\rm w}", "oil_volume": r"V_{\rm o}",
    "r_ow_fit3": r"r_{\rm ow}", "r_og_fit3": r"r_{\rm og}",
}

#: the angles of the title, in the paper's symbols
_TITLE_ANGLES = dict(zip(ANGLE_NAMES, (r"\theta_{\rm o}", r"\theta_{\rm w}", r"\theta_{\rm g}",
                                       LABELS["theta_ow_cb"], LABELS["theta_og_cb"])))


def angles_text(metadata) -> str:
    """``$\\theta_{\\rm o} = 40^\\circ$, ...`` for the scene's five angles (``""`` when it has
    none)."""
    angles = angles_of(metadata or {})
    if angles is None:
        return ""
    return ", ".join(f"${_TITLE_ANGLES[k]} = {math.degrees(a):.4g}^\\circ$"
                     for k, a in zip(ANGLE_NAMES, angles))


def ridge_box(scene, pad: float = 0.25) -> tuple:
    """The wetting ridge's box ``(x0, x1, y0, y1)``: the inner and outer contacts and the
    triple point, padded by ``pad`` times the ridge's width on every side."""
    V = np.asarray(scene.vertices, float)
    lm = scene.landmarks
    pts = V[[lm["triple"], lm["contact_ow"], lm["contact_og"]]]
    x0, x1 = float(pts[:, 0].min()), float(pts[:, 0].max())
    y0, y1 = min(0.0, float(pts[:, 1].min())), float(pts[:, 1].max())
    d = pad * max(x1 - x0, y1 - y0)
    return (x0 - d, x1 + d, y0 - d, y1 + d)


def scene_figure(scene) -> dict:
    """The scene plot's title, legend names and the ridge's inset box for an LIS scene."""
    model = "2D" if scene.model == "string" else "3D axisymmetric"
    title = f"Droplet on a liquid-infused surface, {model}"
    angles = angles_text(scene.metadata)
    return dict(title=title + ("\n" + angles if angles else ""), names=dict(DISPLAY_NAMES),
                zoom=[ridge_box(scene)])
