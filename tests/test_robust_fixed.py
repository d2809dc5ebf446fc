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
import numpy as np
import pytest

import reference as ref
import reference_robust as rr
from conftest import BUILDS, DEG, errors_deg, f32, motion, run_core
from pyfusion import _fusion, _fusion_fx
from robust_check import PER_UPDATE_RAD, compare_per_update, make_core, scenario, step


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
    100 Hz with tuning that reaches the other branches: the |a| flag at
    30 %, so the drops fall below its lower edge; magnetic rejection off;
    no learning at rest; a fast learning in motion with the bias clipped at
    0.05 deg/s) against the float64 reference
    stepped from the C state: attitude within
    1e-4 deg (also with the reference's own correction and bias carried
    from its previous step, which checks the correction it computes through
    its effect), statuses, flags, counters and the state fields within
    STATE_TOL; and the scenario reaches the branches it is meant to."""
    if case == "default_200hz":
        fs, tuning = 200.0, {}
    else:
        fs, tuning = 100.0, dict(acc_reject=0.3, mag_reject=0.0,
                                 tau_bias_rest_s=0.0, tau_bias_motion_s=5.0,
                                 bias_clip_rad_s=0.05 * DEG, rest_min_s=0.5)
    tr, g, a, m, use = scenario(fs, seed=1)
    err, err_chain, edge, seen = compare_per_update(build.core, 1.0 / fs, g, a, m, use, **tuning)
    assert err <= PER_UPDATE_RAD and err_chain <= PER_UPDATE_RAD
    assert edge <= len(g) // 1000, edge
    assert seen["fast"] == 1 and seen["imu"] > 0.1 * len(g) and seen["ticks"] > len(g) / 5
    assert seen["acc_dist"] > 0 and seen["rest"] > 0 and seen["still"] > 0
    if case == "default_200hz":
        # the speed-up for the rate runs in the pure rotation after the rest
        assert seen["mag_dist"] > 0 and seen["k_head0"] > 0 and seen["boost"] > len(g) // 20
    else:
        assert seen["mag_dist"] == 0 and seen["clip"] > 0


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
    # exact samples of a rate constant over each period: no sensor delay
    core = make_core(_fusion, 0.001, sensor_delay_s=0.0)
    assert step(core, g[0], a[0], m[0], True) == 0  # the fast start, from C
    q, s, fl = core.quat_state(), core.robust_state, core.flags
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
    core = make_core(mod, 0.001, sensor_delay_s=0.0)  # exact samples: no sensor delay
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
    same noise, so their errors differ only by the roundings, at most 0.03
    deg (measured 0.018: the bias component that stays near vertical is
    learned slowly, so rounding differences in it persist for a while),
    both end within 0.05 deg of truth (measured 5.4e-3
    float, 4.7e-3 fixed), with bias estimates within 0.03 deg/s of the true
    bias (measured 0.015: learned from the inclination correction only, so
    each component only while the body holds it away from vertical) and
    0.01 deg/s of each other (measured 3e-3)."""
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
    assert np.abs(fxn - fln).max() <= 0.03, np.abs(fxn - fln).max()
    assert fln[-1] < 0.05 and fxn[-1] < 0.05, (fln[-1], fxn[-1])
    assert np.abs(bfl - np.degrees(bias)).max() < 0.03, np.abs(bfl - np.degrees(bias)).max()
    assert np.abs(bfx - bfl).max() < 0.01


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
