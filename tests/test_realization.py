"""Norm-optimal ILC without N-by-N matrices: the realisation of identified
pulse responses and the Riccati update against the dense lifted solution."""

from __future__ import annotations

import numpy as np
import pytest

from pyilc.experiment.config import for_law, from_dict
from pyilc.experiment.setup import open_plant
from pyilc.laws import NormOptimalLaw, TrialData
from pyilc.model.lifted import identify
from pyilc.laws.realization import RiccatiTracker, lifted_gain_squared, pulse_response, realize
from pyilc.run.runner import IlcRun


def arm_pulses(fmu, stop_time: float, step: float = 1e-3) -> np.ndarray:
    config = from_dict({"plant": {"fmu": str(fmu), "stop_time": stop_time, "step_size": step}})
    with open_plant(config) as plant:
        return identify(plant).block(["tip_angle"])


def test_a_known_system_is_realised_at_its_order():
    a = np.array([[0.9, 0.2], [-0.2, 0.9]])
    b, c = np.array([[1.0], [0.0]]), np.array([[0.3, 1.0]])
    g = np.zeros((400, 1, 1))
    x = b.copy()
    for k in range(1, 400):
        g[k] = c @ x
        x = a @ x
    system = realize(g)
    assert system.order == 2 and system.pulse_error < 1e-12
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(system.A)), np.sort(np.linalg.eigvals(a)), rtol=1e-12)
    np.testing.assert_allclose(pulse_response(system, 400), g, atol=1e-12)


def test_the_lifted_gain_without_the_matrix(fmus):
    g = arm_pulses(fmus[2], 1.0)
    law = NormOptimalLaw(g, 1e-3, weight=1.0, solver="dense")  # dense: weight = |G|^2 exactly (power iteration on G^T G)
    assert lifted_gain_squared(g) == pytest.approx(law.weight, rel=1e-9)


@pytest.mark.parametrize("stop_time", [1.0, 4.0])
def test_the_riccati_update_is_the_dense_one(fmus, stop_time):
    g = arm_pulses(fmus[2], stop_time)
    dense = NormOptimalLaw(g, 1e-3, weight=1e-10, solver="dense")
    riccati = NormOptimalLaw(g, 1e-3, weight=1e-10, solver="riccati")
    assert riccati.system.order == 8 and riccati.system.pulse_error < 1e-8  # 3 modes: 8 states
    assert riccati.weight == pytest.approx(dense.weight, rel=1e-9)
    n = len(g)
    e = np.random.default_rng(4).standard_normal(n)
    u = np.sin(np.arange(n) * 1e-3)
    history = [TrialData(u, -e, e)]
    np.testing.assert_allclose(riccati.feedforward(history, n), dense.feedforward(history, n), rtol=0,
                               atol=1e-6 * np.abs(dense.feedforward(history, n)).max())


def test_the_riccati_step_minimises_the_cost_on_a_two_by_two_plant():
    rng = np.random.default_rng(5)
    a = np.diag([0.95, 0.8, 0.6])
    b, c = rng.standard_normal((3, 2)), rng.standard_normal((2, 3))
    n = 60
    g = np.zeros((n + 1, 2, 2))
    x = b.copy()
    for k in range(1, n + 1):
        g[k] = c @ x
        x = a @ x
    system = realize(g, hankel_blocks=25)
    assert system.order == 3
    target = rng.standard_normal((n, 2))
    v = RiccatiTracker(system, 0.3, n).step(target)
    dense = NormOptimalLaw(g, 1.0, weight=1.0, solver="dense")
    G = dense.G  # output-major block rows, input-major block columns
    expected = np.linalg.solve(G.T @ G + 0.3 * np.eye(2 * n), G.T @ target.T.ravel()).reshape(2, n).T
    np.testing.assert_allclose(v, expected, rtol=1e-9, atol=1e-12)


def test_a_long_horizon_run_with_the_riccati_solver(fmus, tmp_path):
    """0.1 ms over 6 s: 60,001 samples, where the dense solver would need about 80 GB."""
    data = {"trials": 3, "plant": {"fmu": str(fmus[2]), "step_size": 1e-4},
            "law": {"norm_optimal_solver": "riccati"}}
    result = IlcRun(for_law(data, "norm-optimal"), tmp_path / "long").run(progress=False)
    rms = [m.rms_error for m in result.metrics]
    assert rms[0] == pytest.approx(0.707, rel=1e-3) and rms[2] < 0.01 * rms[0]


def test_a_pulse_response_no_realisation_reproduces_is_refused():
    g = np.zeros((300, 1, 1))
    g[1:, 0, 0] = np.random.default_rng(6).standard_normal(299)  # white noise: no low order fits it
    with pytest.raises(ValueError, match=r"realisation misses the pulse response by .* \(limit 1e-06\): use the dense"):
        NormOptimalLaw(g, 1.0, solver="riccati")


def test_the_run_reports_the_realisation_it_learned_on(fmus, tmp_path):
    import json
    config = for_law({"trials": 2, "plant": {"fmu": str(fmus[2]), "stop_time": 1.0}}, "norm-optimal")
    IlcRun(config, tmp_path / "run").run(progress=False)
    details = json.loads((tmp_path / "run" / "summary.json").read_text())["law_details"]
    assert details["solver"] == "riccati"  # the default, auto, where the realisation holds
    realisation = details["realisation"]
    assert realisation["order"] == 8 and realisation["pulse_error"] < 1e-8  # 3 modes: 8 states
    s = realisation["hankel_singular_values"]
    assert s[0] == 1.0 and s[7] > 1e6 * s[8]  # the order is where the Hankel singular values drop
