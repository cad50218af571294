"""SOAPFILM datafiles and Surface Evolver dumps -> a :class:`~lisfem.model.surface.Surface`
(the surface model's counterpart of :mod:`lisfem.evolver.builder`).

:func:`build_surface` takes the declarations the reader made of a SOAPFILM file
(:mod:`lisfem.evolver.reader`, :mod:`lisfem.evolver.soapfilm_sections`) and

* puts the vertices on a parametric ``BOUNDARY`` at their curve's point ``(X1, X2, X3)(p1)``
  (a FIXED one stays there; a free one slides along its curve, its parameter the unknown:
  :mod:`lisfem.assembly.surface_boundary`)
  and gives the Surface the curves (:class:`~lisfem.model.surface.SurfaceBoundary`), each
  vertex's curve and parameter and each edge's curve, so that refinement puts the midpoints of
  boundary edges on their curve;
* splits every face of more than three edges as Surface Evolver 2.70 does (measured on cube.fe,
  mound.fe and a file with constrained faces: ``evolver`` then ``dump``): a new vertex at the
  mean of the face's vertices, carrying the face's CONSTRAINTs and FIXED (not the constraints
  its vertices share); one new edge from each of the face's vertices to it, in loop order,
  carrying the face's CONSTRAINTs, FIXED and NO_REFINE; the face keeps its place as the
  triangle of its last edge, loop ``(-spoke_last, e_last, spoke_first)``, and the triangles of
  its other edges ``(e_i, spoke_(i+1), -spoke_i)`` are appended after all faces, in face order.
  New vertices and edges are numbered on from the file's largest numbers, in face order. So the
  facets, vertices and edges come in Surface Evolver's order (a dump of the file read has the
  same loops);
* projects the vertices onto their constraints as Surface Evolver does on load
  (:mod:`lisfem.evolver.projection`; GLOBAL constraints go on every vertex);
* gives the Surface the file's exact PARAMETERs and their coefficient laws
  (:mod:`lisfem.evolver.surface_laws`; the others in ``metadata["interim_parameters"]``);
* builds the named quantities (``QUANTITY``, ``METHOD_INSTANCE``) as ``Surface.terms``
  (:mod:`lisfem.evolver.soapfilm_quantities`);
* makes each constraint's formula and its ENERGY ``(e1, e2, e3)`` and CONTENT ``(c1, c2, c3)``
  integrands callables ``f(x, y, z, xp)`` (:class:`XpFunction`: the expression compiled once
  per array module, NumPy or jax.numpy, so the same source serves the NumPy checks and the JAX
  kernels; ``G`` in an expression is the gravity constant, as in Surface Evolver); a
  ``CONVEX`` constraint is ``SurfaceConstraint.convex`` (its gap energy, with the file's
  ``GAP_CONSTANT``, default 1, in ``metadata["gap_constant"]``).

:func:`dump_header` reads what a dump's comments say (``// Total energy: ...``, each body's
``/*actual: ...*/`` volume). What the file holds beyond the Surface's fields is in
``surface.metadata`` (conventions in :class:`SurfaceFile`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from lisfem.evolver import checks
from lisfem.evolver import commands as C
from lisfem.evolver.declarations import EdgeDecl, FaceDecl, VertexDecl
from lisfem.evolver.errors import FeError
from lisfem.evolver.expr import array_functions, compile_node, dual_eval, to_text
from lisfem.evolver.projection import project
from lisfem.model.surface import Surface, SurfaceBody, SurfaceBoundary, SurfaceConstraint

__all__ = ["SurfaceFile", "XpFunction", "XpVectorField", "build_surface", "dump_header",
           "constraints_with", "surface_with", "UNSUPPORTED_MESSAGE"]

#: what :func:`lisfem.evolver.datafile.load_fe` (the string model's loader) says of a SOAPFILM
#: file
UNSUPPORTED_MESSAGE = ("load_fe reads string-model files only; load_datafile reads this one "
                       "(lisfem run solves it with the surface solver, lisfem check reads it)")

_COORDS = {"x": 0, "x1": 0, "y": 1, "x2": 1, "z": 2, "x3": 2}

#: Surface Evolver's default INTEGRAL_ORDER_1D (``print integral_order_1d`` in 2.70): edge
#: integrals exact for polynomials of degree 3 (2-point Gauss-Legendre)
SE_INTEGRAL_ORDER_1D = 3


@dataclass(frozen=True, eq=False)
class SurfaceFile:
    """A SOAPFILM datafile (or dump) read: the surface and what the command language refers to.

    surface        the :class:`Surface`; its ``metadata`` holds ``source``, ``facet_ids`` (the
                   file's face number of each facet, 0 for the triangles a split added),
                   ``facet_original`` (the face each facet came from: the file's ``ORIGINAL``
                   or its own number), ``facet_color`` (Surface Evolver's colour numbers, -2:
                   none given), ``facet_constraints`` (constraint indices per facet),
                   ``body_volconst`` and ``body_start_pressure`` (``LAGRANGE_MULTIPLIER``) by
                   body name, ``edge_boundary`` (the file's boundary number per edge, 0: none),
                   ``integral_order_1d`` and, for a dump, ``dump`` (:func:`dump_header`)
    parameters     PARAMETER values (lower-case names)
    commands       the READ section's definitions: name -> :class:`~lisfem.evolver.commands.Block`
    read_commands  its other top-level commands, in order (not run; ``lisfem run`` accepts only
                   those without effect: :func:`lisfem.evolver.solve_surface.prepare_surface`)
    vertex_ids     the file's vertex number -> index (the vertices a split added included, with
                   the numbers Surface Evolver gives them); ``edge_ids`` likewise
    face_ids       the file's face number -> its facet indices (one, or those of its split)
    body_ids       the file's body number -> body name
    constraint_ids the file's constraint number (or lower-case name) -> index
    notes          what was accepted without effect (for verbose output)
    dump           :func:`dump_header` of the text (empty: not a dump)
    model_at       (line, column) of what made it a SOAPFILM file: the SOAPFILM keyword, else
                   the first vertex (Surface Evolver's default model)
    """

    surface: Surface
    parameters: dict
    commands: dict
    read_commands: tuple
    source: str
    vertex_ids: dict
    edge_ids: dict
    face_ids: dict
    body_ids: dict
    constraint_ids: dict
    notes: tuple = ()
    dump: dict = field(default_factory=dict)
    model_at: tuple = (1, 1)


class XpFunction:
    """``f(x, y, z, xp)`` of a datafile expression (coordinates ``x y z`` or ``x1 x2 x3``),
    compiled by :func:`lisfem.evolver.expr.compile_node` once per array module ``xp`` (NumPy
    or jax.numpy; default NumPy); parameter values are bound when it is made."""

    def __init__(self, node, env: dict):
        self.node = node
        self.env = {k: float(v) for k, v in env.items()}
        self.source = to_text(node)
        self._compiled: dict = {}

    def __call__(self, x, y, z, xp=np):
        key = xp.__name__
        f = self._compiled.get(key)
        if f is None:
            if xp is not np:               # JAX: the kernels compute in float64
                import jax
                jax.config.update("jax_enable_x64", True)
            f = compile_node(self.node, xp, array_functions(xp), _COORDS, self.env)
            self._compiled[key] = f
        r = f(x, y, z)
        if isinstance(r, float):           # a constant: the shape of the coordinates
            r = r + 0.0 * x
        return r

    def gradient(self, x, y, z):
        """``(gx, gy, gz)`` arrays of the gradient at the points, in NumPy, by the expression's
        forward-mode evaluation (:func:`lisfem.evolver.expr.dual_eval`; exact, no JAX)."""
        pts = np.broadcast_arrays(*(np.asarray(c, float) for c in (x, y, z)))
        flat = np.stack([c.ravel() for c in pts], axis=1)
        g = np.empty_like(flat)
        for i, p in enumerate(flat.tolist()):
            try:
                g[i] = dual_eval(self.node, self.env, _COORDS, p)[1]
            except (ArithmeticError, ValueError, OverflowError):
                g[i] = np.nan
        return tuple(g[:, j].reshape(pts[0].shape) for j in range(3))

    def __repr__(self):
        return f"XpFunction({self.source!r})"


class XpVectorField:
    """``(f1, f2, f3)(x, y, z, xp)`` of a constraint's ENERGY or CONTENT components; a
    component the file does not give is 0."""

    def __init__(self, components):
        self.components = tuple(components)

    def __call__(self, x, y, z, xp=np):
        return tuple(c(x, y, z, xp) if c is not None else 0.0 * x for c in self.components)

    def __repr__(self):
        return "XpVectorField(" + ", ".join(c.source if c else "0" for c in self.components) + ")"


_FLOAT = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def dump_header(text: str) -> dict:
    """What a Surface Evolver dump says of its state in comments: ``total_energy`` (its
    ``// Total energy:`` line) and ``actual_volumes`` (each body's ``/*actual: V*/``, in the
    order of the BODIES section); empty for a file that is not a dump."""
    m = re.search(r"^//\s*Total energy:\s*(" + _FLOAT + r")\s*$", text, re.M)
    if not m:
        return {}
    out = {"total_energy": float(m.group(1))}
    b = re.search(r"^bodies\b", text, re.M | re.I)
    r = re.search(r"^read\b", text, re.M | re.I)
    if b:
        part = text[b.end():r.start() if r and r.start() > b.end() else len(text)]
        out["actual_volumes"] = [float(v) for v in
                                 re.findall(r"/\*\s*actual:\s*(" + _FLOAT + r")\s*\*/", part)]
    return out


def build_surface(d, text: str | None = None) -> SurfaceFile:
    """The :class:`SurfaceFile` of a SOAPFILM file's declarations ``d`` (changed in place: the
    split faces' vertices and edges are added, the vertices projected); ``text``: the file's
    text, for a dump's header comments."""
    _refuse_unsupported(d)
    checks.check_overrides(d)
    checks.check_parameters(d)
    _place_boundary_vertices(d)
    split = _split_faces(d)
    project(d)
    return _assemble(d, split, dump_header(text or ""))


def surface_with(source: str, parameters, gravity: float):
    """The :class:`~lisfem.model.surface.Surface` of the SOAPFILM file ``source`` built again
    with the PARAMETER values ``parameters`` and the gravity constant ``gravity`` as ``G`` in
    every expression: the constraints' formulas and ENERGY and CONTENT integrands and the named
    quantities' integrands. Surface Evolver's ``gravity off`` sets ``G`` to 0 in every
    expression, ``gravity on`` restores it and ``G v`` sets it (measured on sphere.fe, whose
    tank wall's integrands hold the wall's part of the gravity energy, ``total_energy``
    2.72005758563914 -> 2.69241296781493 after ``g 5; r; g 5``, and on
    tests/fe_files/soapfilm/gravity_quantity.fe, a quantity ``kk*G*x^2``). Raises FeError as
    the reader does."""
    from lisfem.evolver.reader import Reader
    try:
        with open(source, encoding="utf-8", errors="replace") as fh:
            text = fh.read()
    except OSError as exc:
        raise FeError(f"cannot read file ({exc.strerror})", source, 0, 0) from None
    d = Reader(text, source, parameters).read()
    d.gravity = float(gravity)
    return build_surface(d, text).surface


def constraints_with(source: str, parameters, gravity: float) -> tuple:
    """The constraints of :func:`surface_with` (formulas, ENERGY and CONTENT integrands with
    ``G`` the given gravity constant)."""
    return surface_with(source, parameters, gravity).constraints


def _refuse_unsupported(d):
    if d.quadratic_tok is not None:
        raise d.error("QUADRATIC (curved facets) is not supported by lisfem's SOAPFILM reader: "
                      "the surface model has flat facets", d.quadratic_tok)
    if d.element_tok is not None:
        raise d.error("ELEMENT is not supported in the SOAPFILM model (flat facets only)",
                      d.element_tok)
    if not d.vertices:
        raise FeError("a SOAPFILM file without vertices: expected a VERTICES section", d.path,
                      1, 1)
    if not d.faces:
        raise d.error("a SOAPFILM file without faces: expected a FACES section (the surface "
                      "model is made of facets)", d.vertices[0].tok)


def _place_boundary_vertices(d):
    for v in d.vertices:
        if v.boundary is None:
            continue
        b = d.boundaries[v.boundary]
        if not v.fixed and v.cons:
            raise d.error(f"vertex {v.id} is free on BOUNDARY {b.key} and on a constraint: a "
                          f"free boundary vertex on a level set is not supported by the "
                          f"surface model", v.boundary_tok or v.tok)
        try:
            xyz = [float(f.value_and_grad(v.parameter)[0]) for f in (b.x, b.y, b.z)]
        except (ArithmeticError, ValueError, TypeError, OverflowError):
            xyz = [math.nan]
        if not all(math.isfinite(c) for c in xyz):
            raise d.error(f"vertex {v.id}: boundary {b.key} is not finite at p1 = "
                          f"{v.parameter:g}", v.tok)
        v.xy = xyz


def _split_faces(d):
    """Triangulate the faces of more than three edges in place, Surface Evolver's way (module
    docstring). Returns, per facet, the index of the file's face it belongs to."""
    next_v = max(v.id for v in d.vertices) + 1
    next_e = max((e.id for e in d.edges), default=0) + 1
    owner = list(range(len(d.faces)))
    extra, extra_owner = [], []
    for fi, f in enumerate(list(d.faces)):
        if len(f.edges) == 3:
            continue
        tails = [d.edges[i].tail if s > 0 else d.edges[i].head for i, s in f.edges]
        centre = np.mean([d.vertices[t].xy for t in tails], axis=0)
        c = len(d.vertices)
        d.vertex_ids[next_v] = c
        d.vertices.append(VertexDecl(next_v, [float(u) for u in centre], f.tok, fixed=f.fixed,
                                     cons=list(f.cons)))
        next_v += 1
        spokes = []
        for t in tails:
            spokes.append(len(d.edges))
            d.edge_ids[next_e] = len(d.edges)
            d.edges.append(EdgeDecl(next_e, t, c, f.tok, tension=0.0, fixed=f.fixed,
                                    cons=list(f.cons), no_refine=f.no_refine))
            next_e += 1
        k = len(f.edges)
        for i in range(k - 1):
            extra.append(_triangle(f, [f.edges[i], (spokes[i + 1], 1), (spokes[i], -1)]))
            extra_owner.append(fi)
        d.faces[fi] = _triangle(f, [(spokes[k - 1], -1), f.edges[k - 1], (spokes[0], 1)],
                                keep_id=True)
    d.faces.extend(extra)
    return owner + extra_owner


def _triangle(f, loop, keep_id=False):
    t = FaceDecl(f.id if keep_id else 0, list(loop), f.tok, tension=f.tension, fixed=f.fixed,
                 no_refine=f.no_refine, cons=list(f.cons), color=f.color,
                 original=f.original if f.original is not None else f.id,
                 tension_node=f.tension_node, quantities=list(f.quantities))
    return t


def _field(c, which, env):
    comps = c.components.get(which)
    if not comps:
        return None
    return XpVectorField([XpFunction(comps[k][0], env) if k in comps else None
                          for k in (1, 2, 3)])


def _integrand(nodes, env):
    """A named quantity's integrand: ``f(x, y, z, xp)`` of a SCALAR_INTEGRAND, or the field
    ``(q1, q2, q3)`` of a VECTOR_INTEGRAND (a component not given is 0)."""
    if "f" in nodes:
        return XpFunction(nodes["f"][0], env)
    return XpVectorField([XpFunction(nodes[k][0], env) if k in nodes else None
                          for k in ("q1", "q2", "q3")])


def _assemble(d, owner, dump) -> SurfaceFile:
    env = dict(d.env)
    fenv = {**env, "g": float(d.gravity)}     # G in an expression: the gravity constant
    constraints = tuple(
        SurfaceConstraint(str(c.key), XpFunction(c.nodes["formula"][0], fenv), c.side,
                          energy=_field(c, "energy", fenv), content=_field(c, "content", fenv),
                          convex=c.convex_tok is not None)
        for c in d.constraints)
    _check_content_edges(d)
    bodies, names, volconst, start = [], {}, {}, {}
    facets_of = {}
    for k, fo in enumerate(owner):
        facets_of.setdefault(fo, []).append(k)
    for b in d.bodies:
        name = b.name or f"body{b.id}"
        names[b.id] = name
        pairs = sorted((k, s) for fi, s in b.faces for k in facets_of[fi])
        bodies.append(SurfaceBody(name, [k for k, _ in pairs], [s for _, s in pairs],
                                  target=b.volume, density=b.density, pressure=b.pressure))
        volconst[name] = float(b.volconst)
        if b.lagrange_multiplier is not None:
            start[name] = float(b.lagrange_multiplier)
    order = d.integral_order_1d or SE_INTEGRAL_ORDER_1D
    metadata = {
        "source": d.path,
        "facet_ids": tuple(f.id for f in d.faces),
        "facet_original": tuple(f.original if f.original is not None else f.id
                                for f in d.faces),
        "facet_color": tuple(-2 if f.color is None else int(f.color) for f in d.faces),
        "facet_constraints": tuple(tuple(f.cons) for f in d.faces),
        "body_volconst": volconst, "body_start_pressure": start,
        "edge_boundary": tuple(0 if e.boundary is None else d.boundaries[e.boundary].key
                               for e in d.edges),
        "integral_order_1d": int(order),
        "gap_constant": float(d.metadata.get("gap_constant", 1.0)),
    }
    from lisfem.evolver.soapfilm_quantities import build as build_quantities
    from lisfem.evolver.surface_laws import surface_parameter_laws
    exact, laws, interim = surface_parameter_laws(d)
    qterms, facet_label, iface_names = build_quantities(d, lambda nodes: _integrand(nodes, fenv))
    if "tension/surface" in laws:          # the faces labelled by a quantity: the same law
        laws.update({f"tension/{n}": laws["tension/surface"] for n in iface_names[1:]})
    metadata["interim_parameters"] = interim
    metadata["quantity_start_pressure"] = {q.name: float(q.lagrange_multiplier)
                                           for q in d.quantities.values()
                                           if q.lagrange_multiplier is not None}
    if dump:
        metadata["dump"] = dump
    if d.metadata:
        metadata["declared"] = dict(d.metadata)
    bnd, bindex = _boundaries(d)
    try:
        surface = Surface(
            vertices=np.array([v.xy for v in d.vertices], float),
            edges=np.array([[e.tail, e.head] for e in d.edges], np.int64),
            facet_edges=np.array([[i for i, _ in f.edges] for f in d.faces], np.int64),
            facet_signs=np.array([[s for _, s in f.edges] for f in d.faces], np.int64),
            facet_tension=np.array([f.tension for f in d.faces], float),
            fixed=np.array([v.fixed for v in d.vertices], bool),
            vertex_constraints=tuple(tuple(v.cons) for v in d.vertices),
            constraints=constraints, bodies=tuple(bodies), gravity=float(d.gravity),
            edge_constraints=tuple(tuple(e.cons) for e in d.edges),
            edge_fixed=np.array([e.fixed for e in d.edges], bool),
            edge_no_refine=np.array([e.no_refine for e in d.edges], bool),
            facet_fixed=np.array([f.fixed for f in d.faces], bool),
            facet_no_refine=np.array([f.no_refine for f in d.faces], bool),
            symmetric_content=d.symmetric_content_tok is not None,
            boundaries=bnd,
            vertex_boundary=np.array([-1 if v.boundary is None else bindex[v.boundary]
                                      for v in d.vertices], np.int64),
            vertex_parameter=np.array([np.nan if v.boundary is None else float(v.parameter)
                                       for v in d.vertices], float),
            edge_boundary=np.array([-1 if e.boundary is None else bindex[e.boundary]
                                    for e in d.edges], np.int64),
            facet_interface=np.array(facet_label, np.int64), interface_names=iface_names,
            terms=qterms, metadata=metadata, parameters=exact, laws=laws)
    except ValueError as exc:          # the grammar's checks should make this unreachable
        raise FeError(f"the surface read is not valid: {exc}", d.path, 0, 0) from None
    bad = np.flatnonzero(~np.isfinite(surface.facet_tension))
    if len(bad):
        f = d.faces[bad[0]]
        raise d.error(f"face {f.original if f.original is not None else f.id}: the tension is "
                      f"not finite", f.tok)
    for b, bd in zip(bodies, d.bodies):
        for what in ("target", "density", "pressure"):
            val = getattr(b, what)
            if val is not None and not math.isfinite(val):
                raise d.error(f"body {bd.id}: its {what} is not finite", bd.tok)
    defs, read_cmds = {}, []
    for cmd in d.read_cmds:
        if isinstance(cmd, C.Define):
            defs[cmd.name] = cmd.body
        else:
            read_cmds.append(cmd)
    at = d.soapfilm_tok or d.vertices[0].tok
    face_ids = {}
    for k, fo in enumerate(owner):
        fid = d.faces[fo].id
        face_ids.setdefault(fid, []).append(k)
    return SurfaceFile(surface=surface, parameters=env, commands=defs,
                       read_commands=tuple(read_cmds), source=d.path,
                       vertex_ids={v.id: i for i, v in enumerate(d.vertices)},
                       edge_ids={e.id: i for i, e in enumerate(d.edges)},
                       face_ids={k: tuple(v) for k, v in face_ids.items()},
                       body_ids=names, constraint_ids=dict(d.constraint_ids),
                       notes=tuple(n for n in d.notes if "the string model uses only" not in n
                                   and not n.endswith("symmetric_content ignored")),
                       dump=dump, model_at=(at.line, at.col))


class _Curve:
    """``p -> ((x, y, z), (x', y', z'))`` of a BOUNDARY's X1..X3 formulas (their exact
    forward-mode derivatives, :func:`lisfem.evolver.expr.dual_eval`)."""

    def __init__(self, b):
        self.formulas = (b.x, b.y, b.z)

    def __call__(self, p):
        vg = [f.value_and_grad(float(p)) for f in self.formulas]
        return tuple(float(v) for v, _ in vg), tuple(float(g[0]) for _, g in vg)

    def xyz(self, p):
        """The three formulas in JAX at the parameters ``p`` (a free vertex's unknown)."""
        return tuple(f(p) for f in self.formulas)


def _boundaries(d):
    """The SurfaceBoundary of each BOUNDARY with an X3 formula, and the map from the
    declarations' boundary index to it (an edge's ends on another curve are refused)."""
    out, index = [], {}
    for k, b in enumerate(d.boundaries):
        if b.z is None:
            continue
        index[k] = len(out)
        curve = _Curve(b)
        out.append(SurfaceBoundary(str(b.key), curve, xyz=curve.xyz))
    checks.check_boundary_edges(d)
    return tuple(out), index


def _check_content_edges(d):
    """An edge on two constraints with CONTENT integrands would need Surface Evolver's
    CONTENT_RANK rule (where walls meet): refused by name."""
    with_content = {k for k, c in enumerate(d.constraints) if c.components.get("content")}
    for e in d.edges:
        on = [k for k in e.cons if k in with_content]
        if len(on) > 1:
            raise d.error(f"edge {e.id} is on two constraints with CONTENT integrands "
                          f"({', '.join(str(d.constraints[k].key) for k in on)}): Surface "
                          f"Evolver's CONTENT_RANK rule is not supported by lisfem", e.tok)
