"""The attitude filter: the C module's ``pf_fusion_t`` behind a checked API.

Frames and units (../shared/paper/NOTES.md):

* quaternions are [w, x, y, z] and rotate body vectors into the earth frame;
* the earth frame is x = east, y = magnetic north, z = up; a resting
  accelerometer reads +1 g along up;
* gyro in rad/s; accelerometer and magnetometer in any unit (only their
  directions enter the fusion); the sample period in seconds.
"""
import enum
import math

import numpy as np

from . import _fusion
from ._validate import as_float32_rows, as_mask, as_real, as_vec3

__all__ = ["Fusion", "Status"]


class Status(enum.IntEnum):
    """Per-sample and init statuses, the values of ``pf_status_t`` (pf_status.h).

    OK              full step with every sensor given
    E_PARAM         invalid configuration (init) or quaternion (set_quat)
    E_GYR           gyro sample not finite: attitude held, acc/mag unused
    E_ACC           accelerometer not finite or zero: gyro-only step
    E_MAG           magnetometer not finite or zero: accelerometer-only step
    E_MAG_PARALLEL  acc and mag within 0.57 deg of (anti)parallel, so no
                    plane normal exists: accelerometer-only step
    """

    OK = _fusion.STATUS_CODES["OK"]
    E_PARAM = _fusion.STATUS_CODES["E_PARAM"]
    E_GYR = _fusion.STATUS_CODES["E_GYR"]
    E_ACC = _fusion.STATUS_CODES["E_ACC"]
    E_MAG = _fusion.STATUS_CODES["E_MAG"]
    E_MAG_PARALLEL = _fusion.STATUS_CODES["E_MAG_PARALLEL"]


class Fusion:
    """The paper's attitude solver (eq. (7)-(19)) running in the C module.

    Parameters
    ----------
    dt_s : float
        Sample period in seconds, finite and > 0. The filter runs at this
        fixed rate; call an update once per gyro sample.
    alpha : float
        Interpolation coefficient of eq. (19) in [0, 1]: the weight of the
        accelerometer/magnetometer attitude at each step (0 = gyro only).
        The correction time constant is about ``dt_s / alpha``.
    inclination_rad : float or None
        Magnetic dip I of the reference field h_c = [0, cos I, -sin I]
        (positive where the field points down, northern hemisphere), in
        [-pi/2, pi/2) excluding +-pi/2. None takes it from the first usable
        accelerometer + magnetometer sample.

    Notes
    -----
    The first usable accelerometer + magnetometer sample sets the attitude
    directly (no convergence period); before that, a usable accelerometer
    sample sets roll and pitch. Bad samples never corrupt the state: see
    :class:`Status` for what each step did.

    Examples
    --------
    >>> f = Fusion(dt_s=0.005, alpha=0.01)
    >>> int(f.update([0, 0, 0], [0, 0, 9.81], [0, 20.0, -30.0]))
    0
    """

    def __init__(self, dt_s, alpha=0.01, inclination_rad=None):
        dt_s = as_real(dt_s, "dt_s")
        alpha = as_real(alpha, "alpha")
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s: must be finite and > 0, got {dt_s!r}")
        if not (0.0 <= alpha <= 1.0):
            raise ValueError(f"alpha: must be in [0, 1], got {alpha!r}")
        if inclination_rad is None:
            incl = math.nan
        else:
            incl = as_real(inclination_rad, "inclination_rad")
            if not (math.isfinite(incl) and abs(incl) < math.pi / 2 - 1e-3):
                raise ValueError(
                    f"inclination_rad: must be finite and within (-pi/2, pi/2), got {incl!r}"
                )
        if np.float32(dt_s) <= 0:
            raise ValueError(f"dt_s: {dt_s!r} underflows in single precision")
        self._params = (dt_s, alpha, incl)
        self._core = _fusion.FusionCore(dt_s, alpha, incl)
        if self._core.init_status != 0:  # pragma: no cover - validated above
            raise ValueError(f"invalid parameters: {Status(self._core.init_status).name}")

    # ---- configuration and state -------------------------------------------

    @property
    def dt_s(self):
        """Sample period in s."""
        return self._params[0]

    @property
    def alpha(self):
        """Interpolation coefficient of eq. (19)."""
        return self._params[1]

    @property
    def quat(self):
        """Current attitude [w, x, y, z], body to earth, float64 copy."""
        return np.array(self._core.quat(), dtype=np.float64)

    @property
    def initialised(self):
        """True once an accelerometer + magnetometer sample set the attitude."""
        return bool(self._core.flags & _fusion.FLAG_HEADING)

    @property
    def tilt_initialised(self):
        """True once an accelerometer sample set roll and pitch."""
        return bool(self._core.flags & _fusion.FLAG_TILT)

    @property
    def inclination_rad(self):
        """The reference dip in use (given or estimated); None before known."""
        if not self._core.flags & _fusion.FLAG_REF:
            return None
        dy, dz, _, _ = self._core.ref
        # d_c = [0, cos I, 1 - sin I] normalised: its angle from +y is (pi/2 - I) / 2.
        return math.pi / 2 - 2.0 * math.atan2(dz, dy)

    def set_quat(self, q):
        """Set the attitude (normalised) and mark the filter initialised."""
        arr = as_float32_rows(q, "q", 4)
        if arr.shape[0] != 1:
            raise ValueError(f"q: expected one quaternion, got shape {np.shape(q)}")
        st = self._core.set_quat(*(float(v) for v in arr[0]))
        if st != 0:
            raise ValueError("q: must be finite and non-zero")

    def reset(self):
        """Back to the state right after construction."""
        self._core = _fusion.FusionCore(*self._params)

    def state_bytes(self):
        """The raw C state struct (``pf_fusion_t``) as bytes."""
        return self._core.state_bytes()

    # ---- updates ------------------------------------------------------------

    def update(self, gyr, acc, mag=None):
        """One step with a gyro sample (rad/s), an accelerometer sample and,
        optionally, a new magnetometer sample (None: 6-axis step).

        Returns the step's :class:`Status`. Inputs are rounded to float32.
        """
        g = as_vec3(gyr, "gyr")
        a = as_vec3(acc, "acc")
        if mag is None:
            return Status(self._core.update_imu(*g, *a))
        m = as_vec3(mag, "mag")
        return Status(self._core.update(*g, *a, *m))

    def update_batch(self, gyr, acc, mag=None, mag_new=None):
        """Run the filter over N samples in one C loop (GIL released).

        Parameters
        ----------
        gyr, acc : array_like, shape (N, 3)
            Gyro (rad/s) and accelerometer samples, float32 or float64, any
            layout.
        mag : array_like, shape (N, 3), optional
            Magnetometer samples; None runs 6-axis updates throughout.
        mag_new : array_like of bool, shape (N,), optional
            True where ``mag`` holds a new magnetometer sample (for a
            magnetometer slower than the IMU); other rows run a 6-axis step.
            Default: every row is new.

        Returns
        -------
        q : ndarray, shape (N, 4), float64
            The attitude after each sample, [w, x, y, z] (float32 values).
        status : ndarray, shape (N,), int8
            The :class:`Status` of each step.

        The result is identical, bit for bit, to calling :meth:`update` per
        sample.
        """
        g = as_float32_rows(gyr, "gyr", 3, allow_1d=False)
        n = g.shape[0]
        a = as_float32_rows(acc, "acc", 3, n=n, allow_1d=False)
        q = np.empty((n, 4), np.float32)
        st = np.empty(n, np.int8)
        if mag is None:
            if mag_new is not None:
                raise ValueError("mag_new: given without mag")
            self._core.update_imu_batch(g, a, q, st)
        else:
            m = as_float32_rows(mag, "mag", 3, n=n, allow_1d=False)
            use = np.ones(n, np.uint8) if mag_new is None else as_mask(mag_new, "mag_new", n)
            self._core.update_batch(g, a, m, use, q, st)
        return q.astype(np.float64), st

    def __repr__(self):
        return f"Fusion(dt_s={self.dt_s!r}, alpha={self.alpha!r})"
