"""Quaternion helpers: Euler angles, compass heading, scipy order.

Quaternions are [w, x, y, z] and rotate body vectors into the earth frame
(x = east, y = magnetic north, z = up), as everywhere in pyfusion.
"""
from __future__ import annotations

from types import ModuleType
from typing import Any, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _fusion
from ._validate import as_float32_rows

__all__ = ["quat_to_euler", "heading", "to_scipy", "from_scipy", "ATAN2_MAX_ERR_RAD"]

#: Worst-case error of the C atan2 used by :func:`quat_to_euler`, in rad.
ATAN2_MAX_ERR_RAD = float(_fusion.ATAN2F_MAX_ERR_RAD)


def _rows(q: ArrayLike, name: str = "q") -> Tuple[NDArray[np.float32], bool]:
    arr = as_float32_rows(q, name, 4)
    return arr, np.ndim(q) == 1


def euler_of(core: ModuleType, q: ArrayLike, degrees: bool = False) -> NDArray[np.float64]:
    """quat_to_euler computed by the extension `core` (_fusion or _fusion_fx)."""
    arr, single = _rows(q)
    out = np.empty((arr.shape[0], 3), np.float32)
    core.euler_from_quat(arr, out)
    res = out.astype(np.float64)
    if degrees:
        res = np.degrees(res)
    return res[0] if single else res


def heading_of(core: ModuleType, q: ArrayLike, degrees: bool = False) -> Any:
    """heading computed by the extension `core` (_fusion or _fusion_fx)."""
    arr, single = _rows(q)
    out = np.empty(arr.shape[0], np.float32)
    core.euler_heading(arr, out)
    res = out.astype(np.float64)
    if degrees:
        res = np.degrees(res)
    return res[0] if single else res


def quat_to_euler(q: ArrayLike, degrees: bool = False) -> NDArray[np.float64]:
    """ZYX Euler angles [roll, pitch, yaw] of quaternions, eq. (20) corrected.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Unit quaternions [w, x, y, z], body to earth.
    degrees : bool
        Return degrees instead of radians.

    Returns
    -------
    ndarray, shape (3,) or (N, 3), float64
        roll about x in [-pi, pi], pitch about y in [-pi/2, pi/2], yaw about
        z (up), counter-clockwise from east, in [-pi, pi]. Computed by the C
        module (``pf_euler_from_quat``), exactly what the firmware computes;
        worst-case error about ``ATAN2_MAX_ERR_RAD`` per angle.

    Examples
    --------
    A quarter turn about up (z): yaw 90 deg, body x pointing north.

    >>> import numpy as np
    >>> q = [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]
    >>> np.round(quat_to_euler(q, degrees=True), 4) + 0.0
    array([ 0.,  0., 90.])
    >>> round(float(heading(q, degrees=True)), 4)
    0.0
    """
    return euler_of(_fusion, q, degrees)


def heading(q: ArrayLike, degrees: bool = False) -> Union[float, NDArray[np.float64]]:
    """Compass heading: clockwise from magnetic north, in [0, 2 pi).

    Equal to pi/2 - yaw, wrapped (docs/design.md). ``q`` as in
    :func:`quat_to_euler`; a float for one quaternion, else (N,).
    """
    return heading_of(_fusion, q, degrees)


def to_scipy(q: ArrayLike) -> NDArray[np.float64]:
    """[w, x, y, z] -> [x, y, z, w] (``scipy.spatial.transform.Rotation.from_quat``).

    >>> to_scipy([1.0, 0.0, 0.0, 0.0])
    array([0., 0., 0., 1.])
    >>> from_scipy(to_scipy([0.5, 0.5, 0.5, 0.5]))
    array([0.5, 0.5, 0.5, 0.5])
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"q: expected shape (..., 4), got {q.shape}")
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def from_scipy(q_xyzw: ArrayLike) -> NDArray[np.float64]:
    """[x, y, z, w] (``Rotation.as_quat()``) -> [w, x, y, z]."""
    q = np.asarray(q_xyzw, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"q_xyzw: expected shape (..., 4), got {q.shape}")
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)
