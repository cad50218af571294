"""The 3D LIS droplet (surface model) on a plate tilted by ``alpha``, its lubricant heavy too:
the builder, its re-tilting, the release of its meridian planes, and its uphill and downhill
measures (issue 34, item 4; the 2D scene is :mod:`lisfem.lis.tilted`).

**The frame.** As in 2D: the substrate stays ``z = 0`` and gravity is tilted,
``g = -G (sin alpha, 0, cos alpha)``, so downhill is ``-x``. Each body of density ``rho``
gains ``rho G cos(alpha) integral z dV`` (the surface's ``gravity`` with the bodies'
densities) and ``rho G sin(alpha) integral x dV``
(:class:`~lisfem.model.surface_centroid.SurfacePotential` ``"slope/<body>"``). The droplet and
its ridge are :func:`lisfem.lis.lis_droplet` ``("surface", ...)``'s (one ``oil`` body: the
ridge's ring, which can carry oil from the uphill side to the downhill one).

**What holds the drop.** :class:`~lisfem.model.surface_centroid.SurfaceCentroid` ``"hold"``
holds the droplet's centroid ``x`` at 0. Its multiplier ``f = dE*/dc`` (with the pressures)
is the force that holds the drop.

**Meridians (the choice made here).** With free vertices the LIS droplet's finer levels
collapse facets at the contact lines (docs/surface-model.md "The LIS droplet in 3D"), so by
default (``meridians=True``) every vertex but the apex is held in its meridian plane about the
vertical axis through the held centroid (``x = y = 0``): the drop deforms freely in each
plane (radius and height), only each vertex's azimuth is fixed. Those planes are fixed in
space, so they too can push the drop along ``x``: the reaction is shared, and ``f`` equals the
total weight along the slope ``W = (rho_d V_d + rho_o V_o) G sin(alpha)`` only up to a
discretisation error (measured in docs/forces.md: 1e-4 relative, not falling over the first two
levels).
:func:`release_meridians` drops the planes from a converged state (free vertices, the gauge
pins the rigid motions the centroid row leaves): then a translation of the whole scene along
``x`` is admissible, changes the potentials by ``W`` per unit, the centroid by 1 and nothing
else (tensions, volumes and the contact lines' wetting areas are invariant), so **f = W
exactly**, an identity of the KKT system on every mesh. The free state has two zero modes, the
translation across the slope and the mesh turning along the drop's shape (a family of equal
energy, not a rigid motion); :func:`pin_phase` gauges both (two triple vertices held at their
``y``), and :func:`strict_minimum_check` then shows a strict minimum by inertia. The free
release converges on the first two levels only (on the third the contact vertices slide along
the contact lines and a facet collapses); on every level :func:`comoving_force` gives the
meridian state's ``f`` with its planes moving with the drop (about the held centroid's axis),
which is ``W`` exactly on the same state (a strict minimum by :func:`meridian_minimum_check`).

Exact: ``f = W`` on free vertices (phase-pinned: a strict minimum) and with the planes moving
with the drop (:func:`comoving_force`); at ``alpha = 0`` the scene is
:func:`lisfem.lis.lis_droplet` ``("surface")`` with gravity ``G`` and the densities, its
centroid row's multiplier 0 and its state symmetric. Estimated: the angles, heights and
radii (levels), ``f / W - 1`` with meridians.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.exact.measure import angle_through_drop, end_tangent
from lisfem.lis.droplet_surface import MERIDIANS
from lisfem.lis.measure_surface import ring_vertices
from lisfem.model.surface_centroid import SurfaceCentroid, SurfacePotential

__all__ = ["lis_droplet_tilted_surface", "with_tilt_surface", "release_meridians",
           "mirror_constraint", "mirror_vertices", "mirror_reactions", "MIRROR",
           "strict_minimum_check", "pin_phase", "plane_reactions", "PHASE",
           "total_weight_along_slope_surface", "measure_tilted_surface", "SIDES", "KIND",
           "force_angles_tilted", "FORCE_MEASURES", "comoving_force", "meridian_minimum_check"]

KIND = "lis_droplet_tilted_surface"
#: the two sides: ``down`` at azimuth pi (``-x``, downhill), ``up`` at azimuth 0 (``+x``)
SIDES = ("down", "up")


def _check_tilt(alpha, gravity, rho_d, rho_o):
    if not (np.isfinite(alpha) and 0 <= alpha < np.pi / 2):
        raise ValueError(f"lis_droplet_tilted_surface: alpha = {alpha!r} must be a finite "
                         "angle in [0, pi/2) radians")
    for name, v in (("gravity", gravity), ("droplet_density", rho_d), ("oil_density", rho_o)):
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"lis_droplet_tilted_surface: {name} = {v!r} must be finite "
                             "and >= 0")


def lis_droplet_tilted_surface(*, theta_o: float, theta_w: float, theta_g: float,
                               theta_ow_cb: float, theta_og_cb: float, droplet_volume: float,
                               oil_volume: float, alpha: float, gravity: float,
                               droplet_density: float = 1.0, oil_density: float = 1.0,
                               meridians: bool = True, n_azimuth: int = 12, wg_edges: int = 3,
                               ridge_edges: int = 1, resolution: int | None = None):
    """The 3D LIS droplet on a plate tilted by ``alpha`` (module docstring).

    Parameters
    ----------
    theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb, droplet_volume, oil_volume
        As :func:`lisfem.lis.lis_droplet` (radians; the droplet's and the whole ridge's
        volumes).
    alpha : float
        The tilt (radians, in ``[0, pi/2)``); downhill is ``-x``.
    gravity : float
        ``G`` (energy per length^4 per density), >= 0.
    droplet_density, oil_density : float, default 1
        The bodies' densities (>= 0).
    meridians : bool, default True
        Hold every vertex but the apex in its meridian plane about ``x = y = 0``
        (:func:`lisfem.lis.droplet_surface.meridian_constraint`); ``n_azimuth`` must then be
        even (the downhill side is the meridian at azimuth pi).
    n_azimuth, wg_edges, ridge_edges, resolution
        As :func:`lisfem.lis.droplet_surface.lis_droplet_surface`.

    Returns
    -------
    Surface
        Bodies ``droplet``, ``oil`` with their densities; gravity ``G cos(alpha)``; terms
        ``hold`` (the droplet's centroid ``x`` at 0), ``slope/droplet``, ``slope/oil``;
        ``metadata`` with ``kind``, ``alpha``, ``tilt_gravity``; ``parameters`` with ``alpha``.

    Raises
    ------
    ValueError
        A tilt, gravity or density out of range, an odd ``n_azimuth`` with meridians, or the
        level builder's own errors (angles, volumes, counts).
    """
    from lisfem.lis.droplet import lis_droplet

    _check_tilt(alpha, gravity, droplet_density, oil_density)
    if meridians and (isinstance(n_azimuth, int) and n_azimuth % 2):
        raise ValueError(f"lis_droplet_tilted_surface: n_azimuth = {n_azimuth} must be even "
                         "with meridians (a meridian at azimuth pi is the downhill side)")
    s = lis_droplet("surface", theta_o=theta_o, theta_w=theta_w, theta_g=theta_g,
                    theta_ow_cb=theta_ow_cb, theta_og_cb=theta_og_cb,
                    droplet_volume=droplet_volume, oil_volume=oil_volume,
                    resolution=resolution, n_azimuth=n_azimuth, wg_edges=wg_edges,
                    ridge_edges=ridge_edges, meridians=meridians)
    dens = {"droplet": float(droplet_density), "oil": float(oil_density)}
    bodies = tuple(replace(b, density=dens[b.name]) for b in s.bodies)
    s = replace(s, bodies=bodies, terms=(SurfaceCentroid("hold", "droplet", "x", 0.0),),
                metadata=dict(s.metadata, kind=KIND, tilt_gravity=float(gravity),
                              droplet_density=dens["droplet"], oil_density=dens["oil"]))
    return with_tilt_surface(s, alpha)


def _tilted(surface, what):
    md = getattr(surface, "metadata", {})
    if md.get("kind") != KIND:
        raise ValueError(f"{what}: not a lis_droplet_tilted_surface surface (kind "
                         f"{md.get('kind')!r})")
    return md


def with_tilt_surface(surface, alpha: float):
    """The same surface (mesh and state kept: a continuation start) on the plate tilted by
    ``alpha`` (radians): gravity ``G cos(alpha)`` and the slope potentials
    ``rho G sin(alpha)`` of every body, with the surface's ``G`` and densities."""
    md = _tilted(surface, "with_tilt_surface")
    G = md["tilt_gravity"]
    _check_tilt(alpha, G, 0.0, 0.0)
    slopes = tuple(SurfacePotential(f"slope/{b.name}", b.name, "x",
                                    float(b.density * G * np.sin(alpha)))
                   for b in surface.bodies)
    terms = tuple(t for t in surface.terms if not t.name.startswith("slope/")) + slopes
    return replace(surface, gravity=float(G * np.cos(alpha)), terms=terms,
                   parameters=dict(surface.parameters, alpha=float(alpha)),
                   metadata=dict(md, alpha=float(alpha)))


#: the mirror plane's constraint :func:`release_meridians` keeps with ``mirror=True``
MIRROR = "mirror"


def mirror_constraint():
    """The plane ``y = 0`` (the tilted scene's mirror plane, which holds the slope direction
    ``x``), as a level set without edge integrands."""
    from lisfem.model.surface import SurfaceConstraint
    return SurfaceConstraint(MIRROR, lambda x, y, z, xp: y)


def mirror_vertices(surface) -> np.ndarray:
    """The vertices held in the meridian planes at azimuths 0 and pi (on ``y = 0``, off the
    axis): the uphill and downhill meridians of the mirror plane."""
    names = [c.name for c in surface.constraints]
    if MERIDIANS not in names:
        raise ValueError("release_meridians: the surface has no meridian constraint")
    k = names.index(MERIDIANS)
    x = np.asarray(surface.vertices, float)
    r = np.hypot(x[:, 0], x[:, 1])
    held = np.array([k in cs for cs in surface.vertex_constraints], dtype=bool)
    on = held & (np.abs(x[:, 1]) <= 1e-9 * max(float(r.max(initial=0.0)), 1e-300)) \
        & (r > 1e-9 * max(float(r.max(initial=0.0)), 1e-300))
    return np.flatnonzero(on)


def release_meridians(surface, *, mirror: bool = False):
    """``surface`` without its meridian planes (the levels' own refinement rule dropped): the
    free-vertex problem on the same mesh, to be solved from a converged meridian state
    (:func:`lisfem.newton`). On it the held centroid's multiplier is the weight along the slope
    exactly (module docstring).

    ``mirror=True`` keeps the vertices of the uphill and downhill meridians (azimuths 0 and pi,
    :func:`mirror_vertices`) in the mirror plane ``y = 0`` (:func:`mirror_constraint`; the
    edges between two of them too, so refinement keeps their midpoints there). Free vertices
    alone have a zero mode besides the translation across the slope: the mesh turning about
    the vertical axis along the drop's shape (measured: an eigenvalue at round-off, energy flat
    to 1e-15 over a turn of 20 deg); the mirror plane stops it and the translation across the
    slope, so the state can be a strict minimum by the inertia test, and keeps the measures'
    meridians. The plane ``y = 0`` contains the slope direction, so a translation of the
    scene along ``x`` stays admissible and ``f = W`` stays exact; the plane's reactions
    (along ``y``) sum to 0 (the translation across the slope is a symmetry) and are each a
    discretisation error (the symmetric drop meets the plane without a force)."""
    _tilted(surface, "release_meridians")
    names = [c.name for c in surface.constraints]
    if MERIDIANS not in names:
        raise ValueError("release_meridians: the surface has no meridian constraint")
    k = names.index(MERIDIANS)
    keep = set(mirror_vertices(surface).tolist()) if mirror else set()
    m = len(surface.constraints) - 1            # the mirror row's index after the removal

    def renumber(cs, on_mirror):
        out = tuple(c - (c > k) for c in cs if c != k)
        return out + (m,) if on_mirror else out

    e = np.asarray(surface.edges)
    vcons = tuple(renumber(cs, v in keep) for v, cs in enumerate(surface.vertex_constraints))
    econs = tuple(renumber(cs, k in cs and int(e[j, 0]) in keep and int(e[j, 1]) in keep)
                  for j, cs in enumerate(surface.edge_constraints))
    cons = tuple(c for i, c in enumerate(surface.constraints) if i != k)
    if mirror:
        cons = cons + (mirror_constraint(),)
    md = {kk: v for kk, v in surface.metadata.items()
          if kk not in ("refine", "meridian_azimuths")}
    return replace(surface, constraints=cons, vertex_constraints=vcons, edge_constraints=econs,
                   metadata=dict(md, meridians=False, mirror=bool(mirror)))


#: the names of the phase gauge's two rows (:func:`pin_phase`)
PHASE = ("phase/down", "phase/up")


def pin_phase(solution_or_surface):
    """A free-vertex tilted state (:func:`release_meridians` without ``mirror``) with the gauge
    of its two zero modes: the downhill and uphill triple vertices (the triple line's vertices of
    smallest and largest ``x``) held at their ``y`` (rows ``phase/down``, ``phase/up``: planes
    ``y = y_v``). The free state's equilibria form a family, the translation across the slope
    and the mesh turning along the drop's shape (equal energy; ``tests/test_lis_tilt_surface``),
    which these rows fix; a converged state stays one, its rows' reactions at round-off (the
    family's energy is flat) and ``f = W`` exact (the planes contain the slope direction)."""
    surface = getattr(solution_or_surface, "scene", solution_or_surface)
    _tilted(surface, "pin_phase")
    if surface.metadata.get("meridians", True) or surface.metadata.get("mirror"):
        raise ValueError("pin_phase: the surface must be released without the mirror plane "
                         "(release_meridians(surface))")
    from lisfem.model.surface import SurfaceConstraint
    x = np.asarray(surface.vertices, float)
    tri = np.asarray(ring_vertices(surface)["triple"])
    ends = (int(tri[np.argmin(x[tri, 0])]), int(tri[np.argmax(x[tri, 0])]))
    cons, vc = list(surface.constraints), list(surface.vertex_constraints)
    for name, v in zip(PHASE, ends):
        y0 = float(x[v, 1])
        vc[v] = tuple(vc[v]) + (len(cons),)
        cons.append(SurfaceConstraint(name, lambda X, Y, Z, xp, y0=y0: Y - y0))
    return replace(surface, constraints=tuple(cons), vertex_constraints=tuple(vc),
                   metadata=dict(surface.metadata, phase_pinned=ends))


def plane_reactions(solution, names) -> np.ndarray:
    """The reactions along ``y`` (energy per length) of the rows ``names`` (planes ``y =
    const``) on the vertices that carry them, as :func:`mirror_reactions`."""
    from lisfem.assembly.surface_problem import SurfaceProblem
    surface = solution.scene
    all_names = [c.name for c in surface.constraints]
    missing = [n for n in names if n not in all_names]
    if missing:
        raise ValueError(f"plane_reactions: the surface has no constraint {missing[0]!r}")
    idx = {all_names.index(n) for n in names}
    prob = SurfaceProblem(surface)
    x = np.asarray(surface.vertices, float)
    nu = np.array([solution.pressures[b] for b in prob.body_names], dtype=float)
    lin = prob.linearize(x, nu)
    r = np.asarray(lin.grad) - nu @ np.asarray(lin.volume_jac)
    full = np.zeros((prob.nv, 3))
    full[np.flatnonzero(prob.free)] = r.reshape(-1, 3)
    on = [v for v, cs in enumerate(surface.vertex_constraints) if idx.intersection(cs)]
    return -full[on, 1]


def mirror_reactions(solution) -> np.ndarray:
    """The mirror plane's reaction on each of its vertices (force along ``y``, energy per
    length; :func:`release_meridians` with ``mirror=True``): ``-dL/dy_i`` of the Lagrangian
    without the plane's rows, at the solution's state and multipliers, on the vertices that
    carry the mirror constraint (in vertex order)."""
    if MIRROR not in [c.name for c in solution.scene.constraints]:
        raise ValueError("mirror_reactions: the surface has no mirror constraint")
    return plane_reactions(solution, (MIRROR,))


def strict_minimum_check(solution) -> dict:
    """The true-minimum test of a converged tilted state, made afresh at its end state with
    least-squares multipliers (:func:`lisfem.solver.tangential.kkt_residual`), the gauge pins
    removed: ``negative``, the reduced Hessian's negative eigenvalues by inertia
    (:func:`lisfem.solver.inertia.dense_reduced_negative_count`: a dense Bunch-Kaufman
    factorisation, since SuperLU leaves the symmetric permutation on these meshes and the
    driver's count is then None), and ``min_eigenvalue``, its eigenvalue nearest 0
    (:func:`lisfem.solver.stability.reduced_min_eigenvalue`), with ``scale`` the Hessian's
    largest entry. A strict minimum: ``negative == 0`` and ``min_eigenvalue`` far above
    round-off (``scale`` times ``n eps``)."""
    from lisfem.assembly.surface_problem import SurfaceProblem
    from lisfem.solver import tangential
    from lisfem.solver.inertia import dense_reduced_negative_count
    from lisfem.solver.stability import reduced_min_eigenvalue

    surface = solution.scene
    prob = SurfaceProblem(surface)
    x = np.asarray(surface.vertices, float)
    _, nu_b, nu_c = tangential.kkt_residual(prob.linearize(x, np.zeros(len(prob.body_names))))
    lin = tangential.gauged(prob, x, prob.linearize(x, nu_b, nu_c))
    neg = dense_reduced_negative_count(lin.hess, lin.volume_jac, lin.cons_jac)
    H = lin.hess.tocsr()
    return dict(negative=neg, min_eigenvalue=reduced_min_eigenvalue(lin),
                scale=float(abs(H).max()) if H.nnz else 0.0, unknowns=int(H.shape[0]))


def comoving_force(solution) -> dict:
    """The held centroid's multiplier of a converged meridian state when its meridian planes
    move with the drop: each plane about the vertical axis through the held centroid,
    ``-sin(phi_i) (x_i - c) + cos(phi_i) y_i = 0`` with ``c`` the droplet's centroid ``x``
    (energy per length, as ``f``). At ``c = 0`` these are the meridian planes, so the meridian
    state is that formulation's equilibrium too, with the same reduced Hessian (the same
    feasible set and Lagrangian); but a translation of the whole scene along ``x`` is now
    admissible, each plane's net force along ``x`` is 0, and its ``f`` is the weight along the
    slope ``W`` exactly (an identity of the KKT system, as on free vertices,
    :func:`release_meridians`). With ``mu_i`` the planes' least-squares multipliers, ``C_i``
    their gradients and ``t`` the translation along ``x``: ``f = f_meridians + sum_i mu_i C_i
    t`` (the fixed planes' share of the load added back), and ``W - f = r . t`` for the KKT
    residual vector ``r``.

    Returns ``f``, ``f_meridians`` (the hold's least-squares multiplier with the planes fixed,
    the solution's ``f``), ``plane_share`` (``f - f_meridians``), ``residual`` (the relative KKT
    residual), ``residual_force`` (``|r|``, energy per length) and ``bound``, what ``|f - W|``
    cannot exceed: ``|r| |t|`` (Cauchy-Schwarz; ``|t|`` the square root of the free vertices'
    number) plus ``10 eps sum_i |g_i t_i|`` (the round-off of ``g . t``, ``g`` the energy
    gradient). Measured ``|r . t|`` is 0.13 to 4.0 times ``|r|`` on four levels at 10, 20 and
    30 deg (docs/forces.md)."""
    from lisfem.assembly.surface_problem import SurfaceProblem
    from lisfem.solver import tangential

    surface = solution.scene
    _tilted(surface, "comoving_force")
    names = [c.name for c in surface.constraints]
    if MERIDIANS not in names:
        raise ValueError("comoving_force: the surface has no meridian constraint")
    prob = SurfaceProblem(surface)
    x = np.asarray(surface.vertices, float)
    lin = prob.linearize_low_rank(x, np.zeros(len(prob.body_names)))
    res, nu_b, nu_c = tangential.kkt_residual(lin)
    t = prob.pack(np.tile([1.0, 0.0, 0.0], (len(x), 1)))
    k = names.index(MERIDIANS)
    rows = np.array([c == k for _, c in prob.cons_vertices], dtype=bool)
    share = float(nu_c[rows] @ (lin.cons_jac.tocsr() @ t)[rows])
    f_mer = float(nu_b[prob.body_names.index("hold")])
    g = np.asarray(lin.grad, float)
    r_abs = float(res * np.linalg.norm(g))
    eps = np.finfo(float).eps
    return dict(f=f_mer + share, f_meridians=f_mer, plane_share=share, residual=float(res),
                residual_force=r_abs,
                bound=r_abs * float(np.linalg.norm(t)) + 10.0 * eps * float(np.abs(g * t).sum()))


def meridian_minimum_check(solution) -> dict:
    """The true-minimum verdict of a converged meridian state, from the driver's own check at
    its end state (:func:`lisfem.solver.tangential.negative_eigenvalue_count`: the inertia of
    the bordered reduced KKT matrix, with a held centroid's block bordered where
    ``metadata["low_rank_centroids"]``, read only from backward-stable factors; and the
    eigenvalue nearest 0, :func:`lisfem.solver.tangential.true_minimum_check`): ``negative``
    (None where not counted), ``min_eigenvalue``, ``zero_bound`` (``n eps`` times the largest
    entry of the Hessian of the Lagrangian, bounded as that of its sparse part plus the largest
    diagonal entry of its low-rank part: an eigenvalue below it cannot be told from 0) and
    ``unknowns``. A strict minimum: ``negative == 0`` and ``min_eigenvalue`` far above
    ``zero_bound`` (then the count is not decided by round-off). Costs one linearization."""
    from lisfem.assembly.surface_problem import SurfaceProblem

    level = solution.levels[-1]
    prob = SurfaceProblem(solution.scene)
    x = np.asarray(solution.scene.vertices, float)
    nu = np.array([solution.pressures[b] for b in prob.body_names], dtype=float)
    lin = prob.linearize_low_rank(x, nu)
    H = lin.hess.tocsr()
    n = int(H.shape[0])
    low = 0.0
    if lin.low_rank is not None:               # |U diag(lam) U^T|_ij <= max_i sum_k U_ik^2 |lam_k|
        U, lam = lin.low_rank
        low = float(((U * U) @ np.abs(lam)).max(initial=0.0))
    scale = (float(abs(H).max()) if H.nnz else 0.0) + low
    neg, lam = level.get("negative_eigenvalues"), level.get("min_reduced_eigenvalue")
    return dict(negative=None if neg is None else int(neg),
                min_eigenvalue=None if lam is None else float(lam),
                zero_bound=n * float(np.finfo(float).eps) * scale, unknowns=n)


def total_weight_along_slope_surface(surface) -> float:
    """``sum over bodies of rho V G sin(alpha)`` at the target volumes: what the held centroid's
    multiplier must be on free vertices."""
    md = _tilted(surface, "total_weight_along_slope_surface")
    return float(sum(b.density * b.target for b in surface.bodies)
                 * md["tilt_gravity"] * np.sin(md["alpha"]))


def _on_meridian(x, idx, sign, what):
    """The one vertex of ``idx`` in the meridian half plane on side ``sign`` (``y = 0``,
    ``sign x > 0``)."""
    p = x[idx]
    scale = np.abs(p[:, :2]).max()
    hit = idx[(np.abs(p[:, 1]) <= 1e-9 * scale) & (sign * p[:, 0] > 0)]
    if len(hit) != 1:
        raise ValueError(f"measure_tilted_surface: {len(hit)} {what} vertices in the meridian "
                         f"plane on the {'up' if sign > 0 else 'down'}hill side, not 1 (the "
                         "tilted droplet's measures need its meridians: an even n_azimuth)")
    return int(hit[0])


def measure_tilted_surface(solution_or_surface) -> dict:
    """The uphill and downhill measures of a solved tilted 3D LIS droplet (lengths in scene
    units, angles in radians), in its mirror plane ``y = 0`` (the meridians at azimuth 0, uphill,
    and pi, downhill; the drop is symmetric in ``y``, so there the triple line is normal to the
    plane):

    ``theta_app_<side>`` the apparent angle through the droplet at the triple vertex ``T`` of
    that meridian: the tangent there of the quadratic through ``T`` and the next two cap (wg)
    vertices in the plane (:func:`lisfem.exact.measure.end_tangent`; second order in the ring
    spacing, as the 2D measure); ``h_<side>`` the triple vertex's height (the ridge height),
    ``r_<side>``, ``a_<side>``, ``b_<side>`` the triple vertex's and the inner and outer contact
    vertices' distances along ``x`` from the droplet's centroid; ``centroid`` the droplet's
    centroid ``x``; ``dtheta_app = theta_app_down - theta_app_up``, ``dh = h_down - h_up``.
    Given a solution (its multipliers) also :data:`FORCE_MEASURES`, the force-balance angles
    (:func:`force_angles_tilted`). Needs the meridians (or a free-vertex state whose
    mirror-plane vertices stayed in it)."""
    surface = getattr(solution_or_surface, "scene", solution_or_surface)
    x = np.asarray(surface.vertices, float)
    rings = ring_vertices(surface)
    fi = np.asarray(surface.facet_interface)
    wg = np.unique(np.asarray(surface.facet_vertices)[fi == surface.interface_names.index("wg")])
    c = SurfaceCentroid("c", "droplet", "x", 0.0).value(surface)
    out = {"centroid": float(c)}
    for side, sign in (("down", -1.0), ("up", 1.0)):
        t = _on_meridian(x, np.asarray(rings["triple"]), sign, "triple-line")
        p = x[wg]
        scale = np.abs(p[:, :2]).max()
        plane = wg[(np.abs(p[:, 1]) <= 1e-9 * scale) & (sign * p[:, 0] > 0)]
        plane = plane[np.argsort(x[plane, 2])]
        if len(plane) < 3 or plane[0] != t:
            raise ValueError(f"measure_tilted_surface: the cap's meridian on the {side}hill "
                             "side does not start at its triple vertex with two more vertices")
        q = np.column_stack([sign * x[plane[:3], 0], x[plane[:3], 2]])
        out[f"theta_app_{side}"] = float(angle_through_drop(end_tangent(q[0], q[1], q[2])))
        out[f"h_{side}"] = float(x[t, 2])
        out[f"r_{side}"] = float(sign * (x[t, 0] - c))
        for key, ring in (("a", "contact_ow"), ("b", "contact_og")):
            v = _on_meridian(x, np.asarray(rings[ring]), sign, ring)
            out[f"{key}_{side}"] = float(sign * (x[v, 0] - c))
    out["dtheta_app"] = out["theta_app_down"] - out["theta_app_up"]
    out["dh"] = out["h_down"] - out["h_up"]
    if hasattr(solution_or_surface, "pressures"):
        fa = force_angles_tilted(solution_or_surface)
        out.update({k: fa[k] for k in FORCE_MEASURES})
    return out


#: the force-balance measures :func:`measure_tilted_surface` adds given a solution's multipliers
FORCE_MEASURES = ("theta_force_down", "theta_force_up", "theta_force_mean", "dtheta_force")


def force_angles_tilted(solution) -> dict:
    """The apparent angle from the discrete force balance at every triple vertex of a solved
    tilted droplet (:func:`lisfem.exact.triple_line_angle.triple_line_angles`, interface ``wg``
    through the droplet; radians): the wg facets' tension and pressure force on each triple
    vertex, the pressure field with the tilt's terms (gravity ``G cos(alpha)``, the slope
    potentials and the held centroid's uniform body force ``-f / V``), is ``gamma_wg`` times
    wg's conormal at second order, at every azimuth, tilted or not. It needs the state and its
    multipliers only (no meridian plane enters the wg force; a plane's reaction is on the sum of
    the three interfaces' forces): the meridian and the released states both have it.

    Returns ``angles`` and ``azimuth`` (about the vertical axis through the droplet's held
    centroid, ``x = c``, ``y = 0``; radians, sorted), ``vertices`` (in that order),
    ``theta_force_down`` and ``theta_force_up`` (at the triple vertex in the mirror plane
    ``y = 0`` on each side, as :func:`measure_tilted_surface`), ``theta_force_mean`` (the plain
    mean over the vertices) and ``dtheta_force = down - up``."""
    from lisfem.exact.triple_line_angle import triple_line_angles
    surface = solution.scene
    _tilted(surface, "force_angles_tilted")
    tl = triple_line_angles(solution, interface="wg", body="droplet")
    x = np.asarray(surface.vertices, float)
    c = SurfaceCentroid("c", "droplet", "x", 0.0).value(surface)
    v = np.asarray(tl["vertices"])
    az = np.arctan2(x[v, 1], x[v, 0] - c)
    order = np.argsort(az)
    ang = np.asarray(tl["angles"], float)
    out = dict(angles=ang[order], azimuth=az[order], vertices=v[order],
               theta_force_mean=float(ang.mean()))
    for side, sign in (("down", -1.0), ("up", 1.0)):
        t = _on_meridian(x, v, sign, "triple-line")
        out[f"theta_force_{side}"] = float(ang[int(np.flatnonzero(v == t)[0])])
    out["dtheta_force"] = out["theta_force_down"] - out["theta_force_up"]
    return out
