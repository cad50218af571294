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
    "catalogue": ("lisfem.catalogue", None),
    "lis": ("lisfem.lis", None),
    "lis_droplet": ("lisfem.lis", "lis_droplet"),
    "free_bubble": ("lisfem.catalogue", "free_bubble"),
    "sessile_drop": ("lisfem.catalogue", "sessile_drop"),
    "triple_junction": ("lisfem.catalogue", "triple_junction"),
    "pendant_drop": ("lisfem.catalogue", "pendant_drop"),
    "young_laplace": ("lisfem.young_laplace", None),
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
    "check_stability": ("lisfem.solver", "check_stability"),
    "check_admissibility": ("lisfem.admissibility", "admissibility"),
    "evaluate": ("lisfem.assembly", "evaluate"),
    "measure_lis": ("lisfem.lis", "measure_lis"),
    "LISMeasures": ("lisfem.lis", "LISMeasures"),
    "refine": ("lisfem.mesh", "refine"),
    "resample": ("lisfem.mesh", "resample"),
    "refine_long": ("lisfem.mesh", "refine_long"),
    "delete_short": ("lisfem.mesh", "delete_short"),
    "split_edges": ("lisfem.mesh", "split_edges"),
    "average_vertices": ("lisfem.mesh", "average_vertices"),
    "coarsen": ("lisfem.mesh", "coarsen"),
    "redistribute": ("lisfem.mesh", "redistribute"),
    "edges_cross": ("lisfem.mesh", "edges_cross"),
    "sweep": ("lisfem.grid", "sweep"),
    "SweepResult": ("lisfem.sweeps", "SweepResult"),
    "read_sweep_csv": ("lisfem.sweeps", "read_csv"),
    "continue_from": ("lisfem.sweeps", "continue_from"),
    "richardson": ("lisfem.extrapolate", "richardson"),
    "Richardson": ("lisfem.extrapolate", "Richardson"),
    "solve_levels": ("lisfem.extrapolate", "solve_levels"),
    "solve_with_error": ("lisfem.extrapolate", "solve_with_error"),
    "ErrorEstimate": ("lisfem.extrapolate", "ErrorEstimate"),
    "diagnose": ("lisfem.diagnosis", "diagnose"),
    "ProblemKind": ("lisfem.kinds", "ProblemKind"),
    "register_kind": ("lisfem.kinds", "register"),
    "load_fe": ("lisfem.fe", "load_fe"),
    "FeError": ("lisfem.fe", "FeError"),
    "Engine": ("lisfem.fe.session", "Engine"),
}

#: the problem kinds of the package's layers (lisfem.kinds): name -> "module:attribute",
#: registered when a kind is first asked for (explicit, and no import at start-up)
PROBLEM_KINDS = {"lis_droplet": "lisfem.lis.kind:PROBLEM_KIND"}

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
