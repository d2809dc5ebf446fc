"""The robust filter of a build against the float64 reference of
reference_robust.py, update by update, and the 25 s scenario it runs on
(test_robust_fixed.py for both builds, test_options.py for the build
options that change arithmetic).

Before each step the C filter's state (attitude, robust_state, flags) is
read, the reference stepped from it, then the C filter: the same status,
attitudes within PER_UPDATE_RAD, flags, counters and state fields within
STATE_TOL.
"""
import math

import numpy as np

import reference as ref
import reference_robust as rr
from conftest import DEG, sensors32
from pyfusion import sim

PER_UPDATE_RAD = 1e-4 * DEG  # the per-update bound of the fixed-point work: 1e-4 deg
BIAS = np.radians([0.5, -0.8, 1.2])  # rad/s, a turn-on gyro bias well inside bias_clip
NOISE = dict(gyr_noise=0.002, acc_noise=0.02, mag_noise=0.2)  # rad/s, m/s^2, uT per sample


def make_core(mod, dt, **tuning):
    core = mod.FusionCore(float(dt), 0.01, float("nan"), mode=mod.MODE_ROBUST, **tuning)
    assert core.init_status == 0
    return core


def step(core, g, a, m, use_mag):
    g, a, m = (tuple(float(x) for x in v) for v in (g, a, m))
    return core.update(*g, *a, *m) if use_mag else core.update_imu(*g, *a)


def scenario(fs, reps=1, seed=0):
    """reps x 25 s of: 3 s at rest (rest detection, bias learned at rest);
    8 s of fast rotation (peak 300 deg/s per axis), the last 1.5 s as 6-axis
    steps; 6 s at 60 deg/s with 5 g half-sine bursts (50 ms, every 0.7 s, in
    changing earth directions, and 0.6 g drops in between: the |a| gate); 8 s at 40 deg/s with a magnet
    pass (30 uT peak, the disturbance detector) and the magnetometer at
    75.2 Hz (HMC5883L's top rate on its own clock, 0.3 % fast: 6-axis steps
    in between, in a pattern that drifts against the supervisor's 8-sample
    tick; an exact 75 Hz against 200 Hz repeats every 8 samples, and in 5
    of its 8 phases pf_mag_tick, which runs only when the tick-0 sample has
    a field, would never run). Gyro bias BIAS, noise NOISE, float32
    sensors. Returns (traj, gyr, acc, mag, use_mag)."""
    q0 = sim.quat_from_euler_deg(10.0, -20.0, 30.0)
    parts, kinds = [], []
    for k in range(reps):
        ph = (0.3 * k, 1.0 + 0.7 * k, 2.0 + 1.1 * k)
        for kind, tr in (("rest", sim.static(3.0, fs)),
                         ("fast", sim.rotation(8.0, fs, peak_rate_dps=300.0, phase_rad=ph)),
                         ("burst", sim.rotation(6.0, fs, peak_rate_dps=60.0,
                                                freqs_hz=(0.31, 0.23, 0.47), phase_rad=ph)),
                         ("magnet", sim.rotation(8.0, fs, peak_rate_dps=40.0,
                                                 freqs_hz=(0.13, 0.19, 0.29), phase_rad=ph))):
            parts.append(tr)
            kinds.append((kind, tr.n))
    parts[0] = sim.static(3.0, fs, q0)
    tr = sim.concat(*parts)
    n = tr.n
    t = tr.t_s
    acc_lin = np.zeros((n, 3))
    ext = np.zeros((n, 3))
    use = np.ones(n, np.uint8)
    i0 = 0
    for j, (kind, m) in enumerate(kinds):
        sl = slice(i0, i0 + m)
        ts = t[sl] - t[i0]
        if kind == "fast":
            use[i0 + m - int(1.5 * fs):i0 + m] = 0
        elif kind == "burst":
            tp = np.mod(ts - 0.5, 0.7)  # time into the current pulse period
            on = (ts >= 0.5) & (tp < 0.05)
            pulse = np.where(on, 5.0 * sim.G_M_S2 * np.sin(math.pi * tp / 0.05), 0.0)
            turn = np.floor((ts - 0.5) / 0.7)
            d = np.stack([np.cos(1.3 * turn), np.sin(1.3 * turn), 0.3 * np.cos(2.1 * turn)], 1)
            acc_lin[sl] = pulse[:, None] * d / np.linalg.norm(d, axis=1, keepdims=True)
            # and short drops in between (0.6 g down for 0.1 s: |a| down to 0.4 g)
            tp = np.mod(ts - 0.85, 0.7)
            on = (ts >= 0.85) & (tp < 0.1)
            acc_lin[sl, 2] -= np.where(on, 0.6 * sim.G_M_S2 * np.sin(math.pi * tp / 0.1), 0.0)
        elif kind == "magnet":
            sub = sim.Trajectory(fs, tr.quat[sl], tr.gyr_rad_s[sl], acc_lin[sl], tr.quat[i0])
            ext[sl] = sim.magnet_pass(sub, 30.0, 4.0, 1.0, direction=(1.0, -0.4, 0.6 + 0.1 * j))
            k75 = np.floor(np.arange(m) * 75.2 / fs)
            use[sl] = np.r_[1, np.diff(k75) > 0]
        i0 += m
    tr.acc_lin_m_s2 = acc_lin
    g, a, mg = sensors32(tr, gyr_bias=BIAS, mag_extra_earth=ext, seed=seed, **NOISE)
    return tr, g, a, mg, use


# State fields compared after each step: |C - reference| <= atol + rtol |reference|.
# The float path's differences are one step's float32 roundings (measured:
# corr 5e-8 rad/s, bias 5e-10 rad/s, low-passes 1e-7 m/s^2, g2 and the |a|
# thresholds 1e-7 relative, field components 2e-7 relative); the fixed
# path's, its formats' (measured: corr 7e-8 rad/s, bias 1.2e-9 rad/s, the
# low-passes 2.5e-7 m/s^2, at most half a unit of Q21 for |g| = 9.8 m/s^2;
# the supervisor's fields as the float path's, it runs the same float code).
# The bounds leave room for such formats and still catch a wrong equation:
# corr off by 1e-6 rad/s moves the next attitude by 1e-6 x dt / 2 = 2.5e-9
# rad; a low-pass off by 1e-5 m/s^2 on every step would add up over its
# 1 / b_lp (200 at 200 Hz) steps of memory to 2e-3 m/s^2, a 0.01 deg tilt.
# Just after the fast start the heading gain is 1 / t (up to one over the
# supervisor's tick, 25/s at 200 Hz), which turns the float32 rounding of
# the heading innovation (1e-7) into 2.5e-6 rad/s of head_rate and corr:
# their bound is 5e-6 rad/s, which still moves the next attitude by 1.3e-8
# rad at most.
STATE_TOL = {
    "bias": (1e-6, 0.0), "corr": (5e-6, 0.0), "lpx": (1e-5, 0.0), "lpy": (1e-5, 0.0),
    "g2": (0.0, 1e-5), "k_acc_g": (0.0, 1e-5),
    "h_ref": (0.0, 1e-5), "v_ref": (0.0, 1e-5), "h_new": (0.0, 1e-5), "v_new": (0.0, 1e-5),
    "head_rate": (5e-6, 0.0), "acc_tick": (0.0, 1e-5), "q_lp": (1e-6, 0.0),
    "scale": (1e-7, 0.0), "sr_x": (1e-6, 0.0), "sr_y": (1e-6, 0.0), "sr_pow": (1e-6, 1e-5),
    "mag_delay": (1e-7, 0.0), "delay_pow": (1e-6, 1e-5), "rest_n": (0.0, 1e-5),
    "head_n": (0.0, 1e-6), "k_head": (0.0, 1e-5), "beta": (0.0, 1e-5),
    "k_acc_w": (0.0, 1e-5), "b_w": (0.0, 1e-5), "acc_dev": (1e-6, 1e-5),
    "acc_noise": (1e-6, 1e-5), "mag_dev2": (1e-6, 1e-5),
}
COUNTERS = ("n_mag_ok", "n_mag_new", "n_mag_rej", "n_rest", "n_mag_stuck", "tick")
# A decision within this relative distance of its threshold may legitimately
# go either way between float32 / Q30 and float64; such steps are counted,
# and their flags, counters and state not compared (measured: none on these
# runs, the closest decision 1.4e-2 away from its threshold).
EDGE = 1e-5


def _state_errors(c_state, r_state):
    """Fields of c_state outside STATE_TOL of r_state (name, C, reference)."""
    bad = []
    for k, (atol, rtol) in STATE_TOL.items():
        cv, rv = c_state[k], r_state[k]
        cv = [cv] if not isinstance(cv, list) else cv
        rv = [rv] if not isinstance(rv, list) else rv
        if any(abs(x - y) > atol + rtol * abs(y) for x, y in zip(cv, rv)):
            bad.append((k, cv, rv))
    for k in COUNTERS:
        if c_state[k] != r_state[k]:
            bad.append((k, c_state[k], r_state[k]))
    return bad


def compare_per_update(mod, dt, g, a, m, use, **tuning):
    """Runs `mod`'s robust filter sample by sample; before each step reads
    its state, steps the float64 reference from it, then steps C. Returns
    (max attitude error in rad, max with the reference's own correction and
    bias carried over from its previous step, number of knife-edge steps,
    counts of the branches seen) and asserts statuses, flags, counters and
    state on every regular step."""
    core = make_core(mod, dt, **tuning)
    rc = core.robust_coef
    slow = mod.ROBUST_SLOW
    err = err_chain = 0.0
    edge = 0
    seen = dict(acc_dist=0, mag_dist=0, rest=0, k_head0=0, clip=0, ticks=0, imu=0, fast=0,
                still=0, boost=0)
    prev = None  # the reference's previous output, for the chained attitude
    for i in range(len(g)):
        q0, s0, fl0 = core.quat_state(), core.robust_state, core.flags
        try:
            r = rr.robust_step(q0, s0, rc, fl0, core.half_dt_s, g[i], a[i], m[i],
                               bool(use[i]), slow=slow)
        except rr.FastStart:
            r = None
        st = step(core, g[i], a[i], m[i], use[i])
        if r is None:
            assert i == 0, "fast start on a later sample"
            seen["fast"] += 1
            prev = None
            continue
        qc = core.quat()
        assert st == r["status"], (i, st, r["status"])
        e = float(ref.quat_angle(qc, r["q_out"]))
        err = max(err, e)
        assert e <= PER_UPDATE_RAD, (i, np.degrees(e))
        if prev is not None:
            # the attitude from the reference's own correction and bias (one
            # step earlier): checks the correction through its effect on q
            s_ch = rr.state_from_c(s0)
            s_ch["corr"], s_ch["bias"] = prev["rs"]["corr"], prev["rs"]["bias"]
            r_ch = rr.robust_step(q0, s_ch, rc, fl0, core.half_dt_s, g[i], a[i], m[i],
                                  bool(use[i]), slow=slow)
            e = float(ref.quat_angle(qc, r_ch["q_out"]))
            err_chain = max(err_chain, e)
            assert e <= PER_UPDATE_RAD, (i, np.degrees(e))
        if r["margin"] < EDGE:
            edge += 1
            prev = None
            continue
        assert core.flags == r["flags"], (i, core.flags, r["flags"])
        bad = _state_errors(rr.state_from_c(core.robust_state), r["rs"])
        assert not bad, (i, bad)
        prev = r if r["status"] in (rr.OK, rr.E_MAG, rr.E_MAG_PARALLEL) else None
        fl = core.flags
        seen["acc_dist"] += bool(fl & rr.FLAG_ACC_DIST)
        seen["mag_dist"] += bool(fl & rr.FLAG_MAG_DIST)
        seen["rest"] += bool(fl & rr.FLAG_REST)
        seen["still"] += bool(fl & rr.FLAG_STILL)
        seen["k_head0"] += bool(fl & rr.FLAG_HEAD_OFF)
        seen["boost"] += r["rs"]["beta"] > 1.0
        lim = rr.f32_bits_to_float(rc["bias_clip"])
        seen["clip"] += r["slow_bias"] and max(abs(x) for x in r["rs"]["bias"]) == lim
        seen["ticks"] += r["slow_mag"] + r["slow_bias"]
        seen["imu"] += not use[i]
    return err, err_chain, edge, seen
