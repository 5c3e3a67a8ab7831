"""``plant.exogenous_file``: inputs the law does not drive that follow a time
series, the same in every trial (issue 23, item 1). On the arm, a load
torque on ``tau_dist`` from a CSV: checked against fmpy's own simulation
with that input signal, equal in both trial loops, learned through, part of
the run's identity, and refused where it cannot be."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu

from pyilc.experiment.config import ConfigError, from_dict
from pyilc.errors import PlantError, RunFolderError
from pyilc.experiment.setup import open_plant
from pyilc.run.runner import IlcRun


def load_csv(path, amplitude: float = 0.02, stamps: int = 41, stop: float = 2.0):
    """tau_dist = amplitude sin(2 pi t / 1.3 s) N.m, at stamps coarser than the grid (interpolated onto it)."""
    t = np.linspace(0.0, stop, stamps)
    path.write_text("time,tau_dist\n" + "".join(f"{a!r},{amplitude * math.sin(2 * math.pi * a / 1.3)!r}\n"
                                                for a in t.tolist()))
    return path


def data(fmu, load, trials: int = 3, **plant) -> dict:
    return {"trials": trials, "plant": {"fmu": str(fmu), "step_size": 2e-3, "stop_time": 2.0,
                                        "exogenous_file": str(load), **plant}, "law": {"lead_samples": 150}}


@pytest.mark.parametrize("loop", ["compiled", "python"])
def test_an_exogenous_input_is_the_fmus_response_to_that_signal(fmu, tmp_path, loop):
    config = from_dict(data(fmu, load_csv(tmp_path / "load.csv"), loop=loop))
    series = config.plant.exogenous_series()["tau_dist"]
    signal = np.array(list(zip(np.arange(1001) * 2e-3, series)), dtype=[("time", float), ("tau_dist", float)])
    reference = simulate_fmu(str(fmu), stop_time=2.0, output_interval=2e-3, step_size=2e-3, input=signal,
                             output=["tip_angle"])
    with open_plant(config) as plant:
        first = plant.run_trial(np.zeros((1001, 1)))
        second = plant.run_trial(np.zeros((1001, 1)))
    np.testing.assert_array_equal(first.outputs, second.outputs)
    np.testing.assert_allclose(first.output("tip_angle"), reference["tip_angle"], rtol=0, atol=1e-12)
    assert np.abs(first.output("tip_angle")).max() > 1e-3  # the load is felt


def test_both_loops_give_the_same_bits_with_an_exogenous_input(fmus, tmp_path):
    load = load_csv(tmp_path / "load.csv")
    runs = []
    for loop in ("compiled", "python"):
        with open_plant(from_dict(data(fmus[2], load, loop=loop))) as plant:
            runs.append(plant.run_trial(np.full((1001, 1), 0.05)).outputs)
    np.testing.assert_array_equal(*runs)


def test_the_law_learns_against_an_exogenous_load_and_a_changed_file_is_refused(fmus, tmp_path):
    """The load repeats every trial, so the learning takes it out: the final error is the unloaded arm's (within
    5 %), though the first trial differs."""
    load = load_csv(tmp_path / "load.csv")
    result = IlcRun(from_dict(data(fmus[2], load, 10)), tmp_path / "run").run(progress=False)
    free = from_dict(data(fmus[2], load, 10))
    free.plant.exogenous_file = ""
    unloaded = IlcRun(free, tmp_path / "unloaded").run(progress=False)
    assert result.metrics[0].rms_error != unloaded.metrics[0].rms_error
    assert result.metrics[-1].rms_error < 1.05 * unloaded.metrics[-1].rms_error
    load_csv(load, amplitude=0.03)
    with pytest.raises(RunFolderError, match=f"plant.exogenous_file {load} has other contents"):
        IlcRun(from_dict(data(fmus[2], load, 12)), tmp_path / "run").run(progress=False)


def test_norm_optimal_identifies_about_the_exogenous_motion(fmus, tmp_path):
    from pyilc.analysis.analyze import analyze
    config = from_dict({**data(fmus[2], load_csv(tmp_path / "load.csv"), 4), "law": {"name": "norm-optimal"}})
    run = IlcRun(config, tmp_path / "run").run(progress=False)
    np.testing.assert_allclose(analyze(config, trials=4).predicted.rms_error, [m.rms_error for m in run.metrics], rtol=1e-6)


@pytest.mark.parametrize("header,plant,error,expected", [
    ("time,tau", {}, ConfigError, "plant.exogenous_file {path}: tau is also in plant.inputs"),
    ("time,tau_dist", {"fixed_inputs": {"tau_dist": 0.0}}, ConfigError, "tau_dist is also in plant.fixed_inputs"),
    ("time,m_tip", {}, PlantError, "has causality parameter, not input"),
    ("tau_dist,time", {}, ConfigError, "must start with a header time,<input names>"),
])
def test_an_exogenous_file_that_cannot_be_is_refused(fmus, tmp_path, header, plant, error, expected):
    path = tmp_path / "x.csv"
    path.write_text(f"{header}\n0,0\n2,0\n")
    with pytest.raises(error) as refused:
        config = from_dict(data(fmus[2], path, **plant))
        with open_plant(config):
            pass
    assert expected.format(path=path) in str(refused.value)


def test_a_cached_identification_is_not_reused_for_another_exogenous_series(fmus, tmp_path):
    from pyilc.model.lifted import identify
    load = load_csv(tmp_path / "load.csv")
    with open_plant(from_dict(data(fmus[2], load))) as plant:
        first = identify(plant, tmp_path / "cache")
    load_csv(load, amplitude=0.05)
    with open_plant(from_dict(data(fmus[2], load))) as plant:
        second = identify(plant, tmp_path / "cache")
    assert len(list((tmp_path / "cache").iterdir())) == 2
    assert not np.array_equal(first.free["tip_angle"], second.free["tip_angle"])
