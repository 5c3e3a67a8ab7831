"""Gradient ILC: the updates against explicit matrices worked independently,
the time-reversed experiment against the identified model, and runs on the
arm FMU with their experiments counted."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from scipy.linalg import toeplitz

from pyilc.experiment.config import ConfigError, for_law
from pyilc.experiment.setup import open_plant
from pyilc.laws import GradientLaw, PulseModel, TrialData
from pyilc.model.lifted import PlantExperiments, identify
from pyilc.run.runner import IlcRun

rng = np.random.default_rng(21)


def first_order(n: int = 30, a: float = 0.8, b: float = 0.5) -> np.ndarray:
    """y[k+1] = a y[k] + b u[k]: g[k] = b a^(k-1), as (N+1, 1, 1)."""
    return np.r_[0.0, b * a ** np.arange(n)][:, None, None]


def lifted_matrix(g: np.ndarray) -> np.ndarray:
    """y[1:] = G u[:-1]: G[k, j] = g[k - j + 1] for k >= j, one channel."""
    column = g[1:, 0, 0]
    return toeplitz(column, np.zeros_like(column))


def test_the_fixed_step_update_is_u_plus_gamma_g_transpose_e():
    g = first_order()
    G = lifted_matrix(g)
    top = np.linalg.norm(G, 2) ** 2
    law = GradientLaw("gradient", PulseModel(g), 1.0, step=0.7, gain_squared=top)
    u, e = rng.standard_normal(31), rng.standard_normal(31)
    expected = u.copy()
    expected[:-1] += 0.7 / top * G.T @ e[1:]  # e[0] never depends on the input
    expected[-1] = expected[-2]
    np.testing.assert_allclose(law.feedforward([TrialData(u, -e, e)], 31)[:, 0], expected, rtol=1e-12)
    assert law.experiments_run == 0


def test_conjugate_gradients_across_trials_are_cgls_and_converge_in_n_steps():
    """On its own linear model CGLS reaches the least-squares input in at most N trials; its iterates are
    those of the textbook recursion run on the explicit matrix (here by hand below)."""
    n = 12
    g = first_order(n, a=0.6)
    G = lifted_matrix(g)
    reference = np.sin(np.linspace(0, 3, n + 1))
    law = GradientLaw("gradient-cg", PulseModel(g), 1.0)
    # the textbook CGLS on min |r - G x|, x0 = 0
    x, residual = np.zeros(n), reference[1:].copy()
    s = G.T @ residual
    p, expected = s.copy(), []
    for _ in range(4):
        q = G @ p
        alpha = (s @ s) / (q @ q)
        x = x + alpha * p
        residual = residual - alpha * q
        s_new = G.T @ residual
        p = s_new + (s_new @ s_new) / (s @ s) * p
        s = s_new
        expected.append(x.copy())
    history, u = [], np.zeros(n + 1)
    for i in range(4):
        y = np.r_[0.0, G @ u[:-1]]
        history.append(TrialData(u, y, reference - y))
        u = law.feedforward(history, n + 1)[:, 0]
        np.testing.assert_allclose(u[:-1], expected[i], rtol=1e-9, atol=1e-12)
    for _ in range(n):
        y = np.r_[0.0, G @ u[:-1]]
        history.append(TrialData(u, y, reference - y))
        u = law.feedforward(history, n + 1)[:, 0]
    np.testing.assert_allclose(G @ u[:-1], reference[1:], atol=1e-8)  # G is invertible: the error goes to 0


def test_a_resumed_history_restarts_the_conjugate_directions():
    g = first_order()
    e0, e1 = rng.standard_normal(31), rng.standard_normal(31)
    history = [TrialData(np.zeros(31), -e0, e0), TrialData(np.ones(31), -e1, e1)]
    law = GradientLaw("gradient-cg", PulseModel(g), 1.0)
    law.feedforward(history[:1], 31)
    continued = law.feedforward(history, 31)  # its second direction is conjugate to the first
    resumed = GradientLaw("gradient-cg", PulseModel(g), 1.0).feedforward(history, 31)
    restarted = GradientLaw("gradient-cg", PulseModel(g), 1.0).feedforward(history[1:], 31)
    np.testing.assert_array_equal(resumed, restarted)
    assert not np.allclose(continued, resumed)


def test_the_mimo_model_adjoint_is_the_block_transpose():
    g = np.zeros((9, 2, 3))
    g[1:] = rng.standard_normal((8, 2, 3))
    model = PulseModel(g)
    G = np.block([[toeplitz(g[1:, o, i], np.zeros(8)) for i in range(3)] for o in range(2)])  # output-major rows
    v, w = rng.standard_normal((8, 3)), rng.standard_normal((8, 2))
    np.testing.assert_allclose(model.forward(v).T.ravel(), G @ v.T.ravel(), atol=1e-12)
    np.testing.assert_allclose(model.adjoint(w).T.ravel(), G.T @ w.T.ravel(), atol=1e-12)


def test_the_time_reversed_experiment_on_the_fmu_is_the_identified_transpose(fmus):
    config = for_law({"plant": {"fmu": str(fmus[2]), "stop_time": 1.0}}, "gradient")
    with open_plant(config) as plant:
        model = PulseModel(identify(plant).block(["tip_angle"]))
        experiments = PlantExperiments(plant, ["tip_angle"])
        w = rng.standard_normal((1000, 1))
        reversed_run = experiments.adjoint(w)
        assert experiments.runs == 2  # the response to no input, then the reversed experiment
        np.testing.assert_allclose(reversed_run, model.adjoint(w), rtol=0, atol=1e-9 * np.abs(reversed_run).max())
        with pytest.raises(ValueError, match="one input and one output, not 1 and 2"):
            experiments.adjoint(np.zeros((1000, 2)))


def test_gradient_runs_on_the_arm_count_their_experiments(fmus, tmp_path):
    data = {"trials": 8, "plant": {"fmu": str(fmus[2]), "stop_time": 2.0}}
    rms = {}
    for law in ("gradient", "gradient-cg"):
        result = IlcRun(for_law(data, law), tmp_path / law).run(progress=False)
        rms[law] = [m.rms_error for m in result.metrics]
        with (tmp_path / law / "history.csv").open() as f:
            rows = list(csv.DictReader(f))
        counts = [int(row["experiments"]) for row in rows]
        # trial 0 is the trial alone; then the reversed experiment (and the line search's), the free response once
        per_trial = 2 if law == "gradient" else 3
        assert counts == [1, per_trial + 1] + [per_trial] * 6
        assert [int(row["fmu_steps"]) for row in rows] == [2000 * c for c in counts]  # each a whole trial at 1 ms
        assert all(b < a for a, b in zip(rms[law], rms[law][1:]))  # monotone on a linear plant
        summary = json.loads((tmp_path / law / "summary.json").read_text())
        assert summary["experiments_total"] == sum(counts)
        assert summary["law_details"]["adjoint"] == "plant experiments"
    assert rms["gradient-cg"][-1] < 0.2 * rms["gradient"][-1]


def test_bad_gradient_settings_are_refused(fmus):
    with pytest.raises(ConfigError, match=r"law.options.step = 2.0 must be in \(0, 2\)"):
        for_law({"law": {"gradient_step": 2.0}}, "gradient")  # the key of earlier versions, read as the option
    with pytest.raises(ConfigError, match="law.options.adjoint = 'reverse' must be one of auto, plant, model"):
        for_law({"law": {"options": {"adjoint": "reverse"}}}, "gradient")
    with pytest.raises(ConfigError, match=r"is for one input and one tracked output, not 1 and 2: use \"model\""):
        for_law({"plant": {"outputs": ["tip_angle", "hub_angle"], "record": []},
                 "law": {"gradient_adjoint": "plant"}}, "gradient-cg")
