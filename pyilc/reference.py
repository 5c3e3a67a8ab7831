"""Reference trajectories y_d(t), one column per tracked output, in each
output's own unit."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .textfiles import read_user_text


@dataclass
class ReferenceConfig:
    """``sine``: y_d = amplitude sin(2 pi t / period), the paper's
    sin(pi t/3) by default; ``smooth-sine``: the same after a quintic blend
    from rest over ``blend_time`` seconds; ``amplitude`` (in each output's
    unit) and ``period`` (s) are a number or one value per tracked output.
    ``csv``: the CSV ``file`` with header ``time,<output names>`` and time
    stamps covering [0, stop_time], linearly interpolated onto the grid."""

    kind: str = "sine"
    amplitude: float | list[float] = 1.0
    period: float | list[float] = 6.0
    blend_time: float = 0.5
    file: str = ""


def read_reference_csv(path: Path | str, names: list[str], stop_time: float) -> tuple[np.ndarray, np.ndarray]:
    """The time stamps and the columns ``names`` of a reference CSV.

    The file has a header ``time,<names>`` (more columns are allowed and
    ignored, in any order), strictly increasing time stamps that cover
    [0, stop_time] and finite values.

    Returns
    -------
    time : ndarray, shape (K,)
        s.
    values : ndarray, shape (K, len(names))

    Raises
    ------
    ConfigError
        A missing file or column, a bad number, time stamps that do not
        increase or do not cover the horizon.
    """
    path = Path(path)
    rows = list(csv.reader(io.StringIO(read_user_text(path, "reference.file"), newline="")))
    if not rows:
        raise ConfigError(f"reference.file {path} is empty; expected a header time,{','.join(names)}")
    header = [h.strip().strip('"') for h in rows[0]]
    missing = [n for n in ["time", *names] if n not in header]
    if missing:
        raise ConfigError(f"reference.file {path} has no column {', '.join(missing)}; its header is "
                          f"{','.join(header)}, expected time,{','.join(names)}")
    columns = [header.index(n) for n in ["time", *names]]
    data = []
    for line, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        try:
            values = [float(row[c]) for c in columns]
        except (ValueError, IndexError):
            raise ConfigError(f"reference.file {path}, line {line}: {row!r} is not a row of numbers") from None
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(f"reference.file {path}, line {line}: {row!r} is not finite")
        data.append(values)
    table = np.array(data, dtype=float).reshape(-1, len(columns))
    time = table[:, 0]
    if len(time) < 2 or not np.all(np.diff(time) > 0):
        raise ConfigError(f"reference.file {path}: the time stamps must increase strictly (at least two rows)")
    tolerance = 1e-9 * max(1.0, stop_time)
    if time[0] > tolerance or time[-1] < stop_time - tolerance:
        raise ConfigError(f"reference.file {path} covers [{time[0]:g}, {time[-1]:g}] s, not the horizon "
                          f"[0, {stop_time:g}] s (plant.stop_time)")
    return time, table[:, 1:]


def reference_signal(config: ReferenceConfig, names: list[str], time: np.ndarray,
                     stop_time: float | None = None) -> np.ndarray:
    """y_d on the time grid, shape (len(time), len(names)).

    ``sine``: amplitude sin(2 pi t / period) per output; the paper's
    sin(pi t/3) with the defaults. It starts at rest position with non-zero
    velocity, which no input can follow from rest: some error near t = 0
    cannot be learned.
    ``smooth-sine``: the sine multiplied by a quintic blend
    s(t) = 10 x^3 - 15 x^4 + 6 x^5, x = t / blend_time (1 after blend_time),
    so position, velocity and acceleration start at 0.
    ``csv``: the file's columns, linearly interpolated onto the grid.
    """
    t = np.asarray(time, dtype=float)
    p = len(names)
    if config.kind == "csv":
        stamps, values = read_reference_csv(config.file, names, float(t[-1] if stop_time is None else stop_time))
        return np.column_stack([np.interp(t, stamps, values[:, j]) for j in range(p)])
    amplitude = np.broadcast_to(np.asarray(config.amplitude, dtype=float), (p,))
    period = np.broadcast_to(np.asarray(config.period, dtype=float), (p,))
    y = amplitude * np.sin(2 * np.pi * t[:, None] / period)
    if config.kind == "smooth-sine":
        x = np.clip(t / config.blend_time, 0.0, 1.0)
        y = y * (10 * x ** 3 - 15 * x ** 4 + 6 * x ** 5)[:, None]
    return y
