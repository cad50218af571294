"""A 2D LIS droplet on a plate tilted by ``alpha``, its lubricant heavy too: the builder of the
whole scene (no mirror line), its re-tilting, and its uphill and downhill measures.

**The frame.** Equivalent frame: the plate is ``y = 0`` and gravity is tilted,
``g = -G (sin alpha, cos alpha)``, so downhill is ``-x``. The energy gains, per body of density
``rho``, ``rho G cos(alpha) integral y dA`` (the scene's ``gravity`` with the bodies'
densities) and ``rho G sin(alpha) integral x dA`` (a
:class:`~lisfem.model.centroid.BodyPotential` ``"slope/<body>"``).

**The scene.** One droplet (body ``droplet``, area ``droplet_volume``), its cap ``wg`` from the
downhill triple point ``T_down`` over the apex to the uphill one ``T_up``, and on each side an
oil-droplet interface ``ow`` down to the inner contact ``C1_<side>`` and an oil-gas meniscus
``og`` down to the outer contact ``C2_<side>``. The lubricant (``oil="shared"``, default) is one
body ``oil`` of both ridges (area ``2 oil_volume``, one pressure): oil can drain from the uphill
ridge to the downhill one, as it does through the wetting ridge's ring around a 3D drop; with
``oil="separate"`` each ridge is a body of its own (``oil_down``, ``oil_up``, each of area
``oil_volume``). Wetting energies as :func:`lisfem.lis.lis_droplet` (the jump of the
substrate's energy density at each contact point times its ``x``).

**What holds the drop.** Without hysteresis the drop slides, so something must hold it:

- the builder: :class:`~lisfem.model.centroid.Centroid` ``"hold"`` holds the
  droplet's centroid ``x`` at ``centroid`` (default 0). Its multiplier ``f = dE*/dc`` is the
  TOTAL weight along the slope, ``(rho_d V_d + rho_o V_o) G sin(alpha)``, exactly (a
  translation of the whole scene along ``x`` changes only the potentials, by that per unit,
  and the centroid by 1; the wetting terms' jumps sum to 0). The row's reaction is a uniform
  force on the droplet plus a pressure shift: it cancels the droplet's own weight along the
  slope, so with ``rho_o = 0`` the held drop is the level drop under ``G cos(alpha)`` (equal
  uphill and downhill angles). The oil's weight along the slope is not cancelled: the ridges
  differ, and through the triple points so do the apparent angles.
- :func:`pin_contacts`: the droplet's inner contact points ``C1_down`` and ``C1_up`` fixed where a
  converged scene has them (a drop that settled on the level plate, then tilted: full
  contact-angle hysteresis at the inner contact line); no centroid row. The droplet's own
  weight along the slope then deforms it too. A pinned equilibrium exists only while the
  oil-droplet interface leaves each pin above the substrate (:func:`lies_on_substrate`):
  where it lies on the wall ``y >= 0`` next to a pin, the droplet would advance past it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.exact.catalogue import SUBSTRATE, WALL, check_positive, polygon_content
from lisfem.exact.measure import angle_through_drop, end_tangent
from lisfem.lis.pair import half_string_drop
from lisfem.lis.names import INTERFACES
from lisfem.model.builtin_terms import Body, PointTerm
from lisfem.model.centroid import Centroid, body_potential
from lisfem.model.scene import Scene, coordinate_x

__all__ = ["lis_droplet_tilted", "with_tilt", "pin_contacts", "lies_on_substrate", "measure_tilted",
           "OIL_MODES", "SIDES", "total_weight_along_slope"]

KIND = "lis_droplet_tilted"
OIL_MODES = ("shared", "separate")
#: the two sides: ``down`` at ``-x`` (downhill), ``up`` at ``+x``
SIDES = ("down", "up")


def _check_tilt(alpha, gravity, rho_d, rho_o):
    if not (np.isfinite(alpha) and 0 <= alpha < np.pi / 2):
        raise ValueError(f"lis_droplet_tilted: alpha = {alpha!r} must be a finite angle in "
                         "[0, pi/2) radians")
    for name, v in (("gravity", gravity), ("droplet_density", rho_d), ("oil_density", rho_o)):
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"lis_droplet_tilted: {name} = {v!r} must be finite and >= 0")


def lis_droplet_tilted(*, theta_o: float, theta_w: float, theta_g: float,
                       theta_ow_cb: float, theta_og_cb: float, droplet_volume: float,
                       oil_volume: float, alpha: float, gravity: float,
                       droplet_density: float = 1.0, oil_density: float = 1.0,
                       oil: str = "shared", centroid: float = 0.0,
                       resolution: int = 16) -> Scene:
    """A whole 2D LIS droplet on a plate tilted by ``alpha`` (module docstring).

    Parameters
    ----------
    theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb : float
        The Neumann and Cassie-Baxter angles (radians), as :func:`lisfem.lis.lis_droplet`.
    droplet_volume : float
        The droplet's area.
    oil_volume : float
        One ridge's area (the shared body holds twice it).
    alpha : float
        The tilt (radians, in ``[0, pi/2)``); downhill is ``-x``.
    gravity : float
        ``G`` (energy per length^3 per density: ``G rho`` over ``gamma_wg = 1`` is the inverse
        square capillary length).
    droplet_density, oil_density : float, default 1
        The bodies' densities (>= 0).
    oil : {"shared", "separate"}, default "shared"
        One lubricant body for both ridges, or one per ridge.
    centroid : float, default 0
        The held centroid ``x``.
    resolution : int, default 16
        Straight edges per ridge interface (the cap has ``2 resolution``).

    Returns
    -------
    Scene
        The string-model scene: bodies ``droplet`` and ``oil`` (or ``oil_down``, ``oil_up``),
        landmarks ``T_<side>``, ``C1_<side>``, ``C2_<side>``, ``apex``; terms ``hold``
        and ``slope/<body>``; ``parameters`` with ``alpha``.

    Raises
    ------
    ValueError
        A tilt, gravity or density out of range, an unknown ``oil`` mode, or the level
        builder's own errors (angles, volumes).
    """
    if oil not in OIL_MODES:
        raise ValueError(f"lis_droplet_tilted: oil must be one of {OIL_MODES}, got {oil!r}")
    _check_tilt(alpha, gravity, droplet_density, oil_density)
    if not np.isfinite(centroid):
        raise ValueError("lis_droplet_tilted: the centroid is not finite")
    droplet_volume = check_positive("droplet_volume", droplet_volume)
    oil_volume = check_positive("oil_volume", oil_volume)
    half, n = half_string_drop(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb,
                               droplet_volume, oil_volume, resolution)
    V = np.asarray(half.vertices, float)
    m = half.metadata
    wg, ow, og = V[:n + 1], np.r_[V[n:n + 1], V[n + 1:2 * n + 1]], np.r_[V[n:n + 1],
                                                                         V[2 * n + 1:]]
    verts: list = []
    index: dict = {}

    def point(key, xy):
        if key not in index:
            index[key] = len(verts)
            verts.append(np.asarray(xy, float) + [centroid, 0.0])
        return index[key]

    curves = []

    def curve(name, iface, pts, start, end):
        ids = [point(start, pts[0])]
        ids += [point((name, k), q) for k, q in enumerate(pts[1:-1], 1)]
        ids.append(point(end, pts[-1]))
        curves.append((name, iface, ids))

    def side(p, s):
        return np.column_stack([s * p[:, 0], p[:, 1]])

    # the cap from the downhill triple point over the apex to the uphill one
    curve("wg", 0, np.r_[side(wg[::-1], -1), wg[1:]], "T_down", "T_up")
    index["apex"] = index[("wg", n)]
    for name, s in (("down", -1), ("up", 1)):
        curve(f"ow_{name}", 1, side(ow, s), f"T_{name}", f"C1_{name}")
        curve(f"og_{name}", 2, side(og, s), f"T_{name}", f"C2_{name}")
    edges, iface, edge_ids = [], [], {}
    for name, k, ids in curves:
        edge_ids[name] = list(range(len(edges), len(edges) + len(ids) - 1))
        edges += list(zip(ids[:-1], ids[1:]))
        iface += [k] * (len(ids) - 1)

    def body(name, pieces, target, density):
        e, sg = [], []
        for curve_name, sign in pieces:
            e += edge_ids[curve_name]
            sg += [sign] * len(edge_ids[curve_name])
        return Body(name, tuple(e), tuple(sg), target, density=float(density))

    # counterclockwise loops (content -y dx; the substrate contributes nothing)
    ridges = {"down": [("og_down", 1), ("ow_down", -1)], "up": [("ow_up", 1), ("og_up", -1)]}
    drop = body("droplet", [("ow_up", -1), ("wg", -1), ("ow_down", 1)], droplet_volume,
                droplet_density)
    if oil == "shared":
        oils = (body("oil", ridges["down"] + ridges["up"], 2 * oil_volume, oil_density),)
    else:
        oils = tuple(body(f"oil_{k}", ridges[k], oil_volume, oil_density) for k in SIDES)
    g_ow, g_og = m["gamma_ow"], m["gamma_og"]
    w_drop = g_ow * np.cos(m["theta_ow_cb"])          # d_drop - d_oil
    w_gas = -g_og * np.cos(m["theta_og_cb"])          # d_oil - d_gas
    points = (PointTerm("wetting under droplet", (index["C1_down"], index["C1_up"]),
                        (-w_drop, w_drop), coordinate_x),
              PointTerm("wetting under gas", (index["C2_down"], index["C2_up"]),
                        (-w_gas, w_gas), coordinate_x))
    contacts = {index[f"C{k}_{s}"] for k in (1, 2) for s in SIDES}
    vcons = tuple((0,) if i in contacts else (1,) for i in range(len(verts)))
    tension = np.array([m["gamma_wg"], g_ow, g_og])[np.array(iface)]
    landmarks = {k: v for k, v in index.items() if isinstance(k, str)}
    meta = dict(kind=KIND, model="string", oil=oil, pinned=False, resolution=n,
                droplet_volume=droplet_volume, oil_volume=oil_volume, alpha=float(alpha),
                tilt_gravity=float(gravity), droplet_density=float(droplet_density),
                oil_density=float(oil_density), gamma_ow=g_ow, gamma_wg=m["gamma_wg"],
                gamma_og=g_og, **{k: m[k] for k in ("theta_o", "theta_w", "theta_g",
                                                    "theta_ow_cb", "theta_og_cb")})
    scene = Scene(model="string", vertices=np.array(verts), edges=np.array(edges),
                  tensions=tension, fixed=np.zeros(len(verts), bool), vertex_constraints=vcons,
                  constraints=(SUBSTRATE, WALL), bodies=(drop,) + oils, point_terms=points,
                  edge_interface=np.array(iface), interface_names=INTERFACES,
                  landmarks=landmarks, metadata=meta,
                  terms=(Centroid("hold", "droplet", "x", float(centroid)),),
                  parameters=dict(alpha=float(alpha)))
    return with_tilt(scene, alpha)


def _tilted(scene, what: str) -> Scene:
    """``scene`` if :func:`lis_droplet_tilted` built it, else ValueError naming ``what``."""
    md = getattr(scene, "metadata", {})
    missing = [k for k in ("C1_down", "C1_up", "T_down", "T_up") if k not in scene.landmarks]
    if md.get("kind") != KIND or missing:
        raise ValueError(f"{what}: not a lis_droplet_tilted scene (kind {md.get('kind')!r}"
                         + (f", no landmarks {missing}" if missing else "") + ")")
    return scene


def with_tilt(scene: Scene, alpha: float) -> Scene:
    """The same scene (its mesh and state kept: a continuation start) on the plate tilted by
    ``alpha`` (radians): gravity ``G cos(alpha)`` normal to the plate and the slope potentials
    ``rho G sin(alpha)`` of every body, with the scene's ``G`` and densities."""
    md = _tilted(scene, "with_tilt").metadata
    G = md["tilt_gravity"]
    _check_tilt(alpha, G, 0.0, 0.0)
    slopes = tuple(body_potential(f"slope/{b.name}", b.name, "x",
                                  float(b.density * G * np.sin(alpha))) for b in scene.bodies)
    terms = tuple(t for t in scene.terms if not t.name.startswith("slope/")) + slopes
    return replace(scene, gravity=float(G * np.cos(alpha)), terms=terms,
                   parameters=dict(scene.parameters, alpha=float(alpha)),
                   metadata=dict(md, alpha=float(alpha)))


def pin_contacts(scene: Scene) -> Scene:
    """``scene`` (a converged tilted scene, e.g. on the level plate) with the droplet's inner
    contact points ``C1_down``, ``C1_up`` fixed where they are and no centroid row: the start
    of a sweep of the pinned drop (:func:`with_tilt` then tilts it)."""
    _tilted(scene, "pin_contacts")
    fixed = np.array(scene.fixed, bool)
    fixed[[scene.landmarks["C1_down"], scene.landmarks["C1_up"]]] = True
    return replace(scene, fixed=fixed, terms=tuple(t for t in scene.terms if t.name != "hold"),
                   metadata=dict(scene.metadata, pinned=True))


def lies_on_substrate(solution) -> bool:
    """Does an interface vertex lie on the wall ``y >= 0`` (the solution's active set,
    ``Solution.contacts``)? Next to a pin that is the oil-droplet interface lying flat on the
    substrate: the droplet would advance past the pin, not a pinned equilibrium."""
    return bool(solution.contacts)


def total_weight_along_slope(scene: Scene) -> float:
    """``sum over bodies of rho V G sin(alpha)`` at the bodies' target volumes: what the held
    centroid's multiplier must be."""
    md = scene.metadata
    return float(sum(b.density * b.target for b in scene.bodies)
                 * md["tilt_gravity"] * np.sin(md["alpha"]))


def _walk(scene, start: str, iface: int, stop: str | None = None, count: int = 0) -> list:
    """The vertices along interface ``iface``'s edges from landmark ``start`` (each piece a
    chain without branches), up to landmark ``stop`` or ``count`` vertices."""
    E = np.asarray(scene.edges)[np.asarray(scene.edge_interface) == iface]
    end = scene.landmarks[stop] if stop is not None else None
    path, prev = [scene.landmarks[start]], -1
    while path[-1] != end and len(path) != count:
        v = path[-1]
        nxt = [int(b if a == v else a) for a, b in E if v in (a, b)]
        nxt = [w for w in nxt if w != prev]
        if len(nxt) != 1:
            raise ValueError(f"measure_tilted: the interface {scene.interface_names[iface]!r} "
                             f"from {start!r} does not continue as one chain at vertex {v}")
        prev = v
        path.append(nxt[0])
    return path


def measure_tilted(solution) -> dict:
    """The uphill and downhill measures of a solved tilted scene (lengths in scene units, angles
    in radians), each second order on straight edges (Richardson applies):

    ``theta_app_<side>`` the apparent angle (through the droplet) at the triple point ``T_<side>``:
    the tangent there of the quadratic through it and the next two cap vertices
    (:func:`lisfem.exact.measure.end_tangent`); ``h_<side>`` the triple point's height (the
    ridge height), ``r_<side>`` its distance from the droplet's centroid along the slope,
    ``a_<side>``, ``b_<side>`` the inner and outer contacts' distances from it, ``oil_<side>``
    the ridge's area; ``<side>`` is ``down`` (``-x``) or ``up``. Also ``centroid`` (the
    droplet's ``x``) and the differences ``dtheta_app = theta_app_down - theta_app_up``,
    ``dh = h_down - h_up``."""
    scene = solution.scene
    V = np.asarray(scene.vertices, float)
    lm = scene.landmarks
    c = Centroid("c", "droplet", "x", 0.0).value(scene)
    out = {"centroid": c}
    for s, sign in (("down", -1.0), ("up", 1.0)):
        p = V[_walk(scene, f"T_{s}", 0, count=3)]
        t = end_tangent(p[0], p[1], p[2])
        t = np.array([sign * t[0], t[1]])        # mirrored so the drop lies at -x
        out[f"theta_app_{s}"] = float(angle_through_drop(t))
        T = V[lm[f"T_{s}"]]
        out[f"h_{s}"] = float(T[1])
        out[f"r_{s}"] = float(sign * (T[0] - c))
        out[f"a_{s}"] = float(sign * (V[lm[f"C1_{s}"], 0] - c))
        out[f"b_{s}"] = float(sign * (V[lm[f"C2_{s}"], 0] - c))
        ow = _walk(scene, f"T_{s}", 1, stop=f"C1_{s}")
        og = _walk(scene, f"T_{s}", 2, stop=f"C2_{s}")
        loop = np.r_[V[og[::-1]], V[ow[1:]]]      # C2 -> T -> C1, closed by the substrate
        out[f"oil_{s}"] = abs(float(polygon_content(loop, "string")))
    out["dtheta_app"] = out["theta_app_down"] - out["theta_app_up"]
    out["dh"] = out["h_down"] - out["h_up"]
    return out
