# Mirrors csrc/pf_robust.h.
from libc.stdint cimport uint8_t, uint16_t, uint32_t
from pf_math cimport pf_vec3_t, pf_quat_t, pf_status_t

cdef extern from "pf_robust.h" nogil:
    enum:
        PF_ROBUST_REST
        PF_ROBUST_ACC_DIST
        PF_ROBUST_MAG_DIST
        PF_ROBUST_GREF
        PF_ROBUST_MAG_DUE
        PF_ROBUST_GYR_SAT
        PF_ROBUST_SAT_SEEN
        PF_ROBUST_NO_BIAS
        PF_ROBUST_HEAD_OFF
        PF_ROBUST_HEAD_HALF
        PF_ROBUST_STILL
    ctypedef struct pf_robust_params_t:
        float tau_acc_s
        float tau_mag_s
        float acc_reject
        float mag_reject
        float mag_reject_max_s
        float mag_new_s
        float rest_gyr_rad_s
        float rest_acc
        float rest_min_s
        float tau_bias_rest_s
        float tau_bias_motion_s
        float bias_clip_rad_s
        float sensor_delay_s
        float gyr_range_rad_s
    ctypedef struct pf_robust_coef_t:
        float half_dt_s
        float delay_half_s
        float b_lp
        float k_acc
        float k_mag
        float k_ref
        float k_rest
        float k_bias
        float tick_s
        float acc_hi
        float acc_lo
        float mag_th
        float rest_gyr2
        float rest_acc
        uint32_t bias_clip
        uint32_t gyr_sat
        uint32_t rest_a2_bits
        uint16_t n_mag_max
        uint16_t n_mag_new
        uint16_t n_rest
        uint8_t n_mag_ok
        uint8_t n_head_hold
    ctypedef struct pf_robust_state_t:
        pf_quat_t q
        pf_vec3_t bias
        pf_vec3_t corr
        pf_vec3_t gyr
        pf_vec3_t acc_tick
        pf_quat_t q_lp
        float lpx
        float lpy
        float g2
        float k_acc_g
        float k_acc_w
        float b_w
        float beta
        float acc_dev
        float acc_noise
        float h_ref
        float v_ref
        float h_new
        float v_new
        float mag_dev2
        float head_rate
        float scale
        float sr_x
        float sr_y
        float sr_pow
        float mag_delay
        float delay_pow
        float rest_n
        float head_n
        float start_t
        float k_head
        uint32_t flags
        uint16_t n_mag_ok
        uint16_t n_mag_new
        uint16_t n_mag_rej
        uint16_t n_rest
        uint8_t mag_sig
        uint8_t n_mag_stuck
        uint8_t tick
        uint8_t n_head_hold
    ctypedef struct pf_robust_t:
        pf_robust_coef_t coef
        pf_robust_state_t state
    pf_status_t pf_robust_init(pf_robust_t *f, float dt_s, const pf_robust_params_t *p)
    pf_status_t pf_robust_update(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                 pf_vec3_t mag, int use_mag)
    pf_status_t pf_robust_update_dt(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                    pf_vec3_t mag, int use_mag, float dt_s)
    pf_status_t pf_robust_coef_dt(pf_robust_coef_t *c, float dt_s)
    pf_status_t pf_robust_fx_update(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                    pf_vec3_t mag, int use_mag)
    pf_status_t pf_robust_fx_update_dt(pf_robust_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                       pf_vec3_t mag, int use_mag, float dt_s)
    pf_status_t pf_robust_set_quat(pf_robust_t *f, pf_quat_t q)
    pf_vec3_t pf_robust_lin_acc(const pf_robust_t *f, pf_vec3_t acc)
    pf_quat_t pf_robust_quat_out(const pf_robust_t *f)
