"""The force between two 2D LIS drops against their separation: a continuation along the
merged branch of :func:`lisfem.lis.pair.lis_drop_pair`, each point with error bars and the
force's derivative from the sensitivities.

At each separation ``s`` (a length, in the units of the drops' areas ``droplet_volume``, with
``gamma_wg = 1``): the coarse equilibrium is continued from the previous one
(:func:`lisfem.lis.pair.with_separation`, :func:`lisfem.newton`), refined ``refinements``
times and solved coarse to fine by :func:`lisfem.solve_with_error`, with
``sensitivities=["separation"]``. Reported per point (:class:`ForcePoint`): the force
``f = dE*/ds`` (the multiplier of ``d``, per unit depth; ``f > 0``: attraction) and its error
bar, the energy, ``df/ds`` with its error bar, the pin's force (0 by translation invariance),
the oil pressure, and the bridge's lowest height. The continuation stops in a direction at
the first separation with no merged equilibrium (Newton fails, e.g. the drops' interfaces
cross, or past the fold where the bridge breaks) or whose bridge touches the substrate
(:func:`lisfem.lis.pair.on_substrate`), and says so in :attr:`ForceSweep.stopped`.

Exact: ``f = dE*/ds`` is an identity of the KKT system (checked by central differences of the
energy, :func:`energy_difference_check`); the pin's force is 0; the separate topology's force
is 0. Estimated: every value's discretisation error, from the levels (Richardson).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lisfem.lis.pair import lis_drop_pair, on_substrate, with_separation
from lisfem.mesh.resampling import refine

__all__ = ["PAPER", "OIL_VOLUME", "ForcePoint", "ForceSweep", "force_sweep",
           "energy_difference_check", "plot_force"]

#: the paper's Fig. 3 angles (radians) and droplet size: theta_o = 40, theta_w = theta_g = 160,
#: both Cassie-Baxter angles 15 deg, each drop's area 1
PAPER = dict(theta_o=math.radians(40), theta_w=math.radians(160), theta_g=math.radians(160),
             theta_ow_cb=math.radians(15), theta_og_cb=math.radians(15), droplet_volume=1.0)
#: all the lubricant's area in the study (four ridges of 0.01 when apart)
OIL_VOLUME = 0.04


@dataclass(frozen=True)
class ForcePoint:
    """One separation of the sweep (lengths, energies per unit depth, ``gamma_wg = 1``)."""

    separation: float
    force: float
    force_error: float
    energy: float
    energy_error: float
    dforce: float            # df/ds from lisfem.sensitivities (Richardson over the levels)
    dforce_error: float
    pin_force: float
    oil_pressure: float
    clearance: float         # the bridge meniscus's lowest height at the finest level
    edges: int               # edges of the finest level's largest chain


@dataclass(frozen=True)
class ForceSweep:
    """The points in increasing separation; ``stopped`` the reason each direction ended early
    (empty when every separation asked was reached)."""

    points: tuple
    stopped: tuple = field(default=())
    parameters: dict = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return np.array([getattr(p, name) for p in self.points], float)


def _clearance(scene) -> float:
    lm, V = scene.landmarks, np.asarray(scene.vertices)
    xl, xr = V[lm["T_left_in"], 0], V[lm["T_right_in"], 0]
    e = np.asarray(scene.edges)[np.asarray(scene.edge_interface) == 2]
    ids = np.unique(e)
    inside = ids[(V[ids, 0] > xl) & (V[ids, 0] < xr)]
    return float(V[inside, 1].min()) if len(inside) else float("nan")


def _coarse(scene, newton):
    sol = newton(scene)
    if not sol.success:
        return None, sol.message
    if on_substrate(sol):
        return None, "the bridge meniscus reached the substrate"
    return sol, None


def _point(coarse_sol, refinements):
    import lisfem

    fine = coarse_sol.scene
    for _ in range(refinements):
        fine = refine(fine)
    e = lisfem.solve_with_error(fine, sensitivities=["separation"])
    if not e.success:
        return None, f"the levels failed: {e.solution.message}"
    if on_substrate(e.solution):
        return None, "the bridge meniscus reached the substrate on a finer level"
    sens = e.sensitivities
    from lisfem.mesh.resampling import chain_edge_counts
    return ForcePoint(
        separation=float(e.solution.scene.parameters["separation"]),
        force=e.best("pressure_d"), force_error=e.error("pressure_d"),
        energy=e.best("energy"), energy_error=e.error("energy"),
        dforce=float(sens["pressure_d"]["separation"]),
        dforce_error=float(sens.error("pressure_d", "separation")),
        pin_force=e.best("pressure_pin"), oil_pressure=e.best("pressure_oil"),
        clearance=_clearance(e.solution.scene),
        edges=int(max(chain_edge_counts(e.solution.scene)))), None


def force_sweep(separations, *, start: float, oil_volume: float = OIL_VOLUME,
                resolution: int = 8, refinements: int = 2, parameters=None) -> ForceSweep:
    """The force against the separation along the merged branch (module docstring).

    Parameters
    ----------
    separations : sequence of float
        The separations (sorted here); those on each side of ``start`` are reached by
        continuation from it, in small steps as given.
    start : float
        Where the merged branch is first solved from the builder's guess (a separation where
        the straight-bridge guess finds the bridge that does not touch the substrate).
    oil_volume, resolution, parameters
        The scene (:func:`lisfem.lis.pair.lis_drop_pair`; ``parameters`` default
        :data:`PAPER`); ``resolution`` edges per piece on the coarse mesh of the continuation.
    refinements : int, default 2
        Times the coarse equilibrium is refined before :func:`lisfem.solve_with_error`.

    Raises
    ------
    RuntimeError
        The merged branch cannot be solved at ``start``.
    """
    import lisfem

    par = dict(PAPER if parameters is None else parameters)
    first, why = _coarse(lis_drop_pair("string", separation=start, oil_volume=oil_volume,
                                       topology="merged", resolution=resolution, **par),
                         lisfem.newton)
    if first is None:
        raise RuntimeError(f"force_sweep: no merged equilibrium at the start separation "
                           f"{start:g}: {why}")
    values = sorted(float(s) for s in separations)
    up = [s for s in values if s >= start]
    down = [s for s in values if s < start][::-1]
    points, stopped = [], []
    for path in (up, down):
        prev = first
        for s in path:
            sol, why = _coarse(with_separation(prev.scene, s), lisfem.newton)
            point = None
            if sol is not None:
                point, why = _point(sol, refinements)
            if point is None:
                stopped.append(f"no merged equilibrium at separation {s:g}: {why}")
                break
            points.append(point)
            prev = sol
    points.sort(key=lambda p: p.separation)
    return ForceSweep(points=tuple(points), stopped=tuple(stopped),
                      parameters=dict(par, oil_volume=oil_volume, resolution=resolution,
                                      refinements=refinements))


def energy_difference_check(scene, step: float) -> dict:
    """The multiplier against central differences of the converged energy, on one mesh.

    ``scene`` is a converged pair scene (its mesh kept); returns ``force`` (the multiplier),
    ``d1`` and ``d2`` (``(E(s+h) - E(s-h)) / 2h`` for ``h = step, 2 step``), ``bar = |d1 - d2|
    / 3`` (the h^2 term's estimate) and ``dforce`` (``lisfem.sensitivities``'s ``df/ds``)
    with ``dforce_fd`` and ``dforce_fd2`` (central differences of the force, same steps).
    Raises RuntimeError naming the separation where a solve fails."""
    import lisfem

    s = float(scene.parameters["separation"])

    def solve(x):
        sol = lisfem.newton(with_separation(scene, x))
        if not sol.success or on_substrate(sol):
            raise RuntimeError(f"energy_difference_check: no merged equilibrium at "
                               f"separation {x:g}: {sol.message}")
        return sol

    mid = solve(s)
    sols = {k: solve(s + k * step) for k in (-2, -1, 1, 2)}
    d1 = (sols[1].energy - sols[-1].energy) / (2 * step)
    d2 = (sols[2].energy - sols[-2].energy) / (4 * step)
    f1 = (sols[1].pressures["d"] - sols[-1].pressures["d"]) / (2 * step)
    f2 = (sols[2].pressures["d"] - sols[-2].pressures["d"]) / (4 * step)
    sens = lisfem.sensitivities(mid, ["separation"])
    return dict(force=mid.pressures["d"], d1=d1, d2=d2, bar=abs(d1 - d2) / 3,
                pin=mid.pressures["pin"], dforce=sens["pressure_d"]["separation"],
                denergy=sens["energy"]["separation"], dforce_fd=f1, dforce_fd2=f2,
                dforce_bar=abs(f1 - f2) / 3)


def plot_force(sweep: ForceSweep, path, dpi: int = 150):
    """Force and ``df/ds`` against the separation with their error bars, in lisfem's style
    (:mod:`lisfem.io.figure_style`); returns the matplotlib figure."""
    from lisfem.io.figure_style import colors, figure_style, new_figure, save_figure

    s = sweep.column("separation")
    with figure_style():
        fig = new_figure(7.0, 2.9, dpi)
        a, b = fig.subplots(1, 2)
        c = colors(2)
        a.errorbar(s, sweep.column("force"), sweep.column("force_error"), fmt="o", ms=3.5,
                   color=c[0], label="multiplier of $d$ (merged bridge)")
        a.axhline(0.0, color="0.5", lw=0.7, ls="--", label="separate ridges: $f = 0$ exactly")
        a.set_xlabel("centroid separation $s$")
        a.set_ylabel(r"force $f = \partial E^*/\partial s$ (per depth)")
        a.legend(fontsize=6.5, loc="best")
        a.set_title("(a) force, $f > 0$: attraction")
        b.errorbar(s, sweep.column("dforce"), sweep.column("dforce_error"), fmt="s", ms=3.5,
                   color=c[1], label="sensitivity $df/ds$")
        mid = 0.5 * (s[1:] + s[:-1])
        if len(s) > 1:
            b.plot(mid, np.diff(sweep.column("force")) / np.diff(s), "k+", ms=5,
                   label="difference of forces")
        b.set_xlabel("centroid separation $s$")
        b.set_ylabel(r"$df/ds$")
        b.legend(fontsize=6.5, loc="best")
        b.set_title("(b) its derivative")
        fig.tight_layout()
    save_figure(fig, path, dpi=dpi)
    return fig
