# Mirrors csrc/pf_calib_imu.h: exactly what it declares.
from libc.stdint cimport uint8_t, uint16_t, uint32_t, int16_t, int32_t, uint64_t
from pf_math cimport pf_vec3_t, pf_status_t
from pf_calib cimport pf_calib_affine_t

cdef extern from "pf_calib_imu.h" nogil:
    enum:
        PF_CALIB_IMU_MAX_POSES
        PF_CALIB_IMU_LAG
        PF_CALIB_IMU_POSE_SAMPLES
    ctypedef struct pf_calib_imu_params_t:
        float dt_s
        uint32_t gyro_fs_sel
        uint32_t accel_fs_sel
        float still_dps
        float still_g
        float settle_s
        float min_pose_s
        int32_t mag_reject
    ctypedef struct pf_calib_imu_pose_t:
        float acc[3]
        float mag[3]
        float gyro_std
        uint16_t n
        uint16_t n_mag
    ctypedef struct pf_calib_imu_motion_t:
        float q[4]
        float j_scale
        int16_t j[27]
        uint8_t saturated
    # Array sizes as the header's defaults (PF_CALIB_IMU_LAG 8, PF_CALIB_IMU_MAX_POSES 15);
    # Cython takes sizeof from the C compiler.
    ctypedef struct pf_calib_imu_t:
        float dt_s
        float gain_rad_s_lsb
        float still_lsb
        float still_acc_lsb
        uint32_t settle_n
        uint32_t min_pose_n
        int32_t mag_reject
        float ref[3]
        float acc_ew[3]
        uint16_t still_run
        uint16_t hold_run
        int16_t ring[8][9]
        uint8_t ring_mag
        uint8_t ring_n
        uint8_t ring_head
        uint8_t flags
        uint64_t ps_g2[3]
        int32_t ps_g[3]
        int32_t ps_a[3]
        int32_t ps_m[3]
        uint32_t ps_n
        uint32_t ps_nm
        float mq[4]
        float mj[27]
        float ms1[9]
        float mb[3]
        uint32_t mn
        float axes[6]
        float bias_sum[3]
        uint32_t bias_n
        uint32_t n_pose
        uint16_t n_short
        uint16_t n_over
        uint16_t n_unsteady
        uint16_t n_split
        pf_calib_imu_pose_t pose[15]
        pf_calib_imu_motion_t motion[14]
    ctypedef struct pf_calib_imu_solve_params_t:
        float acc_field
        uint32_t min_poses
        float max_std_dps
        float min_axis_coverage
        float max_condition
        uint32_t iterations
        float mag_weight
        float max_rms_deg
    ctypedef struct pf_calib_imu_quality_t:
        float rms_deg
        float rms_before_deg
        float mag_rms_deg
        float acc_rms_pct
        float axis_coverage
        float pose_coverage
        float condition
        float max_pose_std_dps
        float mag_rotation_deg
        uint32_t n_poses
        uint32_t n_motions
        uint32_t n_moving
        uint32_t n_unsteady
        uint32_t n_split
        uint32_t n_saturated
        uint32_t iterations
    ctypedef struct pf_calib_imu_result_t:
        pf_calib_affine_t gyro
        pf_calib_affine_t acc
        pf_calib_affine_t mag
        pf_calib_imu_quality_t quality
    pf_status_t pf_calib_imu_init(pf_calib_imu_t *c, const pf_calib_imu_params_t *params)
    pf_status_t pf_calib_imu_add(pf_calib_imu_t *c, const int16_t *gyr, const int16_t *acc,
                                 const int16_t *mag)
    pf_status_t pf_calib_imu_solve(const pf_calib_imu_t *c, const pf_calib_affine_t *mag,
                                   const pf_calib_imu_solve_params_t *sp,
                                   pf_calib_imu_result_t *out)
    int pf_calib_imu_pose(const pf_calib_imu_t *c, uint32_t i, pf_calib_imu_pose_t *out)
    int pf_calib_imu_motion(const pf_calib_imu_t *c, uint32_t k, pf_calib_imu_motion_t *out)
