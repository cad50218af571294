"""Start shapes for the surface model: closed and open triangulated surfaces to evolve from.

- :func:`icosahedron`, :func:`icosphere`: a sphere of radius ``R`` (the icosahedron refined
  1 -> 4 ``level`` times, new vertices moved onto the sphere);
- :func:`crude_cube`: the cube ``[0, side]^3`` of Surface Evolver's ``cube.fe``, each square face
  cut into 4 triangles around its centre (Surface Evolver's split of a 4-edge face);
- :func:`open_cube`: Surface Evolver's ``mound.fe`` start: the cube without its bottom face, the
  bottom vertices and edges on the constraint ``z = 0`` (with the contact-angle edge energy);
- :func:`open_box`: the cube without its bottom face and without side faces that lean on
  walls (a drop in a corner: the bottom on ``z = 0``, the open sides on one-sided walls);
- :func:`surface_of_revolution`: a generating curve ``(r_i, z_i)`` revolved about the z axis;
- :func:`staggered_tube`: an open tube between the planes ``z = 0`` and ``z = height``, its
  rings staggered by half an azimuth step (near-equilateral triangles).

Every shape is returned with outward normals (facet sign +1 in its body) and, when closed, one
body named ``"1"`` (Surface Evolver's first body). The icosahedron's triangles come from
``scipy.spatial.ConvexHull`` (its orientation fixed from the hull's outward direction); the
others are written out here.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.mesh.triangles import refine
from lisfem.model.surface import Surface, SurfaceBody, SurfaceConstraint


def _outward(vertices, triangles, centre):
    """Triangles reordered so that each normal points away from ``centre`` (convex shapes)."""
    tri = np.array(triangles, dtype=np.int64)
    p = vertices[tri]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    flip = np.einsum("fi,fi->f", n, p.mean(axis=1) - centre) < 0
    tri[flip] = tri[flip][:, ::-1]
    return tri


def _closed(vertices, triangles, target=None, **fields) -> Surface:
    tri = np.asarray(triangles, dtype=np.int64)
    body = SurfaceBody("1", tuple(range(len(tri))), (1,) * len(tri), target=target)
    return Surface.from_triangles(vertices, tri, bodies=(body,), **fields)


def icosahedron(radius: float = 1.0, target: float | None = None) -> Surface:
    """The regular icosahedron inscribed in the sphere of ``radius`` about the origin (12
    vertices, 30 edges, 20 facets), one body (volume ``target``, default free)."""
    from scipy.spatial import ConvexHull
    if not radius > 0:
        raise ValueError(f"icosahedron: radius must be positive, not {radius!r}")
    phi = 0.5 * (1.0 + np.sqrt(5.0))
    pts = []
    for a in (-1.0, 1.0):
        for b in (-phi, phi):
            pts += [(0.0, a, b), (a, b, 0.0), (b, 0.0, a)]
    v = np.array(pts) * (radius / np.sqrt(1.0 + phi * phi))
    tri = _outward(v, ConvexHull(v).simplices, np.zeros(3))
    return _closed(v, tri, target=target)


def icosphere(level: int, radius: float = 1.0, target: float | None = None) -> Surface:
    """The icosahedron refined 1 -> 4 ``level`` times (:func:`~lisfem.mesh.triangles.refine`),
    each new vertex moved radially onto the sphere of ``radius``: ``10 * 4**level + 2``
    vertices, ``20 * 4**level`` facets. No vertex is constrained (the sphere is where they
    start, not a constraint)."""
    if int(level) != level or level < 0:
        raise ValueError(f"icosphere: level must be an integer >= 0, not {level!r}")
    s = icosahedron(radius, target=target)
    for _ in range(int(level)):
        n = s.n_vertices
        s = refine(s)
        v = s.vertices.copy()
        v[n:] *= radius / np.linalg.norm(v[n:], axis=1, keepdims=True)
        s = s.with_vertices(v)
    return s


# the cube's corners i = x + 2 y + 4 z (bits), faces as outward loops
_CORNERS = np.array([(i & 1, (i >> 1) & 1, (i >> 2) & 1) for i in range(8)], dtype=float)
_FACES = {"bottom": (0, 2, 3, 1), "top": (4, 5, 7, 6), "front": (0, 1, 5, 4),
          "back": (2, 6, 7, 3), "left": (0, 4, 6, 2), "right": (1, 3, 7, 5)}


def _quads_to_triangles(side, faces):
    """Corners and face centres of the cube ``[0, side]^3`` and the 4 triangles of each face
    around its centre (loop order kept, so normals stay outward)."""
    v = list(_CORNERS * side)
    tri = []
    for loop in faces:
        c = len(v)
        v.append(np.mean([v[i] for i in loop], axis=0))
        tri += [(loop[k], loop[(k + 1) % 4], c) for k in range(4)]
    return np.array(v), np.array(tri, dtype=np.int64)


def crude_cube(side: float = 1.0, target: float | None = None) -> Surface:
    """The cube ``[0, side]^3`` (Surface Evolver's ``cube.fe``) with each square face cut into 4
    triangles around its centre: 14 vertices, 36 edges, 24 facets, one body of volume
    ``side**3`` (``target``: its prescribed volume, default free)."""
    if not side > 0:
        raise ValueError(f"crude_cube: side must be positive, not {side!r}")
    v, tri = _quads_to_triangles(side, _FACES.values())
    return _closed(v, tri, target=target)


def reverse_edges(s: Surface, which) -> Surface:
    """The same surface with the edges ``which`` stored the other way round (the facets' loops
    keep their direction: their signs on those edges flip)."""
    e = s.edges.copy()
    sg = s.facet_signs.copy()
    for k in which:
        e[k] = e[k][::-1]
        sg[s.facet_edges == k] *= -1
    return replace(s, edges=e, facet_signs=sg)


def open_cube(side: float = 1.0, angle_deg: float | None = 90.0, target: float | None = None,
              density: float = 1.0) -> Surface:
    """Surface Evolver's ``mound.fe`` start: the cube ``[0, side]^3`` without its bottom face,
    a drop on the plane ``z = 0``.

    The 5 faces are cut into 4 triangles each around their centres (13 vertices, 32 edges, 20
    facets). The 4 bottom vertices and the 4 bottom edges are on the constraint ``"z = 0"``
    (index 0, formula ``z``); the bottom edges run counter-clockwise seen from above, so the
    constraint's energy ``w = (-k y, 0, 0)`` with ``k = -cos(angle_deg)`` (mound's ``WALLT``)
    is ``k`` times the wetted area (``angle_deg=None``: no energy). One body ``"1"`` of volume
    ``side**3`` from its facets alone (the plane adds nothing to ``integral z n_z dA``),
    prescribed as ``target`` (default: that volume) with ``density``.
    """
    if not side > 0:
        raise ValueError(f"open_cube: side must be positive, not {side!r}")
    faces = [f for name, f in _FACES.items() if name != "bottom"]
    v, tri = _quads_to_triangles(side, faces)
    energy = None
    if angle_deg is not None:
        k = -np.cos(np.radians(float(angle_deg)))

        def energy(x, y, z, xp):
            return (-k * y, 0.0 * y, 0.0 * y)

    plane = SurfaceConstraint("z = 0", lambda x, y, z, xp: z, energy=energy)
    on = v[:, 2] == 0.0
    body = SurfaceBody("1", tuple(range(len(tri))), (1,) * len(tri),
                       target=side ** 3 if target is None else target, density=density)
    s = Surface.from_triangles(v, tri, constraints=(plane,), bodies=(body,),
                               vertex_constraints=tuple((0,) if o else () for o in on),
                               parameters={} if angle_deg is None else {"angle": angle_deg})
    bottom = on[s.edges].all(axis=1)
    s = replace(s, edge_constraints=tuple((0,) if b else () for b in bottom))
    # counter-clockwise seen from above: the bottom edge of each side face as its loop runs it
    rev = [e for e in np.flatnonzero(bottom).tolist()
           if s.facet_signs[s.facet_edges == e][0] < 0]
    return reverse_edges(s, rev)


#: the walls of :func:`open_box`: an open side face's plane as a one-sided level set
_WALL_PLANES = {"left": ("x >= 0", 0), "front": ("y >= 0", 1)}


def open_box(side: float = 1.0, walls=("left",), target: float | None = None,
             global_walls: bool = True) -> Surface:
    """A drop in a corner: the cube ``[0, side]^3`` without its bottom face and without the side
    faces named in ``walls`` (``"left"``: the plane ``x = 0``, ``"front"``: ``y = 0``).

    The remaining faces are cut into 4 triangles each around their centres (outward normals).
    Constraint 0 is the plane ``"z = 0"`` (an equality level set, no energy: 90 degrees), on the
    bottom vertices and edges; each open side face's plane is a wall, constraint ``1, 2, ...``
    in the order of ``walls``: ``"x >= 0"`` (formula ``x``, ``side=+1``), ``"y >= 0"`` (no
    energy: the drop wets the wall at 90 degrees), on every vertex and edge (``global_walls``,
    Surface Evolver's GLOBAL: refinement hands them on to every new vertex) or only on those of
    its plane. One
    body ``"1"`` of volume ``side**3`` (default ``target``) from its facets alone: the plane
    and the vertical walls add nothing to ``integral z n_z dA``. Unused corners are dropped.
    """
    if not side > 0:
        raise ValueError(f"open_box: side must be positive, not {side!r}")
    walls = tuple(walls)
    bad = [w for w in walls if w not in _WALL_PLANES]
    if bad or len(set(walls)) != len(walls):
        raise ValueError(f"open_box: walls must be distinct names among "
                         f"{sorted(_WALL_PLANES)}, not {walls!r}")
    faces = [f for name, f in _FACES.items() if name != "bottom" and name not in walls]
    v, tri = _quads_to_triangles(side, faces)
    used = np.unique(tri)
    renum = -np.ones(len(v), dtype=np.int64)
    renum[used] = np.arange(len(used))
    v, tri = v[used], renum[tri]
    cons = [SurfaceConstraint("z = 0", lambda x, y, z, xp: z)]
    on = [v[:, 2] == 0.0]
    for w in walls:
        name, axis = _WALL_PLANES[w]
        cons.append(SurfaceConstraint(name, (lambda a: lambda x, y, z, xp: (x, y, z)[a])(axis),
                                      side=1))
        on.append(v[:, axis] == 0.0)
    on = np.array(on)                                     # (constraints, vertices)
    if global_walls:
        on[1:] = True
    vc = tuple(tuple(int(c) for c in np.flatnonzero(on[:, i])) for i in range(len(v)))
    body = SurfaceBody("1", tuple(range(len(tri))), (1,) * len(tri),
                       target=side ** 3 if target is None else target)
    s = Surface.from_triangles(v, tri, constraints=tuple(cons), bodies=(body,),
                               vertex_constraints=vc)
    ec = tuple(tuple(int(c) for c in np.flatnonzero(on[:, a] & on[:, b]))
               for a, b in s.edges.tolist())
    return replace(s, edge_constraints=ec)


def surface_of_revolution(r, z, n_azimuth: int, fixed_ends: bool = False,
                          target: float | None = None) -> Surface:
    """The generating curve ``(r_i, z_i)`` revolved about the z axis into triangles.

    Point ``i`` with ``r_i > 0`` becomes a ring of ``n_azimuth`` vertices at the azimuths
    ``2 pi j / n_azimuth``; an end point with ``r_i = 0`` becomes one vertex on the axis (a fan of
    triangles), and only the ends may touch the axis. Between two rings each quadrilateral is cut
    by the diagonal from ring ``i``'s vertex ``j`` to ring ``i+1``'s vertex ``j+1``. Normals
    point to the right of the curve's direction in the ``(r, z)`` half plane (``r`` to the right,
    ``z`` up): a curve from the bottom of the axis to its top through ``r > 0`` gives outward
    normals. A curve touching the axis at both ends gives a closed surface with one body ``"1"``
    (``target``, default free); otherwise the surface is open with no body, and ``fixed_ends``
    fixes its end rings (vertices and edges). Landmarks ``"axis_start"``/``"axis_end"`` name
    the axis vertices."""
    r = np.asarray(r, dtype=float).ravel()
    z = np.asarray(z, dtype=float).ravel()
    n = int(n_azimuth)
    if r.shape != z.shape or len(r) < 2:
        raise ValueError("surface_of_revolution: r and z must have the same length >= 2")
    if n != n_azimuth or n < 3:
        raise ValueError(f"surface_of_revolution: n_azimuth must be an integer >= 3, not "
                         f"{n_azimuth!r}")
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(z))):
        raise ValueError("surface_of_revolution: r and z must be finite")
    if np.any(r < 0):
        raise ValueError(f"surface_of_revolution: r[{int(np.flatnonzero(r < 0)[0])}] < 0")
    axis = r == 0
    if np.any(axis[1:-1]):
        raise ValueError(f"surface_of_revolution: point {int(np.flatnonzero(axis[1:-1])[0]) + 1}"
                         " is on the axis; only the curve's ends may touch it")
    if axis[0] and axis[-1] and len(r) < 3:
        raise ValueError("surface_of_revolution: a curve from axis to axis needs >= 3 points")
    phi = 2.0 * np.pi * np.arange(n) / n
    verts, rings = [], []
    for ri, zi in zip(r, z):
        start = len(verts)
        if ri == 0:
            verts.append((0.0, 0.0, zi))
            rings.append([start] * n)
        else:
            verts += [(ri * np.cos(p), ri * np.sin(p), zi) for p in phi]
            rings.append(list(range(start, start + n)))
    tri = []
    for i in range(len(r) - 1):
        a, b = rings[i], rings[i + 1]
        for j in range(n):
            j1 = (j + 1) % n
            if not axis[i]:
                tri.append((a[j], a[j1], b[j1]))
            if not axis[i + 1]:
                tri.append((a[j], b[j1], b[j]))
    v = np.array(verts)
    closed = bool(axis[0] and axis[-1])
    landmarks = {}
    if axis[0]:
        landmarks["axis_start"] = rings[0][0]
    if axis[-1]:
        landmarks["axis_end"] = rings[-1][0]
    fields = {"landmarks": landmarks}
    if closed:
        return _closed(v, tri, target=target, **fields)
    s = Surface.from_triangles(v, tri, **fields)
    if fixed_ends:
        ring = np.full(len(v), -1)
        for i in (0, len(r) - 1):
            if not axis[i]:
                ring[rings[i]] = i
        fx = ring >= 0
        same = (ring[s.edges[:, 0]] == ring[s.edges[:, 1]]) & fx[s.edges[:, 0]]
        s = replace(s, fixed=fx, edge_fixed=same)
    return s


def staggered_tube(radius: float, height: float, n_azimuth: int, rings: int,
                   target: float | None = None) -> Surface:
    """An open tube of ``radius`` from ``z = 0`` to ``z = height``: ``rings + 1`` rings of
    ``n_azimuth`` vertices at equal heights, ring ``k`` turned by half an azimuth step when
    ``k`` is odd (its vertices at ``2 pi (j + k/2) / n``), each band between two rings cut into
    ``2 n_azimuth`` triangles (the staggered lattice: no near-cocircular quadrilaterals, the
    triangles near-equilateral when ``height / rings`` is about ``0.87`` times the chord).

    Outward normals. Constraint 0 ``"z = 0"`` holds the bottom ring's vertices and edges,
    constraint 1 ``"z = height"`` the top ring's, with the CONTENT ``(y z, 0, 0)`` along the
    top rim: as the facets run it (clockwise seen from above) it is ``height`` times the area
    the rim encloses, the top plate's part of ``integral z dx dy``; the bottom plate adds
    nothing. So body ``"1"`` (volume ``target``, default the start's) holds exactly the liquid
    between the planes. The rims' edges are stored as their facets run them (a contact energy
    on them is then a wetted area). ``rings >= 1``, ``n_azimuth >= 3``."""
    if not (radius > 0 and height > 0):
        raise ValueError(f"staggered_tube: radius and height must be positive, not "
                         f"{radius!r}, {height!r}")
    n, m = int(n_azimuth), int(rings)
    if n != n_azimuth or n < 3 or m != rings or m < 1:
        raise ValueError(f"staggered_tube: n_azimuth >= 3 and rings >= 1 (integers), not "
                         f"{n_azimuth!r}, {rings!r}")
    k, j = np.meshgrid(np.arange(m + 1), np.arange(n), indexing="ij")
    phi = 2.0 * np.pi * (j + 0.5 * (k % 2)) / n
    v = np.column_stack([radius * np.cos(phi).ravel(), radius * np.sin(phi).ravel(),
                         (height * k / m).ravel()])
    v[:n, 2], v[m * n:, 2] = 0.0, float(height)
    tri = []
    for b in range(m):
        for i in range(n):
            p, q = b * n + i, b * n + (i + 1) % n
            r, t = p + n, q + n
            tri += [(p, q, r), (q, t, r)] if b % 2 == 0 else [(p, q, t), (p, t, r)]
    tri = np.array(tri, dtype=np.int64)
    where = np.full(len(v), -1)
    where[:n], where[m * n:] = 0, 1
    h = float(height)
    lo = SurfaceConstraint("z = 0", lambda x, y, z, xp: z)
    hi = SurfaceConstraint("z = height", lambda x, y, z, xp: z - h,
                           content=lambda x, y, z, xp: (y * z, 0.0 * z, 0.0 * z))
    body = SurfaceBody("1", tuple(range(len(tri))), (1,) * len(tri), target=target)
    s = Surface.from_triangles(v, tri, constraints=(lo, hi), bodies=(body,),
                               vertex_constraints=tuple(() if w < 0 else (int(w),)
                                                        for w in where))
    ec = tuple((int(where[a]),) if where[a] >= 0 and where[a] == where[b] else ()
               for a, b in s.edges.tolist())
    s = replace(s, edge_constraints=ec)
    rim = [e for e, c in enumerate(ec) if c and s.facet_signs[s.facet_edges == e][0] < 0]
    s = reverse_edges(s, rim)
    if target is None:
        from lisfem.model.surface_integrals import body_volumes
        s = replace(s, bodies=(replace(body, target=float(body_volumes(s)[0])),))
    return s


__all__ = ["icosahedron", "icosphere", "crude_cube", "open_cube", "open_box", "surface_of_revolution",
           "staggered_tube"]
