"""The kernel library (``ilc_kernels``): each C kernel once, held to its numpy
reference in pyilc. The PD controller FMU, whose own PD arithmetic
(kd ((e - e_prev) / h)) differed from pyilc's in the last bit of 528 of 6001
samples, now runs the kernel and gives pyilc's ``PDFeedback`` to the last
bit; every model and the compiled loop include the one header."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

import ilc_kernels
from fmu_build.builder import build_all
from fmu_build.pd_controller import PD_CONTROLLER
from pyilc import butterworth
from pyilc.feedback import LinearPD, PDFeedback
from pyilc.plant import compiled

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def pd_controller(tmp_path_factory) -> Path:
    built = {b.fmi_version: b.path for b in build_all(PD_CONTROLLER, tmp_path_factory.mktemp("pd"))}
    return built[2]


def test_the_pd_controller_fmu_is_pyilcs_pd_feedback_to_the_last_bit(pd_controller, tmp_path):
    h, kp, kd, amplitude, period, n = 0.001, 2.3, 0.37, 1.0, 6.0, 3000
    rng = np.random.default_rng(7)
    angles = 0.8 * np.sin(1.3 * np.arange(n) * h) + 0.01 * rng.standard_normal(n)
    md = read_model_description(str(pd_controller))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(pd_controller), unzipdir=str(tmp_path / "x")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="pd")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.setReal([vr["kp"], vr["kd"], vr["amplitude"], vr["period"]], [kp, kd, amplitude, period])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    taus, references = [], []
    for k in range(n):
        references.append(slave.getReal([vr["reference"]])[0])  # r at the controller's own clock, summed h by h
        slave.setReal([vr["angle"]], [float(angles[k])])
        slave.doStep(k * h, h)
        taus.append(slave.getReal([vr["tau"]])[0])
    slave.terminate()
    slave.freeInstance()
    assert np.allclose(references, [amplitude * math.sin(2.0 * math.pi * k * h / period) for k in range(n)],
                       rtol=0, atol=1e-12)
    reference = np.array(references)[:, None]
    feedback = PDFeedback(LinearPD(reference, [0], np.array([[kp]]), np.array([[kd]]), step_size=h))
    feedback.reset()
    expected = [feedback(k, np.array([angles[k]]))[0] for k in range(n)]
    assert np.array_equal(np.array(taus), np.array(expected))  # bit for bit, every sample


def test_every_c_that_runs_a_kernel_includes_the_one_header_and_has_no_copy():
    """The compiled loop and the models include the kernels by name; none of them writes the PD sum or the
    clipping out again."""
    users = {ROOT / "fmu_build/models/learner/learner.c": ("ilc_filter.h", "ilc_limits.h", "ilc_pd_feedback.h"),
             ROOT / "fmu_build/models/learned_controller/controller.c": ("ilc_pd_feedback.h",),
             ROOT / "fmu_build/models/pd_controller/controller.c": ("ilc_pd_feedback.h",)}
    for path, headers in users.items():
        text = path.read_text()
        for header in headers:
            assert f'#include "{header}"' in text, (path, header)
        assert not re.search(r"if \(u < U_MIN\[i\]\)|\* de\b|proportional \+=|x_new =", text), path
    assert all(f'#include "{h.name}"' in compiled.C_SOURCE for h in compiled.LOOP.headers)
    assert f'#include "{ilc_kernels.FILTER.name}"' in butterworth.C_SOURCE and "x_new =" not in butterworth.C_SOURCE
    assert "proportional +=" not in compiled.C_SOURCE and "u_min[i]) u[i] =" not in compiled.C_SOURCE
    assert not list((ROOT / "fmu_build").rglob("pd_feedback.h"))  # the old copy's place is empty


def test_the_native_modules_build_with_the_kernels():
    """A kernel that does not compile would leave a module None, and the runs on their Python (or scipy) path."""
    assert compiled.load() is not None, compiled.build_error()
    assert butterworth.FILTER.load() is not None, butterworth.FILTER.error
    assert set(compiled.LOOP.headers) | set(butterworth.FILTER.headers) == set(ilc_kernels.HEADERS)
