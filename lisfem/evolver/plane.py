"""Planar files in 3D coordinates: a STRING file with three coordinates per vertex (declared
``SPACE_DIMENSION 3``, or Surface Evolver's default when undeclared, as in its ``popstr.fe``)
whose vertices all lie in one coordinate plane runs as a plane problem.

:func:`settle` runs once the reader has read every section. A 3D file's plane is the
coordinate held constant by every vertex (``z`` first, then ``y``, then ``x`` when several
are; equal to 1e-12 of the coordinates' size): its two other coordinates, in their order
(``(x, y)``, ``(x, z)`` or ``(y, z)``), become lisfem's ``(x, y)``, and the formulas read so
far are compiled again with the dropped coordinate a constant (``Declarations.plane``, the
scene's ``metadata["plane"]``, e.g. ``"xz (y = 0)"``). A 3D file whose vertices lie in no
coordinate plane is a space curve: refused, naming the vertex that leaves the plane. Bodies
(areas) are accepted only in the ``xy`` plane: Surface Evolver's string-model area is that of
the projection onto ``xy``.

A plane file's formulas were checked for ``x y z`` while the dimension was unknown; a file
with two coordinates per vertex has them checked again for ``x y`` only.
"""

from __future__ import annotations

from lisfem.evolver.expr import COORDS_2D, compile_formula

AXES = ("x", "y", "z")
_NAMES = ("x|x1", "y|x2", "z|x3")


def _recompile(d, coords, extra_env):
    env = dict(d.env, **extra_env)
    for c in d.constraints:
        for attr, (node, what) in c.nodes.items():
            setattr(c, attr, compile_formula(node, env, d.path, coords, what=what))
    for inst in list(d.instances.values()) + [i for q in d.quantities.values()
                                              for i in q.instances if i.name is None]:
        inst.compile(d.path, env, coords, extra_env)


def settle(d):
    """Choose the plane of a 3D file and compile the formulas for it (see the module
    docstring); in place."""
    if d.xyz and d.boundaries:
        raise d.error("BOUNDARY curves in a file with 3 coordinates are not supported by "
                      "lisfem: write the plane problem in 2D (x1, x2)", d.boundaries[0].tok)
    if not d.xyz:                          # a plane file: x y only
        if d.space_dimension != 2:         # formulas were read allowing z: check again
            _recompile(d, COORDS_2D, {})
        return
    pts = d.xyz
    scale = max(1.0, max(abs(c) for p in pts for c in p))
    tol = 1e-12 * scale
    first_off = {}
    for k in (2, 1, 0):
        c0 = pts[0][k]
        first_off[k] = next((i for i, p in enumerate(pts) if abs(p[k] - c0) > tol), None)
    flat = [k for k in (2, 1, 0) if first_off[k] is None]
    if not flat:
        i = max(first_off.values())
        v = d.vertices[i]
        k = max(first_off, key=lambda a: first_off[a])
        raise d.error(f"a space curve: the vertices of this 3D file lie in no coordinate plane "
                      f"(vertex {v.id} leaves the plane {AXES[k]} = {pts[0][k]:g} of the "
                      f"vertices before it); lisfem reads plane curves only (a 3D-only "
                      f"feature)", v.tok)
    k = flat[0]
    a, b = [j for j in range(3) if j != k]
    const = float(pts[0][k])
    d.plane = (a, b)
    for v, p in zip(d.vertices, pts):
        v.xy = [float(p[a]), float(p[b])]
    if k != 2 and d.bodies:
        b0 = d.bodies[0]
        raise d.error(f"body {b0.id} in a file in the {AXES[a]}{AXES[b]} plane: Surface "
                      f"Evolver's string-model area is that of the projection onto the xy "
                      f"plane; lisfem reads bodies of 3D files in the xy plane only", b0.tok)
    d.metadata["plane"] = f"{AXES[a]}{AXES[b]} ({AXES[k]} = {const:g})"
    d.notes.append(f"a 3D file in the {AXES[a]}{AXES[b]} plane ({AXES[k]} = {const:g}): "
                   f"solved as a plane problem, lisfem's (x, y) = ({AXES[a]}, {AXES[b]})")
    _recompile(d, (_NAMES[a], _NAMES[b]),
               {n: const for n in _NAMES[k].split("|")})
