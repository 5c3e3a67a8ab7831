"""The flexible arm as a configuration (``experiment.arm``): its FMU and
signals are the defaults of a configuration that names no FMU or one built
from the arm's model, and of nothing else; another FMU names its own
signals, or is told which it has."""

from __future__ import annotations

import subprocess
import sys
import zipfile

import pytest

from pyilc.errors import ConfigError, PlantError
from pyilc.experiment.arm import ARM_PLANT, arm_plant_options, is_arm
from pyilc.experiment.config import RunConfig, from_dict
from pyilc.plant import FmuPlant, PlantOptions


def test_a_configuration_without_an_fmu_or_with_the_arms_takes_the_arms_signals(fmus):
    default = from_dict({}).plant
    assert (default.fmu, default.inputs, default.tracked, default.record, default.disturbance) == \
        ("build/fmi2/FlexibleArm.fmu", ["tau"], ["tip_angle"], ["hub_angle"], "tau_dist")
    assert RunConfig().plant == default == arm_plant_options()
    for version in (2, 3):
        named = from_dict({"plant": {"fmu": str(fmus[version]), "stop_time": 1.0}}).plant
        assert (named.fmu, named.inputs, named.tracked, named.record, named.disturbance) == \
            (str(fmus[version]), ["tau"], ["tip_angle"], ["hub_angle"], "tau_dist")
    # the configuration's own keys win over the arm's
    mine = from_dict({"plant": {"fmu": str(fmus[3]), "outputs": ["hub_angle"], "record": []}}).plant
    assert (mine.tracked, mine.record, mine.inputs) == (["hub_angle"], [], ["tau"])
    assert set(ARM_PLANT) == {"fmu", "inputs", "outputs", "record", "disturbance"}


def test_only_an_fmu_built_from_the_arms_model_is_the_arm(fmus, foreign_fmus, tmp_path):
    assert is_arm(fmus[2]) and is_arm(str(fmus[3]))
    copy = tmp_path / "Renamed.fmu"  # the description says what it is, not the file's name
    copy.write_bytes(fmus[2].read_bytes())
    assert is_arm(copy)
    not_fmu = tmp_path / "FlexibleArm.fmu"
    not_fmu.write_text("not a zip")
    other = tmp_path / "Other.fmu"  # the arm's archive with another model's name
    with zipfile.ZipFile(fmus[2]) as source, zipfile.ZipFile(other, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'modelName="FlexibleArm"', b'modelName="SomeoneElses"')
                assert b"SomeoneElses" in data
            target.writestr(item, data)
    assert not any(is_arm(p) for p in (foreign_fmus["msd"], not_fmu, other, tmp_path / "missing.fmu", tmp_path, 3))
    # a configuration of the arm loads before the arm is built (as in a fresh clone); opening it says how to build it
    unbuilt = tmp_path / "build" / "fmi3" / "FlexibleArm.fmu"
    assert is_arm(unbuilt) and from_dict({"plant": {"fmu": str(unbuilt)}}).plant.inputs == ["tau"]
    with pytest.raises(PlantError, match="does not exist: build the flexible arm"):
        FmuPlant(options=from_dict({"plant": {"fmu": str(unbuilt)}}).plant)


def test_another_fmu_has_no_recorded_output_or_disturbance_by_default(foreign_fmus, tmp_path):
    """Before: naming an FMU's input and output was not enough, the run asked for the arm's hub_angle."""
    config = tmp_path / "msd.toml"
    config.write_text(f'trials = 2\n[plant]\nfmu = "{foreign_fmus["msd"]}"\ninputs = ["F"]\noutputs = ["x"]\n'
                      'step_size = 0.01\nstop_time = 2.0\n[law]\nlead_samples = 10\n')
    plant = from_dict({"plant": {"fmu": str(foreign_fmus["msd"]), "inputs": ["F"], "outputs": ["x"]}}).plant
    assert (plant.record, plant.disturbance) == ([], "")
    done = subprocess.run([sys.executable, "-m", "pyilc", "run", "--config", str(config), "--quiet", "--no-plots",
                           "--out", str(tmp_path / "run")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "run" / "history.csv").read_text().count("\n") == 3  # the header and two trials


@pytest.mark.parametrize("given, key, names", [({"outputs": ["x"]}, "plant.inputs", "its inputs: F"),
                                               ({"inputs": ["F"]}, "plant.outputs", "its outputs: x, v")])
def test_another_fmu_without_its_signals_is_told_which_it_has(foreign_fmus, given, key, names):
    with pytest.raises(ConfigError, match=rf"^{key} is empty: name the FMU .* \({names}\); the flexible arm's"):
        from_dict({"plant": {"fmu": str(foreign_fmus["msd"]), **given}})


def test_a_missing_fmu_whose_signals_are_needed_is_named_as_missing(tmp_path):
    with pytest.raises(PlantError, match="missing.fmu does not exist"):
        from_dict({"plant": {"fmu": str(tmp_path / "missing.fmu")}})
    with pytest.raises(PlantError, match="^no FMU given"):
        from_dict({"plant": {"fmu": ""}})


def test_the_plant_without_signals_lists_the_fmus(fmus):
    with pytest.raises(PlantError, match=r"no input for the law to drive .*; its inputs: tau, tau_dist"):
        FmuPlant(fmus[2], PlantOptions(stop_time=0.1))
    with pytest.raises(PlantError, match=r"no output to track the reference .*; its outputs: tip_angle, hub_angle"):
        FmuPlant(fmus[2], PlantOptions(inputs=["tau"], stop_time=0.1))
    with pytest.raises(PlantError, match="^no FMU given"):
        FmuPlant(options=PlantOptions(inputs=["tau"], tracked=["tip_angle"]))
