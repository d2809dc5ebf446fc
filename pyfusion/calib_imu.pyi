import dataclasses
import numpy as np
from .calib import _Calibration
from typing import Optional

__all__ = ['AffineCalibration', 'ImuQuality', 'ImuCalibration', 'calibrate_imu', 'IMU_MAX_POSES', 'IMU_MIN_POSES']

IMU_MAX_POSES: int
IMU_MIN_POSES: int
ACCEL_FS_G: tuple

@dataclasses.dataclass(frozen=True)
class AffineCalibration(_Calibration):
    b: np.ndarray
    m: np.ndarray
    sensor: str
    unit: str
    field: float = ...
    def affine(self): ...
    def apply(self, raw): ...

@dataclasses.dataclass(frozen=True)
class ImuQuality:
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
    gyro: AffineCalibration
    acc: AffineCalibration
    mag: Optional[AffineCalibration]
    quality: ImuQuality
    dt_s: float
    gyro_fs_dps: int
    accel_fs_g: int
    acc_field: float
    notes: tuple = ...
    def apply(self, gyro_raw, acc_raw, mag_raw=None): ...
    def affine(self): ...
    def with_gyro_bias(self, bias_lsb): ...
    def to_c_header(self, name: str = 'PF_CAL', guard=None): ...

def calibrate_imu(gyro_raw, acc_raw, dt_s, *, mag_raw=None, mag_new=None, mag_calibration=None, gyro_fs_dps: int = 250, accel_fs_g: int = 2, acc_field: float = 1.0, mag_reject: int = -4096, still_dps: float = 0.5, still_g: float = 0.05, settle_s: float = 0.1, min_pose_s: float = 0.5, min_poses: int = 12, max_std_dps: float = 0.25, min_axis_coverage: float = 0.1, max_condition: float = 10000.0, iterations: int = 20, mag_weight: float = 1.0, max_rms_deg: float = 0.5): ...
