"""lisfem._jax_import: JAX's ROCm-plugin scan is narrowed for its own call only, and still finds
a plugin that is installed."""

import json
import os
import subprocess
import sys
import textwrap

from lisfem._jax_import import SCANNING_MODULE, narrowed_distributions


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
    import lisfem._jax
    constructors = sys.modules["jax._src.numpy.array_constructors"]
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


def _probe(tmp_path, env_extra=None):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(tmp_path)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    env.update(env_extra or {})
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                         text=True, check=True, timeout=300)
    return json.loads(out.stdout.strip().splitlines()[-1])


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
