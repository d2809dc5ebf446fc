# distutils: sources = csrc/pf_calib.c csrc/pf_linalg.c
# cython: language_level=3
"""Low-level wrapper of csrc/pf_calib.c.

Arguments are already validated, float32 / int16 and C-contiguous: the
public API in ``pyfusion.calib`` does that and is what users call. Batch
loops run with the GIL released and call exactly the per-sample C functions
the firmware calls, in the same order, so a batch fit here is the streaming
fit on the device.
"""
from libc.stdint cimport uint32_t, int8_t, int16_t
from pf_math cimport *
from pf_calib cimport *

STATUS_CODES = {
    "OK": PF_OK,
    "E_CALIB_PARAM": PF_E_CALIB_PARAM,
    "E_CALIB_SAMPLE": PF_E_CALIB_SAMPLE,
    "E_CALIB_OVERFLOW": PF_E_CALIB_OVERFLOW,
    "E_CALIB_FULL": PF_E_CALIB_FULL,
    "E_CALIB_FEW": PF_E_CALIB_FEW,
    "E_CALIB_MOTION": PF_E_CALIB_MOTION,
    "E_CALIB_SINGULAR": PF_E_CALIB_SINGULAR,
    "E_CALIB_SHAPE": PF_E_CALIB_SHAPE,
    "E_CALIB_COVERAGE": PF_E_CALIB_COVERAGE,
    "E_CALIB_RESIDUAL": PF_E_CALIB_RESIDUAL,
    "E_CALIB_AXES": PF_E_CALIB_AXES,
    "E_CALIB_SATURATED": PF_E_CALIB_SATURATED,
    "E_CALIB_STUCK": PF_E_CALIB_STUCK,
}
NMOM = PF_CALIB_NMOM
BLOCK = PF_CALIB_BLOCK
GYRO_MAX_SAMPLES = PF_CALIB_GYRO_MAX_SAMPLES
FIT_MAX_SAMPLES = PF_CALIB_FIT_MAX_SAMPLES
GYRO_STATE_SIZE = sizeof(pf_calib_gyro_t)
FIT_STATE_SIZE = sizeof(pf_calib_fit_t)


def gyro_gain(uint32_t fs_sel):
    return pf_calib_gyro_gain(fs_sel)


cdef dict _quality(pf_calib_quality_t q):
    return {"rms_pct": q.rms_pct, "coverage": q.coverage, "mean_dir": q.mean_dir,
            "condition": q.condition, "rms_linear_pct": q.rms_linear_pct, "n": q.n,
            "n_rejected": q.n_rejected, "iterations": q.iterations}


cdef class GyroCore:
    """pf_calib_gyro_t held by value."""
    cdef pf_calib_gyro_t c
    cdef public int init_status

    def __cinit__(self, uint32_t fs_sel, float max_std_dps, uint32_t min_samples):
        cdef pf_calib_gyro_params_t p
        p.fs_sel = fs_sel
        p.max_std_dps = max_std_dps
        p.min_samples = min_samples
        self.init_status = pf_calib_gyro_init(&self.c, &p)

    def add(self, int16_t gx, int16_t gy, int16_t gz):
        return pf_calib_gyro_add(&self.c, gx, gy, gz)

    def add_batch(self, const int16_t[:, ::1] raw, int8_t[::1] status_out):
        cdef Py_ssize_t i
        with nogil:
            for i in range(raw.shape[0]):
                status_out[i] = <int8_t>pf_calib_gyro_add(&self.c, raw[i, 0], raw[i, 1], raw[i, 2])

    def solve(self):
        """(status, dict or None)."""
        cdef pf_calib_gyro_result_t r
        cdef pf_status_t st = pf_calib_gyro_solve(&self.c, &r)
        if st != PF_OK:
            return st, None
        return st, {"bias_lsb": (r.bias_lsb.x, r.bias_lsb.y, r.bias_lsb.z),
                    "gain_rad_s_lsb": r.gain_rad_s_lsb,
                    "std_lsb": (r.std_lsb.x, r.std_lsb.y, r.std_lsb.z), "n": r.n}

    @property
    def n(self):
        return self.c.n

    @property
    def n_saturated(self):
        return self.c.n_saturated

    @property
    def sums(self):
        return ([self.c.sum[k] for k in range(3)], [self.c.sum_sq[k] for k in range(3)])

    def state_bytes(self):
        return bytes((<unsigned char *>&self.c)[:sizeof(pf_calib_gyro_t)])


def gyro_apply(const int16_t[:, ::1] raw, float bx, float by, float bz, float gain,
               float[:, ::1] out):
    cdef pf_calib_gyro_result_t r
    cdef pf_vec3_t v
    cdef Py_ssize_t i
    r.bias_lsb = pf_vec3(bx, by, bz)
    r.gain_rad_s_lsb = gain
    with nogil:
        for i in range(raw.shape[0]):
            v = pf_calib_gyro_apply(&r, raw[i, 0], raw[i, 1], raw[i, 2])
            out[i, 0] = v.x
            out[i, 1] = v.y
            out[i, 2] = v.z


cdef pf_calib_solve_params_t _sp(float field, uint32_t min_samples, float min_coverage,
                                 float max_condition, uint32_t iterations,
                 float max_rms_pct=5.0):
    cdef pf_calib_solve_params_t sp
    sp.field = field
    sp.min_samples = min_samples
    sp.min_coverage = min_coverage
    sp.max_condition = max_condition
    sp.iterations = iterations
    sp.max_rms_pct = max_rms_pct
    return sp


cdef class FitCore:
    """pf_calib_fit_t held by value."""
    cdef pf_calib_fit_t a
    cdef public int init_status

    def __cinit__(self, float cx, float cy, float cz, float radius, float reject):
        cdef pf_calib_fit_params_t p
        p.centre = pf_vec3(cx, cy, cz)
        p.radius = radius
        p.reject = reject
        self.init_status = pf_calib_fit_init(&self.a, &p)

    def add(self, float mx, float my, float mz):
        return pf_calib_fit_add(&self.a, mx, my, mz)

    def add_batch(self, const float[:, ::1] m, int8_t[::1] status_out):
        cdef Py_ssize_t i
        with nogil:
            for i in range(m.shape[0]):
                status_out[i] = <int8_t>pf_calib_fit_add(&self.a, m[i, 0], m[i, 1], m[i, 2])

    def moments(self):
        cdef float mom[35]
        pf_calib_fit_moments(&self.a, mom)
        return [mom[t] for t in range(35)]

    def solve_sphere(self, float field, uint32_t min_samples, float min_coverage,
                     float max_condition, uint32_t iterations,
                 float max_rms_pct=5.0):
        cdef pf_calib_solve_params_t sp = _sp(field, min_samples, min_coverage, max_condition,
                                              iterations, max_rms_pct)
        cdef pf_calib_sphere_t c
        cdef pf_status_t st
        with nogil:
            st = pf_calib_sphere_solve(&self.a, &sp, &c)
        if st != PF_OK:
            return st, None
        return st, {"offset": (c.offset.x, c.offset.y, c.offset.z),
                    "gain": (c.gain.x, c.gain.y, c.gain.z), "quality": _quality(c.quality)}

    def solve_ellipsoid(self, float field, uint32_t min_samples, float min_coverage,
                        float max_condition, uint32_t iterations,
                 float max_rms_pct=5.0):
        cdef pf_calib_solve_params_t sp = _sp(field, min_samples, min_coverage, max_condition,
                                              iterations, max_rms_pct)
        cdef pf_calib_ellipsoid_t c
        cdef pf_status_t st
        with nogil:
            st = pf_calib_ellipsoid_solve(&self.a, &sp, &c)
        if st != PF_OK:
            return st, None
        return st, {"offset": (c.offset.x, c.offset.y, c.offset.z),
                    "w": [[c.w[i][j] for j in range(3)] for i in range(3)],
                    "quality": _quality(c.quality)}

    @property
    def n(self):
        return self.a.n

    @property
    def n_nonfinite(self):
        return self.a.n_nonfinite

    @property
    def n_overflow(self):
        return self.a.n_overflow

    @property
    def centre(self):
        return (self.a.centre.x, self.a.centre.y, self.a.centre.z)

    @property
    def radius(self):
        return self.a.radius

    def state_bytes(self):
        return bytes((<unsigned char *>&self.a)[:sizeof(pf_calib_fit_t)])


def sphere_apply(const float[:, ::1] m, float ox, float oy, float oz, float gx, float gy,
                 float gz, float[:, ::1] out):
    cdef pf_calib_sphere_t c
    cdef pf_vec3_t v
    cdef Py_ssize_t i
    c.offset = pf_vec3(ox, oy, oz)
    c.gain = pf_vec3(gx, gy, gz)
    with nogil:
        for i in range(m.shape[0]):
            v = pf_calib_sphere_apply(&c, pf_vec3(m[i, 0], m[i, 1], m[i, 2]))
            out[i, 0] = v.x
            out[i, 1] = v.y
            out[i, 2] = v.z


def ellipsoid_apply(const float[:, ::1] m, float ox, float oy, float oz,
                    const float[:, ::1] w, float[:, ::1] out):
    cdef pf_calib_ellipsoid_t c
    cdef pf_vec3_t v
    cdef Py_ssize_t i, j
    c.offset = pf_vec3(ox, oy, oz)
    for i in range(3):
        for j in range(3):
            c.w[i][j] = w[i, j]
    with nogil:
        for i in range(m.shape[0]):
            v = pf_calib_ellipsoid_apply(&c, pf_vec3(m[i, 0], m[i, 1], m[i, 2]))
            out[i, 0] = v.x
            out[i, 1] = v.y
            out[i, 2] = v.z


def affine_apply(const float[:, ::1] raw, float bx, float by, float bz,
                 const float[:, ::1] m, float[:, ::1] out):
    """c = M (raw - b) by pf_calib_affine_apply, row by row."""
    cdef pf_calib_affine_t c
    cdef pf_vec3_t v
    cdef Py_ssize_t i, j
    c.b = pf_vec3(bx, by, bz)
    for i in range(3):
        for j in range(3):
            c.m[i][j] = m[i, j]
    with nogil:
        for i in range(raw.shape[0]):
            v = pf_calib_affine_apply(&c, pf_vec3(raw[i, 0], raw[i, 1], raw[i, 2]))
            out[i, 0] = v.x
            out[i, 1] = v.y
            out[i, 2] = v.z


def affine_from(kind, offset, matrix_or_gain):
    """(b, M) of pf_calib_affine_from_<kind> for a gyro result (offset =
    bias_lsb, matrix_or_gain = gain), a sphere (offset, gain) or an
    ellipsoid (offset, W): the C conversion, so the host and the device
    store the same numbers."""
    cdef pf_calib_affine_t a
    cdef pf_calib_gyro_result_t g
    cdef pf_calib_sphere_t sph
    cdef pf_calib_ellipsoid_t ell
    cdef int i, j
    if kind == "gyro":
        g.bias_lsb = pf_vec3(offset[0], offset[1], offset[2])
        g.gain_rad_s_lsb = matrix_or_gain
        pf_calib_affine_from_gyro(&g, &a)
    elif kind == "sphere":
        sph.offset = pf_vec3(offset[0], offset[1], offset[2])
        sph.gain = pf_vec3(matrix_or_gain[0], matrix_or_gain[1], matrix_or_gain[2])
        pf_calib_affine_from_sphere(&sph, &a)
    elif kind == "ellipsoid":
        ell.offset = pf_vec3(offset[0], offset[1], offset[2])
        for i in range(3):
            for j in range(3):
                ell.w[i][j] = matrix_or_gain[i][j]
        pf_calib_affine_from_ellipsoid(&ell, &a)
    else:
        raise ValueError(f"kind must be 'gyro', 'sphere' or 'ellipsoid', not {kind!r}")
    return (a.b.x, a.b.y, a.b.z), [[a.m[i][j] for j in range(3)] for i in range(3)]
