"""Argument checking shared by the public API, and the plausibility checks.

Everything is converted once, here, to C-contiguous float32 (the C module is
single precision), and rejected with an exception that names the argument.

The plausibility checks look at the configuration and at the first second
of data for the mistakes that otherwise run with status OK and give garbage:
a rate in Hz given as the period, deg/s or raw counts given as rad/s, an
accelerometer in no unit of g. They raise nothing by default: they warn with
a :class:`PlausibilityWarning` naming the likely mistake (``strict=True``
turns it into a :class:`PlausibilityError`).
"""
from __future__ import annotations

import math
import numbers
import warnings
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["PlausibilityWarning", "PlausibilityError"]


def _refuse_masked(value: Any, name: str) -> None:
    if isinstance(value, np.ma.MaskedArray):
        raise TypeError(f"{name}: masked arrays are not supported (the mask would be ignored); "
                        "pass a plain array: NaN in a row makes that sample a rejected one "
                        "(pyfusion.Status), or leave the masked rows out")


def as_float32_rows(value: Any, name: str, width: int, n: Optional[int] = None,
                    allow_1d: bool = True) -> NDArray[np.float32]:
    """Return ``value`` as a C-contiguous float32 array of shape (N, width).

    A 1-D input of length ``width`` is taken as one row when ``allow_1d``;
    without it, an empty 1-D input ([]) is no rows.
    Raises TypeError for non-numeric or masked input and ValueError for a
    wrong shape or a length different from ``n``.
    """
    _refuse_masked(value, name)
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise TypeError(f"{name}: cannot be converted to an array ({exc})") from None
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.floating)
        or np.issubdtype(arr.dtype, np.integer)
        or arr.dtype == np.bool_
    ):
        raise TypeError(f"{name}: expected a numeric array, got dtype {arr.dtype}")
    if arr.ndim == 1 and allow_1d and arr.shape[0] == width:
        arr = arr.reshape(1, width)
    if arr.ndim == 1 and arr.shape[0] == 0 and not allow_1d:
        arr = arr.reshape(0, width)  # rows only: an empty sequence ([]) is no rows
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{name}: expected shape (N, {width}), got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name}: expected {n} rows to match the gyro samples, got {arr.shape[0]}")
    return np.ascontiguousarray(arr, dtype=np.float32)


_SCALARS = (float, int, np.float64, np.float32)


def as_vec3(value: Any, name: str) -> Tuple[float, float, float]:
    """One 3-vector as three Python floats (the C call's double -> float cast
    rounds them to nearest, exactly as numpy's float32 conversion does). Plain lists, tuples and 1-D arrays
    of numbers take a fast path: the per-sample update is dominated by this."""
    tv = type(value)
    if tv is np.ndarray:
        if value.shape == (3,) and value.dtype.kind in "fiu":
            a, b, c = value.tolist()
            return float(a), float(b), float(c)
    elif (tv is list or tv is tuple) and len(value) == 3:
        a, b, c = value
        if type(a) in _SCALARS and type(b) in _SCALARS and type(c) in _SCALARS:
            return float(a), float(b), float(c)
    arr = as_float32_rows(value, name, 3)
    if arr.shape[0] != 1:
        raise ValueError(f"{name}: expected one 3-vector, got shape {np.shape(value)}")
    a, b, c = (float(v) for v in arr[0])
    return a, b, c


def as_mask(value: Any, name: str, n: int) -> NDArray[np.uint8]:
    """A boolean mask of length n as C-contiguous uint8."""
    _refuse_masked(value, name)
    arr = np.asarray(value)
    if arr.dtype == object or not (arr.dtype == np.bool_ or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"{name}: expected a boolean array, got dtype {arr.dtype}")
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {arr.shape}")
    return np.ascontiguousarray(arr != 0, dtype=np.uint8)


def as_real(value: Any, name: str) -> float:
    """A real scalar as float; bool and non-numbers are TypeError."""
    _refuse_masked(value, name)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name}: expected a real number, got {type(value).__name__}")
    return float(value)


def as_periods(value: Any, name: str, n: int) -> np.ndarray:
    """Per-sample periods: a scalar or shape (n,), finite and > 0, as
    C-contiguous float64 (rounded to float32 in the C loop, as dt_s is)."""
    _refuse_masked(value, name)
    try:
        arr = np.asarray(value)
    except Exception as exc:
        raise TypeError(f"{name}: cannot be converted to an array ({exc})") from None
    if arr.dtype == object or arr.dtype == np.bool_ or not (
            np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"{name}: expected real numbers, got dtype {arr.dtype}")
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected a scalar or shape ({n},), got {arr.shape}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    f32 = arr.astype(np.float32)
    bad = ~(np.isfinite(f32) & (f32 > 0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}: every period must be finite and > 0 in single precision; "
                         f"row {i} is {arr[i]!r}")
    return arr


# ---- plausibility ------------------------------------------------------------


class PlausibilityWarning(UserWarning):
    """Configuration or data that look like a unit or argument mistake.

    Attributes
    ----------
    mistake : str
        What was found: ``"dt_large"``, ``"dt_small"`` (a period above 1 s or
        below 10 us), ``"gyr_full_scale"`` (rates beyond any MPU6050 full
        scale), ``"gyr_scale"`` (the gyro disagrees with the rotation the
        accelerometer / magnetometer see), ``"acc_unit"`` (an accelerometer
        norm in no unit of g).
    gyr_scale : float or None
        For the gyro findings: the factor that makes the gyro agree with the
        other sensors, where it could be estimated or guessed (``pi / 180``
        for deg/s given as rad/s).
    likely : str or None
        The unit the data most likely are in (``"deg/s"``, ``"raw250"``,
        ... for the gyro; ``"m/s^2"`` ... for the accelerometer), when one
        explains them.
    """

    def __init__(self, message: str, mistake: str, gyr_scale: Optional[float] = None,
                 likely: Optional[str] = None) -> None:
        super().__init__(message)
        self.mistake = mistake
        self.gyr_scale = gyr_scale
        self.likely = likely


class PlausibilityError(ValueError):
    """A :class:`PlausibilityWarning` raised as an error (``strict=True``);
    the same attributes."""

    def __init__(self, message: str, mistake: str, gyr_scale: Optional[float] = None,
                 likely: Optional[str] = None) -> None:
        super().__init__(message)
        self.mistake = mistake
        self.gyr_scale = gyr_scale
        self.likely = likely


def report(findings: Sequence[PlausibilityWarning], strict: bool, stacklevel: int) -> None:
    """Warns with each finding, or raises the first as an error."""
    for w in findings:
        if strict:
            raise PlausibilityError(str(w), w.mistake, w.gyr_scale, w.likely)
        warnings.warn(w, stacklevel=stacklevel + 1)


# MPU6050 figures (docs/sensors.md): the widest gyro full scale, its +-3 %
# sensitivity tolerance, and the largest zero-rate offset (+-20 deg/s at
# 25 C, +-20 deg/s more over temperature).
GYR_FULL_SCALE_RAD_S = math.radians(2000.0) * 1.03
# Gyro units a log may be in, as the factor to rad/s, and the MPU6050's raw
# counts at each full scale (LSB per deg/s).
GYR_SCALES = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
for _fs, _lsb in ((250, 131.0), (500, 65.5), (1000, 32.8), (2000, 16.4)):
    GYR_SCALES[f"raw{_fs}"] = math.pi / 180.0 / _lsb
# Units of g: g, m/s^2, ft/s^2, cm/s^2 (Gal), mg, and MPU6050 counts at
# +-2 / 4 / 8 / 16 g.
ACC_UNITS = {"g": 1.0, "m/s^2": 9.80665, "ft/s^2": 32.174, "cm/s^2": 980.665, "mg": 1000.0,
             "raw2g": 16384.0, "raw4g": 8192.0, "raw8g": 4096.0, "raw16g": 2048.0}
# A resting |a| within this fraction of some unit's g: the MPU6050's
# sensitivity tolerance (3 %) and zero offsets (up to 80 mg) of an
# uncalibrated part, with a margin for motion in the first second.
ACC_TOL = 0.15
DT_MAX_S = 1.0
DT_MIN_S = 1e-5


def check_period(dt_s: float, name: str = "dt_s") -> List[PlausibilityWarning]:
    """A sample period above 1 s or below 10 us."""
    if dt_s > DT_MAX_S:
        return [PlausibilityWarning(
            f"{name}={dt_s!r}: a sample period above 1 s. A sample rate in Hz given as the "
            f"period? The period of {dt_s:g} Hz is {name}={1.0 / dt_s:.6g}; a period in ms or us "
            "must be converted to s.", "dt_large")]
    if dt_s < DT_MIN_S:
        return [PlausibilityWarning(
            f"{name}={dt_s!r}: a sample period below 10 us (above 100 kHz), faster than the "
            "MPU6050's 8 kHz gyro output. A period in another unit than s?", "dt_small")]
    return []


def _nearest(scale: float, names: Sequence[str]) -> Tuple[str, float]:
    """The gyro unit whose factor is nearest to scale (in log), and the ratio."""
    best = min(names, key=lambda k: abs(math.log(scale / GYR_SCALES[k])))
    return best, scale / GYR_SCALES[best]


def _integer_valued(g: np.ndarray) -> bool:
    v = g[np.isfinite(g)]
    return v.size > 0 and bool(np.all(v == np.round(v))) and bool(np.any(v != 0))


def _window_means(x: np.ndarray, ok: np.ndarray, L: int) -> Tuple[np.ndarray, np.ndarray]:
    """Means of L-row windows over the rows where ok; (means, window usable)."""
    J = x.shape[0] // L
    xs = np.where(ok[:J * L, None], x[:J * L], 0.0).reshape(J, L, 3)
    cnt = ok[:J * L].reshape(J, L).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = xs.sum(axis=1) / cnt[:, None]
    return m, cnt > 0


def _direction_terms(v: np.ndarray, vok: np.ndarray, wm: np.ndarray, span: np.ndarray,
                     L: int) -> Tuple[float, float, float]:
    """For one sensor that sees an earth-fixed direction (gravity, the
    field): sums over consecutive windows of the measured change of its unit
    direction (dd), the change the gyro predicts (p = d x w dt, the body-frame
    motion of an earth-fixed vector), and their product."""
    vm, ok = _window_means(v, vok, L)
    n = np.linalg.norm(vm, axis=1)
    ok &= np.isfinite(n) & (n > 0)
    d = vm / np.where(ok, n, 1.0)[:, None]
    w = 0.5 * (wm[:-1] + wm[1:])
    pair = ok[:-1] & ok[1:] & np.all(np.isfinite(w), axis=1)
    dd = (d[1:] - d[:-1])[pair]
    p = (np.cross(d[:-1], w) * span[:, None])[pair]
    return float(np.sum(dd * p)), float(np.sum(p * p)), float(np.sum(dd * dd))


def check_first_second(gyr: np.ndarray, acc: np.ndarray, mag: Optional[np.ndarray],
                       mag_ok: Optional[np.ndarray], dt: np.ndarray) -> List[PlausibilityWarning]:
    """The data checks on (about) the first second: float64 arrays gyr,
    acc (N, 3), mag (N, 3) or None with mag_ok (N,) the rows holding a new
    sample, dt (N,) the periods in s."""
    out: List[PlausibilityWarning] = []
    out += _check_gyro(gyr, acc, mag, mag_ok, dt)
    out += _check_acc(acc)
    return out


def _check_acc(acc: np.ndarray) -> List[PlausibilityWarning]:
    n = np.linalg.norm(acc, axis=1)
    n = n[np.isfinite(n)]
    if n.size == 0:
        return []
    # A unit fits when a fifth of the samples are within ACC_TOL of its g
    # (the rest may be motion: linear acceleration spreads |a| both ways).
    for u in ACC_UNITS.values():
        if np.mean(np.abs(n / u - 1.0) <= ACC_TOL) >= 0.2:
            return []
    q1, med, q3 = (float(v) for v in np.percentile(n, [25, 50, 75]))
    if q3 - q1 > 0.25 * med:
        return []  # strong motion: no steady |a| to judge a unit by
    return [PlausibilityWarning(
        f"acc: the accelerometer's |a| over the first second (median {med:.4g}) is within "
        f"{100 * ACC_TOL:.0f} % of 1 g in no unit (g, m/s^2, ft/s^2, cm/s^2, mg, MPU6050 counts "
        "at +-2..16 g): a wrong column, a scaled or badly calibrated sensor? The fusion uses "
        "only its direction, but an |a| far from g is what a unit or column mistake looks "
        "like.", "acc_unit")]


# Resting gyro offsets above this norm are beyond what the robust mode
# learns (bias_clip_rad_s, 5 deg/s per axis): sqrt(3) x 5 deg/s.
GYR_REST_MAX_RAD_S = math.sqrt(3.0) * math.radians(5.0)


def _check_gyro(gyr, acc, mag, mag_ok, dt) -> List[PlausibilityWarning]:
    fin = np.isfinite(gyr).all(axis=1)
    if not fin.any():
        return []
    top = float(np.max(np.abs(gyr[fin])))
    integer = _integer_valued(gyr[fin])
    stats = _gyro_consistency(gyr, acc, mag, mag_ok, dt)
    if top > GYR_FULL_SCALE_RAD_S:
        scale, likely = _gyro_guess(stats, integer, top)
        return [PlausibilityWarning(
            f"gyr: rates up to {top:.4g} rad/s ({math.degrees(top):.4g} deg/s) in the first "
            f"second, beyond any MPU6050 full scale (2000 deg/s = 34.9 rad/s). "
            + _gyro_advice(likely, integer), "gyr_full_scale", scale, likely)]
    rest = _rest_rate(gyr, fin, acc, mag, mag_ok, dt)
    if rest is not None and rest > GYR_REST_MAX_RAD_S:
        scale, likely = _gyro_guess(None, integer, top)
        return [PlausibilityWarning(
            f"gyr: the sensor is still (the gravity{' and field' if mag is not None else ''} "
            f"directions hold within 2 deg over the first second), but the gyro reads "
            f"{rest:.3g} rad/s ({math.degrees(rest):.3g} deg/s): more than any resting offset "
            "the robust mode learns (5 deg/s per axis), and 57 x what a resting offset of "
            f"{rest:.2g} deg/s reads as rad/s. " + _gyro_advice(likely, integer)
            + " If it is rad/s, calibrate the gyro's bias (pyfusion.calibrate_gyro).",
            "gyr_rest", scale, likely)]
    if stats is None:
        return []
    k, P, D, r, sensors = stats
    if P > 0.2 and D < 0.25 * P:
        # The gyro turns the gravity / field directions by far more than
        # they moved (deg/s or counts given as rad/s, in motion).
        scale, likely = _gyro_guess(stats, integer, top)
        return [PlausibilityWarning(
            f"gyr: over the first second the gyro moves the {sensors} direction by "
            f"{math.degrees(P):.3g} deg (rms sum over 50 ms steps) while it moved by "
            f"{math.degrees(D):.3g} deg. " + _gyro_advice(likely, integer),
            "gyr_scale", scale, likely)]
    if D > 0.2 and k > 5.0 and r > 0.7:
        likely = "rad/s" if abs(math.log(k / (180.0 / math.pi))) < math.log(2.0) else None
        return [PlausibilityWarning(
            f"gyr: over the first second the {sensors} direction turned about {k:.3g} x what the "
            "gyro reads: rad/s data scaled as deg/s (a factor 57.3) or a wrong gyro scale?",
            "gyr_scale", k, likely)]
    return []


def _rest_rate(gyr, gok, acc, mag, mag_ok, dt) -> Optional[float]:
    """The gyro's mean rate (rad/s) when the sensor is still over the window:
    the 100 ms means of the gravity (and field) directions within 2 deg of
    their overall mean. Without a magnetometer only the part perpendicular
    to gravity counts (a steady turn about the vertical looks still to an
    accelerometer). None when not still or too short."""
    L = max(1, int(round(0.1 / float(np.median(dt)))))
    if gyr.shape[0] // L < 5:
        return None
    dirs = []
    for v, ok in ((acc, np.isfinite(acc).all(axis=1)),
                  (mag, None if mag is None else
                   np.isfinite(mag).all(axis=1) & (True if mag_ok is None else mag_ok))):
        if v is None or ok is None:
            continue
        m, wok = _window_means(v, ok, L)
        n = np.linalg.norm(m, axis=1)
        wok &= np.isfinite(n) & (n > 0)
        if wok.sum() < 5:
            if v is acc:
                return None
            continue
        d = m[wok] / n[wok, None]
        c = d.mean(axis=0)
        c /= np.linalg.norm(c)
        if np.degrees(np.arccos(np.clip(d @ c, -1.0, 1.0))).max() > 2.0:
            return None
        dirs.append(c)
    w = gyr[gok].mean(axis=0)
    if len(dirs) == 1:
        w = w - dirs[0] * float(w @ dirs[0])
    return float(np.linalg.norm(w))


def _gyro_consistency(gyr, acc, mag, mag_ok, dt):
    """(k, P, D, r, sensors): the factor k that best maps the gyro's predicted
    motion of the gravity (and field) directions onto the measured one, the
    rms sums P (predicted) and D (measured) in rad, their correlation r, and
    which sensors took part; None with too little data."""
    n = gyr.shape[0]
    dtm = float(np.median(dt))
    L = max(1, int(round(0.05 / dtm)))  # 50 ms windows
    J = n // L
    if J < 5:
        return None
    gok = np.isfinite(gyr).all(axis=1)
    wm, wok = _window_means(gyr, gok, L)
    wm = np.where(wok[:, None], wm, np.nan)
    tw = dt[:J * L].reshape(J, L).sum(axis=1)
    span = 0.5 * (tw[:-1] + tw[1:])
    aok = np.isfinite(acc).all(axis=1)
    C, P2, D2 = _direction_terms(acc, aok, wm, span, L)
    sensors = "gravity"
    if mag is not None:
        mok = np.isfinite(mag).all(axis=1) & (mag_ok if mag_ok is not None else True)
        c, p, d = _direction_terms(mag, mok, wm, span, L)
        if p > 0 or d > 0:
            C, P2, D2 = C + c, P2 + p, D2 + d
            sensors = "gravity and field"
    if P2 <= 0:
        return None
    P, D = math.sqrt(P2), math.sqrt(D2)
    r = C / (P * D) if D > 0 else 0.0
    return C / P2, P, D, r, sensors


def _gyro_guess(stats, integer, top) -> Tuple[Optional[float], Optional[str]]:
    """(scale, likely unit): from the consistency fit when it gave a usable
    factor, else from the values (integers: raw counts; else deg/s)."""
    raw = ("raw250", "raw500", "raw1000", "raw2000")
    if stats is not None:
        k, P, D, r, _ = stats
        if P > 0.2 and r > 0.7 and k > 0:
            name, ratio = _nearest(k, ("rad/s", "deg/s") + raw)
            if abs(math.log(ratio)) < math.log(1.6):
                return k, name
    if integer or top > 2000.0 * 1.03:
        # whole numbers, or beyond 2000 deg/s even when read as deg/s
        return None, "raw"
    return math.pi / 180.0, "deg/s"


def _gyro_advice(likely, integer) -> str:
    if likely == "deg/s":
        return ("The gyro is probably in deg/s, given as rad/s: multiply by pi/180 "
                "(numpy.radians).")
    if likely is not None and likely.startswith("raw"):
        fs = ""
        if likely != "raw":
            fs = f" at +-{likely[3:]} deg/s ({math.pi / 180 / GYR_SCALES[likely]:g} LSB per deg/s)"
        return ("The gyro is probably in raw MPU6050 counts" + fs + ", given as rad/s: divide by "
                "the LSB per deg/s of its full scale (131, 65.5, 32.8 or 16.4) and multiply by "
                "pi/180." + (" (The values are whole numbers.)" if integer else ""))
    return "Check the gyro's unit (rad/s expected) and its scale."


class FirstSecond:
    """Collects about the first second of samples a filter sees and runs
    :func:`check_first_second` on them once; state that a copy or a pickle
    of the filter carries along."""

    def __init__(self, dt_s: float) -> None:
        self.need = max(8, int(math.ceil(1.0 / dt_s)))
        self.parts: List[Tuple[np.ndarray, ...]] = []
        self.have = 0
        self.seen_mag = False

    def take(self, gyr: np.ndarray, acc: np.ndarray, mag: Optional[np.ndarray],
             mag_ok: Optional[np.ndarray], dt: np.ndarray) -> Optional[List[PlausibilityWarning]]:
        """Adds rows (float64 copies are kept); returns the findings when
        the window is complete, else None. The gyro's full-scale test runs
        on every part at once (it needs no window)."""
        k = min(gyr.shape[0], self.need - self.have)
        if k <= 0:
            return None
        g = np.array(gyr[:k], np.float64)
        a = np.array(acc[:k], np.float64)
        if mag is None:
            m, mo = np.full((k, 3), np.nan), np.zeros(k, bool)
        else:
            m = np.array(mag[:k], np.float64)
            mo = np.ones(k, bool) if mag_ok is None else np.asarray(mag_ok[:k], bool)
            self.seen_mag = True
        self.parts.append((g, a, m, mo, np.array(dt[:k], np.float64)))
        self.have += k
        if self.have < self.need:
            fin = np.isfinite(g).all(axis=1)
            if fin.any() and float(np.max(np.abs(g[fin]))) > GYR_FULL_SCALE_RAD_S:
                return self.run()
            return None
        return self.run()

    def run(self) -> List[PlausibilityWarning]:
        g, a, m, mo, d = (np.concatenate(x) for x in zip(*self.parts))
        self.parts = []
        self.have = self.need
        return check_first_second(g, a, m if self.seen_mag else None, mo, d)

    @property
    def done(self) -> bool:
        return self.have >= self.need

    def state(self) -> Dict[str, Any]:
        return dict(self.__dict__)
