/* Small dense linear algebra for the FMU engine: row-major square matrices. */
#ifndef LINALG_H
#define LINALG_H

#include <stddef.h>

/* C = A * B, all n x n, row-major; C must not alias A or B. */
void mat_mul(size_t n, const double *a, const double *b, double *c);

/* E = exp(A), n x n, by scaling and squaring of a degree-18 Taylor
 * polynomial (truncation error below 1e-22 after scaling to norm 1/2).
 * work must hold 3*n*n doubles. n <= LINALG_MAX_N. */
void mat_exp(size_t n, const double *a, double *e, double *work);

/* Determinant of an n x n matrix (n <= 4) by Gaussian elimination with
 * partial pivoting; a is not modified. */
double det_small(size_t n, const double *a);

#define LINALG_MAX_N 24

#endif
