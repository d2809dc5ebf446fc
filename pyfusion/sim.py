"""A seeded simulator of the MPU6050 + HMC5883L (or QMC5883L) with exactly
known attitude.

Frames (docs/design.md): quaternions [w, x, y, z] rotate body vectors into
the earth frame; earth x = east, y = magnetic north, z = up; an
accelerometer at rest reads +1 g along up.

Trajectories are defined by a body angular velocity that is constant over
each sample interval, and integrated with the exact exponential map, so the
true attitude and the true gyro rate agree exactly:
``quat[k] = quat[k-1] (x) exp(gyr[k] dt / 2)``, i.e. ``gyr[k]`` is the rate
over (t[k-1], t[k]] -- the interval the filter integrates at step k. Linear
acceleration is given in the earth frame at the sample times.

The sensor models follow the data sheets (docs/sensors.md): white noise from the
noise densities, turn-on bias, a first-order Gauss-Markov bias whose Allan
deviation peak reads as the configured bias instability, scale and
cross-axis errors, the gyro's linear-acceleration sensitivity, quantisation
to LSB, saturation at the int16 rails; for the HMC5883L its own sample clock
(up to 75 Hz), hard and soft iron, motor interference proportional to a
current profile, and the -4096 overflow marker; for the QMC5883L its own
clock (10 to 200 Hz), the same field errors, clipping at the int16 rails
with the OVL flag, and the status register (DRDY, OVL, DOR) as firmware
polls it. Output is raw counts and the register bytes the chips send, so
``pyfusion.sensors`` parses exactly what firmware would read.

Everything random comes from one ``numpy.random.Generator`` seeded by the
caller: the same seed gives the same bytes.

For tests and benchmarks with known truth there are also ideal sensors in SI
units (:func:`ideal_sensors`: exact readings plus only the errors asked for),
random piecewise-constant rotations (:func:`random_rotation`), disturbances
(:func:`magnet_pass`, :func:`push_stop`) and the raw-count sets a
calibration takes (:func:`acc_rest_counts`, :func:`mag_rest_counts`,
:func:`gyro_rest_counts`).

The MPU6050's digital low-pass filter is modelled by its group delay only
(``Mpu6050Config.dlpf_cfg``, the data sheet's delays, 4.8 ms for the gyro at
the default DLPF_CFG 3): each sample reads the motion that long before its
time. Not modelled: its bandwidth (the noise here is white up to the Nyquist
frequency with the data sheet's density, so averages over more than a few
samples, which is what the filter sees at small alpha, have the right
statistics), nonlinearity,
temperature dependence, and the HMC5883L's first-reading-after-gain-change.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .sensors import (HMC5883L_LSB_PER_GAUSS, MPU6050_ACCEL_DELAY_S, MPU6050_ACCEL_LSB_PER_G,
                      MPU6050_GYRO_DELAY_S, MPU6050_GYRO_LSB_PER_DPS, QMC5883L_LSB_PER_GAUSS, QMC5883L_RATES_HZ)

__all__ = [
    "G_M_S2",
    "EarthField",
    "SHIJIAZHUANG",
    "MUNICH",
    "Trajectory",
    "static",
    "rotation",
    "steps",
    "translation",
    "accel_pulses",
    "sustained_accel",
    "vibration",
    "sphere_poses",
    "handheld_poses",
    "slew",
    "concat",
    "Mpu6050Config",
    "Hmc5883lConfig",
    "Qmc5883lConfig",
    "Recording",
    "simulate",
    "encode_mpu6050",
    "encode_hmc5883l",
    "encode_qmc5883l",
    "gm_sigma_from_bias_instability",
    "quat_mul",
    "quat_exp",
    "quat_rotate",
    "quat_conj",
    "quat_log",
    "quat_from_euler_deg",
    "random_quat",
    "random_rotation",
    "ideal_sensors",
    "magnet_pass",
    "push_stop",
    "uniform_directions",
    "acc_rest_counts",
    "mag_rest_counts",
    "soft_iron_matrix",
    "gyro_rest_counts",
]

Array = NDArray[np.float64]

G_M_S2 = 9.80665
DEG = math.pi / 180.0


# ---- quaternion helpers, float64 -------------------------------------------

def quat_mul(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product of (..., 4) arrays [w, x, y, z]."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_conj(q: ArrayLike) -> Array:
    """Conjugate (the inverse rotation of a unit quaternion)."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_exp(rotvec: ArrayLike) -> Array:
    """Unit quaternion of rotation vector(s) (..., 3) (angle * axis, rad)."""
    v = np.asarray(rotvec, dtype=np.float64)
    ang = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * ang
    # sin(x/2)/x with its series near 0, so a zero rotation is exact
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(ang > 1e-8, np.sin(half) / np.where(ang > 0, ang, 1.0),
                     0.5 - ang * ang / 48.0)
    return np.concatenate([np.cos(half), v * k], axis=-1)


def quat_log(q: ArrayLike) -> Array:
    """Rotation vector(s) (..., 3) of unit quaternion(s), angle in [0, pi]."""
    q = np.asarray(q, dtype=np.float64)
    q = np.where(q[..., :1] < 0, -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    ang = 2.0 * np.arctan2(s, q[..., :1])
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(s > 1e-12, ang / np.where(s > 0, s, 1.0), 2.0)
    return q[..., 1:] * k


def quat_rotate(q: ArrayLike, v: ArrayLike) -> Array:
    """v_E = q v_A conj(q) for (..., 4) q and (..., 3) v."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _rotate_inv(q: ArrayLike, v: ArrayLike) -> Array:
    return quat_rotate(quat_conj(q), v)


# ---- the earth -------------------------------------------------------------

@dataclass(frozen=True)
class EarthField:
    """Geomagnetic field at a place (IGRF/WMM figures, docs/sensors.md).

    ``vector_ut`` is the field in the project's earth frame, which is tied to
    magnetic north: [0, B cos I, -B sin I]. Declination is kept for users who
    want true north; the filter never needs it.
    """

    field_ut: float = 54.2
    inclination_deg: float = 57.4
    declination_deg: float = -6.5

    @property
    def vector_ut(self) -> Array:
        i = self.inclination_deg * DEG
        return np.array([0.0, self.field_ut * math.cos(i), -self.field_ut * math.sin(i)])


SHIJIAZHUANG = EarthField(54.2, 57.4, -6.5)
MUNICH = EarthField(48.7, 64.4, 4.2)


# ---- trajectories ----------------------------------------------------------

@dataclass
class Trajectory:
    """Attitude, body rate and linear acceleration at a fixed sample rate.

    quat[k]        true attitude at t[k] = k / rate_hz, body to earth (N, 4)
    gyr_rad_s[k]   body angular velocity over (t[k-1], t[k]] (N, 3)
    acc_lin_m_s2   linear acceleration in the earth frame at t[k] (N, 3)
    q_start        attitude at t[-1] (from which quat[0] was integrated)
    """

    rate_hz: float
    quat: np.ndarray
    gyr_rad_s: np.ndarray
    acc_lin_m_s2: np.ndarray
    q_start: np.ndarray

    @property
    def n(self) -> int:
        return self.quat.shape[0]

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def t_s(self) -> Array:
        return np.arange(self.n) / self.rate_hz

    def specific_force_body(self) -> Array:
        """What an ideal accelerometer reads, m/s^2: R^T (a_lin + g up)."""
        f_earth = self.acc_lin_m_s2 + np.array([0.0, 0.0, G_M_S2])
        return _rotate_inv(self.quat, f_earth)

    def quat_at(self, t_s: ArrayLike) -> Array:
        """Exact attitude at arbitrary times within the trajectory: the
        piecewise-constant rate integrated from the previous sample."""
        t = np.asarray(t_s, dtype=np.float64)
        k = np.clip(np.ceil(t * self.rate_hz - 1e-9).astype(np.int64), 0, self.n - 1)
        prev = np.where((k - 1)[..., None] >= 0, self.quat[np.maximum(k - 1, 0)], self.q_start)
        tau = t - (k - 1) / self.rate_hz  # time since t[k-1]
        return quat_mul(prev, quat_exp(self.gyr_rad_s[k] * tau[..., None]))

    def rate_at(self, t_s: ArrayLike) -> Array:
        """Body rate (..., 3) rad/s at the times t_s, averaged over one
        sample period centred there: what a sensor whose low-pass filter
        lags the motion by d reads at t_s + d."""
        t = np.asarray(t_s, dtype=np.float64)
        h = 0.5 * self.dt_s
        return quat_log(quat_mul(quat_conj(self.quat_at(t - h)), self.quat_at(t + h))) / self.dt_s

    def specific_force_at(self, t_s: ArrayLike) -> Array:
        """What an ideal accelerometer reads at the times t_s (N,), m/s^2:
        R(t)^T (a_lin(t) + g up), the linear acceleration interpolated
        between samples."""
        t = np.asarray(t_s, dtype=np.float64)
        a = np.stack([np.interp(t, self.t_s, self.acc_lin_m_s2[:, i]) for i in range(3)], axis=-1)
        return _rotate_inv(self.quat_at(t), a + np.array([0.0, 0.0, G_M_S2]))

    @classmethod
    def from_body_rate(cls, rate_hz: float, gyr_rad_s: ArrayLike, q_start: Optional[ArrayLike] = None,
                       acc_lin_m_s2: Optional[ArrayLike] = None) -> Trajectory:
        """Integrate piecewise-constant body rates exactly (exponential map)."""
        w = np.asarray(gyr_rad_s, dtype=np.float64).reshape(-1, 3)
        n = w.shape[0]
        q0 = np.array([1.0, 0.0, 0.0, 0.0]) if q_start is None else _unit(q_start)
        inc = quat_exp(w / rate_hz)
        quat = np.empty((n, 4))
        q = q0
        moving = np.any(w != 0.0, axis=1)
        if not moving.any():  # at rest throughout: skip the loop
            quat[:] = q0
        for k in (range(n) if moving.any() else ()):
            if moving[k]:
                q = quat_mul(q, inc[k])
                q = q / np.linalg.norm(q)
            quat[k] = q
        acc = np.zeros((n, 3)) if acc_lin_m_s2 is None else np.broadcast_to(
            np.asarray(acc_lin_m_s2, dtype=np.float64), (n, 3)).copy()
        return cls(float(rate_hz), quat, w.copy(), acc, q0)


def _unit(q: ArrayLike) -> Array:
    q = np.asarray(q, dtype=np.float64).reshape(4)
    return q / np.linalg.norm(q)


def _n(duration_s: float, rate_hz: float) -> int:
    n = int(round(duration_s * rate_hz))
    if n < 1:
        raise ValueError("duration_s * rate_hz must give at least one sample")
    return n


def _mid_times(n: int, rate_hz: float) -> Array:
    """Midpoints of the intervals (t[k-1], t[k]]: where a smooth rate profile
    is sampled to make the piecewise-constant one."""
    return np.asarray((np.arange(n) - 0.5) / rate_hz, dtype=np.float64)


def static(duration_s: float, rate_hz: float, q_start: Optional[ArrayLike] = None) -> Trajectory:
    """At rest at attitude q_start (default identity: level, body y north)."""
    n = _n(duration_s, rate_hz)
    return Trajectory.from_body_rate(rate_hz, np.zeros((n, 3)), q_start)


def rotation(duration_s: float, rate_hz: float, peak_rate_dps: float = 30.0,
             freqs_hz: Sequence[float] = (0.11, 0.17, 0.23), q_start: Optional[ArrayLike] = None,
             phase_rad: Sequence[float] = (0.0, 1.0, 2.0), ramp_s: float = 1.0) -> Trajectory:
    """Smooth rotation about all three axes: body rate
    peak * sin(2 pi f_i t + phase_i) per axis, faded in and out over ramp_s.
    30 deg/s gives tens of degrees of attitude change (slow); use a few
    hundred deg/s for fast rotation."""
    n = _n(duration_s, rate_hz)
    t = _mid_times(n, rate_hz)
    env = _envelope(t, duration_s, ramp_s)
    w = np.stack([np.sin(2 * math.pi * f * t + p) for f, p in zip(freqs_hz, phase_rad)], axis=1)
    return Trajectory.from_body_rate(rate_hz, w * (peak_rate_dps * DEG) * env[:, None], q_start)


def _envelope(t: Array, duration_s: float, ramp_s: float) -> Array:
    if ramp_s <= 0:
        return np.ones_like(t)
    up = np.clip(t / ramp_s, 0.0, 1.0)
    down = np.clip((duration_s - t) / ramp_s, 0.0, 1.0)
    return np.minimum(0.5 - 0.5 * np.cos(math.pi * up), 0.5 - 0.5 * np.cos(math.pi * down))


def steps(rate_hz: float, step_deg: float, n_steps: int, hold_s: float = 2.0, move_s: float = 0.2,
          axis: ArrayLike = (1.0, 0.0, 0.0), q_start: Optional[ArrayLike] = None,
          lead_s: float = 2.0) -> Trajectory:
    """A staircase: rest lead_s, then n_steps rotations of step_deg about the
    body axis (each at constant rate over move_s), each followed by hold_s of
    rest. For the effective-resolution test."""
    ax = np.asarray(axis, dtype=np.float64)
    ax = ax / np.linalg.norm(ax)
    n_lead = _n(lead_s, rate_hz)
    n_move = _n(move_s, rate_hz)
    n_hold = _n(hold_s, rate_hz)
    rate = step_deg * DEG / (n_move / rate_hz)
    seg = np.concatenate([np.tile(ax * rate, (n_move, 1)), np.zeros((n_hold, 3))])
    w = np.concatenate([np.zeros((n_lead, 3)), np.tile(seg, (n_steps, 1))])
    return Trajectory.from_body_rate(rate_hz, w, q_start)


def translation(duration_s: float, rate_hz: float, peak_acc_g: float = 5.0, freq_hz: float = 1.0,
                direction: ArrayLike = (1.0, 0.0, 0.0), q_start: Optional[ArrayLike] = None,
                ramp_s: float = 0.5) -> Trajectory:
    """At fixed attitude, moved back and forth: earth-frame linear
    acceleration peak * sin(2 pi f t) along direction."""
    n = _n(duration_s, rate_hz)
    t = np.arange(n) / rate_hz
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    a = peak_acc_g * G_M_S2 * np.sin(2 * math.pi * freq_hz * t) * _envelope(t, duration_s, ramp_s)
    return Trajectory.from_body_rate(rate_hz, np.zeros((n, 3)), q_start, a[:, None] * d)


def accel_pulses(duration_s: float, rate_hz: float, peak_g: float = 5.0, width_s: float = 0.05,
                 period_s: float = 1.0, direction: ArrayLike = (1.0, 0.0, 0.0), first_s: float = 1.0,
                 q_start: Optional[ArrayLike] = None) -> Trajectory:
    """Brief shocks at fixed attitude: half-sine linear-acceleration pulses of
    peak_g and width_s every period_s, starting at first_s."""
    n = _n(duration_s, rate_hz)
    t = np.arange(n) / rate_hz
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    ph = np.mod(t - first_s, period_s)
    on = (t >= first_s) & (ph < width_s)
    a = np.where(on, peak_g * G_M_S2 * np.sin(math.pi * ph / width_s), 0.0)
    return Trajectory.from_body_rate(rate_hz, np.zeros((n, 3)), q_start, a[:, None] * d)


def sustained_accel(duration_s: float, rate_hz: float, acc_g: float = 5.0,
                    direction: ArrayLike = (1.0, 0.0, 0.0), start_s: float = 1.0, hold_s: float = 3.0,
                    ramp_s: float = 0.5, q_start: Optional[ArrayLike] = None) -> Trajectory:
    """A sustained linear acceleration of acc_g along an earth direction,
    raised-cosine ramped in and out over ramp_s, held hold_s (as in a
    centrifuge or a lift, without the rotation)."""
    n = _n(duration_s, rate_hz)
    t = np.arange(n) / rate_hz
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    up = np.clip((t - start_s) / ramp_s, 0.0, 1.0)
    down = np.clip((start_s + 2 * ramp_s + hold_s - t) / ramp_s, 0.0, 1.0)
    env = np.minimum(0.5 - 0.5 * np.cos(math.pi * up), 0.5 - 0.5 * np.cos(math.pi * down))
    return Trajectory.from_body_rate(rate_hz, np.zeros((n, 3)), q_start,
                                     (acc_g * G_M_S2 * env)[:, None] * d)


def vibration(duration_s: float, rate_hz: float, acc_amp_g: float = 1.0, freq_hz: float = 37.0,
              ang_amp_deg: float = 0.1, q_start: Optional[ArrayLike] = None,
              seed_phase: float = 0.3) -> Trajectory:
    """Mounted on a vibrating frame: linear acceleration acc_amp_g at freq_hz
    along all three earth axes (different phases) and a small angular
    oscillation of ang_amp_deg about every body axis."""
    n = _n(duration_s, rate_hz)
    t = np.arange(n) / rate_hz
    tm = _mid_times(n, rate_hz)
    wf = 2 * math.pi * freq_hz
    # angle amp*sin(wf t) -> rate amp*wf*cos(wf t)
    w = np.stack([ang_amp_deg * DEG * wf * np.cos(wf * tm + seed_phase * i) for i in range(3)], 1)
    a = np.stack([acc_amp_g * G_M_S2 * np.sin(wf * t + 2.1 * i) for i in range(3)], 1)
    return Trajectory.from_body_rate(rate_hz, w, q_start, a)


def sphere_poses(rate_hz: float, n_poses: int = 26, hold_s: float = 1.0, move_s: float = 1.0,
                 q_start: Optional[ArrayLike] = None) -> Trajectory:
    """A rotation sequence that points the body up axis at n_poses directions
    spread evenly over the sphere (Fibonacci lattice), each with a different
    yaw, holding each pose hold_s: for accelerometer / magnetometer
    calibration. Moves between poses are constant-rate rotations, so the
    attitude is exact."""
    q0 = np.array([1.0, 0.0, 0.0, 0.0]) if q_start is None else _unit(q_start)
    k = np.arange(n_poses) + 0.5
    z = 1.0 - 2.0 * k / n_poses
    phi = math.pi * (1.0 + math.sqrt(5.0)) * k
    up_body = np.stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z], 1)
    n_move = _n(move_s, rate_hz)
    n_hold = _n(hold_s, rate_hz)
    rates = [np.zeros((n_hold, 3))]
    q = q0
    for i, u in enumerate(up_body):
        # attitude whose conj maps earth up onto u, then a yaw about up
        tilt = _from_to(u, np.array([0.0, 0.0, 1.0]))
        yaw = quat_exp(np.array([0.0, 0.0, 2.399963 * i]))
        target = quat_mul(yaw, tilt)
        rel = quat_mul(quat_conj(q), target)
        rv = quat_log(rel)
        rates.append(np.tile(rv / (n_move / rate_hz), (n_move, 1)))
        rates.append(np.zeros((n_hold, 3)))
        q = quat_mul(q, quat_exp(rv))
    return Trajectory.from_body_rate(rate_hz, np.concatenate(rates), q0)


def handheld_poses(rate_hz: float, n_poses: int = 14,
                   hold_s: Union[float, Tuple[float, float]] = (3.0, 5.0),
                   move_s: Union[float, Tuple[float, float]] = (1.5, 3.0), lead_s: float = 4.0,
                   wobble_deg: float = 25.0, lever_m: float = 0.08, lift_m: float = 0.1,
                   tremor_dps: float = 0.0, axes: Optional[ArrayLike] = None, seed: int = 0,
                   q_start: Optional[ArrayLike] = None) -> Tuple[Trajectory, List[slice]]:
    """A calibration session moved by hand: n_poses static poses (the device
    set down, held still hold_s seconds, a uniform draw in the (lo, hi) range),
    joined by hand motions of move_s seconds. Returns ``(trajectory,
    pose_slices)``: the slices index the samples of each hold (the lead rest
    is pose 0).

    Poses point the body up axis at directions spread over the sphere (a
    randomly turned Fibonacci lattice, visited in random order), each with a
    random yaw. A motion follows the rotation from one pose to the next with
    a minimum-jerk profile plus an excursion of up to wobble_deg about a
    random axis that returns to zero, so rate peaks, axes and paths vary as a
    hand's do. The sensor sits lever_m from the wrist about which it turns and
    is lifted lift_m during each motion: the accelerometer sees the linear
    acceleration of both; at the poses it is exactly zero.

    ``tremor_dps`` > 0 holds the poses in a hand instead: a rotation tremor
    of that rms rate (8-11 Hz components) during every hold. ``axes``: None
    for poses over the sphere, or a body axis (3,) about which every pose is
    a turn from the first (a degenerate session: rotations about one axis).
    Everything random comes from ``seed``.
    """
    rng = np.random.default_rng(seed)
    q0 = np.array([1.0, 0.0, 0.0, 0.0]) if q_start is None else _unit(q_start)
    if axes is None:
        k = np.arange(n_poses) + 0.5
        z = 1.0 - 2.0 * k / n_poses
        phi = math.pi * (1.0 + math.sqrt(5.0)) * k
        up = np.stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z], 1)
        turn = quat_exp(rng.standard_normal(3) * 2.0)
        up = quat_rotate(np.broadcast_to(turn, (n_poses, 4)), up)[rng.permutation(n_poses)]
        targets = []
        for u in up:
            tilt = _from_to(u, np.array([0.0, 0.0, 1.0]))
            yaw = quat_exp(np.array([0.0, 0.0, rng.uniform(-math.pi, math.pi)]))
            targets.append(quat_mul(yaw, tilt))
        targets[0] = q0
    else:
        ax = np.asarray(axes, dtype=np.float64)
        ax = ax / np.linalg.norm(ax)
        ang = np.cumsum(np.concatenate([[0.0], rng.uniform(60.0, 150.0, n_poses - 1)
                                        * rng.choice([-1.0, 1.0], n_poses - 1)])) * DEG
        targets = [quat_mul(q0, quat_exp(ax * a)) for a in ang]
    dt = 1.0 / rate_hz
    quats: List[Array] = []
    lin: List[Array] = []
    slices: List[slice] = []
    n_done = 0

    def hold(q: Array, dur: float) -> Array:
        n = _n(dur, rate_hz)
        qs = np.broadcast_to(q, (n, 4)).copy()
        if tremor_dps > 0.0:
            t = np.arange(n) * dt
            win = np.sin(math.pi * np.clip(t / dur, 0.0, 1.0)) ** 2
            ang = np.zeros((n, 3))
            for f in (8.0, 9.5, 11.0):
                a = rng.standard_normal(3)
                ang += np.sin(2 * math.pi * f * t[:, None] + rng.uniform(0, 2 * math.pi, 3)) \
                    * a / (2 * math.pi * f)
            ang *= win[:, None]
            rms = np.sqrt(np.mean(np.sum(np.diff(ang, axis=0) ** 2, axis=1) / 3.0)) * rate_hz
            ang *= (tremor_dps * DEG) / max(rms, 1e-12)
            qs = quat_mul(qs, quat_exp(ang))
        return qs

    def span(rng_range: Union[float, Tuple[float, float]]) -> float:
        lo, hi = ((rng_range, rng_range) if isinstance(rng_range, (int, float, np.number))
                  else rng_range)
        return float(rng.uniform(lo, hi))

    for i, q in enumerate(targets):
        if i > 0:  # the motion from targets[i - 1] to q
            qa = targets[i - 1]
            rv = quat_log(quat_mul(quat_conj(qa), q))
            dur = span(move_s)
            n = _n(dur, rate_hz)
            tau = (np.arange(n) + 1.0) / n
            s = tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
            w = rng.standard_normal(3)
            w *= rng.uniform(0.3, 1.0) * wobble_deg * DEG / np.linalg.norm(w)
            bump = np.sin(math.pi * tau) ** 2
            qm = quat_mul(quat_mul(np.broadcast_to(qa, (n, 4)), quat_exp(s[:, None] * rv)),
                          quat_exp(bump[:, None] * w))
            quats.append(qm)
            # position of the sensor: lever arm turned with the body, plus a lift
            lever = rng.standard_normal(3)
            lever *= lever_m / np.linalg.norm(lever)
            pos = quat_rotate(qm, lever) + (lift_m * bump)[:, None] * np.array([0.0, 0.0, 1.0])
            pos0 = quat_rotate(qa, lever)
            pos_ext = np.concatenate([[pos0, pos0], pos, [pos[-1], pos[-1]]])
            acc = (pos_ext[2:] - 2.0 * pos_ext[1:-1] + pos_ext[:-2]) * rate_hz ** 2
            lin.append(acc[1:-1] if acc.shape[0] == n + 2 else acc[:n])
            n_done += n
        dur = lead_s if i == 0 else span(hold_s)
        qs = hold(q, dur)
        slices.append(slice(n_done, n_done + qs.shape[0]))
        quats.append(qs)
        lin.append(np.zeros((qs.shape[0], 3)))
        n_done += qs.shape[0]
    quat = np.concatenate(quats)
    prev = np.concatenate([[q0], quat[:-1]])
    rates = quat_log(quat_mul(quat_conj(prev), quat)) * rate_hz
    rates[np.all(quat == prev, axis=1)] = 0.0  # holds: exactly at rest (no product rounding)
    traj = Trajectory.from_body_rate(rate_hz, rates, q0, np.concatenate(lin))
    return traj, slices


def slew(rate_hz: float, q_from: ArrayLike, q_to: ArrayLike, move_s: float = 1.0) -> Trajectory:
    """Rotate from attitude q_from to q_to at constant body rate in move_s (the
    shortest way); the last sample is exactly q_to up to rounding."""
    q0 = _unit(q_from)
    rv = quat_log(quat_mul(quat_conj(q0), _unit(q_to)))
    n = _n(move_s, rate_hz)
    return Trajectory.from_body_rate(rate_hz, np.tile(rv / (n / rate_hz), (n, 1)), q0)


def quat_from_euler_deg(roll: float, pitch: float, yaw: float) -> Array:
    """[w, x, y, z] of ZYX Euler angles (eq. (20) convention), degrees."""
    r, p, y = (math.radians(a) / 2.0 for a in (roll, pitch, yaw))
    qz = np.array([math.cos(y), 0.0, 0.0, math.sin(y)])
    qy = np.array([math.cos(p), 0.0, math.sin(p), 0.0])
    qx = np.array([math.cos(r), math.sin(r), 0.0, 0.0])
    return quat_mul(quat_mul(qz, qy), qx)


def _from_to(f: Array, t: Array) -> Array:
    """Smallest rotation taking unit f onto unit t."""
    f = f / np.linalg.norm(f)
    t = t / np.linalg.norm(t)
    c = float(np.dot(f, t))
    if c < -1 + 1e-12:
        perp = np.cross(f, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(f, [0.0, 1.0, 0.0])
        return np.concatenate([[0.0], perp / np.linalg.norm(perp)])
    q = np.concatenate([[1.0 + c], np.cross(f, t)])
    return q / np.linalg.norm(q)


def concat(*trajs: Trajectory) -> Trajectory:
    """Join trajectories of one rate end to end. Each is re-based onto the
    attitude where the previous one ended (body rates are unchanged; the
    earth-frame linear acceleration is rotated with it)."""
    if not trajs:
        raise ValueError("concat: no trajectory given")
    rate = trajs[0].rate_hz
    quats, gyrs, accs = [], [], []
    q_end = trajs[0].q_start
    for tr in trajs:
        if tr.rate_hz != rate:
            raise ValueError("concat: all trajectories need the same rate_hz")
        # left-multiplying by a fixed earth rotation keeps body rates
        re = quat_mul(q_end, quat_conj(tr.q_start))
        quats.append(quat_mul(re, tr.quat))
        gyrs.append(tr.gyr_rad_s)
        accs.append(quat_rotate(np.broadcast_to(re, tr.acc_lin_m_s2.shape[:-1] + (4,)),
                                tr.acc_lin_m_s2))
        q_end = quats[-1][-1]
    return Trajectory(rate, np.concatenate(quats), np.concatenate(gyrs), np.concatenate(accs),
                      trajs[0].q_start.copy())


def random_quat(n: int, rng: np.random.Generator) -> Array:
    """n attitudes uniform over the rotations (normalised 4-d normal draws)."""
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def random_rotation(n: int, rate_hz: float, rms_rate_rad_s: float = 1.0, seg: int = 50,
                    q_start: Optional[ArrayLike] = None, seed: int = 0,
                    rng: Optional[np.random.Generator] = None) -> Trajectory:
    """Tumbling at random: the body rate is constant over segments of seg
    samples, each segment's rate normal with rms_rate_rad_s rms magnitude;
    sample 0 is at rest at q_start (default: a random attitude, drawn after
    the rates). Each segment is integrated in closed form,
    q_s (x) exp(w k dt), so long trajectories cost one array operation per
    segment and the attitude stays exact."""
    rng = np.random.default_rng(seed) if rng is None else rng
    dt = 1.0 / rate_hz
    nseg = -(-n // seg)
    rates = rng.normal(scale=rms_rate_rad_s / math.sqrt(3.0), size=(nseg, 3))
    q0 = random_quat(1, rng)[0] if q_start is None else _unit(q_start)
    w = np.repeat(rates, seg, axis=0)[:n]
    w[0] = 0.0
    quat = np.empty((n, 4))
    quat[0] = q0
    k = np.arange(1, seg + 1)[:, None]
    qs, i = q0, 1
    for r in rates:
        m = min(seg, n - i)
        if m <= 0:
            break
        w[i:i + m] = r
        quat[i:i + m] = quat_mul(qs, quat_exp(r * dt * k[:m]))
        qs = quat[i + m - 1] / np.linalg.norm(quat[i + m - 1])
        i += m
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return Trajectory(float(rate_hz), quat, w, np.zeros((n, 3)), q0.copy())


def push_stop(rate_hz: float, q_start: Optional[ArrayLike] = None, peak_g: float = 5.0,
              width_s: float = 0.05, glide_s: float = 0.4, n_push: int = 10,
              period_s: float = 2.0, duration_s: float = 25.0,
              direction: ArrayLike = (0.6, 0.8, 0.0), first_s: float = 2.0) -> Trajectory:
    """At fixed attitude, pushed and stopped again: n_push half-sine pulses
    of peak_g and width_s along an earth direction every period_s from
    first_s, each followed glide_s later by the opposite pulse, so the
    velocity returns to zero (a pushed object that stops)."""
    n = _n(duration_s, rate_hz)
    t = np.arange(n) / rate_hz
    acc = np.zeros(n)
    for k in range(n_push):
        t0 = first_s + k * period_s
        for sgn, ts in ((1.0, t0), (-1.0, t0 + width_s + glide_s)):
            ph = t - ts
            on = (ph >= 0) & (ph < width_s)
            acc += np.where(on, sgn * peak_g * G_M_S2 * np.sin(math.pi * ph / width_s), 0.0)
    d = np.asarray(direction, dtype=np.float64)
    return Trajectory.from_body_rate(rate_hz, np.zeros((n, 3)), q_start,
                                     acc[:, None] * (d / np.linalg.norm(d)))


# ---- sensor configurations --------------------------------------------------

@dataclass
class Mpu6050Config:
    """MPU6050 error model; defaults from the data sheet (docs/sensors.md).

    Standard deviations of the per-device errors drawn at start-up are chosen
    so the data sheet's limits are about 3 sigma. Set a field to 0 to remove
    that error. Noise densities are the Allan-variance coefficients: a sample
    at rate f has standard deviation density * sqrt(f).
    """

    gyro_fs: int = 1                        # FS_SEL: +-500 deg/s
    accel_fs: int = 2                       # AFS_SEL: +-8 g (5 g claims need it)
    gyro_noise_dps_rthz: float = 0.005
    gyro_bias_instability_dph: float = 4.5
    gyro_bias_corr_s: float = 100.0         # Gauss-Markov correlation time
    gyro_turn_on_bias_dps: float = 2.0      # std per axis (data sheet: up to +-20)
    gyro_scale_err: float = 0.01            # std (tolerance +-3 %)
    gyro_cross_axis: float = 0.005          # std of each off-diagonal (max +-2 %)
    gyro_g_sens_dps_per_g: float = 0.1      # rate offset per g of specific force
    acc_noise_ug_rthz: float = 400.0
    acc_bias_mg: Tuple[float, float, float] = (17.0, 17.0, 27.0)  # std per axis (data sheet: 50, 50, 80)
    acc_scale_err: float = 0.01
    acc_cross_axis: float = 0.005
    temp_degc: float = 25.0
    # CONFIG DLPF_CFG: its group delay (sensors.MPU6050_GYRO_DELAY_S,
    # MPU6050_ACCEL_DELAY_S) delays the samples; 3 is the example
    # firmware's setting; None: no delay
    dlpf_cfg: Optional[int] = 3

    @classmethod
    def ideal(cls, **kw: Any) -> Mpu6050Config:
        """No errors but quantisation and saturation, and no low-pass delay."""
        base: Dict[str, Any] = dict(dlpf_cfg=None, gyro_noise_dps_rthz=0.0, gyro_bias_instability_dph=0.0,
                    gyro_turn_on_bias_dps=0.0, gyro_scale_err=0.0, gyro_cross_axis=0.0,
                    gyro_g_sens_dps_per_g=0.0, acc_noise_ug_rthz=0.0, acc_bias_mg=(0.0, 0.0, 0.0),
                    acc_scale_err=0.0, acc_cross_axis=0.0)
        base.update(kw)
        return cls(**base)


@dataclass
class Hmc5883lConfig:
    """HMC5883L error model (docs/sensors.md). Fields in uT in the body frame."""

    gain: int = 1                  # config B: 1090 LSB/gauss
    rate_hz: float = 75.0          # continuous-mode output rate
    clock_err: float = 0.002       # relative error of the chip's own clock
    noise_ut: float = 0.2          # std per axis per sample (about 2 mG)
    hard_iron_ut: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    soft_iron: Optional[np.ndarray] = None   # 3x3, applied to the body field; None = I
    scale_err: float = 0.0         # std of per-axis gain error
    cross_axis: float = 0.0        # std of each off-diagonal
    motor_ut_per_a: Tuple[float, float, float] = (0.0, 0.0, 0.0)  # interference field per amp
    motor_current_a: Optional[Callable[[Array], ArrayLike]] = None  # t_s -> A, or None

    @classmethod
    def ideal(cls, **kw: Any) -> Hmc5883lConfig:
        """No clock error and no noise; the other fields as given."""
        base: Dict[str, Any] = dict(clock_err=0.0, noise_ut=0.0)
        base.update(kw)
        return cls(**base)


@dataclass
class Qmc5883lConfig:
    """QMC5883L error model. Fields in uT in the body frame; the field
    errors are those of :class:`Hmc5883lConfig`.

    Data sheet: range +-2 G (12000 LSB/G) or +-8 G (3000 LSB/G), output
    rates 10 / 50 / 100 / 200 Hz from the chip's own oscillator, rms noise
    about 2 mG (+-2 G, OSR 512). The data sheet gives no tolerance for the
    oscillator; clock_err takes the HMC5883L model's 0.2 %.
    """

    rng: int = 0                   # CONTROL_1 RNG: +-2 G
    rate: int = 2                  # CONTROL_1 ODR: 100 Hz
    clock_err: float = 0.002
    noise_ut: float = 0.2          # std per axis per sample (about 2 mG)
    hard_iron_ut: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    soft_iron: Optional[np.ndarray] = None
    scale_err: float = 0.0
    cross_axis: float = 0.0
    motor_ut_per_a: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    motor_current_a: Optional[Callable[[Array], ArrayLike]] = None

    @property
    def rate_hz(self) -> float:
        """The output rate of the ODR setting, Hz."""
        return QMC5883L_RATES_HZ[self.rate]

    @classmethod
    def ideal(cls, **kw: Any) -> Qmc5883lConfig:
        """No clock error and no noise; the other fields as given."""
        base: Dict[str, Any] = dict(clock_err=0.0, noise_ut=0.0)
        base.update(kw)
        return cls(**base)


def gm_sigma_from_bias_instability(b: float, corr_s: float) -> float:
    """Standard deviation of a first-order Gauss-Markov process whose Allan
    deviation peaks at 0.664 b, the value the flat floor of a flicker-noise
    bias instability b has (sigma_A = b sqrt(2 ln 2 / pi)). The peak of a
    GM process is 0.6174 sigma at tau = 1.89 T, independent of T."""
    return b * math.sqrt(2.0 * math.log(2.0) / math.pi) / _GM_PEAK


def _gm_avar_unit(x: Array) -> Array:
    """Allan variance of a unit-variance Gauss-Markov process at tau = x T."""
    return (2.0 / x) * (1.0 - (3.0 - 4.0 * np.exp(-x) + np.exp(-2.0 * x)) / (2.0 * x))


_GM_PEAK = float(np.sqrt(np.max(_gm_avar_unit(np.linspace(0.5, 5.0, 20001)))))


def _gauss_markov(rng: np.random.Generator, n: int, dt: float, corr_s: float, sigma: float,
                  dims: int = 3) -> Array:
    """Exact discretisation of a stationary first-order Gauss-Markov process:
    b[k] = phi b[k-1] + w[k], phi = exp(-dt / T), var(w) = sigma^2 (1 - phi^2).
    Run blockwise with cumulative sums (numpy only) so long records are fast."""
    out = np.zeros((n, dims))
    if sigma == 0.0 or n == 0:
        return out
    phi = math.exp(-dt / corr_s)
    w = rng.standard_normal((n, dims)) * (sigma * math.sqrt(1.0 - phi * phi))
    w[0] = rng.standard_normal(dims) * sigma
    # block length with phi^-L <= e^5 keeps the scaled sums well conditioned
    blk = max(1, min(n, int(5.0 * corr_s / dt)))
    j = np.arange(blk)
    b_prev = np.zeros(dims)
    first = True
    for s in range(0, n, blk):
        m = min(blk, n - s)
        pw = phi ** j[:m]
        if first:
            acc = np.cumsum(w[s:s + m] / pw[:, None], axis=0)
            out[s:s + m] = pw[:, None] * acc
            first = False
        else:
            acc = np.cumsum(w[s:s + m] / pw[:, None] / phi, axis=0)
            out[s:s + m] = (phi * pw)[:, None] * (b_prev + acc)
        b_prev = out[s + m - 1]
    return out


def _misalign(rng: np.random.Generator, scale_std: float, cross_std: float) -> Array:
    m = np.eye(3) + np.diag(rng.standard_normal(3) * scale_std)
    off = rng.standard_normal((3, 3)) * cross_std
    np.fill_diagonal(off, 0.0)
    return m + off


def _quantise(x: Array, lo: int, hi: int) -> NDArray[np.int16]:
    return np.clip(np.rint(x), lo, hi).astype(np.int16)


# ---- byte encoders ---------------------------------------------------------

def encode_mpu6050(raw: ArrayLike) -> NDArray[np.uint8]:
    """(N, 7) int16 counts AX AY AZ TEMP GX GY GZ -> (N, 14) uint8 burst."""
    r = np.ascontiguousarray(np.asarray(raw, dtype=np.int16).reshape(-1, 7))
    return r.astype(">i2").view(np.uint8).reshape(-1, 14).copy()


def encode_hmc5883l(raw_xyz: ArrayLike) -> NDArray[np.uint8]:
    """(N, 3) int16 counts in X, Y, Z -> (N, 6) uint8 in the chip's X, Z, Y."""
    r = np.asarray(raw_xyz, dtype=np.int16).reshape(-1, 3)[:, [0, 2, 1]]
    return np.ascontiguousarray(r).astype(">i2").view(np.uint8).reshape(-1, 6).copy()


def encode_qmc5883l(raw_xyz: ArrayLike) -> NDArray[np.uint8]:
    """(N, 3) int16 counts in X, Y, Z -> (N, 6) uint8, each axis LSB first."""
    r = np.ascontiguousarray(np.asarray(raw_xyz, dtype=np.int16).reshape(-1, 3))
    return r.astype("<i2").view(np.uint8).reshape(-1, 6).copy()


# ---- the simulation --------------------------------------------------------

@dataclass
class Recording:
    """What the simulated device produced, and the truth behind it."""

    traj: Trajectory
    imu_bytes: np.ndarray      # (N, 14) uint8: one burst per IMU sample
    imu_raw: np.ndarray        # (N, 7) int16
    mag_bytes: np.ndarray      # (N, 6) uint8: the data registers as polled at each IMU step
    mag_new: np.ndarray        # (N,) bool: a new magnetometer sample arrived this step
    t_mag_s: np.ndarray        # (M,) times of the magnetometer samples
    mag_raw: np.ndarray        # (M, 3) int16, X Y Z
    imu: Mpu6050Config
    mag: Union[Hmc5883lConfig, Qmc5883lConfig]
    earth: EarthField
    truth: dict = field(default_factory=dict)  # drawn errors: gyro bias etc.
    # (N,) uint8: the status register as polled at each IMU step (HMC5883L:
    # RDY; QMC5883L: DRDY, OVL, DOR); None for recordings made without it
    mag_status: Optional[np.ndarray] = None

    @property
    def mag_chip(self) -> str:
        """"hmc5883l" or "qmc5883l"."""
        return "qmc5883l" if isinstance(self.mag, Qmc5883lConfig) else "hmc5883l"

    @property
    def rate_hz(self) -> float:
        return self.traj.rate_hz


def simulate(traj: Trajectory, imu: Optional[Mpu6050Config] = None,
             mag: Union[Hmc5883lConfig, Qmc5883lConfig, None] = None,
             earth: EarthField = SHIJIAZHUANG, seed: int = 0,
             rng: Optional[np.random.Generator] = None) -> Recording:
    """Run the sensor models over a trajectory.

    Returns a :class:`Recording`; ``truth`` holds the per-device errors drawn
    (``gyro_bias_rad_s`` (N, 3) including turn-on and Gauss-Markov parts,
    ``gyro_matrix``, ``acc_bias_m_s2``, ``acc_matrix``, ``mag_matrix``,
    ``mag_offset_ut``) so tests can check the estimates against them.
    """
    imu = Mpu6050Config() if imu is None else imu
    mag = Hmc5883lConfig() if mag is None else mag
    rng = np.random.default_rng(seed) if rng is None else rng
    n, fs, dt = traj.n, traj.rate_hz, traj.dt_s
    truth: Dict[str, Any] = {}

    # -- MPU6050 -- one draw order, so a seed means the same device
    g_lsb = MPU6050_GYRO_LSB_PER_DPS[imu.gyro_fs] / DEG     # LSB per rad/s
    a_lsb = MPU6050_ACCEL_LSB_PER_G[imu.accel_fs] / G_M_S2  # LSB per m/s^2
    gyro_m = _misalign(rng, imu.gyro_scale_err, imu.gyro_cross_axis)
    acc_m = _misalign(rng, imu.acc_scale_err, imu.acc_cross_axis)
    b_on = rng.standard_normal(3) * imu.gyro_turn_on_bias_dps * DEG
    acc_b = rng.standard_normal(3) * np.asarray(imu.acc_bias_mg) * 1e-3 * G_M_S2
    sig_gm = gm_sigma_from_bias_instability(imu.gyro_bias_instability_dph / 3600.0 * DEG,
                                            imu.gyro_bias_corr_s)
    b_gm = _gauss_markov(rng, n, dt, imu.gyro_bias_corr_s, sig_gm)
    if imu.dlpf_cfg is None:
        f_body = traj.specific_force_body()
        w_body = traj.gyr_rad_s
    else:
        # the low-pass filter's group delay: each sample reads the motion
        # that long before its time (its bandwidth is not modelled)
        if imu.dlpf_cfg not in range(len(MPU6050_GYRO_DELAY_S)):
            raise ValueError(f"dlpf_cfg: must be None or 0..6, got {imu.dlpf_cfg!r}")
        f_body = traj.specific_force_at(traj.t_s - MPU6050_ACCEL_DELAY_S[imu.dlpf_cfg])
        w_body = traj.rate_at(traj.t_s - MPU6050_GYRO_DELAY_S[imu.dlpf_cfg])
    g_sens = imu.gyro_g_sens_dps_per_g * DEG / G_M_S2 * f_body
    gyr = (w_body @ gyro_m.T + b_on + b_gm + g_sens
           + rng.standard_normal((n, 3)) * imu.gyro_noise_dps_rthz * DEG * math.sqrt(fs))
    acc = (f_body @ acc_m.T + acc_b
           + rng.standard_normal((n, 3)) * imu.acc_noise_ug_rthz * 1e-6 * G_M_S2 * math.sqrt(fs))
    temp = np.full(n, (imu.temp_degc - 36.53) * 340.0)
    raw = np.empty((n, 7), np.int16)
    raw[:, 0:3] = _quantise(acc * a_lsb, -32768, 32767)
    raw[:, 3] = _quantise(temp, -32768, 32767)
    raw[:, 4:7] = _quantise(gyr * g_lsb, -32768, 32767)
    truth.update(gyro_bias_rad_s=b_on + b_gm, gyro_turn_on_rad_s=b_on, gyro_matrix=gyro_m,
                 gyro_offset_rad_s=b_on + b_gm + g_sens,
                 acc_bias_m_s2=acc_b, acc_matrix=acc_m)

    # -- the magnetometer on its own clock --
    qmc = isinstance(mag, Qmc5883lConfig)
    period = 1.0 / (mag.rate_hz * (1.0 + mag.clock_err))
    t0 = rng.uniform(0.0, period)  # phase relative to the IMU
    t_end = (n - 1) / fs
    t_mag: Array = np.asarray(t0 + period * np.arange(int(math.floor((t_end - t0) / period)) + 1)
                              if t0 <= t_end else np.zeros(0), dtype=np.float64)
    mag_m = _misalign(rng, mag.scale_err, mag.cross_axis)
    if mag.soft_iron is not None:
        mag_m = mag_m @ np.asarray(mag.soft_iron, dtype=np.float64)
    off = np.asarray(mag.hard_iron_ut, dtype=np.float64)
    h_body = _rotate_inv(traj.quat_at(t_mag), earth.vector_ut)
    m = h_body @ mag_m.T + off
    if mag.motor_current_a is not None:
        cur = np.asarray(mag.motor_current_a(t_mag), dtype=np.float64).reshape(-1, 1)
        m = m + cur * np.asarray(mag.motor_ut_per_a, dtype=np.float64)
    m = m + rng.standard_normal(m.shape) * mag.noise_ut
    if isinstance(mag, Qmc5883lConfig):
        # an axis beyond the int16 range clips at the rail and sets OVL
        counts = np.rint(m / 100.0 * QMC5883L_LSB_PER_GAUSS[mag.rng])
        over_row = ((counts < -32768) | (counts > 32767)).any(axis=1)
        mraw = np.clip(counts, -32768, 32767).astype(np.int16)
    else:
        counts = np.rint(m / 100.0 * HMC5883L_LSB_PER_GAUSS[mag.gain])
        over = (counts < -2048) | (counts > 2047)
        mraw = np.where(over, -4096, counts).astype(np.int16)
        over_row = over.any(axis=1)
    truth.update(mag_matrix=mag_m, mag_offset_ut=off)

    # polled once per IMU step: the latest sample at or before t[k]
    t_imu = traj.t_s
    idx = np.searchsorted(t_mag, t_imu + 1e-12, side="right") - 1
    prev = np.concatenate(([-1], idx[:-1]))
    new = (idx >= 0) & (idx != prev)
    held = np.zeros((n, 3), np.int16)
    held[idx >= 0] = mraw[idx[idx >= 0]]
    status = new.astype(np.uint8)  # RDY / DRDY
    if qmc:
        # OVL follows the sample in the registers; DOR when a sample was
        # overwritten unread since the previous poll
        have = idx >= 0
        ovl = np.zeros(n, bool)
        ovl[have] = np.asarray(over_row)[idx[have]]
        skipped = new & (idx - prev > 1)
        status = status | (ovl.astype(np.uint8) << 1) | (skipped.astype(np.uint8) << 2)
        mbytes = encode_qmc5883l(held)
    else:
        mbytes = encode_hmc5883l(held)
    return Recording(traj, encode_mpu6050(raw), raw, mbytes, new, t_mag, mraw,
                     imu, mag, earth, truth, status)


# ---- ideal sensors in SI units ----------------------------------------------

def ideal_sensors(traj: Trajectory, earth: EarthField = SHIJIAZHUANG,
                  gyr_bias: ArrayLike = (0.0, 0.0, 0.0), mag_extra_earth: Optional[ArrayLike] = None,
                  mag_extra_body: Optional[ArrayLike] = None, gyr_noise: float = 0.0,
                  acc_noise: float = 0.0, mag_noise: float = 0.0, seed: int = 0,
                  rng: Optional[np.random.Generator] = None) -> Tuple[Array, Array, Array]:
    """What exact sensors read along a trajectory, plus only the errors
    asked for: (gyr rad/s, acc m/s^2, mag uT), (N, 3) float64 each.

    gyr is the trajectory's body rate plus gyr_bias; acc the specific force
    R^T (a_lin + g up); mag the earth field in the body frame.
    mag_extra_earth: (N, 3) or (3,) field added in the earth frame (a magnet
    fixed in the room); mag_extra_body: (N, 3) or (3,) added in the body
    frame (a magnet riding along). The noise figures are per-sample standard
    deviations of white noise, drawn gyr, acc, mag in that order (always,
    so a seed gives the same noise whichever figures are zero)."""
    rng = np.random.default_rng(seed) if rng is None else rng
    n = traj.n
    gyr = traj.gyr_rad_s + np.asarray(gyr_bias, dtype=np.float64)
    acc = traj.specific_force_body()
    fld = np.broadcast_to(earth.vector_ut, (n, 3)).astype(np.float64)
    if mag_extra_earth is not None:
        fld = fld + np.asarray(mag_extra_earth, dtype=np.float64)
    mag = _rotate_inv(traj.quat, fld)
    if mag_extra_body is not None:
        mag = mag + np.asarray(mag_extra_body, dtype=np.float64)
    gyr = gyr + rng.standard_normal((n, 3)) * gyr_noise
    acc = acc + rng.standard_normal((n, 3)) * acc_noise
    mag = mag + rng.standard_normal((n, 3)) * mag_noise
    return gyr, acc, mag


def magnet_pass(traj: Trajectory, peak_ut: float, t_mid_s: float, width_s: float,
                direction: ArrayLike = (1.0, 0.3, 0.5)) -> Array:
    """Earth-frame field (N, 3) of a magnet the body passes: a fixed
    direction whose magnitude rises and falls as a Gaussian of the time
    (peak_ut at t_mid_s, standard deviation width_s). For
    ``ideal_sensors(..., mag_extra_earth=...)``."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    amp = peak_ut * np.exp(-0.5 * ((traj.t_s - t_mid_s) / width_s) ** 2)
    return amp[:, None] * d


# ---- calibration sets in raw counts -------------------------------------------
# What a calibration is given: poses at rest, read in counts. The MPU6050
# accelerometer at +-2 g (16384 LSB/g) with the DLPF at 10 Hz (the usual
# setting for a calibration at rest): 400 ug/sqrt(Hz) over a 10 Hz
# single-pole bandwidth (noise bandwidth 10 pi / 2 Hz) is 1.6 mg rms; its
# zero-g offset up to +-50 mg (x, y) and +-80 mg (z) and sensitivity
# tolerance +-3 % (docs/sensors.md). The HMC5883L at gain 1 (1090 LSB/G)
# in the Shijiazhuang field with 2 LSB rms noise and a board's hard and
# soft iron. The gyro at rest with a zero-rate offset and white noise.

ACC_CAL_LSB_PER_G = 16384.0
ACC_CAL_NOISE_G = 400e-6 * math.sqrt(10.0 * math.pi / 2.0)
MAG_CAL_LSB_PER_GAUSS = 1090.0
MAG_CAL_NOISE_LSB = 2.0
MAG_CAL_HARD_IRON_LSB = (62.0, -118.0, 35.0)


def uniform_directions(n: int, rng: np.random.Generator) -> Array:
    """n unit vectors uniform on the sphere, (n, 3)."""
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1)[:, None]


def acc_rest_counts(seed: int, n: int = 500,
                    directions: Optional[ArrayLike] = None) -> Tuple[Array, Array, Array]:
    """Raw accelerometer counts of n poses at rest: gravity along the unit
    body directions `directions` (default: n uniform on the sphere), with a
    zero-g offset and per-axis sensitivity drawn uniformly within the data
    sheet's limits, white noise, rounded to counts. Returns (raw, o, g):
    (n, 3) float64 counts and the true parameters of the paper's eq. (3),
    c = (raw + o) g in units of g."""
    rng = np.random.default_rng(seed)
    u = uniform_directions(rng=rng, n=n) if directions is None \
        else np.asarray(directions, dtype=np.float64)
    off_g = rng.uniform(-1.0, 1.0, 3) * np.array([0.05, 0.05, 0.08])
    sens = ACC_CAL_LSB_PER_G * (1.0 + rng.uniform(-0.03, 0.03, 3))  # counts per g
    raw = np.round((u + rng.normal(size=u.shape) * ACC_CAL_NOISE_G) * sens
                   + off_g * ACC_CAL_LSB_PER_G)
    return raw, -off_g * ACC_CAL_LSB_PER_G, 1.0 / sens


def soft_iron_matrix(coupling: float, scale: Sequence[float] = (1.02, 0.97, 1.01)) -> Array:
    """A symmetric soft-iron matrix: per-axis gains `scale` on the
    diagonal, `coupling` off it."""
    s = np.diag(np.asarray(scale, dtype=np.float64))
    s[0, 1] = s[1, 0] = s[0, 2] = s[2, 0] = s[1, 2] = s[2, 1] = coupling
    return s


def mag_rest_counts(quat: ArrayLike, soft_iron: ArrayLike,
                    hard_iron_lsb: ArrayLike = MAG_CAL_HARD_IRON_LSB,
                    rng: Optional[np.random.Generator] = None,
                    earth: EarthField = SHIJIAZHUANG) -> Array:
    """Raw HMC5883L counts (gain 1) at the attitudes quat (N, 4):
    S R^T h + hard iron, plus MAG_CAL_NOISE_LSB rms noise when rng is given,
    rounded; (N, 3) float64."""
    h_gauss = earth.vector_ut / 100.0
    body = _rotate_inv(np.asarray(quat, dtype=np.float64), h_gauss) * MAG_CAL_LSB_PER_GAUSS
    m = body @ np.asarray(soft_iron, dtype=np.float64).T + np.asarray(hard_iron_lsb, np.float64)
    if rng is not None:
        m = m + rng.normal(size=m.shape) * MAG_CAL_NOISE_LSB
    return np.round(m)


def gyro_rest_counts(seed: int, n: int = 1000, full_scale_dps: int = 250,
                     bias_dps: Sequence[float] = (3.1, -12.5, 0.7),
                     noise_dps: float = 0.05) -> NDArray[np.int16]:
    """Raw MPU6050 gyro counts (n, 3) at rest: a zero-rate offset bias_dps
    plus white noise of noise_dps rms, at the full scale +-full_scale_dps
    (250, 500, 1000 or 2000)."""
    rng = np.random.default_rng(seed)
    fs_sel = {250: 0, 500: 1, 1000: 2, 2000: 3}[full_scale_dps]
    lsb = MPU6050_GYRO_LSB_PER_DPS[fs_sel]
    return np.round((np.array(bias_dps) + rng.normal(size=(n, 3)) * noise_dps) * lsb).astype(np.int16)


def replace(cfg: Any, **kw: Any) -> Any:
    """dataclasses.replace, re-exported for convenience."""
    return dataclasses.replace(cfg, **kw)
