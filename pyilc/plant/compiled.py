"""The compiled trial loop: one trial of an FMU stepped in C, calling the
FMU's own FMI functions (FMI 2 or 3) through the addresses fmpy loaded,
with the feed-forward, an optional linear PD feedback (m-by-p gains, the
backward-difference derivative, the measurement noise on what it reads),
the input limits, the disturbance and the exogenous inputs' time series
applied inside the loop, and the inputs and outputs
written straight into numpy arrays.

Built once per machine by ``pyilc.native`` (cffi and the system C
compiler, into pyilc's cache folder). ``run_trial`` and
``changed_responses`` run it on a ``TrialLayout`` (the Python loop,
``python_loop``, is its twin); only ``fmu.py`` calls them. It knows FMI's
calling conventions and nothing of learning.
"""

from __future__ import annotations

import ilc_kernels
import numpy as np

from ..errors import PlantError
from ..feedback import LinearPD
from ..native import NativeModule
from .fmi import FmiInstance
from .options import PlantOptions
from .trial import TrialLayout, clipped_away

C_DECLARATIONS = """
typedef struct {
    int fmi3;                      /* 0: FMI 2, 1: FMI 3 */
    void *component;
    void *set_real, *get_real, *do_step;
    const unsigned int *vr_in; int m;
    const unsigned int *vr_out; int n_out;
    const unsigned int *vr_dist;   /* NULL: no disturbance */
    const unsigned int *vr_exo; int n_exo;   /* inputs following a time series; n_exo = 0: none */
    int n; double h;
    const double *u_ff;            /* (n+1, m) */
    const double *dist;            /* (n+1,) or NULL */
    const double *exo;             /* (n+1, n_exo) or NULL */
    int p;                         /* 0: no feedback */
    int delay;                     /* samples from a measurement to the command using it */
    const double *reference;       /* (n+1, p) */
    const int *fb_index;           /* p columns of the outputs */
    const double *kp, *kd;         /* (m, p) */
    const double *noise;           /* (n+1, n_out) or NULL */
    const double *u_min, *u_max;   /* (m,) limits of the applied input, or NULL */
    const double *rate_step;       /* (m,) largest change of the applied input from one sample to the next, or NULL */
    double *u;                     /* (n+1, m), written */
    double *y;                     /* (n+1, n_out), written */
    double *e_previous;            /* (p,), scratch */
    int fail_step, fail_status, fail_what, fail_index;
} pyilc_trial;

int pyilc_run_trial(pyilc_trial *t);

typedef struct {
    pyilc_trial *t;                /* the trial on u_ff = the input linearised about: no feedback or disturbance */
    void *get_state, *set_state, *free_state;
    const double *changes;         /* (m,) */
    double *responses;             /* (n, m, n+1, n_out), zero on entry, written for k > j */
    double *changed;               /* (n+1, n_out), scratch */
    void **states;                 /* (n,), scratch */
    int j_from, j_to;              /* the samples whose changes are simulated */
    long long steps;
} pyilc_columns;

int pyilc_changed_responses(pyilc_columns *c);
"""

C_SOURCE = r"""
#include <math.h>
#include <stdbool.h>
#include <stddef.h>

#include "ilc_limits.h"
#include "ilc_pd_feedback.h"

typedef int (*fmi2_set_real)(void *, const unsigned int *, size_t, const double *);
typedef int (*fmi2_get_real)(void *, const unsigned int *, size_t, double *);
typedef int (*fmi2_do_step)(void *, double, double, int);
typedef int (*fmi3_set_float64)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*fmi3_get_float64)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*fmi3_do_step)(void *, double, double, bool, bool *, bool *, bool *, double *);

enum { FAIL_SET_INPUT = 1, FAIL_SET_DISTURBANCE = 2, FAIL_DO_STEP = 3, FAIL_GET_OUTPUTS = 4, FAIL_NOT_FINITE = 5,
       FAIL_SET_EXOGENOUS = 6 };

static int set_real(const pyilc_trial *t, const unsigned int *vr, size_t count, const double *values)
{
    return t->fmi3 ? ((fmi3_set_float64)t->set_real)(t->component, vr, count, values, count)
                   : ((fmi2_set_real)t->set_real)(t->component, vr, count, values);
}

static int read_row(pyilc_trial *t, double *row)
{
    int status = t->fmi3 ? ((fmi3_get_float64)t->get_real)(t->component, t->vr_out, t->n_out, row, t->n_out)
                         : ((fmi2_get_real)t->get_real)(t->component, t->vr_out, t->n_out, row);
    if (status > 1) {
        t->fail_what = FAIL_GET_OUTPUTS;
        return status;
    }
    for (int j = 0; j < t->n_out; j++) {
        if (!isfinite(row[j])) {
            t->fail_what = FAIL_NOT_FINITE;
            t->fail_index = j;
            return 3;
        }
    }
    return 0;
}

static int get_outputs(pyilc_trial *t, int k)
{
    return read_row(t, t->y + (size_t)k * t->n_out);
}

/* The applied input clipped at the actuator's limits (ilc_limits.h's kernel, as plant.trial.clip_to_limits). */
static void clip(const pyilc_trial *t, double *u)
{
    if (!t->u_min) return;
    for (int i = 0; i < t->m; i++) u[i] = clip_to_limits(u[i], t->u_min[i], t->u_max[i]);
}

/* The applied input at most rate_step from the one applied before (previous; NULL at the first sample), as
 * plant.trial.limit_rate, then clipped at the limits. */
static void limit(const pyilc_trial *t, const double *previous, double *u)
{
    if (t->rate_step && previous) {
        for (int i = 0; i < t->m; i++) u[i] = limit_rate(u[i], previous[i], t->rate_step[i]);
    }
    clip(t, u);
}

int pyilc_run_trial(pyilc_trial *t)
{
    const int m = t->m, p = t->p, n_out = t->n_out;
    bool event = false, terminate = false, early = false;
    double last_time = 0.0;
    int status = get_outputs(t, 0);
    if (status) {
        t->fail_step = 0;
        t->fail_status = status;
        return 1;
    }
    for (int k = 0; k < t->n; k++) {
        double *u = t->u + (size_t)k * m;
        for (int i = 0; i < m; i++) u[i] = t->u_ff[(size_t)k * m + i];
        if (p > 0) {
            /* u_fb = kp e[j] + kd (e[j] - e[j-1]), j = k - delay: no derivative at j = 0, none while
             * j < 0; as feedback.PDFeedback (one LinearPD) */
            const int j = k - t->delay;
            double e[64];
            if (j >= 0) {
                const double *measured_row = t->y + (size_t)j * n_out;
                for (int c = 0; c < p; c++) {
                    double measured = measured_row[t->fb_index[c]];
                    if (t->noise) measured = measured + t->noise[(size_t)j * n_out + t->fb_index[c]];
                    e[c] = t->reference[(size_t)j * p + c] - measured;
                }
            }
            for (int i = 0; i < m; i++) {  /* no measurement yet (j < 0): u_ff + 0.0, as PDFeedback's 0.0 */
                double feedback = j < 0 ? 0.0 : pd_term((size_t)p, e, j > 0 ? t->e_previous : NULL,
                                                       t->kp + (size_t)i * p, t->kd + (size_t)i * p);
                u[i] = u[i] + feedback;
            }
            if (j >= 0) for (int c = 0; c < p; c++) t->e_previous[c] = e[c];
        }
        limit(t, k > 0 ? t->u + (size_t)(k - 1) * m : NULL, u);
        status = set_real(t, t->vr_in, (size_t)m, u);
        if (status > 1) { t->fail_what = FAIL_SET_INPUT; t->fail_step = k; t->fail_status = status; return 1; }
        if (t->vr_dist) {
            status = set_real(t, t->vr_dist, 1, t->dist + k);
            if (status > 1) { t->fail_what = FAIL_SET_DISTURBANCE; t->fail_step = k; t->fail_status = status; return 1; }
        }
        if (t->n_exo > 0) {
            status = set_real(t, t->vr_exo, (size_t)t->n_exo, t->exo + (size_t)k * t->n_exo);
            if (status > 1) { t->fail_what = FAIL_SET_EXOGENOUS; t->fail_step = k; t->fail_status = status; return 1; }
        }
        double time = (double)k * t->h;
        status = t->fmi3 ? ((fmi3_do_step)t->do_step)(t->component, time, t->h, true, &event, &terminate, &early,
                                                      &last_time)
                         : ((fmi2_do_step)t->do_step)(t->component, time, t->h, 1);
        if (status > 1) { t->fail_what = FAIL_DO_STEP; t->fail_step = k; t->fail_status = status; return 1; }
        status = get_outputs(t, k + 1);
        if (status) { t->fail_step = k + 1; t->fail_status = status; return 1; }
    }
    for (int i = 0; i < m; i++) t->u[(size_t)t->n * m + i] = t->u[(size_t)(t->n - 1) * m + i];
    return 0;
}

typedef int (*fmi_get_state)(void *, void **);
typedef int (*fmi_set_state)(void *, void *);
enum { FAIL_GET_STATE = 7, FAIL_SET_STATE = 8, FAIL_CLIPPED = 9 };

/* Set the applied input u (m values, already inside the limits) and the exogenous inputs of sample k, step from
 * t_k to t_k+1 (telling the FMU that an earlier state will be set again) and read the outputs into row. */
static int step_from(pyilc_trial *t, int k, const double *u, double *row)
{
    bool event = false, terminate = false, early = false;
    double last_time = 0.0, time = (double)k * t->h;
    int status = set_real(t, t->vr_in, (size_t)t->m, u);
    if (status > 1) { t->fail_what = FAIL_SET_INPUT; t->fail_step = k; t->fail_status = status; return 1; }
    if (t->n_exo > 0) {
        status = set_real(t, t->vr_exo, (size_t)t->n_exo, t->exo + (size_t)k * t->n_exo);
        if (status > 1) { t->fail_what = FAIL_SET_EXOGENOUS; t->fail_step = k; t->fail_status = status; return 1; }
    }
    status = t->fmi3 ? ((fmi3_do_step)t->do_step)(t->component, time, t->h, false, &event, &terminate, &early,
                                                  &last_time)
                     : ((fmi2_do_step)t->do_step)(t->component, time, t->h, 0);
    if (status > 1) { t->fail_what = FAIL_DO_STEP; t->fail_step = k; t->fail_status = status; return 1; }
    status = read_row(t, row);
    if (status) { t->fail_step = k + 1; t->fail_status = status; return 1; }
    return 0;
}

/* The trial on u_ff (rate-limited and clipped as pyilc_run_trial's), saving the FMU state at every sample, then
 * for every sample j and input i the trial from the state at t_j on that trial's applied inputs with u[j, i]
 * changed by changes[i] (the other way where the limits leave no room that way; the rate limit off: the FMU's own
 * response to the change): responses[j, i, k] = (y_changed[k] - y[k]) / the change applied, k > j. As
 * FmuPlant._responses_from_states. */
int pyilc_changed_responses(pyilc_columns *c)
{
    pyilc_trial *t = c->t;
    const int n = t->n, m = t->m, n_out = t->n_out;
    int failed = 0, saved = 0;
    c->steps = 0;
    int status = get_outputs(t, 0);
    if (status) { t->fail_step = 0; t->fail_status = status; return 1; }
    for (int k = 0; k < n && !failed; k++) {
        c->states[k] = NULL;
        status = k >= c->j_from && k < c->j_to ? ((fmi_get_state)c->get_state)(t->component, &c->states[k]) : 0;
        if (status > 1) {
            t->fail_what = FAIL_GET_STATE; t->fail_step = k; t->fail_status = status; failed = 1;
            break;
        }
        saved = k + 1;
        double *u = t->u + (size_t)k * m;
        for (int i = 0; i < m; i++) u[i] = t->u_ff[(size_t)k * m + i];
        limit(t, k > 0 ? u - m : NULL, u);
        failed = step_from(t, k, u, t->y + (size_t)(k + 1) * n_out);
        c->steps++;
    }
    if (!failed) for (int i = 0; i < m; i++) t->u[(size_t)n * m + i] = t->u[(size_t)(n - 1) * m + i];
    double uj[64];
    for (int j = c->j_from; j < c->j_to && !failed; j++) {
        for (int i = 0; i < m && !failed; i++) {
            status = ((fmi_set_state)c->set_state)(t->component, c->states[j]);
            if (status > 1) {
                t->fail_what = FAIL_SET_STATE; t->fail_step = j; t->fail_status = status; failed = 1;
                break;
            }
            const double *applied = t->u + (size_t)j * m;
            for (int a = 0; a < m; a++) uj[a] = applied[a];
            double change = c->changes[i];
            if (t->u_min && (uj[i] + change > t->u_max[i] || uj[i] + change < t->u_min[i])) change = -change;
            uj[i] = uj[i] + change;
            clip(t, uj);
            double actual = uj[i] - applied[i];
            if (actual == 0.0) {
                t->fail_what = FAIL_CLIPPED; t->fail_step = j; t->fail_index = i; failed = 1;
                break;
            }
            failed = step_from(t, j, uj, c->changed + (size_t)(j + 1) * n_out);
            c->steps++;
            for (int k = j + 1; k < n && !failed; k++) {
                failed = step_from(t, k, t->u + (size_t)k * m, c->changed + (size_t)(k + 1) * n_out);
                c->steps++;
            }
            if (failed) break;
            double *out = c->responses + ((size_t)(j - c->j_from) * m + i) * (size_t)(n + 1) * n_out;
            for (int k = j + 1; k <= n; k++) {
                const double *after = c->changed + (size_t)k * n_out, *before = t->y + (size_t)k * n_out;
                for (int o = 0; o < n_out; o++) out[(size_t)k * n_out + o] = (after[o] - before[o]) / actual;
            }
        }
    }
    for (int k = 0; k < saved; k++) {
        if (c->states[k]) ((fmi_get_state)c->free_state)(t->component, &c->states[k]);
    }
    return failed;
}
"""

MAX_FEEDBACK_CHANNELS = 64
"""Largest number of fed-back outputs the compiled loop takes (its scratch array)."""

FAIL_MESSAGES = {1: "setting the inputs", 2: "setting the disturbance", 3: "doStep", 4: "reading the outputs",
                 5: "an output is not finite", 6: "setting the exogenous inputs", 7: "getting the FMU state",
                 8: "setting the FMU state", 9: "the change of an input, clipped away by its limits"}

LOOP = NativeModule("_pyilc_loop", C_DECLARATIONS, C_SOURCE, (ilc_kernels.LIMITS, ilc_kernels.PD_FEEDBACK))


def load():
    """The compiled loop's cffi module, built on first use (None, with the
    reason in ``build_error()``, when it cannot be built here)."""
    return LOOP.load()


def build_error() -> str | None:
    """Why the compiled loop could not be built (None if it was, or was not tried)."""
    return LOOP.error


Bounds = tuple[tuple[float, ...], tuple[float, ...]] | None


def _trial(module, layout: TrialLayout, options: PlantOptions, n_out: int, u_ff: np.ndarray, u: np.ndarray,
           y: np.ndarray, limits: Bounds, rate_steps: tuple[float, ...] | None):
    """The compiled loop's description of a trial (``pyilc_trial``): the FMU's functions and value references
    from ``layout``, the grid, the feed-forward ``u_ff``, the exogenous series and the limits, the applied input and
    outputs written into ``u`` and ``y``; with ``doubles`` (an array as the C side's double pointer) and the arrays
    it keeps alive until the C returns."""
    ffi = module.ffi
    keep = []  # every array the C side points into stays alive until it returns

    def doubles(array):
        array = np.ascontiguousarray(array, dtype=np.float64)
        keep.append(array)
        return ffi.from_buffer("double[]", array)

    t = ffi.new("pyilc_trial *")
    t.fmi3 = int(layout.fmi3)
    t.component = ffi.cast("void *", layout.component_address)
    t.set_real, t.get_real, t.do_step = (ffi.cast("void *", a) for a in layout.addresses)
    t.vr_in, t.m = ffi.from_buffer("unsigned int[]", layout.vr_in), len(options.inputs)
    t.vr_out, t.n_out = ffi.from_buffer("unsigned int[]", layout.vr_out), n_out
    t.n, t.h = options.n_steps, options.step_size
    t.u_ff = doubles(u_ff)
    if layout.exo is not None:
        t.vr_exo, t.n_exo = ffi.from_buffer("unsigned int[]", layout.vr_exo), len(layout.vr_exo)
        t.exo = doubles(layout.exo)
    if limits is not None:
        t.u_min, t.u_max = (doubles(np.array(limit, dtype=float)) for limit in limits)
    if rate_steps is not None:
        t.rate_step = doubles(np.array(rate_steps, dtype=float))
    t.u, t.y = ffi.from_buffer("double[]", u), ffi.from_buffer("double[]", y)
    return t, doubles, keep


def run_trial(module, layout: TrialLayout, fmi: FmiInstance, options: PlantOptions, recorded: tuple[str, ...],
              u_ff: np.ndarray, form: LinearPD | None, disturbance: np.ndarray | None, limits: Bounds,
              rate_steps: tuple[float, ...] | None) -> tuple[np.ndarray, np.ndarray]:
    """One trial in the compiled loop from the rewound FMU: the inputs applied and the recorded outputs, as
    ``python_loop.run_trial`` gives them."""
    ffi, lib = module.ffi, module.lib
    n, m, n_out = options.n_steps, len(options.inputs), len(recorded)
    u = np.zeros((n + 1, m))
    y = np.zeros((n + 1, n_out))
    t, doubles, keep = _trial(module, layout, options, n_out, u_ff, u, y, limits, rate_steps)
    t.vr_dist = ffi.from_buffer("unsigned int[]", layout.vr_dist) if disturbance is not None else ffi.NULL
    t.dist = doubles(disturbance) if disturbance is not None else ffi.NULL
    if form is not None:
        p = len(form.indices)
        t.p = p
        t.reference = doubles(form.reference)
        indices = np.ascontiguousarray(form.indices, dtype=np.intc)
        keep.append(indices)
        t.fb_index = ffi.from_buffer("int[]", indices)
        t.kp, t.kd = doubles(form.kp), doubles(form.kd)
        t.noise = doubles(form.noise) if form.noise is not None else ffi.NULL
        t.e_previous = doubles(np.zeros(p))
        t.delay = int(form.delay)
    if lib.pyilc_run_trial(t) != 0:
        k, what = t.fail_step, t.fail_what
        if what == 5:
            raise PlantError(f"output {recorded[t.fail_index]} is not finite ({float(y[k, t.fail_index])!r}) at step "
                             f"{k} (t = {k * options.step_size:g} s)")
        label = FAIL_MESSAGES[what]
        if what == 1:
            label = f"setting {', '.join(options.inputs)} = {u[k].tolist()!r}"
        raise fmi.failure(label, k, t.fail_status, options.step_size)
    return u, y


def changed_responses(module, layout: TrialLayout, fmi: FmiInstance, options: PlantOptions,
                      recorded: tuple[str, ...], u: np.ndarray, changes: np.ndarray, first: int, last: int,
                      limits: Bounds, rate_steps: tuple[float, ...] | None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """``python_loop.responses_from_states`` in C (the FMU rewound), the FMU's state functions called through the
    addresses fmpy loaded: the applied inputs, the outputs, the responses of every recorded output and the FMU
    steps taken."""
    ffi, lib = module.ffi, module.lib
    n, m, n_out = options.n_steps, len(options.inputs), len(recorded)
    applied, outputs = np.zeros((n + 1, m)), np.zeros((n + 1, n_out))
    responses = np.zeros((last - first, m, n + 1, n_out))
    changed = np.zeros((n + 1, n_out))
    t, doubles, keep = _trial(module, layout, options, n_out, u, applied, outputs, limits, rate_steps)
    c = ffi.new("pyilc_columns *")
    c.t = t
    c.get_state, c.set_state, c.free_state = (ffi.cast("void *", fmi.function_address(name))
                                              for name in fmi.STATE_FUNCTIONS)
    c.changes = doubles(changes)
    c.j_from, c.j_to = first, last
    c.responses, c.changed = ffi.from_buffer("double[]", responses), ffi.from_buffer("double[]", changed)
    states = ffi.new("void *[]", n)
    c.states = states
    if lib.pyilc_changed_responses(c) != 0:
        k, what = t.fail_step, t.fail_what
        if what == 5:
            raise PlantError(f"output {recorded[t.fail_index]} is not finite at step {k} along a changed trial")
        if what == 9:
            raise clipped_away(options.inputs[t.fail_index], k, changes[t.fail_index])
        raise fmi.failure(FAIL_MESSAGES[what], k, t.fail_status, options.step_size)
    return applied, outputs, responses, int(c.steps)
