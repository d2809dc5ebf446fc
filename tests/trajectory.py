"""A small exact trajectory generator for the core tests.

The body turns with piecewise-constant angular velocity, so the true
attitude is integrated exactly with the exponential map and the gyro reads
exactly that rate; accelerometer and magnetometer read the earth vectors
rotated into the body. Seeded and reproducible.
"""
import numpy as np

from reference import qmul


def expq(rotvec):
    """Quaternion of a rotation vector (rows)."""
    rotvec = np.atleast_2d(rotvec)
    th = np.linalg.norm(rotvec, axis=1, keepdims=True)
    s = np.where(th > 0, np.sin(th / 2) / np.where(th > 0, th, 1), 0.5)
    return np.hstack([np.cos(th / 2), rotvec * s])


def random_quat(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def rotate_inv(q, v):
    """Earth vector v into the body for each row of q: conj(q) v q."""
    w, x, y, z = q.T
    # R^T v with R(q) rows
    r = np.empty((len(q), 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return np.einsum("nji,j->ni", r, v)


def make(n=2000, dt=0.01, rate_rad_s=1.0, seg=50, incl_deg=57.4, seed=1,
         gyr_noise=0.0, acc_noise=0.0, mag_noise=0.0, q0=None):
    """Returns dict with gyr (N,3), acc (N,3), mag (N,3), quat (N,4) truth,
    dt and incl (rad). Sample i's gyro is the rate over (t_{i-1}, t_i]."""
    rng = np.random.default_rng(seed)
    nseg = -(-n // seg)
    rates = rng.normal(scale=rate_rad_s / np.sqrt(3), size=(nseg, 3))
    w = np.repeat(rates, seg, axis=0)[:n]
    w[0] = 0.0
    q = np.empty((n, 4))
    q[0] = random_quat(rng, 1)[0] if q0 is None else q0
    inc = expq(w * dt)
    for i in range(1, n):
        q[i] = qmul(q[i - 1], inc[i])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    incl = np.radians(incl_deg)
    g = np.array([0.0, 0.0, 9.80665])
    h = 54.2 * np.array([0.0, np.cos(incl), -np.sin(incl)])
    acc = rotate_inv(q, g) + rng.normal(scale=acc_noise, size=(n, 3))
    mag = rotate_inv(q, h) + rng.normal(scale=mag_noise, size=(n, 3))
    gyr = w + rng.normal(scale=gyr_noise, size=(n, 3))
    return dict(gyr=gyr, acc=acc, mag=mag, quat=q, dt=dt, incl=incl)
