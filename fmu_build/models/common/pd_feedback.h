/* The PD feedback of pyilc's laws, once for every model that runs it (the
 * exported controller and the learner): for command i,
 *
 *     factor (psi e[j] + phi (e[j] - e[j-1]) / h),
 *
 * e the error of the fed-back outputs at t_j and e_before at t_(j-1) (NULL
 * at j = 0: no derivative term), psi_row and phi_row row i of the gains.
 * The operations are pyilc's LinearPD's, in its order (kp = factor psi and
 * kd = factor phi / h per entry, then kp e + kd (e - e_before)), so the
 * result is the Python feedback's to the last bit for one channel. */
#ifndef PD_FEEDBACK_H
#define PD_FEEDBACK_H

#include <stddef.h>

static double pd_feedback(size_t n_in, const double *e, const double *e_before, const double *psi_row,
                          const double *phi_row, double factor, double h)
{
    double p_term = 0.0, d_term = 0.0;
    for (size_t c = 0; c < n_in; c++) {
        p_term += factor * psi_row[c] * e[c];
        if (e_before) {
            double kd = factor * phi_row[c] / h;
            d_term += kd * (e[c] - e_before[c]);
        }
    }
    return p_term + d_term;
}

#endif
