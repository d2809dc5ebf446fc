# Mirrors csrc/pf_fusion.h (with both modes compiled in).
from libc.stdint cimport uint8_t, int8_t, uint32_t
from pf_math cimport pf_vec3_t, pf_quat_t, pf_status_t
from pf_paper cimport pf_paper_params_t, pf_paper_t
from pf_robust cimport pf_robust_params_t, pf_robust_t

cdef extern from "pf_fusion.h" nogil:
    enum:
        PF_FUSION_MODE_PAPER
        PF_FUSION_MODE_ROBUST
        PF_FUSION_FLAG_TILT
        PF_FUSION_FLAG_HEADING
        PF_FUSION_FLAG_REF
        PF_FUSION_FLAG_REST
        PF_FUSION_FLAG_ACC_DIST
        PF_FUSION_FLAG_MAG_DIST
        PF_FUSION_FLAG_GYR_SAT
        PF_FUSION_FLAG_NO_BIAS
    ctypedef struct pf_fusion_params_t:
        float dt_s
        uint32_t mode
        pf_paper_params_t paper
        pf_robust_params_t robust
    ctypedef union pf_fusion_modes_t:
        pf_paper_t paper
        pf_robust_t robust
    ctypedef struct pf_fusion_t:
        uint32_t mode
        pf_fusion_modes_t m
    pf_status_t pf_fusion_init(pf_fusion_t *f, const pf_fusion_params_t *params)
    pf_status_t pf_fusion_update(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag)
    pf_status_t pf_fusion_update_imu(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc)
    void pf_fusion_update_batch(pf_fusion_t *f, size_t n, const float *gyr_rad_s,
                                const float *acc, const float *mag, const uint8_t *mag_new,
                                float *q_out, int8_t *status_out)
    void pf_fusion_update_batch_ex(pf_fusion_t *f, size_t n, const float *gyr_rad_s,
                                   const float *acc, const float *mag, const uint8_t *mag_new,
                                   const float *dt_s, float *q_out, int8_t *status_out,
                                   uint32_t *flags_out, float *bias_out, float *lin_acc_out)
    pf_vec3_t pf_fusion_lin_acc(const pf_fusion_t *f, pf_vec3_t acc)
    pf_status_t pf_fusion_update_dt(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                    pf_vec3_t mag, float dt_s)
    pf_status_t pf_fusion_update_imu_dt(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                        float dt_s)
    void pf_fusion_update_batch_dt(pf_fusion_t *f, size_t n, const float *gyr_rad_s,
                                   const float *acc, const float *mag, const uint8_t *mag_new,
                                   const float *dt_s, float *q_out, int8_t *status_out)
    pf_quat_t pf_fusion_quat(const pf_fusion_t *f)
    pf_quat_t pf_fusion_quat_state(const pf_fusion_t *f)
    uint32_t pf_fusion_flags(const pf_fusion_t *f)
    pf_vec3_t pf_fusion_bias(const pf_fusion_t *f)
    pf_status_t pf_fusion_set_quat(pf_fusion_t *f, pf_quat_t q)

cdef extern from "pf_euler.h" nogil:
    ctypedef struct pf_euler_t:
        float roll_rad
        float pitch_rad
        float yaw_rad
    float PF_ATAN2F_MAX_ERR_RAD
    float pf_atan2f(float y, float x)
    pf_euler_t pf_euler_from_quat(pf_quat_t q)
    float pf_euler_heading(pf_quat_t q)
