"""lisfem: Surface Evolver's core for curves and axisymmetric surfaces, in Python and JAX.

The public API is re-exported here. Heavy modules (everything that imports JAX) are loaded on
first use, so ``import lisfem`` and ``lisfem.analytic`` stay fast.
"""

from importlib import import_module

__version__ = "0.1.0"

_LAZY = {
    # name: (module, attribute or None for the module itself)
    "analytic": ("lisfem.analytic", None),
    "scenes": ("lisfem.scenes", None),
    "reference": ("lisfem.reference", None),
    "Scene": ("lisfem.scene", "Scene"),
    "Body": ("lisfem.scene", "Body"),
    "LevelSet": ("lisfem.scene", "LevelSet"),
    "PointTerm": ("lisfem.scene", "PointTerm"),
    "minimize": ("lisfem.solver", "minimize"),
    "newton": ("lisfem.solver", "newton"),
    "Solution": ("lisfem.solver", "Solution"),
    "SolveError": ("lisfem.solver", "SolveError"),
    "SaddleWarning": ("lisfem.solver", "SaddleWarning"),
    "evaluate": ("lisfem.assembly", "evaluate"),
    "measure_lis": ("lisfem.measure", "measure_lis"),
    "LISMeasures": ("lisfem.measure", "LISMeasures"),
    "refine": ("lisfem.mesh", "refine"),
    "resample": ("lisfem.mesh", "resample"),
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name):
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'lisfem' has no attribute {name!r}") from None
    mod = import_module(module)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
