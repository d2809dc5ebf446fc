# Stub of the extension pyfusion._calib_imu (pyx/_calib_imu.pyx): the IMU
# calibration C module (csrc/pf_calib_imu.h) over validated, C-contiguous
# arrays; pyfusion.calib_imu is what users call.
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import NDArray

_I16 = NDArray[np.int16]

MAX_POSES: int
LAG: int
POSE_SAMPLES: int
STATE_SIZE: int
POSE_SIZE: int
MOTION_SIZE: int

class ImuCore:
    """pf_calib_imu_t held by value."""

    init_status: int
    def __init__(self, dt_s: float, gyro_fs_sel: int, accel_fs_sel: int, still_dps: float,
                 still_g: float, settle_s: float, min_pose_s: float, mag_reject: int) -> None: ...
    def add_batch(self, gyr: _I16, acc: _I16, mag: _I16, mag_new: NDArray[np.uint8],
                  status_out: NDArray[np.int8]) -> None: ...
    def solve(self, mag_b: Optional[Sequence[float]], mag_m: Optional[Sequence[Sequence[float]]],
              acc_field: float, min_poses: int, max_std_dps: float, min_axis_coverage: float,
              max_condition: float, iterations: int, mag_weight: float,
              max_rms_deg: float) -> Tuple[int, Optional[Dict[str, Any]], Dict[str, Any]]: ...
    def poses(self) -> List[Dict[str, Any]]: ...
    def motions(self) -> List[Dict[str, Any]]: ...
    @property
    def n_pose(self) -> int: ...
    @property
    def n_short(self) -> int: ...
    @property
    def n_over(self) -> int: ...
    @property
    def n_unsteady(self) -> int: ...
    @property
    def n_split(self) -> int: ...
    @property
    def gain_rad_s_lsb(self) -> float: ...
    def state_bytes(self) -> bytes: ...
