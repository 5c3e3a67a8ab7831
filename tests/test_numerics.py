"""The step is exact for the linear model with the input held over the step."""

from __future__ import annotations

import numpy as np
import pytest

from beam_reference import OTHER, TABLE1, ModalReference
from fmu_driver import OUTPUTS, Driver, torque_pulse


def blocky_torque(times: np.ndarray, block: float) -> np.ndarray:
    """A torque that changes every ``block`` seconds (deterministic)."""
    k = np.floor(times / block + 1e-9)
    return 0.8 * np.sin(1.7 * k) + 0.3 * np.cos(0.45 * k ** 1.3)


def test_1ms_steps_equal_10ms_steps_for_input_held_10ms(fmu):
    with Driver(fmu) as d:
        fine_t = np.round(np.arange(0, 6001) * 1e-3, 12)
        coarse_t = fine_t[::10]
        fine = d.simulate(fine_t, blocky_torque(fine_t, 0.01))
        coarse = d.simulate(coarse_t, blocky_torque(coarse_t, 0.01))
    for name in ("tip_angle", "hub_angle"):
        np.testing.assert_allclose(fine[name][::10], coarse[name], rtol=0, atol=1e-9, err_msg=name)


DAMPED = OTHER.with_(zeta=0.05, b_hub=0.3)


@pytest.mark.parametrize("arm,n_modes", [(TABLE1, 3), (TABLE1, 8), (OTHER, 5), (DAMPED, 4)],
                         ids=["table1-3", "table1-8", "other-5", "damped-4"])
def test_agrees_with_tight_solve_ivp_reference(fmus, arm, n_modes):
    times = np.round(np.arange(0, 1501) * 1e-3, 12)
    torque = torque_pulse(times, 0.1, 0.2, 1.0) - torque_pulse(times, 0.5, 0.1, 0.7)
    reference = ModalReference(arm, n_modes).simulate(times, torque)
    with Driver(fmus[2]) as d:
        result = d.simulate(times, torque, **arm.fmu_parameters(), n_modes=n_modes)
    for name in OUTPUTS:
        scale = np.abs(reference[name]).max()
        np.testing.assert_allclose(result[name], reference[name], rtol=0, atol=1e-9 * scale, err_msg=name)


def test_variable_step_sizes_follow_the_reference(fmu):
    rng = np.random.default_rng(7)
    steps = rng.choice([1e-4, 5e-4, 1e-3, 3e-3, 2e-2], size=200)
    times = np.concatenate([[0.0], np.cumsum(steps)])
    torque = np.sin(3 * times)
    reference = ModalReference(TABLE1, 3).simulate(times, torque)
    with Driver(fmu) as d:
        result = d.simulate(times, torque)
    for name in OUTPUTS:
        scale = np.abs(reference[name]).max()
        np.testing.assert_allclose(result[name], reference[name], rtol=0, atol=1e-9 * scale, err_msg=name)


def test_large_steps_stay_exact(fmus):
    """Exact ZOH: a 0.5 s step equals 500 steps of 1 ms with the same input."""
    with Driver(fmus[3]) as d:
        coarse = d.simulate(np.array([0.0, 0.5, 1.0]), np.array([1.0, -1.0, 0.0]))
        fine_t = np.round(np.arange(0, 1001) * 1e-3, 12)
        fine = d.simulate(fine_t, np.where(fine_t < 0.5 - 1e-12, 1.0, -1.0))
    np.testing.assert_allclose(coarse["tip_angle"], fine["tip_angle"][::500], rtol=0, atol=1e-10)


def test_disturbance_torque_adds_to_the_motor_torque(fmu):
    times = np.round(np.arange(0, 501) * 1e-3, 12)
    torque = torque_pulse(times, 0.05, 0.1, 1.0)
    with Driver(fmu) as d:
        both = d.instance()
        d.initialize(both)
        d.set(both, tau_dist=0.25)
        split = d.run(both, times, torque)
        both.freeInstance()
        whole = d.simulate(times, torque + 0.25)
    for name in OUTPUTS:
        np.testing.assert_allclose(split[name], whole[name], rtol=1e-13, atol=1e-15, err_msg=name)
