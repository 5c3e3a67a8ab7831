"""The files that put an FMU of ours in a loop with the configured plant, as
``pyilc export`` (the learned controller) and ``pyilc learner`` (the
learner) write them: the FMU built for FMI 2 and 3, ``system.ssp`` (SSP 1.0
with the plant's parameters and OMSimulator's annotation) and, for an FMI 2
plant, ``osp/`` (libcosim). Everything is built in a temporary folder and
only then copied into the output folder, so a failed build writes nothing."""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fmu_build.builder import BuildError, build_fmu
from fmu_build.compiler import CompileError
from fmu_build.learned_controller import Signal, flat_name
from fmu_build.model_spec import ModelSpec
from fmu_build.system_files import Component, write_system_osp, write_system_ssp
from fmu_build.variables import Unit

from ..errors import ConfigError
from ..experiment.config import RunConfig
from ..plant.description import variable_facts
from ..run.rundir import copy_files_into

PLANT = "plant"
"""The plant's element name in the system files."""

INTEGER_TYPES = ("Integer", "Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32", "UInt64")


class ExportError(ConfigError):
    """What was asked cannot be exported (not a finished run, a plant file
    that is gone, an FMU that does not build).

    Examples
    --------
    >>> import pyilc, tempfile
    >>> pyilc.export_run(tempfile.mkdtemp())
    Traceback (most recent call last):
    ...
    pyilc.export.loop_files.ExportError: ... is not a run folder: it has no config.toml
    """


def signal_of(facts) -> Signal:
    """The plant variable of ``facts`` (its ``VariableFacts``) as the builder names it: name and unit."""
    unit = Unit(facts.unit, facts.exponents) if facts.unit and facts.exponents is not None else None
    return Signal(facts.name, unit)


def plant_facts(config: RunConfig, exogenous: dict[str, np.ndarray]) -> dict:
    """The plant's ``VariableFacts`` of every signal an exported or learner system connects or sets (the
    ``exogenous`` inputs' names among them), in one read."""
    plant, law = config.plant, config.law
    return variable_facts(Path(plant.fmu), list(dict.fromkeys([*plant.inputs, *plant.tracked, *law.feedback_outputs,
                                                               *plant.parameters, *plant.fixed_inputs, *exogenous])))


def plant_parameters(plant, facts: dict, exogenous: dict[str, np.ndarray] | None = None) -> dict[str, float | int]:
    """The values a system file sets on the plant (``PlantOptions``): its
    parameters (an Integer one as an int), the start values of its fixed
    inputs, which the plant holds, and the first values of its ``exogenous``
    series (name to (N+1,)), as a run sets them before initialisation;
    ``facts`` its ``VariableFacts`` of them."""
    parameters = {name: int(value) if facts[name].type in INTEGER_TYPES else float(value)
                  for name, value in plant.parameters.items()}
    parameters.update({name: float(value) for name, value in plant.fixed_inputs.items()})
    parameters.update({name: float(series[0]) for name, series in (exogenous or {}).items()})
    return parameters


def exogenous_note(plant, exogenous: dict, element: str) -> str:
    """What the user should know of the series ``element`` replays."""
    return (f"the exogenous inputs ({', '.join(exogenous)}, from {plant.exogenous_file}) are replayed by the "
            f"{element}: outputs of the same names, connected to the plant")


@dataclass
class LoopFiles:
    """What ``write_loop`` wrote: our FMU by FMI version, the SSP, the OSP
    structure (None for an FMI 3 plant), the connections (from element,
    variable, to element, variable) and notes for the user."""

    fmus: dict[int, Path]
    ssp: Path
    osp: Path | None
    connections: list[tuple[str, str, str, str]]
    notes: list[str] = field(default_factory=list)


def write_loop(make_spec: Callable[[Path], ModelSpec], element: str, plant_fmu: Path, plant_version: int,
               drives: list[str], measured: list[str], parameters: dict[str, float | int], stop_time: float,
               step_size: float, system_name: str, parameter_set: str, out: Path) -> LoopFiles:
    """Build the FMU of ``make_spec(work_dir)`` and connect it, as
    ``element``, to the plant: its outputs named after the plant inputs
    ``drives``, its inputs after the plant outputs ``measured``; the plant
    gets ``parameters``. Writes ``out/fmi2/``, ``out/fmi3/``,
    ``out/system.ssp`` and (an FMI 2 plant) ``out/osp/``; a user's own files
    in ``out/osp/`` stay."""
    notes = []
    with tempfile.TemporaryDirectory(prefix="pyilc_loop_") as tmp:
        work = Path(tmp)
        try:
            spec = make_spec(work / "model")
            built = {v: build_fmu(spec, v, work / f"fmi{v}" / f"{spec.model_identifier}.fmu").path for v in (2, 3)}
        except (BuildError, CompileError, ValueError) as exc:  # VariableSpecError is a ValueError
            raise ExportError(f"the {element} FMU could not be built: {exc}") from None
        connections = [(element, flat_name(n), PLANT, n) for n in drives]
        connections += [(PLANT, n, element, flat_name(n)) for n in measured]
        components = [
            Component(PLANT, plant_fmu, [(n, "input") for n in drives] + [(n, "output") for n in measured],
                      parameters),
            Component(element, built[plant_version], [(flat_name(n), "input") for n in measured]
                      + [(flat_name(n), "output") for n in drives])]
        system = work / "system"
        ssp = write_system_ssp(system / "system.ssp", system_name, components, connections, stop_time, step_size,
                               parameter_set)
        osp = None
        if plant_version == 2:
            osp = write_system_osp(system / "osp", components, connections, step_size)
        else:
            notes.append("the plant is an FMI 3 FMU: no OSP structure (libcosim loads FMI 2)")
        out.mkdir(parents=True, exist_ok=True)  # everything is built: only now does anything go into out
        fmus = {}
        for v, path in built.items():
            (out / f"fmi{v}").mkdir(exist_ok=True)
            fmus[v] = Path(shutil.copyfile(path, out / f"fmi{v}" / path.name))
        final_ssp = Path(shutil.copyfile(ssp, out / "system.ssp"))
        final_osp = None
        if osp is not None:
            copy_files_into(system / "osp", out / "osp")
            final_osp = out / "osp" / "OspSystemStructure.xml"
    return LoopFiles(fmus, final_ssp, final_osp, connections, notes)
