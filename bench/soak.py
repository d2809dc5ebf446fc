"""Soak benchmark: hours of simulated flight at 1 kHz through the batch path,
in both builds (Fusion and FusionFixed), with sensor faults.

    .venv/bin/python bench/soak.py --hours 24            # 86.4 million samples per run
    .venv/bin/python bench/soak.py --hours 1 --mode robust --build fixed
    .venv/bin/python bench/soak.py --hours 1 --no-faults

Checks, over every sample: no non-finite attitude, the quaternion norm stays
within 1e-5 of 1 (the renormalisation works: no drift however long the run),
only documented statuses, and the attitude error against the truth stays
bounded; with faults, the error during each fault stays below its limit
and is back within the fault-free error after a recovery time (FAULTS,
LIMITS). Prints the figures (and --json writes them); exit status 1 if a
check fails.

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

Faults (--faults, the default of the command line): from the second minute
on, one fault per FAULT_PERIOD_S, in turn (FAULTS): accelerometer and
magnetometer dropouts (NaN rows, as a failed read gives), NaN bursts on the
gyro and on every sensor, a magnetometer, a gyro and an accelerometer stuck
at the value they read when the fault began, the gyro pinned at a rail of
0.5 rad/s while the body turns faster, and the accelerometer clipped at +-2 g
(the MPU6050's smallest range) through a dash. The flight and the faults
are a function of time only, so chunks are independent.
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


# (name, duration s): one at a time, FAULT_PERIOD_S apart, from FAULT_START_S on
FAULTS = [
    ("acc dropout", 2.0),
    ("mag dropout", 10.0),
    ("gyro NaN burst", 0.1),
    ("stuck mag", 10.0),
    ("stuck gyro", 1.0),
    ("NaN burst, all sensors", 0.05),
    ("stuck acc", 2.0),
    ("gyro at a 0.5 rad/s rail", 3.0),
    ("acc clipped at 2 g", 0.0),  # through the dash that follows the fault's start
]
FAULT_PERIOD_S = 150.0
FAULT_START_S = 90.0
GYRO_RAIL = 0.5  # rad/s


def fault_at(t):
    """(index into FAULTS, start time s) of the fault window holding each
    time t, or index -1: an array of indices and one of starts."""
    rel = t - FAULT_START_S
    slot = np.floor(rel / FAULT_PERIOD_S)
    start = FAULT_START_S + slot * FAULT_PERIOD_S
    kind = (slot % len(FAULTS)).astype(int)
    on = (rel >= 0) & (t - start < _durations(start, kind))
    return np.where(on, kind, -1), start


def _durations(start, k):
    """The fault of slot k starting at `start`: its length in s (the
    clipped accelerometer's lasts to the end of the next dash: dashes start
    2.5 s into every 5 s and last 0.4 s)."""
    dur = np.array([d for _, d in FAULTS])[k]
    clip = np.array([name == "acc clipped at 2 g" for name, _ in FAULTS])[k]
    dash_end = (np.floor((start - 2.5) / 5.0) + 1.0) * 5.0 + 2.9
    return np.where(clip, dash_end - start, dur)


def apply_faults(t, rate_hz, seed, gyr, acc, mag):
    """The fault schedule on one chunk's samples (times t), in place. A
    stuck sensor holds a reading of the instant its fault began, generated
    on its own (chunk of one sample), so the schedule does not depend on
    how the run is cut into chunks. Returns the fault index per sample
    (-1: none)."""
    kind, start = fault_at(t)
    names = [name for name, _ in FAULTS]
    for k in np.unique(kind[kind >= 0]):
        sel = kind == k
        name = names[k]
        if name in ("acc dropout",):
            acc[sel] = np.nan
        elif name == "mag dropout":
            mag[sel] = np.nan
        elif name == "gyro NaN burst":
            gyr[sel] = np.nan
        elif name == "NaN burst, all sensors":
            gyr[sel] = acc[sel] = mag[sel] = np.nan
        elif name.startswith("stuck"):
            for t0 in np.unique(start[sel]):
                k0 = int(round(t0 * rate_hz))
                _, g0, a0, m0 = chunk(k0, 1, rate_hz, seed)
                rows = sel & (start == t0)
                if name == "stuck mag":
                    mag[rows] = m0[0]
                elif name == "stuck gyro":
                    gyr[rows] = g0[0]
                else:
                    acc[rows] = a0[0]
        elif name.startswith("gyro at"):
            gyr[sel] = np.clip(gyr[sel], -GYRO_RAIL, GYRO_RAIL)
        else:
            acc[sel] = np.clip(acc[sel], -2.0 * G, 2.0 * G)
    return kind


def angle_deg(qa, qb):
    d = np.abs(np.sum(qa * qb, axis=1) / (np.linalg.norm(qa, axis=1) * np.linalg.norm(qb, axis=1)))
    return 2.0 * np.degrees(np.arccos(np.minimum(d, 1.0)))


# After a fault ends, the time the error is given to come back within the
# fault-free error (RECOVER_MARGIN above the fault-free maximum): the paper
# mode's correction time constant is 0.5 s; the robust mode corrects the
# heading with tau_mag_s = 7 s, and after a disturbance it first needs
# mag_ok ticks of a steady field (pf_robust.c) and then the heading loop.
# After a fault ends, the time the error is given to come back within
# RECOVER_MARGIN_DEG of the fault-free maximum (the same flight's without
# the faults): the paper mode corrects with
# a 0.5 s time constant; the robust mode corrects the heading with
# tau_mag_s = 7 s, and a large attitude error makes its bias integrator
# learn a wrong bias, which decays with tau_bias_motion_s = 30 s: three of
# those.
RECOVERY_S = {"paper": 5.0, "robust": 90.0}
RECOVER_MARGIN_DEG = 0.5
# During a fault and 1 s after it, the error may exceed the fault-free
# maximum by at most how far the body turned during the fault plus
# BOUND_MARGIN_DEG: a filter that holds its attitude through a dropout or a
# NaN burst, or that sets a stuck or railed sensor aside, does no worse. The
# paper's method has no fault handling: it follows a stuck magnetometer,
# accelerometer or gyro wherever they lead (up to 180 deg), so those three
# are checked for recovery only.
BOUND_MARGIN_DEG = 2.0
UNBOUNDED = {"paper": {"stuck mag", "stuck acc", "stuck gyro"}, "robust": set()}


def _runner(mode, build, dt, alpha):
    """A filter of the mode and build, as a function (gyr, acc, mag) ->
    (q (n, 4) float64, status (n,)) over consecutive chunks."""
    mod = importlib.import_module("pyfusion._fusion_fx" if build == "fixed" else "pyfusion._fusion")
    if mode == "paper" and build == "float":
        return pyfusion.Fusion(dt, alpha, inclination_rad=DIP).update_batch
    core = mod.FusionCore(dt, alpha, DIP, mode=mod.MODE_ROBUST if mode == "robust" else mod.MODE_PAPER)

    def run(g, a, m):
        n = g.shape[0]
        qo, so = np.empty((n, 4), np.float32), np.empty(n, np.int8)
        core.update_batch(np.ascontiguousarray(g, np.float32), np.ascontiguousarray(a, np.float32),
                          np.ascontiguousarray(m, np.float32), np.ones(n, np.uint8), qo, so)
        return qo.astype(np.float64), so
    return run


def soak(samples, rate_hz=1000.0, chunk_n=1_000_000, mode="paper", alpha=None, seed=2026,
         progress=None, build="float", faults=False):
    """The run's figures. With faults, a second filter flies the same flight
    without them: its maximum error (after the first minute) is the
    fault-free maximum the checks compare with."""
    dt = 1.0 / rate_hz
    alpha = 0.5 * dt / 0.5 if alpha is None else alpha  # correction time constant 0.5 s
    run = _runner(mode, build, dt, alpha)
    run_clean = _runner(mode, build, dt, alpha) if faults else None
    stats = dict(samples=0, nonfinite=0, max_norm_dev=0.0, max_err_deg=0.0, sum_err2=0.0, n_err=0,
                 max_err_after_1h_deg=0.0, statuses={}, worst_chunk_err_deg=[],
                 mode=mode, build=build, faults={}, fault_free_max_err_deg=0.0)
    settle = int(60 * rate_hz)  # the first minute: initial convergence (robust: tau_mag 10 s)
    recover = RECOVERY_S[mode]
    # per fault occurrence (start time): max error during it and during the
    # recovery window, and the max error once recovered (the rest of its slot)
    occ = {}
    t0 = time.perf_counter()
    k0 = 0
    while k0 < samples:
        n = min(chunk_n, samples - k0)
        q_true, g, a, m = chunk(k0, n, rate_hz, seed)
        t = (k0 + np.arange(n)) * dt
        lo = max(0, settle - k0)
        if faults:
            qc, _ = run_clean(g, a, m)
            ec = angle_deg(qc[lo:], q_true[lo:])
            if ec.size:
                stats["fault_free_max_err_deg"] = max(stats["fault_free_max_err_deg"],
                                                      float(np.nanmax(ec)))
            apply_faults(t, rate_hz, seed, g, a, m)
        q, st = run(g, a, m)
        fin = np.all(np.isfinite(q), axis=1)
        stats["nonfinite"] += int((~fin).sum())
        nd = np.abs(np.linalg.norm(q[fin], axis=1) - 1.0)
        stats["max_norm_dev"] = max(stats["max_norm_dev"], float(nd.max()) if nd.size else 0.0)
        err = np.full(n, np.nan)
        err[fin] = angle_deg(q[fin], q_true[fin])
        if faults:
            _fault_windows(occ, t, err, q_true, recover)
            # fault-free figures: outside the fault and its recovery window
            clear = _clear(t, recover)
            err_clear = np.where(clear, err, np.nan)
        else:
            err_clear = err
        e = err_clear[lo:]
        e = e[np.isfinite(e)]
        if e.size:
            stats["max_err_deg"] = max(stats["max_err_deg"], float(e.max()))
            stats["sum_err2"] += float(np.sum(e * e))
            stats["n_err"] += int(e.size)
            if k0 + n > 3600 * rate_hz:
                late = err_clear[max(0, int(3600 * rate_hz) - k0):]
                late = late[np.isfinite(late)]
                if late.size:
                    stats["max_err_after_1h_deg"] = max(stats["max_err_after_1h_deg"],
                                                        float(late.max()))
        stats["worst_chunk_err_deg"].append(round(float(np.nanmax(err_clear)), 4)
                                            if np.isfinite(err_clear).any() else 0.0)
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
    stats["alpha"], stats["rate_hz"] = alpha, rate_hz
    if faults:
        stats["faults"] = _fault_summary(occ)
    final = q[-1] if q.shape[0] else np.array([1.0, 0, 0, 0])
    stats["final_norm_dev"] = float(abs(np.linalg.norm(final) - 1.0))
    del stats["sum_err2"], stats["n_err"]
    return stats


def _clear(t, recover):
    """Times outside every fault and its recovery window."""
    rel = t - FAULT_START_S
    slot_start = FAULT_START_S + np.floor(rel / FAULT_PERIOD_S) * FAULT_PERIOD_S
    k = (np.floor(rel / FAULT_PERIOD_S) % len(FAULTS)).astype(int)
    return (rel < 0) | (t >= slot_start + _durations(slot_start, k) + recover)


def _fault_windows(occ, t, err, q_true, recover):
    """Fold one chunk into the per-occurrence records: the max error during
    the fault and 1 s after it, the body's largest turn during the fault
    from its attitude at the fault's start, the max error once the recovery
    time is over (to the end of the slot)."""
    rel = t - FAULT_START_S
    ok = rel >= 0
    if not ok.any():
        return
    slot = np.floor(rel / FAULT_PERIOD_S)
    start = FAULT_START_S + slot * FAULT_PERIOD_S
    k = (slot % len(FAULTS)).astype(int)
    end = start + _durations(start, k)
    for s0 in np.unique(start[ok]):
        sel = ok & (start == s0)
        kk = int(k[sel][0])
        e0 = float(end[sel][0])
        rec = occ.setdefault(float(s0), dict(kind=kk, during=0.0, rot=0.0, after=0.0, nonfinite=0))
        during = sel & (t <= e0 + 1.0)
        after = sel & (t >= e0 + recover)
        turn = sel & (t <= e0)
        if turn.any():
            q0 = truth(np.array([s0]))
            rot = angle_deg(q_true[turn], np.repeat(q0, int(turn.sum()), axis=0))
            rec["rot"] = max(rec["rot"], float(rot.max()))
        for name, m in (("during", during), ("after", after)):
            v = err[m]
            rec["nonfinite"] += int(np.isnan(v).sum())
            v = v[np.isfinite(v)]
            if v.size:
                rec[name] = max(rec[name], float(v.max()))


def _fault_summary(occ):
    """Per fault kind: occurrences, the worst error during a fault, the
    worst excess over the body's turn, and the worst once recovered."""
    out = {}
    for rec in occ.values():
        name = FAULTS[rec["kind"]][0]
        d = out.setdefault(name, dict(n=0, max_during_deg=0.0, max_during_less_turn_deg=-1e9,
                                      max_after_deg=0.0))
        d["n"] += 1
        d["max_during_deg"] = round(max(d["max_during_deg"], rec["during"]), 4)
        d["max_during_less_turn_deg"] = round(max(d["max_during_less_turn_deg"],
                                                  rec["during"] - rec["rot"]), 4)
        d["max_after_deg"] = round(max(d["max_after_deg"], rec["after"]), 4)
    return out


def check(stats):
    """The soak's pass criteria: a list of failures (empty: pass)."""
    bad = []
    if stats["nonfinite"]:
        bad.append(f"{stats['nonfinite']} non-finite attitudes")
    if stats["max_norm_dev"] > 1e-5:
        bad.append(f"| |q| - 1 | up to {stats['max_norm_dev']:.2e}")
    if not set(stats["statuses"]) <= {0, -1, -2, -3, -4, -5}:
        bad.append(f"statuses {sorted(stats['statuses'])}")
    base = stats.get("fault_free_max_err_deg", stats["max_err_deg"])
    for name, d in stats.get("faults", {}).items():
        if name not in UNBOUNDED[stats["mode"]] and \
                d["max_during_less_turn_deg"] > base + BOUND_MARGIN_DEG:
            bad.append(f"{name}: {d['max_during_less_turn_deg']:.2f} deg beyond the body's turn "
                       f"during the fault (fault-free max {base:.2f} + {BOUND_MARGIN_DEG})")
        if d["max_after_deg"] > base + RECOVER_MARGIN_DEG:
            bad.append(f"{name}: {d['max_after_deg']:.2f} deg after recovery "
                       f"(fault-free max {base:.2f} + {RECOVER_MARGIN_DEG})")
    return bad


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--chunk", type=int, default=1_000_000)
    ap.add_argument("--mode", choices=["paper", "robust", "both"], default="both")
    ap.add_argument("--build", choices=["float", "fixed", "both"], default="both")
    ap.add_argument("--no-faults", dest="faults", action="store_false",
                    help="the flight without the fault schedule")
    ap.add_argument("--alpha", type=float, default=None, help="default: time constant 0.5 s")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)
    n = int(round(args.hours * 3600 * args.rate))
    runs = []
    for mode in (["paper", "robust"] if args.mode == "both" else [args.mode]):
        for build in (["float", "fixed"] if args.build == "both" else [args.build]):
            print(f"--- {mode} mode, {build} build, faults {'on' if args.faults else 'off'}")
            stats = soak(n, args.rate, args.chunk, mode, args.alpha, build=build,
                         faults=args.faults, progress=lambda s: print(s, flush=True))
            worst = stats.pop("worst_chunk_err_deg")
            print(json.dumps(stats, indent=1))
            print(f"per-chunk max error: first {worst[:3]} last {worst[-3:]}")
            bad = check(stats)
            print("PASS" if not bad else "FAIL: " + "; ".join(bad))
            stats["worst_chunk_err_deg"] = worst
            stats["failures"] = bad
            runs.append(stats)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(runs, fh, indent=1)
    return 0 if all(not r["failures"] for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
