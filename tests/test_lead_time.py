"""The lead is a time (``law.lead_time``, s; ``law.lead_samples`` kept):
each built-in law's default lead is in seconds, so a new step size keeps
the law. At 5 ms with |tau| <= 0.4 N.m the default ocl-pd-beta learned its
lead of 450 samples (2.25 s, not the 0.45 s it is tuned for) and went from
1.395 to 1.818 rad in 30 trials without a word; with 0.45 s (90 samples) it
learns to 0.1094 rad. Configurations and run folders that give
``lead_samples`` load and resume as before."""

from __future__ import annotations

import pytest

from pyilc.errors import ConfigError
from pyilc.experiment.config import for_law, from_dict, load, to_toml, with_settings
from pyilc.run.runner import IlcRun
from pyilc.run.tune import grid_with, with_law_values


def test_a_lead_time_is_its_samples_at_the_step_size_rounded_to_the_nearest():
    assert from_dict({"law": {"lead_time": 0.3}}).law.lead_samples == 300
    assert from_dict({"plant": {"step_size": 0.002}, "law": {"lead_time": 0.3}}).law.lead_samples == 150
    assert from_dict({"plant": {"step_size": 0.002}, "law": {"lead_time": 0.3011}}).law.lead_samples == 151
    assert from_dict({"plant": {"step_size": 0.005}}).law.lead_samples == 90  # ocl-pd-beta's 0.45 s
    assert from_dict({"plant": {"step_size": 0.005}, "law": {"lead_samples": 450}}).law.lead_samples == 450


@pytest.mark.parametrize("law, message", [
    ({"lead_time": 0.3, "lead_samples": 300}, "law.lead_time = 0.3 and law.lead_samples = 300: give the lead one way"),
    ({"lead_time": -0.1}, "law.lead_time = -0.1 must be a number >= 0 s"),
    ({"lead_time": "0.3"}, "law.lead_time = '0.3' must be a number >= 0 s"),
    ({"lead_time": 2.0}, "law.lead_time = 2.0 s is 2000 samples at plant.step_size = 0.001 s: it must be below the "
                         "horizon, plant.stop_time = 1.0 s"),
    ({}, "law.lead_time = 1.2 s (p's default) is 1200 samples"),
])
def test_a_lead_that_cannot_be_is_refused_naming_it(law, message):
    name = {} if law else {"name": "p"}
    with pytest.raises(ConfigError, match="^" + message.replace("(", r"\(").replace(")", r"\)")):
        from_dict({"plant": {"stop_time": 1.0}, "law": {**law, **name}})


def test_setting_the_lead_one_way_replaces_the_other():
    seconds = {"law": {"lead_time": 0.3}}
    assert from_dict(with_settings(seconds, {"law.lead_samples": 7})).law.lead_samples == 7
    resolved = from_dict(seconds).to_dict()  # a resolved configuration holds lead_samples
    assert "lead_time" not in resolved["law"] and resolved["law"]["lead_samples"] == 300
    assert from_dict(with_settings(resolved, {"law.lead_time": 0.2})).law.lead_samples == 200
    assert for_law(seconds, "p").law.lead_samples == 300  # the user's lead applies to whichever law runs


def test_tune_searches_the_lead_in_seconds_and_takes_samples_too():
    config = from_dict({"plant": {"step_size": 0.002}, "law": {"name": "p"}})
    assert with_law_values(config, {"lead_time": 0.9}).law.lead_samples == 450
    assert grid_with(config, {"lead_time": [0.3, 0.6]})["lead_time"] == [0.3, 0.6]
    assert grid_with(config, {"lead_samples": [150, 300]})["lead_time"] == [0.3, 0.6]  # at 2 ms
    assert [with_law_values(config, {"lead_time": t}).law.lead_samples for t in (0.3, 0.6)] == [150, 300]


def test_the_default_law_keeps_its_lead_at_another_step_size_and_learns(fmus, tmp_path):
    data = {"trials": 30, "plant": {"fmu": str(fmus[2]), "step_size": 0.005, "input_min": -0.4, "input_max": 0.4}}
    result = IlcRun(from_dict(data), tmp_path / "seconds").run(progress=False, plots=False)
    assert round(result.history.rms_error[0], 3) == 1.395 and round(result.history.rms_error[-1], 4) == 0.1094
    data["law"] = {"lead_samples": 450}  # the default of before: 2.25 s at 5 ms
    result = IlcRun(from_dict(data), tmp_path / "samples").run(progress=False, plots=False)
    assert round(result.history.rms_error[-1], 3) == 1.818


def test_a_run_folder_that_gives_the_lead_in_samples_resumes_from_a_configuration_in_seconds(fmus, tmp_path):
    base = {"plant": {"fmu": str(fmus[2]), "stop_time": 1.0}, "law": {"lead_samples": 300}}
    IlcRun(from_dict({**base, "trials": 2}), tmp_path / "run").run(progress=False, plots=False)
    stored = load(tmp_path / "run" / "config.toml")
    assert stored.law.lead_samples == 300 and "lead_time" not in to_toml(stored)
    seconds = {**base, "trials": 3, "law": {"lead_time": 0.3}}
    result = IlcRun(from_dict(seconds), tmp_path / "run").run(progress=False, plots=False)
    assert result.ran == 1 and len(result.metrics) == 3  # the same configuration: resumed, one trial run
