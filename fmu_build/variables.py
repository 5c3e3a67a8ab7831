"""The typed description of an FMU's variables: the one source of truth.

Both ``modelDescription.xml`` files (FMI 2 and FMI 3) and the C side
(``variables.h`` / ``variables.c``: value references, storage indices, start
values and ranges) are generated from these objects, so they cannot drift.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from enum import Enum


class VariableSpecError(ValueError):
    """A variable or unit description is inconsistent."""


class Causality(str, Enum):
    PARAMETER = "parameter"
    CALCULATED_PARAMETER = "calculatedParameter"
    INPUT = "input"
    OUTPUT = "output"
    LOCAL = "local"


class Variability(str, Enum):
    CONSTANT = "constant"
    FIXED = "fixed"
    TUNABLE = "tunable"
    DISCRETE = "discrete"
    CONTINUOUS = "continuous"


class VarType(str, Enum):
    """Variable types; ``fmi2`` and ``fmi3`` give the XML element names."""

    REAL = "Real"
    INTEGER = "Integer"
    STRING = "String"

    @property
    def fmi2(self) -> str:
        return self.value

    @property
    def fmi3(self) -> str:
        return {"Real": "Float64", "Integer": "Int32", "String": "String"}[self.value]


@dataclass(frozen=True)
class Unit:
    """An SI unit: its name and the exponents of the SI base units.

    Parameters
    ----------
    name : str
        Unit string as it appears in ``unit=`` attributes, e.g. ``"N.m"``.
    exponents : dict[str, int]
        Exponents of ``kg, m, s, A, K, mol, cd, rad``, e.g. ``{"kg": 1,
        "m": 2, "s": -2}``. Empty for a dimensionless unit.
    """

    name: str
    exponents: dict[str, int] = field(default_factory=dict)

    BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

    def __post_init__(self) -> None:
        unknown = set(self.exponents) - set(self.BASE_UNITS)
        if unknown:
            raise VariableSpecError(f"unit {self.name!r}: unknown base units {sorted(unknown)}")

    def __hash__(self) -> int:
        return hash((self.name, tuple(sorted(self.exponents.items()))))


_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+\])?$")


@dataclass(frozen=True)
class Variable:
    """One scalar FMU variable.

    Parameters
    ----------
    name : str
        Flat name, ``[A-Za-z_][A-Za-z0-9_]*`` optionally followed by ``[k]``.
    causality, variability : Causality, Variability
    type : VarType
    description : str
    unit : Unit or None
    start : float or int or str or None
        Start value; required for inputs and parameters, absent for computed
        variables (``initial="calculated"``). A String variable (a
        parameter: the only kind the engine has) starts from a str.
    min, max : float or int or None
        Inclusive range, checked by the FMU on every set.
    """

    name: str
    causality: Causality
    variability: Variability
    type: VarType = VarType.REAL
    description: str = ""
    unit: Unit | None = None
    start: float | int | str | None = None
    min: float | int | None = None
    max: float | int | None = None

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise VariableSpecError(f"variable name {self.name!r} does not follow the flat naming grammar")
        needs_start = self.causality in (Causality.PARAMETER, Causality.INPUT)
        if needs_start and self.start is None:
            raise VariableSpecError(f"{self.name}: an {self.causality.value} needs a start value")
        if not needs_start and self.start is not None:
            raise VariableSpecError(f"{self.name}: a computed variable carries no start value")
        if self.type is VarType.STRING:
            if self.causality is not Causality.PARAMETER or not isinstance(self.start, str):
                raise VariableSpecError(f"{self.name}: a String variable is a parameter with a str start value")
            if self.unit is not None or self.min is not None or self.max is not None:
                raise VariableSpecError(f"{self.name}: a String variable has no unit, min or max")
            return
        lo = -math.inf if self.min is None else self.min
        hi = math.inf if self.max is None else self.max
        if lo > hi:
            raise VariableSpecError(f"{self.name}: min {lo} > max {hi}")
        if self.start is not None and not lo <= self.start <= hi:
            raise VariableSpecError(f"{self.name}: start {self.start} outside [{lo}, {hi}]")

    @property
    def c_name(self) -> str:
        """Identifier usable in C: ``f_free[2]`` becomes ``f_free_2``."""
        return self.name.replace("[", "_").replace("]", "")

    @property
    def initial(self) -> str | None:
        """The FMI ``initial`` attribute."""
        if self.causality in (Causality.PARAMETER, Causality.INPUT):
            return None  # exact, the default for these
        return "calculated"
