import enum
from typing import Any, Literal, Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Fusion", "Status"]

class Status(enum.IntEnum):
    OK = 0
    E_PARAM = -1
    E_GYR = -2
    E_ACC = -3
    E_MAG = -4
    E_MAG_PARALLEL = -5

class Fusion:
    def __init__(
        self,
        dt_s: float,
        alpha: float = ...,
        inclination_rad: Optional[float] = None,
        mode: Optional[Literal["robust", "paper"]] = None,
        **tuning: float,
    ) -> None: ...
    @property
    def dt_s(self) -> float: ...
    @property
    def alpha(self) -> float: ...
    @property
    def mode(self) -> Literal["robust", "paper"]: ...
    @property
    def bias(self) -> NDArray[np.float64]: ...
    @property
    def rest(self) -> bool: ...
    @property
    def acc_disturbed(self) -> bool: ...
    @property
    def mag_disturbed(self) -> bool: ...
    @property
    def quat(self) -> NDArray[np.float64]: ...
    @property
    def initialised(self) -> bool: ...
    @property
    def tilt_initialised(self) -> bool: ...
    @property
    def inclination_rad(self) -> Optional[float]: ...
    def set_quat(self, q: ArrayLike) -> None: ...
    def reset(self) -> None: ...
    def state_bytes(self) -> bytes: ...
    def update(self, gyr: ArrayLike, acc: ArrayLike, mag: Optional[ArrayLike] = None) -> Status: ...
    def update_batch(
        self,
        gyr: ArrayLike,
        acc: ArrayLike,
        mag: Optional[ArrayLike] = None,
        mag_new: Optional[ArrayLike] = None,
    ) -> Tuple[NDArray[np.float64], NDArray[np.int8]]: ...
