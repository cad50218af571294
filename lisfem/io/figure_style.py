"""lisfem's one figure style: every plot lisfem draws is made and saved here (matplotlib, the
optional extra ``[plot]``).

``figure_style()``        a context manager: lisfem's rcParams (:data:`STYLE`) inside it, the
                          caller's own afterwards (``matplotlib.rc_context``; the user's global
                          rcParams are never changed)
``new_figure(w, h)``      a ``matplotlib.figure.Figure`` without pyplot (no GUI backend, no
                          global figure list; the Agg canvas renders it); sizes in inches
``save_figure(fig, path)``  writes by suffix: ``.png`` raster, ``.pdf``/``.svg``/``.eps``
                          vector; an unknown suffix is a ``ValueError`` naming it
``colors(n)``             ``n`` colours of the style's cycle (colour-blind-safe Okabe-Ito)

The style: serif text with mathtext in Computer Modern (``mathtext.fontset = "cm"``, no LaTeX
installation needed), 9 pt labels, inward ticks on all four sides, thin lines, no grid,
vector text kept as text (``svg.fonttype = "none"``; ``pdf.fonttype = 42``: TrueType, so
editors can change it and journals that refuse Type 3 fonts take it). matplotlib's own style sheets would need a file on disk; a dict is
the smallest.
"""

from __future__ import annotations

import contextlib
import os

#: the Okabe-Ito palette (colour-blind safe), black last
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442",
           "#000000")

#: lisfem's rcParams (applied only inside :func:`figure_style`)
STYLE = {
    "font.family": "serif",
    "font.serif": ["DejaVu Serif", "Times New Roman", "Times"],
    "mathtext.fontset": "cm",
    "font.size": 9.0,
    "axes.labelsize": 9.0,
    "axes.titlesize": 9.5,
    "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.linewidth": 0.7,
    "lines.linewidth": 1.3,
    "lines.markersize": 4.5,
    "errorbar.capsize": 2.0,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.top": True,
    "ytick.right": True,
    "xtick.major.width": 0.7,
    "ytick.major.width": 0.7,
    "legend.frameon": False,
    "axes.grid": False,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.03,
    "svg.fonttype": "none",
    "pdf.fonttype": 42,
    "ps.fonttype": 42,
}

#: suffixes written as vector files (the rest of matplotlib's formats are raster)
VECTOR = (".pdf", ".svg", ".eps", ".ps")


@contextlib.contextmanager
def figure_style(**overrides):
    """lisfem's :data:`STYLE` (updated by ``overrides``, rcParams names) for the ``with``
    block; the caller's rcParams are restored on leaving it, even on an error."""
    import matplotlib
    from cycler import cycler
    params = dict(STYLE, **{"axes.prop_cycle": cycler(color=list(PALETTE))})
    params.update(overrides)
    with matplotlib.rc_context(params):
        yield


def colors(n: int) -> list:
    """``n`` colours of the style's cycle (repeating after :data:`PALETTE`'s length)."""
    return [PALETTE[k % len(PALETTE)] for k in range(n)]


def new_figure(width: float = 5.0, height: float = 3.6, dpi: float = 150):
    """A matplotlib ``Figure`` of ``width`` x ``height`` inches, made without pyplot (call it
    inside :func:`figure_style` so the style's rcParams apply to what is drawn)."""
    from matplotlib.figure import Figure
    return Figure(figsize=(width, height), dpi=dpi)


def check_suffix(path) -> str:
    """The lower-case suffix of ``path`` if matplotlib can write it; ``ValueError`` naming
    the suffix and the formats it can write otherwise."""
    from matplotlib.backend_bases import FigureCanvasBase
    suffix = os.path.splitext(str(path))[1].lower()
    formats = FigureCanvasBase.get_supported_filetypes()
    if suffix[1:] not in formats:
        raise ValueError(f"{path}: unknown image format {suffix or '(no suffix)'!r}; use one "
                         f"of {', '.join('.' + k for k in sorted(formats))}")
    return suffix


def save_figure(fig, path, dpi: float | None = None) -> str:
    """Write ``fig`` to ``path``, the format by its suffix (``.pdf``/``.svg`` vector, ``.png``
    raster at ``dpi``, default the figure's); returns the suffix. Saved inside
    :func:`figure_style`, so the style's save settings apply."""
    import logging
    suffix = check_suffix(path)
    # fontTools, embedding the TrueType fonts in a PDF, logs a warning per font that its
    # timestamps predate 1970 (DejaVu's do); harmless, so quiet for the save
    quiet = logging.getLogger("fontTools.ttLib.tables._h_e_a_d")
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        with figure_style():
            fig.savefig(path, **({} if dpi is None else {"dpi": dpi}))
    finally:
        quiet.setLevel(level)
    return suffix
