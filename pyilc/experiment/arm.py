"""The flexible arm, pyilc's showcase plant, as a configuration: the names of
its FMU's signals, which a run configuration takes where it names no FMU or
names one built from the arm's model, so that ``pyilc run`` with no
configuration runs the paper's experiment.

Any other FMU starts from no driven inputs, no tracked or recorded outputs
and no disturbance input: its configuration names them, and where it does
not, the refusal lists the FMU's own inputs and outputs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import PlantError
from ..plant.description import read_fmu_description
from ..plant.options import TOML_KEYS, PlantOptions

ARM_FMU = "build/fmi2/FlexibleArm.fmu"
"""Where ``python -m fmu_build --out build`` (``make fmu``) puts the arm's FMI 2 FMU, relative to the working folder."""

ARM_PLANT: dict[str, Any] = {
    "fmu": ARM_FMU,
    "inputs": ["tau"],
    "outputs": ["tip_angle"],
    "record": ["hub_angle"],
    "disturbance": "tau_dist",
}
"""The arm's ``[plant]`` keys: the motor torque drives it, the tip angle
tracks the reference, the hub angle is recorded (the collocated output), and
the disturbance torque enters where the motor's does."""

ARM_MODEL_NAME = "FlexibleArm"
ARM_GENERATOR = "fmu_build"
"""The ``modelName`` and how the ``generationTool`` starts in the model
description of an FMU built from the arm's model (FMI 2 and 3, with any
parameters)."""

MARKOV_VARIABLES = {"tip_angle": "tip_accel_per_torque", "hub_angle": "hub_accel_per_torque"}
"""The arm FMU's calculated parameters holding the exact first Markov
parameter of each output's velocity (from its modal data), N.m^-1 s^-2 rad."""

ARM_SENSITIVITY = {"n_modes": (1, 2, 3, 4, 5), "hub_coulomb": (0.05,), "tau_max": (0.4,)}
"""The arm's own parameters that ``pyilc sensitivity`` varies on the arm
unless told otherwise, and on no other FMU: the number of elastic modes
(analysed only), the hub's Coulomb friction and the motor's torque limit
(N.m; run on the FMU as well, as they make it nonlinear)."""


def is_arm(fmu: Any) -> bool:
    """Whether ``fmu`` is the path of an FMU built from the arm's model (its
    model description says so). A path with no file yet is the arm's where
    its name is the one the builder gives the arm (``FlexibleArm.fmu``), so
    that a configuration of the arm loads before the arm is built (opening
    it then says how to build it); anything else that is not an FMU pyilc
    can read is not the arm, and the plant refuses it with the reason.

    Examples
    --------
    >>> is_arm("build/fmi3/FlexibleArm.fmu"), is_arm("build/fmi2/PDController.fmu"), is_arm("nothere.fmu")
    (True, False, False)
    >>> is_arm("not/built/yet/FlexibleArm.fmu")
    True
    """
    if not isinstance(fmu, (str, Path)):
        return False
    if not Path(fmu).exists():
        return Path(fmu).name == Path(ARM_FMU).name
    if not Path(fmu).is_file():
        return False
    try:
        description = read_fmu_description(fmu)
    except PlantError:
        return False
    return description.modelName == ARM_MODEL_NAME and (description.generationTool or "").startswith(ARM_GENERATOR)


def with_arm_plant(plant: Any) -> Any:
    """A configuration's ``[plant]`` table with the arm's keys (``ARM_PLANT``)
    under it where it names no FMU or the arm's (``is_arm``); any other
    table as it is."""
    if isinstance(plant, dict) and ("fmu" not in plant or is_arm(plant["fmu"])):
        return {**ARM_PLANT, **plant}
    return plant


def arm_plant_options(**changes: Any) -> PlantOptions:
    """The flexible arm's ``PlantOptions`` (its FMU and signals, ``ARM_PLANT``),
    for ``FmuPlant`` and scripts that describe the plant themselves.

    Parameters
    ----------
    changes
        ``PlantOptions`` fields by name that replace the arm's or the
        defaults (``stop_time=1.0``, ``tracked=["hub_angle"]``,
        ``fmu="build/fmi3/FlexibleArm.fmu"``).

    Returns
    -------
    PlantOptions

    Examples
    --------
    >>> options = arm_plant_options(stop_time=1.0)
    >>> options.fmu, options.inputs, options.tracked, options.record, options.n_steps
    ('build/fmi2/FlexibleArm.fmu', ['tau'], ['tip_angle'], ['hub_angle'], 1000)
    """
    field_of = {key: name for name, key in TOML_KEYS.items()}  # plant.outputs is the field tracked
    arm = {field_of.get(key, key): list(value) if isinstance(value, list) else value
           for key, value in ARM_PLANT.items()}
    return PlantOptions(**{**arm, **changes})
