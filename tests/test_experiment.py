"""One experiment object: ``Experiment`` opens the plant, builds the
reference, the law, the disturbance and the noise once, and every command
that runs trials runs them through it."""

from __future__ import annotations

import numpy as np
import pytest

import pyilc
from pyilc.experiment.config import for_law, from_dict
from pyilc.experiment.setup import Experiment
from pyilc.laws import PDGains, make_pd_law
from pyilc.run.runner import IlcRun


def config_of(fmu, law="ocl-pd-beta", **top):
    return for_law({"trials": 4, "plant": {"fmu": str(fmu), "stop_time": 1.0, "step_size": 2e-3},
                    "law": {"lead_samples": 10}, **top}, law)


def test_its_trials_are_the_run_s_trials_with_noise_and_disturbance(fmus, tmp_path):
    config = config_of(fmus[2], noise_std=1e-4, disturbance_amplitude=0.01, seed=3)
    outcomes = []
    with Experiment(config) as experiment:
        assert experiment.unit == "rad" and experiment.reference.shape == (501, 1)
        np.testing.assert_array_equal(experiment.time, np.arange(501) * 2e-3)
        experiment.run(config.trials, on_trial=outcomes.append)
    run = IlcRun(config, tmp_path / "run").run(progress=False)
    assert [o.size.rms_error for o in outcomes] == list(run.history.rms_error)
    assert [o.size.rms_error for o in pyilc.learn(config).outcomes] == list(run.history.rms_error)


def test_a_command_may_set_the_law_it_runs(fmus):
    config = config_of(fmus[2])
    with Experiment(config) as experiment:
        own = make_pd_law("p", PDGains(psi2=0.5), config.plant.step_size, lead_samples=10)
        experiment.law = own
        history = experiment.run(2)
        assert experiment.law is own and len(history) == 2
        np.testing.assert_array_equal(history[1].u, own.feedforward(history[:1], 501, 1))


def test_a_bad_reference_closes_the_plant_it_opened(fmus, tmp_path, monkeypatch):
    import pyilc.experiment.setup as setup
    opened = []
    real = setup.open_plant
    monkeypatch.setattr(setup, "open_plant", lambda config: opened.append(real(config)) or opened[-1])
    monkeypatch.setattr(setup, "reference_trajectory", lambda config: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        Experiment(config_of(fmus[2]))
    assert opened and opened[0]._fmi is None  # freed


def test_learn_keeps_the_finished_trials_when_a_run_stops(fmus):
    """learn() lost its trials with the divergence; its RunResult now rides on the error, as IlcRun's does."""
    from pyilc.errors import DivergenceError
    config = from_dict({"trials": 5, "divergence_bound": 0.95, "plant": {"fmu": str(fmus[2]), "stop_time": 1.0},
                        "law": {"name": "p", "psi2": 3.0, "lead_samples": 50}})
    with pytest.raises(DivergenceError) as stopped:
        pyilc.learn(config)
    result = stopped.value.result
    assert result is not None and result.out_dir is None and result.stopped == str(stopped.value)
    assert len(result.outcomes) == len(result.history) >= 1
    assert result.history.max_abs_error[-1] > 0.95 >= max(result.history.max_abs_error[:-1], default=0.0)
    assert [o.size.rms_error for o in result.outcomes] == list(result.history.rms_error)
