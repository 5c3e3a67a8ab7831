"""Run configuration: a TOML file with every knob, defaults reproducing the
paper's experiment on Table 1's arm. Every value is checked on load; an
error names the key, the value and the limit."""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .laws import ANGLE_REALISATIONS, LAW_NAMES, PD_LAW_GAINS

REFERENCES = ("sine", "smooth-sine")

LAW_DEFAULTS: dict[str, dict[str, float | int]] = {
    "p": {"psi1": 0.0, "phi1": 0.0, "psi2": 0.1, "phi2": 0.0, "lead_samples": 1200, "q_cutoff_hz": 1.5},
    "d": {"psi1": 0.0, "phi1": 0.0, "psi2": 0.0, "phi2": 0.2, "lead_samples": 450, "q_cutoff_hz": 1.5},
    "pd": {"psi1": 0.0, "phi1": 0.0, "psi2": 0.1, "phi2": 0.1, "lead_samples": 600, "q_cutoff_hz": 1.5},
    "cl-pd": {"psi1": 5.0, "phi1": 0.1, "psi2": 0.0, "phi2": 0.0, "lead_samples": 0, "q_cutoff_hz": 0.5},
    "ocl-pd": {"psi1": 0.5, "phi1": 0.02, "psi2": 0.0, "phi2": 0.2, "lead_samples": 450, "q_cutoff_hz": 1.5},
    "ocl-pd-beta": {"psi1": 0.5, "phi1": 0.02, "psi2": 0.0, "phi2": 0.2, "lead_samples": 450, "q_cutoff_hz": 1.5},
}
"""Each PD-family law's own defaults for the keys of ``LAW_PER_LAW_KEYS``,
from ``pyilc tune --law NAME --vary m_tip=0.1,0.3`` on the default
experiment (README, "Each law's defaults"). A key the configuration leaves
out takes the value of its law; a key it sets applies to whichever law runs.
``ocl-pd`` shares ``ocl-pd-beta``'s gains, so the two differ only by the
angle factors."""

LAW_PER_LAW_KEYS = ("psi1", "phi1", "psi2", "phi2", "lead_samples", "q_cutoff_hz")


@dataclass
class PlantConfig:
    fmu: str = "build/fmi2/FlexibleArm.fmu"
    step_size: float = 1e-3
    stop_time: float = 6.0
    parameters: dict[str, float] = field(default_factory=dict)
    rewind: str = "auto"


@dataclass
class ReferenceConfig:
    """``sine``: y_d = amplitude sin(2 pi t / period), the paper's
    sin(pi t/3) by default; ``smooth-sine``: the same after a quintic blend
    from rest over ``blend_time`` seconds."""

    kind: str = "sine"
    amplitude: float = 1.0
    period: float = 6.0
    blend_time: float = 0.5


@dataclass
class LawConfig:
    """Gains use the paper's names: psi (P) and phi (D), 1 = feedback in
    trial i+1, 2 = learning from trial i. The defaults here are
    ``ocl-pd-beta``'s; ``from_dict`` gives every other law its own
    (``LAW_DEFAULTS``) for the keys a configuration leaves out. ``q_cutoff_hz`` is the Q filter of
    the PD-family laws, ``norm_optimal_q_cutoff_hz`` that of norm-optimal ILC
    (0 = none); ``norm_optimal_weight`` is relative to |G|_2^2."""

    name: str = "ocl-pd-beta"
    psi1: float = 0.5
    phi1: float = 0.02
    psi2: float = 0.0
    phi2: float = 0.2
    lead_samples: int = 450
    angle: str = "latest"
    feedback_output: str = "tip_angle"
    q_cutoff_hz: float = 1.5
    q_order: int = 2
    norm_optimal_weight: float = 1e-10
    norm_optimal_q_cutoff_hz: float = 0.0


@dataclass
class RunConfig:
    plant: PlantConfig = field(default_factory=PlantConfig)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    law: LawConfig = field(default_factory=LawConfig)
    trials: int = 30
    divergence_bound: float = 100.0
    disturbance_amplitude: float = 0.0
    noise_std: float = 0.0
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _check_section(name: str, cls, values: dict[str, Any]):
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ConfigError(f"unknown key{'s' if len(unknown) > 1 else ''} {', '.join(f'{name}.{k}' if name else k for k in unknown)}; "
                          f"known: {', '.join(sorted(known))}")
    kwargs = {}
    for key, value in values.items():
        default = getattr(cls(), key)
        where = f"{name}.{key}" if name else key
        if isinstance(default, bool) or default is None:
            kwargs[key] = value
        elif isinstance(default, int) and not isinstance(default, bool):
            if not isinstance(value, int) or isinstance(value, bool):
                raise ConfigError(f"{where} = {value!r} must be an integer")
            kwargs[key] = value
        elif isinstance(default, float):
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ConfigError(f"{where} = {value!r} must be a finite number")
            kwargs[key] = float(value)
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise ConfigError(f"{where} = {value!r} must be a string")
            kwargs[key] = value
        elif isinstance(default, dict):
            if not isinstance(value, dict):
                raise ConfigError(f"{where} must be a table of NAME = VALUE")
            for k, v in value.items():
                if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                    raise ConfigError(f"{where}.{k} = {v!r} must be a finite number")
            kwargs[key] = dict(value)
        else:
            kwargs[key] = value
    return cls(**kwargs)


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def validate(config: RunConfig) -> RunConfig:
    """Range checks across the whole configuration; returns it unchanged."""
    p, r, law = config.plant, config.reference, config.law
    _require(p.step_size > 0, f"plant.step_size = {p.step_size} must be > 0 s")
    _require(p.stop_time >= 2 * p.step_size, f"plant.stop_time = {p.stop_time} must be >= 2 * plant.step_size")
    _require(p.rewind in ("auto", "state", "reset"), f"plant.rewind = {p.rewind!r} must be auto, state or reset")
    _require(r.kind in REFERENCES, f"reference.kind = {r.kind!r} must be one of {', '.join(REFERENCES)}")
    _require(r.period > 0, f"reference.period = {r.period} must be > 0 s")
    _require(r.blend_time > 0, f"reference.blend_time = {r.blend_time} must be > 0 s")
    _require(law.name in LAW_NAMES, f"law.name = {law.name!r} must be one of {', '.join(LAW_NAMES)}")
    _require(law.angle in ANGLE_REALISATIONS, f"law.angle = {law.angle!r} must be one of {', '.join(ANGLE_REALISATIONS)}")
    _require(law.lead_samples >= 0, f"law.lead_samples = {law.lead_samples} must be >= 0")
    n_steps = int(round(p.stop_time / p.step_size))
    _require(law.lead_samples < n_steps, f"law.lead_samples = {law.lead_samples} must be below the number of "
             f"steps {n_steps} (plant.stop_time / plant.step_size)")
    _require(law.q_order >= 1, f"law.q_order = {law.q_order} must be >= 1")
    nyquist = 0.5 / p.step_size
    _require(0 <= law.q_cutoff_hz < nyquist,
             f"law.q_cutoff_hz = {law.q_cutoff_hz} must be in [0, {nyquist:g}) Hz (0 = no Q filter)")
    _require(0 <= law.norm_optimal_q_cutoff_hz < nyquist,
             f"law.norm_optimal_q_cutoff_hz = {law.norm_optimal_q_cutoff_hz} must be in [0, {nyquist:g}) Hz "
             "(0 = no Q filter)")
    _require(law.norm_optimal_weight > 0, f"law.norm_optimal_weight = {law.norm_optimal_weight} must be > 0")
    _require(config.trials >= 1, f"trials = {config.trials} must be >= 1")
    _require(config.divergence_bound > 0, f"divergence_bound = {config.divergence_bound} must be > 0 rad")
    _require(config.noise_std >= 0, f"noise_std = {config.noise_std} must be >= 0 rad")
    used = PD_LAW_GAINS.get(law.name, ())
    _require(not used or any(getattr(law, k) for k in used),
             f"law {law.name!r} uses {', '.join(used)}, all 0: it would not learn; set "
             + " or ".join(f"law.{k}" for k in used))
    return config


def from_dict(data: dict[str, Any]) -> RunConfig:
    """Build and validate a RunConfig from nested dictionaries. The law's
    keys that ``data`` leaves out take that law's defaults (``LAW_DEFAULTS``)."""
    sections = {"plant": PlantConfig, "reference": ReferenceConfig, "law": LawConfig}
    top = {k: v for k, v in data.items() if k not in sections}
    config = _check_section("", RunConfig, top)
    for name, cls in sections.items():
        values = data.get(name, {})
        if not isinstance(values, dict):
            raise ConfigError(f"[{name}] must be a table")
        if name == "law":
            values = {**LAW_DEFAULTS.get(values.get("name", LawConfig.name), {}), **values}
        setattr(config, name, _check_section(name, cls, values))
    return validate(config)


def for_law(data: dict[str, Any], name: str) -> RunConfig:
    """The configuration ``data`` (nested dictionaries) run with the law
    ``name``: the law keys ``data`` sets are kept, the others are the law's own."""
    return from_dict(with_settings(data, {"law.name": name}))


def with_settings(data: dict[str, Any], settings: dict[str, Any]) -> dict[str, Any]:
    """A copy of the nested configuration ``data`` with each dotted key of
    ``settings`` (such as ``law.phi2`` or ``plant.parameters.m_tip``) set."""
    data = copy.deepcopy(data)
    for dotted, value in settings.items():
        *path, last = dotted.split(".")
        node = data
        for part in path:
            node = node.setdefault(part, {})
        node[last] = value
    return data


def read_toml(path: Path | str, what: str = "config file") -> dict[str, Any]:
    """The tables of a TOML file; a missing file or bad TOML is a ConfigError
    naming the file."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{what} {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def load(path: Path | str) -> RunConfig:
    """Read a TOML run configuration."""
    return from_dict(read_toml(path))


def to_toml(config: RunConfig) -> str:
    """The configuration as TOML text that ``load`` reads back."""
    def value(v):
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return repr(v)

    d = config.to_dict()
    lines = [f"{k} = {value(v)}" for k, v in d.items() if not isinstance(v, dict) or k not in ("plant", "reference", "law")]
    for section in ("plant", "reference", "law"):
        lines.append(f"\n[{section}]")
        lines += [f"{k} = {value(v)}" for k, v in d[section].items()]
    return "\n".join(lines) + "\n"
