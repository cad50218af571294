"""The force between two 2D LIS drops against their separation, at the paper's Fig. 3 angles
(lisfem.lis.pair_force): the table and figure of docs/forces.md.

Prints a Markdown table (separation, force and its error bar, df/ds from the sensitivities and
its bar, the central difference of the neighbouring forces, the pin's force, the oil pressure,
the bridge's lowest height), the reasons the branch ended on each side, and the energy of the
separate topology (one separation; it does not depend on it), and writes the figure.

Run: python benchmarks/pair_force.py [--png docs/figures/pair_force.png] [--json out.json]
"""

import argparse
import json

import numpy as np

import lisfem
from lisfem.lis.pair import lis_drop_pair
from lisfem.lis.pair_force import OIL_VOLUME, PAPER, force_sweep, plot_force
from lisfem.mesh.resampling import refine


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--png", default="docs/figures/pair_force.png")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    values = np.round(np.arange(1.83, 2.035, 0.01), 6)
    sw = force_sweep(values, start=1.9)
    print("| s | f | err f | df/ds (sens.) | err | df/ds (diff. of f) | pin force | P_oil | "
          "bridge height |")
    print("|---|---|---|---|---|---|---|---|---|")
    s, f = sw.column("separation"), sw.column("force")
    for k, p in enumerate(sw.points):
        fd = (f[k + 1] - f[k - 1]) / (s[k + 1] - s[k - 1]) if 0 < k < len(s) - 1 else None
        fds = f"{fd:.5f}" if fd is not None else "-"
        print(f"| {p.separation:.2f} | {p.force:.7f} | {p.force_error:.1e} | {p.dforce:.5f} | "
              f"{p.dforce_error:.1e} | {fds} | {p.pin_force:.0e} | {p.oil_pressure:.6f} | "
              f"{p.clearance:.4f} |")
    for why in sw.stopped:
        print("stopped:", why)
    sep = lisfem.newton(lis_drop_pair(separation=3.0, oil_volume=OIL_VOLUME, topology="separate",
                                      resolution=8, **PAPER))
    e = lisfem.solve_with_error(refine(refine(sep.scene)))
    print(f"separate topology at s = 3: energy {e.best('energy'):.7f} +- "
          f"{e.error('energy'):.1e}, force {e.best('pressure_d'):.1e} +- "
          f"{e.error('pressure_d'):.1e}, P_oil {e.best('pressure_oil'):.6f}")
    for p in sw.points:
        print(f"s = {p.separation:.2f}: E_merged - E_separate = "
              f"{p.energy - e.best('energy'):+.6f} +- {p.energy_error + e.error('energy'):.1e}")
    plot_force(sw, args.png)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(points=[p.__dict__ for p in sw.points], stopped=sw.stopped,
                           separate_energy=e.best("energy")), fh, indent=1)


if __name__ == "__main__":
    main()
