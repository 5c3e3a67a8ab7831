"""pyilc: iterative learning control over FMI, for any Co-Simulation FMU.

The pieces a user needs, from the highest level to the lowest:

- a configuration (``RunConfig``; ``from_dict`` or ``load`` from TOML) names
  the FMU, its inputs and tracked outputs, the reference and the law;
  ``IlcRun(config, out_dir).run()`` runs it into a run folder (resumable),
  ``learn(config)`` in memory, ``analyze(config)`` predicts it on the lifted
  model identified from the FMU;
- or piece by piece: ``FmuPlant(fmu, PlantOptions(inputs=..., outputs=...))``,
  a reference array (``reference_signal``, ``read_reference_csv`` or your
  own), a law (``make_pd_law``, ``NormOptimalLaw``, or a ``LearningLaw`` of
  your own, which ``register`` makes a law every command knows), and ``run_trials(plant, law, reference, outputs, trials)``.

Signals are arrays of shape (N+1, channels) on t_k = k h; gains are m-by-p
matrices (m inputs, p tracked outputs); units are the FMU's.
"""

__version__ = "0.1.0"

from .analysis import Analysis, analyze
from .config import LAW_DEFAULTS, RunConfig, for_law, from_dict, load, to_toml
from .convergence import LearningSummary, summarise
from .errors import ConfigError, DivergenceError, PlantError, PyilcError
from .experiment import build_law, learn, open_plant, plant_options, reference_trajectory
from .laws import (GradientLaw, LearningLaw, LinearExperiments, NormOptimalLaw, PDFeedback, PDGains, PDLaw,
                   PulseModel, TrialData, make_pd_law)
from .learning import Disturbance, MeasurementNoise, TrialOutcome, run_trials, zero_input_error
from .lifted import LiftedPlant, PlantExperiments, identify
from .plant import FmuPlant, PlantOptions, Trial
from .reference import read_reference_csv, reference_signal
from .registry import LAW_NAMES, LawEntry, law_entry, law_names, register
from .runner import IlcRun, RunResult
from .signals import ZeroPhaseLowPass, error_measures

__all__ = [
    "__version__",
    # configured experiments
    "RunConfig", "from_dict", "for_law", "load", "to_toml", "LAW_DEFAULTS",
    "IlcRun", "RunResult", "learn", "analyze", "Analysis", "export_run", "Export",
    "open_plant", "plant_options", "reference_trajectory", "build_law",
    # the pieces
    "FmuPlant", "PlantOptions", "Trial",
    "reference_signal", "read_reference_csv",
    "LAW_NAMES", "LawEntry", "register", "law_entry", "law_names", "LearningLaw", "PDLaw", "PDGains", "PDFeedback", "NormOptimalLaw", "TrialData", "make_pd_law",
    "GradientLaw", "LinearExperiments", "PulseModel", "PlantExperiments",
    "ZeroPhaseLowPass", "run_trials", "TrialOutcome", "zero_input_error", "Disturbance", "MeasurementNoise",
    "LiftedPlant", "identify", "error_measures", "LearningSummary", "summarise",
    # errors
    "PyilcError", "ConfigError", "PlantError", "DivergenceError", "ExportError",
]

_LAZY = {"export_run": "export", "Export": "export", "ExportError": "export"}
"""Names imported when first used: the export brings in the FMU builder
(jinja2, lxml), which a run does not need."""


def __getattr__(name: str):
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
