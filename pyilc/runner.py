"""An ILC run: trials on the plant, the learning law between them, every
finished trial written to its run folder as it happens so a run can resume."""

from __future__ import annotations

import dataclasses
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from . import __version__
from .config import RunConfig
from .convergence import LearningSummary, summarise
from .errors import DivergenceError
from .experiment import build_law, disturbance, noise, open_plant, reference_trajectory
from .learning import TrialOutcome, run_trials, zero_input_error
from .plots import plot_convergence, plot_tracking
from .rundir import RunFolder, TrialMetrics
from .signals import ErrorMeasures, common_unit


@dataclass
class RunResult:
    """A run's trials and its baseline.

    ``zero_input`` is the error of a trial with no input at all (no
    feed-forward, feedback or disturbance); ``stopped`` says why the run
    ended early ("" when it ran every trial); ``units`` maps each tracked
    output and input to the unit its FMU declares; ``law_details`` is what
    the law chose when it was set up (``LearningLaw.details``: norm-optimal
    ILC's solver and realisation, a gradient law's adjoint).
    """

    out_dir: Path
    metrics: list[TrialMetrics] = field(default_factory=list)
    stopped: str = ""
    zero_input: ErrorMeasures | None = None
    units: dict[str, str] = field(default_factory=dict)
    law_details: dict = field(default_factory=dict)

    def summary(self) -> LearningSummary:
        """Reductions and convergence speed of the finished trials."""
        if self.zero_input is None:
            raise ValueError("the run has no zero-input baseline")
        return summarise([m.rms_error for m in self.metrics], self.zero_input.rms)


def metrics_of(outcome: TrialOutcome, outputs: list[str]) -> TrialMetrics:
    s = outcome.size
    return TrialMetrics(outcome.index, s.max_abs, s.rms, s.rms_after_half_s, s.max_abs_after_half_s,
                        outcome.factors.cos_beta, outcome.factors.feedforward, outcome.trial.wall_s,
                        {name: (m.rms, m.max_abs) for name, m in zip(outputs, outcome.per_output)},
                        outcome.experiments)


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
        self.folder = RunFolder(self.out_dir)

    def finished_metrics(self) -> list[TrialMetrics]:
        """Metrics of the trials already on disk."""
        return self.folder.load_finished(self.config.plant.outputs)[1]

    def run(self, progress: bool = True) -> RunResult:
        """Run (or resume) up to ``config.trials`` trials; write all outputs.
        The FMU, its signals and the law are checked before anything is written."""
        cfg = self.config
        outputs = cfg.plant.outputs
        result = RunResult(self.out_dir)
        with open_plant(cfg) as plant:
            y_d = reference_trajectory(cfg)
            law = build_law(cfg, plant)
            result.law_details = law.details()
            result.units = {name: plant.unit(name) for name in [*outputs, *cfg.plant.inputs]}
            self.folder.check_or_write_config(cfg)
            history, result.metrics = self.folder.load_finished(outputs)
            result.zero_input = zero_input_error(plant, y_d, outputs)
            bar = tqdm(total=cfg.trials, initial=len(history), unit="trial", desc=cfg.law.name, leave=False,
                       disable=not progress or None)

            def save(outcome: TrialOutcome) -> None:
                self.folder.save_trial(outcome.index, time=outcome.trial.time, u=outcome.trial.u, u_ff=outcome.u_ff,
                                       y=outcome.y, y_measured=outcome.y_measured, e_measured=outcome.e_measured,
                                       recorded=outcome.trial.outputs, reference=y_d,
                                       output_names=list(outputs), recorded_names=list(plant.options.outputs),
                                       input_names=list(cfg.plant.inputs))
                m = metrics_of(outcome, outputs)
                self.folder.append_history(m)
                result.metrics.append(m)
                bar.set_postfix(rms=f"{m.rms_error:.3e}", max=f"{m.max_abs_error:.3e}", refresh=False)
                bar.update()

            try:
                run_trials(plant, law, y_d, outputs, cfg.trials, history, disturbance(cfg), noise(cfg),
                           cfg.divergence_bound, on_trial=save, unit=common_unit(result.units, outputs))
            except DivergenceError as exc:
                result.stopped = (f"stopped: {exc}; the {len(result.metrics)} finished trials are in "
                                  f"{self.out_dir}")
            finally:
                bar.close()
        self._write_products(result)
        if result.stopped:
            raise DivergenceError(result.stopped, result)
        return result

    def _write_products(self, result: RunResult) -> None:
        if not result.metrics:
            return
        cfg = self.config
        z = self.folder.load_trial(result.metrics[-1].trial)
        self.folder.write_u_final(z["time"], z["u"], cfg.plant.inputs)
        m0, mN = result.metrics[0], result.metrics[-1]
        self.folder.write_summary({
            "config": cfg.to_dict(),
            "units": result.units,
            "versions": {"pyilc": __version__, "python": sys.version.split()[0], "platform": platform.platform(),
                         **_package_versions()},
            "trials_finished": len(result.metrics),
            "stopped": result.stopped or None,
            "first": dataclasses.asdict(m0), "final": dataclasses.asdict(mN),
            "zero_input": dataclasses.asdict(result.zero_input),
            "rms_reduction": m0.rms_error / mN.rms_error if mN.rms_error > 0 else None,
            "rms_reduction_vs_zero_input": (result.zero_input.rms / mN.rms_error if mN.rms_error > 0 else None),
            "rms_after_0.5s_reduction": (m0.rms_error_after_half_s / mN.rms_error_after_half_s
                                         if mN.rms_error_after_half_s > 0 else None),
            "learning": dataclasses.asdict(result.summary()),
            "law_details": result.law_details,
            "wall_s_total": sum(m.wall_s for m in result.metrics),
            "experiments_total": sum(m.experiments for m in result.metrics),
            "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        })
        unit = common_unit(result.units, cfg.plant.outputs)
        plot_convergence({cfg.law.name: result.metrics}, self.out_dir / "convergence.png", unit)
        plot_tracking(self.folder, [m.trial for m in result.metrics], self.out_dir / "tracking.png",
                      {name: result.units.get(name, "") for name in cfg.plant.outputs})


def _package_versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version
    out = {}
    for name in ("fmpy", "numpy", "scipy"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            pass
    return out
