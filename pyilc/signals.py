"""Trial-domain signal operations shared by the learning laws: derivatives,
the lead shift and the zero-phase Q filter. Arrays are sampled on t_k = k h."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from . import butterworth


def derivative(x: np.ndarray, h: float) -> np.ndarray:
    """Non-causal derivative along the first axis (central differences,
    one-sided at the ends), 1/s."""
    return np.gradient(x, h, axis=0)


def derivative_transpose(w: np.ndarray, h: float) -> np.ndarray:
    """The transpose of ``derivative`` applied to w (N+1,): for the trial
    map's adjoint, <derivative(x), w> = <x, derivative_transpose(w)>."""
    w = np.asarray(w, dtype=float)
    out = np.zeros_like(w)
    if len(w) < 2:
        return out
    interior = w[1:-1] / (2.0 * h)  # row k: (x[k+1] - x[k-1]) / 2h
    out[2:] += interior
    out[:-2] -= interior
    out[0] -= w[0] / h  # row 0: (x[1] - x[0]) / h
    out[1] += w[0] / h
    out[-1] += w[-1] / h  # row N: (x[N] - x[N-1]) / h
    out[-2] -= w[-1] / h
    return out


def lead(x: np.ndarray, samples: int) -> np.ndarray:
    """x shifted ``samples`` steps earlier along the first axis:
    out[k] = x[k + samples], the last value held at the end."""
    if samples == 0:
        return x.copy()
    samples = min(samples, len(x))
    return np.concatenate([x[samples:], np.repeat(x[-1:], samples, axis=0)])


def lead_transpose(w: np.ndarray, samples: int) -> np.ndarray:
    """The transpose of ``lead`` applied to w (N+1,): out[j] = w[j - samples]
    (0 for j < samples), and the last sample collects every w[k] that
    ``lead`` filled with x[N]."""
    w = np.asarray(w, dtype=float)
    if samples == 0:
        return w.copy()
    samples = min(samples, len(w) - 1)  # from N samples on, every out[k] is x[N]
    out = np.zeros_like(w)
    out[samples:-1] = w[:len(w) - samples - 1]
    out[-1] = w[len(w) - samples - 1:].sum()
    return out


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

    Examples
    --------
    >>> q = ZeroPhaseLowPass(1.5, 1e-3)
    >>> t = np.arange(6001) * 1e-3
    >>> slow, fast = np.sin(2 * np.pi * 0.2 * t), np.sin(2 * np.pi * 20 * t)
    >>> middle = slice(2000, 4000)  # away from the ends, where the filter starts and stops
    >>> bool(np.abs(q(slow) - slow)[middle].max() < 1e-3), bool(np.abs(q(fast))[middle].max() < 1e-4)
    (True, True)
    """

    def __init__(self, cutoff_hz: float, step_size: float, order: int = 2):
        nyquist = 0.5 / step_size
        if not 0 < cutoff_hz < nyquist:
            raise ValueError(f"Q-filter cutoff {cutoff_hz} Hz must be in (0, {nyquist:g}) Hz (Nyquist)")
        self.cutoff_hz, self.order = cutoff_hz, order
        self._sos, self._zi = butterworth.sections(order, cutoff_hz / nyquist)
        # samples of odd extension at each end (scipy's default for these sections, stated here
        # because ``transpose`` depends on it)
        taps = 2 * len(self._sos) + 1 - min(int((self._sos[:, 2] == 0).sum()), int((self._sos[:, 5] == 0).sum()))
        self.padlen = 3 * taps

    @property
    def sections(self) -> np.ndarray:
        """The Butterworth filter's second-order sections (scipy's ``sos``, (s, 6))."""
        return self._sos.copy()

    def steady_state(self) -> np.ndarray:
        """Each section's state at rest under a unit input (``sosfilt_zi``,
        (s, 2)): the start of both passes, scaled by their first sample."""
        return self._zi.copy()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Filter along the first axis (columns of a matrix independently)."""
        return butterworth.filtfilt_odd(self._sos, self._zi, x, self.padlen)

    def transpose(self, w: np.ndarray) -> np.ndarray:
        """The transpose of the filter (as a matrix on one column) applied to w
        (N+1,): <Q x, w> = <x, Q^T w>, for the trial map's adjoint.

        The filter is: odd extension E by ``padlen`` samples at each end, a
        forward pass S started from the steady state of its first sample
        (``y = S z + z[0] r`` with r the response to the unit steady state),
        the same backward, and the trim of the extension; the transpose runs
        these steps' transposes in reverse order. S is causal LTI, so S^T is
        the same filter run backwards in time.
        """
        w = np.asarray(w, dtype=float)
        pad, n = self.padlen, len(w)
        if n <= pad:
            raise ValueError(f"the Q filter needs more than {pad} samples, not {n}")
        r = butterworth.sosfilt(self._sos, np.zeros(n + 2 * pad), zi=self._zi)  # the steady-state start's response

        def pass_transpose(v):  # of z -> S z + z[0] r
            out = butterworth.sosfilt(self._sos, v[::-1])[::-1]
            out[0] += r @ v
            return out

        v = np.zeros(n + 2 * pad)
        v[pad:pad + n] = w[::-1]  # the trim and the final reversal
        v = pass_transpose(v)[::-1]  # the backward pass and the reversal before it
        v = pass_transpose(v)  # the forward pass
        # the odd extension: z[:pad] = 2 x[0] - x[pad:0:-1], z[-pad:] = 2 x[-1] - x[-2:-pad-2:-1]
        out = v[pad:pad + n].copy()
        head, tail = v[:pad], v[pad + n:]
        out[0] += 2.0 * head.sum()
        out[pad:0:-1] -= head
        out[-1] += 2.0 * tail.sum()
        out[-2:-pad - 2:-1] -= tail
        return out


def causal_convolution(g: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y[k] = sum_{j<=k} g[k-j] x[j] for k = 0..len(x)-1 along the first axis
    (G x, G the lower-triangular Toeplitz matrix of g's first len(x)
    samples), by FFT: O(N log N). x may have columns, each convolved."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    kernel = np.asarray(g, dtype=float)[:n]
    kernel = kernel.reshape(kernel.shape + (1,) * (x.ndim - 1))
    from scipy.signal import fftconvolve  # imported ahead of a plant by what identifies (laws.registry.MODEL_IMPORTS)
    return fftconvolve(kernel, x, axes=0)[:n]


def causal_convolution_transpose(g: np.ndarray, w: np.ndarray) -> np.ndarray:
    """G^T w for ``causal_convolution``'s G: out[j] = sum_{k>=j} g[k-j] w[k]."""
    w = np.asarray(w, dtype=float)
    return causal_convolution(g, w[::-1])[::-1]


def block_convolution(g: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y[k, o] = sum_i sum_{j<=k} g[k-j, o, i] x[j, i]: the block
    lower-triangular Toeplitz map of g (N, p, m) on x (N, m), to (N, p)."""
    return np.column_stack([sum(causal_convolution(g[:, o, i], x[:, i]) for i in range(g.shape[2]))
                            for o in range(g.shape[1])])


def block_convolution_transpose(g: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The transpose of ``block_convolution`` on w (N, p), to (N, m)."""
    return np.column_stack([sum(causal_convolution_transpose(g[:, o, i], w[:, o]) for o in range(g.shape[1]))
                            for i in range(g.shape[2])])


def block_causal_inverse(m: np.ndarray, n: int) -> np.ndarray:
    """The first n blocks of the inverse of the block lower-triangular
    Toeplitz matrix with blocks m (K, q, q), m[0] invertible: h (n, q, q) with
    M^-1 x = block_convolution(h, x). The matrix form of ``causal_inverse``
    (Newton's iteration on power series with FFT products)."""
    m = np.asarray(m, dtype=float)
    q = m.shape[1]

    def times(a, b):  # the first len(b) blocks of the series product a b
        return np.stack([block_convolution(a[:len(b)], b[:, :, c]) for c in range(q)], axis=2)

    h = np.linalg.inv(m[0])[None]
    while len(h) < n:
        size = min(2 * len(h), n)
        padded = np.concatenate([h, np.zeros((size - len(h), q, q))])
        residual = times(m, padded)  # m h, = I to len(h) blocks
        residual[0] -= np.eye(q)
        h = padded - times(h, residual)
    return h[:n]


def causal_inverse(m: np.ndarray, n: int) -> np.ndarray:
    """The first n samples of the pulse response of 1 / m(z): the first
    column of M^-1, M the lower-triangular Toeplitz matrix of m (m[0] != 0),
    so M^-1 x = causal_convolution(result, x): ``block_causal_inverse`` with
    1-by-1 blocks, O(N log N), against O(N^2) for filtering a pulse by 1 / m."""
    m = np.asarray(m, dtype=float)
    if m[0] == 0:
        raise ValueError("m[0] = 0: the lower-triangular Toeplitz matrix of m is singular")
    return block_causal_inverse(m[:, None, None], n)[:, 0, 0]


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
"""The default start of the settled measures, s (the run configuration's
``settled_after_s``): they leave out the start of a trial, where the paper's
sine (non-zero velocity at t = 0) cannot be followed from rest."""


@dataclass
class ErrorMeasures:
    """Size of one trial's error, in the outputs' unit (rad for the arm):
    over the whole trial and settled, from ``settled_after_s`` on (NaN for a
    trial that ends before); for several outputs over all samples of all of
    them."""

    rms_error: float
    max_abs_error: float
    rms_error_settled: float
    max_abs_error_settled: float


def error_measures(e: np.ndarray, time: np.ndarray, settled_after_s: float = SETTLED_AFTER_S) -> ErrorMeasures:
    """RMS and max |e| of the error e (N+1,) or (N+1, p) on the time grid,
    whole and settled (the samples at ``settled_after_s`` and after).

    Parameters
    ----------
    e : ndarray, shape (N+1,) or (N+1, p)
        The error, the outputs' unit.
    time : ndarray, shape (N+1,)
        The grid, s.
    settled_after_s : float
        Where the settled measures start, s.

    Returns
    -------
    ErrorMeasures
        ``rms_error``, ``max_abs_error`` and the same from
        ``settled_after_s`` on (``rms_error_settled``,
        ``max_abs_error_settled``).

    Examples
    --------
    >>> t = np.array([0.0, 0.25, 0.5, 0.75])
    >>> m = error_measures(np.array([4.0, -2.0, 1.0, 1.0]), t)
    >>> round(m.rms_error, 4), m.max_abs_error, m.rms_error_settled  # sqrt(22 / 4); the last two samples
    (2.3452, 4.0, 1.0)
    >>> error_measures(np.array([4.0, -2.0, 1.0, 1.0]), t, settled_after_s=0.25).max_abs_error_settled
    2.0
    """
    settled = e[np.asarray(time) >= settled_after_s]
    return ErrorMeasures(root_mean_square(e), float(np.abs(e).max()),
                         root_mean_square(settled) if settled.size else float("nan"),
                         float(np.abs(settled).max()) if settled.size else float("nan"))


def root_mean_square(x: np.ndarray) -> float:
    """sqrt(mean(x^2)) over every element of ``x``; where the squares
    overflow (|x| near 1e154 and above), the same computed on x / max |x|,
    which is finite for finite ``x``.

    Examples
    --------
    >>> root_mean_square(np.array([3.0, 4.0, 0.0, 0.0]))  # sqrt(25 / 4)
    2.5
    >>> root_mean_square(np.array([3e300, 4e300, 0.0, 0.0]))
    2.5e+300
    """
    with np.errstate(over="ignore"):
        value = float(np.sqrt(np.mean(x ** 2)))
    if math.isinf(value) and bool(np.isfinite(x).all()):
        peak = float(np.abs(x).max())
        value = peak * float(np.sqrt(np.mean((x / peak) ** 2)))
    return value


def common_unit(units: dict[str, str], names: list[str] | tuple[str, ...]) -> str:
    """The unit of all ``names`` (in ``units``, name to unit) if they share
    one, else "" (errors pooled over outputs of different units have none)."""
    found = {units.get(name, "") for name in names}
    return found.pop() if len(found) == 1 else ""
