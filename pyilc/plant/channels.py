"""The channels of an FMU: each scalar a law drives or reads, named as FMI 3
names array elements. A scalar variable is one channel (``x``); an array
variable ``u`` of n elements is n channels ``u[1]`` .. ``u[n]`` (row-major
for several dimensions, 1-based as FMI's structured names are), and a
configuration that names ``u`` means all of them. FMI 3 gets and sets an
array as a whole, so the channels of one call are grouped by variable
(``Access``): one value reference per variable, its elements in order, the
elements no channel names held at their start values."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..errors import PlantError

_ELEMENT = re.compile(r"^(?P<base>.+)\[(?P<index>[0-9]+)\]$")


def array_size(variable) -> int:
    """Elements of an fmpy model variable (1 for a scalar); a PlantError for
    a dimension whose size a structural parameter sets, which pyilc does not
    follow."""
    dimensions = getattr(variable, "dimensions", None) or []
    size = 1
    for d in dimensions:
        if d.start is None:
            raise PlantError(f"{variable.name}: its size is set by a structural parameter (dimension value "
                             f"reference {d.valueReference}); pyilc takes arrays of fixed size only")
        size *= int(d.start)
    return size


def is_array(variable) -> bool:
    return bool(getattr(variable, "dimensions", None))


@dataclass(frozen=True)
class Channel:
    """One scalar of an FMU variable: ``variable`` (fmpy's), the element
    ``index`` (0-based, 0 for a scalar) and the variable's ``size``."""

    name: str
    variable: object
    index: int
    size: int


def channel(name: str, variables: dict) -> Channel | None:
    """The channel ``name`` names among ``variables`` (name to fmpy model
    variable): a scalar variable, or element k (1-based) of an array
    variable as ``base[k]``; None when it names neither."""
    v = variables.get(name)
    if v is not None and not is_array(v):
        return Channel(name, v, 0, 1)
    match = _ELEMENT.match(name)
    if match is None:
        return None
    base = variables.get(match["base"])
    if base is None or not is_array(base):
        return None
    size, index = array_size(base), int(match["index"])
    if not 1 <= index <= size:
        raise PlantError(f"{name}: {match['base']} has {size} elements, [1] to [{size}]")
    return Channel(name, base, index - 1, size)


def expand(names: list[str], variables: dict) -> list[str]:
    """``names`` with each that names a whole array variable replaced by its
    elements' channels, ``u`` by ``u[1]`` .. ``u[n]``; others as they are."""
    out: list[str] = []
    for name in names:
        v = variables.get(name)
        if v is not None and is_array(v):
            out += [f"{name}[{k}]" for k in range(1, array_size(v) + 1)]
        else:
            out.append(name)
    return out


def start_values(variable) -> list[float]:
    """The start values of every element of a real variable (0 where the
    model description gives none)."""
    size = array_size(variable)
    start = variable.start
    if start is None:
        return [0.0] * size
    values = [float(x) for x in str(start).split()]
    return values if len(values) == size else [values[0]] * size


@dataclass
class Access:
    """One grouped get or set of channels: the value references to pass
    (one per variable, in first-named order), the number of values
    (``n_values``, every element of those variables), and where each channel
    sits in the values (``positions``); ``template`` holds the start values
    of a set's elements no channel names. ``grouped`` is False when every
    channel is a scalar of its own variable (one value reference each, in
    order: the plain case)."""

    value_references: list[int]
    n_values: int
    positions: list[int]
    template: np.ndarray
    grouped: bool

    @classmethod
    def of(cls, channels: list[Channel], held: dict[int, list[float]] | None = None) -> Access:
        """The access of ``channels``; ``held`` gives, by value reference,
        the values of variables some of whose elements are held (fixed
        inputs), which a set's template then carries instead of the start
        values."""
        held = held or {}
        refs: list[int] = []
        offsets: dict[int, int] = {}
        template: list[float] = []
        for c in channels:
            vr = c.variable.valueReference
            if vr not in offsets:
                offsets[vr] = len(template)
                refs.append(vr)
                template += held.get(vr, start_values(c.variable))
        positions = [offsets[c.variable.valueReference] + c.index for c in channels]
        grouped = any(c.size > 1 for c in channels) or len(refs) != len(channels)
        return cls(refs, len(template), positions, np.array(template, dtype=float), grouped)
