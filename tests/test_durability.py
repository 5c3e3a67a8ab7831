"""The run folder's durability promise: every finished trial is on disk the
moment it finishes against a killed process (write and rename); the files
reach the disk itself in a group commit, at most once a second and when the
run ends or is interrupted, so a power loss loses at most the last second
of trials, which a resume runs again from the intact prefix. What every
trial shares is kept once per run (from format 2, ``trials/run.npz``); a
folder of format 1 or 2 still resumes (as it was) and exports; format 3
counts each trial's FMU steps."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from test_trust import errors_of, history_rows, run, short_data

from pyilc.export.run_export import export_run
from pyilc.run import group_commit
from pyilc.run.rundir import RUN_ARRAYS, RunFolder

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def whole(fmus, tmp_path_factory) -> Path:
    """An uninterrupted run of 6 trials."""
    out = tmp_path_factory.mktemp("durability") / "run"
    run(short_data(fmus[2], 6), out)
    return out


def copy_of(folder: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(folder, out)
    return out


def test_what_every_trial_shares_is_kept_once(whole):
    shared = np.load(whole / "trials" / "run.npz")
    assert sorted(shared.files) == sorted(RUN_ARRAYS)
    own = np.load(whole / "trials" / "trial_0003.npz")
    assert not set(own.files) & set(RUN_ARRAYS)
    assert "[run_folder]" in (whole / "config.toml").read_text()
    trial = RunFolder(whole).load_trial(3)  # both, by name
    np.testing.assert_array_equal(trial["time"], shared["time"])
    np.testing.assert_array_equal(trial["y"], own["y"])
    assert list(trial["output_names"]) == ["tip_angle"]


@pytest.mark.parametrize("damage", ["history's last row zero-filled", "last trial file zero-filled",
                                    "last trial file empty", "run.npz missing", "run.npz zero-filled"])
def test_what_a_power_loss_leaves_is_run_again_from_the_intact_prefix(fmus, whole, tmp_path, damage):
    """Files as a power loss leaves them where the last sync did not reach (the data not written although the size
    was, or a rename on disk before its file's blocks): the resume runs the trials after the intact prefix again and
    gives the uninterrupted history."""
    out = copy_of(whole, tmp_path)
    history, last = out / "history.csv", out / "trials" / "trial_0005.npz"
    if damage == "history's last row zero-filled":
        lines = history.read_bytes().splitlines(keepends=True)
        history.write_bytes(b"".join(lines[:-1]) + b"\0" * len(lines[-1]))
        kept = 5
    elif damage == "last trial file zero-filled":
        last.write_bytes(b"\0" * last.stat().st_size)
        kept = 5
    elif damage == "last trial file empty":
        last.write_bytes(b"")
        kept = 5
    elif damage == "run.npz missing":
        (out / "trials" / "run.npz").unlink()
        kept = 0
    else:
        path = out / "trials" / "run.npz"
        path.write_bytes(b"\0" * path.stat().st_size)
        kept = 0
    result = run(short_data(fmus[2], 6), out)
    assert f"the trials from trial {kept} on are run again ({kept} intact trials kept)" in result.notes[0]
    assert errors_of(history_rows(out)) == errors_of(history_rows(whole))


def recording_fsync(monkeypatch, delay_s: float = 0.0) -> list[tuple[float, str]]:
    """Every fsync the group commit makes: (when, the path), each after ``delay_s`` (a slow disk)."""
    synced: list[tuple[float, str]] = []
    real = group_commit.os.fsync

    def fsync(fd):
        time.sleep(delay_s)
        synced.append((time.monotonic(), group_commit.os.readlink(f"/proc/self/fd/{fd}")))
        real(fd)

    monkeypatch.setattr(group_commit.os, "fsync", fsync)
    return synced


def test_every_file_of_a_run_is_synced_once_in_the_background(fmus, tmp_path, monkeypatch):
    synced = recording_fsync(monkeypatch)
    out = tmp_path / "short"
    run(short_data(fmus[2], 6), out)
    names = [Path(p).name for _, p in synced]
    assert {f"trial_{i:04d}.npz" for i in range(6)} | {"history.csv", "run.npz", "config.toml", "u_final.csv",
                                                        "summary.json", "trials", "short"} <= set(names)
    files = [n for n in names if n not in ("trials", "short")]
    assert len(files) <= len(set(files)) + names.count("history.csv") - 1  # each file once (history.csv as appended)
    synced.clear()
    monkeypatch.setattr(group_commit, "SYNC_INTERVAL_S", 0.0)  # every write late at once: synced as it is written
    run(short_data(fmus[2], 3), tmp_path / "every")
    assert [Path(p).name for _, p in synced].count("history.csv") >= 3


def test_a_writer_faster_than_the_disk_is_held_back(tmp_path, monkeypatch):
    """A disk that takes 40 ms a sync and a writer adding a file every 5 ms: once the syncing lags by more than
    the interval (0.25 s here), the writer waits for it, so the writing goes at the disk's pace (without the wait
    the 60 files would be added in 0.3 s and the last one synced 2.1 s later); flush leaves nothing unsynced."""
    synced = recording_fsync(monkeypatch, 0.04)
    commit = group_commit.GroupCommit(0.25)
    started = time.monotonic()
    for i in range(60):
        path = tmp_path / f"f{i}"
        path.write_text("x")
        commit.add(path)
        time.sleep(0.005)
    writing = time.monotonic() - started
    commit.flush()
    assert sorted(p for _, p in synced) == sorted(str(tmp_path / f"f{i}") for i in range(60))
    assert writing > 1.2, writing  # held back: at least half the disk's 2.4 s
    assert time.monotonic() - started < 60 * 0.04 + 0.5  # and the whole takes the disk's time, not more


def test_an_interrupted_run_syncs_what_it_finished(fmus, tmp_path, monkeypatch):
    """Ctrl-C during trial 3: the group commit's last sync reaches trials 0-2 before the interrupt goes on."""
    from pyilc.experiment.config import from_dict
    from pyilc.run.runner import IlcRun
    synced = recording_fsync(monkeypatch)
    real = RunFolder.save_trial

    def save_trial(self, index, *args, **kwargs):
        if index == 3:
            raise KeyboardInterrupt
        real(self, index, *args, **kwargs)

    monkeypatch.setattr(RunFolder, "save_trial", save_trial)
    with pytest.raises(KeyboardInterrupt):
        IlcRun(from_dict(short_data(fmus[2], 6)), tmp_path / "run").run(progress=False)
    names = {Path(p).name for _, p in synced}
    assert {"trial_0000.npz", "trial_0001.npz", "trial_0002.npz", "history.csv"} <= names
    assert len(history_rows(tmp_path / "run")) == 3


STEPS_COLUMN = 9
"""history.csv's fmu_steps column (format 3), after trial, the errors, cos_beta, factor, wall_s and experiments."""


def without_fmu_steps(rows: list[list[str]]) -> list[list[str]]:
    return [r[:STEPS_COLUMN] + r[STEPS_COLUMN + 1:] for r in rows]


def drop_fmu_steps(folder: Path) -> None:
    """history.csv as formats 1 and 2 wrote it: no fmu_steps column."""
    import csv
    with (folder / "history.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0][STEPS_COLUMN] == "fmu_steps"
    with (folder / "history.csv").open("w", newline="") as f:
        csv.writer(f).writerows(without_fmu_steps(rows))


def as_format_1(folder: Path) -> None:
    """The folder as format 1 wrote it: every trial file with the arrays every trial shares, no trials/run.npz,
    no [run_folder] table in config.toml, no fmu_steps in history.csv."""
    shared = dict(np.load(folder / "trials" / "run.npz"))
    for path in folder.glob("trials/trial_*.npz"):
        own = dict(np.load(path))
        np.savez(path, time=shared["time"], **{k: v for k, v in own.items()},
                 **{k: shared[k] for k in RUN_ARRAYS if k != "time"})
    (folder / "trials" / "run.npz").unlink()
    text = (folder / "config.toml").read_text()
    (folder / "config.toml").write_text(text[:text.index("\n[run_folder]")] + "\n")
    drop_fmu_steps(folder)


def test_a_format_1_folder_resumes_as_format_1_and_exports(fmus, whole, tmp_path):
    out = copy_of(whole, tmp_path)
    for path in sorted(out.glob("trials/trial_*.npz"))[4:]:
        path.unlink()  # trials 4 and 5 lost: run again
    as_format_1(out)
    lines = (out / "history.csv").read_text().splitlines(keepends=True)
    (out / "history.csv").write_text("".join(lines[:5]))
    assert RunFolder(out).format == 1
    result = run(short_data(fmus[2], 6), out)
    assert errors_of(history_rows(out)) == errors_of(without_fmu_steps(history_rows(whole)))
    assert not (out / "trials" / "run.npz").exists() and "[run_folder]" not in (out / "config.toml").read_text()
    assert set(RUN_ARRAYS) <= set(np.load(out / "trials" / "trial_0005.npz").files)  # written as format 1 wrote
    assert result.metrics[-1].rms_error == float(history_rows(whole)[-1][2])
    export = export_run(out, tmp_path / "export")
    assert export.fmus[2].exists()


def test_a_format_2_folder_resumes_as_format_2_without_counting_fmu_steps(fmus, whole, tmp_path):
    out = copy_of(whole, tmp_path)
    drop_fmu_steps(out)
    (out / "config.toml").write_text((out / "config.toml").read_text().replace("format = 3", "format = 2"))
    lines = (out / "history.csv").read_text().splitlines(keepends=True)
    (out / "history.csv").write_text("".join(lines[:5]))  # trials 4 and 5 run again
    assert RunFolder(out).format == 2
    result = run(short_data(fmus[2], 6), out)
    assert errors_of(history_rows(out)) == errors_of(without_fmu_steps(history_rows(whole)))
    assert result.history.fmu_steps is None and "format = 2" in (out / "config.toml").read_text()


def with_law_table_of_then(text: str, law: str) -> str:
    """A ``config.toml`` text with its ``[law]`` table replaced by the one pyilc 0.1 wrote for the same run, before
    the laws' own keys moved into ``[law.options]`` (``tests/data``)."""
    head, rest = text.split("[law]\n")
    return head + (DATA / f"law_table_0.1_{law}.toml").read_text() + rest[rest.index("\n\n"):]


def test_a_folder_whose_config_predates_the_newer_keys_resumes(fmus, whole, tmp_path):
    """config.toml as pyilc wrote it before plant.input_rate_max and law.linearisation existed, its [law] table
    with every law's keys: the run resumes with their values of then (no rate limit, the pulse model) to the
    uninterrupted history."""
    out = copy_of(whole, tmp_path)
    text = (out / "config.toml").read_text()
    assert "input_rate_max = inf\n" in text and 'options = { angle = "latest" }' in text
    then = with_law_table_of_then(text, "ocl-pd-beta")
    assert 'linearisation = "pulse"\n' in then and 'angle = "latest"\n' in then
    then = then.replace("input_rate_max = inf\n", "").replace('linearisation = "pulse"\n', "")
    (out / "config.toml").write_text(then)
    lines = (out / "history.csv").read_text().splitlines(keepends=True)
    (out / "history.csv").write_text("".join(lines[:5]))  # trials 4 and 5 run again
    run(short_data(fmus[2], 6), out)
    assert errors_of(history_rows(out)) == errors_of(history_rows(whole))


def test_each_trial_counts_its_fmu_steps(whole):
    """Format 3: a PD-family trial is its N = 500 steps, nothing more."""
    import csv
    with (whole / "history.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["fmu_steps"]) for r in rows] == [500] * 6 and "format = 3" in (whole / "config.toml").read_text()


def test_runs_killed_at_random_moments_resume_to_the_uninterrupted_history(fmus, tmp_path):
    """kill -9 of `pyilc run` at moments spread over its trials, then the same command again, until it finishes:
    the history is the uninterrupted run's, bit for bit (but the wall times)."""
    import os
    import random
    import signal
    import subprocess
    import sys
    import time
    from pyilc.experiment.config import from_dict, to_toml
    data = short_data(fmus[2], 40)
    config = tmp_path / "run.toml"
    config.write_text(to_toml(from_dict(data)))
    expected = tmp_path / "whole"
    run(data, expected)
    out = tmp_path / "killed"
    command = [str(Path(sys.executable).with_name("pyilc")), "run", "--config", str(config), "--out", str(out),
               "--no-plots", "--quiet"]
    chance, kills = random.Random(3), 0
    for _ in range(40):
        proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        rows = len(history_rows(out)) if (out / "history.csv").exists() else 0
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline and \
                (not (out / "history.csv").exists() or len(history_rows(out)) <= rows):
            time.sleep(0.005)
        time.sleep(chance.uniform(0.0, 0.03))
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            kills += 1
        proc.wait()
        if (out / "summary.json").exists() and len(history_rows(out)) == 40:
            break
    assert kills >= 3
    assert errors_of(history_rows(out)) == errors_of(history_rows(expected))


def test_a_trial_file_keeps_the_measured_output_only_where_noise_made_it_differ(fmus, whole, tmp_path):
    """e_measured is never stored (reference - y_measured, derived bit for bit); y_measured only with noise; a
    resume with noise gives the uninterrupted history."""
    own = np.load(whole / "trials" / "trial_0002.npz")
    assert "e_measured" not in own.files and "y_measured" not in own.files
    trial = RunFolder(whole).load_trial(2)
    np.testing.assert_array_equal(trial["y_measured"], trial["y"])
    np.testing.assert_array_equal(trial["e_measured"], trial["reference"] - trial["y"])
    noisy = {**short_data(fmus[2], 5), "noise_std": 1e-3, "seed": 4}
    run(noisy, tmp_path / "noisy")
    own = np.load(tmp_path / "noisy" / "trials" / "trial_0002.npz")
    assert "y_measured" in own.files and "e_measured" not in own.files
    assert not np.array_equal(own["y_measured"], own["y"])
    cut = copy_of(tmp_path / "noisy", tmp_path / "cut")
    lines = (cut / "history.csv").read_text().splitlines(keepends=True)
    (cut / "history.csv").write_text("".join(lines[:3]))
    run(noisy, cut)
    assert errors_of(history_rows(cut)) == errors_of(history_rows(tmp_path / "noisy"))
