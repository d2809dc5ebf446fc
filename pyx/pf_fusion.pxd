# Mirrors csrc/pf_fusion.h and csrc/pf_euler.h.
from libc.stdint cimport uint32_t
from pf_math cimport pf_vec3_t, pf_quat_t, pf_status_t

cdef extern from "pf_fusion.h" nogil:
    ctypedef struct pf_fusion_params_t:
        float dt_s
        float alpha
        float inclination_rad
    ctypedef struct pf_fusion_ref_t:
        float dy
        float dz
        float ey
        float ez
    ctypedef struct pf_fusion_t:
        pf_quat_t q
        float half_dt_s
        float alpha
        pf_fusion_ref_t ref
        uint32_t flags
    enum:
        PF_FUSION_FLAG_TILT
        PF_FUSION_FLAG_HEADING
        PF_FUSION_FLAG_REF
    pf_status_t pf_fusion_init(pf_fusion_t *f, const pf_fusion_params_t *params)
    pf_status_t pf_fusion_update(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag)
    pf_status_t pf_fusion_update_imu(pf_fusion_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc)
    pf_quat_t pf_fusion_quat(const pf_fusion_t *f)
    pf_status_t pf_fusion_set_quat(pf_fusion_t *f, pf_quat_t q)
    pf_quat_t pf_fusion_gyro_step(pf_quat_t q, pf_vec3_t gyr_rad_s, float half_dt_s)
    pf_fusion_ref_t pf_fusion_ref_from_dip(float sin_i, float cos_i)
    pf_status_t pf_fusion_accmag(pf_vec3_t acc, pf_vec3_t mag, const pf_fusion_ref_t *ref, pf_quat_t *q_out)
    pf_status_t pf_fusion_acc_tilt(pf_vec3_t acc, pf_quat_t *q_out)
    pf_quat_t pf_fusion_interp(pf_quat_t q_gyr, pf_quat_t q_am, float alpha)

cdef extern from "pf_euler.h" nogil:
    ctypedef struct pf_euler_t:
        float roll_rad
        float pitch_rad
        float yaw_rad
    float PF_ATAN2F_MAX_ERR_RAD
    float pf_atan2f(float y, float x)
    pf_euler_t pf_euler_from_quat(pf_quat_t q)
    float pf_euler_heading(pf_quat_t q)
