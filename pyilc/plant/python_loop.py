"""The trial loop in Python, beside the compiled one (``compiled``): what
runs a trial the compiled loop cannot (FMI 3 arrays, a feedback that is not
a linear PD law, ``plant.loop = "python"``, no C compiler), the same
operations in the same order so that both give the same trial bit for bit;
and the responses to changed inputs from the FMU states saved along a
trial. The FMU is rewound by the caller."""

from __future__ import annotations

import ctypes
from typing import Callable

import numpy as np

from ..errors import PlantError
from ..feedback import Feedback
from .fmi import FmiInstance
from .options import PlantOptions
from .trial import TrialLayout, change_within_limits, clip_to_limits, clipped_away, limit_rate

Bounds = tuple[tuple[float, ...], tuple[float, ...]] | None


def run_trial(layout: TrialLayout, fmi: FmiInstance, options: PlantOptions, recorded: tuple[str, ...],
              u_ff: np.ndarray, feedback: Feedback | None, disturbance: np.ndarray | None, limits: Bounds,
              rate_steps: tuple[float, ...] | None) -> tuple[np.ndarray, np.ndarray]:
    """One trial from the rewound FMU: the inputs applied, shape (N+1, m), and the recorded outputs, shape
    (N+1, q), as ``FmuPlant.run_trial`` describes them."""
    n, h, m = options.n_steps, options.step_size, len(options.inputs)
    n_out = len(recorded)
    # outputs are read straight into one buffer (no copy per step); the
    # feedback gets a view of the row just read
    buffer = (ctypes.c_double * ((n + 1) * n_out))()
    outputs = np.frombuffer(buffer, dtype=np.float64).reshape(n + 1, n_out)
    row_bytes = 8 * n_out
    comp, vr_in, val_in, vr_out = layout.component, layout.vr_in, layout.val_in, layout.vr_out
    set_, get, step = layout.set_real, layout.get_real, layout.do_step
    fmi3 = layout.fmi3
    flags = tuple(ctypes.byref(x) for x in layout.flags) + (ctypes.byref(layout.last_time),) if fmi3 else ()
    if feedback is not None:
        feedback.reset()
    dist = disturbance.tolist() if disturbance is not None else None
    dist_val = (ctypes.c_double * 1)()
    vr_dist = layout.vr_dist
    exo = layout.exo.tolist() if layout.exo is not None else None
    n_exo, vr_exo = len(layout.vr_exo), layout.vr_exo
    exo_val = (ctypes.c_double * n_exo)()
    u = np.empty((n + 1, m))
    inputs = ", ".join(options.inputs)

    def fail(what: str, k: int, status: int) -> PlantError:
        return fmi.failure(what, k, status, h)

    base = ctypes.addressof(buffer)
    a_in, a_out = layout.inputs, layout.outputs
    grouped_out = a_out.grouped
    n_vr_out, n_vr_in, n_val_in = len(a_out.value_references), len(a_in.value_references), a_in.n_values
    if grouped_out:  # FMI 3 arrays: every element of the recorded variables, then the channels picked out
        values_out, picks = layout.val_out, a_out.positions
        values_out_address = ctypes.addressof(values_out)

    def read(k):
        if grouped_out:
            status = get(comp, vr_out, n_vr_out, values_out_address, a_out.n_values)
            outputs[k] = [values_out[i] for i in picks]
            return status
        target = base + k * row_bytes
        return get(comp, vr_out, n_out, target, n_out) if fmi3 else get(comp, vr_out, n_out, target)

    status = read(0)
    if status > 1:
        raise fail("reading the outputs", 0, status)
    ff = u_ff.tolist()  # Python floats: per-step numpy indexing costs more than the FMU's step
    previous = ff[0]  # the input applied at the step before (step 0 has none: the rate limit starts at step 1)
    for k in range(n):
        uk = [a + b for a, b in zip(ff[k], feedback(k, outputs[k]))] if feedback is not None else ff[k]
        if rate_steps is not None and k > 0:
            uk = limit_rate(uk, previous, rate_steps)
        if limits is not None:
            uk = clip_to_limits(uk, *limits)
        previous = uk
        if a_in.grouped:
            for j, position in enumerate(a_in.positions):
                val_in[position] = uk[j]
        else:
            for j in range(m):
                val_in[j] = uk[j]
        u[k] = uk
        status = set_(comp, vr_in, n_vr_in, val_in, n_val_in) if fmi3 else set_(comp, vr_in, m, val_in)
        if status > 1:
            raise fail(f"setting {inputs} = {[float(x) for x in uk]!r}", k, status)
        if dist is not None:
            dist_val[0] = dist[k]
            status = set_(comp, vr_dist, 1, dist_val, 1) if fmi3 else set_(comp, vr_dist, 1, dist_val)
            if status > 1:
                raise fail("setting the disturbance", k, status)
        if exo is not None:
            for j in range(n_exo):
                exo_val[j] = exo[k][j]
            status = set_(comp, vr_exo, n_exo, exo_val, n_exo) if fmi3 else set_(comp, vr_exo, n_exo, exo_val)
            if status > 1:
                raise fail("setting the exogenous inputs", k, status)
        status = step(comp, k * h, h, True, *flags) if fmi3 else step(comp, k * h, h, 1)
        if status > 1:
            raise fail("doStep", k, status)
        status = read(k + 1)
        if status > 1:
            raise fail("reading the outputs", k + 1, status)
    u[n] = u[n - 1]
    finite = np.isfinite(outputs)
    if not finite.all():  # the compiled loop stops at the first one; the same message here
        k, j = np.argwhere(~finite)[0]
        raise PlantError(f"output {recorded[j]} is not finite ({float(outputs[k, j])!r}) at step {k} "
                         f"(t = {k * h:g} s)")
    return u, outputs


def responses_from_states(layout: TrialLayout, fmi: FmiInstance, options: PlantOptions, recorded: tuple[str, ...],
                          u: np.ndarray, changes: np.ndarray, columns: list[int], first: int, last: int,
                          limits: Bounds, rate_steps: tuple[float, ...] | None
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """``FmuPlant.changed_input_responses`` from the FMU state saved at every
    sample of the trial on ``u`` (the FMU rewound): the inputs that trial
    applied, its outputs, the responses and the FMU steps taken."""
    n, m, h = options.n_steps, len(options.inputs), options.step_size
    vr_in, vr_out = list(layout.vr_in), list(layout.vr_out)
    vr_exo, exo = list(layout.vr_exo), layout.exo

    def step(k: int, uk: list[float], previous: list[float] | None = None) -> tuple[list[float], list[float]]:
        if previous is not None and rate_steps is not None:
            uk = limit_rate(uk, previous, rate_steps)
        if limits is not None:
            uk = clip_to_limits(uk, *limits)
        fmi.set_reals(vr_in, uk)
        if exo is not None:
            fmi.set_reals(vr_exo, exo[k].tolist())
        fmi.do_step(k * h, h, False)  # a state before this point is set again
        return uk, fmi.get_reals(vr_out)

    ff = u.tolist()
    applied = np.empty((n + 1, m))
    outputs = np.empty((n + 1, len(recorded)))
    outputs[0] = fmi.get_reals(vr_out)
    states: list = []
    call: Callable = fmi.call
    try:
        for k in range(n):
            states.append(fmi.get_state() if first <= k < last else None)
            applied[k], outputs[k + 1] = call(lambda: step(k, ff[k], applied[k - 1].tolist() if k > 0 else None))
        applied[n] = applied[n - 1]
        responses = np.zeros((last - first, m, n + 1, len(columns)))
        changed = np.empty((n + 1, len(recorded)))
        for j in range(first, last):
            for i in range(m):
                fmi.set_state(states[j])
                uj = list(applied[j])
                uj[i] += change_within_limits(applied[j, i], i, changes[i], limits)
                uj_applied, changed[j + 1] = call(lambda: step(j, uj))
                applied_change = uj_applied[i] - applied[j, i]
                if applied_change == 0:
                    raise clipped_away(options.inputs[i], j, changes[i])
                for k in range(j + 1, n):  # the trial's applied inputs (the rate limit off: the FMU's response)
                    changed[k + 1] = call(lambda: step(k, applied[k].tolist()))[1]
                responses[j - first, i, j + 1:] = \
                    (changed[j + 1:, columns] - outputs[j + 1:, columns]) / applied_change
    finally:
        for state in states:
            if state is not None:
                fmi.free_state(state)
    if not np.isfinite(responses).all():
        raise PlantError("an output along a changed trial is not finite")
    return applied, outputs, responses, n + m * sum(n - j for j in range(first, last))
