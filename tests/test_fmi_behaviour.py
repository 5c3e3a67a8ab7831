"""FMI behaviour that importers and the ILC master rely on."""

from __future__ import annotations

import re
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from fmu_build.compiler import fmi_headers_dir
from fmu_driver import OUTPUTS, Driver, torque_pulse

TIMES = np.round(np.arange(0, 801) * 1e-3, 12)
TORQUE = torque_pulse(TIMES, 0.05, 0.1, 2.0)


def run_outputs(d: Driver, slave, times, torque) -> np.ndarray:
    result = d.run(slave, times, torque)
    return np.column_stack([result[n] for n in OUTPUTS])


def test_reset_gives_the_same_trial_again(fmu):
    with Driver(fmu) as d:
        slave = d.instance()
        d.initialize(slave, m_tip=0.3)
        first = run_outputs(d, slave, TIMES, TORQUE)
        slave.reset()
        d.initialize(slave, m_tip=0.3)
        second = run_outputs(d, slave, TIMES, TORQUE)
        slave.freeInstance()
    np.testing.assert_array_equal(first, second)


def test_reset_restores_start_values(fmu):
    with Driver(fmu) as d:
        slave = d.instance()
        d.initialize(slave, L=0.7)
        slave.reset()
        d.initialize(slave)
        assert d.get(slave, "L") == [0.48]
        slave.freeInstance()


def test_fmu_state_restore_continues_identically(fmu):
    with Driver(fmu) as d:
        slave = d.instance()
        d.initialize(slave)
        half = len(TIMES) // 2
        d.run(slave, TIMES[: half + 1], TORQUE[: half + 1])
        state = slave.getFMUState() if d.version == 3 else slave.getFMUstate()
        tail_1 = run_outputs(d, slave, TIMES[half:], TORQUE[half:])
        (slave.setFMUState if d.version == 3 else slave.setFMUstate)(state)
        tail_2 = run_outputs(d, slave, TIMES[half:], TORQUE[half:])
        (slave.freeFMUState if d.version == 3 else slave.freeFMUstate)(state)
        slave.freeInstance()
    np.testing.assert_array_equal(tail_1, tail_2)


@pytest.mark.parametrize("parameters", [dict(J_tip=0.05), dict(J_tip=0.05, hub_coulomb=0.05, tau_max=0.4)],
                         ids=["linear", "friction-and-limit"])
def test_serialized_state_into_a_fresh_instance_continues_identically(fmu, parameters):
    with Driver(fmu) as d:
        a = d.instance("a")
        d.initialize(a, **parameters)
        half = len(TIMES) // 2
        d.run(a, TIMES[: half + 1], TORQUE[: half + 1])
        if d.version == 2:
            state = a.getFMUstate()
            blob = a.serializeFMUstate(state)
            a.freeFMUstate(state)
        else:
            state = a.getFMUState()
            blob = a.serializeFMUState(state)
            a.freeFMUState(state)
        expected = run_outputs(d, a, TIMES[half:], TORQUE[half:])
        a.freeInstance()

        b = d.instance("b")  # fresh: never initialised
        if d.version == 2:
            state = b.deSerializeFMUstate(blob)
            b.setFMUstate(state)
            b.freeFMUstate(state)
        else:
            state = b.deserializeFMUState(blob)
            b.setFMUState(state)
            b.freeFMUState(state)
        assert d.get(b, *parameters) == list(parameters.values())
        got = run_outputs(d, b, TIMES[half:], TORQUE[half:])
        b.freeInstance()
    np.testing.assert_array_equal(expected, got)


def test_interleaved_instances_equal_solo_runs(fmu):
    params = [dict(), dict(m_tip=0.4, n_modes=5), dict(E=2.1e11, zeta=0.05)]
    torques = [TORQUE, 0.5 * np.sin(7 * TIMES), -TORQUE]
    with Driver(fmu) as d:
        solo = []
        for p, u in zip(params, torques):
            slave = _fresh(d, p)
            solo.append(run_outputs(d, slave, TIMES, u))
            slave.freeInstance()
        slaves = [_fresh(d, p) for p in params]
        rows = [[d.get(s, *OUTPUTS)] for s in slaves]
        for k in range(len(TIMES) - 1):
            for i, s in enumerate(slaves):
                d.set(s, tau=torques[i][k])
                s.doStep(currentCommunicationPoint=TIMES[k], communicationStepSize=TIMES[k + 1] - TIMES[k])
                rows[i].append(d.get(s, *OUTPUTS))
        for s in slaves:
            s.freeInstance()
    for i in range(len(params)):
        np.testing.assert_array_equal(np.array(rows[i]), solo[i])


def _fresh(d: Driver, params: dict):
    slave = d.instance()
    d.initialize(slave, **params)
    return slave


def test_accumulated_floating_point_time_is_accepted(fmu):
    """Importers add up the step: 20000 steps of 1 ms give 20.00000000000146."""
    with Driver(fmu) as d:
        slave = d.instance()
        d.initialize(slave)
        t = 0.0
        for _ in range(20000):
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3)
            t += 1e-3
        assert t != 20.0
        slave.freeInstance()


def test_model_description_units_ranges_experiment(fmu):
    md = read_model_description(str(fmu))
    variables = {v.name: v for v in md.modelVariables}
    defined = {u.name for u in md.unitDefinitions}
    expected_units = {"tau": "N.m", "tau_dist": "N.m", "tip_angle": "rad", "hub_angle": "rad",
                      "hub_speed": "rad/s", "tip_deflection": "m", "L": "m", "d": "m", "rho_l": "kg/m",
                      "E": "Pa", "J_hub": "kg.m2", "m_tip": "kg", "J_tip": "kg.m2", "zeta": "1",
                      "b_hub": "N.m.s/rad"}
    for name, unit in expected_units.items():
        assert variables[name].unit == unit, name
    for v in md.modelVariables:
        if v.unit:
            assert v.unit in defined, v.name
    for name in ("L", "d", "rho_l", "E", "J_hub", "m_tip", "J_tip", "zeta", "b_hub", "n_modes"):
        assert variables[name].min is not None and variables[name].max is not None, name
    assert float(variables["L"].min) > 0 and float(variables["E"].min) > 0
    assert variables["n_modes"].min == "1" and variables["n_modes"].max == "8"
    ex = md.defaultExperiment
    assert (float(ex.startTime), float(ex.stopTime), float(ex.stepSize)) == (0.0, 6.0, 0.001)
    assert {o.variable.name for o in md.outputs} == set(OUTPUTS)
    assert [c.name for c in md.logCategories] == ["logEvents", "logStatusWarning", "logStatusError", "logCalls"]


def test_token_in_xml_is_the_one_compiled_in(fmu):
    md = read_model_description(str(fmu))
    with zipfile.ZipFile(fmu) as zf:
        binary = next(zf.read(n) for n in zf.namelist() if n.endswith(".so"))
    assert md.guid.encode() in binary


def test_wrong_token_is_refused_with_a_message(fmu):
    with Driver(fmu) as d:
        d.md.guid = "{00000000-0000-0000-0000-000000000000}"
        messages = []
        with pytest.raises(Exception):
            d.instance(messages=messages)
    assert any("does not match" in m for _, m in messages)


def test_documentation_has_the_equations(fmu):
    with zipfile.ZipFile(fmu) as zf:
        html = zf.read("documentation/index.html").decode()
    for needle in ("tip_angle", "Euler-Bernoulli", "exp(A h)", "J_hub", "n_modes", "f_free"):
        assert needle in html, needle


def _exported_symbols(fmu) -> set[str]:
    with zipfile.ZipFile(fmu) as zf, __import__("tempfile").TemporaryDirectory() as tmp:
        name = next(n for n in zf.namelist() if n.endswith(".so"))
        path = zf.extract(name, tmp)
        out = subprocess.run(["nm", "-D", "--defined-only", path], capture_output=True, text=True, check=True)
    return {line.split()[-1] for line in out.stdout.splitlines() if " T " in line}


def _standard_functions(version: int) -> set[str]:
    header = (fmi_headers_dir() / f"fmi{version}Functions.h").read_text()
    names = set(re.findall(rf"^\s*FMI{version}_Export\s+fmi{version}(\w+)TYPE", header, re.M))
    return {f"fmi{version}{n}" for n in names}


def test_every_function_of_the_standard_is_exported_and_nothing_else(fmu):
    version = 2 if "fmi2" in fmu.parent.name else 3
    standard = _standard_functions(version)
    assert len(standard) == (44 if version == 2 else 75)
    assert _exported_symbols(fmu) == standard


def test_debug_logging_categories(fmu):
    with Driver(fmu) as d:
        messages = []
        slave = d.instance(messages=messages)
        slave.setDebugLogging(True, ["logEvents"])
        d.initialize(slave)
        assert any("initialized at t = 0" in m for _, m in messages), messages
        with pytest.raises(Exception):
            slave.setDebugLogging(True, ["logNoSuchThing"])
        assert any("unknown log category 'logNoSuchThing'" in m for _, m in messages)
        slave.freeInstance()


def _instance_with_resources(d: Driver, location: bytes | None):
    """A slave instantiated with ``location`` as the resource URI (FMI 2) or
    resource path (FMI 3), which fmpy otherwise fixes."""
    from ctypes import byref

    from fmpy import fmi2, fmi3
    common = dict(guid=d.md.guid, unzipDirectory=d.unzipdir, modelIdentifier=d.md.coSimulation.modelIdentifier,
                  instanceName="resources")
    if d.version == 2:
        slave = fmi2.FMU2Slave(**common)
        slave.callbacks = fmi2.defaultCallbacks
        slave.component = slave.fmi2Instantiate(b"resources", fmi2.fmi2CoSimulation, d.md.guid.encode(), location,
                                                byref(slave.callbacks), fmi2.fmi2False, fmi2.fmi2False)
    else:
        slave = fmi3.FMU3Slave(**common)
        slave.logMessage = fmi3.fmi3LogMessageCallback(lambda *args: None)
        slave.intermediateUpdate = fmi3.fmi3IntermediateUpdateCallback()
        slave.component = slave.fmi3InstantiateCoSimulation(
            b"resources", d.md.guid.encode(), location, False, False, False, False, (fmi3.fmi3ValueReference * 0)(),
            0, fmi3.fmi3InstanceEnvironment(), slave.logMessage, slave.intermediateUpdate)
    assert slave.component, f"instantiation with resource location {location!r} failed"
    return slave


def test_any_resource_location_form_is_accepted(fmu):
    """The FMU needs no resources: a URI (FMI 2) or path (FMI 3) with or
    without the trailing separator, or none at all, gives the same run."""
    times = np.arange(0, 0.5, 1e-3)
    torque = torque_pulse(times)
    with Driver(fmu) as d:
        base = (Path(d.unzipdir) / "resources").as_uri() if d.version == 2 else str(Path(d.unzipdir) / "resources")
        expected = run_outputs(d, _fresh(d, {}), times, torque)
        for location in (base.encode(), (base + "/").encode(), None):
            slave = _instance_with_resources(d, location)
            d.initialize(slave)
            np.testing.assert_array_equal(run_outputs(d, slave, times, torque), expected)
            slave.terminate()
            slave.freeInstance()
