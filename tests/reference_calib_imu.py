"""Independent float64 reference of the IMU calibration (Tedaldi, Pretto and
Menegatti's model with the magnetometer as a second reference), solved by
scipy.optimize.least_squares over the whole stored log.

Nothing here is shared with the C module: the poses are given (the
simulator's hold intervals, trimmed), every residual evaluation re-integrates
every gyro sample of every motion through the candidate calibration exactly
(scipy Rotation products of exp(w dt), no linearisation), and the
accelerometer model is fitted on the poses' mean vectors with the geometric
residual |W (a - b)| - G, W symmetric.

Model, as the C documents it: w = (I + E) k (raw - b(t)), k the data-sheet
gain, b(t) moving linearly over each motion from the rest bias of the pose it
leaves to that of the pose it reaches; gravity directions u_k and field
directions Q n_k (n_k through the magnetometer's calibration, Q = exp(phi)
its frame's rotation into the accelerometer's) satisfy u_{k+1} = R_k^T u_k,
R_k the motion's rotation from its end to its start.
"""
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation


def _product(rot):
    """Ordered product rot[0] * rot[1] * ... by pairwise reduction."""
    while len(rot) > 1:
        last = rot[len(rot) - 1:] if len(rot) % 2 else None
        even = rot[:len(rot) - 1] if last is not None else rot
        rot = even[0::2] * even[1::2]
        if last is not None:
            rot = Rotation.concatenate([rot, last])
    return rot[0]


def _sym(x):
    return np.array([[x[0], x[1], x[2]], [x[1], x[3], x[4]], [x[2], x[4], x[5]]])


def fit(gyro_raw, acc_raw, poses, gain, dt, mag_raw=None, mag_new=None, mag_affine=None,
        field=1.0, margin=10):
    """Returns dict(acc_b, acc_w, e (3, 3), phi (3,), gyro_b (3,), result)."""
    poses = [slice(p.start + margin, p.stop - margin) for p in poses]
    a_mean = np.array([acc_raw[p].astype(np.float64).mean(0) for p in poses])
    g_mean = np.array([gyro_raw[p].astype(np.float64).mean(0) for p in poses])
    r0 = np.mean(np.linalg.norm(a_mean, axis=1))
    ra = least_squares(lambda x: np.linalg.norm((a_mean - x[:3]) @ _sym(x[3:]).T, axis=1) - field,
                       np.r_[0, 0, 0, field / r0, 0, 0, field / r0, 0, field / r0],
                       method="lm", xtol=1e-15, ftol=1e-15)
    acc_b, acc_w = ra.x[:3], _sym(ra.x[3:])
    u = (a_mean - acc_b) @ acc_w.T
    u /= np.linalg.norm(u, axis=1)[:, None]
    use_mag = mag_affine is not None
    if use_mag:
        mb, mm = mag_affine
        nm = []
        for p in poses:
            sel = np.zeros(len(mag_new), bool)
            sel[p] = True
            v = mm @ (mag_raw[sel & mag_new].astype(np.float64).mean(0) - mb)
            nm.append(v / np.linalg.norm(v))
        nm = np.array(nm)
    segs = []
    for k in range(len(poses) - 1):
        s, e = poses[k].stop, poses[k + 1].start
        tau = (np.arange(e - s) + 0.5) / (e - s)
        segs.append(gyro_raw[s:e].astype(np.float64) - g_mean[k] - tau[:, None] * (g_mean[k + 1] - g_mean[k]))

    def residuals(x):
        m = (np.eye(3) + x[:9].reshape(3, 3)) * gain
        q = Rotation.from_rotvec(x[9:12]).as_matrix()
        out = []
        for k, d in enumerate(segs):
            r = _product(Rotation.from_rotvec(d @ m.T * dt)).as_matrix()
            out.append(u[k + 1] - r.T @ u[k])
            if use_mag:
                out.append(q @ nm[k + 1] - r.T @ q @ nm[k])
        return np.concatenate(out)

    npar = 12 if use_mag else 9
    res = least_squares(lambda x: residuals(np.r_[x, np.zeros(12 - npar)]), np.zeros(npar),
                        method="lm", xtol=1e-12, ftol=1e-12)
    x = np.r_[res.x, np.zeros(12 - npar)]
    n = np.array([p.stop - p.start for p in poses], np.float64)
    return dict(acc_b=acc_b, acc_w=acc_w, e=x[:9].reshape(3, 3), phi=x[9:12],
                gyro_b=(g_mean * n[:, None]).sum(0) / n.sum(), result=res)


def polar(d):
    """d = Q S, Q a rotation, S symmetric positive definite."""
    u, _, vt = np.linalg.svd(d)
    q = u @ vt
    return q, q.T @ d


def errors(gyro_m, acc_m, truth, gyro_lsb_rad_s, acc_lsb_g):
    """Calibration against the simulator's truth, in the accelerometer's frame.

    D_a = acc_m A (the calibrated accelerometer per true specific force in g)
    = Q S: S - I holds the accelerometer's scale errors (diagonal) and axis
    misalignments (off-diagonal, rad) once the frame's rotation Q is taken out.
    D_g = Q^T gyro_m G (calibrated rate per true rate, in the accelerometer's
    frame) - I: the gyro's scale (diagonal) and misalignment errors.
    Returns dict(acc_scale_pct, acc_mis_deg, gyro_scale_pct, gyro_mis_deg)
    (largest absolute entries), and the matrices."""
    a = np.asarray(truth["acc_matrix"]) * acc_lsb_g
    g = np.asarray(truth["gyro_matrix"]) * gyro_lsb_rad_s
    q, s = polar(np.asarray(acc_m) @ a)
    dg = q.T @ np.asarray(gyro_m) @ g
    off = lambda x: np.max(np.abs(x - np.diag(np.diag(x))))  # noqa: E731
    return dict(acc_scale_pct=100 * np.max(np.abs(np.diag(s) - 1)), acc_mis_deg=np.degrees(off(s)),
                gyro_scale_pct=100 * np.max(np.abs(np.diag(dg) - 1)),
                gyro_mis_deg=np.degrees(off(dg)), d_gyro=dg, s_acc=s, q=q)
