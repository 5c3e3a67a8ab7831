"""The plant as a user describes it: ``PlantOptions``, one type for the
``[plant]`` table of a run configuration and for what ``FmuPlant`` takes."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..textfiles import on_grid, read_series_after_time

TOML_KEYS = {"tracked": "outputs"}
"""Fields whose key in a configuration's ``[plant]`` table is another name
(``plant.outputs``, the key scripts outside the project write, holds the
tracked outputs)."""


REWINDS = ("auto", "state", "reset")
"""``plant.rewind``'s choices."""
LOOPS = ("auto", "compiled", "python")
"""``plant.loop``'s choices."""


@dataclass
class PlantOptions:
    """The plant: any FMI 2 or 3 Co-Simulation FMU and the signals the
    learning uses, by their names in the FMU; what a configuration's
    ``[plant]`` table holds (key names in brackets where they differ) and
    what ``FmuPlant`` takes. It names no FMU and no signal by default: a run
    configuration that names no FMU, or the flexible arm's, takes the arm's
    (``experiment.arm``).

    Examples
    --------
    >>> import pyilc
    >>> options = pyilc.PlantOptions(fmu="MassSpringDamper.fmu", inputs=["F"], tracked=["x"], step_size=0.01,
    ...                              stop_time=5.0)
    >>> options.n_steps, float(options.time_grid()[-1])
    (500, 5.0)

    Parameters
    ----------
    fmu : str
        The FMU file.
    inputs : list[str]
        The m inputs the law drives (real variables). An FMI 3 array
        variable ``u`` means all its elements, ``u[1]`` to ``u[n]``
        (row-major, 1-based); ``u[2]`` names one (a run configuration
        expands an array's name; ``FmuPlant`` takes the elements' names).
    tracked : list[str]
        [``outputs``] The p outputs that track the reference (an array's
        name means its elements, as for ``inputs``).
    record : list[str]
        More outputs recorded at every communication point. The plant
        records ``recorded()``: the tracked outputs, those a feedback
        measures, then these.
    disturbance : str
        The input that takes the iteration-varying disturbance ("" for none;
        a run without a disturbance leaves it unset).
    step_size : float
        Communication step h, s.
    stop_time : float
        Trial length T, s; N = round(T/h) steps.
    parameters : dict
        FMU parameter values set before initialisation (in the units the
        FMU declares); an FMI 3 array parameter takes a list, nested per
        dimension (row-major): ``A = [[-1.0, 0.4], [0.3, -3.0]]``.
    fixed_inputs : dict
        Inputs the law does not drive, held at these values (their units) in
        every trial, e.g. a supply pressure or a load: set before
        initialisation, with the parameters, so both rewinds restore them.
        A whole FMI 3 array takes a list; one element (``u[1] = 0.5``) a
        number, the array's other elements keeping their start values or
        the values the law drives.
    exogenous_file : str
        A CSV (header ``time,<input names>``) of inputs the law does not
        drive that follow a time series, the same every trial: the first
        value set before initialisation, value k before step k ("" for none).
    input_min, input_max : float or list[float]
        Limits of each driven input's applied value (a number for every
        input or one per input, their units; -inf and inf: none): the
        feed-forward plus the feedback is clipped at every step, and the
        recorded input is what the FMU got.
    input_rate_max : float or list[float]
        Largest rate of each driven input's applied value, its unit per
        second (a number for every input or one per input; inf: none): from
        the second sample on, the applied input moves at most
        ``input_rate_max * step_size`` from the one applied before it, then
        ``input_min``/``input_max`` clip it; the first sample is free.
    rewind : str
        ``"auto"`` (FMU state if the FMU can, else reset), ``"state"`` or
        ``"reset"``.
    loop : str
        ``"auto"`` (the compiled loop when it can be built and the feedback
        is none or a ``LinearPD``, else the Python loop), ``"compiled"``
        (refuse what it cannot run) or ``"python"`` (the reference
        implementation).
    """

    fmu: str = ""
    inputs: list[str] = field(default_factory=list)
    tracked: list[str] = field(default_factory=list)
    record: list[str] = field(default_factory=list)
    disturbance: str = ""
    step_size: float = 1e-3
    stop_time: float = 6.0
    parameters: dict[str, float | list] = field(default_factory=dict)
    fixed_inputs: dict[str, float | list] = field(default_factory=dict)
    exogenous_file: str = ""
    input_min: float | list[float] = -math.inf
    input_max: float | list[float] = math.inf
    input_rate_max: float | list[float] = math.inf
    rewind: str = "auto"
    loop: str = "auto"

    def grid_and_choices_problem(self) -> str:
        """What is wrong with the horizon, the rewind or the loop ("" when
        nothing): the one check of them, for the configuration and the plant."""
        if not self.step_size > 0:
            return f"plant.step_size = {self.step_size} must be > 0 s"
        if not self.stop_time >= 2 * self.step_size:
            return f"plant.stop_time = {self.stop_time} must be >= 2 * plant.step_size"
        if self.rewind not in REWINDS:
            return f"plant.rewind = {self.rewind!r} must be {', '.join(REWINDS[:-1])} or {REWINDS[-1]}"
        if self.loop not in LOOPS:
            return f"plant.loop = {self.loop!r} must be {', '.join(LOOPS[:-1])} or {LOOPS[-1]}"
        return ""

    def files(self) -> dict[str, str]:
        """The files the plant reads, by their key in ``[plant]``: ``fmu`` and, where set, ``exogenous_file``."""
        return {"fmu": self.fmu, **({"exogenous_file": self.exogenous_file} if self.exogenous_file else {})}

    @property
    def n_steps(self) -> int:
        """N, the steps of a trial."""
        return int(round(self.stop_time / self.step_size))

    def time_grid(self) -> np.ndarray:
        """The samples t_k = k h of a trial, s (N+1 of them)."""
        return np.arange(self.n_steps + 1) * self.step_size

    def recorded(self, measured: list[str] | tuple[str, ...] = ()) -> list[str]:
        """Every output the plant records, in the order of its columns: the
        tracked ones, the ``measured`` ones (a feedback's), then ``record``,
        each once."""
        names: list[str] = []
        for name in [*self.tracked, *measured, *self.record]:
            if name not in names:
                names.append(name)
        return names

    def held_input_conflict(self, exogenous: list[str] | tuple[str, ...], disturbance: str) -> str:
        """What is wrong with the inputs the law does not drive ("" when
        nothing): a fixed input or one of the ``exogenous`` inputs (the
        names ``exogenous_file`` gives) that the law also drives, or the
        ``disturbance`` that the run drives ("" for none), or one both fixed
        and exogenous."""
        for name in self.fixed_inputs:
            if name in self.inputs:
                return f"plant.fixed_inputs {name} is also in plant.inputs: an input is driven by the law or held, not both"
            if name == disturbance:
                return f"plant.fixed_inputs {name} is also plant.disturbance, which the run's disturbance drives"
        for kind, others in (("plant.inputs", self.inputs), ("plant.fixed_inputs", list(self.fixed_inputs)),
                             ("plant.disturbance", [disturbance] if disturbance else [])):
            both = sorted(set(exogenous) & set(others))
            if both:
                return f"plant.exogenous_file {self.exogenous_file}: {', '.join(both)} is also in {kind}"
        return ""

    def per_input(self, key: str) -> list[float]:
        """The key ``input_min``, ``input_max`` or ``input_rate_max`` as one
        value per driven input (a ConfigError naming the key for a list of
        another length)."""
        m = len(self.inputs)
        value = getattr(self, key)
        values = [float(value)] * m if not isinstance(value, list) else [float(v) for v in value]
        if len(values) != m:
            raise ConfigError(f"plant.{key} = {value!r} must be a number or {m} values, one per driven input "
                              f"({', '.join(self.inputs)})")
        return values

    def limits_per_input(self) -> tuple[list[float], list[float]]:
        """``input_min`` and ``input_max`` as one value per driven input (a
        ConfigError naming the key for a list of another length)."""
        return self.per_input("input_min"), self.per_input("input_max")

    def input_rate_steps(self) -> np.ndarray | None:
        """The largest change of each driven input's applied value from one
        sample to the next, ``input_rate_max * step_size`` (its unit), or
        None when no input has a finite rate limit."""
        rates = self.per_input("input_rate_max")
        if not any(math.isfinite(r) for r in rates):
            return None
        return np.array(rates) * self.step_size

    def input_limits(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(lower, upper), one value per driven input, or None when no input
        has a finite limit."""
        lower, upper = self.limits_per_input()
        if not any(math.isfinite(v) for v in (*lower, *upper)):
            return None
        return np.array(lower), np.array(upper)

    def exogenous_series(self) -> dict[str, np.ndarray]:
        """``exogenous_file``'s inputs on the time grid, name to (N+1,) ({} for none)."""
        if not self.exogenous_file:
            return {}
        grid = self.time_grid()
        names, stamps, values = read_series_after_time(self.exogenous_file, self.stop_time, "plant.exogenous_file",
                                                       len(grid))
        values = on_grid(stamps, values, grid)
        return {name: values[:, j] for j, name in enumerate(names)}
