"""The flexible arm's interface: names, units, defaults and ranges, a
contract for scripts and tests outside the project (the FMU's
documentation/index.html lists them). Defaults are the paper's Table 1 with
E = 70 GPa (aluminium)."""

from __future__ import annotations

from pathlib import Path

from .model_spec import NOTHING_AT_END, DefaultExperiment, ModelSpec
from .variables import Causality, Unit, Variability, Variable, VarType

MODEL_DIR = Path(__file__).parent / "models" / "flexible_arm"

N_MODES_MAX = 8
"""Largest number of elastic modes the C code supports."""

RAD = Unit("rad", {"rad": 1})
RAD_PER_S = Unit("rad/s", {"rad": 1, "s": -1})
METRE = Unit("m", {"m": 1})
NEWTON_METRE = Unit("N.m", {"kg": 1, "m": 2, "s": -2})
KG_PER_M = Unit("kg/m", {"kg": 1, "m": -1})
PASCAL = Unit("Pa", {"kg": 1, "m": -1, "s": -2})
KG_M2 = Unit("kg.m2", {"kg": 1, "m": 2})
KILOGRAM = Unit("kg", {"kg": 1})
ONE = Unit("1", {})
ROT_DAMPING = Unit("N.m.s/rad", {"kg": 1, "m": 2, "s": -1, "rad": -1})
HERTZ = Unit("Hz", {"s": -1})
ACCEL_PER_TORQUE = Unit("rad/(N.m.s2)", {"rad": 1, "kg": -1, "m": -2})

P, IN, OUT, CALC = Causality.PARAMETER, Causality.INPUT, Causality.OUTPUT, Causality.CALCULATED_PARAMETER
FIXED, CONT = Variability.FIXED, Variability.CONTINUOUS


def _parameter(name: str, unit: Unit, start: float, lo: float, hi: float, description: str) -> Variable:
    return Variable(name, P, FIXED, VarType.REAL, description, unit, start, lo, hi)


def _output(name: str, unit: Unit, description: str) -> Variable:
    return Variable(name, OUT, CONT, VarType.REAL, description, unit)


def _frequencies(prefix: str, what: str) -> list[Variable]:
    return [
        Variable(f"{prefix}[{k}]", CALC, FIXED, VarType.REAL,
                 f"natural frequency {k} of the {what} (0 if k > n_modes)", HERTZ)
        for k in range(1, N_MODES_MAX + 1)
    ]


VARIABLES: tuple[Variable, ...] = (
    Variable("tau", IN, CONT, VarType.REAL, "motor torque on the hub", NEWTON_METRE, 0.0),
    Variable("tau_dist", IN, CONT, VarType.REAL, "disturbance torque on the hub, added to tau",
             NEWTON_METRE, 0.0),
    _output("tip_angle", RAD, "endpoint angle seen from the hub axis, theta + w(L)/L"),
    _output("hub_angle", RAD, "hub angle theta (joint encoder)"),
    _output("hub_speed", RAD_PER_S, "hub angular velocity d theta/dt"),
    _output("tip_deflection", METRE, "elastic tip deflection w(L)"),
    _parameter("L", METRE, 0.48, 1e-3, 100.0, "link length"),
    _parameter("d", METRE, 0.005, 1e-5, 1.0, "rod diameter (area moment pi d^4/64)"),
    _parameter("rho_l", KG_PER_M, 0.45, 1e-6, 1e5, "linear mass density of the link"),
    _parameter("E", PASCAL, 7.0e10, 1e3, 1e13, "Young's modulus of the link"),
    _parameter("J_hub", KG_M2, 0.17, 0.0, 1e6, "hub (joint) inertia"),
    _parameter("m_tip", KILOGRAM, 0.1, 0.0, 1e6, "payload mass at the tip"),
    _parameter("J_tip", KG_M2, 0.021, 0.0, 1e6, "payload inertia about its own centre"),
    _parameter("zeta", ONE, 0.01, 0.0, 1.0, "modal damping ratio of every elastic (clamped) mode"),
    _parameter("b_hub", ROT_DAMPING, 0.0, 0.0, 1e6, "viscous friction at the hub"),
    *_frequencies("f_clamped", "link clamped at the hub (zeros of tau -> hub_angle)"),
    *_frequencies("f_free", "hub-link-payload system (poles of tau -> hub_angle)"),
    Variable("tip_accel_per_torque", CALC, FIXED, VarType.REAL,
             "d2(tip_angle)/dt2 per N.m of tau from rest: the first Markov parameter CB of the tip "
             "velocity, (1 - sum_k phi_k(L) c_k / L) / (J_t - c.c)", ACCEL_PER_TORQUE),
    Variable("hub_accel_per_torque", CALC, FIXED, VarType.REAL,
             "d2(hub_angle)/dt2 per N.m of tau from rest: the first Markov parameter CB of the hub "
             "velocity, 1 / (J_t - c.c)", ACCEL_PER_TORQUE),
    _parameter("hub_coulomb", NEWTON_METRE, 0.0, 0.0, 1e6,
               "Coulomb friction torque at the hub, hub_coulomb tanh(hub_speed / coulomb_speed) (0: none)"),
    _parameter("coulomb_speed", RAD_PER_S, 0.01, 1e-6, 1e6,
               "hub speed over which the Coulomb friction turns (its tanh's scale)"),
    _parameter("tau_max", NEWTON_METRE, 0.0, 0.0, 1e6,
               "the motor's torque limit: it applies tau + tau_dist saturated at +-tau_max (0: no limit)"),
    Variable("n_modes", P, FIXED, VarType.INTEGER, "number of elastic modes", None, 3, 1, N_MODES_MAX),
)

FLEXIBLE_ARM = ModelSpec(
    model_identifier="FlexibleArm",
    description="Single flexible link on a motor hub with a tip payload "
                "(assumed modes, Euler-Bernoulli), exact zero-order-hold steps without hub Coulomb friction",
    variables=VARIABLES,
    model_sources=(MODEL_DIR / "arm.c", NOTHING_AT_END),
    documentation=MODEL_DIR / "index.html",
    default_experiment=DefaultExperiment(0.0, 6.0, 1e-3),
    version="0.1.0",
)
