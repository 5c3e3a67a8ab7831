"""The arm with hub Coulomb friction and a motor torque limit (``hub_coulomb``,
``coulomb_speed``, ``tau_max``): the error-controlled Lawson Runge-Kutta step
against finer communication steps, against an independent tight solve_ivp
of the modal equations (``beam_reference``), and against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from beam_reference import TABLE1, ModalReference
from fmu_driver import OUTPUTS, Driver

FRICTION = dict(hub_coulomb=0.05, b_hub=0.01, tau_max=0.4)
"""The nonlinear arm of the README: 0.05 N.m of Coulomb friction, 0.01 N.m.s/rad viscous, |torque| <= 0.4 N.m."""


def reversing_torque(times: np.ndarray, block: float) -> np.ndarray:
    """Held on blocks of ``block`` s: a torque that reverses the hub several times in 6 s and exceeds 0.4 N.m."""
    k = np.floor(times / block + 1e-9) * block
    return 0.6 * np.sin(2 * np.pi * 0.4 * k) + 0.15 * np.sin(2 * np.pi * 1.7 * k)


def test_one_ms_steps_agree_with_quarter_ms_steps_over_6_s(fmus):
    coarse_t = np.round(np.arange(0, 6001) * 1e-3, 12)
    fine_t = np.round(np.arange(0, 24001) * 2.5e-4, 12)
    with Driver(fmus[2]) as d:
        coarse = d.simulate(coarse_t, reversing_torque(coarse_t, 1e-3), **FRICTION)
        fine = d.simulate(fine_t, reversing_torque(fine_t, 1e-3), **FRICTION)
    assert np.ptp(coarse["hub_speed"]) > 1.0 and np.any(np.diff(np.sign(coarse["hub_speed"][1:])) != 0)
    for name in ("tip_angle", "hub_angle"):
        np.testing.assert_allclose(coarse[name], fine[name][::4], rtol=0, atol=1e-6, err_msg=name)


@pytest.fixture(scope="module")
def modal_reference() -> dict[str, np.ndarray]:
    """The tight solve_ivp of the modal equations under the reversing torque, held on 10 ms blocks over 6 s."""
    times = np.round(np.arange(0, 601) * 1e-2, 12)
    return ModalReference(TABLE1.with_(**FRICTION), 3).simulate(times, reversing_torque(times, 1e-2))


@pytest.mark.parametrize(("version", "step"), [(2, 1e-3), (3, 1e-3), (2, 5e-3)], ids=["fmi2-1ms", "fmi3-1ms", "fmi2-5ms"])
def test_agrees_with_a_tight_solve_ivp_of_the_modal_equations(fmus, modal_reference, version, step):
    """The error-controlled substeps keep 1e-9 rad (measured: 1.9e-11 at 1 ms, 4.3e-11 at 5 ms)."""
    per_block = int(round(1e-2 / step))
    times = np.round(np.arange(0, 600 * per_block + 1) * step, 12)
    with Driver(fmus[version]) as d:
        result = d.simulate(times, reversing_torque(times, 1e-2), **TABLE1.with_(**FRICTION).fmu_parameters())
    for name in ("tip_angle", "hub_angle"):
        np.testing.assert_allclose(result[name][::per_block], modal_reference[name], rtol=0, atol=1e-9, err_msg=name)
    assert np.abs(result["hub_speed"][::per_block] - modal_reference["hub_speed"]).max() < 1e-9


def test_the_hub_creeps_at_the_speed_where_friction_balances_the_torque(fmu):
    """Below the Coulomb torque the hub turns at the w solving tau = b w + F tanh(w / v)."""
    tau, F, b, v = 0.03, 0.05, 0.01, 0.01
    expected = brentq(lambda w: b * w + F * np.tanh(w / v) - tau, 0.0, 1.0)
    times = np.round(np.arange(0, 2001) * 1e-2, 12)
    with Driver(fmu) as d:
        result = d.simulate(times, np.full(len(times), tau), hub_coulomb=F, b_hub=b, coulomb_speed=v)
    assert result["hub_speed"][-1] == pytest.approx(expected, rel=1e-6)
    assert expected == pytest.approx(v * np.arctanh(tau / F), rel=0.01)  # the viscous term is small


def test_the_motor_saturates_the_sum_of_torque_and_disturbance(fmu):
    times = np.round(np.arange(0, 501) * 1e-3, 12)
    with Driver(fmu) as d:
        limited = d.instance()
        d.initialize(limited, tau_max=0.4)
        d.set(limited, tau_dist=0.5)
        saturated = d.run(limited, times, np.full(len(times), 0.7))
        limited.freeInstance()
        at_limit = d.simulate(times, np.full(len(times), 0.4))
        within = d.simulate(times, np.full(len(times), 0.3), tau_max=0.4)
        free = d.simulate(times, np.full(len(times), 0.3))
    for name in OUTPUTS:
        np.testing.assert_array_equal(saturated[name], at_limit[name], err_msg=name)
        np.testing.assert_array_equal(within[name], free[name], err_msg=name)


def test_without_friction_or_limit_the_step_stays_exact(fmus):
    """hub_coulomb = 0 and tau_max = 0 take the exact step: one 0.5 s step equals 500 of 1 ms."""
    with Driver(fmus[2]) as d:
        coarse = d.simulate(np.array([0.0, 0.5]), np.array([1.0, 0.0]), hub_coulomb=0.0, tau_max=0.0)
        fine_t = np.round(np.arange(0, 501) * 1e-3, 12)
        fine = d.simulate(fine_t, np.ones(len(fine_t)))
    np.testing.assert_allclose(coarse["tip_angle"], fine["tip_angle"][::500], rtol=0, atol=1e-10)


def test_a_long_step_with_friction_is_split_into_substeps(fmus):
    """A 0.5 s step with friction equals 500 steps of 1 ms (each chooses its own substeps)."""
    with Driver(fmus[3]) as d:
        coarse = d.simulate(np.array([0.0, 0.5, 1.0]), np.array([0.3, -0.3, 0.0]), **FRICTION)
        fine_t = np.round(np.arange(0, 1001) * 1e-3, 12)
        fine = d.simulate(fine_t, np.where(fine_t < 0.5 - 1e-12, 0.3, -0.3), **FRICTION)
    np.testing.assert_allclose(coarse["tip_angle"], fine["tip_angle"][::500], rtol=0, atol=1e-8)
