"""Norm-optimal ILC identified again before every update
(``law.options.model_update = "every-trial"``): Newton-like ILC. Each update solves
on the linearisation about the input the last trial applied, identified by
experiments on the plant (``model.lifted.identify``: the response to that
input, then two pulses per input on top of it), where a model identified
once would stand for an operating point the learning has left.

The law of each update is the configured one, built anew on the new model
(``setup.build_law``); this wrapper only decides when, and counts the
experiments, so the law itself still knows nothing of FMI."""

from __future__ import annotations

import numpy as np

from ..feedback import PDFeedback
from ..laws import Factors, LearningLaw, TrialData
from ..model.lifted import identify
from .config import RunConfig


class ReidentifiedLaw(LearningLaw):
    """The configured model-based law, set up again on a model identified
    about the last trial's input before each update.

    Parameters
    ----------
    config : RunConfig
        The run's configuration (its law, tracked outputs and the rest
        ``setup.build_law`` reads).
    plant : FmuPlant
        The plant the experiments run on (no feedback, noise or disturbance).
    first : LearningLaw
        The law set up on the model identified before the first trial.
    build : callable
        ``build(lifted) -> LearningLaw``: the configured law on an
        identified ``LiftedPlant``.
    """

    def __init__(self, config: RunConfig, plant, first: LearningLaw, build):
        super().__init__(first.step_size, first.q_filter)
        self.config, self.plant, self.current, self._build = config, plant, first, build
        self.name = first.name
        self._experiments = 0

    def feedforward(self, history: list[TrialData], n: int, inputs: int = 1) -> np.ndarray:
        if history:
            lifted = identify(self.plant, None, self.config.plant.tracked, history[-1].u)
            self._experiments += lifted.experiments
            self.current = self._build(lifted)
        return self.current.feedforward(history, n, inputs)

    def factors(self, history: list[TrialData]) -> Factors:
        return self.current.factors(history)

    def feedback(self, history: list[TrialData], reference: np.ndarray) -> PDFeedback | None:
        return self.current.feedback(history, reference)

    @property
    def experiments_run(self) -> int:
        return self._experiments + self.current.experiments_run

    @property
    def linearisation(self) -> dict | None:
        """What the latest identification measured."""
        return self.current.linearisation

    @property
    def initial_input(self) -> np.ndarray | None:
        return self.current.initial_input

    @property
    def input_limits(self):
        return self.current.input_limits

    def details(self) -> dict:
        return {**self.current.details(), "model_update": "every-trial"}

    def state(self) -> dict[str, np.ndarray]:
        return self.current.state()

    def restore_state(self, state: dict[str, np.ndarray], trials: int) -> None:
        self.current.restore_state(state, trials)
