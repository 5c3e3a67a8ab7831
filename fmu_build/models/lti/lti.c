/* A linear time-invariant plant from a user's specification
 * (fmu_build/lti.py generates lti_matrices.h):
 *     x' = A x + B u,   y = C x + D u,   x(0) = 0,
 * stepped by the exact zero-order-hold discretisation, as the arm is:
 * [[Phi, Gamma], [0, I]] = exp([[A, B], [0, 0]] h), recomputed whenever the
 * step size changes by more than round-off (1e-12 relative). A matrix entry
 * is a number or a factor times a parameter, read at set-up. With D != 0 the
 * outputs depend on the inputs at the same instant (declared in the
 * ModelStructure; model_outputs recomputes them when an input is set). */
#include "model.h"
#include "nothing_at_end.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "linalg.h"

typedef struct {
    double factor;   /* the entry, or the factor of its parameter */
    int parameter;   /* index into reals, or -1 for a plain number */
} Entry;

#include "lti_matrices.h"

#define N_AUG (N_X + N_U)

struct ModelData {
    double a[N_X * N_X], b[N_X * N_U], c[N_Y * N_X], d[N_Y * N_U];
    double h_cached;              /* step size of phi/gamma, 0 if none */
    double phi[N_X * N_X], gamma[N_X * N_U];
    double x[N_X];
};

size_t model_data_size(void)
{
    return sizeof(ModelData);
}

static int fill(const Entry *entries, size_t count, const double *reals, double *out, const char *which,
                char *msg, size_t msg_len)
{
    for (size_t i = 0; i < count; i++) {
        out[i] = entries[i].parameter < 0 ? entries[i].factor : entries[i].factor * reals[entries[i].parameter];
        if (!isfinite(out[i])) {
            snprintf(msg, msg_len, "%s entry %zu is %g", which, i, out[i]);
            return 1;
        }
    }
    return 0;
}

static void update_outputs(const ModelData *m, double *reals)
{
    for (int i = 0; i < N_Y; i++) {
        double y = 0.0;
        for (int j = 0; j < N_X; j++) y += m->c[i * N_X + j] * m->x[j];
        for (int j = 0; j < N_U; j++) y += m->d[i * N_U + j] * reals[U_INDEX[j]];
        reals[Y_INDEX[i]] = y;
    }
}

int model_setup(ModelData *m, double *reals, const int32_t *ints, const char *const *strings,
                char *msg, size_t msg_len)
{
    (void)strings;
    (void)ints;
    memset(m, 0, sizeof(*m));
    if (fill(A_ENTRIES, N_X * N_X, reals, m->a, "A", msg, msg_len) ||
        fill(B_ENTRIES, N_X * N_U, reals, m->b, "B", msg, msg_len) ||
        fill(C_ENTRIES, N_Y * N_X, reals, m->c, "C", msg, msg_len) ||
        fill(D_ENTRIES, N_Y * N_U, reals, m->d, "D", msg, msg_len)) {
        return 1;
    }
    update_outputs(m, reals);
    return 0;
}

static void discretise(ModelData *m, double h)
{
    double aug[N_AUG * N_AUG], e[N_AUG * N_AUG], work[3 * N_AUG * N_AUG];
    memset(aug, 0, sizeof(aug));
    for (int i = 0; i < N_X; i++) {
        for (int j = 0; j < N_X; j++) aug[i * N_AUG + j] = m->a[i * N_X + j] * h;
        for (int j = 0; j < N_U; j++) aug[i * N_AUG + N_X + j] = m->b[i * N_U + j] * h;
    }
    mat_exp((size_t)N_AUG, aug, e, work);
    for (int i = 0; i < N_X; i++) {
        for (int j = 0; j < N_X; j++) m->phi[i * N_X + j] = e[i * N_AUG + j];
        for (int j = 0; j < N_U; j++) m->gamma[i * N_U + j] = e[i * N_AUG + N_X + j];
    }
    m->h_cached = h;
}

int model_step(ModelData *m, double *reals, const int32_t *ints, double h, char *msg, size_t msg_len)
{
    double next[N_X];
    (void)ints;
    if (!(fabs(h - m->h_cached) <= 1e-12 * h)) discretise(m, h);
    for (int i = 0; i < N_X; i++) {
        double s = 0.0;
        for (int j = 0; j < N_X; j++) s += m->phi[i * N_X + j] * m->x[j];
        for (int j = 0; j < N_U; j++) s += m->gamma[i * N_U + j] * reals[U_INDEX[j]];
        if (!isfinite(s)) {
            snprintf(msg, msg_len, "state %d became %g after a step of h = %g s", i, s, h);
            return 1;
        }
        next[i] = s;
    }
    memcpy(m->x, next, sizeof(next));
    update_outputs(m, reals);
    return 0;
}

int model_outputs(ModelData *m, double *reals, const int32_t *ints, char *msg, size_t msg_len)
{
    (void)ints; (void)msg; (void)msg_len;
    update_outputs(m, reals);  /* y = C x + D u with the inputs just set */
    return 0;
}
