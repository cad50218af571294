"""Results of the surface model out of lisfem: a VTU of triangles, a 3D view, the JSON record.

``surface_mesh(surface)``           the ``meshio.Mesh``: one ``triangle`` cell per facet (corners
                                    in loop order, so the normal is the right-hand rule's)
``write_surface_vtk(path, s)``      writes it (format by suffix, as :func:`lisfem.io.export.write_vtk`)
``plot_surface(s, ax=None)``        a 3D view (matplotlib ``Poly3DCollection``), one colour per
                                    interface, equal axes, a title; returns the 3D axes
``save_surface(path, s)``           the view to ``.png``/``.pdf``/``.svg``
``surface_result_dict(result)``     every number of a :class:`~lisfem.solver.solution.SurfaceSolution`
                                    or of :func:`lisfem.solve_with_error`'s estimate on a surface,
                                    JSON-ready (:func:`lisfem.io.files.write_json` writes it)
``save(path, result)``              one of the three by the suffix (``.json``; ``.png``, ``.pdf``,
                                    ``.svg``; any meshio suffix)

``s`` is a :class:`~lisfem.model.surface.Surface`, a ``SurfaceSolution`` or an estimate (its
finest mesh is used). The 2D entry points dispatch here when a surface arrives:
:func:`lisfem.io.export.write_vtk`, :func:`lisfem.io.export.result_dict`,
:func:`lisfem.io.scene_plot.save_scene`. Units: the problem's own (none imposed); no quantity of
this record is an angle except the builders' ``parameters`` given in degrees (``angle`` of
:func:`lisfem.mesh.start_shapes.open_cube`), named so in the ``units`` entry
(:mod:`lisfem.model.units`).
"""

from __future__ import annotations

import math
import os

import numpy as np

from lisfem.io.figure_style import colors, figure_style, new_figure, save_figure

#: suffixes :func:`save` writes as figures (the rest go to meshio, or JSON)
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".eps")


def surface_of(result):
    """The :class:`~lisfem.model.surface.Surface` of a Surface, a SurfaceSolution or an
    estimate (its finest solution's mesh); ``TypeError`` for anything else."""
    obj = getattr(result, "solution", result)       # an ErrorEstimate holds its solution
    obj = getattr(obj, "scene", obj)                # a SurfaceSolution holds its mesh
    if getattr(obj, "model", None) != "surface" or not hasattr(obj, "facet_vertices"):
        raise TypeError(f"expected a Surface, a SurfaceSolution or its estimate, not "
                        f"{type(result).__name__}")
    return obj


def _body_sides(s) -> dict:
    """``{body name: (F,) int}``: +1 where the facet's normal points out of the body, -1 into
    it, 0 where the facet is not on the body."""
    out = {}
    for b in s.bodies:
        side = np.zeros(s.n_facets, np.int64)
        side[list(b.facets)] = b.signs
        out[b.name] = side
    return out


def surface_mesh(result):
    """The surface as a ``meshio.Mesh`` of ``triangle`` cells (corners ``facet_vertices``).

    Point data: ``fixed`` (1 for a fixed vertex), ``n_constraints`` (how many level sets hold
    the vertex), ``constraint_mask`` (bit ``k`` set when it is on constraint ``k``). Cell data:
    ``interface`` (index into the interface names), ``tension`` (energy per area), ``body_side``
    (+1/-1/0 on the first body, or 0 without bodies) and ``body_side_<name>`` for every body.
    Field data: ``<interface name> -> [index]`` (as the 2D VTU) and ``constraint <name> ->
    [bit]``."""
    import meshio
    s = surface_of(result)
    n = s.n_vertices
    vc = s.vertex_constraints or ((),) * n
    if len(s.constraints) > 62:
        raise ValueError(f"{len(s.constraints)} constraints do not fit a 64-bit constraint_mask")
    mask = np.array([sum(1 << c for c in set(cs)) for cs in vc], dtype=np.int64)
    count = np.array([len(set(cs)) for cs in vc], dtype=np.int64)
    sides = _body_sides(s)
    first = next(iter(sides.values()), np.zeros(s.n_facets, np.int64))
    cell_data = {"interface": [np.asarray(s.facet_interface, np.int64)],
                 "tension": [np.asarray(s.facet_tension, float)],
                 "body_side": [first]}
    for name, side in sides.items():
        cell_data[f"body_side_{name}"] = [side]
    field_data = {name: np.array([k], dtype=np.int64) for k, name in enumerate(s.interface_names)}
    for k, c in enumerate(s.constraints):
        field_data[f"constraint {c.name}"] = np.array([k], dtype=np.int64)
    return meshio.Mesh(np.asarray(s.vertices, float),
                       [("triangle", np.asarray(s.facet_vertices, np.int64))],
                       point_data={"fixed": np.asarray(s.fixed, bool).astype(np.int64),
                                   "n_constraints": count, "constraint_mask": mask},
                       cell_data=cell_data, field_data=field_data)


def write_surface_vtk(path, result):
    """Write :func:`surface_mesh` to ``path`` (meshio, format by suffix: ``.vtu`` needs
    nothing more); returns the mesh. The field data are added to a ``.vtu`` as in
    :func:`lisfem.io.export.write_vtk` (meshio 5.3's VTU writer drops them)."""
    from lisfem.io.files import check_writer, vtu_field_data
    check_writer(path)
    mesh = surface_mesh(result)
    mesh.write(path)
    if mesh.field_data and str(path).lower().endswith(".vtu"):
        vtu_field_data(path, mesh.field_data)
    return mesh


# ----------------------------------------------------------------------------- the 3D view


def _angle_parameter(name) -> bool:
    """A surface builder's parameter in degrees (``angle`` of ``open_cube``, ``*_deg``)."""
    return "angle" in str(name).split("_") or str(name).endswith("_deg")


def parameters_line(s, limit: int = 4) -> str:
    """The surface's first ``limit`` numeric ``parameters`` as ``volume = $3.142$, angle =
    $90^\\circ$`` (:func:`lisfem.io.labels.value_text`; a parameter in degrees with a degree
    sign), or ``""``."""
    from lisfem.io.labels import value_text
    items = [(k, float(v)) for k, v in dict(s.parameters or {}).items()
             if isinstance(v, (int, float, np.floating)) and not isinstance(v, bool)]
    return ", ".join(f"{k} = ${v:g}^\\circ$" if _angle_parameter(k) else value_text(k, v)
                     for k, v in items[:limit])


def default_surface_title(s) -> str:
    """What the surface is: the builder's kind (``Free bubble, 3D surface model, 384
    facets``; else ``Surface, ...``), then its parameters (:func:`parameters_line`)."""
    meta = dict(s.metadata or {})
    what = meta["kind"].replace("_", " ") if isinstance(meta.get("kind"), str) else "surface"
    head = f"{what[0].upper() + what[1:]}, 3D surface model, {s.n_facets:,} facets"
    numbers = parameters_line(s)
    return head + ("\n" + numbers if numbers else "")


def plot_surface(result, ax=None, *, title="auto", names=None, legend: bool = True,
                 edges: bool = True, elev: float = 22.0, azim: float = -58.0):
    """Draw the surface's facets into the 3D axes ``ax`` (a new styled figure when None);
    returns the axes.

    One ``Poly3DCollection`` per interface in the style's colours (:mod:`lisfem.io.figure_style`),
    lightly shaded by the facet normals; equal axes (``set_box_aspect`` of the data ranges);
    ``title``: ``"auto"`` (:func:`default_surface_title`), a text or None; ``names``:
    interface name -> legend text; the legend (patches) when there is more than one interface or
    ``names`` is given. Made without pyplot."""
    from matplotlib.colors import to_rgb
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    s = surface_of(result)
    with figure_style():
        if ax is None:
            fig = new_figure(4.6, 4.0)
            ax = fig.add_subplot(projection="3d")
        elif getattr(ax, "name", None) != "3d":
            raise ValueError("plot_surface needs 3D axes (fig.add_subplot(projection='3d'))")
        P = np.asarray(s.vertices, float)
        tri = P[np.asarray(s.facet_vertices, np.int64)]
        nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        length = np.linalg.norm(nrm, axis=1, keepdims=True)
        unit = np.divide(nrm, length, out=np.zeros_like(nrm), where=length > 0)
        light = np.array([-0.4, -0.5, 0.77])
        shade = 0.62 + 0.38 * np.abs(unit @ (light / np.linalg.norm(light)))
        iface = np.asarray(s.facet_interface, np.int64)
        palette = colors(len(s.interface_names))
        display = dict(names or {})
        handles = []
        for k, name in enumerate(s.interface_names):
            sel = np.flatnonzero(iface == k)
            if not len(sel):
                continue
            rgb = np.asarray(to_rgb(palette[k]))
            face = np.clip(rgb[None, :] * shade[sel, None], 0.0, 1.0)
            coll = Poly3DCollection(tri[sel], facecolors=face,
                                    edgecolors=(0.15, 0.15, 0.15, 0.35) if edges else "none",
                                    linewidths=0.25 if edges else 0.0)
            coll.set_label(display.get(name, name))
            ax.add_collection3d(coll)
            handles.append(Patch(facecolor=palette[k], edgecolor="0.3", lw=0.4,
                                 label=display.get(name, name)))
        lo, hi = P.min(axis=0), P.max(axis=0)
        mid, half = 0.5 * (lo + hi), 0.5 * max(float(np.max(hi - lo)), 1e-300)
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_zlim(mid[2] - half, mid[2] + half)
        ax.set_box_aspect((1.0, 1.0, 1.0))
        from matplotlib.ticker import MaxNLocator
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(4))
        ax.set_xlabel("$x$")
        ax.set_ylabel("$y$")
        ax.set_zlabel("$z$")
        ax.view_init(elev=elev, azim=azim)
        if title == "auto":
            title = default_surface_title(s)
        if title:
            ax.set_title(title)
        if legend and handles and (len(handles) > 1 or names):
            ax.legend(handles=handles, loc="upper left")
    return ax


def save_surface(path, result, *, dpi: float = 150, width: float = 4.6, height: float = 4.0,
                 **kwargs):
    """:func:`plot_surface` to ``path`` (format by suffix; ``.pdf``/``.svg`` vector); returns
    the figure. ``kwargs`` go to :func:`plot_surface`."""
    from lisfem.io.figure_style import check_suffix
    check_suffix(path)
    with figure_style():
        fig = new_figure(width, height, dpi)
        ax = fig.add_subplot(projection="3d")
        plot_surface(result, ax, **kwargs)
    save_figure(fig, path, dpi=dpi)
    return fig


# ----------------------------------------------------------------------------- the JSON record


def _num(x):
    x = None if x is None else float(x)
    return x if x is None or math.isfinite(x) else None


def _level_records(sol) -> list:
    """One record per level of ``sol`` (coarse to fine): the solver's level record (facets,
    vertices, nit, residual, seconds, min_angle, min_reduced_eigenvalue, energy) with, where
    the level's solution is kept, its pressures and volumes by body."""
    levels = [dict(lv) for lv in sol.levels]
    for rec, ls in zip(levels, tuple(getattr(sol, "level_solutions", ()) or ())):
        rec.update(edges=ls.scene.n_edges, success=bool(ls.success),
                   pressures=dict(ls.pressures), volumes=dict(ls.volumes))
    return levels


def _estimate_block(est, name) -> dict | None:
    """``best ± error`` of ``name`` and where they came from (the finest value and its error,
    the Richardson extrapolant and its error, the observed order), or None."""
    if name not in getattr(est, "best_values", {}):
        return None
    r = est.estimates.get(name)
    out = dict(best=_num(est.best(name)), error=_num(est.error(name)),
               finest=_num(est.measures.get(name)),
               asymptotic=bool(est.asymptotic.get(name, False)))
    if r is not None:
        out.update(finest_error=_num(r.error), extrapolated=_num(r.extrapolated),
                   extrapolated_error=_num(r.extrapolated_error), observed_order=_num(r.order),
                   order_used=_num(r.order_used))
    return out


def surface_result_dict(result, *, source=None, input_sha256=None, parameters=None,
                        extra=None, mesh: bool = True) -> dict:
    """Every number of a surface result, JSON-ready.

    ``result`` is a ``SurfaceSolution`` (from :func:`lisfem.minimize` / :func:`lisfem.newton`)
    or the :class:`~lisfem.accuracy.loop.ErrorEstimate` of :func:`lisfem.solve_with_error`
    on a surface. The record has ``energy`` and ``bodies.<name>`` (``volume``, ``target``,
    ``pressure``, ``density``), each with its ``<key>_error`` sibling: from an estimate the
    best value (Richardson over the levels where they are in the asymptotic range, else the
    finest) and its estimated error; a prescribed volume's error is the solve's constraint
    residual ``|V - target|``; a value that has no estimate (a single solve's, or a volume at a
    prescribed pressure) has the error ``null``, never 0. ``estimates.<name>`` (estimate only)
    says where each came from (the finest value and its error, the extrapolant, the observed
    order); ``levels`` has every level (facets, edges, Newton iterations, residual, seconds,
    smallest angle, reduced-Hessian eigenvalue, energy, pressures, volumes); ``accuracy`` the
    target, whether it was met and why not, and the estimated errors after each level. The
    solver's status (``success``, ``status``, ``message``, ``residual``, ``volume_error``,
    ``min_reduced_eigenvalue``, ``warnings``), the surface's area, and, with ``mesh``, the
    mesh (vertices, facets as vertex triples, interfaces, tensions, fixed vertices)."""
    from lisfem import __version__
    from lisfem.io.files import json_ready
    est = result if hasattr(result, "best_values") else None
    sol = est.solution if est is not None else result
    s = surface_of(sol)
    if not hasattr(sol, "energy"):
        raise TypeError(f"expected a SurfaceSolution or its estimate, not {type(result).__name__}")

    def value_error(name, value):
        if est is not None and name in est.best_values:
            return est.best(name), est.error(name)
        return value, None

    energy, energy_error = value_error("energy", sol.energy)
    bodies = {}
    for b in s.bodies:
        p, p_err = value_error(f"pressure_{b.name}", sol.pressures.get(b.name, math.nan))
        vol = sol.volumes.get(b.name, math.nan)
        vol_err = abs(vol - b.target) if b.pressure is None and b.target is not None else None
        bodies[b.name] = dict(volume=vol, volume_error=vol_err,
                              target=None if b.pressure is not None else b.target,
                              pressure=p, pressure_error=p_err, density=float(b.density),
                              prescribed_pressure=b.pressure is not None)
    meta = dict(s.metadata or {})
    params = dict(s.parameters or {}) if parameters is None else dict(parameters)
    out = dict(
        lisfem_version=__version__, input=source if source is not None else meta.get("source"),
        input_sha256=input_sha256, model="surface", kind=meta.get("kind"),
        parameters=params, estimated=est is not None,
        energy=energy, energy_error=energy_error, bodies=bodies,
        area=s.total_area(tension_weighted=False),
        n_vertices=s.n_vertices, n_edges=s.n_edges, n_facets=s.n_facets,
        success=bool(sol.success), status=int(sol.status), message=sol.message,
        residual=float(sol.residual), volume_error=float(sol.volume_error), nit=int(sol.nit),
        min_reduced_eigenvalue=sol.min_reduced_eigenvalue, warnings=list(sol.warnings),
        levels=_level_records(sol))
    units = {f"parameters.{k}": "degree" for k in params if _angle_parameter(k)}
    if est is not None:
        names = list(est.best_values)
        out["estimates"] = {n: _estimate_block(est, n) for n in names}
        out["accuracy"] = dict(
            target=est.accuracy if not isinstance(est.accuracy, dict) else dict(est.accuracy),
            mode="target" if est.accuracy is not None else "levels",
            met=bool(est.target_met) if est.accuracy is not None else None,
            reason=est.reason, tolerances=dict(est.targets),
            missed={k: dict(error=e, tolerance=t) for k, (e, t) in est.missed.items()},
            seconds=est.seconds,
            level_facets=[int(h["facets"]) for h in est.history],
            level_errors=[dict(h.get("errors") or {}) for h in est.history],
            estimate_levels=len(est.level_measures))
    if mesh:
        out["mesh"] = dict(
            vertices=np.asarray(s.vertices).tolist(),
            facets=np.asarray(s.facet_vertices).tolist(),
            facet_interface=np.asarray(s.facet_interface).tolist(),
            interfaces=list(s.interface_names),
            facet_tension=np.asarray(s.facet_tension).tolist(),
            fixed=np.flatnonzero(np.asarray(s.fixed)).tolist(),
            constraints=[c.name for c in s.constraints])
    if units:
        out["units"] = units
    if extra:
        out.update(extra)
    return json_ready(out)


def save(path, result, **kwargs):
    """Write ``result`` (a Surface, SurfaceSolution or estimate) to ``path`` by its suffix:
    ``.json`` the record (:func:`surface_result_dict`, a Surface alone has no numbers to
    write: ``TypeError``), a figure suffix (:data:`FIGURE_SUFFIXES`) the 3D view, anything
    else meshio's format (:func:`write_surface_vtk`). ``kwargs`` go to the writer."""
    suffix = os.path.splitext(str(path))[1].lower()
    if suffix == ".json":
        from lisfem.io.files import write_json
        write_json(path, surface_result_dict(result, **kwargs))
        return path
    if suffix in FIGURE_SUFFIXES:
        save_surface(path, result, **kwargs)
        return path
    write_surface_vtk(path, result, **kwargs)
    return path


__all__ = ["surface_mesh", "write_surface_vtk", "plot_surface", "save_surface",
           "surface_result_dict", "save", "surface_of", "default_surface_title"]
