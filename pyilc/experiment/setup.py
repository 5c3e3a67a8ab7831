"""An experiment as every command sets it up from its configuration: the
plant with the configured signals, the reference on the time grid, and the
law (norm-optimal and gradient ILC identified on the plant itself)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .. import butterworth
from ..embedded_python import embeds_python, import_ahead
from ..errors import ConfigError
from ..feedback import LinearPD
from ..laws import LearningLaw, PDGains, TrialData
from ..laws.registry import MODEL_IMPORTS, law_entry
from ..model.lifted import SUPERPOSITION_LIMIT, LiftedPlant, PlantExperiments, check_responds, identify
from ..plant.description import read_fmu_description
from ..plant.fmu import FmuPlant
from ..plant.options import PlantOptions
from ..signals import ZeroPhaseLowPass, common_unit
from ..textfiles import time_series_on_grid
from .config import GAIN_KEYS, RunConfig, gain_matrix
from .model_update import ReidentifiedLaw
from .newton import TrajectoryLaw
from .reference import reference_signal
from .trials import Disturbance, MeasurementNoise, TrialOutcome, run_trials


def plant_options(config: RunConfig) -> PlantOptions:
    """The configured plant as the run uses it: ``config.plant``, with its
    disturbance input left unset when the run has no disturbance (so an FMU
    without that input serves).

    Parameters
    ----------
    config : RunConfig

    Returns
    -------
    PlantOptions

    Examples
    --------
    >>> import pyilc
    >>> options = pyilc.plant_options(pyilc.RunConfig())
    >>> options.disturbance, options.n_steps, options.step_size  # no disturbance; 6 s at 1 ms
    ('', 6000, 0.001)
    """
    p = config.plant
    return p if config.disturbance_amplitude != 0 else dataclasses.replace(p, disturbance="")


def time_grid(config: RunConfig) -> np.ndarray:
    """The samples t_k = k h of a trial, s (N+1 of them)."""
    return config.plant.time_grid()


def load_ahead(config: RunConfig) -> None:
    """Import and design, before an FMU opens, what the configured law will
    need once it is open (``embedded_python``'s rule): the modules its
    registry entry names (``LawEntry.imports``) and its Q filters; a
    PD-family law on a compiled FMU imports no scipy at all. An FMU that
    runs Python inside this process gets all of ``MODEL_IMPORTS`` whatever
    the law, and the law's own."""
    imports = law_entry(config.law.name).imports
    embedded = embeds_python(read_fmu_description(config.plant.fmu).generationTool)
    import_ahead(*dict.fromkeys((*MODEL_IMPORTS, *imports) if embedded else imports))
    nyquist = 0.5 / config.plant.step_size
    for cutoff in {config.law.q_cutoff_hz, config.law.options.get("q_cutoff_hz", 0.0)} - {0.0}:
        butterworth.prepare(config.law.q_order, cutoff / nyquist)


def open_plant(config: RunConfig) -> FmuPlant:
    """The configuration's FMU, instantiated with its signals and recording
    the outputs the feedback measures (PlantError for a name the FMU lacks),
    after ``load_ahead``.

    Parameters
    ----------
    config : RunConfig

    Returns
    -------
    FmuPlant
        Open: close it (``close()``, or use it in a ``with`` block).

    Raises
    ------
    PlantError
        The FMU is missing or not one pyilc can run, or lacks a variable the
        configuration names.

    Examples
    --------
    The default configuration's FMU is the arm, built by ``python -m
    fmu_build --out build``:

    >>> import numpy as np, pyilc
    >>> config = pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}})
    >>> with pyilc.open_plant(config) as plant:
    ...     trial = plant.run_trial(np.zeros((plant.options.n_steps + 1, 1)))
    >>> plant.recorded, trial.outputs.shape  # the tracked output, then the fed-back hub angle
    (('tip_angle', 'hub_angle'), (1001, 2))
    """
    load_ahead(config)
    return FmuPlant(Path(config.plant.fmu), plant_options(config), config.law.feedback_outputs)


def reference_trajectory(config: RunConfig) -> np.ndarray:
    """y_d of the tracked outputs on the time grid, shape (N+1, p), in
    their unit.

    Parameters
    ----------
    config : RunConfig

    Returns
    -------
    ndarray, shape (N+1, p)

    Examples
    --------
    >>> import pyilc
    >>> y_d = pyilc.reference_trajectory(pyilc.RunConfig())  # the paper's path of the tip, rad
    >>> y_d.shape, float(y_d[0, 0])
    ((6001, 1), 0.0)
    """
    return reference_signal(config.reference, config.plant.tracked, time_grid(config),
                            config.plant.stop_time)


def initial_input(config: RunConfig) -> np.ndarray | None:
    """The first trial's feed-forward from ``law.initial_input_file`` on the
    time grid, (N+1, m) (at the file's own time stamps its values exactly),
    or None when there is none."""
    if not config.law.initial_input_file:
        return None
    return time_series_on_grid(config.law.initial_input_file, config.plant.inputs,
                               time_grid(config), "law.initial_input_file")


def disturbance(config: RunConfig) -> Disturbance:
    return Disturbance(config.disturbance_amplitude, config.seed)


def noise(config: RunConfig) -> MeasurementNoise:
    return MeasurementNoise(config.noise_std, config.seed)


def pd_gains(config: RunConfig) -> PDGains:
    """The law's gains as m-by-p matrices."""
    m, p = len(config.plant.inputs), len(config.plant.tracked)
    return PDGains(**{k: gain_matrix(getattr(config.law, k), m, p, f"law.{k}") for k in GAIN_KEYS})


def feedback_of(config: RunConfig, factor: float) -> LinearPD | None:
    """The configured law's feedback in a trial whose angle factor is
    ``factor`` (None for a law whose registry entry names no feedback gain
    in use): the PD gains psi1, phi1 on ``law.feedback_outputs`` (columns
    of the recorded outputs), as the law runs it."""
    gains = pd_gains(config)
    if not any(gains.used(k) for k in law_entry(config.law.name).feedback_gains):
        return None
    law = config.law
    columns = [config.recorded_outputs.index(name) for name in law.feedback_outputs]
    return gains.feedback(reference_trajectory(config), columns, config.plant.step_size, factor,
                          law.feedback_delay_samples)


class ExperimentSetup:
    """What a law's builder asks of the experiment (``laws.registry.LawSetup``):
    the configuration, its Q filter and gains, the fed-back columns, the
    identified pulse responses (identified once, when first asked for, or
    ``lifted``, identified already) and experiments on the plant."""

    def __init__(self, config: RunConfig, plant, cache_dir: Path | None = None, lifted: LiftedPlant | None = None,
                 experiment_plant=None):
        self.config, self.plant, self.cache_dir = config, plant, cache_dir
        self.lifted, self.experiment_plant = lifted, experiment_plant
        self.step_size = config.plant.step_size
        self.linearisation: dict | None = None

    def q_filter(self, cutoff_hz: float) -> ZeroPhaseLowPass | None:
        return ZeroPhaseLowPass(cutoff_hz, self.step_size, self.config.law.q_order) if cutoff_hz > 0 else None

    def pd_gains(self) -> PDGains:
        return pd_gains(self.config)

    def feedback_columns(self) -> list[int]:
        return [self.plant.recorded.index(name) for name in self.config.law.feedback_outputs]

    def initial_input(self) -> np.ndarray | None:
        """``law.initial_input_file`` on the grid, (N+1, m), or None (read once)."""
        if not hasattr(self, "_initial_input"):
            self._initial_input = initial_input(self.config)
        return self._initial_input

    def pulse_response(self) -> np.ndarray:
        """The identified pulse responses of the tracked outputs, checked
        (``model.lifted.check_responds``); ``linearisation`` then says what the
        identification measured."""
        p = self.config.plant
        if self.lifted is None:
            self.lifted = identify(self.plant, self.cache_dir, p.tracked, self.initial_input())
        else:
            check_responds(self.lifted, p.inputs, p.tracked, {name: self.plant.unit(name) for name in p.inputs})
        self.linearisation = linearisation_facts(self.lifted)
        return self.lifted.block(p.tracked)

    def plant_experiments(self) -> PlantExperiments:
        return PlantExperiments(self.experiment_plant or self.plant, self.config.plant.tracked)


def build_law(config: RunConfig, plant, cache_dir: Path | None = None, lifted: LiftedPlant | None = None,
              experiment_plant=None) -> LearningLaw:
    """The configured law for ``plant``, built by its registry entry (its
    recorded outputs give the feedback's columns; model-based laws identify
    the lifted model on it, or take ``lifted``, one identified already;
    plant experiments run on ``experiment_plant``, default ``plant``).

    Parameters
    ----------
    config : RunConfig
    plant : FmuPlant
        The open plant (``open_plant``), whose recorded outputs the
        feedback reads.
    cache_dir : Path, optional
        Where a model-based law's identification is cached.
    lifted : LiftedPlant, optional
        A model identified already (``identify``), used instead of
        identifying one.
    experiment_plant : optional
        Where a gradient law's plant experiments run (default ``plant``).

    Returns
    -------
    LearningLaw
        Within the actuator's limits when the configuration sets them.

    Raises
    ------
    ConfigError
        A law that cannot be built on this plant (the message says why).

    Examples
    --------
    >>> import pyilc
    >>> config = pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}})
    >>> with pyilc.open_plant(config) as plant:
    ...     law = pyilc.build_law(config, plant)
    >>> type(law).__name__
    'PDLaw'
    """
    setup = ExperimentSetup(config, plant, cache_dir, lifted, experiment_plant)
    try:
        law = law_entry(config.law.name).build(setup)
    except ConfigError:
        raise
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    law.linearisation = setup.linearisation
    law.initial_input = setup.initial_input()
    return within_actuator(law, config)


def within_actuator(law: LearningLaw, config: RunConfig) -> LearningLaw:
    """``law`` given the plant's input limits and rate limit (``LearningLaw.input_limits``, ``input_rate_steps``)."""
    law.input_limits = config.plant.input_limits()
    law.input_rate_steps = config.plant.input_rate_steps()
    return law


def norm_optimal_q_filter(config: RunConfig) -> ZeroPhaseLowPass | None:
    """The law's option ``q_cutoff_hz`` (norm-optimal's Q filter; None at 0 or for a law without it), as the laws on
    the trajectory model apply it."""
    law = config.law
    cutoff = law.options.get("q_cutoff_hz", 0.0)
    if cutoff <= 0:
        return None
    return ZeroPhaseLowPass(cutoff, config.plant.step_size, law.q_order)


def trajectory_law(config: RunConfig, plant, reference: np.ndarray, cluster=None) -> TrajectoryLaw:
    """Norm-optimal or gradient ILC on the plant linearised along its trials (``law.options.linearisation =
    "trajectory"``), with the configuration's warm start, limits and Q filter; its columns on ``cluster`` (a
    ``pyilc.cluster.Cluster``) where given."""
    built = TrajectoryLaw(config, plant, reference, norm_optimal_q_filter(config), cluster)
    built.initial_input = initial_input(config)
    return within_actuator(built, config)


def linearisation_facts(lifted: LiftedPlant) -> dict:
    """What an identification measured of the operating point it linearised
    about: each input's superposition error (``LiftedPlant.superposition``)
    and whether the plant moves with no driven input."""
    facts = {"superposition_error": lifted.superposition, "superposition_limit": SUPERPOSITION_LIMIT,
             "moves_without_input": lifted.free is not None}
    if lifted.pulse_samples is not None:
        facts["pulses_at_s"] = [k * lifted.step_size for k in lifted.pulse_samples]
    return facts


def check_cluster_use(config: RunConfig) -> None:
    """A ConfigError unless ``config`` has work for a Dask cluster: a trajectory linearisation's columns."""
    if config.law.linearisation != "trajectory":
        raise ConfigError("a Dask scheduler runs the columns of a trajectory linearisation; "
                          f"law.options.linearisation = {config.law.linearisation!r} has none to run (leave the scheduler out)")


class Experiment:
    """An experiment set up once from its configuration, as every command
    that runs trials uses it: the open plant, the time grid, the reference
    of the tracked outputs, the law, the disturbance and the noise.

    ``with Experiment(config) as experiment: experiment.run(trials)``. The
    law is built on the plant when first asked for (``build_law``; its
    identification cached in ``cache_dir``); a caller that sets the law up
    otherwise (on a model it identified itself) assigns its own before
    ``run``. ``analyze`` uses only the plant and the reference: its trials run
    on the identified model. A ``cluster`` (``pyilc.cluster.Cluster``) runs
    a trajectory linearisation's columns (refused for any other law).

    Parameters
    ----------
    config : RunConfig
    cache_dir : Path, optional
        Where a model-based law's identification is cached.
    cluster : pyilc.cluster.Cluster, optional
        Dask workers for a trajectory linearisation's columns.

    Attributes
    ----------
    config : RunConfig
    plant : FmuPlant
    time : ndarray, shape (N+1,)
        t_k = k h, s.
    reference : ndarray, shape (N+1, p)
    disturbance : Disturbance
    noise : MeasurementNoise
    unit : str
        The tracked outputs' unit ("" when they differ or declare none).

    Examples
    --------
    >>> import pyilc
    >>> config = pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}})
    >>> with pyilc.Experiment(config) as experiment:
    ...     history = experiment.run(2)  # the trials' data, as the law sees them
    ...     grid, unit = experiment.time.shape, experiment.unit
    >>> len(history), grid, unit
    (2, (1001,), 'rad')
    """

    def __init__(self, config: RunConfig, cache_dir: Path | None = None, cluster=None):
        if cluster is not None:
            check_cluster_use(config)
        self.config, self.cache_dir, self.cluster = config, cache_dir, cluster
        self.plant = open_plant(config)
        try:
            self.time = config.plant.time_grid()
            self.reference = reference_trajectory(config)
        except BaseException:
            self.plant.close()
            raise
        self.disturbance, self.noise = disturbance(config), noise(config)
        tracked = config.plant.tracked
        self.unit = common_unit({name: self.plant.unit(name) for name in tracked}, tracked)
        self._law: LearningLaw | None = None

    @property
    def law(self) -> LearningLaw:
        if self._law is None and self.config.law.linearisation == "trajectory":
            self._law = trajectory_law(self.config, self.plant, self.reference, self.cluster)
        if self._law is None:
            law = build_law(self.config, self.plant, self.cache_dir)
            if self.config.law.model_update == "every-trial":
                law = ReidentifiedLaw(self.config, self.plant, law,
                                      lambda lifted: build_law(self.config, self.plant, lifted=lifted))
            self._law = law
        return self._law

    @law.setter
    def law(self, law: LearningLaw) -> None:
        self._law = law

    def run(self, trials: int, history: list[TrialData] | None = None,
            on_trial: Callable[[TrialOutcome], None] | None = None) -> list[TrialData]:
        """Trials ``len(history)`` to ``trials - 1`` of the law on the plant
        (``run_trials``, with the configuration's disturbance, noise and
        divergence bound); returns the history."""
        return run_trials(self.plant, self.law, self.reference, self.config.plant.tracked, trials, history,
                          self.disturbance, self.noise, self.config.divergence_bound, on_trial, self.unit,
                          self.config.settled_after_s)

    def close(self) -> None:
        """Free the plant (before plotting: see ``IlcRun.run``)."""
        self.plant.close()

    def __enter__(self) -> Experiment:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
