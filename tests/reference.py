"""Independent float64 reference of the paper's equations, written directly
from the printed text (with the corrections of docs/design.md), in plain numpy.

Nothing here is shared with the C module: eq. (13)-(14) are taken literally
with trigonometry, the two rotations of eq. (15)-(18) are composed as
printed, and the rotation matrix R(q) of eq. (16) is written out.
Quaternions are [w, x, y, z], body to earth.
"""
import numpy as np


def qmul(a, b):
    """Hamilton product, broadcasting over leading axes."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def qconj(q):
    q = np.asarray(q, float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def rotmat(q):
    """R(q) such that v_E = R v_A."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotate(q, v):
    return rotmat(q) @ np.asarray(v, float)


def gyro_step(q, w, dt):
    """eq. (7)-(8), radicand clamped at 0 (docs/design.md)."""
    h = np.asarray(w, float) * dt / 2.0
    rad = 1.0 - h @ h
    if rad >= 0:
        r = np.array([np.sqrt(rad), *h])
    else:
        r = np.array([0.0, *(h / np.linalg.norm(h))])
    return qmul(q, r)


def quaternion(axis, theta):
    """eq. (13)."""
    axis = np.asarray(axis, float)
    n = np.linalg.norm(axis)
    if n == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.array([np.cos(theta / 2), *(axis / n * np.sin(theta / 2))])


def rotate_onto(f, t):
    """eq. (14) taken literally: quaternion(f x t, atan2(|f x t|, f . t))."""
    c = np.cross(f, t)
    return quaternion(c, np.arctan2(np.linalg.norm(c), np.dot(f, t)))


def ref_field(incl):
    """Standardised a_c and h_c (eq. (11)-(12) inputs)."""
    return np.array([0.0, 0.0, 1.0]), np.array([0.0, np.cos(incl), -np.sin(incl)])


def accmag(acc, mag, incl):
    """eq. (9)-(18) as printed, in float64. Returns q_acc&mag."""
    a_m = np.asarray(acc, float)
    h_m = np.asarray(mag, float)
    a_c, h_c = ref_field(incl)
    c_m = np.cross(a_m, h_m) / (np.linalg.norm(a_m) * np.linalg.norm(h_m))  # (9)
    d_m = a_m / np.linalg.norm(a_m) + h_m / np.linalg.norm(h_m)  # (10)
    c_c = np.cross(a_c, h_c)  # (11)
    d_c = a_c + h_c  # (12)
    q1 = rotate_onto(c_m, c_c)  # (15)
    d_m1 = rotmat(q1) @ d_m  # (16)
    q2 = rotate_onto(d_m1, d_c)  # (17)
    return qmul(q2, q1)  # (18)


def interp(q_gyr, q_am, alpha):
    """eq. (19) with hemisphere alignment (docs/design.md)."""
    q_am = np.asarray(q_am, float)
    if np.dot(q_gyr, q_am) < 0:
        q_am = -q_am
    t = alpha * q_am + (1 - alpha) * np.asarray(q_gyr, float)
    return t / np.linalg.norm(t)


def euler(q):
    """eq. (20) with the corrected roll and a clamped pitch. [roll, pitch, yaw]."""
    w, x, y, z = np.moveaxis(np.asarray(q, float), -1, 0)
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    return np.stack([roll, pitch, yaw], axis=-1)


def euler_printed_roll(q):
    """The roll exactly as printed in eq. (20): atan2(2 w x + y z, ...)."""
    w, x, y, z = np.moveaxis(np.asarray(q, float), -1, 0)
    return np.arctan2(2 * w * x + y * z, 1 - 2 * x * x - 2 * y * y)


def tilt(acc):
    """Smallest rotation taking the measured up direction onto z."""
    a = np.asarray(acc, float) / np.linalg.norm(acc)
    return rotate_onto(a, np.array([0.0, 0.0, 1.0]))


def filter_run(gyr, acc, mag, dt, alpha, incl):
    """The whole paper filter in float64: first sample sets the attitude
    from acc/mag, then eq. (7)-(8), eq. (9)-(18), eq. (19) per sample."""
    n = len(gyr)
    out = np.empty((n, 4))
    q = None
    for i in range(n):
        q_am = accmag(acc[i], mag[i], incl)
        if q is None:
            q = q_am
        else:
            q = interp(gyro_step(q, gyr[i], dt), q_am, alpha)
        if q[0] < 0:
            pass
        out[i] = q
    return out


def quat_angle(a, b):
    """Angle in rad between rotations a and b (rows), accurate near zero:
    2 atan2(|vec(conj(a) b)|, |w(conj(a) b)|) after normalising in float64
    (2 acos(|a.b|) would turn the 1e-7 norm error of a float32 quaternion
    into a 1e-3 rad angle)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    e = qmul(qconj(a), b)
    return 2 * np.arctan2(np.linalg.norm(e[..., 1:], axis=-1), np.abs(e[..., 0]))
