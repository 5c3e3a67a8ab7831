"""Natural frequencies of the FMU against the exact Euler-Bernoulli values
(independent mpmath solution of the frequency equations, beam_reference)."""

from __future__ import annotations

import numpy as np
import pytest

from beam_reference import HEAVY, OTHER, TABLE1, Arm, clamped_frequencies, free_frequencies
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
