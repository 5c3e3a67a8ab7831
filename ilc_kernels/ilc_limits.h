/* The input limits, once for every C that applies them.
 *
 * clip_to_limits: the applied input at an actuator's limits, as
 * pyilc.plant.trial.clip_to_limits (below the lower limit it becomes it,
 * then above the upper; NaN passes, for the FMU to refuse).
 * limit_rate: at most rate_step from the value applied before, as
 * pyilc.plant.trial.limit_rate (then clipped at the limits by the caller).
 * clip_like_numpy: numpy.clip(x, lower, upper), maximum then minimum, NaN
 * passing: what pyilc's laws project a learned input with.
 * input_at_limit: whether an applied input counts as at a limit, as
 * pyilc.run.history.at_limit counts it for history.csv's
 * saturated_fraction: a finite limit within tolerance * max(1, |limit|). */
#ifndef ILC_LIMITS_H
#define ILC_LIMITS_H

#include <math.h>

static inline double clip_to_limits(double x, double lower, double upper)
{
    if (x < lower) x = lower;
    if (x > upper) x = upper;
    return x;
}

static inline double limit_rate(double x, double previous, double rate_step)
{
    return clip_to_limits(x, previous - rate_step, previous + rate_step);
}

static inline int near_bound(double x, double bound, double tolerance)
{
    return isfinite(bound) && fabs(x - bound) <= tolerance * fmax(1.0, fabs(bound));
}

static inline int input_at_limit(double x, double lower, double upper, double tolerance)
{
    return near_bound(x, lower, tolerance) || near_bound(x, upper, tolerance);
}

static inline double clip_like_numpy(double x, double lower, double upper)
{
    x = x > lower || isnan(x) ? x : lower;
    return x < upper || isnan(x) ? x : upper;
}

#endif
