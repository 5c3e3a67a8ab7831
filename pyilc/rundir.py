"""A run folder on disk: ``config.toml``, ``history.csv`` (one row per
finished trial, written as it happens), ``trials/trial_NNNN.npz``,
``u_final.csv`` and ``summary.json`` (``shared/design.md`` section 6).
Everything a resumed run needs is read back from here."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .config import RunConfig, load, to_toml
from .errors import ConfigError
from .laws import TrialData

HISTORY_FIELDS = ("trial", "max_abs_error", "rms_error", "rms_error_after_0.5s", "max_abs_error_after_0.5s",
                  "cos_beta", "factor", "wall_s", "experiments")
"""The columns of ``history.csv`` before the per-output ones
(``rms_error:<name>``, ``max_abs_error:<name>`` for every tracked output)."""


@dataclass
class TrialMetrics:
    """One row of ``history.csv``: errors over all tracked outputs (their
    unit), the angle factor applied in the trial and its wall time (rewind
    plus stepping), s; ``per_output`` maps each tracked output to its
    (RMS, max |e|); ``experiments`` the plant experiments the trial cost
    (itself and a gradient law's)."""

    trial: int
    max_abs_error: float
    rms_error: float
    rms_error_after_half_s: float
    max_abs_error_after_half_s: float
    cos_beta: float
    factor: float
    wall_s: float
    per_output: dict[str, tuple[float, float]] = field(default_factory=dict)
    experiments: int = 1

    def row(self) -> list:
        values = [self.max_abs_error, self.rms_error, self.rms_error_after_half_s, self.max_abs_error_after_half_s,
                  self.cos_beta, self.factor, self.wall_s]
        per_output = [repr(float(x)) for pair in self.per_output.values() for x in pair]
        return [self.trial] + [repr(float(x)) for x in values] + [self.experiments] + per_output


def history_fields(outputs: list[str]) -> list[str]:
    return [*HISTORY_FIELDS, *[f"{kind}:{name}" for name in outputs for kind in ("rms_error", "max_abs_error")]]


def _config_difference(a: dict, b: dict, prefix: str = "") -> str | None:
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key), b.get(key)
        if isinstance(va, dict) and isinstance(vb, dict) and key in ("plant", "reference", "law"):
            found = _config_difference(va, vb, f"{prefix}{key}.")
            if found:
                return found
        elif va != vb and key != "trials":
            return f"{prefix}{key}: {va!r} in the folder, {vb!r} now"
    return None


class RunFolder:
    """The files of one run in ``path``."""

    def __init__(self, path: Path | str):
        self.path = Path(path)
        self.trials_dir = self.path / "trials"
        self.history_path = self.path / "history.csv"

    def check_or_write_config(self, config: RunConfig) -> None:
        """Write ``config.toml``, or check that the folder's run has the same
        configuration (``trials`` may differ); nothing is written when it has not."""
        path = self.path / "config.toml"
        if path.exists():
            difference = _config_difference(load(path).to_dict(), config.to_dict())
            if difference:
                raise ConfigError(f"{self.path} holds a run with another configuration ({difference}); "
                                  "use another --out folder")
        self.path.mkdir(parents=True, exist_ok=True)
        self.trials_dir.mkdir(exist_ok=True)
        path.write_text(to_toml(config))

    def trial_path(self, index: int) -> Path:
        return self.trials_dir / f"trial_{index:04d}.npz"

    def load_finished(self, outputs: list[str]) -> tuple[list[TrialData], list[TrialMetrics]]:
        """The finished trials (each with its row and its file), in order."""
        if not self.history_path.exists():
            return [], []
        with self.history_path.open() as f:
            rows = list(csv.DictReader(f))
        data, metrics = [], []
        for row in rows:
            i = int(row["trial"])
            npz = self.trial_path(i)
            if not npz.exists():
                break
            z = np.load(npz)
            data.append(TrialData(z["u"], z["y_measured"], z["e_measured"]))
            per_output = {name: (float(row[f"rms_error:{name}"]), float(row[f"max_abs_error:{name}"]))
                          for name in outputs if f"rms_error:{name}" in row}
            metrics.append(TrialMetrics(i, float(row["max_abs_error"]), float(row["rms_error"]),
                                        float(row["rms_error_after_0.5s"]), float(row["max_abs_error_after_0.5s"]),
                                        float(row["cos_beta"]), float(row["factor"]), float(row["wall_s"]),
                                        per_output, int(row.get("experiments") or 1)))
        return data, metrics

    def append_history(self, m: TrialMetrics) -> None:
        new = not self.history_path.exists()
        with self.history_path.open("a", newline="") as f:
            writer = csv.writer(f)
            if new:
                writer.writerow(history_fields(list(m.per_output)))
            writer.writerow(m.row())

    def save_trial(self, index: int, **arrays: np.ndarray) -> None:
        np.savez(self.trial_path(index), **arrays)

    def load_trial(self, index: int):
        return np.load(self.trial_path(index))

    def write_u_final(self, time: np.ndarray, u: np.ndarray, inputs: list[str]) -> Path:
        """``u_final.csv``: ``time,<inputs>``, replayable with ``fmpy simulate --input-file``."""
        path = self.path / "u_final.csv"
        u = u[:, None] if u.ndim == 1 else u
        with path.open("w") as f:
            f.write(",".join(f'"{name}"' for name in ["time", *inputs]) + "\n")
            for t, row in zip(time, u):
                f.write(",".join(repr(float(x)) for x in (t, *row)) + "\n")
        return path

    def write_summary(self, summary: dict[str, Any]) -> None:
        (self.path / "summary.json").write_text(json.dumps(summary, indent=2))
