"""Gain search over a law's tune grid (its registry entry's; for the
PD-family laws the PD gains of both parts, the Q cut-off and the lead): the
point that minimises the worst error after N trials over a set of plant
variations, among the points whose error never rises after trial 3 on any
of them. Each trial runs with the configured disturbance and noise.

Each candidate's error per trial is its exact prediction for the linear
plant; it is obtained by running the candidate on the FMU itself through the
plant wrapper (at 6000 samples that is faster than iterating the lifted
model, and it is the same number: see ``pyilc analyze``).
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from ..convergence import no_rise_after_trial_3
from ..errors import ConfigError, RunStoppedError
from ..experiment.config import RunConfig, to_toml, validate
from ..experiment.setup import Experiment
from ..laws.registry import law_entry, tunable_law_names

def _flat_keys(grid: dict) -> list[str]:
    return [k for key in grid for k in (key if isinstance(key, tuple) else (key,))]


def grid_with(config: RunConfig, values: dict[str, list[float]]) -> dict:
    """The law's own tune grid (its registry entry's) with the listed values
    of some of its keys; a key that goes with others (the feedback pair
    psi1, phi1) replaces their tuples by the product of the lists, the
    others' values taken from the grid's tuples. A key whose configured
    value is an integer takes whole numbers only."""
    base = law_entry(config.law.name).tune_grid
    if base is None:
        raise ConfigError(f"law {config.law.name!r} has no tune grid")
    known = _flat_keys(base)
    if "lead_samples" in values and "lead_time" in known:  # the lead in samples, as the grid's lead in s
        values = {**{k: v for k, v in values.items() if k != "lead_samples"},
                  "lead_time": [v * config.plant.step_size for v in values["lead_samples"]]}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ConfigError(f"grid keys {', '.join(unknown)} are not among {', '.join(known)}")

    def typed(key: str) -> list:
        if isinstance(_law_value(config, key), int):
            whole = [int(v) for v in values[key]]
            if any(w != v for w, v in zip(whole, values[key])):
                raise ConfigError(f"grid {key} = {values[key]} must be whole numbers")
            return whole
        return [float(v) for v in values[key]]

    grid = {}
    for key, options in base.items():
        if isinstance(key, tuple) and any(k in values for k in key):
            columns = [typed(k) if k in values else sorted({t[i] for t in options}) for i, k in enumerate(key)]
            grid[key] = list(itertools.product(*columns))
        elif not isinstance(key, tuple) and key in values:
            grid[key] = typed(key)
        else:
            grid[key] = list(options)
    return grid


def grid_points(grid: dict) -> list[dict]:
    """Every point of ``grid`` as {law key: value}, in the grid's key order."""
    points = []
    for combination in itertools.product(*grid.values()):
        point = {}
        for key, value in zip(grid, combination):
            point.update(zip(key, value) if isinstance(key, tuple) else [(key, value)])
        points.append(point)
    return points


def _law_value(config: RunConfig, key: str):
    law = config.law
    if key == "lead_time":
        return law.lead_samples * config.plant.step_size
    return getattr(law, key) if key in {f.name for f in dataclasses.fields(law)} else law.options[key]


def with_law_values(config: RunConfig, values: dict) -> RunConfig:
    """``config`` with the law keys of ``values`` set (a law's own keys in ``law.options``; ``lead_time``, s, as
    ``lead_samples`` at the configuration's step size, rounded to the nearest)."""
    if "lead_time" in values:
        lead_time = values["lead_time"]
        values = {k: v for k, v in values.items() if k != "lead_time"}
        values["lead_samples"] = int(round(lead_time / config.plant.step_size))
    fields = {f.name for f in dataclasses.fields(config.law)}
    options = {**config.law.options, **{k: v for k, v in values.items() if k not in fields}}
    return dataclasses.replace(config, law=dataclasses.replace(
        config.law, options=options, **{k: v for k, v in values.items() if k in fields}))


@dataclass
class Candidate:
    """One grid point: its law ``values`` and how it did over the plant variations."""

    values: dict
    worst_final_rms: float = float("nan")
    monotone: bool = False
    reduction: float = float("nan")

    def law_values(self) -> dict:
        return dict(self.values)


def rms_per_trial(config: RunConfig, trials: int) -> list[float]:
    """RMS error (over the tracked outputs) of each trial of ``config``'s law;
    stops early past the divergence bound."""
    rms: list[float] = []
    with Experiment(config) as experiment:
        try:
            experiment.run(trials, on_trial=lambda o: rms.append(o.size.rms_error))
        except RunStoppedError:
            pass
    return rms


def tune(config: RunConfig, variations: list[dict[str, float]], grid: dict | None = None,
         trials: int | None = None, progress: bool = False) -> list[Candidate]:
    """Evaluate every grid point on every plant variation (FMU parameters on
    top of ``config.plant.parameters``); returns the candidates, best first.
    ``grid`` defaults to the law's own (its registry entry's); ``progress`` shows a
    progress bar on a terminal."""
    grid = grid or law_entry(config.law.name).tune_grid
    if grid is None:
        raise ConfigError(f"law {config.law.name!r} has no tune grid: pyilc tune searches "
                          f"{', '.join(tunable_law_names())}")
    trials = trials or config.trials
    points = []  # every point's configurations, all checked before the first run
    for values in grid_points(grid):
        c = Candidate(values)
        try:
            configs = [validate(dataclasses.replace(
                with_law_values(config, values),
                plant=dataclasses.replace(config.plant, parameters={**config.plant.parameters, **variation})))
                for variation in variations or [{}]]
        except ConfigError as exc:
            raise ConfigError(f"grid point {c.law_values()}: {exc} (set the grid with --grid NAME=V1,V2)") from None
        points.append((c, configs))
    candidates = []
    for c, configs in tqdm(points, unit="point", desc="tune", leave=False, disable=not progress or None):
        finals, reductions, monotone = [], [], True
        for trial_config in configs:
            rms = rms_per_trial(trial_config, trials)
            if len(rms) < trials:
                monotone, finals = False, [float("inf")]
                break
            finals.append(rms[-1])
            reductions.append(rms[0] / rms[-1])
            monotone = monotone and no_rise_after_trial_3(rms)
        c.worst_final_rms, c.monotone = max(finals), monotone
        c.reduction = min(reductions) if reductions else float("nan")
        candidates.append(c)
    return sorted(candidates, key=lambda c: (not c.monotone, c.worst_final_rms))


def write_results(candidates: list[Candidate], config: RunConfig, out: Path) -> Path:
    """``out/tune.csv`` (every point) and ``out/tuned.toml`` (the best, a
    config ``pyilc run`` accepts); returns the config path."""
    out.mkdir(parents=True, exist_ok=True)
    with (out / "tune.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        keys = list(candidates[0].values) if candidates else []
        writer.writerow([*keys, "worst_final_rms", "monotone", "reduction"])
        for c in candidates:
            writer.writerow([*(c.values[k] for k in keys), c.worst_final_rms, c.monotone, c.reduction])
    best = candidates[0]
    tuned = with_law_values(config, best.law_values())
    path = out / "tuned.toml"
    path.write_text(to_toml(validate(tuned)))
    return path
