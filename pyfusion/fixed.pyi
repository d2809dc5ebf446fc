import numpy as np
from numpy.typing import ArrayLike, NDArray

from .fusion import Fusion

__all__ = ["FusionFixed", "quat_to_euler_fixed", "heading_fixed"]

class FusionFixed(Fusion): ...

def quat_to_euler_fixed(q: ArrayLike, degrees: bool = False) -> NDArray[np.float64]: ...
def heading_fixed(q: ArrayLike, degrees: bool = False) -> NDArray[np.float64] | float: ...
