"""A run folder on disk: ``config.toml`` (with the SHA-256 of the files that
define the run and the folder's format), ``history.csv`` (one row per
finished trial, written as it happens), ``trials/run.npz`` (what every
trial shares: the time grid, the reference, the signals' names),
``trials/trial_NNNN.npz``, ``u_final.csv`` and ``summary.json``.
Everything a resumed run needs is read back from here.

One process at a time writes a run folder (``RunFolder.lock``, an advisory
lock the operating system releases when its process dies, so a stale lock
never blocks). Trial files are written to a temporary name and renamed, so
a trial file is whole or absent, and each trial's history row is appended
when its file is in place: a killed process (kill -9, Ctrl-C, an
out-of-memory kill) leaves every finished trial on disk. The files reach
the disk itself in a group commit (``group_commit``): synced in the
background as the trials go on, never more than about a second behind
them, and waited for when the run ends or is interrupted, so a power loss
loses at most the last second of trials. What a power loss leaves, a torn or
zero-filled last row of ``history.csv`` or a missing, truncated or
zero-filled trial file, ends the intact part of the run
(``FinishedTrials``), and a resume runs the trials after it again.

Format 1 (before ``trials/run.npz``) kept the shared arrays in every trial
file; such folders still resume (as format 1) and export.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
import shutil
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, RunFolderError
from ..experiment.config import (FILE_HASHES, RUN_FOLDER_TABLE, RunConfig, defining_files, from_dict, law_table,
                                 read_toml, to_toml)
from ..laws import TrialData
from ..signals import SETTLED_AFTER_S
from .group_commit import GroupCommit, SyncError
from .history import RunHistory, TrialMetrics, history_fields

try:
    import fcntl
except ImportError:  # not a POSIX system: no lock
    fcntl = None

LOCK_FILE = ".pyilc.lock"
LAW_STATE_PREFIX = "law_state_"
"""Trial-file arrays that hold what the law carries from one trial to the next (``LearningLaw.state``)."""

FORMAT = 3
"""The run folder's format: 3 counts each trial's FMU steps in ``history.csv`` (``fmu_steps``); 2 keeps what every
trial shares (``RUN_ARRAYS``) once, in ``trials/run.npz``, as 3 does; 1 (no ``[run_folder]`` table in
``config.toml``) kept it in every trial file. A folder keeps its format when the run resumes."""
FORMATS = (1, 2, 3)
"""The formats this pyilc reads and resumes."""
RUN_ARRAYS = ("time", "reference", "output_names", "recorded_names", "input_names")
"""The trial arrays that are the same in every trial of a run."""

PYILC_FILES = ("config.toml", "history.csv", "u_final.csv", "summary.json", "convergence.png", "tracking.png",
               LOCK_FILE)
"""The files pyilc writes at the top of a run folder."""


def file_sha256(path: Path | str) -> str:
    """The SHA-256 of the file's contents, hex."""
    with Path(path).open("rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def file_hashes(config: RunConfig) -> dict[str, str]:
    """``defining_files`` of ``config``, each by its SHA-256 (``"sha256:<hex>"``)."""
    return {key: "sha256:" + file_sha256(path) for key, path in defining_files(config).items()}


def _config_difference(a: dict, b: dict, prefix: str = "") -> str | None:
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key), b.get(key)
        if isinstance(va, dict) and isinstance(vb, dict) and key in ("plant", "reference", "law"):
            found = _config_difference(va, vb, f"{prefix}{key}.")
            if found:
                return found
        elif va != vb and key != "trials":
            return f"{prefix}{key}: {va!r} in the folder, {vb!r} now"
    return None


NEWER_KEYS = {"law.options.linearisation": "pulse", "plant.input_rate_max": math.inf,
              "settled_after_s": SETTLED_AFTER_S}
"""Keys added after run folders were first written, with the value a folder that lacks them ran with: a
``config.toml`` without them is not cut short."""


def _missing_keys(data: dict, config: RunConfig) -> list[str]:
    """The keys of ``config`` that the TOML tables ``data`` do not set (a ``config.toml`` cut short)."""
    full = config.to_dict()
    given = {**data, "law": law_table(data.get("law", {}))}  # the [law] keys of earlier versions as the law's options
    full["law"] |= {f"options.{k}": v for k, v in full["law"].pop("options").items()}
    given["law"] |= {f"options.{k}": v for k, v in given["law"].pop("options", {}).items()}
    missing = []
    for key, value in full.items():
        if isinstance(value, dict) and key in ("plant", "reference", "law"):
            missing += [f"{key}.{k}" for k, v in value.items()
                        if k not in given.get(key, {}) and v != {}  # an empty table: a key newer than the file
                        and NEWER_KEYS.get(f"{key}.{k}", ()) != v]
        elif key not in given and NEWER_KEYS.get(key, ()) != value:
            missing.append(key)
    return missing


@dataclass
class FinishedTrials:
    """The intact trials of a run folder, in order: each one's history row
    (``metrics``), its (u, y_measured, e_measured) (``data``); ``law_state``
    the state the law carried after the last of them (empty for most laws);
    ``problem`` says where the intact part ends ("" when every row and file
    is whole) and ``rows`` how many rows ``history.csv`` holds;
    ``settled_after_s`` (s) is where its settled columns start."""

    data: list[TrialData] = field(default_factory=list)
    metrics: list[TrialMetrics] = field(default_factory=list)
    law_state: dict[str, np.ndarray] = field(default_factory=dict)
    problem: str = ""
    rows: int = 0
    settled_after_s: float = SETTLED_AFTER_S


@dataclass
class StoredConfig:
    """A run folder's ``config.toml``: the configuration, the file hashes it
    records and the keys it lacks (a file cut short)."""

    config: RunConfig
    file_hashes: dict[str, str]
    missing_keys: list[str]
    format: int = 1

    def incomplete(self, path: Path) -> str:
        """What is wrong when the file ``path`` lacks keys ("" when it has them all)."""
        if not self.missing_keys:
            return ""
        more = " and more" if len(self.missing_keys) > 3 else ""
        return f"{path} lacks {', '.join(self.missing_keys[:3])}{more}: it was cut short or edited"


class RunFolder:
    """The files of one run in ``path``."""

    def __init__(self, path: Path | str):
        self.path = Path(path)
        self.trials_dir = self.path / "trials"
        self.history_path = self.path / "history.csv"
        self.config_path = self.path / "config.toml"
        self.run_arrays_path = self.trials_dir / "run.npz"
        self._format: int | None = None
        self._commit = GroupCommit()

    # ---- the folder as a whole -------------------------------------------

    @property
    def format(self) -> int:
        """The folder's format: its ``config.toml``'s (1 where it gives none), ``FORMAT`` for a new run."""
        if self._format is None:
            table = read_toml(self.config_path, "run configuration").get(RUN_FOLDER_TABLE, {}) \
                if self.config_path.exists() else {"format": FORMAT}
            self._format = self._format_of(table)
        return self._format

    def _format_of(self, table: Any) -> int:
        """The format ``config.toml``'s ``[run_folder]`` table gives; without one (a table edited away), 3 where
        ``history.csv``'s header has ``fmu_steps``, 2 where ``trials/run.npz`` exists, else 1."""
        given = table.get("format") if isinstance(table, dict) else None
        if given is not None:
            return given
        if self.history_path.is_file():
            with self.history_path.open(errors="replace") as f:
                if "fmu_steps" in f.readline().strip().split(","):
                    return 3
        return 2 if self.run_arrays_path.exists() else 1

    def check_destination(self) -> None:
        """A RunFolderError when the folder cannot hold a run: it is a file,
        lies below a file, cannot be written, or holds a ``history.csv``
        with no ``config.toml`` (not a pyilc run's). Nothing is written."""
        check_output_folder(self.path)
        if self.history_path.exists() and not self.config_path.exists():
            raise RunFolderError(f"{self.path} holds a history.csv but no config.toml: not a pyilc run folder "
                                 "(or one whose config.toml is lost); use another --out folder")

    @contextlib.contextmanager
    def lock(self, advice: str = "wait for it to finish or use another --out folder") -> Iterator[None]:
        """Hold the folder's lock (creating the folder): a second process
        is refused with a RunFolderError naming the holder's process id,
        and ``advice``."""
        self.path.mkdir(parents=True, exist_ok=True)
        if fcntl is None:
            yield
            return
        handle = (self.path / LOCK_FILE).open("a+")
        try:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.seek(0)
                holder = handle.read().strip() or "unknown"
                raise RunFolderError(f"{self.path} is in use by another process (pid {holder}); {advice}") from None
            handle.seek(0)
            handle.truncate()
            handle.write(f"{os.getpid()}\n")
            handle.flush()
            try:
                yield
            finally:
                handle.truncate(0)  # the pid names the holder only while it holds the lock
        finally:
            handle.close()

    def read_config(self) -> StoredConfig:
        """The folder's ``config.toml`` (a ConfigError naming it when it is not a valid configuration)."""
        data = read_toml(self.config_path, "run configuration")
        try:
            config = from_dict(data)
        except ConfigError as exc:
            raise RunFolderError(f"{self.config_path} is not a valid run configuration: {exc}") from None
        hashes = data.get(FILE_HASHES, {})
        folder_format = self._format_of(data.get(RUN_FOLDER_TABLE, {}))
        if folder_format not in FORMATS:
            raise RunFolderError(f"{self.config_path} gives run_folder.format = {folder_format!r}; this pyilc reads "
                                 f"formats {', '.join(map(str, FORMATS[:-1]))} and {FORMATS[-1]}")
        return StoredConfig(config, dict(hashes) if isinstance(hashes, dict) else {}, _missing_keys(data, config),
                            folder_format)

    def _config_text(self, config: RunConfig, hashes: dict[str, str]) -> str:
        text = to_toml(config, hashes)
        if self.format >= 2:
            text += (f"\n[{RUN_FOLDER_TABLE}]  # how this folder keeps its trials: from format 2 what every trial "
                     f"shares is in trials/run.npz; from 3 history.csv counts FMU steps\nformat = {self.format}\n")
        return text

    def check_or_write_config(self, config: RunConfig, hashes: dict[str, str] | None = None) -> bool:
        """Write ``config.toml``, or check that the folder's run has the same
        configuration (``trials`` may differ) and the same file contents
        (``hashes``, from ``file_hashes``). ``config.toml`` is rewritten
        only when ``config`` asks for more trials. Returns True when the
        folder held no run before.

        Raises
        ------
        RunFolderError
            Another configuration, a changed file, a ``config.toml`` cut short.
        """
        hashes = hashes or {}
        if self.config_path.exists():
            stored = self.read_config()
            self._format = stored.format
            if stored.missing_keys:
                raise RunFolderError(f"{stored.incomplete(self.config_path)}; use another --out folder")
            difference = _config_difference(stored.config.to_dict(), config.to_dict())
            if difference:
                raise RunFolderError(f"{self.path} holds a run with another configuration ({difference}); "
                                     "use another --out folder")
            for key, digest in hashes.items():
                then = stored.file_hashes.get(key)
                if then is not None and then != digest:
                    raise RunFolderError(f"{key} {defining_files(config)[key]} has other contents than when the "
                                         f"run in {self.path} began ({then[:15]}... then, {digest[:15]}... now); "
                                         "restore it or use another --out folder")
            if config.trials <= stored.config.trials and all(k in stored.file_hashes for k in hashes):
                return False
            self._write_atomic(self.config_path, self._config_text(
                config if config.trials > stored.config.trials else stored.config, {**stored.file_hashes, **hashes}))
            return False
        self._format = FORMAT
        self.path.mkdir(parents=True, exist_ok=True)
        self.trials_dir.mkdir(exist_ok=True)
        self._written(self.path)
        self._write_atomic(self.config_path, self._config_text(config, hashes))
        return True

    def discard(self, created: bool) -> None:
        """Remove what a run that finished no trial wrote into a folder that
        held no run before (``created``): its own files only, and the
        folder itself when that leaves it empty."""
        if not created:
            return
        for name in PYILC_FILES:
            (self.path / name).unlink(missing_ok=True)
        self.run_arrays_path.unlink(missing_ok=True)
        if self.trials_dir.is_dir():
            for path in self.trials_dir.glob("trial_*.npz"):
                path.unlink()
            with contextlib.suppress(OSError):
                self.trials_dir.rmdir()
        with contextlib.suppress(OSError):
            self.path.rmdir()

    # ---- trials ----------------------------------------------------------

    def trial_path(self, index: int) -> Path:
        return self.trials_dir / f"trial_{index:04d}.npz"

    @property
    def counts_fmu_steps(self) -> bool:
        """Whether ``history.csv`` has the ``fmu_steps`` column (format 3 on)."""
        return self.format >= 3

    def load_finished(self, outputs: list[str], shape: tuple[int, int] | None = None, limited: bool = False,
                      settled_after_s: float = SETTLED_AFTER_S) -> FinishedTrials:
        """The intact finished trials, in order: rows of ``history.csv``
        (its settled columns from ``settled_after_s`` on) numbered 0, 1, ...
        each with a whole trial file (its ``u`` of ``shape`` = (samples,
        inputs) when given). The first row or file that is not ends them,
        and ``problem`` says which."""
        finished = FinishedTrials(settled_after_s=settled_after_s)
        if not self.history_path.exists():
            return finished
        text = self.history_path.read_text(errors="replace")
        rows = list(csv.reader(io.StringIO(text, newline="")))
        header, body = (rows[0], rows[1:]) if rows else ([], [])
        if header != history_fields(outputs, limited, self.counts_fmu_steps, settled_after_s):
            raise RunFolderError(f"{self.history_path}'s columns are not this run's ({', '.join(header[:4])}...); "
                                 "use another --out folder")
        torn_last = bool(body) and not text.endswith("\n")
        finished.rows = len(body)
        shared = self._run_arrays() if body and self.format >= 2 else {}
        if isinstance(shared, str):  # no trial is whole without the arrays they share
            finished.problem = shared
            return finished
        for i, values in enumerate(body):
            problem = ""
            if torn_last and i == len(body) - 1:
                problem = f"history.csv's last row (trial {i}) is torn"
            else:
                try:
                    m = TrialMetrics.from_row(dict(zip(header, values)), outputs, settled_after_s) \
                        if len(values) == len(header) else None
                except (ValueError, KeyError, TypeError):
                    m = None
                if m is None:
                    problem = f"history.csv's row {i + 2} is not a whole row of numbers"
                elif m.trial != i:
                    problem = (f"history.csv's row {i + 2} is trial {m.trial}, expected trial {i}"
                               + (" (a trial listed twice)" if m.trial < i else ""))
            if not problem:
                loaded = self._load_trial_data(i, shape, shared)
                if isinstance(loaded, str):
                    problem = loaded
            if problem:
                finished.problem = problem
                break
            data, state = loaded
            finished.data.append(data)
            finished.metrics.append(m)
            finished.law_state = state
        return finished

    def _load_trial_data(self, index: int, shape: tuple[int, int] | None,
                         shared: dict[str, np.ndarray]) -> tuple[TrialData, dict] | str:
        """The trial's (u, y_measured, e_measured) and law state, or what is wrong with its file (``shared``:
        the arrays every trial shares, {} in format 1)."""
        path = self.trial_path(index)
        if not path.exists():
            return f"{path.relative_to(self.path)} is missing"
        try:
            with np.load(path) as z:
                arrays = {k: z[k] for k in ("u", "y", "y_measured", "e_measured") if k in z.files}
                state = {k[len(LAW_STATE_PREFIX):]: z[k] for k in z.files if k.startswith(LAW_STATE_PREFIX)}
            arrays = self._measured(arrays, shared)
            data = TrialData(arrays["u"], arrays["y_measured"], arrays["e_measured"])
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return f"{path.relative_to(self.path)} is truncated or not a trial file"
        if shape is not None and data.u.shape != shape:
            return f"{path.relative_to(self.path)} holds u of shape {data.u.shape}, not {shape}"
        return data, state

    def recover(self, finished: FinishedTrials) -> None:
        """Keep only the intact trials: ``history.csv`` rewritten with their
        rows, the trial files after them removed (they are run again)."""
        if finished.problem == "" and finished.rows == len(finished.metrics):
            return
        if finished.metrics:
            history = RunHistory(finished.metrics, list(finished.metrics[0].per_output),
                                 settled_after_s=finished.settled_after_s)
            self._write_atomic(self.history_path, history.csv_text())
        else:
            self.history_path.unlink(missing_ok=True)
            self.run_arrays_path.unlink(missing_ok=True)  # written again with the first trial
        keep = len(finished.metrics)
        for path in self.trials_dir.glob("trial_*.npz"):
            stem = path.stem.removeprefix("trial_")
            if stem.isdigit() and int(stem) >= keep:
                path.unlink()

    def append_history(self, m: TrialMetrics, settled_after_s: float = SETTLED_AFTER_S) -> None:
        """The trial's row at the end of ``history.csv`` (synced in the group commit; a new file's header with the
        settled columns from ``settled_after_s`` on)."""
        new = not self.history_path.exists()
        with self.history_path.open("a", newline="") as f:
            f.write(RunHistory([m], list(m.per_output), settled_after_s=settled_after_s).csv_text(header=new))
        self._written(self.history_path, *([self.path] if new else []))

    def save_trial(self, index: int, law_state: dict[str, np.ndarray] | None = None, **arrays: np.ndarray) -> None:
        """The trial's arrays (and the law's state, ``LAW_STATE_PREFIX``) as
        ``trials/trial_NNNN.npz``, whole or not at all; from format 2 the
        arrays every trial shares (``RUN_ARRAYS``) go to ``trials/run.npz``
        once."""
        states = {LAW_STATE_PREFIX + k: v for k, v in (law_state or {}).items()}
        if self.format >= 2:
            shared = {k: arrays.pop(k) for k in RUN_ARRAYS if k in arrays}
            if shared and not self.run_arrays_path.exists():
                self._save_npz(self.run_arrays_path, shared)
            # what load_trial derives, bit for bit: e_measured = reference - y_measured; y_measured = y without noise
            arrays.pop("e_measured", None)
            y, measured = arrays.get("y"), arrays.get("y_measured")
            if y is not None and measured is not None and measured.shape == y.shape and \
                    np.asarray(measured, dtype=float).tobytes() == np.asarray(y, dtype=float).tobytes():
                del arrays["y_measured"]
        self._save_npz(self.trial_path(index), {**arrays, **states})

    def _save_npz(self, path: Path, arrays: dict[str, np.ndarray]) -> None:
        partial = path.with_name(f".{path.name}.partial")
        with partial.open("wb") as f:
            np.savez(f, **arrays)
        os.replace(partial, path)
        self._written(path, path.parent)

    def _run_arrays(self) -> dict[str, np.ndarray] | str:
        """``trials/run.npz``'s arrays, or what is wrong with it."""
        try:
            with np.load(self.run_arrays_path) as z:
                return {k: z[k] for k in z.files}
        except FileNotFoundError:
            return f"{self.run_arrays_path.relative_to(self.path)} is missing"
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return f"{self.run_arrays_path.relative_to(self.path)} is truncated or not a run's arrays file"

    def load_trial(self, index: int) -> dict[str, np.ndarray]:
        """Every array of trial ``index``: its own and, from format 2, the ones
        every trial shares (``trials/run.npz``), by name."""
        with np.load(self.trial_path(index)) as z:
            arrays = {k: z[k] for k in z.files}
        if self.format >= 2 or self.run_arrays_path.exists():
            shared = self._run_arrays()
            if isinstance(shared, str):
                raise RunFolderError(f"{self.path}: {shared}")
            arrays = self._measured({**shared, **arrays}, shared)
        return arrays

    @staticmethod
    def _measured(arrays: dict[str, np.ndarray], shared: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``arrays`` with what formats 2 and 3 leave out of a trial file derived: ``y_measured`` (``y`` when the trial
        had no measurement noise) and ``e_measured`` (``reference - y_measured``, as the trial computed it)."""
        if "y_measured" not in arrays and "y" in arrays:
            arrays["y_measured"] = arrays["y"]
        if "e_measured" not in arrays and "reference" in shared and "y_measured" in arrays:
            arrays["e_measured"] = shared["reference"] - arrays["y_measured"]
        return arrays

    # ---- the group commit ------------------------------------------------

    def _written(self, *paths: Path) -> None:
        """Files written, or folders whose entries changed: synced to the disk in the group commit."""
        self._commit.add(*paths)

    def sync(self) -> None:
        """Wait until every file and folder written so far is synced to the disk (a RunFolderError naming the
        folder when one could not be)."""
        try:
            self._commit.flush()
        except SyncError as exc:
            raise RunFolderError(f"{self.path}: {exc}") from None

    # ---- products --------------------------------------------------------

    def _write_atomic(self, path: Path, text: str) -> None:
        partial = path.with_name(f".{path.name}.partial")
        partial.write_text(text)
        os.replace(partial, path)
        self._written(path, path.parent)

    def write_u_final(self, time: np.ndarray, u: np.ndarray, inputs: list[str]) -> Path:
        """``u_final.csv``: ``time,<inputs>``, replayable with ``fmpy simulate --input-file``."""
        path = self.path / "u_final.csv"
        u = u[:, None] if u.ndim == 1 else u
        lines = [",".join(f'"{name}"' for name in ["time", *inputs])]
        # each number as repr writes it, a column at a time (a row at a time is slower)
        columns = [map(repr, column) for column in np.column_stack([time, u]).astype(float).T.tolist()]
        lines += map(",".join, zip(*columns))
        self._write_atomic(path, "\n".join(lines) + "\n")
        return path

    def write_summary(self, summary: dict[str, Any]) -> None:
        """``summary.json``, strict JSON (a caller replaces what is undefined by None)."""
        self._write_atomic(self.path / "summary.json", json.dumps(summary, indent=2, allow_nan=False))


def check_output_folder(path: Path | str) -> None:
    """A RunFolderError when ``path`` cannot become an output folder: it is
    a file, lies below a file, or its nearest existing folder is not
    writable. Nothing is written."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise RunFolderError(f"--out {path} is a file, not a folder")
    existing = path
    while not existing.exists() and existing.parent != existing:
        existing = existing.parent
    if not existing.is_dir():
        raise RunFolderError(f"--out {path} lies below {existing}, which is a file")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise RunFolderError(f"--out {path}: {existing} is not writable")


def copy_files_into(source: Path, target: Path) -> list[Path]:
    """Copy every file of the folder ``source`` into ``target`` (created),
    replacing only the files of the same names; whatever else ``target``
    holds is left alone. Each file is written under a temporary name and
    renamed, so it is whole or absent."""
    target.mkdir(parents=True, exist_ok=True)
    written = []
    for path in sorted(source.iterdir()):
        if path.is_file():
            partial, final = target / f".{path.name}.partial", target / path.name
            shutil.copyfile(path, partial)
            os.replace(partial, final)
            written.append(final)
    return written
