"""Two 2D LIS droplets on one substrate sharing one lubricant body: the builder of the scene
whose centroid distance is held and whose multiplier is the force between the drops.

The scene is whole (no mirror line): drop ``left`` centred near ``x = -s/2``, drop ``right``
near ``x = +s/2``, each with its droplet-gas cap ``wg``, its two oil-droplet interfaces ``ow``
and, on its outer side, an oil-gas meniscus ``og`` down to the substrate. Between the drops the
oil takes one of two topologies (``topology``):

- ``"separate"``: each drop has its own inner ridge (an ``og`` meniscus from its triple point
  down to the substrate) and the substrate between the ridges is dry. The drops do not touch:
  in 2D the converged energy does not depend on the separation, and the force is exactly 0.
- ``"merged"``: one ``og`` meniscus bridges the two inner triple points; the oil wets the
  substrate from one drop to the other. This is the regime with a force.

Either way all the lubricant is one body ``oil`` (four or three regions, one volume
constraint, one pressure). The terms: :class:`~lisfem.model.centroid.CentroidDistance` ``"d"``
holds ``C_right - C_left = separation`` (its multiplier ``f = dE*/ds`` is the force per unit
depth, ``f > 0``: the drops attract) and :class:`~lisfem.model.centroid.Centroid` ``"pin"``
holds ``C_left = -separation / 2`` (the horizontal translation; its multiplier is the net
horizontal force on the scene, 0 by translation invariance). The scene's parameter
``separation`` drives both targets by laws, so :func:`lisfem.sensitivities` gives ``df/ds``.

Wetting energies (relative to a gas-exposed substrate, as :func:`lisfem.lis.lis_droplet`):
each contact point carries the jump of the substrate's energy density across it, ``d_drop -
d_oil = gamma_ow cos(theta_ow_cb)`` and ``d_oil - d_gas = -gamma_og cos(theta_og_cb)``, times
its ``x`` (the left density minus the right one).

The initial guess is :func:`lisfem.lis.lis_droplet`'s (a cap at the vanishing-ridge angle and
circular ridge arcs) for each drop, with a ridge of a quarter of the oil; in the merged
topology the two inner ridges are replaced by a straight meniscus between the triple points.
Newton (:func:`lisfem.minimize`) then meets the volumes. The guess does not decide whether
the merged meniscus can exist at this separation: a merged solve whose meniscus reaches the
substrate (a vertex on the wall ``y >= 0``) is past the end of the merged branch
(:func:`on_substrate`); :func:`with_separation` re-targets a converged scene, the start of a
continuation along the separation.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lisfem.exact.catalogue import SUBSTRATE, WALL, check_positive
from lisfem.lis.droplet import lis_droplet
from lisfem.lis.names import INTERFACES
from lisfem.model.builtin_terms import Body, PointTerm
from lisfem.model.centroid import Centroid, CentroidDistance
from lisfem.model.scene import Scene, coordinate_x

__all__ = ["lis_drop_pair", "TOPOLOGIES", "with_separation", "on_substrate", "half_string_drop"]

TOPOLOGIES = ("separate", "merged")
KIND = "lis_drop_pair"


def _law_distance(p, xp):
    return 1.0 * p["separation"]


def _law_pin(p, xp):
    return -0.5 * p["separation"]



def half_string_drop(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb, droplet_volume,
                     oil_volume, resolution):
    """``(half, n)``: the string model's half LIS droplet (``lis_droplet("string")``, one ridge
    of area ``oil_volume``) that the whole-drop scenes (a drop pair, a tilted drop) mirror and
    place, and its edges per interface ``n`` (``resolution`` as an int, at least 2, else a
    ValueError)."""
    n = int(resolution)
    if n < 2:
        raise ValueError(f"resolution must be at least 2 edges per interface, got {resolution!r}")
    half = lis_droplet("string", theta_o=theta_o, theta_w=theta_w, theta_g=theta_g,
                       theta_ow_cb=theta_ow_cb, theta_og_cb=theta_og_cb,
                       droplet_volume=droplet_volume, oil_volume=oil_volume, resolution=n)
    return half, n


def lis_drop_pair(model: str = "string", *, separation: float, theta_o: float,
                  theta_w: float, theta_g: float, theta_ow_cb: float, theta_og_cb: float,
                  droplet_volume: float, oil_volume: float, topology: str = "merged",
                  resolution: int = 16) -> Scene:
    """Two equal 2D LIS droplets at centroid distance ``separation`` sharing one oil body.

    Parameters
    ----------
    model : {"string"}
        Only the 2D string model (the axisymmetric model cannot hold two drops).
    separation : float
        The distance between the drops' centroids (length; the target of term ``"d"``).
    theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb : float
        The Neumann and Cassie-Baxter angles (radians), as :func:`lisfem.lis.lis_droplet`.
    droplet_volume : float
        Each drop's area.
    oil_volume : float
        The area of all the lubricant (the one body ``oil``).
    topology : {"merged", "separate"}
        One meniscus bridging the drops, or two inner ridges and a dry gap (module docstring).
    resolution : int, default 16
        Straight edges per interface piece (the caps have ``2 * resolution``).

    Returns
    -------
    Scene
        Bodies ``left``, ``right``, ``oil``; terms ``d`` (CentroidDistance right - left) and
        ``pin`` (left's centroid); parameter ``separation`` with the laws of both targets.

    Raises
    ------
    ValueError
        Another model or topology, a non-positive volume or separation, drops that overlap in
        the initial guess, or the single-drop guess's own errors.
    """
    if model != "string":
        raise ValueError(f"lis_drop_pair: only the 'string' model holds two drops, got "
                         f"{model!r}")
    if topology not in TOPOLOGIES:
        raise ValueError(f"lis_drop_pair: topology must be one of {TOPOLOGIES}, got "
                         f"{topology!r}")
    s = check_positive("separation", separation)
    droplet_volume = check_positive("droplet_volume", droplet_volume)
    oil_volume = check_positive("oil_volume", oil_volume)
    half, n = half_string_drop(theta_o, theta_w, theta_g, theta_ow_cb, theta_og_cb,
                               droplet_volume, oil_volume / 4, resolution)
    V = np.asarray(half.vertices, float)
    m = half.metadata
    g_ow, g_wg, g_og = m["gamma_ow"], m["gamma_wg"], m["gamma_og"]
    wg, ow, og = V[:n + 1], np.r_[V[n:n + 1], V[n + 1:2 * n + 1]], np.r_[V[n:n + 1],
                                                                         V[2 * n + 1:]]
    c = 0.5 * s
    reach = og[-1, 0] if topology == "separate" else ow[-1, 0]
    if c <= reach:
        raise ValueError(f"lis_drop_pair: at separation {s:g} the drops' initial guesses "
                         f"overlap (each {topology} drop reaches {reach:g} from its centre)")

    def mirror(p, centre, side):        # side +1: the right half of a drop centred at centre
        return np.column_stack([centre + side * p[:, 0], p[:, 1]])

    verts: list = []
    index: dict = {}

    def point(key, xy):
        if key not in index:
            index[key] = len(verts)
            verts.append(np.asarray(xy, float))
        return index[key]

    curves = []                        # (name, interface, [vertex ids])

    def curve(name, iface, pts, start, end):
        ids = [point(start, pts[0])]
        ids += [point((name, k), q) for k, q in enumerate(pts[1:-1], 1)]
        ids.append(point(end, pts[-1]))
        curves.append((name, iface, ids))

    cap = np.r_[mirror(wg[::-1], 0, -1), wg[1:]]       # left triple -> apex -> right triple
    for d, centre, inner, outer in (("left", -c, +1, -1), ("right", c, -1, +1)):
        Ti, To = f"T_{d}_in", f"T_{d}_out"
        pts = mirror(cap, centre, 1)
        a, b = (To, Ti) if d == "left" else (Ti, To)
        curve(f"wg_{d}", 0, pts, a, b)                               # left to right
        curve(f"ow_{d}_in", 1, mirror(ow, centre, inner), Ti, f"C1_{d}_in")
        curve(f"ow_{d}_out", 1, mirror(ow, centre, outer), To, f"C1_{d}_out")
        curve(f"og_{d}_out", 2, mirror(og, centre, outer), To, f"C2_{d}_out")
        if topology == "separate":
            curve(f"og_{d}_in", 2, mirror(og, centre, inner), Ti, f"C2_{d}_in")
    if topology == "merged":
        t = np.linspace(0, 1, 2 * n + 1)[:, None]
        a, b = verts[index["T_left_in"]], verts[index["T_right_in"]]
        curve("og_bridge", 2, a + t * (b - a), "T_left_in", "T_right_in")

    edges, iface, edge_ids = [], [], {}
    for name, k, ids in curves:
        edge_ids[name] = list(range(len(edges), len(edges) + len(ids) - 1))
        edges += list(zip(ids[:-1], ids[1:]))
        iface += [k] * (len(ids) - 1)

    def body(name, pieces, target):
        e, sg = [], []
        for curve_name, sign in pieces:
            e += edge_ids[curve_name]
            sg += [sign] * len(edge_ids[curve_name])
        return Body(name, tuple(e), tuple(sg), target)

    # counterclockwise loops (content -y dx; the substrate contributes nothing)
    oil = [("og_left_out", 1), ("ow_left_out", -1), ("og_right_out", -1), ("ow_right_out", 1)]
    if topology == "merged":
        oil += [("ow_left_in", 1), ("og_bridge", -1), ("ow_right_in", -1)]
    else:
        oil += [("ow_left_in", 1), ("og_left_in", -1), ("ow_right_in", -1),
                ("og_right_in", 1)]
    bodies = (body("left", [("ow_left_in", -1), ("wg_left", -1), ("ow_left_out", 1)],
                   droplet_volume),
              body("right", [("ow_right_out", -1), ("wg_right", -1), ("ow_right_in", 1)],
                   droplet_volume),
              body("oil", oil, oil_volume))
    w_drop = g_ow * np.cos(m["theta_ow_cb"])          # d_drop - d_oil
    w_gas = -g_og * np.cos(m["theta_og_cb"])          # d_oil - d_gas
    c1 = [("C1_left_out", -w_drop), ("C1_left_in", w_drop), ("C1_right_in", -w_drop),
          ("C1_right_out", w_drop)]
    c2 = [("C2_left_out", -w_gas), ("C2_right_out", w_gas)]
    if topology == "separate":
        c2 += [("C2_left_in", w_gas), ("C2_right_in", -w_gas)]
    points = (PointTerm("wetting under droplets", tuple(index[k] for k, _ in c1),
                        tuple(w for _, w in c1), coordinate_x),
              PointTerm("wetting under gas", tuple(index[k] for k, _ in c2),
                        tuple(w for _, w in c2), coordinate_x))
    contacts = {index[k] for k, _ in c1 + c2}
    vcons = tuple((0,) if i in contacts else (1,) for i in range(len(verts)))
    tension = np.array([g_wg, g_ow, g_og])[np.array(iface)]
    landmarks = {k: v for k, v in index.items() if isinstance(k, str)}
    meta = dict(kind=KIND, model=model, topology=topology, separation=s, resolution=n,
                droplet_volume=droplet_volume, oil_volume=oil_volume, gamma_ow=g_ow,
                gamma_wg=g_wg, gamma_og=g_og,
                **{k: m[k] for k in ("theta_o", "theta_w", "theta_g", "theta_ow_cb",
                                     "theta_og_cb")})
    nv = len(verts)
    return Scene(model="string", vertices=np.array(verts), edges=np.array(edges),
                 tensions=tension, fixed=np.zeros(nv, bool), vertex_constraints=vcons,
                 constraints=(SUBSTRATE, WALL), bodies=bodies, point_terms=points,
                 edge_interface=np.array(iface), interface_names=INTERFACES,
                 landmarks=landmarks, metadata=meta,
                 terms=(CentroidDistance("d", ("right", "left"), "x", s),
                        Centroid("pin", "left", "x", -c)),
                 parameters=dict(separation=s),
                 laws={"target/d": _law_distance, "target/pin": _law_pin})


def with_separation(scene, separation: float) -> Scene:
    """The same scene (its mesh and state kept: a continuation start) with the targets of
    ``d`` and ``pin`` and the parameter ``separation`` set to ``separation``."""
    s = check_positive("separation", separation)
    terms = tuple(t.with_coefficient(f"target/{t.name}", _law_distance(dict(separation=s), np)
                                     if t.name == "d" else _law_pin(dict(separation=s), np))
                  if t.name in ("d", "pin") else t for t in scene.terms)
    return replace(scene, terms=terms, parameters=dict(scene.parameters, separation=s),
                   metadata=dict(scene.metadata, separation=s))


def on_substrate(solution) -> bool:
    """Does the converged scene hold an interface vertex on the wall ``y >= 0`` (its active set,
    ``Solution.contacts``)? In the merged topology that is the bridge meniscus reaching the
    substrate: not an equilibrium of the bridge (the film would rupture), the end of the
    merged branch."""
    return bool(solution.contacts)
