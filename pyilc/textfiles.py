"""The text files a user gives pyilc (a run configuration, time series such
as a CSV reference or an initial input): UTF-8, with or without the
byte-order mark spreadsheet programs write; any other content is a
ConfigError naming the file and where it goes wrong.

A CSV's text is parsed once per process: the check of a configuration,
the set-up of its experiment and an export read the file each time and
reuse the parse of the same text (a file rewritten with other text is
parsed anew)."""

from __future__ import annotations

import csv
import hashlib
import io
import math
import stat
from pathlib import Path

import numpy as np

from .errors import ConfigError


TEXT_MAX_BYTES = 64 * 2 ** 20
"""The largest text file pyilc reads whole when nothing more specific bounds it (a configuration), bytes."""
SERIES_ROWS_PER_SAMPLE = 100
"""A time series may be up to this many times finer than the horizon's grid (or cover that much more time)."""
SERIES_BYTES_PER_NUMBER = 32
"""Room for one number of a time series: 17 digits, a sign, a point, an exponent and a separator fit."""
SERIES_MIN_BYTES = 16 * 2 ** 20
"""A time series of this many bytes is always read, whatever the horizon."""


def _file_error(path: Path, what: str, exc: OSError) -> ConfigError:
    if isinstance(exc, FileNotFoundError):
        return ConfigError(f"{what} {path} does not exist")
    if isinstance(exc, IsADirectoryError):
        return ConfigError(f"{what} {path} is a folder, not a file")
    return ConfigError(f"{what} {path} cannot be read: {exc.strerror or exc}")


def _regular_file_size(path: Path, what: str) -> int:
    """The size in bytes of the regular file ``path``; a ConfigError for
    anything else (a device such as /dev/zero, a FIFO, a socket), before it
    is opened, since reading one may never end."""
    try:
        st = path.stat()
    except OSError as exc:
        raise _file_error(path, what, exc) from None
    if stat.S_ISDIR(st.st_mode):
        raise ConfigError(f"{what} {path} is a folder, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(f"{what} {path} is not a regular file (a device, a FIFO or a socket, which may never end); "
                          "give a file")
    return st.st_size


def read_user_text(path: Path | str, what: str, max_bytes: int = TEXT_MAX_BYTES) -> str:
    """The text of the regular file ``path`` (``what`` names it in errors,
    e.g. "config file"), decoded as UTF-8 (a leading byte-order mark
    dropped).

    Raises
    ------
    ConfigError
        The file is missing, a folder, not a regular file, larger than
        ``max_bytes``, unreadable or not UTF-8.
    """
    path = Path(path)
    size = _regular_file_size(path, what)
    if size > max_bytes:
        raise ConfigError(f"{what} {path} is {size / 2 ** 20:.1f} MiB, more than the {max_bytes / 2 ** 20:.1f} MiB "
                          "pyilc reads of it")
    try:
        with path.open("rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as exc:
        raise _file_error(path, what, exc) from None
    if len(data) > max_bytes:
        raise ConfigError(f"{what} {path} grew past {max_bytes / 2 ** 20:.1f} MiB while it was read")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ConfigError(f"{what} {path} is not UTF-8 text (byte 0x{data[exc.start]:02x} on line {line}); "
                          "save it as UTF-8") from None


def read_time_series(path: Path | str, names: list[str], stop_time: float, key: str,
                     samples: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The time stamps and the columns ``names`` of a time-series CSV, the
    file of the configuration key ``key`` (named in every error).

    The file has a header ``time,<names>`` (more columns are allowed and
    ignored, in any order; none twice), strictly increasing time stamps
    that cover [0, stop_time] and finite values. ``samples``, the horizon's
    grid points, bounds the file's size (``series_byte_limit``) before it
    is read.

    Returns
    -------
    time : ndarray, shape (K,)
        s.
    values : ndarray, shape (K, len(names))

    Raises
    ------
    ConfigError
        A missing file or column, a column twice, a bad number, time stamps
        that do not increase or do not cover the horizon, a file that is
        not a regular one or is far larger than the horizon needs.
    """
    path = Path(path)
    header, body = _header_and_rows(path, key, samples)
    if not header:
        raise ConfigError(f"{key} {path} is empty; expected a header time,{','.join(names)}")
    return _columns(path, key, header, body, names, stop_time)


def read_series_after_time(path: Path | str, stop_time: float, key: str,
                           samples: int | None = None) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Every column of the time-series CSV ``path`` after its first,
    ``time``: their names, the time stamps (s) and the values, checked as
    ``read_time_series`` checks them."""
    path = Path(path)
    header, body = _header_and_rows(path, key, samples)
    if not header or header[0] != "time" or len(header) < 2:
        raise ConfigError(f"{key} {path} must start with a header time,<input names>, not {','.join(header)!r}")
    return header[1:], *_columns(path, key, header, body, header[1:], stop_time)


_PARSED: dict[bytes, tuple[list[str], list[list[str]]]] = {}
"""Parsed CSVs by the SHA-256 of their text."""
_PARSED_KEPT = 16


def _parse_csv(text: str) -> tuple[list[str], list[list[str]]]:
    rows = list(csv.reader(io.StringIO(text, newline="")))
    return ([h.strip().strip('"') for h in rows[0]], rows[1:]) if rows else ([], [])


def series_byte_limit(samples: int, columns: int) -> int:
    """The largest time series pyilc reads for a horizon of ``samples``
    grid points, in a file of ``columns`` columns (the time included),
    bytes: ``SERIES_ROWS_PER_SAMPLE`` rows per sample of
    ``SERIES_BYTES_PER_NUMBER`` bytes per number, and at least
    ``SERIES_MIN_BYTES``."""
    return max(SERIES_MIN_BYTES, SERIES_ROWS_PER_SAMPLE * samples * SERIES_BYTES_PER_NUMBER * columns)


def _byte_limit(path: Path, key: str, samples: int | None) -> int:
    """``series_byte_limit`` for the file ``path``, its columns counted in its first line."""
    size = _regular_file_size(path, key)
    if samples is None:
        return max(size, TEXT_MAX_BYTES)
    try:
        with path.open("rb") as f:
            first = f.readline(2 ** 20)
    except OSError as exc:
        raise _file_error(path, key, exc) from None
    limit = series_byte_limit(samples, first.count(b",") + 1)
    if size > limit:
        raise ConfigError(f"{key} {path} is {size / 2 ** 20:.1f} MiB, far more than a time series for the horizon's "
                          f"{samples} samples needs (at most {limit / 2 ** 20:.1f} MiB: "
                          f"{SERIES_ROWS_PER_SAMPLE} rows per sample of {SERIES_BYTES_PER_NUMBER} characters a "
                          "number); cut it to [0, plant.stop_time] or thin it")
    return limit


def _header_and_rows(path: Path, key: str, samples: int | None) -> tuple[list[str], list[list[str]]]:
    text = read_user_text(path, key, _byte_limit(path, key, samples))  # an unreadable file raises here
    digest = hashlib.sha256(text.encode()).digest()
    if digest not in _PARSED:
        if len(_PARSED) >= _PARSED_KEPT:
            _PARSED.pop(next(iter(_PARSED)))
        _PARSED[digest] = _parse_csv(text)
    header, rows = _PARSED[digest]
    twice = sorted({name for name in header if header.count(name) > 1})
    if twice:
        raise ConfigError(f"{key} {path} has the column {', '.join(twice)} more than once; its header is "
                          f"{','.join(header)}")
    return list(header), rows


def _columns(path: Path, key: str, header: list[str], body: list[list[str]], names: list[str],
             stop_time: float) -> tuple[np.ndarray, np.ndarray]:
    """The time stamps and the columns ``names`` of a parsed CSV, each checked."""
    missing = [n for n in ["time", *names] if n not in header]
    if missing:
        raise ConfigError(f"{key} {path} has no column {', '.join(missing)}; its header is "
                          f"{','.join(header)}, expected time,{','.join(names)}")
    columns = [header.index(n) for n in ["time", *names]]
    data = []
    for line, row in enumerate(body, start=2):
        if not row:
            continue
        try:
            values = [float(row[c]) for c in columns]
        except (ValueError, IndexError):
            raise ConfigError(f"{key} {path}, line {line}: {row!r} is not a row of numbers") from None
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(f"{key} {path}, line {line}: {row!r} is not finite")
        data.append(values)
    table = np.array(data, dtype=float).reshape(-1, len(columns))
    time = table[:, 0]
    if len(time) < 2 or not np.all(np.diff(time) > 0):
        raise ConfigError(f"{key} {path}: the time stamps must increase strictly (at least two rows)")
    tolerance = 1e-9 * max(1.0, stop_time)
    if time[0] > tolerance or time[-1] < stop_time - tolerance:
        raise ConfigError(f"{key} {path} covers [{time[0]:g}, {time[-1]:g}] s, not the horizon "
                          f"[0, {stop_time:g}] s (plant.stop_time)")
    return time, table[:, 1:]


def on_grid(stamps: np.ndarray, values: np.ndarray, time: np.ndarray) -> np.ndarray:
    """Each column of ``values`` (at ``stamps``) linearly interpolated onto
    ``time``, shape (len(time), columns); at the stamps themselves exactly."""
    t = np.asarray(time, dtype=float)
    return np.column_stack([np.interp(t, stamps, values[:, j]) for j in range(values.shape[1])])


def time_series_on_grid(path: Path | str, names: list[str], time: np.ndarray, key: str,
                        stop_time: float | None = None) -> np.ndarray:
    """The columns ``names`` of the time-series CSV ``path`` linearly
    interpolated onto the grid ``time`` (s), shape (len(time), len(names));
    at the file's own time stamps its values exactly."""
    t = np.asarray(time, dtype=float)
    return on_grid(*read_time_series(path, names, float(t[-1] if stop_time is None else stop_time), key, len(t)), t)
