"""Error measure of the BROAD benchmark (Laidig et al., Data 6(7):72, 2021),
and the recordings it scores.

The one place the scoring lives: ``bench/accuracy.py`` uses it, and the
tests reach it through ``tests/conftest.py``. The measure, as the data set
defines it:

For estimate q and reference r (both body to earth, ENU, [w, x, y, z]) the
error quaternion is e = q (x) conj(r), expressed in the earth frame. Then

- total error       = 2 acos(|e_w|)
- heading error     = 2 atan(|e_z / e_w|)      (about earth z only)
- inclination error = 2 acos(sqrt(e_w^2 + e_z^2))

each as an RMSE in degrees over the samples where ``movement`` is True,
skipping rows where either quaternion has a NaN. Everything is float64.

The recordings are ``*.npz`` files (gyr, acc, mag, quat, movement, rate) in
the directory ``$PF_BROAD_DIR``; by default ``shared/data/broad_dev`` beside
the repository, where CI puts the data (a clone does not carry it).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Dict, Iterator, Optional, Tuple, Union

import numpy as np

__all__ = ["error_angles", "broad_errors", "broad_dir", "load_broad"]


def _qmul_conj(q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """q (x) conj(r) for (N, 4) arrays, [w, x, y, z]."""
    w1, x1, y1, z1 = q.T
    w2, x2, y2, z2 = r.T
    x2, y2, z2 = -x2, -y2, -z2
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=1,
    )


def error_angles(q_est: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Per-sample (total, heading, inclination) errors in rad, shape (N, 3).

    Both inputs are (N, 4) [w, x, y, z]; they need not be exactly unit (each
    row is normalised first). Rows with NaN give NaN.
    """
    q = np.asarray(q_est, dtype=np.float64)
    r = np.asarray(q_ref, dtype=np.float64)
    if q.shape != r.shape or q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"q_est and q_ref must both be (N, 4), got {q.shape} and {r.shape}")
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    r = r / np.linalg.norm(r, axis=1, keepdims=True)
    e = _qmul_conj(q, r)
    ew = np.abs(e[:, 0])
    ez = np.abs(e[:, 3])
    total = 2.0 * np.arccos(np.clip(ew, 0.0, 1.0))
    # atan2 form of 2 atan(|e_z / e_w|): the same value, defined at e_w = 0.
    heading = 2.0 * np.arctan2(ez, ew)
    incl = 2.0 * np.arccos(np.clip(np.sqrt(ew * ew + ez * ez), 0.0, 1.0))
    return np.stack([total, heading, incl], axis=1)


def broad_errors(q_est: np.ndarray, q_ref: np.ndarray,
                 movement: Optional[np.ndarray] = None) -> Dict[str, float]:
    """RMSE in degrees of the BROAD error measure.

    q_est, q_ref: (N, 4) [w, x, y, z] body to earth, ENU. movement: (N,) bool
    selecting the scored samples (None: all). Rows with NaN in either input
    are skipped. Returns {"total", "heading", "inclination"} in degrees.
    """
    ang = error_angles(q_est, q_ref)
    keep = np.all(np.isfinite(ang), axis=1)
    if movement is not None:
        mv = np.asarray(movement, dtype=bool)
        if mv.shape != (ang.shape[0],):
            raise ValueError(f"movement must be ({ang.shape[0]},), got {mv.shape}")
        keep &= mv
    if not np.any(keep):
        raise ValueError("no scored sample: movement is all False or the reference all NaN")
    rms = np.degrees(np.sqrt(np.mean(ang[keep] ** 2, axis=0)))
    return {"total": float(rms[0]), "heading": float(rms[1]), "inclination": float(rms[2])}


def broad_dir() -> Path:
    """The recordings' directory: ``$PF_BROAD_DIR``, else
    ``<repo>/../shared/data/broad_dev`` (it may not exist)."""
    env = os.environ.get("PF_BROAD_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data" / "broad_dev"


def load_broad(directory: Union[str, Path, None] = None) -> Iterator[Tuple[str, Dict[str, np.ndarray]]]:
    """Yields (trial name, arrays) for every ``*.npz`` in the directory, sorted."""
    d = Path(directory) if directory is not None else broad_dir()
    for f in sorted(d.glob("*.npz")):
        with np.load(f) as z:
            yield f.stem, {k: z[k] for k in z.files}
