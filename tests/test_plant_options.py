"""One plant description: ``PlantOptions`` is the ``[plant]`` table of a
configuration and what ``FmuPlant`` takes, its tracked outputs under the
table's key ``outputs``, and what an open plant records."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pyilc.errors import ConfigError, PlantError
from pyilc.experiment.config import RunConfig, from_dict, load, to_toml
from pyilc.experiment.setup import open_plant
from pyilc.plant import FmuPlant, PlantOptions
from pyilc.experiment.arm import arm_plant_options


def test_the_plant_table_is_a_plant_options_with_outputs_as_its_tracked_outputs(tmp_path):
    config = from_dict({"plant": {"outputs": ["hub_angle"], "record": ["tip_angle"], "step_size": 0.002}})
    assert type(config.plant) is PlantOptions and isinstance(RunConfig().plant, PlantOptions)
    assert config.plant.tracked == ["hub_angle"] and config.plant.record == ["tip_angle"]
    table = config.to_dict()["plant"]
    assert table["outputs"] == ["hub_angle"] and "tracked" not in table
    assert list(table)[:4] == ["fmu", "inputs", "outputs", "record"]  # the order of the keys in config.toml
    (tmp_path / "c.toml").write_text(to_toml(config))
    assert load(tmp_path / "c.toml") == config
    with pytest.raises(ConfigError, match=r"unknown key plant\.tracked; known: .*outputs"):
        from_dict({"plant": {"tracked": ["hub_angle"]}})


def test_recorded_is_tracked_then_measured_then_record_each_once():
    options = PlantOptions(tracked=["a", "b"], record=["c", "a"])
    assert options.recorded(["d", "b"]) == ["a", "b", "d", "c"]
    assert options.recorded() == ["a", "b", "c"]


def test_an_open_plant_records_what_its_configuration_says(fmus):
    config = from_dict({"plant": {"fmu": str(fmus[2]), "record": [], "stop_time": 0.1},
                        "law": {"name": "ocl-pd", "feedback_outputs": ["hub_angle"], "lead_samples": 1}})
    with open_plant(config) as plant:
        assert plant.recorded == ("tip_angle", "hub_angle") == tuple(config.recorded_outputs)
        trial = plant.run_trial(np.zeros((plant.options.n_steps + 1, 1)))
    assert trial.output_names == ("tip_angle", "hub_angle")


def test_input_limits_are_one_pair_per_input_or_none():
    assert PlantOptions().input_limits() is None
    lower, upper = PlantOptions(inputs=["a", "b"], input_min=-1.0, input_max=[2.0, math.inf]).input_limits()
    np.testing.assert_array_equal(lower, [-1.0, -1.0])
    np.testing.assert_array_equal(upper, [2.0, math.inf])
    with pytest.raises(ValueError, match=r"plant.input_max = \[1.0\] must be a number or 2 values"):
        PlantOptions(inputs=["a", "b"], input_max=[1.0]).input_limits()


def test_the_plant_refuses_limits_of_the_wrong_length_by_name(fmus):
    with pytest.raises(ConfigError, match=r"plant.input_min = \[-1.0, -2.0\] must be a number or 1 values"):
        FmuPlant(fmus[2], arm_plant_options(stop_time=0.1, input_min=[-1.0, -2.0]))


def test_one_check_refuses_a_held_input_that_is_also_driven(fmus):
    """The configuration and the plant refuse it by the same check (``PlantOptions.held_input_conflict``)."""
    options = arm_plant_options(fixed_inputs={"tau_dist": 0.1}, exogenous_file="x.csv")
    assert options.held_input_conflict([], "") == ""
    assert options.held_input_conflict([], "tau_dist").startswith("plant.fixed_inputs tau_dist is also plant.disturbance")
    assert options.held_input_conflict(["tau"], "") == "plant.exogenous_file x.csv: tau is also in plant.inputs"
    assert options.held_input_conflict(["tau_dist"], "") == \
        "plant.exogenous_file x.csv: tau_dist is also in plant.fixed_inputs"
    with pytest.raises(PlantError, match="plant.fixed_inputs tau is also in plant.inputs"):
        FmuPlant(fmus[2], arm_plant_options(stop_time=0.1, fixed_inputs={"tau": 0.0}))
    with pytest.raises(ConfigError, match="plant.fixed_inputs tau is also in plant.inputs"):
        from_dict({"plant": {"fmu": str(fmus[2]), "fixed_inputs": {"tau": 0.0}}})
