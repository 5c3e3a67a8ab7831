"""The run folder's group commit: files a run has written (and renamed into
place) reach the disk itself in a background thread, while the trials go
on, instead of an ``fsync`` per file before the next trial starts.

Against a killed process nothing is needed (a renamed file is in the
operating system's cache, whole); against a power loss, what was written
but not yet synced can be lost. Three rules bound that loss:

- the thread syncs whatever is pending as soon as it can, each file once;
- a writer waits when what is pending has waited longer than
  ``SYNC_INTERVAL_S``, so the thread never falls more than about a second
  behind the trials;
- ``flush`` (the end of a run, an interrupt, an error) waits until every
  pending file is synced.

``fsync`` releases the interpreter's lock, so on a machine with a core to
spare the syncing costs the run no wall time."""

from __future__ import annotations

import contextlib
import os
import threading
import time
from pathlib import Path

SYNC_INTERVAL_S = 1.0
"""The longest a written file waits for its sync before the writer waits for it too, s."""


class SyncError(OSError):
    """A file could not be synced to the disk (the disk failed or is full)."""


def fsync_path(path: Path) -> None:
    """Sync the file or folder ``path`` to the disk (a folder: the names in
    it); a path gone since it was written (replaced by a rename) needs none."""
    with contextlib.suppress(FileNotFoundError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


class GroupCommit:
    """Files to sync, synced by a background thread that runs while any are pending."""

    def __init__(self, interval_s: float | None = None):
        self.interval_s = SYNC_INTERVAL_S if interval_s is None else interval_s
        self._pending: dict[Path, float] = {}  # each path once, with when it was first written, oldest first
        self._busy_since: float | None = None  # when the oldest path of the batch being synced was written
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        self._changed = threading.Condition()

    def add(self, *paths: Path) -> None:
        """Files written, or folders whose names changed: synced in the
        background; waits for the syncing first when it lags by more than
        ``interval_s``."""
        with self._changed:
            now = time.monotonic()
            for path in paths:
                self._pending.setdefault(Path(path), now)
            if self._thread is None:
                self._thread = threading.Thread(target=self._sync_pending, name="pyilc-group-commit", daemon=True)
                self._thread.start()
            self._changed.notify_all()
            oldest = min(t for t in (self._busy_since, next(iter(self._pending.values()))) if t is not None)
            lagging = now - oldest > self.interval_s
        if lagging:
            self.flush()

    def flush(self) -> None:
        """Wait until every path added so far is synced; a SyncError if one could not be."""
        with self._changed:
            while self._pending or self._busy_since is not None:
                self._changed.wait()
            error, self._error = self._error, None
        if error is not None:
            raise SyncError(f"a run file could not be synced to the disk: {error}") from error

    def _sync_pending(self) -> None:
        while True:
            with self._changed:
                # nothing left: the thread waits for the next file as long as the interval (a run writes some every
                # trial, and starting a thread for each costs more than its fsyncs), then ends; the next add starts
                # another
                if not self._changed.wait_for(lambda: self._pending, timeout=self.interval_s):
                    self._thread = None
                    self._changed.notify_all()
                    return
                batch, self._busy_since = list(self._pending), next(iter(self._pending.values()))
                self._pending = {}
            # the files first, then the folders that name them
            for path in sorted(batch, key=lambda p: p.is_dir()):
                try:
                    fsync_path(path)
                except OSError as exc:
                    with self._changed:
                        self._error = self._error or exc
            with self._changed:
                self._busy_since = None
                self._changed.notify_all()
