"""A co-simulation master of our own for the tests: any FMUs connected output
to input, stepped at a fixed communication step by fmpy, Gauss-Seidel (each
FMU's inputs set from the outputs the earlier FMUs have at the same time
point, in the order given) or Jacobi (every FMU steps on the outputs all had
at the start of the step). After the last step the connections are
propagated once more, as OMSimulator does, so that an FMU sees the outputs
at the stop time before it terminates."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


@dataclass
class Element:
    """An FMU in the system, its parameter values (str for a String) and the
    error a step or terminate must not return."""

    name: str
    fmu: Path
    parameters: dict[str, float | str] = field(default_factory=dict)


class Simulation:
    """One simulation of ``elements`` from 0 to ``steps`` h."""

    def __init__(self, elements: list[Element], connections: list[tuple[str, str, str, str]], step_size: float):
        self.elements, self.connections, self.h = elements, connections, step_size
        self.slaves, self.references, self._dirs = {}, {}, []
        for element in elements:
            description = read_model_description(str(element.fmu))
            unzipdir = extract(str(element.fmu))
            self._dirs.append(unzipdir)
            version = description.fmiVersion
            cls = FMU3Slave if version.startswith("3") else FMU2Slave
            identifier = description.coSimulation.modelIdentifier
            token = description.guid if version.startswith("2") else description.instantiationToken
            slave = cls(guid=token, unzipDirectory=unzipdir, modelIdentifier=identifier, instanceName=element.name)
            self.slaves[element.name] = slave
            self.references[element.name] = {v.name: (v.valueReference, v.type) for v in description.modelVariables}

    def _get(self, name: str, variable: str) -> float:
        vr, _ = self.references[name][variable]
        return self.slaves[name].getFloat64([vr])[0] if isinstance(self.slaves[name], FMU3Slave) \
            else self.slaves[name].getReal([vr])[0]

    def _set(self, name: str, variable: str, value) -> None:
        vr, kind = self.references[name][variable]
        slave = self.slaves[name]
        if kind == "String":
            slave.setString([vr], [value])
        elif isinstance(slave, FMU3Slave):
            slave.setFloat64([vr], [value])
        else:
            slave.setReal([vr], [value])

    def _propagate(self, order: list[str]) -> None:
        for target in order:
            for a, av, b, bv in self.connections:
                if b == target:
                    self._set(b, bv, self._get(a, av))

    def run(self, steps: int, jacobi: bool = False, stop_after: int | None = None) -> None:
        """Simulate ``steps`` steps (or stop after ``stop_after``: a
        simulation that ends early), then terminate and free every FMU."""
        order = [e.name for e in self.elements]
        try:
            for element in self.elements:
                slave = self.slaves[element.name]
                slave.instantiate()
                if isinstance(slave, FMU3Slave):
                    for variable, value in element.parameters.items():
                        self._set(element.name, variable, value)
                    slave.enterInitializationMode(startTime=0.0)
                else:
                    slave.setupExperiment(startTime=0.0)
                    for variable, value in element.parameters.items():
                        self._set(element.name, variable, value)
                    slave.enterInitializationMode()
                slave.exitInitializationMode()
            self._propagate(order)
            for k in range(steps if stop_after is None else stop_after):
                if jacobi:
                    outputs = [(b, bv, self._get(a, av)) for a, av, b, bv in self.connections]
                    for b, bv, value in outputs:
                        self._set(b, bv, value)
                for name in order:
                    self.slaves[name].doStep(currentCommunicationPoint=k * self.h, communicationStepSize=self.h)
                if not jacobi:
                    self._propagate(order)
            if jacobi:
                self._propagate(order)
            for name in order:
                self.slaves[name].terminate()
        finally:
            for name in order:
                try:
                    self.slaves[name].freeInstance()
                except Exception:
                    pass
            for unzipdir in self._dirs:
                shutil.rmtree(unzipdir, ignore_errors=True)
