"""The typed declarations of a ``.fe`` datafile: what the reader (:mod:`lisfem.evolver.reader`) makes
of the file's grammar, before any semantic check, projection or scene building.

Each element keeps the token it was declared at (``tok``), so every later step can name the
file, line and column of what is wrong. Indices (``tail``, ``head``, ``cons``, ``faces``...)
are positions in the declaration lists; ``id`` is the number the file gives the element.
The declarations are filled in place by the reader and the projection (``VertexDecl.xy``);
the builder (:mod:`lisfem.evolver.builder`) turns them into a :class:`~lisfem.model.scene.Scene`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:                # the annotation only; imported where it is raised
    from lisfem.evolver.errors import FeError


@dataclass(eq=False)
class ConstraintDecl:
    """``CONSTRAINT key [GLOBAL] [NONNEGATIVE|NONPOSITIVE] FORMULA f [ENERGY e1: ..]
    [CONTENT c1: ..]``; ``side`` +1/-1 for a one-sided (wall) constraint, 0 for a level set."""
    key: object                 # the file's number, or lower-case name
    name: str                   # "constraint<key>"
    formula: object             # a compiled Formula f(x, y)
    energy: object = None       # Formula e1(x, y) or None
    content: object = None      # Formula c1(x, y) or None
    glob: bool = False
    side: int = 0
    tok: object = None
    f_tok: dict = field(default_factory=dict)   # "energy"/"content" -> the e1/c1 token
    nodes: dict = field(default_factory=dict)   # "formula"/"energy"/"content" -> (AST, what)
    components: dict = field(default_factory=dict)  # "energy"/"content" -> {k: (AST, token)}
    convex_tok: object = None   # CONVEX (SOAPFILM: gap energy on its edges)


@dataclass(eq=False)
class BoundaryDecl:
    """``BOUNDARY key PARAMETERS 1 X1: x(p1) X2: y(p1)``: a plane parametric curve."""
    key: int
    x: object                   # compiled Formula x(p1)
    y: object                   # compiled Formula y(p1)
    tok: object = None
    z: object = None            # compiled Formula z(p1) (SOAPFILM: a space curve), or None


@dataclass(eq=False)
class VertexDecl:
    id: int
    xy: list                    # [x, y] in the plane of the problem (projected in place)
    tok: object
    fixed: bool = False
    cons: list = field(default_factory=list)      # constraint indices
    attrs: dict = field(default_factory=dict)     # DEFINEd attribute -> values
    landmark: str | None = None
    quantities: list = field(default_factory=list)  # named quantities/instances (name, tok)
    boundary: int | None = None   # index into Declarations.boundaries (k p1 BOUNDARY b)
    parameter: float = 0.0        # its curve parameter p1
    boundary_tok: object = None


@dataclass(eq=False)
class EdgeDecl:
    id: int
    tail: int
    head: int
    tok: object
    tension: float = 1.0
    fixed: bool = False
    cons: list = field(default_factory=list)
    interface: str | None = None
    attrs: dict = field(default_factory=dict)
    no_refine: bool = False
    tension_tok: object = None
    tension_node: object = None   # the TENSION expression's AST (for its parameter law)
    quantities: list = field(default_factory=list)  # named quantities/instances (name, tok)
    boundary: int | None = None   # BOUNDARY b: index into Declarations.boundaries
    boundary_tok: object = None


@dataclass(eq=False)
class FaceDecl:
    id: int
    edges: list                 # [(edge index, sign)]
    tok: object
    # SOAPFILM facet attributes (the string model reads and ignores them)
    tension: float = 1.0
    fixed: bool = False
    no_refine: bool = False
    cons: list = field(default_factory=list)
    color: object = None
    original: int | None = None   # the face of the file it was split from (its id)
    tension_node: object = None   # the TENSION expression's AST (for its parameter law)
    quantities: list = field(default_factory=list)  # named quantities/instances (name, sign, tok)


@dataclass(eq=False)
class BodyDecl:
    id: int
    faces: list                 # [(face index, sign)]
    tok: object
    volume: float | None = None
    pressure: float | None = None
    density: float = 0.0
    volconst: float = 0.0
    name: str | None = None
    lagrange_multiplier: float | None = None
    pressure_tok: object = None
    nodes: dict = field(default_factory=dict)   # "target"/"pressure"/"density" -> its AST


@dataclass(eq=False)
class Declarations:
    """Everything a datafile declares (see the module docstring)."""
    path: str
    overrides: dict                                   # parameter values given by the caller
    env: dict = field(default_factory=dict)           # PARAMETER name -> value
    param_toks: dict = field(default_factory=dict)    # PARAMETER name -> its token
    model: str = "string"                             # or "axisymmetric", "soapfilm"
    axisym_tok: object = None
    quadratic_tok: object = None                      # QUADRATIC
    element_tok: object = None                        # ELEMENT name (lisfem extension)
    arc_methods: dict = field(default_factory=dict)   # length/area_method_name tokens
    string_seen: bool = False
    space_dimension: int | None = None                # as declared (None: not declared)
    space_dimension_tok: object = None
    gravity: float = 1.0
    gravity_node: object = None                       # GRAVITY_CONSTANT's AST
    const_nodes: list = field(default_factory=list)   # every constant expression: (what, AST, tok)
    constraints: list = field(default_factory=list)   # ConstraintDecl
    constraint_ids: dict = field(default_factory=dict)
    boundaries: list = field(default_factory=list)    # BoundaryDecl
    boundary_ids: dict = field(default_factory=dict)
    attributes: dict = field(default_factory=lambda: {"vertex": {}, "edge": {}, "facet": {},
                                                      "body": {}})
    vertices: list = field(default_factory=list)      # VertexDecl
    vertex_ids: dict = field(default_factory=dict)
    edges: list = field(default_factory=list)         # EdgeDecl
    edge_ids: dict = field(default_factory=dict)
    faces: list = field(default_factory=list)         # FaceDecl
    face_ids: dict = field(default_factory=dict)
    bodies: list = field(default_factory=list)        # BodyDecl
    body_ids: dict = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    read_cmds: list = field(default_factory=list)
    quantities: dict = field(default_factory=dict)    # name -> QuantityDecl (fe.quantities)
    instances: dict = field(default_factory=dict)     # name -> MethodInstanceDecl
    integral_order_1d: int | None = None
    plane: tuple | None = None                        # 3D file: the two kept axes, e.g. (0, 2)
    xyz: list = field(default_factory=list)           # 3D file: each vertex's (x, y, z)
    soapfilm_tok: object = None                       # SOAPFILM / SURFACE_DIMENSION 2
    symmetric_content_tok: object = None              # SYMMETRIC_CONTENT
    dump: dict = field(default_factory=dict)          # a dump's header values (SOAPFILM)

    def error(self, message: str, tok) -> FeError:
        """An :class:`~lisfem.evolver.errors.FeError` at ``tok`` (its file, else this file's)."""
        from lisfem.evolver.errors import FeError
        return FeError(message, tok.path or self.path, tok.line, tok.col)
