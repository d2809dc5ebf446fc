"""Quaternion helpers: Euler angles, compass heading, scipy order.

Quaternions are [w, x, y, z] and rotate body vectors into the earth frame
(x = east, y = magnetic north, z = up), as everywhere in pyfusion.
"""
import numpy as np

from . import _fusion
from ._validate import as_float32_rows

__all__ = ["quat_to_euler", "heading", "to_scipy", "from_scipy", "ATAN2_MAX_ERR_RAD"]

#: Worst-case error of the C atan2 used by :func:`quat_to_euler`, in rad.
ATAN2_MAX_ERR_RAD = float(_fusion.ATAN2F_MAX_ERR_RAD)


def _rows(q, name="q"):
    arr = as_float32_rows(q, name, 4)
    return arr, np.ndim(q) == 1


def quat_to_euler(q, degrees=False):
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
    """
    arr, single = _rows(q)
    out = np.empty((arr.shape[0], 3), np.float32)
    _fusion.euler_from_quat(arr, out)
    res = out.astype(np.float64)
    if degrees:
        res = np.degrees(res)
    return res[0] if single else res


def heading(q, degrees=False):
    """Compass heading: clockwise from magnetic north, in [0, 2 pi).

    Equal to pi/2 - yaw, wrapped (NOTES.md). ``q`` as in :func:`quat_to_euler`.
    """
    arr, single = _rows(q)
    out = np.empty(arr.shape[0], np.float32)
    _fusion.euler_heading(arr, out)
    res = out.astype(np.float64)
    if degrees:
        res = np.degrees(res)
    return res[0] if single else res


def to_scipy(q):
    """[w, x, y, z] -> [x, y, z, w] (``scipy.spatial.transform.Rotation.from_quat``)."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"q: expected shape (..., 4), got {q.shape}")
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def from_scipy(q_xyzw):
    """[x, y, z, w] (``Rotation.as_quat()``) -> [w, x, y, z]."""
    q = np.asarray(q_xyzw, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"q_xyzw: expected shape (..., 4), got {q.shape}")
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)
