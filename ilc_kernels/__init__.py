"""The numeric kernels pyilc's laws run, in C, once: the C headers that
pyilc's native modules (the compiled trial loop) and the FMU builder's
models (the learner, the learned controller, the PD controller) both
compile. Each kernel does the operations of its numpy reference in pyilc,
in the same order, so that its result is that reference's to the last bit
where the tests say so; the learner's store format is here too, the one
reader of it pyilc and the learner share. This package has no Python
numerics; it only says where the headers are.
"""

from __future__ import annotations

from pathlib import Path

FOLDER = Path(__file__).parent
"""The folder holding the headers (a C compiler's include folder: each name starts with ``ilc_``, so that none
hides a system header)."""

PD_FEEDBACK = FOLDER / "ilc_pd_feedback.h"
"""The PD feedback of a command from the fed-back errors (``pyilc.feedback.LinearPD``'s)."""
LIMITS = FOLDER / "ilc_limits.h"
"""The applied input clipped at the actuator's limits and rate limit (``pyilc.plant.trial.clip_to_limits``,
``limit_rate``) and a value clipped as ``numpy.clip`` does."""

FILTER = FOLDER / "ilc_filter.h"
"""scipy.signal's second-order-section filter and its zero-phase form with odd extension (``pyilc.butterworth``)."""

SIGNALS = FOLDER / "ilc_signals.h"
"""The lead's sample, the derivative, the angle between two vectors and the error measures (``pyilc.signals``'
lead, derivative, cos_angle and error_measures), the learner's."""

RICCATI = FOLDER / "ilc_riccati.h"
"""Norm-optimal ILC's update by its Riccati recursion and the recursion's gains (``pyilc.laws.realization``'s
``RiccatiTracker``)."""

STORE = FOLDER / "ilc_store.h"
"""The learner's store: its state file (``learner.txt``) and the roll-forward of a commit, which the learner
writes and reads and ``pyilc.export.learner_store`` reads."""

HEADERS = (PD_FEEDBACK, LIMITS, FILTER, SIGNALS, RICCATI, STORE)
