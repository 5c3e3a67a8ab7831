"""A run's history as one typed result: ``TrialMetrics``, the record of one
finished trial (a row of ``history.csv``), and ``RunHistory``, the run's
records in order with their columns as numpy arrays, ``to_csv`` (pyilc's
one writer of the ``history.csv`` format), ``from_csv`` and ``plot``. Every
reader of a row, ``from_csv`` and ``RunFolder.load_finished`` (which also
recovers a run folder's torn rows), parses it with ``TrialMetrics.from_row``.

The learner FMU, which runs without Python, writes its store's
``history.csv`` in C: the header is ``history_fields``' (compiled in), the
measures are the kernel library's (``ilc_signals.h``, ``ilc_limits.h``:
pyilc's to the last bit or 1e-15, as the tests hold them), and its numbers
(``%.17g``) read back as the same doubles through ``from_csv``."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..signals import SETTLED_AFTER_S

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..experiment.trials import TrialOutcome

def settled_column(measure: str, settled_after_s: float = SETTLED_AFTER_S) -> str:
    """The name of a settled measure's column, ``measure`` (``rms_error``,
    ``max_abs_error``, ``rms``) from ``settled_after_s`` on:
    ``rms_error_after_0.5s`` by default, the time as ``repr`` writes it, so
    the name reads back as the number exactly (``settled_of_header``)."""
    return f"{measure}_after_{float(settled_after_s)!r}s"


def final_settled_column(settled_after_s: float = SETTLED_AFTER_S) -> str:
    """The column of the final trial's settled RMS in a sweep's ``results.csv`` and a sensitivity report:
    ``rms_after_0.5s_final`` by default."""
    return settled_column("rms", settled_after_s) + "_final"


def settled_of_header(header: list[str]) -> float:
    """The ``settled_after_s`` of a ``history.csv`` header, s (ValueError
    for a header without a settled RMS column)."""
    prefix = "rms_error_after_"
    for name in header:
        if name.startswith(prefix) and name.endswith("s"):
            return float(name[len(prefix):-1])
    raise ValueError(f"no {prefix}<time>s column among {', '.join(header)}")


def history_fields(outputs: list[str], limited: bool = False, fmu_steps: bool = False,
                   settled_after_s: float = SETTLED_AFTER_S) -> list[str]:
    """The columns of ``history.csv``: ``trial``, the error measures over all
    tracked outputs, whole and from ``settled_after_s`` on (``settled_column``),
    ``cos_beta``, ``factor``, ``wall_s``, ``experiments``, then the per-output
    ones (``rms_error:<name>``, ``max_abs_error:<name>`` for every tracked
    output). ``fmu_steps`` (a run folder of format 3) adds ``fmu_steps``
    after ``experiments``, the FMU steps the trial and its experiments took;
    ``limited`` (input limits set) adds ``saturated_fraction``, the share of
    samples at a limit over all driven inputs."""
    return ["trial", "max_abs_error", "rms_error", settled_column("rms_error", settled_after_s),
            settled_column("max_abs_error", settled_after_s), "cos_beta", "factor", "wall_s", "experiments",
            *(["fmu_steps"] if fmu_steps else []),
            *[f"{kind}:{name}" for name in outputs for kind in ("rms_error", "max_abs_error")],
            *(["saturated_fraction"] if limited else [])]


AT_LIMIT = 1e-6
"""How near a limit an applied input counts as at it: this share of the limit's magnitude (at least 1e-6 of the
input's unit). Clipping puts an input exactly on its limit; an interior-point QP (constrained norm-optimal ILC)
leaves it up to about 1e-7 inside, which an exact comparison did not count."""


def at_limit(u: np.ndarray, limits: tuple) -> np.ndarray:
    """Which samples of ``u`` (K, m) are at a limit, (lower, upper) per input (``AT_LIMIT``)."""
    def near(bound: np.ndarray) -> np.ndarray:
        return np.isfinite(bound) & (np.abs(u - bound) <= AT_LIMIT * np.maximum(1.0, np.abs(bound)))
    lower, upper = (np.asarray(b, dtype=float) for b in limits)
    return near(lower) | near(upper)


@dataclass
class TrialMetrics:
    """The record of one finished trial, a row of ``history.csv``.

    Attributes
    ----------
    trial : int
        Its index, from 0.
    max_abs_error, rms_error : float
        Over all tracked outputs, their unit.
    rms_error_settled, max_abs_error_settled : float
        The same from the run's ``settled_after_s`` on (NaN for a trial that
        ends before).
    cos_beta, factor : float
        The angle factor applied in the trial, 1 + cos b (1 for the laws
        without).
    wall_s : float
        Its wall time (rewind plus stepping), s.
    per_output : dict of str to (float, float)
        Each tracked output's (RMS, max |e|), its unit.
    experiments : int
        The plant experiments the trial cost (itself and a law's).
    saturated_fraction : float or None
        The share of applied samples at an input limit (None for a run
        without limits).
    fmu_steps : int or None
        The FMU steps its experiments took (None in a run folder of
        format 2 or older, which does not count them).

    Examples
    --------
    >>> import pyilc, tempfile
    >>> result = pyilc.IlcRun(pyilc.from_dict({"trials": 2, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}}), tempfile.mkdtemp()).run(progress=False, plots=False)
    >>> first = result.history[0]
    >>> first.trial, round(first.rms_error, 4), first.experiments, first.saturated_fraction  # no limits: None
    (0, 0.4201, 1, None)
    """

    trial: int
    max_abs_error: float
    rms_error: float
    rms_error_settled: float
    max_abs_error_settled: float
    cos_beta: float
    factor: float
    wall_s: float
    per_output: dict[str, tuple[float, float]] = field(default_factory=dict)
    experiments: int = 1
    saturated_fraction: float | None = None
    fmu_steps: int | None = None

    @classmethod
    def of_outcome(cls, outcome: TrialOutcome, outputs: list[str], limits: tuple | None = None,
                   fmu_steps: bool = True) -> TrialMetrics:
        """The record of a finished trial (``experiment.trials.TrialOutcome``) whose
        tracked outputs are ``outputs``; with ``limits`` (lower, upper per
        input) also the share of its applied samples (steps 0 .. N-1, every
        driven input) at a limit; with ``fmu_steps`` its FMU steps."""
        s = outcome.size
        saturated = None
        if limits is not None:
            saturated = float(np.mean(at_limit(outcome.trial.u[:-1], limits)))
        return cls(outcome.index, s.max_abs_error, s.rms_error, s.rms_error_settled,
                   s.max_abs_error_settled, outcome.factors.cos_beta, outcome.factors.feedforward,
                   outcome.trial.wall_s,
                   {name: (m.rms_error, m.max_abs_error) for name, m in zip(outputs, outcome.per_output)},
                   outcome.experiments, saturated, outcome.fmu_steps if fmu_steps else None)

    def row(self) -> list:
        """The ``history.csv`` row, floats written exactly (``repr``)."""
        values = [self.max_abs_error, self.rms_error, self.rms_error_settled, self.max_abs_error_settled,
                  self.cos_beta, self.factor, self.wall_s]
        per_output = [repr(float(x)) for pair in self.per_output.values() for x in pair]
        limited = [] if self.saturated_fraction is None else [repr(float(self.saturated_fraction))]
        steps = [] if self.fmu_steps is None else [self.fmu_steps]
        return [self.trial] + [repr(float(x)) for x in values] + [self.experiments] + steps + per_output + limited

    @classmethod
    def from_row(cls, row: dict[str, str], outputs: list[str],
                 settled_after_s: float = SETTLED_AFTER_S) -> TrialMetrics:
        """The metrics of a ``history.csv`` row whose settled columns start at
        ``settled_after_s`` (ValueError, KeyError or TypeError for a torn one)."""
        per_output = {name: (float(row[f"rms_error:{name}"]), float(row[f"max_abs_error:{name}"])) for name in outputs}
        return cls(int(row["trial"]), float(row["max_abs_error"]), float(row["rms_error"]),
                   float(row[settled_column("rms_error", settled_after_s)]),
                   float(row[settled_column("max_abs_error", settled_after_s)]),
                   float(row["cos_beta"]), float(row["factor"]), float(row["wall_s"]), per_output,
                   int(row["experiments"]),
                   float(row["saturated_fraction"]) if "saturated_fraction" in row else None,
                   int(row["fmu_steps"]) if "fmu_steps" in row else None)


def outputs_of_header(header: list[str]) -> list[str]:
    """The tracked outputs a ``history.csv`` header names, in order."""
    return [name.removeprefix("rms_error:") for name in header if name.startswith("rms_error:")]


def _column(name: str, doc: str, dtype=float) -> property:
    """A ``RunHistory`` column: ``name`` of every record, as a numpy array."""
    return property(lambda history: np.array([getattr(m, name) for m in history.records], dtype=dtype), doc=doc)


@dataclass
class RunHistory:
    """The finished trials of a run, in order: one ``TrialMetrics`` each.

    Its columns are numpy arrays (``history.rms_error[i]`` is trial i's
    RMS error, in ``unit``); ``per_output(name)`` gives one tracked
    output's; ``to_csv`` writes ``history.csv``, ``from_csv`` reads one, and
    ``plot`` draws the convergence figure.

    Parameters
    ----------
    records : list[TrialMetrics]
    outputs : list[str]
        The tracked outputs, in the order of their columns.
    unit : str
        Their unit ("" when they declare none or differ).
    settled_after_s : float
        Where the settled measures start, s (the run's ``settled_after_s``).

    Examples
    --------
    A run folder's ``history.csv`` read back:

    >>> import pyilc, tempfile
    >>> out = tempfile.mkdtemp()
    >>> _ = pyilc.IlcRun(pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}}), out).run(progress=False, plots=False)
    >>> history = pyilc.RunHistory.from_csv(f"{out}/history.csv")
    >>> len(history), history.outputs, history.rms_error.round(4)
    (3, ['tip_angle'], array([0.4201, 0.2191, 0.1796]))
    >>> history.per_output("tip_angle")[0].round(4)  # (RMS, max |e|) of one output per trial
    array([0.4201, 0.2191, 0.1796])
    """

    records: list[TrialMetrics] = field(default_factory=list)
    outputs: list[str] = field(default_factory=list)
    unit: str = ""
    settled_after_s: float = SETTLED_AFTER_S

    def __len__(self) -> int:
        return len(self.records)

    def __iter__(self) -> Iterator[TrialMetrics]:
        return iter(self.records)

    def __getitem__(self, index: int) -> TrialMetrics:
        return self.records[index]

    trial = _column("trial", "Trial indices, from 0.", int)
    rms_error = _column("rms_error", "RMS error over all tracked outputs per trial (``unit``).")
    max_abs_error = _column("max_abs_error", "Max |e| over all tracked outputs per trial (``unit``).")
    rms_error_settled = _column("rms_error_settled", "RMS error from ``settled_after_s`` on per trial (``unit``).")
    max_abs_error_settled = _column("max_abs_error_settled",
                                    "Max |e| from ``settled_after_s`` on per trial (``unit``).")
    cos_beta = _column("cos_beta", "cos b of the angle factor applied in each trial.")
    factor = _column("factor", "The angle factor 1 + cos b applied in each trial.")
    wall_s = _column("wall_s", "Wall time of each trial (rewind plus stepping), s.")
    experiments = _column("experiments", "Plant experiments each trial cost (itself and a gradient law's).", int)

    @property
    def fmu_steps(self) -> np.ndarray | None:
        """FMU steps each trial and its experiments took (None where the history does not count them)."""
        if not self.records or self.records[0].fmu_steps is None:
            return None
        return np.array([m.fmu_steps for m in self.records], dtype=int)

    @property
    def saturated_fraction(self) -> np.ndarray | None:
        """Share of applied samples at a limit per trial (None without limits)."""
        if not self.records or self.records[0].saturated_fraction is None:
            return None
        return np.array([m.saturated_fraction for m in self.records], dtype=float)

    def per_output(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(RMS, max |e|) of the tracked output ``name`` per trial."""
        if name not in self.outputs:
            raise KeyError(f"{name!r} is not a tracked output of this run ({', '.join(self.outputs)})")
        pairs = np.array([m.per_output[name] for m in self.records], dtype=float).reshape(-1, 2)
        return pairs[:, 0], pairs[:, 1]

    def csv_text(self, header: bool = True) -> str:
        """The history in the ``history.csv`` format (its rows only, to
        append to a file, without ``header``)."""
        buffer = io.StringIO(newline="")
        writer = csv.writer(buffer)
        limited = bool(self.records) and self.records[0].saturated_fraction is not None
        steps = bool(self.records) and self.records[0].fmu_steps is not None
        if header:
            writer.writerow(history_fields(self.outputs, limited, steps, self.settled_after_s))
        writer.writerows(m.row() for m in self.records)
        return buffer.getvalue()

    def to_csv(self, path: Path | str) -> Path:
        """Write the history as ``history.csv`` to ``path``; returns it."""
        path = Path(path)
        path.write_text(self.csv_text(), newline="")
        return path

    @classmethod
    def from_csv(cls, path: Path | str, unit: str = "") -> RunHistory:
        """The history in a ``history.csv`` (every row whole: a torn row is
        a ValueError naming it; ``RunFolder.load_finished`` recovers a run
        folder's)."""
        path = Path(path)
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            header = reader.fieldnames or []
            outputs = outputs_of_header(header)
            try:
                settled_after_s = settled_of_header(header)
            except ValueError as exc:
                raise ValueError(f"{path}: {exc}") from None
            records = []
            for number, row in enumerate(reader, start=2):
                try:
                    records.append(TrialMetrics.from_row(row, outputs, settled_after_s))
                except (ValueError, KeyError, TypeError):
                    raise ValueError(f"{path}: row {number} is not a whole row of numbers") from None
        return cls(records, outputs, unit, settled_after_s)

    def plot(self, label: str = "run") -> Figure:
        """The convergence figure (max |e| and RMS per trial), a matplotlib
        ``Figure``: ``history.plot().savefig("convergence.png")``."""
        from .plots import convergence_figure
        return convergence_figure({label: self.records}, self.unit, self.settled_after_s)
