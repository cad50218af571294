"""The LIS droplet as triangulated surfaces (``lis_droplet("surface", ...)``, issue 34).

Three interfaces meet along the triple line, an edge loop each of whose edges lies on three
facets (one of each interface): ``wg`` droplet-gas (the cap, from the triple line to the apex),
``ow`` oil-droplet (from the inner contact line up to the triple line) and ``og`` oil-gas (from
the outer contact line up to the triple line). Tensions by the sine law with ``gamma_wg = 1``
(:func:`lisfem.lis.analytic.tensions_from_neumann`), as in the string and axisymmetric models.

Normals: ``wg`` and ``ow`` point out of the droplet (``ow`` into the oil), ``og`` out of the oil.
Bodies: ``droplet`` = wg (+1) and ow (+1); ``oil`` = ow (-1) and og (+1). Volumes use the default
content field ``integral z dx dy``: the substrate ``z = 0`` under the droplet and under the ridge
adds nothing to it, so no substrate facets are needed (docs/surface-model.md).

The contact lines lie on the level set ``z = 0``: the inner one (radius ``a``) on the constraint
``"substrate under droplet"``, the outer one (radius ``b``) on ``"substrate under gas"``; their
edges run counter-clockwise seen from above, and each constraint's ENERGY integrand
``w = (-c y, 0, 0)`` gives ``c`` times the area its contact line encloses (Green's theorem). With
``c = gamma_ow cos(theta_ow_cb)`` inside ``a`` and ``c = -gamma_og cos(theta_og_cb)`` inside
``b`` this is the axisymmetric model's wetting energy relative to a gas-exposed substrate,
``gamma_ow cos(theta_ow_cb) pi a^2 - gamma_og cos(theta_og_cb) pi b^2``, term for term (the point
terms ``weight * pi x^2`` of :func:`lisfem.lis.droplet.lis_droplet`). Pressures are the bodies'
multipliers ``P = dE*/dV``, as in the other models.

The substrate is not a wall here (walls are not implemented for surfaces): the builder's
checks (:func:`below_substrate`) report any vertex below ``z = 0``.

The start is the axisymmetric builder's initial guess (a cap at the vanishing-ridge angle and
two circular ridge arcs meeting it at the Neumann angles, sized to both volumes: not a solved
profile), sampled at equal arc length and revolved with ``n_azimuth`` vertices per ring
(:func:`lisfem.mesh.start_shapes.surface_of_revolution`'s diagonals).

By default (``meridians=True``, since session 15) every vertex but the apex is held in its
meridian plane (:func:`meridian_constraint`, refined by :func:`refine_meridians`): a gauge of
the surface's parametrisation (the continuous energy does not change when points slide along
the surface), under which four levels converge to true minima at every parameter set measured
(the paper's Fig. 3, Cassie-Baxter 20 and 30 deg, oil volume 0.1) and every error bar holds the
axisymmetric droplet's value. ``meridians="contact"`` holds only the two contact lines'
vertices there (every other vertex, the triple line's too, free; no flips between levels,
``metadata["equiangulate"] = False``): its azimuths are a gauge of the lines' parametrisation
(the fully free levels' energies are 3.5e-3, 6.8e-6, 2.9e-9 from its, falling far faster than
the discretisation error) and at the Fig. 3 parameters its four levels converge, the triple
line's azimuthal spread a measured discretisation error falling at order 2 (so at oil volume
0.1 with ``ridge_edges=2``); elsewhere free ridge vertices slide azimuthally together as the
discrete energy falls and a finer level collapses (Cassie-Baxter 20 deg: the third level; 30
deg: the fourth; oil volume 0.1 with one ridge ring: the third). With every vertex free
(``meridians=False``) the fourth level has no discrete minimum (two inner contact vertices
slide together, the energy falling 5.3e-7 below the held minimum), and with
:func:`lisfem.minimize`'s flips the third collapses already (docs/surface-model.md "The
default: meridian planes", "Free vertices on four levels").
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.lis.names import INTERFACES, KIND
from lisfem.mesh.meridians import MERIDIANS, meridian_constraint, refine_meridians
from lisfem.runtime import roundoff

#: constraint names (both the plane ``z = 0``, with different wetting energies)
INNER, OUTER = "substrate under droplet", "substrate under gas"
#: ``meridians=CONTACT``: only the contact lines' vertices held in their meridian planes
CONTACT = "contact"
#: the guess's polyline resolution (edges per interface) sampled for the rings
GUESS_RESOLUTION = 64


def _resample(points, m):
    """``m + 1`` points at equal arc length along the polyline ``points`` (ends kept)."""
    p = np.asarray(points, float)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
    t = np.linspace(0.0, s[-1], m + 1)
    out = np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])])
    out[0], out[-1] = p[0], p[-1]
    return out


def _plane_energy(c):
    c = float(c)

    def energy(x, y, z, xp):
        return (-c * y, 0.0 * y, 0.0 * y)

    return energy


def _plane(x, y, z, xp):
    return z


def _check_count(name, value, minimum):
    if isinstance(value, bool) or int(value) != value or value < minimum:
        raise ValueError(f"lis_droplet('surface'): {name} must be an integer >= {minimum}, not "
                         f"{value!r}")
    return int(value)


def lis_droplet_surface(axi, *, resolution=None, n_azimuth=12, wg_edges=3, ridge_edges=1,
                        meridians=True, parameters=()):
    """The LIS droplet as a :class:`~lisfem.model.surface.Surface` (module docstring), made by
    :func:`lisfem.lis.lis_droplet` ``("surface", ...)`` from the axisymmetric builder's
    initial guess ``axi`` (at :data:`GUESS_RESOLUTION` edges per interface), which carries the
    checked angles and volumes (both full volumes).

    Parameters
    ----------
    axi : Scene
        ``lis_droplet("axisymmetric", ..., resolution=GUESS_RESOLUTION)``, unsolved.
    resolution : int, optional
        1->4 refinements :func:`lisfem.minimize` makes (``metadata["refinements"]``, default 2).
    n_azimuth : int, default 12
        Vertices per ring of the start.
    wg_edges, ridge_edges : int, default 3 and 1
        Rings (edges of the generating curve) of the cap and of each ridge interface.
    meridians : True (default), "contact" or False
        ``True``: hold every vertex but the apex in its meridian plane
        (:func:`meridian_constraint`), at every level (``metadata["refine"]`` is
        :func:`refine_meridians`), a discretisation of the droplet with azimuthally fixed
        vertices whose solutions converge to the same axisymmetric droplet; the edges being
        constrained, no edge flips. For symmetric droplets only: it also stops translations and
        rotations about the axis. ``"contact"``: hold only the vertices (and edges) of the two
        contact lines in their meridian planes, every other vertex free, and no edge flips
        between levels (``metadata["equiangulate"] = False``, which :func:`lisfem.minimize`
        honours): four levels at the Fig. 3 parameters, a finer level collapsing at others
        (module docstring). ``False``: every vertex free, flips between solves; two levels
        (with flips the third collapses at the contact lines; without them the fourth, 6,912
        facets, has no discrete minimum: docs/surface-model.md "Free vertices on four levels").
    parameters : tuple of str
        The named parameters copied from the metadata into ``parameters``.

    Returns
    -------
    Surface
        Interfaces ``wg``, ``ow``, ``og``; bodies ``droplet`` and ``oil`` at their volumes;
        landmarks ``apex``, ``triple``, ``contact_ow``, ``contact_og`` (one vertex of each ring)
        and ``metadata["rings"]`` (the vertex indices of the start's triple line and contact
        lines; refinement appends vertices, :func:`lisfem.lis.measure_surface.ring_vertices`
        finds them all); the angles, volumes and tensions in ``metadata`` as the other models'.
    """
    from lisfem.model.surface import Surface, SurfaceBody, SurfaceConstraint

    k = _check_count("resolution", 2 if resolution is None else resolution, 0)
    n = _check_count("n_azimuth", n_azimuth, 3)
    mw = _check_count("wg_edges", wg_edges, 1)
    mr = _check_count("ridge_edges", ridge_edges, 1)
    meta0 = axi.metadata
    x = np.asarray(axi.vertices, float)
    N = GUESS_RESOLUTION
    wg = _resample(x[N::-1], mw)                              # triple -> apex
    ow = _resample(np.r_[x[2 * N:N:-1], x[N:N + 1]], mr)      # inner contact -> triple
    og = _resample(np.r_[x[3 * N:2 * N:-1], x[N:N + 1]], mr)  # outer contact -> triple
    wg[-1, 0] = 0.0
    ow[0, 1] = og[0, 1] = 0.0
    phi = 2.0 * np.pi * np.arange(n) / n
    verts: list = []

    def ring(r, z):
        start = len(verts)
        verts.extend((r * np.cos(p), r * np.sin(p), z) for p in phi)
        return list(range(start, start + n))

    triple = ring(*wg[0])
    wg_rings = [triple] + [ring(*p) for p in wg[1:-1]]
    apex = len(verts)
    verts.append((0.0, 0.0, float(wg[-1, 1])))
    inner = ring(*ow[0])
    ow_rings = [inner] + [ring(*p) for p in ow[1:-1]] + [triple]
    outer = ring(*og[0])
    og_rings = [outer] + [ring(*p) for p in og[1:-1]] + [triple]

    def band(rings, close_apex=False):
        """Triangles between consecutive rings, normals to the right of the curve's
        direction in the (r, z) half plane (as surface_of_revolution)."""
        tri = []
        for a, b in zip(rings[:-1], rings[1:]):
            for j in range(n):
                j1 = (j + 1) % n
                tri += [(a[j], a[j1], b[j1]), (a[j], b[j1], b[j])]
        if close_apex:
            a = rings[-1]
            tri += [(a[j], a[(j + 1) % n], apex) for j in range(n)]
        return tri

    t_wg, t_ow, t_og = band(wg_rings, True), band(ow_rings), band(og_rings)
    tri = np.array(t_wg + t_ow + t_og, np.int64)
    iface = np.r_[np.zeros(len(t_wg), int), np.ones(len(t_ow), int), np.full(len(t_og), 2)]
    f_wg = np.arange(len(t_wg))
    f_ow = len(t_wg) + np.arange(len(t_ow))
    f_og = len(t_wg) + len(t_ow) + np.arange(len(t_og))
    g_ow, g_wg, g_og = (float(meta0[f"gamma_{s}"]) for s in ("ow", "wg", "og"))
    tension = np.r_[np.full(len(t_wg), g_wg), np.full(len(t_ow), g_ow), np.full(len(t_og), g_og)]
    c_in = g_ow * np.cos(meta0["theta_ow_cb"])
    c_out = -g_og * np.cos(meta0["theta_og_cb"])
    cons = (SurfaceConstraint(INNER, _plane, energy=_plane_energy(c_in)),
            SurfaceConstraint(OUTER, _plane, energy=_plane_energy(c_out)))
    contact_only = isinstance(meridians, str) and meridians == CONTACT
    if not (contact_only or isinstance(meridians, (bool, np.bool_))):
        raise ValueError(f"lis_droplet('surface'): meridians must be True, False or "
                         f"{CONTACT!r}, not {meridians!r}")
    if meridians:
        cons += (meridian_constraint(2 * n),)
    nv = len(verts)
    on = np.full(nv, -1)
    on[inner], on[outer] = 0, 1
    v = roundoff.coordinates(np.array(verts))        # LISFEM_PERTURB (off by default)
    v[inner + outer, 2] = 0.0
    bodies = (SurfaceBody("droplet", tuple(np.r_[f_wg, f_ow]), (1,) * (len(f_wg) + len(f_ow)),
                          target=float(meta0["droplet_volume"])),
              SurfaceBody("oil", tuple(np.r_[f_ow, f_og]), (-1,) * len(f_ow) + (1,) * len(f_og),
                          target=float(meta0["oil_volume"])))
    s = Surface.from_triangles(
        v, tri, facet_tension=tension, facet_interface=iface, interface_names=INTERFACES,
        constraints=cons, bodies=bodies,
        vertex_constraints=tuple(((int(c),) if c >= 0 else ())
                                 + ((2,) if meridians and i != apex and (c >= 0 or not contact_only)
                                    else ())
                                 for i, c in enumerate(on)))
    # contact edges: on their constraint, run counter-clockwise seen from above (azimuth up)
    e = s.edges.copy()
    sg = s.facet_signs.copy()
    econs = [(2,) if meridians and not contact_only else ()] * s.n_edges
    for line, c in ((inner, 0), (outer, 1)):
        for j in range(n):
            a, b = line[j], line[(j + 1) % n]
            idx = int(np.flatnonzero(((e[:, 0] == a) & (e[:, 1] == b))
                                     | ((e[:, 0] == b) & (e[:, 1] == a)))[0])
            econs[idx] = (c,) + ((2,) if contact_only else econs[idx])
            if e[idx, 0] != a:
                e[idx] = (a, b)
                sg[s.facet_edges == idx] *= -1
    meta = {kk: meta0[kk] for kk in ("theta_o", "theta_w", "theta_g", "theta_ow_cb",
                                     "theta_og_cb", "droplet_volume", "oil_volume", "gamma_ow",
                                     "gamma_wg", "gamma_og")}
    meta.update(kind=KIND, model="surface", refinements=k, n_azimuth=n, wg_edges=mw,
                ridge_edges=mr, meridians=CONTACT if contact_only else bool(meridians), rings=dict(triple=tuple(triple), contact_ow=tuple(inner),
                                           contact_og=tuple(outer)))
    if meridians:
        meta.update(meridian_azimuths=n, refine=refine_meridians)
    if contact_only:
        meta.update(equiangulate=False)
    return replace(s, edges=e, facet_signs=sg, edge_constraints=tuple(econs),
                   landmarks=dict(apex=apex, triple=triple[0], contact_ow=inner[0],
                                  contact_og=outer[0]),
                   metadata=meta, parameters={kk: meta[kk] for kk in parameters})


def below_substrate(surface, coords=None) -> float:
    """The lowest ``z`` of the vertices not on a contact line (> 0 for an admissible droplet:
    no interface may pass below the substrate, which is not a wall in the surface model)."""
    x = np.asarray(surface.vertices if coords is None else coords, float)
    names = [c.name for c in surface.constraints]
    plane = {i for i, nm in enumerate(names) if nm in (INNER, OUTER)}
    free = np.array([not plane.intersection(cs) for cs in surface.vertex_constraints])
    return float(x[free, 2].min()) if free.any() else float("inf")


__all__ = ["lis_droplet_surface", "below_substrate", "meridian_constraint", "refine_meridians",
           "INNER", "OUTER", "MERIDIANS", "GUESS_RESOLUTION", "CONTACT"]
