"""``pyilc export``: the learned controller as FMUs, replayed with the run's
plant by other masters: a Gauss-Seidel loop over the two FMUs (direct
feedthrough), libcosim and fmpy's SSP master (Jacobi, one sample of delay);
its model structure, behaviour past the horizon, refusals."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssv
from fmpy.validation import validate_fmu
from lxml import etree

from conftest import import_ecospy
from pyilc.experiment.config import for_law
from pyilc.export.run_export import ExportError, export_run
from pyilc.run.runner import IlcRun

H, STOP = 1e-3, 2.0
STEPS = int(round(STOP / H))


class Slave:
    """An FMU stepped by hand: ``get``/``set`` by name."""

    def __init__(self, path: Path, name: str, parameters: dict | None = None, step: float = H):
        self.h = step
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmi3 = md.fmiVersion.startswith("3")
        common = dict(unzipDirectory=extract(str(path)), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        if self.fmi3:
            self.fmu = FMU3Slave(guid=md.guid, **common)
            self.fmu.instantiate()
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu = FMU2Slave(guid=md.guid, **common)
            self.fmu.instantiate()
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        for key, value in (parameters or {}).items():
            self.set(key, value)
        self.fmu.exitInitializationMode()

    def get(self, name: str) -> float:
        return (self.fmu.getFloat64 if self.fmi3 else self.fmu.getReal)([self.vr[name]])[0]

    def set(self, name: str, value: float) -> None:
        (self.fmu.setFloat64 if self.fmi3 else self.fmu.setReal)([self.vr[name]], [float(value)])

    def step(self, k: int) -> None:
        self.fmu.doStep(k * self.h, self.h)


def gauss_seidel(plant: Slave, controller: Slave, drives, measures, steps: int = STEPS, zero_first=False):
    """Each step: the plant's outputs into the controller, its commands into the plant, then both step
    (the order a master takes from the controller's dependencies). ``zero_first``: the plant gets 0 in the
    first step, as fmpy's SSP master gives it (its connections start at 0)."""
    outputs = [[plant.get(name) for name in measures]]
    for k in range(steps):
        for name in measures:
            controller.set(name, plant.get(name))
        for name in drives:
            plant.set(name, 0.0 if zero_first and k == 0 else controller.get(name))
        plant.step(k)
        controller.step(k)
        outputs.append([plant.get(name) for name in measures])
    return np.array(outputs)


def learned_run(folder: Path, fmu: Path, law: str = "ocl-pd-beta", **settings) -> tuple[dict, np.ndarray]:
    data = {"trials": 5, "plant": {"fmu": str(fmu), "stop_time": STOP, "parameters": {"m_tip": 0.2}}, "law": settings}
    config = for_law(data, law)
    result = IlcRun(config, folder).run(progress=False)
    final = np.load(folder / "trials" / f"trial_{result.metrics[-1].trial:04d}.npz")
    return data, final["y"]


@pytest.fixture(scope="module")
def direct(tmp_path_factory, fmus):
    """The default law, feedback on the measurement of the same instant, exported."""
    folder = tmp_path_factory.mktemp("direct")
    _, y = learned_run(folder / "run", fmus[2])
    return export_run(folder / "run"), y


@pytest.fixture(scope="module")
def delayed(tmp_path_factory, fmus):
    """The default law with one sample of feedback delay, exported."""
    folder = tmp_path_factory.mktemp("delayed")
    _, y = learned_run(folder / "run", fmus[2], feedback_delay_samples=1)
    return export_run(folder / "run"), y


@pytest.mark.parametrize("version", [2, 3])
def test_a_gauss_seidel_loop_over_the_two_fmus_replays_the_run(fmus, direct, version):
    export, y = direct
    plant = Slave(fmus[version], "plant", {"m_tip": 0.2})
    controller = Slave(export.fmus[version], "controller")
    tip = gauss_seidel(plant, controller, ["tau"], ["tip_angle"])[:, 0]
    np.testing.assert_allclose(tip, y[:, 0], rtol=0, atol=1e-9)


def test_the_controller_declares_its_direct_feedthrough_and_the_delayed_one_none(direct, delayed):
    for export, expected in ((direct[0], True), (delayed[0], False)):
        for version, path in export.fmus.items():
            with zipfile.ZipFile(path) as z:
                root = etree.fromstring(z.read("modelDescription.xml"))
            if version == 2:
                names = [v.get("name") for v in root.find("ModelVariables")]
                dependencies = {names[int(u.get("index")) - 1]: u.get("dependencies")
                                for u in root.find("ModelStructure/Outputs")}
                measured = str(names.index("tip_angle") + 1)
            else:
                by_reference = {v.get("valueReference"): v.get("name") for v in root.find("ModelVariables")}
                dependencies = {by_reference[o.get("valueReference")]: o.get("dependencies")
                                for o in root.findall("ModelStructure/Output")}
                measured = next(r for r, n in by_reference.items() if n == "tip_angle")
            assert dependencies["tau"] == (measured if expected else ""), (version, dependencies)
            assert dependencies["tip_angle_reference"] == ""
            assert validate_fmu(str(path)) == [], path  # fmpy's validation is clean
            with zipfile.ZipFile(path) as z:
                names = z.namelist()
            assert {"sources/controller.c", "sources/learned_tables.h", "documentation/index.html"} <= set(names)
            assert (version == 3) == ("sources/buildDescription.xml" in names)


def test_libcosim_replays_the_delayed_run(fmus, delayed):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    export, y = delayed
    execution = CosimExecution.from_osp_config_file(str(export.osp.parent))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    plant = execution.slave_index_from_instance_name("plant")
    vr = {v.name: v.valueReference for v in read_model_description(str(fmus[2])).modelVariables}
    tips = []
    for _ in range(STEPS):
        assert execution.step()
        tips.append(observer.last_real_values(plant, [vr["tip_angle"]])[0])
    np.testing.assert_allclose(tips, y[1:, 0], rtol=0, atol=1e-9)  # its observer reads after each step


def fmpy_ssp(export) -> np.ndarray:
    """fmpy's SSP master on the exported system, with the run's parameters (fmpy applies an SSV only when
    given one); its row at t holds the values after the step from t, i.e. at t + h."""
    parameters = read_ssv(str(export.ssp), resource="resources/RunParameters.ssv")
    result = simulate_ssp(str(export.ssp), stop_time=STOP, step_size=H, parameter_set=parameters)
    return result["plant.tip_angle"]


def test_fmpy_replays_a_delayed_run_whose_first_command_is_zero(fmus, tmp_path):
    """cl-pd without a Q filter keeps the first sample of its feed-forward at 0 (delay 1: no feedback at
    t_0), so the one thing fmpy's master does differently, 0 on every connection in the first step, does
    not show: its rows equal the run one step later."""
    _, y = learned_run(tmp_path / "run", fmus[2], "cl-pd", feedback_delay_samples=1, q_cutoff_hz=0.0)
    export = export_run(tmp_path / "run")
    tip = fmpy_ssp(export)
    np.testing.assert_allclose(tip[:-1], y[1:len(tip), 0], rtol=0, atol=1e-9)


def test_fmpy_differs_only_by_its_zero_first_command(fmus, delayed):
    """With a learned first command ff[0] != 0 fmpy's master applies 0 over the first step instead; the same
    loop with that one change reproduces it exactly, and the run is a few 1e-4 rad away."""
    export, y = delayed
    tip = fmpy_ssp(export)
    plant = Slave(fmus[2], "plant", {"m_tip": 0.2})
    controller = Slave(export.fmus[2], "controller")
    zero_first = gauss_seidel(plant, controller, ["tau"], ["tip_angle"], zero_first=True)[:, 0]
    np.testing.assert_allclose(tip[:-1], zero_first[1:len(tip)], rtol=0, atol=1e-12)
    assert 1e-5 < np.abs(tip[:-1] - y[1:len(tip), 0]).max() < 1e-2


def test_past_the_horizon_the_tables_hold_and_a_wrong_step_is_an_fmi_error(direct):
    export, _ = direct
    table = None
    controller = Slave(export.fmus[2], "controller")
    for k in range(STEPS + 5):
        controller.set("tip_angle", 0.0)
        if k >= STEPS:  # the reference and the feed-forward stay at their last samples
            assert controller.get("tip_angle_reference") == pytest.approx(np.sin(np.pi * STOP / 3.0), rel=1e-12)
        if k > STEPS:  # from the second sample past the end the error, and so the command, no longer change
            value = controller.get("tau")
            table = value if table is None else table
            assert value == table
        controller.step(k)
    other = Slave(export.fmus[2], "other")
    from fmpy.fmi1 import FMICallException
    with pytest.raises(FMICallException):
        other.fmu.doStep(0.0, 2 * H)
    sliver = Slave(export.fmus[2], "sliver")  # a master's accumulated time ends a run with a step of 1e-13 s
    sliver.set("tip_angle", 0.1)
    before = sliver.get("tau")
    sliver.fmu.doStep(0.0, 1e-13)
    assert sliver.get("tau") == before
    sliver.fmu.doStep(1e-13, H)  # the next sample follows as if the sliver had not been
    sliver.set("tip_angle", 0.1)
    plain = Slave(export.fmus[2], "plain")
    plain.set("tip_angle", 0.1)
    plain.fmu.doStep(0.0, H)
    plain.set("tip_angle", 0.1)
    assert sliver.get("tau") == plain.get("tau")


def test_a_mimo_run_on_a_plant_that_is_not_ours_exports_and_replays(foreign_fmus, tmp_path):
    plant_fmu = foreign_fmus["tanks"]
    inputs, outputs = ["q1", "q2"], ["h1", "h2"]
    data = {"trials": 4, "plant": {"fmu": str(plant_fmu), "inputs": inputs, "outputs": outputs, "record": [],
                                   "disturbance": "", "step_size": 0.01, "stop_time": 4.0},
            "reference": {"kind": "smooth-sine", "amplitude": [0.1, 0.05], "period": [4.0, 2.0]},
            "law": {"psi1": [[2.0, 0.0], [0.5, 1.0]], "phi1": [[0.1, 0.0], [0.0, 0.1]], "psi2": [[1.0, 0.0], [0.0, 1.0]],
                    "phi2": 0.0, "lead_samples": 1, "q_cutoff_hz": 0.0}}
    result = IlcRun(for_law(data, "ocl-pd"), tmp_path / "run").run(progress=False)
    y = np.load(tmp_path / "run" / "trials" / f"trial_{result.metrics[-1].trial:04d}.npz")["y"]
    export = export_run(tmp_path / "run", tmp_path / "out")
    assert sorted(export.connections) == sorted([("controller", "q1", "plant", "q1"), ("controller", "q2", "plant", "q2"),
                                                 ("plant", "h1", "controller", "h1"), ("plant", "h2", "controller", "h2")])
    plant = Slave(plant_fmu, "plant", step=0.01)
    controller = Slave(export.fmus[2], "controller", step=0.01)
    assert controller.get("psi_q2_h1") == 0.5  # the gains are parameters, named input by output
    levels = gauss_seidel(plant, controller, inputs, outputs, steps=400)
    np.testing.assert_allclose(levels, y, rtol=0, atol=1e-9)


def test_what_cannot_be_exported_is_refused_and_nothing_is_written(fmus, tmp_path):
    with pytest.raises(ExportError, match="is not a run folder: it has no config.toml"):
        export_run(tmp_path / "nothing")
    learned_run(tmp_path / "run", fmus[2])
    trial = sorted((tmp_path / "run" / "trials").glob("*.npz"))[-1]
    z = dict(np.load(trial))
    del z["u_ff"]
    np.savez(trial, **z)
    with pytest.raises(ExportError, match="has no feed-forward \\(u_ff\\): it was written by an older pyilc"):
        export_run(tmp_path / "run")
    assert not (tmp_path / "run" / "export").exists()


def test_the_cli_exports_and_says_which_master_replays_it(fmus, tmp_path):
    learned_run(tmp_path / "run", fmus[2], feedback_delay_samples=1)
    proc = subprocess.run([sys.executable, "-m", "pyilc", "export", str(tmp_path / "run"), "--out", str(tmp_path / "x")],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "Jacobi masters" in proc.stdout
    assert (tmp_path / "x" / "fmi2" / "LearnedController.fmu").exists()
    assert (tmp_path / "x" / "fmi3" / "LearnedController.fmu").exists()
    assert (tmp_path / "x" / "osp" / "OspSystemStructure.xml").exists()
    proc = subprocess.run([sys.executable, "-m", "pyilc", "export", str(tmp_path / "none")], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 2 and "no config.toml" in proc.stderr


def test_ecos_replays_the_delayed_run(fmus, delayed):
    """ecos steps every model and then copies the connections (Jacobi), after passing the initial outputs
    on: the delayed export replays exactly; the direct-feedthrough one would see every measurement one step
    late (measured: 0.077 rad off)."""
    ecospy = import_ecospy()
    EcosSimulation, EcosSimulationStructure = ecospy.EcosSimulation, ecospy.EcosSimulationStructure
    export, y = delayed
    structure = EcosSimulationStructure()
    structure.add_model("plant", str(fmus[2]))
    structure.add_model("controller", str(export.fmus[2]))
    for a, av, b, bv in export.connections:
        structure.make_real_connection(f"{a}::{av}", f"{b}::{bv}")
    structure.add_parameter_set("run", {"plant::m_tip": 0.2})
    sim = EcosSimulation(structure=structure, step_size=H)
    sim.init(parameter_set="run")
    tip = [sim.get_real("plant::tip_angle")]
    for _ in range(STEPS):
        sim.step()
        tip.append(sim.get_real("plant::tip_angle"))
    sim.terminate()
    sim.free()
    np.testing.assert_allclose(tip, y[:, 0], rtol=0, atol=1e-9)


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_manipulation_toolbox_checks_the_controller(direct, version):
    fmutool = Path(sys.executable).parent / "fmutool"
    proc = subprocess.run([str(fmutool), "-input", str(direct[0].fmus[version]), "-check"], capture_output=True,
                          text=True, timeout=300)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "No semantic error" in log, log


def test_a_law_without_feedback_exports_a_controller_without_inputs(fmus, tmp_path):
    _, y = learned_run(tmp_path / "run", fmus[2], "pd")
    export = export_run(tmp_path / "run")
    assert export.connections == [("controller", "tau", "plant", "tau")]
    assert not [v for v in read_model_description(str(export.fmus[3])).modelVariables if v.causality == "input"]
    plant = Slave(fmus[3], "plant", {"m_tip": 0.2})
    controller = Slave(export.fmus[3], "controller")
    tip = [plant.get("tip_angle")]
    for k in range(STEPS):  # nothing measured: the controller plays its feed-forward
        plant.set("tau", controller.get("tau"))
        plant.step(k)
        controller.step(k)
        tip.append(plant.get("tip_angle"))
    np.testing.assert_allclose(tip, y[:, 0], rtol=0, atol=1e-9)


def omsimulator() -> str | None:
    """OMSimulator's program: $OMSIMULATOR, else on PATH (None when it is absent)."""
    return os.environ.get("OMSIMULATOR") or shutil.which("OMSimulator")


@pytest.mark.skipif(omsimulator() is None, reason="OMSimulator is not installed: set OMSIMULATOR to its program "
                                                   "or put it on PATH")
def test_omsimulator_replays_the_exported_system(direct, tmp_path):
    """OMSimulator opens system.ssp (its vendor annotation: a fixed-step master that orders the loop by the
    controller's declared feedthrough) and replays the run's final trial."""
    export, y = direct
    result = tmp_path / "result.csv"
    proc = subprocess.run([omsimulator(), str(export.ssp), f"--stopTime={STOP}", f"--resultFile={result}"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0 and "0 errors" in proc.stdout + proc.stderr, proc.stdout + proc.stderr
    with result.open() as f:
        rows = list(csv.DictReader(f))
    tip = next(name for name in rows[0] if name.endswith(".plant.tip_angle"))
    last_at = {round(float(r["time"]), 9): float(r[tip]) for r in rows}  # a time repeats at an event: its last row
    replayed = np.array([last_at[round(k * H, 9)] for k in range(STEPS + 1)])
    assert np.abs(y[:, 0]).max() > 0.5
    np.testing.assert_allclose(replayed, y[:, 0], rtol=0, atol=1e-9)


def test_a_run_under_an_exogenous_load_exports_a_controller_that_replays_the_load(fmus, tmp_path):
    """The run's plant.exogenous_file (a load on tau_dist) becomes an output of the controller, connected to the
    plant: a Gauss-Seidel loop over the two FMUs, the load included, replays the run's final trial; without it
    connected the replay departs (the load matters)."""
    import math
    stamps = np.linspace(0.0, STOP, 41)
    load = tmp_path / "load.csv"
    load.write_text("time,tau_dist\n" + "".join(f"{a!r},{0.02 * math.sin(2 * math.pi * a / 1.3)!r}\n"
                                                for a in stamps.tolist()))
    data = {"trials": 4, "plant": {"fmu": str(fmus[2]), "stop_time": STOP, "exogenous_file": str(load)}, "law": {}}
    result = IlcRun(for_law(data, "ocl-pd-beta"), tmp_path / "run").run(progress=False)
    y = np.load(tmp_path / "run" / "trials" / f"trial_{result.metrics[-1].trial:04d}.npz")["y"]
    export = export_run(tmp_path / "run")
    assert ("controller", "tau_dist", "plant", "tau_dist") in export.connections
    assert any("replayed by the controller" in note for note in export.notes)
    tip = gauss_seidel(Slave(fmus[2], "plant"), Slave(export.fmus[2], "controller"), ["tau", "tau_dist"],
                       ["tip_angle"])[:, 0]
    np.testing.assert_allclose(tip, y[:, 0], rtol=0, atol=1e-9)
    unloaded = gauss_seidel(Slave(fmus[2], "plant2"), Slave(export.fmus[2], "controller2"), ["tau"],
                            ["tip_angle"])[:, 0]
    assert np.abs(unloaded - y[:, 0]).max() > 1e-3
