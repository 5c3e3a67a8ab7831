"""Third-party importers run both FMUs and reproduce fmpy's trajectories.

ecos (FMI 2 and 3) and libcosim (FMI 2) step the arm with a torque pulse at
1 ms; every output sample must equal fmpy's to 1e-9 rad. ecos can report
success with all values 0.0 (a failed instantiation), so numbers are compared,
not status. libcosim's observer reads after each step, so sample k of it is
fmpy's sample k + 1. fmu-manipulation-toolbox's static checks must pass."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import import_ecospy
from fmu_driver import Driver, libcosim_outputs

STEPS = 1500
PULSE = (100, 300)  # steps with 1 N.m


def pulse(k: int) -> float:
    return 1.0 if PULSE[0] <= k < PULSE[1] else 0.0


def fmpy_tip(fmu: Path) -> np.ndarray:
    times = np.round(np.arange(STEPS + 1) * 1e-3, 12)
    with Driver(fmu) as d:
        return d.simulate(times, np.array([pulse(k) for k in range(STEPS + 1)]))["tip_angle"]


def test_fmu_manipulation_toolbox_checks_pass(fmu):
    fmutool = Path(sys.executable).parent / "fmutool"
    proc = subprocess.run([str(fmutool), "-input", str(fmu), "-check"], capture_output=True, text=True, timeout=300)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log
    assert "seems to be compliant" in log and "No semantic error" in log, log
    assert "ERROR" not in log.upper().replace("NO SEMANTIC ERROR", ""), log


def ecos_tip(fmu: Path, parameters: dict | None = None) -> list[float]:
    """The tip angle ecos steps the arm to under the torque pulse, ``parameters`` given as a parameter set."""
    ecospy = import_ecospy()
    EcosSimulation, EcosSimulationStructure = ecospy.EcosSimulation, ecospy.EcosSimulationStructure
    structure = EcosSimulationStructure()
    structure.add_model("arm", str(fmu))
    if parameters:
        structure.add_parameter_set("given", {f"arm::{k}": v for k, v in parameters.items()})
    sim = EcosSimulation(structure=structure, step_size=1e-3)
    if parameters:
        sim.init(parameter_set="given")
    else:
        sim.init()
    tip = [sim.get_real("arm::tip_angle")]
    for k in range(STEPS):
        sim.set_real("arm::tau", pulse(k))
        sim.step()
        tip.append(sim.get_real("arm::tip_angle"))
    assert sim.get_time() == pytest.approx(STEPS * 1e-3)
    sim.terminate()
    sim.free()
    return tip


def test_ecos_reproduces_fmpy(fmu):
    tip = ecos_tip(fmu)
    expected = fmpy_tip(fmu)
    assert np.abs(expected).max() > 0.5  # the arm moved: not a silent all-zero run
    np.testing.assert_allclose(tip, expected, rtol=0, atol=1e-9)


def test_libcosim_reproduces_fmpy(fmus):
    fmu = fmus[2]
    tip = libcosim_outputs(fmu, "tau", np.array([pulse(k) for k in range(STEPS)]), "tip_angle")
    np.testing.assert_allclose(tip, fmpy_tip(fmu)[1:], rtol=0, atol=1e-9)


NONLINEAR = {"hub_coulomb": 0.05, "b_hub": 0.01, "tau_max": 0.4}
"""The nonlinear arm: the 1 N.m pulse saturated at 0.4 N.m and stopped by the hub's friction."""


def fmpy_nonlinear_tip(fmu: Path) -> np.ndarray:
    """fmpy's tip angle of the nonlinear arm under the pulse, after checking that the nonlinearity acts."""
    times = np.round(np.arange(STEPS + 1) * 1e-3, 12)
    torque = np.array([pulse(k) for k in range(STEPS + 1)])
    with Driver(fmu) as d:
        expected = d.simulate(times, torque, **NONLINEAR)["tip_angle"]
        linear = d.simulate(times, torque)["tip_angle"]
    assert np.abs(expected - linear).max() > 0.1  # the friction and the limit act
    return expected


def test_ecos_reproduces_fmpy_on_the_nonlinear_arm(fmu):
    """The friction and torque-limit path of the FMU (its substepped step) in another importer: ecos with the
    parameters as a parameter set."""
    np.testing.assert_allclose(ecos_tip(fmu, NONLINEAR), fmpy_nonlinear_tip(fmu), rtol=0, atol=1e-9)


def test_libcosim_reproduces_fmpy_on_the_nonlinear_arm(fmus):
    """The same in libcosim (FMI 2), the parameters as initial values."""
    tip = libcosim_outputs(fmus[2], "tau", np.array([pulse(k) for k in range(STEPS)]), "tip_angle", NONLINEAR)
    np.testing.assert_allclose(tip, fmpy_nonlinear_tip(fmus[2])[1:], rtol=0, atol=1e-9)
