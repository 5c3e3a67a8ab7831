"""Constrained norm-optimal ILC (issue 24, item 3): with input limits each
update is the QP min |e - G du|^2 + w |du|^2 s.t. lower <= u + du <= upper,
checked against scipy's bounded least squares (``lsq_linear`` on
[G; sqrt(w) I] du = [e; 0], an independent solver), and its trials on the
arm reach the bounded least-squares optimum min |r - G u| s.t. the limits."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import toeplitz
from scipy.optimize import lsq_linear

from pyilc.experiment.config import for_law
from pyilc.experiment.setup import Experiment
from pyilc.laws import NormOptimalLaw, TrialData
from pyilc.model.lifted import identify


def pulse_responses(n: int, inputs: int, outputs: int, seed: int = 1) -> np.ndarray:
    """g[k] = C A^(k-1) B of a stable order-4 system, (n+1, p, m), g[0] = 0."""
    rng = np.random.default_rng(seed)
    a = np.diag([0.97, 0.9, 0.8, 0.5]) + 0.05 * rng.standard_normal((4, 4))
    b, c = rng.standard_normal((4, inputs)), rng.standard_normal((outputs, 4))
    g = np.zeros((n + 1, outputs, inputs))
    x = b.copy()
    for k in range(1, n + 1):
        g[k] = c @ x
        x = a @ x
    return g


def lifted_matrix(g: np.ndarray) -> np.ndarray:
    """G of y[1:] = G u[:-1]: rows output-major, columns input-major."""
    n = len(g) - 1
    return np.block([[toeplitz(g[1:, o, i], np.zeros(n)) for i in range(g.shape[2])] for o in range(g.shape[1])])


@pytest.mark.parametrize("solver", ["riccati", "dense"])
@pytest.mark.parametrize("channels", [(1, 1), (2, 2)], ids=["siso", "mimo"])
def test_one_update_is_the_bounded_least_squares_solution(solver, channels):
    m, p = channels
    n = 60
    g = pulse_responses(n, m, p)
    law = NormOptimalLaw(g, 0.01, weight=1e-3, solver=solver)
    assert law.solver_used == solver
    lower, upper = np.array([-0.5, -np.inf][:m]), np.array([0.3, 0.8][:m])
    law.input_limits = (lower, upper)
    rng = np.random.default_rng(7)
    u = np.clip(0.2 * rng.standard_normal((n + 1, m)), lower, upper)
    reference = 3.0 * np.sin(np.linspace(0, 3, n + 1))[:, None] * np.ones(p)
    y = np.zeros((n + 1, p))
    y[1:] = (lifted_matrix(g) @ u[:-1].T.ravel()).reshape(p, n).T
    e = reference - y
    new = law.learning_update([TrialData(u, y, e)])

    G = lifted_matrix(g)  # the independent reference: scipy's bounded least squares on the stacked system
    du_low = (lower[:, None] - u[:-1].T).ravel()
    du_high = (upper[:, None] - u[:-1].T).ravel()
    stacked = np.vstack([G, np.sqrt(law.weight) * np.eye(n * m)])
    target = np.concatenate([e[1:].T.ravel(), np.zeros(n * m)])
    best = lsq_linear(stacked, target, bounds=(du_low, du_high), method="bvls", tol=1e-14).x
    expected = u[:-1] + best.reshape(m, n).T
    assert np.abs(expected - np.clip(expected, lower, upper)).max() < 1e-12
    np.testing.assert_allclose(new[:-1], expected, rtol=0, atol=1e-6 * np.abs(expected).max())
    assert np.all(new >= lower) and np.all(new <= upper)
    assert np.sum(np.isclose(new[:-1], upper) | np.isclose(new[:-1], lower)) > n // 10  # limits do bind
    np.testing.assert_array_equal(new[-1], new[-2])


def test_on_the_arm_it_reaches_the_bounded_least_squares_optimum(fmus):
    """The arm at 5 ms with |tau| <= 0.4 N.m: the unconstrained update asks
    for tens of N.m; the constrained trials stay inside and their RMS comes
    within 10 % of min |r - G u| s.t. |u| <= 0.4 (in fact to 1e-6)."""
    config = for_law({"trials": 30, "plant": {"fmu": str(fmus[2]), "step_size": 5e-3, "input_min": -0.4,
                                              "input_max": 0.4}}, "norm-optimal")
    rms, peak = [], []
    with Experiment(config) as experiment:
        assert experiment.law.details()["constrained"]["qp"] == "sparse, on the realisation"
        experiment.run(config.trials, on_trial=lambda o: (rms.append(o.size.rms_error),
                                                          peak.append(np.abs(o.trial.u).max())))
        lifted = identify(experiment.plant)
        reference = experiment.reference[:, 0]
    g = lifted.block(["tip_angle"])
    G = lifted_matrix(g)
    optimum = lsq_linear(G, reference[1:], bounds=(-0.4, 0.4), method="bvls", tol=1e-14).x
    error = np.concatenate([reference[:1], reference[1:] - G @ optimum])
    best_rms = float(np.sqrt(np.mean(error ** 2)))
    assert max(peak) <= 0.4
    assert rms[-1] <= 1.1 * best_rms
    assert rms[-1] == pytest.approx(best_rms, rel=1e-6)
    assert rms[-1] < 0.2 * rms[0]


@pytest.mark.parametrize("solver", ["riccati", "dense"])
@pytest.mark.parametrize("channels", [(1, 1), (2, 2)], ids=["siso", "mimo"])
def test_one_update_with_a_rate_limit_is_the_bounded_least_squares_solution_on_the_increments(solver, channels):
    """plant.input_rate_max's rows: |v_k - v_(k-1)| <= s for the new input v = u + du. Independently, in the
    increments z = (v_0, v_1 - v_0, ..., v_(N-1) - v_(N-2)) the limit is a box, v = C z (C: lower-triangular
    ones per input), and scipy's bounded least squares solves min |e - G (C z - u)|^2 + w |C z - u|^2 over it.
    The costs agree to 1e-10 relative (measured: 6e-12 and, on the realisation, 7e-12), the inputs to 1e-4 of
    the largest (4.7e-7 and 4.7e-6 absolute: Clarabel's gap tolerance, 1e-10, bounds the cost, not the point)."""
    m, p = channels
    n = 60
    g = pulse_responses(n, m, p)
    law = NormOptimalLaw(g, 0.01, weight=1e-3, solver=solver)
    steps = np.array([0.01, 0.02][:m])
    law.input_rate_steps = steps
    rng = np.random.default_rng(7)
    u = np.cumsum(np.clip(0.005 * rng.standard_normal((n + 1, m)), -steps, steps), axis=0)  # within the rate
    reference = 3.0 * np.sin(np.linspace(0, 3, n + 1))[:, None] * np.ones(p)
    y = np.zeros((n + 1, p))
    G = lifted_matrix(g)
    y[1:] = (G @ u[:-1].T.ravel()).reshape(p, n).T
    e = reference - y
    new = law.learning_update([TrialData(u, y, e)])

    C = np.kron(np.eye(m), np.tril(np.ones((n, n))))  # input-major, as G's columns
    u_flat = u[:-1].T.ravel()
    stacked = np.vstack([G @ C, np.sqrt(law.weight) * C])
    target = np.concatenate([e[1:].T.ravel() + G @ u_flat, np.sqrt(law.weight) * u_flat])
    low = np.concatenate([np.r_[-np.inf, np.full(n - 1, -s)] for s in steps])
    high = np.concatenate([np.r_[np.inf, np.full(n - 1, s)] for s in steps])
    best = C @ lsq_linear(stacked, target, bounds=(low, high), method="bvls", tol=1e-14).x
    expected = best.reshape(m, n).T

    def cost(v: np.ndarray) -> float:
        return float(np.sum((target[:p * n] - G @ v) ** 2) + law.weight * np.sum((v - u_flat) ** 2))

    assert abs(cost(new[:-1].T.ravel()) - cost(best)) <= 1e-10 * cost(best)
    np.testing.assert_allclose(new[:-1], expected, rtol=0, atol=1e-4 * np.abs(expected).max())
    moved = np.abs(np.diff(new[:-1], axis=0))
    assert np.all(moved <= steps * (1 + 1e-6))
    assert np.sum(moved >= steps * (1 - 1e-6)) > n // 10  # the rate limit binds
    assert law.details()["constrained"]["rate_steps"] == steps.tolist()
