/*
 * pf_linalg.c - small dense symmetric linear algebra. See pf_linalg.h.
 */
#include "pf_linalg.h"

void pf_linalg_jacobi(float *s, float *v, uint32_t n, uint32_t ld)
{
    uint32_t sweep, p, q, r;
    if (v != 0) {
        for (p = 0; p < n; ++p) {
            for (q = 0; q < n; ++q) {
                v[p * ld + q] = (p == q) ? 1.0f : 0.0f;
            }
        }
    }
    for (sweep = 0; sweep < 20u; ++sweep) {
        float off = 0.0f, dia = 0.0f;
        for (p = 0; p < n; ++p) {
            dia += s[p * ld + p] * s[p * ld + p];
            for (q = p + 1u; q < n; ++q) {
                off += s[p * ld + q] * s[p * ld + q];
            }
        }
        if (!(off > 1.0e-16f * dia)) { /* also stops on NaN */
            break;
        }
        for (p = 0; p + 1u < n; ++p) {
            for (q = p + 1u; q < n; ++q) {
                float apq = s[p * ld + q], theta, t, c, sn, tau;
                if (apq == 0.0f) {
                    continue;
                }
                /* Rotation zeroing s(p, q) (Numerical Recipes' stable form). */
                theta = (s[q * ld + q] - s[p * ld + p]) / (2.0f * apq);
                if (pf_absf(theta) > 1.0e15f) {
                    t = 0.5f / theta;
                } else {
                    t = 1.0f / (pf_absf(theta) + pf_sqrtf(theta * theta + 1.0f));
                    if (theta < 0.0f) {
                        t = -t;
                    }
                }
                c = pf_rsqrtf(t * t + 1.0f);
                sn = t * c;
                tau = sn / (1.0f + c);
                s[p * ld + p] -= t * apq;
                s[q * ld + q] += t * apq;
                s[p * ld + q] = 0.0f;
                s[q * ld + p] = 0.0f;
                for (r = 0; r < n; ++r) {
                    if (r != p && r != q) {
                        float g = s[r * ld + p], h = s[r * ld + q];
                        s[r * ld + p] = g - sn * (h + g * tau);
                        s[r * ld + q] = h + sn * (g - h * tau);
                        s[p * ld + r] = s[r * ld + p];
                        s[q * ld + r] = s[r * ld + q];
                    }
                }
                if (v != 0) {
                    for (r = 0; r < n; ++r) {
                        float g = v[r * ld + p], h = v[r * ld + q];
                        v[r * ld + p] = g - sn * (h + g * tau);
                        v[r * ld + q] = h + sn * (g - h * tau);
                    }
                }
            }
        }
    }
}

int pf_linalg_cholesky_solve(float *h, const float *b, float *x, uint32_t n, uint32_t ld)
{
    float inv_d[PF_LINALG_MAX_N];
    uint32_t i, j, k;
    PF_ASSERT(n <= PF_LINALG_MAX_N);
    if (n == 0u || n > PF_LINALG_MAX_N) {
        return n == 0u; /* nothing to solve; a size beyond the scratch is refused */
    }
    for (j = 0; j < n; ++j) {
        float d = h[j * ld + j];
        for (k = 0; k < j; ++k) {
            d -= h[j * ld + k] * h[j * ld + k];
        }
        if (!(d > 0.0f) || !pf_isfinite(d)) {
            return 0;
        }
        inv_d[j] = pf_rsqrtf(d);
        for (i = j + 1u; i < n; ++i) {
            float sij = h[i * ld + j];
            for (k = 0; k < j; ++k) {
                sij -= h[i * ld + k] * h[j * ld + k];
            }
            h[i * ld + j] = sij * inv_d[j];
        }
    }
    for (i = 0; i < n; ++i) { /* L y = b */
        float y = b[i];
        for (k = 0; k < i; ++k) {
            y -= h[i * ld + k] * x[k];
        }
        x[i] = y * inv_d[i];
    }
    for (i = n; i-- > 0u;) { /* L^T x = y */
        float y = x[i];
        for (k = i + 1u; k < n; ++k) {
            y -= h[k * ld + i] * x[k];
        }
        x[i] = y * inv_d[i];
    }
    return 1;
}

