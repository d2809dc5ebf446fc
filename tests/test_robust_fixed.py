"""The robust mode in both builds: ``pyfusion._fusion`` (float32,
csrc/pf_robust.c) and ``pyfusion._fusion_fx`` (PF_FIXED=1: the Q30 / Q24
integer step of csrc/pf_robust_fx.c, the float code outside its envelope).

Three checks, as for the paper mode in test_fixed.py:
- every update of each build against the float64 reference of
  tests/reference_robust.py, stepped from the state the C filter exposes
  before the step (attitude, robust_state, flags), on a simulated 9-axis
  trajectory with fast rotation, noise, gyro bias, 5 g bursts, a magnet and
  6-axis steps;
- physical truth over 10 minutes at 1 kHz (600,000 updates): the fixed
  build's error may not exceed the float build's by more than a stated
  margin (no drift);
- the two builds sample by sample on a longer run: identical statuses and
  flags, attitudes within a stated bound, finite unit quaternions (the
  table of bad inputs of both builds and modes: tests/test_bad_input.py).

Assumption for the fixed build: it keeps pf_robust_state_t's fields in the
float path's units (rad/s, sensor units), as the paper mode's fixed path
keeps pf_fusion_t (pf_config.h: "the same float API, state struct and
statuses"): the reference is stepped from that state.
"""
import math

import numpy as np
import pytest

import reference as ref
import reference_robust as rr
from conftest import BUILDS, DEG, errors_deg, f32, motion, run_core, sensors32
from pyfusion import _fusion, _fusion_fx, sim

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


# ---- the scenario ----------------------------------------------------------------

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


# ---- 1. every update against the float64 reference ----------------------------------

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
STATE_TOL = {
    "bias": (1e-6, 0.0), "corr": (1e-6, 0.0),
    "lp1x": (1e-5, 0.0), "lp1y": (1e-5, 0.0), "lp2x": (1e-5, 0.0), "lp2y": (1e-5, 0.0),
    "g2": (0.0, 1e-5), "k_acc_g": (0.0, 1e-5), "acc_hi": (0.0, 1e-5), "acc_lo": (0.0, 1e-5),
    "k_head": (0.0, 1e-6), "n2a_tick": (0.0, 1e-5),
    "h_ref": (0.0, 1e-5), "v_ref": (0.0, 1e-5), "h_new": (0.0, 1e-5), "v_new": (0.0, 1e-5),
}
COUNTERS = ("n_acc_rej", "n_mag_ok", "n_mag_new", "n_mag_rej", "n_rest", "tick")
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
    seen = dict(acc_dist=0, acc_low=0, acc_budget=0, mag_dist=0, rest=0, k_head0=0, clip=0,
                ticks=0, imu=0, fast=0)
    prev = None  # the reference's previous output, for the chained attitude
    for i in range(len(g)):
        q0, s0, fl0 = core.quat(), core.robust_state, core.flags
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
        e = float(ref.quat_angle(qc, r["q"]))
        err = max(err, e)
        assert e <= PER_UPDATE_RAD, (i, np.degrees(e))
        if prev is not None:
            # the attitude from the reference's own correction and bias (one
            # step earlier): checks the correction through its effect on q
            s_ch = rr.state_from_c(s0)
            s_ch["corr"], s_ch["bias"] = prev["rs"]["corr"], prev["rs"]["bias"]
            r_ch = rr.robust_step(q0, s_ch, rc, fl0, core.half_dt_s, g[i], a[i], m[i],
                                  bool(use[i]), slow=slow)
            e = float(ref.quat_angle(qc, r_ch["q"]))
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
        seen["acc_low"] += r["acc_gate"] == "low"
        seen["acc_budget"] += r["acc_gate"] != "" and not fl & rr.FLAG_ACC_DIST
        seen["mag_dist"] += bool(fl & rr.FLAG_MAG_DIST)
        seen["rest"] += bool(fl & rr.FLAG_REST)
        seen["k_head0"] += r["rs"]["k_head"] == 0.0
        lim = rr.f32_bits_to_float(rc["bias_clip"])
        seen["clip"] += r["slow_bias"] and max(abs(x) for x in r["rs"]["bias"]) == lim
        seen["ticks"] += r["slow_mag"] + r["slow_bias"]
        seen["imu"] += not use[i]
    return err, err_chain, edge, seen


# Measured maxima, against the reference stepped from the C state (and with
# the reference's own correction carried over, the same to 2 digits):
#   float build: 8.5e-6 deg (default tuning, 200 Hz), 8.0e-6 deg (edges, 100 Hz);
#   fixed build (pf_robust_fx.c): 5.1e-6 deg, 5.0e-6 deg;
#   (a fixed build on the float code: the float build's figures).
# That is the float32 rounding of the stored attitude (6e-8 rad per
# component; the integer step rounds once, the float one after each
# operation), 1/20 to 1/35 of the bound.
@pytest.mark.parametrize("case", ["default_200hz", "edges_100hz"])
def test_every_update_matches_float64_reference(build, case):
    """Every update of a 25 s scenario (5000 samples at 200 Hz, or 2500 at
    100 Hz with tuning that reaches the other branches: the |a| gate at 30 %,
    so the drops fall below its lower edge, with a 0.02 s budget that the
    bursts exhaust; magnetic rejection off; no learning at rest; a fast bias
    integrator clipped at 0.05 deg/s) against the float64 reference
    stepped from the C state: attitude within
    1e-4 deg (also with the reference's own correction and bias carried
    from its previous step, which checks the correction it computes through
    its effect), statuses, flags, counters and the state fields within
    STATE_TOL; and the scenario reaches the branches it is meant to."""
    if case == "default_200hz":
        fs, tuning = 200.0, {}
    else:
        fs, tuning = 100.0, dict(acc_reject=0.3, acc_reject_max_s=0.02, mag_reject=0.0,
                                 tau_bias_rest_s=0.0, tau_bias_motion_s=5.0,
                                 bias_clip_rad_s=0.05 * DEG, rest_min_s=0.5)
    tr, g, a, m, use = scenario(fs, seed=1)
    err, err_chain, edge, seen = compare_per_update(build.core, 1.0 / fs, g, a, m, use, **tuning)
    assert err <= PER_UPDATE_RAD and err_chain <= PER_UPDATE_RAD
    assert edge <= len(g) // 1000, edge
    assert seen["fast"] == 1 and seen["imu"] > 0.1 * len(g) and seen["ticks"] > len(g) / 5
    assert seen["acc_dist"] > 0 and seen["rest"] > 0
    if case == "default_200hz":
        assert seen["mag_dist"] > 0 and seen["k_head0"] > 0
    else:
        assert seen["mag_dist"] == 0 and seen["clip"] > 0
        assert seen["acc_low"] > 0 and seen["acc_budget"] > 0


def test_reference_is_a_whole_filter_that_tracks_truth():
    """The reference run on its own (each step from its own previous state)
    over 20 s at 1 kHz with exact sensors stays within 1e-4 deg of the true
    attitude (measured 2.5e-5 deg): its equations are the filter's, and the
    float build's 2e-3 deg on the same data (test below) comes from storing
    the attitude as float32: a step's correction below half an ulp of q
    (a rate below ~6e-5 rad/s at 1 kHz; the loops' rate for a 0.002 deg
    error is ~1e-5) is lost, so such errors are removed only as far as the
    roundings of the rotating attitude happen to."""
    n = 20_000
    d = motion(n=n, dt=0.001, rate_rad_s=1.0, seg=1000, seed=21)
    w, acc, mag, q_true = d["gyr"], d["acc"], d["mag"], d["quat"]
    g, a, m = (f32(x).astype(float) for x in (w, acc, mag))
    core = make_core(_fusion, 0.001)
    assert step(core, g[0], a[0], m[0], True) == 0  # the fast start, from C
    q, s, fl = core.quat(), core.robust_state, core.flags
    rc, hd = core.robust_coef, core.half_dt_s
    err = 0.0
    for i in range(1, n):
        r = rr.robust_step(q, s, rc, fl, hd, g[i], a[i], m[i], True, slow=_fusion.ROBUST_SLOW)
        assert r["status"] == 0
        q, s, fl = r["q"], r["rs"], r["flags"]
        if i % 50 == 0:
            err = max(err, float(ref.quat_angle(q, q_true[i])))
    assert err < 1e-4 * DEG, np.degrees(err)


# ---- 2. no drift: 10 minutes at 1 kHz against truth -----------------------------------

@pytest.fixture(scope="module")
def ten_minutes():
    """600,000 samples at 1 kHz (conftest.motion, as in test_fixed.py:
    piecewise constant rates of 1 rad/s rms per 1 s segment, exact attitude), as exact
    float32 sensors, and a second set with noise and a gyro bias."""
    d = motion(n=600_000, dt=0.001, rate_rad_s=1.0, seg=1000, seed=21)
    w, acc, mag, q_true = d["gyr"], d["acc"], d["mag"], d["quat"]
    rng = np.random.default_rng(22)
    n = len(w)
    exact = (f32(w), f32(acc), f32(mag))
    bias = np.radians([0.3, -0.2, 0.25])
    noisy = (f32(w + bias + rng.normal(scale=0.002, size=(n, 3))),
             f32(acc + rng.normal(scale=0.02, size=(n, 3))),
             f32(mag + rng.normal(scale=0.2, size=(n, 3))))
    return exact, noisy, bias, q_true


def _run_long(mod, g, a, m):
    core = make_core(mod, 0.001)
    n = len(g)
    q, st = np.zeros((n, 4), np.float32), np.zeros(n, np.int8)
    core.update_batch(g, a, m, np.ones(n, np.uint8), q, st)
    return q, st, np.array(core.bias)


def test_no_drift_over_ten_minutes_at_1khz(ten_minutes):
    """10 min at 1 kHz through the batch path, both builds, error against
    truth every 0.1 s.

    Exact sensors: the float build stays within 0.01 deg all the way
    (measured max 2.2e-3, final 1.0e-3 deg, flat from the first minute to
    the last: float32 storage of the attitude, see the test above). The
    fixed build may not exceed the float build's largest error by more than
    M = 1e-3 deg at any time, and so not at the end either. Its attitude is
    float32 too (the same floor, another realisation of it); its low-passes
    carry 16 fraction bits beyond Q21 m/s^2 through each step
    (PF_FX_LP_FRAC in csrc/pf_robust_fx.c). Without those bits a low-pass
    whose increment b_lp dx is rounded to Q21 stops moving while |dx| <
    2^-21 / (2 b_lp) = 2.4e-4 m/s^2 (b_lp = 1e-3 at 1 kHz and tau_acc 3 s),
    a 1.4e-3 deg tilt per stage, which M catches. Measured: fixed max
    7.2e-4, final 2.3e-4 deg, below the float build's 2.2e-3 / 1.0e-3.

    With noise (0.002 rad/s, 0.02 m/s^2, 0.2 uT: it dithers both dead bands
    away) and a 0.3 deg/s gyro bias learned in motion: both builds see the
    same noise, so their errors differ only by the roundings, at most 0.01
    deg (measured 2.0e-3), both end within 0.05 deg of truth (measured 5.4e-3
    float, 4.7e-3 fixed), with bias estimates within 0.01 deg/s of the true
    bias (measured 1e-3) and 1e-3 deg/s of each other (measured 8e-5)."""
    exact, noisy, bias, q_true = ten_minutes
    e = {}
    for name, bld in BUILDS.items():
        for which, (g, a, m) in (("exact", exact), ("noisy", noisy)):
            q, st, b = _run_long(bld.core, g, a, m)
            assert np.all(st == 0)
            assert np.all(np.isfinite(q))
            e[name, which] = (ref.quat_angle(q[::100], q_true[::100]) / DEG, np.degrees(b))
    fl, fx = e["float", "exact"][0], e["fixed", "exact"][0]
    assert fl.max() < 0.01, fl.max()
    assert fl[-600:].max() < 0.01  # the last minute
    M = 1e-3
    assert np.all(fx <= fl.max() + M), (fx.max(), fl.max())
    assert fx[-1] <= fl.max() + M
    (fln, bfl), (fxn, bfx) = e["float", "noisy"], e["fixed", "noisy"]
    assert np.abs(fxn - fln).max() <= 0.01, np.abs(fxn - fln).max()
    assert fln[-1] < 0.05 and fxn[-1] < 0.05, (fln[-1], fxn[-1])
    assert np.abs(bfl - np.degrees(bias)).max() < 0.01
    assert np.abs(bfx - bfl).max() < 1e-3


# ---- 3. fixed against float, sample by sample --------------------------------------------

@pytest.fixture(scope="module")
def long_run():
    """The scenario four times (100 s, 20,000 samples at 200 Hz) with 60
    bad samples sprinkled over it (NaN, Inf, zero in each sensor)."""
    fs = 200.0
    tr, g, a, m, use = scenario(fs, reps=4, seed=7)
    rng = np.random.default_rng(3)
    idx = rng.choice(np.arange(10, tr.n), 60, replace=False)
    for k, i in enumerate(idx):
        bad = [(np.nan, 0.0, 0.0), (np.inf, 1.0, 1.0), (0.0, 0.0, 0.0)][(k // 3) % 3]
        (g, a, m)[k % 3][i] = bad
    return fs, tr, g, a, m, use


def test_fixed_agrees_with_float_sample_by_sample(long_run):
    """100 s of the scenario through both builds: identical statuses and
    flags on every sample, attitudes within 0.01 deg of each other (about
    the float32 storage floor of the test above, in two realisations;
    measured 3.4e-4 deg: the noise dithers it), bias estimates within 1e-3 deg/s (measured 7e-6). Also
    a sanity check against truth: the total error stays within 10 deg and
    ends within 5 deg (measured 5.8 and 2.3, both builds: the magnet passes
    and the time the bias takes to be learned)."""
    fs, tr, g, a, m, use = long_run
    qa, sa, ba, fa = run_core(g, a, m, 1.0 / fs, use_mag=use, core=_fusion)
    qb, sb, bb, fb = run_core(g, a, m, 1.0 / fs, use_mag=use, core=_fusion_fx)
    np.testing.assert_array_equal(sa, sb)
    np.testing.assert_array_equal(fa, fb)
    assert set(np.unique(sa)) >= {0, -2, -3, -4}
    d = ref.quat_angle(qa, qb) / DEG
    assert d.max() < 0.01, d.max()
    assert np.degrees(np.abs(ba - bb)).max() < 1e-3
    e = errors_deg(qa, tr)[:, 0]
    assert e.max() < 10.0 and e[-1] < 5.0, (e.max(), e[-1])
    for q in (qa, qb):
        assert np.all(np.isfinite(q))
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
