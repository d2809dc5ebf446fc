# Mirrors csrc/pf_calib.h: exactly what it declares.
from libc.stdint cimport uint32_t, int16_t, int64_t, uint64_t
from pf_math cimport pf_vec3_t, pf_status_t

cdef extern from "pf_calib.h" nogil:
    ctypedef struct pf_calib_gyro_params_t:
        uint32_t fs_sel
        float max_std_dps
        uint32_t min_samples
    enum:
        PF_CALIB_GYRO_MAX_SAMPLES
        PF_CALIB_NMOM
        PF_CALIB_BLOCK
        PF_CALIB_FIT_MAX_SAMPLES
    ctypedef struct pf_calib_gyro_t:
        int64_t sum[3]
        uint64_t sum_sq[3]
        uint32_t n
        uint32_t n_saturated
        float gain_rad_s_lsb
        float max_var_lsb2
        uint32_t min_samples
    ctypedef struct pf_calib_gyro_result_t:
        pf_vec3_t bias_lsb
        float gain_rad_s_lsb
        pf_vec3_t std_lsb
        uint32_t n
    pf_status_t pf_calib_gyro_init(pf_calib_gyro_t *c, const pf_calib_gyro_params_t *params)
    pf_status_t pf_calib_gyro_add(pf_calib_gyro_t *c, int16_t gx, int16_t gy, int16_t gz)
    pf_status_t pf_calib_gyro_solve(const pf_calib_gyro_t *c, pf_calib_gyro_result_t *out)
    pf_vec3_t pf_calib_gyro_apply(const pf_calib_gyro_result_t *r, int16_t gx, int16_t gy,
                                  int16_t gz)
    float pf_calib_gyro_gain(uint32_t fs_sel)

    ctypedef struct pf_calib_fit_params_t:
        pf_vec3_t centre
        float radius
        float reject
    ctypedef struct pf_calib_fit_t:
        pf_vec3_t centre
        float radius
        float inv_radius
        float reject
        float mom[35]
        float blk[35]
        uint32_t n
        uint32_t n_blk
        uint32_t n_nonfinite
        uint32_t n_overflow
    pf_status_t pf_calib_fit_init(pf_calib_fit_t *a, const pf_calib_fit_params_t *params)
    pf_status_t pf_calib_fit_add(pf_calib_fit_t *a, float mx, float my, float mz)

    ctypedef struct pf_calib_solve_params_t:
        float field
        uint32_t min_samples
        float min_coverage
        float max_condition
        uint32_t iterations
        float max_rms_pct
    ctypedef struct pf_calib_quality_t:
        float rms_pct
        float coverage
        float mean_dir
        float condition
        float rms_linear_pct
        uint32_t n
        uint32_t n_rejected
        uint32_t iterations
    ctypedef struct pf_calib_sphere_t:
        pf_vec3_t offset
        pf_vec3_t gain
        pf_calib_quality_t quality
    ctypedef struct pf_calib_ellipsoid_t:
        pf_vec3_t offset
        float w[3][3]
        pf_calib_quality_t quality
    pf_status_t pf_calib_sphere_solve(const pf_calib_fit_t *a, const pf_calib_solve_params_t *sp,
                                      pf_calib_sphere_t *out)
    pf_status_t pf_calib_ellipsoid_solve(const pf_calib_fit_t *a,
                                         const pf_calib_solve_params_t *sp,
                                         pf_calib_ellipsoid_t *out)
    pf_vec3_t pf_calib_sphere_apply(const pf_calib_sphere_t *cal, pf_vec3_t m)
    pf_vec3_t pf_calib_ellipsoid_apply(const pf_calib_ellipsoid_t *cal, pf_vec3_t m)
    void pf_calib_fit_moments(const pf_calib_fit_t *a, float *mom_out)
    ctypedef struct pf_calib_affine_t:
        pf_vec3_t b
        float m[3][3]
    pf_vec3_t pf_calib_affine_apply(const pf_calib_affine_t *cal, pf_vec3_t raw)
    void pf_calib_affine_from_gyro(const pf_calib_gyro_result_t *r, pf_calib_affine_t *out)
    void pf_calib_affine_from_sphere(const pf_calib_sphere_t *cal, pf_calib_affine_t *out)
    void pf_calib_affine_from_ellipsoid(const pf_calib_ellipsoid_t *cal,
                                        pf_calib_affine_t *out)
