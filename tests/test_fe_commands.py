"""Command language: parsing into an AST and executing against a fake engine."""

import io
import os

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
