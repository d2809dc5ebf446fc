import enum
from typing import Any, Literal, NamedTuple, Optional, Tuple, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Details", "Fusion", "Status"]

class Status(enum.IntEnum):
    OK = 0
    E_PARAM = -1
    E_GYR = -2
    E_ACC = -3
    E_MAG = -4
    E_MAG_PARALLEL = -5
    E_SLOW = -6

class Details(NamedTuple):
    rest: NDArray[np.bool_]
    acc_disturbed: NDArray[np.bool_]
    mag_disturbed: NDArray[np.bool_]
    gyr_saturated: NDArray[np.bool_]
    bias: NDArray[np.float64]
    lin_acc: NDArray[np.float64]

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
    def gyr_saturated(self) -> bool: ...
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
    @overload
    def update_batch(
        self,
        gyr: ArrayLike,
        acc: ArrayLike,
        mag: Optional[ArrayLike] = None,
        mag_new: Optional[ArrayLike] = None,
        details: Literal[False] = False,
    ) -> Tuple[NDArray[np.float64], NDArray[np.int8]]: ...
    @overload
    def update_batch(
        self,
        gyr: ArrayLike,
        acc: ArrayLike,
        mag: Optional[ArrayLike] = None,
        mag_new: Optional[ArrayLike] = None,
        *,
        details: Literal[True],
    ) -> Tuple[NDArray[np.float64], NDArray[np.int8], Details]: ...
