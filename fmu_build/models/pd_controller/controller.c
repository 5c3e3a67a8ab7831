/* A discrete PD controller tracking the reference amplitude sin(2 pi t / period):
 * at doStep(t_k, h), with the measured angle set before the step,
 *     e_k = r(t_k) - angle,   tau = kp e_k + (kd / h) (e_k - e_{k-1})   (no D term at the first step),
 * pyilc's PD feedback (the kernel library's pd_term, with the gains of LinearPD: kp and kd / h);
 * tau is the output after the step: the master applies it over the next step. */
#include "model.h"
#include "nothing_at_end.h"
#include "ilc_pd_feedback.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

struct ModelData {
    double time;        /* s */
    double previous;    /* e_{k-1}, rad */
    int has_previous;
};

size_t model_data_size(void)
{
    return sizeof(ModelData);
}

static double reference(const double *reals, double t)
{
    const double pi = 3.14159265358979323846;
    return reals[R_amplitude] * sin(2.0 * pi * t / reals[R_period]);
}

int model_setup(ModelData *m, double *reals, const int32_t *ints, const char *const *strings,
                char *msg, size_t msg_len)
{
    (void)strings;
    (void)ints;
    memset(m, 0, sizeof(*m));
    if (!(reals[R_period] > 0.0)) {
        snprintf(msg, msg_len, "period = %g s must be positive", reals[R_period]);
        return 1;
    }
    reals[R_reference] = reference(reals, 0.0);
    reals[R_tau] = 0.0;
    return 0;
}

int model_step(ModelData *m, double *reals, const int32_t *ints, double h, char *msg, size_t msg_len)
{
    (void)ints;
    double e = reference(reals, m->time) - reals[R_angle];
    double kp, kd;
    pd_gains(1, &reals[R_kp], &reals[R_kd], 1.0, h, &kp, &kd);
    double tau = pd_term(1, &e, m->has_previous ? &m->previous : NULL, &kp, &kd);
    if (!isfinite(tau)) {
        snprintf(msg, msg_len, "tau became %g (angle = %g rad)", tau, reals[R_angle]);
        return 1;
    }
    m->previous = e;
    m->has_previous = 1;
    m->time += h;
    reals[R_tau] = tau;
    reals[R_reference] = reference(reals, m->time);
    return 0;
}

int model_outputs(ModelData *m, double *reals, const int32_t *ints, char *msg, size_t msg_len)
{
    (void)m; (void)reals; (void)ints; (void)msg; (void)msg_len;
    return 0; /* no direct feedthrough: the controller's outputs depend on its state only */
}
