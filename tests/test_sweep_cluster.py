"""Sweeps on a real Dask cluster whose workers share nothing with the client
but the installed environment: a scheduler and two workers started with
Dask's own ``dask scheduler`` / ``dask worker`` in a folder of their own,
the sweep naming its FMU, CSV reference and exogenous inputs by paths relative to the
client's folder. Every point equals a local run and its files come back;
a worker killed during the sweep loses nothing."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import dask_cluster

from pyilc.cluster import check_worker_versions
from pyilc.experiment.config import ConfigError, from_dict, with_settings
from pyilc.run.runner import IlcRun
from pyilc.run.sweep import load_sweep, point_id, run_sweep

SWEEP = """
trials = {trials}
[plant]
fmu = "fmus/arm.fmu"
stop_time = {stop_time}
step_size = 0.002
exogenous_file = "refs/load.csv"
disturbance = ""
[reference]
kind = "csv"
file = "refs/y_d.csv"
[law]
lead_samples = 20
[sweep]
laws = ["ocl-pd", "ocl-pd-beta"]
[sweep.grid]
"law.phi2" = [0.1, 0.2]
"plant.parameters.m_tip" = [0.1, 0.3]
"""


@pytest.fixture
def cluster(tmp_path):
    """A shared-nothing Dask cluster of two workers (``dask_cluster``)."""
    with dask_cluster(tmp_path / "cluster", workers=2) as started:
        yield started


@pytest.fixture
def client_folder(fmus, tmp_path, monkeypatch):
    """The client's folder: the FMU, a CSV reference and exogenous inputs under relative paths."""
    folder = tmp_path / "client"
    (folder / "fmus").mkdir(parents=True)
    (folder / "refs").mkdir()
    shutil.copy(fmus[2], folder / "fmus" / "arm.fmu")
    t = np.linspace(0.0, 6.0, 61)
    np.savetxt(folder / "refs" / "y_d.csv", np.column_stack([t, np.sin(np.pi * t / 3)]), delimiter=",",
               header="time,tip_angle", comments="")
    np.savetxt(folder / "refs" / "load.csv", np.column_stack([t, 0.01 * np.cos(np.pi * t)]), delimiter=",",
               header="time,tau_dist", comments="")
    monkeypatch.chdir(folder)
    return folder


def rows(out: Path) -> list[dict]:
    with (out / "results.csv").open() as f:
        return list(csv.DictReader(f))


def test_a_sweep_on_workers_that_share_nothing_equals_local_runs(cluster, client_folder):
    address, _ = cluster
    (client_folder / "sweep.toml").write_text(SWEEP.format(trials=3, stop_time=0.5))
    spec = load_sweep("sweep.toml")
    out = client_folder / "out"
    summary = run_sweep(spec, out, scheduler=address, progress=False)
    recorded = rows(out)
    assert len(recorded) == 8 and all(r["status"] == "ok" for r in recorded), [r["error"] for r in recorded]
    assert summary.ok == 8
    for r in recorded:
        point = {"law.name": r["law"], **json.loads(r["settings"])}
        local = IlcRun(from_dict(with_settings(spec.base, point)), client_folder / "local" / r["point"]).run(
            progress=False)
        assert float(r["rms_final"]) == pytest.approx(local.metrics[-1].rms_error, rel=1e-12, abs=0)
        folder = out / "points" / r["point"]
        with (folder / "history.csv").open() as f:
            history = list(csv.DictReader(f))
        assert [float(h["rms_error"]) for h in history] == [m.rms_error for m in local.metrics]
        assert (folder / "u_final.csv").read_text() == (client_folder / "local" / r["point"] / "u_final.csv").read_text()
        kept = json.loads((folder / "summary.json").read_text())["config"]
        assert kept["plant"]["fmu"] == "fmus/arm.fmu" and kept["reference"]["file"] == "refs/y_d.csv"
        assert kept["plant"]["exogenous_file"] == "refs/load.csv"


@pytest.mark.slow
def test_a_worker_killed_during_the_sweep_loses_nothing(cluster, client_folder):
    address, workers = cluster
    (client_folder / "sweep.toml").write_text(SWEEP.format(trials=12, stop_time=6.0))
    spec = load_sweep("sweep.toml")
    out = client_folder / "out"
    failure = []
    sweep = threading.Thread(target=lambda: failure.append(_catch(run_sweep, spec, out, scheduler=address,
                                                                   progress=False)))
    sweep.start()
    deadline = time.monotonic() + 300
    while not ((out / "results.csv").exists() and rows(out)) and time.monotonic() < deadline:
        time.sleep(0.05)
    workers[1].kill()  # in the middle of a point on the other worker
    sweep.join(timeout=600)
    assert not sweep.is_alive() and failure == [None], failure
    first = rows(out)
    assert {r["point"] for r in first} == {point_id(p) for p in spec.points()}  # every point recorded
    assert all(r["status"] in ("ok", "lost") for r in first), [r["error"] for r in first]
    run_sweep(spec, out, scheduler=address, progress=False)  # completes what is missing
    latest = {r["point"]: r for r in rows(out)}
    assert len(latest) == 8 and all(r["status"] == "ok" for r in latest.values())
    assert all((out / "points" / p / "history.csv").is_file() for p in latest)


def _catch(function, *args, **kwargs):
    try:
        function(*args, **kwargs)
    except Exception as exc:  # reported to the test thread
        return exc
    return None


def test_workers_with_other_versions_are_refused_by_name():
    class Client:
        def run(self, function):
            mine = function()
            return {"tcp://10.0.0.1:1": mine, "tcp://10.0.0.2:2": {**mine, "fmpy": "0.0.1"}}

    with pytest.raises(ConfigError, match=r"client's pyilc .* and fmpy .*tcp://10.0.0.2:2: pyilc .*, fmpy 0.0.1"):
        check_worker_versions(Client())


def test_a_sweep_in_which_every_point_fails_exits_non_zero(fmus, tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f"trials = 2\n[plant]\nfmu = \"{fmus[2]}\"\nstop_time = 0.2\nstep_size = 0.002\n[law]\n"
                     "lead_samples = 5\n[sweep]\nlaws = [\"ocl-pd\"]\n[sweep.grid]\n"
                     "\"plant.parameters.m_tip\" = [-1.0, -2.0]\n")
    proc = subprocess.run([sys.executable, "-m", "pyilc", "sweep", "--config", str(sweep), "--workers", "1",
                           "--out", str(tmp_path / "out"), "--quiet"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1 and "every one of the 2 points failed" in proc.stderr
    assert "No artists" not in proc.stderr and (tmp_path / "out" / "sweep.png").stat().st_size > 5_000
