"""Writing result files, whatever the model: values made JSON-ready, the JSON file with its
units entry, the check that meshio can write a suffix, the VTU field-data fix.

Shared by :mod:`lisfem.io.export` (the string and axisymmetric models, which re-exports these
names) and :mod:`lisfem.io.surface_export` (the surface model).
"""

from __future__ import annotations

import json
import math

import numpy as np


def json_ready(x):
    """Numbers and containers as plain JSON values (non-finite floats -> None)."""
    if isinstance(x, dict):
        return {str(k): json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_ready(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_ready(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return x if math.isfinite(x) else None
    if x is None or isinstance(x, str):
        return x
    return str(x)


def write_json(path, data: dict, units: bool = True):
    """Write ``data`` as JSON to ``path`` (a file name, or an open text stream: ``--json -``
    writes to the standard output). With ``units`` the record gets a top-level ``units`` entry:
    the unit (``"radian"``/``"degree"``) of every angle-valued key, by its dotted path
    (:func:`lisfem.model.units.json_units`; angles in radians unless the key has ``_deg``)."""
    from lisfem.model.units import json_units
    data = json_ready(data)
    if units:
        data["units"] = {**json_units(data), **(data.get("units") or {})}
    if hasattr(path, "write"):
        json.dump(data, path, indent=1, allow_nan=False)
        path.write("\n")
        path.flush()
        return
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=1, allow_nan=False)
        fh.write("\n")


#: meshio formats whose writer needs a package meshio does not require: format -> (module,
#: lisfem's extra that installs it)
WRITER_NEEDS = {"xdmf": ("h5py", "xdmf"), "h5m": ("h5py", "xdmf"), "med": ("h5py", "xdmf"),
                "cgns": ("h5py", "xdmf"), "hmf": ("h5py", "xdmf"),
                "exodus": ("netCDF4", "exodus")}


def check_writer(path) -> None:
    """Can :func:`write_vtk` write ``path``? Checked before a solve, so a missing writer does
    not cost the run. Raises ``ValueError`` for a suffix meshio does not know and
    ``ImportError`` naming the missing package and the extra that installs it (meshio imports
    h5py, netCDF4 only when it writes such a file)."""
    import importlib.util
    import os
    try:
        import meshio
    except ImportError:
        raise ImportError("needs meshio, which is not installed (pip install meshio)") from None
    name = os.path.basename(str(path)).lower()
    known = dict(getattr(meshio, "extension_to_filetypes", {}) or {})
    suffix = max((k for k in known if name.endswith(k)), key=len, default=None)
    if suffix is None:
        raise ValueError(f"unknown mesh format {os.path.splitext(name)[1] or '(no suffix)'!r}; "
                         "use .vtu (or another meshio suffix: .vtk, .xdmf, .msh, ...)")
    for fmt in known[suffix]:
        module, extra = WRITER_NEEDS.get(fmt, (None, None))
        if module and importlib.util.find_spec(module) is None:
            raise ImportError(f"the {suffix} writer ({fmt}) needs {module}, which is not "
                              f"installed: pip install 'lisfem[{extra}]' (or pip install "
                              f"{module}), or write .vtu")


def vtu_field_data(path, field_data) -> None:
    """Add ``field_data`` to a VTU file meshio wrote: meshio 5.3's VTU writer drops it (its
    reader reads it; nschloe/meshio#1546, PR #1408). A ``<FieldData>`` element of ASCII integer
    arrays goes first in ``<UnstructuredGrid>``, as VTK's XML format places it. Remove when
    meshio's VTU writer writes ``field_data``."""
    from xml.sax.saxutils import quoteattr
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    start = text.find("<UnstructuredGrid")
    end = text.find(">", start)
    if start < 0 or end < 0:
        raise ValueError(f"{path}: no <UnstructuredGrid> element to add the field data to")
    arrays = "".join(
        f'<DataArray type="Int64" Name={quoteattr(name)} NumberOfTuples="{len(v)}" '
        f'format="ascii">{" ".join(str(int(x)) for x in np.ravel(v))}</DataArray>'
        for name, v in field_data.items())
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text[:end + 1] + f"<FieldData>{arrays}</FieldData>" + text[end + 1:])
