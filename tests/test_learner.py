"""The learner FMU (``pyilc learner``): thirty simulations of the configured
plant and the learner, in a master of our own (Gauss-Seidel with direct
feedthrough, Jacobi with a delayed feedback) and in OMSimulator where it is
installed, reproduce ``pyilc run``'s learning curve; the store survives a
simulation that ends early or is killed, refuses a second simulation at
once and a store of another configuration or other gains."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import import_ecospy
from fmpy_master import Element, Simulation, ssp_simulation
from fmpy.validation import validate_fmu
from test_export import omsimulator

from pyilc.errors import ConfigError
from pyilc.experiment.config import for_law
from pyilc.export.learner import build_learner
from pyilc.run.history import RunHistory
from pyilc.run.rundir import RunFolder
from pyilc.run.runner import IlcRun

TRIALS = 30
STOP = 2.0
"""A 2 s horizon (2000 steps of 1 ms): thirty simulations in a few seconds."""


def configuration(arm: Path, law: str, **law_keys):
    return for_law({"trials": TRIALS, "plant": {"fmu": str(arm), "stop_time": STOP}, "law": law_keys}, law)


def simulate(build, version: int, store: Path, config, jacobi: bool = False, stop_after: int | None = None,
             parameters: dict | None = None) -> np.ndarray:
    """One simulation of the plant and the learner in our own master; the plant's tracked output at every
    communication point."""
    learner = Element("learner", build.fmus[version], {"store": str(store), **(parameters or {})})
    plant = Element("plant", Path(config.plant.fmu))
    return np.array(Simulation([learner, plant], build.connections, config.plant.step_size).run(
        config.plant.n_steps, jacobi, stop_after, ("plant", config.plant.tracked[0])))


def store_history(store: Path) -> RunHistory:
    return RunHistory.from_csv(store / "history.csv")


@pytest.fixture(scope="module")
def runs(fmus, tmp_path_factory):
    """For each case, the learner built from its configuration and ``pyilc run``'s history of it."""
    out = tmp_path_factory.mktemp("learner")
    cases = {"ocl-pd-beta": (2, configuration(fmus[2], "ocl-pd-beta")),
             "cl-pd": (2, configuration(fmus[2], "cl-pd")),
             "ocl-pd-beta-delayed": (3, configuration(fmus[3], "ocl-pd-beta", feedback_delay_samples=1))}
    built = {}
    for name, (version, config) in cases.items():
        build = build_learner(config, out / name / "learner")
        history = IlcRun(config, out / name / "run").run(progress=False, plots=False).history
        built[name] = (version, config, build, history)
    return built


@pytest.mark.parametrize("case", ["ocl-pd-beta", "cl-pd", "ocl-pd-beta-delayed"])
def test_thirty_simulations_reproduce_pyilc_run(runs, case, tmp_path):
    """Gauss-Seidel (the feedback at t_k uses y at t_k, declared as feedthrough) for the first two, Jacobi with
    feedback_delay_samples = 1 and FMI 3 for the third: the store's history is pyilc's, RMS and max |e| per trial to
    1e-9 relative, and the angle factors too."""
    version, config, build, expected = runs[case]
    for _ in range(TRIALS):
        simulate(build, version, tmp_path / "store", config, jacobi=case.endswith("delayed"))
    got = store_history(tmp_path / "store")
    assert list(got.trial) == list(range(TRIALS))
    assert np.ptp(expected.rms_error) > 0.1 * expected.rms_error[0]  # the learning moves the error
    np.testing.assert_allclose(got.rms_error, expected.rms_error, rtol=1e-9, atol=0)
    np.testing.assert_allclose(got.max_abs_error, expected.max_abs_error, rtol=1e-9, atol=0)
    # cos b is an inner product with y_i - y_(i-1), the difference of two nearly equal trials once the learning
    # settles: its round-off grows with the cancellation (4e-9 measured on this horizon), unlike the RMS's
    np.testing.assert_allclose(got.factor, expected.factor, rtol=0, atol=1e-7)
    if case.startswith("ocl-pd-beta"):
        assert np.ptp(got.factor) > 0.5  # the angle factors moved


def test_the_fmpy_master_runs_the_system_file_thirty_times(runs, tmp_path, monkeypatch):
    """examples/fmpy_master.py reads system.ssp itself (its elements, connections, step and stop time) and orders
    the loop by the learner's declared feedthrough: thirty runs, the store in the working directory, give pyilc's
    history."""
    _, config, build, expected = runs["ocl-pd-beta"]
    monkeypatch.chdir(tmp_path)
    for i in range(TRIALS):
        simulation, step, stop = ssp_simulation(build.ssp, tmp_path / f"ssp{i}")
        assert (step, stop) == (config.plant.step_size, config.plant.stop_time)
        assert [e.name for e in simulation.elements] == ["learner", "plant"]  # the learner's feedthrough first
        simulation.run(int(round(stop / step)))
    np.testing.assert_allclose(store_history(tmp_path / "ilc_store").rms_error, expected.rms_error, rtol=1e-9)


def test_a_foreign_plant_with_a_fixed_input_and_feedthrough_learns_through_the_system_file(foreign_fmus, tmp_path,
                                                                                             monkeypatch):
    """Any FMU pyilc can open: the nonlinear valve (pythonfmu), its supply pressure held by plant.fixed_inputs (a
    parameter binding of system.ssp, set before initialisation) and its flow responding within the step. The
    plant's feedthrough and the learner's would make an algebraic loop, so the law's feedback is delayed by a
    sample and the master is Jacobi; ten simulations of the system file give pyilc's history."""
    from test_nonlinear_plant import GAINS, valve_data
    from pyilc.experiment.config import from_dict
    config = from_dict(valve_data(foreign_fmus["valve"], trials=10, name="ocl-pd", feedback_delay_samples=1,
                                  **GAINS))
    build = build_learner(config, tmp_path / "learner")
    expected = IlcRun(config, tmp_path / "run").run(progress=False, plots=False).history
    assert expected.rms_error[-1] < 0.1 * expected.rms_error[0]  # it learns
    monkeypatch.chdir(tmp_path)
    for i in range(10):
        simulation, step, stop = ssp_simulation(build.ssp, tmp_path / f"ssp{i}")
        assert simulation.elements[0].parameters == {"p_supply": 2e7}
        simulation.run(int(round(stop / step)), jacobi=True)
    np.testing.assert_allclose(store_history(tmp_path / "ilc_store").rms_error, expected.rms_error, rtol=1e-9)


def test_norm_optimal_ilc_learns_inside_the_learner_as_in_pyilc_run(fmus, tmp_path):
    """The stretch: pyilc identifies the plant, realises it and computes the Riccati gains when it builds the
    learner; the learner runs the two recursions of each update, with the one C kernel pyilc's Riccati solver runs
    (``ilc_riccati.h``; both compiled -std=c99, so without fused multiply-adds). Ten simulations give pyilc run's
    history to 1e-14 (measured: max |e| to the last bit, the RMS to 1e-15, summed in order where numpy sums
    pairwise; 1.1e-13 when each had its own recursion); with input limits (a QP) the learner is refused by name."""
    config = configuration(fmus[2], "norm-optimal")
    config.trials = 10
    build = build_learner(config, tmp_path / "learner")
    expected = IlcRun(config, tmp_path / "run").run(progress=False, plots=False).history
    assert expected.rms_error[-1] < 0.01 * expected.rms_error[0]
    for _ in range(10):
        simulate(build, 2, tmp_path / "store", config)
    learned = store_history(tmp_path / "store")
    np.testing.assert_allclose(learned.rms_error, expected.rms_error, rtol=1e-14, atol=0)
    np.testing.assert_allclose(learned.max_abs_error, expected.max_abs_error, rtol=1e-14, atol=0)
    limited = for_law({"plant": {"fmu": str(fmus[2]), "stop_time": STOP, "input_min": -1.0, "input_max": 1.0},
                       "law": {}}, "norm-optimal")
    with pytest.raises(ConfigError, match="the learner does not run norm-optimal ILC's constrained update"):
        build_learner(limited, tmp_path / "limited")
    assert not (tmp_path / "limited").exists()


def test_the_learner_starts_its_settled_columns_at_the_configurations_settled_after_s(fmus, tmp_path):
    """settled_after_s = 1.2345 s (between samples: from sample 1235 on): the store's history.csv names its settled
    columns after it and holds pyilc run's settled RMS and max |e| to 1e-9, which differ from the 0.5 s ones."""
    config = configuration(fmus[2], "ocl-pd-beta")
    config.trials, config.settled_after_s = 3, 1.2345
    build = build_learner(config, tmp_path / "learner")
    expected = IlcRun(config, tmp_path / "run").run(progress=False, plots=False).history
    for _ in range(3):
        simulate(build, 2, tmp_path / "store", config)
    header = (tmp_path / "store" / "history.csv").read_text().partition("\n")[0].split(",")
    assert header[3:5] == ["rms_error_after_1.2345s", "max_abs_error_after_1.2345s"]
    got = store_history(tmp_path / "store")
    assert got.settled_after_s == 1.2345
    np.testing.assert_allclose(got.rms_error_settled, expected.rms_error_settled, rtol=1e-9, atol=0)
    np.testing.assert_allclose(got.max_abs_error_settled, expected.max_abs_error_settled, rtol=1e-9, atol=0)
    trial = RunFolder(tmp_path / "run").load_trial(2)
    e = (trial["reference"] - trial["y"])[:, 0]
    assert np.count_nonzero(trial["time"] >= 1.2345) == 766  # samples 1235 .. 2000
    assert abs(got.rms_error_settled[2] / np.sqrt(np.mean(e[trial["time"] >= 0.5] ** 2)) - 1) > 1e-2


def test_with_input_limits_the_learner_counts_the_saturated_samples_as_pyilc_run(fmus, tmp_path):
    """|tau| <= 0.15 N.m, which the arm's learning reaches: the store's history has saturated_fraction, each trial's
    pyilc run's to the last bit (the share of samples at a limit as ``run.history.at_limit`` counts it, within
    1e-6 of it: the learner's ``input_at_limit``), and the errors to 1e-9."""
    config = for_law({"trials": 4, "plant": {"fmu": str(fmus[2]), "stop_time": STOP, "input_min": -0.15,
                                             "input_max": 0.15}, "law": {}}, "ocl-pd-beta")
    build = build_learner(config, tmp_path / "learner")
    expected = IlcRun(config, tmp_path / "run").run(progress=False, plots=False).history
    for _ in range(4):
        simulate(build, 2, tmp_path / "store", config)
    got = store_history(tmp_path / "store")
    assert expected.saturated_fraction.max() > 0.05
    np.testing.assert_array_equal(got.saturated_fraction, expected.saturated_fraction)
    np.testing.assert_allclose(got.rms_error, expected.rms_error, rtol=1e-9, atol=0)


def test_a_diverging_trial_is_recorded_and_stops_the_learning_as_in_pyilc_run(fmus, tmp_path):
    """divergence_bound: the trial that passes it is recorded (as pyilc run records it before it stops), the
    store says it stopped, the next simulation is refused with the reason, and the store is not exported."""
    from pyilc.errors import DivergenceError
    from pyilc.export.learner_store import export_store, read_store
    from pyilc.export.loop_files import ExportError
    config = for_law({"plant": {"fmu": str(fmus[2]), "stop_time": STOP}, "divergence_bound": 0.05, "law": {}}, "cl-pd")
    build = build_learner(config, tmp_path / "learner")
    with pytest.raises(DivergenceError) as stopped:
        IlcRun(config, tmp_path / "run").run(progress=False, plots=False)
    expected = stopped.value.result.history
    store = tmp_path / "store"
    simulate(build, 2, store, config)
    np.testing.assert_allclose(store_history(store).rms_error, expected.rms_error, rtol=1e-9)
    assert read_store(store).stopped
    messages: list[str] = []
    slave = learner_instance(build.fmus[3], "after", store, messages)
    with pytest.raises(Exception, match="ExitInitializationMode"):
        slave.exitInitializationMode()
    slave.freeInstance()
    assert any("the learning diverged at trial 0" in m for m in messages), messages
    with pytest.raises(ExportError, match="diverged at trial 0"):
        export_store(store, tmp_path / "export")


def test_each_learned_feed_forward_is_pyilcs_to_1e_12(runs, tmp_path):
    """The update itself, trial by trial: after simulation i the store's u_ff.csv (the zero-phase Q filter, the
    non-causal derivative, the lead and the angle factor, in C) is the feed-forward pyilc run applied in trial
    i + 1, to 1e-12 of its largest value; the first five trials, where the angle factor moves most."""
    version, config, build, _ = runs["ocl-pd-beta"]
    run_dir = build.ssp.parent.parent / "run"
    for i in range(5):
        simulate(build, version, tmp_path / "store", config)
        learned = np.loadtxt(tmp_path / "store" / "u_ff.csv", delimiter=",", skiprows=1)[:, 1:]
        applied = np.load(run_dir / "trials" / f"trial_{i + 1:04d}.npz")["u_ff"]
        assert np.abs(applied).max() > 0.1
        np.testing.assert_allclose(learned, applied, rtol=0, atol=1e-12 * np.abs(applied).max())


def test_a_csv_reference_is_compiled_in(fmus, tmp_path):
    """reference.kind = "csv": the learner carries the reference pyilc interpolates onto its grid; five
    simulations give pyilc run's history."""
    t = np.linspace(0.0, STOP, 21)
    csv_file = tmp_path / "reference.csv"
    np.savetxt(csv_file, np.column_stack([t, 0.8 * np.sin(np.pi * t / 2) ** 2]), delimiter=",",
               header="time,tip_angle", comments="")
    config = for_law({"trials": 5, "plant": {"fmu": str(fmus[2]), "stop_time": STOP},
                      "reference": {"kind": "csv", "file": str(csv_file)}, "law": {}}, "ocl-pd-beta")
    build = build_learner(config, tmp_path / "learner")
    expected = IlcRun(config, tmp_path / "run").run(progress=False, plots=False).history
    for _ in range(5):
        simulate(build, 2, tmp_path / "store", config)
    np.testing.assert_allclose(store_history(tmp_path / "store").rms_error, expected.rms_error, rtol=1e-9)


def test_the_learner_fmus_validate_and_name_their_variables(runs):
    _, _, build, _ = runs["ocl-pd-beta"]
    for version, path in build.fmus.items():
        assert validate_fmu(str(path)) == [], version
    from fmpy import read_model_description
    variables = {v.name: v for v in read_model_description(str(build.fmus[3])).modelVariables}
    assert variables["store"].type == "String" and variables["store"].start == "ilc_store"
    assert variables["tau"].causality == "output" and variables["tip_angle"].causality == "input"
    assert {"psi1", "phi1", "psi2", "phi2"} <= set(variables)


def test_a_simulation_that_ends_early_does_not_count(runs, tmp_path):
    version, config, build, expected = runs["cl-pd"]
    store = tmp_path / "store"
    simulate(build, version, store, config)
    before = {name: (store / name).read_bytes() for name in ("u_ff.csv", "history.csv", "learner.txt")}
    simulate(build, version, store, config, stop_after=config.plant.n_steps // 2)
    assert {name: (store / name).read_bytes() for name in before} == before
    for _ in range(2):
        simulate(build, version, store, config)
    np.testing.assert_allclose(store_history(store).rms_error, expected.rms_error[:3], rtol=1e-9)


def test_a_master_that_does_not_set_the_inputs_at_the_stop_time_gets_no_trial_counted(runs, tmp_path):
    """Without the outputs at the stop time the trial is not counted (the store stays as it was); simulating one
    step longer gives the learner that sample before the extra step, and the trial counts as pyilc's."""
    version, config, build, expected = runs["cl-pd"]
    store = tmp_path / "store"
    n = config.plant.n_steps

    def run(steps):
        Simulation([Element("learner", build.fmus[version], {"store": str(store)}),
                    Element("plant", Path(config.plant.fmu))], build.connections,
                   config.plant.step_size).run(steps, propagate_at_end=False)

    run(n)
    assert not (store / "history.csv").exists()
    run(n + 1)
    run(n + 1)
    np.testing.assert_allclose(store_history(store).rms_error, expected.rms_error[:2], rtol=1e-9)


KILLED = """
import sys
sys.path.insert(0, {examples!r})
from pathlib import Path
import fmpy_master
from fmpy_master import Element, Simulation

terminate = fmpy_master.FMU2Slave.terminate
def announced(self):
    print("terminating", flush=True)
    terminate(self)
fmpy_master.FMU2Slave.terminate = announced
Simulation([Element("learner", Path({learner!r}), {{"store": {store!r}}}), Element("plant", Path({plant!r}))],
           {connections!r}, {h!r}).run({steps})
print("done", flush=True)
"""


def test_a_simulation_killed_at_any_moment_leaves_the_store_whole(runs, tmp_path):
    """A simulation is killed (SIGKILL) at moments spread over its terminate, where the learner writes and
    commits the store: each time the store is the one before or the one after the trial, never a mixture, and
    the simulations after the kills continue pyilc's learning curve."""
    version, config, build, expected = runs["cl-pd"]
    store = tmp_path / "store"
    script = KILLED.format(examples=str(Path(__file__).parent.parent / "examples"), learner=str(build.fmus[2]),
                           store=str(store), plant=str(config.plant.fmu), connections=build.connections, h=config.plant.step_size,
                           steps=config.plant.n_steps)
    trials, kills = 0, 0
    for delay in np.linspace(0.0, 0.02, 9):
        proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "terminating"
        time.sleep(float(delay))
        os.kill(proc.pid, signal.SIGKILL)
        finished = "done" in proc.stdout.read()
        proc.wait()
        kills += not finished
        simulate(build, version, store, config)  # a whole simulation after the kill: it finds a whole store
        history = store_history(store)
        trials = len(history)
        state = (store / "learner.txt").read_text()
        assert f"trials {trials}\n" in state
        assert not (store / "pending").exists() and not (store / "commit").exists()
        np.testing.assert_allclose(history.rms_error, expected.rms_error[:trials], rtol=1e-9)
    assert kills > 0


def learner_instance(fmu: Path, name: str, store: Path, messages: list[str], parameters: dict | None = None):
    """An FMI 3 learner in initialisation mode on ``store``, its messages into ``messages``."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave
    description = read_model_description(str(fmu))
    references = {v.name: v.valueReference for v in description.modelVariables}
    slave = FMU3Slave(guid=description.instantiationToken, unzipDirectory=extract(str(fmu)),
                      modelIdentifier="IlcLearner", instanceName=name)
    slave.instantiate(loggingOn=True, logMessage=lambda env, status, category, message:
                      messages.append(message.decode()))
    slave.setString([references["store"]], [str(store)])
    for key, value in (parameters or {}).items():
        slave.setFloat64([references[key]], [value])
    slave.enterInitializationMode(startTime=0.0)
    return slave


def test_a_second_simulation_on_a_store_in_use_is_refused(runs, tmp_path):
    _, _, build, _ = runs["cl-pd"]
    messages: list[str] = []
    store = tmp_path / "store"
    first = learner_instance(build.fmus[3], "first", store, messages)
    first.exitInitializationMode()
    second = learner_instance(build.fmus[3], "second", store, messages)
    with pytest.raises(Exception, match="ExitInitializationMode"):
        second.exitInitializationMode()
    assert any("in use by another simulation" in m for m in messages), messages
    second.freeInstance()
    first.terminate()  # ends at t = 0: nothing written, the lock released
    assert any("does not count" in m for m in messages), messages
    first.freeInstance()
    third = learner_instance(build.fmus[3], "third", store, messages)
    third.exitInitializationMode()  # the store is free again
    third.freeInstance()
    assert not (store / "history.csv").exists()


def test_a_store_of_another_configuration_or_other_gains_is_refused(runs, fmus, tmp_path):
    """Each refusal is an FMI error at initialisation whose logged message says why; the store keeps its trial."""
    version, config, build, _ = runs["cl-pd"]
    store = tmp_path / "store"
    simulate(build, version, store, config)
    other = build_learner(configuration(fmus[2], "cl-pd", psi1=4.0), tmp_path / "other")
    for fmu, parameters, reason in [(other.fmus[3], {}, "learned by a learner of another configuration"),
                                    (build.fmus[3], {"psi1": 4.0}, "learned with other gains")]:
        messages: list[str] = []
        slave = learner_instance(fmu, "refused", store, messages, parameters)
        with pytest.raises(Exception, match="ExitInitializationMode"):
            slave.exitInitializationMode()
        slave.freeInstance()
        assert any(reason in m for m in messages), messages
    assert len(store_history(store)) == 1


def test_a_store_reads_as_a_run_and_exports_the_controller_of_its_next_trial(runs, tmp_path, capsys):
    """read_store gives the store's history and configuration; `pyilc export STORE` builds the controller the
    learner would apply next (its feed-forward, the feedback with the next angle factor), and that controller in
    a loop with the plant gives the learner's next simulation exactly."""
    from pyilc.cli import main
    from pyilc.export.learner_store import read_store
    version, config, build, expected = runs["ocl-pd-beta"]
    store = tmp_path / "store"
    for _ in range(4):
        simulate(build, version, store, config)
    read = read_store(store)
    assert read.trials == 4 and read.config.law.name == "ocl-pd-beta" and read.factor != 1.0
    np.testing.assert_allclose(read.history.rms_error, expected.rms_error[:4], rtol=1e-9)
    assert main(["export", str(store), "--out", str(tmp_path / "export")]) == 0
    from pyilc.export.run_export import CONTROLLER
    controller = Element(CONTROLLER, tmp_path / "export" / "fmi2" / "LearnedController.fmu")
    # the controller's variables are named as the learner's (the plant's names, flattened)
    connections = [(CONTROLLER if a == "learner" else a, av, CONTROLLER if b == "learner" else b, bv)
                   for a, av, b, bv in build.connections]
    replayed = np.array(Simulation([controller, Element("plant", Path(config.plant.fmu))], connections,
                                   config.plant.step_size).run(config.plant.n_steps,
                                                               record=("plant", config.plant.tracked[0])))
    learned = simulate(build, version, store, config)  # the learner's trial 4
    assert np.abs(learned).max() > 0.5
    np.testing.assert_allclose(replayed, learned, rtol=0, atol=1e-12)
    assert main(["learner", "--report", str(store)]) == 0 and (store / "convergence.png").exists()
    report = [line for line in capsys.readouterr().out.splitlines() if line.startswith(f"{store}: ")]
    assert len(report) == 1 and " trials of ocl-pd-beta; RMS error " in report[0], report
    assert report[0].count(" rad") == 2 and " rad (" in report[0]  # the RMS and max |e| in the tracked output's unit


def test_an_exogenous_series_is_replayed_by_the_learner(fmus, tmp_path, monkeypatch):
    """plant.exogenous_file (a load on tau_dist): the learner replays it through an output of the same name,
    connected to the plant, its first value bound as the plant's start value; five simulations give pyilc run's
    history, and without the load the arm learns another curve (it matters)."""
    import math
    stamps = np.linspace(0.0, STOP, 41)
    load = tmp_path / "load.csv"
    load.write_text("time,tau_dist\n" + "".join(f"{a!r},{0.05 + 0.05 * math.sin(2 * math.pi * a / 1.3)!r}\n"
                                                for a in stamps.tolist()))
    config = for_law({"trials": 5, "plant": {"fmu": str(fmus[2]), "stop_time": STOP, "exogenous_file": str(load)},
                      "law": {}}, "ocl-pd-beta")
    build = build_learner(config, tmp_path / "learner")
    assert ("learner", "tau_dist", "plant", "tau_dist") in build.connections
    expected = IlcRun(config, tmp_path / "run").run(progress=False, plots=False).history
    unloaded = IlcRun(for_law({**config.to_dict(), "plant": {**config.to_dict()["plant"], "exogenous_file": ""}},
                              "ocl-pd-beta"), tmp_path / "unloaded").run(progress=False, plots=False).history
    assert np.abs(unloaded.rms_error / expected.rms_error - 1).max() > 1e-3
    monkeypatch.chdir(tmp_path)
    for i in range(5):  # the system file itself: its connections and the load's first value bound on the plant
        simulation, step, stop = ssp_simulation(build.ssp, tmp_path / f"ssp{i}")
        assert next(e for e in simulation.elements if e.name == "plant").parameters == {"tau_dist": 0.05}
        simulation.run(int(round(stop / step)))
    np.testing.assert_allclose(store_history(tmp_path / "ilc_store").rms_error, expected.rms_error, rtol=1e-9)


def test_what_the_learner_cannot_run_is_refused_and_nothing_written(fmus, tmp_path):
    for config, match in [(configuration(fmus[2], "gradient"), "the learner FMU runs p, d, pd, cl-pd"),
                          (for_law({"plant": {"fmu": str(fmus[2])}, "noise_std": 1e-4, "law": {}}, "cl-pd"),
                           "noise_std")]:
        with pytest.raises(ConfigError, match=match):
            build_learner(config, tmp_path / "out")
        assert not (tmp_path / "out").exists()


def test_thirty_runs_of_the_system_in_ecos_reproduce_pyilc_run(runs, tmp_path, monkeypatch):
    """ecos loads system.ssp itself (its connections, the plant's parameters): thirty simulations, the store in
    the working directory, give pyilc's history. ecos is a Jacobi master, so the law's feedback is delayed by a
    sample (feedback_delay_samples = 1); with direct feedthrough it would not reproduce the run."""
    ecospy = import_ecospy()
    EcosSimulation = ecospy.EcosSimulation
    _, config, build, expected = runs["ocl-pd-beta-delayed"]
    monkeypatch.chdir(tmp_path)
    for _ in range(TRIALS):
        sim = EcosSimulation(step_size=config.plant.step_size, ssp_path=str(build.ssp))
        sim.init()
        sim.step_until(config.plant.stop_time)
        sim.terminate()
        sim.free()
    got = store_history(tmp_path / "ilc_store")
    assert list(got.trial) == list(range(TRIALS))
    np.testing.assert_allclose(got.rms_error, expected.rms_error, rtol=1e-9, atol=0)


def test_libcosim_running_the_osp_file_a_step_past_the_stop_time_reproduces_pyilc_run(fmus, tmp_path, monkeypatch):
    """libcosim (FMI 2, Jacobi) loads osp/ itself. It does not set the learner's inputs after its last step, so a
    simulation that ends at the stop time does not count (the learner logs why and how to fix it); one step past
    it gives the learner the last sample, and ten such simulations give pyilc run's history (feedback delayed by a
    sample, as a Jacobi master needs)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.WARNING)
    config = configuration(fmus[2], "ocl-pd-beta", feedback_delay_samples=1)
    config.trials = 10
    build = build_learner(config, tmp_path / "learner")
    expected = IlcRun(config, tmp_path / "run").run(progress=False, plots=False).history
    monkeypatch.chdir(tmp_path)

    def simulate_libcosim(steps):
        execution = CosimExecution.from_osp_config_file(str(build.osp.parent))
        for _ in range(steps):
            assert execution.step()
        del execution  # terminates and frees the FMUs

    simulate_libcosim(config.plant.n_steps)
    assert not (tmp_path / "ilc_store" / "history.csv").exists()
    for _ in range(10):
        simulate_libcosim(config.plant.n_steps + 1)
    np.testing.assert_allclose(store_history(tmp_path / "ilc_store").rms_error, expected.rms_error, rtol=1e-9)


@pytest.mark.skipif(omsimulator() is None, reason="OMSimulator is not installed: set OMSIMULATOR to its program "
                                                   "or put it on PATH")
def test_thirty_runs_of_the_system_in_omsimulator_reproduce_pyilc_run(runs, tmp_path):
    """`OMSimulator --stopTime=T system.ssp`, thirty times in one working directory: its ilc_store holds pyilc's
    history. (OMSimulator's command line sets its own stop time, 1 s by default, over the system's.)"""
    _, config, build, expected = runs["ocl-pd-beta"]
    for _ in range(TRIALS):
        proc = subprocess.run([omsimulator(), f"--stopTime={STOP:g}", str(build.ssp)], capture_output=True, text=True,
                              cwd=tmp_path, timeout=300)
        assert proc.returncode == 0 and "0 errors" in proc.stdout + proc.stderr, proc.stdout + proc.stderr
    got = store_history(tmp_path / "ilc_store")
    np.testing.assert_allclose(got.rms_error, expected.rms_error, rtol=1e-9, atol=0)
    assert list(csv.reader((tmp_path / "ilc_store" / "u_ff.csv").open()))[0] == ["time", "tau"]


def test_a_reset_learner_runs_the_next_trial_in_the_same_instance(runs, tmp_path):
    """fmi3Reset between simulations (a master that keeps its instances): the reset gives back the store's lock
    and the next initialisation reads the store again, so two simulations of one pair of instances are trials 0
    and 1, as pyilc run's."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave
    version, config, build, expected = runs["cl-pd"]
    arm = Path(config.plant.fmu).parent.parent / "fmi3" / "FlexibleArm.fmu"
    slaves, refs = {}, {}
    for name, path in (("learner", build.fmus[3]), ("plant", arm)):
        md = read_model_description(str(path))
        refs[name] = {v.name: v.valueReference for v in md.modelVariables}
        slaves[name] = FMU3Slave(guid=md.instantiationToken, unzipDirectory=extract(str(path)),
                                 modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        slaves[name].instantiate()
    learner, plant = slaves["learner"], slaves["plant"]
    ours, arms = refs["learner"], refs["plant"]
    for trial in range(2):
        learner.setString([ours["store"]], [str(tmp_path / "store")])
        for slave in (learner, plant):
            slave.enterInitializationMode(startTime=0.0)
            slave.exitInitializationMode()
        for k in range(config.plant.n_steps + 1):
            learner.setFloat64([ours["tip_angle"]], plant.getFloat64([arms["tip_angle"]]))
            if k == config.plant.n_steps:
                break  # the outputs at the stop time are set: the trial is whole
            plant.setFloat64([arms["tau"]], learner.getFloat64([ours["tau"]]))
            for slave in (plant, learner):
                slave.doStep(currentCommunicationPoint=k * config.plant.step_size,
                             communicationStepSize=config.plant.step_size)
        for slave in (learner, plant):
            slave.terminate()
            slave.reset()
    for slave in (learner, plant):
        slave.freeInstance()
    np.testing.assert_allclose(store_history(tmp_path / "store").rms_error, expected.rms_error[:2], rtol=1e-9)


def test_the_store_parameter_is_checked_and_fmu_states_are_not_offered(runs, tmp_path):
    """The String parameter reads back as set; an empty one is refused at initialisation with a logged reason; an
    FMU with a String variable declares no FMU states and refuses a get with a logged message."""
    from fmpy import read_model_description
    _, _, build, _ = runs["cl-pd"]
    description = read_model_description(str(build.fmus[3]))
    assert description.coSimulation.canGetAndSetFMUstate is False
    messages: list[str] = []
    slave = learner_instance(build.fmus[3], "strings", tmp_path / "a store", messages)
    store_vr = next(v.valueReference for v in description.modelVariables if v.name == "store")
    assert slave.getString([store_vr]) == [str(tmp_path / "a store")]
    with pytest.raises(Exception):
        slave.getFMUState()
    assert any("offers no FMU states" in m for m in messages), messages
    slave.setString([store_vr], [""])
    with pytest.raises(Exception, match="ExitInitializationMode"):
        slave.exitInitializationMode()
    assert any("store = '' must name a folder" in m for m in messages), messages
    slave.freeInstance()
