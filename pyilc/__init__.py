"""pyilc: iterative learning control over FMI, for any Co-Simulation FMU.

The pieces a user needs, from the highest level to the lowest:

- a configuration (``RunConfig``; ``from_dict`` or ``load`` from TOML) names
  the FMU, its inputs and tracked outputs, the reference and the law;
  ``IlcRun(config, out_dir).run()`` runs it into a run folder (resumable),
  ``learn(config)`` in memory, ``analyze(config)`` predicts it on the lifted
  model identified from the FMU; ``build_learner(config, out_dir)`` makes the
  law an FMU that learns inside another co-simulation tool, and
  ``read_store`` reads what it learned;
- or piece by piece: ``FmuPlant(fmu, PlantOptions(inputs=..., tracked=..., record=...))``
  (``arm_plant_options()`` for the flexible arm's),
  a reference array (``reference_signal``, ``read_reference_csv`` or your
  own), a law (``make_pd_law``, ``NormOptimalLaw``, or a ``LearningLaw`` of
  your own, which ``register`` makes a law every command knows), and ``run_trials(plant, law, reference, outputs, trials)``.

Signals are arrays of shape (N+1, channels) on t_k = k h; gains are m-by-p
matrices (m inputs, p tracked outputs); units are the FMU's.
"""

__version__ = "0.1.0"

_MODULE_OF = {
    "analysis.analyze": ("Analysis", "analyze"),
    "experiment.arm": ("arm_plant_options",),
    "experiment.config": ("LAW_DEFAULTS", "RunConfig", "for_law", "from_dict", "load", "to_toml"),
    "convergence": ("LearningSummary", "summarise"),
    "errors": ("ConfigError", "DivergenceError", "IdentificationError", "PlantError", "PyilcError", "RunFolderError"),
    "experiment.setup": ("Experiment", "build_law", "open_plant", "plant_options", "reference_trajectory"),
    "export.run_export": ("Export", "ExportError", "export_run"),
    "export.learner": ("LearnerBuild", "build_learner"),
    "export.learner_store": ("LearnerStore", "StoreError", "export_store", "read_store"),
    "feedback": ("LinearPD", "PDFeedback"),
    "run.history": ("RunHistory", "TrialMetrics"),
    "laws": ("GradientLaw", "LearningLaw", "LinearExperiments", "NormOptimalLaw", "PDGains", "PDLaw",
             "PulseModel", "TrialData", "make_pd_law"),
    "experiment.trials": ("Disturbance", "MeasurementNoise", "TrialOutcome", "run_trials", "zero_input_error"),
    "model.lifted": ("LiftedPlant", "PlantExperiments", "identify"),
    "plant.fmu": ("FmuPlant",),
    "plant.trial": ("Trial",),
    "plant.options": ("PlantOptions",),
    "experiment.reference": ("read_reference_csv", "reference_signal"),
    "laws.registry": ("LAW_NAMES", "AnalysisSetting", "FrozenLaw", "LawAnalysis", "LawEntry", "LawOption", "LearnerLaw",
                      "law_entry", "law_names", "register"),
    "run.runner": ("IlcRun", "RunResult", "learn"),
    "run.compare": ("Comparison", "compare_laws"),
    "signals": ("ZeroPhaseLowPass", "error_measures"),
}
"""The module each public name comes from. A name is imported when first
used, so ``import pyilc`` (and ``pyilc --help``) loads none of them, and a
run does not load the FMU builder that the export needs."""

_LAZY = {name: module for module, names in _MODULE_OF.items() for name in names}

__all__ = [
    "__version__",
    # configured experiments
    "RunConfig", "from_dict", "for_law", "load", "to_toml", "LAW_DEFAULTS",
    "IlcRun", "RunResult", "RunHistory", "TrialMetrics", "compare_laws", "Comparison", "learn", "analyze",
    "Analysis", "export_run", "Export",
    "build_learner", "LearnerBuild", "read_store", "LearnerStore", "export_store",
    "Experiment", "open_plant", "plant_options", "reference_trajectory", "build_law",
    # the pieces
    "FmuPlant", "PlantOptions", "arm_plant_options", "Trial",
    "reference_signal", "read_reference_csv",
    "LAW_NAMES", "LawEntry", "LawOption", "register", "law_entry", "law_names", "LawAnalysis", "FrozenLaw", "AnalysisSetting",
    "LearnerLaw",
    "LearningLaw", "PDLaw", "PDGains", "LinearPD", "PDFeedback",
    "NormOptimalLaw", "TrialData", "make_pd_law",
    "GradientLaw", "LinearExperiments", "PulseModel", "PlantExperiments",
    "ZeroPhaseLowPass", "run_trials", "TrialOutcome", "zero_input_error", "Disturbance", "MeasurementNoise",
    "LiftedPlant", "identify", "error_measures", "LearningSummary", "summarise",
    # errors
    "PyilcError", "ConfigError", "PlantError", "DivergenceError", "ExportError", "StoreError", "RunFolderError",
    "IdentificationError",
]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value  # once imported, a plain attribute
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
