/* The PD feedback of pyilc's laws, once for every C that runs it (the
 * compiled trial loop, the exported controller, the learner, the PD
 * controller). For command i, from the fed-back errors e at t_j and
 * e_before at t_(j-1) (NULL: no derivative term, at j = 0):
 *
 *     pd_term = kp_row e + kd_row (e - e_before),
 *
 * kp_row and kd_row row i of the lifted gains kp = factor psi and
 * kd = factor phi / h (pd_gains computes them, entry by entry, as
 * pyilc.feedback.LinearPD does). The sums start at +0.0 and run over the
 * channels in order, the proportional one first: for one channel the
 * result is PDFeedback's to the last bit. Static inline: a model that uses
 * one kernel compiles without a warning for the other. */
#ifndef ILC_PD_FEEDBACK_H
#define ILC_PD_FEEDBACK_H

#include <stddef.h>

/* kp = factor psi and kd = factor phi / h, entry by entry, over n channels */
static inline void pd_gains(size_t n, const double *psi_row, const double *phi_row, double factor, double h, double *kp_row,
                     double *kd_row)
{
    for (size_t c = 0; c < n; c++) {
        kp_row[c] = factor * psi_row[c];
        kd_row[c] = factor * phi_row[c] / h;
    }
}

static inline double pd_term(size_t n, const double *e, const double *e_before, const double *kp_row, const double *kd_row)
{
    double proportional = 0.0, derivative = 0.0;
    for (size_t c = 0; c < n; c++) proportional += kp_row[c] * e[c];
    if (!e_before) return proportional;
    for (size_t c = 0; c < n; c++) derivative += kd_row[c] * (e[c] - e_before[c]);
    return proportional + derivative;
}

#endif
