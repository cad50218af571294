"""Results out of lisfem: JSON of every number, VTK (VTU) through meshio (the plots:
:mod:`lisfem.io.scene_plot`).

``result_dict(scene, ...)``   a plain, JSON-ready dict: energy, bodies (volume, target, pressure),
                              solver status, the caller's measured blocks (``measures``, e.g. the
                              LIS block), the mesh itself, lisfem version and the sha256 of the
                              input
``write_json(path, data)``    writes it (NaN/inf become null), with a ``units`` entry naming the
                              unit of every angle-valued key (:mod:`lisfem.model.units`)
``write_vtk(path, scene)``    the curve as ``line`` cells (points ``(x, y, 0)``); for axisymmetric
                              scenes also the revolved surface (the ``(r, z)`` curve swept about
                              the z axis) as ``quad`` cells, ``triangle`` cells at the axis; cell
                              data ``interface`` and ``tension`` on every block, the interface
                              names as field data
``sampled_curves(scene)``     the curves as straight segments (arcs sampled), for plots too

A surface (:class:`~lisfem.model.surface.Surface`, or a ``SurfaceSolution``) given to
``write_vtk`` or ``result_dict`` goes to :mod:`lisfem.io.surface_export` (triangle cells; the
surface model's record). ``write_json``, ``check_writer`` and the JSON-ready conversion live in
:mod:`lisfem.io.files` (shared with the surface model) and are importable from here too.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from lisfem.io.files import (WRITER_NEEDS, check_writer, json_ready,  # noqa: F401 (re-exported)
                             vtu_field_data, write_json)


def sha256_of(data) -> str:
    """sha256 hex digest of bytes, text, or a JSON-serialisable object (canonical form)."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    elif not isinstance(data, (bytes, bytearray)):
        data = json.dumps(data, sort_keys=True, default=str).encode("utf-8")
    return hashlib.sha256(data).hexdigest()


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 16), b""):
            h.update(chunk)
    return h.hexdigest()


def result_dict(scene, *, energy, pressures, volumes=None, solution=None, nit=None,
                source=None, input_sha256=None, parameters=None, commands=None,
                measures=None, extra=None, energy_error=None, pressure_errors=None,
                accuracy=None) -> dict:
    """Every number of a result, JSON-ready (see the module docstring). ``measures``: name ->
    a dict (or None) of measured quantities, written before the mesh (``lisfem run`` passes
    ``{"lis": ...}``, :func:`lisfem.lis.lis_block`, whose estimated quantities carry their
    ``<key>_error`` siblings). ``energy_error`` and ``pressure_errors`` (body -> error) are
    written as ``energy_error`` and ``bodies.<name>.pressure_error`` (same units as the value);
    ``accuracy`` (a dict) as the ``accuracy`` entry. ``levels[i]`` has ``edges``, ``vertices``,
    ``nit``, ``residual`` and ``seconds``.

    A surface goes to :func:`lisfem.io.surface_export.surface_result_dict`: ``solution`` (a
    ``SurfaceSolution``) or ``scene`` itself when it is one, ``accuracy`` may be the
    ``ErrorEstimate``; ``source``, ``input_sha256``, ``parameters`` and ``extra`` are passed on,
    the other numbers are the solution's own."""
    from lisfem import __version__
    if getattr(scene, "model", None) == "surface":
        from lisfem.io.surface_export import surface_result_dict
        result = accuracy if hasattr(accuracy, "best_values") else \
            solution if solution is not None else scene
        if not hasattr(result, "energy") and not hasattr(result, "best_values"):
            raise TypeError("result_dict of a Surface needs its SurfaceSolution (solution=) "
                            "or estimate (accuracy=): a mesh alone has no solved numbers")
        return surface_result_dict(result, source=source, input_sha256=input_sha256,
                                   parameters=parameters, extra=extra)
    if volumes is None:
        from lisfem.assembly.problem import evaluate
        volumes = evaluate(scene)[1]
    bodies = {b.name: dict(volume=float(volumes[b.name]),
                           target=None if b.pressure is not None else float(b.target),
                           pressure=float(pressures.get(b.name, 0.0)), density=float(b.density),
                           prescribed_pressure=b.pressure is not None)
              for b in scene.bodies}
    for name, err in (pressure_errors or {}).items():
        if name in bodies:
            bodies[name]["pressure_error"] = float(err)
    out = dict(
        lisfem_version=__version__, input=source, input_sha256=input_sha256,
        parameters=dict(parameters or {}), commands=commands, model=scene.model,
        energy=float(energy), **({} if energy_error is None else
                                 dict(energy_error=float(energy_error))), bodies=bodies,
        n_vertices=scene.n_vertices, n_edges=scene.n_edges,
    )
    if solution is not None:
        out.update(success=bool(solution.success), status=int(solution.status),
                   message=solution.message, residual=float(solution.residual),
                   volume_error=float(solution.volume_error),
                   min_reduced_eigenvalue=solution.min_reduced_eigenvalue,
                   warnings=list(solution.warnings), levels=[dict(lv) for lv in solution.levels])
    if nit is not None:
        out["nit"] = int(nit)
    if accuracy is not None:
        out["accuracy"] = accuracy
    out.update(measures or {})
    out["mesh"] = dict(
        vertices=np.asarray(scene.vertices).tolist(), edges=np.asarray(scene.edges).tolist(),
        tensions=np.asarray(scene.tensions).tolist(), fixed=np.asarray(scene.fixed).tolist(),
        interfaces=list(scene.interface_names),
        edge_interface=np.asarray(scene.edge_interface).tolist(),
        landmarks=dict(scene.landmarks), element=scene.element,
        **({"edge_dofs": np.asarray(scene.edge_dofs).tolist()} if scene.n_edge_dofs else {}))
    if extra:
        out.update(extra)
    return json_ready(out)


def sampled_curves(scene):
    """The scene's curves as straight segments: ``(points, segments, owner)``, ``owner[k]`` the
    edge of segment ``k``. Straight edges are themselves (the points are the vertices); curved
    edges (arcs) are sampled along their curves, the vertices first
    (:meth:`lisfem.model.elements.Element.segments`), so plots and exports show the element's shape."""
    from lisfem.model.elements import element_of
    return element_of(scene).segments(scene.vertices, scene.edges, scene.edge_dofs)


def revolved_surface(scene, n_theta: int = 64):
    """The axisymmetric scene's curve swept about the z axis (curved edges sampled along their
    curves, :func:`sampled_curves`): ``(points, blocks)``.

    ``points`` (M, 3): ``n_theta`` copies of every sampled point off the axis (copy ``j`` at
    the angle ``2 pi j / n_theta``, copy-major), then each point on the axis (``r == 0``) once.
    ``blocks``: ``(cell type, connectivity, edge of each cell)`` for ``"quad"`` (edges off the
    axis) and ``"triangle"`` (edges with one end on the axis: the quad's two corners there are
    one point), each left out when empty. An edge lying along the axis sweeps no area and gives
    no cell; so no cell is degenerate. Each cell's corners follow its edge's direction, then
    the angle."""
    V, E_s, owner = sampled_curves(scene)
    E = np.asarray(E_s, dtype=np.int64).reshape(-1, 2)
    owner = np.asarray(owner, dtype=np.int64)
    r, z = V[:, 0], V[:, 1]
    axis = r == 0.0                           # the axis constraint holds these at r = 0 exactly
    off, on = np.flatnonzero(~axis), np.flatnonzero(axis)
    phi = np.linspace(0.0, 2 * np.pi, n_theta, endpoint=False)
    ring = np.stack([r[off][None, :] * np.cos(phi)[:, None],
                     r[off][None, :] * np.sin(phi)[:, None],
                     np.broadcast_to(z[off], (n_theta, len(off)))], axis=-1).reshape(-1, 3)
    pts = np.vstack([ring, np.column_stack([np.zeros(len(on)), np.zeros(len(on)), z[on]])])
    slot = np.empty(len(V), dtype=np.int64)
    slot[off] = np.arange(len(off))
    slot[on] = n_theta * len(off) + np.arange(len(on))

    def at(k, j):                             # the index of sampled point(s) k at angle(s) j
        return np.where(axis[k], slot[k], j * len(off) + slot[k])

    j = np.arange(n_theta)[:, None]
    jn = (j + 1) % n_theta
    a, b = E[:, 0], E[:, 1]
    blocks = []
    sel = np.flatnonzero(~axis[a] & ~axis[b])
    if len(sel):
        A, B = a[sel], b[sel]
        quads = np.stack([at(A, j), at(B, j), at(B, jn), at(A, jn)], axis=-1).reshape(-1, 4)
        blocks.append(("quad", quads, np.broadcast_to(owner[sel], (n_theta, len(sel))).ravel()))
    sel = np.flatnonzero(axis[a] ^ axis[b])
    if len(sel):
        A, B = a[sel], b[sel]
        first = axis[A][None, :]             # the edge starts on the axis
        tris = np.where(first[..., None],
                        np.stack([at(A, j), at(B, j), at(B, jn)], axis=-1),
                        np.stack([at(A, j), at(B, j), at(A, jn)], axis=-1)).reshape(-1, 3)
        blocks.append(("triangle", tris,
                       np.broadcast_to(owner[sel], (n_theta, len(sel))).ravel()))
    return pts, blocks


def write_vtk(path, scene, n_theta: int = 64):
    """Write the curve (and, axisymmetric, the revolved surface) with meshio (format by suffix,
    e.g. ``.vtu``, ``.xdmf``); returns the ``meshio.Mesh``.

    Cells: the curve's ``line`` cells (points ``(x, y, 0)``; axisymmetric ``(r, 0, z)``), then the
    revolved surface's ``quad`` and ``triangle`` cells (:func:`revolved_surface`: triangles at
    the axis, no degenerate cell). Cell data ``interface`` (the index of the cell's interface)
    and ``tension`` on every block; point data ``fixed`` (1 for a fixed vertex); field data
    ``<interface name> -> [index]``, the names of the ``interface`` indices.

    A surface (a ``Surface``, ``SurfaceSolution`` or estimate) is written by
    :func:`lisfem.io.surface_export.write_surface_vtk` (triangle cells)."""
    if getattr(getattr(getattr(scene, "solution", scene), "scene", scene), "model", None) \
            == "surface":
        from lisfem.io.surface_export import write_surface_vtk
        return write_surface_vtk(path, scene)
    import meshio
    V, E, owner = sampled_curves(scene)          # curved edges sampled along their curves
    E = np.asarray(E, dtype=np.int64)
    owner = np.asarray(owner, dtype=np.int64)
    iface_all = np.asarray(scene.edge_interface, dtype=np.int64)
    tens_all = np.asarray(scene.tensions, dtype=float)
    vfixed = np.r_[np.asarray(scene.fixed, bool), np.zeros(len(V) - scene.n_vertices, bool)]
    if scene.model == "axisymmetric":
        # the generating curve in the x-z plane, followed by the revolved surface
        curve = np.column_stack([V[:, 0], np.zeros(len(V)), V[:, 1]])
        spts, blocks = revolved_surface(scene, n_theta)
        points = np.vstack([curve, spts])
        cells = [("line", E), *((kind, conn + len(V)) for kind, conn, _ in blocks)]
        edge_of = [owner, *(of for _, _, of in blocks)]
        on = V[:, 0] == 0.0
        fixed = np.r_[vfixed, np.tile(vfixed[~on], n_theta), vfixed[on]]
    else:
        points = np.column_stack([V, np.zeros(len(V))])
        cells = [("line", E)]
        edge_of = [owner]
        fixed = vfixed
    cell_data = {"interface": [iface_all[of] for of in edge_of],
                 "tension": [tens_all[of] for of in edge_of]}
    field_data = {name: np.array([k], dtype=np.int64)
                  for k, name in enumerate(scene.interface_names)}
    mesh = meshio.Mesh(points, cells, point_data={"fixed": fixed.astype(np.int64)},
                       cell_data=cell_data, field_data=field_data)
    mesh.write(path)
    if field_data and str(path).lower().endswith(".vtu"):
        vtu_field_data(path, field_data)
    return mesh
