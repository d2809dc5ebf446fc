# distutils: sources = csrc/pf_fusion.c csrc/pf_paper.c csrc/pf_robust.c csrc/pf_robust_tick.c csrc/pf_attitude.c csrc/pf_euler.c csrc/pf_paper_fx.c csrc/pf_euler_fx.c csrc/pf_robust_fx.c
# distutils: define_macros = PF_FIXED=1
# cython: language_level=3
"""The fusion wrapper of ``_fusion.pyx`` built again with PF_FIXED=1: the
updates of both modes and the Euler / heading conversion run the integer
code of csrc/pf_paper_fx.c, csrc/pf_robust_fx.c and csrc/pf_euler_fx.c behind
the same float API
(``pyfusion.fixed`` is the Python face). Everything below the include is a
test hook on the integer primitives of csrc/pf_fx.h (tests/test_fixed.py).
"""
include "_fusion.pyx"

from libc.stdint cimport int32_t, int64_t, uint64_t
from libc.math cimport sqrt, ldexp, fabs

cdef extern from "pf_euler.h" nogil:
    int32_t pf_euler_fx_atan2(int32_t y, int32_t x)

cdef extern from "pf_fx.h" nogil:
    int32_t pf_fx_rsqrt_m(uint32_t m)
    int32_t pf_fx_rsqrt_norm(uint64_t s, uint32_t *k)
    int32_t pf_fx_norm_comp(int32_t v, int32_t y, uint32_t k)
    uint32_t pf_fx_isqrt64(uint64_t s)
    int32_t pf_fx_from_float(float f, int32_t q)
    float pf_fx_to_float(int32_t v, int32_t q)
    int32_t pf_fx_shr(int64_t v, uint32_t s)

FIXED = PF_FIXED  # declared in _fusion.pyx


def fx_rsqrt_m(uint32_t m):
    return pf_fx_rsqrt_m(m)


def fx_normalize(v):
    """v / |v| in Q30 for an int32 vector v (any length) with |v|^2 < 2^62,
    through pf_fx_rsqrt_norm and pf_fx_norm_comp; (components, k)."""
    cdef uint64_t s = 0
    cdef uint32_t k = 0
    cdef int32_t y
    for x in v:
        s += <uint64_t>(<int64_t>x * <int64_t>x)
    y = pf_fx_rsqrt_norm(s, &k)
    return [pf_fx_norm_comp(<int32_t>x, y, k) for x in v], k


def fx_isqrt64(uint64_t s):
    return pf_fx_isqrt64(s)


def fx_from_float(float f, int32_t q):
    return pf_fx_from_float(f, q)


def fx_to_float(int32_t v, int32_t q):
    return pf_fx_to_float(v, q)


def fx_shr(int64_t v, uint32_t s):
    return pf_fx_shr(v, s)


def fx_atan2(const int32_t[::1] y, const int32_t[::1] x, int32_t[::1] out):
    cdef Py_ssize_t i
    with nogil:
        for i in range(y.shape[0]):
            out[i] = pf_euler_fx_atan2(y[i], x[i])


def fx_rsqrt_sweep(uint32_t shift_low, uint32_t start=0x40000000u, uint64_t stop=0x100000000u):
    """Every m = start + k 2^shift_low below stop through pf_fx_rsqrt_m:
    (max error in Q31 units against 2^31 / sqrt(m 2^-30) in float64, min y,
    max y, count)."""
    cdef uint64_t m = start
    cdef uint64_t step = (<uint64_t>1) << shift_low
    cdef double err = 0.0, e
    cdef int32_t y, ymin = 0x7fffffff, ymax = 0
    cdef uint64_t n = 0
    with nogil:
        while m < stop:
            y = pf_fx_rsqrt_m(<uint32_t>m)
            e = fabs(<double>y - ldexp(1.0, 46) / sqrt(<double>m))
            if e > err:
                err = e
            if y < ymin:
                ymin = y
            if y > ymax:
                ymax = y
            n += 1
            m += step
    return err, ymin, ymax, n
