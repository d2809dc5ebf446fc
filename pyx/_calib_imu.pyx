# distutils: sources = csrc/pf_calib_imu.c csrc/pf_calib.c csrc/pf_linalg.c
# cython: language_level=3
"""Low-level wrapper of csrc/pf_calib_imu.c.

Arguments are already validated, int16 / float32 and C-contiguous: the
public API in ``pyfusion.calib_imu`` does that and is what users call. The
batch loop runs with the GIL released and calls exactly the per-sample C
function the firmware calls, in the same order, so a batch fit here is the
streaming fit on the device.
"""
from libc.stdint cimport uint8_t, uint32_t, int8_t, int16_t, int32_t
from pf_math cimport *
from pf_calib cimport pf_calib_affine_t
from pf_calib_imu cimport *

MAX_POSES = PF_CALIB_IMU_MAX_POSES
LAG = PF_CALIB_IMU_LAG
POSE_SAMPLES = PF_CALIB_IMU_POSE_SAMPLES
STATE_SIZE = sizeof(pf_calib_imu_t)
POSE_SIZE = sizeof(pf_calib_imu_pose_t)
MOTION_SIZE = sizeof(pf_calib_imu_motion_t)


cdef dict _affine(pf_calib_affine_t a):
    return {"b": (a.b.x, a.b.y, a.b.z), "m": [[a.m[i][j] for j in range(3)] for i in range(3)]}


cdef dict _quality(pf_calib_imu_quality_t q):
    return {"rms_deg": q.rms_deg, "rms_before_deg": q.rms_before_deg,
            "mag_rms_deg": q.mag_rms_deg, "acc_rms_pct": q.acc_rms_pct,
            "axis_coverage": q.axis_coverage, "pose_coverage": q.pose_coverage,
            "condition": q.condition, "max_pose_std_dps": q.max_pose_std_dps,
            "mag_rotation_deg": q.mag_rotation_deg, "n_poses": q.n_poses,
            "n_motions": q.n_motions, "n_moving": q.n_moving, "n_unsteady": q.n_unsteady, "n_split": q.n_split,
            "n_saturated": q.n_saturated, "iterations": q.iterations}


cdef class ImuCore:
    """pf_calib_imu_t held by value."""
    cdef pf_calib_imu_t c
    cdef public int init_status

    def __cinit__(self, float dt_s, uint32_t gyro_fs_sel, uint32_t accel_fs_sel,
                  float still_dps, float still_g, float settle_s, float min_pose_s,
                  int32_t mag_reject):
        cdef pf_calib_imu_params_t p
        p.dt_s = dt_s
        p.gyro_fs_sel = gyro_fs_sel
        p.accel_fs_sel = accel_fs_sel
        p.still_dps = still_dps
        p.still_g = still_g
        p.settle_s = settle_s
        p.min_pose_s = min_pose_s
        p.mag_reject = mag_reject
        self.init_status = pf_calib_imu_init(&self.c, &p)

    def add_batch(self, const int16_t[:, ::1] gyr, const int16_t[:, ::1] acc,
                  const int16_t[:, ::1] mag, const uint8_t[::1] mag_new, int8_t[::1] status_out):
        """One pf_calib_imu_add per row; mag row i is passed when mag_new[i]."""
        cdef Py_ssize_t i
        with nogil:
            for i in range(gyr.shape[0]):
                status_out[i] = <int8_t>pf_calib_imu_add(
                    &self.c, &gyr[i, 0], &acc[i, 0], &mag[i, 0] if mag_new[i] else NULL)

    def solve(self, mag_b, mag_m, float acc_field, uint32_t min_poses, float max_std_dps,
              float min_axis_coverage, float max_condition, uint32_t iterations,
              float mag_weight, float max_rms_deg):
        """(status, dict of the three affine maps or None, quality dict);
        mag_b, mag_m: the magnetometer's affine calibration, or None."""
        cdef pf_calib_imu_solve_params_t sp
        cdef pf_calib_affine_t ma
        cdef const pf_calib_affine_t *mp = NULL
        cdef pf_calib_imu_result_t r
        cdef pf_status_t st
        cdef int i, j
        sp.acc_field = acc_field
        sp.min_poses = min_poses
        sp.max_std_dps = max_std_dps
        sp.min_axis_coverage = min_axis_coverage
        sp.max_condition = max_condition
        sp.iterations = iterations
        sp.mag_weight = mag_weight
        sp.max_rms_deg = max_rms_deg
        if mag_b is not None:
            ma.b = pf_vec3(mag_b[0], mag_b[1], mag_b[2])
            for i in range(3):
                for j in range(3):
                    ma.m[i][j] = mag_m[i][j]
            mp = &ma
        with nogil:
            st = pf_calib_imu_solve(&self.c, mp, &sp, &r)
        q = _quality(r.quality)
        if st != PF_OK:
            return st, None, q
        out = {"gyro": _affine(r.gyro), "acc": _affine(r.acc)}
        if mp != NULL:
            out["mag"] = _affine(r.mag)
        return st, out, q

    def poses(self):
        """The poses as the solve sees them (the open one if it counts)."""
        cdef pf_calib_imu_pose_t p
        cdef uint32_t i = 0
        out = []
        while pf_calib_imu_pose(&self.c, i, &p):
            out.append({"acc": (p.acc[0], p.acc[1], p.acc[2]),
                        "mag": (p.mag[0], p.mag[1], p.mag[2]), "gyro_std": p.gyro_std,
                        "n": p.n, "n_mag": p.n_mag})
            i += 1
        return out

    def motions(self):
        """The motions between consecutive poses as the solve sees them."""
        cdef pf_calib_imu_motion_t m
        cdef uint32_t k = 0
        out = []
        while pf_calib_imu_motion(&self.c, k, &m):
            out.append({"q": (m.q[0], m.q[1], m.q[2], m.q[3]), "j_scale": m.j_scale,
                        "j": [m.j[t] for t in range(27)], "saturated": m.saturated})
            k += 1
        return out

    @property
    def n_pose(self):
        return self.c.n_pose

    @property
    def n_short(self):
        return self.c.n_short

    @property
    def n_over(self):
        return self.c.n_over

    @property
    def n_unsteady(self):
        return self.c.n_unsteady

    @property
    def n_split(self):
        return self.c.n_split

    @property
    def gain_rad_s_lsb(self):
        return self.c.gain_rad_s_lsb

    def state_bytes(self):
        return bytes((<unsigned char *>&self.c)[:sizeof(pf_calib_imu_t)])
