"""A state-space realisation of identified pulse responses, and the
norm-optimal ILC update on it by a Riccati recursion: O(N n^2) operations
and O(N n m) memory instead of the lifted model's N-by-N matrices.

Pure numpy: nothing here knows FMI or a run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..signals import block_convolution, block_convolution_transpose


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
    shift = np.add.outer(np.arange(blocks), np.arange(blocks))  # i + j

    def hankel(offset: int) -> np.ndarray:  # block (i, j) = g[1 + (i + j + offset) stride], (blocks p, blocks m)
        return g[1 + (shift + offset) * stride].transpose(0, 2, 1, 3).reshape(blocks * p, blocks * m)

    h0, h1 = hankel(0), hankel(1)
    u, s, vt = np.linalg.svd(h0)
    order = int(min(max_order, np.sum(s > tolerance * s[0]))) if s[0] > 0 else 0
    if order == 0:
        raise ValueError("the pulse response is zero: there is nothing to realise")
    root = np.sqrt(s[:order])
    a = (u[:, :order].T @ h1 @ vt[:order].T) / root[:, None] / root[None, :]
    if stride > 1:
        from scipy.linalg import fractional_matrix_power  # imported ahead by the set-up (registry.MODEL_IMPORTS)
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


def power_iteration(apply, start: np.ndarray, iterations: int) -> float:
    """The largest eigenvalue of a symmetric positive semi-definite operator
    ``apply`` by power iteration from ``start`` (a unit vector), stopping
    once the Rayleigh quotient changes by at most 1e-12 relative."""
    x, value = start, 0.0
    for _ in range(iterations):
        y = apply(x)
        norm = np.linalg.norm(y)
        if norm == 0:
            return 0.0
        x, previous, value = y / norm, value, float(x.ravel() @ y.ravel())
        if abs(value - previous) <= 1e-12 * abs(value):
            break
    return value


def lifted_gain_squared(g: np.ndarray, iterations: int = 200) -> float:
    """|G|_2^2 of the lifted map y[1:] = G u[:-1] of pulse responses g
    (N+1, p, m), by power iteration on G^T G with FFT convolutions (no
    matrix): O(N log N) a product."""
    n, m = len(g) - 1, g.shape[2]
    return power_iteration(lambda x: block_convolution_transpose(g[1:], block_convolution(g[1:], x)),
                           np.ones((n, m)) / np.sqrt(n * m), iterations)


def closed_loop_states(a: np.ndarray, b: np.ndarray, gains: np.ndarray, drive: np.ndarray, x0: np.ndarray,
                       transpose: bool = False) -> np.ndarray:
    """The states x[0..K] of x[k+1] = Phi_k x[k] + drive[k], x[0] = x0, with
    Phi_k = A - B K_k (``transpose``: Phi_k^T), gains K_k (K, m, n), drive
    (K, n).

    The horizon is cut into about sqrt(K) blocks of about sqrt(K) samples;
    each block's response to its drive from rest and its transition matrix
    are stepped for all blocks at once, the block starts then follow in one
    short pass, and a last pass for all blocks at once gives every state: 3
    sqrt(K) + sqrt(K) numpy steps instead of K Python ones, for n + 1 times
    the operations (so a Python loop above ``BLOCKED_ORDER_LIMIT`` states).
    """
    count, n = drive.shape
    gains_t = gains.transpose(0, 2, 1)

    def phi(ks, x):  # Phi_k x for a batch of steps ks and x (batch, n, columns)
        if transpose:
            return a.T @ x - gains_t[ks] @ (b.T @ x)
        return a @ x - b @ (gains[ks] @ x)

    states = np.empty((count + 1, n))
    states[0] = x0
    if n > BLOCKED_ORDER_LIMIT or count < 64:
        x = np.asarray(x0, dtype=float)
        for k in range(count):
            if transpose:
                x = a.T @ x - gains_t[k] @ (b.T @ x) + drive[k]
            else:
                x = a @ x - b @ (gains[k] @ x) + drive[k]
            states[k + 1] = x
        return states
    length = int(np.ceil(np.sqrt(count)))
    blocks = int(np.ceil(count / length))
    starts = np.arange(blocks) * length
    # pass 1: every block from rest (column 0) and its transition matrix (columns 1..n)
    z = np.zeros((blocks, n, 1 + n))
    z[:, :, 1:] = np.eye(n)
    for j in range(length):
        ks = starts + j
        valid = ks < count
        ks = np.minimum(ks, count - 1)
        stepped = phi(ks, z)
        stepped[:, :, 0] += drive[ks]
        z = np.where(valid[:, None, None], stepped, z)
    # pass 2: the state at each block's start
    block_start = np.empty((blocks, n))
    x = np.asarray(x0, dtype=float)
    for i in range(blocks):
        block_start[i] = x
        x = z[i, :, 1:] @ x + z[i, :, 0]
    # pass 3: every state, all blocks at once
    x = block_start[:, :, None]
    for j in range(length):
        ks = starts + j
        valid = ks < count
        ks = np.minimum(ks, count - 1)
        x = phi(ks, x) + drive[ks][:, :, None]
        states[ks[valid] + 1] = x[valid, :, 0]
    return states


BLOCKED_ORDER_LIMIT = 24
"""Largest realisation order for which ``closed_loop_states`` steps blocks
at once (above it the extra n + 1 factor of operations costs more than the
Python loop it saves)."""


class RiccatiTracker:
    """The norm-optimal ILC update on a realisation started at rest: the input
    change v[0..N-1] minimising
    sum_{k=1..N} |target[k-1] - y[k]|^2 + weight sum_k |v[k]|^2,
    the finite-horizon LQ tracking problem.

    Its backward Riccati recursion does not depend on the target, so its
    gains K_k and solves J_k = (w I + B^T P B)^-1 B^T are computed once here
    (O(N n^3) time, O(N n m) memory); ``step`` then runs two closed-loop
    recursions of O(N n^2) each (``closed_loop_states``). The gains of a
    lightly damped plant do not settle within a trial (the arm at 1 ms:
    still 1e-7 relative change per sample after 6,000), so none is taken as
    constant.

    Parameters
    ----------
    system : StateSpace
    weight : float
        w, absolute.
    samples : int
        N, the length of the targets ``step`` takes.
    """

    def __init__(self, system: StateSpace, weight: float, samples: int):
        a, b, c = system.A, system.B, system.C
        self.system, self.weight, self.samples = system, weight, samples
        m, order = b.shape[1], a.shape[0]
        ctc = c.T @ c
        p_matrix = ctc.copy()
        self.gains = np.empty((samples, m, order))
        self.solves = np.empty((samples, m, order))
        identity = weight * np.eye(m)
        for k in range(samples - 1, -1, -1):
            bt_p = b.T @ p_matrix
            self.solves[k] = np.linalg.solve(identity + bt_p @ b, b.T)
            self.gains[k] = self.solves[k] @ p_matrix @ a
            if k >= 1:
                p_matrix = a.T @ p_matrix @ (a - b @ self.gains[k]) + ctc
                p_matrix = 0.5 * (p_matrix + p_matrix.T)  # keep it symmetric against round-off

    def step(self, target: np.ndarray) -> np.ndarray:
        """v (N, m) for ``target`` (N, p): equal to the lifted solution
        (G^T G + w I)^-1 G^T target."""
        target = np.asarray(target, dtype=float)
        if len(target) != self.samples:
            raise ValueError(f"target of {len(target)} samples; this tracker is for {self.samples}")
        a, b = self.system.A, self.system.B
        pulled = target @ self.system.C  # C^T target[k] for every k, (N, n)
        # backward: s_(N-1) = C^T target[N-1], s_(k-1) = Phi_k^T s_k + C^T target[k-1]; in reversed time
        # r_j = s_(N-1-j), r_(j+1) = Phi_(N-1-j)^T r_j + C^T target[N-2-j]
        reversed_s = closed_loop_states(a, b, self.gains[:0:-1], pulled[-2::-1], pulled[-1], transpose=True)
        feedforward = np.einsum("kmn,kn->km", self.solves, reversed_s[::-1])  # f_k = J_k s_k
        # forward: x_(k+1) = Phi_k x_k + B f_k from rest, v_k = f_k - K_k x_k
        states = closed_loop_states(a, b, self.gains, feedforward @ b.T, np.zeros(a.shape[0]))
        return feedforward - np.einsum("kmn,kn->km", self.gains, states[:-1])
