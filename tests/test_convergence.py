"""Reductions and convergence speed of a run, on RMS sequences worked by hand."""

from __future__ import annotations

import math

import pytest

from pyilc.convergence import largest_rise_after_trial_3, no_rise_after_trial_3, settling_trial, summarise


def test_settling_trial_is_where_the_rms_stays_within_10_percent_of_the_final():
    # final 1.0: trial 4 (1.12) is outside the band, trials 5.. (1.09, 0.95, 1.05, 1.0) inside
    rms = [5.0, 3.0, 1.05, 1.12, 1.09, 0.95, 1.05, 1.0]
    assert settling_trial(rms) == 5
    # a trial inside the band that is followed by one outside does not count
    assert settling_trial([1.0, 1.5, 1.0]) == 3
    assert settling_trial([2.0]) == 1
    assert settling_trial([1.0, 1.0, 1.0]) == 1
    assert settling_trial([1.25, 1.0], band=0.25) == 1 and settling_trial([1.26, 1.0], band=0.25) == 2


def test_rises_are_counted_from_trial_3_on():
    rms = [1.0, 2.0, 1.5, 1.2, 1.32, 1.0, 1.1]  # 2.0 after 1.0 is before trial 3: not counted
    assert largest_rise_after_trial_3(rms) == pytest.approx(0.1)  # 1.2 -> 1.32 and 1.0 -> 1.1
    assert not no_rise_after_trial_3(rms)
    assert largest_rise_after_trial_3([1.0, 2.0, 1.5, 1.2]) == 0.0
    assert no_rise_after_trial_3([1.0, 2.0, 1.5, 1.5, 1.2])


def test_summary_reduces_against_the_first_trial_and_against_no_input():
    rms = [1.05, 1.27, 1.05, 0.6, 0.24, 0.15, 0.1, 0.08]
    s = summarise(rms, rms_zero_input=0.707)
    assert s.trials == 8 and s.rms_first == 1.05 and s.rms_final == 0.08
    assert s.reduction_vs_first == pytest.approx(1.05 / 0.08)
    assert s.reduction_vs_zero_input == pytest.approx(0.707 / 0.08)
    assert s.rms_at_early_trial == 0.24  # trial 5, counted from 1
    assert s.settling_trial == 8  # 0.1 is 25 % above 0.08
    assert math.isnan(summarise([1.0, 0.5], 1.0).rms_at_early_trial)
    with pytest.raises(ValueError, match="no trials"):
        summarise([], 1.0)
