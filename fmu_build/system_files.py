"""System files for tools that compose FMUs: an SSP archive (SSP 1.0) and an
OSP system structure (libcosim), both connecting the arm to the PD
controller in a loop, with Table 1 as the arm's parameter set."""

from __future__ import annotations

import shutil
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
annotation (``shared/design.md`` section 5): without it, ``[NewSystem]
internal error``. Vendor annotations are legal SSP 1.0."""

SYSTEM = "FlexibleArmPD"
ARM, CONTROLLER = "arm", "controller"
CONNECTIONS = ((CONTROLLER, "tau", ARM, "tau"), (ARM, "tip_angle", CONTROLLER, "angle"))
"""(from element, from variable, to element, to variable): the PD loop."""


def table1_parameters(spec: ModelSpec = FLEXIBLE_ARM) -> dict[str, float | int]:
    """The arm's physical parameters at their defaults (Table 1, E = 70 GPa)."""
    return {v.name: v.start for v in spec.variables if v.causality is Causality.PARAMETER}


def _component(parent, name: str, source: str, spec: ModelSpec, names: list[str]) -> None:
    component = etree.SubElement(parent, f"{{{SSD}}}Component", name=name, source=source,
                                 type="application/x-fmu-sharedlibrary")
    connectors = etree.SubElement(component, f"{{{SSD}}}Connectors")
    variables = {v.name: v for v in spec.variables}
    for n in names:
        kind = "input" if variables[n].causality is Causality.INPUT else "output"
        connector = etree.SubElement(connectors, f"{{{SSD}}}Connector", name=n, kind=kind)
        etree.SubElement(connector, f"{{{SSC}}}Real")


def parameter_values(parameters: dict[str, float | int], prefix: str) -> bytes:
    """An SSV parameter set; names are ``prefix.name``."""
    root = etree.Element(f"{{{SSV}}}ParameterSet", nsmap={"ssv": SSV}, version="1.0", name="Table1")
    params = etree.SubElement(root, f"{{{SSV}}}Parameters")
    for name, value in parameters.items():
        p = etree.SubElement(params, f"{{{SSV}}}Parameter", name=f"{prefix}.{name}")
        kind = "Integer" if isinstance(value, int) else "Real"
        etree.SubElement(p, f"{{{SSV}}}{kind}", value=_number(value))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def system_structure(arm: ModelSpec, controller: ModelSpec, stop_time: float, step_size: float) -> bytes:
    """``SystemStructure.ssd``: both components, the loop, the parameter set,
    and OMSimulator's annotation (a fixed-step master at ``step_size``)."""
    root = etree.Element(f"{{{SSD}}}SystemStructureDescription", nsmap={"ssd": SSD, "ssc": SSC, "ssv": SSV},
                         version="1.0", name=SYSTEM)
    system = etree.SubElement(root, f"{{{SSD}}}System", name=SYSTEM)
    bindings = etree.SubElement(system, f"{{{SSD}}}ParameterBindings")
    etree.SubElement(bindings, f"{{{SSD}}}ParameterBinding", source="resources/Table1.ssv")
    elements = etree.SubElement(system, f"{{{SSD}}}Elements")
    _component(elements, ARM, f"resources/{arm.model_identifier}.fmu", arm, ["tau", "tip_angle"])
    _component(elements, CONTROLLER, f"resources/{controller.model_identifier}.fmu", controller, ["angle", "tau"])
    connections = etree.SubElement(system, f"{{{SSD}}}Connections")
    for a, av, b, bv in CONNECTIONS:
        etree.SubElement(connections, f"{{{SSD}}}Connection", startElement=a, startConnector=av,
                         endElement=b, endConnector=bv)
    annotation = etree.SubElement(etree.SubElement(system, f"{{{SSD}}}Annotations"), f"{{{SSC}}}Annotation",
                                  type="org.openmodelica")
    information = etree.SubElement(etree.SubElement(annotation, f"{{{OMS}}}Annotations", nsmap={"oms": OMS}),
                                   f"{{{OMS}}}SimulationInformation")
    etree.SubElement(information, f"{{{OMS}}}FixedStepMaster", description="oms-ma",
                     stepSize=_number(step_size), absoluteTolerance="1e-4", relativeTolerance="1e-4")
    etree.SubElement(root, f"{{{SSD}}}DefaultExperiment", startTime="0", stopTime=_number(stop_time))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def write_ssp(output: Path, arm_fmu: Path, controller_fmu: Path, controller: ModelSpec) -> Path:
    """``output`` (.ssp): the two FMI 2 FMUs, the SSD and Table 1 as an SSV."""
    files = {
        "SystemStructure.ssd": system_structure(FLEXIBLE_ARM, controller, FLEXIBLE_ARM.default_experiment.stop_time,
                                                FLEXIBLE_ARM.default_experiment.step_size),
        f"resources/{FLEXIBLE_ARM.model_identifier}.fmu": Path(arm_fmu).read_bytes(),
        f"resources/{controller.model_identifier}.fmu": Path(controller_fmu).read_bytes(),
        "resources/Table1.ssv": parameter_values(table1_parameters(), ARM),
    }
    write_fmu(files, Path(output))
    return Path(output)


def write_osp(folder: Path, arm_fmu: Path, controller_fmu: Path, controller: ModelSpec) -> Path:
    """``folder/OspSystemStructure.xml`` with copies of the two FMUs."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(arm_fmu, folder / f"{FLEXIBLE_ARM.model_identifier}.fmu")
    shutil.copyfile(controller_fmu, folder / f"{controller.model_identifier}.fmu")
    root = etree.Element(f"{{{OSP}}}OspSystemStructure", nsmap={None: OSP}, version="0.1")
    etree.SubElement(root, f"{{{OSP}}}StartTime").text = "0.0"
    etree.SubElement(root, f"{{{OSP}}}BaseStepSize").text = _number(FLEXIBLE_ARM.default_experiment.step_size)
    etree.SubElement(root, f"{{{OSP}}}Algorithm").text = "fixedStep"
    simulators = etree.SubElement(root, f"{{{OSP}}}Simulators")
    arm = etree.SubElement(simulators, f"{{{OSP}}}Simulator", name=ARM, source=f"{FLEXIBLE_ARM.model_identifier}.fmu")
    initial = etree.SubElement(arm, f"{{{OSP}}}InitialValues")
    for name, value in table1_parameters().items():
        iv = etree.SubElement(initial, f"{{{OSP}}}InitialValue", variable=name)
        etree.SubElement(iv, f"{{{OSP}}}{'Integer' if isinstance(value, int) else 'Real'}", value=_number(value))
    etree.SubElement(simulators, f"{{{OSP}}}Simulator", name=CONTROLLER, source=f"{controller.model_identifier}.fmu")
    connections = etree.SubElement(root, f"{{{OSP}}}Connections")
    for a, av, b, bv in CONNECTIONS:
        vc = etree.SubElement(connections, f"{{{OSP}}}VariableConnection")
        etree.SubElement(vc, f"{{{OSP}}}Variable", simulator=a, name=av)
        etree.SubElement(vc, f"{{{OSP}}}Variable", simulator=b, name=bv)
    path = folder / "OspSystemStructure.xml"
    path.write_bytes(etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8"))
    return path
