"""What the paper measures on an LIS droplet of the surface model, around the whole triple line.

For a solved :func:`lisfem.lis.lis_droplet` ``("surface")`` droplet (its rings in
``metadata["rings"]``; refinement appends vertices, so the rings' first vertices stay, and the
rings' new vertices are found as the vertices on the triple line's edges: those on three facets,
and on each contact constraint). Lengths in scene units, angles in radians.

- The droplet-gas interface ``wg`` at equilibrium is a sphere (constant mean curvature, no
  gravity): a sphere is fitted to its vertices by linear least squares
  (``|p|^2 = 2 c . p + (R^2 - |c|^2)``, NumPy's ``lstsq``), radius ``r_wg``.
- ``theta_app`` at each triple-line vertex ``p``: the angle through the droplet between the
  substrate and the fitted sphere's tangent plane at ``p``, ``arccos(((p - c)/|p - c|)_z)``
  (the cap's outward normal makes the contact angle with ``+z``); the mean, the spread (largest
  minus smallest) and every value with its azimuth about the triple line's centroid.
- ``theta_app_force`` (given the solution's pressures): at each triple vertex the wg
  interface's angle to the substrate from the discrete force balance there (the Neumann
  triangle, :func:`lisfem.exact.triple_line_angle.triple_line_angles`): the wg facets' tension
  and pressure force on the vertex, per unit length, is ``gamma_wg`` times wg's conormal at
  second order. Its mean converges faster than the fitted sphere's (docs/surface-model.md "The
  apparent angle at the triple line"); ``theta_app`` stays the fitted sphere's (the reported
  measure of earlier sessions), ``theta_app_force`` is reported beside it.
- ``theta_app_facets`` at each triple vertex: the same from the area-weighted normal of the wg
  facets at that vertex (first order only, as the 2D ``theta_app_edge``).
- ``h`` the triple line's heights; ``r``, ``a``, ``b`` the distances of the triple line and of
  the inner and outer contact lines from the triple line's centroid's axis (the droplet is free
  to translate along the substrate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RingStats:
    """A quantity around a ring: its ``mean``, ``spread`` (max - min), ``values`` per vertex and
    their ``azimuth`` (radians, sorted)."""

    mean: float
    spread: float
    values: tuple
    azimuth: tuple


def _ring(azimuth, values) -> RingStats:
    order = np.argsort(azimuth)
    v = np.asarray(values, float)[order]
    return RingStats(float(v.mean()), float(v.max() - v.min()), tuple(v.tolist()),
                     tuple(np.asarray(azimuth, float)[order].tolist()))


def ring_vertices(surface):
    """The vertex indices of the triple line and of the inner and outer contact lines (the
    triple line: the ends of the edges on three facets; a contact line: the vertices on its
    constraint)."""
    from lisfem.lis.droplet_surface import INNER, OUTER
    from lisfem.mesh.triangles import edge_facets
    ef = edge_facets(surface)
    three = [e for e, fs in enumerate(ef) if len(fs) == 3]
    triple = np.unique(np.asarray(surface.edges)[three].ravel())
    names = [c.name for c in surface.constraints]
    out = {"triple": triple}
    for key, name in (("contact_ow", INNER), ("contact_og", OUTER)):
        i = names.index(name)
        out[key] = np.array([v for v, cs in enumerate(surface.vertex_constraints) if i in cs])
    return out


def fit_sphere(points):
    """Centre (3,) and radius of the least-squares sphere through ``points`` (n, 3)."""
    p = np.asarray(points, float)
    A = np.column_stack([2.0 * p, np.ones(len(p))])
    sol, *_ = np.linalg.lstsq(A, np.einsum("ij,ij->i", p, p), rcond=None)
    c = sol[:3]
    return c, float(np.sqrt(sol[3] + c @ c))


@dataclass(frozen=True)
class SurfaceLISMeasures:
    """Measures of a surface-model LIS droplet (module docstring)."""

    theta_app: RingStats
    theta_app_facets: RingStats
    h: RingStats
    r: RingStats
    a: RingStats
    b: RingStats
    r_wg: float
    lowest_z: float
    theta_app_force: RingStats | None = None

    def scalars(self) -> dict:
        """name -> float: the means (``theta_app``, ``h``, ...), spreads (``*_spread``),
        ``r_wg`` and ``lowest_z`` (``theta_app_force`` where it was measured)."""
        out = {"r_wg": self.r_wg, "lowest_z": self.lowest_z}
        for name in ("theta_app", "theta_app_facets", "h", "r", "a", "b", "theta_app_force"):
            st = getattr(self, name)
            if st is not None:
                out[name], out[name + "_spread"] = st.mean, st.spread
        return out


def measure_lis_surface(surface, coords=None, *, pressures=None) -> SurfaceLISMeasures:
    """Measure a surface-model LIS droplet at ``coords`` (default its vertices).

    ``surface`` is a Surface or a solution (anything with ``scene`` and ``pressures``, e.g. a
    SurfaceSolution: its scene and pressures are used). With pressures (the solution's, or
    ``pressures`` by body name) ``theta_app_force`` is measured too; without, it is None."""
    from types import SimpleNamespace

    from lisfem.lis.droplet_surface import below_substrate
    if hasattr(surface, "scene") and hasattr(surface, "pressures"):
        if pressures is None:
            pressures = surface.pressures
        surface = surface.scene
    x = np.asarray(surface.vertices if coords is None else coords, float)
    rings = ring_vertices(surface)
    tri = x[rings["triple"]]
    centre = tri[:, :2].mean(axis=0)
    fi = np.asarray(surface.facet_interface)
    wg = surface.interface_names.index("wg")
    fv = np.asarray(surface.facet_vertices)[fi == wg]
    c, R = fit_sphere(x[np.unique(fv)])
    d = tri - c
    theta = np.arccos(np.clip(d[:, 2] / np.linalg.norm(d, axis=1), -1.0, 1.0))
    p = x[fv]
    nrm = 0.5 * np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    acc = np.zeros((len(x), 3))
    for k in range(3):
        np.add.at(acc, fv[:, k], nrm)
    nt = acc[rings["triple"]]
    theta_f = np.arccos(np.clip(nt[:, 2] / np.linalg.norm(nt, axis=1), -1.0, 1.0))

    def polar(idx):
        q = x[idx, :2] - centre
        return np.arctan2(q[:, 1], q[:, 0]), np.hypot(q[:, 0], q[:, 1])

    az, rad = polar(rings["triple"])
    force = None
    if pressures is not None:
        from dataclasses import replace

        from lisfem.exact.triple_line_angle import triple_line_angles
        at = surface if coords is None else replace(surface, vertices=x)
        tl = triple_line_angles(SimpleNamespace(scene=at, pressures=dict(pressures)),
                                interface="wg")
        q = tl["points"][:, :2] - centre
        force = _ring(np.arctan2(q[:, 1], q[:, 0]), tl["angles"])
    aza, ra = polar(rings["contact_ow"])
    azb, rb = polar(rings["contact_og"])
    return SurfaceLISMeasures(
        theta_app=_ring(az, theta), theta_app_facets=_ring(az, theta_f), h=_ring(az, tri[:, 2]),
        r=_ring(az, rad), a=_ring(aza, ra), b=_ring(azb, rb), r_wg=R,
        lowest_z=below_substrate(surface, x), theta_app_force=force)


__all__ = ["measure_lis_surface", "SurfaceLISMeasures", "RingStats", "fit_sphere",
           "ring_vertices"]
