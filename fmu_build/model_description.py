"""``modelDescription.xml`` (FMI 2.0 and FMI 3.0) and the FMI 3
``buildDescription.xml``, generated with lxml from a :class:`ModelSpec`."""

from __future__ import annotations

from lxml import etree

from . import __version__
from .model_spec import ModelSpec
from .variables import Causality, Unit, Variable

TIME_VALUE_REFERENCE = 0
"""Value reference of the independent variable ``time`` (the engine answers
a get of it with the instance's time)."""
SECOND = Unit("s", {"s": 1})

LOG_CATEGORIES = (
    ("logEvents", "initialisation and other events"),
    ("logStatusWarning", "warnings"),
    ("logStatusError", "errors: rejected calls and values, always on"),
    ("logCalls", "FMI calls (with debug logging on)"),
)


def _number(value: float | int) -> str:
    """Shortest text that reads back to the same number."""
    if isinstance(value, int):
        return str(value)
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def _root(spec: ModelSpec, fmi_version: str, token_attribute: str, token: str) -> etree._Element:
    return etree.Element("fmiModelDescription", {
        "fmiVersion": fmi_version,
        "modelName": spec.model_identifier,
        token_attribute: token,
        "description": spec.description,
        "version": spec.version,
        "generationTool": f"fmu_build {__version__}",
        "variableNamingConvention": "structured",
    })


def _unit_definitions(spec: ModelSpec, parent: etree._Element) -> None:
    units = etree.SubElement(parent, "UnitDefinitions")
    for unit in sorted(set(spec.units()) | {SECOND}, key=lambda u: u.name):
        u = etree.SubElement(units, "Unit", name=unit.name)
        etree.SubElement(u, "BaseUnit", {k: str(v) for k, v in unit.exponents.items()})


def _log_categories(parent: etree._Element) -> None:
    categories = etree.SubElement(parent, "LogCategories")
    for name, description in LOG_CATEGORIES:
        etree.SubElement(categories, "Category", name=name, description=description)


def _default_experiment(spec: ModelSpec, parent: etree._Element) -> None:
    ex = spec.default_experiment
    etree.SubElement(parent, "DefaultExperiment", startTime=_number(ex.start_time),
                     stopTime=_number(ex.stop_time), stepSize=_number(ex.step_size))


def _value_attributes(v: Variable) -> dict[str, str]:
    attributes = {}
    if isinstance(v.start, str):  # FMI 2 writes it as an attribute; FMI 3 as a <Start> element
        return {"start": v.start}
    if v.start is not None:
        attributes["start"] = _number(v.start)
    if v.unit is not None:
        attributes["unit"] = v.unit.name
    if v.min is not None:
        attributes["min"] = _number(v.min)
    if v.max is not None:
        attributes["max"] = _number(v.max)
    return attributes


def _common_attributes(spec: ModelSpec, v: Variable) -> dict[str, str]:
    attributes = {"name": v.name, "valueReference": str(spec.value_reference(v)),
                  "description": v.description, "causality": v.causality.value,
                  "variability": v.variability.value}
    return attributes


_TIME_ATTRIBUTES = {"name": "time", "valueReference": str(TIME_VALUE_REFERENCE),
                    "description": "simulation time", "causality": "independent",
                    "variability": "continuous"}


def _initial_unknowns(spec: ModelSpec) -> list[Variable]:
    return [v for v in spec.ordered() if v.causality in (Causality.OUTPUT, Causality.CALCULATED_PARAMETER)]


def fmi2_model_description(spec: ModelSpec, token: str, source_files: list[str]) -> bytes:
    """FMI 2.0 Co-Simulation model description.

    Parameters
    ----------
    spec : ModelSpec
    token : str
        The guid compiled into the binary.
    source_files : list[str]
        C files (relative to ``sources/``) to compile for a rebuild.
    """
    root = _root(spec, "2.0", "guid", token)
    root.set("numberOfEventIndicators", "0")
    cs = etree.SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.model_identifier,
        "canHandleVariableCommunicationStepSize": "true",
        "canGetAndSetFMUstate": str(spec.can_get_state).lower(),
        "canSerializeFMUstate": str(spec.can_get_state).lower(),
        "canNotUseMemoryManagementFunctions": "true",
    })
    files = etree.SubElement(cs, "SourceFiles")
    for name in source_files:
        etree.SubElement(files, "File", name=name)
    _unit_definitions(spec, root)
    _log_categories(root)
    _default_experiment(spec, root)

    # no explicit "time": FMI 2 makes it implicit, and FMI Library (libcosim)
    # rejects an independent variable without a start value
    variables = etree.SubElement(root, "ModelVariables")
    index = {}
    for i, v in enumerate(spec.ordered(), start=1):
        sv = etree.SubElement(variables, "ScalarVariable", _common_attributes(spec, v))
        etree.SubElement(sv, v.type.fmi2, _value_attributes(v))
        index[v.name] = i

    structure = etree.SubElement(root, "ModelStructure")
    outputs = etree.SubElement(structure, "Outputs")
    for v in spec.outputs():
        depends = spec.feedthrough.get(v.name, ())
        etree.SubElement(outputs, "Unknown", index=str(index[v.name]),
                         dependencies=" ".join(str(index[name]) for name in depends))
    initial = etree.SubElement(structure, "InitialUnknowns")
    for v in _initial_unknowns(spec):
        etree.SubElement(initial, "Unknown", index=str(index[v.name]))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def fmi3_model_description(spec: ModelSpec, token: str) -> bytes:
    """FMI 3.0 Co-Simulation model description (sources are listed in
    ``sources/buildDescription.xml``, see :func:`fmi3_build_description`)."""
    root = _root(spec, "3.0", "instantiationToken", token)
    etree.SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.model_identifier,
        "canHandleVariableCommunicationStepSize": "true",
        "canGetAndSetFMUState": str(spec.can_get_state).lower(),
        "canSerializeFMUState": str(spec.can_get_state).lower(),
        "hasEventMode": "false",
    })
    _unit_definitions(spec, root)
    _log_categories(root)
    _default_experiment(spec, root)

    variables = etree.SubElement(root, "ModelVariables")
    etree.SubElement(variables, "Float64", _TIME_ATTRIBUTES, unit=SECOND.name)
    for v in spec.ordered():
        attributes = _common_attributes(spec, v)
        values = _value_attributes(v)
        if isinstance(v.start, str):
            element = etree.SubElement(variables, v.type.fmi3, attributes)
            etree.SubElement(element, "Start", value=values["start"])
            continue
        attributes.update(values)
        etree.SubElement(variables, v.type.fmi3, attributes)

    structure = etree.SubElement(root, "ModelStructure")
    references = spec.value_references()
    for v in spec.outputs():
        depends = spec.feedthrough.get(v.name, ())
        etree.SubElement(structure, "Output", valueReference=str(spec.value_reference(v)),
                         dependencies=" ".join(str(references[name]) for name in depends))
    for v in _initial_unknowns(spec):
        etree.SubElement(structure, "InitialUnknown", valueReference=str(spec.value_reference(v)))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def fmi3_build_description(spec: ModelSpec, source_files: list[str]) -> bytes:
    """``sources/buildDescription.xml`` for FMI 3.0."""
    root = etree.Element("fmiBuildDescription", fmiVersion="3.0")
    config = etree.SubElement(root, "BuildConfiguration", modelIdentifier=spec.model_identifier)
    file_set = etree.SubElement(config, "SourceFileSet", language="C99")
    for name in source_files:
        etree.SubElement(file_set, "SourceFile", name=name)
    etree.SubElement(config, "Library", name="m")
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")
