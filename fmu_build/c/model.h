/* What a model provides to the engine. The engine owns the variable storage
 * (reals and ints, indexed as in the generated variables.h) and the FMI
 * state machine; the model owns its physics and its internal state. */
#ifndef MODEL_H
#define MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "variables.h"

typedef struct ModelData ModelData;

/* Size in bytes of ModelData: plain data, copied bytewise for FMU states. */
size_t model_data_size(void);

/* Check the parameters, compute everything derived from them, put the model
 * in its initial state and write the outputs and calculated parameters into
 * reals. Returns 0 on success; otherwise writes a message naming the
 * offending value into msg and returns non-zero. */
int model_setup(ModelData *m, double *reals, const int32_t *ints,
                char *msg, size_t msg_len);

/* Advance by h seconds with the inputs in reals held over the step and write
 * the outputs into reals. Same return convention as model_setup. */
int model_step(ModelData *m, double *reals, const int32_t *ints, double h,
               char *msg, size_t msg_len);

/* Recompute the outputs that depend directly on the inputs (direct
 * feedthrough) from the inputs in reals, after the master set inputs: the
 * engine calls it before the next get once an input changed. A model
 * without direct feedthrough does nothing. Same return convention. */
int model_outputs(ModelData *m, double *reals, const int32_t *ints,
                  char *msg, size_t msg_len);

#endif
