"""The fixed-point paper mode and Euler conversion (PF_FIXED=1,
csrc/pf_fusion_fx.c, csrc/pf_euler_fx.c, via pyfusion._fusion_fx) against the
float64 reference, the float path, scipy and physical truth, the bad-input
table, and the integer primitives of csrc/pf_fx.h at their extremes."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import pyfusion
from pyfusion import Status, _fusion, _fusion_fx
from pyfusion.fixed import FusionFixed, heading_fixed, quat_to_euler_fixed
import reference as ref
import test_bad_input as tbi
import trajectory

DEG = math.pi / 180.0
PER_UPDATE_RAD = 1e-4 * DEG  # the bound per update: 1e-4 deg


def f32(a):
    return np.ascontiguousarray(a, dtype=np.float32)


def angdiff(a, b):
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)


def test_extension_is_the_fixed_build():
    assert _fusion_fx.FIXED == 1
    assert _fusion_fx.STATE_SIZE == _fusion.STATE_SIZE  # same public state struct


def test_default_extension_stays_float():
    """PF_FIXED=1 of _fusion_fx must not leak into the default build (setup.py
    gives each extension its own macro list: cythonize extends it in place):
    the two Euler conversions differ in their last bits somewhere."""
    rng = np.random.default_rng(1)
    q = f32(trajectory.random_quat(rng, 1000))
    a, b = np.empty((1000, 3), np.float32), np.empty((1000, 3), np.float32)
    _fusion.euler_from_quat(q, a)
    _fusion_fx.euler_from_quat(q, b)
    assert not np.array_equal(a.view(np.uint32), b.view(np.uint32))


# ---- against the float64 reference -----------------------------------------

def _ref_step9(q_prev, g, a, m, dt, alpha, incl):
    return ref.interp(ref.gyro_step(q_prev, g, dt), ref.accmag(a, m, incl), alpha)


def _ref_step6(q_prev, g, a, dt, alpha):
    qg = ref.gyro_step(q_prev, g, dt)
    up = ref.rotate(qg, a / np.linalg.norm(a))
    u = ref.rotate_onto(up, np.array([0.0, 0.0, 1.0]))
    return ref.interp(qg, ref.qmul(u, qg), alpha)


@pytest.mark.parametrize("alpha", [0.02, 0.2, 0.7])
def test_9axis_per_update_matches_float64_reference(alpha):
    """Each fixed-point update against the float64 equations started from
    the same (float32) state: at most 1e-4 deg (the issue's bound). What is
    left is the float32 rounding of the stored attitude (~6e-8 rad) and Q30
    roundings (~1e-9); measured about 1e-7 rad (6e-6 deg)."""
    d = trajectory.make(n=2000, dt=0.01, rate_rad_s=2.0, gyr_noise=0.01, acc_noise=0.05,
                        mag_noise=0.5, seed=3)
    f = FusionFixed(d["dt"], alpha, d["incl"])
    q, st = f.update_batch(d["gyr"], d["acc"], d["mag"])
    assert np.all(st == 0)
    g, a, m = (f32(d[k]).astype(float) for k in ("gyr", "acc", "mag"))
    dt = float(np.float32(np.float32(d["dt"]) * np.float32(0.5))) * 2
    al = float(np.float32(alpha))
    err = [ref.quat_angle(q[k], _ref_step9(q[k - 1], g[k], a[k], m[k], dt, al, d["incl"]))
           for k in range(1, len(q))]
    assert max(err) < PER_UPDATE_RAD, max(err)
    # and the whole run stays with the float64 filter (the float path's
    # tolerance in test_fusion.py, 2e-5 rad; measured ~5e-7)
    qr = ref.filter_run(g, a, m, dt, al, d["incl"])
    assert ref.quat_angle(q, qr).max() < 2e-5


def test_6axis_per_update_matches_float64_reference():
    d = trajectory.make(n=2000, dt=0.005, rate_rad_s=1.5, gyr_noise=0.01, acc_noise=0.05, seed=4)
    f = FusionFixed(d["dt"], 0.05, d["incl"])
    f.set_quat(d["quat"][0])
    q, st = f.update_batch(d["gyr"], d["acc"])
    assert np.all(st == 0)
    g, a = (f32(d[k]).astype(float) for k in ("gyr", "acc"))
    dt = float(np.float32(np.float32(d["dt"]) * np.float32(0.5))) * 2
    al = float(np.float32(0.05))
    err = [ref.quat_angle(q[k], _ref_step6(q[k - 1], g[k], a[k], dt, al)) for k in range(1, len(q))]
    assert max(err) < PER_UPDATE_RAD, max(err)


def test_fixed_agrees_with_float_path():
    """Same trajectory through both builds: within the float path's own
    distance to float64 (2e-5 rad), statuses equal, mag_new mask included."""
    d = trajectory.make(n=3000, dt=0.005, rate_rad_s=1.0, gyr_noise=0.003, acc_noise=0.05,
                        mag_noise=0.5, seed=5)
    mask = np.arange(3000) % 3 == 0
    a = pyfusion.Fusion(d["dt"], 0.02, mode="paper")
    b = FusionFixed(d["dt"], 0.02)
    qa, sa = a.update_batch(d["gyr"], d["acc"], d["mag"], mag_new=mask)
    qb, sb = b.update_batch(d["gyr"], d["acc"], d["mag"], mag_new=mask)
    np.testing.assert_array_equal(sa, sb)
    assert ref.quat_angle(qa, qb).max() < 2e-5
    assert abs(a.inclination_rad - b.inclination_rad) == 0.0  # dip from the float first sample


def test_batch_equals_per_sample_bit_exact():
    d = trajectory.make(n=400, dt=0.01, seed=6)
    f = FusionFixed(d["dt"], 0.05)
    q, st = f.update_batch(d["gyr"], d["acc"], d["mag"])
    g = FusionFixed(d["dt"], 0.05)
    for i in range(len(q)):
        assert g.update(d["gyr"][i], d["acc"][i], d["mag"][i]) == st[i]
        assert np.array_equal(g.quat, q[i])


def test_noise_free_tracks_truth():
    """As test_fusion.py: the steady error is at most |h|^3 / (3 alpha) from
    eq. (7)'s increment plus float32 rounding."""
    d = trajectory.make(n=5000, dt=0.005, rate_rad_s=2.0)
    alpha = 0.02
    f = FusionFixed(d["dt"], alpha, d["incl"])
    q, st = f.update_batch(d["gyr"], d["acc"], d["mag"])
    h = np.linalg.norm(d["gyr"], axis=1).max() * d["dt"] / 2
    assert ref.quat_angle(q, d["quat"]).max() < h**3 / 3 / alpha + 2e-6


def _long_trajectory(n, dt, seg, rate, seed):
    """trajectory.make's model (piecewise-constant rate, exact exponential
    map), vectorised per segment so 600k samples take a second."""
    rng = np.random.default_rng(seed)
    nseg = -(-n // seg)
    rates = rng.normal(scale=rate / np.sqrt(3), size=(nseg, 3))
    q0 = trajectory.random_quat(rng, 1)[0]
    k = np.arange(1, seg + 1)[:, None]
    q = np.empty((n, 4))
    w = np.repeat(rates, seg, axis=0)[:n]
    qs = q0
    q[0] = q0
    w[0] = 0.0
    i = 1
    for s in range(nseg):
        m = min(seg, n - i)
        if m <= 0:
            break
        rv = rates[s] * dt * k[:m]
        w[i:i + m] = rates[s]
        q[i:i + m] = ref.qmul(qs, trajectory.expq(rv))
        qs = q[i + m - 1] / np.linalg.norm(q[i + m - 1])
        i += m
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    incl = np.radians(57.4)
    acc = trajectory.rotate_inv(q, np.array([0.0, 0.0, 9.80665]))
    mag = trajectory.rotate_inv(q, 54.2 * np.array([0.0, np.cos(incl), -np.sin(incl)]))
    return w, acc, mag, q


@pytest.fixture(scope="module")
def ten_minutes():
    return _long_trajectory(600_000, 0.001, 1000, 1.0, 21)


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


# ---- the bad-input table ------------------------------------------------------

def fresh_fixed():
    f = FusionFixed(0.005, 0.02)
    assert f.update(tbi.G0, tbi.A0, tbi.M0) == Status.OK
    return f


@pytest.mark.parametrize("name,g,a,m,status,kind", tbi.CASES, ids=[c[0] for c in tbi.CASES])
def test_bad_input_table_fixed(name, g, a, m, status, kind):
    """tests/test_bad_input.py's table against the fixed path: the same
    status, the same kind of step, and within 1e-6 of the float path's
    attitude (float32 rounding of two different computations)."""
    f = fresh_fixed()
    before = f.quat
    assert f.update(g, a, m) == status
    q = f.quat
    assert tbi.unit_finite(q)
    if kind == "hold":
        assert np.array_equal(q, before)
    elif kind == "gyro":
        r = FusionFixed(0.005, 0.0)
        r.set_quat(before)
        r.update(g, tbi.A0, tbi.M0)
        assert np.allclose(q, r.quat, atol=1e-7)
    elif kind == "imu":
        # a field outside the integer envelope (non-finite, zero) runs the
        # float step; a parallel one the integer 6-axis step
        r = fresh_fixed() if status == Status.E_MAG_PARALLEL else tbi.fresh()
        assert r.update(g, a) == Status.OK
        assert np.array_equal(q, r.quat)
    fl = tbi.fresh()
    assert fl.update(g, a, m) == status
    if name != "gyr huge finite":
        # (1e30 rad/s turns the body half a turn about [1, 1, 1]: q_gyr and
        # q_am end up 180 deg apart, their dot product is rounding noise and
        # eq. (19)'s hemisphere choice may go either way in either path.)
        assert ref.quat_angle(fl.quat, q) < 1e-6
    assert f.update(tbi.G0, tbi.A0, tbi.M0) == Status.OK


NAN, INF = float("nan"), float("inf")
# Vectors at the float path's thresholds (|v|^2 in [1e-30, float max],
# sin^2 of the acc/mag angle >= 1e-4), every exponent range of the
# block-floating-point conversion, subnormals and mixed scales.
EDGE_VECTORS = [
    [1.01e-15, 0, 0], [0.99e-15, 0, 0], [1e-15, 1e-16, 0], [6e-16, 6e-16, 6e-16],
    [1.8e19, 0, 0], [1.85e19, 0, 0], [1e19, 1e19, 1e19], [1.3e19, 1.3e19, 0.0],
    [3e38, 1, 1], [1e-45, 0, 0], [1e-40, 1e-40, 1e-40], [5.0, 1e-45, -1e-40],
    [1e30, 1e30, 1e30], [2e-16, 2e-16, -3e-16], [-0.0, -0.0, 9.8], [1e-20, 0, 9.8],
]


@pytest.mark.parametrize("v", EDGE_VECTORS, ids=[str(v) for v in EDGE_VECTORS])
def test_thresholds_give_float_path_statuses(v):
    """Every edge vector as acc and as mag: the fixed path returns the float
    path's status (its thresholds are the same, decided on the exact sum of
    squares; none of these lies within float rounding of a threshold)."""
    for acc, mag in ((v, tbi.M0), (tbi.A0, v), (v, [0.0, 29.0, -45.0 + 1e-3])):
        fl, fx = tbi.fresh(), fresh_fixed()
        s1, s2 = fl.update(tbi.G0, acc, mag), fx.update(tbi.G0, acc, mag)
        assert s1 == s2, (acc, mag, s1, s2)
        assert ref.quat_angle(fl.quat, fx.quat) < 1e-6


@pytest.mark.parametrize("angle_deg", [0.5, 0.56, 0.58, 0.6, 179.4, 179.43, 179.5])
def test_parallel_threshold(angle_deg):
    """acc and mag at angles around the 0.57 deg (sin^2 = 1e-4) limit."""
    t = math.radians(angle_deg)
    mag = [0.0, 30 * math.sin(t), 30 * math.cos(t)]
    fl, fx = tbi.fresh(), fresh_fixed()
    assert fl.update(tbi.G0, [0, 0, 9.8], mag) == fx.update(tbi.G0, [0, 0, 9.8], mag)


@pytest.mark.parametrize("dt,rate_dps", [(0.005, 2000.0), (0.028, 2000.0), (0.0286, 2000.0),
                                         (0.1, 2000.0), (1.0, 2000.0), (0.005, 1e6)])
def test_gyro_full_scale_and_long_period(dt, rate_dps):
    """2000 deg/s (MPU6050 full scale) on every axis at sample periods up to
    the integer envelope (|w_i| dt < 1: 28.6 ms) and beyond it (float
    eq. (7) with its clamp): one update within 1e-4 deg of the float64
    equations."""
    w = np.full(3, math.radians(rate_dps))
    f = FusionFixed(dt, 0.0)
    q0 = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
    f.set_quat(q0)
    assert f.update(w, tbi.A0, tbi.M0) == Status.OK
    hd = float(np.float32(np.float32(dt) * np.float32(0.5)))
    q0f = f32(q0).astype(float)
    q0f /= np.linalg.norm(q0f)
    expect = ref.gyro_step(q0f, f32(w).astype(float), 2 * hd)
    assert ref.quat_angle(f.quat, expect) < PER_UPDATE_RAD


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
        assert f.update(tbi.G0, tbi.A0, tbi.M0) == Status.OK  # sets the attitude
        q0 = np.array(f.quat, dtype=float)
        st = f.update(w, tbi.A0, tbi.M0) if nine_axis else f.update(w, tbi.A0)
        assert st == Status.OK
        hd = float(np.float32(np.float32(dt) * np.float32(0.5)))
        h = f32(w).astype(float) * hd
        if h @ h > 1.0:
            h /= np.linalg.norm(h)
        expect = ref.qmul(q0, np.array([1.0, *h]))
        expect /= np.linalg.norm(expect)
        assert ref.quat_angle(f.quat, expect) < PER_UPDATE_RAD
        out.append(np.array(f.quat))
    # inside the envelope the two builds run different code (not bit-identical)
    if rate_dps == 2000.0 and dt <= 0.028:
        assert not np.array_equal(f32(out[0]), f32(out[1]))


def _warm_robust(make, n=40):
    """A robust filter after n regular samples (the integer step runs from
    the second one on)."""
    f = make()
    for i in range(n):
        assert f.update([0.2, -0.1, 0.05], tbi.A0, tbi.M0) == Status.OK
    return f


ROBUST_TABLE = ([(c[0], c[1], c[2], c[3]) for c in tbi.CASES] +
                [("edge acc %s" % (v,), tbi.G0, v, tbi.M0) for v in EDGE_VECTORS] +
                [("edge mag %s" % (v,), tbi.G0, tbi.A0, v) for v in EDGE_VECTORS] +
                [("gyr 2000 dps", [34.9, -34.9, 34.9], tbi.A0, tbi.M0),
                 ("acc 16 g", tbi.G0, [0.0, 0.0, 16 * 9.8], tbi.M0),
                 ("acc 40 g", tbi.G0, [0.0, 300.0, 250.0], tbi.M0),
                 ("acc free fall", tbi.G0, [1e-3, 0.0, 0.0], tbi.M0),
                 ("mag weak", tbi.G0, tbi.A0, [0.0, 1e-12, -1e-12])])


@pytest.mark.parametrize("name,g,a,m", ROBUST_TABLE, ids=[c[0] for c in ROBUST_TABLE])
@pytest.mark.parametrize("nine_axis", [True, False], ids=["9axis", "6axis"])
def test_robust_bad_input_table_fixed(name, g, a, m, nine_axis):
    """The bad-input table (tests/test_bad_input.py) and the edge vectors
    above, each as a robust-mode sample after a warm-up, against both
    builds: the same status, a finite unit attitude, within 1e-6 rad of
    each other, and a good sample afterwards processed normally."""
    fl = _warm_robust(lambda: pyfusion.Fusion(0.005))
    fx = _warm_robust(lambda: FusionFixed(0.005))
    if nine_axis:
        s1, s2 = fl.update(g, a, m), fx.update(g, a, m)
    else:
        s1, s2 = fl.update(g, a), fx.update(g, a)
    assert s1 == s2, (s1, s2)
    assert tbi.unit_finite(fx.quat)
    if name != "gyr huge finite":  # (half a turn about [1, 1, 1]: see above)
        assert ref.quat_angle(fl.quat, fx.quat) < 1e-6
    assert fl.update(tbi.G0, tbi.A0, tbi.M0) == fx.update(tbi.G0, tbi.A0, tbi.M0) == Status.OK
    assert tbi.unit_finite(fx.quat)


# ---- Euler ----------------------------------------------------------------------

def scipy_zyx(q):
    return Rotation.from_quat(pyfusion.to_scipy(q)).as_euler("ZYX")[:, ::-1]


def test_euler_matches_scipy():
    """Fixed-point eq. (20) vs scipy on 200k random float32 attitudes. The
    integer part costs at most 5e-8 rad; the float32 input rounding (6e-8
    per component) reaches roll and yaw amplified by 1 / cos(pitch). Bounds:
    1e-4 deg for |pitch| <= 85 deg (where 1 / cos < 12), 1e-3 deg for
    |pitch| <= 89.5 deg, pitch 1e-3 deg everywhere (as the float path's)."""
    rng = np.random.default_rng(2)
    q = f32(trajectory.random_quat(rng, 200000)).astype(float)
    e = quat_to_euler_fixed(q)
    s = scipy_zyx(q)
    err = np.degrees(angdiff(e, s))
    p = np.abs(s[:, 1])
    assert err[p <= np.radians(85)].max() < 1e-4, err[p <= np.radians(85)].max(0)
    assert err[p <= np.radians(89.5)].max() < 1e-3
    assert err[:, 1].max() < 1e-3
    # at least as accurate as the float path on the same inputs (its
    # polynomial atan2 alone has 2e-6 rad)
    ef = np.degrees(angdiff(pyfusion.quat_to_euler(q), s))
    ok = p <= np.radians(85)
    assert err[ok].max() <= ef[ok].max()


@pytest.mark.parametrize("q", [[math.sqrt(0.5), 0, math.sqrt(0.5), 0], [math.sqrt(0.5), 0, -math.sqrt(0.5), 0],
                               [1, 0, 0, 0], [0, 0, 0, 1], [0, 1, 0, 0], [0.5, 0.5, 0.5, 0.5],
                               [-1, 0, 0, 0]])
def test_euler_special_attitudes(q):
    """Pitch +-90 deg, identity, half turns: finite, and the rotation
    rebuilt from the angles equals q (roll/yaw split freely at the pole)."""
    e = quat_to_euler_fixed(q)
    assert np.all(np.isfinite(e))
    r = Rotation.from_euler("ZYX", e[::-1])
    assert ref.quat_angle(pyfusion.from_scipy(r.as_quat()), np.array(q, float)) < 1e-6
    assert np.all(angdiff(e, pyfusion.quat_to_euler(q)) < 2e-5) or abs(abs(e[1]) - np.pi / 2) < 1e-6


def test_euler_rejects_non_unit():
    """Not finite, a component >= 2, or |q|^2 > 1.5 (where the Q30 terms
    could overflow): NaN angles. Slightly non-unit input is computed."""
    e = quat_to_euler_fixed(np.array([[NAN, 0, 0, 1], [2, 0, 0, 0], [1, 1, 0, 0], [1.1, 0, 0, 0]]))
    assert np.all(np.isnan(e[:3]))
    assert np.all(np.isfinite(e[3]))
    assert np.isnan(heading_fixed([INF, 0, 0, 0]))


def test_heading_is_90_minus_yaw():
    rng = np.random.default_rng(8)
    q = f32(trajectory.random_quat(rng, 50000)).astype(float)
    h = heading_fixed(q)
    yaw = quat_to_euler_fixed(q)[:, 2]
    assert np.all((h >= 0) & (h < 2 * np.pi))
    assert angdiff(h, np.pi / 2 - yaw).max() < 5e-7
    assert angdiff(h, pyfusion.heading(q)).max() < 2e-5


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
    d = trajectory.make(n=n, dt=0.005, rate_rad_s=1.0, gyr_noise=0.003, acc_noise=0.05,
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

UB_HARNESS = r"""
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include "pf.h"
#include "pf_fx.h"

static uint32_t rng_s = 12345u;
static uint32_t rnd(void)
{
    rng_s ^= rng_s << 13; rng_s ^= rng_s >> 17; rng_s ^= rng_s << 5;
    return rng_s;
}
/* Any float: random bits (NaN, Inf, subnormals, every exponent), or a
 * sensor-like value of random scale, or an edge value. */
static float any_float(void)
{
    static const float edge[] = {0.0f, -0.0f, 1.0f, -1.0f, 1e-45f, 1e-38f, 1e-15f, 1.8e19f,
                                 1.9e19f, 3.4e38f, 0.5f, 2.0f, 34.9f, -34.9f};
    uint32_t k = rnd() % 8u, u;
    float f;
    if (k == 0u) { u = rnd(); memcpy(&f, &u, 4); return f; }
    if (k == 1u) return edge[rnd() % (sizeof edge / sizeof edge[0])];
    f = (float)(int32_t)(rnd() >> 8) / 8388608.0f;     /* [-256, 256) */
    if (k == 2u) { u = (rnd() % 200u) + 27u; f *= pf_bits_float(u << 23); } /* any scale */
    return f;
}
static pf_vec3_t any_vec(void) { return pf_vec3(any_float(), any_float(), any_float()); }

int main(void)
{
    static const float dts[] = {1e-4f, 1e-3f, 5e-3f, 0.028f, 0.0286f, 0.1f, 1.0f, 1e-30f};
    uint32_t i, bad = 0u;
    for (i = 0u; i < 400000u; ++i) {
        pf_fusion_t f;
        pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
        pf_quat_t q;
        pf_euler_t e;
        float n2;
        p.dt_s = dts[rnd() % 8u];
        p.paper.alpha = (rnd() & 1u) ? 0.01f : (float)(rnd() % 1001u) / 1000.0f;
        p.paper.inclination_rad = (rnd() & 1u) ? 1.0f : NAN;
        if (rnd() & 1u) {
            /* the robust mode (pf_robust_fx.c), sometimes with extreme
             * time constants, thresholds and bias limits */
            p.mode = PF_FUSION_MODE_ROBUST;
            if (rnd() % 4u == 0u) {
                p.robust.tau_acc_s = any_float();
                p.robust.tau_mag_s = any_float();
                p.robust.acc_reject = any_float();
                p.robust.bias_clip_rad_s = any_float();
                p.robust.tau_bias_motion_s = any_float();
                p.robust.tau_bias_rest_s = any_float();
            }
        }
        (void)pf_fusion_init(&f, &p);
        if (rnd() & 1u) {
            (void)pf_fusion_update(&f, pf_vec3(0.01f, 0.0f, 0.0f), pf_vec3(0.1f, 0.2f, 9.8f),
                                   pf_vec3(0.0f, 29.0f, -45.0f));
        }
        if (p.mode == PF_FUSION_MODE_ROBUST) {
            /* a few regular steps first, so that the integer step runs
             * (the first sample sets the attitude in the float code) */
            uint32_t k, nk = rnd() % 24u;
            for (k = 0u; k < nk; ++k) {
                (void)pf_fusion_update(&f, pf_vec3(0.3f, -0.2f, 0.1f), pf_vec3(0.1f, 0.2f, 9.8f),
                                       pf_vec3(0.0f, 29.0f, -45.0f));
            }
        }
        if (rnd() % 3u == 0u) {
            (void)pf_fusion_update_imu(&f, any_vec(), any_vec());
        } else {
            (void)pf_fusion_update(&f, any_vec(), any_vec(), any_vec());
        }
        q = pf_fusion_quat(&f);
        n2 = pf_quat_dot(q, q);
        if (!pf_quat_isfinite(q) || n2 < 0.99999f || n2 > 1.00001f) ++bad;
        e = pf_euler_from_quat(q);
        (void)pf_euler_heading(q);
        if (!(pf_isfinite(e.roll_rad) && pf_isfinite(e.pitch_rad) && pf_isfinite(e.yaw_rad))) ++bad;
        /* Euler of arbitrary (non-unit, non-finite) quaternions: no UB */
        q = pf_quat(any_float(), any_float(), any_float(), any_float());
        (void)pf_euler_from_quat(q);
        (void)pf_euler_heading(q);
        (void)pf_euler_fx_atan2((int32_t)rnd(), (int32_t)rnd());
    }
    printf("bad %u\n", (unsigned)bad);
    return bad != 0u;
}
"""


def _run_ub_harness(tmp_path, source):
    """Builds a harness with the fixed-point sources (-DPF_FIXED=1) under
    clang's ASan + UBSan (signed overflow, shifts, conversions; recovery
    off), runs it and checks it prints "bad 0"."""
    import os
    import shutil
    import subprocess
    cc = shutil.which("clang")
    if cc is None:
        if os.environ.get("CI") == "true":
            pytest.fail("clang is required in CI")
        pytest.skip("clang not installed")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    csrc = os.path.join(root, "csrc")
    fl = []
    for name in ("numerics.flags", "warnings.flags"):
        with open(os.path.join(csrc, name)) as fh:
            fl += fh.read().split()
    src = tmp_path / "ub.c"
    src.write_text(source)
    exe = str(tmp_path / "ub")
    srcs = sorted(os.path.join(csrc, f) for f in os.listdir(csrc) if f.endswith(".c"))
    cmd = [cc, "-g", "-O1", "-fsanitize=address,undefined,integer", "-fno-sanitize=unsigned-integer-overflow,unsigned-shift-base,implicit-unsigned-integer-truncation,implicit-integer-sign-change",
           "-fno-sanitize-recover=all", "-DPF_FIXED=1", *fl, "-Wno-error", "-I", csrc, *srcs,
           str(src), "-lm", "-o", exe]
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
    _run_ub_harness(tmp_path, UB_HARNESS)


ROBUST_EDGE_HARNESS = r"""
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include "pf.h"
#include "pf_robust.h"

static uint32_t rng_s = 4242u;
static uint32_t rnd(void)
{
    rng_s ^= rng_s << 13; rng_s ^= rng_s >> 17; rng_s ^= rng_s << 5;
    return rng_s;
}
/* +-m 2^e, e in [lo, hi], m in [1, 2): often exactly 1 or the float just
 * below 2, the edges of each format's range. */
static float scaled(int lo, int hi, int sign)
{
    int e = lo + (int)(rnd() % (uint32_t)(hi - lo + 1));
    float m = 1.0f + (float)(rnd() >> 9) / 8388608.0f;
    uint32_t k = rnd() % 4u;
    if (k == 0u) m = 1.0f;
    if (k == 1u) m = 1.99999988f;
    return ((sign && (rnd() & 1u)) ? -1.0f : 1.0f) * ldexpf(m, e);
}
/* mostly inside [2^lo, 2^(top + 1)), its mantissa up to the float below 2
 * (the largest value inside a limit of 2^(top + 1)); one time in 16 the
 * next binade, past the limit (the float fallback must take it). */
static float edge(int lo, int top, int sign)
{
    return (rnd() % 16u == 0u) ? scaled(top + 1, top + 1, sign) : scaled(lo, top, sign);
}
static pf_vec3_t vec(int lo, int hi)
{
    pf_vec3_t v = pf_vec3(edge(lo, hi, 1), edge(lo, hi, 1), edge(lo, hi, 1));
    uint32_t k = rnd() % 8u;
    if (k == 0u) v.y = 0.0f;                      /* sparse vectors, a single axis */
    if (k == 1u) { v.x = 0.0f; v.z = 0.0f; }
    return v;
}
static pf_quat_t quat(void)
{
    static const pf_quat_t special[] = {{0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}, {1, 0, 0, 0},
                                        {0, 0.70710678f, 0.70710678f, 0}, {-1, 0, 0, 0},
                                        {0, 0.6f, -0.8f, 0}, {0.5f, 0.5f, 0.5f, 0.5f}};
    pf_quat_t q;
    if (rnd() & 1u) return special[rnd() % 8u];
    q = pf_quat((float)(int32_t)rnd(), (float)(int32_t)rnd(), (float)(int32_t)rnd(),
                (float)(int32_t)rnd());
    return pf_quat_normalize(q);
}

int main(void)
{
    uint32_t i, bad = 0u, integer = 0u;
    for (i = 0u; i < 300000u; ++i) {
        pf_fusion_t f;
        pf_fusion_params_t p = PF_FUSION_PARAMS_DEFAULT;
        pf_quat_t q;
        int k, e2 = -60 + (int)(rnd() % 121u);     /* g2 over the whole envelope and past it */
        float n2;
        p.mode = PF_FUSION_MODE_ROBUST;
        pf_robust_t *r;
        (void)pf_fusion_init(&f, &p);
        r = &f.m.robust;
        r->state.flags |= PF_FUSION_FLAG_TILT | PF_ROBUST_GREF | PF_FUSION_FLAG_HEADING |
                   PF_FUSION_FLAG_REF;
        r->state.q = quat();
        /* envelope [2^-15, 2^17); small mostly, so that |h_i| < 0.5 at
         * rates near 64 rad/s; sometimes anywhere, past both ends */
        r->coef.half_dt_s = (rnd() % 4u == 0u) ? scaled(-17, 18, 0) : edge(-15, -9, 0);
        k = (e2 >= 0) ? e2 / 2 : -((1 - e2) / 2);  /* floor(e2 / 2) */
        r->state.g2 = scaled(e2, e2, 0);
        /* every value up to and past the edge of its format */
        r->state.bias = vec(2, 5);                      /* rates: below 2^6 rad/s */
        r->state.corr = vec(2, 5);
        r->state.lp1x = edge(k - 6, k + 4, 1);          /* low-passes: below 2^(k + 5) */
        r->state.lp1y = edge(k - 6, k + 4, 1);
        r->state.lp2x = edge(k - 6, k + 4, 1);
        r->state.lp2y = edge(k - 6, k + 4, 1);
        r->state.k_acc_g = edge(1 - k, 5 - k, 0);       /* Q(48 - qa): below 2^(6 - k) */
        r->coef.k_acc = edge(2, 5, 0);                 /* gains: below 64 1/s */
        r->state.k_head = (rnd() & 1u) ? 0.0f : edge(2, 5, 0);
        r->coef.b_lp = (rnd() & 1u) ? 1.0f : scaled(-20, -1, 0);
        r->state.acc_hi = (rnd() & 1u) ? 3.4e38f : scaled(e2 - 2, e2 + 4, 0);
        r->state.acc_lo = (rnd() & 1u) ? 0.0f : scaled(e2 - 4, e2, 0);
        r->state.n_acc_rej = (uint16_t)(rnd() % 3u);
        r->coef.n_acc_max = (uint16_t)(rnd() % 3u);
        r->state.tick = (uint8_t)(rnd() % PF_ROBUST_SLOW);
        /* the supervisor's state and coefficients */
        if (rnd() & 1u) r->state.flags |= PF_ROBUST_MAG_DUE;
        r->state.h_ref = edge(-44, 44, 0);
        r->state.v_ref = edge(-44, 44, 1);
        r->state.h_new = (rnd() & 1u) ? r->state.h_ref : edge(-44, 44, 0);
        r->state.v_new = (rnd() & 1u) ? r->state.v_ref : edge(-44, 44, 1);
        r->state.n2a_tick = scaled(e2 - 2, e2 + 2, 0);
        r->state.n_rest = (uint16_t)(rnd() % 4u);
        r->state.n_mag_ok = (uint16_t)(rnd() % 16u);
        r->state.n_mag_new = (uint16_t)(rnd() % 16u);
        r->state.n_mag_rej = (uint16_t)(rnd() % 4u);
        r->coef.mag_th = (rnd() % 8u == 0u) ? 0.0f : edge(-10, 0, 0);
        r->coef.k_ref = (rnd() & 1u) ? 1.0f : scaled(-20, -1, 0);
        r->coef.rest_acc = edge(-8, 0, 0);
        r->coef.rest_gyr2 = scaled(-20, 10, 0);
        r->coef.k_bias = (rnd() % 8u == 0u) ? 0.0f : edge(-20, 0, 0);
        r->coef.bias_clip = pf_float_bits(edge(-10, 5, 0));
        r->coef.n_rest = (uint16_t)(rnd() % 4u);
        {
            /* acc: from 2^(k - 10) (the lower limit, |a| >= 2^-10 |g|) to
             * below 2^(k + 5) (16 |g| or more) per component */
            pf_vec3_t g = vec(2, 5), a = vec(k - 10, k + 4), m = vec(-44, 44);
            int use_mag = (int)(rnd() & 1u);
            pf_fusion_t f2 = f;
            (void)pf_robust_fx_update(r, g, a, m, use_mag);
            /* the float step from the same state: a different result (in
             * the last bits) means the integer step ran */
            (void)pf_robust_update(&f2.m.robust, g, a, m, use_mag);
            if (memcmp(&r->state.q, &f2.m.robust.state.q, sizeof r->state.q) != 0) ++integer;
        }
        q = pf_fusion_quat(&f);
        n2 = pf_quat_dot(q, q);
        if (!pf_quat_isfinite(q) || n2 < 0.99999f || n2 > 1.00001f) ++bad;
    }
    printf("bad %u integer %u\n", (unsigned)bad, (unsigned)integer);
    return bad != 0u;
}
"""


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
    out = _run_ub_harness(tmp_path, ROBUST_EDGE_HARNESS).split()
    assert int(out[3]) > 300000 // 10, out


def test_accmag_at_shepperd_extremes():
    """eq. (9)-(18) in fixed point where its Q28 terms peak: the body triad
    equal to the canonical one (q_B = identity, Shepperd's t = 4), half turns
    about each axis (t = 1, the branch changes), tiny rotations around
    those, and 20k random attitudes; alpha = 1, so each step's attitude is
    the acc/mag attitude itself. Error against the true attitude below
    5e-7 rad (float32 sensor rounding, 6e-8 relative, amplified by the
    triad's conditioning at the 57 deg dip; measured ~1e-7)."""
    incl = np.radians(57.4)
    dy, dz = np.cos(incl), 1 - np.sin(incl)
    phi = np.arctan2(dz, dy)
    q_ref = np.array([np.cos(phi / 2), np.sin(phi / 2), 0, 0])
    rng = np.random.default_rng(15)
    base = [np.array([1.0, 0, 0, 0]), np.array([0.0, 1, 0, 0]), np.array([0.0, 0, 1, 0]),
            np.array([0.0, 0, 0, 1])]
    qs = []
    for b in base:
        for eps in (0.0, 1e-7, 1e-4, 1e-2):
            for _ in range(3):
                qs.append(ref.qmul(q_ref, ref.qmul(b, trajectory.expq(rng.normal(size=3) * eps)[0])))
    qs = np.vstack([np.array(qs), trajectory.random_quat(rng, 20000)])
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    acc = trajectory.rotate_inv(qs, np.array([0.0, 0.0, 9.80665]))
    mag = trajectory.rotate_inv(qs, 54.2 * np.array([0.0, np.cos(incl), -np.sin(incl)]))
    f = FusionFixed(0.01, 1.0, incl)
    q, st = f.update_batch(np.zeros((len(qs), 3)), acc, mag)
    assert np.all(st == 0)
    err = ref.quat_angle(q, qs)
    assert err.max() < 5e-7, err.max()
