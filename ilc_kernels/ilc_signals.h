/* The trial-domain signal operations of a learning update and of a trial's
 * history row, once for every C that needs them (the learner FMU).
 *
 * lead_index: the sample pyilc.signals.lead(x, lead) takes its k-th value
 * from, of n: k + lead, the last sample held at the end.
 * derivative_at: np.gradient(x, h) at sample k of a column of n >= 2
 * samples, stride apart (pyilc.signals.derivative): the central difference
 * inside, one-sided at the ends; numpy's operations, so its value to the
 * last bit.
 * cos_angle_of: pyilc.signals.cos_angle of two vectors of n values,
 * <a, b> / (|a| |b|) clipped to [-1, 1], 0 where a norm is 0 or not finite;
 * the sums run in order (numpy's are pairwise), so the last bits may differ.
 * largest_magnitude, root_mean_square_of: max |x| and the RMS of n values,
 * stride apart (pyilc.signals.error_measures' max |e| and RMS, with its
 * rescaling where the squares overflow); the sum runs in order (numpy's is
 * pairwise), and a NaN does not raise the maximum (numpy's is NaN). */
#ifndef ILC_SIGNALS_H
#define ILC_SIGNALS_H

#include <math.h>

static inline long lead_index(long k, long lead, long n)
{
    return k + lead < n ? k + lead : n - 1;
}

static inline double derivative_at(const double *x, long n, long stride, long k, double h)
{
    if (k == 0) return (x[stride] - x[0]) / h;
    if (k == n - 1) return (x[k * stride] - x[(k - 1) * stride]) / h;
    return (x[(k + 1) * stride] - x[(k - 1) * stride]) / (2.0 * h);
}

static inline double cos_angle_of(const double *a, const double *b, long n)
{
    double dot = 0.0, aa = 0.0, bb = 0.0;
    for (long k = 0; k < n; k++) {
        dot += a[k] * b[k];
        aa += a[k] * a[k];
        bb += b[k] * b[k];
    }
    double denominator = sqrt(aa) * sqrt(bb);
    if (denominator == 0.0 || !isfinite(denominator)) return 0.0;
    double c = dot / denominator;
    return c < -1.0 ? -1.0 : (c > 1.0 ? 1.0 : c);
}

static inline double largest_magnitude(const double *x, long n, long stride)
{
    double peak = 0.0;
    for (long k = 0; k < n; k++) {
        double a = fabs(x[k * stride]);
        peak = a > peak ? a : peak;
    }
    return peak;
}

static inline double sum_of_squares(const double *x, long n, long stride, double scale)
{
    double sum = 0.0;
    for (long k = 0; k < n; k++) {
        double v = x[k * stride] / scale;
        sum += v * v;
    }
    return sum;
}

/* sqrt(sum / n), and where the squares overflow for finite values, the peak
 * times the same of x / peak (pyilc.signals.root_mean_square) */
static inline double root_mean_square_of(const double *x, long n, long stride)
{
    double value = sqrt(sum_of_squares(x, n, stride, 1.0) / n);
    if (isinf(value)) {
        double peak = largest_magnitude(x, n, stride);
        if (isfinite(peak)) value = peak * sqrt(sum_of_squares(x, n, stride, peak) / n);
    }
    return value;
}

#endif
