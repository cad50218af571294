"""Plots of a sweep's result (matplotlib, the optional extra ``[plot]``), in lisfem's style
(:mod:`lisfem.io.figure_style`): a line plot with error bars for one parameter (and a panel of
the error on a log scale below it when the bars are too small to see), a heat map with
labelled contours beside the map of its estimated error for two.

The value plotted is the one a sweep's repr prints: with an accuracy target the best estimate
``<q>_best`` and its ``<q>_best_error``, else the finest level's ``<q>`` and ``<q>_error``.
Angles in radians are shown in degrees; every axis and colour bar names its quantity in
mathtext and its unit (:mod:`lisfem.io.labels`, :mod:`lisfem.model.units`); a problem kind's
``labels`` give its symbols. Failed points are blank (a gap in the line, an empty cell).
"""

from __future__ import annotations

import numpy as np

from lisfem.io.figure_style import PALETTE, figure_style, new_figure, save_figure
from lisfem.io.labels import axis_label, in_degrees, number, symbol, unit_text

#: the quantity plotted after the problem kinds' own (their ``plot_quantities``,
#: :mod:`lisfem.model.kinds`), the first the rows have
PREFERRED = ("energy",)


def preferred() -> tuple:
    """The quantities a plot shows by default, in order: every registered kind's
    ``plot_quantities``, then :data:`PREFERRED`."""
    from lisfem.model.kinds import registered
    kinds = tuple(q for kind in registered() for q in kind.plot_quantities)
    return tuple(dict.fromkeys(kinds + PREFERRED))


def symbols() -> dict:
    """Every registered kind's ``labels`` (quantity -> mathtext symbol), for the axes."""
    from lisfem.model.kinds import registered
    out = {}
    for kind in registered():
        out.update(kind.labels or {})
    return out


def _quantity(rows):
    for q in preferred():
        if any(isinstance(r.get(q), float) for r in rows):
            return q
    for k in rows[0] if rows else ():
        if k.startswith("pressure_") and all(isinstance(r.get(k, 0.0), float) for r in rows):
            return k
    raise ValueError("the sweep has no numeric quantity to plot")


def values(rows, q: str):
    """``(value, error)`` arrays of quantity ``q`` over ``rows`` (the best estimate when the
    rows have one; NaN for a failed point or a missing error), angles in degrees."""
    def pick(r):
        if r is None or not r.get("success"):
            return np.nan, np.nan
        key = f"{q}_best" if f"{q}_best" in r else q
        v, e = r.get(key), r.get(f"{key}_error")
        v = float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else np.nan
        e = float(e) if isinstance(e, (int, float)) and not isinstance(e, bool) else np.nan
        return v, abs(e)
    v, e = (np.array(a, float) for a in zip(*map(pick, rows))) if rows else (np.array([]),) * 2
    if in_degrees(q):
        v, e = np.degrees(v), np.degrees(e)
    return v, e


def _parameter(rows, name):
    """The parameter's values (angles in radians shown in degrees)."""
    x = np.array([float(r[name]) for r in rows])
    return np.degrees(x) if in_degrees(name) else x


def _log_spaced(x) -> bool:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if len(x) < 3 or np.any(x <= 0) or x.max() / x.min() < 5:
        return False
    return np.ptp(np.diff(np.log(np.sort(x)))) < 0.1 * np.ptp(np.log(x))


def _log_axis(axis, set_scale, values) -> None:
    """A log scale; spanning at most two decades, labelled at 1, 2 and 5 times the powers of
    ten (matplotlib would label only some of them); the minor ticks carry no labels."""
    from matplotlib.ticker import LogFormatterSciNotation, LogLocator, NullFormatter
    set_scale("log")
    v = np.asarray(values, float)
    v = v[np.isfinite(v) & (v > 0)]
    if len(v) and np.log10(v.max() / v.min()) <= 2.0:
        axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0), numticks=30))
        axis.set_major_formatter(LogFormatterSciNotation(labelOnlyBase=False,
                                                         minor_thresholds=(np.inf, np.inf)))
    axis.set_minor_formatter(NullFormatter())


def plot_sweep(result, path, quantity: str | None = None, dpi: float = 200,
               title: str | None = None):
    """Write ``path`` (format by suffix; ``.pdf``/``.svg`` vector): ``quantity`` (default: the
    first of :func:`preferred` the rows have) against the parameter with its error bars, or, on
    the grid of the first two parameters (the line parameter on x), its heat map with labelled
    contours and, when the rows have errors, the map of the error beside it. ``title``
    (mathtext allowed) above it. Returns the figure."""
    rows = [r for r in result.rows if r is not None]
    q = quantity or _quantity(rows)
    names = list(result.parameters or (result.parameter,))
    syms = symbols()
    with figure_style():
        if len(names) == 1:
            fig = _line(rows, q, names[0], syms, dpi)
        else:
            fig = _grid(rows, q, names, syms, dpi)
        if title:
            fig.suptitle(title)
            fig.tight_layout()
    save_figure(fig, path, dpi=dpi)
    return fig


def _line(rows, q, name, syms, dpi):
    """The line plot; when the error bars are too small to see (the largest under 2% of the
    values' range), a panel below shows the estimated error on a log scale."""
    x = _parameter(rows, name)
    v, e = values(rows, q)
    order = np.argsort(x)
    x, v, e = x[order], v[order], e[order]
    has_err = bool(np.isfinite(e).any())
    big = float(np.nanmax(e)) if has_err else np.nan
    span = float(np.nanmax(v) - np.nanmin(v)) if np.isfinite(v).any() else 0.0
    panel = has_err and big > 0 and big < 0.02 * span
    fig = new_figure(4.6, 4.2 if panel else 3.3, dpi)
    if panel:
        ax, eax = fig.subplots(2, 1, sharex=True, gridspec_kw=dict(height_ratios=(3, 1)))
    else:
        ax, eax = fig.subplots(), None
    ax.plot(x, v, "-", color=PALETTE[0], lw=0.8, alpha=0.6)
    unit = "{}^\\circ" if unit_text(q) else ""
    if has_err:
        ax.errorbar(x, v, yerr=np.where(np.isfinite(e), e, 0.0), fmt="o", color=PALETTE[0],
                    ms=4, elinewidth=0.9,
                    label=f"error bars: estimated error, at most ${number(big)}{unit}$")
        ax.legend(loc="best")
    else:
        ax.plot(x, v, "o", color=PALETTE[0], ms=4)
    ax.set_ylabel(axis_label(q, syms))
    bottom = ax
    if panel:
        ok = np.isfinite(e) & (e > 0)
        eax.semilogy(x[ok], e[ok], "o-", color=PALETTE[1], ms=3.5, lw=0.8)
        unit_label = unit_text(q)
        eax.set_ylabel("error" + (f" {unit_label}" if unit_label else ""))
        from matplotlib.ticker import NullFormatter
        eax.yaxis.set_minor_formatter(NullFormatter())
        bottom = eax
    if _log_spaced(x):
        _log_axis(bottom.xaxis, bottom.set_xscale, x)
    bottom.set_xlabel(axis_label(name, syms))
    fig.tight_layout()
    return fig


def _grid(rows, q, names, syms, dpi):
    a, b = names[0], names[1]
    xa, xb = _parameter(rows, a), _parameter(rows, b)
    xs, ys = np.unique(xa), np.unique(xb)
    v, e = values(rows, q)
    Z = np.full((len(ys), len(xs)), np.nan)
    E = np.full_like(Z, np.nan)
    for i in range(len(rows)):
        j, k = np.searchsorted(ys, xb[i]), np.searchsorted(xs, xa[i])
        Z[j, k], E[j, k] = v[i], e[i]
    has_err = np.isfinite(E).any() and np.nanmax(E) > 0
    fig = new_figure(8.4 if has_err else 4.8, 3.4, dpi)
    axes = fig.subplots(1, 2 if has_err else 1, squeeze=False)[0]
    ax = axes[0]
    mesh = ax.pcolormesh(xs, ys, Z, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=axis_label(q, syms))
    if len(xs) > 1 and len(ys) > 1 and np.isfinite(Z).sum() > 3:
        cs = ax.contour(xs, ys, Z, colors="k", linewidths=0.6)
        ax.clabel(cs, fontsize=6.5)
    if has_err:
        from matplotlib.colors import LogNorm
        ok = np.isfinite(E) & (E > 0)
        em = ax2 = axes[1]
        em = ax2.pcolormesh(xs, ys, np.where(ok, E, np.nan), shading="nearest", cmap="magma",
                            norm=LogNorm(vmin=np.min(E[ok]), vmax=np.max(E[ok])))
        s = symbol(q, syms)
        err_name = f"estimated error of ${s}$" if "\\" in s or len(s) <= 2 else \
            f"estimated error of {s}"
        unit = unit_text(q)
        fig.colorbar(em, ax=ax2, label=err_name + (f" {unit}" if unit else ""))
    for axis in axes:
        axis.set_xlabel(axis_label(a, syms))
        axis.set_ylabel(axis_label(b, syms))
        if _log_spaced(xs):
            _log_axis(axis.xaxis, axis.set_xscale, xs)
        if _log_spaced(ys):
            _log_axis(axis.yaxis, axis.set_yscale, ys)
    if len(names) > 2:
        fig.suptitle(f"first values of {', '.join(names[2:])} only")
    fig.tight_layout()
    return fig
