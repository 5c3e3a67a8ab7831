"""The units commands print beside their numbers come from the FMU's own
declarations: a variable's unit or its declared type's, an array element's
its array's, none where the FMU declares none."""

from __future__ import annotations

from pyilc.cli import _tracked_unit
from pyilc.experiment.config import from_dict
from pyilc.plant import FmuPlant
from pyilc.plant.description import declared_units
from pyilc.experiment.arm import arm_plant_options


def test_the_declared_units_are_the_plants_own(fmus):
    units = declared_units(fmus[3], ["tip_angle", "tau", "hub_angle", "no_such_variable"])
    assert units == {"tip_angle": "rad", "tau": "N.m", "hub_angle": "rad", "no_such_variable": ""}
    with FmuPlant(fmus[3], arm_plant_options(fmu=str(fmus[3]), stop_time=0.1)) as plant:
        assert {name: plant.unit(name) for name in ("tip_angle", "tau", "hub_angle")} == \
            {name: units[name] for name in ("tip_angle", "tau", "hub_angle")}


def test_a_command_prints_the_tracked_outputs_unit_or_none(fmus, foreign_fmus, tmp_path):
    assert _tracked_unit(from_dict({"plant": {"fmu": str(fmus[2])}})) == " rad"
    assert _tracked_unit(from_dict({"plant": {"fmu": str(tmp_path / "missing.fmu"), "inputs": ["tau"],
                                              "outputs": ["tip_angle"]}})) == ""
    tanks = from_dict({"plant": {"fmu": str(foreign_fmus["tanks"]), "inputs": ["q1", "q2"], "outputs": ["h1", "h2"],
                                 "record": [], "disturbance": ""}, "law": {"lead_samples": 10}})
    assert _tracked_unit(tanks) == ""  # pythonfmu's export declares no units
