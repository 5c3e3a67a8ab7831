"""The plant linearised along a trial (issue 35, item 1, first step): on the
linear arm the trajectory model is the pulse response, shifted to each
sample (a lower-triangular Toeplitz matrix), to 1e-8 of its largest value,
from saved FMU states and from the start alike; its lifted matrix predicts
the change of a trial; on the friction arm it is not Toeplitz, and it
predicts a small change of the input as the plant responds."""

from __future__ import annotations

import numpy as np
import pytest

from pyilc.model.lifted import identify
from pyilc.model.trajectory import linearise_along
from pyilc.plant import FmuPlant, PlantOptions
from pyilc.experiment.arm import arm_plant_options

H, STOP = 0.01, 0.6  # 60 steps: 1,830 FMU steps a linearisation from saved states


def plant(fmu, **options) -> FmuPlant:
    return FmuPlant(options=arm_plant_options(fmu=str(fmu), step_size=H, stop_time=STOP, record=[], **options))


def about(n: int) -> np.ndarray:
    t = np.arange(n + 1) * H
    return (0.3 * np.sin(2 * np.pi * t / STOP))[:, None]


def toeplitz_of(pulse: np.ndarray, n: int) -> np.ndarray:
    """responses[j, 0, k, 0] = g[k - j] for k > j: the time-invariant model in the trajectory model's layout."""
    out = np.zeros((n, 1, n + 1, 1))
    for j in range(n):
        out[j, 0, j + 1:, 0] = pulse[1:n + 1 - j]
    return out


@pytest.mark.parametrize("rewind", ["state", "reset"])
def test_on_the_linear_arm_the_trajectory_model_is_the_pulse_response_at_every_sample(fmu, rewind):
    with plant(fmu, rewind=rewind) as p:
        assert p.rewind_method == rewind
        n = p.options.n_steps
        pulse = identify(p).pulse("tip_angle")
        model = linearise_along(p, about(n), ["tip_angle"])
    expected = toeplitz_of(pulse, n)
    scale = np.abs(pulse).max()
    assert np.abs(model.responses - expected).max() < 1e-8 * scale
    assert model.scheme == "forward" and max(model.measured["forward_error"]) < 1e-6
    # a slip of one sample (a column taken one step late) is far outside that tolerance
    late = np.zeros_like(expected)
    late[:, :, 1:] = expected[:, :, :-1]
    assert np.abs(late - expected).max() > 1e-3 * scale
    steps = n * (n + 1) // 2 if rewind == "state" else n * n
    assert model.fmu_steps == n + steps + 3 * n  # the trial, the columns, the two that chose the change
    assert model.experiments == 3 + 1 + n


def test_the_lifted_matrix_predicts_a_changed_trial(fmus):
    """G (p N by m N, NormOptimalLaw's layout) times a small change of the input is the change of the outputs
    at t_1..t_N, to 1e-8 of it, on the linear arm (FMI 3)."""
    with plant(fmus[3]) as p:
        n = p.options.n_steps
        u = about(n)
        model = linearise_along(p, u, ["tip_angle"])
        du = 0.01 * np.cos(np.arange(n + 1) * 0.37)[:, None]
        du[-1] = du[-2]
        y0, y1 = p.run_trial(u).output("tip_angle"), p.run_trial(u + du).output("tip_angle")
    predicted = model.lifted() @ du[:-1, 0]
    assert np.abs(predicted - (y1 - y0)[1:]).max() < 1e-8 * np.abs(y1 - y0).max()


def test_on_the_friction_arm_the_model_moves_along_the_trial_and_predicts_it(fmus):
    """Hub friction (0.05 N.m Coulomb, smooth over 0.01 rad/s): the response to a change at sample j depends on j
    (the hub's speed there), and G predicts a small change of the input to a small fraction of it, far better than
    the pulse response identified at rest."""
    friction = {"parameters": {"hub_coulomb": 0.05, "b_hub": 0.01}}
    with plant(fmus[2], **friction) as p:
        n = p.options.n_steps
        u = about(n)
        model = linearise_along(p, u, ["tip_angle"])
        du = 1e-3 * np.cos(np.arange(n + 1) * 0.37)[:, None]
        y0, y1 = p.run_trial(u).output("tip_angle"), p.run_trial(u + du).output("tip_angle")
        pulse = identify(p).pulse("tip_angle")  # the time-invariant model at rest, for comparison
    first, later = model.responses[0, 0, 1:n // 2, 0], model.responses[n // 2, 0, n // 2 + 1:n, 0]
    assert np.abs(first[:len(later)] - later).max() > 0.05 * np.abs(first).max()  # not time-invariant
    change = (y1 - y0)[1:]
    assert model.scheme == "central"  # measured: forward differences would err by 7e-4 of the column
    assert np.abs(model.lifted() @ du[:-1, 0] - change).max() < 0.02 * np.abs(change).max()  # measured 0.0034
    at_rest = toeplitz_of(pulse, n)[:, 0, 1:, 0].T
    assert np.abs(at_rest @ du[:-1, 0] - change).max() > 0.3 * np.abs(change).max()  # measured 0.79


@pytest.mark.parametrize("version, rate", [(2, None), (3, None), (2, 2.0)], ids=["fmi2", "fmi3", "fmi2-rate"])
def test_the_compiled_columns_are_the_python_loops_bit_for_bit(fmus, version, rate):
    """The columns from saved states in C (the compiled loop) and in the Python loop: the same numbers, the same
    steps, on the friction arm with input limits that the changes must respect (sample 0 at the upper limit),
    and with a rate limit that the trial linearised about meets (2 N.m/s; it moves at up to 3.1 without)."""
    friction = {"parameters": {"hub_coulomb": 0.05, "b_hub": 0.01}, "input_min": -0.25, "input_max": 0.25,
                **({"input_rate_max": rate} if rate else {})}
    found = {}
    for loop in ("compiled", "python"):
        with plant(fmus[version], loop=loop, **friction) as p:
            n = p.options.n_steps
            u = about(n) + 0.25  # the sine from 0.25 N.m: clipped at 0.25 on its first half
            found[loop] = p.changed_input_responses(u, np.array([1e-3]), ["tip_angle"])
    (a_trial, a, a_steps), (b_trial, b, b_steps) = found["compiled"], found["python"]
    assert np.array_equal(a, b) and np.array_equal(a_trial.outputs, b_trial.outputs)
    assert np.array_equal(a_trial.u, b_trial.u) and a_steps == b_steps == n * (n + 3) // 2
    assert np.abs(a).max() > 0
    if rate:
        assert np.abs(np.diff(a_trial.u[:-1, 0])).max() == pytest.approx(rate * p.options.step_size)


def test_the_changed_trials_shared_out_over_processes_give_the_same_numbers(fmus):
    """Two worker processes, each opening the plant once and simulating a range of samples for both changes of
    central differences: the responses of this process alone, bit for bit; each range costs about the same FMU
    steps."""
    from pyilc.model import trajectory
    sets = [np.array([1e-3]), np.array([-1e-3])]
    with plant(fmus[2], parameters={"hub_coulomb": 0.05, "b_hub": 0.01}) as p:
        n = p.options.n_steps
        alone = trajectory.changed_responses(p, about(n), sets, ["tip_angle"], workers=1)
        shared = trajectory.changed_responses(p, about(n), sets, ["tip_angle"], workers=3)
    assert len(shared[1]) == 2 and not np.array_equal(shared[1][0], shared[1][1])
    for a, b in zip(alone[1], shared[1]):
        assert np.array_equal(a, b)
    assert np.array_equal(alone[0].outputs, shared[0].outputs)
    assert shared[2] == alone[2] + 2 * 2 * n  # each worker runs the trial itself to reach its samples, per change
    ranges = trajectory.balanced_ranges(1200, 2)
    costs = [sum(1200 - j for j in range(a, b)) for a, b in ranges]
    assert ranges[0][0] == 0 and ranges[-1][1] == 1200 and abs(costs[0] - costs[1]) < 0.01 * sum(costs)


def test_a_linearisation_is_shared_out_only_where_it_would_take_seconds(monkeypatch):
    from pyilc.model import trajectory
    monkeypatch.setattr(trajectory, "worker_count", lambda: 4)
    # 1,200 steps in 4.7 ms: 1,443,600 changed steps take 5.7 s in this process, 720,600 take 2.8 s
    assert trajectory.parallel_workers(4.7e-3, 1200, 1_443_600) == 4
    assert trajectory.parallel_workers(4.7e-3, 1200, 720_600) == 4
    # the linear arm's 0.37 ms: 0.22 s, below a worker's start
    assert trajectory.parallel_workers(0.37e-3, 1200, 720_600) == 1
    assert trajectory.parallel_workers(4.7e-3, 1200, 480_000) == 1  # 1.9 s


def test_an_input_that_moves_nothing_along_the_whole_trial_is_refused_with_how_to_start_past_it(foreign_fmus):
    """The valve (pythonfmu, no FMU states) held inside its dead zone of 0.5 A all along the trial: a change of the
    current moves no flow at t = 0 nor where the current is largest; refused in one line with the warm start."""
    from pyilc.errors import IdentificationError
    options = PlantOptions(step_size=0.02, stop_time=0.5, inputs=("i",), tracked=("q",), record=(),
                           parameters={"dead_zone": 0.5}, fixed_inputs={"p_supply": 2e7}, disturbance="")
    with FmuPlant(foreign_fmus["valve"], options) as p:
        n = p.options.n_steps
        inside = 0.3 * np.sin(np.pi * np.arange(n + 1) / n)[:, None]  # at most 0.3 A: inside the dead zone
        with pytest.raises(IdentificationError, match=r"input i moves none of the tracked outputs \(q\) when changed "
                                                      r"at t = 0 or at t = 0.24 s, where it is largest along this "
                                                      r"trial: a dead zone all along it\? Start past it with a warm "
                                                      r"start \(law.initial_input_file"):
            linearise_along(p, inside, ["q"])
        past = 1.0 + inside  # past the dead zone: the valve responds, from the start (it cannot save states)
        assert p.rewind_method == "reset"
        model = linearise_along(p, past, ["q"])
    assert np.abs(model.responses).max() > 0 and model.fmu_steps >= n * n  # whole trials, N^2 steps


def test_on_the_friction_arm_it_is_the_independent_modal_models_jacobian(fmus):
    """The trajectory model of the FMU against central differences of the assumed-modes model of
    tests/beam_reference.py (exact clamped eigenfunctions, solve_ivp at rtol 1e-12, the same smooth friction),
    with the same changes: to 1e-5 of the largest response; a column taken a sample late is far outside that."""
    from beam_reference import TABLE1, ModalReference
    h, stop = 0.01, 0.2
    friction = {"hub_coulomb": 0.05, "b_hub": 0.01}
    options = arm_plant_options(fmu=str(fmus[2]), step_size=h, stop_time=stop, record=[], parameters=friction)
    with FmuPlant(options=options) as p:
        n = p.options.n_steps
        t = np.arange(n + 1) * h
        u = (0.3 * np.sin(2 * np.pi * t / stop))[:, None]
        model = linearise_along(p, u, ["tip_angle"])
    assert model.scheme == "central"
    reference = ModalReference(TABLE1.with_(**friction), 3)
    expected = np.zeros_like(model.responses)
    for j in range(n):
        c = model.changes[0]
        up, down = u[:, 0].copy(), u[:, 0].copy()
        up[j] += c
        down[j] -= c
        tips = [reference.simulate(t, torque)["tip_angle"] for torque in (up, down)]
        expected[j, 0, :, 0] = (tips[0] - tips[1]) / (2 * c)
    scale = np.abs(expected).max()
    assert np.abs(model.responses - expected).max() < 1e-5 * scale  # measured: 6.2e-8 (4.6e-9 with fixed substeps)
    late = np.zeros_like(expected)
    late[:, :, 1:] = expected[:, :, :-1]
    assert np.abs(model.responses - late).max() > 1e-2 * scale


def test_the_memory_estimate_bounds_what_a_linearisation_holds(fmus):
    """tracemalloc's peak over one central-difference linearisation of the friction arm (N = 300) and the
    norm-optimal factor on it, after one of the same to warm up (imports, the compiled loop): below the estimate
    and above half of it (measured: 0.80 of it at N = 300 and N = 600)."""
    import tracemalloc
    from pyilc.laws.norm_optimal import NormOptimalLaw
    from pyilc.model.trajectory import linearisation_bytes
    options = arm_plant_options(fmu=str(fmus[2]), step_size=0.01, stop_time=3.0, record=[],
                           parameters={"hub_coulomb": 0.05, "b_hub": 0.01})
    with FmuPlant(options=options) as p:
        n = p.options.n_steps
        u = (0.3 * np.sin(2 * np.pi * np.arange(n + 1) / n))[:, None]
        NormOptimalLaw.on_matrix(linearise_along(p, u, ["tip_angle"], workers=1).lifted(), 1, 1, 0.01)
        tracemalloc.start()
        try:
            model = linearise_along(p, u, ["tip_angle"], workers=1)
            NormOptimalLaw.on_matrix(model.lifted(), 1, 1, 0.01)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    assert model.scheme == "central"
    estimate = linearisation_bytes(n, 1, 1)
    assert estimate == 8 * (3 * 300 * 301 + 2 * 300 * 300)
    assert 0.5 * estimate < peak <= estimate, (peak, estimate)


def test_a_linearisation_that_would_not_fit_in_memory_is_refused_with_the_estimate(fmus, tmp_path):
    """0.1 ms over 6 s: N = 60,000, about 144 GB for the model; refused before anything runs, nothing written."""
    from pyilc.errors import ConfigError
    from pyilc.experiment.config import from_dict
    from pyilc.run.runner import IlcRun
    config = from_dict({"trials": 2, "plant": {"fmu": str(fmus[2]), "step_size": 1e-4, "record": []},
                        "law": {"name": "norm-optimal", "linearisation": "trajectory"}})
    with pytest.raises(ConfigError, match=r"law.options.linearisation = \"trajectory\" on 60000 steps needs about 144 GB of "
                                          r"memory for the plant linearised along a trial .* is available \(coarsen "
                                          r"plant.step_size or shorten plant.stop_time\)"):
        IlcRun(config, tmp_path / "run").run(progress=False, plots=False)
    assert not (tmp_path / "run").exists()
