"""Plots of a sweep's result (matplotlib, the optional extra ``[plot]``): a line plot for one
parameter, a labelled heat map with contours for two."""

from __future__ import annotations

import numpy as np

from lisfem.model.units import RADIAN, angle_unit

#: the quantity plotted after the problem kinds' own (their ``plot_quantities``,
#: :mod:`lisfem.model.kinds`), the first the rows have (an angle in radians is shown in
#: degrees; the axes name their units, :mod:`lisfem.model.units`)
PREFERRED = ("energy",)


def preferred() -> tuple:
    """The quantities a plot shows by default, in order: every registered kind's
    ``plot_quantities``, then :data:`PREFERRED`."""
    from lisfem.model.kinds import registered
    kinds = tuple(q for kind in registered() for q in kind.plot_quantities)
    return tuple(dict.fromkeys(kinds + PREFERRED))


def _quantity(rows):
    for q in preferred():
        if any(isinstance(r.get(q), float) for r in rows):
            return q
    for k in rows[0] if rows else ():
        if k.startswith("pressure_") and all(isinstance(r.get(k, 0.0), float) for r in rows):
            return k
    raise ValueError("the sweep has no numeric quantity to plot")


def _axis(name: str) -> str:
    """A parameter's axis label with its unit when it is an angle (:mod:`lisfem.model.units`)."""
    unit = angle_unit(name)
    return name if unit is None else f"{name} [{'rad' if unit == RADIAN else 'deg'}]"


def plot_sweep(result, path, quantity: str | None = None) -> None:
    """Write ``path`` (PNG by suffix): ``quantity`` (default: the first of :func:`preferred`
    the rows have) against the parameter, or on the grid of the first two parameters (the
    line parameter on x) as a heat map with labelled contours. Failed points are blank."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [r for r in result.rows if r is not None]
    q = quantity or _quantity(rows)
    deg = angle_unit(q) == RADIAN           # shown in degrees
    label = f"{q} [deg]" if angle_unit(q) is not None else q

    def val(r):
        v = r.get(q)
        if not isinstance(v, float) or not r.get("success"):
            return np.nan
        return float(np.degrees(v)) if deg else v

    names = list(result.parameters or (result.parameter,))
    fig, ax = plt.subplots(figsize=(6, 4.5))
    if len(names) == 1:
        x = [r[names[0]] for r in rows]
        ax.plot(x, [val(r) for r in rows], "o-")
        ax.set_xlabel(_axis(names[0]))
        ax.set_ylabel(label)
    else:
        a, b = names[0], names[1]
        xs = sorted({r[a] for r in rows})
        ys = sorted({r[b] for r in rows})
        Z = np.full((len(ys), len(xs)), np.nan)
        for r in rows:
            Z[ys.index(r[b]), xs.index(r[a])] = val(r)
        mesh = ax.pcolormesh(xs, ys, Z, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=label)
        if len(xs) > 1 and len(ys) > 1 and np.isfinite(Z).sum() > 3:
            cs = ax.contour(xs, ys, Z, colors="k", linewidths=0.8)
            ax.clabel(cs, fontsize=8)
        ax.set_xlabel(_axis(a))
        ax.set_ylabel(_axis(b))
        if len(names) > 2:
            ax.set_title(f"first values of {', '.join(names[2:])} only", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
