"""The LIS droplet builder: a droplet on a liquid-infused surface with its lubricant ridge.

The droplet is built as a half droplet: the mirror line (2D) or axis (3D) is ``x = 0`` and the
substrate is ``y = 0``, and a wall (a one-sided constraint ``y >= 0``) for every vertex that is
not a contact point: no interface can pass below it. In 2D ``droplet_volume`` is the whole
droplet's area (the half scene's body holds half of it) and ``oil_volume`` the area of one
ridge; in 3D both are full volumes (the ridge is a ring). Pressures and every measured quantity
are those of the whole droplet. Names: :mod:`lisfem.lis.names`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.lis import analytic
from lisfem.runtime import roundoff
from lisfem.model import validation
from lisfem.lis.validation import neumann
from lisfem.exact.catalogue import (AXIS, SUBSTRATE, WALL, cap_radius, check_model, check_positive,
                                    check_resolution, polygon_content)
from lisfem.lis.names import INTERFACES, KIND
from lisfem.model.scene import Scene, coordinate_x, disc_area
from lisfem.model.builtin_terms import Body, PointTerm


#: the builder's named parameters (radians, and volumes as in :func:`lis_droplet`)
PARAMETERS = ("theta_o", "theta_w", "theta_g", "theta_ow_cb", "theta_og_cb", "droplet_volume",
              "oil_volume")


def laws(model: str) -> dict:
    """The coefficient laws of an LIS droplet scene (:mod:`lisfem.model.parameters`): the tensions
    by the sine law with ``gamma_wg = 1`` (Eq. 5), the wetting weights, the targets (the half
    scene's droplet holds half the area in 2D). JAX-traceable; the builder's numbers are
    these laws at its arguments."""
    half = 0.5 if model == "string" else 1.0

    def g_ow(p, xp):
        return xp.sin(p["theta_g"]) / xp.sin(p["theta_o"])

    def g_og(p, xp):
        return xp.sin(p["theta_w"]) / xp.sin(p["theta_o"])

    return {
        "tension/ow": g_ow,
        "tension/og": g_og,
        "weights/wetting under droplet": lambda p, xp: g_ow(p, xp) * xp.cos(p["theta_ow_cb"]),
        "weights/wetting under gas": lambda p, xp: -g_og(p, xp) * xp.cos(p["theta_og_cb"]),
        "target/droplet": lambda p, xp: half * p["droplet_volume"],
        "target/oil": lambda p, xp: 1.0 * p["oil_volume"],
    }


def _arc(p0, phi0, phi1, drop, n):
    """n+1 points of a circular arc from p0 leaving at angle phi0, arriving at angle phi1 after a
    height drop ``drop`` > 0 (None if no such arc runs forward)."""
    dphi = (phi1 - phi0 + np.pi) % (2 * np.pi) - np.pi
    kappa = (np.cos(phi0 + dphi) - np.cos(phi0)) / drop
    if abs(dphi) < 1e-9 or abs(kappa) < 1e-12:
        s = np.sin(phi0)
        if s >= 0:
            return None
        t = np.linspace(0, 1, n + 1)[:, None]
        return p0 + t * drop / -s * np.array([np.cos(phi0), np.sin(phi0)])
    if dphi / kappa <= 0:
        return None
    phi = phi0 + np.linspace(0, 1, n + 1) * dphi
    x = p0[0] + (np.sin(phi) - np.sin(phi0)) / kappa
    y = p0[1] - (np.cos(phi) - np.cos(phi0)) / kappa
    out = np.column_stack([x, y])
    out[-1, 1] = 0.0
    return out


_GUESS_POINTS = 32   # arc points used while sizing the initial guess (Newton fixes the rest)


def _ridge_height(oil_of, target, cap_height, R, near=None):
    """The ridge height whose initial-guess ridge holds ``target`` (None if none does).

    ``oil_of(h)`` is the guess ridge's content (None where no ridge can be drawn). With ``near``
    (the height of a previous, slightly different cap) a bracket around it is tried first;
    otherwise, or if that fails, a scan from 1e-9 R to 0.9 of the cap height brackets the
    root for ``brentq``.
    """
    from scipy.optimize import brentq   # here: importing lisfem.lis stays light (lisfem check)

    def f(hh):
        return (oil_of(hh) or 0.0) - target

    if near is not None:
        lo, hi = 0.5 * near, min(2.0 * near, 0.9 * cap_height)
        flo, fhi = f(lo), f(hi)
        if oil_of(lo) is not None and flo < 0 < fhi:
            return brentq(f, lo, hi, xtol=1e-12 * lo, rtol=1e-10)
    hs = np.geomspace(1e-9 * R, 0.9 * cap_height, 40)
    vals = [oil_of(hh) for hh in hs]
    ok = [i for i, v in enumerate(vals) if v is not None and v > 0]
    if not ok or max(vals[i] for i in ok) < target:
        return None
    i_hi = next(i for i in ok if vals[i] >= target)
    lo = hs[max(ok[0], i_hi - 1)] if i_hi > ok[0] else hs[ok[0]] * 1e-3
    return brentq(f, lo, hs[i_hi], xtol=1e-12 * lo, rtol=1e-10)


def lis_droplet(model: str = "string", *, theta_o: float, theta_w: float, theta_g: float,
                theta_ow_cb: float, theta_og_cb: float, droplet_volume: float,
                oil_volume: float, resolution: int | None = None,
                element: str = "linear", **surface_options) -> Scene:
    """A droplet on a liquid-infused substrate with its lubricant ridge (half scene).

    Tensions by the sine law with ``gamma_wg = 1``. Bodies ``droplet`` and ``oil``; interfaces
    ``wg`` (apex -> triple point), ``ow`` (triple point -> inner contact) and ``og`` (triple point
    -> outer contact), each with ``resolution`` edges. The wetting energy relative to a gas-exposed
    substrate, ``gamma_ow cos(theta_ow_cb) * (wetted measure to a) - gamma_og cos(theta_og_cb) *
    (wetted measure to b)``, is two point terms on the contact vertices.

    Initial guess: a cap at the vanishing-ridge angle (Eq. 2) and two circular ridge arcs leaving
    the cap at the Neumann angles and reaching the substrate at the CB angles, sized to the oil
    volume.

    Parameters
    ----------
    model : {"string", "axisymmetric", "surface"}, default "string"
        2D (a curve in the plane), 3D axisymmetric (a generating curve) or triangulated
        surfaces in 3D (:mod:`lisfem.lis.droplet_surface`: the whole droplet, no half scene;
        ``resolution`` is then the number of 1->4 refinements, default 2, and
        ``surface_options`` are its ``n_azimuth``, ``wg_edges``, ``ridge_edges``,
        ``meridians``).
    theta_o, theta_w, theta_g : float
        The Neumann angles in radians, each in ``(0, pi)``, with
        ``theta_o + theta_w + theta_g = 2 pi``.
    theta_ow_cb, theta_og_cb : float
        The Cassie-Baxter angles (radians) of the oil on the substrate under the droplet and under
        the gas, both measured through the oil.
    droplet_volume : float
        The droplet's volume (2D: its whole area; the half scene holds half of it).
    oil_volume : float
        The volume of the oil ridge the half scene holds (area in 2D).
    resolution : int, optional
        Edges per interface. Default: 128 for ``"linear"``; for ``"arc"`` 1 in the string model
        (at equilibrium every interface is one exact arc) and 8 in the axisymmetric model (whose
        ow and og meridians are not circles).
    element : {"linear", "arc"}, default "linear"
        Straight edges or circular-arc edges (:class:`lisfem.model.elements.AxisymmetricArc` in
        the axisymmetric model); the arcs of the initial guess are the guess's circles.
    **surface_options
        ``model="surface"`` only: ``n_azimuth`` (default 12), ``wg_edges`` (3), ``ridge_edges``
        (1), ``meridians`` (True, the default, ``"contact"`` or False) of
        :func:`lisfem.lis.droplet_surface.lis_droplet_surface`.

    Returns
    -------
    Scene
        The half scene, with the angles and volumes in its ``parameters`` and ``metadata``
        (``model="surface"``: a :class:`~lisfem.model.surface.Surface`, the whole droplet).

    Raises
    ------
    ValueError
        An angle out of range, Neumann angles that do not sum to ``2 pi``, a non-positive volume,
        an unknown model or element, or no vanishing-ridge angle for these angles.
    """
    if model == "surface":
        from lisfem.lis.droplet_surface import lis_droplet_surface
        from lisfem.model.facets import ELEMENT_NAMES
        if element not in ELEMENT_NAMES:
            raise ValueError(f"lis_droplet('surface'): element must be one of {ELEMENT_NAMES} "
                             f"(flat triangles), not {element!r}")
        from lisfem.lis.droplet_surface import GUESS_RESOLUTION
        # the axisymmetric guess validates every angle and volume (and raises with its words)
        guess = lis_droplet("axisymmetric", theta_o=theta_o, theta_w=theta_w, theta_g=theta_g,
                            theta_ow_cb=theta_ow_cb, theta_og_cb=theta_og_cb,
                            droplet_volume=droplet_volume, oil_volume=oil_volume,
                            resolution=GUESS_RESOLUTION)
        return lis_droplet_surface(guess, resolution=resolution, parameters=PARAMETERS,
                                   **surface_options)
    if surface_options:
        raise TypeError(f"lis_droplet({model!r}): {', '.join(sorted(surface_options))} only "
                        "apply to model='surface'")
    from lisfem.model.elements import element_for
    check_model(model)
    el = element_for(model, element)     # raises on an unknown element
    if el.n_dofs:      # a curved element: through the straight guess at twice its resolution
        m = el.default_resolution if resolution is None else int(resolution)
        if m < 1:
            raise ValueError(f"resolution must be at least 1 {el.name} edge per interface, "
                             f"got {m!r}")
        from lisfem.mesh.resampling import resample
        linear = lis_droplet(model, theta_o=theta_o, theta_w=theta_w, theta_g=theta_g,
                             theta_ow_cb=theta_ow_cb, theta_og_cb=theta_og_cb,
                             droplet_volume=droplet_volume, oil_volume=oil_volume,
                             resolution=2 * m)
        out = resample(linear, [m, m, m], element=el.name)
        return replace(out, metadata=dict(out.metadata, resolution=m, element=el.name))
    check_model(model)
    n = check_resolution(128 if resolution is None else resolution, interfaces=3)
    theta_o, theta_w, theta_g = neumann(theta_o, theta_w, theta_g)
    theta_ow_cb = validation.open_angle("theta_ow_cb", theta_ow_cb)
    theta_og_cb = validation.open_angle("theta_og_cb", theta_og_cb)
    droplet_volume = check_positive("droplet_volume", droplet_volume)
    oil_volume = validation.volume("oil_volume", oil_volume, reference=droplet_volume)
    g_ow, g_wg, g_og = (float(t) for t in analytic.tensions_from_neumann(theta_o, theta_w, theta_g))
    cos_s = g_og * np.cos(theta_og_cb) - g_ow * np.cos(theta_ow_cb)
    if not -1 < cos_s < 1:
        raise ValueError(f"no vanishing-ridge apparent angle: cos(theta_app^S) = {cos_s:.6g} lies "
                         "outside (-1, 1) (the droplet would spread completely or detach)")
    theta_s = float(np.arccos(cos_s))
    v_drop = droplet_volume / 2 if model == "string" else droplet_volume

    def ridge(R, h, n):
        """Triple point and the two ridge arcs for a cap of radius R cut at height h."""
        yc = -R * np.cos(theta_s)
        if h - yc >= R:
            return None
        T = np.array([np.sqrt(R * R - (h - yc) ** 2), h])
        theta_t = np.pi - np.arctan2(T[0] / R, -(h - yc) / R)
        ow = _arc(T, np.pi - theta_t + theta_w, np.pi + theta_ow_cb, h, n)
        og = _arc(T, np.pi - theta_t - theta_g, -theta_og_cb, h, n)
        if ow is None or og is None or not 0 < ow[-1, 0] < og[-1, 0]:
            return None
        return T, ow, og

    def build(R, h, n=n):
        arcs = ridge(R, h, n)
        if arcs is None:
            return None
        T, ow, og = arcs
        yc = -R * np.cos(theta_s)
        ang_t = np.arctan2(T[1] - yc, T[0])
        ang = np.linspace(np.pi / 2, ang_t, n + 1)
        wg = np.column_stack([R * np.cos(ang), yc + R * np.sin(ang)])
        wg[0, 0], wg[-1] = 0.0, T
        return wg, ow, og

    def oil_of(R, h):
        g = ridge(R, h, _GUESS_POINTS)
        if g is None:
            return None
        _, ow, og = g
        return polygon_content(np.concatenate([og[::-1], ow[1:]]), model)

    R = cap_radius(v_drop, theta_s, model)
    h = None
    for _ in range(3):
        h = _ridge_height(lambda hh: oil_of(R, hh), oil_volume, R * (1 - np.cos(theta_s)), R, h)
        if h is None:
            raise ValueError(
                f"cannot build an initial ridge holding oil_volume={oil_volume:g} next to a "
                f"droplet of volume {droplet_volume:g}: the ridge would engulf the droplet")
        wg, ow, og = build(R, h, _GUESS_POINTS)
        drop = polygon_content(np.r_[[[0.0, 0.0]], ow[::-1], wg[::-1][1:]], model)
        R_sized = R
        R *= (v_drop / drop) ** (1 / (2 if model == "string" else 3))
    wg, ow, og = build(R, h) or build(R_sized, h)

    verts = np.r_[wg, ow[1:], og[1:]]
    T, C1, C2 = n, 2 * n, 3 * n
    wg_e = [(i, i + 1) for i in range(n)]
    ow_idx = [T] + list(range(n + 1, 2 * n + 1))
    og_idx = [T] + list(range(2 * n + 1, 3 * n + 1))
    ow_e = list(zip(ow_idx[:-1], ow_idx[1:]))
    og_e = list(zip(og_idx[:-1], og_idx[1:]))
    edges = np.array(wg_e + ow_e + og_e)
    tensions = np.r_[np.full(n, g_wg), np.full(n, g_ow), np.full(n, g_og)]
    iface = np.r_[np.zeros(n, int), np.ones(n, int), np.full(n, 2)]
    E_wg, E_ow, E_og = np.arange(n), np.arange(n, 2 * n), np.arange(2 * n, 3 * n)
    bodies = (
        Body("droplet", tuple(np.r_[E_wg, E_ow]), tuple([-1] * (2 * n)), v_drop),
        Body("oil", tuple(np.r_[E_ow, E_og]), tuple([1] * n + [-1] * n), oil_volume),
    )
    wet = coordinate_x if model == "string" else disc_area
    points = (
        PointTerm("wetting under droplet", (C1,), (g_ow * np.cos(theta_ow_cb),), wet),
        PointTerm("wetting under gas", (C2,), (-g_og * np.cos(theta_og_cb),), wet),
    )
    vcons = [(2,)] * len(verts)      # every vertex: the substrate is a wall
    vcons[0] = (0, 2)
    vcons[C1] = (1,)
    vcons[C2] = (1,)
    meta = dict(kind=KIND, model=model, theta_o=theta_o, theta_w=theta_w,
                theta_g=theta_g, theta_ow_cb=theta_ow_cb, theta_og_cb=theta_og_cb,
                droplet_volume=droplet_volume, oil_volume=oil_volume, resolution=n,
                gamma_ow=g_ow, gamma_wg=g_wg, gamma_og=g_og)
    verts = roundoff.coordinates(verts)     # LISFEM_PERTURB (off by default)
    return Scene(model=model, vertices=verts, edges=edges, tensions=tensions,
                 fixed=np.zeros(len(verts), bool), vertex_constraints=tuple(vcons),
                 constraints=(AXIS, SUBSTRATE, WALL), bodies=bodies, point_terms=points,
                 edge_interface=iface, interface_names=INTERFACES,
                 landmarks=dict(apex=0, triple=T, contact_ow=C1, contact_og=C2), metadata=meta,
                 parameters={k: meta[k] for k in PARAMETERS}, laws=laws(model))
