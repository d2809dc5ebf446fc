# distutils: sources = csrc/pf_fusion.c csrc/pf_paper.c csrc/pf_robust.c csrc/pf_robust_tick.c csrc/pf_attitude.c csrc/pf_euler.c
# cython: language_level=3
"""Low-level wrapper of the fusion API (csrc/pf_fusion.h) with both modes
(csrc/pf_paper.h, csrc/pf_robust.h) and the Euler conversion (csrc/pf_euler.h).

Arguments here are already validated, float32 and C-contiguous: the public
API in ``pyfusion.fusion`` and ``pyfusion.euler`` does that and is what users
call. Every loop runs with the GIL released.
"""
from libc.stdint cimport uint32_t, int8_t, uint8_t
from libc.string cimport memcpy
from cpython.pythread cimport (PyThread_type_lock, PyThread_allocate_lock, PyThread_free_lock,
                               PyThread_acquire_lock, PyThread_release_lock, WAIT_LOCK,
                               NOWAIT_LOCK)
import copy
import zlib

from pf_math cimport *
from pf_attitude cimport *
from pf_paper cimport *
from pf_robust cimport *
from pf_fusion cimport *

STATUS_CODES = {
    "OK": PF_OK,
    "E_PARAM": PF_E_PARAM,
    "E_GYR": PF_E_GYR,
    "E_ACC": PF_E_ACC,
    "E_MAG": PF_E_MAG,
    "E_SLOW": PF_E_SLOW,
    "E_MAG_PARALLEL": PF_E_MAG_PARALLEL,
}
FLAG_TILT = PF_FUSION_FLAG_TILT
FLAG_HEADING = PF_FUSION_FLAG_HEADING
FLAG_REF = PF_FUSION_FLAG_REF
FLAG_REST = PF_FUSION_FLAG_REST
FLAG_ACC_DIST = PF_FUSION_FLAG_ACC_DIST
FLAG_MAG_DIST = PF_FUSION_FLAG_MAG_DIST
FLAG_GYR_SAT = PF_FUSION_FLAG_GYR_SAT
FLAG_NO_BIAS = PF_FUSION_FLAG_NO_BIAS
MODE_PAPER = PF_FUSION_MODE_PAPER
MODE_ROBUST = PF_FUSION_MODE_ROBUST

cdef extern from "pf_config.h":
    int PF_ROBUST_SLOW
    int PF_FIXED

ROBUST_SLOW = PF_ROBUST_SLOW
FIXED_BUILD = PF_FIXED


cdef extern from *:
    """
    static pf_fusion_params_t pf_pyx_default_params(void)
    {
        pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
        return p;
    }
    """
    pf_fusion_params_t pf_pyx_default_params() nogil

# PF_FUSION_PARAMS_DEFAULT as a nested dict {field: value, "paper": {...},
# "robust": {...}} (Cython converts structs).
DEFAULT_PARAMS = pf_pyx_default_params()
# The robust mode's tuning fields, in header order.
ROBUST_PARAMS = tuple(DEFAULT_PARAMS["robust"])
ATAN2F_MAX_ERR_RAD = PF_ATAN2F_MAX_ERR_RAD
STATE_SIZE = sizeof(pf_fusion_t)
# Each mode's own filter type (what a firmware with one mode compiled in
# holds inside pf_fusion_t), and the robust mode's coefficients and state.
PAPER_SIZE = sizeof(pf_paper_t)
ROBUST_SIZE = sizeof(pf_robust_t)
ROBUST_COEF_SIZE = sizeof(pf_robust_coef_t)
ROBUST_STATE_SIZE = sizeof(pf_robust_state_t)


cdef inline pf_vec3_t _v(const float[:, ::1] a, Py_ssize_t i) noexcept nogil:
    return pf_vec3(a[i, 0], a[i, 1], a[i, 2])


cdef inline pf_quat_t _q(const float[:, ::1] a, Py_ssize_t i) noexcept nogil:
    return pf_quat(a[i, 0], a[i, 1], a[i, 2], a[i, 3])


cdef inline void _put(float[:, ::1] out, Py_ssize_t i, pf_quat_t q) noexcept nogil:
    out[i, 0] = q.w
    out[i, 1] = q.x
    out[i, 2] = q.y
    out[i, 3] = q.z


cdef int _rows(str name, Py_ssize_t n, Py_ssize_t rows, Py_ssize_t cols,
               Py_ssize_t want) except -1:
    """An array of rows x cols where the batch needs n rows (and want
    columns; want 0: a 1-D array): the C loops read and write n rows of
    each array through bare pointers."""
    if rows != n or (want != 0 and cols != want):
        raise ValueError(f"{name}: every array needs gyr's {n} rows (and 3 columns, 4 for "
                         f"q_out), got {rows} x {cols}" if want else
                         f"{name}: every array needs gyr's {n} rows, got {rows}")
    return 0


cdef int _check_rows(str name, const Py_ssize_t *gyr, const Py_ssize_t *acc,
                     const Py_ssize_t *mag, const Py_ssize_t *use_mag, const Py_ssize_t *q_out,
                     const Py_ssize_t *status_out, const Py_ssize_t *dt_s) except -1:
    """The batches' common arrays, given by their shapes (NULL: not given),
    checked by _rows."""
    cdef Py_ssize_t n = gyr[0]
    _rows(name, n, n, gyr[1], 3)
    _rows(name, n, acc[0], acc[1], 3)
    _rows(name, n, q_out[0], q_out[1], 4)
    _rows(name, n, status_out[0], 0, 0)
    if mag != NULL:
        _rows(name, n, mag[0], mag[1], 3)
    if use_mag != NULL:
        _rows(name, n, use_mag[0], 0, 0)
    if dt_s != NULL:
        _rows(name, n, dt_s[0], 0, 0)
    return 0


cdef inline void _optional(const float[:, ::1] mag, const uint8_t[::1] use_mag,
                           const float[::1] dt_s, const float **m, const uint8_t **u,
                           const float **d) noexcept:
    """The batch functions' optional inputs as pointers, NULL when absent
    (use_mag only with mag; n >= 1 rows)."""
    m[0] = NULL
    u[0] = NULL
    d[0] = NULL
    if mag is not None:
        m[0] = &mag[0, 0]
        if use_mag is not None:
            u[0] = &use_mag[0]
    if dt_s is not None:
        d[0] = &dt_s[0]


cdef class FusionCore:
    """pf_fusion_t held by value, with a lock of its own.

    Every method that reads or changes the C state holds the lock, so
    concurrent calls on one object run one after another (the batch loops
    run without the GIL, which alone would let two threads interleave on the
    same struct); separate objects still run in parallel. A call waiting for
    the lock releases the GIL while it waits."""
    cdef pf_fusion_t f
    cdef pf_fusion_params_t p
    cdef PyThread_type_lock lock
    cdef public int init_status
    cdef object args

    def __cinit__(self, float dt_s, float alpha, float inclination_rad, mode=None, **robust):
        """mode: MODE_PAPER / MODE_ROBUST (None: PF_FUSION_PARAMS_DEFAULT's);
        robust: any of ROBUST_PARAMS (others keep their defaults)."""
        self.lock = PyThread_allocate_lock()
        if self.lock == NULL:
            raise MemoryError("FusionCore: no lock")
        d = copy.deepcopy(DEFAULT_PARAMS)
        for k in robust:
            if k not in ROBUST_PARAMS:
                raise TypeError(f"FusionCore: unknown parameter {k!r}")
        d["robust"].update(robust)
        d["dt_s"] = dt_s
        d["paper"]["alpha"] = alpha
        d["paper"]["inclination_rad"] = inclination_rad
        if mode is not None:
            d["mode"] = mode
        self.p = d
        self.args = (dt_s, alpha, inclination_rad, mode, dict(robust))
        self.init_status = pf_fusion_init(&self.f, &self.p)

    def __dealloc__(self):
        if self.lock != NULL:
            PyThread_free_lock(self.lock)

    cdef inline void _lock(self):
        # Uncontended: one non-blocking attempt, GIL held. Contended: wait
        # without the GIL (the holder may be a nogil batch in another thread).
        if not PyThread_acquire_lock(self.lock, NOWAIT_LOCK):
            with nogil:
                PyThread_acquire_lock(self.lock, WAIT_LOCK)

    cdef inline void _unlock(self) noexcept nogil:
        PyThread_release_lock(self.lock)

    # ---- copies and pickling ----------------------------------------------

    def reinit(self):
        """Back to the state pf_fusion_init gives, with the same parameters."""
        self._lock()
        self.init_status = pf_fusion_init(&self.f, &self.p)
        self._unlock()

    def _used_size(self):
        return (<size_t>(<char *>&self.f.m - <char *>&self.f)
                + (sizeof(pf_robust_t) if self.f.mode == PF_FUSION_MODE_ROBUST
                   else sizeof(pf_paper_t)))

    def state_bytes(self):
        """The bytes of pf_fusion_t that the selected mode uses: the mode
        word and that mode's filter struct (coefficients and state)."""
        self._lock()
        try:
            return bytes((<unsigned char *>&self.f)[:self._used_size()])
        finally:
            self._unlock()

    def set_state_bytes(self, const unsigned char[::1] b):
        """Writes back what state_bytes returned (same mode, same build
        layout; check STATE_LAYOUT before calling with stored bytes)."""
        cdef size_t n = self._used_size()
        cdef uint32_t mode
        if <size_t>b.shape[0] != n:
            raise ValueError(f"state: {b.shape[0]} bytes, this mode's state has {n}")
        memcpy(&mode, &b[0], sizeof(uint32_t))
        if mode != self.f.mode:
            raise ValueError(f"state: mode word {mode}, this filter's mode is {self.f.mode}")
        self._lock()
        memcpy(<void *>&self.f, &b[0], n)
        self._unlock()

    def copy(self):
        """An independent core with the same parameters and state."""
        dt, al, inc, mode, robust = self.args
        c = type(self)(dt, al, inc, mode, **robust)
        c.set_state_bytes(self.state_bytes())
        return c

    def __copy__(self):
        return self.copy()

    def __deepcopy__(self, memo):
        return self.copy()

    def __reduce__(self):
        return (_core_from_state, (type(self), self.args, STATE_FORMAT, STATE_LAYOUT,
                                   self.state_bytes()))

    # ---- updates ----------------------------------------------------------

    def update(self, float gx, float gy, float gz, float ax, float ay, float az,
               float mx, float my, float mz):
        cdef pf_status_t st
        self._lock()
        st = pf_fusion_update(&self.f, pf_vec3(gx, gy, gz), pf_vec3(ax, ay, az),
                              pf_vec3(mx, my, mz))
        self._unlock()
        return st

    def update_imu(self, float gx, float gy, float gz, float ax, float ay, float az):
        cdef pf_status_t st
        self._lock()
        st = pf_fusion_update_imu(&self.f, pf_vec3(gx, gy, gz), pf_vec3(ax, ay, az))
        self._unlock()
        return st

    def update_dt(self, float gx, float gy, float gz, float ax, float ay, float az,
                  float mx, float my, float mz, float dt_s):
        cdef pf_status_t st
        self._lock()
        st = pf_fusion_update_dt(&self.f, pf_vec3(gx, gy, gz), pf_vec3(ax, ay, az),
                                 pf_vec3(mx, my, mz), dt_s)
        self._unlock()
        return st

    def update_imu_dt(self, float gx, float gy, float gz, float ax, float ay, float az,
                      float dt_s):
        cdef pf_status_t st
        self._lock()
        st = pf_fusion_update_imu_dt(&self.f, pf_vec3(gx, gy, gz), pf_vec3(ax, ay, az), dt_s)
        self._unlock()
        return st

    def update_batch(self, const float[:, ::1] gyr, const float[:, ::1] acc,
                     const float[:, ::1] mag, const uint8_t[::1] use_mag,
                     float[:, ::1] q_out, int8_t[::1] status_out, const float[::1] dt_s=None):
        """pf_fusion_update_batch (dt_s None) or pf_fusion_update_batch_dt;
        mag and use_mag may be None (6-axis steps throughout). Every array
        must have gyr's row count (ValueError otherwise)."""
        cdef size_t n = <size_t>gyr.shape[0]
        cdef const float *m
        cdef const uint8_t *u
        cdef const float *d
        _check_rows("update_batch", gyr.shape, acc.shape, mag.shape if mag is not None else NULL,
                    use_mag.shape if use_mag is not None else NULL, q_out.shape, status_out.shape,
                    dt_s.shape if dt_s is not None else NULL)
        if n == 0:
            return
        _optional(mag, use_mag, dt_s, &m, &u, &d)
        with nogil:
            PyThread_acquire_lock(self.lock, WAIT_LOCK)
            if d == NULL:
                pf_fusion_update_batch(&self.f, n, &gyr[0, 0], &acc[0, 0], m, u, &q_out[0, 0],
                                       &status_out[0])
            else:
                pf_fusion_update_batch_dt(&self.f, n, &gyr[0, 0], &acc[0, 0], m, u, d,
                                          &q_out[0, 0], &status_out[0])
            PyThread_release_lock(self.lock)

    def update_batch_ex(self, const float[:, ::1] gyr, const float[:, ::1] acc,
                        const float[:, ::1] mag, const uint8_t[::1] use_mag,
                        float[:, ::1] q_out, int8_t[::1] status_out, uint32_t[::1] flags_out,
                        float[:, ::1] bias_out, float[:, ::1] lin_acc_out,
                        const float[::1] dt_s=None):
        """update_batch with the per-sample flags, bias estimate and
        earth-frame linear acceleration (pf_fusion_update_batch_ex); mag,
        use_mag and dt_s may be None (6-axis steps throughout; the init's
        period). Every array must have gyr's row count (ValueError
        otherwise: the C loop reads and writes n rows of each)."""
        cdef size_t n = <size_t>gyr.shape[0]
        cdef const float *m
        cdef const uint8_t *u
        cdef const float *d
        _check_rows("update_batch_ex", gyr.shape, acc.shape, mag.shape if mag is not None else NULL,
                    use_mag.shape if use_mag is not None else NULL, q_out.shape, status_out.shape,
                    dt_s.shape if dt_s is not None else NULL)
        _rows("update_batch_ex", gyr.shape[0], flags_out.shape[0], 0, 0)
        _rows("update_batch_ex", gyr.shape[0], bias_out.shape[0], bias_out.shape[1], 3)
        _rows("update_batch_ex", gyr.shape[0], lin_acc_out.shape[0], lin_acc_out.shape[1], 3)
        if n == 0:
            return
        _optional(mag, use_mag, dt_s, &m, &u, &d)
        with nogil:
            PyThread_acquire_lock(self.lock, WAIT_LOCK)
            pf_fusion_update_batch_ex(&self.f, n, &gyr[0, 0], &acc[0, 0], m, u, d, &q_out[0, 0],
                                      &status_out[0], &flags_out[0], &bias_out[0, 0],
                                      &lin_acc_out[0, 0])
            PyThread_release_lock(self.lock)

    def update_batch_f64(self, const double[:, ::1] gyr, const double[:, ::1] acc,
                         const double[:, ::1] mag, const uint8_t[::1] use_mag,
                         double[:, ::1] q_out, int8_t[::1] status_out,
                         const double[::1] dt_s=None):
        """update_batch for float64 arrays (mag, use_mag and dt_s may be
        None): rows are rounded to float32 in blocks of 256 on the stack, the
        C batch runs on each block, and the quaternions are written out as
        float64 directly, so no full-size temporaries are made. The C cast
        rounds to nearest exactly as numpy's float32 conversion does, and
        the C batch gives per-sample results whatever the blocking, so the
        output equals update_batch's bit for bit."""
        cdef float g[768]
        cdef float a[768]
        cdef float m[768]
        cdef float d[256]
        cdef float q[1024]
        cdef size_t n = <size_t>gyr.shape[0]
        cdef size_t i0 = 0, bs, k, j
        cdef bint have_mag = mag is not None
        cdef bint have_dt = dt_s is not None
        cdef bint have_use = use_mag is not None
        cdef const uint8_t *u
        cdef const float *mp = m if have_mag else NULL
        _check_rows("update_batch_f64", gyr.shape, acc.shape, mag.shape if mag is not None else NULL,
                    use_mag.shape if use_mag is not None else NULL, q_out.shape, status_out.shape,
                    dt_s.shape if dt_s is not None else NULL)
        if n == 0:
            return
        with nogil:
            PyThread_acquire_lock(self.lock, WAIT_LOCK)
            while i0 < n:
                bs = n - i0
                if bs > 256:
                    bs = 256
                for k in range(bs):
                    for j in range(3):
                        g[3 * k + j] = <float>gyr[i0 + k, j]
                        a[3 * k + j] = <float>acc[i0 + k, j]
                u = NULL
                if have_mag:
                    for k in range(bs):
                        for j in range(3):
                            m[3 * k + j] = <float>mag[i0 + k, j]
                    if have_use:
                        u = &use_mag[i0]
                if have_dt:
                    for k in range(bs):
                        d[k] = <float>dt_s[i0 + k]
                    pf_fusion_update_batch_dt(&self.f, bs, g, a, mp, u, d, q, &status_out[i0])
                else:
                    pf_fusion_update_batch(&self.f, bs, g, a, mp, u, q, &status_out[i0])
                for k in range(bs):
                    for j in range(4):
                        q_out[i0 + k, j] = q[4 * k + j]
                i0 += bs
            PyThread_release_lock(self.lock)

    def update_imu_batch(self, const float[:, ::1] gyr, const float[:, ::1] acc,
                         float[:, ::1] q_out, int8_t[::1] status_out):
        self.update_batch(gyr, acc, None, None, q_out, status_out)

    def update_batch_diag(self, const float[:, ::1] gyr, const float[:, ::1] acc,
                          const float[:, ::1] mag, const uint8_t[::1] use_mag,
                          float[:, ::1] q_out, int8_t[::1] status_out,
                          float[:, ::1] bias_out, uint32_t[::1] flags_out):
        """update_batch, also recording the bias estimate and the flags
        (FLAG_REST, FLAG_ACC_DIST, FLAG_MAG_DIST, ...) after each sample."""
        cdef Py_ssize_t i, n = gyr.shape[0]
        cdef pf_status_t st
        cdef pf_vec3_t b
        _check_rows("update_batch_diag", gyr.shape, acc.shape, mag.shape if mag is not None else NULL,
                    use_mag.shape if use_mag is not None else NULL, q_out.shape, status_out.shape,
                    NULL)
        _rows("update_batch_diag", n, bias_out.shape[0], bias_out.shape[1], 3)
        _rows("update_batch_diag", n, flags_out.shape[0], 0, 0)
        if n > 0 and (mag is None or use_mag is None):
            raise ValueError("update_batch_diag: needs mag and use_mag")
        with nogil:
            PyThread_acquire_lock(self.lock, WAIT_LOCK)
            for i in range(n):
                if use_mag[i]:
                    st = pf_fusion_update(&self.f, _v(gyr, i), _v(acc, i), _v(mag, i))
                else:
                    st = pf_fusion_update_imu(&self.f, _v(gyr, i), _v(acc, i))
                status_out[i] = <int8_t>st
                _put(q_out, i, pf_fusion_quat(&self.f))
                b = pf_fusion_bias(&self.f)
                bias_out[i, 0] = b.x
                bias_out[i, 1] = b.y
                bias_out[i, 2] = b.z
                flags_out[i] = pf_fusion_flags(&self.f)
            PyThread_release_lock(self.lock)

    # ---- state --------------------------------------------------------------

    def quat(self):
        """The attitude reported (pf_fusion_quat: the robust mode's predicted
        ahead by the gyro's delay)."""
        cdef pf_quat_t q
        self._lock()
        q = pf_fusion_quat(&self.f)
        self._unlock()
        return (q.w, q.x, q.y, q.z)

    def quat_state(self):
        """The filter state's attitude (pf_fusion_quat_state), not predicted."""
        cdef pf_quat_t q
        self._lock()
        q = pf_fusion_quat_state(&self.f)
        self._unlock()
        return (q.w, q.x, q.y, q.z)

    @property
    def mode(self):
        return self.f.mode

    @property
    def bias(self):
        """Gyro bias estimate (rad/s, body frame); zeros in the paper mode."""
        cdef pf_vec3_t b
        self._lock()
        b = pf_fusion_bias(&self.f)
        self._unlock()
        return (b.x, b.y, b.z)

    @property
    def flags(self):
        cdef uint32_t fl
        self._lock()
        fl = pf_fusion_flags(&self.f)
        self._unlock()
        return fl

    @property
    def rest(self):
        return bool(self.flags & PF_FUSION_FLAG_REST)

    @property
    def acc_disturbed(self):
        return bool(self.flags & PF_FUSION_FLAG_ACC_DIST)

    @property
    def mag_disturbed(self):
        return bool(self.flags & PF_FUSION_FLAG_MAG_DIST)

    def _robust(self):
        if self.f.mode != PF_FUSION_MODE_ROBUST:
            raise AttributeError("not the robust mode")

    def _paper(self):
        if self.f.mode != PF_FUSION_MODE_PAPER:
            raise AttributeError("not the paper mode")

    @property
    def robust_coef(self):
        """pf_robust_coef_t as a dict (robust mode only)."""
        self._robust()
        self._lock()
        try:
            return self.f.m.robust.coef
        finally:
            self._unlock()

    @property
    def robust_state(self):
        """pf_robust_state_t as a dict (robust mode only)."""
        self._robust()
        self._lock()
        try:
            return self.f.m.robust.state
        finally:
            self._unlock()

    @property
    def paper_coef(self):
        """pf_paper_coef_t as a dict (paper mode only)."""
        self._paper()
        self._lock()
        try:
            return self.f.m.paper.coef
        finally:
            self._unlock()

    @property
    def paper_state(self):
        """pf_paper_state_t as a dict (paper mode only)."""
        self._paper()
        self._lock()
        try:
            return self.f.m.paper.state
        finally:
            self._unlock()

    def set_quat(self, float w, float x, float y, float z):
        cdef pf_status_t st
        self._lock()
        st = pf_fusion_set_quat(&self.f, pf_quat(w, x, y, z))
        self._unlock()
        return st

    @property
    def ref(self):
        """The paper mode's reference triad (dy, dz, ey, ez)."""
        cdef pf_paper_ref_t r
        self._paper()
        self._lock()
        r = self.f.m.paper.state.ref
        self._unlock()
        return (r.dy, r.dz, r.ey, r.ez)

    @property
    def half_dt_s(self):
        if self.f.mode == PF_FUSION_MODE_ROBUST:
            return self.f.m.robust.coef.half_dt_s
        return self.f.m.paper.coef.half_dt_s

    @property
    def alpha(self):
        self._paper()
        return self.f.m.paper.coef.alpha


def _core_from_state(cls, args, fmt, layout, state):
    """Unpickles a FusionCore (its __reduce__)."""
    check_state(fmt, layout)
    dt, al, inc, mode, robust = args
    c = cls(dt, al, inc, mode, **robust)
    c.set_state_bytes(state)
    return c


def _layout_names():
    """Field names, in order, of each mode's coefficients and state, with the
    struct sizes and the build: what a stored state's bytes depend on."""
    r = FusionCore(0.005, 0.01, float("nan"), mode=MODE_ROBUST)
    p = FusionCore(0.005, 0.01, float("nan"), mode=MODE_PAPER)
    return repr((STATE_SIZE, PAPER_SIZE, ROBUST_SIZE, ROBUST_SLOW, FIXED_BUILD,
                 list(r.robust_coef), list(r.robust_state), list(p.paper_coef),
                 list(p.paper_state)))


# The version of the stored-state format (what __reduce__ writes), and a
# checksum of the layout it was written with: a state is only restored into
# a build whose structs are the same, field for field.
STATE_FORMAT = 1
STATE_LAYOUT = zlib.crc32(_layout_names().encode())


def check_state(fmt, layout):
    """Raises ValueError unless a stored state (format fmt, layout checksum)
    can be restored into this build."""
    if fmt != STATE_FORMAT:
        raise ValueError(f"stored filter state: format {fmt!r}, this pyfusion reads "
                         f"format {STATE_FORMAT}")
    if layout != STATE_LAYOUT:
        raise ValueError(f"stored filter state: written by a build whose state layout "
                         f"(checksum {layout!r}) differs from this one's ({STATE_LAYOUT}); "
                         "rebuild the filter from its parameters instead")


# ---- the equations one by one, over arrays ---------------------------------

def gyro_step(const float[:, ::1] q, const float[:, ::1] gyr, float half_dt_s,
              float[:, ::1] out):
    cdef Py_ssize_t i
    with nogil:
        for i in range(q.shape[0]):
            _put(out, i, pf_paper_gyro_step(_q(q, i), _v(gyr, i), half_dt_s))


def ref_from_dip(float sin_i, float cos_i):
    cdef pf_paper_ref_t r = pf_paper_ref_from_dip(sin_i, cos_i)
    return (r.dy, r.dz, r.ey, r.ez)


def accmag(const float[:, ::1] acc, const float[:, ::1] mag, float sin_i, float cos_i,
           float[:, ::1] out, int8_t[::1] status_out):
    cdef Py_ssize_t i
    cdef pf_paper_ref_t r = pf_paper_ref_from_dip(sin_i, cos_i)
    cdef pf_quat_t q
    with nogil:
        for i in range(acc.shape[0]):
            q = pf_quat(0.0, 0.0, 0.0, 0.0)
            status_out[i] = <int8_t>pf_paper_accmag(_v(acc, i), _v(mag, i), &r, &q)
            _put(out, i, q)


def acc_tilt(const float[:, ::1] acc, float[:, ::1] out, int8_t[::1] status_out):
    cdef Py_ssize_t i
    cdef pf_quat_t q
    with nogil:
        for i in range(acc.shape[0]):
            q = pf_quat(0.0, 0.0, 0.0, 0.0)
            status_out[i] = <int8_t>pf_att_tilt(_v(acc, i), &q)
            _put(out, i, q)


def interp(const float[:, ::1] q_gyr, const float[:, ::1] q_am, float alpha,
           float[:, ::1] out):
    cdef Py_ssize_t i
    with nogil:
        for i in range(q_gyr.shape[0]):
            _put(out, i, pf_paper_interp(_q(q_gyr, i), _q(q_am, i), alpha))


def quat_mul(const float[:, ::1] a, const float[:, ::1] b, float[:, ::1] out):
    cdef Py_ssize_t i
    with nogil:
        for i in range(a.shape[0]):
            _put(out, i, pf_quat_mul(_q(a, i), _q(b, i)))


def quat_rotate(const float[:, ::1] q, const float[:, ::1] v, float[:, ::1] out):
    cdef Py_ssize_t i
    cdef pf_vec3_t r
    with nogil:
        for i in range(q.shape[0]):
            r = pf_quat_rotate(_q(q, i), _v(v, i))
            out[i, 0] = r.x
            out[i, 1] = r.y
            out[i, 2] = r.z


def euler_from_quat(const float[:, ::1] q, float[:, ::1] out):
    cdef Py_ssize_t i
    cdef pf_euler_t e
    with nogil:
        for i in range(q.shape[0]):
            e = pf_euler_from_quat(_q(q, i))
            out[i, 0] = e.roll_rad
            out[i, 1] = e.pitch_rad
            out[i, 2] = e.yaw_rad


def euler_heading(const float[:, ::1] q, float[::1] out):
    cdef Py_ssize_t i
    with nogil:
        for i in range(q.shape[0]):
            out[i] = pf_euler_heading(_q(q, i))


def euler_and_heading_f64(const double[:, ::1] q, float[:, ::1] euler_out,
                          float[::1] heading_out):
    """pf_euler_from_quat and pf_euler_heading of each row of q (N, 4),
    float64 (update_batch's output), in one pass: each component rounded
    to float32 by the C cast (to nearest, as numpy's astype), so the
    results equal euler_from_quat and euler_heading of q as float32."""
    cdef Py_ssize_t i
    cdef pf_quat_t r
    cdef pf_euler_t e
    with nogil:
        for i in range(q.shape[0]):
            r = pf_quat(<float>q[i, 0], <float>q[i, 1], <float>q[i, 2], <float>q[i, 3])
            e = pf_euler_from_quat(r)
            euler_out[i, 0] = e.roll_rad
            euler_out[i, 1] = e.pitch_rad
            euler_out[i, 2] = e.yaw_rad
            heading_out[i] = pf_euler_heading(r)


def atan2f(const float[::1] y, const float[::1] x, float[::1] out):
    cdef Py_ssize_t i
    with nogil:
        for i in range(y.shape[0]):
            out[i] = pf_atan2f(y[i], x[i])


def rsqrtf(const float[::1] x, float[::1] out):
    cdef Py_ssize_t i
    with nogil:
        for i in range(x.shape[0]):
            out[i] = pf_rsqrtf(x[i])


# ---- the attitude kernels both modes use (csrc/pf_attitude.h) -----------------

def att_unit(const float[:, ::1] v, float[:, ::1] out, int8_t[::1] ok_out):
    """pf_att_unit per row: ok (1 or 0) and the unit vector (0 when not ok)."""
    cdef Py_ssize_t i
    cdef pf_vec3_t u
    with nogil:
        for i in range(v.shape[0]):
            u = pf_vec3(0.0, 0.0, 0.0)
            ok_out[i] = <int8_t>pf_att_unit(_v(v, i), &u)
            out[i, 0] = u.x
            out[i, 1] = u.y
            out[i, 2] = u.z


def att_matrix(const float[:, ::1] q, float[:, ::1] out):
    """pf_att_matrix per row: R(q) row-major, (N, 9)."""
    cdef Py_ssize_t i
    cdef pf_mat3_t m
    with nogil:
        for i in range(q.shape[0]):
            m = pf_att_matrix(_q(q, i))
            out[i, 0] = m.r0.x
            out[i, 1] = m.r0.y
            out[i, 2] = m.r0.z
            out[i, 3] = m.r1.x
            out[i, 4] = m.r1.y
            out[i, 5] = m.r1.z
            out[i, 6] = m.r2.x
            out[i, 7] = m.r2.y
            out[i, 8] = m.r2.z


def att_to_up(const float[:, ::1] v, float[:, ::1] out):
    """pf_att_to_up per row (unit vectors in)."""
    cdef Py_ssize_t i
    with nogil:
        for i in range(v.shape[0]):
            _put(out, i, pf_att_to_up(_v(v, i)))


def att_heading(const float[:, ::1] h, float[:, ::1] out):
    """pf_att_heading(hx, hy) per row of h (N, 2)."""
    cdef Py_ssize_t i
    with nogil:
        for i in range(h.shape[0]):
            _put(out, i, pf_att_heading(h[i, 0], h[i, 1]))


def att_set_quat(const float[:, ::1] q, float[:, ::1] out, int8_t[::1] status_out,
                 uint32_t[::1] flags):
    """pf_att_set_quat per row; flags (N,) in and out (q_out 0 when refused)."""
    cdef Py_ssize_t i
    cdef pf_quat_t r
    with nogil:
        for i in range(q.shape[0]):
            r = pf_quat(0.0, 0.0, 0.0, 0.0)
            status_out[i] = <int8_t>pf_att_set_quat(_q(q, i), &r, &flags[i])
            _put(out, i, r)
