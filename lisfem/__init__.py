"""lisfem: Surface Evolver's core for curves and axisymmetric surfaces, in Python and JAX.

The public API: the verbs and types a user needs, listed in :data:`_PUBLIC` (one line each,
name -> where it lives). Everything else (mesh operations such as ``lisfem.mesh.refine``, the
kernels, the Richardson helpers in :mod:`lisfem.extrapolate`) stays importable from its module.
Every name is loaded on first use, so ``import lisfem`` imports neither JAX nor SciPy (nor, until
a name is used, NumPy).
"""

from importlib import import_module

__version__ = "0.1.0"

#: public name -> (module, attribute; None for the module itself). Add new verbs here, one line.
_PUBLIC = {
    # modules
    "analytic": ("lisfem.analytic", None),          # the paper's closed forms (NumPy)
    "reference": ("lisfem.reference", None),        # exact solutions the tests compare with
    "scenes": ("lisfem.scenes", None),              # every builder, one import away
    "lis": ("lisfem.lis", None),                    # the LIS problem kind
    # builders
    "lis_droplet": ("lisfem.lis", "lis_droplet"),
    "free_bubble": ("lisfem.catalogue", "free_bubble"),
    "sessile_drop": ("lisfem.catalogue", "sessile_drop"),
    "triple_junction": ("lisfem.catalogue", "triple_junction"),
    "pendant_drop": ("lisfem.catalogue", "pendant_drop"),
    "young_laplace": ("lisfem.young_laplace", None),   # exact drops with gravity (shooting)
    # a scene and its parts
    "Scene": ("lisfem.scene", "Scene"),
    "Body": ("lisfem.scene", "Body"),
    "LevelSet": ("lisfem.scene", "LevelSet"),
    "PointTerm": ("lisfem.scene", "PointTerm"),
    # terms (extension point: lisfem.terms, docs/architecture.md)
    "Term": ("lisfem.terms", "Term"),
    "EdgeIntegral": ("lisfem.terms", "EdgeIntegral"),
    "LineTension": ("lisfem.builtin_terms", "LineTension"),
    "Gravity": ("lisfem.builtin_terms", "Gravity"),
    # solving
    "minimize": ("lisfem.solver", "minimize"),
    "newton": ("lisfem.solver", "newton"),
    "solve_with_error": ("lisfem.extrapolate", "solve_with_error"),
    "sweep": ("lisfem.grid", "sweep"),
    "Solution": ("lisfem.solver", "Solution"),
    "SolveError": ("lisfem.solver", "SolveError"),
    "SaddleWarning": ("lisfem.solver", "SaddleWarning"),
    "SolverOptions": ("lisfem.solver", "SolverOptions"),
    "ErrorEstimate": ("lisfem.extrapolate", "ErrorEstimate"),
    "SweepResult": ("lisfem.sweeps", "SweepResult"),
    "read_sweep_csv": ("lisfem.sweeps", "read_csv"),
    # checking and measuring a solution
    "check_stability": ("lisfem.solver", "check_stability"),
    "check_admissibility": ("lisfem.admissibility", "admissibility"),
    "diagnose": ("lisfem.diagnosis", "diagnose"),
    "measure_lis": ("lisfem.lis", "measure_lis"),
    "LISMeasures": ("lisfem.lis", "LISMeasures"),
    # sensitivities and fits
    "sensitivities": ("lisfem.sensitivity", "sensitivities"),
    "Sensitivities": ("lisfem.sensitivity", "Sensitivities"),
    "SensitivityError": ("lisfem.sensitivity", "SensitivityError"),
    "fit": ("lisfem.fitting", "fit"),
    "FitResult": ("lisfem.fitting", "FitResult"),
    "Profile": ("lisfem.fitting", "Profile"),
    # problem kinds (extension point)
    "ProblemKind": ("lisfem.kinds", "ProblemKind"),
    "register_kind": ("lisfem.kinds", "register"),
    # Surface Evolver datafiles
    "load_fe": ("lisfem.fe", "load_fe"),
    "FeError": ("lisfem.fe", "FeError"),
}

#: the problem kinds of the package's layers (lisfem.kinds): name -> "module:attribute",
#: registered when a kind is first asked for (explicit, and no import at start-up)
PROBLEM_KINDS = {"lis_droplet": "lisfem.lis.kind:PROBLEM_KIND"}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name):
    try:
        module, attr = _PUBLIC[name]
    except KeyError:
        raise AttributeError(f"module 'lisfem' has no attribute {name!r}") from None
    mod = import_module(module)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
