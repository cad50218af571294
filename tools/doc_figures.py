"""Regenerate the figures of docs/outputs.md ("Figures") in docs/figures/, one of each kind.

    python tools/doc_figures.py [--out docs/figures] [--dpi 110]

Each is drawn by lisfem's own plotting (:mod:`lisfem.io.scene_plot`,
:mod:`lisfem.io.sweep_plot`, :func:`lisfem.lis.figures.plot`) from a real solve; about two
minutes on 2 cores:

scene_2d.png        the 2D LIS droplet (the bundled case: theta_o = 40, theta_w = theta_g =
                    160, CB angles 15 deg, oil area 0.02), solved at 64 edges per interface
scene_axi.png       the same angles in 3D (axisymmetric), with the wetting ridge's inset
sweep_line.png      theta_app against the oil volume (2D, accuracy 1e-6), with error bars
sweep_grid.png      theta_app over oil volume x theta_ow_cb (2D, accuracy 1e-6), heat map and
                    its estimated error
reproduce_fig5.png  ``lisfem reproduce fig5 --quick`` (2D)
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import lisfem  # noqa: E402

ANGLES = dict(theta_o=math.radians(40), theta_w=math.radians(160), theta_g=math.radians(160),
              theta_og_cb=math.radians(15), droplet_volume=1.0)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(ROOT / "docs" / "figures"))
    p.add_argument("--dpi", type=float, default=130)
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    from lisfem.io.scene_plot import save_scene
    from lisfem.io.sweep_plot import plot_sweep
    from lisfem.lis import figures as F

    def out(name):
        path = os.path.join(args.out, name)
        print("wrote", path)
        return path

    for model, name in (("string", "scene_2d.png"), ("axisymmetric", "scene_axi.png")):
        scene = lisfem.lis_droplet(model, theta_ow_cb=math.radians(15), oil_volume=0.02,
                                   resolution=64, **ANGLES)
        sol = lisfem.minimize(scene)
        if not sol.success:
            raise SystemExit(f"{model}: the solve failed: {sol.message}")
        save_scene(out(name), sol.scene, dpi=args.dpi)

    fixed = dict(ANGLES, model="string", resolution=16)
    what = r"2D LIS droplet, $\theta_{\rm o} = 40^\circ$, $\theta_{\rm w} = \theta_{\rm g} = 160^\circ$"
    line = lisfem.sweep(lisfem.lis_droplet, "oil_volume", np.geomspace(0.002, 0.02, 6),
                        fixed=dict(fixed, theta_ow_cb=math.radians(15)), accuracy=1e-6)
    plot_sweep(line, out("sweep_line.png"), quantity="theta_app", dpi=args.dpi,
               title=what + r", $\theta^{\rm CB}_{\rm ow} = \theta^{\rm CB}_{\rm og} = 15^\circ$")
    grid = lisfem.sweep(lisfem.lis_droplet,
                        {"oil_volume": np.geomspace(0.002, 0.02, 6),
                         "theta_ow_cb": np.radians(np.linspace(10, 30, 5))},
                        fixed=fixed, accuracy=1e-6, jobs=1)
    plot_sweep(grid, out("sweep_grid.png"), quantity="theta_app", dpi=args.dpi,
               title=what + r", $\theta^{\rm CB}_{\rm og} = 15^\circ$")

    with tempfile.TemporaryDirectory() as tmp:
        res = F.reproduce(["fig5"], ["string"], tmp, F.settings(quick=True), png=False)
    F.plot(out("reproduce_fig5.png"), res["fig5"], dpi=args.dpi)
    return 0


if __name__ == "__main__":
    sys.exit(main())
