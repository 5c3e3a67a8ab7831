/* Norm-optimal ILC's update by its Riccati recursion, once for every C that
 * runs it (pyilc's native module of pyilc.laws.realization.RiccatiTracker,
 * and the learner FMU), and the recursion's gains (pyilc's, which compiles
 * them into the learner).
 *
 * riccati_gains: the gains K_k and solves J_k (n x m x n_x each) of the
 * finite-horizon LQ tracking problem with input weight w on the realisation
 * (A, B, C), by the backward Riccati recursion
 *     P_(n-1) = C^T C,
 *     J_k = (w I + B^T P_k B)^-1 B^T  (the m x m matrix by Cholesky: w > 0
 *                                     and P_k >= 0 make it positive definite),
 *     K_k = (J_k P_k) A,
 *     P_(k-1) = (A^T P_k) (A - B K_k) + C^T C, then 0.5 (P + P^T);
 * every sum in index order; work holds riccati_gains_work_size(order, m)
 * doubles. Returns 0, or k + 1 where w I + B^T P_k B is not positive
 * definite to working precision (w not > 0, or a P_k that is not finite).
 * pyilc's numpy reference is realization.riccati_gains_reference (LAPACK's
 * LU and BLAS's sums: equal to about 1e-12, not to the last bit).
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

#include <math.h>

static inline long riccati_work_size(int order, int m, long n)
{
    return n * (order + m) + 3L * order + 2L * m;
}

static inline long riccati_gains_work_size(int order, int m)
{
    return 5L * order * order + 2L * m * order + (long)m * m;
}

static inline long riccati_gains(const double *a, const double *b, const double *c, double weight, int order, int m,
                                 int p, long n, double *gains, double *solves, double *work)
{
    double *pm = work, *ctc = pm + order * order, *atp = ctc + order * order, *closed = atp + order * order,
           *next_p = closed + order * order, *btp = next_p + order * order, *jp = btp + m * order,
           *chol = jp + m * order;
    for (int i = 0; i < order; i++)
        for (int j = 0; j < order; j++) {
            double sum = 0.0;
            for (int o = 0; o < p; o++) sum += c[o * order + i] * c[o * order + j];
            ctc[i * order + j] = sum;
            pm[i * order + j] = sum;
        }
    for (long k = n - 1; k >= 0; k--) {
        double *solve = solves + k * m * order, *gain = gains + k * m * order;
        for (int i = 0; i < m; i++)  /* B^T P */
            for (int j = 0; j < order; j++) {
                double sum = 0.0;
                for (int r = 0; r < order; r++) sum += b[r * m + i] * pm[r * order + j];
                btp[i * order + j] = sum;
            }
        for (int i = 0; i < m; i++)  /* w I + B^T P B */
            for (int l = 0; l < m; l++) {
                double sum = 0.0;
                for (int j = 0; j < order; j++) sum += btp[i * order + j] * b[j * m + l];
                chol[i * m + l] = sum + (i == l ? weight : 0.0);
            }
        for (int j = 0; j < m; j++) {  /* its Cholesky factor L, lower, in place */
            double d = chol[j * m + j];
            for (int l = 0; l < j; l++) d -= chol[j * m + l] * chol[j * m + l];
            if (!(d > 0.0)) return k + 1;
            d = sqrt(d);
            chol[j * m + j] = d;
            for (int i = j + 1; i < m; i++) {
                double sum = chol[i * m + j];
                for (int l = 0; l < j; l++) sum -= chol[i * m + l] * chol[j * m + l];
                chol[i * m + j] = sum / d;
            }
        }
        for (int col = 0; col < order; col++) {  /* J_k = L^-T L^-1 B^T, column by column */
            for (int i = 0; i < m; i++) {
                double sum = b[col * m + i];
                for (int l = 0; l < i; l++) sum -= chol[i * m + l] * solve[l * order + col];
                solve[i * order + col] = sum / chol[i * m + i];
            }
            for (int i = m - 1; i >= 0; i--) {
                double sum = solve[i * order + col];
                for (int l = i + 1; l < m; l++) sum -= chol[l * m + i] * solve[l * order + col];
                solve[i * order + col] = sum / chol[i * m + i];
            }
        }
        for (int i = 0; i < m; i++)  /* J_k P */
            for (int j = 0; j < order; j++) {
                double sum = 0.0;
                for (int r = 0; r < order; r++) sum += solve[i * order + r] * pm[r * order + j];
                jp[i * order + j] = sum;
            }
        for (int i = 0; i < m; i++)  /* K_k = (J_k P) A */
            for (int j = 0; j < order; j++) {
                double sum = 0.0;
                for (int r = 0; r < order; r++) sum += jp[i * order + r] * a[r * order + j];
                gain[i * order + j] = sum;
            }
        if (k == 0) break;
        for (int i = 0; i < order; i++)
            for (int j = 0; j < order; j++) {
                double at = 0.0, bk = 0.0;
                for (int r = 0; r < order; r++) at += a[r * order + i] * pm[r * order + j];  /* A^T P */
                for (int l = 0; l < m; l++) bk += b[i * m + l] * gain[l * order + j];
                atp[i * order + j] = at;
                closed[i * order + j] = a[i * order + j] - bk;  /* A - B K_k */
            }
        for (int i = 0; i < order; i++)
            for (int j = 0; j < order; j++) {
                double sum = 0.0;
                for (int r = 0; r < order; r++) sum += atp[i * order + r] * closed[r * order + j];
                next_p[i * order + j] = sum + ctc[i * order + j];
            }
        for (int i = 0; i < order; i++)
            for (int j = 0; j < order; j++)
                pm[i * order + j] = 0.5 * (next_p[i * order + j] + next_p[j * order + i]);
    }
    return 0;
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
