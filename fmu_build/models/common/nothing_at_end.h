/* model.h's end of a simulation for a model that does nothing then and
 * holds nothing besides its data (every model but the learner). Included
 * once, by the model's C file. */
#ifndef NOTHING_AT_END_H
#define NOTHING_AT_END_H

#include "model.h"

int model_terminate(ModelData *m, double *reals, const int32_t *ints, const char *const *strings,
                    double t, bool inputs_set, char *msg, size_t msg_len)
{
    (void)m; (void)reals; (void)ints; (void)strings; (void)t; (void)inputs_set; (void)msg; (void)msg_len;
    return 0;
}

void model_release(ModelData *m)
{
    (void)m;
}

#endif
