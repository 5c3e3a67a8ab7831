"""Norm-optimal and gradient ILC on the plant linearised along a trial
(``law.options.linearisation = "trajectory"``). Norm-optimal ILC solves

    u_(i+1) = u_i + (G^T G + w I)^-1 G^T e_i,    G = dy/du along trial i,

(the constrained QP on G's rows where the inputs have limits or a rate
limit); gradient
ILC steps along the steepest descent of the linearised squared error,

    u_(i+1) = P(u_i + gamma G^T e_i),    gamma = step / |G|_2^2,

P the projection onto the input limits (clipping, the nearest input inside
them; with a rate limit as well, the nearest input inside both, a QP).
With ``law.options.model_update = "every-trial"`` G is linearised along the
last trial, a Gauss-Newton (or steepest-descent) step on the trial map
(Newton-type ILC); with ``"once"`` along the first trial's input, a fixed
time-varying model.

Every step is safeguarded by a line search along it (for gradient ILC
with limits, along the projected arc P(u_i + a gamma G^T e_i)): the
proposed input is simulated first (an experiment, no noise or
disturbance), and a step that would raise the squared error is halved,
``MAX_RETRIES`` times at most; where none lowers it, the next trial repeats
the last input. So the recorded error of the trials never grows on a plant
that repeats itself.
Every simulation is counted in the experiments. A shorter step keeps the
Gauss-Newton direction, where a larger weight (Levenberg-Marquardt's way)
turns it towards the gradient's, which learned slower on the friction arm
(docs: the nonlinear arm).

Each accepted step also says how far the model it was chosen on saw: the
RMS error G_i predicts for the next trial, e_i - G_i (u_(i+1) - u_i),
beside the one its simulation gave (``details()["predictions"]``).

Norm-optimal ILC's step is ``NormOptimalLaw.on_matrix``'s; this wrapper
decides the model, runs the experiments and keeps the count, so the laws
themselves still know nothing of FMI."""

from __future__ import annotations

import numpy as np

from ..feedback import PDFeedback
from ..laws import LearningLaw, TrialData
from ..laws.constrained import project_onto_limits
from ..laws.gradient import MatrixModel
from ..laws.norm_optimal import NormOptimalLaw
from ..model.trajectory import TrajectoryModel, linearise_along
from ..signals import root_mean_square
from .config import RunConfig

MAX_RETRIES = 12
"""Steps tried after the whole one, each half the one before: down to 1/4096 of it."""


class TrajectoryLaw(LearningLaw):
    """Norm-optimal or gradient ILC on the trajectory model, safeguarded
    (module notes).

    Parameters
    ----------
    config : RunConfig
        ``law.name`` is ``norm-optimal`` or ``gradient``.
    plant : FmuPlant
        The plant the linearisations and the safeguard's simulations run on.
    reference : ndarray, shape (N+1, p)
        The tracked outputs' reference.
    q_filter : ZeroPhaseLowPass, optional
        norm-optimal's Q filter (``law.options.q_cutoff_hz``), applied to each proposed
        input before it is simulated.
    cluster : pyilc.cluster.Cluster, optional
        A Dask cluster the linearisations' columns run on, beside this
        process (default: local processes, where they pay).
    """

    def __init__(self, config: RunConfig, plant, reference: np.ndarray, q_filter=None, cluster=None):
        super().__init__(config.plant.step_size, q_filter)
        self.name = config.law.name
        self.config, self.plant, self.reference = config, plant, np.asarray(reference, dtype=float)
        self.tracked = list(config.plant.tracked)
        self.cluster = cluster
        self.every_trial = config.law.model_update == "every-trial"
        self.model: TrajectoryModel | None = None
        self._step: NormOptimalLaw | None = None  # norm-optimal ILC on the model's G
        self._lifted: MatrixModel | None = None  # the model's lifted G, its products
        self.gain_squared: float | None = None  # gradient ILC: |G|_2^2
        self._experiments = 0
        self.fmu_steps = 0
        self.retries = 0
        self.steps_refused = 0
        self.predictions: list[list[float]] = []  # [trial, RMS error G_i predicted, RMS error simulated]

    def _linearise(self, about: np.ndarray, inputs: int) -> None:
        self.model = linearise_along(self.plant, about, self.tracked, cluster=self.cluster)
        self._experiments += self.model.experiments
        self.fmu_steps += self.model.fmu_steps
        gain = self.model.lifted()
        self._lifted = MatrixModel(gain, inputs, len(self.tracked))
        if self.name == "norm-optimal":
            # factored once per model: with model_update = "once" every update solves on the same G
            self._step = NormOptimalLaw.on_matrix(gain, inputs, len(self.tracked), self.step_size,
                                                  self.config.law.options["weight"])
            self._step.input_limits = self.input_limits
            self._step.input_rate_steps = self.input_rate_steps
        else:
            self.gain_squared = self._lifted.gain_squared()

    def _change(self, history: list[TrialData]) -> np.ndarray:
        """The whole step from the last trial's input, (N+1, m)."""
        base = history[-1]
        if self._step is not None:
            return self._step.learning_update(history) - base.u  # the Gauss-Newton step (inside the limits, if any)
        change = np.zeros_like(base.u)
        change[:-1] = (self.config.law.options["step"] / self.gain_squared) * self._lifted.adjoint(base.e[1:])  # G^T e
        change[-1] = change[-2]
        return change

    def feedforward(self, history: list[TrialData], n: int, inputs: int = 1) -> np.ndarray:
        if not history:
            return super().feedforward(history, n, inputs)
        base = history[-1]
        if self.model is None or self.every_trial:
            self._linearise((base if self.every_trial else history[0]).u, inputs)
        change = self._change(history)
        before = float(np.sum(base.e[1:] ** 2))
        # the projection: gradient ILC's onto the rate limit too, a QP; norm-optimal's QP step is inside it already
        rate_steps = self.input_rate_steps if self._step is None else None
        for attempt in range(MAX_RETRIES + 1):
            u = base.u + change * 0.5 ** attempt
            u = self.q_filter(u) if self.q_filter is not None else u
            if self.input_limits is not None or rate_steps is not None:
                u = project_onto_limits(u, self.input_limits, rate_steps)
            trial = self.plant.run_trial(u)
            self._experiments += 1
            self.fmu_steps += n - 1
            error = self.reference - trial.columns(self.tracked)
            after = float(np.sum(error[1:] ** 2))
            if after <= before:
                self.retries += attempt
                self.predictions.append([len(history), self._predicted_rms(base, u), root_mean_square(error)])
                return u
        self.retries += MAX_RETRIES
        self.steps_refused += 1
        return base.u.copy()  # no step lowered the error: the last input again

    def _predicted_rms(self, base: TrialData, u: np.ndarray) -> float:
        """The RMS error the model predicts for input ``u``: e - G (u - u_base) on t_1..t_N, e at t_0 as it was."""
        moved = self._lifted.forward((u - base.u)[:-1])
        return root_mean_square(np.vstack([base.e[:1], base.e[1:] - moved]))

    def feedback(self, history: list[TrialData], reference: np.ndarray) -> PDFeedback | None:
        return None

    @property
    def experiments_run(self) -> int:
        return self._experiments

    def fmu_steps_run(self, trial_steps: int) -> int:
        return self.fmu_steps  # a changed trial from a saved state steps the rest of the trial only

    def details(self) -> dict:
        if self.name == "norm-optimal":
            out = {"solver": "dense", "weight_relative": self.config.law.options["weight"]}
        else:
            out = {"direction": "G^T e", "step": self.config.law.options["step"], "gain_squared": self.gain_squared}
        out |= {"linearisation": "trajectory", "model_update": self.config.law.model_update,
                "safeguard": {"line_search": "halving", "max_retries": MAX_RETRIES, "retries": self.retries,
                              "steps_refused": self.steps_refused},
                "fmu_steps": self.fmu_steps, "predictions": self.predictions}
        if self.model is not None:
            out["trajectory_model"] = self.model.details()
        return out
