"""What the builder needs to know about one model: its variables with value
references, its C sources, its documentation and its default experiment."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import ilc_kernels

from .variables import Causality, Unit, Variable, VariableSpecError, VarType

COMMON_SOURCES = Path(__file__).parent / "models" / "common"
NOTHING_AT_END = COMMON_SOURCES / "nothing_at_end.h"
"""model.h's end of a simulation for a model with nothing to do then (every model but the learner)."""
PD_FEEDBACK = ilc_kernels.PD_FEEDBACK
"""The PD feedback's C (the kernel library's), shared by the exported controller, the learner and the PD
controller."""
LIMITS = ilc_kernels.LIMITS
"""The input limits' C (the kernel library's), the learner's."""
FILTER = ilc_kernels.FILTER
"""The zero-phase Q filter's C (the kernel library's), the learner's."""
RICCATI = ilc_kernels.RICCATI
"""Norm-optimal ILC's Riccati recursion in C (the kernel library's), the learner's."""
SIGNALS = ilc_kernels.SIGNALS
"""The lead's sample, the derivative, the angle and the error measures in C (the kernel library's), the learner's."""
STORE = ilc_kernels.STORE
"""The learner's store format and commit in C (the kernel library's), the learner's and pyilc's."""


@dataclass(frozen=True)
class DefaultExperiment:
    start_time: float = 0.0
    stop_time: float = 1.0
    step_size: float = 1e-3


@dataclass(frozen=True)
class ModelSpec:
    """A co-simulation model to build.

    Parameters
    ----------
    model_identifier : str
        Name of the shared library and of the FMU.
    description : str
        One line shown by importers.
    variables : tuple[Variable, ...]
        All variables. Value references are assigned here: the real
        variables first, numbered from 1 in order, then the integers, then
        the strings.
    model_sources : tuple[Path, ...]
        C files with the model's physics (implementing ``model.h``).
    documentation : Path
        HTML page shipped as ``documentation/index.html``.
    default_experiment : DefaultExperiment
    version : str
        Model version written into the model description.
    feedthrough : dict[str, tuple[str, ...]]
        Output name to the inputs it depends on directly (within the same
        communication point), for the ModelStructure; outputs not listed
        depend on none (the FMU's state only).
    """

    model_identifier: str
    description: str
    variables: tuple[Variable, ...]
    model_sources: tuple[Path, ...]
    documentation: Path
    default_experiment: DefaultExperiment = field(default_factory=DefaultExperiment)
    version: str = "1.0"
    author: str = ""
    feedthrough: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [v.name for v in self.variables]
        duplicates = {n for n in names if names.count(n) > 1}
        if duplicates:
            raise VariableSpecError(f"duplicate variable names: {sorted(duplicates)}")
        causality = {v.name: v.causality for v in self.variables}
        for output, inputs in self.feedthrough.items():
            if causality.get(output) is not Causality.OUTPUT:
                raise VariableSpecError(f"feedthrough: {output!r} is not an output")
            bad = [name for name in inputs if causality.get(name) is not Causality.INPUT]
            if bad:
                raise VariableSpecError(f"feedthrough of {output!r}: {bad} are not inputs")

    @property
    def reals(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.type is VarType.REAL)

    @property
    def ints(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.type is VarType.INTEGER)

    @property
    def strings(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.type is VarType.STRING)

    @property
    def can_get_state(self) -> bool:
        """Whether the FMU offers FMU states: not with String variables, whose
        values live outside the engine's plain data."""
        return not self.strings

    @property
    def first_real_vr(self) -> int:
        return 1

    @property
    def first_int_vr(self) -> int:
        return self.first_real_vr + len(self.reals)

    @property
    def first_string_vr(self) -> int:
        return self.first_int_vr + len(self.ints)

    def ordered(self) -> tuple[Variable, ...]:
        """Variables in value-reference order (the order of the XML)."""
        return self.reals + self.ints + self.strings

    def value_reference(self, variable: Variable) -> int:
        if variable.type is VarType.REAL:
            return self.first_real_vr + self.reals.index(variable)
        if variable.type is VarType.INTEGER:
            return self.first_int_vr + self.ints.index(variable)
        return self.first_string_vr + self.strings.index(variable)

    def value_references(self) -> dict[str, int]:
        """Name to value reference, for every variable."""
        return {v.name: self.value_reference(v) for v in self.ordered()}

    def units(self) -> tuple[Unit, ...]:
        """Every unit used, each once, sorted by name."""
        found = {v.unit.name: v.unit for v in self.variables if v.unit is not None}
        return tuple(found[k] for k in sorted(found))

    def outputs(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.ordered() if v.causality is Causality.OUTPUT)

    def token(self, sources: tuple[Path, ...] = ()) -> str:
        """Instantiation token (FMI 2 guid): a hash of the interface and of
        the C sources, so it changes exactly when either changes.

        Parameters
        ----------
        sources : tuple[Path, ...]
            C files besides ``model_sources`` that go into the binary.
        """
        h = hashlib.sha256()
        h.update(self.model_identifier.encode())
        for v in self.ordered():
            h.update(repr((v.name, v.type.value, v.causality.value, v.variability.value,
                           v.unit.name if v.unit else None, v.start, v.min, v.max)).encode())
        h.update(repr(sorted(self.feedthrough.items())).encode())
        for src in tuple(self.model_sources) + tuple(sources):
            h.update(Path(src).read_bytes())
        digest = h.hexdigest()
        return "{%s-%s-%s-%s-%s}" % (digest[:8], digest[8:12], digest[12:16], digest[16:20], digest[20:32])
