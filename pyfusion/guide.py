"""What a calibration recording still lacks, in words a device owner can act
on: how long the board was held still (the gyro bias needs a still period),
and which faces of the board have not been turned up (the accelerometer
fit) or which directions the field has not been seen from (the
magnetometer fit). Used by ``python -m pyfusion calibrate``.
"""
from __future__ import annotations

from typing import List, Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["windows_still", "find_rest", "still_rows", "missing_faces", "rest_advice",
           "face_advice"]

FACES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")


def _window(rate_hz: float) -> int:
    return max(8, int(round(rate_hz / 4.0)))


def _windows(gyr_raw: ArrayLike, rate_hz: float,
             lsb_per_dps: float) -> Tuple[int, NDArray[np.float64], NDArray[np.float64]]:
    g = np.asarray(gyr_raw, dtype=np.float64) / lsb_per_dps
    w = _window(rate_hz)
    n = g.shape[0] // w
    blocks = g[:n * w].reshape(n, w, 3)
    return w, blocks.mean(axis=1), blocks.std(axis=1)


def windows_still(gyr_raw: ArrayLike, rate_hz: float, lsb_per_dps: float,
                  max_std_dps: float) -> Tuple[int, NDArray[np.bool_]]:
    """(window length, bool per window): every axis's standard deviation in
    the window below max_std_dps."""
    w, _, std = _windows(gyr_raw, rate_hz, lsb_per_dps)
    return w, np.asarray((std < max_std_dps).all(axis=1), dtype=bool)


def find_rest(gyr_raw: ArrayLike, rate_hz: float, lsb_per_dps: float,
              max_std_dps: float = 0.25) -> Optional[Tuple[int, int]]:
    """Rows (start, stop) of the longest still period, or None. Windows of a
    quarter second must each be still at 80 % of the threshold the gyro fit
    applies and keep the mean rate of the period's first window to within
    half of it (a slow, steady turn is still within a window, not at rest),
    so that the whole period passes the fit; the period's first and last
    window are dropped (the board is put down and picked up there)."""
    w, mean, std = _windows(gyr_raw, rate_hz, lsb_per_dps)
    still = np.asarray((std < 0.8 * max_std_dps).all(axis=1), dtype=bool)
    best: Tuple[int, int] = (0, 0)
    start: Optional[int] = None
    for i in range(len(still) + 1):
        ok = i < len(still) and still[i] and (
            start is None or (np.abs(mean[i] - mean[start]) < 0.5 * max_std_dps).all())
        if ok and start is None:
            start = i
        elif not ok and start is not None:
            lo, hi = start + 1, i - 1
            if hi - lo > best[1] - best[0]:
                best = (lo, hi)
            start = i if i < len(still) and still[i] else None
    if best[1] <= best[0]:
        return None
    return best[0] * w, best[1] * w


def still_rows(gyr_raw: ArrayLike, rate_hz: float, lsb_per_dps: float,
               max_std_dps: float = 1.0) -> NDArray[np.bool_]:
    """Bool per row: in a quarter-second window where the gyro is steady to
    max_std_dps (a hand holding a pose: about 1 deg/s of tremor), so the
    accelerometer reads gravity alone."""
    w, still = windows_still(gyr_raw, rate_hz, lsb_per_dps, max_std_dps)
    out = np.zeros(np.asarray(gyr_raw).shape[0], bool)
    out[:still.size * w] = np.repeat(still, w)
    return out


def missing_faces(vectors: ArrayLike, centre: Optional[ArrayLike] = None,
                  min_fraction: float = 0.02) -> List[str]:
    """Faces of the board (+X ... -Z) along which the vectors hardly ever
    pointed: for the accelerometer the face that was up, for the
    magnetometer the body axis the field ran along. A face counts when at
    least min_fraction of the samples lie nearest to it."""
    v = np.asarray(vectors, dtype=np.float64)
    v = v[np.isfinite(v).all(axis=1)]
    if v.shape[0] == 0:
        return list(FACES)
    if centre is None:
        centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    d = v - np.asarray(centre, dtype=np.float64)
    axis = np.argmax(np.abs(d), axis=1)
    sign = d[np.arange(d.shape[0]), axis] < 0
    face = 2 * axis + sign
    counts = np.bincount(face, minlength=6)
    return [FACES[k] for k in range(6) if counts[k] < min_fraction * v.shape[0]]


def rest_advice(rest: Optional[Tuple[int, int]], rate_hz: float, min_samples: int = 200) -> str:
    """One line about the still period found (rest from find_rest)."""
    need_s = min_samples / rate_hz
    if rest is None:
        return (f"gyro: no still period found; hold the board still on the desk for "
                f"{max(2.0, 2 * need_s):g} s at the start of the recording "
                f"(the bias needs {need_s:g} s: {min_samples} samples at {rate_hz:g} Hz)")
    lo, hi = rest
    have = (hi - lo) / rate_hz
    if hi - lo < min_samples:
        return (f"gyro: still for only {have:.1f} s (rows {lo}..{hi - 1}); hold the board "
                f"still for at least {max(2.0, 2 * need_s):g} s")
    return f"gyro: still for {have:.1f} s (rows {lo}..{hi - 1}), enough (>= {need_s:g} s)"


def face_advice(sensor: str, missing: List[str]) -> str:
    """One line about the faces (or field directions) still missing."""
    if not missing:
        return f"{sensor}: every face covered"
    if sensor == "acc":
        return ("acc: turn the board so that each face points up and hold it a few seconds; "
                f"not yet up: {', '.join(missing)}")
    return ("mag: turn the board through more orientations (all the way round each axis); "
            f"the field has not yet run along: {', '.join(missing)}")
