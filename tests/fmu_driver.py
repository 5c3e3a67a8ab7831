"""A plain fmpy driver for the tests: open an FMU, set parameters, step it
with a given torque sequence and record the outputs."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from ctypes import byref

from fmpy import fmi2
from fmpy.fmi2 import FMU2Slave
from fmpy.logging import addLoggerProxy
from fmpy.fmi3 import FMU3Slave

OUTPUTS = ("tip_angle", "hub_angle", "hub_speed", "tip_deflection")


class Driver:
    """One extracted FMU; ``instance()`` makes slaves of it."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.unzipdir = extract(str(path))
        self.md = read_model_description(self.unzipdir)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.version = 2 if self.md.fmiVersion == "2.0" else 3

    def close(self) -> None:
        shutil.rmtree(self.unzipdir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def instance(self, name: str = "arm", messages: list | None = None):
        """A new, instantiated slave. With ``messages`` given, every log
        message of the FMU is appended to it as ``(status, text)``."""
        common = dict(unzipDirectory=self.unzipdir, modelIdentifier=self.md.coSimulation.modelIdentifier,
                      instanceName=name)
        if self.version == 2:
            slave = FMU2Slave(guid=self.md.guid, **common)
            callbacks = None
            if messages is not None:
                def log2(env, instance_name, status, category, text):
                    messages.append((status, text.decode()))
                callbacks = fmi2.fmi2CallbackFunctions()
                callbacks.logger = fmi2.fmi2CallbackLoggerTYPE(log2)
                callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
                callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
                addLoggerProxy(byref(callbacks))
            slave.instantiate(callbacks=callbacks)
            slave._test_callbacks = callbacks  # keep alive
        else:
            slave = FMU3Slave(guid=self.md.guid, **common)
            if messages is not None:
                def log3(env, status, category, text):
                    messages.append((status, text.decode()))
                slave.instantiate(logMessage=log3)
            else:
                slave.instantiate(logMessage=lambda *args: None)
        return slave

    def set(self, slave, **values) -> None:
        for name, value in values.items():
            if self.types[name] in ("Integer", "Int32"):
                (slave.setInteger if self.version == 2 else slave.setInt32)([self.vr[name]], [int(value)])
            else:
                (slave.setReal if self.version == 2 else slave.setFloat64)([self.vr[name]], [float(value)])

    def get(self, slave, *names) -> list[float]:
        getter = slave.getReal if self.version == 2 else slave.getFloat64
        return list(getter([self.vr[n] for n in names]))

    def initialize(self, slave, start_time: float = 0.0, **parameters) -> None:
        if self.version == 2:
            slave.setupExperiment(startTime=start_time)
            self.set(slave, **parameters)
            slave.enterInitializationMode()
            slave.exitInitializationMode()
        else:
            self.set(slave, **parameters)
            slave.enterInitializationMode(startTime=start_time)
            slave.exitInitializationMode()

    def run(self, slave, times: np.ndarray, torque: np.ndarray) -> dict[str, np.ndarray]:
        """Step from times[0] with torque[k] held over [times[k], times[k+1]);
        outputs at every time point (the first one before any step)."""
        vr_in = [self.vr["tau"]]
        vr_out = [self.vr[n] for n in OUTPUTS]
        setter = slave.setReal if self.version == 2 else slave.setFloat64
        getter = slave.getReal if self.version == 2 else slave.getFloat64
        rows = [getter(vr_out)]
        for k in range(len(times) - 1):
            setter(vr_in, [float(torque[k])])
            slave.doStep(currentCommunicationPoint=float(times[k]),
                         communicationStepSize=float(times[k + 1] - times[k]))
            rows.append(getter(vr_out))
        data = np.array(rows)
        return {name: data[:, i] for i, name in enumerate(OUTPUTS)}

    def simulate(self, times, torque, **parameters) -> dict[str, np.ndarray]:
        """A whole run in a fresh instance."""
        slave = self.instance()
        try:
            self.initialize(slave, float(times[0]), **parameters)
            return self.run(slave, np.asarray(times), np.asarray(torque))
        finally:
            slave.terminate()
            slave.freeInstance()


def torque_pulse(times: np.ndarray, start: float = 0.1, width: float = 0.2, amplitude: float = 1.0) -> np.ndarray:
    """Torque held on each step: ``amplitude`` N.m on [start, start + width)."""
    t = np.asarray(times)
    return np.where((t >= start - 1e-12) & (t < start + width - 1e-12), amplitude, 0.0)



def libcosim_outputs(fmu: Path, input_name: str, inputs: np.ndarray, output_name: str,
                     parameters: dict[str, float] | None = None) -> np.ndarray:
    """Steps an FMI 2 FMU alone in libcosim at 1 ms (whole nanoseconds),
    ``inputs[k]`` set through an override manipulator before step k; the
    last-value observer reads ``output_name`` after each step, so sample k is
    the output at t_(k+1). ``parameters`` are set as initial values."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    vr = {v.name: v.valueReference for v in read_model_description(str(fmu)).modelVariables}
    execution = CosimExecution.from_step_size(step_size=1_000_000)
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="model"))
    for name, value in (parameters or {}).items():
        execution.real_initial_value(index, vr[name], float(value))
    override = CosimManipulator.create_override()
    execution.add_manipulator(override)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    out = []
    for value in inputs:
        override.slave_real_values(index, [vr[input_name]], [float(value)])
        assert execution.step()
        out.append(observer.last_real_values(index, [vr[output_name]])[0])
    assert execution.status().current_time == len(inputs) * 1_000_000
    return np.array(out)
