"""Regenerate recorded_se.json by running the real Surface Evolver (``evolver``) on the files here.

Usage: ``python tests/fe_files/record_se.py`` (needs the ``evolver`` binary, Debian
``evolver-nox``). The tests only read the JSON, so CI does not need Surface Evolver.
"""

import json
import os
import re
import subprocess

HERE = os.path.dirname(os.path.abspath(__file__))
FILES = {
    "slidestr.fe": "Surface Evolver 2.70 examples/slidestr.fe: drop on a hyperbolic slide, "
                   "gravity, constraint CONTENT, facet not closed on the wall",
    "sessile2d.fe": "lisfem-written 2D sessile drop, contact angle 60 deg via constraint ENERGY",
    "bubble.fe": "lisfem-written free 2D bubble of area 1",
}
REPORT = ('printf "RESULT %.15g %.15g %.15g %.15g %.15g\\n", total_energy, body[1].volume, '
          'body[1].target, body[1].pressure, vertex_count')
STAGES = {
    "initial": "",
    "evolved": "gogo; hessian; hessian; hessian",
}
# every coordinate free in SE's Newton steps (lisfem's g/hessian solve this problem)
FULL_NEWTON = ("sessile2d.fe", "gogo; hessian_normal off; hessian; hessian; hessian; hessian; "
                               "hessian")
FULL_NEWTON_FILES = ("sessile2d.fe", "slidestr.fe")
# one refinement, then the vertices SE created on the fixed display edges of slidestr.fe
REFINE_VERTICES = ("slidestr.fe", "r", (11, 12))


def run(fe, cmds):
    text = (cmds + "\n" if cmds else "") + REPORT + "\nq\n"
    out = subprocess.run(["evolver", fe], input=text, capture_output=True, text=True,
                         timeout=120, cwd=HERE).stdout
    line = [ln for ln in out.splitlines() if ln.startswith("RESULT")][-1]
    e, v, t, p, n = map(float, line.split()[1:])
    return dict(commands=cmds, total_energy=e, volume=v, target=t, pressure=p,
                vertex_count=int(n))


def vertices_after(fe, cmds, ids):
    """Coordinates of vertices ``ids`` after ``cmds`` (parsed from SE's ``list vertices``)."""
    text = cmds + "\nlist vertices\nq\n"
    out = subprocess.run(["evolver", fe], input=text, capture_output=True, text=True,
                         timeout=120, cwd=HERE).stdout
    found = {}
    for ln in out.splitlines():
        parts = ln.split()
        if len(parts) >= 3 and parts[0].isdigit() and int(parts[0]) in ids:
            found[int(parts[0])] = [float(parts[1]), float(parts[2])]
    return [found[i] for i in ids]


def main():
    version = subprocess.run(["evolver", "-V"], capture_output=True, text=True).stdout
    version = re.search(r"Version\s+(\S+)", version)
    data = {"evolver_version": version.group(1) if version else "unknown",
            "how": "evolver FILE < (commands; then the printf of REPORT; q), run by "
                   "tests/fe_files/record_se.py",
            "report": REPORT, "files": {}}
    for fe, about in FILES.items():
        data["files"][fe] = {"about": about, "body": "body1",
                             **{k: run(fe, c) for k, c in STAGES.items()}}
        if fe in FULL_NEWTON_FILES:
            data["files"][fe]["full_newton"] = run(fe, FULL_NEWTON[1])
    fe, cmds, ids = REFINE_VERTICES
    data["files"][fe]["refined_vertices"] = dict(commands=cmds, ids=list(ids),
                                                 xy=vertices_after(fe, cmds, ids))
    with open(os.path.join(HERE, "recorded_se.json"), "w") as fh:
        json.dump(data, fh, indent=2)
        fh.write("\n")


if __name__ == "__main__":
    main()
