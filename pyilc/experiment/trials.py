"""The one trial loop: a law's trials on a plant (an ``FmuPlant``, or the
lifted model's ``LiftedTrials``), with the iteration-varying disturbance and
the measurement noise of the run, the error measured on the tracked outputs,
and a callback for every finished trial. ``pyilc run``, the gain search and
the analysis's predictions all run it."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import DivergenceError
from ..feedback import LinearPD, linear_pd_of
from ..laws import Factors, LearningLaw, TrialData
from ..plant.trial import Trial
from ..signals import SETTLED_AFTER_S, ErrorMeasures, error_measures


class Disturbance:
    """Iteration-varying additive disturbance on the plant's disturbance
    input, in its unit: trial i gets A (1 + 0.2 r_i) sin(2 pi t / 2 s + p_i)
    + 0.2 A r'_i with r_i, r'_i standard normal and p_i uniform, drawn from a
    generator seeded per trial.

    Parameters
    ----------
    amplitude : float
        A, in the disturbance input's unit (0: none).
    seed : int
        With the trial's index, seeds each trial's draw.

    Examples
    --------
    >>> import numpy as np, pyilc
    >>> d = pyilc.Disturbance(0.1, seed=1)
    >>> t = np.linspace(0.0, 1.0, 5)
    >>> bool(np.array_equal(d(3, t), d(3, t))), bool(np.array_equal(d(3, t), d(4, t)))  # per trial
    (True, False)
    >>> print(pyilc.Disturbance(0.0, seed=1)(3, t))  # no disturbance
    None
    """

    def __init__(self, amplitude: float, seed: int):
        self.amplitude, self.seed = amplitude, seed

    def __call__(self, trial: int, time_grid: np.ndarray) -> np.ndarray | None:
        if self.amplitude == 0:
            return None
        rng = np.random.default_rng([self.seed, trial, 1])
        r, offset, phase = rng.standard_normal(), rng.standard_normal(), rng.uniform(0, 2 * np.pi)
        return self.amplitude * ((1 + 0.2 * r) * np.sin(np.pi * time_grid + phase) + 0.2 * offset)


class MeasurementNoise:
    """Gaussian noise of standard deviation ``std`` (the outputs' unit) on
    every recorded output, drawn once per trial from a generator seeded per
    trial.

    Parameters
    ----------
    std : float
        Standard deviation, the outputs' unit (0: none).
    seed : int
        With the trial's index, seeds each trial's draw.

    Examples
    --------
    >>> import pyilc
    >>> noise = pyilc.MeasurementNoise(0.01, seed=1)(trial=0, shape=(1001, 2))  # (N+1, recorded outputs)
    >>> noise.shape, round(float(noise.std()), 3)
    ((1001, 2), 0.01)
    """

    def __init__(self, std: float, seed: int):
        self.std, self.seed = std, seed

    def __call__(self, trial: int, shape: tuple[int, int]) -> np.ndarray | None:
        if self.std == 0:
            return None
        return np.random.default_rng([self.seed, trial, 2]).normal(0, self.std, shape)


class NoisyFeedback:
    """Adds the trial's measurement noise to the outputs a feedback sees."""

    def __init__(self, inner, noise: np.ndarray):
        self.inner, self.noise = inner, noise

    def reset(self) -> None:
        self.inner.reset()

    def linear_pd(self) -> LinearPD | None:
        """The inner feedback's ``LinearPD`` with this noise, if it has one."""
        pd = linear_pd_of(self.inner)
        return None if pd is None else pd.with_noise(self.noise)

    def __call__(self, k: int, outputs: np.ndarray) -> np.ndarray:
        return self.inner(k, outputs + self.noise[k])


@dataclass
class TrialOutcome:
    """One finished trial (``learn`` returns them; ``run_trials`` passes each to ``on_trial``).

    Attributes
    ----------
    index : int
        The trial's index, from 0.
    trial : Trial
        The plant's signals: time, applied input, recorded outputs.
    u_ff : ndarray, shape (N+1, m)
        The feed-forward the law proposed, the inputs' units.
    y, e : ndarray, shape (N+1, p)
        The tracked outputs and their error as the plant produced them.
    y_measured, e_measured : ndarray, shape (N+1, p)
        The same with the measurement noise (what the law learns from).
    factors : Factors
        The angle factors applied.
    size : ErrorMeasures
        ``e`` measured over all tracked outputs, their unit.
    per_output : list of ErrorMeasures
        Each tracked output's.
    experiments : int
        The plant experiments this trial cost: itself and those the law
        ran to compute its input (a gradient law's, a trajectory model's).
    law_state : dict of str to ndarray
        The law's ``state()`` after computing this trial's input.
    fmu_steps : int
        The FMU steps the experiments took.

    Examples
    --------
    >>> import pyilc
    >>> config = pyilc.from_dict({"trials": 2, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}})
    >>> first, second = pyilc.learn(config).outcomes
    >>> first.index, first.u_ff.shape, round(second.size.rms_error, 4), second.experiments
    (0, (1001, 1), 0.2191, 1)
    """

    index: int
    trial: Trial
    u_ff: np.ndarray
    y: np.ndarray
    y_measured: np.ndarray
    e: np.ndarray
    e_measured: np.ndarray
    factors: Factors
    size: ErrorMeasures
    per_output: list[ErrorMeasures]
    experiments: int = 1
    law_state: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    fmu_steps: int = 0


def tracking_error(trial: Trial, reference: np.ndarray, outputs: tuple[str, ...] | list[str]) -> np.ndarray:
    """reference - the tracked outputs of ``trial``, shape (N+1, p)."""
    return reference - trial.columns(outputs)


def zero_input_error(plant, reference: np.ndarray, outputs: tuple[str, ...] | list[str],
                     settled_after_s: float = SETTLED_AFTER_S) -> ErrorMeasures:
    """The error with no input at all (no feed-forward, feedback or
    disturbance): the baseline a learning law must beat.

    Parameters
    ----------
    plant : FmuPlant
    reference : ndarray, shape (N+1, p)
        y_d of ``outputs``, their unit.
    outputs : list of str
        The tracked outputs.
    settled_after_s : float
        Where the settled measures start, s.

    Returns
    -------
    ErrorMeasures
        RMS and max |e|, whole and from ``settled_after_s`` (s) on, the
        outputs' unit.

    Examples
    --------
    The arm at rest against the paper's path sin(pi t / 3) rad over 1 s: the
    largest error is the path's value at 1 s, sin(pi / 3) = 0.8660 rad.

    >>> import pyilc
    >>> config = pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}})
    >>> with pyilc.open_plant(config) as plant:
    ...     baseline = pyilc.zero_input_error(plant, pyilc.reference_trajectory(config), ["tip_angle"])
    >>> round(baseline.max_abs_error, 4), round(baseline.rms_error, 4)
    (0.866, 0.5416)
    """
    n, m = plant.options.n_steps + 1, len(plant.options.inputs)
    trial = plant.run_trial(np.zeros((n, m)))
    return error_measures(tracking_error(trial, reference, outputs), trial.time, settled_after_s)


def run_trials(plant, law: LearningLaw, reference: np.ndarray, outputs: tuple[str, ...] | list[str], trials: int,
               history: list[TrialData] | None = None, disturbance: Disturbance | None = None,
               noise: MeasurementNoise | None = None, divergence_bound: float = np.inf,
               on_trial: Callable[[TrialOutcome], None] | None = None, unit: str = "",
               settled_after_s: float = SETTLED_AFTER_S) -> list[TrialData]:
    """Run trials ``len(history)`` to ``trials - 1`` of ``law``.

    Parameters
    ----------
    plant : FmuPlant or LiftedTrials
    law : LearningLaw
    reference : ndarray, shape (N+1, p)
        y_d of the tracked ``outputs``, their unit.
    outputs : list of str
        The tracked outputs, among the plant's recorded ones.
    trials : int
        Total number of trials, finished ones included.
    history : list[TrialData], optional
        The finished trials (a resumed run); extended in place.
    disturbance, noise : optional
        The run's iteration-varying disturbance and measurement noise.
    divergence_bound : float
        A trial whose max |e| exceeds it, or whose outputs are not finite,
        ends the run with a DivergenceError after ``on_trial`` has seen it.
    on_trial : callable, optional
        Called with every finished trial's ``TrialOutcome``.
    unit : str
        The tracked outputs' unit, for the divergence message.
    settled_after_s : float
        Where each outcome's settled error measures start, s.

    Returns
    -------
    list[TrialData]
        The history, every trial's (u, y_measured, e_measured).

    Examples
    --------
    Piece by piece: a plant, a reference, a law.

    >>> import numpy as np, pyilc
    >>> config = pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}})
    >>> law = pyilc.make_pd_law("p", pyilc.PDGains(psi2=0.5), step_size=0.001, lead_samples=50)
    >>> with pyilc.open_plant(config) as plant:
    ...     history = pyilc.run_trials(plant, law, pyilc.reference_trajectory(config), ["tip_angle"], trials=3)
    >>> [round(float(np.sqrt(np.mean(h.e ** 2))), 4) for h in history]  # RMS error, rad
    [0.5416, 0.4057, 0.2993]
    """
    history = [] if history is None else history
    options = plant.options
    n, m = options.n_steps + 1, len(options.inputs)
    time_grid = options.time_grid()
    columns = [plant.recorded.index(name) for name in outputs]
    for i in range(len(history), trials):
        factors = law.factors(history)
        before, steps_before = law.experiments_run, law.fmu_steps_run(n - 1)
        u_ff = law.feedforward(history, n, m)
        experiments = 1 + law.experiments_run - before
        fmu_steps = n - 1 + law.fmu_steps_run(n - 1) - steps_before
        law_state = law.state()
        trial_noise = noise(i, (n, len(plant.recorded))) if noise is not None else None
        fb = law.feedback(history, reference)
        if fb is not None and trial_noise is not None:
            fb = NoisyFeedback(fb, trial_noise)
        trial = plant.run_trial(u_ff, fb, disturbance(i, time_grid) if disturbance is not None else None)
        y = trial.outputs[:, columns]
        y_measured = y + trial_noise[:, columns] if trial_noise is not None else y
        e, e_measured = reference - y, reference - y_measured
        outcome = TrialOutcome(i, trial, u_ff, y, y_measured, e, e_measured, factors,
                               error_measures(e, time_grid, settled_after_s),
                               [error_measures(e[:, [j]], time_grid, settled_after_s) for j in range(e.shape[1])],
                               experiments,
                               law_state, fmu_steps)
        history.append(TrialData(trial.u, y_measured, e_measured))
        if on_trial is not None:
            on_trial(outcome)
        if not np.all(np.isfinite(trial.outputs)) or outcome.size.max_abs_error > divergence_bound:
            u = f" {unit}" if unit else ""
            raise DivergenceError(f"trial {i}: max |e| = {outcome.size.max_abs_error:.4g}{u} exceeds divergence_bound = "
                                  f"{divergence_bound:g}{u}")
    return history
