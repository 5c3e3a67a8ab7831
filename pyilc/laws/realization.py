"""A state-space realisation of identified pulse responses, and the
norm-optimal ILC update on it by a Riccati recursion: O(N n^2) operations
and O(N n m) memory instead of the lifted model's N-by-N matrices.

numpy, and the kernel library's C for the Riccati gains and the update's
two recursions (``ilc_riccati.h``, whose update the learner FMU runs too);
nothing here knows FMI or a run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import ilc_kernels

from ..native import NativeModule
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


RICCATI_DECLARATIONS = """
long pyilc_riccati_gains(const double *a, const double *b, const double *c, double weight, int order, int m, int p,
                         long n, double *gains, double *solves, double *work);
long pyilc_riccati_gains_work_size(int order, int m);
void pyilc_riccati_step(const double *a, const double *b, const double *c, const double *gains, const double *solves,
                        int order, int m, int p, long n, const double *target, double *v, double *work);
long pyilc_riccati_work_size(int order, int m, long n);
"""

RICCATI_SOURCE = r"""
#include "ilc_riccati.h"

/* the kernel's riccati_step on a contiguous target */
void pyilc_riccati_step(const double *a, const double *b, const double *c, const double *gains, const double *solves,
                        int order, int m, int p, long n, const double *target, double *v, double *work)
{
    riccati_step(a, b, c, gains, solves, order, m, p, n, target, p, v, work);
}

long pyilc_riccati_work_size(int order, int m, long n) { return riccati_work_size(order, m, n); }

long pyilc_riccati_gains(const double *a, const double *b, const double *c, double weight, int order, int m, int p,
                         long n, double *gains, double *solves, double *work)
{
    return riccati_gains(a, b, c, weight, order, m, p, n, gains, solves, work);
}

long pyilc_riccati_gains_work_size(int order, int m) { return riccati_gains_work_size(order, m); }
"""

RICCATI = NativeModule("_pyilc_riccati", RICCATI_DECLARATIONS, RICCATI_SOURCE, (ilc_kernels.RICCATI,))
"""The kernel library's Riccati gains and step (``ilc_riccati.h``), whose step the learner FMU compiles too."""


def riccati_gains_reference(a: np.ndarray, b: np.ndarray, c: np.ndarray, weight: float,
                            samples: int) -> tuple[np.ndarray, np.ndarray]:
    """The gains K_k and solves J_k (N, m, n) of the backward Riccati
    recursion for the input weight ``weight``: P_(N-1) = C^T C,
    J_k = (w I + B^T P_k B)^-1 B^T, K_k = J_k P_k A,
    P_(k-1) = A^T P_k (A - B K_k) + C^T C (kept symmetric against round-off).
    numpy, sample by sample: the reference of the C kernel
    (``ilc_riccati.h``), and what runs where it cannot be built."""
    m, order = b.shape[1], a.shape[0]
    ctc = c.T @ c
    p_matrix = ctc.copy()
    gains, solves = np.empty((samples, m, order)), np.empty((samples, m, order))
    identity = weight * np.eye(m)
    for k in range(samples - 1, -1, -1):
        bt_p = b.T @ p_matrix
        solves[k] = np.linalg.solve(identity + bt_p @ b, b.T)
        gains[k] = solves[k] @ p_matrix @ a
        if k >= 1:
            p_matrix = a.T @ p_matrix @ (a - b @ gains[k]) + ctc
            p_matrix = 0.5 * (p_matrix + p_matrix.T)  # keep it symmetric against round-off
    return gains, solves


def riccati_step_reference(a: np.ndarray, b: np.ndarray, c: np.ndarray, gains: np.ndarray, solves: np.ndarray,
                           target: np.ndarray) -> np.ndarray:
    """The input change v (N, m) for ``target`` (N, p) on the realisation
    (A, B, C) at rest with the Riccati gains K_k and solves J_k (N, m, n):
    the costate backward, s[N-1] = C^T t[N-1],
    s[k] = (A - B K_(k+1))^T s[k+1] + C^T t[k], f[k] = J_k s[k]; the state
    forward from rest, v[k] = f[k] - K_k x[k],
    x[k+1] = (A - B K_k) x[k] + B f[k]. numpy, sample by sample: the
    reference of the C kernel (``ilc_riccati.h``), and what runs where it
    cannot be built."""
    count, order = len(target), a.shape[0]
    pulled = target @ c  # C^T t[k] for every k
    costate = np.empty((count, order))
    s = pulled[-1]
    costate[-1] = s
    for k in range(count - 2, -1, -1):
        s = a.T @ s - gains[k + 1].T @ (b.T @ s) + pulled[k]
        costate[k] = s
    feedforward = np.einsum("kmn,kn->km", solves, costate)
    v = np.empty_like(feedforward)
    x = np.zeros(order)
    for k in range(count):
        kx = gains[k] @ x
        v[k] = feedforward[k] - kx
        x = a @ x - b @ kx + b @ feedforward[k]
    return v


class RiccatiTracker:
    """The norm-optimal ILC update on a realisation started at rest: the input
    change v[0..N-1] minimising
    sum_{k=1..N} |target[k-1] - y[k]|^2 + weight sum_k |v[k]|^2,
    the finite-horizon LQ tracking problem.

    Its backward Riccati recursion does not depend on the target, so its
    gains K_k and solves J_k = (w I + B^T P B)^-1 B^T are computed once here
    (O(N n^3) time, O(N n m) memory; ``riccati_gains_reference``, in C);
    ``step`` then runs two closed-loop recursions of O(N n^2) each
    (``riccati_step_reference``, in C). The gains of a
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
        self.system, self.weight, self.samples = system, weight, samples
        module = RICCATI.load()
        if module is None:
            self.gains, self.solves = riccati_gains_reference(system.A, system.B, system.C, weight, samples)
            return
        a, b, c = (np.ascontiguousarray(x, dtype=float) for x in (system.A, system.B, system.C))
        order, m, p = a.shape[0], b.shape[1], c.shape[0]
        self.gains, self.solves = np.empty((samples, m, order)), np.empty((samples, m, order))
        work = np.empty(module.lib.pyilc_riccati_gains_work_size(order, m))
        ffi = module.ffi
        failed = module.lib.pyilc_riccati_gains(*(ffi.from_buffer("double[]", x) for x in (a, b, c)), float(weight),
                                                order, m, p, samples,
                                                *(ffi.from_buffer("double[]", x) for x in (self.gains, self.solves,
                                                                                           work)))
        if failed:
            raise ValueError(f"w I + B^T P B is not positive definite at sample {failed - 1} (weight = {weight!r}, "
                             "which must be > 0, and a realisation whose Riccati recursion stays finite)")

    def step(self, target: np.ndarray) -> np.ndarray:
        """v (N, m) for ``target`` (N, p): equal to the lifted solution
        (G^T G + w I)^-1 G^T target; the kernel library's C
        (``ilc_riccati.h``, the learner's too), else its numpy reference."""
        target = np.ascontiguousarray(target, dtype=float)
        if target.ndim != 2 or len(target) != self.samples:
            raise ValueError(f"target of shape {target.shape}; this tracker is for {self.samples} samples")
        system = self.system
        module = RICCATI.load()
        if module is None:
            return riccati_step_reference(system.A, system.B, system.C, self.gains, self.solves, target)
        order, m, p = system.A.shape[0], system.B.shape[1], system.C.shape[0]
        tables = [np.ascontiguousarray(x, dtype=float) for x in (system.A, system.B, system.C, self.gains, self.solves)]
        v = np.empty((self.samples, m))
        work = np.empty(module.lib.pyilc_riccati_work_size(order, m, self.samples))
        ffi = module.ffi
        pointers = [ffi.from_buffer("double[]", x) for x in (*tables, target)]
        module.lib.pyilc_riccati_step(*pointers[:5], order, m, p, self.samples, pointers[5],
                                      ffi.from_buffer("double[]", v), ffi.from_buffer("double[]", work))
        return v
