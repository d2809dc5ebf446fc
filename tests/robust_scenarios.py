"""Scenarios with known truth for the robust-mode tests.

Trajectories come from ``pyfusion.sim`` (piecewise-constant body rates
integrated exactly, linear acceleration in the earth frame). The sensors here
are ideal plus what each test adds on purpose (white noise, a constant gyro
bias, a magnet's field), in float64, then cast to float32 as the C filter
takes them: every error a test sees is one it put in.
"""
import math

import numpy as np

from pyfusion import _fusion, sim
from pyfusion.score import error_angles

DEG = math.pi / 180.0
# Shijiazhuang (FACTS.md): 54.2 uT, dip 57.4 deg; earth frame x east, y magnetic north, z up.
EARTH_UT = sim.SHIJIAZHUANG.vector_ut


def sensors(traj, gyr_bias=(0.0, 0.0, 0.0), mag_extra_earth=None, mag_extra_body=None,
            gyr_noise=0.0, acc_noise=0.0, mag_noise=0.0, seed=0):
    """float32 (gyr rad/s, acc m/s^2, mag uT) for a sim.Trajectory.

    mag_extra_earth: (N, 3) field added in the earth frame (a magnet fixed in
    the room); mag_extra_body: (N, 3) or (3,) added in the body frame (a magnet
    riding along). Noise figures are per-sample standard deviations."""
    rng = np.random.default_rng(seed)
    n = traj.n
    gyr = traj.gyr_rad_s + np.asarray(gyr_bias, dtype=np.float64)
    acc = traj.specific_force_body()
    field = np.broadcast_to(EARTH_UT, (n, 3)).astype(np.float64)
    if mag_extra_earth is not None:
        field = field + mag_extra_earth
    q_conj = traj.quat * np.array([1.0, -1.0, -1.0, -1.0])
    mag = sim.quat_rotate(q_conj, field)
    if mag_extra_body is not None:
        mag = mag + mag_extra_body
    gyr = gyr + rng.standard_normal((n, 3)) * gyr_noise
    acc = acc + rng.standard_normal((n, 3)) * acc_noise
    mag = mag + rng.standard_normal((n, 3)) * mag_noise
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
    return f32(gyr), f32(acc), f32(mag)


def run(gyr, acc, mag, dt_s, mode="robust", alpha=0.01, use_mag=None, q0=None, **tuning):
    """Runs FusionCore over the samples; returns q (N, 4) float64, status,
    bias (N, 3) and flags (N,) after each sample. q0: attitude set before
    the first sample (skips the fast start)."""
    m = _fusion.MODE_ROBUST if mode == "robust" else _fusion.MODE_PAPER
    core = _fusion.FusionCore(float(dt_s), float(alpha), float("nan"), mode=m, **tuning)
    assert core.init_status == 0
    if q0 is not None:
        assert core.set_quat(*[float(v) for v in q0]) == 0
    n = len(gyr)
    um = np.ones(n, np.uint8) if use_mag is None else np.ascontiguousarray(use_mag, np.uint8)
    q = np.zeros((n, 4), np.float32)
    st = np.zeros(n, np.int8)
    b = np.zeros((n, 3), np.float32)
    fl = np.zeros(n, np.uint32)
    core.update_batch_diag(gyr, acc, mag, um, q, st, b, fl)
    return q.astype(np.float64), st, b.astype(np.float64), fl


def errors_deg(q, traj):
    """Per-sample (total, heading, inclination) error in degrees."""
    return np.degrees(error_angles(q, traj.quat))


def euler_deg(q):
    """ZYX roll, pitch, yaw in degrees, float64 (independent of the C code)."""
    w, x, y, z = np.asarray(q, dtype=np.float64).T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees(np.stack([roll, pitch, yaw], axis=1))


def magnet_pass(traj, peak_ut, t_mid_s, width_s, direction=(1.0, 0.3, 0.5)):
    """Earth-frame field of a magnet the body passes: a fixed direction whose
    magnitude rises and falls as a Gaussian of the time (peak_ut at t_mid_s,
    standard deviation width_s)."""
    t = traj.t_s
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    amp = peak_ut * np.exp(-0.5 * ((t - t_mid_s) / width_s) ** 2)
    return amp[:, None] * d
