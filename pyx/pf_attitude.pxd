# Mirrors csrc/pf_attitude.h.
from libc.stdint cimport uint32_t
from pf_math cimport pf_vec3_t, pf_quat_t, pf_status_t

cdef extern from "pf_attitude.h" nogil:
    enum:
        PF_ATT_TILT
        PF_ATT_HEADING
        PF_ATT_REF
    ctypedef struct pf_mat3_t:
        pf_vec3_t r0
        pf_vec3_t r1
        pf_vec3_t r2
    int pf_att_unit(pf_vec3_t v, pf_vec3_t *u)
    pf_mat3_t pf_att_matrix(pf_quat_t q)
    pf_quat_t pf_att_to_up(pf_vec3_t v)
    pf_status_t pf_att_tilt(pf_vec3_t acc, pf_quat_t *q_out)
    pf_quat_t pf_att_heading(float hx, float hy)
    pf_status_t pf_att_set_quat(pf_quat_t q, pf_quat_t *q_out, uint32_t *flags)
