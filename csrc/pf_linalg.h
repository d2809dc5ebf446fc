/*
 * pf_linalg.h - internal: small dense linear algebra for the calibration
 * solves (pf_calib.c and other estimators), in float, no allocation. Not a
 * public header (pf.h does not include it).
 *
 * Matrices are row-major float arrays with a row stride ld >= n (element
 * (i, j) at a[i * ld + j]), so a caller passes any float[N][M] storage as
 * &m[0][0] with ld = M. Only + - * / and pf_rsqrtf / pf_sqrtf are used, so
 * results are the same on every target.
 */
#ifndef PF_LINALG_H
#define PF_LINALG_H

#include <stdint.h>

#include "pf_config.h"
#include "pf_math.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Largest n the functions below take. */
#define PF_LINALG_MAX_N 16u

/* Cyclic Jacobi eigen-decomposition of the symmetric n x n matrix s
 * (overwritten: its diagonal becomes the eigenvalues, unsorted). When v is
 * not NULL it receives the eigenvectors as columns (same stride ld). Sweeps
 * stop when the off-diagonal part is below float resolution of the
 * diagonal, or after 20 (the convergence is quadratic). */
void pf_linalg_jacobi(float *s, float *v, uint32_t n, uint32_t ld);

/* Solves h x = b for symmetric positive definite h by Cholesky (h is
 * overwritten with its factor, in its lower triangle). Returns 0, with x
 * partly written, when a pivot is not positive and finite, or n is above
 * PF_LINALG_MAX_N; 1 on success (and for n = 0). */
int pf_linalg_cholesky_solve(float *h, const float *b, float *x, uint32_t n, uint32_t ld);

#ifdef __cplusplus
}
#endif

#endif /* PF_LINALG_H */
