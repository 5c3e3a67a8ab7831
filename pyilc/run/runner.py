"""An ILC run: trials on the plant, the learning law between them, every
finished trial written to its run folder as it happens so a run can resume."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import platform
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .. import __version__
from ..convergence import LearningSummary, summarise
from ..embedded_python import import_ahead
from ..errors import ConfigError, RunStoppedError
from ..experiment.config import RunConfig, has_input_limits
from ..experiment.setup import Experiment, check_cluster_use
from ..experiment.trials import TrialOutcome, zero_input_error
from ..laws.registry import TRAJECTORY_LAWS, law_entry
from ..model.trajectory import linearisation_bytes
from ..signals import ErrorMeasures
from .history import RunHistory, TrialMetrics, settled_column
from .plots import save_run_figures
from .rundir import RunFolder, file_hashes


@dataclass
class RunResult:
    """A run's trials and its baseline, as ``IlcRun.run`` returns them.

    Attributes
    ----------
    out_dir : Path or None
        The run folder (None for a run in memory, ``learn``).
    history : RunHistory
        The finished trials' records (numpy columns, ``plot()``,
        ``to_csv()``; ``metrics`` is its list of ``TrialMetrics``).
    stopped : str
        Why the run ended early ("" when it ran every trial).
    zero_input : ErrorMeasures or None
        The error of a trial with no input at all (no feed-forward,
        feedback or disturbance), the tracked outputs' unit.
    units : dict of str to str
        Each tracked output's and input's unit, as its FMU declares it.
    law_details : dict
        What the law chose when it was set up (``LearningLaw.details``:
        norm-optimal ILC's solver and realisation, a gradient law's
        adjoint, a trajectory model's perturbation).
    notes : list of str
        What the user should know of the folder (a recovered trial,
        nothing to run).
    ran : int
        The trials this call ran (the others were resumed).
    outcomes : list of TrialOutcome
        Each trial's signals (input, outputs, errors, the angle factors),
        in order, for a run in memory (``learn``); a run folder keeps them
        in its ``trials/`` instead (empty here).

    Examples
    --------
    >>> import pyilc, tempfile
    >>> result = pyilc.IlcRun(pyilc.from_dict({"trials": 2, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}}), tempfile.mkdtemp()).run(progress=False, plots=False)
    >>> result.ran, len(result.history), result.units, round(result.zero_input.rms_error, 4)
    (2, 2, {'tip_angle': 'rad', 'tau': 'N.m'}, 0.5416)
    """

    out_dir: Path | None
    history: RunHistory = field(default_factory=RunHistory)
    stopped: str = ""
    zero_input: ErrorMeasures | None = None
    units: dict[str, str] = field(default_factory=dict)
    law_details: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    ran: int = 0
    outcomes: list[TrialOutcome] = field(default_factory=list)

    @property
    def metrics(self) -> list[TrialMetrics]:
        """The finished trials' records, in order (``history.records``)."""
        return self.history.records

    def record(self, m: TrialMetrics) -> None:
        """Add the record of a trial this call just ran."""
        self.metrics.append(m)
        self.ran += 1

    def summary(self) -> LearningSummary:
        """Reductions and convergence speed of the finished trials."""
        if self.zero_input is None:
            raise ValueError("the run has no zero-input baseline")
        return summarise(self.history.rms_error, self.zero_input.rms_error)


class IlcRun:
    """One learning run in ``out_dir``.

    Parameters
    ----------
    config : RunConfig
    out_dir : Path
        Created if missing. If it holds a run with the same configuration
        (``trials`` may differ), the run resumes after its last finished trial.
    scheduler : str, optional
        The address of a Dask scheduler whose workers run the columns of the
        trajectory linearisations beside this process (the same numbers as
        local processes give; refused for a law without one).

    Examples
    --------
    >>> import pyilc, tempfile
    >>> config = pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}})
    >>> out = tempfile.mkdtemp() + "/run"
    >>> result = pyilc.IlcRun(config, out).run(progress=False, plots=False)
    >>> result.history.rms_error.round(4), result.units["tip_angle"], result.stopped
    (array([0.4201, 0.2191, 0.1796]), 'rad', '')

    The same configuration with one more trial resumes the folder:

    >>> more = pyilc.from_dict({"trials": 4, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}})
    >>> result = pyilc.IlcRun(more, out).run(progress=False, plots=False)
    >>> result.ran, len(result.history)
    (1, 4)
    """

    def __init__(self, config: RunConfig, out_dir: Path | str, scheduler: str | None = None):
        self.config = config
        self.out_dir = Path(out_dir)
        self.scheduler = scheduler
        self.folder = RunFolder(self.out_dir)
        self._last_trial: TrialOutcome | None = None
        self._stopped_by: type[RunStoppedError] = RunStoppedError

    def finished_metrics(self) -> list[TrialMetrics]:
        """Metrics of the intact trials already on disk."""
        return self.folder.load_finished(self.config.plant.tracked, limited=has_input_limits(self.config),
                                         settled_after_s=self.config.settled_after_s).metrics

    def run(self, progress: bool = True, plots: bool = True) -> RunResult:
        """Run (or resume) up to ``config.trials`` trials; write all outputs
        (without ``plots``, all but convergence.png and tracking.png: for
        scripted use, where the figures are most of a short run's time).

        The destination, the FMU, its signals and the law are checked before
        anything is written; one process at a time writes the folder (a
        second is refused); a resume checks that the files that define the
        run still hold what they held, and runs again the trials after a torn
        history row or a missing or truncated trial file. A run that fails
        before its first trial finishes leaves a new folder as it found it.

        Parameters
        ----------
        progress : bool
            Draw a progress bar of the trials on a terminal.
        plots : bool
            Write convergence.png and tracking.png.

        Returns
        -------
        RunResult
            Every finished trial of the folder (resumed ones included).

        Raises
        ------
        ConfigError, PlantError, RunFolderError
            Refused before anything is written (the message says what and why).
        DivergenceError
            A trial passed ``divergence_bound``; the finished trials are on disk.
        """
        cfg = self.config
        outputs = cfg.plant.tracked
        result = RunResult(self.out_dir, RunHistory(outputs=list(outputs), settled_after_s=cfg.settled_after_s))
        self.folder.check_destination()
        check_capacity(cfg, self.out_dir)
        if self.scheduler:
            check_cluster_use(cfg)
        if progress:
            import_ahead("tqdm")  # the bar's library
        with self._cluster() as cluster, Experiment(cfg, cluster=cluster) as experiment:
            plant, law = experiment.plant, experiment.law
            result.law_details = law.details()
            if law.linearisation is not None:
                result.law_details["linearisation"] = law.linearisation
            result.units = {name: plant.unit(name) for name in [*outputs, *cfg.plant.inputs]}
            result.history.unit = experiment.unit
            hashes = file_hashes(cfg)
            with self.folder.lock():
                created = False
                try:
                    try:
                        created = self.folder.check_or_write_config(cfg, hashes)
                        self._learn(experiment, result, progress)
                    except BaseException:
                        if not result.metrics:
                            self.folder.discard(created)
                        raise
                    result.law_details.update(law.details())  # what the law counted over the trials, too
                    experiment.close()  # before the plots (embedded_python's rule)
                    if result.ran or not (self.out_dir / "summary.json").exists():
                        self._write_products(result, plots)
                finally:  # the group commit's last sync: at the end, and when interrupted (Ctrl-C included)
                    self.folder.sync()
        if result.stopped:
            raise self._stopped_by(result.stopped, result)
        return result

    @contextlib.contextmanager
    def _cluster(self):
        """The Dask cluster at ``scheduler`` while the run lasts (None without one)."""
        if not self.scheduler:
            yield None
            return
        from ..cluster import connect  # a run without a scheduler never imports it
        with connect(self.scheduler) as cluster:
            yield cluster

    def _learn(self, experiment: Experiment, result: RunResult, progress: bool) -> None:
        """The trials after the folder's intact ones, each saved as it finishes."""
        cfg, plant, law, y_d = self.config, experiment.plant, experiment.law, experiment.reference
        outputs = cfg.plant.tracked
        finished = self.folder.load_finished(outputs, (plant.options.n_steps + 1, len(cfg.plant.inputs)),
                                             has_input_limits(cfg), cfg.settled_after_s)
        if finished.problem:
            result.notes.append(f"{finished.problem}: the trials from trial {len(finished.metrics)} on are run "
                                f"again ({len(finished.metrics)} intact trials kept)")
        self.folder.recover(finished)
        history, result.history.records = finished.data, finished.metrics
        if len(history) >= cfg.trials:
            result.notes.append(f"{self.out_dir} already holds {len(history)} finished trials (trials = "
                                f"{cfg.trials}); nothing was run")
        law.restore_state(finished.law_state, len(history))
        result.zero_input = zero_input_error(plant, y_d, outputs, cfg.settled_after_s)
        bar = None
        if progress:  # tqdm is imported only to draw a bar: its import reads the installed packages' metadata
            from tqdm import tqdm
            bar = tqdm(total=cfg.trials, initial=min(len(history), cfg.trials), unit="trial", desc=cfg.law.name,
                       leave=False, disable=None)

        def save(outcome: TrialOutcome) -> None:
            self.folder.save_trial(outcome.index, outcome.law_state, time=outcome.trial.time, u=outcome.trial.u,
                                   u_ff=outcome.u_ff, y=outcome.y, y_measured=outcome.y_measured,
                                   e_measured=outcome.e_measured, recorded=outcome.trial.outputs, reference=y_d,
                                   output_names=list(outputs), recorded_names=list(plant.recorded),
                                   input_names=list(cfg.plant.inputs))
            self._last_trial = outcome
            m = TrialMetrics.of_outcome(outcome, outputs, plant.input_limits, self.folder.counts_fmu_steps)
            self.folder.append_history(m, cfg.settled_after_s)
            result.record(m)
            if bar is not None:
                bar.set_postfix(rms=f"{m.rms_error:.3e}", max=f"{m.max_abs_error:.3e}", refresh=False)
                bar.update()

        try:
            experiment.run(cfg.trials, history, on_trial=save)
        except RunStoppedError as exc:  # a divergence, or an update the law could not compute
            self._stopped_by = type(exc)
            result.stopped = (f"stopped: {exc}; the {len(result.metrics)} finished trials are in "
                              f"{self.out_dir}")
        finally:
            if bar is not None:
                bar.close()
        growth = error_growth_note(cfg, result.metrics, experiment.unit)
        if growth:
            result.notes.append(growth)
            if result.stopped:
                result.stopped += f". {growth[0].upper()}{growth[1:]}"
        if len(result.metrics) > 1 and all(m.rms_error == result.zero_input.rms_error for m in result.metrics) \
                and not cfg.noise_std and not cfg.disturbance_amplitude:
            result.notes.append(f"no trial's tracked outputs ({', '.join(outputs)}) differ from their response to no "
                                f"input: the law's inputs ({', '.join(cfg.plant.inputs)}) never moved them. A dead "
                                "zone the inputs stay inside (gains too small for the plant's units?), an input held "
                                "at 0 that the plant needs (plant.fixed_inputs), or saturation")

    def _write_products(self, result: RunResult, plots: bool = True) -> None:
        if not result.metrics:
            return
        cfg = self.config
        last = self._last_trial  # the final trial, if this call ran it; else from its file
        if last is None or last.index != result.metrics[-1].trial:
            z = self.folder.load_trial(result.metrics[-1].trial)
            time_grid, u = z["time"], z["u"]
        else:
            time_grid, u = last.trial.time, last.trial.u
        self.folder.write_u_final(time_grid, u, cfg.plant.inputs)
        m0, mN = result.metrics[0], result.metrics[-1]
        summary = {
            "config": cfg.to_dict(),
            "units": result.units,
            "versions": {"pyilc": __version__, "python": sys.version.split()[0], "platform": platform_name(),
                         **_package_versions()},
            "trials_finished": len(result.metrics),
            "stopped": result.stopped or None,
            "first": dataclasses.asdict(m0), "final": dataclasses.asdict(mN),
            "zero_input": dataclasses.asdict(result.zero_input),
            "rms_reduction": m0.rms_error / mN.rms_error if mN.rms_error > 0 else None,
            "rms_reduction_vs_zero_input": (result.zero_input.rms_error / mN.rms_error if mN.rms_error > 0 else None),
            settled_column("rms", cfg.settled_after_s) + "_reduction": (
                m0.rms_error_settled / mN.rms_error_settled if mN.rms_error_settled > 0 else None),
            "learning": dataclasses.asdict(result.summary()),
            "law_details": result.law_details,
            "wall_s_total": sum(m.wall_s for m in result.metrics),
            "experiments_total": sum(m.experiments for m in result.metrics),
            "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        undefined: list[str] = []
        summary = _defined(summary, "", undefined)
        if undefined:
            settled = [k for k in undefined if "_settled" in k and cfg.plant.stop_time <= cfg.settled_after_s]
            others = [k for k in undefined if k not in settled]
            summary["notes"] = ([f"null (no sample after settled_after_s = {cfg.settled_after_s:g} s: the horizon is "
                                 f"{cfg.plant.stop_time:g} s): {', '.join(settled)}"] if settled else []) + \
                ([f"null (undefined for this run): {', '.join(others)}"] if others else [])
        self.folder.write_summary(summary)
        if not plots:
            return
        save_run_figures(self.folder, result.history, cfg.law.name,
                         {name: result.units.get(name, "") for name in cfg.plant.tracked})


def _defined(value, where: str, undefined: list[str]):
    """``value`` with every float that is not finite replaced by None, its key added to ``undefined``."""
    if isinstance(value, float) and not math.isfinite(value):
        undefined.append(where)
        return None
    if isinstance(value, dict):
        return {k: _defined(v, f"{where}.{k}" if where else str(k), undefined) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_defined(v, f"{where}[{i}]", undefined) for i, v in enumerate(value)]
    return value


def trial_file_bytes(config: RunConfig) -> int:
    """Bytes of one trial file (its float arrays): time, u, u_ff, the
    tracked outputs, measured, errors, reference and every recorded output."""
    n = int(round(config.plant.stop_time / config.plant.step_size)) + 1
    m, p, r = len(config.plant.inputs), len(config.plant.tracked), len(config.recorded_outputs)
    return 8 * n * (1 + 2 * m + 4 * p + r)


ERROR_GROWTH = 1.1
"""The rise of the RMS error from one trial to the next (a factor) that a monotone law's run reports (``error_growth_note``)."""


def learn(config: RunConfig, trials: int | None = None, cache_dir: Path | None = None) -> RunResult:
    """Run the configured experiment in memory, without a run folder; a
    model-based law's identification is cached in ``cache_dir``.

    Parameters
    ----------
    config : RunConfig
    trials : int, optional
        How many trials (default ``config.trials``).
    cache_dir : Path, optional
        Where a model-based law's identification is cached.

    Returns
    -------
    RunResult
        As ``IlcRun.run`` returns it, without a folder (``out_dir`` None):
        the trials' records and baseline, and their signals in
        ``outcomes`` (input, outputs, errors in the tracked outputs' unit,
        the angle factors applied).

    Raises
    ------
    DivergenceError, UpdateError
        A trial passed ``divergence_bound``, or the law could not compute
        its update; the error's ``result`` keeps the finished trials.

    Examples
    --------
    >>> import pyilc
    >>> result = pyilc.learn(pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}}))
    >>> [round(float(e), 4) for e in result.history.rms_error]  # RMS error of the tip, rad
    [0.4201, 0.2191, 0.1796]
    >>> result.outcomes[-1].u_ff.shape, result.out_dir  # the last feed-forward, 1001 samples of tau
    ((1001, 1), None)
    """
    outputs = config.plant.tracked
    result = RunResult(None, RunHistory(outputs=list(outputs), settled_after_s=config.settled_after_s))
    stopped_by: type[RunStoppedError] = RunStoppedError
    with Experiment(config, cache_dir) as experiment:
        plant = experiment.plant
        result.law_details = experiment.law.details()
        result.units = {name: plant.unit(name) for name in [*outputs, *config.plant.inputs]}
        result.history.unit = experiment.unit
        result.zero_input = zero_input_error(plant, experiment.reference, outputs, config.settled_after_s)

        def keep(outcome: TrialOutcome) -> None:
            result.outcomes.append(outcome)
            result.record(TrialMetrics.of_outcome(outcome, outputs, plant.input_limits))

        try:
            experiment.run(trials or config.trials, on_trial=keep)
        except RunStoppedError as exc:
            stopped_by, result.stopped = type(exc), str(exc)
    growth = error_growth_note(config, result.metrics, experiment.unit)
    if growth:
        result.notes.append(growth)
    if result.stopped:
        raise stopped_by(result.stopped, result)
    return result


def error_growth_note(config: RunConfig, metrics: list[TrialMetrics], unit: str = "") -> str | None:
    """What a run of a law whose error cannot grow on its model (``LawEntry.monotone``) says when its RMS error grew
    anyway, by more than ``ERROR_GROWTH`` and above 1e-6 of the first trial's (not round-off at the floor): the
    plant is not the linear model the law learns on; None otherwise, and for a run with a Q filter, noise or a
    disturbance, where the error may grow on a linear plant too."""
    law = config.law
    filtered = law.q_cutoff_hz or law.options.get("q_cutoff_hz")
    if not law_entry(law.name).monotone or filtered or config.noise_std or config.disturbance_amplitude:
        return None
    rms = [m.rms_error for m in metrics]
    for before, after, trial in zip(rms, rms[1:], [m.trial for m in metrics[1:]]):
        if after > ERROR_GROWTH * before and after > 1e-6 * rms[0]:
            unit = f" {unit}" if unit else ""
            if law.linearisation == "trajectory":
                model = "the plant linearised along the first trial"
                advice = 'law.options.model_update = "every-trial" linearises it along each trial'
            elif law.name not in TRAJECTORY_LAWS:
                model = "a pulse response about one operating point"
                advice = (f"{' and '.join(TRAJECTORY_LAWS)} ILC with law.options.linearisation = \"trajectory\" "
                          'and law.options.model_update = "every-trial" linearise it along each trial')
            else:
                model = "a pulse response about one operating point"
                advice = ('law.options.linearisation = "trajectory" with law.options.model_update = "every-trial" '
                          "linearises it along each trial")
            return (f"the RMS error grew from {before:.4g}{unit} (trial {trial - 1}) to {after:.4g}{unit} (trial "
                    f"{trial}), which {law.name} cannot do on the linear plant its model describes: the plant is "
                    f"not that model ({model}; friction, a limit or a dead zone?). {advice}")
    return None


def check_capacity(config: RunConfig, out_dir: Path) -> None:
    """A ConfigError, before anything runs, when the run's trial files would
    not fit on the disk of ``out_dir``, or the trials it keeps in memory
    (every trial's u, y and e, and one trial's signals; with
    ``law.options.linearisation = "trajectory"`` the model's matrices,
    ``linearisation_bytes``) in the memory that is free."""
    n = int(round(config.plant.stop_time / config.plant.step_size)) + 1
    m, p = len(config.plant.inputs), len(config.plant.tracked)
    disk = config.trials * trial_file_bytes(config)
    memory = 8 * n * (config.trials * (m + 2 * p) + 4 * (m + len(config.recorded_outputs)))
    existing = Path(out_dir)
    while not existing.exists() and existing.parent != existing:
        existing = existing.parent
    free_disk = shutil.disk_usage(existing).free
    if disk > free_disk:
        raise ConfigError(f"{config.trials} trials of {n} samples need about {_size(disk)} of trial files; "
                          f"{existing} has {_size(free_disk)} free (shorten plant.stop_time, coarsen plant.step_size "
                          "or run fewer trials)")
    check_memory(config, memory)


def check_memory(config: RunConfig, trials_bytes: int = 0) -> None:
    """A ConfigError, before anything runs, when the trials' ``trials_bytes`` and, with ``law.options.linearisation =
    "trajectory"``, the model's matrices (``linearisation_bytes``) would not fit in the memory that is free."""
    n = int(round(config.plant.stop_time / config.plant.step_size)) + 1
    m, p = len(config.plant.inputs), len(config.plant.tracked)
    memory = trials_bytes
    free_memory = _available_memory()
    model = linearisation_bytes(n - 1, m, p) if config.law.linearisation == "trajectory" else 0
    if free_memory is not None and model > 0 and memory + model > free_memory:
        raise ConfigError(f"law.options.linearisation = \"trajectory\" on {n - 1} steps needs about {_size(model)} of "
                          f"memory for the plant linearised along a trial (its N x N responses, the lifted G and G^T G: "
                          f"about 40 N^2 bytes per input and output), beside {_size(memory)} for the trials; "
                          f"{_size(free_memory)} is available (coarsen plant.step_size or shorten plant.stop_time)")
    if free_memory is not None and memory > free_memory:
        raise ConfigError(f"{config.trials} trials of {n} samples need about {_size(memory)} of memory; "
                          f"{_size(free_memory)} is available (shorten plant.stop_time, coarsen plant.step_size "
                          "or run fewer trials)")


def _available_memory() -> int | None:
    """MemAvailable of /proc/meminfo, bytes (None where there is none)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} TB"


def platform_name() -> str:
    """The operating system and machine, as ``platform.platform()`` names them
    ("Linux-6.1.0-x86_64-with-glibc2.36"), without the processor's name it
    asks ``uname -p`` for in a subprocess (20 ms of a short run's time), which
    Linux leaves blank or gives as the machine's name, so that ``platform()``
    leaves it out there too; elsewhere ``platform.platform()`` itself."""
    if platform.system() != "Linux":
        return platform.platform()
    libc, version = platform.libc_ver()
    return "-".join([platform.system(), platform.release(), platform.machine()]
                    + (["with", libc + version] if libc else []))


def _package_versions() -> dict[str, str]:
    """The versions of the packages a run's numbers come from, as the modules
    state them (reading the installed packages' metadata instead costs more
    than the imports)."""
    import fmpy
    import numpy

    from ..versions import scipy_version
    return {"fmpy": fmpy.__version__, "numpy": numpy.__version__, "scipy": scipy_version()}
