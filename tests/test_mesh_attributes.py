"""Per-edge and per-vertex Scene fields are carried by every mesh operation (one stack)."""

import io

import numpy as np
import pytest

import lisfem
import lisfem.evolver
from lisfem import mesh
from lisfem.evolver import engine
from lisfem.model.scene import Scene
from lisfem.model.builtin_terms import Body, LevelSet


def above(x, y):
    return y + 10.0          # a wall that is never reached


def halves(n=16):
    """A unit circle whose upper edges carry a wall, an attribute and a colour 1, the lower ones
    colour 2: the edge fields are a function of where an edge lies, so any operation's output
    can be checked edge by edge."""
    t = 2 * np.pi * np.arange(n) / n
    V = np.c_[np.cos(t), np.sin(t)]
    E = np.c_[np.arange(n), (np.arange(n) + 1) % n]
    upper = np.arange(n) < n // 2
    return Scene(model="string", vertices=V, edges=E, tensions=1.0, fixed=np.zeros(n, bool),
                 vertex_constraints=[()] * n, constraints=(LevelSet("above", above, side=1),),
                 bodies=(Body("b", tuple(range(n)), (1,) * n, np.pi),),
                 edge_constraints=[(0,) if u else () for u in upper],
                 edge_attributes={"color": [(1.0,) if u else (2.0,) for u in upper]},
                 vertex_attributes={"tag": [(float(i),) for i in range(n)]})


def check_edges(sc):
    V, E = sc.vertices, sc.edges
    up = V[E, 1].mean(axis=1) > 0
    assert sc.edge_constraints == tuple((0,) if u else () for u in up)
    assert sc.edge_attributes["color"] == tuple((1.0,) if u else (2.0,) for u in up)
    assert len(sc.edge_fixed) == len(sc.edge_no_refine) == sc.n_edges
    assert len(sc.vertex_attributes["tag"]) == sc.n_vertices


def check_kept_vertices(old, new):
    """A vertex of ``new`` at the place of a vertex of ``old`` keeps its tag; others have ()."""
    tags = {tuple(p): t for p, t in zip(old.vertices, old.vertex_attributes["tag"])}
    for p, t in zip(new.vertices, new.vertex_attributes["tag"]):
        assert t == tags.get(tuple(p), ())


OPS = {
    "refine": lambda s: mesh.refine(s),
    "refine_counts": lambda s: mesh.refine(s, [c + 3 for c in mesh.chain_edge_counts(s)]),
    "refine_long": lambda s: mesh.refine_long(s, 0.3),
    "split_edges": lambda s: mesh.split_edges(s),
    "delete_short": lambda s: mesh.delete_short(mesh.split_edges(s, np.arange(s.n_edges) % 3 == 0),
                                                0.3),
    "coarsen": lambda s: mesh.coarsen(s, 2),
    "resample": lambda s: mesh.resample(s, [3] * len(mesh.chains(s))),
    "redistribute": lambda s: mesh.redistribute(s),
    "redistribute_counts": lambda s: mesh.redistribute(s, [5] * len(mesh.chains(s))),
    "average": lambda s: mesh.average_vertices(s),
}


@pytest.mark.parametrize("op", sorted(OPS))
def test_every_mesh_operation_carries_the_edge_and_vertex_fields(op):
    s = halves()
    check_edges(s)
    assert len(mesh.chains(s)) == 2          # the chains break where the edge fields change
    out = OPS[op](s)
    check_edges(out)
    if op in ("refine", "refine_counts", "refine_long", "split_edges", "delete_short",
              "coarsen"):
        check_kept_vertices(s, out)          # these do not move the vertices they keep
    if op in ("redistribute", "average"):    # the same vertices, moved: the tags stay
        assert sorted(out.vertex_attributes["tag"]) == sorted(s.vertex_attributes["tag"])
    if op in ("refine", "refine_long", "split_edges"):
        assert out.n_vertices > s.n_vertices
    if op in ("coarsen", "resample"):
        assert out.n_vertices < s.n_vertices


def test_split_inherits_the_edge_constraints_and_fixed_flag():
    s = halves()
    s = Scene(**{**s.__dict__, "edge_fixed": np.arange(16) == 3,
                 "edge_no_refine": np.arange(16) == 12})
    out = mesh.split_edges(s)
    assert out.n_edges == 2 * 16 - 1                     # the NO_REFINE edge is not split
    new = np.arange(s.n_vertices, out.n_vertices)
    split = [e for e in range(16) if e != 12]
    for v, e in zip(new, split):
        assert out.vertex_constraints[v] == s.edge_constraints[e]
        assert out.fixed[v] == (e == 3)
        assert out.vertex_attributes["tag"][v] == ()
    # index-stable: old vertices and edge tails unchanged, the head halves appended
    np.testing.assert_array_equal(out.vertices[:16], s.vertices)
    np.testing.assert_array_equal(out.edges[:16, 0], s.edges[:, 0])
    assert tuple(out.edge_fixed) == tuple(s.edge_fixed) + tuple(s.edge_fixed[split])


def test_fixed_edge_split_point_is_the_chord_midpoint():
    s = halves()
    s = Scene(**{**s.__dict__, "edge_fixed": np.ones(16, bool)})
    out = mesh.split_edges(s)
    np.testing.assert_allclose(out.vertices[16:], s.vertices[s.edges].mean(axis=1), atol=1e-15)
    assert out.fixed[16:].all()


def test_se_commands_run_on_the_mesh_stack():
    """r, l, t, V of the command language are the mesh stack's operations."""
    s = halves()
    eng = engine.Engine(s)
    for cmd, op in (("r", mesh.split_edges), ("l 0.15", lambda x: mesh.refine_long(x, 0.15)),
                    ("t 0.12", lambda x: mesh.delete_short(x, 0.12)),
                    ("V", mesh.average_vertices)):
        before = eng.scene
        lisfem.evolver.execute(lisfem.evolver.load_fe(_FE), cmd, eng, io.StringIO())
        want = op(before)
        np.testing.assert_array_equal(eng.scene.vertices, want.vertices)
        np.testing.assert_array_equal(eng.scene.edges, want.edges)
        assert eng.scene.edge_constraints == want.edge_constraints
        assert eng.scene.vertex_attributes == want.vertex_attributes
        check_edges(eng.scene)


_FE = """STRING
SPACE_DIMENSION 2
vertices
1 0 0
2 1 0
edges
1 1 2
"""


def test_the_second_stack_is_gone():
    for name in ("split_edges", "delete_short_edges", "average_vertices", "remap_edge_meta",
                 "edge_meta", "EDGE_META", "project", "_plain_vertices"):
        assert not hasattr(engine, name), name
    for name in ("_signed_curvature", "_arc_midpoint"):
        assert not hasattr(mesh, name), name
    # mesh operations live in lisfem.mesh only (the public namespace holds the verbs and types)
    assert mesh.delete_short and mesh.refine_long
    assert not hasattr(lisfem, "delete_short") and not hasattr(lisfem, "refine_long")


def test_scene_checks_the_edge_fields():
    s = halves()
    with pytest.raises(ValueError, match="edge_fixed must have one entry per edge"):
        Scene(**{**s.__dict__, "edge_fixed": np.zeros(3, bool)})
    with pytest.raises(ValueError, match="edge 0 refers to constraint 5"):
        Scene(**{**s.__dict__, "edge_constraints": [(5,)] + [()] * 15})
    with pytest.raises(ValueError, match="vertex attribute 'tag'"):
        Scene(**{**s.__dict__, "vertex_attributes": {"tag": [()]}})
