"""Calibration estimated by the C module (csrc/pf_calib.c), from Python.

Three estimators, each the firmware's streaming accumulator run over an
array (the same C calls in the same order, so the numbers here are the
numbers the device computes from the same samples):

* ``calibrate_gyro``: gyro bias of eq. (1)-(2) from raw int16 counts taken at
  rest; refuses when the samples show motion.
* ``fit_sphere``: the paper's per-axis offset and scale, eq. (3)-(6),
  ``c = (m + o) * g``, minimising U = sum((|c|^2 - G^2)^2).
* ``fit_ellipsoid``: offset plus a symmetric 3x3 soft-iron matrix,
  ``c = W (m + o)``, minimising the same U.

Each returns an object with ``apply``, the quality metrics
(``.quality``: residual rms in percent of G, coverage of directions,
condition of the solve) and ``to_c_header()``. A fit that cannot be trusted
(too few samples, too little coverage, singular) raises
``CalibrationError`` carrying the C status; nothing partial is returned.

Example::

    import numpy as np, pyfusion
    cal = pyfusion.fit_ellipsoid(mag_raw, field=1.0, reject=-4096)  # HMC5883L counts
    print(cal.quality.rms_pct, cal.quality.coverage)
    mag = cal.apply(mag_raw)
    open("mag_cal.h", "w").write(cal.to_c_header("PF_CAL_MAG"))

Command line: ``python -m pyfusion calibrate FILE.csv`` (see README).
"""
from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any, Dict, List, Mapping, NoReturn, Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _calib
from ._validate import as_real
from .sensors import MPU6050_GYRO_LSB_PER_DPS

__all__ = [
    "CalibStatus",
    "CalibrationError",
    "CalibQuality",
    "GyroCalibration",
    "SphereCalibration",
    "EllipsoidCalibration",
    "calibrate_gyro",
    "fit_sphere",
    "fit_ellipsoid",
    "c_header",
    "GYRO_LSB_PER_DPS",
]

# MPU6050 data sheet, full scale in deg/s -> LSB per deg/s (FS_SEL 0..3), from
# the C header's table.
GYRO_LSB_PER_DPS: Dict[int, float] = dict(zip((250, 500, 1000, 2000), MPU6050_GYRO_LSB_PER_DPS))


class CalibStatus(enum.IntEnum):
    """Calibration statuses, the values of ``pf_status_t`` (pf_status.h, -20..-39).

    E_CALIB_PARAM     a parameter is out of range
    E_CALIB_SAMPLE    sample not finite (or absurdly far from the prior): rejected
    E_CALIB_OVERFLOW  sensor overflow (-4096 HMC5883L, +-32767 gyro): rejected
    E_CALIB_FULL      the accumulator holds its maximum number of samples
    E_CALIB_FEW       too few samples
    E_CALIB_MOTION    gyro samples spread above the rest threshold
    E_CALIB_SINGULAR  normal matrix singular or too ill-conditioned
    E_CALIB_SHAPE     the best quadric is not an ellipsoid
    E_CALIB_COVERAGE  the samples' directions cover too little of the sphere
    E_CALIB_RESIDUAL  the residual rms is above the accepted limit
    E_CALIB_AXES      IMU calibration: the rotations turn about too few axes
    E_CALIB_SATURATED IMU calibration: a gyro axis saturated during a motion
    E_CALIB_STUCK     the gyro is stuck or at its rail (an axis reads one value
                      throughout, or a mean beyond any zero-rate offset)
    """

    OK = _calib.STATUS_CODES["OK"]
    E_CALIB_PARAM = _calib.STATUS_CODES["E_CALIB_PARAM"]
    E_CALIB_SAMPLE = _calib.STATUS_CODES["E_CALIB_SAMPLE"]
    E_CALIB_OVERFLOW = _calib.STATUS_CODES["E_CALIB_OVERFLOW"]
    E_CALIB_FULL = _calib.STATUS_CODES["E_CALIB_FULL"]
    E_CALIB_FEW = _calib.STATUS_CODES["E_CALIB_FEW"]
    E_CALIB_MOTION = _calib.STATUS_CODES["E_CALIB_MOTION"]
    E_CALIB_SINGULAR = _calib.STATUS_CODES["E_CALIB_SINGULAR"]
    E_CALIB_SHAPE = _calib.STATUS_CODES["E_CALIB_SHAPE"]
    E_CALIB_COVERAGE = _calib.STATUS_CODES["E_CALIB_COVERAGE"]
    E_CALIB_RESIDUAL = _calib.STATUS_CODES["E_CALIB_RESIDUAL"]
    E_CALIB_AXES = _calib.STATUS_CODES["E_CALIB_AXES"]
    E_CALIB_SATURATED = _calib.STATUS_CODES["E_CALIB_SATURATED"]
    E_CALIB_STUCK = _calib.STATUS_CODES["E_CALIB_STUCK"]


class CalibrationError(ValueError):
    """A fit the C module refused; ``.status`` is the ``CalibStatus``;
    ``.quality``, when set, what the solve saw before it refused."""

    def __init__(self, status: int, message: str) -> None:
        self.status = CalibStatus(status)
        self.quality: Any = None
        super().__init__(f"{self.status.name}: {message}")


_WHY = {
    CalibStatus.E_CALIB_FEW: "too few usable samples",
    CalibStatus.E_CALIB_MOTION: "the gyro samples show motion (or saturation); keep the sensor still",
    CalibStatus.E_CALIB_STUCK: ("the gyro is stuck or at its rail: an axis reads the same count in every "
                                "sample (a working MPU6050 shows rate noise), or the samples rest around "
                                "a mean beyond the 40 deg/s zero-rate offset of the data sheet; the "
                                "sensor, its supply or its bus is faulty"),
    CalibStatus.E_CALIB_SINGULAR: "the samples do not determine the fit (identical, on a plane, or too ill-conditioned)",
    CalibStatus.E_CALIB_SHAPE: "the samples do not lie on an ellipsoid",
    CalibStatus.E_CALIB_COVERAGE: "the samples cover too little of the sphere of directions; rotate the sensor through more orientations",
    CalibStatus.E_CALIB_PARAM: "a parameter is out of range",
    CalibStatus.E_CALIB_RESIDUAL: "the samples lie far from any sphere/ellipsoid (residual above max_rms_pct): motion, disturbance, or samples from one pose only",
}


@dataclasses.dataclass(frozen=True)
class CalibQuality:
    """How good a field fit is (``pf_calib_quality_t``).

    rms_pct         rms of |c|/G - 1 over the samples, percent (first order, from U)
    coverage        3 x smallest eigenvalue of the covariance of the calibrated
                    directions: 1 whole sphere evenly, 0.25 hemisphere, 0 plane
    mean_dir        |mean calibrated direction|: 0 balanced, 1 a single pose
    condition       eigenvalue ratio of the (centred, scaled) linear normal matrix
    rms_linear_pct  rms_pct of the linear solution before Gauss-Newton refinement
    n, n_rejected   samples used / rejected (non-finite or overflow)
    iterations      Gauss-Newton steps taken on the exact objective
    """

    rms_pct: float
    coverage: float
    mean_dir: float
    condition: float
    rms_linear_pct: float
    n: int
    n_rejected: int
    iterations: int


def _f32(x: float) -> str:
    """A float32 value as a C literal that reads back to the same float."""
    v = float(np.float32(x))
    if not math.isfinite(v):
        raise ValueError("non-finite constant cannot go into a C header")
    s = "%.9g" % v  # 9 significant digits read back to the same float32
    if "e" not in s and "." not in s:
        s += ".0"
    return s + "f"


def _quality_c(q: CalibQuality) -> str:
    return "{ %s, %s, %s, %s, %s, %du, %du, %du }" % (
        _f32(q.rms_pct), _f32(q.coverage), _f32(q.mean_dir), _f32(q.condition),
        _f32(q.rms_linear_pct), q.n, q.n_rejected, q.iterations)


def _xyz(v: Any) -> Tuple[float, float, float]:
    """Three components as Python floats (the C call's float arguments)."""
    x, y, z = (float(c) for c in v)
    return x, y, z


def _vec_c(v: Any) -> str:
    return "{ %s, %s, %s }" % tuple(_f32(x) for x in v)


def _check_name(name: Any) -> str:
    if not (isinstance(name, str) and name and (name[0].isalpha() or name[0] == "_")
            and all(ch.isalnum() or ch == "_" for ch in name)):
        raise ValueError(f"name: {name!r} is not a C identifier")
    return name


def c_header(calibrations: Mapping[str, "_Calibration"], guard: str = "PF_CALIBRATION_H",
             comment: Optional[str] = None) -> str:
    """One C header declaring ``static const`` constants for several calibrations.

    ``calibrations`` maps C identifiers to calibration objects, e.g.
    ``{"PF_CAL_GYRO": gyro, "PF_CAL_ACC": acc, "PF_CAL_MAG": mag}``. The
    header includes ``pf_calib.h``; each constant is the struct the matching
    ``pf_calib_*_apply`` takes, with float32 values written exactly.
    """
    _check_name(guard)
    lines = ["/*", " * Calibration constants generated by pyfusion (pyfusion.calib)."]
    if comment:
        lines += [" * " + ln for ln in str(comment).splitlines()]
    lines += [" */", f"#ifndef {guard}", f"#define {guard}", "", '#include "pf_calib.h"', ""]
    for name, cal in calibrations.items():
        lines += cal._c_decl(_check_name(name)) + [""]
    lines += [f"#endif /* {guard} */", ""]
    return "\n".join(lines)


class _Calibration:
    def _affine_args(self) -> Tuple[str, List[float], Any]:
        raise NotImplementedError

    def _c_decl(self, name: str) -> List[str]:
        raise NotImplementedError

    def to_c_header(self, name: str = "PF_CAL", guard: Optional[str] = None) -> str:
        """A standalone C header with this calibration as ``static const`` ``name``."""
        return c_header({name: self}, guard or (_check_name(name) + "_H"))

    def affine(self) -> Tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The calibration as ``(b, M)`` with ``c = M @ (raw - b)`` (float32
        values as float64 arrays, shapes (3,) and (3, 3)): the one form the
        device stores for every sensor (``pf_calib_affine_t``)."""
        b, m = _calib.affine_from(*self._affine_args())
        return np.array(b, dtype=np.float64), np.array(m, dtype=np.float64)

    def apply_affine(self, raw: ArrayLike) -> NDArray[np.float64]:
        """``raw`` (N, 3) through ``pf_calib_affine_apply`` with :meth:`affine`."""
        b, m = self.affine()
        r = _as_rows(raw, "raw")
        out = np.empty(r.shape, np.float32)
        _calib.affine_apply(r, *_xyz(b), np.ascontiguousarray(m, np.float32), out)
        return out.astype(np.float64)


@dataclasses.dataclass(frozen=True)
class GyroCalibration(_Calibration):
    """Gyro bias, eq. (1)-(2): ``rate_rad_s = (raw - bias_lsb) * gain_rad_s_lsb``."""

    bias_lsb: np.ndarray
    gain_rad_s_lsb: float
    std_lsb: np.ndarray
    n: int
    full_scale_dps: int

    def apply(self, raw: ArrayLike) -> NDArray[np.float64]:
        """Raw int16 counts (N, 3) -> rad/s (N, 3), float64 of the C float32 result."""
        r = _as_int16_rows(raw, "raw")
        out = np.empty(r.shape, np.float32)
        _calib.gyro_apply(r, *_xyz(self.bias_lsb), float(self.gain_rad_s_lsb), out)
        return out.astype(np.float64)

    def _affine_args(self) -> Tuple[str, List[float], Any]:
        return "gyro", [float(v) for v in self.bias_lsb], float(self.gain_rad_s_lsb)

    @property
    def bias_rad_s(self) -> NDArray[np.float64]:
        """The bias in rad/s: bias_lsb times the gain."""
        return np.asarray(self.bias_lsb, dtype=np.float64) * float(self.gain_rad_s_lsb)

    def _c_decl(self, name: str) -> List[str]:
        return [
            f"/* Gyro bias, eq. (1)-(2): rate = (raw - bias) * gain. MPU6050 +-{self.full_scale_dps} deg/s;",
            f" * {self.n} samples at rest, per-axis std {', '.join('%.2f' % s for s in self.std_lsb)} LSB. */",
            f"static const pf_calib_gyro_result_t {name} = {{ {_vec_c(self.bias_lsb)}, "
            f"{_f32(self.gain_rad_s_lsb)}, {_vec_c(self.std_lsb)}, {self.n}u }};",
        ]


@dataclasses.dataclass(frozen=True)
class SphereCalibration(_Calibration):
    """The paper's model, eq. (3): ``c = (m + offset) * gain`` per axis, |c| ~ field."""

    offset: np.ndarray
    gain: np.ndarray
    field: float
    quality: CalibQuality

    def _affine_args(self) -> Tuple[str, List[float], Any]:
        return "sphere", [float(v) for v in self.offset], [float(v) for v in self.gain]

    @property
    def matrix(self) -> NDArray[np.float64]:
        """The 3x3 correction matrix, diag(gain)."""
        return np.diag(np.asarray(self.gain, dtype=np.float64))

    def apply(self, samples: ArrayLike) -> NDArray[np.float64]:
        """Samples (N, 3) in the fitted unit -> calibrated (N, 3), by the C apply."""
        m = _as_rows(samples, "samples")
        out = np.empty(m.shape, np.float32)
        _calib.sphere_apply(m, *_xyz(self.offset), *_xyz(self.gain), out)
        return out.astype(np.float64)

    def residual_pct(self, samples: ArrayLike) -> NDArray[np.float64]:
        """Exact per-sample |c|/field - 1 in percent (float64, from ``apply``)."""
        return (np.linalg.norm(self.apply(samples), axis=1) / self.field - 1.0) * 100.0

    def _c_decl(self, name: str) -> List[str]:
        q = self.quality
        return [
            f"/* Sphere fit (paper eq. (3)-(6)): c = (m + offset) * gain, |c| = {self.field:g}.",
            f" * rms {q.rms_pct:.3f} % of G, coverage {q.coverage:.2f}, condition {q.condition:.3g}, "
            f"{q.n} samples ({q.n_rejected} rejected). */",
            f"static const pf_calib_sphere_t {name} = {{ {_vec_c(self.offset)}, {_vec_c(self.gain)},",
            f"    {_quality_c(q)} }};",
        ]


@dataclasses.dataclass(frozen=True)
class EllipsoidCalibration(_Calibration):
    """Offset and symmetric soft-iron matrix: ``c = matrix @ (m + offset)``, |c| ~ field."""

    offset: np.ndarray
    matrix: np.ndarray
    field: float
    quality: CalibQuality

    def _affine_args(self) -> Tuple[str, List[float], Any]:
        return ("ellipsoid", [float(v) for v in self.offset],
                [[float(v) for v in row] for row in self.matrix])

    def apply(self, samples: ArrayLike) -> NDArray[np.float64]:
        """Samples (N, 3) in the fitted unit -> calibrated (N, 3), by the C apply."""
        m = _as_rows(samples, "samples")
        out = np.empty(m.shape, np.float32)
        w = np.ascontiguousarray(self.matrix, dtype=np.float32)
        _calib.ellipsoid_apply(m, *_xyz(self.offset), w, out)
        return out.astype(np.float64)

    def residual_pct(self, samples: ArrayLike) -> NDArray[np.float64]:
        """Exact per-sample |c|/field - 1 in percent (float64, from ``apply``)."""
        return (np.linalg.norm(self.apply(samples), axis=1) / self.field - 1.0) * 100.0

    def _c_decl(self, name: str) -> List[str]:
        q = self.quality
        rows = ", ".join(_vec_c(r) for r in self.matrix)
        return [
            f"/* Ellipsoid fit: c = W (m + offset), W symmetric, |c| = {self.field:g}.",
            f" * rms {q.rms_pct:.3f} % of G, coverage {q.coverage:.2f}, condition {q.condition:.3g}, "
            f"{q.n} samples ({q.n_rejected} rejected). */",
            f"static const pf_calib_ellipsoid_t {name} = {{ {_vec_c(self.offset)},",
            f"    {{ {rows} }},",
            f"    {_quality_c(q)} }};",
        ]


# ---- argument checking -------------------------------------------------------

def _as_array(value: Any, name: str) -> np.ndarray:
    try:
        arr = np.asarray(value)
    except Exception as exc:
        raise TypeError(f"{name}: cannot be converted to an array ({exc})") from None
    if arr.dtype == object or arr.dtype == np.bool_ or not (
            np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"{name}: expected a numeric array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (N, 3), got {arr.shape}")
    return arr


def _as_rows(value: Any, name: str) -> NDArray[np.float32]:
    arr = _as_array(value, name)
    with np.errstate(over="ignore"):
        out = np.ascontiguousarray(arr, dtype=np.float32)
    bad = ~np.isfinite(out).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}: row {i} is not finite in float32 ({arr[i].tolist()}); "
                         f"{int(bad.sum())} such rows")
    return out


def _as_int16_rows(value: Any, name: str, n: Optional[int] = None) -> NDArray[np.int16]:
    """Raw sensor counts (N, 3) as C-contiguous int16 (N == n when given)."""
    arr = _as_array(value, name)
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name}: expected {n} rows (one per IMU sample), got {arr.shape[0]}")
    if np.issubdtype(arr.dtype, np.floating):
        if not np.isfinite(arr).all() or (arr != np.round(arr)).any():
            raise ValueError(f"{name}: raw counts must be integers")
    if arr.size and (arr.min() < -32768 or arr.max() > 32767):
        raise ValueError(f"{name}: raw counts must lie in the int16 range -32768..32767")
    return np.ascontiguousarray(arr, dtype=np.int16)


def _as_uint(value: Any, name: str, lo: int, hi: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name}: expected an integer, got {type(value).__name__}")
    if not lo <= int(value) <= hi:
        raise ValueError(f"{name}: must lie in {lo}..{hi}, got {value}")
    return int(value)


def _as_pos(value: Any, name: str) -> float:
    v = as_real(value, name)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name}: must be finite and > 0, got {value}")
    return v


# ---- estimators --------------------------------------------------------------

def calibrate_gyro(raw: ArrayLike, full_scale_dps: int = 250, max_std_dps: float = 0.25,
                   min_samples: int = 200) -> GyroCalibration:
    """Gyro bias from raw MPU6050 counts taken at rest, eq. (1)-(2).

    Parameters
    ----------
    raw : array (N, 3) of int16 counts (GYRO_XOUT..ZOUT).
    full_scale_dps : 250, 500, 1000 or 2000, the GYRO_CONFIG range; sets the
        data-sheet gain (131 / 65.5 / 32.8 / 16.4 LSB per deg/s).
    max_std_dps : rest threshold on each axis's standard deviation, deg/s
        (default 0.25 = 5 x the data sheet's 0.05 deg/s rms noise).
    min_samples : fewest samples accepted (default 200).

    Raises ``CalibrationError`` (E_CALIB_MOTION, E_CALIB_FEW, E_CALIB_STUCK)
    when the bias cannot be trusted; saturated samples (+-32767/-32768) count
    as motion. E_CALIB_STUCK is a faulty sensor, not a bias: an axis that
    reads one count throughout (the data sheet's rate noise rules that out at
    every range), every sample at the rail, or a resting spread around a mean
    beyond the data sheet's largest zero-rate offset (40 deg/s).
    """
    r = _as_int16_rows(raw, "raw")
    if full_scale_dps not in GYRO_LSB_PER_DPS:
        raise ValueError(f"full_scale_dps: must be one of 250, 500, 1000, 2000, got {full_scale_dps}")
    fs_sel = sorted(GYRO_LSB_PER_DPS).index(full_scale_dps)
    max_std = _as_pos(max_std_dps, "max_std_dps")
    min_n = _as_uint(min_samples, "min_samples", 2, _calib.GYRO_MAX_SAMPLES)
    if r.shape[0] > _calib.GYRO_MAX_SAMPLES:
        raise ValueError(f"raw: at most {_calib.GYRO_MAX_SAMPLES} samples, got {r.shape[0]}")
    core = _calib.GyroCore(fs_sel, max_std, min_n)
    st = np.empty(r.shape[0], np.int8)
    core.add_batch(r, st)
    status, res = core.solve()
    if status != 0 or res is None:
        raise CalibrationError(status, _WHY.get(CalibStatus(status), "") +
                               f" ({core.n} samples, {core.n_saturated} saturated)")
    return GyroCalibration(np.array(res["bias_lsb"]), res["gain_rad_s_lsb"], np.array(res["std_lsb"]),
                           int(res["n"]), int(full_scale_dps))


def _accumulate(samples: ArrayLike, prior: Optional[Tuple[ArrayLike, float]],
                reject: Optional[float]) -> _calib.FitCore:
    m = _as_rows(samples, "samples")
    if reject is None:
        rej = math.nan
        keep = np.ones(m.shape[0], bool)
    else:
        rej = float(np.float32(as_real(reject, "reject")))
        keep = ~(m == rej).any(axis=1)
    if prior is None:
        # Batch: the midrange centre and the mean half-range radius, the best
        # conditioning the data allow. The device takes a prior instead.
        good = m[keep]
        if good.shape[0] == 0:
            raise CalibrationError(CalibStatus.E_CALIB_FEW, "no usable samples")
        lo, hi = good.min(axis=0).astype(np.float64), good.max(axis=0).astype(np.float64)
        centre = 0.5 * (lo + hi)
        radius = float(np.mean(0.5 * (hi - lo)))
        if not radius > 0.0:
            # All samples identical: any positive radius; the C solve then
            # refuses the fit as singular.
            radius = max(float(np.max(np.abs(centre))), 1.0)
    else:
        try:
            centre, radius = prior
        except (TypeError, ValueError):
            raise TypeError("prior: expected (centre (3,), radius) or None") from None
        centre = np.asarray(centre, dtype=np.float64).reshape(-1)
        if centre.shape != (3,) or not np.isfinite(centre).all():
            raise ValueError(f"prior: centre must be 3 finite numbers, got {centre}")
        radius = as_real(radius, "prior radius")
        if not (radius >= 0.0 and math.isfinite(radius)):
            raise ValueError(f"prior: radius must be finite and >= 0 (0 = first sample), got {radius}")
    core = _calib.FitCore(float(centre[0]), float(centre[1]), float(centre[2]), float(radius), rej)
    if core.init_status != 0:
        raise CalibrationError(core.init_status, "prior out of range")
    if m.shape[0] > _calib.FIT_MAX_SAMPLES:
        raise ValueError(f"samples: at most {_calib.FIT_MAX_SAMPLES} samples, got {m.shape[0]}")
    st = np.empty(m.shape[0], np.int8)
    core.add_batch(m, st)
    return core


def _solve_args(field: float, min_samples: Optional[int], min_coverage: float, max_condition: float,
                iterations: int, max_rms_pct: float) -> Tuple[float, int, float, float, int, float]:
    f = _as_pos(field, "field")
    mn = 0 if min_samples is None else _as_uint(min_samples, "min_samples", 10, _calib.FIT_MAX_SAMPLES)
    cov = as_real(min_coverage, "min_coverage")
    if not 0.0 <= cov <= 1.0:
        raise ValueError(f"min_coverage: must lie in [0, 1], got {min_coverage}")
    cond = _as_pos(max_condition, "max_condition")
    if not cond > 1.0:
        raise ValueError(f"max_condition: must be > 1, got {max_condition}")
    it = _as_uint(iterations, "iterations", 0, 100)
    rms = _as_pos(max_rms_pct, "max_rms_pct")
    return f, mn, cov, cond, it, rms


def _raise(status: int, core: _calib.FitCore) -> NoReturn:
    raise CalibrationError(status, _WHY.get(CalibStatus(status), "") +
                           f" ({core.n} samples used, {core.n_nonfinite + core.n_overflow} rejected)")


def _doc_common() -> str:
    return """
    Parameters
    ----------
    samples : array (N, 3), raw counts or scaled values (any unit).
    field : G, the length a calibrated vector should have, in output units
        (1.0 = g or normalised; 9.80665 for m/s^2; 54.2 for uT).
    reject : a value marking sensor overflow on any axis (HMC5883L raw: -4096);
        such samples are skipped and counted in ``quality.n_rejected``.
    prior : None, or (centre (3,), radius) in sample units: what the device
        centres and scales its sums with (radius 0 = the first sample's
        distance). None chooses the midrange centre and half-range radius of
        the data (best conditioning). The fit does not depend on it beyond
        float rounding.
    min_samples : fewest samples accepted (default: sphere 100, ellipsoid 150).
    min_coverage : least accepted ``quality.coverage`` in [0, 1] (default 0.1).
    max_condition : largest accepted condition number (default 1e4).
    iterations : Gauss-Newton steps on the exact objective (0 = linear only).
    max_rms_pct : largest accepted ``quality.rms_pct`` (default 5 %).

    Raises ``CalibrationError`` (E_CALIB_FEW, E_CALIB_SINGULAR, E_CALIB_SHAPE,
    E_CALIB_COVERAGE, E_CALIB_RESIDUAL) when the fit cannot be trusted, ValueError/TypeError for
    malformed arguments (non-finite samples are an error, not skipped).
    """


def fit_sphere(samples: ArrayLike, field: float = 1.0, *, reject: Optional[float] = None,
               prior: Optional[Tuple[ArrayLike, float]] = None, min_samples: Optional[int] = None,
               min_coverage: float = 0.1, max_condition: float = 1e4, iterations: int = 8,
               max_rms_pct: float = 5.0) -> SphereCalibration:
    core = _accumulate(samples, prior, reject)
    status, res = core.solve_sphere(*_solve_args(field, min_samples, min_coverage, max_condition,
                                                 iterations, max_rms_pct))
    if status != 0 or res is None:
        _raise(status, core)
    return SphereCalibration(np.array(res["offset"]), np.array(res["gain"]), float(field),
                             CalibQuality(**res["quality"]))


def fit_ellipsoid(samples: ArrayLike, field: float = 1.0, *, reject: Optional[float] = None,
                  prior: Optional[Tuple[ArrayLike, float]] = None, min_samples: Optional[int] = None,
                  min_coverage: float = 0.1, max_condition: float = 1e4, iterations: int = 8,
                  max_rms_pct: float = 5.0) -> EllipsoidCalibration:
    core = _accumulate(samples, prior, reject)
    status, res = core.solve_ellipsoid(*_solve_args(field, min_samples, min_coverage,
                                                    max_condition, iterations, max_rms_pct))
    if status != 0 or res is None:
        _raise(status, core)
    return EllipsoidCalibration(np.array(res["offset"]), np.array(res["w"]), float(field),
                                CalibQuality(**res["quality"]))


fit_sphere.__doc__ = """The paper's fit, eq. (3)-(6): per-axis offset o and gain g with
    c = (m + o) * g minimising U = sum((|c|^2 - G^2)^2); returns ``SphereCalibration``.
    """ + _doc_common()
fit_ellipsoid.__doc__ = """Full ellipsoid fit: offset o and symmetric matrix W with
    c = W (m + o) minimising the same U; returns ``EllipsoidCalibration``.
    """ + _doc_common()
