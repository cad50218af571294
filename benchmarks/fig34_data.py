"""Data for the paper's Fig. 3-4 (symmetric case): fitted radii vs pressure radii and the ridge
height vs Eq. 4, as the pressure ratio varies, in 2D (string model, alpha = 1) and 3D
(axisymmetric, alpha = 2).

For each oil volume prints the pressure ratio, theta_app, the ridge interfaces' radii by the
three-point arc fit (end points and middle vertex, as the paper), by a least-squares circle fit and
from the Laplace pressures (``r_ow = gamma_ow/(dP_wg - dP_og)``, ``r_og = -gamma_og/dP_og``), the
measured ridge height h, and h from Eq. 4 with either pair of radii (both forms: ow and og). In 2D
all three radii agree (every interface is an arc); in 3D the pressure radii are the paper's
approximation (the ridge surfaces are not tori). ``--csv PATH`` also writes every row.

Run: python benchmarks/fig34_data.py [--quick] [--csv out.csv]
"""

import argparse
import csv
import math

import numpy as np

import lisfem
from lisfem.accuracy import solve_levels

D = np.radians
SYM = dict(theta_o=D(40), theta_w=D(160), theta_g=D(160), theta_ow_cb=D(15), theta_og_cb=D(15))
FIELDS = ("model", "oil_volume", "edges", "pressure_ratio", "theta_app_deg", "r_ow_fit3",
          "r_ow_lsq", "r_ow_pressure", "r_og_fit3", "r_og_lsq", "r_og_pressure", "h",
          "h_eq4_fit_ow", "h_eq4_fit_og", "h_eq4_pressure_ow", "h_eq4_pressure_og")


def rows(model, oils, n):
    for oil in oils:
        s = lisfem.lis_droplet(model, **SYM, droplet_volume=1.0, oil_volume=oil, resolution=n)
        sol = solve_levels(s).solution
        if not sol.success:
            print(f"  {model} oil {oil:g}: solve failed ({sol.message})")
            continue
        m = lisfem.measure_lis(sol)
        d = m.asdict()
        row = dict(model=model, oil_volume=oil, edges=n, theta_app_deg=math.degrees(m.theta_app))
        row.update({k: d[k] for k in FIELDS if k in d})
        yield row


def show(table):
    head = ("ratio", "th_app", "r_ow 3pt", "r_ow lsq", "r_ow P", "r_og 3pt", "r_og lsq",
            "r_og P", "h", "h4 fit ow", "h4 fit og", "h4 P ow", "h4 P og")
    keys = ("pressure_ratio", "theta_app_deg", "r_ow_fit3", "r_ow_lsq", "r_ow_pressure",
            "r_og_fit3", "r_og_lsq", "r_og_pressure", "h", "h_eq4_fit_ow", "h_eq4_fit_og",
            "h_eq4_pressure_ow", "h_eq4_pressure_og")
    print(" ".join(f"{h:>10}" for h in head))
    for r in table:
        print(" ".join(f"{r[k]:>10.4f}" if k in ("pressure_ratio", "theta_app_deg")
                       else f"{r[k]:>10.3e}" for k in keys))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer oil volumes, coarser meshes")
    ap.add_argument("--csv", metavar="PATH", help="also write the rows as CSV")
    args = ap.parse_args(argv)
    if args.quick:
        oils2, oils3, n = (1e-4, 1e-2), (5e-4, 1e-2), 32
    else:
        oils2 = (1e-5, 1e-4, 1e-3, 3e-3, 1e-2, 3e-2)
        oils3 = (1e-5, 1e-4, 5e-4, 2e-3, 1e-2, 5e-2)
        n = 128
    out = []
    for model, oils in (("string", oils2), ("axisymmetric", oils3)):
        print(f"\n{model} (alpha = {1 if model == 'string' else 2}), symmetric case, "
              f"{n} edges per interface; oil {'area' if model == 'string' else 'volume'} "
              f"{', '.join(f'{o:g}' for o in oils)}")
        table = list(rows(model, oils, n))
        show(table)
        out += table
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=FIELDS)
            w.writeheader()
            w.writerows(out)
        print(f"\nwrote {len(out)} rows to {args.csv}")


if __name__ == "__main__":
    main()
