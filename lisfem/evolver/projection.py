"""Projection of a datafile's vertices onto their constraints, as Surface Evolver does on load.

:func:`project` adds the ``GLOBAL`` constraints to every vertex (and the global walls to every
edge, so a vertex made by refining inherits them), moves each vertex onto its two-sided
constraints by Newton steps along the constraint gradients (:func:`lisfem.mesh.newton_onto`,
to 1e-14), and a vertex on the wrong side of a wall onto the wall. It changes the declarations
in place (``VertexDecl.xy``, ``cons``).
"""

from __future__ import annotations


def project(d):
    """Project every vertex on constraints onto them (SE does this on load)."""
    glob = [k for k, c in enumerate(d.constraints) if c.glob]
    glob_walls = [k for k in glob if d.constraints[k].side]
    for e in d.edges:     # refining an edge gives its new vertex the global walls too
        e.cons = list(dict.fromkeys(list(e.cons) + glob_walls))
    for v in d.vertices:
        cons = list(dict.fromkeys(v.cons + glob))
        v.cons = cons
        on = [k for k in cons if not d.constraints[k].side]
        if on:
            _project_vertex(d, v, on)
        # a vertex on the wrong side of a wall is moved onto it (as SE does); else it stays
        for k in cons:
            c = d.constraints[k]
            if c.side and c.side * _constraint_value(d, k, v) < 0:
                _project_vertex(d, v, on + [k])


def _constraint_value(d, k, v):
    try:
        return float(d.constraints[k].formula.value_and_grad(*v.xy)[0])
    except (ArithmeticError, ValueError, TypeError, OverflowError):
        raise d.error(f"constraint {d.constraints[k].name} cannot be "
                      f"evaluated at vertex {v.id}", v.tok) from None


def _project_vertex(d, v, cons):
    """Newton steps along the constraint gradients onto the level sets ``cons``
    (:func:`lisfem.mesh.newton_onto`, to 1e-14)."""
    from lisfem.mesh.operations import newton_onto

    def evaluate(p):
        vals, jac = [], []
        for k in cons:
            try:
                g, dg = d.constraints[k].formula.value_and_grad(*p)
            except (ArithmeticError, ValueError, TypeError, OverflowError):
                raise d.error(f"constraint {d.constraints[k].name} cannot be "
                              f"evaluated at vertex {v.id}", v.tok) from None
            vals.append(g)
            jac.append(dg)
        return vals, jac

    p, problem = newton_onto(v.xy, evaluate, 1e-14)
    if problem == "not finite":
        raise d.error(f"constraint formula is not finite at vertex {v.id}", v.tok)
    if problem == "dependent":
        raise d.error(f"vertex {v.id}: constraint gradients vanish or are "
                      f"dependent; cannot project onto the constraints", v.tok)
    if problem == "diverged":
        raise d.error(f"vertex {v.id}: projection onto constraints failed", v.tok)
    v.xy = [float(c) for c in p]          # (x, y), or (x, y, z) in the SOAPFILM model
    if d.model == "axisymmetric" and v.xy[0] < -1e-12:
        raise d.error(f"axisymmetric vertex {v.id} has a negative radius "
                      f"{v.xy[0]:g} after projection onto its constraints: "
                      f"expected r >= 0", v.tok)
