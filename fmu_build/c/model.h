/* What a model provides to the engine. The engine owns the variable storage
 * (reals and ints, indexed as in the generated variables.h) and the FMI
 * state machine; the model owns its physics and its internal state. */
#ifndef MODEL_H
#define MODEL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "variables.h"

typedef struct ModelData ModelData;

/* Size in bytes of ModelData: plain data, copied bytewise for FMU states. */
size_t model_data_size(void);

/* Check the parameters, compute everything derived from them, put the model
 * in its initial state and write the outputs and calculated parameters into
 * reals. strings holds the String parameters (N_STRINGS of them, indexed as
 * in variables.h). Returns 0 on success; otherwise writes a message naming
 * the offending value into msg and returns non-zero. */
int model_setup(ModelData *m, double *reals, const int32_t *ints, const char *const *strings,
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

/* The simulation ends (fmi2Terminate / fmi3Terminate) at time t, s, after a
 * successful setup, with the inputs as the master last set them; inputs_set
 * says whether it set any since the last step (a master that propagates the
 * outputs at the stop time before it terminates does). Returns 0
 * (a message in msg, if any, is logged as an event), a negative number for
 * a warning (msg logged as one; the call still succeeds, since OMSimulator
 * takes a warning from terminate for a failure) or a positive one for an
 * error (msg logged). A model with nothing to do at the end returns 0. */
int model_terminate(ModelData *m, double *reals, const int32_t *ints, const char *const *strings,
                    double t, bool inputs_set, char *msg, size_t msg_len);

/* The instance is freed or reset: give back what model_setup took besides
 * ModelData (open files, locks). Called whether or not setup succeeded or
 * the model terminated; a model that holds nothing does nothing. */
void model_release(ModelData *m);

#endif
