"""Natural frequencies of the FMU against the exact Euler-Bernoulli values
(independent mpmath solution of the frequency equations, beam_reference)."""

from __future__ import annotations

import numpy as np
import pytest

from beam_reference import HEAVY, OTHER, TABLE1, Arm, ModalReference, clamped_frequencies, free_frequencies
from fmu_driver import Driver


def fmu_frequencies(fmu, arm: Arm, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    with Driver(fmu) as d:
        slave = d.instance()
        try:
            d.initialize(slave, **arm.fmu_parameters(), n_modes=n_modes)
            clamped = d.get(slave, *[f"f_clamped[{k}]" for k in range(1, 9)])
            free = d.get(slave, *[f"f_free[{k}]" for k in range(1, 9)])
        finally:
            slave.freeInstance()
    return np.array(clamped), np.array(free)


@pytest.fixture(scope="module")
def exact():
    return {name: (clamped_frequencies(arm, 8), free_frequencies(arm, 8))
            for name, arm in (("table1", TABLE1), ("other", OTHER))}


def test_table1_first_frequencies_are_the_known_values(exact):
    clamped, free = exact["table1"]
    assert clamped[0] == pytest.approx(1.935, abs=5e-4)
    assert free[0] == pytest.approx(2.207, abs=5e-4)


@pytest.mark.parametrize("name", ["table1", "other"])
def test_default_three_modes_within_1e_4_of_exact(fmu, exact, name):
    arm = TABLE1 if name == "table1" else OTHER
    clamped, free = fmu_frequencies(fmu, arm, 3)
    ex_clamped, ex_free = exact[name]
    np.testing.assert_allclose(clamped[:3], ex_clamped[:3], rtol=1e-4)
    np.testing.assert_allclose(free[:3], ex_free[:3], rtol=1e-4)
    # the clamped modes are the shape functions, so the zeros are exact
    np.testing.assert_allclose(clamped[:3], ex_clamped[:3], rtol=1e-10)
    assert np.all(clamped[3:] == 0) and np.all(free[3:] == 0)


@pytest.mark.parametrize("name", ["table1", "other"])
def test_every_mode_count_is_sound_and_more_modes_never_worse(fmus, exact, name):
    arm = TABLE1 if name == "table1" else OTHER
    ex_clamped, ex_free = exact[name]
    previous_error = None
    for n in range(1, 9):
        clamped, free = fmu_frequencies(fmus[2], arm, n)
        assert np.all(np.isfinite(clamped)) and np.all(np.isfinite(free))
        np.testing.assert_allclose(clamped[:n], ex_clamped[:n], rtol=1e-9, err_msg=f"n_modes={n}")
        error = np.abs(free[:n] / ex_free[:n] - 1)
        # Rayleigh-Ritz: from above, and closer with every added mode
        assert np.all(free[:n] >= ex_free[:n] * (1 - 1e-12)), f"n_modes={n}"
        if previous_error is not None:
            assert np.all(error[:n - 1] <= previous_error * (1 + 1e-6) + 1e-13), f"n_modes={n}"
        previous_error = error
        if n >= 3:
            assert error.max() < 1e-4, f"n_modes={n}: {error}"


def test_extreme_payload_low_first_mode_is_found(fmus):
    """The scan for the clamped roots starts below Dunkerley's bound."""
    exact = clamped_frequencies(HEAVY, 4)
    clamped, free = fmu_frequencies(fmus[3], HEAVY, 4)
    np.testing.assert_allclose(clamped[:4], exact, rtol=1e-9)
    np.testing.assert_allclose(free[:4], free_frequencies(HEAVY, 4), rtol=1e-4)


def fmu_markov_parameters(fmu, arm: Arm, n_modes: int) -> tuple[float, float]:
    with Driver(fmu) as d:
        slave = d.instance()
        try:
            d.initialize(slave, **arm.fmu_parameters(), n_modes=n_modes)
            tip, hub = d.get(slave, "tip_accel_per_torque", "hub_accel_per_torque")
        finally:
            slave.freeInstance()
    return tip, hub


# the tip's CB of the truncated model for 1..8 modes, Table 1's arm, from the
# modal data (an independent re-computation quoted in issue 12)
TABLE1_TIP_CB = (1.546, -0.197, 0.0529, -0.0202, 0.0096, -0.0053, 0.0032, -0.0021)


@pytest.mark.parametrize("name", ["table1", "other"])
def test_markov_parameters_equal_the_independent_modal_model(fmu, name):
    """The FMU's tip_accel_per_torque / hub_accel_per_torque are the tip and
    hub rows of M^-1 e_0 of the independent assumed-modes model."""
    arm = TABLE1 if name == "table1" else OTHER
    for n in range(1, 9):
        reference = ModalReference(arm, n)
        b = reference.B[n + 1:]  # accelerations per unit torque: theta'', q''
        tip, hub = fmu_markov_parameters(fmu, arm, n)
        assert hub == pytest.approx(b[0], rel=1e-9), f"n_modes={n}"
        assert tip == pytest.approx(b[0] + reference.phi_tip @ b[1:] / arm.L, rel=1e-7, abs=1e-12), f"n_modes={n}"
        if name == "table1":
            assert tip == pytest.approx(TABLE1_TIP_CB[n - 1], rel=0.02, abs=1e-4), f"n_modes={n}"
    # the hub is collocated: 1/J_hub in the limit; the tip's alternates in sign and shrinks
    assert fmu_markov_parameters(fmu, TABLE1, 8)[1] == pytest.approx(1 / TABLE1.J_hub, rel=1e-4)


def test_the_sampled_estimator_converges_to_the_markov_parameter_at_first_order(fmus):
    """2 g[1] / h^2 (the pulse response's first sample) = CB + O(h): its error
    halves with the step; at 1 ms it is off by half of CB with 6 modes and
    has the wrong sign with 8."""
    from pyilc.analysis.analyze import identify
    from pyilc.plant import FmuPlant
    from pyilc.experiment.arm import arm_plant_options
    exact, _ = fmu_markov_parameters(fmus[2], TABLE1, 6)
    errors = []
    for h in (4e-5, 2e-5, 1e-5):
        with FmuPlant(fmus[2], arm_plant_options(step_size=h, stop_time=4 * h, parameters={"n_modes": 6})) as plant:
            errors.append(identify(plant).markov_parameter("tip_angle") - exact)
    assert errors[1] / errors[0] == pytest.approx(0.5, abs=0.05)
    assert errors[2] / errors[1] == pytest.approx(0.5, abs=0.05)
    at_1ms = {}
    for n in (6, 8):
        with FmuPlant(fmus[2], arm_plant_options(step_size=1e-3, stop_time=4e-3, parameters={"n_modes": n})) as plant:
            at_1ms[n] = identify(plant).markov_parameter("tip_angle")
    assert abs(at_1ms[6] - exact) > 0.4 * abs(exact)
    exact_8, _ = fmu_markov_parameters(fmus[2], TABLE1, 8)
    assert at_1ms[8] * exact_8 < 0
