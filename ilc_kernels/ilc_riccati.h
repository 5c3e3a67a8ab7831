/* Norm-optimal ILC's update by its Riccati recursion, once for every C that
 * runs it (pyilc's native module of pyilc.laws.realization.RiccatiTracker,
 * and the learner FMU).
 *
 * riccati_step: the input change v[0..n-1] (n x m) for the target t[0..n-1]
 * (n x p, rows target_stride apart: the learner passes e[1..N]) on the
 * realisation (A n_x x n_x, B n_x x m, C p x n_x) started at rest, with the
 * gains K_k and solves J_k (n x m x n_x each) of the backward Riccati
 * recursion, by the costate's backward recursion
 *     s[n-1] = C^T t[n-1],  s[k] = A^T s[k+1] - K_(k+1)^T (B^T s[k+1]) + C^T t[k],
 *     f[k] = J_k s[k],
 * and the state's forward one from rest
 *     v[k] = f[k] - K_k x[k],  x[k+1] = A x[k] - B (K_k x[k]) + B f[k].
 * Every sum runs in index order. All arrays row-major; work holds
 * riccati_work_size(order, m, n) doubles. pyilc's numpy reference is
 * realization.riccati_step_reference (its sums BLAS's, so equal to about
 * 1e-13, not to the last bit). */
#ifndef ILC_RICCATI_H
#define ILC_RICCATI_H

static inline long riccati_work_size(int order, int m, long n)
{
    return n * (order + m) + 3L * order + 2L * m;
}

static inline void riccati_step(const double *a, const double *b, const double *c, const double *gains,
                                const double *solves, int order, int m, int p, long n, const double *target,
                                long target_stride, double *v, double *work)
{
    double *s = work, *f = s + n * order, *pulled = f + n * m, *bs = pulled + order, *x = bs + m,
           *next_x = x + order, *kx = next_x + order;
    for (long k = n - 1; k >= 0; k--) {
        const double *t = target + k * target_stride;
        for (int j = 0; j < order; j++) {  /* C^T t[k] */
            double sum = 0.0;
            for (int o = 0; o < p; o++) sum += t[o] * c[o * order + j];
            pulled[j] = sum;
        }
        double *sk = s + k * order;
        if (k == n - 1) {
            for (int j = 0; j < order; j++) sk[j] = pulled[j];
        } else {  /* s[k] = A^T s[k+1] - K_(k+1)^T (B^T s[k+1]) + C^T t[k] */
            const double *s1 = s + (k + 1) * order, *gain1 = gains + (k + 1) * m * order;
            for (int i = 0; i < m; i++) {
                double sum = 0.0;
                for (int j = 0; j < order; j++) sum += b[j * m + i] * s1[j];
                bs[i] = sum;
            }
            for (int j = 0; j < order; j++) {
                double at = 0.0, kt = 0.0;
                for (int r = 0; r < order; r++) at += a[r * order + j] * s1[r];
                for (int i = 0; i < m; i++) kt += gain1[i * order + j] * bs[i];
                sk[j] = at - kt + pulled[j];
            }
        }
        const double *solve = solves + k * m * order;
        for (int i = 0; i < m; i++) {  /* f[k] = J_k s[k] */
            double sum = 0.0;
            for (int j = 0; j < order; j++) sum += solve[i * order + j] * sk[j];
            f[k * m + i] = sum;
        }
    }
    for (int j = 0; j < order; j++) x[j] = 0.0;
    for (long k = 0; k < n; k++) {
        const double *gain = gains + k * m * order, *fk = f + k * m;
        for (int i = 0; i < m; i++) {
            double sum = 0.0;
            for (int j = 0; j < order; j++) sum += gain[i * order + j] * x[j];
            kx[i] = sum;
            v[k * m + i] = fk[i] - sum;
        }
        for (int j = 0; j < order; j++) {  /* x[k+1] = A x - B (K_k x) + B f[k] */
            double ax = 0.0, bkx = 0.0, bf = 0.0;
            for (int r = 0; r < order; r++) ax += a[j * order + r] * x[r];
            for (int i = 0; i < m; i++) {
                bkx += b[j * m + i] * kx[i];
                bf += b[j * m + i] * fk[i];
            }
            next_x[j] = ax - bkx + bf;
        }
        for (int j = 0; j < order; j++) x[j] = next_x[j];
    }
}

#endif
