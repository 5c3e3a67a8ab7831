"""What every learning law shares: ``TrialData`` (what a law sees of a
finished trial), ``Factors`` (the angle factors of a trial) and
``LearningLaw``, the base class.

Notation: trials i = 0, 1, ...; samples k = 0..N on t_k = k h;
``e_i = y_d - y_i`` with y the p tracked outputs; ``u_i`` the total input
applied in trial i (feed-forward plus feedback), m inputs. Signals are
arrays of shape (N+1, channels); gains are m-by-p matrices, so
``psi2 e_i`` is ``e_i[k] -> psi2 @ e_i[k]`` at every sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..feedback import PDFeedback, as_columns
from ..signals import ZeroPhaseLowPass


def apply_gain(gain: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``gain @ x[k]`` at every sample k: x (N+1, p) to (N+1, m). A 1-by-1
    gain scales every column of x alike (so one-channel signals may be
    stacked as columns, as the analysis does)."""
    return gain[0, 0] * x if gain.shape == (1, 1) else x @ gain.T


@dataclass
class TrialData:
    """What a law sees of a finished trial: ``u`` (N+1, m), ``y`` and ``e``
    (N+1, p); 1-D arrays are taken as one channel.

    Parameters
    ----------
    u : ndarray, shape (N+1, m) or (N+1,)
        The input applied, in the inputs' units.
    y : ndarray, shape (N+1, p) or (N+1,)
        The tracked outputs as measured, in their units.
    e : ndarray, shape (N+1, p) or (N+1,)
        The error, reference minus ``y``.

    Examples
    --------
    >>> import numpy as np, pyilc
    >>> data = pyilc.TrialData(u=np.zeros(3), y=np.array([0.0, 0.1, 0.2]), e=np.array([0.0, 0.9, 0.8]))
    >>> data.u.shape, data.e.shape  # one channel: columns
    ((3, 1), (3, 1))
    """

    u: np.ndarray
    y: np.ndarray
    e: np.ndarray

    def __post_init__(self) -> None:
        self.u, self.y, self.e = as_columns(self.u), as_columns(self.y), as_columns(self.e)


@dataclass
class Factors:
    """Angle factors applied to the next trial."""

    cos_beta: float = 0.0
    feedforward: float = 1.0
    feedback: float = 1.0


class LearningLaw:
    """Base class. A law proposes, from the finished trials, the feed-forward
    input of the next trial and its feedback controller.

    A law of one's own overrides ``learning_update`` (the next trial's
    feed-forward before the limits) and, to feed back, ``feedback``; its
    registry entry (``LawEntry``, ``register``) makes it a law every
    command runs.

    Parameters
    ----------
    step_size : float
        h, s.
    q_filter : ZeroPhaseLowPass, optional
        A filter the law applies to its update.

    Examples
    --------
    >>> import numpy as np, pyilc
    >>> class HalfError(pyilc.LearningLaw):
    ...     name = "half-error"
    ...     def learning_update(self, history):
    ...         return history[-1].u + 0.5 * history[-1].e
    >>> law = HalfError(step_size=0.1)
    >>> e = np.array([0.0, 1.0, 2.0])
    >>> law.feedforward([pyilc.TrialData(u=np.zeros(3), y=-e, e=e)], n=3)[:, 0]
    array([0. , 0.5, 1. ])
    """

    name = "law"
    linearisation: dict | None = None
    """What the identification a model-based law was set up on measured of
    the operating point (``experiment.setup.linearisation_facts``); None for a law
    set up on no identified model."""

    def __init__(self, step_size: float, q_filter: ZeroPhaseLowPass | None = None):
        self.step_size = step_size
        self.q_filter = q_filter

    def factors(self, history: list[TrialData]) -> Factors:
        return Factors()

    initial_input: np.ndarray | None = None
    """The first trial's feed-forward, (N+1, m); None for zeros (a warm
    start sets it: ``law.initial_input_file``)."""

    input_limits: tuple[np.ndarray, np.ndarray] | None = None
    """(lower, upper), one value per input: the learned feed-forward is
    projected onto them after the Q filter, so the learning does not wind
    up past what the actuator can apply (None: no limits)."""

    input_rate_steps: np.ndarray | None = None
    """The largest change of each input from one sample to the next
    (``PlantOptions.input_rate_steps``), for a law that bounds it in its
    update (norm-optimal's constrained QP); None: no rate limit."""

    def feedforward(self, history: list[TrialData], n: int, inputs: int = 1) -> np.ndarray:
        """Feed-forward input of trial len(history), shape (n, inputs)
        (``initial_input``, or zeros, for the first), inside ``input_limits``."""
        if not history:
            u = np.zeros((n, inputs)) if self.initial_input is None else self.initial_input.copy()
        else:
            u = self.learning_update(history)
            u = self.q_filter(u) if self.q_filter is not None else u
        if self.input_limits is not None:
            u = np.minimum(np.maximum(u, self.input_limits[0]), self.input_limits[1])
        return u

    def learning_update(self, history: list[TrialData]) -> np.ndarray:
        raise NotImplementedError

    def feedback(self, history: list[TrialData], reference: np.ndarray) -> PDFeedback | None:
        return None

    @property
    def experiments_run(self) -> int:
        """Plant experiments the law has run besides the trials (0 for most laws)."""
        return 0

    def fmu_steps_run(self, trial_steps: int) -> int:
        """FMU steps of those experiments: each a whole trial of
        ``trial_steps`` steps, unless the law counts them itself."""
        return self.experiments_run * trial_steps

    def details(self) -> dict:
        """What the law chose when it was set up (``summary.json``'s
        ``law_details``): nothing for most laws."""
        return {}

    def state(self) -> dict[str, np.ndarray]:
        """What the law carries from one trial's update to the next (besides
        the history), after computing the latest feed-forward: nothing for
        most laws. A run folder keeps it with each trial so that a resumed
        run continues exactly (``restore_state``)."""
        return {}

    def restore_state(self, state: dict[str, np.ndarray], trials: int) -> None:
        """Continue after ``trials`` finished trials from the ``state`` the
        law had after computing the last one's feed-forward."""


def would_not_learn(name: str, used: tuple[str, ...] | list[str]) -> str:
    """The refusal of law ``name`` whose learning gains ``used`` are all 0 (the configuration's and the law's
    own check say it alike)."""
    return (f"law {name!r} uses {', '.join(used)}, all 0: it would not learn; set "
            + " or ".join(f"law.{k}" for k in used))
