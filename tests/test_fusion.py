"""The paper mode of the C filter against the float64 reference of the paper
and physical truth, in both builds: float (``pyfusion._fusion``) and
PF_FIXED=1 (``pyfusion._fusion_fx``: the Q30 integer steps of
csrc/pf_paper_fx.c), each with the tolerance it states.

The float build's acc/mag attitude of eq. (9)-(18) is its kernel
(``pf_paper_accmag``); the fixed build's is the filter at alpha = 1 with no
rotation (each step's attitude is then the acc/mag attitude itself, computed
by the integer step)."""
import math

import numpy as np
import pytest

import reference as ref
from conftest import BUILDS, DEG, F32_EPS, f32, motion, to_body
from pyfusion import Status, sim

PER_UPDATE_RAD = 1e-4 * DEG  # the bound on one update against float64: 1e-4 deg
A0 = [0.1, 0.2, 9.8]
M0 = [0.0, 29.0, -45.0]


def accmag(build, acc, mag, incl):
    """The build's eq. (9)-(18) on rows of (acc, mag) with dip incl:
    (q (N, 4) float64, status (N,))."""
    acc, mag = f32(acc), f32(mag)
    n = len(acc)
    if build.name == "float":
        out = np.empty((n, 4), np.float32)
        st = np.empty(n, np.int8)
        build.core.accmag(acc, mag, np.float32(np.sin(incl)), np.float32(np.cos(incl)), out, st)
        return out.astype(float), st
    # the first sample (the fast start, float code) sets the attitude and
    # the reference; every sample after it runs the integer step
    f = build.Fusion(0.01, 1.0, incl)
    q, st = f.update_batch(np.zeros((n + 1, 3)), np.vstack([acc[:1], acc]), np.vstack([mag[:1], mag]))
    return q[1:], st[1:]


def random_pairs(rng, n, min_angle_deg=5.0):
    """Random acc/mag pairs with random magnitudes, away from parallel."""
    a = rng.normal(size=(n, 3)) * rng.uniform(0.1, 20, size=(n, 1))
    h = rng.normal(size=(n, 3)) * rng.uniform(0.1, 100, size=(n, 1))
    cosang = np.sum(a * h, 1) / np.linalg.norm(a, axis=1) / np.linalg.norm(h, axis=1)
    keep = np.abs(cosang) < np.cos(np.radians(min_angle_deg))
    return a[keep], h[keep]


# ---- eq. (13)-(14): the trig-free identity ------------------------------------

def test_trig_free_rotate_equals_literal_eq14():
    """[1 + f.t, f x t] normalised == quaternion(f x t, atan2(|f x t|, f.t)), float64."""
    rng = np.random.default_rng(0)
    for _ in range(2000):
        f, t = rng.normal(size=(2, 3))
        f /= np.linalg.norm(f)
        t /= np.linalg.norm(t)
        lit = ref.rotate_onto(f, t)
        cheap = np.array([1 + f @ t, *np.cross(f, t)])
        cheap /= np.linalg.norm(cheap)
        assert np.allclose(lit, cheap, atol=1e-12)
        # and it really rotates f onto t
        assert np.allclose(ref.rotate(lit, f), t, atol=1e-12)


def test_triad_equals_two_rotations_float64():
    """The rotation between the triads (normal, bisector, difference) is q2 (x) q1."""
    rng = np.random.default_rng(1)
    a, h = random_pairs(rng, 500)
    incl = 0.9
    a_c, h_c = ref.ref_field(incl)
    for ai, hi in zip(a, h):
        q = ref.accmag(ai, hi, incl)
        an, hn = ai / np.linalg.norm(ai), hi / np.linalg.norm(hi)
        body = [np.cross(an, hn), an + hn, hn - an]
        earth = [np.cross(a_c, h_c), a_c + h_c, h_c - a_c]
        R = sum(np.outer(e / np.linalg.norm(e), b / np.linalg.norm(b)) for e, b in zip(earth, body))
        assert np.allclose(ref.rotmat(q), R, atol=1e-9)


ACCMAG_INCL = (0.0, 1.0019, -0.6, 1.4)


@pytest.fixture(scope="module")
def literal_accmag():
    """5000 random pairs (>= 5 deg apart, random magnitudes) and eq. (13)-(14)
    taken literally in float64 on their float32 values, for each dip."""
    a, h = random_pairs(np.random.default_rng(2), 5000)
    a32, h32 = a.astype(np.float32).astype(float), h.astype(np.float32).astype(float)
    return a, h, {incl: np.array([ref.accmag(ai, hi, incl) for ai, hi in zip(a32, h32)])
                  for incl in ACCMAG_INCL}


def test_accmag_matches_literal_reference(build, literal_accmag):
    """eq. (9)-(18) (triad) vs eq. (13)-(14) literally in float64.

    Tolerance 2e-6 rad (1.1e-4 deg): a few float32 roundings of unit vectors
    (eps 6e-8) amplified by 1/sin(angle(a, h)) <= 11.5 for pairs >= 5 deg
    apart; the fixed build's Q30 terms add ~1e-9."""
    a, h, qref = literal_accmag
    for incl in ACCMAG_INCL:
        q, st = accmag(build, a, h, incl)
        assert np.all(st == 0)
        err = ref.quat_angle(q, qref[incl])
        assert err.max() < 2e-6, err.max()
        assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=4 * F32_EPS)


# Noise-free sensors in any attitude give that attitude back: float32 sensor
# rounding (6e-8 relative) amplified by the triad's conditioning at the
# 57 deg dip; the fixed build's Q28 products at their extremes (measured ~1e-7).
TRUTH_RAD = {"float": 1e-6, "fixed": 5e-7}


def test_accmag_physical_truth(build):
    """Random attitudes, and where the fixed build's Q28 terms peak: the body
    triad equal to the canonical one (q_B = identity, Shepperd's t = 4),
    half turns about each axis (t = 1, the branch changes) and tiny
    rotations around those."""
    incl = np.radians(57.4)
    phi = np.arctan2(1 - np.sin(incl), np.cos(incl))
    q_ref = np.array([np.cos(phi / 2), np.sin(phi / 2), 0, 0])
    rng = np.random.default_rng(15)
    qs = [ref.qmul(q_ref, ref.qmul(b, sim.quat_exp(rng.normal(size=3) * eps)))
          for b in np.eye(4) for eps in (0.0, 1e-7, 1e-4, 1e-2) for _ in range(3)]
    qs = np.vstack([np.array(qs), sim.random_quat(20000, rng),
                    sim.random_quat(3000, np.random.default_rng(3))])
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    acc = to_body(qs, np.array([0.0, 0.0, 9.80665]))
    mag = to_body(qs, 54.2 * np.array([0.0, np.cos(incl), -np.sin(incl)]))
    q, st = accmag(build, acc, mag, incl)
    assert np.all(st == 0)
    err = ref.quat_angle(q, qs)
    assert err.max() < TRUTH_RAD[build.name], err.max()


def test_literal_eq14_loses_accuracy_near_180_deg_in_float32(build):
    """The literal form is ill-conditioned when the second rotation is near
    180 deg (docs/design.md); the triad form is not."""
    incl = np.radians(57.4)
    a_c, h_c = ref.ref_field(incl)
    # an attitude whose bisector lands opposite the reference bisector after q1:
    # yaw 180 deg about the reference normal (earth x) flips the bisector in-plane
    qt = np.array([[np.cos(np.pi / 2 - 1e-4), np.sin(np.pi / 2 - 1e-4), 0.0, 0.0]])
    q, st = accmag(build, to_body(qt, a_c), to_body(qt, h_c), incl)
    assert st[0] == 0
    assert ref.quat_angle(q, qt)[0] < 1e-6


# ---- eq. (7)-(8) and (19): the kernels (float, in both extensions) --------------

def test_gyro_step_matches_reference(build):
    rng = np.random.default_rng(4)
    n = 5000
    q = sim.random_quat(n, rng)
    w = rng.normal(scale=3.0, size=(n, 3))
    dt = 0.01
    out = np.empty((n, 4), np.float32)
    build.core.gyro_step(f32(q), f32(w), np.float32(dt / 2), out)
    q32, w32 = f32(q).astype(float), f32(w).astype(float)
    expect = np.array([ref.gyro_step(qi, wi, np.float32(dt / 2) * 2.0) for qi, wi in zip(q32, w32)])
    # float32 products of unit quaternions: |error| <= ~8 eps per component
    assert np.abs(out - expect).max() < 8 * F32_EPS


def test_gyro_step_radicand_clamped(build):
    """|w| dt > 2: the increment is [0, h/|h|] (a unit quaternion), never NaN."""
    q = f32([[1, 0, 0, 0]])
    out = np.empty((1, 4), np.float32)
    for w in ([300.0, 0, 0], [1e30, 1e30, -1e30], [3e38, 3e38, 3e38]):
        build.core.gyro_step(q, f32([w]), np.float32(0.01), out)
        assert np.all(np.isfinite(out))
        assert abs(np.linalg.norm(out) - 1) < 1e-6
    build.core.gyro_step(q, f32([[300.0, 0, 0]]), np.float32(0.005), out)
    assert np.allclose(out, [[0, 1, 0, 0]])


def test_interp_matches_reference_and_hemisphere(build):
    rng = np.random.default_rng(5)
    n = 3000
    a = sim.random_quat(n, rng)
    b = a + rng.normal(scale=0.05, size=(n, 4))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    b[::2] *= -1  # other hemisphere, same rotation
    for alpha in (0.0, 0.01, 0.5, 1.0):
        out = np.empty((n, 4), np.float32)
        build.core.interp(f32(a), f32(b), np.float32(alpha), out)
        exp = np.array([ref.interp(x, y, np.float32(alpha)) for x, y in zip(f32(a).astype(float), f32(b).astype(float))])
        assert np.abs(out - exp).max() < 6 * F32_EPS
    # without the hemisphere alignment half of these would be far off
    assert ref.quat_angle(out, b).max() < 1e-6


@pytest.mark.parametrize("dt,rate_dps", [(0.005, 2000.0), (0.028, 2000.0), (0.0286, 2000.0),
                                         (0.1, 2000.0), (1.0, 2000.0), (0.005, 1e6)])
def test_gyro_full_scale_and_long_period(build, dt, rate_dps):
    """The filter's gyro step at 2000 deg/s (MPU6050 full scale) on every
    axis, at sample periods up to the fixed build's integer envelope
    (|w_i| dt < 1: 28.6 ms) and beyond it (float eq. (7) with its clamp):
    one update (alpha = 0) within 1e-4 deg of the float64 equations."""
    w = np.full(3, math.radians(rate_dps))
    f = build.Fusion(dt, 0.0)
    q0 = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
    f.set_quat(q0)
    assert f.update(w, A0, M0) == Status.OK
    hd = float(np.float32(np.float32(dt) * np.float32(0.5)))
    q0f = f32(q0).astype(float)
    q0f /= np.linalg.norm(q0f)
    expect = ref.gyro_step(q0f, f32(w).astype(float), 2 * hd)
    assert ref.quat_angle(f.quat, expect) < PER_UPDATE_RAD


# ---- the whole filter ---------------------------------------------------------

def run_c(build, d, alpha, incl=None, mag=True):
    f = build.Fusion(d["dt"], alpha, incl)
    q, st = f.update_batch(d["gyr"], d["acc"], d["mag"] if mag else None)
    return q, st


def _ref_step9(q_prev, g, a, m, dt, alpha, incl):
    return ref.interp(ref.gyro_step(q_prev, g, dt), ref.accmag(a, m, incl), alpha)


def _ref_step6(q_prev, g, a, dt, alpha):
    qg = ref.gyro_step(q_prev, g, dt)
    up = ref.rotate(qg, a / np.linalg.norm(a))
    u = ref.rotate_onto(up, np.array([0.0, 0.0, 1.0]))
    return ref.interp(qg, ref.qmul(u, qg), alpha)


def _f32_dt(dt):
    """2 (dt / 2 in float32): the dt the C step integrates with."""
    return float(np.float32(np.float32(dt) * np.float32(0.5))) * 2


@pytest.fixture(scope="module")
def noisy9():
    """3000 samples at 100 Hz, fast rotation, noisy sensors, as float32 values,
    and the float64 filter over them per alpha (computed once)."""
    d = motion(n=3000, dt=0.01, rate_rad_s=2.0, gyr_noise=0.01, acc_noise=0.05, mag_noise=0.5)
    g, a, m = (f32(d[k]).astype(float) for k in ("gyr", "acc", "mag"))
    runs = {}

    def filter_run(alpha):
        if alpha not in runs:
            runs[alpha] = ref.filter_run(g, a, m, _f32_dt(d["dt"]), float(np.float32(alpha)), d["incl"])
        return runs[alpha]
    return d, (g, a, m), filter_run


@pytest.mark.parametrize("alpha", [0.02, 0.2, 0.7])
def test_filter_matches_float64_reference(build, alpha, noisy9):
    """Each update against the float64 equations started from the same
    (float32) state: at most 1e-4 deg (the bound of the fixed-point work).
    What is left is the float32 rounding of the stored attitude (~6e-8 rad)
    and, in the fixed build, Q30 roundings (~1e-9); measured about 1e-7 rad.
    And the whole run against the float64 filter run on its own: 2e-5 rad
    (per-step float32 rounding contracts under the interpolation, alpha > 0,
    so the difference stays bounded; measured about 2e-6)."""
    d, (g, a, m), filter_run = noisy9
    q, st = run_c(build, d, alpha, d["incl"])
    assert np.all(st == 0)
    dt, al = _f32_dt(d["dt"]), float(np.float32(alpha))
    err = [ref.quat_angle(q[k], _ref_step9(q[k - 1], g[k], a[k], m[k], dt, al, d["incl"]))
           for k in range(1, len(q))]
    assert max(err) < PER_UPDATE_RAD, max(err)
    err = ref.quat_angle(q, filter_run(alpha))
    assert err.max() < 2e-5, err.max()


def test_6axis_per_update_matches_float64_reference(build):
    d = motion(n=2000, dt=0.005, rate_rad_s=1.5, gyr_noise=0.01, acc_noise=0.05, seed=4)
    f = build.Fusion(d["dt"], 0.05, d["incl"])
    f.set_quat(d["quat"][0])
    q, st = f.update_batch(d["gyr"], d["acc"])
    assert np.all(st == 0)
    g, a = (f32(d[k]).astype(float) for k in ("gyr", "acc"))
    dt, al = _f32_dt(d["dt"]), float(np.float32(0.05))
    err = [ref.quat_angle(q[k], _ref_step6(q[k - 1], g[k], a[k], dt, al)) for k in range(1, len(q))]
    assert max(err) < PER_UPDATE_RAD, max(err)


def test_noise_free_tracks_truth(build):
    """Exact sensors: the filter follows the true attitude to float32 precision.

    Eq. (7) replaces [cos|h|, sin|h| h/|h|] by [sqrt(1 - |h|^2), h]: an angle
    error of about 2 (h - sin h) ~ |h|^3 / 3 per step, which alpha pulls back
    towards the exact acc/mag attitude, so the steady error is at most
    |h|^3 / (3 alpha); on top, float32 rounding (~1e-6 rad). Measured: about
    half the bound."""
    d = motion(n=5000, dt=0.005, rate_rad_s=2.0)
    alpha = 0.02
    q, st = run_c(build, d, alpha, d["incl"])
    err = ref.quat_angle(q, d["quat"])
    h = np.linalg.norm(d["gyr"], axis=1).max() * d["dt"] / 2
    bound = h**3 / 3 / alpha + 2e-6
    assert err.max() < bound, (err.max(), bound)
    # and with slow motion the truncation vanishes: float32 precision
    d = motion(n=5000, dt=0.005, rate_rad_s=0.2)
    q, st = run_c(build, d, alpha, d["incl"])
    assert ref.quat_angle(q, d["quat"]).max() < 1e-5  # ~80 float32 eps


def test_noise_errors_shrink_with_sensible_alpha(build):
    """With noisy acc/mag and a good gyro, small alpha beats alpha = 1 (acc/mag
    only), and alpha = 0 drifts with the gyro noise."""
    d = motion(n=6000, dt=0.005, rate_rad_s=1.0, gyr_noise=0.003, acc_noise=0.3, mag_noise=3.0, seed=7)
    rms = {}
    for alpha in (1.0, 0.1, 0.01):
        q, _ = run_c(build, d, alpha, d["incl"])
        rms[alpha] = np.sqrt(np.mean(ref.quat_angle(q, d["quat"])[500:] ** 2))
    assert rms[0.1] < 0.5 * rms[1.0]
    assert rms[0.01] < rms[0.1]


def test_estimated_dip_equals_given(build):
    d = motion(n=500, dt=0.01)
    f = build.Fusion(d["dt"], 0.05)
    f.update_batch(d["gyr"], d["acc"], d["mag"])
    assert abs(f.inclination_rad - d["incl"]) < 1e-5
    q1, _ = run_c(build, d, 0.05, None)
    q2, _ = run_c(build, d, 0.05, d["incl"])
    assert ref.quat_angle(q1, q2).max() < 1e-5


def _within_ulps(x, k):
    """x (float32) and the floats up to k steps either side of it."""
    out, lo, hi = [x], x, x
    for _ in range(k):
        lo, hi = np.nextafter(lo, np.float32(-2.0)), np.nextafter(hi, np.float32(2.0))
        out += [lo, hi]
    return out


def test_dip_sin_cos_from_basic_operations(build):
    """pf_paper_init takes the sine and cosine of the inclination from IEEE
    + - * / alone (pf_sincos_dip, not libm, whose last bit differs between
    C libraries: the reference field is then the same bits on the host and
    on every core, tests/test_cores.py). Over 4001 dips across +-89.94 deg
    (the cos I > 1e-3 limit), pi/4 and next to them, the reference triad is
    pf_paper_ref_from_dip of a sine and a cosine each within 2 ulp of the
    correctly rounded float32 values (float64 numpy, rounded; an emulation
    of the series over 8.8 M dips gives at most 1.9 ulp, about the Horner
    rounding of the Taylor polynomials)."""
    core = build.core
    edges = [np.float32(0.7853982), np.float32(1.5697963)]
    dips = list(np.linspace(-1.5697, 1.5697, 4001).astype(np.float32))
    for e in edges:
        dips += [v for x in (e, -e) for v in _within_ulps(x, 2)]
    far = 0
    for x in dips:
        f = core.FusionCore(0.005, 0.02, float(x), mode=core.MODE_PAPER)
        s, c = np.float32(math.sin(float(x))), np.float32(math.cos(float(x)))
        if f.init_status != 0:  # beyond the limit: refused (the field would be vertical)
            assert f.init_status == Status.E_PARAM and c < 1.0001e-3, (float(x), f.init_status)
            continue
        got = tuple(f.ref)
        cands = [(float(a), float(b)) for a in _within_ulps(s, 2) for b in _within_ulps(c, 2)]
        match = [ab for ab in cands if tuple(core.ref_from_dip(*ab)) == got]
        assert match, (float(x), got)
        far += match[0] != cands[0]
    assert far < len(dips) // 2  # most dips get the correctly rounded pair


def test_first_sample_sets_attitude(build):
    d = motion(n=3, dt=0.01, seed=11)
    q, st = run_c(build, d, 0.001, d["incl"])
    assert ref.quat_angle(q[:1], d["quat"][:1])[0] < 1e-6


def test_six_axis_update_keeps_tilt_and_gyro_yaw(build):
    """acc only: roll/pitch follow the accelerometer, yaw the gyro."""
    d = motion(n=4000, dt=0.005, rate_rad_s=1.0, seed=12)
    f = build.Fusion(d["dt"], 0.02, d["incl"])
    f.set_quat(d["quat"][0])
    q, st = f.update_batch(d["gyr"], d["acc"])
    assert np.all(st == 0)
    # noise-free gyro: whole attitude (incl. yaw) stays on the truth
    assert np.degrees(ref.quat_angle(q, d["quat"])).max() < 1e-3
    # a tilt error is corrected; the yaw reference is never touched by acc
    f = build.Fusion(d["dt"], 0.02, d["incl"])
    q, st = f.update_batch(d["gyr"], d["acc"])
    up_est = np.array([ref.rotate(qi, ai / np.linalg.norm(ai)) for qi, ai in zip(q, d["acc"])])
    assert np.degrees(np.arccos(np.clip(up_est[:, 2], -1, 1))).max() < 1e-3


def test_mag_new_mask_runs_six_axis_steps(build):
    d = motion(n=1000, dt=0.005, seed=13)
    mask = np.zeros(1000, bool)
    mask[::7] = True
    f = build.Fusion(d["dt"], 0.02, d["incl"])
    q, st = f.update_batch(d["gyr"], d["acc"], d["mag"], mag_new=mask)
    # the same by hand, sample by sample
    g = build.Fusion(d["dt"], 0.02, d["incl"])
    for i in range(1000):
        s = g.update(d["gyr"][i], d["acc"][i], d["mag"][i] if mask[i] else None)
        assert s == st[i]
        assert np.array_equal(g.quat, q[i])
    assert np.degrees(ref.quat_angle(q, d["quat"])).max() < 1e-3


@pytest.mark.parametrize("mode", ["paper", "robust"])
def test_batch_equals_per_sample_bit_exact(build, mode):
    """update_batch gives the per-sample calls' bits and statuses, in both
    modes: every row new, a slower magnetometer (mag_new) and 6-axis rows."""
    d = motion(n=2000, dt=0.005, gyr_noise=0.01, acc_noise=0.1, mag_noise=1.0, seed=14)
    d["acc"][100] = np.nan
    d["mag"][200] = 0.0
    make = (lambda: build.Fusion(d["dt"], 0.03, mode="paper")) if mode == "paper" else \
        (lambda: build.Fusion(d["dt"], mode="robust"))
    new = np.arange(2000) % 3 != 1
    for mask, mag in ((None, d["mag"]), (new, d["mag"]), (None, None)):
        qb, sb = make().update_batch(d["gyr"], d["acc"], mag, mag_new=mask)
        g = make()
        for i in range(2000):
            m = None if mag is None or (mask is not None and not mask[i]) else mag[i]
            assert g.update(d["gyr"][i], d["acc"][i], m) == sb[i], (mode, i)
            assert np.array_equal(g.quat, qb[i]), (mode, i)
        assert sb[100] == Status.E_ACC
        if mag is not None:
            assert sb[200] == Status.E_MAG


def test_float32_and_float64_and_layouts_give_same_result(build):
    d = motion(n=500, dt=0.005, seed=15)
    base, _ = run_c(build, d, 0.02, d["incl"])
    f = build.Fusion(d["dt"], 0.02, d["incl"])
    gF = np.asfortranarray(d["gyr"])
    aS = np.repeat(d["acc"], 2, axis=0)[::2]  # strided view
    q, _ = f.update_batch(gF.astype(np.float32), aS, d["mag"].tolist())
    assert np.array_equal(q, base)


def test_state_fits_budget():
    # The paper mode's part (the mode word and pf_paper_t); the robust
    # mode's coefficients and state are budgeted in tests/test_robust.py.
    for b in BUILDS.values():
        assert b.core.STATE_SIZE - b.core.ROBUST_COEF_SIZE - b.core.ROBUST_STATE_SIZE <= 64
        assert 4 + b.core.PAPER_SIZE <= 64


def test_per_sample_fast_path_equals_checked_path(build):
    """Lists, tuples, float32/float64/int rows (the per-sample fast path) give
    the same bits as the batch path's numpy float32 conversion, in both modes."""
    d = motion(n=300, dt=0.005, gyr_noise=0.01, acc_noise=0.1, mag_noise=1.0, seed=21)
    for mode in ("paper", "robust"):
        qb, sb = build.Fusion(d["dt"], mode=mode).update_batch(d["gyr"], d["acc"], d["mag"])
        forms = [lambda v: list(v), lambda v: tuple(float(x) for x in v),
                 lambda v: np.asarray(v, np.float32), lambda v: np.asarray(v, np.float64)]
        for form in forms:
            f = build.Fusion(d["dt"], mode=mode)
            for i in range(300):
                assert f.update(form(d["gyr"][i]), form(d["acc"][i]), form(d["mag"][i])) == sb[i]
            assert np.array_equal(f.quat, qb[-1])
    f = build.Fusion(0.01)
    assert f.update([0, 0, 0], [0, 0, 10], [0, 20, -30]) == Status.OK  # ints


@pytest.mark.parametrize("mode", ["paper", "robust"])
def test_float64_block_path_equals_float32_path(build, mode):
    """C-contiguous float64 input takes the blocked in-loop conversion (blocks
    of 256 rows); float32 input the plain path: same bits, 9-axis with a
    magnetometer mask and 6-axis, across block boundaries."""
    d = motion(n=1037, dt=0.005, gyr_noise=0.01, acc_noise=0.1, mag_noise=1.0, seed=22)
    d["acc"][300] = np.nan
    mask = np.random.default_rng(0).random(1037) < 0.4
    for mag, new in ((d["mag"], mask), (d["mag"], None), (None, None)):
        q64, s64 = build.Fusion(d["dt"], mode=mode).update_batch(d["gyr"], d["acc"], mag, new)
        q32, s32 = build.Fusion(d["dt"], mode=mode).update_batch(
            f32(d["gyr"]), f32(d["acc"]), None if mag is None else f32(mag), new)
        assert q64.dtype == np.float64 and np.array_equal(q64, q32) and np.array_equal(s64, s32)
