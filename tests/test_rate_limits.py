"""Actuator rate limits (issue 35, item 3): ``plant.input_rate_max`` (the
input's unit per second) moves the applied input at most rate * h from the
one applied before it, then the amplitude limits clip it, in both loops
alike; the FMU gets what is recorded; a PD-family law learns within it;
norm-optimal ILC's identification pulses fit inside it, the trajectory
model probes the FMU about the rate-limited trial's inputs, and the
constrained update has rows for it (the update itself is checked against an
independent solver in ``test_constrained_norm_optimal.py``); gradient ILC on
the trajectory model projects each step inside it (a QP, checked against
scipy); what does not honour a rate limit yet (the gradient laws on a pulse
model, analyze, the learner) refuses it by name."""

from __future__ import annotations

import numpy as np
import pytest

from pyilc.errors import ConfigError
from pyilc.experiment.config import from_dict
from pyilc.experiment.setup import build_law, open_plant, reference_trajectory
from pyilc.plant import FmuPlant, PlantOptions
from pyilc.experiment.arm import arm_plant_options
from pyilc.run.runner import IlcRun

RATE = 2.0  # N.m/s: at 10 ms steps, 0.02 N.m from one sample to the next


def options(fmu, **more) -> PlantOptions:
    return arm_plant_options(fmu=str(fmu), step_size=0.01, stop_time=0.5, record=[], input_rate_max=RATE, **more)


def test_a_step_request_is_applied_as_a_ramp_at_the_rate_limit_then_clipped(fmus):
    """A request of 0.25 N.m at sample 0 (free), 0 to sample 4, 1 N.m from sample 5 and -1 N.m from sample 30,
    with |u| <= 0.3: the applied input falls by 0.02 N.m a sample to 0.17, rises by 0.02 a sample until the
    amplitude limit clips it at 0.3 (sample 11), holds, and falls by 0.02 a sample from sample 30."""
    with FmuPlant(options=options(fmus[2], input_min=-0.3, input_max=0.3)) as plant:
        request = np.zeros((51, 1))
        request[0], request[5:30], request[30:] = 0.25, 1.0, -1.0
        applied = plant.run_trial(request).u[:, 0]
    expected = np.zeros(51)
    expected[0] = 0.25
    for k in range(1, 50):  # by hand: one sample's room 0.02 N.m around the one before, then the amplitude
        expected[k] = min(0.3, max(-0.3, min(expected[k - 1] + 0.02, max(expected[k - 1] - 0.02, request[k, 0]))))
    expected[50] = expected[49]
    np.testing.assert_allclose(applied, expected, rtol=0, atol=1e-12)
    assert applied[1] == pytest.approx(0.23) and applied[4] == pytest.approx(0.17)
    assert applied[5] == pytest.approx(0.19) and applied[10] == pytest.approx(0.29) and applied[11] == 0.3
    assert applied[29] == 0.3 and applied[30] == pytest.approx(0.28)
    assert np.abs(np.diff(applied[:50])).max() <= 0.02 * (1 + 1e-12)


def test_the_fmu_receives_the_rate_limited_input(fmus):
    """The limited trial's outputs, bit for bit, are those of an unlimited trial fed its recorded input."""
    request = np.zeros((51, 1))
    request[5:] = 1.0
    with FmuPlant(options=options(fmus[2])) as plant:
        limited = plant.run_trial(request)
    unlimited = arm_plant_options(fmu=str(fmus[2]), step_size=0.01, stop_time=0.5, record=[])
    with FmuPlant(options=unlimited) as plant:
        replayed = plant.run_trial(limited.u)
    assert np.abs(np.diff(limited.u[:, 0])).max() < 1.0  # the request's jump did not pass
    np.testing.assert_array_equal(limited.outputs, replayed.outputs)


@pytest.mark.parametrize("version", [2, 3])
def test_both_loops_limit_alike_with_feedback_and_amplitude_limits(fmus, version):
    data = {"plant": {"fmu": str(fmus[version]), "step_size": 5e-3, "stop_time": 2.0, "input_min": -0.4,
                      "input_max": 0.4, "input_rate_max": 3.0},
            "law": {"name": "ocl-pd-beta", "lead_samples": 90}}
    runs = []
    for loop in ("compiled", "python"):
        config = from_dict({**data, "plant": {**data["plant"], "loop": loop}})
        with open_plant(config) as plant:
            law = build_law(config, plant)
            trial = plant.run_trial(np.full((401, 1), 0.3), law.feedback([], reference_trajectory(config)))
            runs.append((trial.u, trial.outputs))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    steps = np.abs(np.diff(runs[0][0][:-1, 0]))
    assert steps.max() == pytest.approx(3.0 * 5e-3)  # the feedback asks for more than the rate allows
    assert np.abs(runs[0][0]).max() <= 0.4


def test_a_pd_family_law_learns_within_the_rate_limit(fmus, tmp_path):
    """ocl-pd-beta on the arm at 5 ms over 6 s, 10 trials, inputs moving at most 2 N.m/s: every trial's applied
    input within the rate from its second sample and at it somewhere (0.2 % to 19 % of the samples), the error
    falling (measured: 1.053 -> 0.0835 rad; 0.0814 after 30 trials, 0.0816 without the limit)."""
    data = {"trials": 10, "plant": {"fmu": str(fmus[2]), "step_size": 5e-3, "input_rate_max": 2.0},
            "law": {"name": "ocl-pd-beta", "lead_samples": 90}}
    result = IlcRun(from_dict(data), tmp_path / "run").run(progress=False, plots=False)
    for m in result.metrics:
        u = np.load(tmp_path / "run" / "trials" / f"trial_{m.trial:04d}.npz")["u"][:-1, 0]
        assert 2.0 * 5e-3 * (1 - 1e-12) <= np.abs(np.diff(u)).max() <= 2.0 * 5e-3 * (1 + 1e-12)
    rms = [m.rms_error for m in result.metrics]
    assert rms[-1] < 0.1 * rms[0], rms


@pytest.mark.parametrize("law", ["gradient", "gradient-cg"])
def test_the_gradient_laws_on_a_pulse_model_refuse_a_rate_limit_by_name(fmus, law):
    with pytest.raises(ConfigError, match=f"plant.input_rate_max = 2.0: {law} does not take a rate limit yet; "
                                          "norm-optimal ILC, gradient ILC on the trajectory model"):
        from_dict({"plant": {"fmu": str(fmus[2]), "input_rate_max": 2.0}, "law": {"name": law}})


def test_the_projection_onto_a_rate_limit_is_the_nearest_input_inside_it():
    """Against scipy: with the rate limit alone, lsq_linear on the increments (x = cumulative sum of d, |d_k| <= s
    for k >= 1, d_0 free); with limits as well, SLSQP on the same problem's constraints, each from its own code."""
    from scipy.optimize import lsq_linear, minimize

    from pyilc.laws.constrained import project_onto_limits
    v = np.array([[0.0], [0.5], [0.1], [-0.4], [0.6], [0.6], [0.0]])
    s = 0.2
    x = project_onto_limits(v, None, np.array([s]))
    n = len(v)
    lower = np.r_[-np.inf, np.full(n - 1, -s)]
    d = lsq_linear(np.tril(np.ones((n, n))), v[:, 0], bounds=(lower, -lower), tol=1e-12).x
    # a QP solved to a gap of 1e-10 fixes its solution to about sqrt(1e-10) = 1e-5 (here the objective is flat
    # along one direction to first order: 4 c^2)
    np.testing.assert_allclose(x[:, 0], np.cumsum(d), atol=1e-5)
    assert np.abs(np.diff(x[:, 0])).max() <= s + 1e-9 and not np.allclose(x, v)
    boxed = project_onto_limits(v, (np.array([-0.3]), np.array([0.45])), np.array([s]))
    rows = [{"type": "ineq", "fun": lambda y, k=k, sign=sign: s - sign * (y[k] - y[k - 1])}
            for k in range(1, n) for sign in (1.0, -1.0)]
    reference = minimize(lambda y: np.sum((y - v[:, 0]) ** 2), np.zeros(n), method="SLSQP", constraints=rows,
                         bounds=[(-0.3, 0.45)] * n, options={"ftol": 1e-14, "maxiter": 500}).x
    np.testing.assert_allclose(boxed[:, 0], reference, atol=1e-5)
    assert boxed.min() >= -0.3 and boxed.max() <= 0.45
    np.testing.assert_array_equal(project_onto_limits(v, (np.array([-0.3]), np.array([0.45]))), np.clip(v, -0.3, 0.45))


def test_gradient_ilc_on_the_trajectory_model_learns_within_the_rate_limit(fmus, tmp_path):
    """The friction arm at 10 ms over 1 s, the smooth sine, 2 N.m/s: every proposed feed-forward projected inside
    the rate (not only the applied input, which the plant limits anyway), the recorded error never growing, and
    lower after 4 trials."""
    data = {"trials": 4, "plant": {"fmu": str(fmus[2]), "step_size": 0.01, "stop_time": 1.0, "record": [],
                                   "input_rate_max": RATE, "parameters": {"hub_coulomb": 0.05, "b_hub": 0.01}},
            "reference": {"kind": "smooth-sine"},
            "law": {"name": "gradient", "linearisation": "trajectory", "model_update": "every-trial"}}
    result = IlcRun(from_dict(data), tmp_path / "run").run(progress=False, plots=False)
    rms = [m.rms_error for m in result.metrics]
    assert np.all(np.diff(rms) <= 0) and rms[-1] < 0.9 * rms[0], rms
    for i in range(1, 4):
        trial = np.load(tmp_path / "run" / "trials" / f"trial_{i:04d}.npz")
        assert np.abs(np.diff(trial["u_ff"][:-1, 0])).max() <= RATE * 0.01 * (1 + 1e-6)
        np.testing.assert_allclose(trial["u"], trial["u_ff"], atol=1e-7)  # nothing left for the plant to limit


@pytest.mark.parametrize("rewind", ["state", "reset"])
def test_under_a_rate_limit_the_trajectory_model_is_the_fmus_own_response(fmus, rewind):
    """The linear arm at 10 ms over 0.5 s, 2 N.m/s, about an input that rises faster than that (the trial
    rate-limits it): each changed trial probes the FMU about the inputs the trial applied, the limit off, so the
    model is the arm's pulse response, from saved states and from the start alike (to 1e-8 of its largest value);
    the trial itself is the rate-limited one."""
    from pyilc.model.lifted import identify
    from pyilc.model.trajectory import linearise_along
    with FmuPlant(options=arm_plant_options(fmu=str(fmus[2]), step_size=0.01, stop_time=0.5, record=[])) as free:
        pulse = identify(free, tracked=["tip_angle"]).responses["tip_angle"][:, 0]
    request = np.zeros((51, 1))
    request[10:] = 0.5
    with FmuPlant(options=options(fmus[2], rewind=rewind)) as plant:
        model = linearise_along(plant, request, ["tip_angle"], workers=1)
        applied = plant.run_trial(request).u
    assert plant.rewind_method == rewind and np.abs(np.diff(applied[:50, 0])).max() == pytest.approx(0.02)
    expected = np.zeros_like(model.responses)
    for j in range(50):
        expected[j, 0, j + 1:, 0] = pulse[1:51 - j]
    np.testing.assert_allclose(model.responses, expected, rtol=0, atol=1e-8 * np.abs(pulse).max())


def test_newton_type_norm_optimal_learns_the_friction_arm_within_a_rate_limit(fmus, tmp_path):
    """The friction arm at 10 ms over 1 s, the smooth sine, 10 N.m/s (its unconstrained Newton-type inputs move
    faster): every trial within the rate and at it somewhere, the recorded error never growing, 100 times below
    the first trial's in 6 trials."""
    data = {"trials": 6, "plant": {"fmu": str(fmus[2]), "step_size": 0.01, "stop_time": 1.0, "record": [],
                                   "input_rate_max": 10.0, "parameters": {"hub_coulomb": 0.05, "b_hub": 0.01}},
            "reference": {"kind": "smooth-sine"},
            "law": {"name": "norm-optimal", "linearisation": "trajectory", "model_update": "every-trial"}}
    result = IlcRun(from_dict(data), tmp_path / "run").run(progress=False, plots=False)
    rms = [m.rms_error for m in result.metrics]
    assert np.all(np.diff(rms) <= 0) and rms[-1] < 1e-2 * rms[0], rms
    steps = [np.abs(np.diff(np.load(tmp_path / "run" / "trials" / f"trial_{i:04d}.npz")["u"][:-1, 0])).max()
             for i in range(1, 6)]
    assert max(steps) <= 0.1 * (1 + 1e-9) and max(steps) >= 0.1 * (1 - 1e-6), steps


def test_the_identification_pulses_fit_inside_the_rate_limit(fmus):
    """About zero input at 10 ms with 2 N.m/s: the pulses of 0.01 and 0.02 N.m fall back to 0 within one
    sample's 0.02 N.m; the linear arm's response per N.m is the one identified without the limit (pulses of 1
    and 2 N.m), to 1e-9 of its largest value."""
    from pyilc.model.lifted import identify
    found = {}
    for rate in (RATE, np.inf):
        with FmuPlant(options=arm_plant_options(fmu=str(fmus[2]), step_size=0.01, stop_time=0.5, record=[],
                                           input_rate_max=rate)) as plant:
            found[rate] = identify(plant, tracked=["tip_angle"])
    assert found[RATE].amplitudes == [pytest.approx(0.01)] and found[np.inf].amplitudes == [1.0]
    limited, free = found[RATE].responses["tip_angle"], found[np.inf].responses["tip_angle"]
    np.testing.assert_allclose(limited, free, rtol=0, atol=1e-9 * np.abs(free).max())


def test_norm_optimal_ilc_learns_within_the_rate_limit(fmus, tmp_path):
    """The arm at 20 ms over 3 s, the smooth sine of 0.2 rad, |tau'| <= 15 N.m/s (its unconstrained optimum moves
    at up to 25): every trial within the rate, at it on part of the trial, the error 1000 times below the first
    trial's after one update (measured: 0.1389 -> 1.300e-4 rad; scipy's least_squares on the increments, bounded,
    finds 1.306e-4, no lower)."""
    data = {"trials": 3, "plant": {"fmu": str(fmus[2]), "step_size": 0.02, "stop_time": 3.0, "record": [],
                                   "input_rate_max": 15.0},
            "reference": {"kind": "smooth-sine", "period": 3.0, "amplitude": 0.2}, "law": {"name": "norm-optimal"}}
    result = IlcRun(from_dict(data), tmp_path / "run").run(progress=False, plots=False)
    rms = [m.rms_error for m in result.metrics]
    assert rms[1] < 1e-3 * rms[0] and rms[2] <= rms[1] * (1 + 1e-9), rms
    u = np.load(tmp_path / "run" / "trials" / "trial_0002.npz")["u"][:-1, 0]
    moved = np.abs(np.diff(u))
    assert moved.max() <= 15.0 * 0.02 * (1 + 1e-9) and np.sum(moved >= 15.0 * 0.02 * (1 - 1e-6)) >= 3
    assert result.law_details["constrained"]["rate_steps"] == [pytest.approx(0.3)]


@pytest.mark.parametrize("rate, message", [
    (0.0, "plant.input_rate_max = 0.0 must be > 0 (input tau's unit per second; inf for none)"),
    (-1.0, "plant.input_rate_max = -1.0 must be > 0"),
    ([1.0, 2.0], "plant.input_rate_max = [1.0, 2.0] must be a number or 1 values, one per driven input"),
    ("fast", "plant.input_rate_max = 'fast' must be a number (inf for none)"),
])
def test_a_bad_rate_limit_is_refused_by_name(fmus, rate, message):
    with pytest.raises(ConfigError) as refused:
        from_dict({"plant": {"fmu": str(fmus[2]), "input_rate_max": rate}})
    assert message in str(refused.value)


def test_what_does_not_limit_the_rate_yet_refuses_it(fmus, tmp_path):
    from pyilc.analysis.analyze import analyze
    from pyilc.export.learner import build_learner
    config = from_dict({"plant": {"fmu": str(fmus[2]), "step_size": 0.01, "stop_time": 0.5, "input_rate_max": 2.0},
                        "law": {"lead_samples": 10}})
    with pytest.raises(ConfigError, match="analyze's predictions run the law on the lifted model, which does not "
                                          "limit the input's rate"):
        analyze(config)
    with pytest.raises(ConfigError, match="the learner FMU does not limit its input's rate"):
        build_learner(config, tmp_path / "learner")
    assert not (tmp_path / "learner").exists()


def test_the_pulse_takes_the_room_the_rate_leaves_on_both_sides():
    """At sample 1 of 0, 0.005, 0.012 N.m with 0.02 N.m a sample: upward the rise from 0 leaves 0.015 and the fall
    to 0.012 leaves 0.027, so the unit pulse is 0.015 / 2 (its double must fit too); downward 0.025 and 0.013."""
    from pyilc.model.lifted import pulse_scale

    class Plant:
        class options:
            inputs = ["tau"]
        input_limits = None
        input_rate_steps = (0.02,)

    base = np.array([[0.0], [0.005], [0.012], [0.012]])
    assert pulse_scale(Plant(), base, 0, 1, 1.0) == pytest.approx(0.015 / 2, rel=1e-12)
    assert pulse_scale(Plant(), base, 0, 1, -1.0) == pytest.approx(-0.013 / 2, rel=1e-12)
