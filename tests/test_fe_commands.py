"""Command language: parsing into an AST and executing against a fake engine."""

import io
import os

import numpy as np
import pytest

from lisfem.evolver import FeError, execute, load_fe, parse_commands
from lisfem.evolver import commands as C

FILES = os.path.join(os.path.dirname(__file__), "fe_files")


class FakeEngine:
    def __init__(self):
        self.log = []
        self.targets = {"body1": 1.0}
        self.total_energy = 3.5

    def iterate(self, n):
        self.log.append(("g", n))

    def hessian(self):
        self.log.append(("hessian",))

    def hessian_seek(self, *a):
        self.log.append(("hessian_seek",) + a)

    def refine(self):
        self.log.append(("r",))

    def refine_long(self, length):
        self.log.append(("l", length))

    def delete_short(self, length):
        self.log.append(("t", length))

    def average(self):
        self.log.append(("V",))

    def volume(self, body):
        return 0.75

    def pressure(self, body):
        return -0.25

    def target(self, body):
        return self.targets[body]

    def set_target(self, body, value):
        self.targets[body] = value
        self.log.append(("set_target", body, value))


def run(text, model=None, engine=None):
    model = model or load_fe(os.path.join(FILES, "bubble.fe"))
    engine = engine or FakeEngine()
    out = io.StringIO()
    quit_ = execute(model, text, engine, out)
    return engine, out.getvalue(), quit_


def test_parse_tree_shapes():
    cmds = parse_commands("gogo := { r; {g 10; V;} 40 }\ng5; hessian_seek 0.5; "
                          "hessian_normal off\nset body[1] target 2*pi; quit")
    d, g, hs, tg, st, q = cmds
    assert isinstance(d, C.Define) and d.name == "gogo"
    inner = d.body.commands[1]
    assert isinstance(inner, C.Block) and inner.count.value == 40
    assert [c.name for c in inner.commands] == ["g", "V"]
    assert isinstance(g, C.Builtin) and g.name == "g" and g.arg.value == 5
    assert hs.name == "hessian_seek" and hs.arg.value == 0.5
    assert isinstance(tg, C.Toggle) and tg.name == "hessian_normal" and tg.state is False
    assert isinstance(st, C.SetAttr) and st.attr == "target"
    assert isinstance(q, C.Builtin) and q.name == "quit"
    assert (g.line, g.col) == (2, 1) and (q.line, q.col) == (3, 26)


def test_repetition_and_user_commands():
    eng, _, _ = run("gogo := { g 2; V } ; gogo 3; { r } 2; V 2; u; g")
    assert eng.log == [("g", 2), ("V",)] * 3 + [("r",), ("r",), ("V",), ("V",), ("g", 1)]


def test_user_command_from_the_datafile_read_section():
    m = load_fe(os.path.join(FILES, "bubble.fe"))
    eng, _, _ = run("gogo; hessian", model=m)
    assert eng.log == [("r",), ("g", 20), ("r",), ("g", 20), ("r",), ("g", 50),
                       ("hessian",), ("hessian",), ("hessian",)]


def test_print_printf_and_v():
    eng, out, _ = run('print total_energy; print body[1].volume * 2; '
                      'printf "E=%g P=%8.4f n=%d %s%%\\n", total_energy, body[1].pressure, 7.0, '
                      '"ok"\nprint "hello"; v')
    lines = out.splitlines()
    assert lines[0] == "%20s" % "3.5"
    assert lines[1] == "%20s" % "1.5"
    assert lines[2] == "E=3.5 P= -0.2500 n=7 ok%"
    assert lines[3] == "hello"
    assert lines[4].startswith("Body") and lines[5].split() == ["1", "1", "0.75", "-0.25"]


def test_set_target_assignment_and_if():
    eng, out, _ = run("vv := 2; vv += 1; set body[1] target vv*2\n"
                      "if body[1].target > 5 then print 1 else print 0")
    assert eng.targets["body1"] == 6.0
    assert out.split() == ["1"]
    eng, out, _ = run("body[1].target := 0.5; print body[1].target")
    assert out.split() == ["0.5"]


def test_quit_stops_execution():
    eng, _, q = run("g 1; q; g 2")
    assert q is True and eng.log == [("g", 1)]


def test_unsupported_command_errors_only_when_run():
    cmds = parse_commands("later := { foreach vertex vv do { print vv.x } }\ng 1\n"
                          "refine edge where on_constraint 1")
    assert isinstance(cmds[2], C.Unsupported) and cmds[2].name == "refine"
    with pytest.raises(FeError) as exc:
        run("later := { foreach vertex vv do print vv.x }\ng 1\nlater")
    e = exc.value
    assert "'foreach' is not supported" in e.message and (e.line, e.column) == (1, 12)
    eng = FakeEngine()
    with pytest.raises(FeError, match=r"<commands>:2:1: command 'refine' is not supported"):
        run("g 3\nrefine edge where on_constraint 1", engine=eng)
    assert eng.log == [("g", 3)]


def test_unsupported_in_datafile_read_section_reports_the_file(tmp_path):
    p = tmp_path / "f.fe"
    p.write_text(open(os.path.join(FILES, "bubble.fe")).read() + "\nhist := { histogram }\n")
    m = load_fe(str(p))
    with pytest.raises(FeError) as exc:
        execute(m, "hist", FakeEngine(), io.StringIO())
    assert exc.value.path == str(p) and "'histogram'" in exc.value.message


def test_command_errors():
    with pytest.raises(FeError, match="unknown command 'nosuch'"):
        run("nosuch")
    with pytest.raises(FeError, match=r"body\[4\] does not exist"):
        run("print body[4].volume")
    with pytest.raises(FeError, match="unknown name 'wibble'"):
        run("print wibble")
    with pytest.raises(FeError, match="'}' to close"):
        parse_commands("{ g 10; V")
    with pytest.raises(FeError, match="needs a length"):
        run("t")
    with pytest.raises(FeError, match="needs more values"):
        run('printf "%g %g", 1')


def test_toggle_is_passed_to_engine_if_it_wants():
    class E(FakeEngine):
        def toggle(self, name, state):
            self.log.append(("toggle", name, state))
    eng, _, _ = run("hessian_quiet on; conj_grad off; check_increase", engine=E())
    assert eng.log == [("toggle", "hessian_quiet", True), ("toggle", "conj_grad", False),
                       ("toggle", "check_increase", True)]


def test_l_t_hessian_seek_arguments():
    eng, _, _ = run("l 0.2; t 0.01*2; hessian_seek; hessian_seek 3")
    assert eng.log == [("l", 0.2), ("t", 0.02), ("hessian_seek",), ("hessian_seek", 3.0)]


# --- the command path of ``lisfem run``: safeguarded steps and the final-state verdict ------

SESSILE = os.path.join(FILES, "sessile2d.fe")

#: Surface Evolver 2.70a on tests/fe_files/sessile2d.fe, ``r; g 200; hessian`` then
#: ``printf "E %.17g\n", total_energy`` (``evolver sessile2d.fe`` with those commands on
#: stdin): its default hessian moves vertices only along the normal (hessian_normal on), so it
#: stops on a tangentially unrelaxed state; its own later steps lower the energy further
#: (``r; g 3000``: 1.96690485920173)
SE_DEFAULT_HESSIAN = 1.96735209862555
#: the same with ``hessian_normal off; r; g 200`` and six ``hessian``: SE's Newton on every
#: coordinate, i.e. the discrete minimum on 16 edges (pressure 0.62606507498471864)
SE_FULL_NEWTON = 1.9668414402411352


def _regular_arc(n=16, area=np.pi / 2, theta=np.pi / 3):
    """The discrete minimum of sessile2d.fe on ``n`` edges, independently of lisfem: the
    regular ``n``-gon inscribed in a circular arc of half-angle t, radius R(t) set by the area
    R^2 (n sin(2t/n) - sin 2t) / 2 = area; E = 2nR sin(t/n) - cos(theta) 2R sin t minimised over
    t; the pressure is dE/dA at fixed t: (dE/dR) / (dA/dR)."""
    from scipy.optimize import minimize_scalar
    c = np.cos(theta)

    def R(t):
        return np.sqrt(2 * area / (n * np.sin(2 * t / n) - np.sin(2 * t)))

    def E(t):
        return 2 * n * R(t) * np.sin(t / n) - c * 2 * R(t) * np.sin(t)

    t = minimize_scalar(E, bounds=(0.5, 3.0), method="bounded", options=dict(xatol=1e-12)).x
    P = (2 * n * np.sin(t / n) - 2 * c * np.sin(t)) / (R(t) * (n * np.sin(2 * t / n)
                                                               - np.sin(2 * t)))
    return E(t), P


def _json(path):
    import json
    data = json.loads(open(path).read())
    return data["energy"], data["bodies"]["body1"]["pressure"]


@pytest.mark.slow
def test_commands_from_the_start_reach_the_discrete_minimum(tmp_path):
    # issue 31: "r; g 200; hessian" used to stop at residual 1.29 (energy 1.9707042) and exit 0
    from helpers import run_cli
    out = tmp_path / "r.json"
    code, text, err = run_cli(["run", SESSILE, "--commands", "r; g 200; hessian", "-q",
                               "--json", str(out)])
    assert code == 0, err
    energy, pressure = _json(out)
    e_exact, p_exact = _regular_arc()
    # lisfem - exact, measured: energy 2e-15 relative (up to 2.1e-14 with --perturb=1e-13,
    # seeds 1, 5, 9), pressure 3e-16 (1e-15); the tolerances are 1e-13, clear of round-off
    assert energy == pytest.approx(e_exact, rel=1e-13)
    assert pressure == pytest.approx(p_exact, rel=1e-13)
    assert energy == pytest.approx(SE_FULL_NEWTON, rel=1e-13)     # SE's every-coordinate Newton
    # below SE's default (normal-only) hessian, which is not an equilibrium of the discrete
    # problem: 2.6e-4 relative
    assert energy < SE_DEFAULT_HESSIAN * (1 - 1e-4)
    # g 20 is enough from the same start (it used to stop at residual 0.31 and exit 0)
    code, _, err = run_cli(["run", SESSILE, "--commands", "r; g 20", "-q", "--json", str(out)])
    assert code == 0, err
    assert _json(out)[0] == pytest.approx(e_exact, rel=1e-13)


@pytest.mark.parametrize("commands, why", [
    ("r; g 2", "the last solve (g 2) did not converge: maximum number of Newton iterations"),
    ("g 20; r", "the state changed (r) after the last solve (g 20)"),
    ("gogo; V", "the state changed (V) after the last solve (hessian)"),
    ("v", "no solve ran"),
])
def test_a_script_that_ends_off_equilibrium_exits_3_even_quiet(commands, why, tmp_path):
    import json
    from helpers import run_cli
    out = tmp_path / "r.json"
    code, text, err = run_cli(["run", SESSILE, "--commands", commands, "-q", "--json",
                               str(out)])
    assert code == 3
    assert f"lisfem: {SESSILE}: not converged: " in err and why in err
    assert "energy" not in text                    # -q: no summary, only what the script prints
    data = json.loads(out.read_text())             # written, and not claiming convergence
    assert data.get("success", False) is False
    if "changed" in why:
        assert data["status"] == 6 and why in data["message"]


def test_a_read_section_that_quits_off_equilibrium_exits_3(tmp_path):
    from helpers import run_cli
    fe = tmp_path / "quits.fe"
    fe.write_text(open(SESSILE).read() + "\nr\ng 2\nquit\n")
    code, _, err = run_cli(["run", str(fe), "-q"])
    assert code == 3 and "the last solve (g 2) did not converge" in err
    fe.write_text(open(SESSILE).read() + "\nr\ng 20\nquit\n")
    code, _, err = run_cli(["run", str(fe), "-q"])
    assert code == 0, err


def test_engine_names_why_a_state_is_not_an_equilibrium():
    from lisfem.evolver.engine import Engine
    model = load_fe(SESSILE)
    eng = Engine(model.scene)
    assert "no solve ran" in eng.not_equilibrium()
    eng.refine()
    assert eng.not_equilibrium() == "no solve ran (g, hessian or hessian_seek) after r"
    eng.hessian()
    assert "the last solve (hessian) did not converge" in eng.not_equilibrium()
    eng.iterate(20)
    assert eng.not_equilibrium() is None and eng.solution.success
    eng.set_target("body1", 1.6)
    assert eng.not_equilibrium() == "the state changed (a new target of body1) after the " \
                                    "last solve (g 20)"


@pytest.mark.evolver
def test_surface_evolver_reference_numbers_are_reproducible():
    from helpers import evolver_numbers
    show = '\nprintf "E %.17g\\n", total_energy'
    assert evolver_numbers(SESSILE, "r; g 200; hessian" + show) == [
        pytest.approx(SE_DEFAULT_HESSIAN, rel=1e-13)]
    assert evolver_numbers(SESSILE, "hessian_normal off; r; g 200; "
                           + "hessian; " * 6 + show) == [pytest.approx(SE_FULL_NEWTON,
                                                                       rel=1e-13)]


def test_vtk_writer_package_checked_before_the_solve(tmp_path, monkeypatch):
    # --vtk out.xdmf needs h5py (meshio imports it only when writing): refused before loading
    import importlib.util
    from helpers import run_cli
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "h5py" else real(name, *a))
    out = tmp_path / "out.xdmf"
    code, text, err = run_cli(["run", SESSILE, "--vtk", str(out)])
    assert code == 2 and text == ""              # an output-option error: nothing solved
    assert "needs h5py" in err and "lisfem[xdmf]" in err and str(out) in err
    assert not out.exists()
    code, text, err = run_cli(["run", SESSILE, "--vtk", str(tmp_path / "out.vtu"),
                               "--commands", "r; g 20", "-q"])
    assert code == 0, err
    assert (tmp_path / "out.vtu").exists()
