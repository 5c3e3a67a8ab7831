"""Learning laws on plain numpy arrays; nothing here knows FMI.

Notation: trials i = 0, 1, ...; samples
k = 0..N on t_k = k h; ``e_i = y_d - y_i`` with y the p tracked outputs;
``u_i`` the total input applied in trial i (feed-forward plus feedback), m
inputs. Signals are arrays of shape (N+1, channels); gains are m-by-p
matrices, so ``psi2 e_i`` is ``e_i[k] -> psi2 @ e_i[k]`` at every sample.

The open-closed-loop PD law of the paper (eq. 14) is

    u_{i+1} = u_i + f_i (phi2 de_i + psi2 e_i)  +  f_{i+1} (phi1 de_{i+1} + psi1 e_{i+1})
              `--------- feed-forward ---------'    `-------- feedback in trial i+1 --'

with the angle factors f = 1 + cos b. The feed-forward part is computed
between trials from the whole of trial i (non-causal derivative, lead
shift, zero-phase Q filter allowed); the feedback part acts inside trial
i+1 (backward-difference derivative).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve, toeplitz

from .feedback import LinearPD, PDFeedback, as_columns
from .realization import RiccatiTracker, lifted_gain_squared, power_iteration, realize_best
from .signals import (ZeroPhaseLowPass, block_convolution, block_convolution_transpose, cos_angle, derivative,
                      derivative_transpose, lead, lead_transpose)

PD_LAW_GAINS = {"p": ("psi2",), "d": ("phi2",), "pd": ("psi2", "phi2"), "cl-pd": ("psi1", "phi1"),
                "ocl-pd": ("psi1", "phi1", "psi2", "phi2"), "ocl-pd-beta": ("psi1", "phi1", "psi2", "phi2")}
"""The PD-family laws and the gains each uses (see ``make_pd_law``)."""

GRADIENT_LAW_NAMES = ("gradient", "gradient-cg")

ANGLE_REALISATIONS = ("latest", "none")
"""Causal realisations of the angle factors of eq. (14):

``latest``
    both factors use cos b of the latest completed pair of trials,
    cos b = <e_{i-1}, y_i - y_{i-1}> / (|e_{i-1}| |y_i - y_{i-1}|), computed
    when trial i ends; 0 (factor 1) until two trials exist.
``none``
    factor 1 throughout: the traditional open-closed-loop PD-ILC.
"""


def apply_gain(gain: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``gain @ x[k]`` at every sample k: x (N+1, p) to (N+1, m). A 1-by-1
    gain scales every column of x alike (so one-channel signals may be
    stacked as columns, as the analysis does)."""
    return gain[0, 0] * x if gain.shape == (1, 1) else x @ gain.T


@dataclass
class TrialData:
    """What a law sees of a finished trial: ``u`` (N+1, m), ``y`` and ``e``
    (N+1, p); 1-D arrays are taken as one channel."""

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
    input of the next trial and its feedback controller."""

    name = "law"
    linearisation: dict | None = None
    """What the identification a model-based law was set up on measured of
    the operating point (``experiment.linearisation_facts``); None for a law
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


@dataclass
class PDGains:
    """Gains of the open-closed-loop PD law (the paper's names), each an
    m-by-p matrix (a number is a 1-by-1 matrix, for one input and one output).

    psi1, phi1 : feedback P and D gains, trial i+1 (for the arm N.m/rad and N.m.s/rad).
    psi2, phi2 : learning P and D gains, from trial i.
    """

    psi1: np.ndarray | float = 0.0
    phi1: np.ndarray | float = 0.0
    psi2: np.ndarray | float = 0.0
    phi2: np.ndarray | float = 0.0

    def __post_init__(self) -> None:
        shapes = set()
        for key in ("psi1", "phi1", "psi2", "phi2"):
            value = np.atleast_2d(np.asarray(getattr(self, key), dtype=float))
            setattr(self, key, value)
            shapes.add(value.shape)
        if len(shapes - {(1, 1)}) > 1:
            raise ValueError(f"the gains have different shapes {sorted(shapes)}")
        if len(shapes) > 1:  # a number beside matrices: zero of the matrices' shape only
            shape = next(iter(shapes - {(1, 1)}))
            for key in ("psi1", "phi1", "psi2", "phi2"):
                value = getattr(self, key)
                if value.shape == (1, 1):
                    if value[0, 0] != 0:
                        raise ValueError(f"{key} = {value[0, 0]} is a number beside {shape[0]}-by-{shape[1]} gains")
                    setattr(self, key, np.zeros(shape))

    @property
    def shape(self) -> tuple[int, int]:
        """(m, p): inputs by outputs."""
        return self.psi1.shape

    def used(self, key: str) -> bool:
        return bool(np.any(getattr(self, key) != 0))


class PDLaw(LearningLaw):
    """P-, D-, PD-type (Arimoto), closed-loop PD and open-closed-loop PD
    learning, with or without the angle correction.

    Parameters
    ----------
    name : str
    gains : PDGains
    step_size : float
        h, s.
    lead_samples : int
        Feed-forward term uses e_i[k + lead_samples] (>= 0).
    angle : str
        One of ``ANGLE_REALISATIONS``.
    feedback_indices : list[int] or int, optional
        Columns of the plant's recorded outputs fed back, one per tracked
        output (the reference of tracked output j is used for the j-th);
        default the first p columns.
    q_filter : ZeroPhaseLowPass, optional
        Applied to u_i + learning term.
    feedback_delay : int
        Samples between a measurement and the feedback command that uses it.
    """

    def __init__(self, name: str, gains: PDGains, step_size: float, lead_samples: int = 0,
                 angle: str = "none", feedback_indices: list[int] | int | None = None,
                 q_filter: ZeroPhaseLowPass | None = None, feedback_delay: int = 0):
        super().__init__(step_size, q_filter)
        if angle not in ANGLE_REALISATIONS:
            raise ValueError(f"angle = {angle!r} is not one of {ANGLE_REALISATIONS}")
        if lead_samples < 0:
            raise ValueError(f"lead_samples = {lead_samples} must be >= 0")
        self.name = name
        self.gains = gains
        self.feedback_delay = feedback_delay
        self.lead_samples = lead_samples
        self.angle = angle
        if feedback_indices is None:
            feedback_indices = list(range(gains.shape[1]))
        self.feedback_indices = [feedback_indices] if isinstance(feedback_indices, int) else list(feedback_indices)

    def factors(self, history: list[TrialData]) -> Factors:
        if self.angle == "none" or len(history) < 2:
            return Factors()
        previous, latest = history[-2], history[-1]
        c = cos_angle(previous.e, latest.y - previous.y)
        return Factors(c, 1.0 + c, 1.0 + c)

    def learning_update(self, history: list[TrialData]) -> np.ndarray:
        g = self.gains
        last = history[-1]
        f = self.factors(history).feedforward
        term = np.zeros_like(last.u)
        if g.used("psi2"):
            term += apply_gain(g.psi2, last.e)
        if g.used("phi2"):
            term += apply_gain(g.phi2, derivative(last.e, self.step_size))
        return last.u + f * lead(term, self.lead_samples)

    def feedforward_transpose(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The transpose of the feed-forward as a linear map of the last
        trial's (u, e), one channel and the angle factor fixed (``"none"``):
        the feed-forward is F(u, e) = Q (u + L (psi2 e + phi2 D e)), L the
        lead and D the derivative, and this returns (F_u^T w, F_e^T w) for
        w (N+1,), so that <F(u, e), w> = <u, F_u^T w> + <e, F_e^T w>.
        What the trial map's adjoint uses; the law's own ``feedforward`` is
        what runs."""
        if self.angle != "none" or self.gains.shape != (1, 1):
            raise ValueError(f"the feed-forward's transpose is for one channel and a fixed factor, not gains of shape "
                             f"{self.gains.shape} and angle {self.angle!r}")
        g = self.gains
        w = np.asarray(w, dtype=float)
        through_q = self.q_filter.transpose(w) if self.q_filter is not None else w.copy()
        before_lead = lead_transpose(through_q, self.lead_samples)
        on_e = float(g.psi2[0, 0]) * before_lead + float(g.phi2[0, 0]) * derivative_transpose(before_lead,
                                                                                              self.step_size)
        return through_q, on_e

    def feedback(self, history: list[TrialData], reference: np.ndarray) -> PDFeedback | None:
        g = self.gains
        if not (g.used("psi1") or g.used("phi1")):
            return None
        return PDFeedback(LinearPD(reference, self.feedback_indices, g.psi1, g.phi1, self.step_size,
                                   self.factors(history).feedback, self.feedback_delay))


class NormOptimalLaw(LearningLaw):
    """Norm-optimal ILC on a lifted model: minimises
    ``|e_{i+1}|^2 + w |u_{i+1} - u_i|^2`` for the model ``y[1:] = G u[:-1]``,
    i.e. ``u_{i+1} = u_i + (G^T G + w I)^-1 G^T e_i``, with
    ``w = weight * |G|_2^2`` (relative, so the solve stays well conditioned).
    For m inputs and p outputs G is the block matrix of the p-by-m pulse
    responses (blocks lower-triangular Toeplitz), the norms over all channels.

    Parameters
    ----------
    pulse_response : ndarray, shape (N+1,) or (N+1, p, m)
        Output at t_k to a unit input held over [t_0, t_1) (g[0] = 0);
        ``[k, o, i]`` is output o's response to input i.
    weight : float
        Input-change weight relative to the largest squared singular value
        of G; smaller learns faster where the plant's gain is small.
    solver : str
        ``"dense"``: the lifted matrices (below); ``"riccati"``: the same
        update by a Riccati recursion on a state-space realisation of the
        pulse responses (``realization``), O(N n^2) operations and O(N n m)
        memory, refused when the realisation misses the pulse response by
        more than ``REALISATION_LIMIT`` of its largest value; ``"auto"``:
        riccati where the realisation is good enough, else dense up to
        ``DENSE_LIMIT`` lifted samples (m N), else refused. ``solver_used``
        says which one runs.

    Notes
    -----
    Dense, one channel: G^T G in O(N^2) (``toeplitz_gram``) and N^2 doubles
    several times over; several channels: the block Gram matrix by a matrix
    product, O((m N)^3) operations: horizons of a few thousand samples.
    """

    name = "norm-optimal"

    def __init__(self, pulse_response: np.ndarray, step_size: float, weight: float = 1e-6,
                 q_filter: ZeroPhaseLowPass | None = None, solver: str = "auto"):
        super().__init__(step_size, q_filter)
        if not weight > 0:
            raise ValueError(f"weight = {weight} must be > 0")
        if solver not in NORM_OPTIMAL_SOLVERS:
            raise ValueError(f"solver = {solver!r} is not one of {', '.join(NORM_OPTIMAL_SOLVERS)}")
        g = np.asarray(pulse_response, dtype=float)
        if g.ndim == 1:
            g = g[:, None, None]
        if g.ndim != 3:
            raise ValueError(f"pulse response has shape {g.shape}; expected (N+1,) or (N+1, p, m)")
        if not np.isfinite(g).all():
            raise ValueError("pulse response is not finite")
        n, self.outputs, self.inputs = g.shape[0] - 1, g.shape[1], g.shape[2]
        self.samples = n
        self.pulse = g
        self.G = None
        self.system = None
        if solver in ("riccati", "auto"):
            try:
                self.system = realize_best(g)
            except ValueError:
                if solver == "riccati":
                    raise
            missed = self.system is None or self.system.pulse_error > REALISATION_LIMIT
            if missed and (solver == "riccati" or self.inputs * n > DENSE_LIMIT):
                found = ("no realisation was found" if self.system is None else
                         f"the order-{self.system.order} realisation misses the pulse response by "
                         f"{self.system.pulse_error:.2g} of its largest value (limit {REALISATION_LIMIT:g})")
                advice = ("use the dense solver" if self.inputs * n <= DENSE_LIMIT else
                          f"the dense solver is limited to {DENSE_LIMIT} lifted samples (m N), not {self.inputs * n}")
                raise ValueError(f"{found}: {advice}")
            if not missed:
                self.solver_used = "riccati"
                self.weight = weight * lifted_gain_squared(g)
                self._tracker = RiccatiTracker(self.system, self.weight, n)
                return
        self.solver_used = "dense"
        if g.shape[1:] == (1, 1):
            column = g[1:, 0, 0]
            self.G = toeplitz(column, np.zeros_like(column))
            gram = toeplitz_gram(column)  # regularised and factored in place
        else:
            self.G = np.block([[toeplitz(g[1:, o, i], np.zeros(n)) for i in range(self.inputs)]
                               for o in range(self.outputs)])
            gram = self.G.T @ self.G
        size = gram.shape[0]  # the largest eigenvalue of G^T G, |G|_2^2
        self.weight = weight * power_iteration(lambda x: gram @ x, np.ones(size) / np.sqrt(size), 100)
        gram[np.diag_indices_from(gram)] += self.weight
        self._factor = cho_factor(gram, overwrite_a=True, check_finite=False)

    def learning_update(self, history: list[TrialData]) -> np.ndarray:
        last = history[-1]
        # unchecked: a non-finite error gives a non-finite input, which the plant refuses
        # and a prediction shows as NaN
        u = last.u.copy()
        u[:-1] += self.input_change(last.e[1:])
        u[-1] = u[-2]
        return u

    def details(self) -> dict:
        """The solver used, the absolute weight and, for the Riccati solver,
        the realisation: its order, its pulse-response error relative to the
        largest identified value, and the Hankel singular values it was
        chosen from (relative to the largest, the first order + 2)."""
        out = {"solver": self.solver_used, "weight_absolute": self.weight}
        if self.solver_used == "riccati":
            s = self.system.hankel_singular_values
            out["realisation"] = {"order": self.system.order, "pulse_error": self.system.pulse_error,
                                  "hankel_singular_values": [float(x) for x in s[:self.system.order + 2] / s[0]]}
        return out

    def input_change(self, error: np.ndarray) -> np.ndarray:
        """(G^T G + w I)^-1 G^T e for the error on samples 1..N, (N, p), by
        the chosen solver: the input change (N, m) of one update."""
        if self.solver_used == "riccati":
            return self._tracker.step(error)
        du = cho_solve(self._factor, self.G.T @ error.T.ravel(), check_finite=False)  # output-major, as G's rows
        return du.reshape(self.inputs, self.samples).T


NORM_OPTIMAL_SOLVERS = ("auto", "dense", "riccati")

REALISATION_LIMIT = 1e-6
"""Largest error of a realisation's pulse response, relative to the largest
identified value, that the Riccati solver accepts."""

DENSE_LIMIT = 8000
"""Largest lifted size m N of the dense solver: its three (m N)^2 matrices
take 1.5 GB there (and its factorisation O((m N)^3) time)."""


class LinearExperiments:
    """What a gradient law needs of the plant's lifted map y[1:] = G u[:-1]
    (from rest, inputs (N, m), outputs (N, p)): ``forward(v) = G v``,
    ``adjoint(w) = G^T w`` and ``runs``, the plant experiments these have
    cost so far. ``lifted.PlantExperiments`` runs them on the plant itself;
    ``PulseModel`` computes them from identified pulse responses."""

    runs: int = 0

    def forward(self, v: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def state(self) -> dict[str, np.ndarray]:
        """What the experiments have measured once and reuse (nothing here)."""
        return {}

    def restore_state(self, state: dict[str, np.ndarray]) -> None:
        """Reuse what ``state`` holds instead of measuring it again."""

    def adjoint(self, w: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class PulseModel(LinearExperiments):
    """G and G^T from pulse responses g (N+1, p, m), g[0] = 0, by FFT
    convolutions; no experiments."""

    def __init__(self, pulse_response: np.ndarray):
        self.g = np.asarray(pulse_response, dtype=float)[1:]
        self.runs = 0

    def forward(self, v: np.ndarray) -> np.ndarray:
        return block_convolution(self.g, v)

    def adjoint(self, w: np.ndarray) -> np.ndarray:
        return block_convolution_transpose(self.g, w)


class GradientLaw(LearningLaw):
    """Gradient ILC on the error's squared norm, feed-forward only.

    ``gradient``: u_{i+1} = u_i + gamma G^T e_i with gamma = step / |G|_2^2
    (for 0 < step < 2 the error norm falls every trial on a linear plant);
    ``gradient-cg``: conjugate gradients across trials (CGLS on
    min |e|^2): the direction p_i = s_i + (|s_i|^2 / |s_(i-1)|^2) p_(i-1),
    s_i = G^T e_i, and the step alpha = <s_i, p_i> / |G p_i|^2, exact for a
    linear plant. Per trial ``gradient`` needs one experiment for G^T e
    and ``gradient-cg`` two (G^T e and G p); ``experiments_run`` counts
    them. The conjugate directions restart when the history is not the
    one this law has seen (a resumed run).

    Parameters
    ----------
    name : str
        One of ``GRADIENT_LAW_NAMES``.
    experiments : LinearExperiments
    step_size : float
        h, s.
    step : float
        ``gradient``'s step relative to 1 / |G|_2^2, in (0, 2).
    gain_squared : float, optional
        |G|_2^2 (output unit squared per input unit squared), which
        ``gradient`` needs (``gradient-cg`` finds its steps itself).
    """

    def __init__(self, name: str, experiments: LinearExperiments, step_size: float, step: float = 1.0,
                 gain_squared: float | None = None):
        super().__init__(step_size)
        if name not in GRADIENT_LAW_NAMES:
            raise ValueError(f"law {name!r} is not one of {', '.join(GRADIENT_LAW_NAMES)}")
        if not 0 < step < 2:
            raise ValueError(f"gradient step = {step} must be in (0, 2) (times 1 / |G|^2)")
        if name == "gradient" and not (gain_squared is not None and gain_squared > 0):
            raise ValueError(f"|G|^2 = {gain_squared}: the plant does not respond to its inputs")
        self.name, self.experiments, self.gain_squared, self.step = name, experiments, gain_squared, step
        self._seen = -1  # len(history) at the last update
        self._gradient: np.ndarray | None = None
        self._direction: np.ndarray | None = None

    @property
    def experiments_run(self) -> int:
        return self.experiments.runs

    def details(self) -> dict:
        """Where G^T e comes from and |G|^2."""
        return {"adjoint": "model" if isinstance(self.experiments, PulseModel) else "plant experiments",
                "gain_squared": self.gain_squared}

    def state(self) -> dict[str, np.ndarray]:
        """What the experiments reuse (``experiments_*``) and, for
        ``gradient-cg``, the last gradient and conjugate direction (what its
        next direction needs) with the history length they belong to."""
        state = {f"experiments_{k}": v for k, v in self.experiments.state().items()}
        if self.name == "gradient-cg" and self._direction is not None:
            state.update(gradient=self._gradient, direction=self._direction, seen=np.array(self._seen))
        return state

    def restore_state(self, state: dict[str, np.ndarray], trials: int) -> None:
        prefix = "experiments_"
        self.experiments.restore_state({k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)})
        if self.name == "gradient-cg" and "seen" in state and int(state["seen"]) == trials - 1:
            self._gradient, self._direction, self._seen = state["gradient"], state["direction"], int(state["seen"])

    def learning_update(self, history: list[TrialData]) -> np.ndarray:
        last = history[-1]
        gradient = self.experiments.adjoint(last.e[1:])  # G^T e_i, (N, m)
        if self.name == "gradient":
            change = (self.step / self.gain_squared) * gradient
        else:
            if self._seen == len(history) - 1 and self._direction is not None:
                ratio = float(np.sum(gradient ** 2) / np.sum(self._gradient ** 2)) if np.any(self._gradient) else 0.0
                direction = gradient + ratio * self._direction
            else:
                direction = gradient
            along = self.experiments.forward(direction)  # G p_i
            norm = float(np.sum(along ** 2))
            alpha = float(np.sum(gradient * direction)) / norm if norm > 0 else 0.0
            change = alpha * direction
            self._gradient, self._direction = gradient, direction
        self._seen = len(history)
        u = last.u.copy()
        u[:-1] += change
        u[-1] = u[-2]
        return u


def toeplitz_gram(column: np.ndarray) -> np.ndarray:
    """G^T G for the lower-triangular Toeplitz G with first column ``column``,
    in O(n^2) instead of a matrix product's O(n^3): with a the column reversed,
    (G^T G)[i, j] = a[i] a[j] + (G^T G)[i+1, j+1], so each row is the next
    one shifted left plus a rank-one term."""
    a = np.asarray(column, dtype=float)[::-1]
    n = len(a)
    gram = np.empty((n, n))
    gram[n - 1] = a[n - 1] * a
    for i in range(n - 2, -1, -1):
        gram[i, :-1] = a[i] * a[:-1] + gram[i + 1, 1:]
        gram[i, -1] = a[i] * a[-1]
    return gram


def make_pd_law(name: str, gains: PDGains, step_size: float, lead_samples: int = 1,
                angle: str | None = None, feedback_indices: list[int] | int | None = None,
                q_filter: ZeroPhaseLowPass | None = None, feedback_delay: int = 0) -> PDLaw:
    """The named PD-family law: which gains it uses and its angle realisation.

    ``p``: psi2; ``d``: phi2; ``pd``: psi2, phi2 (Arimoto, feed-forward
    only); ``cl-pd``: psi1, phi1 (feedback only); ``ocl-pd``: all four;
    ``ocl-pd-beta``: all four with the angle factors (default ``latest``).
    """
    if name not in PD_LAW_GAINS:
        raise ValueError(f"law {name!r} is not one of {', '.join(PD_LAW_GAINS)}")
    used = PD_LAW_GAINS[name]
    kept = PDGains(**{k: (getattr(gains, k) if k in used else np.zeros(gains.shape))
                      for k in ("psi1", "phi1", "psi2", "phi2")})
    if not any(kept.used(k) for k in used):
        raise ValueError(f"law {name!r} uses {', '.join(used)}, all 0: it would not learn; set "
                         + " or ".join(f"law.{k}" for k in used))
    if name != "ocl-pd-beta":
        angle = "none"
    elif angle is None:
        angle = "latest"
    return PDLaw(name, kept, step_size, lead_samples, angle, feedback_indices, q_filter, feedback_delay)
