"""A PD feedback controller as a second model of the builder: it closes the
loop around the arm in the SSP and OSP system files."""

from __future__ import annotations

from pathlib import Path

from .flexible_arm import NEWTON_METRE, RAD
from .model_spec import NOTHING_AT_END, PD_FEEDBACK, DefaultExperiment, ModelSpec
from .variables import Causality, Unit, Variability, Variable, VarType

MODEL_DIR = Path(__file__).parent / "models" / "pd_controller"

GAIN_P = Unit("N.m/rad", {"kg": 1, "m": 2, "s": -2, "rad": -1})
GAIN_D = Unit("N.m.s/rad", {"kg": 1, "m": 2, "s": -1, "rad": -1})
SECOND = Unit("s", {"s": 1})

P, IN, OUT = Causality.PARAMETER, Causality.INPUT, Causality.OUTPUT

PD_CONTROLLER = ModelSpec(
    model_identifier="PDController",
    description="Discrete PD controller tracking amplitude sin(2 pi t / period)",
    variables=(
        Variable("angle", IN, Variability.CONTINUOUS, VarType.REAL, "measured angle", RAD, 0.0),
        Variable("tau", OUT, Variability.DISCRETE, VarType.REAL, "torque command for the next step", NEWTON_METRE),
        Variable("reference", OUT, Variability.DISCRETE, VarType.REAL, "reference angle at the end of the step", RAD),
        Variable("kp", P, Variability.FIXED, VarType.REAL, "proportional gain", GAIN_P, 0.5, 0.0, 1e6),
        Variable("kd", P, Variability.FIXED, VarType.REAL, "derivative gain", GAIN_D, 0.02, 0.0, 1e6),
        Variable("amplitude", P, Variability.FIXED, VarType.REAL, "reference amplitude", RAD, 1.0, -1e3, 1e3),
        Variable("period", P, Variability.FIXED, VarType.REAL, "reference period", SECOND, 6.0, 1e-6, 1e6),
    ),
    model_sources=(MODEL_DIR / "controller.c", NOTHING_AT_END, PD_FEEDBACK),
    documentation=MODEL_DIR / "index.html",
    default_experiment=DefaultExperiment(0.0, 6.0, 1e-3),
    version="0.1.0",
)
