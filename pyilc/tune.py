"""Gain search: the PD gains of both parts, the Q cut-off and the lead that
minimise the worst error after N trials over a set of plant variations,
among the points whose error never rises after trial 3 on any of them.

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

from .config import RunConfig, to_toml, validate
from .convergence import no_rise_after_trial_3
from .errors import ConfigError, DivergenceError
from .experiment import build_law, open_plant, reference_trajectory
from .learning import run_trials

_OPEN_CLOSED_GRID = {
    "feedback": [(0.5, 0.02), (1.0, 0.05)],
    "psi2": [0.0],
    "phi2": [0.1, 0.15, 0.2, 0.3],
    "lead_samples": [300, 450],
    "q_cutoff_hz": [1.5, 2.0],
}

LAW_GRIDS = {
    "p": {"feedback": [(0.0, 0.0)], "psi2": [0.05, 0.1, 0.2], "phi2": [0.0],
          "lead_samples": [600, 900, 1200], "q_cutoff_hz": [1.0, 1.5]},
    "d": {"feedback": [(0.0, 0.0)], "psi2": [0.0], "phi2": [0.1, 0.2, 0.3],
          "lead_samples": [300, 450, 600], "q_cutoff_hz": [1.0, 1.5]},
    "pd": {"feedback": [(0.0, 0.0)], "psi2": [0.05, 0.1, 0.2], "phi2": [0.1, 0.2],
           "lead_samples": [300, 600, 900], "q_cutoff_hz": [1.5]},
    "cl-pd": {"feedback": [(0.05, 0.5), (1.0, 0.5), (5.0, 0.1), (5.0, 0.5)], "psi2": [0.0], "phi2": [0.0],
              "lead_samples": [0], "q_cutoff_hz": [0.5, 1.0]},
    "ocl-pd": _OPEN_CLOSED_GRID,
    "ocl-pd-beta": _OPEN_CLOSED_GRID,
}
"""Per PD-family law: the (psi1, phi1) pairs and the values of the other law
keys searched by default (the gains a law does not use are 0). Tuned on the
arm: on another FMU give the grid with ``grid_with``."""

GRID_KEYS = ("psi1", "phi1", "psi2", "phi2", "lead_samples", "q_cutoff_hz")


def grid_with(base: dict, values: dict[str, list[float]]) -> dict:
    """``base`` with the listed values of some keys of ``GRID_KEYS``; psi1 or
    phi1 replaces the feedback pairs by the product of the two lists (the
    other list taken from the base pairs' values)."""
    unknown = sorted(set(values) - set(GRID_KEYS))
    if unknown:
        raise ConfigError(f"grid keys {', '.join(unknown)} are not among {', '.join(GRID_KEYS)}")
    grid = {k: list(v) for k, v in base.items()}
    for key in ("psi2", "phi2", "q_cutoff_hz"):
        if key in values:
            grid[key] = [float(v) for v in values[key]]
    if "lead_samples" in values:
        leads = [int(v) for v in values["lead_samples"]]
        if any(lead != v for lead, v in zip(leads, values["lead_samples"])):
            raise ConfigError(f"grid lead_samples = {values['lead_samples']} must be whole numbers of samples")
        grid["lead_samples"] = leads
    if "psi1" in values or "phi1" in values:
        psi1 = values.get("psi1", sorted({a for a, _ in base["feedback"]}))
        phi1 = values.get("phi1", sorted({b for _, b in base["feedback"]}))
        grid["feedback"] = [(float(a), float(b)) for a in psi1 for b in phi1]
    return grid


@dataclass
class Candidate:
    psi1: float
    phi1: float
    psi2: float
    phi2: float
    lead_samples: int
    q_cutoff_hz: float
    worst_final_rms: float = float("nan")
    monotone: bool = False
    reduction: float = float("nan")

    def law_values(self) -> dict:
        return {k: getattr(self, k) for k in ("psi1", "phi1", "psi2", "phi2", "lead_samples", "q_cutoff_hz")}


def rms_per_trial(config: RunConfig, trials: int) -> list[float]:
    """RMS error (over the tracked outputs) of each trial of ``config``'s law;
    stops early past the divergence bound."""
    rms: list[float] = []
    with open_plant(config) as plant:
        law = build_law(config, plant)
        try:
            run_trials(plant, law, reference_trajectory(config), config.plant.outputs, trials,
                       divergence_bound=config.divergence_bound, on_trial=lambda o: rms.append(o.size.rms))
        except DivergenceError:
            pass
    return rms


def tune(config: RunConfig, variations: list[dict[str, float]], grid: dict | None = None,
         trials: int | None = None, progress: bool = False) -> list[Candidate]:
    """Evaluate every grid point on every plant variation (FMU parameters on
    top of ``config.plant.parameters``); returns the candidates, best first.
    ``grid`` defaults to the law's own in ``LAW_GRIDS``; ``progress`` shows a
    progress bar on a terminal."""
    grid = grid or LAW_GRIDS[config.law.name]
    trials = trials or config.trials
    points = []  # every point's configurations, all checked before the first run
    for (psi1, phi1), psi2, phi2, lead, fc in itertools.product(grid["feedback"], grid["psi2"], grid["phi2"],
                                                                grid["lead_samples"], grid["q_cutoff_hz"]):
        c = Candidate(psi1, phi1, psi2, phi2, lead, fc)
        try:
            configs = [validate(dataclasses.replace(
                config, law=dataclasses.replace(config.law, **c.law_values()),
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
        names = [f.name for f in dataclasses.fields(Candidate)]
        writer.writerow(names)
        for c in candidates:
            writer.writerow([getattr(c, n) for n in names])
    best = candidates[0]
    tuned = dataclasses.replace(config, law=dataclasses.replace(config.law, **best.law_values()))
    path = out / "tuned.toml"
    path.write_text(to_toml(validate(tuned)))
    return path
