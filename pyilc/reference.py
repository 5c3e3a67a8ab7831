"""Reference trajectories y_d(t), rad."""

from __future__ import annotations

import numpy as np

from .config import ReferenceConfig


def reference_signal(config: ReferenceConfig, time: np.ndarray) -> np.ndarray:
    """y_d on the time grid.

    ``sine``: amplitude sin(2 pi t / period); the paper's sin(pi t/3) with
    the defaults. It starts at rest position with non-zero velocity, which
    no input can follow from rest: some error near t = 0 cannot be learned.
    ``smooth-sine``: the sine multiplied by a quintic blend
    s(t) = 10 x^3 - 15 x^4 + 6 x^5, x = t / blend_time (1 after blend_time),
    so position, velocity and acceleration start at 0.
    """
    t = np.asarray(time, dtype=float)
    y = config.amplitude * np.sin(2 * np.pi * t / config.period)
    if config.kind == "smooth-sine":
        x = np.clip(t / config.blend_time, 0.0, 1.0)
        y = y * (10 * x ** 3 - 15 * x ** 4 + 6 * x ** 5)
    return y
