# Mirrors csrc/pf_paper.h.
from libc.stdint cimport uint8_t, int8_t, uint32_t
from pf_math cimport pf_vec3_t, pf_quat_t, pf_status_t

cdef extern from "pf_paper.h" nogil:
    ctypedef struct pf_paper_params_t:
        float alpha
        float inclination_rad
    ctypedef struct pf_paper_ref_t:
        float dy
        float dz
        float ey
        float ez
        float qw
        float qx
    ctypedef struct pf_paper_coef_t:
        float half_dt_s
        float alpha
        float alpha_ratio
    ctypedef struct pf_paper_state_t:
        pf_quat_t q
        pf_paper_ref_t ref
        uint32_t flags
    ctypedef struct pf_paper_t:
        pf_paper_coef_t coef
        pf_paper_state_t state
    pf_status_t pf_paper_init(pf_paper_t *f, float dt_s, const pf_paper_params_t *p)
    pf_status_t pf_paper_update(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc, pf_vec3_t mag)
    pf_status_t pf_paper_update_imu(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc)
    void pf_paper_update_batch(pf_paper_t *f, size_t n, const float *gyr_rad_s,
                               const float *acc, const float *mag, const uint8_t *mag_new,
                               float *q_out, int8_t *status_out)
    pf_status_t pf_paper_fx_update(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                   pf_vec3_t mag)
    pf_status_t pf_paper_update_dt(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                   pf_vec3_t mag, int use_mag, float dt_s)
    pf_status_t pf_paper_fx_update_imu(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc)
    pf_status_t pf_paper_fx_update_dt(pf_paper_t *f, pf_vec3_t gyr_rad_s, pf_vec3_t acc,
                                      pf_vec3_t mag, int use_mag, float dt_s)
    pf_status_t pf_paper_set_quat(pf_paper_t *f, pf_quat_t q)
    pf_quat_t pf_paper_gyro_step(pf_quat_t q, pf_vec3_t gyr_rad_s, float half_dt_s)
    pf_paper_ref_t pf_paper_ref_from_dip(float sin_i, float cos_i)
    pf_status_t pf_paper_accmag(pf_vec3_t acc, pf_vec3_t mag, const pf_paper_ref_t *ref,
                                pf_quat_t *q_out)
    pf_quat_t pf_paper_interp(pf_quat_t q_gyr, pf_quat_t q_am, float alpha)
