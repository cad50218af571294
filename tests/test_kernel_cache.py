"""The on-disk kernel cache (lisfem.runtime.kernels.Kernel): a loaded executable gives the numbers a fresh
compilation gives, a damaged entry is compiled again, and no cache directory means no files; the folder
is lisfem's own (library callers get it too, JAX's configuration untouched) and can be cleared."""

import os

import numpy as np
import pytest

import lisfem
from lisfem.runtime import kernels as _jax
from lisfem.runtime.kernels import Kernel, jax, jnp
from lisfem.assembly.problem import Problem



def _last_json(script, *args, env, path=()):
    """Run ``script`` in a fresh Python with ``env``, assert it exits 0, and return the JSON
    object its last stdout line holds (the runners below print one)."""
    import json
    from helpers import run_python

    p = run_python(str(script), *args, env=env, path=path)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])

def _f(q):
    return jnp.sin(q[:, 0]) * q[:, 1], jnp.sqrt(q[:, 0] ** 2 + q[:, 1] ** 2)


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.delenv("LISFEM_KERNEL_CACHE", raising=False)
    monkeypatch.setenv("LISFEM_KERNEL_CACHE_DIR", str(tmp_path / "lisfem-kernels"))
    return tmp_path / "lisfem-kernels"


def test_loaded_kernel_matches_compiled_one_bitwise(cache_dir):
    q = np.random.default_rng(1).random((64, 2))
    k1 = Kernel(_f, key=("test", "f"))
    a = k1(q)
    assert len(os.listdir(cache_dir)) == 1
    loaded = _jax.stats.loaded
    k2 = Kernel(_f, key=("test", "f"))          # a new process would build it like this
    b = k2(q)
    assert _jax.stats.loaded == loaded + 1
    ref = jax.jit(_f)(q)
    for x, y, z in zip(a, b, ref):
        assert np.array_equal(np.asarray(x), np.asarray(y))
        assert np.array_equal(np.asarray(x), np.asarray(z))


def test_damaged_entry_is_compiled_again(cache_dir):
    q = np.random.default_rng(2).random((64, 2))
    Kernel(_f, key=("test", "damaged"))(q)
    (path,) = list(cache_dir.iterdir())
    path.write_bytes(b"not an executable")
    compiled = _jax.stats.compiled
    out = Kernel(_f, key=("test", "damaged"))(q)
    assert _jax.stats.compiled == compiled + 1
    assert np.allclose(np.asarray(out[1]), np.hypot(q[:, 0], q[:, 1]), rtol=1e-15, atol=0)
    assert path.read_bytes() != b"not an executable"     # rewritten


def test_no_cache_directory_writes_nothing(tmp_path, monkeypatch):
    """``LISFEM_KERNEL_CACHE=0`` wins over every folder variable: nothing is written anywhere."""
    monkeypatch.setenv("LISFEM_KERNEL_CACHE", "0")
    monkeypatch.setenv("LISFEM_KERNEL_CACHE_DIR", str(tmp_path / "k"))
    monkeypatch.setenv("LISFEM_CACHE_DIR", str(tmp_path / "c"))
    assert _jax.kernel_cache_dir() is None
    compiled = _jax.stats.compiled
    Kernel(_f, key=("test", "nodir"))(np.ones((64, 2)))
    assert _jax.stats.compiled == compiled + 1
    assert list(tmp_path.iterdir()) == []


def test_other_dtype_still_evaluates():
    k = Kernel(_f, key=None)
    k(np.ones((64, 2)))
    out = k(np.ones((64, 2), dtype=np.float32))
    assert np.asarray(out[1]).shape == (64,)


def test_problem_values_do_not_depend_on_the_kernel_batch():
    """Kernels run on at least 1024 rows; the NumPy side keeps its own padding."""
    d = np.radians
    s = lisfem.lis_droplet(theta_o=d(40), theta_w=d(160), theta_g=d(160), theta_ow_cb=d(15),
                           theta_og_cb=d(15), droplet_volume=1.0, oil_volume=2e-3,
                           resolution=8)
    prob = Problem(s)
    assert prob.nk >= 1024 and prob.ne_pad == 64
    e, v, c = prob.values(np.asarray(s.vertices))
    lin = prob.linearize(np.asarray(s.vertices), np.zeros(len(v)), np.zeros(prob.m))
    assert np.isclose(e, lin.energy, rtol=0, atol=1e-14)
    assert np.allclose(v, lin.volumes, rtol=0, atol=1e-15)


# --- the key covers every source file of the package ---------------------------------------

_RUNNER = """\
import json, sys
import numpy as np
import lisfem
from lisfem.runtime import kernels as _jax
from lisfem.cli import main
code = main(sys.argv[1:])
print(json.dumps(dict(code=code, compiled=_jax.stats.compiled, loaded=_jax.stats.loaded,
                      package=lisfem.__file__)))
"""


def _sessile_exact(tension):
    """The continuum half-scene energy of datafiles/sessile_drop_2d.fe with ``tension`` on the
    free surface (wetting energy -0.5 x unchanged): Young's angle t = acos(0.5 / tension), the
    arc R^2 (t - sin t cos t) = 1, energy tension * sqrt(t - sin t cos t)."""
    import math
    t = math.acos(0.5 / tension)
    return tension * math.sqrt(t - math.sin(t) * math.cos(t))


@pytest.mark.slow
def test_edit_anywhere_in_the_package_recompiles_the_kernels(tmp_path):
    """The 1.001 edit of ``LineTension.element_value`` (lisfem/model/builtin_terms.py, a module the
    kernel's trace reaches) in a copy of the package: with the disk cache on, the next process
    compiles again and reports the new energy, not the one of the cached kernel."""
    import json
    import shutil
    from helpers import ROOT

    shutil.copytree(ROOT / "lisfem", tmp_path / "lisfem",
                    ignore=shutil.ignore_patterns("__pycache__"))
    runner = tmp_path / "runner.py"    # its folder comes first on sys.path: the copy is imported
    runner.write_text(_RUNNER)
    out = tmp_path / "out.json"
    env = dict(LISFEM_CACHE_DIR=str(tmp_path / "cache"), LISFEM_KERNEL_CACHE="1",
               LISFEM_KERNEL_CACHE_DIR=str(tmp_path / "kernels"))   # not the caller's folder

    def run():
        info = _last_json(runner, "run", "datafiles/sessile_drop_2d.fe", "-q", "--json",
                          str(out), env=env, path=(tmp_path,))
        assert info["code"] == 0 and info["package"].startswith(str(tmp_path)), info
        return info, json.loads(out.read_text())["energy"]

    # the 64-edge energy lies 1.5e-5 above the continuum (O(N^-2)); the edit moves it 1.3e-3
    tol = 4e-5
    first, e0 = run()
    assert first["compiled"] > 0 and abs(e0 - _sessile_exact(1.0)) < tol
    warm, e = run()
    assert warm["loaded"] > 0 and warm["compiled"] == 0 and e == e0
    src = tmp_path / "lisfem" / "model" / "builtin_terms.py"
    text = src.read_text()
    old = "return element.measure(*ends, xp)"
    assert text.count(old) == 1
    src.write_text(text.replace(old, "return 1.001 * element.measure(*ends, xp)"))
    edited, e1 = run()
    assert edited["compiled"] > 0 and edited["loaded"] == 0
    assert abs(e1 - _sessile_exact(1.001)) < tol


def test_the_source_list_is_found_by_walking_the_package(tmp_path):
    """Every ``*.py`` at any depth, ``__pycache__`` left out; a change of content (even one of
    equal size) or a new file in a sub-folder changes the digest."""
    pkg = tmp_path / "pkg"
    (pkg / "sub" / "deeper").mkdir(parents=True)
    (pkg / "__pycache__").mkdir()
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    (pkg / "__pycache__" / "a.cpython.py").write_text("")
    (pkg / "notes.txt").write_text("")
    assert _jax._package_sources(str(pkg)) == ["a.py", "sub/b.py"]
    d0 = _jax._sources_digest(str(pkg))
    (pkg / "a.py").write_text("x = 2\n")                       # same size
    d1 = _jax._sources_digest(str(pkg))
    (pkg / "sub" / "deeper" / "c.py").write_text("")
    d2 = _jax._sources_digest(str(pkg))
    assert len({d0, d1, d2}) == 3
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "deeper" / "c.py").unlink()
    assert _jax._sources_digest(str(pkg)) == d0
    here = _jax.package_root()
    assert os.path.isfile(os.path.join(here, "__init__.py")) and os.path.basename(here) == "lisfem"
    found = _jax._package_sources(here)
    assert {"runtime/kernels.py", "model/terms.py", "model/builtin_terms.py", "evolver/expr.py",
            "cli/errors.py"} <= set(found)



# --- lisfem's own folder, for library callers too ------------------------------------------

def test_the_folder_comes_from_the_environment_not_from_jax(tmp_path, monkeypatch):
    """``LISFEM_KERNEL_CACHE_DIR``, else ``$LISFEM_CACHE_DIR/lisfem-kernels``, else the user's
    cache folder (``XDG_CACHE_HOME``, else ``~/.cache``) + ``lisfem/kernels``; JAX's
    ``jax_compilation_cache_dir`` plays no part."""
    for name in ("LISFEM_KERNEL_CACHE", "LISFEM_KERNEL_CACHE_DIR", "LISFEM_CACHE_DIR",
                 "XDG_CACHE_HOME"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert _jax.kernel_cache_dir() == str(tmp_path / "home" / ".cache" / "lisfem" / "kernels")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert _jax.kernel_cache_dir() == str(tmp_path / "xdg" / "lisfem" / "kernels")
    monkeypatch.setenv("LISFEM_CACHE_DIR", str(tmp_path / "c"))
    assert _jax.kernel_cache_dir() == str(tmp_path / "c" / "lisfem-kernels")
    monkeypatch.setenv("LISFEM_KERNEL_CACHE_DIR", str(tmp_path / "k"))
    assert _jax.kernel_cache_dir() == str(tmp_path / "k")
    old = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(tmp_path / "jax"))
    try:
        assert _jax.kernel_cache_dir() == str(tmp_path / "k")
    finally:
        jax.config.update("jax_compilation_cache_dir", old)


def test_clear_removes_only_lisfem_entries(cache_dir):
    """``lisfem.clear_kernel_cache()`` removes the ``*.xla`` entries and ``*.tmp`` left-overs,
    nothing else; ``stale_only`` keeps the entries this installation can load."""
    q = np.random.default_rng(3).random((64, 2))
    Kernel(_f, key=("test", "clear"))(q)
    (current,) = [p.name for p in cache_dir.iterdir()]
    stale = cache_dir / ("0" * 16 + "-" + "1" * 40 + ".xla")
    stale.write_bytes(b"x" * 10)
    (cache_dir / (current + ".123.tmp")).write_bytes(b"y" * 3)
    (cache_dir / "0000000000000000-z.xla.9.tmp").write_bytes(b"y" * 5)
    (cache_dir / "notes.txt").write_text("kept")
    info = _jax.kernel_cache_info(current=True)
    assert info["entries"] == 2 and info["current"] == 1
    assert info["bytes"] == info["current_bytes"] + 10
    out = lisfem.clear_kernel_cache(stale_only=True)
    assert out["removed"] == 2 and out["bytes"] == 15
    assert sorted(p.name for p in cache_dir.iterdir()) == sorted(
        [current, current + ".123.tmp", "notes.txt"])
    out = lisfem.clear_kernel_cache()
    assert out["removed"] == 2 and out["path"] == str(cache_dir)
    assert [p.name for p in cache_dir.iterdir()] == ["notes.txt"]
    assert lisfem.clear_kernel_cache()["removed"] == 0
    compiled = _jax.stats.compiled
    Kernel(_f, key=("test", "clear"))(q)         # a new process after clearing compiles again
    assert _jax.stats.compiled == compiled + 1


_SOLVER = """\
import json, sys
import numpy as np
import jax
before = {k: getattr(jax.config, k) for k in ("jax_compilation_cache_dir", "jax_enable_x64")}
import lisfem
from lisfem.runtime import kernels as _jax
bits = lambda a: [float(v).hex() for v in np.asarray(list(a), dtype=float).ravel()]
model = lisfem.load_fe("datafiles/sessile_drop_2d.fe")
drop = lisfem.minimize(model.scene, counts=[64])   # the datafile's resolution
bubble = lisfem.minimize(lisfem.free_bubble(resolution=32))
print(json.dumps(dict(
    result=[[s.energy.hex(), bits(s.x), bits(s.pressures.values()), bits(s.volumes.values())]
            for s in (drop, bubble)],
    success=[drop.success, bubble.success], energy=[drop.energy, bubble.energy],
    compiled=_jax.stats.compiled, loaded=_jax.stats.loaded,
    jax_cache_dir=jax.config.jax_compilation_cache_dir, before=before)))
"""


def test_cached_kernels_give_the_freshly_compiled_numbers_bit_for_bit(tmp_path):
    """A library caller in fresh processes (no CLI, no JAX persistent cache): the first process
    compiles and fills lisfem's kernel folder, the second loads every kernel from it (none
    compiled), a third compiles with the disk cache off; energy, x, pressures and volumes of a
    datafile scene (formula kernels) and a builder scene are identical bit for bit, the
    answers are the exact ones, and JAX's cache setting is left as the caller had it."""
    import math

    script = tmp_path / "solve.py"
    script.write_text(_SOLVER)
    folder = tmp_path / "kernels"

    def run(**env):
        base = dict(LISFEM_KERNEL_CACHE_DIR=str(folder), LISFEM_KERNEL_CACHE="1")
        return _last_json(script, env={**base, **env})

    first = run()
    assert first["compiled"] > 0 and first["loaded"] == 0
    entries = sorted(p.name for p in folder.iterdir())
    assert len(entries) == first["compiled"] and all(n.endswith(".xla") for n in entries)
    second = run()
    assert second["loaded"] == first["compiled"] and second["compiled"] == 0
    fresh = run(LISFEM_KERNEL_CACHE="0")
    assert fresh["compiled"] == first["compiled"] and fresh["loaded"] == 0
    assert sorted(p.name for p in folder.iterdir()) == entries
    assert first["result"] == second["result"] == fresh["result"]
    for info in (first, second, fresh):
        assert info["success"] == [True, True]
        assert info["jax_cache_dir"] is None and info["before"]["jax_compilation_cache_dir"] is None
    # not only equal but right: the 64-edge half drop 1.5e-5 above the continuum (O(N^-2));
    # the 32-edge bubble is the regular 32-gon of area pi (perimeter 64 r sin(pi/32), area
    # 32 r^2 sin(pi/32) cos(pi/32)): measured 5e-15 off; 1e-12 leaves room for the suite's
    # round-off perturbation mode (1e-13 relative on the inputs)
    assert abs(first["energy"][0] - _sessile_exact(1.0)) < 4e-5
    sin, cos = math.sin(math.pi / 32), math.cos(math.pi / 32)
    assert abs(first["energy"][1] - 64 * sin * math.sqrt(math.pi / (32 * sin * cos))) < 1e-12


# --- builder point terms: module-level functions of the package are keyed -------------------

def test_point_term_key_names_module_level_package_functions_only(monkeypatch):
    """The builders' substrate and wetting functions get a key (module, qualified name: the
    package's source digest is in every key); closures, lambdas, functions with defaults, a
    function its module no longer holds and functions outside the package get none."""
    import types
    from lisfem.assembly.problem import _formula_key
    from lisfem.model import scene as scene_module
    from lisfem.model.scene import coordinate_x, disc_area

    assert _formula_key(coordinate_x) == ("function", "lisfem.model.scene", "coordinate_x")
    assert _formula_key(disc_area) == ("function", "lisfem.model.scene", "disc_area")
    scale = 2.0

    def closure(x, y):
        return scale * x

    def nested(x, y):
        return x

    def with_default(x, y, c=2.0):
        return c * x

    assert _formula_key(closure) is None and _formula_key(nested) is None
    assert _formula_key(lambda x, y: x) is None
    assert _formula_key(_f) is None                   # this test module: not the package's
    with_default.__module__, with_default.__qualname__ = "lisfem.model.scene", "coordinate_x"
    assert _formula_key(with_default) is None         # defaults are values outside the source
    # the same code under the same name, but not what the module holds: no key
    twin = types.FunctionType(coordinate_x.__code__, coordinate_x.__globals__, "coordinate_x")
    twin.__qualname__ = "coordinate_x"
    assert twin.__module__ == "lisfem.model.scene" and _formula_key(twin) is None
    monkeypatch.setattr(scene_module, "coordinate_x", twin)    # rebound: the old one is not it
    assert _formula_key(coordinate_x) is None
    assert _formula_key(twin) == ("function", "lisfem.model.scene", "coordinate_x")


_BUILDER = """\
import json
import lisfem
from lisfem.runtime import kernels as _jax
s = lisfem.sessile_drop("string", theta_young=1.0, resolution=64)
sol = lisfem.minimize(s, counts=[64])
print(json.dumps(dict(energy=sol.energy, success=sol.success, volume=s.bodies[0].target,
                      compiled=_jax.stats.compiled, loaded=_jax.stats.loaded,
                      package=lisfem.__file__)))
"""


def _sessile_builder_exact(cos_theta, half_area):
    """The 2D half drop of area ``half_area`` with unit tension and wetting ``-cos_theta x``:
    Young's angle t = acos(cos_theta), the arc R^2 (t - sin t cos t) = 2 half_area, energy
    R t - cos_theta R sin t = sqrt(2 half_area (t - sin t cos t))."""
    import math
    t = math.acos(cos_theta)
    return math.sqrt(2 * half_area * (t - math.sin(t) * math.cos(t)))


def test_edited_builder_function_never_runs_a_stale_kernel(tmp_path):
    """A builder scene (the sessile drop: its wetting term is ``lisfem.model.scene.coordinate_x``)
    in fresh processes with a copy of the package: the second process loads every kernel, the
    point term's too (none compiled); after ``coordinate_x`` is edited to ``1.001 * x`` the next
    process compiles again and gets the edited physics (the exact energy at Young's angle
    acos(1.001 cos 1)), the same bits as a process with the disk cache off."""
    import math
    import shutil
    from helpers import ROOT

    shutil.copytree(ROOT / "lisfem", tmp_path / "lisfem",
                    ignore=shutil.ignore_patterns("__pycache__"))
    runner = tmp_path / "runner.py"    # its folder comes first on sys.path: the copy is imported
    runner.write_text(_BUILDER)
    env = dict(LISFEM_KERNEL_CACHE="1", LISFEM_KERNEL_CACHE_DIR=str(tmp_path / "kernels"))

    def run(**extra):
        info = _last_json(runner, env={**env, **extra}, path=(tmp_path,))
        assert info["success"] and info["package"].startswith(str(tmp_path)), info
        return info

    first = run()
    assert first["compiled"] > 0
    # the 64-edge half drop lies 1.5e-5 above the continuum (O(N^-2)), the edit moves it 6e-4
    tol = 4e-5
    assert abs(first["energy"] - _sessile_builder_exact(math.cos(1.0), first["volume"])) < tol
    second = run()
    assert second["compiled"] == 0 and second["loaded"] == first["compiled"]
    assert second["energy"] == first["energy"]
    src = tmp_path / "lisfem" / "model" / "scene.py"
    text = src.read_text()
    old = '    """``x``: wetted length to a contact point at ``x`` (2D, from the mirror line)."""\n    return x\n'
    assert text.count(old) == 1
    src.write_text(text.replace(old, old.replace("return x", "return 1.001 * x")))
    edited = run()
    assert edited["compiled"] > 0 and edited["loaded"] == 0
    fresh = run(LISFEM_KERNEL_CACHE="0")
    assert edited["energy"] == fresh["energy"]
    assert abs(edited["energy"]
               - _sessile_builder_exact(1.001 * math.cos(1.0), first["volume"])) < tol
    assert abs(edited["energy"] - first["energy"]) > 10 * tol


# --- the sensitivity path: every compiled piece comes from the disk in a second process -------

_SENSITIVITIES = """\
import json
import numpy as np
import jax
compiles = []
jax.monitoring.register_event_duration_secs_listener(
    lambda event, secs, **kw: compiles.append(event)
    if event == "/jax/core/compile/backend_compile_duration" else None)
import lisfem
from lisfem.runtime import kernels as _jax
d = np.radians
arcs = lisfem.lis_droplet("string", theta_o=d(40), theta_w=d(160), theta_g=d(160),
                          theta_ow_cb=d(15), theta_og_cb=d(15), droplet_volume=1.0,
                          oil_volume=2e-3, element="arc")
sol = lisfem.minimize(arcs)
before, k0, l0 = len(compiles), _jax.stats.compiled, _jax.stats.loaded
sens = lisfem.sensitivities(sol, wrt=["oil_volume", "theta_ow_cb", "theta_o"])
print(json.dumps(dict(
    bits={q: {p: float(v).hex() for p, v in row.items()} for q, row in sens.asdict().items()},
    backend_compiles=len(compiles) - before, compiled=_jax.stats.compiled - k0,
    loaded=_jax.stats.loaded - l0, all_backend_compiles=len(compiles))))
"""


@pytest.mark.slow
def test_sensitivities_in_a_second_process_compile_nothing_and_match_fresh_bits(tmp_path):
    """README's sensitivity example (arcs; oil volume, a CB angle and theta_o, whose tensions
    give the pressure radii an explicit term) in fresh library processes: the first compiles
    the sensitivity path's kernel (the coefficient laws' Jacobian; the measure's Jacobian is
    NumPy, lisfem.lis.measure_jacobian) and stores it; the second loads it and XLA compiles nothing at all in the call (JAX's own
    compile events, counted); a third with the disk cache off compiles them again; all three
    give the same derivatives bit for bit."""

    script = tmp_path / "sens.py"
    script.write_text(_SENSITIVITIES)
    folder = tmp_path / "kernels"

    def run(**env):
        base = dict(LISFEM_KERNEL_CACHE_DIR=str(folder), LISFEM_KERNEL_CACHE="1")
        return _last_json(script, env={**base, **env})

    first = run()
    assert first["compiled"] >= 1 and first["backend_compiles"] >= first["compiled"]
    second = run()
    assert second["compiled"] == 0 and second["loaded"] == first["compiled"]
    assert second["backend_compiles"] == 0, second
    fresh = run(LISFEM_KERNEL_CACHE="0")
    assert fresh["compiled"] == first["compiled"] and fresh["loaded"] == 0
    assert first["bits"] == second["bits"] == fresh["bits"]
    assert len(first["bits"]) > 10 and all(len(row) == 3 for row in first["bits"].values())


def test_program_identity_tells_laws_apart(cache_dir):
    """The coefficient laws' program key (runtime.kernels.function_identity / run_program): two
    builder calls (or datafile loads) make equal identities, another closure value another one,
    an array in a cell none; a stable (package) identity is a disk key, and a program keyed by its lowered text
    never serves a function that differs by one constant."""
    from lisfem.lis.droplet import laws
    from lisfem.runtime.kernels import function_identity, run_program

    a, b, axi = laws("string"), laws("string"), laws("axisymmetric")
    for k in a:
        ident, inside = function_identity(a[k])
        assert ident is not None and inside and ident == function_identity(b[k])[0]
    assert function_identity(a["target/droplet"])[0] != function_identity(axi["target/droplet"])[0]
    # a datafile's laws close over its expression nodes (frozen dataclasses) and values
    f1, f2 = (lisfem.load_fe("datafiles/lis_droplet_2d.fe").scene.laws for _ in range(2))
    for k in f1:
        ident, inside = function_identity(f1[k])
        assert ident is not None and inside and ident == function_identity(f2[k])[0]
    assert function_identity(f1["tension/ow"])[0] != function_identity(f1["tension/og"])[0]
    arr = np.ones(2)
    assert function_identity(lambda p, xp: arr[0] * p) == (None, False)
    assert function_identity(lambda p, xp: 2.0 * p)[1] is False      # not the package's

    def scaled(c):
        return lambda x: c * jnp.sin(x)

    x = np.array([0.3, 0.7])
    for c in (2.0, 3.0):          # no identity: keyed by the lowered program, constant included
        out = run_program(scaled(c), x, label="test")
        assert np.array_equal(np.asarray(out), np.asarray(jax.jit(scaled(c))(x)))
    for c in (2.0, 3.0):          # an in-process identity: each its own program
        f = scaled(c)
        out = run_program(f, x, label="test-id", identity=function_identity(f)[0])
        assert np.array_equal(np.asarray(out), np.asarray(jax.jit(scaled(c))(x)))
