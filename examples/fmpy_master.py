"""A small co-simulation master over fmpy: the FMUs of an SSP system (or any
FMUs connected output to input) stepped at a fixed communication step,
Gauss-Seidel (each FMU's inputs set from the outputs the others have at the
same time point, in an order where an output with direct feedthrough is
read after the inputs it depends on are set) or Jacobi (every FMU steps on
the outputs all had at the start of the step). After the last step the
connections are propagated once more, as OMSimulator does, so that an FMU
sees the outputs at the stop time before it terminates: what pyilc's
learner FMU needs (fmpy's own ``simulate_ssp`` hands an FMU the outputs the
others computed in the same step, and does not do this).

Usage, thirty trials of a learner (``pyilc learner --out learner``), the
store in the working directory::

    python examples/fmpy_master.py learner/system.ssp --times 30

The tests run the learner and the exported controller through ``Simulation``.
"""

from __future__ import annotations

import argparse
import shutil
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.ssp.ssd import read_ssd
from lxml import etree


@dataclass
class Element:
    """An FMU in the system and its parameter values (str for a String)."""

    name: str
    fmu: Path
    parameters: dict[str, float | str] = field(default_factory=dict)


class Simulation:
    """One simulation of ``elements`` from 0 to ``steps`` h."""

    def __init__(self, elements: list[Element], connections: list[tuple[str, str, str, str]], step_size: float):
        self.connections, self.h = connections, step_size
        self.slaves, self.references, self._dirs, feedthrough = {}, {}, [], {}
        for element in elements:
            description = read_model_description(str(element.fmu))
            feedthrough[element.name] = {u.variable.name for u in description.outputs if u.dependencies}
            unzipdir = extract(str(element.fmu))
            self._dirs.append(unzipdir)
            version = description.fmiVersion
            cls = FMU3Slave if version.startswith("3") else FMU2Slave
            identifier = description.coSimulation.modelIdentifier
            token = description.guid if version.startswith("2") else description.instantiationToken
            slave = cls(guid=token, unzipDirectory=unzipdir, modelIdentifier=identifier, instanceName=element.name)
            self.slaves[element.name] = slave
            self.references[element.name] = {v.name: (v.valueReference, v.type) for v in description.modelVariables}
        self.elements = _propagation_order(elements, connections, feedthrough)

    def _get(self, name: str, variable: str) -> float:
        vr, _ = self.references[name][variable]
        return self.slaves[name].getFloat64([vr])[0] if isinstance(self.slaves[name], FMU3Slave) \
            else self.slaves[name].getReal([vr])[0]

    def _set(self, name: str, variable: str, value) -> None:
        vr, kind = self.references[name][variable]
        slave = self.slaves[name]
        if kind == "String":
            slave.setString([vr], [value])
        elif kind in ("Integer", "Int32"):
            (slave.setInt32 if isinstance(slave, FMU3Slave) else slave.setInteger)([vr], [int(value)])
        elif isinstance(slave, FMU3Slave):
            slave.setFloat64([vr], [value])
        else:
            slave.setReal([vr], [value])

    def _propagate(self, order: list[str]) -> None:
        for target in order:
            for a, av, b, bv in self.connections:
                if b == target:
                    self._set(b, bv, self._get(a, av))

    def run(self, steps: int, jacobi: bool = False, stop_after: int | None = None,
            record: tuple[str, str] | None = None, propagate_at_end: bool = True) -> list[float]:
        """Simulate ``steps`` steps (or stop after ``stop_after``: a
        simulation that ends early), then terminate and free every FMU;
        returns the values of ``record`` (element, variable) at every
        communication point (none without it). Without
        ``propagate_at_end`` the inputs are not set after the last step (as
        masters that set them only before a step do)."""
        order = [e.name for e in self.elements]
        recorded: list[float] = []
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
            if record:
                recorded.append(self._get(*record))
            for k in range(steps if stop_after is None else stop_after):
                if jacobi:
                    outputs = [(b, bv, self._get(a, av)) for a, av, b, bv in self.connections]
                    for b, bv, value in outputs:
                        self._set(b, bv, value)
                for name in order:
                    self.slaves[name].doStep(currentCommunicationPoint=k * self.h, communicationStepSize=self.h)
                last = k == (steps if stop_after is None else stop_after) - 1
                if not jacobi and (propagate_at_end or not last):
                    self._propagate(order)
                if record:
                    recorded.append(self._get(*record))
            if jacobi and propagate_at_end:
                self._propagate(order)
            for name in order:
                self.slaves[name].terminate()
            return recorded
        finally:
            for name in order:
                try:
                    self.slaves[name].freeInstance()
                except Exception:
                    pass
            for unzipdir in self._dirs:
                shutil.rmtree(unzipdir, ignore_errors=True)


def _propagation_order(elements: list[Element], connections, feedthrough: dict[str, set[str]]) -> list[Element]:
    """The elements in an order where each one's inputs are set after every
    element whose direct-feedthrough outputs feed it has had its own inputs
    set (a ValueError for an algebraic loop)."""
    after = {e.name: {a for a, av, b, _ in connections if b == e.name and av in feedthrough[a] and a != b}
             for e in elements}
    order: list[Element] = []
    while len(order) < len(elements):
        ready = [e for e in elements if e not in order and after[e.name] <= {o.name for o in order}]
        if not ready:
            raise ValueError("the connections make an algebraic loop through outputs with direct feedthrough")
        order.append(ready[0])
    return order


def ssp_simulation(ssp: Path, work_dir: Path) -> tuple[Simulation, float, float]:
    """The ``Simulation`` of an SSP file's system (its components, connections
    and the parameter values of its SSV files), with its step size and stop
    time from OMSimulator's annotation and the default experiment; the FMUs
    are extracted into ``work_dir``."""
    ssd = read_ssd(str(ssp))
    with zipfile.ZipFile(ssp) as archive:
        archive.extractall(work_dir)
        tree = etree.fromstring(archive.read("SystemStructure.ssd"))
    parameters: dict[str, dict[str, float]] = {}
    for ssv in sorted(work_dir.glob("resources/*.ssv")):
        for p in etree.parse(str(ssv)).getroot().iter("{*}Parameter"):
            element, _, name = p.get("name").partition(".")
            value = next(iter(p))
            parameters.setdefault(element, {})[name] = (int(value.get("value")) if value.tag.endswith("Integer")
                                                        else float(value.get("value")))
    step = float(next(tree.iter("{*}FixedStepMaster")).get("stepSize"))
    stop = float(next(tree.iter("{*}DefaultExperiment")).get("stopTime"))
    elements = [Element(c.name, work_dir / c.source, parameters.get(c.name, {})) for c in ssd.system.elements]
    connections = [(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections]
    return Simulation(elements, connections, step), step, stop


def main() -> None:
    parser = argparse.ArgumentParser(description="Simulate an SSP system with fmpy, Gauss-Seidel, repeatedly.")
    parser.add_argument("ssp", type=Path, help="the system (e.g. learner/system.ssp)")
    parser.add_argument("--times", type=int, default=1, help="simulations to run one after the other (default 1)")
    parser.add_argument("--jacobi", action="store_true", help="Jacobi instead of Gauss-Seidel")
    args = parser.parse_args()
    import tempfile
    for i in range(args.times):
        with tempfile.TemporaryDirectory(prefix="fmpy_master_") as tmp:
            simulation, step, stop = ssp_simulation(args.ssp, Path(tmp))
            simulation.run(int(round(stop / step)), jacobi=args.jacobi)
        print(f"simulation {i + 1} of {args.times}: 0 to {stop:g} s at {step:g} s")


if __name__ == "__main__":
    main()
