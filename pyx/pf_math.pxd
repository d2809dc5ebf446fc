# Mirrors csrc/pf_math.h, pf_status.h and pf_config.h: exactly what they declare.
from libc.stdint cimport uint32_t

cdef extern from "pf_status.h" nogil:
    ctypedef enum pf_status_t:
        PF_OK
        PF_E_PARAM
        PF_E_GYR
        PF_E_ACC
        PF_E_MAG
        PF_E_MAG_PARALLEL
        PF_E_SLOW
        PF_E_CALIB_PARAM
        PF_E_CALIB_SAMPLE
        PF_E_CALIB_OVERFLOW
        PF_E_CALIB_FULL
        PF_E_CALIB_FEW
        PF_E_CALIB_MOTION
        PF_E_CALIB_SINGULAR
        PF_E_CALIB_SHAPE
        PF_E_CALIB_COVERAGE
        PF_E_CALIB_RESIDUAL
        PF_E_CALIB_AXES
        PF_E_CALIB_SATURATED
        PF_E_CALIB_STUCK
        PF_E_SENSOR_PARAM
        PF_E_SENSOR_SATURATED
        PF_E_MAG_OVERFLOW
        PF_E_SENSOR_RANGE
        PF_E_SENSOR_ID
        PF_E_LINK_FORMAT
        PF_E_LINK_VALUE

cdef extern from "pf_math.h" nogil:
    ctypedef struct pf_vec3_t:
        float x
        float y
        float z
    ctypedef struct pf_quat_t:
        float w
        float x
        float y
        float z
    uint32_t pf_float_bits(float f)
    float pf_bits_float(uint32_t u)
    int pf_isfinite(float f)
    float pf_absf(float f)
    uint32_t pf_rsqrt_q31(uint32_t m)
    float pf_rsqrtf(float x)
    float pf_sqrtf(float x)
    pf_vec3_t pf_vec3(float x, float y, float z)
    pf_vec3_t pf_vec3_add(pf_vec3_t a, pf_vec3_t b)
    pf_vec3_t pf_vec3_sub(pf_vec3_t a, pf_vec3_t b)
    pf_vec3_t pf_vec3_scale(pf_vec3_t a, float s)
    float pf_vec3_dot(pf_vec3_t a, pf_vec3_t b)
    pf_vec3_t pf_vec3_cross(pf_vec3_t a, pf_vec3_t b)
    float pf_vec3_norm(pf_vec3_t a)
    int pf_vec3_isfinite(pf_vec3_t a)
    pf_quat_t pf_quat(float w, float x, float y, float z)
    pf_quat_t pf_quat_identity()
    pf_quat_t pf_quat_mul(pf_quat_t a, pf_quat_t b)
    pf_quat_t pf_quat_conj(pf_quat_t q)
    float pf_quat_dot(pf_quat_t a, pf_quat_t b)
    int pf_quat_isfinite(pf_quat_t q)
    pf_quat_t pf_quat_normalize(pf_quat_t q)
    pf_vec3_t pf_quat_rotate(pf_quat_t q, pf_vec3_t v)
    pf_vec3_t pf_quat_rotate_inv(pf_quat_t q, pf_vec3_t v)
