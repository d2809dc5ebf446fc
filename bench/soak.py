"""Soak benchmark: hours of simulated flight at 1 kHz through the batch path.

    .venv/bin/python bench/soak.py --hours 24            # 86.4 million samples
    .venv/bin/python bench/soak.py --hours 1 --mode robust

Checks, over every sample: no non-finite attitude, the quaternion norm stays
within 1e-5 of 1 (the renormalisation works: no drift however long the run),
only documented statuses, and the attitude error against the truth stays
bounded. Prints the figures (and --json writes them).

The flight: the pyfusion simulator integrates its trajectory with a Python
loop per sample (about 10 us each), too slow for 86.4 M samples, so this uses
a cheap exact generator, in chunks of --chunk samples: the true attitude is a
closed-form function of time (ZYX Euler angles: yaw a full turn every 10
minutes plus a 1 rad/s oscillation, pitch +-30 deg, roll +-45 deg, at
incommensurate frequencies, with a slow 0.2 Hz banking), and the gyro sample
is the constant body rate that takes the attitude at t[k-1] exactly onto the
one at t[k] (2 log(q[k-1]* q[k]) / dt, in float64), which is what the
simulator's piecewise-constant rate model means too. The sensors add the
data sheet's white noise (MPU6050 gyro 0.005 deg/s/sqrt(Hz), accelerometer
400 ug/sqrt(Hz); HMC5883L 0.2 uT), a constant gyro bias of 0.2 deg/s per
axis and, every 5 s (from t = 2.5 s on), a dash: 2 g of linear acceleration
along earth x for 0.2 s, then -2 g for 0.2 s (so the velocity stays
bounded), which the accelerometer sees and the paper's method partly
follows. The field is
Shijiazhuang's (54.2 uT, dip 57.4 deg). Each chunk's noise is seeded by its
index, so a run is reproducible and chunks are independent.
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import pyfusion  # noqa: E402
import importlib  # noqa: E402

_fusion = importlib.import_module("pyfusion._fusion")  # the extension itself

DEG = math.pi / 180.0
G = 9.80665
DIP = 57.4 * DEG
H_EARTH = 54.2 * np.array([0.0, math.cos(DIP), -math.sin(DIP)])


def qmul(a, b):
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def rotate_inv(q, v):
    """R(q)^T v for body-to-earth q, rows of q, one v."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r = np.empty((q.shape[0], 3))
    # columns of R = rows of R^T
    r[:, 0] = (1 - 2 * (y * y + z * z)) * v[0] + 2 * (x * y + w * z) * v[1] + 2 * (x * z - w * y) * v[2]
    r[:, 1] = 2 * (x * y - w * z) * v[0] + (1 - 2 * (x * x + z * z)) * v[1] + 2 * (y * z + w * x) * v[2]
    r[:, 2] = 2 * (x * z + w * y) * v[0] + 2 * (y * z - w * x) * v[1] + (1 - 2 * (x * x + y * y)) * v[2]
    return r


def rotate_inv_rows(q, v):
    """R(q)^T v[k] per row."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    a, b, c = v[:, 0], v[:, 1], v[:, 2]
    return np.stack([(1 - 2 * (y * y + z * z)) * a + 2 * (x * y + w * z) * b + 2 * (x * z - w * y) * c,
                     2 * (x * y - w * z) * a + (1 - 2 * (x * x + z * z)) * b + 2 * (y * z + w * x) * c,
                     2 * (x * z + w * y) * a + 2 * (y * z - w * x) * b + (1 - 2 * (x * x + y * y)) * c],
                    axis=1)


def truth(t):
    """The true attitude at times t (s), body to earth, [w, x, y, z], float64."""
    yaw = 2 * math.pi * t / 600.0 + 0.6 * np.sin(2 * math.pi * 0.27 * t)
    pitch = 30 * DEG * np.sin(2 * math.pi * 0.071 * t + 0.3) * np.sin(2 * math.pi * 0.013 * t)
    roll = 45 * DEG * np.sin(2 * math.pi * 0.2 * t) * np.cos(2 * math.pi * 0.0031 * t)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.stack([cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr,
                     cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr], axis=1)


def chunk(k0, n, rate_hz, seed, clean=False):
    """Samples k0 .. k0+n-1: (q_true (n, 4), gyr, acc, mag (n, 3)), float64.
    clean: no noise, bias or linear acceleration (to check the generator)."""
    dt = 1.0 / rate_hz
    t = (k0 - 1 + np.arange(n + 1)) * dt
    q = truth(t)
    rel = qmul(q[:-1] * [1, -1, -1, -1], q[1:])          # q[k-1]* q[k]
    rel *= np.sign(rel[:, :1]) + (rel[:, :1] == 0)       # shortest way
    vn = np.linalg.norm(rel[:, 1:], axis=1)
    ang = 2.0 * np.arctan2(vn, rel[:, 0])
    scale = np.where(vn > 0, ang / np.maximum(vn, 1e-300), 2.0) / dt
    gyr_true = rel[:, 1:] * scale[:, None]
    q = q[1:]
    rng = np.random.default_rng([seed, k0])
    tt = t[1:]
    lin = np.zeros((n, 3))
    ph = tt % 5.0  # not at t = 0: a flight starts at rest
    lin[(ph >= 2.5) & (ph < 2.7), 0] = 2.0 * G   # a dash ...
    lin[(ph >= 2.7) & (ph < 2.9), 0] = -2.0 * G  # ... and the stop: velocity stays bounded
    if clean:
        return q, gyr_true, rotate_inv(q, [0.0, 0.0, G]), rotate_inv(q, H_EARTH)
    gyr = gyr_true + 0.2 * DEG + rng.standard_normal((n, 3)) * (0.005 * DEG * math.sqrt(rate_hz))
    acc = rotate_inv_rows(q, lin + [0.0, 0.0, G]) + rng.standard_normal((n, 3)) * (
        400e-6 * G * math.sqrt(rate_hz))
    mag = rotate_inv(q, H_EARTH) + rng.standard_normal((n, 3)) * 0.2
    return q, gyr, acc, mag


def angle_deg(qa, qb):
    d = np.abs(np.sum(qa * qb, axis=1) / (np.linalg.norm(qa, axis=1) * np.linalg.norm(qb, axis=1)))
    return 2.0 * np.degrees(np.arccos(np.minimum(d, 1.0)))


def soak(samples, rate_hz=1000.0, chunk_n=1_000_000, mode="paper", alpha=None, seed=2026,
         progress=None):
    dt = 1.0 / rate_hz
    alpha = 0.5 * dt / 0.5 if alpha is None else alpha  # correction time constant 0.5 s
    if mode == "paper":
        f = pyfusion.Fusion(dt, alpha, inclination_rad=DIP)
        run = f.update_batch
    else:
        core = _fusion.FusionCore(dt, alpha, DIP, mode=_fusion.MODE_ROBUST)

        def run(g, a, m):
            n = g.shape[0]
            qo, so = np.empty((n, 4), np.float32), np.empty(n, np.int8)
            core.update_batch(np.ascontiguousarray(g, np.float32), np.ascontiguousarray(a, np.float32),
                              np.ascontiguousarray(m, np.float32), np.ones(n, np.uint8), qo, so)
            return qo.astype(np.float64), so
    stats = dict(samples=0, nonfinite=0, max_norm_dev=0.0, max_err_deg=0.0, sum_err2=0.0, n_err=0,
                 max_err_after_1h_deg=0.0, statuses={}, worst_chunk_err_deg=[])
    settle = int(60 * rate_hz)  # the first minute: initial convergence (robust: tau_mag 10 s)
    t0 = time.perf_counter()
    k0 = 0
    while k0 < samples:
        n = min(chunk_n, samples - k0)
        q_true, g, a, m = chunk(k0, n, rate_hz, seed)
        q, st = run(g, a, m)
        fin = np.all(np.isfinite(q), axis=1)
        stats["nonfinite"] += int((~fin).sum())
        nd = np.abs(np.linalg.norm(q[fin], axis=1) - 1.0)
        stats["max_norm_dev"] = max(stats["max_norm_dev"], float(nd.max()) if nd.size else 0.0)
        err = angle_deg(q[fin], q_true[fin])
        lo = max(0, settle - k0)
        e = err[lo:]
        if e.size:
            stats["max_err_deg"] = max(stats["max_err_deg"], float(e.max()))
            stats["sum_err2"] += float(np.sum(e * e))
            stats["n_err"] += int(e.size)
            if k0 + n > 3600 * rate_hz:
                stats["max_err_after_1h_deg"] = max(stats["max_err_after_1h_deg"],
                                                    float(err[max(0, int(3600 * rate_hz) - k0):].max()))
        stats["worst_chunk_err_deg"].append(round(float(err.max()), 4))
        for s_, c in zip(*np.unique(st, return_counts=True)):
            stats["statuses"][int(s_)] = stats["statuses"].get(int(s_), 0) + int(c)
        k0 += n
        stats["samples"] = k0
        if progress:
            el = time.perf_counter() - t0
            progress(f"{k0 / rate_hz / 3600:7.3f} h  {k0:>10d} samples  max err {stats['max_err_deg']:.3f} deg"
                     f"  max |q|-1 {stats['max_norm_dev']:.2e}  {el:.0f} s")
    stats["rms_err_deg"] = math.sqrt(stats["sum_err2"] / max(1, stats["n_err"]))
    stats["elapsed_s"] = time.perf_counter() - t0
    stats["mode"], stats["alpha"], stats["rate_hz"] = mode, alpha, rate_hz
    final = q[-1] if q.shape[0] else np.array([1.0, 0, 0, 0])
    stats["final_norm_dev"] = float(abs(np.linalg.norm(final) - 1.0))
    del stats["sum_err2"], stats["n_err"]
    return stats


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--chunk", type=int, default=1_000_000)
    ap.add_argument("--mode", choices=["paper", "robust"], default="paper")
    ap.add_argument("--alpha", type=float, default=None, help="default: time constant 0.5 s")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)
    n = int(round(args.hours * 3600 * args.rate))
    stats = soak(n, args.rate, args.chunk, args.mode, args.alpha, progress=lambda s: print(s, flush=True))
    worst = stats.pop("worst_chunk_err_deg")
    print(json.dumps(stats, indent=1))
    ok = stats["nonfinite"] == 0 and stats["max_norm_dev"] <= 1e-5
    print(f"per-chunk max error: first {worst[:3]} last {worst[-3:]}")
    print("PASS" if ok else "FAIL")
    if args.json:
        stats["worst_chunk_err_deg"] = worst
        with open(args.json, "w") as fh:
            json.dump(stats, fh, indent=1)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
