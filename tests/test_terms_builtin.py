"""The built-in terms (line tension, gravity, bodies, point terms, level sets) as terms of the
protocol of lisfem.model.terms: coefficients, compatibility, blending, carrying, and the one Physics
list that holds them."""

from dataclasses import replace

import numpy as np
import pytest

from lisfem.exact import catalogue
from lisfem.model import integrals
from lisfem.mesh.resampling import refine, resample
from lisfem.mesh.operations import delete_short
from lisfem.model.builtin_terms import Gravity, LineTension
from lisfem.model.scene import axis_x0, coordinate_x, disc_area, substrate_y0
from lisfem.model.builtin_terms import Body, LevelSet, PointTerm, PointTermPair
from lisfem.model.terms import ORDER, Physics


def _drop(**kw):
    return catalogue.sessile_drop("string", theta_young=1.0, resolution=8, **kw)


def _two_tensions(scene):
    """The drop with two tensions on its one interface (so no per-interface view)."""
    t = np.array(scene.tensions)
    t[0] = 1.5
    return replace(scene, tensions=t)


# --- Physics lists every term, in the documented order ----------------------------------------

def test_physics_lists_the_builtin_terms_in_order():
    s = _drop(gravity=0.5)
    terms = s.physics().terms
    kinds = [t.storage for t in terms]
    assert kinds == sorted(kinds, key=ORDER.index)               # grouped, in ORDER
    assert isinstance(terms[0], LineTension) and isinstance(terms[1], Gravity)
    assert [t.name for t in terms[2:]] == ([b.name for b in s.bodies]
                                           + [p.name for p in s.point_terms]
                                           + [c.name for c in s.constraints])
    assert terms[1].g == 0.5 and terms[0].per_interface == {"surface": 1.0}


def test_coefficient_round_trip_through_every_term():
    """Each address a term lists reads back through with_coefficient, and a changed value is
    where the scene's storage keeps it."""
    s = _drop(gravity=0.5)
    phys = s.physics()
    for term in phys.terms:
        for address, value in term.coefficients().items():
            again = term.with_coefficient(address, value)
            assert again.coefficients() == term.coefficients(), address
    new = s.with_physics(phys.with_coefficients({"tension/surface": 2.0, "gravity": 3.0,
                                                 "density/drop": 0.25, "target/drop": 1.5,
                                                 "weights/wetting": -0.1}))
    assert np.all(new.tensions == 2.0) and new.gravity == 3.0
    assert (new.bodies[0].density, new.bodies[0].target) == (0.25, 1.5)
    assert new.point_terms[0].weights == (-0.1,)
    with pytest.raises(KeyError, match="no coefficient 'pressure/drop'"):
        phys.with_coefficients({"pressure/drop": 1.0})        # a volume, not a pressure body
    with pytest.raises(KeyError):
        LevelSet("wall", substrate_y0).with_coefficient("target/wall", 1.0)


def test_line_tension_per_edge_coefficient_sets_the_whole_interface():
    lt = LineTension.of(_two_tensions(_drop()))
    assert lt.per_interface is None
    assert lt.coefficients()["tension/surface"][:2] == (1.5, 1.0)
    assert np.all(lt.with_coefficient("tension/surface", 0.7).per_edge == 0.7)


# --- blending: the ends and a midpoint against hand values -------------------------------------

def test_line_tension_and_gravity_blend():
    a, b = LineTension({"wg": 1.0, "ow": 0.4}), LineTension({"wg": 2.0, "ow": 0.8})
    assert a.blend(b, 0.0).per_interface == {"wg": 1.0, "ow": 0.4}
    assert a.blend(b, 0.25).per_interface == pytest.approx({"wg": 1.25, "ow": 0.5}, rel=1e-15)
    assert a.blend(b, 1.0) is b
    pa = LineTension(None, ("s",), np.array([1.0, 3.0]), np.zeros(2, int))
    pb = replace(pa, per_edge=np.array([2.0, 1.0]))
    assert pa.blend(pb, 0.5).per_edge == pytest.approx([1.5, 2.0], rel=1e-15)
    assert Gravity(1.0).blend(Gravity(3.0), 0.75).g == pytest.approx(2.5, rel=1e-15)


def test_body_blend_is_geometric_in_the_target():
    b0 = Body("drop", (0,), (1,), target=1.0, density=1.0)
    b1 = Body("drop", (0,), (1,), target=4.0, density=3.0)
    mid = b0.blend(b1, 0.5)
    assert mid.target == pytest.approx(2.0, rel=1e-15)           # sqrt(1 * 4)
    assert mid.density == pytest.approx(2.0, rel=1e-15)          # linear
    assert b0.blend(b1, 0.0).target == 1.0 and b0.blend(b1, 1.0).target == 4.0
    p0, p1 = replace(b0, pressure=1.0), replace(b1, pressure=2.0)
    assert p0.blend(p1, 0.5).pressure == pytest.approx(1.5, rel=1e-15)


def test_point_term_blend_one_function_and_two():
    p0 = PointTerm("w", (3,), (-0.2,), coordinate_x)
    p1 = PointTerm("w", (3,), (-0.6,), coordinate_x)
    mid = p0.blend(p1, 0.25)
    assert isinstance(mid, PointTerm) and mid.weights == pytest.approx((-0.3,), rel=1e-15)
    q1 = PointTerm("w", (3,), (-0.6,), disc_area)
    pair = p0.blend(q1, 0.25)
    assert isinstance(pair, PointTermPair) and pair.name == "w"
    assert pair.first.func is coordinate_x and pair.second.func is disc_area
    assert pair.first.weights == pytest.approx((-0.15,), rel=1e-15)
    assert pair.second.weights == pytest.approx((-0.15,), rel=1e-15)
    assert p0.blend(q1, 1.0) is q1


def test_a_blended_pair_is_stored_as_two_terms_whose_energy_is_the_blend():
    s = _drop()
    p1 = replace(s.point_terms[0], func=disc_area, weights=(-0.3,))
    end = replace(s, point_terms=(p1,))
    half = s.with_physics(s.physics().blend(end.physics(), 0.5))
    assert [p.func for p in half.point_terms] == [coordinate_x, disc_area]
    x = s.vertices[s.point_terms[0].vertices[0], 0]
    want = 0.5 * s.point_terms[0].weights[0] * x + 0.5 * (-0.3) * np.pi * x * x
    got = sum(p.energy(half) for p in half.point_terms)
    assert got == pytest.approx(want, rel=1e-14)


# --- compatible(): the reasons ----------------------------------------------------------------

def test_compatible_gives_the_reason():
    s = replace(_drop(), laws={})
    phys = s.physics()
    assert phys.mismatch(phys) is None
    several = _two_tensions(s).physics()
    assert phys.mismatch(several) == "an interface has several tensions at one end only"
    assert LineTension({"a": 1.0}).compatible(LineTension({"b": 1.0})) == \
        "the interfaces with edges differ"
    pressed = replace(s, bodies=(replace(s.bodies[0], pressure=1.0),))
    assert phys.mismatch(pressed.physics()) == "a body has a prescribed pressure at one end only"
    renamed = replace(s, bodies=(replace(s.bodies[0], name="other"),), point_terms=())
    assert phys.mismatch(renamed.physics()) == "bodies differ"
    more = replace(s, point_terms=(replace(s.point_terms[0], vertices=(7, 8), weights=(1, 1)),))
    assert phys.mismatch(more.physics()) == "point terms differ"
    c0 = PointTerm("c", (1,), (1.0,), coordinate_x, target=0.5)
    assert c0.compatible(replace(c0, func=disc_area)) == \
        "a constraint point term changes its function"
    assert replace(c0, target=None).compatible(c0) == "point terms differ"
    levels = replace(s, constraints=s.constraints[:2] + (LevelSet("other", axis_x0),),
                     vertex_constraints=tuple(tuple(c for c in cs if c < 2)
                                              for cs in s.vertex_constraints))
    assert phys.mismatch(levels.physics()) == "constraints differ"


def test_only_targets_differ():
    s = _drop()
    phys = s.physics()
    assert phys.only_targets_differ(s.with_targets({"drop": 2.0}).physics())
    assert not phys.only_targets_differ(s.with_parameters(theta_young=1.2).physics())
    dense = replace(s, bodies=(replace(s.bodies[0], density=5.0),))
    assert phys.only_targets_differ(dense.physics())              # no gravity: no effect
    g = replace(s, gravity=1.0)
    assert not g.physics().only_targets_differ(replace(dense, gravity=1.0).physics())
    assert not phys.only_targets_differ(g.physics())


def test_level_sets_are_not_blended():
    a, b = LevelSet("s", substrate_y0), LevelSet("s", substrate_y0, side=1)
    assert a.coefficient_names == () and not a.global_constraint
    assert a.same_as(LevelSet("t", substrate_y0)) and not a.same_as(b)
    assert a.blend(b, 0.3) is b
    s = _drop()
    flipped = replace(s, constraints=tuple(replace(c, side=0) for c in s.constraints))
    assert not s.physics().same_constraints(flipped.physics())


# --- carry: through refinement and deletion ---------------------------------------------------

def test_point_terms_and_bodies_are_carried_through_mesh_operations():
    s = _drop()
    fine = refine(s)
    assert fine.n_edges == 2 * s.n_edges
    assert fine.point_terms[0].vertices == (fine.landmarks["contact"],)
    x = fine.vertices[fine.landmarks["contact"]]
    assert fine.point_terms[0].value(fine) == pytest.approx(
        s.point_terms[0].weights[0] * x[0], rel=1e-15)
    assert s.physics().mismatch(fine.physics()) is None           # by interface: mesh-free
    b = Body("b", (0, 1, 2), (1, -1, 1), target=1.0)
    assert b.carry(None, np.array([-1, 0, 1])).edges == (0, 1)
    assert b.carry(None, np.array([-1, 0, 1])).signs == (-1, 1)
    assert b.carry([5, 6]) is b                                    # no edge map: unchanged
    short = delete_short(resample(s, [16]), 0.13)
    assert short.n_edges < 16
    body = short.bodies[0]
    assert sorted(body.edges) == list(range(short.n_edges))
    pts = short.vertices[short.edges[:, 0]], short.vertices[short.edges[:, 1]]
    area = -0.5 * np.sum((pts[1][:, 0] - pts[0][:, 0]) * (pts[1][:, 1] + pts[0][:, 1]))
    assert integrals.body_volumes(short)["drop"] == pytest.approx(abs(area), rel=1e-13)


# --- the NumPy values agree with the compiled kernels ----------------------------------------

def test_numpy_energy_of_the_terms_matches_the_solver():
    import lisfem
    s = replace(_drop(gravity=0.8), bodies=(replace(_drop().bodies[0], density=1.3),))
    sol = lisfem.minimize(s)
    assert sol.success
    e = integrals.energy(sol.scene)
    parts = sum(t.energy(sol.scene) for t in sol.scene.physics().terms)
    assert e == pytest.approx(sol.energy, rel=1e-13) and parts == pytest.approx(e, rel=1e-14)
    assert integrals.body_volumes(sol.scene)["drop"] == pytest.approx(s.bodies[0].target,
                                                                      rel=1e-9)


def test_physics_is_the_one_list_continuation_uses():
    """A term kind the physics does not know about cannot slip through: every term of a
    scene is in physics().terms, and a round trip rebuilds the same storage."""
    s = _drop(gravity=0.5)
    again = s.with_physics(s.physics())
    for name in ("tensions",):
        assert np.array_equal(getattr(again, name), getattr(s, name))
    assert again.gravity == s.gravity
    for field in ("bodies", "point_terms", "constraints", "terms"):
        assert len(getattr(again, field)) == len(getattr(s, field))
    assert isinstance(s.physics(), Physics)


def test_a_path_needs_the_same_mesh_indices_in_every_term():
    from lisfem.solver.continuation import scene_path
    s = _drop()
    flipped = replace(s, bodies=(replace(s.bodies[0], signs=tuple(-x for x in s.bodies[0].signs)),))
    with pytest.raises(ValueError, match="bodies differ"):
        scene_path(s, flipped)
    moved = replace(s, point_terms=(replace(s.point_terms[0], vertices=(7,)),))
    with pytest.raises(ValueError, match="point terms differ"):
        scene_path(s, moved)
    half = scene_path(s, s.with_parameters(theta_young=1.4))(0.5)
    assert half.point_terms[0].weights[0] == pytest.approx(
        -0.5 * (np.cos(1.0) + np.cos(1.4)), rel=1e-14)
