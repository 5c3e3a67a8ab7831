"""Norm-optimal ILC on the plant linearised along a trial
(``law.linearisation = "trajectory"``): each update solves

    u_(i+1) = u_i + (G^T G + w I)^-1 G^T e_i,    G = dy/du along trial i,

(the constrained QP on G's rows where the inputs have limits). With
``law.model_update = "every-trial"`` G is linearised along the last trial,
a Gauss-Newton step on the trial map (Newton-type ILC); with ``"once"``
along the first trial's input, a fixed time-varying model.

Every step is safeguarded by a line search along it: the proposed input
is simulated first (an experiment, no noise or disturbance), and a step
that would raise the squared error is halved, ``MAX_RETRIES`` times at
most; where none lowers it, the next trial repeats the last input. So the
recorded error of the trials never grows on a plant that repeats itself.
Every simulation is counted in the experiments. A shorter step keeps the
Gauss-Newton direction, where a larger weight (Levenberg-Marquardt's way)
turns it towards the gradient's, which learned slower on the friction arm
(docs: the nonlinear arm).

The law of each step is ``NormOptimalLaw.on_matrix``; this wrapper decides
the model, runs the experiments and keeps the count, so the law itself
still knows nothing of FMI."""

from __future__ import annotations

import numpy as np

from ..feedback import PDFeedback
from ..laws import LearningLaw, TrialData
from ..laws.norm_optimal import NormOptimalLaw
from ..model.trajectory import TrajectoryModel, linearise_along
from .config import RunConfig

MAX_RETRIES = 12
"""Steps tried after the whole one, each half the one before: down to 1/4096 of it."""


class TrajectoryNormOptimalLaw(LearningLaw):
    """Norm-optimal ILC on the trajectory model, safeguarded (module notes).

    Parameters
    ----------
    config : RunConfig
    plant : FmuPlant
        The plant the linearisations and the safeguard's simulations run on.
    reference : ndarray, shape (N+1, p)
        The tracked outputs' reference.
    q_filter : ZeroPhaseLowPass, optional
        ``law.norm_optimal_q_cutoff_hz``'s filter, applied to each proposed
        input before it is simulated.
    """

    name = "norm-optimal"

    def __init__(self, config: RunConfig, plant, reference: np.ndarray, q_filter=None):
        super().__init__(config.plant.step_size, q_filter)
        self.config, self.plant, self.reference = config, plant, np.asarray(reference, dtype=float)
        self.tracked = list(config.plant.tracked)
        self.every_trial = config.law.model_update == "every-trial"
        self.weight = config.law.norm_optimal_weight
        self.model: TrajectoryModel | None = None
        self._step: NormOptimalLaw | None = None  # norm-optimal ILC on the model's G
        self._experiments = 0
        self.fmu_steps = 0
        self.retries = 0
        self.steps_refused = 0

    def feedforward(self, history: list[TrialData], n: int, inputs: int = 1) -> np.ndarray:
        if not history:
            return super().feedforward(history, n, inputs)
        base = history[-1]
        if self.model is None or self.every_trial:
            self.model = linearise_along(self.plant, (base if self.every_trial else history[0]).u, self.tracked)
            self._experiments += self.model.experiments
            self.fmu_steps += self.model.fmu_steps
            # factored once per model: with model_update = "once" every update solves on the same G
            self._step = NormOptimalLaw.on_matrix(self.model.lifted(), inputs, len(self.tracked), self.step_size,
                                                  self.weight)
            self._step.input_limits = self.input_limits
        change = self._step.learning_update(history) - base.u  # the Gauss-Newton step (inside the limits, if any)
        before = float(np.sum(base.e[1:] ** 2))
        for attempt in range(MAX_RETRIES + 1):
            u = base.u + change * 0.5 ** attempt
            u = self.q_filter(u) if self.q_filter is not None else u
            if self.input_limits is not None:
                u = np.minimum(np.maximum(u, self.input_limits[0]), self.input_limits[1])
            trial = self.plant.run_trial(u)
            self._experiments += 1
            self.fmu_steps += n - 1
            after = float(np.sum((self.reference - trial.columns(self.tracked))[1:] ** 2))
            if after <= before:
                self.retries += attempt
                return u
        self.retries += MAX_RETRIES
        self.steps_refused += 1
        return base.u.copy()  # no step lowered the error: the last input again

    def feedback(self, history: list[TrialData], reference: np.ndarray) -> PDFeedback | None:
        return None

    @property
    def experiments_run(self) -> int:
        return self._experiments

    def details(self) -> dict:
        out = {"solver": "dense", "linearisation": "trajectory", "model_update": self.config.law.model_update,
               "weight_relative": self.weight,
               "safeguard": {"line_search": "halving", "max_retries": MAX_RETRIES, "retries": self.retries,
                             "steps_refused": self.steps_refused},
               "fmu_steps": self.fmu_steps}
        if self.model is not None:
            out["trajectory_model"] = self.model.details()
        return out
