/* The Q filter's arithmetic, once for every C that runs it (pyilc's section
 * filter module, the learner): scipy.signal's second-order-section filter
 * and its zero-phase form with odd extension, operation for operation as
 * scipy computes them, so that the results are scipy's to the last bit.
 *
 * sos: the sections' rows (b0 b1 b2 1 a1 a2), flat; zi: their state, two
 * per section, flat. */
#ifndef ILC_FILTER_H
#define ILC_FILTER_H

/* scipy.signal.sosfilt of x (n samples, in place) from the state zi, updated to the final state */
static inline void sosfilt_sections(const double *sos, int sections, double *x, long n, double *zi)
{
    for (long k = 0; k < n; k++) {
        double x_cur = x[k];
        for (int s = 0; s < sections; s++) {
            const double *c = sos + 6 * s;
            double x_new = c[0] * x_cur + zi[2 * s];
            zi[2 * s] = c[1] * x_cur - c[4] * x_new + zi[2 * s + 1];
            zi[2 * s + 1] = c[2] * x_cur - c[5] * x_new;
            x_cur = x_new;
        }
        x[k] = x_cur;
    }
}

/* scipy.signal.sosfiltfilt(sos, x, padtype="odd", padlen=pad) of one signal: x has n samples, x_stride apart;
 * out gets n, out_stride apart (out may be x). zi_rest is sosfilt_zi(sos), the state at rest under a unit input;
 * work holds n + 2 pad samples and state 2 sections. */
static inline void filtfilt_odd(const double *sos, const double *zi_rest, int sections, const double *x, long n,
                                long x_stride, long pad, double *out, long out_stride, double *work, double *state)
{
    long total = n + 2 * pad;
    for (long k = 0; k < pad; k++) work[k] = 2.0 * x[0] - x[(pad - k) * x_stride];
    for (long k = 0; k < n; k++) work[pad + k] = x[k * x_stride];
    for (long k = 0; k < pad; k++) work[pad + n + k] = 2.0 * x[(n - 1) * x_stride] - x[(n - 2 - k) * x_stride];
    double first = work[0];
    for (int s = 0; s < 2 * sections; s++) state[s] = zi_rest[s] * first;
    sosfilt_sections(sos, sections, work, total, state);
    for (long k = 0; k < total / 2; k++) {  /* the backward pass runs on the reversed signal */
        double t = work[k];
        work[k] = work[total - 1 - k];
        work[total - 1 - k] = t;
    }
    first = work[0];
    for (int s = 0; s < 2 * sections; s++) state[s] = zi_rest[s] * first;
    sosfilt_sections(sos, sections, work, total, state);
    for (long k = 0; k < n; k++) out[k * out_stride] = work[total - 1 - pad - k];
}

#endif
