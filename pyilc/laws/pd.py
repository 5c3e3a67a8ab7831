"""The PD family of learning laws (P, D, PD, closed-loop PD, open-closed-loop PD
with and without the angle factors).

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

from ..feedback import LinearPD, PDFeedback
from ..signals import ZeroPhaseLowPass, cos_angle, derivative, derivative_transpose, lead, lead_transpose
from .base import Factors, LearningLaw, TrialData, apply_gain, would_not_learn

PD_LAW_GAINS = {"p": ("psi2",), "d": ("phi2",), "pd": ("psi2", "phi2"), "cl-pd": ("psi1", "phi1"),
                "ocl-pd": ("psi1", "phi1", "psi2", "phi2"), "ocl-pd-beta": ("psi1", "phi1", "psi2", "phi2")}
"""The PD-family laws and the gains each uses (see ``make_pd_law``)."""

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
class PDGains:
    """Gains of the open-closed-loop PD law (the paper's names), each an
    m-by-p matrix (a number is a 1-by-1 matrix, for one input and one output).

    Parameters
    ----------
    psi1, phi1 : ndarray, shape (m, p), or float
        Feedback P and D gains, trial i+1 (for the arm N.m/rad and N.m.s/rad).
    psi2, phi2 : ndarray, shape (m, p), or float
        Learning P and D gains, from trial i (the same units).

    Examples
    --------
    >>> import pyilc
    >>> gains = pyilc.PDGains(psi1=0.5, phi1=0.05, phi2=0.2)
    >>> gains.shape, gains.used("psi2"), gains.used("phi2")
    ((1, 1), False, True)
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

    def feedback(self, reference: np.ndarray, columns: list[int], step_size: float, factor: float = 1.0,
                 delay: int = 0) -> LinearPD | None:
        """The feedback psi1, phi1 describe, on the recorded outputs'
        ``columns`` with the angle ``factor`` (None when both are 0): what
        a PD-family law runs inside a trial and what ``pyilc export`` carries."""
        if not (self.used("psi1") or self.used("phi1")):
            return None
        return LinearPD(reference, columns, self.psi1, self.phi1, step_size, factor, delay)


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

    Examples
    --------
    PD-type learning, u_(i+1)[k] = u_i[k] + psi2 e_i[k+1] + phi2 De_i[k+1]
    with a lead of one sample, D central differences (one-sided at the
    ends): for e = 0, 1, 3, 2 at h = 0.1 s, De = 10, 15, 5, -10 and the
    update 0.5 (1) + 0.1 (15) = 2, 0.5 (3) + 0.1 (5) = 2, 0.5 (2) + 0.1 (-10) = 0,
    then 0 past the end.

    >>> import numpy as np, pyilc
    >>> law = pyilc.PDLaw("pd", pyilc.PDGains(psi2=0.5, phi2=0.1), step_size=0.1, lead_samples=1)
    >>> e = np.array([0.0, 1.0, 3.0, 2.0])
    >>> law.learning_update([pyilc.TrialData(u=np.zeros(4), y=-e, e=e)])[:, 0]
    array([2., 2., 0., 0.])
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
        pd = self.gains.feedback(reference, self.feedback_indices, self.step_size, self.factors(history).feedback,
                                 self.feedback_delay)
        return PDFeedback(pd) if pd is not None else None

    def with_factor(self, factor: float) -> "PDLaw":
        """This law with its angle factor frozen at ``factor`` (both terms):
        a fixed affine map of the input from trial to trial."""
        g = self.gains
        gains = PDGains(factor * g.psi1, factor * g.phi1, factor * g.psi2, factor * g.phi2)
        return PDLaw(self.name, gains, self.step_size, self.lead_samples, "none", self.feedback_indices,
                     self.q_filter, self.feedback_delay)

    def paper_rho(self, markov: float, factor: float) -> tuple[float, float]:
        """The paper's eq. (19) with CB the velocity-level first Markov
        parameter ``markov`` (rad/s^2 per input unit over a step, one
        channel): rho1 = |1 + phi1 f CB|^-1, rho2 = |1 - phi2 f CB|.

        Not literal: for the position output y the paper names, CB = 0 and
        rho1 = rho2 = 1 for any gains; the substitution of the velocity's CB
        is ours. Neither covers the lead or the Q filter (eq. 19 has neither)."""
        phi1, phi2 = float(self.gains.phi1[0, 0]), float(self.gains.phi2[0, 0])
        denominator = abs(1.0 + phi1 * factor * markov)
        rho1 = float(1.0 / denominator) if denominator > 0 else float("inf")
        return rho1, float(abs(1.0 - phi2 * factor * markov))


def make_pd_law(name: str, gains: PDGains, step_size: float, lead_samples: int = 1,
                angle: str | None = None, feedback_indices: list[int] | int | None = None,
                q_filter: ZeroPhaseLowPass | None = None, feedback_delay: int = 0) -> PDLaw:
    """The named PD-family law: which gains it uses and its angle realisation.

    ``p``: psi2; ``d``: phi2; ``pd``: psi2, phi2 (Arimoto, feed-forward
    only); ``cl-pd``: psi1, phi1 (feedback only); ``ocl-pd``: all four;
    ``ocl-pd-beta``: all four with the angle factors (default ``latest``).

    Parameters
    ----------
    name : str
        One of ``PD_LAW_GAINS``' keys: p, d, pd, cl-pd, ocl-pd, ocl-pd-beta.
    gains : PDGains
        The gains; those the law does not use are set to 0.
    step_size : float
        h, s.
    lead_samples : int
        The learning term's lead, samples (>= 0).
    angle : str, optional
        ``ocl-pd-beta``'s angle realisation (``ANGLE_REALISATIONS``,
        default ``latest``); the other laws have none.
    feedback_indices : list of int or int, optional
        Columns of the recorded outputs fed back.
    q_filter : ZeroPhaseLowPass, optional
        Applied to the update.
    feedback_delay : int
        Samples between a measurement and the feedback that uses it.

    Returns
    -------
    PDLaw

    Raises
    ------
    ValueError
        An unknown name, or every gain the law learns with 0.

    Examples
    --------
    >>> law = make_pd_law("p", PDGains(psi2=0.1), step_size=1e-3, lead_samples=0)
    >>> e = np.array([0.0, 1.0, 2.0])
    >>> law.learning_update([TrialData(np.zeros(3), -e, e)])[:, 0]  # u + psi2 e
    array([0. , 0.1, 0.2])
    >>> make_pd_law("d", PDGains(psi2=0.1), step_size=1e-3)
    Traceback (most recent call last):
    ...
    ValueError: law 'd' uses phi2, all 0: it would not learn; set law.phi2
    """
    if name not in PD_LAW_GAINS:
        raise ValueError(f"law {name!r} is not one of {', '.join(PD_LAW_GAINS)}")
    used = PD_LAW_GAINS[name]
    kept = PDGains(**{k: (getattr(gains, k) if k in used else np.zeros(gains.shape))
                      for k in ("psi1", "phi1", "psi2", "phi2")})
    if not any(kept.used(k) for k in used):
        raise ValueError(would_not_learn(name, used))
    if name != "ocl-pd-beta":
        angle = "none"
    elif angle is None:
        angle = "latest"
    return PDLaw(name, kept, step_size, lead_samples, angle, feedback_indices, q_filter, feedback_delay)
