"""The compiled trial loop (pyilc/plant/compiled.py) against the Python loop (pyilc/plant/python_loop.py), the
reference implementation: the same trajectories on FMI 2, FMI 3 and FMUs
that are not ours, the same errors, the fallback for a feedback it cannot
run, and Ctrl-C during a run keeping every finished trial."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import interruptible
from pyilc.plant import compiled
from pyilc.errors import PlantError
from pyilc.feedback import LinearPD, PDFeedback
from pyilc.experiment.trials import NoisyFeedback
from pyilc.plant import FmuPlant, PlantOptions
from pyilc.experiment.arm import arm_plant_options


def both_loops(fmu, options: PlantOptions, *args):
    """The same trial in the compiled and in the Python loop."""
    trials = []
    for loop in ("compiled", "python"):
        options.loop = loop
        with FmuPlant(fmu, options) as plant:
            trials.append(plant.run_trial(*args))
    return trials


def test_the_loop_is_built():
    assert compiled.load() is not None, compiled.build_error()


@pytest.mark.parametrize("version", [2, 3])
def test_arm_trials_are_bit_identical_with_pd_feedback_noise_and_disturbance(fmus, version):
    options = arm_plant_options(step_size=1e-3, stop_time=2.0, tracked=("tip_angle", "hub_angle"), record=(), disturbance="tau_dist")
    t = options.time_grid()
    u_ff = 0.3 * np.sin(2 * t)
    reference = np.sin(np.pi * t / 3)
    noise = np.random.default_rng(1).normal(0, 1e-3, (len(t), 2))
    feedback = NoisyFeedback(PDFeedback(LinearPD(reference, [0], 0.5, 0.02, 1e-3, factor=1.4)), noise)
    disturbance = 0.05 * np.cos(3 * t)
    fast, slow = both_loops(fmus[version], options, u_ff, feedback, disturbance)
    np.testing.assert_array_equal(fast.u, slow.u)
    np.testing.assert_array_equal(fast.outputs, slow.outputs)
    assert np.abs(fast.outputs).max() > 0.01  # a trial that moved


def test_foreign_fmus_give_the_same_trajectories(foreign_fmus):
    options = PlantOptions(step_size=0.01, stop_time=4.0, inputs=("q1", "q2"), tracked=("h1", "h2"), record=(), disturbance="")
    t = options.time_grid()
    u_ff = np.column_stack([np.sin(t), 0.5 * np.cos(2 * t)])
    reference = np.column_stack([0.5 * np.sin(t), 0.3 * np.sin(2 * t)])
    gains = np.array([[2.0, 0.3], [-0.4, 1.5]]), np.array([[0.05, 0.0], [0.01, 0.05]])
    feedback = PDFeedback(LinearPD(reference, [0, 1], *gains, 0.01))
    fast, slow = both_loops(foreign_fmus["tanks"], options, u_ff, feedback)
    # two channels: the gain matrices' sums of products may round differently (stated bound 1e-15 relative)
    np.testing.assert_allclose(fast.u, slow.u, rtol=1e-15, atol=1e-15 * np.abs(slow.u).max())
    np.testing.assert_allclose(fast.outputs, slow.outputs, rtol=1e-15, atol=1e-15 * np.abs(slow.outputs).max())
    siso = PlantOptions(step_size=0.01, stop_time=5.0, inputs=("F",), tracked=("x", "v"), record=(), disturbance="")
    ts = siso.time_grid()
    fast, slow = both_loops(foreign_fmus["msd"], siso, np.sin(ts),
                            PDFeedback(LinearPD(0.05 * (1 - np.cos(ts)), [0], 1.0, 0.5, 0.01)))
    np.testing.assert_array_equal(fast.u, slow.u)
    np.testing.assert_array_equal(fast.outputs, slow.outputs)


def test_an_fmi_error_in_the_loop_is_the_same_plant_error(fmus):
    options = arm_plant_options(stop_time=0.5)
    u = np.zeros(501)
    u[123] = np.nan
    messages = []
    for loop in ("compiled", "python"):
        options.loop = loop
        with FmuPlant(fmus[3], options) as plant:
            with pytest.raises(PlantError) as error:
                plant.run_trial(u)
            messages.append(str(error.value))
    assert messages[0] == messages[1]
    assert "setting tau = [nan] failed with status 3 at step 123 (t = 0.123 s)" in messages[0]


def test_a_non_finite_output_stops_the_trial_with_its_name(foreign_fmus):
    """The pythonfmu plant checks nothing: a huge force makes its position
    infinite, and both loops stop the trial naming the output and the step."""
    options = PlantOptions(step_size=0.01, stop_time=1.0, inputs=("F",), tracked=("x", "v"), record=(),
                           parameters={"mass": 1e-3, "k": 1e-6, "c": 1e-6}, disturbance="")
    u = np.zeros(101)
    u[10:] = 1e308
    messages = []
    for loop in ("compiled", "python"):
        options.loop = loop
        with FmuPlant(foreign_fmus["msd"], options) as plant:
            with pytest.raises(PlantError, match=r"output (x|v) is not finite \((inf|-inf|nan)\) at step \d+") as error:
                plant.run_trial(u)
            messages.append(str(error.value))
    assert messages[0] == messages[1]


def test_a_feedback_of_our_own_falls_back_to_the_python_loop(fmus):
    class Bang:
        def reset(self):
            pass

        def __call__(self, k, outputs):
            return np.array([0.2 if outputs[0] < 0.1 else -0.2])

    options = arm_plant_options(stop_time=0.5)
    with FmuPlant(fmus[2], options) as plant:
        trial = plant.run_trial(np.zeros(501), Bang())
    assert set(np.round(trial.u[:-1, 0], 12)) <= {0.2, -0.2}
    options.loop = "compiled"
    with FmuPlant(fmus[2], options) as plant:
        with pytest.raises(PlantError, match="the feedback Bang is not a linear PD law"):
            plant.run_trial(np.zeros(501), Bang())


def test_a_linear_pd_description_runs_in_the_compiled_loop(fmus):
    """A feedback of the user's own that offers linear_pd() runs compiled."""
    class Mine:
        def __init__(self, reference):
            self.inner = PDFeedback(LinearPD(reference, [0], 0.5, 0.02, 1e-3))

        def reset(self):
            self.inner.reset()

        def __call__(self, k, outputs):
            return self.inner(k, outputs)

        def linear_pd(self) -> LinearPD:
            return self.inner.linear_pd()

    options = arm_plant_options(stop_time=1.0)
    t = options.time_grid()
    fast, slow = both_loops(fmus[2], options, np.zeros(len(t)), Mine(np.sin(t)))
    np.testing.assert_array_equal(fast.outputs, slow.outputs)


def test_ctrl_c_during_a_run_keeps_every_finished_trial(fmus, tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "pyilc", "run", "--fmu", str(fmus[2]), "--trials", "400", "--out", str(out),
               "--quiet"]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, preexec_fn=interruptible)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if (out / "history.csv").exists() and len((out / "history.csv").read_text().splitlines()) > 4:
            break
        time.sleep(0.01)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130 and "interrupted; every finished trial is kept" in stderr, stderr
    with (out / "history.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert 4 <= len(rows) < 400
    assert all((out / "trials" / f"trial_{int(r['trial']):04d}.npz").is_file() for r in rows)
    resumed = subprocess.run([*command[:7], str(len(rows) + 2), *command[8:]], capture_output=True, text=True,
                             timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    with (out / "history.csv").open() as f:
        assert [int(r["trial"]) for r in csv.DictReader(f)] == list(range(len(rows) + 2))


@pytest.mark.parametrize("delay", [1, 3])
def test_a_delayed_feedback_is_the_same_in_both_loops(fmus, delay):
    options = arm_plant_options(stop_time=1.0)
    t = options.time_grid()
    noise = np.random.default_rng(2).normal(0, 1e-3, (len(t), 2))
    feedback = NoisyFeedback(PDFeedback(LinearPD(np.sin(t), [0], 0.5, 0.02, 1e-3, delay=delay)), noise)
    fast, slow = both_loops(fmus[2], options, 0.1 * np.cos(t), feedback)
    np.testing.assert_array_equal(fast.u, slow.u)
    np.testing.assert_array_equal(fast.outputs, slow.outputs)
    assert np.all(fast.u[:delay, 0] == 0.1 * np.cos(t[:delay]))  # no feedback before the first measurement
