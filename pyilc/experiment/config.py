"""Run configuration: a TOML file with every knob, defaults reproducing the
paper's experiment on Table 1's arm. Every value is checked on load; an
error names the key, the value and the limit."""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, require
from ..laws.base import would_not_learn
from ..laws.registry import (LINEARISATIONS, MODEL_UPDATES, TRAJECTORY_LAWS, LawEntry, law_entry, law_names,
                             legacy_law_keys)
from ..plant.description import fmu_names_with_causality
from ..plant.options import TOML_KEYS, PlantOptions
from ..signals import SETTLED_AFTER_S
from ..textfiles import read_series_after_time, read_time_series, read_user_text
from .arm import arm_plant_options, with_arm_plant
from .reference import ReferenceConfig, read_reference_csv

REFERENCES = ("sine", "smooth-sine", "csv")

LAW_DEFAULTS: dict[str, dict[str, float | int]] = {name: dict(law_entry(name).defaults) for name in law_names()}
"""Each built-in law's own defaults for the keys of ``LAW_PER_LAW_KEYS``
(its ``LawEntry.defaults`` in the registry, where they are explained). A key
the configuration leaves out takes the value of its law; a key it sets
applies to whichever law runs."""

LAW_PER_LAW_KEYS = ("psi1", "phi1", "psi2", "phi2", "lead_time", "q_cutoff_hz")
"""The keys each built-in law has its own default for; its lead is a time
(``law.lead_time``, s), so that the law is the same at another step size."""

LEAD_KEYS = ("law.lead_samples", "law.lead_time")
"""The two ways to give the lead, samples or seconds: one quantity, so a
configuration gives at most one of them, and setting one (``with_settings``)
replaces the other. A resolved configuration holds ``lead_samples``."""


Gain = float | list[list[float]]
"""A gain: a number (that number times the identity, for m = p channels) or
an m-by-p matrix as a list of m rows (m inputs, p tracked outputs)."""


@dataclass
class LawConfig:
    """The ``[law]`` table: the learning law and its settings. Gains use the
    paper's names, psi (P) and phi (D), 1 = feedback inside trial i+1, 2 =
    learning from trial i. The defaults here are ``ocl-pd-beta``'s;
    ``from_dict`` gives every other law its own (``LAW_DEFAULTS``) for the
    keys a configuration leaves out.

    Parameters
    ----------
    name : str
        The law (``laws.registry.law_names()``).
    psi1, phi1 : Gain
        Feedback P and D gains (the paper's psi1, phi1), inside trial i+1:
        input unit per output unit, and per output unit per second. Each
        gain is a number (that gain on every channel: the number times the
        identity, which needs m = p) or an m-by-p matrix, a list of m rows.
    psi2, phi2 : Gain
        Learning P and D gains (psi2, phi2), from trial i.
    lead_samples : int
        The learning term uses e_i[k + lead_samples] (below N).
    lead_time : float
        The lead as a time, s: ``lead_samples`` is it in samples, rounded
        to the nearest (a key a configuration may give instead of
        ``lead_samples``, not both; each built-in law's default lead is a
        time, so a new ``plant.step_size`` keeps the law).
    feedback_outputs : list[str]
        The outputs the closed-loop term reads, one per tracked output
        (tracked output j's reference is used for the j-th); default
        ``plant.outputs``. ``["hub_angle"]`` is the arm's collocated variant.
    feedback_delay_samples : int
        Samples from a measurement to the feedback command that uses it: 0,
        the command for step k uses the measurement at t_k (the paper's
        closed-loop term); 1, at t_(k-1), as a digital controller with one
        sample of computation delay.
    q_cutoff_hz : float
        The zero-phase Butterworth Q filter of the PD-family laws, Hz of one
        pass (0: none).
    q_order : int
        The Q filter's Butterworth order (of one pass).
    initial_input_file : str
        The first trial's feed-forward, a CSV with header ``time,<input
        names>`` covering the horizon (an earlier run's ``u_final.csv``; ""
        for zeros). The model-based laws identify the plant about it.
    options : dict
        The keys of the law's own (``[law.options]``), declared by its
        registry entry (``LawEntry.options``) with their defaults and
        meanings: ocl-pd-beta's ``angle``; norm-optimal's ``weight``,
        ``q_cutoff_hz``, ``solver``, ``model_update`` and ``linearisation``;
        gradient's ``step``, ``adjoint``, ``model_update`` and
        ``linearisation``; gradient-cg's ``adjoint``. The ``[law]`` keys
        earlier versions had for them (``norm_optimal_weight``,
        ``gradient_step``, ``angle``, ...) are still read, as the law's
        options (``LawEntry.aliases``).
    """

    name: str = "ocl-pd-beta"
    psi1: Gain = 0.5
    phi1: Gain = 0.02
    psi2: Gain = 0.0
    phi2: Gain = 0.2
    lead_samples: int = 450
    feedback_outputs: list[str] = field(default_factory=list)
    feedback_delay_samples: int = 0
    q_cutoff_hz: float = 1.5
    q_order: int = 2
    initial_input_file: str = ""
    options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.options = {**law_entry(self.name).option_defaults(), **self.options}

    @property
    def linearisation(self) -> str:
        """The model a model-based law uses (its option ``linearisation``); ``pulse`` for a law without one."""
        return self.options.get("linearisation", LINEARISATIONS[0])

    @property
    def model_update(self) -> str:
        """When a model-based law identifies its model (its option ``model_update``); ``once`` for a law without
        one."""
        return self.options.get("model_update", MODEL_UPDATES[0])


GAIN_KEYS = ("psi1", "phi1", "psi2", "phi2")
MAX_STEPS = 10**8
"""The most steps a trial may have (plant.stop_time / plant.step_size)."""
NAME_LIST_KEYS = {"plant.inputs", "plant.outputs", "plant.record", "law.feedback_outputs"}
PER_OUTPUT_KEYS = {"reference.amplitude", "reference.period"}
LIMIT_KEYS = {"plant.input_min", "plant.input_max", "plant.input_rate_max"}


@dataclass
class RunConfig:
    """A run configuration: what a TOML file holds, its tables ``[plant]``
    (``PlantOptions``), ``[reference]`` (``ReferenceConfig``) and ``[law]``
    (``LawConfig``), and these top-level keys.

    Parameters
    ----------
    plant : PlantOptions
        The ``[plant]`` table: the FMU, its signals, horizon and limits.
    reference : ReferenceConfig
        The ``[reference]`` table: the path the tracked outputs follow.
    law : LawConfig
        The ``[law]`` table: the learning law and its keys.
    trials : int
        Trials to run.
    divergence_bound : float
        A run stops when max |e| of a trial exceeds it (in the tracked
        outputs' unit); the finished trials are kept.
    settled_after_s : float
        Where the settled error measures start, s (>= 0): ``history.csv``'s
        ``rms_error_after_<t>s`` and ``max_abs_error_after_<t>s`` columns
        leave out the samples before it (the start of a trial, which a path
        that does not begin at rest cannot follow).
    disturbance_amplitude : float
        Amplitude of the iteration-varying disturbance on
        ``plant.disturbance`` (that input's unit; 0: none).
    noise_std : float
        Standard deviation of the measurement noise on every recorded
        output (their unit; 0: none).
    seed : int
        Seed of the disturbance and the noise (>= 0).

    Examples
    --------
    >>> import pyilc
    >>> config = pyilc.RunConfig(trials=5)  # the paper's experiment on the arm, 5 trials
    >>> config.plant.fmu, config.plant.tracked, config.law.name
    ('build/fmi2/FlexibleArm.fmu', ['tip_angle'], 'ocl-pd-beta')

    Build one from nested dictionaries (``from_dict``, which validates it)
    or a TOML file (``load``) rather than by hand.
    """

    plant: PlantOptions = field(default_factory=arm_plant_options)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    law: LawConfig = field(default_factory=LawConfig)
    trials: int = 30
    divergence_bound: float = 100.0
    settled_after_s: float = SETTLED_AFTER_S
    disturbance_amplitude: float = 0.0
    noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.law.feedback_outputs:
            self.law.feedback_outputs = list(self.plant.tracked)

    @property
    def recorded_outputs(self) -> list[str]:
        """Every output the plant records: the tracked ones, the fed-back ones, then ``record``."""
        return self.plant.recorded(self.law.feedback_outputs)

    def to_dict(self) -> dict[str, Any]:
        """The configuration as nested dictionaries under the keys of its
        TOML file (``plant.outputs`` for the tracked outputs)."""
        d = dataclasses.asdict(self)
        d["plant"] = {TOML_KEYS.get(k, k): v for k, v in d["plant"].items()}
        return d


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _finite_array(value: Any) -> bool:
    """A non-empty list of finite numbers, or of such lists of one length (an array's values, row-major)."""
    if not isinstance(value, list) or not value:
        return False
    if all(isinstance(v, list) for v in value):
        return len({len(v) for v in value}) == 1 and all(_finite_array(v) for v in value)
    return all(_finite(v) for v in value)


def _limit(value: Any) -> bool:
    """A number that is not NaN (an infinite limit is none)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value)


def _number_or_numbers(value: Any, accepted, number_message: str, list_message: str) -> float | list[float]:
    """``value``, a number or a non-empty list of them, each ``accepted``, as floats (ConfigError otherwise)."""
    if isinstance(value, list):
        if not value or not all(accepted(v) for v in value):
            raise ConfigError(list_message)
        return [float(v) for v in value]
    if not accepted(value):
        raise ConfigError(number_message)
    return float(value)


def _check_value(where: str, default: Any, value: Any) -> Any:
    """``value`` checked against the kind of ``default`` (and of the key)."""
    key = where.split(".")[-1]
    if where in NAME_LIST_KEYS:
        if not (isinstance(value, list) and all(isinstance(v, str) and v for v in value)):
            raise ConfigError(f"{where} = {value!r} must be a list of variable names")
        if len(set(value)) != len(value):
            raise ConfigError(f"{where} = {value!r} names a variable twice")
        return list(value)
    if where in LIMIT_KEYS:
        message = f"{where} = {value!r} must be a number (inf for none) or one per driven input"
        return _number_or_numbers(value, _limit, message, message)
    if where in PER_OUTPUT_KEYS:
        return _number_or_numbers(value, _finite, f"{where} = {value!r} must be a finite number or a list of them, "
                                  "one per output", f"{where} = {value!r} must be a finite number or a list of them")
    if where.startswith("law.") and key in GAIN_KEYS:
        if _finite(value):
            return float(value)
        rows = value if isinstance(value, list) and value and all(isinstance(r, list) for r in value) else None
        if rows is None or len({len(r) for r in rows}) != 1 or not all(_finite(v) for r in rows for v in r):
            raise ConfigError(f"{where} = {value!r} must be a finite number or an m-by-p matrix "
                              "(a list of m rows of p numbers)")
        return [[float(v) for v in r] for r in rows]
    if isinstance(default, bool) or default is None:
        return value
    if isinstance(default, int):
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{where} = {value!r} must be an integer")
        return value
    if isinstance(default, float):
        if not _finite(value):
            raise ConfigError(f"{where} = {value!r} must be a finite number")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{where} = {value!r} must be a string")
        return value
    if where == "law.options":
        return value  # checked against the law's own defaults (``_law_options``)
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise ConfigError(f"{where} must be a table of NAME = VALUE")
        for k, v in value.items():
            if not (_finite(v) or _finite_array(v)):
                raise ConfigError(f"{where}.{k} = {v!r} must be a finite number (or, for an FMI 3 array variable, "
                                  "a list of them, nested per dimension)")
        return dict(value)
    return value


def _check_section(name: str, cls, values: dict[str, Any]) -> dict[str, Any]:
    """The section's values, each checked, by field name (a key of the
    ``[plant]`` table may name another field: ``TOML_KEYS``); unknown keys
    are refused."""
    renamed = TOML_KEYS if cls is PlantOptions else {}
    field_of = {renamed.get(f.name, f.name): f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(field_of))
    if unknown:
        raise ConfigError(f"unknown key{'s' if len(unknown) > 1 else ''} {', '.join(f'{name}.{k}' if name else k for k in unknown)}; "
                          f"known: {', '.join(sorted(field_of))}")
    defaults = cls()
    return {field_of[key]: _check_value(f"{name}.{key}" if name else key, getattr(defaults, field_of[key]), value)
            for key, value in values.items()}


def gain_matrix(value: Gain, m: int, p: int, where: str = "gain") -> np.ndarray:
    """The m-by-p matrix of a gain: a number g is g times the identity
    (needs m = p unless g is 0), a matrix must have m rows of p numbers."""
    if isinstance(value, (int, float)):
        if value != 0 and m != p:
            raise ConfigError(f"{where} = {value!r}: a number means that gain on every channel, which needs as many "
                              f"inputs as tracked outputs (here {m} and {p}); give an {m}-by-{p} matrix")
        return float(value) * np.eye(m, p)
    matrix = np.array(value, dtype=float)
    if matrix.shape != (m, p):
        raise ConfigError(f"{where} = {value!r} has shape {matrix.shape[0]}-by-{matrix.shape[1] if matrix.ndim > 1 else 1}; "
                          f"expected {m}-by-{p} (plant.inputs by plant.outputs)")
    return matrix


def has_input_limits(config: RunConfig) -> bool:
    """Whether any driven input of the (validated) configuration has a finite limit."""
    return config.plant.input_limits() is not None


def _per_output(value: float | list[float], p: int, where: str) -> np.ndarray:
    values = np.full(p, value, dtype=float) if isinstance(value, float) else np.array(value, dtype=float)
    require(values.shape == (p,), f"{where} = {value!r} must be a number or {p} values, one per tracked output")
    return values


def validate(config: RunConfig) -> RunConfig:
    """Range and shape checks across the whole configuration (a CSV
    reference is read and checked too); returns it unchanged."""
    p, r, law = config.plant, config.reference, config.law
    for key, names, what, causality in (("plant.inputs", p.inputs, "inputs the law drives", "input"),
                                        ("plant.outputs", p.tracked, "outputs that track the reference", "output")):
        if not names:  # the FMU's own names, or what keeps them from being read (a PlantError)
            raise ConfigError(f"{key} is empty: name the FMU {what} (its {causality}s: "
                              f"{fmu_names_with_causality(p.fmu, causality)}); the flexible arm's names are the "
                              "default only where plant.fmu is the arm or not given")
    both = sorted(set(p.inputs) & set(p.tracked + p.record))
    require(not both, f"{', '.join(both)} is named as an input and an output")
    require(p.disturbance not in p.inputs, f"plant.disturbance = {p.disturbance!r} is also one of plant.inputs")
    require(bool(p.disturbance) or config.disturbance_amplitude == 0,
            f"disturbance_amplitude = {config.disturbance_amplitude} needs an input for it: plant.disturbance is \"\"")
    require(len(law.feedback_outputs) == len(p.tracked),
            f"law.feedback_outputs = {law.feedback_outputs} must name one output per tracked output "
            f"({len(p.tracked)}: {p.tracked}); output j's reference is used for feedback output j")
    lower, upper = p.limits_per_input()
    for k, name in enumerate(p.inputs):
        require(lower[k] < upper[k], f"plant.input_min = {lower[k]!r} must be below plant.input_max = {upper[k]!r} "
                f"(input {name})")
    rates = p.per_input("input_rate_max")
    for name, rate in zip(p.inputs, rates):
        require(rate > 0, f"plant.input_rate_max = {rate!r} must be > 0 (input {name}'s unit per second; inf for "
                "none)")
    problem = p.grid_and_choices_problem()
    require(not problem, problem)
    steps = p.stop_time / p.step_size
    require(steps <= MAX_STEPS, f"plant.stop_time / plant.step_size = {steps:.4g} steps is above the limit of "
            f"{MAX_STEPS:.0e} per trial (each trial keeps every sample in memory)")
    require(abs(steps - round(steps)) <= 1e-9 * steps,
            f"plant.step_size = {p.step_size} s does not divide plant.stop_time = {p.stop_time} s "
            f"({steps:.6g} steps); the horizon would become {round(steps) * p.step_size:.10g} s")
    require(r.kind in REFERENCES, f"reference.kind = {r.kind!r} must be one of {', '.join(REFERENCES)}")
    require(bool(np.all(_per_output(r.period, len(p.tracked), "reference.period") > 0)),
            f"reference.period = {r.period} must be > 0 s")
    _per_output(r.amplitude, len(p.tracked), "reference.amplitude")
    require(r.blend_time > 0, f"reference.blend_time = {r.blend_time} must be > 0 s")
    if r.kind == "csv":
        require(bool(r.file), "reference.kind = \"csv\" needs reference.file, a CSV with header time,<output names>")
        read_reference_csv(r.file, p.tracked, p.stop_time, p.n_steps + 1)
    if law.initial_input_file:
        read_time_series(law.initial_input_file, p.inputs, p.stop_time, "law.initial_input_file", p.n_steps + 1)
    exogenous = read_series_after_time(p.exogenous_file, p.stop_time, "plant.exogenous_file", p.n_steps + 1)[0] \
        if p.exogenous_file else []
    conflict = p.held_input_conflict(exogenous, p.disturbance if config.disturbance_amplitude != 0 else "")
    require(not conflict, conflict)
    entry = law_entry(law.name)
    require(set(law.options) == set(entry.options), f"law.options has {', '.join(law.options) or 'no keys'}; law "
            f"{law.name!r} has {', '.join(entry.options) or 'none'} (a LawConfig whose name changed keeps the "
            "options of its law of before: build it anew)")
    require(law.lead_samples >= 0, f"law.lead_samples = {law.lead_samples} must be >= 0")
    n_steps = int(round(p.stop_time / p.step_size))
    require(law.lead_samples < n_steps, f"law.lead_samples = {law.lead_samples} must be below the number of "
            f"steps {n_steps} (plant.stop_time / plant.step_size)")
    require(0 <= law.feedback_delay_samples < n_steps,
            f"law.feedback_delay_samples = {law.feedback_delay_samples} must be in [0, {n_steps}) samples")
    require(law.q_order >= 1, f"law.q_order = {law.q_order} must be >= 1")
    nyquist = 0.5 / p.step_size
    require(0 <= law.q_cutoff_hz < nyquist,
            f"law.q_cutoff_hz = {law.q_cutoff_hz} must be in [0, {nyquist:g}) Hz (0 = no Q filter)")
    require(law.linearisation == "pulse" or law.name in TRAJECTORY_LAWS,
            f"law.options.linearisation = {law.linearisation!r} is for {' and '.join(TRAJECTORY_LAWS)} ILC, not "
            f"law.name = {law.name!r}")
    require(config.trials >= 1, f"trials = {config.trials} must be >= 1")
    require(config.divergence_bound > 0,
            f"divergence_bound = {config.divergence_bound} must be > 0 (in the tracked outputs' unit)")
    require(math.isfinite(config.settled_after_s) and config.settled_after_s >= 0,
            f"settled_after_s = {config.settled_after_s} must be a finite time >= 0 s (where the settled error "
            "measures start)")
    require(config.seed >= 0, f"seed = {config.seed} must be >= 0 (a seed of numpy's random generators)")
    require(config.noise_std >= 0, f"noise_std = {config.noise_std} must be >= 0 (in the tracked outputs' unit)")
    gains = {k: gain_matrix(getattr(law, k), len(p.inputs), len(p.tracked), f"law.{k}") for k in GAIN_KEYS}
    used = entry.learning_gains
    require(not used or any(np.any(gains[k] != 0) for k in used), would_not_learn(law.name, used))
    if entry.check is not None:
        entry.check(config)
    return config


RUN_FOLDER_TABLE = "run_folder"
"""The table of a run folder's ``config.toml`` that gives the folder's
format (``pyilc.run.rundir.FORMAT``); not part of the configuration."""

FILE_HASHES = "file_hashes"
"""The table of a run folder's ``config.toml`` that holds the SHA-256 of
every file that defines the run (``defining_files``), by configuration
key. ``pyilc run`` writes it and checks it on a resume; it is not a
setting, and ``from_dict`` reads a configuration without it."""


def defining_files(config: RunConfig) -> dict[str, str]:
    """The files whose contents define the run, by the configuration key
    that names them: the FMU, a CSV reference, exogenous inputs and an
    initial input."""
    files = {"plant.fmu": config.plant.fmu}
    if config.reference.kind == "csv":
        files["reference.file"] = config.reference.file
    if config.plant.exogenous_file:
        files["plant.exogenous_file"] = config.plant.exogenous_file
    if config.law.initial_input_file:
        files["law.initial_input_file"] = config.law.initial_input_file
    return files


def from_dict(data: dict[str, Any]) -> RunConfig:
    """Build and validate a RunConfig from nested dictionaries. A ``[plant]``
    table that names no FMU, or one built from the flexible arm's model,
    takes the arm's FMU and signals where it gives none (``arm.ARM_PLANT``);
    for any other FMU no signal has a default. The law's keys that ``data``
    leaves out take that law's defaults (``LAW_DEFAULTS``),
    ``law.feedback_outputs`` defaults to ``plant.outputs``; a run folder's
    ``file_hashes`` table (``FILE_HASHES``) is not part of it.

    Parameters
    ----------
    data : dict
        The tables of a configuration file as nested dictionaries: the
        top-level keys and ``plant``, ``reference`` and ``law`` (see the
        configuration reference); every key left out takes its default.

    Returns
    -------
    RunConfig
        Validated: every value in range, every law key known to the law.

    Raises
    ------
    ConfigError
        An unknown key, a value of the wrong type or out of range (the
        message names the key, the value and the limit).
    PlantError
        ``plant.fmu`` cannot be read where the configuration needs its
        names (an FMU other than the arm, with no inputs or outputs named).

    Examples
    --------
    >>> config = from_dict({"trials": 10, "law": {"name": "p"}})
    >>> config.trials, config.law.psi2, config.law.lead_samples  # p's own defaults: its lead is 1.2 s at 1 ms
    (10, 0.1, 1200)
    >>> from_dict({"plant": {"step_size": 0.005}, "law": {"name": "p"}}).law.lead_samples  # 1.2 s at 5 ms
    240
    >>> from_dict({"law": {"lead_samples": -1}})
    Traceback (most recent call last):
    ...
    pyilc.errors.ConfigError: law.lead_samples = -1 must be >= 0

    The arm's FMI 3 FMU takes the arm's signals too (any other FMU names its own):

    >>> arm = from_dict({"plant": {"fmu": "build/fmi3/FlexibleArm.fmu"}}).plant
    >>> arm.inputs, arm.tracked, arm.record, arm.disturbance
    (['tau'], ['tip_angle'], ['hub_angle'], 'tau_dist')
    """
    sections = {"plant": PlantOptions, "reference": ReferenceConfig, "law": LawConfig}
    top = _check_section("", RunConfig, {k: v for k, v in data.items()
                                         if k not in sections and k not in (FILE_HASHES, RUN_FOLDER_TABLE)})
    built = {}
    for name, cls in sections.items():
        values = data.get(name, {})
        if not isinstance(values, dict):
            raise ConfigError(f"[{name}] must be a table")
        if name == "plant":
            values = with_arm_plant(values)
        if name == "law":
            entry = law_entry(values.get("name", LawConfig.name))
            given = [key for key in LEAD_KEYS if key.split(".")[1] in values]
            defaults = {k: v for k, v in entry.defaults.items() if not (given and f"law.{k}" in LEAD_KEYS)}
            values = law_table(values)
            values = {**defaults, **values, "options": _law_options(entry, values.get("options", {}))}
            values = _lead_in_samples(values, built["plant"], "" if given else f"{entry.name}'s default")
        built[name] = cls(**_check_section(name, cls, values))
    return validate(expand_arrays(RunConfig(**built, **top)))


def _lead_in_samples(values: dict[str, Any], plant: PlantOptions, origin: str) -> dict[str, Any]:
    """The ``[law]`` values with ``lead_time`` (s) turned into ``lead_samples`` at ``plant``'s step size, rounded
    to the nearest sample; ``origin`` says where a lead the user did not give came from (a law's default)."""
    if "lead_time" not in values:
        return values
    values = dict(values)
    lead_time = values.pop("lead_time")
    if "lead_samples" in values:
        raise ConfigError(f"law.lead_time = {lead_time!r} and law.lead_samples = {values['lead_samples']!r}: give "
                          "the lead one way (lead_time in s, or lead_samples)")
    where = f" ({origin})" if origin else ""
    require(_finite(lead_time) and lead_time >= 0, f"law.lead_time = {lead_time!r}{where} must be a number >= 0 s")
    h = plant.step_size
    if not (_finite(h) and h > 0 and _finite(plant.stop_time)):
        return {**values, "lead_samples": 0}  # validate names the step size
    samples = int(round(lead_time / h))
    require(samples < plant.n_steps, f"law.lead_time = {lead_time!r} s{where} is {samples} samples at plant.step_size "
            f"= {h} s: it must be below the horizon, plant.stop_time = {plant.stop_time} s; give law.lead_time or "
            "law.lead_samples")
    return {**values, "lead_samples": samples}


def expand_arrays(config: RunConfig) -> RunConfig:
    """``config`` with every name of an FMI 3 array variable among the
    driven inputs, the tracked, recorded and fed-back outputs replaced by
    its elements' channels (``u`` by ``u[1]`` .. ``u[n]``,
    ``plant.channels.expand``), read from the FMU's model description; a
    configuration whose FMU is not there, or has no arrays, is unchanged."""
    fmu = Path(config.plant.fmu)
    if not fmu.is_file():
        return config  # the plant, opened later, says what is wrong
    from ..plant.channels import expand, sized_variables
    from ..plant.description import read_fmu_description
    try:
        variables = sized_variables(read_fmu_description(fmu).modelVariables, config.plant.parameters)
    except Exception:  # not an FMU, a hostile one, or an array size refused: FmuPlant refuses it with the reason
        return config
    if not any(getattr(v, "dimensions", None) for v in variables.values()):
        return config
    p, law = config.plant, config.law
    feedback_default = law.feedback_outputs == list(p.tracked)
    given = {"plant.inputs": p.inputs, "plant.outputs": p.tracked, "plant.record": p.record,
             "law.feedback_outputs": law.feedback_outputs}
    p.inputs, p.tracked, p.record = (expand(list(names), variables) for names in (p.inputs, p.tracked, p.record))
    law.feedback_outputs = list(p.tracked) if feedback_default else expand(list(law.feedback_outputs), variables)
    expanded = {"plant.inputs": p.inputs, "plant.outputs": p.tracked, "plant.record": p.record,
                "law.feedback_outputs": law.feedback_outputs}
    for key, channels in expanded.items():
        twice = sorted({c for c in channels if channels.count(c) > 1})
        if twice:
            raise ConfigError(f"{key} = {given[key]!r} names {', '.join(twice)} twice (an array stands for all its "
                              "elements): name each channel once")
    return config


def law_table(values: dict[str, Any]) -> dict[str, Any]:
    """The ``[law]`` table as this version reads it: the keys earlier pyilc
    versions had for a law's options (``LawEntry.aliases``) moved into
    ``options``. Such a key of another law is left out where it holds that
    law's default (a ``config.toml`` of then lists every law's keys), and
    refused otherwise (a ConfigError naming it and its laws)."""
    entry = law_entry(values.get("name", LawConfig.name))
    values = dict(values)
    options = values.get("options", {})
    if not isinstance(options, dict):
        return values  # _law_options names it
    options = dict(options)
    for key, owners in legacy_law_keys().items():
        if key not in values:
            continue
        value = values.pop(key)
        if key in entry.aliases:
            option = entry.aliases[key]
            if option in options:
                raise ConfigError(f"law.{key} = {value!r} and law.options.{option} = {options[option]!r}: give it "
                                  f"once, as law.options.{option}")
            options[option] = value
        elif any(value != owner.option(owner.aliases[key]).default for owner in owners):
            names = " and ".join(owner.name for owner in owners)
            raise ConfigError(f"law.{key} = {value!r} is a key of {names} (law.options.{owners[0].aliases[key]}), "
                              f"not of law.name = {entry.name!r}: leave it out")
    return {**values, "options": options} if options or "options" in values else values


def _law_options(entry: LawEntry, given: Any) -> dict[str, Any]:
    """The law's ``[law.options]``: its entry's defaults with the given
    values, each checked against the kind of its default and its choices."""
    if not isinstance(given, dict):
        raise ConfigError(f"law.options = {given!r} must be a table of the law's own keys")
    unknown = sorted(set(given) - set(entry.options))
    if unknown:
        known = ", ".join(entry.options) or "none"
        raise ConfigError(f"unknown key{'s' if len(unknown) > 1 else ''} "
                          f"{', '.join(f'law.options.{k}' for k in unknown)}; law {entry.name!r} has options: {known}")
    options = {}
    for key in entry.options:
        option = entry.option(key)
        value = options[key] = _check_value(f"law.options.{key}", option.default, given.get(key, option.default))
        require(not option.choices or value in option.choices,
                f"law.options.{key} = {value!r} must be one of {', '.join(option.choices)}")
    return options


def for_law(data: dict[str, Any], name: str) -> RunConfig:
    """The configuration ``data`` (nested dictionaries) run with the law
    ``name``: the law keys ``data`` sets are kept, the others are the law's own.

    Parameters
    ----------
    data : dict
        A configuration as nested dictionaries (as ``from_dict`` takes it).
    name : str
        A registered law's name (``law_names()``).

    Returns
    -------
    RunConfig

    Examples
    --------
    >>> import pyilc
    >>> config = pyilc.for_law({"law": {"psi2": 0.5}}, "p")
    >>> config.law.name, config.law.psi2, config.law.phi2  # psi2 kept; phi2 is p's own (unused) default
    ('p', 0.5, 0.0)
    """
    return from_dict(law_data(data, name))


def law_data(data: dict[str, Any], name: str) -> dict[str, Any]:
    """A copy of the nested configuration ``data`` set to run the law
    ``name``: ``law.name`` set, and the law keys only other laws have (their
    ``[law.options]``, and the ``[law]`` keys earlier versions had for them)
    left out, so that one configuration serves every law of a comparison or
    a sweep."""
    entry = law_entry(name)
    data = with_settings(data, {"law.name": name})
    law = data["law"]
    for key in set(legacy_law_keys()) - set(entry.aliases):
        law.pop(key, None)
    if isinstance(law.get("options"), dict):
        law["options"] = {k: v for k, v in law["options"].items() if k in entry.options}
    return data


def with_settings(data: dict[str, Any], settings: dict[str, Any]) -> dict[str, Any]:
    """A copy of the nested configuration ``data`` with each dotted key of
    ``settings`` (such as ``law.phi2`` or ``plant.parameters.m_tip``) set
    (``law.lead_time`` replaces ``law.lead_samples``, and the reverse:
    ``LEAD_KEYS``)."""
    data = copy.deepcopy(data)
    for dotted, value in settings.items():
        if dotted in LEAD_KEYS:  # the lead set one way replaces the other
            data.get("law", {}).pop(next(k for k in LEAD_KEYS if k != dotted).split(".")[1], None)
        *path, last = dotted.split(".")
        node = data
        for part in path:
            node = node.setdefault(part, {})
        node[last] = value
    return data


def read_toml(path: Path | str, what: str = "config file") -> dict[str, Any]:
    """The tables of a TOML file; a missing file or bad TOML is a ConfigError
    naming the file."""
    import tomllib  # here: a run with no configuration file reads no TOML
    path = Path(path)
    text = read_user_text(path, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def load(path: Path | str) -> RunConfig:
    """Read a TOML run configuration.

    Parameters
    ----------
    path : str or Path
        A TOML file with the keys of ``from_dict`` (a run folder's
        ``config.toml`` is one).

    Returns
    -------
    RunConfig

    Raises
    ------
    ConfigError
        A missing or unreadable file, bad TOML, or a configuration
        ``from_dict`` refuses.

    Examples
    --------
    >>> import pyilc, pathlib, tempfile
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "run.toml"
    >>> _ = path.write_text('trials = 8\\n[law]\\nname = "p"\\n')
    >>> config = pyilc.load(path)
    >>> config.trials, config.law.name
    (8, 'p')
    """
    return from_dict(read_toml(path))


def to_toml(config: RunConfig, file_hashes: dict[str, str] | None = None) -> str:
    """The configuration as TOML text that ``load`` reads back, with the
    ``file_hashes`` table when given (a run folder's).

    Parameters
    ----------
    config : RunConfig
    file_hashes : dict of str to str, optional
        The SHA-256 of each file the configuration names, by key (a run
        folder records them to resume only on the same files).

    Returns
    -------
    str
        Every key, its value resolved (the law's defaults filled in).

    Examples
    --------
    >>> import pyilc
    >>> text = pyilc.to_toml(pyilc.from_dict({"trials": 4}))
    >>> print(text.splitlines()[0])
    trials = 4
    >>> import tomllib
    >>> pyilc.from_dict(tomllib.loads(text)) == pyilc.from_dict({"trials": 4})
    True
    """
    def value(v):
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    d = config.to_dict()
    lines = [f"{k} = {value(v)}" for k, v in d.items() if not isinstance(v, dict) or k not in ("plant", "reference", "law")]
    for section in ("plant", "reference", "law"):
        lines.append(f"\n[{section}]")
        lines += [f"{k} = {value(v)}" for k, v in d[section].items()]
    if file_hashes:
        lines.append(f"\n[{FILE_HASHES}]  # SHA-256 of the files that define the run; a resume checks them")
        lines += [f"{value(k)} = {value(v)}" for k, v in file_hashes.items()]
    return "\n".join(lines) + "\n"
