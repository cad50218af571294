"""lisfem.runtime.startup: JAX's ROCm-plugin scan is narrowed for its own call only and still finds a
plugin that is installed; the NumPy submodules the console entry defers stay unexecuted through
SciPy's import and work when used; the collector is paused and frozen only in a command-line
process; a CLI run's numbers are the same with all of it off."""

import json
import sys
import textwrap

import pytest
from helpers import ROOT, run_python

from lisfem.runtime.startup import SCANNING_MODULE, narrowed_distributions


class _Dist:
    def __init__(self, name):
        self.name = name

    @property
    def _normalized_name(self):
        if self.name == "unreadable":
            raise OSError("no such file")
        return self.name


def _fake_distributions(**kwargs):
    return iter([_Dist(n) for n in ("numpy", "jax_rocm7_plugin", "unreadable", None, "jax")])


def _names(dists):
    return [d.name for d in dists]


def test_only_the_scanning_module_sees_the_narrowed_list():
    distributions = narrowed_distributions(_fake_distributions)
    everything = _names(_fake_distributions())
    assert _names(distributions()) == everything          # called from this test module
    namespace = {"__name__": SCANNING_MODULE, "distributions": distributions}
    exec("found = list(distributions())", namespace)      # called from the scanning module
    assert _names(namespace["found"]) == ["jax_rocm7_plugin", "unreadable", None]
    namespace["__name__"] = "jax._src.xla_bridge"         # another JAX module: everything
    exec("found = list(distributions())", namespace)
    assert _names(namespace["found"]) == everything


_PROBE = textwrap.dedent("""
    import importlib.metadata as metadata, json, sys
    original = metadata.distributions
    import lisfem.runtime.kernels
    constructors = sys.modules.get("jax._src.numpy.array_constructors")
    if not hasattr(constructors, "rocm_plugin_extension"):   # a JAX without this scan
        print(json.dumps(None))
        raise SystemExit
    def rocm(dists):   # JAX's own test, over every distribution
        return sorted(n for n in (d.metadata.get("Name", "") for d in dists)
                      if n.startswith("jax-rocm") and n.endswith("-plugin"))
    found = constructors.rocm_plugin_extension
    print(json.dumps({
        "restored": metadata.distributions is original,
        "extension": None if found is None else found.__name__,
        "plugins": rocm(metadata.distributions()),
    }))
""")


def _json_of(*args, **kw):
    """The JSON a fresh process (:func:`helpers.run_python`) printed last."""
    return json.loads(run_python(*args, check=True, **kw).stdout.strip().splitlines()[-1])


def _probe(tmp_path):
    seen = _json_of("-c", _PROBE, path=[tmp_path])
    if seen is None:
        pytest.skip("this JAX has no ROCm-plugin scan in jax._src.numpy.array_constructors")
    return seen


def test_an_installed_rocm_plugin_is_still_found(tmp_path):
    """A (fake) ROCm plugin distribution on the path is found through the narrowed scan, exactly
    as JAX's full scan finds it, and the stdlib function is restored afterwards."""
    info = tmp_path / "jax_rocm9_plugin-0.0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: jax-rocm9-plugin\n"
                                   "Version: 0.0.1\n")
    package = tmp_path / "jax_rocm9_plugin"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "rocm_plugin_extension.py").write_text("FAKE = True\n")
    seen = _probe(tmp_path)
    assert seen == {"restored": True, "extension": "jax_rocm9_plugin.rocm_plugin_extension",
                    "plugins": ["jax-rocm9-plugin"]}


def test_without_a_plugin_nothing_is_found(tmp_path):
    seen = _probe(tmp_path)
    assert seen["restored"] and seen["extension"] is None and seen["plugins"] == []


_LAZY_PROBE = textwrap.dedent("""
    import json, sys
    from lisfem.runtime.startup import defer_unused_numpy_submodules
    deferred = defer_unused_numpy_submodules()
    import numpy, scipy.sparse.linalg
    def executed(name):   # a lazy module swaps its class back once it has run
        return type(sys.modules[name]).__name__ != "_LazyModule"
    before = {n: executed(n) for n in deferred}
    from numpy.testing import assert_allclose
    assert_allclose(1.0, 1.0)
    same = numpy.testing is sys.modules["numpy.testing"]
    f2py_main = callable(numpy.f2py.main)
    print(json.dumps({"deferred": deferred, "executed_after_scipy": before,
                      "testing_runs": executed("numpy.testing"), "same_object": same,
                      "f2py_works": f2py_main}))
""")


def test_numpy_submodules_are_deferred_through_scipy_and_work_when_used():
    seen = _json_of("-c", _LAZY_PROBE)
    assert seen == {"deferred": ["numpy.f2py", "numpy.testing"],
                    "executed_after_scipy": {"numpy.f2py": False, "numpy.testing": False},
                    "testing_runs": True, "same_object": True, "f2py_works": True}


def test_already_imported_submodules_are_left_alone():
    import numpy.testing  # noqa: F401  (imported by this test process anyway)

    from lisfem.runtime.startup import defer_unused_numpy_submodules
    assert "numpy.testing" not in defer_unused_numpy_submodules(("numpy.testing",))
    assert type(sys.modules["numpy.testing"]).__name__ == "module"


def test_a_cli_run_is_the_same_with_and_without_the_deferred_imports(tmp_path):
    """The console entry (``python -m lisfem.cli``) defers the submodules, narrows JAX's scan
    and pauses the collector through JAX's import; its JSON report is identical to one with all
    three turned off (every number bit for bit; only the timings differ)."""
    datafile = str(ROOT / "datafiles" / "lis_droplet_2d.fe")
    reports = []
    for name, env in (("fast", {}), ("plain", {"LISFEM_FAST_STARTUP": "0"})):
        out = tmp_path / f"{name}.json"
        run_python("-m", "lisfem.cli", "run", datafile, "-q", "--json", str(out),
                   "--resolution", "16", env=env, check=True, timeout=600)
        reports.append(_without_timings(json.loads(out.read_text())))
    assert reports[0] == reports[1]


def _without_timings(report):
    if isinstance(report, dict):
        return {k: _without_timings(v) for k, v in report.items() if "seconds" not in k}
    if isinstance(report, list):
        return [_without_timings(v) for v in report]
    return report


_GC_PROBE = textwrap.dedent("""
    import gc, json, sys
    from lisfem.runtime import startup as _imports
    if sys.argv[1] == "cli":
        _imports.start_command_line_process()
    _imports.import_jax()
    print(json.dumps({"frozen": gc.get_freeze_count() > 0, "collecting": gc.isenabled()}))
""")


def _gc_probe(mode, **env):
    return _json_of("-c", _GC_PROBE, mode, env=env)


def test_the_collector_is_frozen_only_in_a_command_line_process():
    """A command-line process freezes what JAX's import made and collects again afterwards; a
    library caller's objects are never frozen; LISFEM_FAST_STARTUP=0 turns it off."""
    assert _gc_probe("cli") == {"frozen": True, "collecting": True}
    assert _gc_probe("library") == {"frozen": False, "collecting": True}
    assert _gc_probe("cli", LISFEM_FAST_STARTUP="0") == {"frozen": False, "collecting": True}


def test_a_paused_collector_stays_off_if_it_was_off():
    import gc

    from lisfem.runtime.startup import collector_paused_then_frozen
    gc.disable()
    try:
        with collector_paused_then_frozen():
            assert not gc.isenabled()
        assert not gc.isenabled()
    finally:
        gc.enable()
        gc.unfreeze()
    with collector_paused_then_frozen():
        assert not gc.isenabled()
    assert gc.isenabled()
    gc.unfreeze()
