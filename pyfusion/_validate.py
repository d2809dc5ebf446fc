"""Argument checking shared by the public API.

Everything is converted once, here, to C-contiguous float32 (the C module is
single precision), and rejected with an exception that names the argument.
"""
from __future__ import annotations

import numbers
from typing import Any, Optional, Tuple

import numpy as np
from numpy.typing import NDArray


def as_float32_rows(value: Any, name: str, width: int, n: Optional[int] = None,
                    allow_1d: bool = True) -> NDArray[np.float32]:
    """Return ``value`` as a C-contiguous float32 array of shape (N, width).

    A 1-D input of length ``width`` is taken as one row when ``allow_1d``.
    Raises TypeError for non-numeric input and ValueError for a wrong shape
    or a length different from ``n``.
    """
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
    arr = np.asarray(value)
    if arr.dtype == object or not (arr.dtype == np.bool_ or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"{name}: expected a boolean array, got dtype {arr.dtype}")
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {arr.shape}")
    return np.ascontiguousarray(arr != 0, dtype=np.uint8)


def as_real(value: Any, name: str) -> float:
    """A real scalar as float; bool and non-numbers are TypeError."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name}: expected a real number, got {type(value).__name__}")
    return float(value)
