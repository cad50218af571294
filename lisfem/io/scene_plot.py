"""Scene plots fit for a paper: the whole drop, named interfaces, equal axes, a title that says
what the scene is, insets where the physics is small (matplotlib, the extra ``[plot]``).

``plot_scene(scene, ax=None, ...)``   draws into ``ax`` (a new styled figure when None);
                                      returns the axes
``save_scene(path, scene, ...)``      the same to a file, format by suffix (``.png``, ``.pdf``,
                                      ``.svg``: :func:`lisfem.io.figure_style.save_figure`)

What is drawn:

- **The whole drop.** A half scene is mirrored in ``x = 0`` and drawn whole: in the string model
  when a curve ends on a constraint that is the line ``x = 0`` (:func:`is_half_scene`); in the
  axisymmetric model always, the meridian ``(r, z)`` on both sides of the axis (the tick labels
  then read ``|r|``). The mirror line or axis is a thin dash-dot line.
- **Named interfaces**, one colour each (:mod:`lisfem.io.figure_style`), both halves alike; the
  legend shows the problem kind's display names (``ProblemKind.scene_figure``'s ``names``,
  :mod:`lisfem.model.kinds`), else the scene's own names. Landmarks are small dots; a
  substrate (a constraint that is the line ``y = 0``) a grey line.
- **Axes** in the scene's coordinates (``x, y`` or ``r, z``; ``length_unit`` names their unit
  when the caller knows it), equal aspect.
- **A title** that says what the scene is: the kind's ``title``, else the builder's kind
  (``scene.metadata["kind"]``) or a datafile's first comment sentence, with the model.
- **An inset** of the first box of the kind's ``zoom`` (scene coordinates of the half the
  scene holds), drawn magnified in the upper corner that hides the fewest curve points (the
  plot's top raised until it hides none), with its frame marked on the scene.
"""

from __future__ import annotations

import os
import re

import numpy as np

from lisfem.io.figure_style import PALETTE, figure_style, new_figure, save_figure

MODEL_TEXT = {"string": "2D (string model)", "axisymmetric": "3D axisymmetric"}


# ----------------------------------------------------------------------------- what to draw


def hints(scene) -> dict:
    """The problem kind's ``scene_figure(scene)`` (``title``, ``names``, ``zoom``), or ``{}``."""
    from lisfem.model.kinds import kind_of
    kind = kind_of(scene)
    if kind is None or kind.scene_figure is None:
        return {}
    return dict(kind.scene_figure(scene) or {})


def _is_line(formula, at_x: bool, scale: float) -> bool:
    """Does ``formula(x, y)`` vanish on the whole line ``x = 0`` (``at_x``) or ``y = 0``, and
    not off it."""
    try:
        pts = [(0.0, 0.3 * scale), (0.0, -0.7 * scale), (0.0, 1.9 * scale)]
        off = (0.5 * scale, 0.3 * scale)
        if not at_x:
            pts = [(b, a) for a, b in pts]
            off = off[::-1]
        on = [abs(float(formula(np.float64(a), np.float64(b)))) for a, b in pts]
        return max(on) <= 1e-12 * scale and abs(float(formula(*map(np.float64, off)))) > 0
    except Exception:            # a formula that does not take plain floats is not a line
        return False


def _scale(scene) -> float:
    V = np.asarray(scene.vertices, float)
    span = float(np.max(np.ptp(V, axis=0))) if len(V) else 1.0
    return span if span > 0 else 1.0


def is_half_scene(scene) -> bool:
    """Is ``scene`` half of a mirror-symmetric one: the axisymmetric model always (its meridian
    is half of the section), the string model when a curve's end vertex lies on an equality
    constraint that is the line ``x = 0`` and no vertex is at ``x < 0``."""
    if scene.model == "axisymmetric":
        return True
    V = np.asarray(scene.vertices, float)
    scale = _scale(scene)
    if len(V) == 0 or V[:, 0].min() < -1e-9 * scale:
        return False
    E = np.asarray(scene.edges, dtype=np.int64).reshape(-1, 2)
    degree = np.bincount(E.ravel(), minlength=len(V))
    lines = [c.side == 0 and _is_line(c.formula, True, scale) for c in scene.constraints]
    for v in np.flatnonzero(degree == 1):
        if any(lines[c] for c in scene.vertex_constraints[v]):
            return True
    return False


def has_substrate(scene) -> bool:
    """Does a constraint of the scene lie on the line ``y = 0`` (a substrate or wall)."""
    scale = _scale(scene)
    return any(_is_line(c.formula, False, scale) for c in scene.constraints)


def _datafile_sentence(path) -> str | None:
    """The first sentence of a datafile's opening comment, without its ``name.fe --`` prefix,
    on at most two lines of 72 characters."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            lines = []
            for line in fh:
                s = line.strip()
                if not s.startswith("//") or not s[2:].strip():
                    break
                lines.append(s[2:].strip())
    except OSError:
        return None
    text = " ".join(lines)
    text = re.sub(r"^\S+\.fe\s+--\s+", "", text)
    m = re.match(r"(.+?[.:;])(\s|$)", text)
    text = (m.group(1) if m else text).rstrip(".:;").strip()
    if not text:
        return None
    if text.count("(") > text.count(")"):         # the sentence ended inside a parenthesis
        text = text[:text.rfind("(")].rstrip(" ,")
    first = text.split(" ", 1)[0]
    if not any(c in first for c in "._"):          # not a file or variable name
        text = text[0].upper() + text[1:]
    import textwrap
    lines = textwrap.wrap(text, 72, max_lines=2, placeholder=" ...")
    return "\n".join(lines)


def model_text(scene) -> str:
    """The model in words (``2D (string model)``, ``3D axisymmetric``)."""
    return MODEL_TEXT.get(scene.model, scene.model)


def parameters_text(scene, limit: int = 5) -> str:
    """The builder's first ``limit`` numbers (``scene.metadata``'s numeric entries but the
    resolution) as ``volume = $1$, $\\theta_{\\rm young} = 57.3^\\circ$``
    (:func:`lisfem.io.labels.value_text`; angles in degrees), or ``""``."""
    from lisfem.io.labels import value_text
    items = [(k, v) for k, v in dict(scene.metadata or {}).items()
             if k != "resolution" and isinstance(v, (int, float, np.floating))
             and not isinstance(v, bool)]
    return ", ".join(value_text(k, float(v)) for k, v in items[:limit])


def default_title(scene) -> str:
    """What the scene is, without the problem kind's help: the builder's kind in words
    (``Sessile drop, 3D axisymmetric``), a datafile's first comment sentence, or the model."""
    meta = dict(scene.metadata or {})
    if isinstance(meta.get("kind"), str):
        what = meta["kind"].replace("_", " ")
        line = parameters_text(scene)
        return f"{what[0].upper() + what[1:]}, {model_text(scene)}" + ("\n" + line if line else "")
    source = meta.get("source")
    if isinstance(source, str) and os.path.isfile(source):
        sentence = _datafile_sentence(source)
        if sentence:
            return sentence
    return f"Scene, {model_text(scene)}"


# ----------------------------------------------------------------------------- drawing


def _curves(scene, mirror: bool):
    """``{interface index: (xs, ys)}``: NaN-separated segments of each interface, the mirror
    image after the scene's own half when ``mirror``."""
    from lisfem.io.export import sampled_curves
    P, E, owner = sampled_curves(scene)
    P = np.asarray(P, float)
    E = np.asarray(E, dtype=np.int64).reshape(-1, 2)
    iface = np.asarray(scene.edge_interface, dtype=np.int64)[np.asarray(owner, np.int64)]
    out = {}
    for k in np.unique(iface):
        idx = np.flatnonzero(iface == k)
        parts_x, parts_y = [], []
        for sgn in ((1.0, -1.0) if mirror else (1.0,)):
            seg = P[E[idx]]
            gap = np.full(len(idx), np.nan)
            parts_x.append(np.column_stack([sgn * seg[:, 0, 0], sgn * seg[:, 1, 0], gap]).ravel())
            parts_y.append(np.column_stack([seg[:, 0, 1], seg[:, 1, 1], gap]).ravel())
        out[int(k)] = (np.concatenate(parts_x), np.concatenate(parts_y))
    return out


def _draw(ax, scene, curves, names, mirror, landmarks=True, lw=None, legend=True):
    """The curves, landmarks, substrate and mirror line into ``ax``."""
    for k, (xs, ys) in curves.items():
        label = names[k] if legend and k < len(names) else None
        ax.plot(xs, ys, color=PALETTE[k % len(PALETTE)], label=label, solid_capstyle="round",
                **({} if lw is None else {"lw": lw}))
    if landmarks and scene.landmarks:
        V = np.asarray(scene.vertices, float)[list(scene.landmarks.values())]
        xs = np.r_[V[:, 0], -V[:, 0]] if mirror else V[:, 0]
        ys = np.r_[V[:, 1], V[:, 1]] if mirror else V[:, 1]
        ax.plot(xs, ys, "o", color="k", ms=2.2, zorder=5, label=None)


def _limits(curves, pad: float = 0.06):
    xs = np.concatenate([c[0] for c in curves.values()])
    ys = np.concatenate([c[1] for c in curves.values()])
    x0, x1, y0, y1 = np.nanmin(xs), np.nanmax(xs), np.nanmin(ys), np.nanmax(ys)
    d = pad * max(x1 - x0, y1 - y0, 1e-300)
    return x0 - d, x1 + d, y0 - d, y1 + d


def _points_in(curves, box) -> int:
    x0, x1, y0, y1 = box
    n = 0
    for xs, ys in curves.values():
        ok = np.isfinite(xs)
        n += int(np.sum((xs[ok] >= x0) & (xs[ok] <= x1) & (ys[ok] >= y0) & (ys[ok] <= y1)))
    return n


def _dense(curves, n: int = 20):
    """The curves with ``n`` points per segment (to find where an inset would cover them)."""
    out = {}
    t = np.linspace(0.0, 1.0, n)
    for k, (xs, ys) in curves.items():
        a = np.column_stack([xs[0::3], ys[0::3]])
        b = np.column_stack([xs[1::3], ys[1::3]])
        p = a[:, None, :] + (b - a)[:, None, :] * t[None, :, None]
        out[k] = (p[..., 0].ravel(), p[..., 1].ravel())
    return out


def _place_inset(curves, lim, size):
    """Where the inset goes: ``(corner box in data coordinates, limits)``, the upper corner
    that covers the fewest curve points, the limits raised until it covers none (at most a
    doubling of the height)."""
    x0, x1, y0, y1 = lim
    dense = _dense(curves)
    best = None
    for grow in np.linspace(0.0, 1.0, 11):
        top = y1 + grow * (y1 - y0)
        w, h = size[0] * (x1 - x0), size[1] * (top - y0)
        for corner in ("right", "left"):
            bx = (x1 - w, x1) if corner == "right" else (x0, x0 + w)
            box = (bx[0], bx[1], top - h, top)
            n = _points_in(dense, box)
            if best is None or n < best[0]:
                best = (n, corner, (x0, x1, y0, top))
            if n == 0:
                return corner, (x0, x1, y0, top)
    return best[1], best[2]


def _is_surface(obj) -> bool:
    """A Surface, or a SurfaceSolution (its ``scene`` a Surface)."""
    return getattr(getattr(obj, "scene", obj), "model", None) == "surface"


def plot_scene(scene, ax=None, *, mirror="auto", title="auto", names=None, zoom="auto",
               length_unit: str | None = None, landmarks: bool = True, legend: bool = True):
    """Draw ``scene`` (see the module docstring) into ``ax``; returns ``ax``.

    ``mirror``: ``"auto"`` (:func:`is_half_scene`), True or False. ``title``: ``"auto"``
    (the kind's, else :func:`default_title`), a text, or None. ``names``: interface name ->
    legend text (default: the kind's display names). ``zoom``: ``"auto"`` (the kind's boxes),
    a list of ``(x0, x1, y0, y1)`` boxes, or None. ``length_unit``: the coordinates' unit in
    the axis labels (mathtext allowed), when known. The insets are ``ax.child_axes``.
    A surface goes to :func:`lisfem.io.surface_export.plot_surface` (``ax`` then 3D axes).
    """
    if _is_surface(scene):
        from lisfem.io.surface_export import plot_surface
        return plot_surface(scene, ax, title=title, names=names, legend=legend)
    own = ax is None
    with figure_style():
        if own:
            fig = new_figure(5.6, 3.4)
            ax = fig.subplots()
        h = hints(scene)
        half = is_half_scene(scene) if mirror == "auto" else bool(mirror)
        display = dict(h.get("names") or {})
        display.update(names or {})
        labels = [display.get(n, n) for n in (scene.interface_names or ("curve",))]
        curves = _curves(scene, half)
        _draw(ax, scene, curves, labels, half, landmarks,
              legend=legend and len(scene.interface_names) > 1)
        lim = _limits(curves)
        boxes = list(h.get("zoom") or ()) if zoom == "auto" else list(zoom or ())
        size = (0.36, 0.42)
        corner = None
        if boxes:
            corner, lim = _place_inset(curves, lim, size)
        if has_substrate(scene):
            ax.axhline(0.0, color="0.55", lw=0.8, zorder=0)
        if half:
            ax.axvline(0.0, color="0.6", lw=0.6, ls="-.", zorder=0)
        ax.set_xlim(lim[0], lim[1])
        ax.set_ylim(lim[2], lim[3])
        ax.set_aspect("equal", adjustable="box")
        axi = scene.model == "axisymmetric"
        unit = f" ({length_unit})" if length_unit else ""
        ax.set_xlabel(("$r$" if axi else "$x$") + unit)
        ax.set_ylabel(("$z$" if axi else "$y$") + unit)
        if axi and half:
            from matplotlib.ticker import FuncFormatter
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, pos: f"{abs(v):g}"))
        if title == "auto":
            title = h.get("title") or default_title(scene)
        if title:
            ax.set_title(title)
        if legend and len(scene.interface_names) > 1:
            where = {"right": "upper left", "left": "upper right"}.get(corner, "best")
            ax.legend(loc=where, handlelength=1.6)
        for box in boxes[:1]:
            _inset(ax, scene, curves, labels, box, corner, size, landmarks)
    return ax


def _inset(ax, scene, curves, labels, box, corner, size, landmarks):
    """One magnified inset of ``box`` in the chosen upper corner of ``ax``."""
    x0, x1, y0, y1 = (float(v) for v in box)
    w, h = size
    bounds = [1.0 - w - 0.015, 1.0 - h - 0.02, w, h] if corner == "right" \
        else [0.015, 1.0 - h - 0.02, w, h]
    ins = ax.inset_axes(bounds)
    _draw(ins, scene, curves, labels, False, landmarks, lw=1.1, legend=False)
    if has_substrate(scene):
        ins.axhline(0.0, color="0.55", lw=0.8, zorder=0)
    # the box widened to the inset's shape, so equal aspect keeps the limits
    X0, X1 = ax.get_xlim()
    Y0, Y1 = ax.get_ylim()
    shape = (w * (X1 - X0)) / (h * (Y1 - Y0))        # the inset's width / height, in length
    cx, cy, bw, bh = 0.5 * (x0 + x1), 0.5 * (y0 + y1), x1 - x0, y1 - y0
    bw, bh = max(bw, shape * bh), max(bh, bw / shape)
    ins.set_xlim(cx - bw / 2, cx + bw / 2)
    ins.set_ylim(cy - bh / 2, cy + bh / 2)
    ins.set_aspect("equal", adjustable="box")
    ins.tick_params(labelsize=6.5, length=2)
    for s in ins.spines.values():
        s.set_linewidth(0.6)
    ax.indicate_inset_zoom(ins, edgecolor="0.35", lw=0.6)
    return ins


def save_scene(path, scene, *, dpi: float = 200, width: float = 5.6, height: float = 3.4,
               **kwargs):
    """:func:`plot_scene` to ``path`` (format by suffix; ``.pdf``/``.svg`` vector); returns the
    figure. ``kwargs`` go to :func:`plot_scene` (a surface: to
    :func:`lisfem.io.surface_export.save_surface`, 3D)."""
    if _is_surface(scene):
        from lisfem.io.surface_export import save_surface
        return save_surface(path, scene, dpi=dpi, **kwargs)
    with figure_style():
        fig = new_figure(width, height, dpi)
        ax = fig.subplots()
        plot_scene(scene, ax, **kwargs)
    save_figure(fig, path, dpi=dpi)
    return fig

