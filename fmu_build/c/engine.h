/* Version-independent co-simulation engine: instance storage, the FMI state
 * machine, argument checks, logging and FMU states. The FMI 2 and FMI 3
 * adapters translate their calls into these functions. */
#ifndef ENGINE_H
#define ENGINE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "variables.h"

typedef enum { ENG_OK = 0, ENG_WARNING, ENG_DISCARD, ENG_ERROR, ENG_FATAL } EngineStatus;

typedef enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INITIALIZATION = 1 << 1,
    ST_STEP = 1 << 2,
    ST_TERMINATED = 1 << 3,
    ST_ERROR = 1 << 4
} EngineState;

/* log categories, as bit flags */
enum { LOG_EVENTS = 1 << 0, LOG_WARNING = 1 << 1, LOG_ERROR = 1 << 2, LOG_CALLS = 1 << 3 };

typedef void (*EngineLogFn)(void *env, const char *instance_name, EngineStatus status,
                            const char *category, const char *message);

typedef struct Instance Instance;

Instance *engine_instantiate(const char *instance_name, const char *token,
                             EngineLogFn log, void *log_env, bool logging_on);
void engine_free(Instance *inst);
EngineStatus engine_set_debug_logging(Instance *inst, bool logging_on,
                                      size_t n_categories, const char *const categories[]);

EngineStatus engine_set_start_time(Instance *inst, const char *fn, double start_time);
EngineStatus engine_enter_initialization(Instance *inst, const char *fn);
EngineStatus engine_exit_initialization(Instance *inst, const char *fn);
EngineStatus engine_do_step(Instance *inst, const char *fn, double t, double h);
EngineStatus engine_terminate(Instance *inst, const char *fn);
EngineStatus engine_reset(Instance *inst, const char *fn);
double engine_time(const Instance *inst);

EngineStatus engine_get_real(Instance *inst, const char *fn, const uint32_t vr[], size_t n, double values[]);
EngineStatus engine_set_real(Instance *inst, const char *fn, const uint32_t vr[], size_t n, const double values[]);
EngineStatus engine_get_int(Instance *inst, const char *fn, const uint32_t vr[], size_t n, int32_t values[]);
EngineStatus engine_set_int(Instance *inst, const char *fn, const uint32_t vr[], size_t n, const int32_t values[]);

/* String variables: a get hands out the instance's own copies, valid until
 * the next set or the instance is freed; a set copies the value. */
EngineStatus engine_get_string(Instance *inst, const char *fn, const uint32_t vr[], size_t n, const char *values[]);
EngineStatus engine_set_string(Instance *inst, const char *fn, const uint32_t vr[], size_t n,
                               const char *const values[]);

/* FMU states: opaque snapshots of everything that determines the future. */
EngineStatus engine_get_state(Instance *inst, const char *fn, void **state);
EngineStatus engine_set_state(Instance *inst, const char *fn, const void *state);
EngineStatus engine_free_state(Instance *inst, const char *fn, void **state);
size_t engine_serialized_size(void);
EngineStatus engine_serialize_state(Instance *inst, const char *fn, const void *state,
                                    uint8_t *bytes, size_t size);
EngineStatus engine_deserialize_state(Instance *inst, const char *fn, const uint8_t *bytes,
                                      size_t size, void **state);

/* Error for a call that this FMU does not support (other interface types). */
EngineStatus engine_unsupported(Instance *inst, const char *fn);

/* Log a message (printf-style) if its category is enabled. */
void engine_log(Instance *inst, EngineStatus status, int category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

#endif
