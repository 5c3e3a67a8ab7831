"""The trajectory linearisation's columns on a Dask cluster whose workers
share nothing with the client (``conftest.dask_cluster``): ``pyilc run
--scheduler`` gives the numbers this process gives alone, bit for bit, the
FMU and the exogenous inputs shipped to the workers (the client names them by
paths relative to its own folder, which the workers cannot see); a
configuration with no columns to run is refused before anything is written."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import dask_cluster

from pyilc.cluster import ShippedFile, connect
from pyilc.errors import ConfigError

CONFIG = """
trials = 3
[plant]
fmu = "fmus/arm.fmu"
step_size = 0.01
stop_time = 1.0
record = []
exogenous_file = "inputs/dist.csv"
disturbance = ""
[plant.parameters]
hub_coulomb = 0.05
b_hub = 0.01
[reference]
kind = "smooth-sine"
[law]
name = "norm-optimal"
linearisation = "trajectory"
model_update = "every-trial"
"""


def history_without_times(folder: Path) -> list[dict]:
    with (folder / "history.csv").open() as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]



@pytest.fixture
def client_folder(fmus, tmp_path, monkeypatch):
    folder = tmp_path / "client"
    (folder / "fmus").mkdir(parents=True)
    (folder / "inputs").mkdir()
    shutil.copy(fmus[2], folder / "fmus" / "arm.fmu")
    t = np.linspace(0.0, 1.0, 11)
    np.savetxt(folder / "inputs" / "dist.csv", np.column_stack([t, 0.02 * np.sin(2 * np.pi * t)]), delimiter=",",
               header="time,tau_dist", comments="")
    (folder / "run.toml").write_text(CONFIG)
    monkeypatch.chdir(folder)
    return folder


def pyilc(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pyilc", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def test_the_columns_on_a_shared_nothing_cluster_are_this_processes_bit_for_bit(client_folder, tmp_path):
    alone = pyilc("run", "--config", "run.toml", "--out", "alone", "--no-plots", "--quiet", cwd=client_folder)
    assert alone.returncode == 0, alone.stderr
    with dask_cluster(tmp_path / "cluster", workers=2) as (address, _):
        shared = pyilc("run", "--config", "run.toml", "--out", "shared", "--no-plots", "--quiet", "--scheduler",
                       address, cwd=client_folder)
        # the workers opened copies of the client's files, named by their contents, in their own folders
        for name in ("fmus/arm.fmu", "inputs/dist.csv"):
            data = (client_folder / name).read_bytes()
            copy = ShippedFile.of(name, data)
            found = list((tmp_path / "cluster").glob(f"worker*/**/pyilc-files/{copy.sha256}{copy.suffix}"))
            assert found and all(f.read_bytes() == data for f in found), found
    assert shared.returncode == 0, shared.stderr
    shared_rows, alone_rows = (history_without_times(client_folder / name) for name in ("shared", "alone"))
    steps = [int(row.pop("fmu_steps")) for row in shared_rows], [int(row.pop("fmu_steps")) for row in alone_rows]
    assert shared_rows == alone_rows
    assert (client_folder / "shared" / "u_final.csv").read_bytes() == (client_folder / "alone" / "u_final.csv").read_bytes()
    details = json.loads((client_folder / "shared" / "summary.json").read_text())["law_details"]["trajectory_model"]
    assert details["columns_ran_in"] == f"this process and the 2 worker threads of the Dask scheduler {address}"
    alone_details = json.loads((client_folder / "alone" / "summary.json").read_text())["law_details"]
    assert alone_details["trajectory_model"]["columns_ran_in"] == "this process"
    # each worker runs the trial linearised about once per change (central differences: two) to save its states
    assert details["scheme"] == "central"
    assert np.subtract(*steps).tolist() == [0] + [2 * 2 * 100] * 2, steps


def test_a_scheduler_for_a_law_without_columns_is_refused_before_anything_is_written(client_folder):
    (client_folder / "pulse.toml").write_text(CONFIG.replace('linearisation = "trajectory"\n', "")
                                              .replace("hub_coulomb = 0.05\nb_hub = 0.01\n", ""))
    done = pyilc("run", "--config", "pulse.toml", "--out", "out", "--scheduler", "tcp://127.0.0.1:1",
                 cwd=client_folder)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "law.options.linearisation = 'pulse' has none to run" in done.stderr
    assert not (client_folder / "out").exists()


def test_no_scheduler_at_the_address_is_one_line_and_writes_nothing(client_folder):
    done = pyilc("run", "--config", "run.toml", "--out", "out", "--scheduler", "tcp://127.0.0.1:9",
                 cwd=client_folder)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "no Dask scheduler answers at tcp://127.0.0.1:9" in done.stderr
    assert not (client_folder / "out").exists()


def test_without_dask_the_message_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as where the sweep extra is not installed
    with pytest.raises(ConfigError, match=r'which is not installed: pip install "pyilc\[sweep\]"'):
        with connect("tcp://127.0.0.1:9"):
            pass
