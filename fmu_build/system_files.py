"""System files for tools that compose FMUs: an SSP archive (SSP 1.0) and an
OSP system structure (libcosim) of any components and connections
(``write_system_ssp``, ``write_system_osp``), and the ones the build ships:
the arm and the PD controller in a loop, Table 1 as the arm's parameters."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from .flexible_arm import FLEXIBLE_ARM
from .model_description import _number
from .model_spec import ModelSpec
from .packaging import write_fmu
from .variables import Causality

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
OMS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
"""OpenModelica's OMSimulator reads a system's type only from its vendor
annotation (seen with OMSimulator itself): without it, ``[NewSystem]
internal error``. Vendor annotations are legal SSP 1.0."""

SYSTEM = "FlexibleArmPD"
ARM, CONTROLLER = "arm", "controller"
CONNECTIONS = ((CONTROLLER, "tau", ARM, "tau"), (ARM, "tip_angle", CONTROLLER, "angle"))
"""(from element, from variable, to element, to variable): the PD loop."""


@dataclass
class Component:
    """An FMU in a system: its element name, file and the connectors the
    system uses, (variable name, ``"input"`` or ``"output"``), and the
    parameter values the system sets on it (an int is an Integer)."""

    name: str
    fmu: Path
    connectors: list[tuple[str, str]]
    parameters: dict[str, float | int] = field(default_factory=dict)


def table1_parameters(spec: ModelSpec = FLEXIBLE_ARM) -> dict[str, float | int]:
    """The arm's physical parameters at their defaults (Table 1, E = 70 GPa)."""
    return {v.name: v.start for v in spec.variables if v.causality is Causality.PARAMETER}


def connectors_of(spec: ModelSpec, names: list[str]) -> list[tuple[str, str]]:
    """(name, kind) of ``spec``'s variables ``names``."""
    variables = {v.name: v for v in spec.variables}
    return [(n, "input" if variables[n].causality is Causality.INPUT else "output") for n in names]


def _component(parent, component: Component) -> None:
    element = etree.SubElement(parent, f"{{{SSD}}}Component", name=component.name,
                               source=f"resources/{Path(component.fmu).name}", type="application/x-fmu-sharedlibrary")
    connectors = etree.SubElement(element, f"{{{SSD}}}Connectors")
    for name, kind in component.connectors:
        connector = etree.SubElement(connectors, f"{{{SSD}}}Connector", name=name, kind=kind)
        etree.SubElement(connector, f"{{{SSC}}}Real")


def parameter_values(components: list[Component], name: str) -> bytes:
    """An SSV parameter set of every component's parameters, named
    ``component.parameter``."""
    root = etree.Element(f"{{{SSV}}}ParameterSet", nsmap={"ssv": SSV}, version="1.0", name=name)
    params = etree.SubElement(root, f"{{{SSV}}}Parameters")
    for component in components:
        for parameter, value in component.parameters.items():
            p = etree.SubElement(params, f"{{{SSV}}}Parameter", name=f"{component.name}.{parameter}")
            kind = "Integer" if isinstance(value, int) else "Real"
            etree.SubElement(p, f"{{{SSV}}}{kind}", value=_number(value))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def system_structure(system_name: str, components: list[Component], connections, stop_time: float,
                     step_size: float, parameter_file: str | None) -> bytes:
    """``SystemStructure.ssd``: the components, the connections (from
    element, from variable, to element, to variable), the parameter set
    and OMSimulator's annotation (a fixed-step master at ``step_size``)."""
    root = etree.Element(f"{{{SSD}}}SystemStructureDescription", nsmap={"ssd": SSD, "ssc": SSC, "ssv": SSV},
                         version="1.0", name=system_name)
    system = etree.SubElement(root, f"{{{SSD}}}System", name=system_name)
    if parameter_file is not None:
        bindings = etree.SubElement(system, f"{{{SSD}}}ParameterBindings")
        etree.SubElement(bindings, f"{{{SSD}}}ParameterBinding", source=f"resources/{parameter_file}")
    elements = etree.SubElement(system, f"{{{SSD}}}Elements")
    for component in components:
        _component(elements, component)
    connection_list = etree.SubElement(system, f"{{{SSD}}}Connections")
    for a, av, b, bv in connections:
        etree.SubElement(connection_list, f"{{{SSD}}}Connection", startElement=a, startConnector=av,
                         endElement=b, endConnector=bv)
    annotation = etree.SubElement(etree.SubElement(system, f"{{{SSD}}}Annotations"), f"{{{SSC}}}Annotation",
                                  type="org.openmodelica")
    information = etree.SubElement(etree.SubElement(annotation, f"{{{OMS}}}Annotations", nsmap={"oms": OMS}),
                                   f"{{{OMS}}}SimulationInformation")
    etree.SubElement(information, f"{{{OMS}}}FixedStepMaster", description="oms-ma",
                     stepSize=_number(step_size), absoluteTolerance="1e-4", relativeTolerance="1e-4")
    etree.SubElement(root, f"{{{SSD}}}DefaultExperiment", startTime="0", stopTime=_number(stop_time))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def write_system_ssp(output: Path, system_name: str, components: list[Component], connections,
                     stop_time: float, step_size: float, parameter_set: str = "Parameters") -> Path:
    """``output`` (.ssp): the components' FMUs, the SSD and, when any
    component has parameter values, the SSV ``resources/<parameter_set>.ssv``."""
    has_parameters = any(c.parameters for c in components)
    files = {"SystemStructure.ssd": system_structure(system_name, components, connections, stop_time, step_size,
                                                     f"{parameter_set}.ssv" if has_parameters else None)}
    for component in components:
        files[f"resources/{Path(component.fmu).name}"] = Path(component.fmu).read_bytes()
    if has_parameters:
        files[f"resources/{parameter_set}.ssv"] = parameter_values(components, parameter_set)
    write_fmu(files, Path(output))
    return Path(output)


def write_system_osp(folder: Path, components: list[Component], connections, step_size: float) -> Path:
    """``folder/OspSystemStructure.xml`` (libcosim's fixed-step algorithm)
    with copies of the components' FMUs and their parameter values as
    initial values."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    root = etree.Element(f"{{{OSP}}}OspSystemStructure", nsmap={None: OSP}, version="0.1")
    etree.SubElement(root, f"{{{OSP}}}StartTime").text = "0.0"
    etree.SubElement(root, f"{{{OSP}}}BaseStepSize").text = _number(step_size)
    etree.SubElement(root, f"{{{OSP}}}Algorithm").text = "fixedStep"
    simulators = etree.SubElement(root, f"{{{OSP}}}Simulators")
    for component in components:
        shutil.copyfile(component.fmu, folder / Path(component.fmu).name)
        simulator = etree.SubElement(simulators, f"{{{OSP}}}Simulator", name=component.name,
                                     source=Path(component.fmu).name)
        if component.parameters:
            initial = etree.SubElement(simulator, f"{{{OSP}}}InitialValues")
            for name, value in component.parameters.items():
                iv = etree.SubElement(initial, f"{{{OSP}}}InitialValue", variable=name)
                etree.SubElement(iv, f"{{{OSP}}}{'Integer' if isinstance(value, int) else 'Real'}",
                                 value=_number(value))
    connection_list = etree.SubElement(root, f"{{{OSP}}}Connections")
    for a, av, b, bv in connections:
        vc = etree.SubElement(connection_list, f"{{{OSP}}}VariableConnection")
        etree.SubElement(vc, f"{{{OSP}}}Variable", simulator=a, name=av)
        etree.SubElement(vc, f"{{{OSP}}}Variable", simulator=b, name=bv)
    path = folder / "OspSystemStructure.xml"
    path.write_bytes(etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8"))
    return path


def arm_loop(arm_fmu: Path, controller_fmu: Path, controller: ModelSpec) -> list[Component]:
    """The arm with Table 1 and the PD controller, as the two components of the PD loop."""
    return [Component(ARM, Path(arm_fmu), connectors_of(FLEXIBLE_ARM, ["tau", "tip_angle"]), table1_parameters()),
            Component(CONTROLLER, Path(controller_fmu), connectors_of(controller, ["angle", "tau"]))]


def write_ssp(output: Path, arm_fmu: Path, controller_fmu: Path, controller: ModelSpec) -> Path:
    """``output`` (.ssp): the arm and the PD controller (FMI 2) in a loop, Table 1 as an SSV."""
    experiment = FLEXIBLE_ARM.default_experiment
    return write_system_ssp(output, SYSTEM, arm_loop(arm_fmu, controller_fmu, controller), CONNECTIONS,
                            experiment.stop_time, experiment.step_size, "Table1")


def write_osp(folder: Path, arm_fmu: Path, controller_fmu: Path, controller: ModelSpec) -> Path:
    """``folder/OspSystemStructure.xml`` for the same loop, with copies of the two FMUs."""
    return write_system_osp(folder, arm_loop(arm_fmu, controller_fmu, controller), CONNECTIONS,
                            FLEXIBLE_ARM.default_experiment.step_size)
