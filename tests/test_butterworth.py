"""The Q filter without scipy.signal at run time (``pyilc.butterworth``):
its compiled section filter against scipy's own functions, to the last bit;
the designs kept once per machine; the fall-back where nothing can be
compiled; and what a run imports."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.signal import butter, sosfilt, sosfilt_zi, sosfiltfilt

from pyilc import butterworth
from pyilc.native import NativeModule
from pyilc.signals import ZeroPhaseLowPass

DESIGNS = [(order, band) for order in (1, 2, 3, 4) for band in (0.003, 0.05, 0.37, 0.9)]


@pytest.fixture
def own_cache(tmp_path, monkeypatch):
    """A cache folder of the test's own, and no design remembered by this process."""
    monkeypatch.setenv("PYILC_CACHE", str(tmp_path))
    monkeypatch.setattr(butterworth, "_designs", {})
    return tmp_path


def padlen(sos: np.ndarray) -> int:
    """scipy's default pad length for these sections, counted by hand: 3 (2 s + 1 - zeros at the end)."""
    return 3 * (2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum())))


@pytest.mark.parametrize("order, band", DESIGNS)
def test_the_compiled_filter_is_scipys_to_the_last_bit(order, band):
    assert butterworth.FILTER.load() is not None, butterworth.FILTER.error
    sos, zi = butterworth.sections(order, band)
    assert np.array_equal(sos, butter(order, band, output="sos")) and np.array_equal(zi, sosfilt_zi(sos))
    rng = np.random.default_rng(order)
    for x in (rng.standard_normal(3001).cumsum(), rng.standard_normal((400, 3)).cumsum(axis=0)):
        ours = butterworth.filtfilt_odd(sos, zi, x, padlen(sos))
        assert ours.shape == x.shape
        assert np.array_equal(ours, sosfiltfilt(sos, x, axis=0, padtype="odd", padlen=padlen(sos)))
    x = rng.standard_normal(777)
    assert np.array_equal(butterworth.sosfilt(sos, x), sosfilt(sos, x))
    assert np.array_equal(butterworth.sosfilt(sos, x, zi=3 * zi), sosfilt(sos, x, zi=3 * zi)[0])


def test_a_filter_too_short_for_its_extension_is_refused_as_scipy_refuses_it():
    sos, zi = butterworth.sections(2, 0.1)
    with pytest.raises(ValueError, match="greater than padlen, which is 15"):
        butterworth.filtfilt_odd(sos, zi, np.ones(15), 15)


def test_a_design_is_kept_once_per_machine_and_read_back_exactly(own_cache):
    sos, zi = butterworth.sections(2, 0.0123)
    kept = list(own_cache.glob("butterworth/scipy-*/order2-*.json"))
    assert len(kept) == 1
    text = json.loads(kept[0].read_text())
    assert float.fromhex(text["band"]) == 0.0123
    # another process reads the file and does not import scipy.signal to design it
    code = ("import sys, numpy as np; from pyilc import butterworth; sos, zi = butterworth.sections(2, 0.0123); "
            "print('scipy.signal' in sys.modules); print(repr(sos.tolist())); print(repr(zi.tolist()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYILC_CACHE": str(own_cache)}).stdout.splitlines()
    assert out[0] == "False"
    assert np.array_equal(np.array(eval(out[1])), sos) and np.array_equal(np.array(eval(out[2])), zi)


def test_a_damaged_design_file_is_designed_again(own_cache):
    sos, _ = butterworth.sections(3, 0.2)
    path = next(own_cache.glob("butterworth/scipy-*/order3-*.json"))
    path.write_text('{"sos": [[1, 2')  # torn
    butterworth._designs.clear()
    again, zi = butterworth.sections(3, 0.2)
    assert np.array_equal(again, sos) and np.array_equal(zi, sosfilt_zi(sos))
    assert json.loads(path.read_text())["order"] == 3  # written whole again


def test_where_nothing_can_be_compiled_scipy_filters(monkeypatch):
    broken = NativeModule("_pyilc_broken", "void f(void);", "this is not C")
    monkeypatch.setattr(butterworth, "FILTER", broken)
    q = ZeroPhaseLowPass(1.5, 1e-3)
    x = np.sin(np.linspace(0, 9, 2001)) + 0.1 * np.cos(np.linspace(0, 900, 2001))
    assert np.array_equal(q(x), sosfiltfilt(q.sections, x, padtype="odd", padlen=q.padlen))
    assert broken.error is not None and "Error" in broken.error


def run_imports(statement: str) -> list[str]:
    code = (f"import sys; {statement}; "
            "print(sorted(m for m in ('scipy.signal', 'scipy.linalg', 'scipy.sparse') if m in sys.modules) + "
            "['riccati'] * any(m.startswith('_pyilc_riccati') for m in sys.modules))")
    return eval(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)


def test_a_pd_family_run_loads_no_scipy_module_and_a_model_based_one_loads_them_ahead(fmus, foreign_fmus):
    """The set-up imports, before the FMU opens, what the law will need (``load_ahead``): nothing of scipy for
    the PD family on a compiled FMU, whose Q filter is ours; scipy.linalg, signal and sparse for the
    model-based laws, with norm-optimal's Riccati module, and for every law on an FMU that embeds Python
    (pythonfmu's)."""
    config = ("from pyilc.experiment.config import from_dict; from pyilc.experiment.setup import load_ahead; "
              "load_ahead(from_dict({'plant': {'fmu': %r}, 'law': {'name': '%s'}}))")
    everything = ["scipy.linalg", "scipy.signal", "scipy.sparse"]
    assert run_imports(config % (str(fmus[2]), "ocl-pd-beta")) == []
    assert run_imports(config % (str(fmus[2]), "norm-optimal")) == [*everything, "riccati"]
    assert run_imports(config % (str(fmus[2]), "gradient")) == everything
    pythonfmu = ("from pyilc.experiment.config import from_dict; from pyilc.experiment.setup import load_ahead; "
                 f"load_ahead(from_dict({{'plant': {{'fmu': {str(foreign_fmus['msd'])!r}, 'inputs': ['F'], "
                 "'outputs': ['x'], 'record': [], 'disturbance': ''}, 'law': {'name': 'pd'}}))")
    assert run_imports(pythonfmu) == everything
    assert run_imports(pythonfmu.replace("'name': 'pd'", "'name': 'norm-optimal'")) == [*everything, "riccati"]
    assert run_imports("import pyilc.signals, pyilc.laws.registry") == []
