"""solver.surface_driver's equiangulation rounds keep a converged level when the solve on its
flipped mesh fails (the pinned tilted drop at 20 deg, docs/forces.md): the rounds' logic with
the flips and the solves replaced by stand-ins (the real case takes minutes)."""

from types import SimpleNamespace

import lisfem.mesh.triangles as triangles
from lisfem.solver import surface_driver, surface_walls


def _state(converged, tag, nit=5):
    return SimpleNamespace(converged=converged, coords=tag, nu_b=(1.0,), nit=nit)


class _Mesh(SimpleNamespace):
    def with_vertices(self, coords):
        return _Mesh(tag=coords)


def _rounds(monkeypatch, outcomes, flips_per_round=3):
    """Run the rounds from a converged state; each solve returns the next of ``outcomes``."""
    calls = iter(outcomes)
    monkeypatch.setattr(triangles, "equiangulate",
                        lambda s: (_Mesh(tag=f"flipped {s.tag}", vertices=None), flips_per_round))

    def run(surface, x0, nu, **kw):
        conv = next(calls)
        return SimpleNamespace(surface=_Mesh(tag=surface.tag)), _state(conv, surface.tag, 7)

    monkeypatch.setattr(surface_walls, "run", run)
    prob = SimpleNamespace(surface=_Mesh(tag="plain"))
    return surface_driver._equiangulation_rounds(prob, _state(True, "solved"), None, None, [], 2)


def test_a_failed_solve_after_flips_keeps_the_converged_level(monkeypatch):
    prob, out, nit, flips = _rounds(monkeypatch, [True, False])
    assert out.converged and out.coords == "flipped solved"     # the first round's state
    assert flips == 3 and nit == 14                              # the undone round's counted


def test_a_failed_first_solve_is_still_flipped_and_solved_again(monkeypatch):
    monkeypatch.setattr(surface_driver, "EQUIANGULATION_ROUNDS", 2)
    calls = iter([False, False])
    monkeypatch.setattr(triangles, "equiangulate",
                        lambda s: (_Mesh(tag=f"flipped {s.tag}", vertices=None), 2))
    monkeypatch.setattr(surface_walls, "run",
                        lambda surface, x0, nu, **kw: (SimpleNamespace(surface=_Mesh(tag="f")),
                                                       _state(next(calls), "f")))
    prob = SimpleNamespace(surface=_Mesh(tag="plain"))
    _, out, nit, flips = surface_driver._equiangulation_rounds(
        prob, _state(False, "stalled"), None, None, [], 2)
    assert not out.converged and flips == 4 and nit == 10       # both rounds made, kept
