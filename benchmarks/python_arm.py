"""The flexible arm as a Python FMU (pythonfmu): what a Python user would
otherwise build. Same physics as the native FMU (modal data from the exact
clamped eigenfunctions of tests/beam_reference.py, bundled into the FMU) and
the same exact zero-order-hold step, in numpy. Built by benchmarks/run.py
with `pythonfmu build`."""

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Real
from scipy.linalg import expm

from beam_reference import Arm, ModalReference


class FlexibleArmPy(Fmi2Slave):
    author = "pyilc benchmarks"
    description = "Flexible arm in Python (benchmark baseline)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.tau = 0.0
        self.tip_angle = 0.0
        self.hub_angle = 0.0
        self.register_variable(Real("tau", causality=Fmi2Causality.input))
        self.register_variable(Real("tip_angle", causality=Fmi2Causality.output))
        self.register_variable(Real("hub_angle", causality=Fmi2Causality.output))
        self._model = None
        self._h = None

    def exit_initialization_mode(self):
        self._model = ModalReference(Arm(), 3)
        self._z = np.zeros(self._model.A.shape[0])

    def _discretise(self, h):
        n = self._z.size
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n] = self._model.A * h
        aug[:n, n] = self._model.B * h
        e = expm(aug)
        self._phi, self._gamma, self._h = e[:n, :n], e[:n, n], h

    def do_step(self, current_time, step_size):
        if step_size != self._h:
            self._discretise(step_size)
        self._z = self._phi @ self._z + self._gamma * self.tau
        out = self._model.outputs(self._z[:, None])
        self.tip_angle = float(out["tip_angle"][0])
        self.hub_angle = float(out["hub_angle"][0])
        return True
