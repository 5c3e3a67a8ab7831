"""Norm-optimal and gradient ILC on the plant linearised along each trial
(``law.linearisation = "trajectory"``, issue 35, item 2): on the linear arm
they are today's norm-optimal and gradient ILC (the trajectory model is the
pulse response); on the friction arm, where the pulse responses at rest
differ by half and norm-optimal ILC is refused, the Newton-type law learns to
round-off with every step safeguarded, the recorded RMS error never growing,
and a resumed run gives the uninterrupted history; within limits gradient
ILC steps along the projected arc."""

from __future__ import annotations

import numpy as np
import pytest

from pyilc.errors import ConfigError, IdentificationError
from pyilc.experiment.config import from_dict
from pyilc.experiment.setup import Experiment
from pyilc.export.learner import build_learner
from pyilc.run.runner import IlcRun

FRICTION = {"hub_coulomb": 0.05, "b_hub": 0.01}


def data(fmu, trials: int = 6, parameters: dict | None = None, **law) -> dict:
    """The arm at 10 ms over 1 s (100 steps) on the smooth sine."""
    return {"trials": trials,
            "plant": {"fmu": str(fmu), "step_size": 0.01, "stop_time": 1.0, "record": [],
                      "parameters": parameters or {}},
            "reference": {"kind": "smooth-sine"},
            "law": {"name": "norm-optimal", "linearisation": "trajectory", **law}}


def rms(result) -> np.ndarray:
    return np.array([m.rms_error for m in result.metrics])


def test_on_the_linear_arm_the_trajectory_model_gives_todays_norm_optimal_ilc(fmus, tmp_path):
    """Identified once along the first trial: the same updates as the pulse-response model's dense solver, the
    RMS errors equal to 1e-6 relative, each trial's experiments counted (the linearisation and the safeguard's
    simulations)."""
    pulse = IlcRun(from_dict({**data(fmus[2]), "law": {"name": "norm-optimal", "norm_optimal_solver": "dense"}}),
                   tmp_path / "pulse").run(progress=False, plots=False)
    trajectory = IlcRun(from_dict(data(fmus[2])), tmp_path / "trajectory").run(progress=False, plots=False)
    assert rms(pulse)[-1] < 1e-3 * rms(pulse)[0]
    np.testing.assert_allclose(rms(trajectory), rms(pulse), rtol=1e-6)
    experiments = [m.experiments for m in trajectory.metrics]
    assert experiments[0] == 1 and experiments[1] == 1 + (3 + 1 + 100) + 1  # the trial, the model, one step tried
    assert all(e == 2 for e in experiments[2:])  # once: the model is kept, one step tried each
    # FMU steps: the trial's N = 100; the model's 3 whole trials that chose the change, then the trial along which
    # it is linearised and the change at sample j stepping from t_j to t_N (N (N + 3) / 2 in all); each step tried
    model_steps = 3 * 100 + 100 * 103 // 2
    assert list(trajectory.history.fmu_steps) == [100, 100 + model_steps + 100] + [200] * 4


def test_on_the_friction_arm_newton_type_norm_optimal_learns_where_the_pulse_model_is_refused(fmus, tmp_path):
    with pytest.raises(IdentificationError, match="differ by"):
        IlcRun(from_dict({**data(fmus[2], parameters=FRICTION), "law": {"name": "norm-optimal"}}),
               tmp_path / "pulse").run(progress=False, plots=False)
    assert not (tmp_path / "pulse").exists()
    result = IlcRun(from_dict(data(fmus[2], 8, FRICTION, model_update="every-trial")),
                    tmp_path / "newton").run(progress=False, plots=False)
    errors = rms(result)
    assert errors[-1] < 1e-5 * errors[0], errors  # measured: 0.531 -> 2.4e-6 rad in 3 trials, 2.0e-6 after 10
    assert np.all(np.diff(errors) <= 0), errors  # the safeguard: the recorded error never grows


def test_a_step_that_would_raise_the_error_is_halved(fmus):
    """From rest the friction arm's linearisation is far from the plant (the hub's friction is steepest at zero
    speed): the whole Gauss-Newton step raises the error in simulation and is halved until it does not; each try is
    an experiment."""
    config = from_dict(data(fmus[2], 2, FRICTION, model_update="every-trial"))
    with Experiment(config) as experiment:
        outcomes = []
        experiment.run(2, on_trial=outcomes.append)
        law = experiment.law
    assert law.retries >= 2 and law.steps_refused == 0
    assert outcomes[1].experiments == 1 + law.model.experiments + law.retries + 1
    assert outcomes[1].size.rms_error < outcomes[0].size.rms_error


def test_a_resumed_newton_type_run_gives_the_uninterrupted_history(fmus, tmp_path):
    whole = IlcRun(from_dict(data(fmus[2], 5, FRICTION, model_update="every-trial")), tmp_path / "whole").run(
        progress=False, plots=False)
    IlcRun(from_dict(data(fmus[2], 3, FRICTION, model_update="every-trial")), tmp_path / "resumed").run(
        progress=False, plots=False)
    resumed = IlcRun(from_dict(data(fmus[2], 5, FRICTION, model_update="every-trial")), tmp_path / "resumed").run(
        progress=False, plots=False)
    assert [m.rms_error for m in resumed.metrics] == [m.rms_error for m in whole.metrics]
    assert [m.experiments for m in resumed.metrics] == [m.experiments for m in whole.metrics]


def test_within_limits_the_constrained_update_solves_on_the_trajectory_model(fmus, tmp_path):
    limited = data(fmus[2], 4, {**FRICTION, "tau_max": 0.4}, model_update="every-trial")
    limited["plant"].update(input_min=-0.4, input_max=0.4, stop_time=2.0)
    limited["reference"] = {"kind": "sine"}
    result = IlcRun(from_dict(limited), tmp_path / "limited").run(progress=False, plots=False)
    assert np.all(np.diff(rms(result)) <= 0) and rms(result)[-1] < 0.3 * rms(result)[0]  # measured: 0.776 -> 0.177
    u = np.loadtxt(tmp_path / "limited" / "u_final.csv", delimiter=",", skiprows=1)[:, 1]
    assert np.abs(u).max() <= 0.4


def test_each_update_says_what_its_model_predicted_and_what_the_trial_gave(fmus, tmp_path):
    """law_details.predictions: per accepted step, the RMS error G_i predicts for the next trial and the one its
    simulation gave, which is the recorded trial's. On the linear arm they agree (G is the plant); on the friction
    arm the first steps' models are far from the plant (measured: 0.465 predicted against 0.149, then 2.1e-6
    against 0.0125), the later ones exact (from trial 4 to 4 digits)."""
    import json
    for name, parameters, trials in (("linear", {}, 3), ("friction", FRICTION, 6)):
        result = IlcRun(from_dict(data(fmus[2], trials, parameters, model_update="every-trial")),
                        tmp_path / name).run(progress=False, plots=False)
        predictions = json.loads((tmp_path / name / "summary.json").read_text())["law_details"]["predictions"]
        assert [t for t, _, _ in predictions] == list(range(1, trials))
        assert all(simulated == result.metrics[t].rms_error for t, _, simulated in predictions)
        ratios = [predicted / simulated for _, predicted, simulated in predictions]
        if name == "linear":
            np.testing.assert_allclose(ratios, 1.0, rtol=1e-6)
        else:
            assert ratios[0] > 2 and ratios[1] < 0.01 and abs(ratios[-1] - 1) < 1e-3, ratios


@pytest.mark.slow
def test_within_limits_it_reaches_the_bounded_optimum_of_the_nonlinear_problem(fmus, tmp_path):
    """The friction arm with its motor limit, limits -+0.4 N.m, 20 ms over 3 s, the sine (the optimum has 70 of
    its 150 inputs at a limit): the RMS error of the last trial against min |r - y(u)|^2 subject to the limits,
    found independently by scipy's least_squares (trust-region reflective, its own finite differences, from zero
    input), to 5 %. Measured: 0.1443810 against 0.1443810 after 4 trials; solving the unconstrained step and
    clipping it instead stops at 0.610."""
    from scipy.optimize import least_squares
    limited = data(fmus[2], 5, {**FRICTION, "tau_max": 0.4}, model_update="every-trial")
    limited["plant"].update(input_min=-0.4, input_max=0.4, stop_time=3.0, step_size=0.02)
    limited["reference"] = {"kind": "sine"}
    config = from_dict(limited)
    with Experiment(config) as experiment:
        plant, reference = experiment.plant, experiment.reference
        n = plant.options.n_steps

        def errors(u: np.ndarray) -> np.ndarray:  # e at t_0 .. t_N; the input at t_N acts on nothing
            return (reference - plant.run_trial(np.append(u, u[-1])[:, None]).columns(["tip_angle"]))[:, 0]

        optimum = least_squares(lambda u: errors(u)[1:], np.zeros(n), bounds=(-0.4, 0.4), method="trf",
                                jac="2-point", xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=100)
        best = float(np.sqrt(np.mean(errors(optimum.x) ** 2)))
    assert 0.3 * n < np.sum(np.abs(optimum.x) >= 0.4 - 1e-9) < 0.7 * n  # the limits bind on part of the trial only
    result = IlcRun(config, tmp_path / "limited").run(progress=False, plots=False)
    assert np.all(np.diff(rms(result)) <= 0)
    assert abs(rms(result)[-1] - best) <= 0.05 * best, (rms(result), best)


def test_on_the_linear_arm_gradient_ilc_on_the_trajectory_model_is_todays_gradient_ilc(fmus, tmp_path):
    """Along the first trial (once): the steps gamma G^T e of the pulse model's gradient law (G^T e from the
    pulse responses), the RMS errors equal to 1e-9 relative; no step needs the safeguard's halving."""
    pulse = IlcRun(from_dict({**data(fmus[2]), "law": {"name": "gradient", "gradient_adjoint": "model"}}),
                   tmp_path / "pulse").run(progress=False, plots=False)
    trajectory = IlcRun(from_dict({**data(fmus[2]), "law": {"name": "gradient", "linearisation": "trajectory"}}),
                        tmp_path / "trajectory").run(progress=False, plots=False)
    assert rms(pulse)[-1] < 0.2 * rms(pulse)[0]  # measured: 0.531 -> 0.0819 rad in 6 trials
    np.testing.assert_allclose(rms(trajectory), rms(pulse), rtol=1e-9)
    assert [m.experiments for m in trajectory.metrics] == [1, 1 + (3 + 1 + 100) + 1, 2, 2, 2, 2]


def test_within_limits_gradient_ilc_steps_along_the_projected_arc(fmus, tmp_path):
    """The friction arm with its motor limit (0.4 N.m) and the master's limits -+0.25 N.m, which the whole
    steepest-descent step passes: each step clipped into the limits (as the plant clips what it applies), the
    recorded RMS error never growing (gradient-cg on the pulse model with limits -+0.4 grows it: 0.340 -> 0.862
    rad)."""
    limited = data(fmus[2], 4, {**FRICTION, "tau_max": 0.4}, model_update="every-trial", name="gradient")
    limited["plant"].update(input_min=-0.25, input_max=0.25, stop_time=2.0)
    limited["reference"] = {"kind": "sine"}
    result = IlcRun(from_dict(limited), tmp_path / "limited").run(progress=False, plots=False)
    assert np.all(np.diff(rms(result)) <= 0) and rms(result)[-1] < 0.5 * rms(result)[0]  # measured: 0.776 -> 0.352
    for trial in range(1, 4):
        u = np.load(tmp_path / "limited" / "trials" / f"trial_{trial:04d}.npz")["u"]
        assert np.abs(u).max() == 0.25  # at the limit, never past it


def test_on_the_valve_from_a_p_type_warm_start_newton_type_ilc_goes_1000_times_further(foreign_fmus, tmp_path):
    """The valve (dead zone, pilot feedthrough, no FMU states: every column a whole trial) on a flow inside its
    continuous range after a 0.5 s blend from rest, 20 ms over 4 s: P-type ILC for 30 trials, then Newton-type
    norm-optimal ILC from its u_final.csv. The RMS error after 0.5 s falls 1000 times further within 3 trials
    (measured: 3.46e-7 -> 2.9e-16 m3/s in one); where the warm start is still inside the dead zone (0 to 0.18 s)
    the model is zero, and the law's details say so."""
    import json
    h, stop = 0.02, 4.0
    t = np.arange(0.0, stop + h / 2, h)
    x = np.clip(t / 0.5, 0.0, 1.0)
    flow = (10 * x ** 3 - 15 * x ** 4 + 6 * x ** 5) * (2e-4 + 1e-4 * np.sin(2 * np.pi * t / stop))
    np.savetxt(tmp_path / "flow.csv", np.column_stack([t, flow]), delimiter=",", header="time,q", comments="")
    data = {"trials": 30,
            "plant": {"fmu": str(foreign_fmus["valve"]), "inputs": ["i"], "outputs": ["q"], "record": [],
                      "disturbance": "", "step_size": h, "stop_time": stop, "fixed_inputs": {"p_supply": 2e7}},
            "reference": {"kind": "csv", "file": str(tmp_path / "flow.csv")},
            "law": {"name": "p", "psi1": 0.0, "phi1": 0.0, "psi2": 1000.0, "phi2": 0.0, "lead_samples": 0,
                    "q_cutoff_hz": 0.0}}
    warm = IlcRun(from_dict(data), tmp_path / "p").run(progress=False, plots=False)
    newton = {**data, "trials": 3, "law": {"name": "norm-optimal", "linearisation": "trajectory",
                                           "model_update": "every-trial",
                                           "initial_input_file": str(tmp_path / "p" / "u_final.csv")}}
    result = IlcRun(from_dict(newton), tmp_path / "newton").run(progress=False, plots=False)
    after = result.history.rms_error_settled
    assert after[0] == warm.history.rms_error_settled[-1]  # trial 0 repeats the warm start
    assert after[-1] <= 1e-3 * after[0] and np.all(np.diff(after) <= 0), after
    details = json.loads((tmp_path / "newton" / "summary.json").read_text())["law_details"]
    assert details["trajectory_model"]["inputs_that_move_nothing"] == {"i": [0.0, 0.18]}


@pytest.mark.parametrize("law, message", [
    ({"name": "p", "linearisation": "trajectory", "lead_samples": 5},
     "law.linearisation = 'trajectory' is a key of norm-optimal and gradient \\(law.options.linearisation\\), not "
     "of law.name = 'p': leave it out$"),
    ({"name": "gradient-cg", "options": {"linearisation": "trajectory"}},
     "unknown key law.options.linearisation; law 'gradient-cg' has options: adjoint$"),
    ({"name": "gradient", "model_update": "every-trial"},
     "law.options.model_update = 'every-trial' is for norm-optimal ILC, and gradient ILC with "
     "law.options.linearisation = \"trajectory\" \\(on the pulse model"),
    ({"name": "norm-optimal", "linearisation": "along"}, "law.options.linearisation = 'along' must be one of pulse, "
                                                          "trajectory"),
])
def test_what_cannot_be_linearised_is_refused_by_name(fmus, law, message):
    with pytest.raises(ConfigError, match=message):
        from_dict({**data(fmus[2]), "law": law})


def test_the_learner_refuses_the_trajectory_model_by_name(fmus, tmp_path):
    with pytest.raises(ConfigError, match="law.linearisation = 'trajectory': the learner FMU runs a model compiled in"):
        build_learner(from_dict(data(fmus[2])), tmp_path / "learner")
    assert not (tmp_path / "learner").exists()


def test_summary_json_says_how_each_model_was_linearised_and_what_the_safeguard_did(fmus, tmp_path):
    import json
    IlcRun(from_dict(data(fmus[2], 3, FRICTION, model_update="every-trial")), tmp_path / "run").run(
        progress=False, plots=False)
    details = json.loads((tmp_path / "run" / "summary.json").read_text())["law_details"]
    assert details["linearisation"] == "trajectory" and details["model_update"] == "every-trial"
    model = details["trajectory_model"]
    assert model["scheme"] == "central" and model["forward_error"][0] > 1e-6  # measured, not assumed
    assert details["safeguard"]["retries"] >= 1 and details["fmu_steps"] > 2 * 100 * 101 // 2
