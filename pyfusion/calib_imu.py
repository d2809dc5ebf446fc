"""IMU calibration beyond the paper (csrc/pf_calib_imu.c), from Python.

``calibrate_imu`` fits, from one session of static poses joined by
rotations (hand-held, about 2 minutes, 12 poses or more), the MPU6050 gyro's
full 3x3 (sensitivity and cross-axis) plus bias and the accelerometer's
9-parameter model (bias, scale, misalignment), in the style of Tedaldi,
Pretto and Menegatti (ICRA 2014): the accelerometer from |a| = G at every
pose, the gyro by integrating it between consecutive poses and matching the
change of the gravity direction, and of the magnetic field's direction as a
second reference (so rotations about gravity are seen too).

It runs the firmware's streaming estimator over the arrays (the same C calls
in the same order), so the numbers are the ones the device computes. Each
sensor's result is one affine map ``c = M (raw - b)`` (``pf_calib_affine_t``):
the gyro's from counts to rad/s in the accelerometer's frame, the
accelerometer's to ``acc_field`` units, and the magnetometer's calibration
turned into the same frame.

Example::

    cal = pyfusion.calibrate_imu(imu_raw[:, 4:7], imu_raw[:, 0:3], dt_s=0.005,
                                 mag_raw=mag_raw, mag_new=mag_new,
                                 gyro_fs_dps=500, accel_fs_g=8)
    gyr, acc = cal.apply(imu_raw[:, 4:7], imu_raw[:, 0:3])
    print(cal.quality.rms_deg, cal.quality.axis_coverage)
    open("imu_cal.h", "w").write(cal.to_c_header("PF_CAL"))   # PF_CAL_GYRO, PF_CAL_ACC, ...
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _calib_imu, calib
from ._validate import as_real
from .calib import CalibrationError, CalibStatus

__all__ = [
    "AffineCalibration",
    "ImuQuality",
    "ImuCalibration",
    "calibrate_imu",
    "IMU_MAX_POSES",
    "IMU_MIN_POSES",
]

#: Most poses the device's state keeps (PF_CALIB_IMU_MAX_POSES); later poses are ignored.
IMU_MAX_POSES: int = _calib_imu.MAX_POSES
#: Fewest poses calibrate_imu accepts by default (min_poses).
IMU_MIN_POSES: int = 12
ACCEL_FS_G: Tuple[int, ...] = (2, 4, 8, 16)


@dataclasses.dataclass(frozen=True)
class AffineCalibration(calib._Calibration):
    """One sensor's calibration as ``c = m @ (raw - b)`` (``pf_calib_affine_t``).

    sensor  "gyro" (counts -> rad/s), "acc" (counts -> acc_field units) or
            "mag" (raw -> the magnetometer fit's unit)
    """

    b: np.ndarray
    m: np.ndarray
    sensor: str
    unit: str
    field: float = 1.0  # |c| the fit normalised to (the accelerometer's acc_field)

    def affine(self) -> Tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(b, M)`` as float64 copies of the float32 values."""
        return (np.array(self.b, dtype=np.float64), np.array(self.m, dtype=np.float64))

    def apply(self, raw: ArrayLike) -> NDArray[np.float64]:
        """Raw samples (N, 3) -> calibrated (N, 3) by ``pf_calib_affine_apply``."""
        return self.apply_affine(raw)

    def _affine_args(self) -> Tuple[str, List[float], Any]:
        raise TypeError("AffineCalibration stores its affine form itself")

    def _c_decl(self, name: str) -> List[str]:
        rows = ", ".join(calib._vec_c(r) for r in self.m)
        return [
            f"/* {self.sensor}: c = M (raw - b), {self.unit}. */",
            f"static const pf_calib_affine_t {name} = {{ {calib._vec_c(self.b)},",
            f"    {{ {rows} }} }};",
        ]


@dataclasses.dataclass(frozen=True)
class ImuQuality:
    """How good the fit is (``pf_calib_imu_quality_t``).

    rms_deg           rms of the gravity-direction residuals between consecutive
                      poses after the fit, deg
    rms_before_deg    the same through the data-sheet gain (before calibration)
    mag_rms_deg       rms of the field-direction residuals after the fit (0: no mag)
    acc_rms_pct       rms of |a_c| / G - 1 over the poses, percent
    axis_coverage     3 x smallest eigenvalue / trace of the motions' sum of w w^T:
                      1 rotations about every axis alike, 0 about one axis
    pose_coverage     3 x smallest eigenvalue of the covariance of the poses'
                      gravity directions: 1 whole sphere, 0 a plane
    condition         eigenvalue ratio of the gyro fit's scaled normal matrix
    max_pose_std_dps  largest per-axis gyro standard deviation over the poses
    mag_rotation_deg  angle of the fitted rotation of the magnetometer frame
    n_poses, n_motions  poses and motions used
    n_moving          poses whose gyro spread exceeds max_std_dps
    n_unsteady        holds in which the body never kept still (no pose kept)
    n_split           holds that kept more than one pose (moved after keeping still)
    n_saturated       motions with a saturated gyro axis
    iterations        Levenberg-Marquardt steps
    """

    rms_deg: float
    rms_before_deg: float
    mag_rms_deg: float
    acc_rms_pct: float
    axis_coverage: float
    pose_coverage: float
    condition: float
    max_pose_std_dps: float
    mag_rotation_deg: float
    n_poses: int
    n_motions: int
    n_moving: int
    n_unsteady: int
    n_split: int
    n_saturated: int
    iterations: int


@dataclasses.dataclass(frozen=True)
class ImuCalibration:
    """Gyro 3x3 + bias, accelerometer 9-parameter model (and the magnetometer
    calibration in the accelerometer's frame), each an ``AffineCalibration``."""

    gyro: AffineCalibration
    acc: AffineCalibration
    mag: Optional[AffineCalibration]
    quality: ImuQuality
    dt_s: float
    gyro_fs_dps: int
    accel_fs_g: int
    acc_field: float
    notes: Tuple[str, ...] = ()

    def apply(self, gyro_raw: ArrayLike, acc_raw: ArrayLike,
              mag_raw: Optional[ArrayLike] = None) -> Tuple[NDArray[np.float64], ...]:
        """Raw counts -> (gyro rad/s, accelerometer in acc_field units), each
        (N, 3), plus the magnetometer when ``mag_raw`` is given (and a
        magnetometer calibration is part of this one)."""
        out = (self.gyro.apply(gyro_raw), self.acc.apply(acc_raw))
        if mag_raw is None:
            return out
        if self.mag is None:
            raise ValueError("mag_raw: this calibration has no magnetometer part")
        return out + (self.mag.apply(mag_raw),)

    def affine(self) -> Dict[str, Tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """``{"gyro": (b, M), "acc": (b, M)[, "mag": (b, M)]}``: what the
        device's calibration file stores per sensor."""
        out = {"gyro": self.gyro.affine(), "acc": self.acc.affine()}
        if self.mag is not None:
            out["mag"] = self.mag.affine()
        return out

    def with_gyro_bias(self, bias_lsb: ArrayLike) -> ImuCalibration:
        """The same calibration with the gyro offset replaced, e.g. by a bias
        measured at rest at start-up (``calibrate_gyro(...).bias_lsb``): the
        3x3 is a property of the chip, the bias drifts with time and
        temperature."""
        b = np.asarray(bias_lsb, dtype=np.float64).reshape(-1)
        if b.shape != (3,) or not np.isfinite(b).all():
            raise ValueError(f"bias_lsb: expected 3 finite numbers, got {bias_lsb!r}")
        g = dataclasses.replace(self.gyro, b=b.astype(np.float32).astype(np.float64))
        return dataclasses.replace(self, gyro=g)

    def to_c_header(self, name: str = "PF_CAL", guard: Optional[str] = None) -> str:
        """A C header with ``static const pf_calib_affine_t`` constants
        ``<name>_GYRO``, ``<name>_ACC`` (and ``<name>_MAG``)."""
        return calib.c_header({name: self}, guard or (calib._check_name(name) + "_H"))  # type: ignore[dict-item]

    def _c_decl(self, name: str) -> List[str]:
        q = self.quality
        lines = [
            f"/* IMU calibration from {q.n_poses} poses and {q.n_motions} motions: gravity "
            f"residual {q.rms_deg:.3f} deg rms",
            f" * (data-sheet gain: {q.rms_before_deg:.3f}), axis coverage {q.axis_coverage:.2f}, "
            f"condition {q.condition:.3g}, accelerometer rms {q.acc_rms_pct:.3f} %. */",
        ]
        parts = [("GYRO", self.gyro), ("ACC", self.acc)]
        if self.mag is not None:
            parts.append(("MAG", self.mag))
        for suffix, cal in parts:
            lines += cal._c_decl(calib._check_name(f"{name}_{suffix}"))
        return lines


# ---- arguments -----------------------------------------------------------------

def _choice(value: Any, name: str, options: Sequence[Any]) -> int:
    if isinstance(value, (bool, np.bool_)) or value not in options:
        raise ValueError(f"{name}: must be one of {', '.join(str(o) for o in options)}, got {value!r}")
    return options.index(value)


def _mag_affine(mag_calibration: Any) -> Tuple[NDArray[np.float64], NDArray[np.float64]]:
    if isinstance(mag_calibration, calib._Calibration):
        b, m = mag_calibration.affine()
    else:
        try:
            b, m = mag_calibration
        except (TypeError, ValueError):
            raise TypeError("mag_calibration: expected a calibration object or (b, M)") from None
    b = np.asarray(b, dtype=np.float64).reshape(-1)
    m = np.asarray(m, dtype=np.float64)
    if b.shape != (3,) or m.shape != (3, 3) or not (np.isfinite(b).all() and np.isfinite(m).all()):
        raise ValueError("mag_calibration: b must be 3 and M 3x3 finite numbers")
    return b, m


_WHY = {
    CalibStatus.E_CALIB_PARAM: "a parameter is out of range",
    CalibStatus.E_CALIB_SINGULAR: "the poses and rotations do not determine the calibration "
                                  "(normal matrix singular or above max_condition)",
}


def _refusal(status: int, q: ImuQuality, p: Dict[str, Any]) -> str:
    s = CalibStatus(status)
    if s == CalibStatus.E_CALIB_FEW:
        return (f"too few static poses: {q.n_poses}, at least {p['min_poses']} needed; hold the "
                f"device still for {p['min_pose_s']:g} s or more at each of at least "
                f"{p['min_poses']} orientations")
    if s == CalibStatus.E_CALIB_MOTION:
        if q.n_moving:
            return (f"motion during a static pose: {q.n_moving} pose(s) with a gyro standard "
                    f"deviation up to {q.max_pose_std_dps:.3f} deg/s (limit "
                    f"{p['max_std_dps']:g}); set the device down, do not hold it")
        if q.n_split:
            return (f"motion during the static poses: {q.n_split} hold(s) broke up into several "
                    f"poses (the device moved while held: a hand's tremor or a bump); set the "
                    f"device down at each pose")
        return (f"motion during the static poses: {q.n_unsteady} hold(s) never kept still "
                f"(a hand's tremor), leaving {q.n_poses} poses; set the device down at each pose")
    if s == CalibStatus.E_CALIB_SATURATED:
        return (f"gyro saturation during a motion: {q.n_saturated} motion(s) turned faster than "
                f"+-{p['gyro_fs_dps']} deg/s; turn slower or use a larger gyro full scale")
    if s == CalibStatus.E_CALIB_AXES:
        return (f"rotations about too few axes: axis coverage {q.axis_coverage:.3f} (at least "
                f"{p['min_axis_coverage']:g}); turn the device about every axis between poses "
                f"(tumble, roll and yaw), not about one")
    if s == CalibStatus.E_CALIB_RESIDUAL:
        return (f"the poses do not agree with the rotations or with gravity: residual "
                f"{q.rms_deg:.3f} deg rms (limit {p['max_rms_deg']:g}), accelerometer "
                f"{q.acc_rms_pct:.3f} % rms; check dt_s and the full-scale settings")
    if s == CalibStatus.E_CALIB_COVERAGE:
        return "the poses' gravity directions cover too little of the sphere"
    return _WHY.get(s, s.name)


def calibrate_imu(gyro_raw: ArrayLike, acc_raw: ArrayLike, dt_s: float, *,
                  mag_raw: Optional[ArrayLike] = None, mag_new: Optional[ArrayLike] = None,
                  mag_calibration: Any = None, gyro_fs_dps: int = 250, accel_fs_g: int = 2,
                  acc_field: float = 1.0, mag_reject: Optional[int] = -4096,
                  still_dps: float = 0.5, still_g: float = 0.05, settle_s: float = 0.1,
                  min_pose_s: float = 0.5, min_poses: int = IMU_MIN_POSES,
                  max_std_dps: float = 0.25, min_axis_coverage: float = 0.1,
                  max_condition: float = 1e4, iterations: int = 20, mag_weight: float = 1.0,
                  max_rms_deg: float = 0.5) -> ImuCalibration:
    """Gyro 3x3 + bias and accelerometer 9-parameter calibration from a
    session of static poses joined by rotations; returns ``ImuCalibration``.

    Parameters
    ----------
    gyro_raw, acc_raw : (N, 3) raw MPU6050 counts (int16), one row per IMU sample.
    dt_s : IMU sample period, s.
    mag_raw : optional (N, 3) raw magnetometer counts held per IMU sample, with
        ``mag_new`` (N,) bool marking the rows where a new sample arrived
        (default: every row). Its field direction is the second reference.
    mag_calibration : the magnetometer's calibration (an ``EllipsoidCalibration``
        or any calibration with ``affine()``, or ``(b, M)``); None fits an
        ellipsoid to ``mag_raw`` (the same session covers the sphere).
    gyro_fs_dps : 250, 500, 1000 or 2000 (GYRO_CONFIG); the data-sheet gain is
        the starting point.
    accel_fs_g : 2, 4, 8 or 16 (ACCEL_CONFIG); scales the detector's threshold.
    acc_field : |a| after calibration (1 = g; 9.80665 for m/s^2).
    mag_reject : magnetometer overflow marker (-4096, HMC5883L); None for none.
    still_dps, still_g, settle_s, min_pose_s : the static detector (see
        ``pf_calib_imu_params_t``).
    min_poses, max_std_dps, min_axis_coverage, max_condition, iterations,
    mag_weight, max_rms_deg : the solve (see ``pf_calib_imu_solve_params_t``).

    Raises ``CalibrationError`` with its own status and message for too few
    poses (E_CALIB_FEW), motion during a static pose (E_CALIB_MOTION), gyro
    saturation during a motion (E_CALIB_SATURATED), rotations about too few
    axes (E_CALIB_AXES), and a singular or inconsistent fit (E_CALIB_SINGULAR,
    E_CALIB_RESIDUAL); ValueError / TypeError for malformed arguments.
    """
    g = calib._as_int16_rows(gyro_raw, "gyro_raw")
    n = g.shape[0]
    a = calib._as_int16_rows(acc_raw, "acc_raw", n)
    dt = as_real(dt_s, "dt_s")
    if not (math.isfinite(dt) and 0.0 < dt <= 0.1):
        raise ValueError(f"dt_s: must lie in (0, 0.1], got {dt_s}")
    gfs = _choice(gyro_fs_dps, "gyro_fs_dps", sorted(calib.GYRO_LSB_PER_DPS))
    afs = _choice(accel_fs_g, "accel_fs_g", ACCEL_FS_G)
    if mag_reject is None:
        rej = 1 << 20  # outside int16: no sample is rejected
    else:
        if isinstance(mag_reject, (bool, np.bool_)) or not isinstance(mag_reject, (int, np.integer)):
            raise TypeError(f"mag_reject: expected an integer or None, got {mag_reject!r}")
        rej = int(mag_reject)
    notes = []
    if mag_raw is not None:
        m = calib._as_int16_rows(mag_raw, "mag_raw", n)
        if mag_new is None:
            new = np.ones(n, np.uint8)
        else:
            new = np.asarray(mag_new)
            if new.shape != (n,):
                raise ValueError(f"mag_new: expected shape ({n},), got {new.shape}")
            new = np.ascontiguousarray(new.astype(bool), dtype=np.uint8)
    else:
        if mag_new is not None or mag_calibration is not None:
            raise ValueError("mag_new / mag_calibration: given without mag_raw")
        m = np.zeros((n, 3), np.int16)
        new = np.zeros(n, np.uint8)
    params = dict(min_poses=min_poses, min_pose_s=float(min_pose_s), max_std_dps=max_std_dps,
                  min_axis_coverage=min_axis_coverage, max_rms_deg=max_rms_deg,
                  gyro_fs_dps=gyro_fs_dps)
    core = _calib_imu.ImuCore(dt, gfs, afs, calib._as_pos(still_dps, "still_dps"),
                              calib._as_pos(still_g, "still_g"), as_real(settle_s, "settle_s"),
                              as_real(min_pose_s, "min_pose_s"), rej)
    if core.init_status != 0:
        raise ValueError("still_dps, still_g, settle_s or min_pose_s out of range "
                         "(settle_s 0..10 s, min_pose_s 0..300 s)")
    st = np.empty(n, np.int8)
    core.add_batch(g, a, m, new, st)

    mag_b = mag_m = None
    if mag_raw is not None:
        if mag_calibration is None:
            keep = new.astype(bool) & ~(m == rej).any(axis=1)
            try:
                mag_calibration = calib.fit_ellipsoid(m[keep], field=1.0)
            except CalibrationError as exc:
                notes.append(f"magnetometer not used: its ellipsoid fit was refused ({exc})")
        if mag_calibration is not None:
            mag_b, mag_m = _mag_affine(mag_calibration)
    mn = calib._as_uint(min_poses, "min_poses", 3, 1 << 16)
    cov = as_real(min_axis_coverage, "min_axis_coverage")
    if not 0.0 <= cov <= 1.0:
        raise ValueError(f"min_axis_coverage: must lie in [0, 1], got {min_axis_coverage}")
    cond = calib._as_pos(max_condition, "max_condition")
    if not cond > 1.0:
        raise ValueError(f"max_condition: must be > 1, got {max_condition}")
    it = calib._as_uint(iterations, "iterations", 1, 100)
    wm = as_real(mag_weight, "mag_weight")
    if not (math.isfinite(wm) and wm >= 0.0):
        raise ValueError(f"mag_weight: must be finite and >= 0, got {mag_weight}")
    status, res, qd = core.solve(
        None if mag_b is None else [float(v) for v in mag_b],
        None if mag_m is None else [[float(v) for v in r] for r in mag_m],
        calib._as_pos(acc_field, "acc_field"), mn, calib._as_pos(max_std_dps, "max_std_dps"),
        cov, cond, it, wm, calib._as_pos(max_rms_deg, "max_rms_deg"))
    q = ImuQuality(**qd)
    if status != 0 or res is None:
        err = CalibrationError(status, _refusal(status, q, params))
        err.quality = q  # what the solve saw before it refused
        raise err
    acc_unit = "g" if float(acc_field) == 1.0 else f"|a| = {float(acc_field):g}"
    gyro = AffineCalibration(np.array(res["gyro"]["b"]), np.array(res["gyro"]["m"]), "gyro",
                             f"rad/s, MPU6050 +-{gyro_fs_dps} deg/s")
    acc = AffineCalibration(np.array(res["acc"]["b"]), np.array(res["acc"]["m"]), "acc",
                            f"{acc_unit}, MPU6050 +-{accel_fs_g} g", float(acc_field))
    mag = None
    if "mag" in res:
        mag = AffineCalibration(np.array(res["mag"]["b"]), np.array(res["mag"]["m"]), "mag",
                                "magnetometer calibration in the accelerometer's frame")
    return ImuCalibration(gyro, acc, mag, q, dt, int(gyro_fs_dps), int(accel_fs_g),
                          float(acc_field), tuple(notes))
