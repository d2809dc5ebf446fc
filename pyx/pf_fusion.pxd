# Mirrors csrc/pf_fusion.h, csrc/pf_robust.h and csrc/pf_euler.h.
from libc.stdint cimport uint8_t, int8_t, uint16_t, uint32_t
from pf_math cimport pf_vec3_t, pf_quat_t, pf_status_t

cdef extern from "pf_fusion.h" nogil:
    ctypedef struct pf_fusion_params_t:
        float dt_s
        float alpha
        float inclination_rad
        uint32_t mode
        float tau_acc_s
        float tau_mag_s
        float acc_reject
        float acc_reject_max_s
        float mag_reject
        float mag_reject_max_s
        float mag_new_s
        float rest_gyr_rad_s
        float rest_acc
        float rest_min_s
        float tau_bias_rest_s
        float tau_bias_motion_s
        float bias_clip_rad_s
        float gyr_range_rad_s
    ctypedef struct pf_fusion_ref_t:
        float dy
        float dz
        float ey
        float ez
        float qw
        float qx
    ctypedef struct pf_robust_coef_t:
        float b_lp
        float k_acc
        float k_mag
        float k_ref
        float k_rest
        float k_bias
        float acc_th
        float mag_th
        float rest_gyr2
        float rest_acc
        uint32_t bias_clip
        uint32_t n_acc_max
        uint32_t n_mag_max
        uint32_t n_mag_new
        uint16_t n_mag_ok
        uint16_t n_head_hold
        uint32_t n_rest
        uint16_t n_mag_stuck
    ctypedef struct pf_robust_state_t:
        pf_vec3_t bias
        pf_vec3_t corr
        float lp1x
        float lp1y
        float lp2x
        float lp2y
        float g2
        float k_acc_g
        float acc_hi
        float acc_lo
        float k_head
        float h_ref
        float v_ref
        float h_new
        float v_new
        float n2a_tick
        float head_rate
        pf_vec3_t mag_last
        uint16_t n_acc_rej
        uint16_t n_mag_ok
        uint16_t n_mag_new
        uint16_t n_mag_rej
        uint16_t n_rest
        uint16_t n_mag_stuck
        uint8_t tick
        uint8_t n_head_hold
    ctypedef struct pf_fusion_t:
        pf_quat_t q
        float half_dt_s
        float alpha
        float alpha_ratio
        pf_fusion_ref_t ref
        uint32_t flags
        uint32_t mode
        uint32_t gyr_sat
        pf_robust_coef_t rc
        pf_robust_state_t rs
    enum:
        PF_ROBUST_SLOW
        PF_FUSION_MODE_PAPER
        PF_FUSION_MODE_ROBUST
        PF_FUSION_FLAG_TILT
        PF_FUSION_FLAG_HEADING
        PF_FUSION_FLAG_REF
        PF_FUSION_FLAG_REST
        PF_FUSION_FLAG_ACC_DIST
        PF_FUSION_FLAG_MAG_DIST
        PF_FUSION_FLAG_GREF
        PF_FUSION_FLAG_MAG_DUE
        PF_FUSION_FLAG_GYR_SAT
        PF_FUSION_FLAG_SAT_SEEN
        PF_FUSION_FLAG_NO_BIAS
    pf_status_t pf_fusion_init(pf_fusion_t *f, const pf_fusion_params_t *params)
    pf_status_t pf_fusion_update(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag)
    pf_status_t pf_fusion_update_imu(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc)
    void pf_fusion_update_batch(pf_fusion_t *f, uint32_t n, const float *gyr_rad_s, const float *acc,
                                const float *mag, const uint8_t *mag_new, float *q_out,
                                int8_t *status_out)
    void pf_fusion_update_batch_ex(pf_fusion_t *f, uint32_t n, const float *gyr_rad_s,
                                   const float *acc, const float *mag, const uint8_t *mag_new,
                                   float *q_out, int8_t *status_out, uint32_t *flags_out,
                                   float *bias_out, float *lin_acc_out)
    pf_vec3_t pf_fusion_lin_acc(const pf_fusion_t *f, pf_vec3_t acc)
    pf_quat_t pf_fusion_quat(const pf_fusion_t *f)
    pf_vec3_t pf_fusion_bias(const pf_fusion_t *f)
    pf_status_t pf_fusion_set_quat(pf_fusion_t *f, pf_quat_t q)
    pf_quat_t pf_fusion_gyro_step(pf_quat_t q, pf_vec3_t gyr_rad_s, float half_dt_s)
    pf_fusion_ref_t pf_fusion_ref_from_dip(float sin_i, float cos_i)
    pf_status_t pf_fusion_accmag(pf_vec3_t acc, pf_vec3_t mag, const pf_fusion_ref_t *ref, pf_quat_t *q_out)
    pf_status_t pf_fusion_acc_tilt(pf_vec3_t acc, pf_quat_t *q_out)
    pf_quat_t pf_fusion_interp(pf_quat_t q_gyr, pf_quat_t q_am, float alpha)

cdef extern from "pf_robust.h" nogil:
    pf_status_t pf_robust_init(pf_fusion_t *f, const pf_fusion_params_t *p)
    pf_status_t pf_robust_update(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag, int use_mag)

cdef extern from "pf_euler.h" nogil:
    ctypedef struct pf_euler_t:
        float roll_rad
        float pitch_rad
        float yaw_rad
    float PF_ATAN2F_MAX_ERR_RAD
    float pf_atan2f(float y, float x)
    pf_euler_t pf_euler_from_quat(pf_quat_t q)
    float pf_euler_heading(pf_quat_t q)
