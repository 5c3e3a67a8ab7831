"""The long-horizon machinery against explicit matrices: every operator the
analysis applies without storing it (convolutions, the closed-loop inverse,
the transposes of the law's pieces, the trial map and its adjoint) and the
blocked closed-loop recursion of the Riccati update, on small horizons where
the matrices are cheap."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_triangular, toeplitz
from scipy.signal import lfilter

from pyilc.analysis import analyze as an
from pyilc.laws import PDGains, TrialData, make_pd_law
from pyilc.laws.realization import (RICCATI, RiccatiTracker, StateSpace, riccati_gains_reference,
                                    riccati_step_reference)
from pyilc.signals import (ZeroPhaseLowPass, block_causal_inverse, block_convolution, block_convolution_transpose,
                           causal_convolution, causal_convolution_transpose, causal_inverse, derivative,
                           derivative_transpose, lead,
                           lead_transpose)

N = 240
H = 0.01
rng = np.random.default_rng(11)


def as_matrix(operator, n: int = N) -> np.ndarray:
    """The matrix of a linear map of one column, column by column."""
    return np.column_stack([operator(column) for column in np.eye(n)])


@pytest.mark.parametrize("name, forward, transpose", [
    ("q filter", ZeroPhaseLowPass(3.0, H).__call__, ZeroPhaseLowPass(3.0, H).transpose),
    ("q filter order 4", ZeroPhaseLowPass(10.0, H, order=4).__call__, ZeroPhaseLowPass(10.0, H, order=4).transpose),
    ("derivative", lambda x: derivative(x, H), lambda w: derivative_transpose(w, H)),
    ("lead 0", lambda x: lead(x, 0), lambda w: lead_transpose(w, 0)),
    ("lead 7", lambda x: lead(x, 7), lambda w: lead_transpose(w, 7)),
    ("lead past the end", lambda x: lead(x, N + 5), lambda w: lead_transpose(w, N + 5)),
])
def test_each_transpose_is_the_transpose_of_its_signal_operation(name, forward, transpose):
    np.testing.assert_allclose(as_matrix(transpose), as_matrix(forward).T, rtol=0, atol=1e-13)


def test_the_q_filter_transpose_refuses_a_signal_shorter_than_its_padding():
    q = ZeroPhaseLowPass(3.0, H)
    with pytest.raises(ValueError, match=f"more than {q.padlen} samples, not {q.padlen}"):
        q.transpose(np.ones(q.padlen))


def test_convolutions_are_the_toeplitz_products():
    g, x, w = rng.standard_normal(N), rng.standard_normal(N), rng.standard_normal(N)
    G = toeplitz(g, np.zeros(N))
    np.testing.assert_allclose(causal_convolution(g, x), G @ x, atol=1e-12)
    np.testing.assert_allclose(causal_convolution_transpose(g, w), G.T @ w, atol=1e-12)
    blocks = rng.standard_normal((N, 2, 3))  # 2 outputs, 3 inputs
    u = rng.standard_normal((N, 3))
    expected = np.column_stack([sum(toeplitz(blocks[:, o, i], np.zeros(N)) @ u[:, i] for i in range(3))
                                for o in range(2)])
    np.testing.assert_allclose(block_convolution(blocks, u), expected, atol=1e-11)
    v = rng.standard_normal((N, 2))
    np.testing.assert_allclose(np.sum(block_convolution(blocks, u) * v), np.sum(u * block_convolution_transpose(blocks, v)),
                               rtol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 5, 64, 1000, 5000])
def test_the_causal_inverse_solves_the_triangular_toeplitz_system(n):
    k = np.arange(n - 1)
    # like 1 + C g of a PD loop on a lightly damped mode and a rigid-body mode: a tail that does not decay
    m = np.r_[1.3, 0.4 * 0.97 ** k * np.cos(0.2 * k) + 1e-3 * (k + 1)]
    b = rng.standard_normal(n)
    pulse = np.zeros(n)
    pulse[0] = 1.0
    recursion = lfilter([1.0], m, pulse)  # the pulse response of 1/m by its O(n^2) recursion
    # FFT products carry round-off of about eps |m|_1 |h|_1 (1.5e-10 at 5000 samples, where |h| does not decay);
    # the recursion is direct summation
    bound = 1e-15 * np.abs(m).sum() * np.abs(recursion).sum()
    np.testing.assert_allclose(causal_inverse(m, n), recursion, rtol=0, atol=bound)
    if n <= 1000:
        M = toeplitz(m, np.zeros(n))
        np.testing.assert_allclose(causal_convolution(causal_inverse(m, n), b), solve_triangular(M, b, lower=True),
                                   rtol=1e-10, atol=1e-12)
    with pytest.raises(ValueError, match="m\\[0\\] = 0"):
        causal_inverse(np.r_[0.0, m[1:]], n)


def plant() -> an.LiftedPlant:
    """A lightly damped second-order mode on a rigid-body mode, sampled at H."""
    k = np.arange(N)
    g = np.r_[0.0, H ** 2 * (k + 0.5) + 0.02 * np.exp(-0.01 * k) * np.sin(0.3 * (k + 1))]
    return an.LiftedPlant(H, {"tip_angle": g, "hub_angle": 1.5 * g})


LAWS = {
    "p": dict(name="p", gains=PDGains(psi2=0.8), lead_samples=1),
    "pd, lead, q": dict(name="pd", gains=PDGains(psi2=0.5, phi2=0.05), lead_samples=4, q=ZeroPhaseLowPass(8.0, H)),
    "ocl-pd, q": dict(name="ocl-pd", gains=PDGains(psi1=2.0, phi1=0.1, psi2=0.5, phi2=0.05), lead_samples=3,
                      q=ZeroPhaseLowPass(8.0, H)),
    "cl-pd on the hub, delay 2": dict(name="cl-pd", gains=PDGains(psi1=1.0, phi1=0.2), lead_samples=1, feedback=1,
                                      delay=2),
}


def pd_law(name, gains, lead_samples, q=None, feedback=0, delay=0):
    return make_pd_law(name, gains, H, lead_samples, None, feedback, q, delay)


@pytest.mark.parametrize("case", list(LAWS))
def test_the_trial_map_and_its_adjoint_are_the_explicit_map_and_its_transpose(case):
    """T built independently: u_{i+1} = M^-1 (law feed-forward of (u_i, r - G u_i) + C r), differenced over unit
    inputs (the affine part cancels), with M by a dense triangular solve."""
    lifted = plant()
    n = lifted.n
    t = np.arange(n) * H
    reference = np.sin(2 * t)
    run = an.LiftedRun(lifted, reference, "tip_angle", ("tip_angle", "hub_angle"))
    law = pd_law(**LAWS[case])
    T = run.trial_map(law)
    matrix = T @ np.eye(n - 1)
    np.testing.assert_allclose(np.column_stack([T.matvec(c) for c in np.eye(n - 1)[:5]]), matrix[:, :5],
                               atol=1e-12)
    np.testing.assert_allclose(T.H @ np.eye(n - 1), matrix.T, rtol=0, atol=1e-9 * np.abs(matrix).max())

    G = toeplitz(lifted.pulse("tip_angle"), np.zeros(n))
    fb = law.feedback([], reference)
    fb = fb.linear_pd() if fb else None
    fed_back = toeplitz(lifted.pulse(("tip_angle", "hub_angle")[fb.indices[0]]), np.zeros(n)) if fb else None

    def next_input(u):  # one trial of the law on the explicit model
        ff = law.feedforward([TrialData(u, G @ u, reference - G @ u)], n, 1)[:, 0]
        if fb is None:
            out = ff
        else:  # u = ff + C (r - G_fb u), C the delayed PD on the samples
            C = as_matrix(fb.apply, n)
            out = np.linalg.solve(np.eye(n) + C @ fed_back, ff + C @ reference)
        out[-1] = out[-2]
        return out

    base = next_input(np.zeros(n))
    explicit = np.column_stack([next_input(np.r_[c, c[-1]]) - base for c in np.eye(n - 1)])[:-1]
    np.testing.assert_allclose(matrix, explicit, rtol=0, atol=1e-9 * np.abs(explicit).max())


@pytest.mark.parametrize("order, m, p, count", [(5, 2, 3, 2000), (1, 1, 1, 7), (3, 1, 2, 64)])
def test_the_riccati_kernel_is_its_numpy_reference(order, m, p, count):
    """The C step (``ilc_riccati.h``) against ``riccati_step_reference``, which writes the recursions out with
    each Phi_k = A - B K_k made explicit: a different gain every sample, several inputs and outputs."""
    a = 0.3 * rng.standard_normal((order, order))
    b, c = rng.standard_normal((order, m)), rng.standard_normal((p, order))
    gains, solves = 0.1 * rng.standard_normal((count, m, order)), rng.standard_normal((count, m, order))
    target = rng.standard_normal((count, p))
    s, costate = target[-1] @ c, [None] * count
    costate[-1] = s
    for k in range(count - 2, -1, -1):
        s = (a - b @ gains[k + 1]).T @ s + c.T @ target[k]
        costate[k] = s
    x, expected = np.zeros(order), []
    for k in range(count):
        f = solves[k] @ costate[k]
        expected.append(f - gains[k] @ x)
        x = (a - b @ gains[k]) @ x + b @ f
    reference = riccati_step_reference(a, b, c, gains, solves, target)
    np.testing.assert_allclose(reference, np.array(expected), rtol=1e-11, atol=1e-12)
    assert RICCATI.load() is not None, RICCATI.error
    tracker = RiccatiTracker.__new__(RiccatiTracker)  # the step on these tables, whatever realisation made them
    tracker.system, tracker.samples = StateSpace(a, b, c, np.ones(order), 0.0), count
    tracker.gains, tracker.solves = gains, solves
    np.testing.assert_allclose(tracker.step(target), reference, rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("order, m, p, count", [(5, 2, 3, 400), (1, 1, 1, 7), (3, 1, 2, 64), (8, 3, 1, 300)])
def test_the_riccati_gains_kernel_is_its_numpy_reference_and_reaches_the_algebraic_riccati_solution(order, m, p,
                                                                                                     count):
    """The C gains (``ilc_riccati.h``) against ``riccati_gains_reference`` (numpy's LU solve and BLAS sums, where
    the kernel solves by Cholesky and sums in index order) at every sample, and both against scipy's solution of
    the discrete algebraic Riccati equation, which the first gains of a long horizon on a stable A approach:
    K = (w I + B^T P B)^-1 B^T P A."""
    a = rng.standard_normal((order, order))
    a *= 0.8 / max(abs(np.linalg.eigvals(a)))  # stable: the recursion settles to the algebraic solution
    b, c, weight = rng.standard_normal((order, m)), rng.standard_normal((p, order)), 0.7
    assert RICCATI.load() is not None, RICCATI.error
    tracker = RiccatiTracker(StateSpace(a, b, c, np.ones(order), 0.0), weight, count)
    gains, solves = riccati_gains_reference(a, b, c, weight, count)
    np.testing.assert_allclose(tracker.gains, gains, rtol=0, atol=1e-13 * np.abs(gains).max())
    np.testing.assert_allclose(tracker.solves, solves, rtol=0, atol=1e-13 * np.abs(solves).max())
    np.testing.assert_allclose(gains[-1], np.linalg.solve(weight * np.eye(m) + b.T @ c.T @ c @ b, b.T @ c.T @ c @ a),
                               rtol=1e-12)  # the last sample's, from P = C^T C
    if count >= 64:
        from scipy.linalg import solve_discrete_are
        P = solve_discrete_are(a, b, c.T @ c, weight * np.eye(m))
        algebraic = np.linalg.solve(weight * np.eye(m) + b.T @ P @ b, b.T @ P @ a)
        np.testing.assert_allclose(tracker.gains[0], algebraic, rtol=0, atol=1e-10 * np.abs(algebraic).max())


def test_a_riccati_recursion_that_is_not_positive_definite_is_refused_with_its_sample():
    """A weight that is not > 0 on a B that the outputs do not see: w I + B^T P B = w I, refused at the last
    sample (where the recursion starts) by the kernel, with a ValueError naming the sample and the weight."""
    order, m = 2, 1
    system = StateSpace(0.5 * np.eye(order), np.zeros((order, m)), np.ones((1, order)), np.ones(order), 0.0)
    with pytest.raises(ValueError, match=r"not positive definite at sample 9 \(weight = -1.0, which must be > 0"):
        RiccatiTracker(system, -1.0, 10)


def test_the_block_causal_inverse_solves_the_block_triangular_toeplitz_system():
    n, q = 60, 3
    m = 0.1 * rng.standard_normal((n, q, q))
    m[0] = np.eye(q) + 0.2 * rng.standard_normal((q, q))
    M = np.zeros((n * q, n * q))
    for i in range(n):
        for j in range(i + 1):
            M[i * q:(i + 1) * q, j * q:(j + 1) * q] = m[i - j]
    x = rng.standard_normal((n, q))
    np.testing.assert_allclose(block_convolution(block_causal_inverse(m, n), x),
                               np.linalg.solve(M, x.ravel()).reshape(n, q), rtol=0, atol=1e-12)


class Stepped:
    """A feedback the lifted model cannot solve for the input: it is stepped in time."""

    def __init__(self, inner):
        self.inner = inner

    def reset(self):
        self.inner.reset()

    def __call__(self, k, outputs):
        return self.inner(k, outputs)


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_a_mimo_pd_loop_solved_for_the_input_is_the_loop_stepped_in_time(delay):
    from pyilc.feedback import LinearPD, PDFeedback
    from pyilc.model.lifted import LiftedTrials
    from pyilc.plant import PlantOptions
    n = 300
    a, b, c = np.diag([0.95, 0.8, 0.6]), rng.standard_normal((3, 2)), rng.standard_normal((3, 3))
    g = np.zeros((n, 3, 2))
    x = b.copy()
    for k in range(1, n):
        g[k] = c @ x
        x = a @ x
    lifted = an.LiftedPlant(0.01, {f"y{o}": g[:, o, :] for o in range(3)})
    trials = LiftedTrials(lifted, PlantOptions(step_size=0.01, stop_time=(n - 1) * 0.01, inputs=["u0", "u1"]),
                          ["y0", "y1", "y2"])
    feedback = PDFeedback(LinearPD(rng.standard_normal((n, 2)), [2, 0], [[0.015, 0.005], [-0.01, 0.02]],
                          [[5e-4, 0.0], [1e-3, 2.5e-4]], 0.01, factor=1.3, delay=delay))
    u_ff = rng.standard_normal((n, 2))
    stepped = trials._closed_loop(u_ff, Stepped(feedback))
    np.testing.assert_allclose(trials._closed_loop(u_ff, feedback), stepped, rtol=0,
                               atol=1e-13 * np.abs(stepped).max())


def test_where_the_riccati_kernel_cannot_be_built_its_numpy_reference_runs(monkeypatch):
    from pyilc import native
    from pyilc.laws import realization
    order, m, p, count = 3, 1, 1, 40
    a, b, c = 0.5 * np.eye(order), rng.standard_normal((order, m)), rng.standard_normal((p, order))
    gains, solves = 0.1 * rng.standard_normal((count, m, order)), rng.standard_normal((count, m, order))
    tracker = RiccatiTracker.__new__(RiccatiTracker)
    tracker.system, tracker.samples = StateSpace(a, b, c, np.ones(order), 0.0), count
    tracker.gains, tracker.solves = gains, solves
    target = rng.standard_normal((count, p))
    broken = native.NativeModule("_pyilc_broken_riccati", "void f(void);", "this is not C")
    monkeypatch.setattr(realization, "RICCATI", broken)
    assert np.array_equal(tracker.step(target), riccati_step_reference(a, b, c, gains, solves, target))
    assert broken.error is not None
    fallback = RiccatiTracker(tracker.system, 0.4, count)  # the gains too
    expected = riccati_gains_reference(a, b, c, 0.4, count)
    assert np.array_equal(fallback.gains, expected[0]) and np.array_equal(fallback.solves, expected[1])
