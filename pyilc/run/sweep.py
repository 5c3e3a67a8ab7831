"""Sweeps: many independent ILC runs (a grid and/or a random sample over
gains and plant parameters, for one or several laws) on Dask.

Each point is a full ``pyilc run`` in its own worker process with its own
FMU instance. Locally by default (a ``LocalCluster`` on all cores), or on any
Dask cluster given its scheduler address: the same code, Dask's own
scheduler and workers, which share nothing with the client but the
installed environment. The client ships what a point needs (the files that
define the run: the FMU, a CSV reference, exogenous inputs, an initial
input; their bytes, content-hashed, so each worker stores each file
once in its local directory) and brings back what a point makes (its
``history.csv``, ``u_final.csv`` and ``summary.json`` land in the client's
``points/<id>/``; the trial files are removed on the worker with its
temporary run folder: 30 trials of the arm are about 8 MB a point).

Every point's row is appended to ``results.csv`` the moment it finishes, so
a re-run skips every point already recorded. A point that fails in itself
(a bad parameter, a divergence, ...) is recorded as ``failed`` with its
error and the sweep goes on (delete its row to try it again); a point whose
workers died under it more often than Dask retries is recorded as ``lost``
with the reason and is run again by the next run of the sweep.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import hashlib
import itertools
import json
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ..cluster import WORKER_TIMEOUT_S, ShippedFile, as_completed, connect, local_paths, require_dask, worker_directory
from ..experiment.config import ConfigError, RunConfig, defining_files, from_dict, law_data, read_toml, with_settings
from ..signals import SETTLED_AFTER_S
from .history import final_settled_column
from .plots import heatmap_figure, save as save_figure, sweep_figure
from .runner import IlcRun

def result_fields(settled_after_s: float = SETTLED_AFTER_S) -> tuple[str, ...]:
    """The columns of ``results.csv``, the final settled RMS from ``settled_after_s`` on (s)."""
    return ("point", "status", "law", "settings", "rms_first", "rms_final", "reduction", "max_abs_final",
            final_settled_column(settled_after_s), "trials", "error")


@dataclass
class SweepSpec:
    """What to sweep: the base run configuration, the laws, a grid and a
    random sample (keys are dotted config paths such as ``law.phi2`` or
    ``plant.parameters.m_tip``)."""

    base: dict[str, Any]
    laws: list[str]
    grid: dict[str, list[Any]] = field(default_factory=dict)
    random: dict[str, tuple[float, float]] = field(default_factory=dict)
    samples: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        if "settled_after_s" in self.grid or "settled_after_s" in self.random:
            raise ConfigError("sweep.grid / sweep.random cannot vary settled_after_s: it names a column of "
                              "results.csv, one time for the whole sweep; set it in the base configuration")

    @property
    def settled_after_s(self) -> float:
        """Where every point's settled RMS starts, s (the base configuration's ``settled_after_s``)."""
        return float(self.base.get("settled_after_s", SETTLED_AFTER_S))

    def points(self) -> list[dict[str, Any]]:
        """Every point as {dotted key: value}, laws included."""
        keys = list(self.grid)
        rng = np.random.default_rng(self.seed)
        randoms = [{k: float(rng.uniform(lo, hi)) for k, (lo, hi) in self.random.items()}
                   for _ in range(self.samples)] or [{}]
        out = []
        for law in self.laws:
            for values in itertools.product(*[self.grid[k] for k in keys]):
                for extra in randoms:
                    out.append({"law.name": law, **dict(zip(keys, values)), **extra})
        return out


def load_sweep(path: Path | str) -> SweepSpec:
    """Read a sweep file: a run configuration with a ``[sweep]`` table."""
    data = read_toml(path, "sweep file")
    sweep = data.pop("sweep", None)
    if not isinstance(sweep, dict):
        raise ConfigError(f"{path} has no [sweep] table")
    unknown = set(sweep) - {"laws", "grid", "random", "samples", "seed"}
    if unknown:
        raise ConfigError(f"unknown key(s) sweep.{', sweep.'.join(sorted(unknown))}")
    base_law = data.get("law", {}).get("name", RunConfig().law.name)
    spec = SweepSpec(base=data, laws=list(sweep.get("laws", [base_law])), grid=dict(sweep.get("grid", {})),
                     random={k: tuple(v) for k, v in sweep.get("random", {}).items()},
                     samples=int(sweep.get("samples", 0)), seed=int(sweep.get("seed", 0)))
    for key, values in spec.grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"sweep.grid.{key} must be a non-empty list")
    for key, bounds in spec.random.items():
        if len(bounds) != 2 or not bounds[0] <= bounds[1]:
            raise ConfigError(f"sweep.random.{key} = {list(bounds)} must be [low, high] with low <= high")
    if spec.random and spec.samples < 1:
        raise ConfigError("sweep.samples must be >= 1 when sweep.random is given")
    from_dict(copy.deepcopy(data))  # the base configuration itself must be valid
    return spec


def point_data(base: dict[str, Any], point: dict[str, Any]) -> dict[str, Any]:
    """The nested configuration of ``point``: ``base`` set to the point's law (``law_data``: the keys only other
    laws have left out), then the point's settings."""
    return with_settings(law_data(base, point["law.name"]), point)


def point_id(point: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(point, sort_keys=True).encode()).hexdigest()[:12]


def point_row(point: dict[str, Any]) -> dict[str, Any]:
    """The columns of ``results.csv`` that name a point: its id, law and other settings."""
    return {"point": point_id(point), "law": point["law.name"],
            "settings": json.dumps({k: v for k, v in point.items() if k != "law.name"}, sort_keys=True)}


POINT_FILES = ("history.csv", "u_final.csv", "summary.json")
"""What a point brings back from its worker into ``points/<id>/``."""


def run_point(base: dict[str, Any], point: dict[str, Any], files: dict[str, tuple[ShippedFile, bytes]]) -> dict[str, Any]:
    """One point: a full ILC run in this (worker) process, on local copies
    of the shipped files (``files``: each configuration key naming one to
    the file and its bytes, as ``Cluster.ship`` made them), in a temporary
    run folder; the row carries the texts of ``POINT_FILES`` back. Never
    raises: a failure comes back as a row with its error."""
    row = point_row(point)
    try:
        config = from_dict(with_settings(point_data(base, point), local_paths(files)))
        with tempfile.TemporaryDirectory(dir=worker_directory(), prefix="pyilc-point-") as folder:
            try:
                result = IlcRun(config, Path(folder) / "run").run(progress=False)
            finally:
                row["files"] = {name: (Path(folder) / "run" / name).read_text()
                                for name in POINT_FILES if (Path(folder) / "run" / name).exists()}
        metrics = result.metrics
        first, last = metrics[0], metrics[-1]
        row.update(status="ok", rms_first=first.rms_error, rms_final=last.rms_error,
                   reduction=first.rms_error / last.rms_error, max_abs_final=last.max_abs_error,
                   trials=len(metrics), error="")
        row[final_settled_column(config.settled_after_s)] = last.rms_error_settled
    except Exception as exc:  # recorded, not raised: one bad point must not stop a sweep
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    return row


def finished_points(results: Path) -> set[str]:
    """Points whose latest row in ``results`` is ``ok`` or ``failed``
    (``lost`` points are run again)."""
    latest = {row["point"]: row["status"] for row in _rows(results)} if results.exists() else {}
    return {point for point, status in latest.items() if status in ("ok", "failed")}


def _append(results: Path, row: dict[str, Any], fields: tuple[str, ...]) -> None:
    new = not results.exists()
    with results.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        if new:
            writer.writeheader()
        writer.writerow({k: row.get(k, "") for k in fields})


def _check_columns(results: Path, fields: tuple[str, ...]) -> None:
    """A ``results.csv`` there already has the sweep's columns (ConfigError naming the difference otherwise)."""
    if not results.exists():
        return
    with results.open(newline="") as f:
        header = tuple(next(csv.reader(f), []))
    if header != fields:
        raise ConfigError(f"{results}'s columns ({', '.join(header)}) are not this sweep's ({', '.join(fields)}): "
                          "a sweep written with another settled_after_s or by another pyilc; use another --out")


def _keep_point_files(out: Path, row: dict[str, Any], originals: dict[str, str]) -> None:
    """Write a point's returned files into ``out/points/<id>/``; its
    summary's configuration names the client's files (``originals``, by
    configuration key), not the worker's copies."""
    files = row.pop("files", {})
    if not files:
        return
    folder = out / "points" / row["point"]
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        if name == "summary.json":
            summary = json.loads(text)
            for key, path in originals.items():
                table, _, setting = key.partition(".")
                summary["config"][table][setting] = path
            text = json.dumps(summary, indent=2)
        (folder / name).write_text(text)


def run_sweep(spec: SweepSpec, out: Path, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, worker_timeout_s: float = WORKER_TIMEOUT_S) -> SweepResult:
    """Run every point not yet finished in ``out``; returns its summary
    (also written as ``summary.json``, its figures as ``sweep.png`` and
    ``heatmap.png``).

    With ``scheduler`` (a Dask scheduler's address) at least one worker
    must join within ``worker_timeout_s``; every worker must run the
    client's pyilc and fmpy versions (ConfigError naming both otherwise).
    """
    require_dask("pyilc sweep runs its points on Dask")
    out = Path(out)
    results = out / "results.csv"
    fields = result_fields(spec.settled_after_s)
    _check_columns(results, fields)
    done = finished_points(results)
    todo = [p for p in spec.points() if point_id(p) not in done]
    refused, configs = {}, {}
    for p in todo:  # each point checked here on the client; a configuration refused here is not shipped
        try:
            configs[point_id(p)] = from_dict(point_data(spec.base, p))
        except ConfigError as exc:
            refused[point_id(p)] = f"{type(exc).__name__}: {exc}"
    out.mkdir(parents=True, exist_ok=True)
    with connect(scheduler, workers, worker_timeout_s) as cluster:
        futures, originals = {}, {}
        for p in todo:
            pid = point_id(p)
            row = point_row(p)
            if pid in refused:
                _append(results, {**row, "status": "failed", "error": refused[pid]}, fields)
                continue
            originals[pid] = defining_files(configs[pid])  # what the point's worker needs
            try:
                files = cluster.ship(originals[pid])
            except OSError as exc:
                _append(results, {**row, "status": "failed", "error": f"{type(exc).__name__}: {exc}"}, fields)
                continue
            futures[cluster.submit(run_point, spec.base, p, files)] = row
        bar = tqdm(total=len(futures), unit="point", desc=f"sweep ({len(done)} done before)", leave=False,
                   disable=not progress or None)
        for future in as_completed(list(futures)):
            try:
                row = future.result()
            except Exception as exc:  # the point's workers died under it (Dask retried it already)
                row = {**futures[future], "status": "lost", "error": f"{type(exc).__name__}: {exc}"}
            _keep_point_files(out, row, originals.get(row["point"], {}))
            _append(results, row, fields)
            bar.update()
        bar.close()
    result = summarise(results)
    (out / "summary.json").write_text(json.dumps(result.to_dict(), indent=2))
    save_figure(result.plot(), out / "sweep.png")
    heatmap = result.heatmap()
    if heatmap is not None:
        save_figure(heatmap, out / "heatmap.png")
    return result


def _rows(results: Path) -> list[dict[str, Any]]:
    with results.open() as f:
        return list(csv.DictReader(f))


def latest_rows(results: Path) -> list[dict[str, Any]]:
    """Each point's latest row (a re-run appends a new row for a lost point)."""
    latest: dict[str, dict[str, Any]] = {}
    for row in _rows(results) if results.exists() else []:
        latest[row["point"]] = row
    return list(latest.values())


@dataclass(frozen=True)
class LawBest:
    """A law's best gains over a sweep's plant settings.

    Attributes
    ----------
    best_gains : dict
        The swept keys that are not the plant's (``law.phi2``, ...), with the
        values whose worst final RMS error over the plant settings is the
        smallest.
    worst_final_rms : float
        That worst final RMS error (the tracked outputs' unit).
    worst_case_plant : dict
        The plant setting (``plant.parameters.m_tip``, ...) where those gains
        do worst; empty when the sweep varies no plant key.
    """

    best_gains: dict[str, Any]
    worst_final_rms: float
    worst_case_plant: dict[str, Any]


@dataclass(frozen=True)
class SweepResult:
    """A sweep's summary, from the latest row of each point in its
    ``results.csv`` (``summary.json`` is ``to_dict()``).

    Attributes
    ----------
    results : Path
        The sweep's ``results.csv``, a row per finished point.
    points : int
        The points recorded.
    ok : int
        The points that ran to the end.
    failed : list of dict
        The rows of the points that failed or were lost (``status``,
        ``error``, ...).
    laws : dict of str to LawBest
        Each law with a finished point, its best gains.

    Examples
    --------
    ``run_sweep`` returns one; ``summarise`` reads one from a sweep's folder:

    >>> import pathlib, tempfile
    >>> from pyilc.run.sweep import summarise
    >>> result = summarise(pathlib.Path(tempfile.mkdtemp()) / "results.csv")  # no point yet
    >>> result.points, result.ok, result.laws
    (0, 0, {})
    """

    results: Path
    points: int
    ok: int
    failed: list[dict[str, Any]]
    laws: dict[str, LawBest]

    def finished_rows(self) -> list[dict[str, Any]]:
        """The latest row of every point that ran to the end."""
        return [r for r in latest_rows(self.results) if r["status"] == "ok"]

    def to_dict(self) -> dict[str, Any]:
        """``summary.json``'s contents."""
        return {"points": self.points, "ok": self.ok, "failed": self.failed,
                "laws": {law: dataclasses.asdict(best) for law, best in self.laws.items()}}

    def plot(self):
        """``sweep.png``'s Figure: the final RMS error of every finished point against the first swept plant key."""
        return sweep_figure(self.finished_rows())

    def heatmap(self):
        """``heatmap.png``'s Figure (final RMS over the first two swept keys, a panel per law), or None with
        fewer than two swept keys."""
        return heatmap_figure(self.finished_rows())


def summarise(results: Path) -> SweepResult:
    """Per law: the gains whose worst final RMS over the plant settings is the
    smallest, and the plant setting where those gains do worst."""
    rows = latest_rows(results)
    laws = {}
    for law in sorted({r["law"] for r in rows}):
        groups: dict[str, list[dict]] = {}
        for r in rows:
            if r["law"] != law or r["status"] != "ok":
                continue
            settings = json.loads(r["settings"])
            gains = json.dumps({k: v for k, v in settings.items() if not k.startswith("plant.")}, sort_keys=True)
            groups.setdefault(gains, []).append(r)
        if not groups:
            continue
        scored = {g: max(rs, key=lambda r: float(r["rms_final"])) for g, rs in groups.items()}
        best = min(scored, key=lambda g: float(scored[g]["rms_final"]))
        worst = scored[best]
        laws[law] = LawBest(json.loads(best), float(worst["rms_final"]),
                            {k: v for k, v in json.loads(worst["settings"]).items() if k.startswith("plant.")})
    return SweepResult(Path(results), len(rows), sum(r["status"] == "ok" for r in rows),
                       [r for r in rows if r["status"] != "ok"], laws)
