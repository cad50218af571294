"""The outputs of ``lisfem run`` and ``lisfem lis``: paths checked before the solve, the JSON,
VTK and plot files, the printed summary."""

from __future__ import annotations

import logging
import os
import sys
import time

from lisfem import export
from lisfem.lis import lis_block, summary_lines as lis_summary_lines

log = logging.getLogger("lisfem.cli")


class OutputError(Exception):
    """An output path that cannot be written (checked before the solve)."""


def _mesh_suffixes():
    try:
        import meshio
    except ImportError:
        return None
    return set(getattr(meshio, "extension_to_filetypes", {}) or ())


def check_output(option: str, path: str) -> None:
    """Raise :class:`OutputError` unless ``path`` can be written by ``option`` (``--json``,
    ``--vtk``, ``--plot``, ``--csv``): its folder exists and is writable, it is not a folder,
    an existing file is writable, the suffix is one the writer knows, the writer is installed."""
    full = os.path.abspath(path)
    folder = os.path.dirname(full)
    if os.path.isdir(full):
        raise OutputError(f"{option} {path}: is a folder, expected a file name")
    if not os.path.isdir(folder):
        raise OutputError(f"{option} {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: the folder {folder} is not writable")
    if os.path.exists(full) and not os.access(full, os.W_OK):
        raise OutputError(f"{option} {path}: the file exists and is not writable")
    suffix = os.path.splitext(path)[1].lower()
    if option == "--vtk":
        known = _mesh_suffixes()
        if known is None:
            raise OutputError(f"{option} {path}: needs meshio (pip install meshio)")
        name = os.path.basename(path).lower()
        if not any(name.endswith(k) for k in known):
            raise OutputError(f"{option} {path}: unknown mesh format {suffix or '(no suffix)'!r}"
                              f"; use .vtu (or another meshio suffix: .vtk, .xdmf, .msh, ...)")
    elif option == "--plot":
        try:
            from matplotlib.backend_bases import FigureCanvasBase
        except ImportError:
            raise OutputError(f"{option} {path}: needs matplotlib, which is not installed "
                              f"(pip install matplotlib)") from None
        kinds = FigureCanvasBase.get_supported_filetypes()
        if suffix[1:] not in kinds:
            raise OutputError(f"{option} {path}: unknown image format {suffix or '(no suffix)'!r}"
                              f"; use one of {', '.join('.' + k for k in sorted(kinds))}")


def check_outputs(args) -> None:
    """Every output option of ``args`` checked before any solve (see :func:`check_output`)."""
    for opt in ("json", "vtk", "plot"):
        path = getattr(args, opt, None)
        if path:
            check_output("--" + opt, path)


def summary_lines(engine, lis: dict | None, name: str = "") -> list[str]:
    """The printed summary of the engine's last solve (with the LIS block when ``lis``)."""
    sc = engine.scene
    sol = engine.solution
    L = []
    head = f"{name}: " if name else ""
    L.append(f"{head}{sc.model} model, {sc.n_vertices} vertices, {sc.n_edges} edges")
    if sol is not None:
        L.append(f"  solver        {sol.message} ({engine.nit} Newton iterations, "
                 f"residual {sol.residual:.2e})")
        for w in sol.warnings:
            L.append(f"  warning       {w}")
    L.append(f"  energy        {engine.total_energy:.15g}")
    if sc.bodies:
        L.append(f"  {'body':<12}  {'volume':>22}  {'target':>22}  {'pressure':>22}")
        for b in sc.bodies:
            target = f"{b.target:22.15g}" if b.pressure is None else f"{'(pressure)':>22}"
            L.append(f"  {b.name:<12}  {engine.volume(b.name):22.15g}  {target}  "
                     f"{engine.pressure(b.name):22.15g}")
    if lis:
        L.extend(lis_summary_lines(lis))
    return L


def write_outputs(args, engine, model_info, out):
    """Write --json, --vtk, --plot; a failing write is reported in one line and the others are
    still written. Returns ``(lis, failed)``."""
    lis = lis_block(engine.scene, engine.pressures)
    failed = 0

    def attempt(option, path, write):
        nonlocal failed
        t0 = time.perf_counter()
        try:
            write()
        except Exception as exc:    # the result is kept: report, go on with the others
            failed += 1
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else \
                f"{type(exc).__name__}: {exc}"
            print(f"lisfem: {option} {path}: cannot write: {why}", file=sys.stderr)
            log.debug("writing %s failed", option, exc_info=True)
        else:
            log.info("wrote %s %s in %.2f s", option, path, time.perf_counter() - t0)

    if args.json:
        def write_json():
            sol = engine.solution
            vols = {b.name: engine.volume(b.name) for b in engine.scene.bodies}
            data = export.result_dict(engine.scene, energy=engine.total_energy,
                                      pressures=engine.pressures, volumes=vols, solution=sol,
                                      nit=engine.nit, measures={"lis": lis}, **model_info)
            export.write_json(args.json, data)
        attempt("--json", args.json, write_json)
    if args.vtk:
        attempt("--vtk", args.vtk, lambda: export.write_vtk(args.vtk, engine.scene))
    if args.plot:
        mirror = bool(lis) and engine.scene.model == "string"
        attempt("--plot", args.plot, lambda: export.save_plot(
            args.plot, engine.scene, mirror=mirror,
            title=os.path.basename(str(model_info.get("source") or ""))))
    return lis, failed
