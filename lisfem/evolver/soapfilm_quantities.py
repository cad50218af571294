"""A SOAPFILM file's named quantities (``QUANTITY``, ``METHOD_INSTANCE``; grammar in
:mod:`lisfem.evolver.quantities`) -> :class:`~lisfem.model.surface_quantities.SurfaceQuantity`
terms of the :class:`~lisfem.model.surface.Surface` (:func:`build`).

Methods: ``facet_vector_integral``, ``facet_scalar_integral``, ``edge_vector_integral`` and
``edge_scalar_integral`` (:data:`lisfem.evolver.quantities.SURFACE_METHODS`), the integrands
compiled for NumPy and JAX alike (:class:`lisfem.evolver.soapfilm.XpFunction`, ``G`` the
gravity constant); the quantity kinds ENERGY, FIXED (= target) and INFO_ONLY; MODULUS on the
quantity and on each instance; VOLCONST. Facet integrals use the file's ``INTEGRAL_ORDER_2D``
(default 6, Surface Evolver's), edge integrals its ``INTEGRAL_ORDER_1D`` (default 3).

Attachment: ``GLOBAL`` (every facet, or every edge), or the elements that name the quantity
or the instance in their attribute list (``name-``: the opposite orientation, for the
orientable ``facet_vector_integral`` and ``edge_vector_integral``). Faces carry it as an
interface label (``Surface.interface_names``: ``"surface"`` for a face that names none,
``"surface vol"``, ``"surface vol- q2"``, ...), which refinement, equiangulation and the other
mesh operations pass to the facets they make; the split of a face of more than three edges
gives its triangles the face's. Edges carry it through their constraints: a listed edge
quantity must name exactly the edges on one constraint, all with one orientation (refinement
gives both halves of an edge its constraints); other edge lists are refused by name, file
and line, as are vertex attachments (:mod:`lisfem.evolver.soapfilm_sections`) and the other
methods (``edge_length``, ``edge_area``, ``vertex_scalar_integral``, ...: string-model
methods; the rest are refused when the file is read). A quantity's ``LAGRANGE_MULTIPLIER``
(a dump's) and ``TOLERANCE`` are read and not used (lisfem's multipliers start from least
squares, its convergence test is its own).
"""

from __future__ import annotations

from lisfem.evolver.quantities import SURFACE_METHODS
from lisfem.model.surface_quantities import QuantityMethod, SurfaceQuantity

__all__ = ["build"]

#: Surface Evolver 2.70's default INTEGRAL_ORDER_2D (``print integral_order_2d``)
SE_INTEGRAL_ORDER_2D = 6


def _all_instances(d):
    seen = list(d.instances.values())
    for q in d.quantities.values():
        seen += [i for i in q.instances if i not in seen]
    return seen


def _listed(d, inst, elements):
    """``{element index: orientation}`` of the elements naming ``inst`` or its quantity."""
    q = d.quantities.get(inst.quantity) if inst.quantity else None
    out = {}
    for i, el in enumerate(elements):
        for name, sign, _ in getattr(el, "quantities", ()):
            if name == inst.name or (q is not None and name == q.name):
                out[i] = out.get(i, 0) + sign
    if inst.method not in ("facet_vector_integral", "edge_vector_integral"):
        return {i: 1 for i in out}
    return {i: (1 if s > 0 else -1) for i, s in out.items() if s}


def build(d, integrand) -> tuple:
    """``(terms, facet labels, interface names)`` of the file's quantities: the
    SurfaceQuantity terms (in declaration order), each facet's index into the interface names
    (``d.faces`` after the split) and the names (``"surface"`` first). ``integrand(nodes)``:
    the callable of an instance's integrand ASTs (``{"f": ...}`` or ``{"q1": ...}``; the
    reader's, with the PARAMETERs and ``G`` bound). Raises FeError by file, line and name for
    what is not supported."""
    insts = _all_instances(d)
    for inst in insts:
        if inst.method not in SURFACE_METHODS:
            raise d.error(f"named quantities with METHOD {inst.method} are not supported in "
                          f"lisfem's SOAPFILM model: expected one of "
                          f"{', '.join(sorted(SURFACE_METHODS))}", inst.tok)
    for el_kind, src in (("edge", d.edges), ("face", d.faces)):
        for el in src:
            for name, _, tok in getattr(el, "quantities", ()):
                inst = d.instances.get(name)
                want = "facet" if el_kind == "face" else "edge"
                if inst is not None and inst.element != want:
                    raise d.error(f"{el_kind} {el.id}: method instance {name!r} applies to "
                                  f"{inst.element}s ({inst.method})", tok)
    # faces: one label per combination of (instance, orientation)
    index = {id(inst): k for k, inst in enumerate(insts)}
    per_face = []
    for f in d.faces:
        combo = []
        for inst in insts:
            if inst.element != "facet" or inst.glob:
                continue
            sign = _listed(d, inst, [f]).get(0)
            if sign:
                combo.append((index[id(inst)], sign))
        per_face.append(tuple(combo))
    combos = sorted(set(per_face) - {()})
    names = ["surface"]
    for c in combos:
        names.append("surface " + " ".join(
            f"{_inst_label(insts[k])}{'-' if s < 0 else ''}" for k, s in c))
    label = [0 if c == () else 1 + combos.index(c) for c in per_face]
    order2 = int(d.metadata.get("integral_order_2d", SE_INTEGRAL_ORDER_2D))
    order1 = int(d.integral_order_1d or 3)
    terms = []
    for q in d.quantities.values():
        methods = []
        for inst in q.instances:
            facets = edges = None
            if inst.element == "facet" and not inst.glob:
                k = index[id(inst)]
                facets = {names[1 + j]: s for j, c in enumerate(combos) for kk, s in c
                          if kk == k}
                if not facets:
                    raise d.error(f"quantity {q.name}: METHOD {inst.method} is on no face "
                                  f"(expected GLOBAL or faces that name it)", inst.tok)
            elif inst.element == "edge" and not inst.glob:
                edges = _constraint_of(d, q, inst)
            methods.append(QuantityMethod(
                inst.method, integrand(inst.nodes), modulus=float(inst.modulus),
                facets=facets, edges=edges,
                order=order2 if inst.element == "facet" else order1,
                name=inst.name or ""))
        try:
            terms.append(SurfaceQuantity(q.name, q.kind, tuple(methods), target=q.target,
                                         modulus=float(q.modulus), volconst=float(q.volconst)))
        except ValueError as exc:
            raise d.error(str(exc), q.tok) from None
    return tuple(terms), label, tuple(names)


def _inst_label(inst):
    return inst.name or inst.quantity


def _constraint_of(d, q, inst):
    """``{constraint name: orientation}`` of a listed edge instance: its edges must be exactly
    those on one constraint, with one orientation."""
    listed = _listed(d, inst, d.edges)
    if not listed:
        raise d.error(f"quantity {q.name}: METHOD {inst.method} is on no edge (expected GLOBAL "
                      f"or edges that name it)", inst.tok)
    signs = set(listed.values())
    for k, c in enumerate(d.constraints):
        on = {i for i, e in enumerate(d.edges) if k in e.cons}
        if on == set(listed) and len(signs) == 1:
            return {str(c.key): signs.pop()}
    raise d.error(f"quantity {q.name}: METHOD {inst.method} on edges that are not exactly the "
                  f"edges of one constraint with one orientation is not supported by lisfem "
                  f"(an edge list must survive refinement: name the quantity on the edges of a "
                  f"constraint, or use the constraint's ENERGY integrand)", inst.tok)
