/* Version-independent co-simulation engine (see engine.h). */
#include "engine.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

#define MSG_LEN 512
#define SNAPSHOT_MAGIC 0x464c4558u /* "FLEX" */

/* Everything that determines the future of an instance. */
typedef struct {
    uint32_t magic;
    uint32_t size;
    char token[64];
    int state;
    double time;
    bool setup_done;
    double reals[N_REAL_SLOTS];
    int32_t ints[N_INT_SLOTS];
} SnapshotHeader;

struct Instance {
    char *name;
    EngineLogFn log;
    void *log_env;
    int log_mask;
    int state;
    double time;
    bool setup_done;       /* model_setup succeeded with the current parameters */
    bool inputs_changed;   /* an input was set since the outputs were last computed */
    bool inputs_set;       /* an input was set since the last step */
    double reals[N_REAL_SLOTS];
    int32_t ints[N_INT_SLOTS];
    char *strings[N_STRING_SLOTS];  /* malloc'd copies; NULL in unused slots */
    ModelData *model;
};

#define MAX_STRING_LENGTH 4096

static const char *state_name(int state)
{
    switch (state) {
    case ST_INSTANTIATED: return "Instantiated";
    case ST_INITIALIZATION: return "InitializationMode";
    case ST_STEP: return "StepMode";
    case ST_TERMINATED: return "Terminated";
    default: return "Error";
    }
}

void engine_log(Instance *inst, EngineStatus status, int category, const char *fmt, ...)
{
    static const char *const names[] = {"logEvents", "logStatusWarning", "logStatusError", "logCalls"};
    char msg[MSG_LEN];
    va_list ap;
    int idx = 0;
    if (!inst || !inst->log || !(inst->log_mask & category)) return;
    while (idx < 3 && !(category & (1 << idx))) idx++;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof(msg), fmt, ap);
    va_end(ap);
    inst->log(inst->log_env, inst->name, status, names[idx], msg);
}

#define ERROR(inst, ...) (engine_log((inst), ENG_ERROR, LOG_ERROR, __VA_ARGS__), ENG_ERROR)

/* Check that fn may be called in the instance's state. */
static bool allowed(Instance *inst, const char *fn, int mask)
{
    if (!inst) return false;
    if (inst->state & mask) return true;
    engine_log(inst, ENG_ERROR, LOG_ERROR, "%s must not be called in state %s", fn,
               state_name(inst->state));
    return false;
}

/* Number of variables of a kind (a function, not a constant, so that a model
 * without integers compiles without "comparison is always false"). */
static size_t variable_count(int kind)
{
    return kind == 0 ? N_REALS : N_INTS;
}

static size_t string_count(void)
{
    return N_STRINGS;
}

static char *copy_string(const char *text)
{
    char *copy = malloc(strlen(text) + 1);
    if (copy) strcpy(copy, text);
    return copy;
}

static void free_strings(Instance *inst)
{
    for (size_t i = 0; i < N_STRING_SLOTS; i++) {
        free(inst->strings[i]);
        inst->strings[i] = NULL;
    }
}

/* Returns false when memory for the string start values ran out. */
static bool apply_start_values(Instance *inst)
{
    for (size_t i = 0; i < variable_count(0); i++) inst->reals[i] = REAL_VARIABLES[i].start;
    for (size_t i = 0; i < variable_count(1); i++) inst->ints[i] = (int32_t)INT_VARIABLES[i].start;
    free_strings(inst);
    for (size_t i = 0; i < string_count(); i++) {
        inst->strings[i] = copy_string(STRING_VARIABLES[i].start);
        if (!inst->strings[i]) return false;
    }
    inst->time = 0.0;
    inst->setup_done = false;
    return true;
}

Instance *engine_instantiate(const char *instance_name, const char *token,
                             EngineLogFn log, void *log_env, bool logging_on)
{
    const char *name = instance_name ? instance_name : "";
    Instance tmp;
    memset(&tmp, 0, sizeof(tmp));
    tmp.name = (char *)name;
    tmp.log = log;
    tmp.log_env = log_env;
    tmp.log_mask = LOG_ERROR | LOG_WARNING | (logging_on ? LOG_EVENTS : 0);
    tmp.state = ST_INSTANTIATED;
    if (!token || strcmp(token, INSTANTIATION_TOKEN) != 0) {
        engine_log(&tmp, ENG_ERROR, LOG_ERROR, "instantiation token '%s' does not match "
                   "this FMU's '%s'", token ? token : "(null)", INSTANTIATION_TOKEN);
        return NULL;
    }
    Instance *inst = calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    *inst = tmp;
    inst->name = malloc(strlen(name) + 1);
    inst->model = calloc(1, model_data_size());
    if (!inst->name || !inst->model) {
        free(inst->name);
        free(inst->model);
        free(inst);
        return NULL;
    }
    strcpy(inst->name, name);
    if (!apply_start_values(inst)) {
        free_strings(inst);
        free(inst->name);
        free(inst->model);
        free(inst);
        return NULL;
    }
    engine_log(inst, ENG_OK, LOG_EVENTS, "instantiated %s (token %s)", MODEL_IDENTIFIER, token);
    return inst;
}

void engine_free(Instance *inst)
{
    if (!inst) return;
    model_release(inst->model);
    free_strings(inst);
    free(inst->model);
    free(inst->name);
    free(inst);
}

EngineStatus engine_set_debug_logging(Instance *inst, bool logging_on,
                                      size_t n_categories, const char *const categories[])
{
    static const char *const names[] = {"logEvents", "logStatusWarning", "logStatusError", "logCalls"};
    if (!inst) return ENG_ERROR;
    if (n_categories == 0) {
        inst->log_mask = LOG_ERROR | LOG_WARNING | (logging_on ? (LOG_EVENTS | LOG_CALLS) : 0);
        return ENG_OK;
    }
    for (size_t i = 0; i < n_categories; i++) {
        int flag = 0;
        for (int k = 0; k < 4; k++) {
            if (categories[i] && strcmp(categories[i], names[k]) == 0) flag = 1 << k;
        }
        if (!flag) {
            return ERROR(inst, "unknown log category '%s'; known: logEvents, "
                         "logStatusWarning, logStatusError, logCalls",
                         categories[i] ? categories[i] : "(null)");
        }
        if (logging_on) inst->log_mask |= flag; else inst->log_mask &= ~flag;
    }
    return ENG_OK;
}

/* Run the model's setup if the parameters changed since the last one. */
static EngineStatus ensure_setup(Instance *inst)
{
    char msg[MSG_LEN] = "";
    if (inst->setup_done) return ENG_OK;
    if (model_setup(inst->model, inst->reals, inst->ints, (const char *const *)inst->strings, msg, sizeof(msg))) {
        return ERROR(inst, "%s", msg);
    }
    inst->setup_done = true;
    inst->inputs_changed = false;
    return ENG_OK;
}

/* The outputs that depend directly on the inputs, once inputs were set
 * (a model without direct feedthrough leaves them alone). */
static EngineStatus ensure_outputs(Instance *inst, const char *fn)
{
    char msg[MSG_LEN] = "";
    if (!inst->setup_done || !inst->inputs_changed) return ENG_OK;
    if (model_outputs(inst->model, inst->reals, inst->ints, msg, sizeof(msg))) {
        return ERROR(inst, "%s: %s", fn, msg);
    }
    inst->inputs_changed = false;
    return ENG_OK;
}

EngineStatus engine_set_start_time(Instance *inst, const char *fn, double start_time)
{
    if (!allowed(inst, fn, ST_INSTANTIATED)) return ENG_ERROR;
    if (!isfinite(start_time)) return ERROR(inst, "%s: startTime = %g is not finite", fn, start_time);
    inst->time = start_time;
    return ENG_OK;
}

EngineStatus engine_enter_initialization(Instance *inst, const char *fn)
{
    if (!allowed(inst, fn, ST_INSTANTIATED)) return ENG_ERROR;
    inst->state = ST_INITIALIZATION;
    return ENG_OK;
}

EngineStatus engine_exit_initialization(Instance *inst, const char *fn)
{
    if (!allowed(inst, fn, ST_INITIALIZATION)) return ENG_ERROR;
    if (ensure_setup(inst) != ENG_OK) {
        inst->state = ST_ERROR;
        return ENG_ERROR;
    }
    inst->state = ST_STEP;
    engine_log(inst, ENG_OK, LOG_EVENTS, "initialized at t = %g s", inst->time);
    return ENG_OK;
}

double engine_time(const Instance *inst)
{
    return inst ? inst->time : 0.0;
}

EngineStatus engine_do_step(Instance *inst, const char *fn, double t, double h)
{
    char msg[MSG_LEN] = "";
    if (!allowed(inst, fn, ST_STEP)) return ENG_ERROR;
    if (!(h > 0.0) || !isfinite(h)) {
        return ERROR(inst, "%s: communicationStepSize = %g must be positive and finite", fn, h);
    }
    /* importers add up the step in floating point: allow round-off */
    double tol = 1e-9 * fmax(1.0, fabs(inst->time)) + 1e-6 * h;
    if (!(fabs(t - inst->time) <= tol)) {
        return ERROR(inst, "%s: currentCommunicationPoint = %.17g does not match the "
                     "FMU's time %.17g", fn, t, inst->time);
    }
    if (model_step(inst->model, inst->reals, inst->ints, h, msg, sizeof(msg))) {
        inst->state = ST_ERROR;
        return ERROR(inst, "%s: %s", fn, msg);
    }
    inst->time = t + h;
    inst->inputs_changed = false;  /* model_step wrote the outputs for the held inputs */
    inst->inputs_set = false;
    return ENG_OK;
}

EngineStatus engine_terminate(Instance *inst, const char *fn)
{
    char msg[MSG_LEN] = "";
    if (!allowed(inst, fn, ST_STEP | ST_INITIALIZATION)) return ENG_ERROR;
    int result = inst->setup_done ? model_terminate(inst->model, inst->reals, inst->ints,
                                                    (const char *const *)inst->strings, inst->time,
                                                    inst->inputs_set, msg, sizeof(msg)) : 0;
    inst->state = ST_TERMINATED;
    if (result > 0) {
        inst->state = ST_ERROR;
        return ERROR(inst, "%s: %s", fn, msg);
    }
    if (result < 0) {  /* logged as a warning; the call succeeds (OMSimulator fails on a warning here) */
        engine_log(inst, ENG_WARNING, LOG_WARNING, "%s: %s", fn, msg);
        return ENG_OK;
    }
    if (msg[0]) engine_log(inst, ENG_OK, LOG_EVENTS, "%s", msg);  /* what the model did at the end */
    return ENG_OK;
}

EngineStatus engine_reset(Instance *inst, const char *fn)
{
    if (!allowed(inst, fn, ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP | ST_TERMINATED | ST_ERROR)) {
        return ENG_ERROR;
    }
    model_release(inst->model);
    memset(inst->model, 0, model_data_size());
    inst->state = ST_INSTANTIATED;
    if (!apply_start_values(inst)) {
        inst->state = ST_ERROR;
        return ERROR(inst, "%s: out of memory for the String start values", fn);
    }
    return ENG_OK;
}

/* Index of a value reference in reals (kind 0) or ints (kind 1), or -1. */
static long lookup(uint32_t vr, int kind)
{
    uint32_t first = kind == 0 ? VR_FIRST_REAL : VR_FIRST_INT;
    if (vr >= first && vr - first < variable_count(kind)) return (long)(vr - first);
    return -1;
}

static const VariableInfo *info(int kind, long idx)
{
    return kind == 0 ? &REAL_VARIABLES[idx] : &INT_VARIABLES[idx];
}

static const int GET_STATES = ST_INITIALIZATION | ST_STEP | ST_TERMINATED | ST_ERROR;

/* Check a set: state, causality and value (finite, within min and max). */
static EngineStatus check_set(Instance *inst, const char *fn, const VariableInfo *v, double value)
{
    int states;
    if (v->causality == CAUSALITY_INPUT) {
        states = ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP;
    } else if (v->causality == CAUSALITY_PARAMETER) {
        states = v->variability == VARIABILITY_TUNABLE
               ? ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP
               : ST_INSTANTIATED | ST_INITIALIZATION;
    } else {
        return ERROR(inst, "%s: %s is not settable (it is computed by the FMU)", fn, v->name);
    }
    if (!(inst->state & states)) {
        return ERROR(inst, "%s: %s cannot be set in state %s", fn, v->name, state_name(inst->state));
    }
    if (!isfinite(value)) return ERROR(inst, "%s: %s = %g is not a finite number", fn, v->name, value);
    const char *space = v->unit[0] ? " " : "";
    if (value < v->min) {
        return ERROR(inst, "%s: %s = %.17g is below its minimum %.17g%s%s", fn, v->name, value, v->min, space, v->unit);
    }
    if (value > v->max) {
        return ERROR(inst, "%s: %s = %.17g is above its maximum %.17g%s%s", fn, v->name, value, v->max, space, v->unit);
    }
    return ENG_OK;
}

static EngineStatus get_values(Instance *inst, const char *fn, int kind, const uint32_t vr[],
                               size_t n, double *dvalues, int32_t *ivalues)
{
    if (!allowed(inst, fn, GET_STATES)) return ENG_ERROR;
    if (n > 0 && (!vr || (!dvalues && !ivalues))) return ERROR(inst, "%s: NULL argument with nvr = %zu", fn, n);
    if (inst->state == ST_INITIALIZATION && ensure_setup(inst) != ENG_OK) return ENG_ERROR;
    if (ensure_outputs(inst, fn) != ENG_OK) return ENG_ERROR;
    for (size_t i = 0; i < n; i++) {
        long idx = lookup(vr[i], kind);
        if (kind == 0 && vr[i] == VR_TIME) {
            dvalues[i] = inst->time;
            continue;
        }
        if (idx < 0) return ERROR(inst, "%s: unknown value reference %u", fn, (unsigned)vr[i]);
        if (kind == 0) dvalues[i] = inst->reals[idx]; else ivalues[i] = inst->ints[idx];
    }
    return ENG_OK;
}

static EngineStatus set_values(Instance *inst, const char *fn, int kind, const uint32_t vr[],
                               size_t n, const double *dvalues, const int32_t *ivalues)
{
    if (!inst) return ENG_ERROR;
    if (n > 0 && (!vr || (!dvalues && !ivalues))) return ERROR(inst, "%s: NULL argument with nvr = %zu", fn, n);
    for (size_t i = 0; i < n; i++) {
        long idx = lookup(vr[i], kind);
        if (kind == 0 && vr[i] == VR_TIME) return ERROR(inst, "%s: time is not settable", fn);
        if (idx < 0) return ERROR(inst, "%s: unknown value reference %u", fn, (unsigned)vr[i]);
        const VariableInfo *v = info(kind, idx);
        double value = kind == 0 ? dvalues[i] : (double)ivalues[i];
        if (check_set(inst, fn, v, value) != ENG_OK) return ENG_ERROR;
        if (kind == 0) inst->reals[idx] = dvalues[i]; else inst->ints[idx] = ivalues[i];
        if (v->causality == CAUSALITY_PARAMETER) inst->setup_done = false;
        if (v->causality == CAUSALITY_INPUT) inst->inputs_changed = inst->inputs_set = true;
    }
    return ENG_OK;
}

EngineStatus engine_get_real(Instance *inst, const char *fn, const uint32_t vr[], size_t n, double values[])
{
    return get_values(inst, fn, 0, vr, n, values, NULL);
}

EngineStatus engine_set_real(Instance *inst, const char *fn, const uint32_t vr[], size_t n, const double values[])
{
    return set_values(inst, fn, 0, vr, n, values, NULL);
}

EngineStatus engine_get_int(Instance *inst, const char *fn, const uint32_t vr[], size_t n, int32_t values[])
{
    return get_values(inst, fn, 1, vr, n, NULL, values);
}

EngineStatus engine_set_int(Instance *inst, const char *fn, const uint32_t vr[], size_t n, const int32_t values[])
{
    return set_values(inst, fn, 1, vr, n, NULL, values);
}

static long lookup_string(uint32_t vr)
{
    if (vr >= VR_FIRST_STRING && vr - VR_FIRST_STRING < string_count()) return (long)(vr - VR_FIRST_STRING);
    return -1;
}

EngineStatus engine_get_string(Instance *inst, const char *fn, const uint32_t vr[], size_t n, const char *values[])
{
    if (!allowed(inst, fn, ST_INSTANTIATED | GET_STATES)) return ENG_ERROR;
    if (n > 0 && (!vr || !values)) return ERROR(inst, "%s: NULL argument with nvr = %zu", fn, n);
    for (size_t i = 0; i < n; i++) {
        long idx = lookup_string(vr[i]);
        if (idx < 0) return ERROR(inst, "%s: unknown value reference %u", fn, (unsigned)vr[i]);
        values[i] = inst->strings[idx];
    }
    return ENG_OK;
}

EngineStatus engine_set_string(Instance *inst, const char *fn, const uint32_t vr[], size_t n,
                               const char *const values[])
{
    if (!inst) return ENG_ERROR;
    if (n > 0 && (!vr || !values)) return ERROR(inst, "%s: NULL argument with nvr = %zu", fn, n);
    for (size_t i = 0; i < n; i++) {
        long idx = lookup_string(vr[i]);
        if (idx < 0) return ERROR(inst, "%s: unknown value reference %u", fn, (unsigned)vr[i]);
        const StringInfo *v = &STRING_VARIABLES[idx];
        int states = v->variability == VARIABILITY_TUNABLE ? ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP
                                                            : ST_INSTANTIATED | ST_INITIALIZATION;
        if (!(inst->state & states)) {
            return ERROR(inst, "%s: %s cannot be set in state %s", fn, v->name, state_name(inst->state));
        }
        if (!values[i]) return ERROR(inst, "%s: %s = NULL is not a string", fn, v->name);
        size_t length = strlen(values[i]);
        if (length > MAX_STRING_LENGTH) {
            return ERROR(inst, "%s: %s is %zu characters long; at most %d", fn, v->name, length, MAX_STRING_LENGTH);
        }
        char *copy = copy_string(values[i]);
        if (!copy) return ERROR(inst, "%s: out of memory for %s", fn, v->name);
        free(inst->strings[idx]);
        inst->strings[idx] = copy;
        inst->setup_done = false;
    }
    return ENG_OK;
}

/* ---- FMU states: a header followed by the model's data ---- */

/* An FMU with String variables offers no FMU states (canGetAndSetFMUstate
 * is false): their values are not plain data a snapshot can copy. */
static bool states_offered(Instance *inst, const char *fn)
{
    if (string_count() == 0) return true;
    engine_log(inst, ENG_ERROR, LOG_ERROR, "%s: this FMU offers no FMU states (it has String variables)", fn);
    return false;
}

size_t engine_serialized_size(void)
{
    return sizeof(SnapshotHeader) + model_data_size();
}

EngineStatus engine_get_state(Instance *inst, const char *fn, void **state)
{
    if (!allowed(inst, fn, ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP | ST_TERMINATED | ST_ERROR)) return ENG_ERROR;
    if (!states_offered(inst, fn)) return ENG_ERROR;
    if (!state) return ERROR(inst, "%s: FMUstate pointer is NULL", fn);
    uint8_t *buf = *state ? (uint8_t *)*state : malloc(engine_serialized_size());
    if (!buf) return ERROR(inst, "%s: out of memory", fn);
    SnapshotHeader h;
    memset(&h, 0, sizeof(h));
    h.magic = SNAPSHOT_MAGIC;
    h.size = (uint32_t)engine_serialized_size();
    strncpy(h.token, INSTANTIATION_TOKEN, sizeof(h.token) - 1);
    h.state = inst->state;
    h.time = inst->time;
    h.setup_done = inst->setup_done;
    memcpy(h.reals, inst->reals, sizeof(h.reals));
    memcpy(h.ints, inst->ints, sizeof(h.ints));
    memcpy(buf, &h, sizeof(h));
    memcpy(buf + sizeof(h), inst->model, model_data_size());
    *state = buf;
    return ENG_OK;
}

static EngineStatus check_snapshot(Instance *inst, const char *fn, const uint8_t *bytes, size_t size)
{
    SnapshotHeader h;
    if (!bytes) return ERROR(inst, "%s: FMUstate is NULL", fn);
    if (size < sizeof(h)) return ERROR(inst, "%s: %zu bytes is too short for an FMU state (%zu expected)", fn, size, engine_serialized_size());
    memcpy(&h, bytes, sizeof(h));
    if (h.magic != SNAPSHOT_MAGIC || h.size != engine_serialized_size() || size != engine_serialized_size()) {
        return ERROR(inst, "%s: not an FMU state of this FMU (size %zu, expected %zu)", fn, size, engine_serialized_size());
    }
    if (strncmp(h.token, INSTANTIATION_TOKEN, sizeof(h.token)) != 0) {
        return ERROR(inst, "%s: FMU state was made by another FMU (token %.63s)", fn, h.token);
    }
    return ENG_OK;
}

EngineStatus engine_set_state(Instance *inst, const char *fn, const void *state)
{
    SnapshotHeader h;
    if (!allowed(inst, fn, ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP | ST_TERMINATED | ST_ERROR)) return ENG_ERROR;
    if (!states_offered(inst, fn)) return ENG_ERROR;
    if (check_snapshot(inst, fn, state, engine_serialized_size()) != ENG_OK) return ENG_ERROR;
    memcpy(&h, state, sizeof(h));
    inst->state = h.state;
    inst->time = h.time;
    inst->setup_done = h.setup_done;
    inst->inputs_changed = true;  /* recompute direct-feedthrough outputs on the next get */
    memcpy(inst->reals, h.reals, sizeof(h.reals));
    memcpy(inst->ints, h.ints, sizeof(h.ints));
    memcpy(inst->model, (const uint8_t *)state + sizeof(h), model_data_size());
    return ENG_OK;
}

EngineStatus engine_free_state(Instance *inst, const char *fn, void **state)
{
    (void)fn;
    if (!inst) return ENG_ERROR;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return ENG_OK;
}

EngineStatus engine_serialize_state(Instance *inst, const char *fn, const void *state,
                                    uint8_t *bytes, size_t size)
{
    if (!inst) return ENG_ERROR;
    if (!bytes) return ERROR(inst, "%s: serializedState is NULL", fn);
    if (size != engine_serialized_size()) {
        return ERROR(inst, "%s: size = %zu, expected %zu", fn, size, engine_serialized_size());
    }
    if (check_snapshot(inst, fn, state, size) != ENG_OK) return ENG_ERROR;
    memcpy(bytes, state, size);
    return ENG_OK;
}

EngineStatus engine_deserialize_state(Instance *inst, const char *fn, const uint8_t *bytes,
                                      size_t size, void **state)
{
    if (!inst) return ENG_ERROR;
    if (!state) return ERROR(inst, "%s: FMUstate pointer is NULL", fn);
    if (check_snapshot(inst, fn, bytes, size) != ENG_OK) return ENG_ERROR;
    uint8_t *buf = *state ? (uint8_t *)*state : malloc(size);
    if (!buf) return ERROR(inst, "%s: out of memory", fn);
    memcpy(buf, bytes, size);
    *state = buf;
    return ENG_OK;
}

EngineStatus engine_unsupported(Instance *inst, const char *fn)
{
    return ERROR(inst, "%s is not supported: this FMU implements Co-Simulation only", fn);
}
