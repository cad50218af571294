"""Per-element integrands: the replaceable piece that turns a model into energies and volumes.

One concept, the element: each element class holds its integrands and its own geometry
(splitting, polylines, chain rebuilds), so the module is long (over 600 lines) but single.

One source for every caller: the formulas take the array module ``xp`` as an argument (default:
:func:`array_module` of the inputs), so the assembly's JAX kernels (``xp=jax.numpy``, traced and
differentiated) and the NumPy evaluation of the reader and ``lisfem check`` (``xp=numpy``,
:mod:`lisfem.model.integrals`) run the same code. End
points ``p0 = (x0, y0)``, ``p1 = (x1, y1)`` are arrays whose last axis is the coordinate: one
edge ``(2,)`` in a kernel, or ``(E, 2)`` for all edges at once with NumPy.

An element type (an :class:`Element`) provides three pure functions of one edge:

``measure(p0, p1, xp)``  what a unit tension multiplies: the edge length in the string model, the
                         area of the swept conical frustum in the axisymmetric model.
``content(p0, p1, xp)``  the edge's contribution to the volume of a body it bounds with sign +1:
                         the exact integral of ``-y dx`` (2D area, Surface Evolver's
                         ``edge_area``) or of ``-2 pi x y dx`` (volume of revolution about
                         ``x = 0``, by Green's theorem). Both vanish on ``y = 0`` and on vertical
                         lines, so a boundary closed by the substrate or the axis need not list
                         those pieces.
``moment(p0, p1, xp)``   the contribution to ``integral of y dV`` (for gravity): ``-y^2/2 dx`` or
                         ``-pi x y^2 dx``.

All three are exact for straight segments. Curved elements are :class:`Element` subclasses
with ``n_dofs > 0``: degrees of freedom an edge carries besides its end points, passed to the
three functions after ``p1`` as an array ``dofs`` whose last axis has ``n_dofs`` entries; the
assembly only calls these functions. :class:`StringArc` is the circular-arc edge of the string
model (one dof: the arc's turning angle ``phi``), selected by ``Scene.element = "arc"``;
:class:`AxisymmetricArc` the same arc as a generating curve (Gauss-Legendre quadrature).

An element also owns its geometry (NumPy classmethods; the straight versions on
:class:`Element`, the arcs' on :class:`ArcGeometry`): points along an edge, its curve length,
splitting, the polyline for plots and measures, the angle from chord to tangent, the points
checked against walls and the axis, the segments for crossing tests, and the chain rebuilds of
:mod:`lisfem.mesh`. No other module compares an element's name (``tests/test_elements.py``
walks the source); they ask :func:`element_of`. One concept, the edge element (its integrands
and its geometry), in one module of about 700 lines.
"""


from __future__ import annotations

import numpy as np


def array_module(*arrays):
    """``jax.numpy`` if any of ``arrays`` is a JAX array or tracer, else ``numpy``."""
    if any(type(a).__module__.startswith(("jax", "jaxlib")) for a in arrays):
        from lisfem.runtime.kernels import jnp
        return jnp
    return np


def length(p0, p1, xp=None):
    """Length of the straight segment ``p0 -> p1``."""
    xp = xp or array_module(p0, p1)
    d = p1 - p0
    return xp.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])


class Element:
    """An edge element: the three integrands of one edge (module docstring).

    ``model``      the scene model it serves; ``dimension`` the dimension of space of the
    physical problem; ``n_dofs`` the degrees of freedom an edge carries besides its two end
    points (0: a straight segment, fully given by its end points).
    """

    model: str = ""
    dimension: int = 0
    n_dofs: int = 0
    #: the element's name on every interface (``Scene.element``, ``--element``, ``element=``)
    name: str = "linear"
    #: formal order of convergence of the measured quantities under uniform refinement (the
    #: order is measured on the levels; this is the expectation it is compared with)
    order: float = 2.0
    #: splitting an edge keeps its shape exactly (its new vertex is then never moved onto the
    #: edge's constraints, which would bend it)
    exact_split: bool = False
    #: interior points per edge for crossing tests (0: the chord is the edge)
    samples: int = 0
    #: a builder's default number of edges per interface with this element
    default_resolution: int = 128

    @staticmethod
    def measure(p0, p1, xp=None):
        raise NotImplementedError

    @staticmethod
    def content(p0, p1, xp=None):
        raise NotImplementedError

    @staticmethod
    def moment(p0, p1, xp=None):
        raise NotImplementedError

    # --- geometry (NumPy). Rows are edges; ``dofs`` is ``(k, n_dofs)``, relative to each
    # edge's own direction (tail p0 to head p1). The straight element's versions here; curved
    # elements override them (:class:`ArcGeometry`). Chain methods take a chain's points ``P``
    # (``(k + 1, 2)``, ``P[0] == P[-1]`` for a closed loop) and its edges' dofs along it.

    @classmethod
    def no_dofs(cls, k: int) -> np.ndarray:
        return np.zeros((int(k), cls.n_dofs))

    @classmethod
    def oriented(cls, dofs, orient) -> np.ndarray:
        """The dofs of edges run in the directions ``orient`` (+1 as stored, -1 backwards)."""
        return np.asarray(dofs, float).reshape(len(orient), cls.n_dofs)

    @staticmethod
    def points(p0, p1, dofs, t) -> np.ndarray:
        """Points at curve-length fractions ``t`` (1D) along each edge: ``(k, len(t), 2)``."""
        p0, p1 = np.atleast_2d(p0).astype(float), np.atleast_2d(p1).astype(float)
        t = np.asarray(t, dtype=float)
        return p0[:, None, :] + t[None, :, None] * (p1 - p0)[:, None, :]

    @staticmethod
    def curve_lengths(p0, p1, dofs) -> np.ndarray:
        """Length of each edge's curve (the chord for a straight edge)."""
        return np.linalg.norm(np.atleast_2d(p1) - np.atleast_2d(p0), axis=-1)

    @classmethod
    def through(cls, p0, q, p1) -> np.ndarray:
        """Dofs of the edges ``p0 -> p1`` whose curve passes through ``q`` (rows)."""
        return cls.no_dofs(len(np.atleast_2d(p0)))

    @staticmethod
    def start_turn(dofs) -> np.ndarray:
        """Angle (radians, counter-clockwise) from each edge's chord to its tangent at ``p0``."""
        return np.zeros(len(dofs))

    @staticmethod
    def check_dofs(dofs) -> str | None:
        """Why these edge dofs are not valid (None: they are)."""
        return None

    @classmethod
    def interior_points(cls, p0, p1, dofs) -> np.ndarray:
        """Points of one edge (``dofs`` its row) between its end points that walls and the axis
        must respect: none for a straight edge (it cannot cross a flat wall, or the axis,
        between two allowed end points)."""
        return np.zeros((0, 2))

    @classmethod
    def segments(cls, V, E, dofs, which=None):
        """The edges ``which`` (default all) as straight segments for crossing tests:
        ``(points, segments, owner)``, ``owner[k]`` the edge of segment ``k``. Curved edges
        are sampled at ``samples`` interior points each (sharing the end vertices with their
        neighbours, so only true crossings are found)."""
        V, E = np.asarray(V, float), np.asarray(E)
        which = np.arange(len(E)) if which is None else np.asarray(which)
        if not cls.samples:
            return V, E[which], which
        nv, Ew = len(V), E[which]
        t = np.linspace(0.0, 1.0, cls.samples + 1)[1:-1]
        inner = cls.points(V[Ew[:, 0]], V[Ew[:, 1]], np.asarray(dofs)[which], t)   # (k, m, 2)
        k, m = inner.shape[:2]
        ids = nv + np.arange(k * m).reshape(k, m)
        chain = np.column_stack([Ew[:, 0], ids, Ew[:, 1]])
        segs = np.stack([chain[:, :-1], chain[:, 1:]], axis=-1).reshape(-1, 2)
        return np.concatenate([V, inner.reshape(-1, 2)]), segs, np.repeat(which, m + 1)

    @classmethod
    def split_midpoints(cls, p0, p1, dofs, kappa):
        """Index-stable splitting (Surface Evolver's ``r``): the new vertex of each edge and
        the dofs of both halves. A straight edge's new vertex goes on its local circle of
        curvature ``kappa`` (:mod:`lisfem.model.local_circles`)."""
        from lisfem.model.local_circles import arc_point
        mid = arc_point(np.atleast_2d(p0), np.atleast_2d(p1), np.asarray(kappa, float),
                        np.full(len(np.atleast_2d(p0)), 0.5))
        return mid, cls.no_dofs(len(mid))

    @classmethod
    def chain_polyline(cls, P, dofs, per_edge: int = 16) -> np.ndarray:
        """Points along the chain (its vertices kept exactly): the vertices themselves for
        straight edges, ``per_edge`` segments per curved edge."""
        return np.asarray(P, dtype=np.float64)

    @classmethod
    def chain_from_points(cls, P, closed: bool) -> np.ndarray:
        """Dofs of a new chain through ``P`` estimated from the points alone."""
        return cls.no_dofs(len(P) - 1)

    @classmethod
    def chain_split(cls, P, dofs, which, closed: bool):
        """The marked edges split at their middles: ``(points, dofs)`` (straight edges: the
        new points on the local circles)."""
        from lisfem.model.local_circles import split_points
        Q = split_points(P, closed, which)
        return Q, cls.no_dofs(len(Q) - 1)

    @classmethod
    def chain_resample(cls, D, m: int, at_vertices: bool):
        """``m`` edges equally spaced along the polyline ``D`` (a chain's curve sampled, or its
        vertices when ``at_vertices``): ``(points, dofs)``."""
        from lisfem.model.local_circles import resample_polyline
        return resample_polyline(D, m), cls.no_dofs(m)

    @classmethod
    def chain_coarsen(cls, P, dofs, idx) -> np.ndarray:
        """Dofs of the edges joining the kept points ``P[idx]`` (on the same curve)."""
        return cls.no_dofs(len(idx) - 1)

    @classmethod
    def chain_redistribute(cls, P, dofs, m, closed: bool):
        """``m`` edges (default: as many) equally spaced in length along the chain's curve
        (straight edges: its local circles): ``(points, dofs)``."""
        from lisfem.model.local_circles import redistribute_points
        Q = redistribute_points(P, m, closed)
        return Q, cls.no_dofs(len(Q) - 1)

    @classmethod
    def chain_average(cls, P, dofs, closed: bool):
        """Tangential averaging (Surface Evolver's ``V`` in lisfem): each interior point (every
        point of a closed loop) moves along the chord of its two neighbours to the projection
        of their midpoint, simultaneously; ``(points, dofs)``."""
        P = np.asarray(P, dtype=np.float64)
        new = P.copy()
        n = len(P) - 1
        idx = np.arange(0 if closed else 1, n)
        if len(idx):
            prv = P[np.where(idx == 0, n - 1, idx - 1)] if closed else P[idx - 1]
            nxt = P[idx + 1]
            t = nxt - prv
            L = np.linalg.norm(t, axis=1)
            ok = L > 0
            v, t = idx[ok], t[ok] / L[ok, None]
            shift = np.sum((0.5 * (prv[ok] + nxt[ok]) - P[v]) * t, axis=1)
            new[v] = P[v] + shift[:, None] * t
            if closed:
                new[n] = new[0]
        return new, cls.no_dofs(n)


class StringSegment(Element):
    """Straight edge of a plane curve (the string model); energies per unit depth."""

    model = "string"
    dimension = 2

    @staticmethod
    def measure(p0, p1, xp=None):
        return length(p0, p1, xp)

    @staticmethod
    def content(p0, p1, xp=None):
        return -0.5 * (p0[..., 1] + p1[..., 1]) * (p1[..., 0] - p0[..., 0])

    @staticmethod
    def moment(p0, p1, xp=None):
        y0, dy, dx = p0[..., 1], p1[..., 1] - p0[..., 1], p1[..., 0] - p0[..., 0]
        return -0.5 * dx * (y0 * y0 + y0 * dy + dy * dy / 3.0)


class AxisymmetricSegment(Element):
    """Straight segment of a generating curve ``(r, z)``, revolved about ``r = 0``."""

    model = "axisymmetric"
    dimension = 3

    @staticmethod
    def measure(p0, p1, xp=None):
        xp = xp or array_module(p0, p1)
        return xp.pi * (p0[..., 0] + p1[..., 0]) * length(p0, p1, xp)

    @staticmethod
    def content(p0, p1, xp=None):
        xp = xp or array_module(p0, p1)
        x0, y0 = p0[..., 0], p0[..., 1]
        dx, dy = p1[..., 0] - x0, p1[..., 1] - y0
        return -2.0 * xp.pi * dx * (x0 * y0 + 0.5 * (x0 * dy + y0 * dx) + dx * dy / 3.0)

    @staticmethod
    def moment(p0, p1, xp=None):
        xp = xp or array_module(p0, p1)
        x0, y0 = p0[..., 0], p0[..., 1]
        dx, dy = p1[..., 0] - x0, p1[..., 1] - y0
        return -xp.pi * dx * (x0 * y0 * y0 + 0.5 * (2 * x0 * y0 * dy + dx * y0 * y0)
                              + (x0 * dy * dy + 2 * dx * y0 * dy) / 3.0 + 0.25 * dx * dy * dy)


# --- circular-arc edges (string model) -------------------------------------------------------

_SMALL_PHI = 1e-3    # below: Taylor series (error ~ phi^8 relative), so derivatives stay finite


def _safe(phi, xp):
    """``(small, phi_s)``: where ``|phi|`` is below ``_SMALL_PHI``, and ``phi`` with those
    entries replaced by a harmless value (the double-``where`` that keeps JAX derivatives of the
    unused branch finite)."""
    small = xp.abs(phi) < _SMALL_PHI
    return small, xp.where(small, 0.5, phi)


def arc_length_factor(phi, xp=None):
    """``L / c = (phi/2) / sin(phi/2)``: arc length over chord length for turning angle ``phi``."""
    xp = xp or array_module(phi)
    small, ps = _safe(phi, xp)
    p2 = phi * phi
    series = 1.0 + p2 * (1.0 / 24 + p2 * (7.0 / 5760 + p2 * 31.0 / 967680))
    return xp.where(small, series, 0.5 * ps / xp.sin(0.5 * ps))


def _phi_minus_sin(p, xp):
    """``p - sin p`` without cancellation (series up to ``p^21`` for ``|p| < 1``)."""
    p2 = p * p
    acc = 0.0
    for k in range(10, 0, -1):           # terms (-1)^(k+1) p^(2k+1) / (2k+1)!
        f = 1.0
        for j in range(1, 2 * k + 2):
            f *= j
        acc = p2 * acc + (1.0 if k % 2 else -1.0) / f
    return xp.where(xp.abs(p) < 1.0, p * p2 * acc, p - xp.sin(p))


def arc_segment_factor(phi, xp=None):
    """``A / c^2 = (phi - sin phi) / (8 sin^2(phi/2))``: signed area between the arc and its
    chord over the chord length squared (positive for ``phi > 0``)."""
    xp = xp or array_module(phi)
    small, ps = _safe(phi, xp)
    p2 = phi * phi
    series = phi * (1.0 / 12 + p2 * (1.0 / 360 + p2 * (1.0 / 10080 + p2 / 302400)))
    sh = xp.sin(0.5 * ps)
    return xp.where(small, series, _phi_minus_sin(ps, xp) / (8.0 * sh * sh))


_H_SERIES = (1 / 240, 1 / 4032, 1 / 86400, 1 / 2128896, 691 / 39626496000, 1 / 1642291200,
             3617 / 177843714048000, 43867 / 66785545322496000, 174611 / 8451133291560960000,
             77683 / 122087446228500480000, 236364091 / 12274087947331475865600000)


def arc_segment_moment_factor(phi, xp=None):
    """``h(phi) = 1/12 - cot(phi/2) g(phi)/2`` (``g`` :func:`arc_segment_factor`): the first
    moment of the circular segment between the arc and its chord about the chord, over ``c^3``
    (even in ``phi``; the segment lies on the side the arc bulges to). A series in ``phi^2``
    for ``|phi| < 1`` (to ``phi^22``; the closed form cancels there), exact for small arcs:
    ``phi^2/240``, the parabolic segment's ``(2/3) c s (2/5) s`` with sagitta ``s = c phi/8``."""
    xp = xp or array_module(phi)
    small = xp.abs(phi) < 1.0
    ps = xp.where(small, 1.5, phi)
    p2 = phi * phi
    acc = 0.0
    for a in _H_SERIES[::-1]:
        acc = acc * p2 + a
    closed = 1.0 / 12 - 0.5 * arc_segment_factor(ps, xp) * xp.cos(0.5 * ps) / xp.sin(0.5 * ps)
    return xp.where(small, p2 * acc, closed)


def arc_points(p0, p1, phi, t):
    """Points at arc-length fractions ``t`` (1D) along the arc ``p0 -> p1`` of turning angle
    ``phi`` (NumPy; ``p0``, ``p1`` ``(E, 2)``, ``phi`` ``(E,)``; returns ``(E, len(t), 2)``).

    The arc's middle is at the signed distance ``-(c/2) tan(phi/4)`` along the chord's left
    normal (it bulges to the right of the chord for ``phi > 0``, a left turn)."""
    p0, p1 = np.atleast_2d(p0).astype(float), np.atleast_2d(p1).astype(float)
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    t = np.asarray(t, dtype=float)
    d = p1 - p0
    c = np.hypot(d[:, 0], d[:, 1])
    u = d / np.where(c > 0, c, 1.0)[:, None]
    nl = np.column_stack([-u[:, 1], u[:, 0]])
    half = 0.5 * phi
    th = half[:, None] * (2 * t[None, :] - 1)              # angle from the arc's middle
    small = np.abs(half) < 1e-8
    sh = np.where(small, 1.0, np.sin(half))
    # along-chord offset from the midpoint (c/2) sin(th)/sin(half); offset to the right of the
    # chord (c/2) (cos th - cos half)/sin(half), both with their limits for a flat arc
    along = np.where(small[:, None], (2 * t[None, :] - 1), np.sin(th) / sh[:, None])
    right = np.where(small[:, None], half[:, None] * (1 - (2 * t[None, :] - 1) ** 2) / 2,
                     (np.cos(th) - np.cos(half)[:, None]) / sh[:, None])
    mid = 0.5 * (p0 + p1)
    hc = 0.5 * c[:, None, None]
    return (mid[:, None, :] + hc * along[:, :, None] * u[:, None, :]
            - hc * right[:, :, None] * nl[:, None, :])


def arc_turning(p0, q, p1):
    """Turning angle of the circular arc from ``p0`` through ``q`` to ``p1`` (rows; NumPy):
    twice the signed angle between ``q - p0`` and ``p1 - q`` (the inscribed-angle theorem)."""
    a, b = q - p0, p1 - q
    return 2.0 * np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
                            a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1])




class ArcGeometry:
    """The geometry of circular-arc edges (one dof: the turning angle ``phi``, chord-relative),
    shared by :class:`StringArc` and :class:`AxisymmetricArc`: the methods of
    :class:`Element` for an edge that is its own circular arc. Splitting halves the turning
    angle at the arc's middle (the shape is unchanged); every rebuild puts the new vertices on
    the arcs and gives each new edge the arc through its end points and the old curve's point
    halfway between them (exact where the curve is a circle)."""

    name = "arc"
    order = 4.0
    exact_split = True
    samples = 16

    @classmethod
    def oriented(cls, dofs, orient):
        return np.asarray(dofs, float).reshape(len(orient), 1) * \
            np.asarray(orient, float)[:, None]

    @staticmethod
    def points(p0, p1, dofs, t):
        return arc_points(p0, p1, np.asarray(dofs, float).reshape(-1), t)

    @staticmethod
    def curve_lengths(p0, p1, dofs):
        p0, p1 = np.atleast_2d(p0), np.atleast_2d(p1)
        return (np.linalg.norm(p1 - p0, axis=-1)
                * arc_length_factor(np.asarray(dofs, float).reshape(-1), np))

    @classmethod
    def through(cls, p0, q, p1):
        return arc_turning(np.atleast_2d(p0), np.atleast_2d(q), np.atleast_2d(p1))[:, None]

    @staticmethod
    def start_turn(dofs):
        return -0.5 * np.asarray(dofs, float).reshape(len(dofs), -1)[:, 0]

    @staticmethod
    def check_dofs(dofs):
        if np.size(dofs) and np.max(np.abs(dofs)) >= 2 * np.pi:
            return "an arc edge turns by 2 pi or more"
        return None

    @classmethod
    def interior_points(cls, p0, p1, dofs):
        """``samples`` points spread along the arc and those where its tangent is horizontal or
        vertical (the extremes in each coordinate: exact for walls along the axes, such as the
        substrate ``y = 0``, and for the axis)."""
        phi = float(np.asarray(dofs).reshape(-1)[0])
        t = list(np.linspace(0.0, 1.0, cls.samples + 1)[1:-1])
        if abs(phi) > 1e-12:        # where the tangent angle is a multiple of pi/2
            d = np.asarray(p1, float) - np.asarray(p0, float)
            a0 = np.arctan2(d[1], d[0]) - 0.5 * phi
            lo, hi = sorted((a0, a0 + phi))
            for kk in range(int(np.floor(lo / (np.pi / 2))), int(np.ceil(hi / (np.pi / 2))) + 1):
                tt = (kk * np.pi / 2 - a0) / phi
                if 0.0 < tt < 1.0:
                    t.append(tt)
        return arc_points(p0, p1, phi, t)[0]

    @classmethod
    def split_midpoints(cls, p0, p1, dofs, kappa):
        phi = np.asarray(dofs, float).reshape(-1)
        return arc_points(p0, p1, phi, [0.5])[:, 0], 0.5 * phi[:, None]

    @classmethod
    def chain_polyline(cls, P, dofs, per_edge: int = 16):
        P = np.asarray(P, dtype=np.float64)
        t = np.linspace(0.0, 1.0, per_edge + 1)[:-1]
        pts = arc_points(P[:-1], P[1:], np.asarray(dofs, float).reshape(-1), t).reshape(-1, 2)
        return np.concatenate([pts, P[-1:]])

    @classmethod
    def chain_from_points(cls, P, closed):
        from lisfem.model.local_circles import turning_from_polyline
        return turning_from_polyline(np.asarray(P, float), closed)[:, None]

    @classmethod
    def chain_split(cls, P, dofs, which, closed):
        P = np.asarray(P, dtype=np.float64)
        phi = np.asarray(dofs, float).reshape(-1)
        sel = np.flatnonzero(which)
        mids = arc_points(P[sel], P[sel + 1], phi[sel], [0.5])[:, 0]
        new = np.repeat(np.where(which, 0.5 * phi, phi), np.where(which, 2, 1))
        return np.insert(P, sel + 1, mids, axis=0), new[:, None]

    @classmethod
    def chain_resample(cls, D, m, at_vertices):
        from lisfem.model.local_circles import resample_polyline
        Q = D if at_vertices and len(D) - 1 == 2 * m else resample_polyline(D, 2 * m)
        return Q[::2], arc_turning(Q[:-1:2], Q[1::2], Q[2::2])[:, None]

    @classmethod
    def chain_coarsen(cls, P, dofs, idx):
        phi = np.asarray(dofs, float).reshape(-1)
        a, b = idx[:-1], idx[1:]
        mid = np.array([arc_points(P[(i + j) // 2], P[(i + j) // 2 + 1], phi[(i + j) // 2],
                                   [0.5])[0, 0] if (j - i) % 2 else P[(i + j) // 2]
                        for i, j in zip(a, b)]).reshape(-1, 2)
        return np.where(b - a == 1, phi[a], arc_turning(P[a], mid, P[b]))[:, None]

    @classmethod
    def _at(cls, P, phi, s_vertex, s):
        """Points at curve lengths ``s`` along the chain of arcs (``s_vertex``: the lengths at
        its vertices)."""
        ne = len(P) - 1
        j = np.clip(np.searchsorted(s_vertex, s, side="right") - 1, 0, ne - 1)
        L = s_vertex[j + 1] - s_vertex[j]
        t = np.clip(np.where(L > 0, (s - s_vertex[j]) / np.where(L > 0, L, 1.0), 0.0), 0, 1)
        out = np.empty((len(s), 2))
        for k in np.unique(j):     # the points on arc k (arc_points: one t-vector per arc)
            sel = j == k
            out[sel] = arc_points(P[k], P[k + 1], phi[k], t[sel])[0]
        return out

    @classmethod
    def _rebuild_on(cls, P, phi, s_vertex, s_new):
        """Points at the lengths ``s_new`` (increasing, ends included) of the chain of arcs and
        the arcs through consecutive ones and the old curve's point halfway between them."""
        Q = cls._at(P, phi, s_vertex, s_new)
        mids = cls._at(P, phi, s_vertex, 0.5 * (s_new[:-1] + s_new[1:]))
        return Q, arc_turning(Q[:-1], mids, Q[1:])[:, None]

    @classmethod
    def chain_redistribute(cls, P, dofs, m, closed):
        P = np.asarray(P, dtype=np.float64)
        phi = np.asarray(dofs, float).reshape(-1)
        m = len(P) - 1 if m is None else int(m)
        s = np.r_[0.0, np.cumsum(cls.curve_lengths(P[:-1], P[1:], phi))]
        Q, d = cls._rebuild_on(P, phi, s, np.linspace(0.0, s[-1], m + 1))
        Q[0], Q[-1] = P[0], P[-1]
        return Q, d

    @classmethod
    def chain_average(cls, P, dofs, closed):
        """Each interior point (every point of a closed loop) moves along the chain's arcs to
        the point halfway in length between its neighbours, simultaneously; the new arcs pass
        through the old curve's points halfway between their ends."""
        P = np.asarray(P, dtype=np.float64)
        phi = np.asarray(dofs, float).reshape(-1)
        n = len(P) - 1
        s = np.r_[0.0, np.cumsum(cls.curve_lengths(P[:-1], P[1:], phi))]
        S = s[-1]
        s_new = s.copy()
        s_new[1:n] = 0.5 * (s[:n - 1] + s[2:])
        if closed and n > 1:      # the anchor too: halfway between its neighbours across it,
            s_new[0] = 0.5 * ((s[n - 1] - S) + s[1])          # on the loop traversed twice
            s_new[n] = s_new[0] + S
            s_new += S if s_new[0] < 0 else 0.0
            Q, d = cls._rebuild_on(np.r_[P, P[1:]], np.r_[phi, phi], np.r_[s, S + s[1:]], s_new)
            Q[-1] = Q[0]
            return Q, d
        Q, d = cls._rebuild_on(P, phi, s, s_new)
        Q[0], Q[-1] = P[0], P[-1]
        return Q, d

class StringArc(ArcGeometry, Element):
    """Circular-arc edge of a plane curve (the string model); energies per unit depth.

    One dof per edge, ``phi = dofs[..., 0]``: the turning angle of the tangent from ``p0`` to
    ``p1`` (radians, positive for a counter-clockwise, left turn; 0 is the straight chord;
    ``|phi| < 2 pi``). With the chord length ``c``: radius ``c / (2 sin(phi/2))``, length
    ``c (phi/2)/sin(phi/2)`` and content (``integral of -y dx`` along the arc) the straight
    chord's plus the circular segment ``c^2 (phi - sin phi)/(8 sin^2(phi/2))`` (a left-turning
    arc lies to the right of its chord, adding area to a body on its left). Series near
    ``phi = 0`` keep every derivative finite. The moment (gravity) is exact too: the chord's, plus the
    segment's area times the chord midpoint's height, plus the segment's first moment about its
    chord (:func:`arc_segment_moment_factor`).
    """

    model = "string"
    dimension = 2
    n_dofs = 1
    default_resolution = 1      # at equilibrium without gravity every interface is one arc

    @staticmethod
    def measure(p0, p1, dofs, xp=None):
        xp = xp or array_module(p0, p1, dofs)
        return length(p0, p1, xp) * arc_length_factor(dofs[..., 0], xp)

    @staticmethod
    def content(p0, p1, dofs, xp=None):
        xp = xp or array_module(p0, p1, dofs)
        d = p1 - p0
        c2 = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]
        return (StringSegment.content(p0, p1, xp)
                + c2 * arc_segment_factor(dofs[..., 0], xp))

    @staticmethod
    def moment(p0, p1, dofs, xp=None):
        xp = xp or array_module(p0, p1, dofs)
        d = p1 - p0
        c2 = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]
        phi = dofs[..., 0]
        y_mid = 0.5 * (p0[..., 1] + p1[..., 1])
        # the chord's moment, the segment's area times the chord midpoint's height, and the
        # segment's first moment about its chord (c^3 h(phi), along the chord's right normal,
        # whose y component is -dx/c)
        return (StringSegment.moment(p0, p1, xp) + c2 * arc_segment_factor(phi, xp) * y_mid
                - c2 * d[..., 0] * arc_segment_moment_factor(phi, xp))



# --- circular-arc generating curves (axisymmetric model) --------------------------------------

_GAUSS_POINTS = 16       # Gauss-Legendre nodes per arc: exact for the straight chord (cubic
                         # integrands), error ~ (3 phi / 4)^32 / 32! for the arc's trigonometric
                         # integrands (below 1e-16 relative for |phi| < pi)
_GL_X, _GL_A = np.polynomial.legendre.leggauss(_GAUSS_POINTS)
_GL_T, _GL_W = 0.5 * (_GL_X + 1.0), 0.5 * _GL_A         # nodes and weights on [0, 1] (sum 1)
_SMALL_SINC = 0.1        # below: Taylor series of sin(x)/x (error ~ x^14/15!)


def _sinc(x, xp):
    """``sin(x)/x`` (unnormalised) with a series near 0, so every derivative is accurate."""
    small = xp.abs(x) < _SMALL_SINC
    xs = xp.where(small, 0.5, x)
    x2 = x * x
    series = 1.0 + x2 * (-1.0 / 6 + x2 * (1.0 / 120 + x2 * (-1.0 / 5040 + x2 * (
        1.0 / 362880 + x2 * (-1.0 / 39916800 + x2 / 6227020800)))))
    return xp.where(small, series, xp.sin(xs) / xs)


def axi_arc_nodes(p0, p1, phi, xp=None):
    """Points ``(x, y)`` and tangent ``(dx, dy)`` (per unit parameter) of the circular arc
    ``p0 -> p1`` of turning angle ``phi`` at the Gauss-Legendre nodes ``t`` of ``[0, 1]``
    (last axis: the nodes; leading axes: those of ``phi``).

    With ``h = phi/2`` and the chord ``d = p1 - p0``, the tangent at ``t`` is the chord turned by
    ``phi (t - 1/2)`` and scaled by ``L/c = 1/sinc(h)``; integrated,
    ``p(t) = p0 + t sinc(h t)/sinc(h) R(h (t - 1)) d`` (``R``: rotation, counter-clockwise).
    The same arc as :func:`arc_points` and :class:`StringArc`, smooth through ``phi = 0``."""
    xp = xp or array_module(p0, p1, phi)
    t = xp.asarray(_GL_T)
    h = 0.5 * phi[..., None]
    inv = 1.0 / _sinc(h, xp)
    dx, dy = (p1[..., 0] - p0[..., 0])[..., None], (p1[..., 1] - p0[..., 1])[..., None]
    a = h * (t - 1.0)
    s = t * _sinc(h * t, xp) * inv
    ca, sa = xp.cos(a), xp.sin(a)
    x = p0[..., 0][..., None] + s * (ca * dx - sa * dy)
    y = p0[..., 1][..., None] + s * (sa * dx + ca * dy)
    b = phi[..., None] * (t - 0.5)
    cb, sb = xp.cos(b), xp.sin(b)
    return x, y, inv * (cb * dx - sb * dy), inv * (sb * dx + cb * dy)


class AxisymmetricArc(ArcGeometry, Element):
    """Circular-arc segment of a generating curve ``(r, z)``, revolved about ``r = 0``.

    The same arc and dof as :class:`StringArc` (``phi = dofs[..., 0]``, the turning angle from
    ``p0`` to ``p1``, positive for a left turn; 0 is the straight chord), so the 2D machinery
    (walls along the arc, refinement, :func:`lisfem.mesh.to_arcs`, ``measure_lis``) applies
    unchanged. The integrals over the surface of revolution have no short closed form; they are
    Gauss-Legendre sums over ``_GAUSS_POINTS`` nodes (:func:`axi_arc_nodes`), accurate to
    round-off (the integrands are trigonometric polynomials of degree at most 3 in the arc's
    angle) and exact for the straight chord (cubic in ``t``), where they reproduce
    :class:`AxisymmetricSegment`:

    * measure ``2 pi integral of x ds``, with ``ds = L dt`` (``L`` the arc length);
    * content ``-2 pi integral of x y dx`` (Green's theorem, the sign of the straight element);
    * moment ``-pi integral of x y^2 dx``.
    """

    model = "axisymmetric"
    dimension = 3
    n_dofs = 1
    default_resolution = 8      # the ow and og meridians are not circles

    @staticmethod
    def measure(p0, p1, dofs, xp=None):
        xp = xp or array_module(p0, p1, dofs)
        x, _, _, _ = axi_arc_nodes(p0, p1, dofs[..., 0], xp)
        L = StringArc.measure(p0, p1, dofs, xp)          # the arc's length
        return 2.0 * xp.pi * L * xp.sum(x * _GL_W, axis=-1)

    @staticmethod
    def content(p0, p1, dofs, xp=None):
        xp = xp or array_module(p0, p1, dofs)
        x, y, dx, _ = axi_arc_nodes(p0, p1, dofs[..., 0], xp)
        return -2.0 * xp.pi * xp.sum(x * y * dx * _GL_W, axis=-1)

    @staticmethod
    def moment(p0, p1, dofs, xp=None):
        xp = xp or array_module(p0, p1, dofs)
        x, y, dx, _ = axi_arc_nodes(p0, p1, dofs[..., 0], xp)
        return -xp.pi * xp.sum(x * y * y * dx * _GL_W, axis=-1)


ELEMENTS = {"string": StringSegment, "axisymmetric": AxisymmetricSegment}   # straight, by model
ELEMENT_TYPES = {(m, "linear"): el for m, el in ELEMENTS.items()}        # (model, name) -> class
ELEMENT_TYPES[("string", "arc")] = StringArc
ELEMENT_TYPES[("axisymmetric", "arc")] = AxisymmetricArc


def element_of(scene) -> type[Element]:
    """The element class of a scene (its model and ``element`` name)."""
    return element_for(scene.model, scene.element)


def element_names(model: str | None = None) -> list[str]:
    """The element names (of one model, or of any)."""
    return sorted({e for m, e in ELEMENT_TYPES if model is None or m == model})


def carries_dofs(element: str) -> bool:
    """Whether edges of the element named ``element`` carry dofs of their own (a curved
    element), in any model."""
    return any(cls.n_dofs > 0 for (_, name), cls in ELEMENT_TYPES.items() if name == element)


def element_for(model: str, element: str = "linear") -> type[Element]:
    """The element class of a model name and an element name (``"linear"``: straight edges,
    ``"arc"``: circular arcs)."""
    try:
        return ELEMENT_TYPES[(model, element)]
    except KeyError:
        if model not in ELEMENTS:
            raise ValueError(f"unknown model {model!r}; expected one of "
                             f"{sorted(ELEMENTS)}") from None
        raise ValueError(f"no {element!r} element for the {model} model; expected one of "
                         f"{sorted(e for m, e in ELEMENT_TYPES if m == model)}") from None
