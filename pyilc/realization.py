"""A state-space realisation of identified pulse responses, and the
norm-optimal ILC update on it by a Riccati recursion: O(N n^2) operations
and O(N n m) memory instead of the lifted model's N-by-N matrices.

Pure numpy: nothing here knows FMI or a run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import fractional_matrix_power
from scipy.signal import fftconvolve


@dataclass
class StateSpace:
    """x[k+1] = A x[k] + B u[k], y[k] = C x[k] (no direct feedthrough), with
    the Hankel singular values the order was chosen from and how far the
    realisation's pulse response is from the identified one (relative to its
    largest value)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    hankel_singular_values: np.ndarray
    pulse_error: float

    @property
    def order(self) -> int:
        return self.A.shape[0]


def pulse_response(system: StateSpace, samples: int) -> np.ndarray:
    """g[k] = C A^(k-1) B for k = 1..samples-1, g[0] = 0, shape (samples, p, m)."""
    out = np.zeros((samples, system.C.shape[0], system.B.shape[1]))
    x = system.B.copy()
    for k in range(1, samples):
        out[k] = system.C @ x
        x = system.A @ x
    return out


def realize(g: np.ndarray, hankel_blocks: int = 300, tolerance: float = 1e-12, max_order: int = 60,
            stride: int = 1) -> StateSpace:
    """The eigensystem realisation of the pulse responses g (N+1, p, m),
    g[0] = 0: the order is the number of Hankel singular values above
    ``tolerance`` times the largest (at most ``max_order``), from a Hankel
    matrix of ``hankel_blocks`` block rows and columns (fewer if the horizon
    is short) of every ``stride``-th sample, g[1 + (i + j) stride] =
    C (A^stride)^(i+j) B, so that the Hankel spans ``stride`` times as long;
    A is then the principal ``stride``-th root of A^stride (Schur-Pade).
    ``pulse_error`` checks the result over the whole horizon."""
    g = np.asarray(g, dtype=float)
    blocks = min(hankel_blocks, (len(g) - 2 - stride) // (2 * stride))
    if blocks < 1:
        raise ValueError(f"{len(g)} samples are too few for a realisation")
    p, m = g.shape[1:]
    h0 = np.block([[g[1 + (i + j) * stride] for j in range(blocks)] for i in range(blocks)])
    h1 = np.block([[g[1 + (i + j + 1) * stride] for j in range(blocks)] for i in range(blocks)])
    u, s, vt = np.linalg.svd(h0)
    order = int(min(max_order, np.sum(s > tolerance * s[0]))) if s[0] > 0 else 0
    if order == 0:
        raise ValueError("the pulse response is zero: there is nothing to realise")
    root = np.sqrt(s[:order])
    a = (u[:, :order].T @ h1 @ vt[:order].T) / root[:, None] / root[None, :]
    if stride > 1:
        a = np.real(fractional_matrix_power(a, 1.0 / stride))
    b = root[:, None] * vt[:order, :m]
    c = u[:p, :order] * root[None, :]
    system = StateSpace(a, b, c, s, 0.0)
    scale = np.abs(g).max()
    system.pulse_error = float(np.abs(pulse_response(system, len(g)) - g).max() / scale) if scale > 0 else 0.0
    return system


def realize_best(g: np.ndarray, good_enough: float = 1e-9) -> StateSpace:
    """``realize`` with the Hankel stride (1, 2, 5, 10, 20, 50 samples) that
    first reproduces the pulse response to ``good_enough``, else the best of
    them: a fine step needs a Hankel matrix that spans the slow modes."""
    best = None
    for stride in (1, 2, 5, 10, 20, 50):
        if (len(g) - 2 - stride) // (2 * stride) < 10:
            break
        try:
            system = realize(g, stride=stride)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if best is None or system.pulse_error < best.pulse_error:
            best = system
        if best.pulse_error <= good_enough:
            break
    if best is None:
        raise ValueError(f"no realisation of {len(g)} samples of pulse response")
    return best


def lifted_gain_squared(g: np.ndarray, iterations: int = 200) -> float:
    """|G|_2^2 of the lifted map y[1:] = G u[:-1] of pulse responses g
    (N+1, p, m), by power iteration on G^T G with FFT convolutions (no
    matrix): O(N log N) a product."""
    n, p, m = len(g) - 1, g.shape[1], g.shape[2]

    def forward(v):  # v (n, m) -> G v (n, p)
        return np.column_stack([sum(fftconvolve(g[1:, o, i], v[:, i])[:n] for i in range(m)) for o in range(p)])

    def backward(w):  # w (n, p) -> G^T w (n, m)
        return np.column_stack([sum(fftconvolve(g[1:, o, i][::-1], w[:, o])[n - 1:] for o in range(p))
                                for i in range(m)])

    x = np.ones((n, m)) / np.sqrt(n * m)
    value = 0.0
    for _ in range(iterations):
        y = backward(forward(x))
        norm = np.linalg.norm(y)
        if norm == 0:
            return 0.0
        x, previous, value = y / norm, value, float(np.sum(x * y))
        if abs(value - previous) <= 1e-12 * abs(value):
            break
    return value


def norm_optimal_step(system: StateSpace, weight: float, target: np.ndarray) -> np.ndarray:
    """The input change v[0..N-1] minimising
    sum_{k=1..N} |target[k-1] - y[k]|^2 + weight sum_k |v[k]|^2 for the
    realisation started at rest: the finite-horizon LQ tracking problem,
    by a backward Riccati recursion (gains K_k and feed-forward f_k) and a
    forward pass v_k = -K_k x_k + f_k. ``target`` has shape (N, p); the
    result (N, m) equals the lifted solution (G^T G + w I)^-1 G^T target."""
    a, b, c = system.A, system.B, system.C
    n_samples = len(target)
    m = b.shape[1]
    ctc = c.T @ c
    p_matrix = ctc.copy()
    s = c.T @ target[n_samples - 1]
    gains = np.empty((n_samples, m, a.shape[0]))
    feedforward = np.empty((n_samples, m))
    identity = weight * np.eye(m)
    for k in range(n_samples - 1, -1, -1):
        bt_p = b.T @ p_matrix
        factor = identity + bt_p @ b
        gains[k] = np.linalg.solve(factor, bt_p @ a)
        feedforward[k] = np.linalg.solve(factor, b.T @ s)
        if k >= 1:
            closed = a - b @ gains[k]
            p_matrix = a.T @ p_matrix @ closed + ctc
            p_matrix = 0.5 * (p_matrix + p_matrix.T)  # keep it symmetric against round-off
            s = closed.T @ s + c.T @ target[k - 1]
    x = np.zeros(a.shape[0])
    v = np.empty((n_samples, m))
    for k in range(n_samples):
        v[k] = feedforward[k] - gains[k] @ x
        x = a @ x + b @ v[k]
    return v
