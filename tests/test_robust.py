"""The robust fusion mode on scenarios with known truth, in both builds:
float (csrc/pf_robust.c) and PF_FIXED=1 (its integer step, csrc/pf_robust_fx.c;
each update within 1e-4 deg of the float64 reference, tests/test_robust_fixed.py),
under the same bounds.

Each mechanism is shown by its effect, against the paper mode or against
the same filter with the mechanism switched off:
- heading from the magnetometer turns yaw only: a magnet passing the sensor
  tilts roll and pitch in the paper mode, not in the robust mode, and the
  disturbance detector keeps yaw within a bound;
- 5 g of linear acceleration (a back-and-forth translation and push-stop
  shocks) leave a bounded inclination error;
- a constant gyro bias is learned at rest, and (more slowly) in motion;
- the first sample sets the attitude; time constants are in seconds, so
  the response does not depend on the sample rate;
- a new field that persists while the body turns replaces the reference.

Trajectories and sensors: pyfusion.sim (trajectories, sim.ideal_sensors:
exact sensors plus the errors each test adds, as float32). Bounds are the
measured figures with the margin stated at each assertion.
"""
import math

import numpy as np
import pytest

import reference as ref
from conftest import errors_deg, run_core, sensors32
from pyfusion import sim

FS = 200.0
DT = 1.0 / FS
Q0 = sim.quat_from_euler_deg(10.0, -20.0, 30.0)
NOISE = dict(gyr_noise=0.002, acc_noise=0.02, mag_noise=0.2)  # rad/s, m/s^2, uT per sample


def run(build, *args, **kw):
    """conftest.run_core on the build's extension."""
    return run_core(*args, core=build.core, **kw)


def euler_deg(q):
    """ZYX roll, pitch, yaw in degrees (the float64 reference's)."""
    return np.degrees(ref.euler(q))


def test_state_fits_budget(build):
    """The robust mode's whole filter (coefficients derived once by init, and
    the state the updates change: attitude, flags, gyro model, low-passes,
    the loops' gains in use, field reference, counters, the last gyro sample
    for the read-out's prediction, the start-up's clock) fits 272 bytes, so
    that pf_fusion_t with both modes (the mode word and the union) fits 276;
    a firmware with only the paper mode compiled in holds at most 64 (the
    mode word and pf_paper_t)."""
    assert build.core.ROBUST_SIZE == build.core.ROBUST_COEF_SIZE + build.core.ROBUST_STATE_SIZE
    assert build.core.ROBUST_SIZE <= 272 and build.core.STATE_SIZE <= 276
    assert build.core.ROBUST_COEF_SIZE <= 76 and build.core.ROBUST_STATE_SIZE <= 196
    assert 4 + build.core.PAPER_SIZE <= 64


def test_default_params_are_the_documented_ones(build):
    d = build.core.DEFAULT_PARAMS
    assert d["mode"] == build.core.MODE_ROBUST  # one default, in C and Python
    assert math.isclose(d["dt_s"], 0.005, rel_tol=1e-6)
    assert math.isclose(d["paper"]["alpha"], 0.01, rel_tol=1e-6)
    assert math.isnan(d["paper"]["inclination_rad"])
    d = d["robust"]
    assert d["tau_acc_s"] == 3.0 and d["tau_mag_s"] == 7.0
    assert math.isclose(d["mag_reject"], 0.12, rel_tol=1e-6)  # the README's three examples
    assert math.isclose(d["rest_gyr_rad_s"], math.radians(2.0), rel_tol=1e-6)
    assert math.isclose(d["bias_clip_rad_s"], math.radians(5.0), rel_tol=1e-6)


@pytest.mark.parametrize("field,value", [
    ("tau_acc_s", 0.0), ("tau_acc_s", -1.0), ("tau_mag_s", float("nan")),
    ("acc_reject", -0.1), ("mag_reject", float("inf")), ("rest_min_s", -1.0),
    ("bias_clip_rad_s", -0.01), ("tau_bias_rest_s", float("nan")),
])
def test_bad_params_are_refused(build, field, value):
    core = build.core.FusionCore(DT, 0.01, float("nan"), mode=build.core.MODE_ROBUST, **{field: value})
    assert core.init_status == build.core.STATUS_CODES["E_PARAM"]
    # Still a usable filter (the defaults), never garbage.
    assert np.isfinite(core.quat()).all()


def test_unknown_mode_refused(build):
    core = build.core.FusionCore(DT, 0.01, float("nan"), mode=7)
    assert core.init_status == build.core.STATUS_CODES["E_PARAM"]


def test_first_sample_sets_attitude(build):
    """Fast start: after one noise-free sample the attitude is exact up to
    float32 rounding (bound 0.01 deg, about 100x the rounding), inclination
    from the accelerometer and heading from the field's horizontal part."""
    for seed in range(5):
        q0 = sim.quat_from_euler_deg(*np.random.default_rng(seed).uniform([-60, -60, -180],
                                                                           [60, 60, 180]))
        tr = sim.static(0.1, FS, q0)
        g, a, m = sensors32(tr)
        q, st, _, _ = run(build, g[:1], a[:1], m[:1], DT)
        assert st[0] == 0
        assert errors_deg(q, sim.static(DT, FS, q0))[0, 0] < 0.01


def test_magnet_pass_turns_yaw_only(build):
    """A magnet passing a resting sensor (peak 40 uT, 74 % of the earth
    field, for about 5 s). Paper mode with the same heading time constant
    (alpha = dt / 7 s): roll/pitch tilt by several degrees (measured 2.9 and
    4.2) and yaw by 17.7. Robust mode: the heading correction turns yaw only
    and the detector suspends it: roll and pitch stay within 0.3 deg
    (measured 0.09, 0.12: noise), yaw within 3.5 deg (measured 2.2: the
    field's ramp-up before it crosses the 12 % threshold)."""
    tr = sim.static(30.0, FS, Q0)
    ext = sim.magnet_pass(tr, 40.0, 15.0, 1.5)
    g, a, m = sensors32(tr, mag_extra_earth=ext, **NOISE)
    d_rob = np.abs(euler_deg(run(build, g, a, m, DT)[0]) - euler_deg(tr.quat)).max(axis=0)
    q_pap = run(build, g, a, m, DT, mode="paper", alpha=DT / 7.0)[0]
    d_pap = np.abs(euler_deg(q_pap) - euler_deg(tr.quat)).max(axis=0)
    assert max(d_pap[0], d_pap[1]) > 2.0
    assert max(d_rob[0], d_rob[1]) < 0.3
    assert d_rob[2] < 3.5
    # Without the detector the same filter follows the magnet in yaw.
    q_nodet = run(build, g, a, m, DT, mag_reject=0.0)[0]
    d_nodet = np.abs(euler_deg(q_nodet) - euler_deg(tr.quat)).max(axis=0)
    assert d_nodet[2] > 2.0 * d_rob[2]
    assert max(d_nodet[0], d_nodet[1]) < 0.3  # heading still cannot tilt


def test_magnet_pass_while_rotating(build):
    """Same magnet while the body turns (60 deg/s peak): total error within
    3.5 deg (measured 2.4); paper mode's exceeds 10 (measured 17.5)."""
    tr = sim.rotation(40.0, FS, peak_rate_dps=60.0, q_start=Q0)
    ext = sim.magnet_pass(tr, 40.0, 20.0, 1.5)
    g, a, m = sensors32(tr, mag_extra_earth=ext, **NOISE)
    e_rob = errors_deg(run(build, g, a, m, DT)[0], tr)
    e_pap = errors_deg(run(build, g, a, m, DT, mode="paper", alpha=DT / 7.0)[0], tr)
    assert e_rob[:, 0].max() < 3.5
    assert e_rob[:, 2].max() < 0.5
    assert e_pap[:, 0].max() > 10.0


@pytest.mark.parametrize("every,phase", [(1, 0), (2, 0), (2, 1), (8, 0), (8, 3), (8, 5)])
def test_magnet_detected_whatever_the_magnetometer_phase(build, every, phase):
    """The magnet of the test above with the magnetometer on one sample in
    `every` (6-axis steps between), at each phase against the supervisor's
    8-sample tick. The field supervisor is due on tick 0 and runs on the
    next sample with a field, so the disturbance is flagged at every phase
    and yaw stays within the bound (a supervisor that ran on the tick-0
    sample only would never check a magnetometer on even samples: 10 deg of
    yaw)."""
    tr = sim.static(30.0, FS, Q0)
    ext = sim.magnet_pass(tr, 40.0, 15.0, 1.5)
    g, a, m = sensors32(tr, mag_extra_earth=ext, **NOISE)
    use = (np.arange(tr.n) % every == phase).astype(np.uint8)
    q, st, b, fl = run(build, g, a, m, DT, use_mag=use)
    assert np.count_nonzero(fl & build.core.FLAG_MAG_DIST) > 100
    # (yaw is unknown until the first magnetometer sample, at `phase`)
    d = np.abs(euler_deg(q) - euler_deg(tr.quat))[phase + 1:].max(axis=0)
    assert d[2] < 3.5, d


def test_heading_time_constant_whatever_the_magnetometer_rate(build):
    """A 10 deg heading error at rest, exact sensors, with the magnetometer
    on every sample, one in 3, at 75 Hz (the HMC5883L's fastest rate)
    against the 200 Hz IMU, and one in 40 (5 Hz): the last heading
    correction is kept on the 6-axis steps between field samples (for up to
    0.2 s), so the error falls by 1/e in tau_mag_s = 7 s at every rate
    (measured 3.60, 3.60, 3.60, 3.66 deg at 7 s; 10 e^-1 = 3.68). Without
    that, a 75 Hz magnetometer made the time constant 19 s. A
    magnetometer that stops (none after 2 s) stops the correction."""
    tr = sim.static(15.0, FS, Q0)
    g, a, m = sensors32(tr)
    q0 = sim.quat_from_euler_deg(10.0, -20.0, 40.0)
    n = np.arange(tr.n)
    patterns = {"every": n >= 0, "1/3": n % 3 == 0,
                "75 Hz": np.floor(n * 75 / FS) != np.floor((n - 1) * 75 / FS), "1/40": n % 40 == 0}
    at7 = {}
    for name, use in patterns.items():
        e = errors_deg(run(build, g, a, m, DT, use_mag=use.astype(np.uint8), q0=q0)[0], tr)
        at7[name] = e[int(7 * FS), 1]
    for name, v in at7.items():
        assert abs(v - 10 * math.exp(-1)) < 0.25, at7
    e = errors_deg(run(build, g, a, m, DT, use_mag=(n < 2 * FS).astype(np.uint8), q0=q0)[0], tr)
    assert e[-1, 1] > 6.5 and abs(e[-1, 1] - e[int(3 * FS), 1]) < 0.1


def test_5g_push_stop_inclination_bounded(build):
    """Ten 5 g pushes (each stopped again): inclination error within 1 deg
    (measured 0.60); the paper mode (alpha = dt / 3 s) reaches 1.5."""
    tr = sim.push_stop(FS, Q0)
    g, a, m = sensors32(tr, **NOISE)
    e = errors_deg(run(build, g, a, m, DT)[0], tr)[:, 2]
    assert e.max() < 1.0


def test_5g_translation_is_averaged_out(build):
    """Moved back and forth with 5 g peaks at 1 Hz for 20 s. The earth-frame
    low-pass takes every sample (the earth-frame mean of a bounded-velocity
    motion's acceleration is zero) and keeps inclination within 0.8 deg
    (measured 0.30); the paper mode, following the accelerometer, 19 deg.
    The |a| flag reports the acceleration."""
    tr = sim.translation(20.0, FS, peak_acc_g=5.0, freq_hz=1.0, q_start=Q0)
    g, a, m = sensors32(tr, **NOISE)
    q, _, _, fl = run(build, g, a, m, DT)
    e = errors_deg(q, tr)[:, 2].max()
    e_pap = errors_deg(run(build, g, a, m, DT, mode="paper", alpha=DT / 3.0)[0], tr)[:, 2].max()
    assert e < 0.8, e
    assert e_pap > 10.0
    assert np.mean(fl & build.core.FLAG_ACC_DIST > 0) > 0.2


def test_sustained_acceleration_ends_at_the_next_rest(build):
    """A sustained 5 g (4 s, velocity growing by 200 m/s: no bounded-motion
    filter can tell it from tilt) tilts the estimate while it lasts, less
    than the paper mode (peak 33 deg against 41: the gyro reports no
    rotation, so the loop runs four times slower); once the body is at rest
    (1.5 s after the acceleration, |a| back at |g|) the tilt is set from the
    accelerometer: from 8 s on within 0.3 deg (measured 0.07), where the
    paper mode is still 10 deg off. The flag marks the acceleration and
    nothing after it; a sustained acceleration is not taken as rest."""
    tr = sim.sustained_accel(20.0, FS, acc_g=5.0, hold_s=3.0, q_start=Q0)
    g, a, m = sensors32(tr, **NOISE)
    q, _, _, fl = run(build, g, a, m, DT)
    e = errors_deg(q, tr)[:, 2]
    e_pap = errors_deg(run(build, g, a, m, DT, mode="paper", alpha=DT / 3.0)[0], tr)[:, 2]
    k8 = int(8 * FS)
    assert e.max() < e_pap.max()
    assert e[k8:].max() < 0.3, e[k8:].max()
    assert e_pap[k8] > 10.0
    dist = (fl & build.core.FLAG_ACC_DIST) > 0
    assert dist[int(2 * FS):int(4 * FS)].all() and not dist[int(6 * FS):].any()
    assert not (fl[int(2 * FS):int(5 * FS)] & build.core.FLAG_REST).any()
    assert np.isfinite(q).all()


def test_bias_learned_at_rest(build):
    """Constant gyro bias (0.5, -0.8, 1.2) deg/s and 20 s at rest: the
    estimate is within 0.05 deg/s per axis after 10 s (measured max 0.029:
    gyro noise 0.11 deg/s per sample, low-passed over 2 s in ticks of 8
    samples leaves 0.011 deg/s standard deviation; 0.05 is 4.5 of them),
    the rest flag is up. The attitude drifts with the unknown bias (1.5 deg/s)
    until rest is detected (1.5 s) and the bias learned (2 s), peaking at 4.0
    deg (bound 6.5), then the corrections bring it back: under 0.3 deg in
    the last second of 30 s."""
    bias = np.radians([0.5, -0.8, 1.2])
    tr = sim.static(30.0, FS, Q0)
    g, a, m = sensors32(tr, gyr_bias=bias, **NOISE)
    q, _, b, fl = run(build, g, a, m, DT)
    k = int(10.0 * FS)
    assert np.degrees(np.abs(b[k:] - bias)).max() < 0.05
    assert np.all(fl[k:] & build.core.FLAG_REST)
    assert not np.any(fl[: int(1.0 * FS)] & build.core.FLAG_REST)  # needs rest_min_s first
    e = errors_deg(q, tr)[:, 0]
    assert e.max() < 6.5
    assert e[-int(FS):].max() < 0.3
    # Paper mode has no bias estimate: it reports zeros.
    assert np.all(run(build, g[:10], a[:10], m[:10], DT, mode="paper")[2] == 0.0)


def test_bias_learned_in_motion(build):
    """The same bias while the body keeps turning (no rest at all): the
    integral of the inclination corrections (tau_bias_motion 30 s) brings
    the bias error from 1.5 to under 0.4 deg/s (norm) within 200 s
    (measured 0.30, most of it about the axis that stays near vertical:
    the magnetometer does not feed the bias), and the inclination RMSE
    over the last 100 s is under 1.0 deg (measured 0.76; without the
    motion estimate 2.9)."""
    bias = np.radians([0.5, -0.8, 1.2])
    tr = sim.rotation(200.0, FS, peak_rate_dps=40.0, q_start=Q0)
    g, a, m = sensors32(tr, gyr_bias=bias, **NOISE)
    q, _, b, fl = run(build, g, a, m, DT)
    assert not np.any(fl & build.core.FLAG_REST)
    err = np.degrees(np.linalg.norm(b - bias, axis=1))
    assert err[-1] < 0.4
    e_on = errors_deg(q, tr)[int(100 * FS):, 2]
    e_off = errors_deg(run(build, g, a, m, DT, tau_bias_motion_s=0.0)[0], tr)[int(100 * FS):, 2]
    assert np.sqrt(np.mean(e_on ** 2)) < 1.0
    assert np.sqrt(np.mean(e_off ** 2)) > 3.0 * np.sqrt(np.mean(e_on ** 2))


def test_time_constants_in_seconds(build):
    """The same 10 deg tilt error, at 100 Hz and at 400 Hz: the error left
    after 1, 3 and 6 s agrees within 10 % of the initial error (time
    constants in s, not per sample), and has fallen below 30 % after 6 s."""
    err_at = {}
    tilt = sim.quat_from_euler_deg(10.0, 0.0, 0.0)
    for fs in (100.0, 400.0):
        tr = sim.static(8.0, fs, Q0)
        g, a, m = sensors32(tr)
        q_wrong = sim.quat_mul(tilt, Q0)
        q, _, _, _ = run(build, g, a, m, 1.0 / fs, q0=q_wrong)
        e = errors_deg(q, tr)[:, 2]
        err_at[fs] = np.array([e[int(t * fs) - 1] for t in (1.0, 3.0, 6.0)])
    assert np.abs(err_at[100.0] - err_at[400.0]).max() < 1.0
    assert err_at[400.0][-1] < 3.0


def test_new_field_is_learned(build):
    """The body moves to a place where the field is 25 % stronger (dip
    unchanged) and keeps turning: the detector first suspends the heading
    correction, then accepts the new field after mag_new_s (20 s), and
    heading correction resumes: the disturbed flag clears within 25 s."""
    tr = sim.rotation(60.0, FS, peak_rate_dps=90.0, q_start=Q0)
    ext = np.zeros((tr.n, 3))
    ext[int(10 * FS):] = 0.25 * sim.SHIJIAZHUANG.vector_ut
    g, a, m = sensors32(tr, mag_extra_earth=ext, **NOISE)
    _, _, _, fl = run(build, g, a, m, DT)
    dist = (fl & build.core.FLAG_MAG_DIST) > 0
    assert not dist[: int(9.5 * FS)].any()
    assert dist[int(10.5 * FS)]
    assert not dist[int(35 * FS):].any()


def test_bad_samples_keep_a_unit_attitude(build):
    """NaN / Inf / zero samples of every sensor: the statuses say what was
    used and the attitude stays a finite unit quaternion."""
    tr = sim.rotation(5.0, FS, peak_rate_dps=60.0, q_start=Q0)
    g, a, m = sensors32(tr, **NOISE)
    rng = np.random.default_rng(0)
    idx = rng.choice(np.arange(10, tr.n), 60, replace=False)
    for k, i in enumerate(idx):
        which = (g, a, m)[k % 3]
        which[i] = [(np.nan, 0.0, 0.0), (np.inf, 1.0, 1.0), (0.0, 0.0, 0.0)][(k // 3) % 3]
    q, st, b, _ = run(build, g, a, m, DT)
    assert np.isfinite(q).all() and np.isfinite(b).all()
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    codes = build.core.STATUS_CODES
    for k, i in enumerate(idx):
        kind = k % 3
        bad_zero = (k // 3) % 3 == 2
        if kind == 0 and not bad_zero:
            assert st[i] == codes["E_GYR"]
        elif kind == 1:
            assert st[i] == codes["E_ACC"]
        elif kind == 2:
            assert st[i] == codes["E_MAG"]


def test_six_axis_update_holds_yaw_from_gyro(build):
    """update_imu in the robust mode: inclination corrected, yaw from the
    gyro only (a mag sample with a wrong field is ignored)."""
    tr = sim.rotation(20.0, FS, peak_rate_dps=60.0, q_start=Q0)
    g, a, m = sensors32(tr, **NOISE)
    q, st, _, _ = run(build, g, a, m * 0 + np.float32([30.0, 0.0, 0.0]), DT,
                         use_mag=np.r_[1, np.zeros(tr.n - 1)])
    e = errors_deg(q, tr)
    assert (st == 0).all()
    assert e[:, 2].max() < 0.5
    assert e[-1, 1] > 5.0  # the one (wrong) mag sample set the heading, never corrected


# ---- the public API -----------------------------------------------------------

def test_public_api_modes(build):
    """Fusion(dt) is the robust mode; alpha without a mode, or mode='paper',
    the paper's (bit-identical to the low-level paper filter); robust-mode
    tuning is refused in the paper mode and checked by name and range."""
    tr = sim.rotation(3.0, FS, peak_rate_dps=60.0, q_start=Q0)
    g, a, m = sensors32(tr, **NOISE)
    f = build.Fusion(DT)
    assert f.mode == "robust" and f.alpha is None
    q_api, st_api = f.update_batch(g, a, m)
    q_low, st_low, _, _ = run(build, g, a, m, DT)
    np.testing.assert_array_equal(q_api, q_low)
    np.testing.assert_array_equal(st_api, st_low)
    assert f.bias.shape == (3,) and isinstance(f.rest, bool)
    assert isinstance(f.acc_disturbed, bool) and isinstance(f.mag_disturbed, bool)
    assert f.inclination_rad == pytest.approx(math.radians(57.4), abs=math.radians(1.0))
    for p in (build.Fusion(DT, 0.02), build.Fusion(DT, alpha=0.02, mode="paper")):
        assert p.mode == "paper"
        q_p, _ = p.update_batch(g, a, m)
        np.testing.assert_array_equal(q_p, run(build, g, a, m, DT, mode="paper", alpha=0.02)[0])
        np.testing.assert_array_equal(p.bias, 0.0)
    # tuning reaches the C filter
    q_t, _ = build.Fusion(DT, tau_acc_s=1.0, mag_reject=0.0).update_batch(g, a, m)
    np.testing.assert_array_equal(q_t, run(build, g, a, m, DT, tau_acc_s=1.0, mag_reject=0.0)[0])
    with pytest.raises(ValueError, match="tau_acc_s"):
        build.Fusion(DT, 0.02, tau_acc_s=1.0)
    with pytest.raises(ValueError, match="tau_mag_s"):
        build.Fusion(DT, tau_mag_s=0.0)
    with pytest.raises(ValueError, match="acc_reject"):
        build.Fusion(DT, acc_reject=-1.0)
    with pytest.raises(TypeError, match="tau_ac_s"):
        build.Fusion(DT, tau_ac_s=1.0)
    with pytest.raises(ValueError, match="mode"):
        build.Fusion(DT, mode="fast")
    g1 = build.Fusion(DT, tau_mag_s=5.0)
    g1.update_batch(g, a, m)
    g1.reset()
    assert g1.bias.tolist() == [0.0, 0.0, 0.0] and "tau_mag_s=5.0" in repr(g1)


def test_gravity_reference_follows_rest(build):
    """The |a| reference comes from the first sample; when that one was
    taken in motion (here 1.4 g), rest re-learns it: within 1 % of g^2 after
    20 s at rest (tau_bias_rest 2 s), so the |a| gate works again."""
    tr = sim.static(20.0, FS, Q0)
    g, a, m = sensors32(tr, **NOISE)
    a[0] *= np.float32(1.4)
    core = build.core.FusionCore(DT, 0.01, float("nan"), mode=build.core.MODE_ROBUST)
    n = tr.n
    q, st = np.zeros((n, 4), np.float32), np.zeros(n, np.int8)
    core.update_batch(g, a, m, np.ones(n, np.uint8), q, st)
    g2 = core.robust_state["g2"]
    assert abs(g2 / sim.G_M_S2 ** 2 - 1.0) < 0.01
    assert core.rest
