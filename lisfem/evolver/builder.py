"""Declarations -> :class:`~lisfem.model.scene.Scene`: the datafile's scene and its
:class:`FeModel` (what the command language can refer to).

:func:`build_scene` turns the checked and projected declarations into the scene's arrays and
terms: edge tensions, the constraints as level sets, each constraint's ``ENERGY`` integrand as a
point term on its vertices, each body's ``CONTENT`` integrands as content point terms at the
free ends of its chains (the conventions are listed in :mod:`lisfem.evolver.datafile`), ``VOLCONST``,
gravity, interfaces, landmarks and the attributes declared with ``DEFINE``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lisfem.model.boundary import BoundaryCurve
from lisfem.model.boundary import place as boundary_place
from lisfem.model.kinds import registered as registered_kinds
from lisfem.model.scene import Scene
from lisfem.model.builtin_terms import Body, LevelSet, PointTerm
from lisfem.evolver import checks
from lisfem.evolver import commands as C
from lisfem.evolver import quantity_terms
from lisfem.evolver.errors import FeError


@dataclass(frozen=True, eq=False)
class FeModel:
    """A loaded datafile: the scene plus everything SE's command language can refer to.

    scene          the :class:`Scene` (vertices already projected onto their constraints)
    parameters     PARAMETER values (lower-case names; overrides applied)
    commands       user command definitions from the READ section: name -> :class:`Block`
    read_commands  the READ section's other top-level commands, in order (to run on load)
    source         file path or "<string>"
    body_ids       SE body number -> body name ("body1", ...)
    vertex_ids     SE vertex number -> vertex index;  edge_ids, face_ids likewise
    constraint_ids SE constraint number (or lower-case name) -> index into scene.constraints
    notes          things accepted but without effect in lisfem (for verbose output)
    """

    scene: Scene
    parameters: dict
    commands: dict
    read_commands: tuple
    source: str
    body_ids: dict
    vertex_ids: dict
    edge_ids: dict
    face_ids: dict = field(default_factory=dict)
    constraint_ids: dict = field(default_factory=dict)
    notes: tuple = ()
    element: str | None = None     # the ELEMENT line (lisfem extension), None without one

    @property
    def quantities(self) -> dict:
        """Named quantities: name -> :class:`~lisfem.evolver.quantity_terms.QuantitySpec`."""
        return dict(self.scene.metadata.get("quantities", {}))


def build_scene(d, element: str) -> Scene:
    """The :class:`Scene` of the (checked, projected) declarations ``d`` with ``element``
    edges (:func:`lisfem.evolver.checks.element_type`)."""
    curves = tuple(BoundaryCurve(f"boundary{b.key}", b.x, b.y) for b in d.boundaries)
    vb = np.array([-1 if v.boundary is None else v.boundary for v in d.vertices], dtype=np.int64)
    vp = np.array([v.parameter for v in d.vertices], dtype=float)
    eb = np.array([-1 if e.boundary is None else e.boundary for e in d.edges], dtype=np.int64)
    _check_boundaries(d, curves, vb, eb)
    verts = np.array([v.xy for v in d.vertices], dtype=float).reshape(-1, 2)
    verts = boundary_place(curves, vb, vp, verts)
    edges = np.array([[e.tail, e.head] for e in d.edges], dtype=np.int64
                     ).reshape(-1, 2)
    constraints = tuple(LevelSet(c.name, c.formula, c.side)
                        for c in d.constraints)
    point_terms = []
    for k, c in enumerate(d.constraints):
        if c.energy is not None:
            vs = tuple(i for i, v in enumerate(d.vertices) if k in v.cons)
            if vs:
                point_terms.append(PointTerm(f"{c.name}.energy", vs, (1.0,) * len(vs),
                                             c.energy, None))
    bodies = []
    body_names = {}
    for b in d.bodies:
        name = b.name or f"body{b.id}"
        body_names[b.id] = name
        edges_b, signs_b = [], []
        for fi, fs in b.faces:
            for ei, es in d.faces[fi].edges:
                edges_b.append(ei)
                signs_b.append(fs * es)
        bodies.append(Body(name, tuple(edges_b), tuple(signs_b),
                           float(b.volume) if b.volume is not None else 0.0,
                           float(b.density),
                           None if b.pressure is None else float(b.pressure)))
        for k, c in enumerate(d.constraints):
            if c.content is None:
                continue
            w: dict = {}
            for ei, sg in zip(edges_b, signs_b):
                tail, head = d.edges[ei].tail, d.edges[ei].head
                if sg < 0:
                    tail, head = head, tail
                if k in d.vertices[head].cons:
                    w[head] = w.get(head, 0.0) + 1.0
                if k in d.vertices[tail].cons:
                    w[tail] = w.get(tail, 0.0) - 1.0
            w = {i: x for i, x in w.items() if x != 0}
            if w:
                vs = tuple(sorted(w))
                point_terms.append(PointTerm(f"{c.name}.content.{name}", vs,
                                             tuple(w[i] for i in vs), c.content, name))
        if b.volconst:
            point_terms.append(PointTerm(f"volconst.{name}", (0,), (b.volconst,),
                                         _one, name))
    names = []
    for e in d.edges:
        if e.interface is not None and e.interface not in names:
            names.append(e.interface)
    if names:
        if any(e.interface is None for e in d.edges):
            names.append("default")
        iface = [names.index(e.interface or "default") for e in d.edges]
    else:
        names, iface = ["default"], [0] * len(d.edges)
    landmarks = {v.landmark: i for i, v in enumerate(d.vertices) if v.landmark is not None}
    has_density = any(b.density for b in d.bodies)
    meta = dict(d.metadata)
    for kind in registered_kinds():     # e.g. the LIS angles, in radians
        if kind.datafile_parameters is not None:
            meta.update(kind.datafile_parameters(d.env)[0])
    meta.update(
        source=d.path,
        gravity_constant=d.gravity,
        lagrange_multipliers={body_names[b.id]: b.lagrange_multiplier
                              for b in d.bodies if b.lagrange_multiplier is not None},
    )
    extra = {kind: {a: tuple(tuple(x.attrs.get(a, ())) for x in src)
                    for a in d.attributes[kind]}
             for kind, src in (("vertex", d.vertices), ("edge", d.edges))}
    tensions = np.array([e.tension for e in d.edges], dtype=float)
    terms = []
    specs = quantity_terms.build(d, tensions, extra["edge"], bodies, point_terms, terms)
    if specs:
        meta["quantities"] = specs
        meta["lagrange_multipliers"].update(
            {q.name: q.lagrange_multiplier * q.modulus for q in d.quantities.values()
             if q.lagrange_multiplier is not None and q.name in {b.name for b in bodies}})
    from lisfem.model.elements import element_for
    if element_for(d.model, element).n_dofs:
        d.notes.append("QUADRATIC with circular_arc_length: circular-arc edges (one "
                          "turning angle per edge, straight at load)")
    try:
        scene = Scene(
            model=d.model, vertices=verts, edges=edges, element=element,
            tensions=tensions,
            fixed=np.array([v.fixed for v in d.vertices], dtype=bool),
            vertex_constraints=tuple(tuple(v.cons) for v in d.vertices),
            constraints=constraints, bodies=tuple(bodies), point_terms=tuple(point_terms),
            gravity=float(d.gravity) if has_density else 0.0,
            edge_interface=np.array(iface, dtype=np.int64), interface_names=tuple(names),
            landmarks=landmarks, metadata=meta,
            edge_constraints=tuple(tuple(e.cons) for e in d.edges),
            edge_fixed=np.array([bool(e.fixed) for e in d.edges], dtype=bool),
            edge_no_refine=np.array([bool(e.no_refine) for e in d.edges],
                                    dtype=bool),
            vertex_attributes=extra["vertex"], edge_attributes=extra["edge"],
            terms=tuple(terms), boundaries=curves, vertex_boundary=vb, vertex_parameter=vp,
            edge_boundary=eb)
    except ValueError as exc:
        raise FeError(f"inconsistent scene: {exc}", d.path, 1, 1) from None
    return _with_parameter_laws(d, scene)


def _with_parameter_laws(d, scene: Scene) -> Scene:
    """The scene with the file's exact PARAMETERs and their laws (:mod:`lisfem.evolver.laws`)."""
    from dataclasses import replace
    from lisfem.evolver.laws import kind_metadata, parameter_laws
    params, laws, interim = parameter_laws(d, scene)
    meta = dict(scene.metadata, interim_parameters=interim)
    if params:
        meta["parameter_metadata"] = kind_metadata
    return replace(scene, parameters=params, laws=laws, metadata=meta)


def _check_boundaries(d, curves, vb, eb):
    """Boundary vertices: not on a constraint, and at a finite point of their curve; an
    edge on a boundary: both end points on it."""
    if not curves:
        return
    if d.model != "string":
        raise d.error("BOUNDARY curves exist in the string model only", d.boundaries[0].tok)
    for v in d.vertices:
        if v.boundary is None:
            continue
        if v.cons:
            raise d.error(f"vertex {v.id} is on boundary {d.boundaries[v.boundary].key} and on "
                          f"a constraint: a vertex on a parametric boundary cannot also be on "
                          f"a constraint", v.boundary_tok)
        xy = curves[v.boundary].points([v.parameter])[0]
        if not np.all(np.isfinite(xy)):
            raise d.error(f"vertex {v.id}: boundary {d.boundaries[v.boundary].key} at "
                          f"p1 = {v.parameter:g} is not a finite point; check its formulas",
                          v.boundary_tok)
    checks.check_boundary_edges(d)


def with_pressure_body_volumes(scene: Scene) -> Scene:
    """A prescribed-pressure body has no target: record its volume at load instead."""
    if any(b.pressure is not None for b in scene.bodies):
        # a prescribed-pressure body has no target; record its volume at load instead
        from lisfem.model.integrals import body_volumes
        vols = body_volumes(scene)
        scene = scene.with_targets({b.name: vols[b.name] for b in scene.bodies
                                    if b.pressure is not None})
    return scene


def build_model(d, scene: Scene) -> "FeModel":
    """The :class:`FeModel` of the declarations ``d`` and their built ``scene``."""
    body_names = {b.id: b.name or f"body{b.id}" for b in d.bodies}
    defs = {}
    read_cmds = []
    for cmd in d.read_cmds:
        if isinstance(cmd, C.Define):
            defs[cmd.name] = cmd.body
        else:
            read_cmds.append(cmd)
    return FeModel(scene=scene, parameters=dict(d.env), commands=defs,
                   read_commands=tuple(read_cmds), source=d.path,
                   body_ids=body_names,
                   vertex_ids={v.id: i for i, v in enumerate(d.vertices)},
                   edge_ids={e.id: i for i, e in enumerate(d.edges)},
                   face_ids={f.id: i for i, f in enumerate(d.faces)},
                   constraint_ids=dict(d.constraint_ids), notes=tuple(d.notes),
                   element=_element_line(d))


def _element_line(d):
    from lisfem.evolver.checks import element_line
    return element_line(d)


def _one(x, y):
    return x * 0 + 1.0
