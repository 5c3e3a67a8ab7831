/* Small dense linear algebra for the FMU engine. */
#include "linalg.h"

#include <math.h>
#include <string.h>

void mat_mul(size_t n, const double *a, const double *b, double *c)
{
    for (size_t i = 0; i < n; i++) {
        for (size_t j = 0; j < n; j++) {
            double s = 0.0;
            for (size_t k = 0; k < n; k++) {
                s += a[i * n + k] * b[k * n + j];
            }
            c[i * n + j] = s;
        }
    }
}

static double norm_1(size_t n, const double *a)
{
    double best = 0.0;
    for (size_t j = 0; j < n; j++) {
        double s = 0.0;
        for (size_t i = 0; i < n; i++) {
            s += fabs(a[i * n + j]);
        }
        if (s > best) {
            best = s;
        }
    }
    return best;
}

void mat_exp(size_t n, const double *a, double *e, double *work)
{
    enum { TAYLOR_DEGREE = 18 };
    double *x = work;          /* scaled argument */
    double *p = work + n * n;  /* Horner accumulator */
    double *t = work + 2 * n * n;

    /* scale so that ||A / 2^s||_1 <= 1/2 */
    int squarings = 0;
    double nrm = norm_1(n, a);
    if (nrm > 0.5) {
        squarings = (int)ceil(log2(nrm / 0.5));
    }
    double scale = ldexp(1.0, -squarings);
    for (size_t i = 0; i < n * n; i++) {
        x[i] = a[i] * scale;
    }

    /* Horner: exp(X) ~ I + X/1 (I + X/2 (I + ... (I + X/18))) */
    memset(p, 0, n * n * sizeof(double));
    for (size_t i = 0; i < n; i++) {
        p[i * n + i] = 1.0;
    }
    for (int k = TAYLOR_DEGREE; k >= 1; k--) {
        mat_mul(n, x, p, t);
        for (size_t i = 0; i < n * n; i++) {
            p[i] = t[i] / (double)k;
        }
        for (size_t i = 0; i < n; i++) {
            p[i * n + i] += 1.0;
        }
    }

    for (int s = 0; s < squarings; s++) {
        mat_mul(n, p, p, t);
        memcpy(p, t, n * n * sizeof(double));
    }
    memcpy(e, p, n * n * sizeof(double));
}

double det_small(size_t n, const double *a)
{
    double m[16];
    double det = 1.0;
    memcpy(m, a, n * n * sizeof(double));
    for (size_t col = 0; col < n; col++) {
        size_t piv = col;
        for (size_t r = col + 1; r < n; r++) {
            if (fabs(m[r * n + col]) > fabs(m[piv * n + col])) {
                piv = r;
            }
        }
        if (m[piv * n + col] == 0.0) {
            return 0.0;
        }
        if (piv != col) {
            for (size_t j = 0; j < n; j++) {
                double tmp = m[col * n + j];
                m[col * n + j] = m[piv * n + j];
                m[piv * n + j] = tmp;
            }
            det = -det;
        }
        det *= m[col * n + col];
        for (size_t r = col + 1; r < n; r++) {
            double f = m[r * n + col] / m[col * n + col];
            for (size_t j = col; j < n; j++) {
                m[r * n + j] -= f * m[col * n + j];
            }
        }
    }
    return det;
}
