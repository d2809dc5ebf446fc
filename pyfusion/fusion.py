"""The attitude filter: the C module's ``pf_fusion_t`` behind a checked API.

Frames and units (../shared/paper/NOTES.md):

* quaternions are [w, x, y, z] and rotate body vectors into the earth frame;
* the earth frame is x = east, y = magnetic north, z = up; a resting
  accelerometer reads +1 g along up;
* gyro in rad/s; accelerometer and magnetometer in any unit (only their
  directions enter the fusion); the sample period in seconds.
"""
import collections
import enum
import math
import warnings

import numpy as np

from . import _fusion
from ._validate import as_float32_rows, as_mask, as_real, as_vec3

__all__ = ["Details", "Fusion", "Status"]


class Status(enum.IntEnum):
    """Per-sample and init statuses, the values of ``pf_status_t`` (pf_status.h).

    OK              full step with every sensor given
    E_PARAM         invalid configuration (init) or quaternion (set_quat)
    E_GYR           gyro sample not finite: attitude held, acc/mag unused
    E_ACC           accelerometer not finite or zero: gyro-only step
    E_MAG           magnetometer not finite or zero: accelerometer-only step
    E_MAG_PARALLEL  acc and mag within 0.57 deg of (anti)parallel, so no
                    plane normal exists: accelerometer-only step
    E_SLOW          init, robust mode: dt too long for the gyro bias
                    learning's time scales; the filter runs with bias
                    learning turned off (``Fusion`` warns)
    """

    OK = _fusion.STATUS_CODES["OK"]
    E_PARAM = _fusion.STATUS_CODES["E_PARAM"]
    E_GYR = _fusion.STATUS_CODES["E_GYR"]
    E_ACC = _fusion.STATUS_CODES["E_ACC"]
    E_MAG = _fusion.STATUS_CODES["E_MAG"]
    E_MAG_PARALLEL = _fusion.STATUS_CODES["E_MAG_PARALLEL"]
    E_SLOW = _fusion.STATUS_CODES["E_SLOW"]


# Status by value: a dict lookup is ~20x cheaper than Status(value) in the
# per-sample path.
_STATUS = {int(s): s for s in Status}


def _is_f64_rows(v, n=None):
    """An (N, 3) C-contiguous float64 array (with N == n when given)."""
    return (type(v) is np.ndarray and v.dtype == np.float64 and v.ndim == 2
            and v.shape[1] == 3 and v.flags.c_contiguous and (n is None or v.shape[0] == n))


def _is3(v):
    """A plain 3-sequence of numbers, candidate for the per-sample fast path."""
    t = type(v)
    return (t is list or t is tuple or (t is np.ndarray and v.ndim == 1)) and len(v) == 3

_UNSET = object()  # "not given": alpha=None stays an error


Details = collections.namedtuple(
    "Details", "rest acc_disturbed mag_disturbed gyr_saturated bias lin_acc")
Details.__doc__ = """Per-sample outputs of ``Fusion.update_batch(..., details=True)``."""


class Fusion:
    """The attitude solver running in the C module, in one of two modes.

    ``mode="robust"`` (the default, csrc/pf_robust.c) keeps the paper's
    structure (gyro integration, an accelerometer / magnetometer attitude,
    blending) but corrects inclination (from the accelerometer, low-passed
    in the earth frame) and heading (from the magnetometer, about earth z
    only) separately with time constants in seconds, sets magnetic
    disturbances aside, and learns a gyro model (bias, scale) and the
    magnetometer sample's age. Its accuracy on real recordings, against
    VQF, imufusion and Madgwick, is in bench/results/accuracy.md.

    ``mode="paper"`` is the paper's method exactly as printed, eq. (7)-(19).

    Parameters
    ----------
    dt_s : float
        Sample period in seconds, finite and > 0. The filter runs at this
        fixed rate; call an update once per gyro sample.
    alpha : float, optional
        Paper mode: the interpolation coefficient of eq. (19) in [0, 1], the
        weight of the accelerometer/magnetometer attitude at each step
        (0 = gyro only); the correction time constant is about
        ``dt_s / alpha``. Default 0.01. Giving alpha without a mode selects
        the paper mode (what code written for it expects); the robust mode
        checks it but does not use it.
    inclination_rad : float or None
        Paper mode: magnetic dip I of the reference field
        h_c = [0, cos I, -sin I] (positive where the field points down,
        northern hemisphere), in (-pi/2, pi/2). None takes it from the first
        usable accelerometer + magnetometer sample. (The robust mode learns
        its field reference by itself and does not use it.)
    mode : {"robust", "paper"} or None
        None: "paper" when alpha is given, else "robust".
    **tuning
        Robust mode only, each a finite float (``pf_fusion_params_t`` in
        csrc/pf_fusion.h; defaults chosen on the development recordings and
        simulated scenarios, not per trial):

        ``tau_acc_s`` (3.0) inclination correction time constant, s;
        ``tau_mag_s`` (7.0) heading correction time constant, s (6-axis
        steps keep the last correction for up to 0.2 s, so it holds for a
        magnetometer slower than the IMU);
        ``acc_reject`` (1.0) |a| off its rest value by more than this
        fraction sets :attr:`acc_disturbed` (0 = never; the sample is still
        used); ``mag_reject`` (0.12) field components off their
        reference by more than this fraction of the field suspend the heading
        correction (0 = never); ``mag_reject_max_s`` (60) longest full
        suspension, then half gain, s; ``mag_new_s`` (20) a new field
        consistent this long while turning becomes the reference, s;
        ``rest_gyr_rad_s`` (2 deg/s), ``rest_acc`` (0.05), ``rest_min_s``
        (1.5): rest detection thresholds; ``tau_bias_rest_s`` (10) the
        longest window the rest bias estimate averages over, s, and
        ``tau_bias_motion_s`` (30) the time constant of learning in motion
        (bias and scale), s (0 = off); ``bias_clip_rad_s`` (5 deg/s) bias
        limit.
        ``gyr_range_rad_s`` (2000 deg/s, the MPU6050's widest range) the
        gyro's full scale; an axis within 3 % of it is taken as at its rail
        (:attr:`gyr_saturated`; no bias learning then).

    Notes
    -----
    The first usable accelerometer + magnetometer sample sets the attitude
    directly (no convergence period); before that, a usable accelerometer
    sample sets roll and pitch. Bad samples never corrupt the state: see
    :class:`Status` for what each step did.

    Examples
    --------
    >>> f = Fusion(dt_s=0.005)
    >>> f.mode
    'robust'
    >>> int(f.update([0, 0, 0], [0, 0, 9.81], [0, 20.0, -30.0]))
    0
    >>> Fusion(dt_s=0.005, alpha=0.01).mode
    'paper'
    """

    def __init__(self, dt_s, alpha=_UNSET, inclination_rad=None, mode=None, **tuning):
        dt_s = as_real(dt_s, "dt_s")
        if mode is None:
            mode = "paper" if alpha is not _UNSET else "robust"
        if mode not in ("paper", "robust"):
            raise ValueError(f"mode: must be 'paper' or 'robust', got {mode!r}")
        if mode == "paper" and tuning:
            raise ValueError(f"{next(iter(tuning))}: a robust-mode parameter (mode='paper')")
        if alpha is _UNSET:
            alpha = 0.01
        alpha = as_real(alpha, "alpha")
        for k, v in tuning.items():
            if k not in _fusion.ROBUST_PARAMS:
                raise TypeError(f"Fusion: unknown parameter {k!r}")
            v = as_real(v, k)
            positive = k in ("tau_acc_s", "tau_mag_s", "gyr_range_rad_s")
            if not (math.isfinite(v) and (v > 0.0 if positive else v >= 0.0)):
                raise ValueError(f"{k}: must be finite and {'> 0' if positive else '>= 0'}, "
                                 f"got {v!r}")
            tuning[k] = v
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
        self._mode = mode
        self._tuning = dict(tuning)
        self._params = (dt_s, alpha, incl)
        self._core = self._make_core()
        if self._core.init_status == Status.E_SLOW:
            warnings.warn(f"dt_s={dt_s!r} is too long for the gyro bias learning's time "
                          "scales (rest_min_s, tau_bias_rest_s): bias learning is off",
                          RuntimeWarning, stacklevel=2)
        elif self._core.init_status != 0:  # pragma: no cover - validated above
            raise ValueError(f"invalid parameters: {Status(self._core.init_status).name}")

    def _make_core(self):
        m = _fusion.MODE_ROBUST if self._mode == "robust" else _fusion.MODE_PAPER
        return _fusion.FusionCore(*self._params, mode=m, **self._tuning)

    # ---- configuration and state -------------------------------------------

    @property
    def dt_s(self):
        """Sample period in s."""
        return self._params[0]

    @property
    def alpha(self):
        """Interpolation coefficient of eq. (19); None in the robust mode."""
        return self._params[1] if self._mode == "paper" else None

    @property
    def mode(self):
        """'robust' or 'paper'."""
        return self._mode

    @property
    def bias(self):
        """Gyro bias estimate, rad/s, body frame (float64 copy of the float32
        state), subtracted from every gyro sample; zeros in the paper mode."""
        return np.array(self._core.bias, dtype=np.float64)

    @property
    def rest(self):
        """Robust mode: the last sample was detected at rest (the bias is
        then learned from the gyro)."""
        return self._core.rest

    @property
    def acc_disturbed(self):
        """Robust mode: the last accelerometer sample's |a| was far from its
        rest value (more than ``acc_reject``): the body accelerates."""
        return self._core.acc_disturbed

    @property
    def mag_disturbed(self):
        """Robust mode: a magnetic disturbance is detected (heading
        correction suspended or slowed)."""
        return self._core.mag_disturbed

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
        if self._mode == "robust":
            rs = self._core.robust_state
            return math.atan2(-rs["v_ref"], rs["h_ref"])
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
        self._core = self._make_core()

    def state_bytes(self):
        """The raw C state struct (``pf_fusion_t``) as bytes."""
        return self._core.state_bytes()

    # ---- updates ------------------------------------------------------------

    def update(self, gyr, acc, mag=None):
        """One step with a gyro sample (rad/s), an accelerometer sample and,
        optionally, a new magnetometer sample (None: 6-axis step).

        Returns the step's :class:`Status`. Inputs are rounded to float32.
        """
        if _is3(gyr) and _is3(acc) and (mag is None or _is3(mag)):
            # Fast path: the C wrapper converts each element (rounding to
            # float32 as numpy would); anything it cannot convert falls
            # through to the checked path below, which names the argument.
            try:
                if type(gyr) is np.ndarray:  # numpy scalars convert slower than floats
                    gyr = gyr.tolist()
                if type(acc) is np.ndarray:
                    acc = acc.tolist()
                if mag is None:
                    return _STATUS[self._core.update_imu(*gyr, *acc)]
                if type(mag) is np.ndarray:
                    mag = mag.tolist()
                return _STATUS[self._core.update(*gyr, *acc, *mag)]
            except (TypeError, ValueError):
                pass
        g = as_vec3(gyr, "gyr")
        a = as_vec3(acc, "acc")
        if mag is None:
            return _STATUS[self._core.update_imu(*g, *a)]
        m = as_vec3(mag, "mag")
        return _STATUS[self._core.update(*g, *a, *m)]

    def update_batch(self, gyr, acc, mag=None, mag_new=None, details=False):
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
        details : Details, only when ``details=True``
            Per sample, after its step: ``rest``, ``acc_disturbed``,
            ``mag_disturbed``, ``gyr_saturated`` (bool arrays, the flags of
            :attr:`rest` etc.), ``bias`` (N, 3) the gyro bias estimate in
            rad/s, and ``lin_acc`` (N, 3) the earth-frame (ENU) linear
            acceleration in the accelerometer's unit, gravity removed (NaN
            in the paper mode).

        The result is identical, bit for bit, to calling :meth:`update` per
        sample.
        """
        if mag_new is not None and mag is None:
            raise ValueError("mag_new: given without mag")
        if details:
            return self._update_batch_details(gyr, acc, mag, mag_new)
        if _is_f64_rows(gyr) and _is_f64_rows(acc, gyr.shape[0]) and (
                mag is None or _is_f64_rows(mag, gyr.shape[0])):
            # float64 C-contiguous input (the common case): rounded to float32
            # block by block inside the C loop, no full-size copies.
            n = gyr.shape[0]
            q = np.empty((n, 4), np.float64)
            st = np.empty(n, np.int8)
            use = None
            if mag is not None:
                use = np.ones(n, np.uint8) if mag_new is None else as_mask(mag_new, "mag_new", n)
            self._core.update_batch_f64(gyr, acc, mag, use, q, st)
            return q, st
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

    def _update_batch_details(self, gyr, acc, mag, mag_new):
        g = as_float32_rows(gyr, "gyr", 3, allow_1d=False)
        n = g.shape[0]
        a = as_float32_rows(acc, "acc", 3, n=n, allow_1d=False)
        m = use = None
        if mag is not None:
            m = as_float32_rows(mag, "mag", 3, n=n, allow_1d=False)
            use = np.ones(n, np.uint8) if mag_new is None else as_mask(mag_new, "mag_new", n)
        q = np.empty((n, 4), np.float32)
        st = np.empty(n, np.int8)
        fl = np.zeros(n, np.uint32)
        b = np.empty((n, 3), np.float32)
        la = np.empty((n, 3), np.float32)
        self._core.update_batch_ex(g, a, m, use, q, st, fl, b, la)
        d = Details(rest=(fl & _fusion.FLAG_REST) != 0,
                    acc_disturbed=(fl & _fusion.FLAG_ACC_DIST) != 0,
                    mag_disturbed=(fl & _fusion.FLAG_MAG_DIST) != 0,
                    gyr_saturated=(fl & _fusion.FLAG_GYR_SAT) != 0,
                    bias=b.astype(np.float64), lin_acc=la.astype(np.float64))
        return q.astype(np.float64), st, d

    @property
    def gyr_saturated(self):
        """Robust mode: a gyro axis of the last sample was at its rail
        (within 3 % of ``gyr_range_rad_s``); the step still ran, with the
        rail value, and no bias is learned meanwhile."""
        return bool(self._core.flags & _fusion.FLAG_GYR_SAT)

    def __repr__(self):
        name = type(self).__name__
        if self._mode == "paper":
            return f"{name}(dt_s={self.dt_s!r}, alpha={self.alpha!r}, mode='paper')"
        extra = "".join(f", {k}={v!r}" for k, v in self._tuning.items())
        return f"{name}(dt_s={self.dt_s!r}, mode='robust'{extra})"
