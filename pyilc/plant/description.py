"""The FMU's description, read once: the file checked as an FMU pyilc can
open (its model identifiers plain file names, before anything is
extracted or loaded), fmpy's parse of its modelDescription.xml cached by
the XML's hash, what it declares of a variable (``parameter_info``,
``variable_facts``, the one unit lookup ``declared_unit``), and the names
a plant's options give checked against it (``bind_variables``: each
exists with the right causality, type and size, and how a trial reads and
writes them). Nothing here instantiates an FMU."""

from __future__ import annotations

import hashlib
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from ..errors import PlantError
from .channels import Access, array_size, channel, is_array, sized_variables, start_values
from .options import PlantOptions


def check_size(name: str, dimensions: list[int], value, key: str) -> None:
    """A PlantError unless ``value`` has one number per element: a number for
    a scalar (``dimensions`` empty), a list, nested per dimension, for an array."""
    size = int(np.prod(dimensions)) if dimensions else 1
    if np.size(np.asarray(value, dtype=float)) != size or (not dimensions and np.ndim(value) != 0):
        raise PlantError(f"{key} {name} = {value!r}: " + (f"{name} is an array of dimensions {dimensions}; give "
                         f"{size} numbers, a list nested per dimension, row-major" if dimensions else
                         f"{name} is a scalar; give a number"))


def dimensions(variable) -> list[int]:
    """The sizes of an fmpy model variable's FMI 3 dimensions ([] for a scalar)."""
    return [int(d.start) for d in getattr(variable, "dimensions", None) or []]


def fmu_file(path: Path | str) -> Path:
    """``path`` as a Path, if it is a file; else a PlantError naming it as
    missing, with how to build it where pyilc knows (the flexible arm)."""
    if not str(path).strip():
        raise PlantError("no FMU given: give --fmu or plant.fmu the path of a co-simulation FMU")
    path = Path(path)
    if path.is_dir():
        raise PlantError(f"FMU {path} is a folder, not an FMU file")
    if not path.is_file():
        known = path.name == "FlexibleArm.fmu"
        how = (f": build the flexible arm with `python -m fmu_build --out {path.parent.parent}` (`make fmu` in the "
               "repository)" if known and path.parent.name in ("fmi2", "fmi3") else
               "; give --fmu or plant.fmu the path of a co-simulation FMU")
        raise PlantError(f"FMU {path} does not exist{how}")
    return path


def _check_model_identifier(fmu: Path, identifier: str | None) -> None:
    """Refuse a ``modelIdentifier`` that is not a plain file name: fmpy loads
    ``binaries/<platform>/<modelIdentifier>.so``, so a path in it would load
    (and run the constructors of) a library outside the FMU."""
    plain = (bool(identifier) and identifier not in (".", "..")
             and not any(c in identifier for c in "/\\:\0") and identifier.isprintable())
    if not plain:
        raise PlantError(f"{fmu}: modelIdentifier {identifier!r} is not a plain file name (a path would load a "
                         "library from outside the FMU); refused before loading anything")


_DESCRIPTIONS: dict[bytes, object] = {}
"""Model descriptions parsed and checked, by the SHA-256 of their modelDescription.xml."""
_DESCRIPTIONS_KEPT = 8


def read_fmu_description(fmu: Path | str):
    """The model description of the FMU file ``fmu``, its model identifiers
    checked (``_check_model_identifier``); a file that is not an FMU pyilc
    can open is a PlantError naming it and what is wrong. Nothing is
    extracted or loaded. A modelDescription.xml read before in the process
    (a configuration's check, then the plant's opening) is not parsed again."""
    fmu = fmu_file(fmu)
    if not zipfile.is_zipfile(fmu):
        raise PlantError(f"{fmu} is not an FMU: not a zip archive (or a truncated one)")
    try:
        with zipfile.ZipFile(fmu) as archive:
            xml = archive.read("modelDescription.xml")
    except KeyError:
        raise PlantError(f"{fmu} is not an FMU: it has no modelDescription.xml") from None
    except (zipfile.BadZipFile, OSError) as exc:
        raise PlantError(f"{fmu} is not an FMU: {exc}") from None
    digest = hashlib.sha256(xml).digest()
    if digest not in _DESCRIPTIONS:
        md = _parse_fmu_description(fmu, xml)  # a refused description raises, and is not kept
        if len(_DESCRIPTIONS) >= _DESCRIPTIONS_KEPT:
            _DESCRIPTIONS.pop(next(iter(_DESCRIPTIONS)))
        _DESCRIPTIONS[digest] = md
    return _DESCRIPTIONS[digest]


def _parse_fmu_description(fmu: Path, xml: bytes):
    """The checks of ``read_fmu_description`` that depend on the XML, and fmpy's parse."""
    version = re.search(rb'fmiVersion\s*=\s*["\']([^"\']*)["\']', xml[:4096])
    version = version.group(1).decode(errors="replace") if version else "unknown"
    if version != "2.0" and not version.startswith("3."):
        raise PlantError(f"{fmu} is an FMI {version} FMU (modelDescription.xml's fmiVersion); pyilc opens FMI 2.0 "
                         "and 3.0 Co-Simulation FMUs")
    try:
        md = read_model_description(str(fmu))
    except Exception as exc:  # lxml's syntax errors, fmpy's schema validation
        lines = [line.strip(" -") for line in str(exc).splitlines() if line.strip(" -")]
        more = f" (and {len(lines) - 2} more)" if len(lines) > 2 else ""
        raise PlantError(f"{fmu}: its modelDescription.xml is not valid: {'; '.join(lines[:2]) or type(exc).__name__}"
                         f"{more}") from None
    for interface in (md.coSimulation, md.modelExchange, getattr(md, "scheduledExecution", None)):
        if interface is not None:
            _check_model_identifier(fmu, interface.modelIdentifier)
    return md


@dataclass
class ParameterInfo:
    """Start value and range of an FMU parameter, as its model description declares them."""

    start: float
    min: float | None
    max: float | None


def parameter_info(fmu: Path | str, name: str) -> ParameterInfo | None:
    """The declared start value and range of the FMU's parameter ``name``, or
    None if the FMU has no such parameter (read without instantiating)."""
    md = read_fmu_description(fmu_file(fmu))
    v = next((v for v in md.modelVariables if v.name == name and v.causality == "parameter"), None)
    if v is None:
        return None
    return ParameterInfo(float(v.start), *(None if x is None else float(x) for x in (v.min, v.max)))


STRUCTURAL_TYPES = ("UInt64", "UInt32", "UInt16", "UInt8", "Int64", "Int32", "Int16", "Int8")
"""The types of FMI 3 structural parameter ``plant.parameters`` may set (fmpy's ``set<Type>``)."""


@dataclass
class VariableBindings:
    """How a plant's trials reach the variables its options name.

    Attributes
    ----------
    held : dict of int to list of float
        The fixed inputs by value reference: every element's value of the
        variable (an array's elements that no fixed input names at their
        start values).
    inputs, outputs : Access
        The driven inputs' grouped set and the recorded outputs' grouped
        get (a driven array's held elements keep their fixed values in
        every set).
    """

    held: dict[int, list[float]]
    inputs: Access
    outputs: Access


def names_with_causality(variables: dict, causality: str) -> str:
    """The names of ``variables`` (``sized_variables``) with ``causality``, for a message: the first 20, or "none"."""
    names = [v.name for v in variables.values() if v.causality == causality]
    return ", ".join(names[:20]) + (" ..." if len(names) > 20 else "") if names else "none"


def fmu_names_with_causality(fmu: Path | str, causality: str) -> str:
    """``names_with_causality`` of the FMU file ``fmu``; a PlantError where it cannot be read."""
    return names_with_causality(sized_variables(read_fmu_description(fmu).modelVariables, {}), causality)


def bind_variables(fmu: Path, variables: dict, options: PlantOptions, recorded: tuple[str, ...],
                   exogenous: list[str], input_limits: tuple[tuple[float, ...], tuple[float, ...]] | None,
                   fmi_version: int) -> VariableBindings:
    """Every name ``options`` give checked against the FMU's ``variables``
    (``sized_variables``): each exists with the right causality, type and
    size, a driven input is not also held, the limits are lower < upper;
    and how a trial reaches them.

    Raises
    ------
    PlantError
        The first name, value or size the FMU does not have, named.
    """
    opts = options
    real = ("Real", "Float64")

    def known(causality: str) -> str:
        return names_with_causality(variables, causality)

    def check(name: str, what: str, causalities: tuple[str, ...], elements: bool = True) -> None:
        found = channel(name, variables) if elements else None
        v = found.variable if found is not None else variables.get(name)
        if v is None:
            raise PlantError(f"{fmu} has no {what} {name!r}; its {causalities[0]}s: {known(causalities[0])}")
        if is_array(v) and not elements:
            raise PlantError(f"{fmu}: {what} {name!r} is an array variable (FMI 3 dimensions "
                             f"{dimensions(v)}); pyilc takes a scalar here")
        if is_array(v) and found is None:
            raise PlantError(f"{fmu}: {what} {name!r} is an array variable (FMI 3 dimensions "
                             f"{dimensions(v)}): name its elements, {name}[1] to {name}[{array_size(v)}] (a run "
                             "configuration that names the array means all of them)")
        if v.causality not in causalities:
            raise PlantError(f"{fmu}: {name!r} has causality {v.causality}, not {' or '.join(causalities)}")
        if v.type not in real:
            raise PlantError(f"{fmu}: {what} {name!r} is of type {v.type}; pyilc needs a real variable")

    if not opts.inputs:
        raise PlantError(f"{fmu}: no input for the law to drive (PlantOptions.inputs is empty); its inputs: "
                         f"{known('input')}")
    if not opts.tracked:
        raise PlantError(f"{fmu}: no output to track the reference (PlantOptions.tracked is empty); its outputs: "
                         f"{known('output')}")
    for name in opts.inputs:
        check(name, "input", ("input",))
    if opts.disturbance:
        check(opts.disturbance, "input", ("input",), elements=False)
    for name in exogenous:
        check(name, "exogenous input", ("input",), elements=False)
    held_elements: dict[tuple[int, int], str] = {}
    held: dict[int, list[float]] = {}
    for name, value in opts.fixed_inputs.items():
        found = channel(name, variables) if name not in variables else None
        v = found.variable if found is not None else variables.get(name)
        if v is None:
            raise PlantError(f"{fmu} has no fixed input {name!r}; its inputs: {known('input')}")
        if v.causality != "input":
            raise PlantError(f"{fmu}: {name!r} has causality {v.causality}, not input")
        values = held.setdefault(v.valueReference, start_values(v))
        if found is not None:  # one element of an array
            check_size(name, [], value, "plant.fixed_inputs")
            values[found.index] = float(value)
            held_elements[v.valueReference, found.index] = name
        else:
            check_size(name, dimensions(v), value, "plant.fixed_inputs")
            values[:] = [float(x) for x in np.ravel(value)]
            held_elements.update({(v.valueReference, k): name for k in range(array_size(v))})
    conflict = opts.held_input_conflict(list(exogenous), opts.disturbance)
    if conflict:
        raise PlantError(conflict)
    for name in opts.inputs:  # an element held through its array's name, or the reverse
        c = channel(name, variables)
        holder = held_elements.get((c.variable.valueReference, c.index))
        if holder is not None:
            raise PlantError(f"plant.fixed_inputs {holder} holds {name}, which plant.inputs drives: an input is "
                             "driven by the law or held, not both")
    if input_limits is not None and not all(lo < hi for lo, hi in zip(*input_limits)):
        lower, upper = input_limits
        raise PlantError(f"input limits {list(lower)}, {list(upper)} must be one lower < upper pair per "
                         f"driven input ({', '.join(opts.inputs)})")
    for name in recorded:
        check(name, "output", ("output", "local", "calculatedParameter"))
    for name, value in opts.parameters.items():
        v = variables.get(name)
        if v is not None and v.causality == "structuralParameter" and fmi_version == 3:
            if v.type not in STRUCTURAL_TYPES or v.variability not in ("fixed", "tunable"):
                raise PlantError(f"{fmu}: structural parameter {name!r} is a {v.variability} {v.type}; "
                                 f"pyilc sets fixed or tunable {', '.join(STRUCTURAL_TYPES)} ones only")
            check_size(name, dimensions(v), value, "plant.parameters")
            continue
        if v is None or v.causality != "parameter":
            raise PlantError(f"{fmu} has no parameter {name!r}; known: {known('parameter')}")
        if v.type not in (*real, "Integer", "Int32"):
            raise PlantError(f"{fmu}: parameter {name!r} is of type {v.type}; pyilc sets real and "
                             "integer parameters only")
        check_size(name, dimensions(v), value, "plant.parameters")
    # a driven array's held elements keep their fixed values in every set
    return VariableBindings(held, Access.of([channel(n, variables) for n in opts.inputs], held),
                            Access.of([channel(n, variables) for n in recorded]))


BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass
class VariableFacts:
    """What an FMU's model description says of one variable: its FMI
    version, type name (``Real``/``Integer`` in FMI 2, ``Float64``... in
    FMI 3), unit ("" for none) and the unit's SI base-unit exponents (None
    when the FMU does not define the unit, or defines it with a factor or
    offset)."""

    name: str
    fmi_version: str
    type: str
    unit: str
    exponents: dict[str, int] | None


def declared_unit(variable) -> str:
    """The unit an fmpy model variable declares, its own or its type's ("" if none)."""
    return variable.unit or (variable.declaredType.unit if variable.declaredType is not None else None) or ""


def declared_units(fmu: Path | str, names: list[str] | tuple[str, ...]) -> dict[str, str]:
    """The unit the FMU declares for each of ``names`` (an array element's is its array's; "" for none, and for a
    name the FMU does not have: the plant, opened, says what is wrong)."""
    variables = sized_variables(read_fmu_description(fmu_file(fmu)).modelVariables)
    return {name: variable_unit(name, variables) for name in names}


def variable_unit(name: str, variables: dict) -> str:
    """The unit declared for ``name`` among ``variables`` (``sized_variables``): a variable's, or an array
    element's array's; "" for none, and for a name that is neither."""
    found = channel(name, variables)
    variable = found.variable if found is not None else variables.get(name)
    return declared_unit(variable) if variable is not None else ""


def variable_facts(fmu: Path | str, names: list[str] | tuple[str, ...]) -> dict[str, VariableFacts]:
    """The facts of each of ``names`` in the FMU's model description.

    Raises
    ------
    PlantError
        A name the FMU does not have.
    """
    md = read_fmu_description(fmu_file(fmu))
    variables = sized_variables(md.modelVariables)
    elements = [n for n in names if n not in variables and channel(n, variables) is not None]
    if elements or any(is_array(variables[n]) for n in names if n in variables):
        arrays = elements or [n for n in names if n in variables and is_array(variables[n])]
        what = "elements of an" if elements else "an"
        raise PlantError(f"{fmu}: {', '.join(arrays)}: {what} FMI 3 array variable; the exported and learner FMUs "
                         "and their system files connect scalar variables only")
    missing = [n for n in names if n not in variables]
    if missing:
        raise PlantError(f"{fmu} has no variable {', '.join(missing)}")
    definitions = {u.name: u for u in md.unitDefinitions}
    out = {}
    for name in names:
        v = variables[name]
        unit = declared_unit(v)
        base = definitions[unit].baseUnit if unit in definitions else None
        plain = base is not None and base.factor == 1.0 and base.offset == 0.0  # SI exponents say it all
        exponents = {k: int(getattr(base, k)) for k in BASE_UNITS if getattr(base, k)} if plain else None
        out[name] = VariableFacts(name, md.fmiVersion, v.type, unit, exponents)
    return out
