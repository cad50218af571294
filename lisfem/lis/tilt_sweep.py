"""Uphill and downhill apparent angles and ridge heights of a 2D LIS drop against the tilt: a
continuation in ``alpha`` of :func:`lisfem.lis.tilted.lis_droplet_tilted`, each point with
error bars from the levels.

At each tilt the coarse equilibrium is continued from the previous one
(:func:`lisfem.lis.tilted.with_tilt`, :func:`lisfem.newton`), refined ``refinements`` times and
solved coarse to fine by :func:`lisfem.solve_with_error` with
:func:`lisfem.lis.tilted.measure_tilted`. Reported per point (:class:`TiltPoint`, angles in
radians): every measure's best value and error bar (Richardson over the levels), the held
centroid's multiplier ``f`` and the total weight along the slope ``W`` it must equal (exactly;
None when pinned), and the oil pressure(s).

Exact: ``f = W`` (translation invariance), and with ``oil_density = 0`` the held drop's uphill
and downhill angles are equal. Estimated: every measure's discretisation error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lisfem.lis.pair_force import PAPER
from lisfem.lis.tilted import SIDES, lies_on_substrate, lis_droplet_tilted, measure_tilted, \
    pin_contacts, total_weight_along_slope, with_tilt
from lisfem.mesh.resampling import refine

__all__ = ["TILT", "TiltPoint", "TiltSweep", "tilt_sweep", "plot_tilt", "MEASURES"]

#: the study's scene besides the angles (:data:`lisfem.lis.pair_force.PAPER`: the paper's Fig. 3
#: angles, droplet area 1): one ridge's area 0.01, ``G = 1`` and both densities 1 (Bond number
#: ``rho G V / gamma_wg = 1``: the capillary length is the drop's size)
TILT = dict(oil_volume=0.01, gravity=1.0, droplet_density=1.0, oil_density=1.0)
#: the measures a point keeps (each with ``<name>_error``)
MEASURES = tuple(f"{q}_{s}" for q in ("theta_app", "h", "r", "a", "b", "oil") for s in SIDES) \
    + ("dtheta_app", "dh", "centroid")


@dataclass(frozen=True)
class TiltPoint:
    """One tilt of the sweep: ``alpha`` (radians), ``values`` and ``errors`` of
    :data:`MEASURES` and of ``energy`` and the pressures (``pressure_<body or term>``), the
    multiplier ``force`` of the held centroid with its ``weight`` ``W`` (None when pinned),
    and the finest level's largest edge count."""

    alpha: float
    values: dict
    errors: dict
    force: float | None
    weight: float
    edges: int

    def best(self, name: str) -> float:
        return self.values[name]

    def error(self, name: str) -> float:
        return self.errors[name]


@dataclass(frozen=True)
class TiltSweep:
    """The points in increasing tilt; ``stopped`` the reason the sweep ended early (empty when
    every tilt was reached); ``parameters`` the scene's."""

    points: tuple
    stopped: tuple = field(default=())
    parameters: dict = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return np.array([p.values[name] if name in p.values else getattr(p, name)
                         for p in self.points], float)

    def errors(self, name: str) -> np.ndarray:
        return np.array([p.errors[name] for p in self.points], float)


def _point(coarse_sol, refinements) -> tuple:
    import lisfem
    from lisfem.mesh.resampling import chain_edge_counts

    fine = coarse_sol.scene
    for _ in range(refinements):
        fine = refine(fine)
    e = lisfem.solve_with_error(fine, measure=measure_tilted)
    if not e.success:
        return None, f"the levels failed: {e.solution.message}"
    if lies_on_substrate(e.solution):
        return None, ("an interface lies on the substrate on a finer level (next to a pin: "
                      "the droplet would advance past it)")
    names = MEASURES + ("energy",) + tuple(f"pressure_{k}" for k in e.solution.pressures)
    scene = e.solution.scene
    pinned = scene.metadata["pinned"]
    return TiltPoint(alpha=float(scene.metadata["alpha"]),
                     values={k: e.best(k) for k in names},
                     errors={k: e.error(k) for k in names},
                     force=None if pinned else float(e.solution.pressures["hold"]),
                     weight=total_weight_along_slope(scene),
                     edges=int(max(chain_edge_counts(scene)))), None


def tilt_sweep(alphas, *, parameters=None, pinned: bool = False, oil: str = "shared",
               resolution: int = 8, refinements: int = 2, **scene) -> TiltSweep:
    """The measures against the tilt (module docstring).

    Parameters
    ----------
    alphas : sequence of float
        The tilts (radians, sorted here, from 0 or above); each is reached by continuation
        from the previous, the first from the builder's guess at that tilt.
    parameters : dict, optional
        The angles and droplet area (default :data:`lisfem.lis.pair_force.PAPER`).
    pinned : bool, default False
        Hold the centroid (False) or pin the inner contact points where the level drop
        (``alpha = 0``, centroid held) has them (:func:`lisfem.lis.tilted.pin_contacts`);
        the pinned sweep stops where an interface lies on the substrate
        (:func:`lisfem.lis.tilted.lies_on_substrate`).
    oil, resolution
        As :func:`lisfem.lis.tilted.lis_droplet_tilted` (``resolution`` edges per ridge
        interface on the coarse mesh of the continuation).
    refinements : int, default 2
        Times the coarse equilibrium is refined before :func:`lisfem.solve_with_error`.
    **scene
        ``oil_volume``, ``gravity``, ``droplet_density``, ``oil_density`` (default
        :data:`TILT`).

    Raises
    ------
    RuntimeError
        The first tilt cannot be solved.
    """
    import lisfem

    par = dict(PAPER if parameters is None else parameters)
    sc = dict(TILT, **scene)
    values = sorted(float(a) for a in alphas)
    start = lis_droplet_tilted(**par, **sc, alpha=0.0 if pinned else values[0], oil=oil,
                               resolution=resolution)
    if pinned:
        level = lisfem.newton(start)
        if not level.success:
            raise RuntimeError(f"tilt_sweep: the level drop to pin does not converge: "
                               f"{level.message}")
        start = pin_contacts(level.scene)
    prev = None
    points, stopped = [], []
    for a in values:
        sol = lisfem.newton(with_tilt(start if prev is None else prev.scene, a))
        if sol.success and lies_on_substrate(sol):
            point, why = None, ("an interface lies on the substrate (next to a pin: the "
                                "droplet would advance past it)")
        elif not sol.success:
            point, why = None, sol.message
        else:
            point, why = _point(sol, refinements)
        if point is None:
            if prev is None:
                raise RuntimeError(f"tilt_sweep: no equilibrium at the first tilt "
                                   f"{math.degrees(a):g} deg: {why}")
            stopped.append(f"no equilibrium at alpha = {math.degrees(a):g} deg: {why}")
            break
        points.append(point)
        prev = sol
    return TiltSweep(points=tuple(points), stopped=tuple(stopped),
                     parameters=dict(par, **sc, pinned=pinned, oil=oil, resolution=resolution,
                                     refinements=refinements))


def plot_tilt(sweeps, path, dpi: int = 150):
    """The uphill and downhill apparent angles (a) and ridge heights (b) against the tilt, with
    their error bars, one style per sweep (``sweeps``: a sequence of ``(label, TiltSweep)``), in
    lisfem's style (:mod:`lisfem.io.figure_style`); returns the matplotlib figure."""
    from lisfem.io.figure_style import colors, figure_style, new_figure, save_figure

    with figure_style():
        fig = new_figure(7.0, 2.9, dpi)
        a, b = fig.subplots(1, 2)
        c = colors(2)
        marks = ("o", "s", "^", "D")
        lines = ("-", "--", ":", "-.")
        for k, (label, sw) in enumerate(sweeps):
            deg = np.degrees(sw.column("alpha"))
            for j, (s, word) in enumerate((("down", "downhill"), ("up", "uphill"))):
                kw = dict(fmt=marks[k] + lines[k], ms=3.2, lw=0.9, color=c[j], capsize=1.5)
                a.errorbar(deg, np.degrees(sw.column(f"theta_app_{s}")),
                           np.degrees(sw.errors(f"theta_app_{s}")),
                           label=f"{word}, {label}", **kw)
                b.errorbar(deg, sw.column(f"h_{s}"), sw.errors(f"h_{s}"),
                           label=f"{word}, {label}", **kw)
        a.set_xlabel(r"tilt $\alpha$ (deg)")
        a.set_ylabel(r"apparent angle $\theta_{app}$ (deg)")
        a.set_title("(a) apparent angles at the triple points")
        a.legend(fontsize=6.0, loc="best")
        b.set_xlabel(r"tilt $\alpha$ (deg)")
        b.set_ylabel("ridge height $h$ (triple point)")
        b.set_title("(b) ridge heights")
        b.legend(fontsize=6.0, loc="best")
        fig.tight_layout()
    save_figure(fig, path, dpi=dpi)
    return fig
