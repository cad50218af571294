"""lisfem: Surface Evolver's core for curves and axisymmetric surfaces, in Python and JAX.

The public API: the verbs and types a user needs, listed in :data:`_PUBLIC` (one line each,
name -> the module that defines it). Everything else (mesh operations such as
``lisfem.mesh.refine``, the kernels, the Richardson helpers in :mod:`lisfem.accuracy`) stays
importable from its module.
Every name is loaded on first use, so ``import lisfem`` imports neither JAX nor SciPy (nor, until
a name is used, NumPy).
"""

from importlib import import_module

__version__ = "0.1.0"

#: public name -> (module, attribute; None for the module itself). Add new verbs here, one line.
_PUBLIC = {
    # modules
    "analytic": ("lisfem.lis.analytic", None),          # the paper's closed forms (NumPy)
    "reference": ("lisfem.exact.reference", None),        # exact solutions the tests compare with
    "lis": ("lisfem.lis", None),                    # the LIS problem kind
    # builders
    "lis_droplet": ("lisfem.lis.droplet", "lis_droplet"),
    "free_bubble": ("lisfem.exact.catalogue", "free_bubble"),
    "sessile_drop": ("lisfem.exact.catalogue", "sessile_drop"),
    "triple_junction": ("lisfem.exact.catalogue", "triple_junction"),
    "pendant_drop": ("lisfem.exact.catalogue", "pendant_drop"),
    "liquid_bridge": ("lisfem.exact.catalogue", "liquid_bridge"),
    "young_laplace": ("lisfem.exact.young_laplace", None),   # exact drops with gravity (shooting)
    # a scene and its parts
    "Scene": ("lisfem.model.scene", "Scene"),
    "Body": ("lisfem.model.builtin_terms", "Body"),
    "LevelSet": ("lisfem.model.builtin_terms", "LevelSet"),
    "PointTerm": ("lisfem.model.builtin_terms", "PointTerm"),
    # terms (extension point: lisfem.model.terms, docs/architecture.md)
    "Term": ("lisfem.model.terms", "Term"),
    "EdgeIntegral": ("lisfem.model.terms", "EdgeIntegral"),
    "LineTension": ("lisfem.model.builtin_terms", "LineTension"),
    "Gravity": ("lisfem.model.builtin_terms", "Gravity"),
    # solving
    "minimize": ("lisfem.solver.driver", "minimize"),
    "newton": ("lisfem.solver.driver", "newton"),
    "solve_with_error": ("lisfem.accuracy.loop", "solve_with_error"),
    "sweep": ("lisfem.studies.grid", "sweep"),
    "Solution": ("lisfem.solver.solution", "Solution"),
    "SolveError": ("lisfem.solver.status", "SolveError"),
    "SaddleWarning": ("lisfem.solver.status", "SaddleWarning"),
    "SolverOptions": ("lisfem.solver.options", "SolverOptions"),
    "AccuracyOptions": ("lisfem.accuracy.options", "AccuracyOptions"),
    "ErrorEstimate": ("lisfem.accuracy.loop", "ErrorEstimate"),
    "SweepResult": ("lisfem.studies.line_sweep", "SweepResult"),
    "read_sweep_csv": ("lisfem.studies.sweep_csv", "read_csv"),
    # checking and measuring a solution
    "check_stability": ("lisfem.solver.stability", "check_stability"),
    "check_admissibility": ("lisfem.solver.admissibility", "admissibility"),
    "diagnose": ("lisfem.model.diagnosis", "diagnose"),
    "measure_lis": ("lisfem.lis.measure", "measure_lis"),
    "LISMeasures": ("lisfem.lis.measure", "LISMeasures"),
    "measure_drop": ("lisfem.exact.kind", "measure_drop"),     # the catalogue drops' measures
    # sensitivities and fits
    "sensitivities": ("lisfem.solver.surface_sensitivity", "sensitivities"),   # any model
    "Sensitivities": ("lisfem.solver.sensitivity", "Sensitivities"),
    "SensitivityError": ("lisfem.solver.sensitivity", "SensitivityError"),
    "fit": ("lisfem.studies.fitting", "fit"),
    "FitResult": ("lisfem.studies.fitting", "FitResult"),
    "Profile": ("lisfem.studies.fitting", "Profile"),
    "ImageFrame": ("lisfem.studies.image_frame", "ImageFrame"),   # profiles in pixels
    # values with errors onward (the optional "uncertainties" extra, imported when called)
    "to_uncertainties": ("lisfem.io.uncertain", "to_uncertainties"),
    # problem kinds (extension point)
    "ProblemKind": ("lisfem.model.kinds", "ProblemKind"),
    "register_kind": ("lisfem.model.kinds", "register"),
    # the on-disk cache of compiled kernels (docs/solver.md, "Cost")
    "clear_kernel_cache": ("lisfem.runtime.kernels", "clear_kernel_cache"),
    # Surface Evolver datafiles
    "load_fe": ("lisfem.evolver.datafile", "load_fe"),
    "FeError": ("lisfem.evolver.errors", "FeError"),
}

#: the problem kinds of the package's layers (lisfem.model.kinds): name -> "module:attribute",
#: registered when a kind is first asked for (explicit, and no import at start-up)
PROBLEM_KINDS = {"lis_droplet": "lisfem.lis.kind:PROBLEM_KIND",
                 "sessile_drop": "lisfem.exact.kind:SESSILE_KIND",
                 "pendant_drop": "lisfem.exact.kind:PENDANT_KIND",
                 "free_bubble": "lisfem.exact.kind:BUBBLE_KIND",
                 "liquid_bridge": "lisfem.exact.kind:BRIDGE_KIND"}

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
