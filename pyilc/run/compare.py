"""Several laws on the same plant: each law's run into its own folder, and
the comparison as a typed result (``Comparison``) that writes its tables
and draws its figure."""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..convergence import EARLY_TRIAL, LearningSummary
from ..errors import ConfigError, IdentificationError, RunFolderError, RunStoppedError
from ..experiment.config import for_law
from ..signals import SETTLED_AFTER_S, common_unit
from .history import settled_column
from .plots import convergence_figure
from .runner import IlcRun, RunResult

def history_columns(settled_after_s: float = SETTLED_AFTER_S) -> tuple[str, ...]:
    """``compare.csv``'s columns (every finished trial of every law), the settled RMS from ``settled_after_s`` on."""
    return ("law", "trial", "max_abs_error", "rms_error", settled_column("rms_error", settled_after_s), "cos_beta",
            "wall_s")


@dataclass
class Comparison:
    """The runs of several laws on one plant, as ``compare_laws`` returns them.

    Attributes
    ----------
    results : dict of str to RunResult
        Each law's run (its finished trials kept where it stopped early), in
        the order the laws were given.
    failures : dict of str to str
        Each law that did not run to the end, and why (a configuration it
        refused, a divergence).
    unit : str
        The tracked outputs' unit ("" when they have none or differ).
    settled_after_s : float
        Where the settled RMS starts, s (the configuration's ``settled_after_s``).

    Examples
    --------
    >>> import pyilc, pathlib, tempfile
    >>> data = {"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}}
    >>> comparison = pyilc.compare_laws(data, ["p", "pd"], pathlib.Path(tempfile.mkdtemp()), plots=False)
    >>> list(comparison.results), [len(r.history) for r in comparison.results.values()], comparison.unit
    (['p', 'pd'], [3, 3], 'rad')
    >>> print(comparison.table().splitlines()[0])
    law            zero input   trial 1     final  vs 1st vs zero   trial 5 settles
    """

    results: dict[str, RunResult] = field(default_factory=dict)
    failures: dict[str, str] = field(default_factory=dict)
    unit: str = ""
    settled_after_s: float = SETTLED_AFTER_S

    def to_csv(self, out: Path) -> list[Path]:
        """``out/compare.csv`` (max |e|, RMS and the angle factor's cosine of every trial of every law, each number
        as repr writes it) and ``out/compare_summary.csv`` (each law's ``LearningSummary`` and why it stopped);
        returns their paths."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        trials, summaries = out / "compare.csv", out / "compare_summary.csv"
        with trials.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(history_columns(self.settled_after_s))
            for name, result in self.results.items():
                for m in result.metrics:
                    writer.writerow([name, m.trial, repr(float(m.max_abs_error)), repr(float(m.rms_error)),
                                     repr(float(m.rms_error_settled)), repr(float(m.cos_beta)),
                                     repr(float(m.wall_s))])
        fields = [f.name for f in dataclasses.fields(LearningSummary)]
        with summaries.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["law", *fields, "stopped"])
            for name, result in self.results.items():
                summary = dataclasses.asdict(result.summary())
                writer.writerow([name, *[repr(summary[k]) if isinstance(summary[k], float) else summary[k]
                                         for k in fields], result.stopped])
        return [trials, summaries]

    def plot(self):
        """Max |e| and RMS error per trial of every law, a matplotlib ``Figure``."""
        return convergence_figure({name: result.metrics for name, result in self.results.items()}, self.unit,
                                  self.settled_after_s)

    def table(self) -> str:
        """Each law's RMS errors (with no input, trial 1, final, at trial ``EARLY_TRIAL``), its reductions and the
        trial it settles from, as text."""
        lines = [f"{'law':<14} {'zero input':>10} {'trial 1':>9} {'final':>9} {'vs 1st':>7} {'vs zero':>7} "
                 f"{'trial ' + str(EARLY_TRIAL):>9} {'settles':>7}"]
        for name, result in self.results.items():
            m = result.summary()
            lines.append(f"{name:<14} {m.rms_zero_input:>10.4g} {m.rms_first:>9.4g} {m.rms_final:>9.4g} "
                         f"{m.reduction_vs_first:>6.3g}x {m.reduction_vs_zero_input:>6.3g}x "
                         f"{m.rms_at_early_trial:>9.4g} {m.settling_trial:>7d}" + ("  (stopped)" if result.stopped
                                                                                  else ""))
        lines.append(f"(RMS errors{' in ' + self.unit if self.unit else ''}; 'settles': first trial from which the "
                     "RMS stays within 10 % of the final one)")
        return "\n".join(lines)


def compare_laws(data: dict[str, Any], laws: list[str], out: Path, progress: bool = False, plots: bool = True,
                 on_result: Callable[[str, RunResult], None] | None = None) -> Comparison:
    """Run each of ``laws`` on the configuration ``data`` (nested dictionaries; each law with its own defaults
    for the keys ``data`` leaves out, ``for_law``) into ``out/<law>/``, resuming what is there.

    Parameters
    ----------
    data : dict
        The configuration's tables.
    laws : list of str
        Registered law names.
    out : Path
        The folder whose ``<law>/`` subfolders hold the runs.
    progress, plots : bool
        A progress bar on a terminal; each run's figures.
    on_result : callable, optional
        Called with each law's name and run as it finishes (one that ran at least a trial).

    Returns
    -------
    Comparison
        A law whose configuration is refused, or whose run stops, is in ``failures``; a stopped one keeps its
        finished trials in ``results``.

    Examples
    --------
    gradient-cg does not take a rate limit: refused, the others run.

    >>> import pyilc, pathlib, tempfile
    >>> data = {"trials": 2, "plant": {"stop_time": 1.0, "input_rate_max": 50.0}, "law": {"lead_samples": 50}}
    >>> comparison = pyilc.compare_laws(data, ["pd", "gradient-cg"], pathlib.Path(tempfile.mkdtemp()), plots=False)
    >>> list(comparison.results), comparison.failures["gradient-cg"][:57]
    (['pd'], 'not run: plant.input_rate_max = 50.0: gradient-cg does no')
    """
    comparison = Comparison()
    tracked: list[str] = []
    for name in laws:
        try:
            config = for_law(data, name)
            result = IlcRun(config, Path(out) / name).run(progress=progress, plots=plots)
        except (ConfigError, IdentificationError, RunFolderError) as exc:  # refused before its first trial
            comparison.failures[name] = f"not run: {exc}"
            continue
        except RunStoppedError as exc:
            comparison.failures[name] = str(exc)
            if exc.result is None:
                continue
            result = exc.result
        comparison.results[name] = result
        tracked, comparison.settled_after_s = list(config.plant.tracked), config.settled_after_s
        if result.metrics and on_result is not None:
            on_result(name, result)
    if comparison.results:
        comparison.unit = common_unit(next(iter(comparison.results.values())).units, tracked)
    return comparison
