/* The controller a pyilc run learned: its last feed-forward input and its
 * reference as tables over the run's grid t_k = k h (learned_tables.h,
 * generated per run), and the law's PD feedback on the measured outputs,
 *
 *     u[k] = ff[k] + f (psi e[j] + phi (e[j] - e[j-1]) / h),   j = k - DELAY,
 *     e[j] = reference[j] - measured output at t_j,
 *
 * with no feedback while j < 0 and no derivative term at j = 0 (pyilc's
 * PDFeedback). With DELAY = 0 the output at t_k depends on the input at t_k
 * (direct feedthrough, declared in the ModelStructure): model_outputs
 * recomputes it whenever the master sets the input. With DELAY >= 1 the
 * output after doStep(t_k, h) is u[k+1], computed from errors recorded at
 * earlier steps. Outputs named after the plant's exogenous inputs replay
 * the run's time series: sample k at t_k. Past the horizon (k > N) the tables hold their last
 * values. The communication step must be the tables' step (a step shorter
 * than a millionth of it changes nothing). */
#include "model.h"
#include "nothing_at_end.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "learned_tables.h"
#include "ilc_pd_feedback.h"

#define RING (DELAY + 2)

struct ModelData {
    long k;                          /* the FMU is at t_k */
    double errors[RING][IN_SLOTS];   /* e[j] at errors[j % RING], j < k */
};

size_t model_data_size(void)
{
    return sizeof(ModelData);
}

static long sample(long k)
{
    return k < N_SAMPLES ? k : N_SAMPLES - 1;
}

/* e at t_k from the inputs as they are now */
static void current_error(const double *reals, long k, double *e)
{
    for (int j = 0; j < N_IN; j++) {
        e[j] = REFERENCE[sample(k)][j] - reals[IN_INDEX[j]];  /* fed-back output j: tracked output j's reference */
    }
}

/* u[k] into the outputs; ``now`` is e[k] (used when DELAY = 0) */
static int write_outputs(const ModelData *m, double *reals, const double *now, char *msg, size_t msg_len)
{
    long k = m->k, j = k - DELAY;
    for (int i = 0; i < N_OUT; i++) {
        double u = 0.0;
        if (j >= 0 && N_IN > 0) {
            const double *e = DELAY == 0 ? now : m->errors[j % RING];
            double psi[IN_SLOTS], phi[IN_SLOTS], kp[IN_SLOTS], kd[IN_SLOTS];
            for (int c = 0; c < N_IN; c++) {
                psi[c] = reals[PSI_INDEX[i][c]];
                phi[c] = reals[PHI_INDEX[i][c]];
            }
            pd_gains(N_IN, psi, phi, reals[R_factor], STEP_SIZE, kp, kd);
            u = pd_term(N_IN, e, j >= 1 ? m->errors[(j - 1) % RING] : NULL, kp, kd);
        }
        u = FEEDFORWARD[sample(k)][i] + u;
        if (!isfinite(u)) {
            snprintf(msg, msg_len, "output %d became %g at t = %g s", i, u, k * STEP_SIZE);
            return 1;
        }
        reals[OUT_INDEX[i]] = u;
    }
    for (int j2 = 0; j2 < N_REF; j2++) {
        reals[REF_INDEX[j2]] = REFERENCE[sample(k)][j2];
    }
    for (int x = 0; x < N_EXO; x++) {  /* the run's exogenous inputs, replayed */
        reals[EXO_INDEX[x]] = EXOGENOUS[sample(k)][x];
    }
    return 0;
}

int model_setup(ModelData *m, double *reals, const int32_t *ints, const char *const *strings,
                char *msg, size_t msg_len)
{
    (void)strings;
    (void)ints;
    memset(m, 0, sizeof(*m));
    if (!isfinite(reals[R_factor])) {
        snprintf(msg, msg_len, "factor = %g must be finite", reals[R_factor]);
        return 1;
    }
    double now[IN_SLOTS] = {0.0};
    current_error(reals, 0, now);
    return write_outputs(m, reals, now, msg, msg_len);
}

int model_outputs(ModelData *m, double *reals, const int32_t *ints, char *msg, size_t msg_len)
{
    (void)ints;
    if (DELAY != 0) return 0;  /* the outputs depend on earlier steps only */
    double now[IN_SLOTS] = {0.0};
    current_error(reals, m->k, now);
    return write_outputs(m, reals, now, msg, msg_len);
}

int model_step(ModelData *m, double *reals, const int32_t *ints, double h, char *msg, size_t msg_len)
{
    (void)ints;
    if (h <= 1e-6 * STEP_SIZE) {
        /* A sliver of a step, as a master's accumulated time leaves before its stop time (OMSimulator ends
         * a 2 s run at 1 ms with a step of 1.1e-13 s): no sample of the tables lies in it, so it changes nothing. */
        return 0;
    }
    if (fabs(h - STEP_SIZE) > 1e-9 * STEP_SIZE) {
        snprintf(msg, msg_len, "communication step %.17g s is not the tables' step %.17g s", h, STEP_SIZE);
        return 1;
    }
    current_error(reals, m->k, m->errors[m->k % RING]);  /* e[k], from the input at t_k */
    m->k += 1;
    double now[IN_SLOTS] = {0.0};
    current_error(reals, m->k, now);  /* for DELAY = 0: the held input until the master sets a new one */
    return write_outputs(m, reals, now, msg, msg_len);
}
