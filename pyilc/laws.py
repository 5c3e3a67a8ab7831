"""Learning laws on plain numpy arrays; nothing here knows FMI.

Notation (``shared/design.md`` section 3): trials i = 0, 1, ...; samples
k = 0..N on t_k = k h; ``e_i = y_d - y_i`` with y the measured output;
``u_i`` the total input applied in trial i (feed-forward plus feedback).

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

from .signals import ZeroPhaseLowPass, cos_angle, derivative, lead

PD_LAW_GAINS = {"p": ("psi2",), "d": ("phi2",), "pd": ("psi2", "phi2"), "cl-pd": ("psi1", "phi1"),
                "ocl-pd": ("psi1", "phi1", "psi2", "phi2"), "ocl-pd-beta": ("psi1", "phi1", "psi2", "phi2")}
"""The PD-family laws and the gains each uses (see ``make_pd_law``)."""

PD_LAW_NAMES = tuple(PD_LAW_GAINS)
LAW_NAMES = PD_LAW_NAMES + ("norm-optimal",)

ANGLE_REALISATIONS = ("latest", "none")
"""Causal realisations of the angle factors of eq. (14):

``latest``
    both factors use cos b of the latest completed pair of trials,
    cos b = <e_{i-1}, y_i - y_{i-1}> / (|e_{i-1}| |y_i - y_{i-1}|), computed
    when trial i ends; 0 (factor 1) until two trials exist.
``none``
    factor 1 throughout: the traditional open-closed-loop PD-ILC.
"""


@dataclass
class TrialData:
    """What a law sees of a finished trial (arrays of length N+1)."""

    u: np.ndarray
    y: np.ndarray
    e: np.ndarray


class PDFeedback:
    """Closed-loop term inside a trial:
    ``u_fb[k] = factor (psi e[k] + phi (e[k] - e[k-1]) / h)``, with
    ``e[k] = reference[k] - outputs[output_index]``.

    Parameters
    ----------
    reference : ndarray
        Reference of the fed-back output, rad.
    output_index : int
        Column of the plant outputs that is fed back.
    psi, phi : float
        Proportional (N.m/rad) and derivative (N.m.s/rad) gains.
    step_size : float
        h, s.
    factor : float
        Angle factor 1 + cos b multiplying both gains.
    """

    def __init__(self, reference: np.ndarray, output_index: int, psi: float, phi: float,
                 step_size: float, factor: float = 1.0):
        self.reference = np.asarray(reference, dtype=float)
        self.output_index = output_index
        self.kp = factor * psi
        self.kd = factor * phi / step_size
        self._previous: float | None = None

    def reset(self) -> None:
        self._previous = None

    def __call__(self, k: int, outputs: np.ndarray) -> float:
        e = self.reference[k] - outputs[self.output_index]
        de = 0.0 if self._previous is None else e - self._previous
        self._previous = e
        return self.kp * e + self.kd * de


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

    def __init__(self, step_size: float, q_filter: ZeroPhaseLowPass | None = None):
        self.step_size = step_size
        self.q_filter = q_filter

    def factors(self, history: list[TrialData]) -> Factors:
        return Factors()

    def feedforward(self, history: list[TrialData], n: int) -> np.ndarray:
        """Feed-forward input of trial len(history) (zeros for the first)."""
        if not history:
            return np.zeros(n)
        u = self.learning_update(history)
        return self.q_filter(u) if self.q_filter is not None else u

    def learning_update(self, history: list[TrialData]) -> np.ndarray:
        raise NotImplementedError

    def feedback(self, history: list[TrialData], reference: np.ndarray) -> PDFeedback | None:
        return None


@dataclass
class PDGains:
    """Gains of the open-closed-loop PD law (the paper's names).

    psi1, phi1 : feedback P (N.m/rad) and D (N.m.s/rad) gains, trial i+1.
    psi2, phi2 : learning P (N.m/rad) and D (N.m.s/rad) gains, from trial i.
    """

    psi1: float = 0.0
    phi1: float = 0.0
    psi2: float = 0.0
    phi2: float = 0.0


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
    feedback_index : int
        Output column fed back (and taken as y for the error).
    q_filter : ZeroPhaseLowPass, optional
        Applied to u_i + learning term.
    """

    def __init__(self, name: str, gains: PDGains, step_size: float, lead_samples: int = 0,
                 angle: str = "none", feedback_index: int = 0, q_filter: ZeroPhaseLowPass | None = None):
        super().__init__(step_size, q_filter)
        if angle not in ANGLE_REALISATIONS:
            raise ValueError(f"angle = {angle!r} is not one of {ANGLE_REALISATIONS}")
        if lead_samples < 0:
            raise ValueError(f"lead_samples = {lead_samples} must be >= 0")
        self.name = name
        self.gains = gains
        self.lead_samples = lead_samples
        self.angle = angle
        self.feedback_index = feedback_index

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
        term = np.zeros_like(last.e)
        if g.psi2:
            term += g.psi2 * last.e
        if g.phi2:
            term += g.phi2 * derivative(last.e, self.step_size)
        return last.u + f * lead(term, self.lead_samples)

    def feedback(self, history: list[TrialData], reference: np.ndarray) -> PDFeedback | None:
        g = self.gains
        if not (g.psi1 or g.phi1):
            return None
        return PDFeedback(reference, self.feedback_index, g.psi1, g.phi1, self.step_size,
                          self.factors(history).feedback)


class NormOptimalLaw(LearningLaw):
    """Norm-optimal ILC on a lifted model: minimises
    ``|e_{i+1}|^2 + w |u_{i+1} - u_i|^2`` for the model ``y[1:] = G u[:-1]``,
    i.e. ``u_{i+1} = u_i + (G^T G + w I)^-1 G^T e_i``, with
    ``w = weight * |G|_2^2`` (relative, so the solve stays well conditioned).

    Parameters
    ----------
    pulse_response : ndarray, shape (N+1,)
        Output at t_k to a unit input held over [t_0, t_1) (g[0] = 0).
    weight : float
        Input-change weight relative to the largest squared singular value
        of G; smaller learns faster where the plant's gain is small.
    """

    name = "norm-optimal"

    def __init__(self, pulse_response: np.ndarray, step_size: float, weight: float = 1e-6,
                 q_filter: ZeroPhaseLowPass | None = None):
        super().__init__(step_size, q_filter)
        if not weight > 0:
            raise ValueError(f"weight = {weight} must be > 0")
        g = np.asarray(pulse_response, dtype=float)[1:]
        if not np.isfinite(g).all():
            raise ValueError("pulse response is not finite")
        self.G = toeplitz(g, np.zeros_like(g))
        gram = toeplitz_gram(g)  # regularised and factored in place: no copies of N^2 doubles
        self.weight = weight * largest_eigenvalue(gram)
        gram[np.diag_indices_from(gram)] += self.weight
        self._factor = cho_factor(gram, overwrite_a=True, check_finite=False)

    def learning_update(self, history: list[TrialData]) -> np.ndarray:
        last = history[-1]
        # unchecked: a non-finite error gives a non-finite input, which the plant refuses
        # and a prediction shows as NaN
        du = cho_solve(self._factor, self.G.T @ last.e[1:], check_finite=False)
        u = last.u.copy()
        u[:-1] += du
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


def largest_eigenvalue(symmetric: np.ndarray, iterations: int = 100) -> float:
    """Largest eigenvalue of a symmetric positive semi-definite matrix (power iteration)."""
    x = np.ones(symmetric.shape[0]) / np.sqrt(symmetric.shape[0])
    value = 0.0
    for _ in range(iterations):
        y = symmetric @ x
        norm = np.linalg.norm(y)
        if norm == 0:
            return 0.0
        x, previous, value = y / norm, value, float(x @ y)
        if abs(value - previous) <= 1e-12 * abs(value):
            break
    return value


def make_pd_law(name: str, gains: PDGains, step_size: float, lead_samples: int = 1,
                angle: str | None = None, feedback_index: int = 0,
                q_filter: ZeroPhaseLowPass | None = None) -> PDLaw:
    """The named PD-family law: which gains it uses and its angle realisation.

    ``p``: psi2; ``d``: phi2; ``pd``: psi2, phi2 (Arimoto, feed-forward
    only); ``cl-pd``: psi1, phi1 (feedback only); ``ocl-pd``: all four;
    ``ocl-pd-beta``: all four with the angle factors (default ``latest``).
    """
    if name not in PD_LAW_GAINS:
        raise ValueError(f"law {name!r} is not one of {', '.join(PD_LAW_NAMES)}")
    used = PD_LAW_GAINS[name]
    kept = PDGains(**{k: (getattr(gains, k) if k in used else 0.0) for k in ("psi1", "phi1", "psi2", "phi2")})
    if not any(getattr(kept, k) for k in used):
        raise ValueError(f"law {name!r} uses {', '.join(used)}, all 0: it would not learn; set "
                         + " or ".join(f"law.{k}" for k in used))
    if name != "ocl-pd-beta":
        angle = "none"
    elif angle is None:
        angle = "latest"
    return PDLaw(name, kept, step_size, lead_samples, angle, feedback_index, q_filter)
