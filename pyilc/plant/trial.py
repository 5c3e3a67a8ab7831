"""What a trial is and what both trial loops (the Python one and the
compiled one) step it with: ``Trial``, a trial's signals; ``TrialLayout``,
an FMU instance's value references, buffers and C functions laid out once;
and the limits as both loops apply them."""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from ..errors import PlantError
from .channels import Access
from .fmi import FmiInstance


@dataclass
class Trial:
    """Signals of one trial on the grid t_k = k h, k = 0..N.

    ``u[k, i]`` is input i held over [t_k, t_k+1) (``u[N]`` repeats
    ``u[N-1]``); ``outputs[k, j]`` is output j measured at t_k. ``wall_s``
    is the trial's wall time including the rewind, ``rewind_s`` the rewind's.

    Attributes
    ----------
    time : ndarray, shape (N+1,)
        t_k, s.
    u : ndarray, shape (N+1, m)
        The input applied, in the inputs' units (feed-forward, feedback and
        disturbance, within the limits).
    outputs : ndarray, shape (N+1, q)
        The recorded outputs, in their units, in the order of ``output_names``.
    output_names : tuple of str
    wall_s, rewind_s : float
        s.

    Examples
    --------
    >>> import numpy as np, pyilc
    >>> options = pyilc.PlantOptions(inputs=["tau"], tracked=["tip_angle"], record=["hub_angle"], stop_time=0.5)
    >>> with pyilc.FmuPlant("build/fmi2/FlexibleArm.fmu", options) as plant:
    ...     trial = plant.run_trial(np.full((501, 1), 0.1))
    >>> float(trial.time[-1]), trial.u.shape, trial.output_names, trial.outputs.shape
    (0.5, (501, 1), ('tip_angle', 'hub_angle'), (501, 2))
    """

    time: np.ndarray
    u: np.ndarray
    outputs: np.ndarray
    output_names: tuple[str, ...]
    wall_s: float = 0.0
    rewind_s: float = 0.0

    def output(self, name: str) -> np.ndarray:
        """One output's samples, shape (N+1,)."""
        return self.outputs[:, self.output_names.index(name)]

    def columns(self, names: tuple[str, ...] | list[str]) -> np.ndarray:
        """The outputs ``names`` as columns, shape (N+1, len(names))."""
        return self.outputs[:, [self.output_names.index(n) for n in names]]


def limit_rate(values: list[float], previous, steps) -> list[float]:
    """Each value moved at most ``steps`` from the ``previous`` applied
    one: clipped at previous - step and previous + step, the compiled
    loop's way."""
    return clip_to_limits(values, [b - s for b, s in zip(previous, steps)], [b + s for b, s in zip(previous, steps)])


def clip_to_limits(values: list[float], lower, upper) -> list[float]:
    """Each value clipped at its input's limits, the compiled loop's way
    (a value below the lower limit becomes it, then one above the upper;
    NaN passes, for the FMU to refuse)."""
    out = []
    for x, lo, hi in zip(values, lower, upper):
        if x < lo:
            x = lo
        if x > hi:
            x = hi
        out.append(x)
    return out


def change_within_limits(value: float, i: int, change: float,
                         limits: tuple[tuple[float, ...], tuple[float, ...]] | None) -> float:
    """``change`` of input i from its applied ``value``, or the same the other way where its ``limits`` ((lower,
    upper) per input; None for none) leave no room that way (a learned input at its upper limit is changed
    downward)."""
    if limits is None:
        return float(change)
    lower, upper = limits[0][i], limits[1][i]
    if value + change > upper or value + change < lower:
        return -float(change)
    return float(change)


def clipped_away(name: str, j: int, change: float) -> PlantError:
    """The error of a change of input ``name`` at sample ``j`` that its limits clipped away."""
    return PlantError(f"input {name} at sample {j}: the change {float(change)!r} was clipped away by its limits")


class TrialLayout:
    """An FMU instance's trial, laid out once: the value references and
    ctypes buffers of the driven inputs, recorded outputs, disturbance and
    exogenous inputs, the exogenous series on the grid, and the FMU's C
    functions that set the inputs, read the outputs and step (with their
    addresses, for the compiled loop).

    Parameters
    ----------
    fmi : FmiInstance
    inputs, outputs : Access
        The driven inputs' set and the recorded outputs' get.
    disturbance_reference : int or None
        The disturbance input's value reference.
    exogenous_references : list of int
    exogenous : ndarray, shape (N+1, k), or None
        The exogenous inputs' series, the same every trial.
    """

    def __init__(self, fmi: FmiInstance, inputs: Access, outputs: Access, disturbance_reference: int | None,
                 exogenous_references: list[int], exogenous: np.ndarray | None):
        self.fmi3 = fmi.version == 3
        self.component = fmi.component
        self.inputs, self.outputs = inputs, outputs  # one value reference per channel unless grouped
        self.vr_in = (ctypes.c_uint32 * len(inputs.value_references))(*inputs.value_references)
        self.val_in = (ctypes.c_double * inputs.n_values)(*inputs.template.tolist())
        self.vr_out = (ctypes.c_uint32 * len(outputs.value_references))(*outputs.value_references)
        self.val_out = (ctypes.c_double * outputs.n_values)()
        self.vr_dist = None if disturbance_reference is None else (ctypes.c_uint32 * 1)(disturbance_reference)
        self.vr_exo = (ctypes.c_uint32 * len(exogenous_references))(*exogenous_references)
        self.exo = exogenous
        dll = fmi.slave.dll  # the FMU's library as fmpy loaded it: its functions with fmpy's argument types
        set_name, get_name, step_name = fmi.LOOP_FUNCTIONS
        self.set_real, get, self.do_step = getattr(dll, set_name), getattr(dll, get_name), getattr(dll, step_name)
        self.addresses = [ctypes.cast(fn, ctypes.c_void_p).value for fn in (self.set_real, get, self.do_step)]
        """(set reals, get reals, do step): the compiled loop calls them by address."""
        # the getter once more, taking the values' address as an integer, so a
        # trial reads each step's outputs straight into its row of one buffer
        extra = (ctypes.c_size_t,) if self.fmi3 else ()
        prototype = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
                                     ctypes.c_void_p, *extra)
        self.get_real = prototype(self.addresses[1])
        self.flags = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()]
        self.last_time = ctypes.c_double()

    @property
    def component_address(self) -> int:
        """The instance's handle as an integer, as the compiled loop takes it."""
        return self.component if isinstance(self.component, int) else \
            ctypes.cast(self.component, ctypes.c_void_p).value

    @property
    def grouped(self) -> bool:
        """Whether the driven or recorded variables are FMI 3 arrays (set and got whole)."""
        return self.inputs.grouped or self.outputs.grouped
