"""lisfem's figures (issue 35, item 2): scene plots, sweep plots and the reproduce figures in one
style, read back from the matplotlib Figure objects (labels, legends, line data, insets, error
bars), never from pixels. The scenes are the builders' coarse initial shapes (a plot draws any
scene; no solve is needed to check what is drawn)."""

import json
import math
from dataclasses import replace
import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="matplotlib (the [plot] extra) is not installed")

from lisfem.exact import catalogue                       # noqa: E402
from lisfem.io import labels, scene_plot, sweep_plot     # noqa: E402
from lisfem.io.figure_style import STYLE, figure_style   # noqa: E402
from lisfem.lis.droplet import lis_droplet               # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEG = math.radians


def _lis(model):
    return lis_droplet(model, theta_o=DEG(40), theta_w=DEG(160), theta_g=DEG(160),
                       theta_ow_cb=DEG(15), theta_og_cb=DEG(15), droplet_volume=1.0,
                       oil_volume=0.02, resolution=8)


def _plot(scene, **kw):
    from lisfem.io.figure_style import new_figure
    fig = new_figure()
    ax = fig.subplots()
    scene_plot.plot_scene(scene, ax, **kw)
    return fig, ax


def _half_bars(container):
    """The half lengths of an errorbar container's vertical bars (a NaN point has none)."""
    segs = [np.asarray(sg) for sg in container.lines[2][0].get_segments()]
    return [0.5 * abs(sg[1][1] - sg[0][1]) for sg in segs if len(sg) == 2]


def _curve_lines(ax):
    """The interface lines (labelled or not), without the landmarks' markers and the axis and
    substrate lines."""
    return [ln for ln in ax.get_lines() if ln.get_linestyle() == "-" and len(ln.get_xdata()) > 2]


# --------------------------------------------------------------------------- labels


@pytest.mark.parametrize("name, expected", [
    ("theta_app", r"$\theta_{\rm app}$ ($^\circ$)"),
    ("theta_app_deg", r"$\theta_{\rm app}$ ($^\circ$)"),
    ("delta_cos_theta_app", r"$\Delta \cos \theta_{\rm app}$"),
    ("h_over_r_wg", r"$h/r_{\rm wg}$"),
    ("cos_theta_app", r"$\cos \theta_{\rm app}$"),
    ("theta_app_error", r"$\delta(\theta_{\rm app})$ ($^\circ$)"),
    ("energy", "energy"),
    ("pressure_drop", "pressure drop"),
])
def test_axis_labels_are_mathtext_with_units(name, expected):
    assert labels.axis_label(name) == expected


def test_kind_symbols_and_values():
    syms = {"pressure_ratio": r"-\Delta P_{\rm wg}/\Delta P_{\rm og}"}
    assert labels.axis_label("pressure_ratio", syms) == r"$-\Delta P_{\rm wg}/\Delta P_{\rm og}$"
    assert labels.value_text("theta_o", DEG(10)) == r"$\theta_{\rm o} = 10^\circ$"
    assert labels.value_text("theta_o_deg", 10.0) == r"$\theta_{\rm o} = 10^\circ$"
    assert labels.number(2.1e-5) == r"2.1\times10^{-5}" and labels.number(0.5) == "0.5"


def test_every_label_renders_as_mathtext():
    from matplotlib.mathtext import MathTextParser
    parser = MathTextParser("path")
    for name in ("theta_app", "delta_cos_theta_app", "h_over_r_wg", "theta_ow_cb_deg",
                 "theta_app_error", "r_og_fit3"):
        parser.parse(labels.axis_label(name).split(" (")[0])
    parser.parse(labels.value_text("theta_young", 1.0))


# --------------------------------------------------------------------------- scene plots


def test_lis_scene_whole_named_titled_with_ridge_inset():
    for model in ("string", "axisymmetric"):
        scene = _lis(model)
        fig, ax = _plot(scene)
        lines = _curve_lines(ax)
        assert len(lines) == 3
        for ln in lines:          # both halves: the x range symmetric about the mirror/axis
            x = np.asarray(ln.get_xdata(), float)
            assert np.nanmin(x) == -np.nanmax(x) and np.nanmax(x) > 0
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        assert legend == ["droplet-gas (wg)", "lubricant-droplet (ow)", "lubricant-gas (og)"]
        title = ax.get_title()
        assert "liquid-infused surface" in title and r"$\theta_{\rm o} = 40^\circ$" in title
        assert r"\theta_{\rm ow}^{\rm CB} = 15^\circ" in title and ".fe" not in title
        assert ax.get_xlabel() == ("$x$" if model == "string" else "$r$")
        assert ax.get_aspect() == 1.0
        # the inset is the wetting ridge: it holds the triple point and both contacts
        assert len(ax.child_axes) == 1
        inset = ax.child_axes[0]
        V = np.asarray(scene.vertices)
        (x0, x1), (y0, y1) = inset.get_xlim(), inset.get_ylim()
        for lm in ("triple", "contact_ow", "contact_og"):
            x, y = V[scene.landmarks[lm]]
            assert x0 < x < x1 and y0 < y < y1
        assert x1 - x0 < 0.5 * (ax.get_xlim()[1] - ax.get_xlim()[0])     # magnified
        fig.canvas.draw()         # renders (the mathtext parses)


def test_any_kind_names_titles_and_zooms_through_its_hooks():
    """The core knows no LIS word: a kind registered by hand gives a scene its legend names,
    title, inset and symbols."""
    from lisfem.model import kinds
    kind = kinds.register(kinds.ProblemKind(
        name="test_drop", matches=lambda s: s.metadata.get("kind") == "test_plot_drop",
        labels={"volume": r"\mathcal{V}"},
        scene_figure=lambda s: dict(title="My drop", names={"surface": "liquid-air"},
                                    zoom=[(0.5, 0.9, -0.05, 0.2)])))
    try:
        scene = catalogue.sessile_drop("string", resolution=8)
        scene = replace(scene, interface_names=("surface", "other"),
                        edge_interface=np.r_[np.zeros(4, int), np.ones(4, int)],
                        metadata={**scene.metadata, "kind": "test_plot_drop"})
        fig, ax = _plot(scene)
        assert ax.get_title() == "My drop" and len(ax.child_axes) == 1
        assert [t.get_text() for t in ax.get_legend().get_texts()] == ["liquid-air", "other"]
        (x0, x1), (y0, y1) = ax.child_axes[0].get_xlim(), ax.child_axes[0].get_ylim()
        slack = 0.01 * (0.9 - 0.5)     # the box, widened to the inset's shape, holds the zoom
        assert x0 < 0.5 + slack and x1 > 0.9 - slack and y0 < -0.05 + slack and y1 > 0.2 - slack
        assert labels.axis_label("volume", sweep_plot.symbols()) == r"$\mathcal{V}$"
    finally:
        kinds._KINDS.pop(kind.name)
    assert sweep_plot.symbols().get("volume") is None


def test_axisymmetric_ticks_read_the_radius_on_both_sides():
    fig, ax = _plot(catalogue.sessile_drop("axisymmetric", resolution=8))
    fig.canvas.draw()
    ticks = {t.get_text() for t in ax.get_xticklabels() if t.get_text()}
    assert ticks and not any(t.startswith(("-", "\u2212")) for t in ticks)


def test_builder_scenes_titles_mirror_and_no_inset():
    sessile = catalogue.sessile_drop("string", theta_young=1.0, gravity=1.0, resolution=8)
    fig, ax = _plot(sessile)
    title = ax.get_title()
    assert title.startswith("Sessile drop, 2D (string model)")
    assert r"\theta_{\rm young} = 57.3^\circ" in title
    assert ax.get_legend() is None and not ax.child_axes        # one interface, no zoom
    x = np.asarray(_curve_lines(ax)[0].get_xdata(), float)
    assert np.nanmin(x) == -np.nanmax(x)
    # a closed bubble is not half of anything: drawn as it is
    bubble = catalogue.free_bubble("string", resolution=8)
    assert not scene_plot.is_half_scene(bubble)
    fig, ax = _plot(bubble)
    x = np.asarray(_curve_lines(ax)[0].get_xdata(), float)
    V = np.asarray(bubble.vertices)
    assert np.nanmax(x) == V[:, 0].max() and np.nanmin(x) == V[:, 0].min()
    assert scene_plot.is_half_scene(catalogue.pendant_drop("string", resolution=8))


def test_datafile_scene_title_is_its_description_and_half_scene_found():
    from lisfem.evolver.solve_file import prepare_scene
    scene = prepare_scene(os.path.join(ROOT, "datafiles", "sessile_drop_2d.fe"), resolution=8)
    assert scene_plot.is_half_scene(scene)           # constraint 1 is "x = 0"
    title = scene_plot.default_title(scene)
    assert title.startswith("A 2D sessile drop with Young angle") and ".fe" not in title


def test_caller_overrides_names_title_zoom():
    fig, ax = _plot(_lis("string"), names={"wg": "water-gas"}, title="Fig. 1", zoom=None,
                    mirror=False, length_unit="mm")
    assert ax.get_title() == "Fig. 1" and not ax.child_axes
    assert [t.get_text() for t in ax.get_legend().get_texts()][0] == "water-gas"
    assert ax.get_xlabel() == "$x$ (mm)"
    assert all(np.nanmin(ln.get_xdata()) >= 0 for ln in _curve_lines(ax))


@pytest.mark.parametrize("suffix, magic", [(".pdf", b"%PDF"), (".svg", b"<?xml"),
                                           (".png", b"\x89PNG")])
def test_suffix_chooses_the_format(tmp_path, suffix, magic):
    path = tmp_path / f"scene{suffix}"
    scene_plot.save_scene(path, _lis("axisymmetric"), dpi=60)
    data = path.read_bytes()
    assert data.startswith(magic)
    if suffix == ".svg":        # vector, its text kept as text: the legend is searchable
        assert b"<path" in data and b"droplet-gas (wg)" in data


def test_pdf_embeds_truetype_quietly(tmp_path, caplog):
    """Journals refuse Type 3 fonts: the PDF embeds TrueType (``pdf.fonttype = 42``), and
    fontTools' warnings about the fonts' old timestamps are kept off the user's screen."""
    import logging
    with caplog.at_level(logging.WARNING):
        scene_plot.save_scene(tmp_path / "s.pdf", _lis("string"))
    data = (tmp_path / "s.pdf").read_bytes()
    assert b"/FontFile2" in data and b"/Type3" not in data
    assert not [r for r in caplog.records if r.name.startswith("fontTools")]


def test_unknown_suffix_is_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown image format '.xyz'"):
        scene_plot.save_scene(tmp_path / "s.xyz", _lis("string"))


def test_style_leaves_the_users_rcparams_alone(tmp_path):
    import matplotlib
    before = dict(matplotlib.rcParams)
    with figure_style():
        assert matplotlib.rcParams["mathtext.fontset"] == STYLE["mathtext.fontset"]
    scene_plot.save_scene(tmp_path / "a.png", _lis("string"), dpi=50)
    assert dict(matplotlib.rcParams) == before


def test_clean_process_agg_no_pyplot(tmp_path):
    """A fresh interpreter without a display: the scene is written, pyplot never imported, the
    backend not switched."""
    code = (
        "import sys, math, matplotlib\n"
        "from lisfem.exact import catalogue\n"
        "from lisfem.io.scene_plot import save_scene\n"
        "backend = matplotlib.get_backend()\n"
        f"save_scene({str(tmp_path / 'd.pdf')!r}, catalogue.sessile_drop('axisymmetric',"
        " resolution=8))\n"
        "print('pyplot' if 'matplotlib.pyplot' in sys.modules else 'no pyplot',"
        " matplotlib.get_backend() == backend)\n")
    env = dict(os.environ, PYTHONPATH=ROOT, MPLBACKEND="Agg")
    env.pop("DISPLAY", None)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         cwd=str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["no", "pyplot", "True"]
    assert (tmp_path / "d.pdf").read_bytes().startswith(b"%PDF")


# --------------------------------------------------------------------------- sweep plots


def _rows(errors=True, best=False):
    rows = []
    for k, v in enumerate(np.geomspace(0.002, 0.02, 5)):
        row = dict(oil_volume=float(v), success=k != 2, theta_app=DEG(80 - 100 * v))
        if errors:
            row["theta_app_error"] = DEG(1e-3 * (k + 1))
        if best:
            row.update(theta_app_best=DEG(80 - 100 * v), theta_app_best_error=DEG(2e-3))
        rows.append(row)
    return rows


def test_line_plot_has_error_bars_from_the_error_columns(tmp_path):
    res = SimpleNamespace(rows=_rows(), parameter="oil_volume", parameters=())
    fig = sweep_plot.plot_sweep(res, tmp_path / "line.svg", quantity="theta_app",
                                title=r"$\theta_{\rm o} = 40^\circ$")
    assert fig._suptitle.get_text() == r"$\theta_{\rm o} = 40^\circ$"   # 3.6: no get_suptitle
    ax, eax = fig.axes          # the bars are too small to see: the error's panel below
    assert ax.get_ylabel() == r"$\theta_{\rm app}$ ($^\circ$)"
    assert eax.get_xlabel() == r"$V_{\rm o}$"         # the LIS kind's symbol
    assert eax.get_xscale() == "log" and eax.get_yscale() == "log"   # geometric values
    assert eax.get_ylabel() == r"error ($^\circ$)"
    shown = eax.get_lines()[0].get_ydata()
    assert np.allclose(shown, [1e-3 * (k + 1) for k in range(5) if k != 2], rtol=1e-9)
    bars = [c for c in ax.containers if c.__class__.__name__ == "ErrorbarContainer"]
    assert len(bars) == 1
    half = sorted(_half_bars(bars[0]))
    # the bars are the errors, in degrees; the failed point (k = 2) is blank
    expected = sorted(1e-3 * (k + 1) for k in range(5) if k != 2)
    assert np.allclose(half[-len(expected):], expected, rtol=1e-9)
    y = bars[0].lines[0].get_ydata()
    assert np.isnan(y[2]) and np.isfinite(np.delete(y, 2)).all()
    assert (tmp_path / "line.svg").read_bytes().startswith(b"<?xml")


def test_visible_error_bars_need_no_error_panel(tmp_path):
    rows = [dict(r, theta_app_error=DEG(0.2)) for r in _rows()]
    res = SimpleNamespace(rows=rows, parameter="oil_volume", parameters=())
    fig = sweep_plot.plot_sweep(res, tmp_path / "line.png", quantity="theta_app", dpi=50)
    assert len(fig.axes) == 1 and fig.axes[0].get_xlabel() == r"$V_{\rm o}$"


def test_best_estimates_are_plotted_when_present(tmp_path):
    res = SimpleNamespace(rows=_rows(best=True), parameter="oil_volume", parameters=())
    fig = sweep_plot.plot_sweep(res, tmp_path / "line.png", quantity="theta_app", dpi=50)
    bars = [c for c in fig.axes[0].containers if c.__class__.__name__ == "ErrorbarContainer"]
    half = _half_bars(bars[0])
    assert np.allclose(half, 2e-3, rtol=1e-9)


def test_no_error_columns_no_error_bars(tmp_path):
    res = SimpleNamespace(rows=_rows(errors=False), parameter="oil_volume", parameters=())
    fig = sweep_plot.plot_sweep(res, tmp_path / "line.png", quantity="theta_app", dpi=50)
    assert not [c for c in fig.axes[0].containers
                if c.__class__.__name__ == "ErrorbarContainer"]


def test_heat_map_units_on_axes_and_colour_bars(tmp_path):
    rows = []
    for v in (0.002, 0.004, 0.008):
        for cb in (10.0, 20.0, 30.0):
            rows.append(dict(oil_volume=v, theta_ow_cb=DEG(cb), success=True,
                             theta_app=DEG(80 - 100 * v - 0.1 * cb),
                             theta_app_error=DEG(1e-4 * cb)))
    res = SimpleNamespace(rows=rows, parameter="oil_volume",
                          parameters=("oil_volume", "theta_ow_cb"))
    fig = sweep_plot.plot_sweep(res, tmp_path / "map.pdf", quantity="theta_app")
    main, err, bar, ebar = fig.axes            # the map, the error map, their colour bars
    for ax in (main, err):
        assert ax.get_ylabel() == r"$\theta_{\rm ow}^{\rm CB}$ ($^\circ$)"
    assert bar.get_ylabel() == r"$\theta_{\rm app}$ ($^\circ$)"
    assert ebar.get_ylabel() == r"estimated error of $\theta_{\rm app}$ ($^\circ$)"
    ys = main.collections[0].get_coordinates()[:, 0, 1]   # the cells' rows, in degrees
    assert np.nanmin(ys) < 10.0 < 30.0 < np.nanmax(ys) < 40.0
    assert (tmp_path / "map.pdf").read_bytes().startswith(b"%PDF")


def test_real_sweep_plot_end_to_end(tmp_path):
    """A small real sweep: its error columns (with an accuracy target, the best estimates'
    errors) reach the plot as error bars."""
    import lisfem
    res = lisfem.sweep(lisfem.free_bubble, "volume", [2.0, 3.0, 4.0],
                       fixed=dict(model="string"), accuracy=1e-4)
    assert all(r["success"] for r in res.rows)
    fig = sweep_plot.plot_sweep(res, tmp_path / "b.png", quantity="energy", dpi=50)
    ax = fig.axes[0]
    assert ax.get_ylabel() == "energy" and fig.axes[-1].get_xlabel() == "volume"
    bars = [c for c in ax.containers if c.__class__.__name__ == "ErrorbarContainer"]
    half = _half_bars(bars[0])
    assert np.allclose(half, [r["energy_best_error"] for r in res.rows], rtol=1e-9)


# --------------------------------------------------------------------------- reproduce


def _fig5_rows(model):
    """fig5's columns at three ratios from the closed forms (the plot's input, not a result)."""
    from lisfem.lis import analytic
    from lisfem.lis import figures as F
    rows = []
    for to in (10.0, 30.0):
        rad = [DEG(a) for a in F.symmetric(to)] + [DEG(F.CB_DEG)] * 2
        cs = float(analytic.cos_theta_app_vanishing(*rad))
        for q in (0.02, 0.1, 0.5):
            d = float(analytic.cos_theta_app(q, *rad, F.alpha_of(model))) - cs
            rows.append(dict(model=model, theta_o_deg=to, pressure_ratio=q,
                             delta_cos_theta_app=d,
                             delta_cos_theta_app_error=1e-6, h_over_r_wg=d,
                             h_over_r_wg_error=1e-6))
    return F.Figure("fig5", model, rows, F.POINT_COLUMNS, rows)


def test_reproduce_figure_labels_are_mathtext(tmp_path):
    from lisfem.lis import figures as F
    fig = F.plot(tmp_path / "fig5.svg", [_fig5_rows("string"), _fig5_rows("axisymmetric")])
    a, b = fig.axes
    assert a.get_xlabel() == r"$-\Delta P_{\rm wg}/\Delta P_{\rm og}$"
    assert a.get_ylabel() == r"$\Delta\cos\theta_{\rm app}$, $h/r_{\rm wg}$"
    assert r"$\alpha = 1$" in a.get_title() and r"$\alpha = 2$" in b.get_title()
    legend = [t.get_text() for t in a.get_legend().get_texts()]
    assert r"$\Delta\cos\theta_{\rm app}$, $\theta_{\rm o} = 10^\circ$" in legend
    assert r"$\theta_{\rm o} = 30^\circ$" in legend and r"Eq. 13 ($\alpha = 1$)" in legend
    assert not any("theta" in t and "$" not in t for t in legend)    # no plain-text angles
    assert len([c for c in a.containers if c.__class__.__name__ == "ErrorbarContainer"]) == 4
    assert (tmp_path / "fig5.svg").read_bytes().startswith(b"<?xml")


def test_cli_run_plot_writes_the_named_scene(tmp_path):
    from lisfem.cli import main
    out = tmp_path / "lis.svg"
    js = tmp_path / "lis.json"
    assert main(["run", os.path.join(ROOT, "datafiles", "lis_droplet_2d.fe"), "--resolution",
                 "16", "--plot", str(out), "--json", str(js), "-q"]) == 0
    svg = out.read_bytes()
    assert svg.startswith(b"<?xml") and b"lubricant-gas (og)" in svg
    assert b"lis_droplet_2d" not in svg                 # the title is not the file name
    assert json.loads(js.read_text())["success"]


def test_cli_reproduce_format_reaches_the_writer(tmp_path, monkeypatch):
    """``--format svg`` names the images' suffix (checked before the computation, which is
    stubbed here: the figures' numbers are tests/test_figures.py's)."""
    from lisfem.cli import main
    from lisfem.lis import figures as F
    seen = {}

    def fake(names, models, out_dir, cfg, **kw):
        seen.update(kw, names=tuple(names))
        return {"_study": SimpleNamespace(solves=0, cache={})}

    monkeypatch.setattr(F, "reproduce", fake)
    assert main(["reproduce", "fig5", "--quick", "--format", "svg", "--out", str(tmp_path),
                 "-q"]) == 0
    assert seen["image_format"] == "svg" and seen["png"] and seen["names"] == ("fig5",)


def test_reproduce_csv_reads_back_and_redraws(tmp_path):
    from lisfem.lis import figures as F
    figs = [_fig5_rows("string"), _fig5_rows("axisymmetric")]
    F.write_csv(tmp_path / "fig5.csv", figs)
    back = F.read_csv(tmp_path / "fig5.csv")
    assert [f.model for f in back] == ["string", "axisymmetric"]
    for a, b in zip(figs, back):
        for ra, rb in zip(a.rows, b.rows):
            for k, v in ra.items():      # written to 12 significant digits
                assert rb[k] == pytest.approx(v, rel=1e-11, abs=1e-300)
    fig = F.plot(tmp_path / "again.pdf", back)
    assert len(fig.axes) == 2 and (tmp_path / "again.pdf").read_bytes().startswith(b"%PDF")
    with pytest.raises(ValueError, match="unknown figure 'figx'"):
        F.read_csv(tmp_path / "fig5.csv", name="figx")
