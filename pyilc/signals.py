"""Trial-domain signal operations shared by the learning laws: derivatives,
the lead shift and the zero-phase Q filter. Arrays are sampled on t_k = k h."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt


def derivative(x: np.ndarray, h: float) -> np.ndarray:
    """Non-causal derivative along the first axis (central differences,
    one-sided at the ends), 1/s."""
    return np.gradient(x, h, axis=0)


def lead(x: np.ndarray, samples: int) -> np.ndarray:
    """x shifted ``samples`` steps earlier along the first axis:
    out[k] = x[k + samples], the last value held at the end."""
    if samples == 0:
        return x.copy()
    samples = min(samples, len(x))
    return np.concatenate([x[samples:], np.repeat(x[-1:], samples, axis=0)])


class ZeroPhaseLowPass:
    """Zero-phase Butterworth low-pass (forward-backward), the ILC Q filter.

    Parameters
    ----------
    cutoff_hz : float
        -3 dB frequency of one pass, Hz (the forward-backward pass is -6 dB there).
    step_size : float
        Sample time, s.
    order : int
        Butterworth order of one pass.
    """

    def __init__(self, cutoff_hz: float, step_size: float, order: int = 2):
        nyquist = 0.5 / step_size
        if not 0 < cutoff_hz < nyquist:
            raise ValueError(f"Q-filter cutoff {cutoff_hz} Hz must be in (0, {nyquist:g}) Hz (Nyquist)")
        self.cutoff_hz, self.order = cutoff_hz, order
        self._sos = butter(order, cutoff_hz / nyquist, output="sos")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Filter along the first axis (columns of a matrix independently)."""
        return sosfiltfilt(self._sos, x, axis=0)


def cos_angle(error: np.ndarray, output_change: np.ndarray) -> float:
    """cos b = <e_i, y_i+1 - y_i> / (|e_i| |y_i+1 - y_i|), 0 if a norm is
    zero; for several outputs the inner product and the norms run over all
    samples of all channels (the stacked vectors)."""
    error, output_change = np.ravel(error), np.ravel(output_change)
    denominator = float(np.linalg.norm(error) * np.linalg.norm(output_change))
    if denominator == 0.0 or not np.isfinite(denominator):
        return 0.0
    return float(np.clip(np.dot(error, output_change) / denominator, -1.0, 1.0))


SETTLED_AFTER_S = 0.5
"""The "after 0.5 s" measures leave out the start of a trial, where the
paper's sine (non-zero velocity at t = 0) cannot be followed from rest."""


@dataclass
class ErrorMeasures:
    """Size of one trial's error, in the outputs' unit (rad for the arm):
    over the whole trial and from ``SETTLED_AFTER_S`` on (NaN for a trial
    that ends before); for several outputs over all samples of all of them."""

    rms: float
    max_abs: float
    rms_after_half_s: float
    max_abs_after_half_s: float


def error_measures(e: np.ndarray, time: np.ndarray) -> ErrorMeasures:
    """RMS and max |e| of the error e (N+1,) or (N+1, p) on the time grid,
    whole and settled."""
    settled = e[np.asarray(time) >= SETTLED_AFTER_S]
    return ErrorMeasures(float(np.sqrt(np.mean(e ** 2))), float(np.abs(e).max()),
                         float(np.sqrt(np.mean(settled ** 2))) if settled.size else float("nan"),
                         float(np.abs(settled).max()) if settled.size else float("nan"))


def common_unit(units: dict[str, str], names: list[str] | tuple[str, ...]) -> str:
    """The unit of all ``names`` (in ``units``, name to unit) if they share
    one, else "" (errors pooled over outputs of different units have none)."""
    found = {units.get(name, "") for name in names}
    return found.pop() if len(found) == 1 else ""
