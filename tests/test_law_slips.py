"""The learning laws on three trials of distinct, non-parallel signals, each
expected value computed here by hand from the law's definition
(the notation of ``pyilc.laws``), and each plausible slip computed beside
it to show that it gives another number:

- the angle factor from e_{i-1} and y_i - y_{i-1} (not e_i, not the
  previous pair's output change, not y_{i-1} - y_i);
- the learning term from the latest trial's error;
- the lead shifting the error earlier (e[k + lead], not e[k - lead]);
- the Q filter on u_i + learning term, not on the learning term alone;
- the feedback derivative zero at the first sample.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from pyilc.laws import PDGains, TrialData, make_pd_law
from pyilc.signals import ZeroPhaseLowPass

H = 0.1
YD = np.array([0.0, 1.0, 2.0, 1.0, 0.0, -1.0, -0.5, 0.25])
U = [np.array([0.3, -0.2, 0.5, 0.1, 0.0, 0.4, -0.1, 0.2]),
     np.array([0.1, 0.6, -0.3, 0.2, 0.5, -0.4, 0.3, 0.0]),
     np.array([-0.2, 0.4, 0.7, -0.5, 0.1, 0.2, 0.6, -0.3])]
Y = [np.array([0.0, 0.2, 0.9, 1.4, 0.3, -0.5, 0.1, 0.6]),
     np.array([0.0, 0.5, 1.2, 0.8, 0.6, 0.1, -0.9, 0.0]),
     np.array([0.0, 0.9, 1.5, 1.1, 0.2, -0.3, -0.2, 0.7])]
HISTORY = [TrialData(u, y, YD - y) for u, y in zip(U, Y)]
E = [YD - y for y in Y]
PSI1, PHI1, PSI2, PHI2 = 2.0, 0.5, 3.0, 0.25
GAINS = PDGains(psi1=PSI1, phi1=PHI1, psi2=PSI2, phi2=PHI2)



def feedforward(law, history, n):
    """The law's feed-forward of one input as a 1-D array."""
    return law.feedforward(history, n).ravel()

def cos(a: np.ndarray, b: np.ndarray) -> float:
    return float(a @ b / np.sqrt((a @ a) * (b @ b)))


def central_difference(x: np.ndarray) -> np.ndarray:
    """By hand: (x[k+1] - x[k-1]) / 2h inside, one-sided at the ends."""
    out = np.empty_like(x)
    out[1:-1] = (x[2:] - x[:-2]) / (2 * H)
    out[0], out[-1] = (x[1] - x[0]) / H, (x[-1] - x[-2]) / H
    return out


def shifted(x: np.ndarray, lead: int) -> np.ndarray:
    """By hand: x[k + lead], the last value held."""
    return np.array([x[min(k + lead, len(x) - 1)] for k in range(len(x))])


def assert_right_not_slips(actual, right, slips: dict) -> None:
    np.testing.assert_allclose(actual, right, rtol=1e-12, atol=1e-12)
    for name, slipped in slips.items():
        assert np.max(np.abs(np.asarray(slipped) - np.asarray(right))) > 1e-3, \
            f"the test cannot tell the slip '{name}' from the right answer"


def test_angle_factor_uses_the_previous_error_and_the_latest_output_change():
    law = make_pd_law("ocl-pd-beta", GAINS, H, lead_samples=0)
    right = cos(E[1], Y[2] - Y[1])
    slips = {"latest error e_i": cos(E[2], Y[2] - Y[1]),
             "previous pair's output change": cos(E[1], Y[1] - Y[0]),
             "output change reversed": cos(E[1], Y[1] - Y[2]),
             "error of the trial before": cos(E[0], Y[2] - Y[1])}
    f = law.factors(HISTORY)
    assert_right_not_slips(f.cos_beta, right, slips)
    assert f.feedforward == pytest.approx(1 + right, rel=1e-12)
    assert f.feedback == pytest.approx(1 + right, rel=1e-12)


def test_ocl_pd_beta_update_with_lead_on_three_trials():
    lead = 2
    law = make_pd_law("ocl-pd-beta", GAINS, H, lead_samples=lead)
    factor = 1 + cos(E[1], Y[2] - Y[1])
    term = PSI2 * E[2] + PHI2 * central_difference(E[2])
    right = U[2] + factor * shifted(term, lead)
    backward = np.array([term[max(k - lead, 0)] for k in range(len(term))])
    slips = {"lead backwards": U[2] + factor * backward,
             "no lead": U[2] + factor * term,
             "error of trial i-1": U[2] + factor * shifted(PSI2 * E[1] + PHI2 * central_difference(E[1]),
                                                         lead),
             "input of trial i-1": U[1] + factor * shifted(term, lead),
             "factor 1": U[2] + shifted(term, lead),
             "backward-difference derivative": U[2] + factor * shifted(
                 PSI2 * E[2] + PHI2 * np.r_[0.0, np.diff(E[2]) / H], lead)}
    assert_right_not_slips(feedforward(law, HISTORY, len(YD)), right, slips)


def test_q_filter_acts_on_the_input_plus_the_learning_term():
    h, n = 1e-3, 400
    t = np.arange(n) * h
    yd = np.sin(2 * np.pi * t / (n * h))
    u = [0.5 * np.cos(7 * t), 0.2 * np.sin(40 * t) + 0.1]
    y = [0.3 * t, 0.8 * np.sin(5 * t)]
    history = [TrialData(ui, yi, yd - yi) for ui, yi in zip(u, y)]
    q = ZeroPhaseLowPass(20.0, h)
    law = make_pd_law("pd", PDGains(psi2=2.0, phi2=0.05), h, lead_samples=3, q_filter=q)
    sos = butter(2, 20.0 / (0.5 / h), output="sos")
    e = yd - y[1]
    term = shifted(2.0 * e + 0.05 * np.gradient(e, h), 3)
    right = sosfiltfilt(sos, u[1] + term)
    slips = {"Q on the learning term alone": u[1] + sosfiltfilt(sos, term), "no Q": u[1] + term}
    assert_right_not_slips(feedforward(law, history, n), right, slips)


def test_feedback_inside_a_trial_has_no_derivative_at_the_first_sample():
    law = make_pd_law("ocl-pd-beta", GAINS, H, lead_samples=0)
    factor = 1 + cos(E[1], Y[2] - Y[1])
    reference = np.array([1.0, 2.0, 4.0, 3.0])
    measured = [np.array([0.5]), np.array([1.5]), np.array([3.0]), np.array([3.5])]
    fb = law.feedback(HISTORY, reference)
    fb.reset()
    e = reference - np.array([m[0] for m in measured])
    kp, kd = factor * PSI1, factor * PHI1 / H
    right = [kp * e[0]] + [kp * e[k] + kd * (e[k] - e[k - 1]) for k in range(1, 4)]
    slips = {"derivative from e[0] at the first sample": [kp * e[0] + kd * e[0]] + right[1:],
             "factor 1 on the feedback": [PSI1 * e[0]] + right[1:]}
    assert_right_not_slips([fb(k, m)[0] for k, m in enumerate(measured)], right, slips)
    fb.reset()  # a new trial starts with no previous error again
    assert fb(0, measured[0])[0] == pytest.approx(right[0], rel=1e-12)


def test_the_traditional_law_takes_factor_one_on_the_same_signals():
    law = make_pd_law("ocl-pd", GAINS, H, lead_samples=1)
    term = PSI2 * E[2] + PHI2 * central_difference(E[2])
    np.testing.assert_allclose(feedforward(law, HISTORY, len(YD)), U[2] + shifted(term, 1), rtol=1e-12)
    assert law.feedback(HISTORY, YD).kp == PSI1
