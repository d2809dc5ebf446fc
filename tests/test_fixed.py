"""The fixed-point build (PF_FIXED=1: csrc/pf_paper_fx.c, pf_robust_fx.c,
pf_euler_fx.c, via pyfusion._fusion_fx) against the float build, over long
runs and at its formats' edges; the integer primitives of csrc/pf_fx.h at
their extremes; the integer code under UBSan. The properties both builds
share are tested over both in test_fusion.py, test_euler.py, test_robust.py
and test_bad_input.py, each with the tolerance its build states."""
import math
import os
import subprocess

import numpy as np
import pytest

import pyfusion
import reference as ref
from conftest import C_HARNESS, CSRC, DEG, angdiff, csrc_flags, csrc_sources, f32, motion, need
from pyfusion import Status, _fusion, _fusion_fx, sim
from pyfusion.fixed import FusionFixed, heading_fixed, quat_to_euler_fixed

NAN, INF = float("nan"), float("inf")
PER_UPDATE_RAD = 1e-4 * DEG  # the bound on one update against float64: 1e-4 deg


def test_extension_is_the_fixed_build():
    assert _fusion_fx.FIXED == 1
    assert _fusion_fx.STATE_SIZE == _fusion.STATE_SIZE  # same public state struct


def test_default_extension_stays_float():
    """PF_FIXED=1 of _fusion_fx must not leak into the default build (setup.py
    gives each extension its own macro list: cythonize extends it in place):
    the two Euler conversions differ in their last bits somewhere."""
    rng = np.random.default_rng(1)
    q = f32(sim.random_quat(1000, rng))
    a, b = np.empty((1000, 3), np.float32), np.empty((1000, 3), np.float32)
    _fusion.euler_from_quat(q, a)
    _fusion_fx.euler_from_quat(q, b)
    assert not np.array_equal(a.view(np.uint32), b.view(np.uint32))


def test_fixed_agrees_with_float_path():
    """Same trajectory through both builds: within the float path's own
    distance to float64 (2e-5 rad), statuses equal, mag_new mask included."""
    d = motion(n=3000, dt=0.005, rate_rad_s=1.0, gyr_noise=0.003, acc_noise=0.05,
                        mag_noise=0.5, seed=5)
    mask = np.arange(3000) % 3 == 0
    a = pyfusion.Fusion(d["dt"], 0.02, mode="paper")
    b = FusionFixed(d["dt"], 0.02)
    qa, sa = a.update_batch(d["gyr"], d["acc"], d["mag"], mag_new=mask)
    qb, sb = b.update_batch(d["gyr"], d["acc"], d["mag"], mag_new=mask)
    np.testing.assert_array_equal(sa, sb)
    assert ref.quat_angle(qa, qb).max() < 2e-5
    assert abs(a.inclination_rad - b.inclination_rad) == 0.0  # dip from the float first sample


@pytest.fixture(scope="module")
def ten_minutes():
    """600,000 samples at 1 kHz of exact sensors (conftest.motion: rates of
    1 rad/s rms, constant over 1 s segments)."""
    d = motion(n=600_000, dt=0.001, rate_rad_s=1.0, seg=1000, seed=21)
    return d["gyr"], d["acc"], d["mag"], d["quat"]


def test_no_drift_over_ten_minutes_at_1khz(ten_minutes):
    """10 min at 1 kHz (600k samples, exact sensors) through the batch path.
    Gyro only (alpha = 0): the attitude error after 10 minutes is the
    rounding random walk of the stored float32 attitude plus eq. (7)'s
    increment error; the fixed path may not drift more than the float path
    (+20 %, the spread of a random walk's end point between two seeds of
    roundings). With alpha = 0.01 both stay bounded by the same margin."""
    w, acc, mag, q_true = ten_minutes
    res = {}
    for name, mk in (("float", lambda al: pyfusion.Fusion(0.001, al, np.radians(57.4), mode="paper")),
                     ("fixed", lambda al: FusionFixed(0.001, al, np.radians(57.4)))):
        for al in (0.0, 0.01):
            f = mk(al)
            f.set_quat(q_true[0])
            q, st = f.update_batch(w, acc, mag)
            assert np.all(st == 0)
            e = ref.quat_angle(q[::1000], q_true[::1000])
            res[name, al] = (e[-1], e.max())
    for al in (0.0, 0.01):
        fl_end, fl_max = res["float", al]
        fx_end, fx_max = res["fixed", al]
        assert fx_max <= 1.2 * fl_max + 1e-6, res
    # with the correction on, everything is at float32 precision
    assert res["fixed", 0.01][1] < 1e-5, res


# ---- the robust gyro step at full scale ---------------------------------------------

G0 = [0.01, -0.02, 0.03]
A0 = [0.1, 0.2, 9.8]
M0 = [0.0, 29.0, -45.0]


@pytest.mark.parametrize("dt,rate_dps", [(0.001, 2000.0), (0.005, 2000.0), (0.028, 2000.0),
                                         (0.0287, 2000.0), (0.1, 2000.0), (1.0, 2000.0),
                                         (0.005, 1e6)])
@pytest.mark.parametrize("nine_axis", [True, False], ids=["9axis", "6axis"])
def test_robust_gyro_full_scale_and_long_period(dt, rate_dps, nine_axis):
    """The robust mode's integer step at 2000 deg/s on every axis, at
    sample periods up to its envelope (|h_i| = |w_i| dt / 2 < 0.5: 28.6 ms)
    and beyond (the float step with its clamp of |h| at 1, the fallback of
    csrc/pf_robust_fx.c): the step after the first (which sets the attitude
    and leaves the correction and bias at 0) is normalise(q (x) [1, h]),
    within 1e-4 deg of float64, with the float build's status."""
    w = np.full(3, math.radians(rate_dps))
    out = []
    for make in (lambda: pyfusion.Fusion(dt), lambda: FusionFixed(dt)):
        f = make()
        assert f.update(G0, A0, M0) == Status.OK  # sets the attitude
        q0 = np.array(f.quat_state, dtype=float)
        st = f.update(w, A0, M0) if nine_axis else f.update(w, A0)
        assert st == Status.OK
        hd = float(np.float32(np.float32(dt) * np.float32(0.5)))
        h = f32(w).astype(float) * hd
        if h @ h > 1.0:
            h /= np.linalg.norm(h)
        expect = ref.qmul(q0, np.array([1.0, *h]))
        expect /= np.linalg.norm(expect)
        assert ref.quat_angle(f.quat_state, expect) < PER_UPDATE_RAD
        out.append(np.array(f.quat_state))
    # inside the envelope the two builds run different code (not bit-identical)
    if rate_dps == 2000.0 and dt <= 0.028:
        assert not np.array_equal(f32(out[0]), f32(out[1]))


# ---- Euler ----------------------------------------------------------------------

def test_euler_rejects_non_unit():
    """Not finite, a component >= 2, or |q|^2 > 1.5 (where the Q30 terms
    could overflow): NaN angles. Slightly non-unit input is computed."""
    e = quat_to_euler_fixed(np.array([[NAN, 0, 0, 1], [2, 0, 0, 0], [1, 1, 0, 0], [1.1, 0, 0, 0]]))
    assert np.all(np.isnan(e[:3]))
    assert np.all(np.isfinite(e[3]))
    assert np.isnan(heading_fixed([INF, 0, 0, 0]))


def test_fx_atan2_error_bound():
    """pf_euler_fx_atan2 on integer pairs over every octant and scale,
    against float64 atan2: at most 5e-8 rad (pf_fx.h; measured 4.1e-8)."""
    rng = np.random.default_rng(9)
    n = 400000
    mag = np.exp(rng.uniform(0, np.log(2**31 - 1), n))
    ang = rng.uniform(-np.pi, np.pi, n)
    y = np.clip(np.rint(mag * np.sin(ang)), -2**31 + 1, 2**31 - 1).astype(np.int32)
    x = np.clip(np.rint(mag * np.cos(ang)), -2**31 + 1, 2**31 - 1).astype(np.int32)
    special = np.array([[0, 1], [1, 0], [0, -1], [-1, 0], [2**31 - 1, 2**31 - 1], [-2**31, -2**31],
                        [-2**31, 2**31 - 1], [1, 2**31 - 1], [2**31 - 1, 1], [0, 0], [5, 5]], np.int32)
    y = np.ascontiguousarray(np.concatenate([y, special[:, 0]]))
    x = np.ascontiguousarray(np.concatenate([x, special[:, 1]]))
    out = np.empty_like(y)
    _fusion_fx.fx_atan2(y, x, out)
    got = out / 2.0**29
    want = np.arctan2(y.astype(float), x.astype(float))
    big = np.maximum(np.abs(x), np.abs(y)) >= 2**20  # integer inputs of Q30-like size
    err = angdiff(got, want)
    assert err[big].max() < 5e-8, err[big].max()
    assert err.max() < 1e-6  # small integers: the quotient's own resolution
    assert out[-2] == 0


# ---- integer primitives (csrc/pf_fx.h) ------------------------------------------

def test_rsqrt_exhaustive_over_float_mantissas():
    """pf_fx_rsqrt_m on every m that a float's 24-bit significand gives, for
    both exponent parities (m = sig 2^7 in [1, 2), sig 2^8 in [2, 4)): at
    most 3 units of Q31 (1.4e-9 relative), y always within [2^30, 2^31 - 1],
    i.e. no Newton step overflowed."""
    e1, lo1, hi1, n1 = _fusion_fx.fx_rsqrt_sweep(7, 0x40000000, 0x80000000)
    e2, lo2, hi2, n2 = _fusion_fx.fx_rsqrt_sweep(8, 0x80000000, 0x100000000)
    assert n1 == n2 == 2**23
    assert max(e1, e2) <= 3.0, (e1, e2)
    assert min(lo1, lo2) >= 2**30 and max(hi1, hi2) <= 2**31 - 1


def test_rsqrt_random_32bit_and_edges():
    rng = np.random.default_rng(10)
    ms = list(rng.integers(2**30, 2**32, 20000)) + [2**30, 2**30 + 1, 2**31 - 1, 2**31, 2**32 - 1]
    for m in ms:
        y = _fusion_fx.fx_rsqrt_m(int(m))
        assert abs(y - 2**46 / math.sqrt(int(m))) <= 3.0 and 2**30 <= y <= 2**31 - 1


def test_normalize_and_isqrt64_over_the_whole_range():
    """pf_fx_rsqrt_norm / pf_fx_norm_comp on int32 vectors of every size
    up to |v| < 2^31 (|v|^2 < 2^62, the stated limit; the largest is the
    unnormalised bisector |a^ + h^| < 2 in Q30) and down to single units:
    within 4 units of Q30 of v / |v| (rsqrt 1.4e-9 plus the truncation of
    |v|^2 to 32 bits), and never above 2^30 + 2. pf_fx_isqrt64 over every
    64-bit magnitude: relative error below 2e-9 plus one unit (truncation)."""
    rng = np.random.default_rng(11)
    vs = [[1, 0, 0], [-1, 0, 0], [1, 1, 1], [0, 0, -3], [2**31 - 1, 0, 0], [-2**31 + 1, 0, 0],
          [1518500249, 1518500249, 0], [-1239850262, 1239850262, -1239850262], [5, -7, 1, 3]]
    for k in range(0, 31):
        for _ in range(20):
            v = rng.normal(size=int(rng.integers(3, 5)))
            v = np.rint(v / np.linalg.norm(v) * rng.uniform(2.0**k, 2.0**(k + 1)))
            vs.append([int(x) for x in v])
    for v in vs:
        if not any(v) or sum(x * x for x in v) >= 2**62:
            continue
        u, k = _fusion_fx.fx_normalize(v)
        want = np.array(v, float) / np.linalg.norm(np.array(v, float)) * 2**30
        assert np.abs(np.array(u) - want).max() <= 4.0, (v, u, want)
        assert max(abs(x) for x in u) <= 2**30 + 2
    for k in range(64):
        for s in {1 << k, (1 << k) + (1 << max(k - 1, 0)), (2 << k) - 1,
                  int(rng.integers(1 << k, 2 << k, dtype=np.uint64)) if k < 63 else (1 << 63) + 12345}:
            r = _fusion_fx.fx_isqrt64(s)
            assert abs(r - math.sqrt(s)) <= 2e-9 * math.sqrt(s) + 1.0, (s, r)
    assert _fusion_fx.fx_isqrt64(0) == 0
    assert _fusion_fx.fx_isqrt64(2**64 - 1) <= 2**32 - 1


def test_shift_helper_is_arithmetic():
    for v in [-1, -2, -3, -(2**40) - 1, -(2**62), 2**62 - 1, 12345678901, -12345678901, 0]:
        for s in range(0, 33):
            want = v >> s  # Python's >> is floor division
            if -(2**31) <= want < 2**31:
                assert _fusion_fx.fx_shr(v, s) == want, (v, s)


def test_float_conversions_at_the_extremes():
    # float -> Q30 round trip of every power of two that fits, and odd significands
    for e in range(-40, 1):
        for sig in (1.0, 1.5, 1.9999999):
            x = float(np.float32(sig * 2.0**e))
            for sign in (1, -1):
                v = _fusion_fx.fx_from_float(sign * x, 30)
                assert v == int(np.floor(sign * x * 2**30 + 0.5)) or abs(v - sign * x * 2**30) <= 0.5
    assert _fusion_fx.fx_from_float(float(np.nextafter(np.float32(1), np.float32(2))), 30) == 2**30 + 128
    assert _fusion_fx.fx_from_float(1e-45, 30) == 0 and _fusion_fx.fx_from_float(-0.0, 30) == 0
    # Q30 -> float: exact below 2^24, correctly rounded (ties away) above
    rng = np.random.default_rng(12)
    for v in list(rng.integers(-2**31, 2**31, 20000)) + [-2**31, 2**31 - 1, 1, -1, 2**24 + 1]:
        got = _fusion_fx.fx_to_float(int(v), 30)
        want = np.float32(int(v) / 2**30)
        assert abs(got - int(v) / 2**30) <= abs(float(want) - int(v) / 2**30) + 1e-300 or got == want
    assert _fusion_fx.fx_to_float(0, 30) == 0.0


@pytest.mark.parametrize("acc", [[0.1, 0.2, 9.8], [3.0, -4.0, 0.5], [0.0, 0.0, -9.8], [1e-3, 0.0, -9.8],
                                 [0.0, 1e-4, -9.8], [0.0, 0.0, 0.0]])
def test_first_six_axis_sample_sets_tilt(acc):
    """The first 6-axis sample runs in fixed point too (pf_fusion.c
    dispatches every paper-mode 6-axis step): the same tilt as the float
    path, including the upside-down case (1 + v.z below 1e-6: a half turn
    about x), and the same status."""
    fl = pyfusion.Fusion(0.01, 0.1, mode="paper")
    fx = FusionFixed(0.01, 0.1)
    assert fl.update([0.01, 0.0, 0.0], acc) == fx.update([0.01, 0.0, 0.0], acc)
    assert fl.tilt_initialised == fx.tilt_initialised
    assert ref.quat_angle(fl.quat, fx.quat) < 1e-6


def test_robust_mode_runs_the_integer_step_under_pf_fixed():
    """PF_FIXED=1 runs the robust mode's updates in integers
    (csrc/pf_robust_fx.c): not bit-identical to the float build (the
    integer step is what runs), but within 1e-3 deg of it on every sample
    of a noisy 9-axis run with 6-axis steps mixed in, with the same status
    for every sample (tests/test_robust_fixed.py checks it against a
    float64 reference per update)."""
    n = 3000
    d = motion(n=n, dt=0.005, rate_rad_s=1.0, gyr_noise=0.003, acc_noise=0.05,
                        mag_noise=0.5, seed=14)
    use_mag = (np.arange(n) % 4 != 1).astype(np.uint8)
    out = []
    for mod in (_fusion, _fusion_fx):
        core = mod.FusionCore(0.005, 0.01, float("nan"), mode=mod.MODE_ROBUST)
        q = np.zeros((n, 4), np.float32)
        st = np.zeros(n, np.int8)
        core.update_batch(f32(d["gyr"]), f32(d["acc"]), f32(d["mag"]), use_mag, q, st)
        out.append((q, st))
    (qf, sf), (qx, sx) = out
    np.testing.assert_array_equal(sf, sx)
    assert np.count_nonzero(qf.view(np.uint32) != qx.view(np.uint32)) > n
    assert max(ref.quat_angle(a, b) for a, b in zip(qf, qx)) < np.radians(1e-3)


# ---- undefined behaviour: the integer code under UBSan ----------------------------

def _run_ub_harness(tmp_path, name):
    """Builds tests/c/<name> with the fixed-point sources (-DPF_FIXED=1)
    under clang's ASan + UBSan (signed overflow, shifts, conversions;
    recovery off), runs it and checks it prints "bad 0"."""
    cc = need("clang")
    exe = str(tmp_path / "ub")
    cmd = [cc, "-g", "-O1", "-fsanitize=address,undefined,integer", "-fno-sanitize=unsigned-integer-overflow,unsigned-shift-base,implicit-unsigned-integer-truncation,implicit-integer-sign-change",
           "-fno-sanitize-recover=all", "-DPF_FIXED=1", *csrc_flags("numerics.flags"),
           *csrc_flags("warnings.flags"), "-Wno-error", "-I", CSRC, *csrc_sources(),
           os.path.join(C_HARNESS, name), "-lm", "-o", exe]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=0")
    run = subprocess.run([exe], capture_output=True, text=True, env=env, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.split()[:2] == ["bad", "0"], run.stdout
    return run.stdout


def test_fixed_path_has_no_undefined_behaviour(tmp_path):
    """400k updates (9- and 6-axis, paper and robust mode, random bits,
    every float exponent, NaN, Inf, subnormals, dt up to 1 s, robust time
    constants and limits of any value), Euler / heading / atan2 of arbitrary
    inputs, built with -DPF_FIXED=1 under clang's UBSan and ASan with
    -fno-sanitize-recover: no signed overflow, no out-of-range shift or
    conversion, no out-of-bounds access; and every attitude a finite unit
    quaternion with finite angles."""
    _run_ub_harness(tmp_path, "fx_any_input.c")


def test_robust_fixed_step_at_its_format_edges(tmp_path):
    """The robust integer step (pf_robust_fx_update) from states built at
    the edges of its formats (csrc/pf_robust_fx.c): the reference |g| over
    2^-60 .. 2^60 (the envelope and past it), rates, biases, corrections
    and gains at and around 64 rad/s, low-passes and accelerations at and
    around their 2^(29 - qa) limits, the rate gain k_acc / |g| at its
    Q(48 - qa) limit, dt / 2 from 2^-18 to 2^18 s, half turns and random
    attitudes, fields of any scale from 2^-44 to 2^44, mantissas exactly 1
    or just below 2: 300k steps under UBSan and ASan, no overflow, shift or
    conversion out of range (values past an edge must take the float
    fallback), and every attitude a finite unit quaternion. The integer
    step must really run on at least a tenth of them (its attitude differs
    from the float step's from the same state). The supervisor's
    references, thresholds, gains and counters are drawn the same way, so
    the float supervisor runs from the integer step at their edges too."""
    out = _run_ub_harness(tmp_path, "robust_fx_edges.c").split()
    assert int(out[3]) > 300000 // 10, out
