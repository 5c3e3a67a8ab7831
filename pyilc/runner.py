"""An ILC run: trials on the plant, the learning law between them, every
finished trial written to disk as it happens so a run can resume."""

from __future__ import annotations

import csv
import dataclasses
import json
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .config import RunConfig, load, to_toml
from .convergence import LearningSummary, summarise
from .errors import ConfigError, DivergenceError
from .laws import LearningLaw, NormOptimalLaw, PDGains, TrialData, make_pd_law
from .plant import FmuPlant, PlantOptions
from .reference import reference_signal
from .signals import ErrorMeasures, ZeroPhaseLowPass, error_measures

TIP = "tip_angle"
HUB = "hub_angle"
HISTORY_FIELDS = ("trial", "max_abs_error", "rms_error", "rms_error_after_0.5s", "max_abs_error_after_0.5s",
                  "cos_beta", "factor", "wall_s")


@dataclass
class TrialMetrics:
    trial: int
    max_abs_error: float
    rms_error: float
    rms_error_after_half_s: float
    max_abs_error_after_half_s: float
    cos_beta: float
    factor: float
    wall_s: float

    def row(self) -> list:
        return [self.trial, self.max_abs_error, self.rms_error, self.rms_error_after_half_s,
                self.max_abs_error_after_half_s, self.cos_beta, self.factor, self.wall_s]


@dataclass
class RunResult:
    """A run's trials and its baseline.

    ``zero_input`` is the error of a trial with no input at all (no
    feed-forward, feedback or disturbance); ``stopped`` says why the run
    ended early ("" when it ran every trial).
    """

    out_dir: Path
    metrics: list[TrialMetrics] = field(default_factory=list)
    stopped: str = ""
    zero_input: ErrorMeasures | None = None

    def summary(self) -> LearningSummary:
        """Reductions and convergence speed of the finished trials."""
        if self.zero_input is None:
            raise ValueError("the run has no zero-input baseline")
        return summarise([m.rms_error for m in self.metrics], self.zero_input.rms)


def plant_options(config: RunConfig) -> PlantOptions:
    outputs = [TIP, HUB]
    if config.law.feedback_output not in outputs:
        outputs.append(config.law.feedback_output)
    p = config.plant
    return PlantOptions(step_size=p.step_size, stop_time=p.stop_time, parameters=dict(p.parameters),
                        output_names=tuple(outputs), rewind=p.rewind)


def build_law(config: RunConfig, plant: FmuPlant) -> LearningLaw:
    law = config.law
    h = config.plant.step_size
    cutoff = law.norm_optimal_q_cutoff_hz if law.name == "norm-optimal" else law.q_cutoff_hz
    q = ZeroPhaseLowPass(cutoff, h, law.q_order) if cutoff > 0 else None
    if law.name == "norm-optimal":
        from .analysis import identify
        return NormOptimalLaw(identify(plant).responses[TIP], h, law.norm_optimal_weight, q)
    gains = PDGains(law.psi1, law.phi1, law.psi2, law.phi2)
    index = plant.options.output_names.index(law.feedback_output)
    try:
        return make_pd_law(law.name, gains, h, law.lead_samples, law.angle, index, q)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


class Disturbance:
    """Iteration-varying disturbance torque, N.m: trial i gets
    A (1 + 0.2 r_i) sin(2 pi t / 2 s + p_i) + 0.2 A r'_i with r_i, r'_i standard
    normal and p_i uniform, drawn from a generator seeded per trial."""

    def __init__(self, amplitude: float, seed: int):
        self.amplitude, self.seed = amplitude, seed

    def __call__(self, trial: int, time_grid: np.ndarray) -> np.ndarray | None:
        if self.amplitude == 0:
            return None
        rng = np.random.default_rng([self.seed, trial, 1])
        r, offset, phase = rng.standard_normal(), rng.standard_normal(), rng.uniform(0, 2 * np.pi)
        return self.amplitude * ((1 + 0.2 * r) * np.sin(np.pi * time_grid + phase) + 0.2 * offset)


class NoisyFeedback:
    """Adds the trial's measurement noise to the outputs a feedback sees."""

    def __init__(self, inner, noise: np.ndarray):
        self.inner, self.noise = inner, noise

    def reset(self) -> None:
        self.inner.reset()

    def __call__(self, k: int, outputs: np.ndarray) -> float:
        return self.inner(k, outputs + self.noise[k])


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


class IlcRun:
    """One learning run in ``out_dir``.

    Parameters
    ----------
    config : RunConfig
    out_dir : Path
        Created if missing. If it holds a run with the same configuration
        (``trials`` may differ), the run resumes after its last finished trial.
    """

    def __init__(self, config: RunConfig, out_dir: Path | str):
        self.config = config
        self.out_dir = Path(out_dir)
        self.trials_dir = self.out_dir / "trials"

    # ---- files ---------------------------------------------------------

    def _check_or_write_config(self) -> None:
        path = self.out_dir / "config.toml"
        if path.exists():
            saved = load(path).to_dict()
            difference = _config_difference(saved, self.config.to_dict())
            if difference:
                raise ConfigError(f"{self.out_dir} holds a run with another configuration ({difference}); "
                                  "use another --out folder")
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.trials_dir.mkdir(exist_ok=True)
        path.write_text(to_toml(self.config))

    def _load_finished(self) -> tuple[list[TrialData], list[TrialMetrics]]:
        history_path = self.out_dir / "history.csv"
        if not history_path.exists():
            return [], []
        with history_path.open() as f:
            rows = list(csv.DictReader(f))
        data, metrics = [], []
        for row in rows:
            i = int(row["trial"])
            npz = self.trials_dir / f"trial_{i:04d}.npz"
            if not npz.exists():
                break
            z = np.load(npz)
            data.append(TrialData(z["u"], z["y_measured"], z["e_measured"]))
            metrics.append(TrialMetrics(i, float(row["max_abs_error"]), float(row["rms_error"]),
                                        float(row["rms_error_after_0.5s"]), float(row["max_abs_error_after_0.5s"]),
                                        float(row["cos_beta"]), float(row["factor"]), float(row["wall_s"])))
        return data, metrics

    def finished_metrics(self) -> list[TrialMetrics]:
        """Metrics of the trials already on disk."""
        return self._load_finished()[1]

    def _append_history(self, m: TrialMetrics) -> None:
        path = self.out_dir / "history.csv"
        new = not path.exists()
        with path.open("a", newline="") as f:
            writer = csv.writer(f)
            if new:
                writer.writerow(HISTORY_FIELDS)
            writer.writerow([m.trial] + [repr(float(x)) for x in m.row()[1:]])

    # ---- the loop ------------------------------------------------------

    def run(self, progress: bool = True) -> RunResult:
        """Run (or resume) up to ``config.trials`` trials; write all outputs."""
        cfg = self.config
        self._check_or_write_config()
        history, metrics = self._load_finished()
        result = RunResult(self.out_dir, metrics)
        options = plant_options(cfg)
        time_grid = options.time_grid()
        y_d = reference_signal(cfg.reference, time_grid)
        disturbance = Disturbance(cfg.disturbance_amplitude, cfg.seed)
        with FmuPlant(Path(cfg.plant.fmu), options) as plant:
            law = build_law(cfg, plant)
            result.zero_input = error_measures(y_d - plant.run_trial(np.zeros(len(time_grid))).output(TIP),
                                               time_grid)
            bar = _progress(cfg.trials, len(history), progress)
            try:
                for i in range(len(history), cfg.trials):
                    factors = law.factors(history)
                    u_ff = law.feedforward(history, len(time_grid))
                    noise = (np.random.default_rng([cfg.seed, i, 2]).normal(0, cfg.noise_std, (len(time_grid), len(options.output_names)))
                             if cfg.noise_std > 0 else None)
                    fb = law.feedback(history, y_d)
                    if fb is not None and noise is not None:
                        fb = NoisyFeedback(fb, noise)
                    trial = plant.run_trial(u_ff, fb, disturbance(i, time_grid))
                    y = trial.output(TIP)
                    y_meas = y + (noise[:, 0] if noise is not None else 0.0)
                    e, e_meas = y_d - y, y_d - y_meas
                    np.savez(self.trials_dir / f"trial_{i:04d}.npz", time=time_grid, u=trial.u, u_ff=u_ff,
                             y=y, y_measured=y_meas, e_measured=e_meas, hub=trial.output(HUB), reference=y_d)
                    size = error_measures(e, time_grid)
                    m = TrialMetrics(i, size.max_abs, size.rms, size.rms_after_half_s, size.max_abs_after_half_s,
                                     factors.cos_beta, factors.feedforward, trial.wall_s)
                    self._append_history(m)
                    history.append(TrialData(trial.u, y_meas, e_meas))
                    metrics.append(m)
                    bar.update(m)
                    if not np.all(np.isfinite(trial.outputs)) or m.max_abs_error > cfg.divergence_bound:
                        raise DivergenceError(
                            f"trial {i}: max |e| = {m.max_abs_error:.4g} rad exceeds divergence_bound = "
                            f"{cfg.divergence_bound:g} rad; the {len(metrics)} finished trials are in {self.out_dir}")
            except DivergenceError as exc:
                result.stopped = f"stopped: {exc}"
            finally:
                bar.close()
        self._write_products(result, time_grid)
        if result.stopped:
            raise DivergenceError(result.stopped, result)
        return result

    def _write_products(self, result: RunResult, time_grid: np.ndarray) -> None:
        from .plots import plot_convergence, plot_tracking
        if not result.metrics:
            return
        last = result.metrics[-1].trial
        z = np.load(self.trials_dir / f"trial_{last:04d}.npz")
        with (self.out_dir / "u_final.csv").open("w") as f:
            f.write('"time","tau"\n')
            for t, u in zip(z["time"], z["u"]):
                f.write(f"{float(t)!r},{float(u)!r}\n")
        m0, mN = result.metrics[0], result.metrics[-1]
        summary = {
            "config": self.config.to_dict(),
            "versions": {"pyilc": __version__, "python": sys.version.split()[0], "platform": platform.platform(),
                         **_package_versions()},
            "trials_finished": len(result.metrics),
            "stopped": result.stopped or None,
            "first": m0.__dict__, "final": mN.__dict__,
            "zero_input": dataclasses.asdict(result.zero_input),
            "rms_reduction": m0.rms_error / mN.rms_error if mN.rms_error > 0 else None,
            "rms_reduction_vs_zero_input": (result.zero_input.rms / mN.rms_error if mN.rms_error > 0 else None),
            "rms_after_0.5s_reduction": (m0.rms_error_after_half_s / mN.rms_error_after_half_s
                                         if mN.rms_error_after_half_s > 0 else None),
            "learning": dataclasses.asdict(result.summary()),
            "wall_s_total": sum(m.wall_s for m in result.metrics),
            "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        (self.out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
        plot_convergence({self.config.law.name: result.metrics}, self.out_dir / "convergence.png")
        plot_tracking(self.trials_dir, [m.trial for m in result.metrics], self.out_dir / "tracking.png")


def _package_versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version
    out = {}
    for name in ("fmpy", "numpy", "scipy"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            pass
    return out


class _progress:
    """A one-line progress bar on stderr (silent when not a terminal or off)."""

    def __init__(self, total: int, done: int, enabled: bool):
        self.total, self.done = total, done
        self.enabled = enabled and sys.stderr.isatty()

    def update(self, m: TrialMetrics) -> None:
        self.done += 1
        if self.enabled:
            width = 30
            filled = int(width * self.done / self.total)
            sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] trial {self.done}/{self.total} "
                             f"rms {m.rms_error:.3e} rad  max {m.max_abs_error:.3e} rad")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
