"""What a controller inside a trial looks like to the plant: the
``Feedback`` protocol, and ``LinearPD``, the description of a linear PD
feedback the plant's compiled loop can run itself. Neither the learning
laws nor the plant wrapper know the other; both know this."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class LinearPD:
    """A feedback the plant can run inside its compiled loop:
    ``u_fb[k] = kp e[j] + kd (e[j] - e[j-1])`` with ``j = k - delay`` (no
    derivative at j = 0, no feedback while j < 0) and
    ``e[j] = reference[j] - (outputs[j, indices] + noise[j, indices])``.

    Parameters
    ----------
    reference : ndarray, shape (N+1, p)
    indices : list[int]
        Columns of the recorded outputs (``PlantOptions.outputs``), p of them.
    kp, kd : ndarray, shape (m, p)
        Gains per unit error and per unit error change (per step, not per second).
    noise : ndarray, shape (N+1, len(outputs)), optional
        Added to the outputs the feedback reads.
    delay : int
        Samples between a measurement and the command that uses it.
    """

    reference: np.ndarray
    indices: list[int]
    kp: np.ndarray
    kd: np.ndarray
    noise: np.ndarray | None = None
    delay: int = 0


class Feedback(Protocol):
    """A controller called at every communication point of a trial. One that
    is a linear PD law may also offer ``linear_pd() -> LinearPD``, and then
    runs inside the compiled loop."""

    def reset(self) -> None:
        """Called before the first step of a trial."""

    def __call__(self, k: int, outputs: np.ndarray):
        """Inputs (added to the feed-forward: a sequence of one number per
        plant input) for step k, given the outputs measured at t_k (in the
        order of ``PlantOptions.outputs``)."""
