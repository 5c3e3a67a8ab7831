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
from pyilc import butterworth, signals
from pyilc.feedback import LinearPD, PDFeedback
from pyilc.export import learner_store
from pyilc.laws import realization
from pyilc.native import NativeModule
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
    users = {ROOT / "fmu_build/models/learner/learner.c": ("ilc_filter.h", "ilc_limits.h", "ilc_pd_feedback.h",
                                                             "ilc_riccati.h", "ilc_signals.h", "ilc_store.h"),
             ROOT / "fmu_build/models/learned_controller/controller.c": ("ilc_pd_feedback.h",),
             ROOT / "fmu_build/models/pd_controller/controller.c": ("ilc_pd_feedback.h",)}
    for path, headers in users.items():
        text = path.read_text()
        for header in headers:
            assert f'#include "{header}"' in text, (path, header)
        assert not re.search(r"if \(u < U_MIN\[i\]\)|\* de\b|proportional \+=|x_new =|dot \+=|sum \+= e|"
                             r"/ \(2\.0 \* STEP_SIZE\)|RGAINS\[k|k \+ LEAD <", text), path
    assert all(f'#include "{h.name}"' in compiled.C_SOURCE for h in compiled.LOOP.headers)
    assert f'#include "{ilc_kernels.FILTER.name}"' in butterworth.C_SOURCE and "x_new =" not in butterworth.C_SOURCE
    assert "proportional +=" not in compiled.C_SOURCE and "u_min[i]) u[i] =" not in compiled.C_SOURCE
    assert not list((ROOT / "fmu_build").rglob("pd_feedback.h"))  # the old copy's place is empty


def test_the_native_modules_build_with_the_kernels():
    """A kernel that does not compile would leave a module None, and the runs on their Python (or scipy) path."""
    assert compiled.load() is not None, compiled.build_error()
    assert butterworth.FILTER.load() is not None, butterworth.FILTER.error
    assert realization.RICCATI.load() is not None, realization.RICCATI.error
    assert learner_store.STORE.load() is not None, learner_store.STORE.error
    assert set(compiled.LOOP.headers) | set(butterworth.FILTER.headers) | set(realization.RICCATI.headers) | \
        set(learner_store.STORE.headers) | {ilc_kernels.SIGNALS} == set(ilc_kernels.HEADERS)  # the signal
    # kernels' C user is the learner


SIGNAL_KERNELS = """
long test_lead_index(long k, long lead, long n);
double test_derivative_at(const double *x, long n, long stride, long k, double h);
double test_cos_angle_of(const double *a, const double *b, long n);
double test_root_mean_square_of(const double *x, long n, long stride);
double test_largest_magnitude(const double *x, long n, long stride);
"""


@pytest.fixture(scope="module")
def signal_kernels():
    """``ilc_signals.h`` compiled on its own, into pyilc's cache folder as its native modules are (the learner FMU
    is its user in C; pyilc computes these in numpy)."""
    source = """
#include "ilc_signals.h"
long test_lead_index(long k, long lead, long n) { return lead_index(k, lead, n); }
double test_derivative_at(const double *x, long n, long stride, long k, double h) { return derivative_at(x, n, stride, k, h); }
double test_cos_angle_of(const double *a, const double *b, long n) { return cos_angle_of(a, b, n); }
double test_root_mean_square_of(const double *x, long n, long stride) { return root_mean_square_of(x, n, stride); }
double test_largest_magnitude(const double *x, long n, long stride) { return largest_magnitude(x, n, stride); }
"""
    module = NativeModule("_pyilc_test_signals", SIGNAL_KERNELS, source, (ilc_kernels.SIGNALS,)).load()
    assert module is not None
    return module


def _pointer(module, values):
    """``values`` as a C array of doubles that keeps its own copy alive (a cast pointer would not)."""
    return module.ffi.from_buffer("double[]", np.array(values, dtype=float))


def test_the_derivative_kernel_is_numpys_gradient_to_the_last_bit(signal_kernels):
    """Every sample of every column of a strided (n, 3) table, the ends one-sided; a non-power-of-two step so that
    a division by h where numpy divides by 2h (or the reverse) shows in the bits."""
    h = 0.0013
    table = np.random.default_rng(3).standard_normal((257, 3)).cumsum(axis=0)
    expected = signals.derivative(table, h)
    lib, first = signal_kernels.lib, _pointer(signal_kernels, table)
    got = np.array([[lib.test_derivative_at(first + c, len(table), 3, k, h) for c in range(3)]
                    for k in range(len(table))])
    assert np.array_equal(got, expected)


@pytest.mark.parametrize("lead", [0, 1, 37, 199, 200, 5000])
def test_the_lead_kernel_takes_the_samples_pyilcs_lead_does(signal_kernels, lead):
    """Every sample of a 200-sample signal led by none, some, all but one, all and more than all of its samples."""
    x = np.random.default_rng(lead).standard_normal(200)
    taken = [signal_kernels.lib.test_lead_index(k, lead, len(x)) for k in range(len(x))]
    assert np.array_equal(x[taken], signals.lead(x, lead))


def test_the_angle_kernel_is_pyilcs_cos_angle(signal_kernels):
    """Against ``signals.cos_angle`` (pairwise sums in numpy, in order here: equal to 1e-15), an angle by hand, the
    clip at +-1 and the zero and non-finite norms."""
    rng = np.random.default_rng(11)
    a, b = rng.standard_normal(6001), rng.standard_normal(6001)
    lib, ptr = signal_kernels.lib, lambda x: _pointer(signal_kernels, x)
    for x, y in ((a, b), (a, a + 1e-3 * b), (a, -a)):
        assert abs(lib.test_cos_angle_of(ptr(x), ptr(y), len(x)) - signals.cos_angle(x, y)) <= 1e-15
    assert lib.test_cos_angle_of(ptr([1.0, 0.0]), ptr([1.0, 1.0]), 2) == pytest.approx(math.sqrt(0.5), abs=2e-16)
    same = [0.02834747652200631, 0.8357651039198697, 0.43276706790505337]  # <a, a> / (|a| |a|) rounds to 1 + 2^-52
    assert lib.test_cos_angle_of(ptr(same), ptr(same), 3) == 1.0 == signals.cos_angle(np.array(same), np.array(same))
    assert lib.test_cos_angle_of(ptr([0.0, 0.0]), ptr([1.0, 2.0]), 2) == 0.0
    assert lib.test_cos_angle_of(ptr([1e200, 1e200]), ptr([1.0, 2.0]), 2) == 0.0  # |a| overflows: 0, as numpy's


def test_the_error_measure_kernels_are_pyilcs(signal_kernels):
    """RMS and max |e| of a column of a strided table against ``signals.root_mean_square`` and numpy, by hand, and
    past the overflow of the squares, where both rescale by the peak."""
    lib = signal_kernels.lib
    table = np.random.default_rng(5).standard_normal((6001, 2))
    held = _pointer(signal_kernels, table)
    column = held + 1  # the second column, every other double
    assert abs(lib.test_root_mean_square_of(column, 6001, 2) / signals.root_mean_square(table[:, 1]) - 1) <= 1e-14
    assert lib.test_largest_magnitude(column, 6001, 2) == np.abs(table[:, 1]).max()
    ptr = lambda x: _pointer(signal_kernels, x)  # noqa: E731
    assert lib.test_root_mean_square_of(ptr([4.0, -2.0, 1.0, 1.0]), 4, 1) == math.sqrt(22 / 4)
    assert lib.test_largest_magnitude(ptr([4.0, -5.0, 1.0]), 3, 1) == 5.0
    assert lib.test_root_mean_square_of(ptr([3e300, 4e300, 0.0, 0.0]), 4, 1) == pytest.approx(2.5e300, rel=1e-15)
    assert math.isinf(lib.test_root_mean_square_of(ptr([math.inf, 1.0]), 2, 1))


def test_the_at_limit_kernel_counts_the_samples_pyilcs_history_counts():
    """``input_at_limit`` (``ilc_limits.h``, the learner's saturated_fraction) against ``run.history.at_limit``
    on values on, just inside and just outside the tolerance of finite and infinite limits, below and above a
    magnitude of 1 (where the tolerance stops being absolute)."""
    from pyilc.run.history import AT_LIMIT, at_limit
    source = """
#include "ilc_limits.h"
int test_at_limit(double x, double lower, double upper, double tolerance)
{
    return input_at_limit(x, lower, upper, tolerance);
}
"""
    module = NativeModule("_pyilc_test_limits", "int test_at_limit(double x, double lower, double upper, double "
                          "tolerance);", source, (ilc_kernels.LIMITS,)).load()
    assert module is not None
    for lower, upper in ((-0.4, 0.4), (-50.0, 3.0), (-np.inf, 2.5), (-0.2, np.inf), (-np.inf, np.inf)):
        cases = []
        for bound in (lower, upper):
            if not np.isfinite(bound):
                continue
            reach = AT_LIMIT * max(1.0, abs(bound))
            cases += [bound, bound + 0.999 * reach, bound - 0.999 * reach, bound + 1.001 * reach, bound - 1.5 * reach]
        cases += [0.0, np.nan]
        u = np.array(cases)[:, None]
        expected = at_limit(u, ([lower], [upper]))[:, 0]
        got = [bool(module.lib.test_at_limit(x, lower, upper, AT_LIMIT)) for x in u[:, 0]]
        assert got == list(expected), (lower, upper)
        assert got.count(True) == 3 * np.isfinite([lower, upper]).sum()  # on it and the two just inside
