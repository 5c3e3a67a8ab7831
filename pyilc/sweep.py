"""Sweeps: many independent ILC runs (a grid and/or a random sample over
gains and plant parameters, for one or several laws) on Dask.

Each point is a full ``pyilc run`` in its own worker process with its own
FMU instance. Locally by default (a ``LocalCluster`` on all cores), or on any
Dask cluster given its scheduler address: the same code, Dask's own
scheduler and workers. Every point's row is appended to ``results.csv`` the
moment it finishes, so a re-run skips every point already recorded; a point
that fails is recorded with its error and the sweep goes on (delete its row
to try it again).
"""

from __future__ import annotations

import copy
import csv
import hashlib
import itertools
import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .config import ConfigError, RunConfig, from_dict, read_toml, with_settings
from .plots import plot_heatmap, plot_sweep
from .runner import IlcRun

RESULT_FIELDS = ("point", "status", "law", "settings", "rms_first", "rms_final", "reduction", "max_abs_final",
                 "rms_after_0.5s_final", "trials", "error")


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


def point_id(point: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(point, sort_keys=True).encode()).hexdigest()[:12]


def run_point(base: dict[str, Any], point: dict[str, Any], out_dir: str) -> dict[str, Any]:
    """One point: a full ILC run in this (worker) process. Never raises: a
    failure comes back as a row with its error."""
    row = {"point": point_id(point), "law": point["law.name"],
           "settings": json.dumps({k: v for k, v in point.items() if k != "law.name"}, sort_keys=True)}
    try:
        config = from_dict(with_settings(base, point))
        metrics = IlcRun(config, Path(out_dir) / row["point"]).run(progress=False).metrics
        first, last = metrics[0], metrics[-1]
        row.update(status="ok", rms_first=first.rms_error, rms_final=last.rms_error,
                   reduction=first.rms_error / last.rms_error, max_abs_final=last.max_abs_error,
                   trials=len(metrics), error="")
        row["rms_after_0.5s_final"] = last.rms_error_after_half_s
    except Exception as exc:  # recorded, not raised: one bad point must not stop a sweep
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    return row


def finished_points(results: Path) -> set[str]:
    """Points already recorded in ``results`` (finished or failed)."""
    if not results.exists():
        return set()
    with results.open() as f:
        return {row["point"] for row in csv.DictReader(f)}


def _append(results: Path, row: dict[str, Any]) -> None:
    new = not results.exists()
    with results.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=RESULT_FIELDS)
        if new:
            writer.writeheader()
        writer.writerow({k: row.get(k, "") for k in RESULT_FIELDS})


def run_sweep(spec: SweepSpec, out: Path, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True) -> dict[str, Any]:
    """Run every point not yet finished in ``out``; returns the summary."""
    from distributed import Client, LocalCluster, as_completed
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = out / "results.csv"
    done = finished_points(results)
    todo = [p for p in spec.points() if point_id(p) not in done]
    if scheduler:
        client, cluster = Client(scheduler), None
    else:
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        futures = [client.submit(run_point, spec.base, p, str(out / "points"), pure=False) for p in todo]
        for n, future in enumerate(as_completed(futures), start=1):
            row = future.result()
            _append(results, row)
            if progress and sys.stderr.isatty():
                sys.stderr.write(f"\r{n}/{len(todo)} points ({len(done)} done before)")
                sys.stderr.flush()
        if progress and sys.stderr.isatty() and todo:
            sys.stderr.write("\n")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    summary = summarise(results)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    rows = [r for r in _rows(results) if r["status"] == "ok"]
    plot_sweep(rows, out / "sweep.png")
    plot_heatmap(rows, out / "heatmap.png")
    return summary


def _rows(results: Path) -> list[dict[str, Any]]:
    with results.open() as f:
        return list(csv.DictReader(f))


def summarise(results: Path) -> dict[str, Any]:
    """Per law: the gains whose worst final RMS over the plant settings is the
    smallest, and the plant setting where those gains do worst."""
    rows = _rows(results)
    summary: dict[str, Any] = {"points": len(rows), "failed": [r for r in rows if r["status"] != "ok"], "laws": {}}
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
        summary["laws"][law] = {
            "best_gains": json.loads(best), "worst_final_rms": float(worst["rms_final"]),
            "worst_case_plant": {k: v for k, v in json.loads(worst["settings"]).items() if k.startswith("plant.")},
        }
    return summary
