"""An experiment as every command sets it up from its configuration: the
plant with the configured signals, the reference on the time grid, and the
law (norm-optimal and gradient ILC identified on the plant itself)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .config import GAIN_KEYS, RunConfig, gain_matrix
from .errors import ConfigError
from .laws import GRADIENT_LAW_NAMES, GradientLaw, LearningLaw, NormOptimalLaw, PDGains, PulseModel, make_pd_law
from .learning import Disturbance, MeasurementNoise, TrialOutcome, run_trials
from .lifted import LiftedPlant, PlantExperiments, identify
from .realization import lifted_gain_squared
from .plant import FmuPlant, PlantOptions
from .reference import reference_signal
from .signals import ZeroPhaseLowPass


def plant_options(config: RunConfig) -> PlantOptions:
    """The plant's options: the configured inputs, every recorded output
    (tracked, fed back, then ``plant.record``), the disturbance input when
    the run has a disturbance."""
    p = config.plant
    return PlantOptions(step_size=p.step_size, stop_time=p.stop_time, parameters=dict(p.parameters),
                        inputs=tuple(p.inputs), outputs=tuple(config.recorded_outputs),
                        disturbance=(p.disturbance or None) if config.disturbance_amplitude != 0 else None,
                        rewind=p.rewind, loop=p.loop)


def open_plant(config: RunConfig) -> FmuPlant:
    """The configuration's FMU, instantiated with its signals (PlantError
    for a name the FMU lacks)."""
    return FmuPlant(Path(config.plant.fmu), plant_options(config))


def reference_trajectory(config: RunConfig) -> np.ndarray:
    """y_d of the tracked outputs on the time grid, shape (N+1, p)."""
    return reference_signal(config.reference, config.plant.outputs, plant_options(config).time_grid(),
                            config.plant.stop_time)


def disturbance(config: RunConfig) -> Disturbance:
    return Disturbance(config.disturbance_amplitude, config.seed)


def noise(config: RunConfig) -> MeasurementNoise:
    return MeasurementNoise(config.noise_std, config.seed)


def pd_gains(config: RunConfig) -> PDGains:
    """The law's gains as m-by-p matrices."""
    m, p = len(config.plant.inputs), len(config.plant.outputs)
    return PDGains(**{k: gain_matrix(getattr(config.law, k), m, p, f"law.{k}") for k in GAIN_KEYS})


def build_law(config: RunConfig, plant, cache_dir: Path | None = None, lifted: LiftedPlant | None = None,
              experiment_plant=None) -> LearningLaw:
    """The configured law for ``plant`` (its recorded outputs give the
    feedback's columns; norm-optimal and gradient ILC identify the lifted
    model on it, or take ``lifted``, one identified already; the gradient
    laws' experiments run on ``experiment_plant``, default ``plant``)."""
    law = config.law
    h = config.plant.step_size
    cutoff = law.norm_optimal_q_cutoff_hz if law.name == "norm-optimal" else law.q_cutoff_hz
    q = ZeroPhaseLowPass(cutoff, h, law.q_order) if cutoff > 0 else None
    if law.name in GRADIENT_LAW_NAMES:
        one_channel = (len(config.plant.inputs), len(config.plant.outputs)) == (1, 1)
        on_plant = law.gradient_adjoint == "plant" or (law.gradient_adjoint == "auto" and one_channel)
        block = None
        if law.name == "gradient" or not on_plant:  # |G|^2 for the fixed step, or the model itself
            block = (lifted or identify(plant, cache_dir)).block(config.plant.outputs)
        experiments = (PlantExperiments(experiment_plant or plant, config.plant.outputs) if on_plant
                       else PulseModel(block))
        try:
            return GradientLaw(law.name, experiments, h, law.gradient_step,
                               lifted_gain_squared(block) if law.name == "gradient" else None)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    if law.name == "norm-optimal":
        lifted = lifted or identify(plant, cache_dir)
        block = lifted.block(config.plant.outputs)
        try:
            return NormOptimalLaw(block, h, law.norm_optimal_weight, q, law.norm_optimal_solver)
        except ValueError as exc:
            raise ConfigError(f"law.norm_optimal_solver = {law.norm_optimal_solver!r}: {exc}") from None
    indices = [plant.options.outputs.index(name) for name in law.feedback_outputs]
    try:
        return make_pd_law(law.name, pd_gains(config), h, law.lead_samples, law.angle, indices, q,
                           law.feedback_delay_samples)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def learn(config: RunConfig, trials: int | None = None) -> list[TrialOutcome]:
    """Run the configured experiment in memory, without a run folder: every
    trial's ``TrialOutcome`` (signals, errors, factors), in order.

    Raises
    ------
    DivergenceError
        A trial passed ``divergence_bound``; the trials run so far are lost
        with it (use ``IlcRun`` to keep every finished trial on disk).
    """
    outcomes: list[TrialOutcome] = []
    with open_plant(config) as plant:
        law = build_law(config, plant)
        run_trials(plant, law, reference_trajectory(config), config.plant.outputs, trials or config.trials,
                   disturbance=disturbance(config), noise=noise(config), divergence_bound=config.divergence_bound,
                   on_trial=outcomes.append)
    return outcomes
