"""The folder an FMU is extracted into while a plant uses it:
``<tmp>/pyilc_fmu_<32 hex digits>``, private to its user, removed when the
plant closes. A process killed with its plant open (kill -9, an
out-of-memory kill) cannot remove it, so each folder holds a lock file its
plant keeps locked while it lives (an operating-system lock, released when
the process dies), and opening a plant removes the folders of the same
user whose lock nobody holds any more."""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import tempfile
import time
from pathlib import Path

try:
    import fcntl
except ImportError:  # not a POSIX system: no lock, no clean-up of stale folders
    fcntl = None

PREFIX = "pyilc_fmu_"
IN_USE = ".pyilc-in-use"
"""The lock file in each folder, locked by its plant."""
QUIET_S = 60.0
"""A folder is taken as stale only when it has not changed for this long (s): a folder being made, whose lock
file is not locked yet, is left alone."""
UNLOCKED_STALE_S = 3600.0
"""A folder without a lock file (made by an older pyilc, or killed before its lock) is stale after this long (s)."""


class ExtractionFolder:
    """A new extraction folder, locked while the object is open."""

    def __init__(self) -> None:
        remove_stale()
        # Named before it exists, so that an interrupt at any point after the folder is made removes it (with
        # tempfile.mkdtemp, an interrupt between its mkdir and the assignment left the folder behind). 128 random
        # bits: the name is not another folder's.
        self.path = os.path.join(tempfile.gettempdir(), f"{PREFIX}{secrets.token_hex(16)}")
        self._lock = None
        try:
            os.mkdir(self.path, 0o700)
            self._lock = open(os.path.join(self.path, IN_USE), "w")
            if fcntl is not None:
                fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BaseException:
            self.remove()
            raise

    def remove(self) -> None:
        """The folder and everything in it removed, its lock released."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None
        shutil.rmtree(self.path, ignore_errors=True)


def _is_stale(folder: Path, now: float) -> bool:
    st = folder.lstat()
    if st.st_uid != os.getuid() or not folder.is_dir() or folder.is_symlink():
        return False
    lock_file = folder / IN_USE
    if not lock_file.exists():
        return now - st.st_mtime > UNLOCKED_STALE_S
    if now - max(st.st_mtime, lock_file.lstat().st_mtime) < QUIET_S:
        return False
    with open(lock_file, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False  # its plant is open
    return True


def remove_stale(tmp: Path | str | None = None) -> list[Path]:
    """Remove the extraction folders in ``tmp`` (default: the temporary
    directory) that belong to this user and whose plant is gone; returns
    them. A folder in use, another user's, or one just being made is left."""
    if fcntl is None or not hasattr(os, "getuid"):
        return []
    removed = []
    now = time.time()
    with contextlib.suppress(OSError):
        for folder in Path(tmp or tempfile.gettempdir()).glob(PREFIX + "*"):
            with contextlib.suppress(OSError):
                if _is_stale(folder, now):
                    shutil.rmtree(folder)
                    removed.append(folder)
    return removed
