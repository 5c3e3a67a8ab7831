"""The Q filter's arithmetic without importing ``scipy.signal`` (which takes
over a second to import, longer than a short run): Butterworth low-pass
sections designed by scipy once per machine and kept in pyilc's cache
folder, and scipy's second-order-section filter and its forward-backward
form with odd extension as a small C module of our own (the kernel
library's ``ilc_filter.h``, which the learner FMU compiles too), operation
for operation as scipy computes them, so that its results are scipy's to the
last bit (the tests compare them). Where the C module cannot be built, or
the cache cannot be written, scipy.signal does the work.

Nothing here imports scipy until it must: ``prepare`` does what a run
will need before an FMU opens (``embedded_python``'s rule).
"""

from __future__ import annotations

import json
import os
import tempfile
import threading

import ilc_kernels
import numpy as np

from .embedded_python import import_ahead
from .native import NativeModule, cache_folder
from .versions import scipy_version

C_DECLARATIONS = """
void pyilc_sosfilt(const double *sos, int sections, double *x, long n, double *zi);
void pyilc_filtfilt_odd(const double *sos, const double *zi, int sections, const double *x, long n, long pad,
                        double *out, double *work, double *state);
"""

C_SOURCE = r"""
#include "ilc_filter.h"

/* scipy.signal.sosfilt (the kernel's sosfilt_sections) */
void pyilc_sosfilt(const double *sos, int sections, double *x, long n, double *zi)
{
    sosfilt_sections(sos, sections, x, n, zi);
}

/* scipy.signal.sosfiltfilt, padtype "odd", of one contiguous signal into out (the kernel's filtfilt_odd); work
   holds n + 2 pad samples, state 2 sections */
void pyilc_filtfilt_odd(const double *sos, const double *zi, int sections, const double *x, long n, long pad,
                        double *out, double *work, double *state)
{
    filtfilt_odd(sos, zi, sections, x, n, 1, pad, out, 1, work, state);
}
"""

FILTER = NativeModule("_pyilc_sections", C_DECLARATIONS, C_SOURCE, (ilc_kernels.FILTER,))

_designs: dict[tuple[int, float], tuple[np.ndarray, np.ndarray]] = {}
_designs_lock = threading.Lock()


def _design_path(order: int, band: float):
    return cache_folder() / "butterworth" / f"scipy-{scipy_version()}" / f"order{order}-{band.hex()}.json"


def sections(order: int, band: float) -> tuple[np.ndarray, np.ndarray]:
    """A Butterworth low-pass's second-order sections and their state at rest
    under a unit input: scipy's ``butter(order, band, output="sos")`` and
    ``sosfilt_zi`` of them, designed once per machine.

    Parameters
    ----------
    order : int
        Butterworth order.
    band : float
        Cutoff as a fraction of the Nyquist frequency, in (0, 1).

    Returns
    -------
    sos : ndarray, (s, 6)
    zi : ndarray, (s, 2)
    """
    key = (int(order), float(band))
    with _designs_lock:
        if key not in _designs:
            _designs[key] = _read_or_design(*key)
        sos, zi = _designs[key]
    return sos.copy(), zi.copy()


def _read_or_design(order: int, band: float) -> tuple[np.ndarray, np.ndarray]:
    path = _design_path(order, band)
    try:
        kept = json.loads(path.read_text())
        return (np.array([[float.fromhex(v) for v in row] for row in kept["sos"]]),
                np.array([[float.fromhex(v) for v in row] for row in kept["zi"]]))
    except (OSError, ValueError, KeyError, TypeError):
        pass
    from scipy.signal import butter, sosfilt_zi
    sos = butter(order, band, output="sos")
    zi = sosfilt_zi(sos)
    text = json.dumps({"order": order, "band": band.hex(), "sos": [[float(v).hex() for v in row] for row in sos],
                       "zi": [[float(v).hex() for v in row] for row in zi]})
    try:  # written whole under another name, then renamed: processes may race here
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".tmp", delete=False) as f:
            f.write(text)
        os.replace(f.name, path)
    except OSError:
        pass  # a read-only cache: designed again in the next process
    return sos, zi


def prepare(order: int, band: float) -> None:
    """Design the filter and load what filtering with it needs, now (before
    an FMU opens)."""
    sections(order, band)
    if FILTER.load() is None:
        import_ahead("scipy.signal")  # the fallback


def sosfilt(sos: np.ndarray, x: np.ndarray, zi: np.ndarray | None = None) -> np.ndarray:
    """scipy's ``sosfilt(sos, x)`` of one signal (n,), from the state ``zi``
    ((s, 2), zero when None); the filtered signal."""
    x = np.array(x, dtype=float)  # a copy, filtered in place
    state = np.zeros((len(sos), 2)) if zi is None else np.array(zi, dtype=float)
    module = FILTER.load()
    if module is None:
        from scipy.signal import sosfilt as scipy_sosfilt
        return scipy_sosfilt(sos, x, zi=state)[0]
    sos = np.ascontiguousarray(sos, dtype=float)
    ffi = module.ffi
    module.lib.pyilc_sosfilt(ffi.from_buffer("double[]", sos), len(sos), ffi.from_buffer("double[]", x), len(x),
                             ffi.from_buffer("double[]", state))
    return x


def filtfilt_odd(sos: np.ndarray, zi: np.ndarray, x: np.ndarray, pad: int) -> np.ndarray:
    """scipy's ``sosfiltfilt(sos, x, axis=0, padtype="odd", padlen=pad)``:
    each column of x ((n,) or (n, m)) forward and backward, started at rest
    from its first sample (``zi`` is ``sosfilt_zi(sos)``)."""
    x = np.asarray(x, dtype=float)
    module = FILTER.load()
    if module is None:
        from scipy.signal import sosfiltfilt
        return sosfiltfilt(sos, x, axis=0, padtype="odd", padlen=pad)
    n = x.shape[0]
    if n <= pad:
        raise ValueError(f"The length of the input vector x must be greater than padlen, which is {pad}.")
    columns = np.ascontiguousarray(x.reshape(n, -1).T)
    out = np.empty_like(columns)
    work, state = np.empty(n + 2 * pad), np.empty(2 * len(sos))
    sos, zi = np.ascontiguousarray(sos, dtype=float), np.ascontiguousarray(zi, dtype=float)
    ffi, lib = module.ffi, module.lib
    sos_c, zi_c, work_c, state_c = (ffi.from_buffer("double[]", a) for a in (sos, zi, work, state))
    for column, result in zip(columns, out):
        lib.pyilc_filtfilt_odd(sos_c, zi_c, len(sos), ffi.from_buffer("double[]", column), n, pad,
                               ffi.from_buffer("double[]", result), work_c, state_c)
    return out.T.reshape(x.shape)
