"""The attitude filter: the C module's ``pf_fusion_t`` behind a checked API.

Frames and units (docs/design.md):

* quaternions are [w, x, y, z] and rotate body vectors into the earth frame;
* the earth frame is x = east, y = magnetic north, z = up; a resting
  accelerometer reads +1 g along up;
* gyro in rad/s; accelerometer and magnetometer in any unit (only their
  directions enter the fusion); the sample period in seconds.
"""
from __future__ import annotations

import enum
import math
import sys
import threading
import warnings
from typing import Any, Dict, List, Literal, NamedTuple, Optional, Tuple, Union, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _fusion
from ._validate import (GYR_FULL_SCALE_RAD_S, FirstSecond, PlausibilityWarning, as_float32_rows,
                        as_mask, as_periods, as_real, as_vec3, check_period, report)

__all__ = ["Details", "Fusion", "Status"]

Mode = Literal["robust", "paper"]


class Status(enum.IntEnum):
    """Per-sample and init statuses, the values of ``pf_status_t`` (pf_status.h).

    ==============  ========================================================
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
    ==============  ========================================================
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


def _is_f64_rows(v: Any, n: Optional[int] = None) -> bool:
    """An (N, 3) C-contiguous float64 array (with N == n when given)."""
    return (type(v) is np.ndarray and v.dtype == np.float64 and v.ndim == 2
            and v.shape[1] == 3 and v.flags.c_contiguous and (n is None or v.shape[0] == n))


def _is3(v: Any) -> bool:
    """A plain 3-sequence of numbers, candidate for the per-sample fast path."""
    t = type(v)
    return (t is list or t is tuple or (t is np.ndarray and v.ndim == 1)) and len(v) == 3


def _core_module(core: Any) -> Any:
    """The extension a FusionCore comes from (_fusion or _fusion_fx)."""
    return sys.modules[type(core).__module__]


class _Unset:
    """"Not given": alpha=None stays an error."""

    def __repr__(self) -> str:
        return "<not given>"


_UNSET: Any = _Unset()


class Details(NamedTuple):
    """Per-sample outputs of ``Fusion.update_batch(..., details=True)``, each
    after its sample's step: the flags of :attr:`Fusion.rest`,
    :attr:`Fusion.acc_disturbed`, :attr:`Fusion.mag_disturbed` and
    :attr:`Fusion.gyr_saturated` (bool arrays, shape (N,)), ``bias`` (N, 3)
    the gyro bias estimate in rad/s, ``lin_acc`` (N, 3) the earth-frame
    (east, north, up) linear acceleration in the accelerometer's unit,
    gravity removed (NaN in the paper mode)."""

    rest: NDArray[np.bool_]
    acc_disturbed: NDArray[np.bool_]
    mag_disturbed: NDArray[np.bool_]
    gyr_saturated: NDArray[np.bool_]
    bias: NDArray[np.float64]
    lin_acc: NDArray[np.float64]


class Fusion:
    """The attitude solver running in the C module, in one of two modes.

    ``mode="robust"`` (the default, csrc/pf_robust.c) keeps the paper's
    structure (gyro integration, an accelerometer / magnetometer attitude,
    blending) but corrects inclination (from the accelerometer, low-passed
    in the earth frame) and heading (from the magnetometer, about earth z
    only) separately with time constants in seconds, sets magnetic
    disturbances aside, and learns a gyro model (bias, scale) and the
    magnetometer sample's age. Its accuracy on real recordings, against the
    paper's method, VQF, imufusion and Madgwick, is in
    bench/results/accuracy.md.

    ``mode="paper"`` is the paper's method, eq. (7)-(19), with the corrections
    docs/design.md gives for its misprints.

    Parameters
    ----------
    dt_s : float
        Sample period in seconds, finite and > 0: the period of every update
        that is not given one of its own (``dt_s`` of :meth:`update` and
        :meth:`update_batch`). A period above 1 s or below 10 us gives a
        :class:`pyfusion.PlausibilityWarning` (``Fusion(100)``: a rate in Hz
        given as the period).
    alpha : float, optional
        Paper mode: the interpolation coefficient of eq. (19) in [0, 1], the
        weight of the accelerometer/magnetometer attitude at each step
        (0 = gyro only); the correction time constant is about
        ``dt_s / alpha``. Default 0.01. Giving alpha without a mode runs the
        paper mode (what code written for it expects) and says so with a
        ``UserWarning``: pass ``mode="paper"``.
    inclination_rad : float or None
        Paper mode: magnetic dip I of the reference field
        h_c = [0, cos I, -sin I] (positive where the field points down,
        northern hemisphere), in (-pi/2, pi/2). None takes it from the first
        usable accelerometer + magnetometer sample. (The robust mode learns
        its field reference by itself and does not use it.)
    mode : {"robust", "paper"} or None
        None: "robust", or "paper" when alpha is given (with a warning).
    strict : bool
        False (default): implausible configuration or data (see Notes) give a
        :class:`pyfusion.PlausibilityWarning`; True: a
        :class:`pyfusion.PlausibilityError` instead.
    **tuning
        Robust mode only, each a finite float (``pf_robust_params_t`` in
        csrc/pf_robust.h; defaults chosen from physics and simulated
        scenarios, not per recording):

        ``tau_acc_s`` (3.0) inclination correction time constant, s;
        ``tau_mag_s`` (7.0) heading correction time constant, s (6-axis
        steps keep the last correction for up to 0.2 s, so it holds for a
        magnetometer slower than the IMU);
        ``acc_reject`` (1.0) |a| off its rest value by more than this
        fraction sets :attr:`acc_disturbed` (0 = never; the sample is still
        used); ``mag_reject`` (0.12) field components off their
        reference by more than this fraction of the field suspend the heading
        correction (0 = never); ``mag_reject_max_s`` (5) longest full
        suspension, s, then half gain divided by the disturbance's mean
        square deviation over the threshold (when above 1); ``mag_new_s`` (20) a new field
        consistent this long while turning becomes the reference, s;
        ``rest_gyr_rad_s`` (2 deg/s), ``rest_acc`` (0.05), ``rest_min_s``
        (1.5): rest detection thresholds; ``tau_bias_rest_s`` (10) the
        longest window the rest bias estimate averages over, s, and
        ``tau_bias_motion_s`` (30) the time constant of learning in motion
        (bias and scale), s (0 = off); ``bias_clip_rad_s`` (5 deg/s) bias
        limit; ``sensor_delay_s`` (4.8 ms, the MPU6050's gyro at
        DLPF_CFG 3, :data:`pyfusion.sensors.MPU6050_GYRO_DELAY_S`) how the
        gyro samples: above 0, point samples of the rate lagging the motion
        by this long, the accelerometer's taken with them. The gyro step
        runs half a sample period ahead of such samples, so the step turns
        the accelerometer to the state's time, and the attitude reported is
        predicted ahead by this less half a period (nothing when that is
        not positive; :attr:`quat_state` is the state's attitude). 0: the
        samples are mean rates over each period (an integrating gyro, an
        ideal simulator), neither; ``gyr_range_rad_s`` (2000 deg/s, the
        MPU6050's widest range) the gyro's full scale: an axis within 3 %
        of it is taken as at its rail (:attr:`gyr_saturated`; no bias
        learning then).

    Notes
    -----
    The first usable accelerometer + magnetometer sample sets the attitude
    directly (no convergence period); before that, a usable accelerometer
    sample sets roll and pitch. Bad samples never corrupt the state: see
    :class:`Status` for what each step did.

    Plausibility: on about the first second of data the filter sees, a gyro
    beyond any MPU6050 full scale, a still sensor whose gyro reads more
    than any resting offset, a gyro that turns the gravity and field
    directions by far more than they move (deg/s or raw counts given as
    rad/s), and an accelerometer whose |a| is 1 g in no unit give a
    :class:`pyfusion.PlausibilityWarning` naming the likely mistake; the
    full-scale test also runs on every later :meth:`update_batch`.

    A filter is a Python object like any other: :func:`copy.copy` and
    :func:`copy.deepcopy` give an independent filter with the same state,
    parameters and mode, and pickling round-trips the C state bit for bit
    (a state pickled by a build with another state layout is refused). Calls
    on one filter from several threads run one after another (a lock per
    object); separate filters run in parallel, the batch loops without the
    GIL.

    Examples
    --------
    >>> f = Fusion(dt_s=0.005)
    >>> f.mode
    'robust'
    >>> int(f.update([0, 0, 0], [0, 0, 9.81], [0, 20.0, -30.0]))
    0
    >>> Fusion(dt_s=0.005, alpha=0.01, mode="paper").mode
    'paper'
    """

    def __init__(self, dt_s: float, alpha: float = _UNSET, inclination_rad: Optional[float] = None,
                 mode: Optional[Mode] = None, strict: bool = False, **tuning: float) -> None:
        dt_s = as_real(dt_s, "dt_s")
        if not isinstance(strict, (bool, np.bool_)):
            raise TypeError(f"strict: expected a bool, got {type(strict).__name__}")
        if mode is None:
            mode = "robust"
            if alpha is not _UNSET:
                mode = "paper"
                warnings.warn(
                    f"{type(self).__name__}: alpha given without a mode runs the paper mode; "
                    "pass mode='paper' to say so (the default, mode='robust', has no alpha)",
                    UserWarning, stacklevel=2)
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
        report(check_period(dt_s), bool(strict), stacklevel=2)
        self._mode: Mode = mode
        self._tuning: Dict[str, float] = dict(tuning)
        self._params: Tuple[float, float, float] = (dt_s, alpha, incl)
        self._strict = bool(strict)
        self._core = self._make_core()
        if self._core.init_status == Status.E_SLOW:
            warnings.warn(f"dt_s={dt_s!r} is too long for the gyro bias learning's time "
                          "scales (rest_min_s, tau_bias_rest_s): bias learning is off",
                          RuntimeWarning, stacklevel=2)
        elif self._core.init_status != 0:  # pragma: no cover - validated above
            raise ValueError(f"invalid parameters: {Status(self._core.init_status).name}")
        self._start_checks()

    def _make_core(self) -> Any:
        m = _fusion.MODE_ROBUST if self._mode == "robust" else _fusion.MODE_PAPER
        return _fusion.FusionCore(*self._params, mode=m, **self._tuning)

    def _start_checks(self) -> None:
        # The first-second checks (None once done) and whether a gyro finding
        # was reported (then the per-batch full-scale test stays quiet).
        self._check: Optional[FirstSecond] = FirstSecond(self._params[0])
        self._gyr_reported = False
        self._check_lock = threading.Lock()

    # ---- Python object behaviour -------------------------------------------

    def __getstate__(self) -> Dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k not in ("_core", "_check_lock")}
        d["_core"] = (_fusion.STATE_FORMAT, _core_module(self._core).STATE_LAYOUT,
                      self._core.state_bytes())
        return d

    def __setstate__(self, d: Dict[str, Any]) -> None:
        fmt, layout, state = d.pop("_core")
        self.__dict__.update(d)
        self._check_lock = threading.Lock()
        self._core = self._make_core()
        _core_module(self._core).check_state(fmt, layout)  # refuses another build's layout
        self._core.set_state_bytes(state)

    def __copy__(self) -> "Fusion":
        new = type(self).__new__(type(self))
        new.__setstate__(self.__getstate__())
        return new

    def __deepcopy__(self, memo: Dict[int, Any]) -> "Fusion":
        import copy

        new = type(self).__new__(type(self))
        new.__setstate__(copy.deepcopy(self.__getstate__(), memo))
        return new

    # ---- configuration and state -------------------------------------------

    @property
    def dt_s(self) -> float:
        """Sample period in s."""
        return self._params[0]

    @property
    def alpha(self) -> Optional[float]:
        """Interpolation coefficient of eq. (19); None in the robust mode."""
        return self._params[1] if self._mode == "paper" else None

    @property
    def mode(self) -> Mode:
        """'robust' or 'paper'."""
        return self._mode

    @property
    def strict(self) -> bool:
        """Implausible data raise a PlausibilityError instead of warning."""
        return self._strict

    @property
    def bias(self) -> NDArray[np.float64]:
        """Gyro bias estimate, rad/s, body frame (float64 copy of the float32
        state), subtracted from every gyro sample; zeros in the paper mode."""
        return np.array(self._core.bias, dtype=np.float64)

    @property
    def rest(self) -> bool:
        """Robust mode: the last sample was detected at rest (the bias is
        then learned from the gyro)."""
        return bool(self._core.rest)

    @property
    def acc_disturbed(self) -> bool:
        """Robust mode: the last accelerometer sample's |a| was far from its
        rest value (more than ``acc_reject``): the body accelerates."""
        return bool(self._core.acc_disturbed)

    @property
    def mag_disturbed(self) -> bool:
        """Robust mode: a magnetic disturbance is detected (heading
        correction suspended or slowed)."""
        return bool(self._core.mag_disturbed)

    @property
    def gyr_saturated(self) -> bool:
        """Robust mode: a gyro axis of the last sample was at its rail
        (within 3 % of ``gyr_range_rad_s``); the step still ran, with the
        rail value, and no bias is learned meanwhile."""
        return bool(self._core.flags & _fusion.FLAG_GYR_SAT)

    @property
    def quat(self) -> NDArray[np.float64]:
        """Current attitude [w, x, y, z], body to earth, float64 copy; in the
        robust mode predicted ahead by ``sensor_delay_s`` less half a sample
        period, as every output of the filter is."""
        return np.array(self._core.quat(), dtype=np.float64)

    @property
    def quat_state(self) -> NDArray[np.float64]:
        """The filter state's attitude [w, x, y, z], not predicted (equal to
        :attr:`quat` in the paper mode and with ``sensor_delay_s`` at most
        half a sample period)."""
        return np.array(self._core.quat_state(), dtype=np.float64)

    @property
    def initialised(self) -> bool:
        """True once an accelerometer + magnetometer sample set the attitude."""
        return bool(self._core.flags & _fusion.FLAG_HEADING)

    @property
    def tilt_initialised(self) -> bool:
        """True once an accelerometer sample set roll and pitch."""
        return bool(self._core.flags & _fusion.FLAG_TILT)

    @property
    def inclination_rad(self) -> Optional[float]:
        """The reference dip in use (given or estimated); None before known."""
        if not self._core.flags & _fusion.FLAG_REF:
            return None
        if self._mode == "robust":
            rs = self._core.robust_state
            return math.atan2(-rs["v_ref"], rs["h_ref"])
        dy, dz, _, _ = self._core.ref
        # d_c = [0, cos I, 1 - sin I] normalised: its angle from +y is (pi/2 - I) / 2.
        return math.pi / 2 - 2.0 * math.atan2(dz, dy)

    def set_quat(self, q: ArrayLike) -> None:
        """Set the attitude (normalised) and mark the filter initialised."""
        arr = as_float32_rows(q, "q", 4)
        if arr.shape[0] != 1:
            raise ValueError(f"q: expected one quaternion, got shape {np.shape(q)}")
        st = self._core.set_quat(*(float(v) for v in arr[0]))
        if st != 0:
            raise ValueError("q: must be finite and non-zero")

    def reset(self) -> None:
        """Back to the state right after construction (the plausibility
        checks run again on the next first second)."""
        self._core.reinit()
        self._start_checks()

    def state_bytes(self) -> bytes:
        """The raw C state struct (``pf_fusion_t``) as bytes: the mode word
        and the selected mode's coefficients and state."""
        return bytes(self._core.state_bytes())

    # ---- plausibility ---------------------------------------------------------

    def _first_second(self, g: np.ndarray, a: np.ndarray, m: Optional[np.ndarray],
                      m_ok: Optional[np.ndarray], dt: Optional[np.ndarray],
                      stacklevel: int) -> None:
        """Feeds rows to the first-second checks (before they run: a strict
        error leaves the state unchanged)."""
        with self._check_lock:
            chk = self._check
            if chk is None:
                return
            k = min(g.shape[0], chk.need - chk.have)
            d = np.full(k, self._params[0]) if dt is None else dt[:k]
            found = chk.take(g[:k], a[:k], None if m is None else m[:k],
                             None if m_ok is None else m_ok[:k], d)
            if found is None:
                return
            self._check = None
            self._gyr_reported = any(w.mistake.startswith("gyr") for w in found)
        report(found, self._strict, stacklevel + 1)

    def _full_scale(self, g: np.ndarray, stacklevel: int) -> None:
        """The gyro full-scale test on a whole batch (after the first second)."""
        if self._gyr_reported or self._check is not None or g.shape[0] == 0:
            return
        top = max(float(np.max(g)), -float(np.min(g)))
        if math.isnan(top):  # NaN rows (rejected samples): the largest finite rate
            top = float(np.max(np.abs(g), initial=0.0, where=np.isfinite(g)))
        if top > GYR_FULL_SCALE_RAD_S:
            self._gyr_reported = True
            report([PlausibilityWarning(
                f"gyr: rates up to {top:.4g} rad/s ({math.degrees(top):.4g} deg/s), beyond any "
                "MPU6050 full scale (2000 deg/s = 34.9 rad/s): deg/s or raw counts given as "
                "rad/s, or a corrupt row?", "gyr_full_scale")], self._strict, stacklevel + 1)

    # ---- updates ------------------------------------------------------------

    def update(self, gyr: ArrayLike, acc: ArrayLike, mag: Optional[ArrayLike] = None,
               dt_s: Optional[float] = None) -> Status:
        """One step with a gyro sample (rad/s), an accelerometer sample and,
        optionally, a new magnetometer sample (None: 6-axis step).

        ``dt_s`` is this sample's period (default: the filter's). Returns the
        step's :class:`Status`. Inputs are rounded to float32.
        """
        if self._check is None and dt_s is None and _is3(gyr) and _is3(acc) and (
                mag is None or _is3(mag)):
            # Fast path: the C wrapper converts each element (rounding to
            # float32 as numpy would); anything it cannot convert falls
            # through to the checked path below, which names the argument.
            try:
                if type(gyr) is np.ndarray:  # numpy scalars convert slower than floats
                    gyr = gyr.tolist()
                if type(acc) is np.ndarray:
                    acc = acc.tolist()
                if mag is None:
                    return _STATUS[self._core.update_imu(*gyr, *acc)]  # type: ignore[misc]
                if type(mag) is np.ndarray:
                    mag = mag.tolist()
                return _STATUS[self._core.update(*gyr, *acc, *mag)]  # type: ignore[misc]
            except (TypeError, ValueError):
                pass
        g = as_vec3(gyr, "gyr")
        a = as_vec3(acc, "acc")
        m = None if mag is None else as_vec3(mag, "mag")
        d = None
        if dt_s is not None:
            d = as_real(dt_s, "dt_s")
            if not (math.isfinite(d) and np.float32(d) > 0):
                raise ValueError(f"dt_s: must be finite and > 0, got {dt_s!r}")
            report(check_period(d), self._strict, stacklevel=2)
        if self._check is not None:
            self._first_second(np.array([g]), np.array([a]), None if m is None else np.array([m]),
                               None, None if d is None else np.array([d]), stacklevel=2)
        if d is None:
            if m is None:
                return _STATUS[self._core.update_imu(*g, *a)]
            return _STATUS[self._core.update(*g, *a, *m)]
        if m is None:
            return _STATUS[self._core.update_imu_dt(*g, *a, d)]
        return _STATUS[self._core.update_dt(*g, *a, *m, d)]

    @overload
    def update_batch(self, gyr: ArrayLike, acc: ArrayLike, mag: Optional[ArrayLike] = ...,
                     mag_new: Optional[ArrayLike] = ..., dt_s: Optional[ArrayLike] = ...,
                     details: Literal[False] = ...
                     ) -> Tuple[NDArray[np.float64], NDArray[np.int8]]: ...

    @overload
    def update_batch(self, gyr: ArrayLike, acc: ArrayLike, mag: Optional[ArrayLike] = ...,
                     mag_new: Optional[ArrayLike] = ..., dt_s: Optional[ArrayLike] = ...,
                     *, details: Literal[True]
                     ) -> Tuple[NDArray[np.float64], NDArray[np.int8], Details]: ...

    def update_batch(self, gyr: ArrayLike, acc: ArrayLike, mag: Optional[ArrayLike] = None,
                     mag_new: Optional[ArrayLike] = None, dt_s: Optional[ArrayLike] = None,
                     details: bool = False
                     ) -> Union[Tuple[NDArray[np.float64], NDArray[np.int8]],
                                Tuple[NDArray[np.float64], NDArray[np.int8], Details]]:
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
        dt_s : array_like, shape (N,) or scalar, optional
            The period of each sample in s (a log with jitter or gaps, as
            imufusion takes a period per sample), finite and > 0; default:
            the filter's ``dt_s``. The gyro integration of both modes uses
            it; the robust mode's slower parts (bias learning, rest
            detection, rejection budgets) count samples at the filter's
            ``dt_s``, so give the log's nominal period there. A row's
            period equal to the filter's gives the same bits as leaving
            ``dt_s`` out.
        details : bool
            Also return the per-sample outputs (:class:`Details`).

        Returns
        -------
        q : ndarray, shape (N, 4), float64
            The attitude after each sample, [w, x, y, z] (float32 values).
        status : ndarray, shape (N,), int8
            The :class:`Status` of each step.
        details : Details, only when ``details=True``
            Per sample, after its step: the rest / acceleration / magnetic
            disturbance / gyro rail flags, the gyro bias estimate (rad/s)
            and the earth-frame (ENU) linear acceleration in the
            accelerometer's unit, gravity removed (NaN in the paper mode).

        Notes
        -----
        The result is identical, bit for bit, to calling :meth:`update` per
        sample (with the same ``dt_s``).

        Examples
        --------
        >>> import numpy as np
        >>> f = Fusion(dt_s=0.01)
        >>> gyr = np.zeros((100, 3)); acc = np.tile([0.0, 0.0, 9.81], (100, 1))
        >>> mag = np.tile([0.0, 20.0, -30.0], (100, 1))
        >>> q, status = f.update_batch(gyr, acc, mag)
        >>> q.shape, bool((status == 0).all())
        ((100, 4), True)
        """
        if mag_new is not None and mag is None:
            raise ValueError("mag_new: given without mag")
        n_g = np.shape(gyr)[0] if _is_f64_rows(gyr) else None
        f64 = n_g is not None and _is_f64_rows(acc, n_g) and (
            mag is None or _is_f64_rows(mag, n_g))
        if f64:
            # float64 C-contiguous input (the common case): rounded to float32
            # block by block inside the C loop, no full-size copies.
            g, a, m = gyr, acc, mag
        else:
            g = as_float32_rows(gyr, "gyr", 3, allow_1d=False)
            a = as_float32_rows(acc, "acc", 3, n=g.shape[0], allow_1d=False)
            m = None if mag is None else as_float32_rows(mag, "mag", 3, n=g.shape[0],
                                                         allow_1d=False)
        n = g.shape[0]  # type: ignore[union-attr]
        use = None
        if m is not None:
            use = np.ones(n, np.uint8) if mag_new is None else as_mask(mag_new, "mag_new", n)
        dt = None
        if dt_s is not None:
            dt = as_periods(dt_s, "dt_s", n)
            if n:
                lo, hi = float(dt.min()), float(dt.max())
                report(check_period(hi, "dt_s (largest)") + check_period(lo, "dt_s (smallest)"),
                       self._strict, stacklevel=2)
        if self._check is not None:
            self._first_second(g, a, m, None if use is None else use.astype(bool),  # type: ignore[arg-type]
                               dt, stacklevel=2)
        self._full_scale(g, stacklevel=2)  # type: ignore[arg-type]
        st = np.empty(n, np.int8)
        if details:
            g32 = np.ascontiguousarray(g, np.float32)
            a32 = np.ascontiguousarray(a, np.float32)
            m32 = None if m is None else np.ascontiguousarray(m, np.float32)
            q32 = np.empty((n, 4), np.float32)
            fl = np.zeros(n, np.uint32)
            b = np.empty((n, 3), np.float32)
            la = np.empty((n, 3), np.float32)
            self._core.update_batch_ex(g32, a32, m32, use, q32, st, fl, b, la,
                                       None if dt is None else dt.astype(np.float32))
            core = _core_module(self._core)
            d = Details(rest=(fl & core.FLAG_REST) != 0,
                        acc_disturbed=(fl & core.FLAG_ACC_DIST) != 0,
                        mag_disturbed=(fl & core.FLAG_MAG_DIST) != 0,
                        gyr_saturated=(fl & core.FLAG_GYR_SAT) != 0,
                        bias=b.astype(np.float64), lin_acc=la.astype(np.float64))
            return q32.astype(np.float64), st, d
        if f64:
            q = np.empty((n, 4), np.float64)
            self._core.update_batch_f64(g, a, m, use, q, st, dt)
            return q, st
        q32 = np.empty((n, 4), np.float32)
        self._core.update_batch(g, a, m, use, q32, st,
                                None if dt is None else dt.astype(np.float32))
        return q32.astype(np.float64), st

    def __repr__(self) -> str:
        name = type(self).__name__
        if self._mode == "paper":
            return f"{name}(dt_s={self.dt_s!r}, alpha={self.alpha!r}, mode='paper')"
        extra = "".join(f", {k}={v!r}" for k, v in self._tuning.items())
        return f"{name}(dt_s={self.dt_s!r}, mode='robust'{extra})"
