"""A period per sample (pf_fusion_update_dt, pf_fusion_update_batch_dt and
``update_batch(..., dt_s=...)``), for logs with jitter or gaps.

Checked three ways: bit-identity with the constant-period path when every
period is the filter's (both modes, both builds, float32 and float64 input,
9- and 6-axis rows); every step against the float64 references with the
sample's own period; and physical truth, a trajectory sampled at irregular
times, whose attitude the per-sample periods follow and the nominal period
does not."""
import math

import numpy as np
import pytest

import reference as ref
import reference_robust as rr
from pyfusion import Fusion, FusionFixed, Status, _fusion, _fusion_fx, sim

CLASSES = [Fusion, FusionFixed]
MODES = ["robust", "paper"]
DT = 0.005


def _log(n=1500, seed=3, jitter=0.4, gap_every=97, lin_acc=0.0):
    """A trajectory sampled at irregular times: periods DT (1 +- jitter),
    every gap_every-th sample after a gap of three periods; gyro = the
    constant rate that carries each true attitude to the next (so exact
    integration with the true periods reproduces the truth), accelerometer
    and magnetometer from the true attitude (no noise: the test is about
    time), with a horizontal linear acceleration of amplitude lin_acc
    m/s^2. Returns q_true, gyr, acc, mag, dt (float64)."""
    rng = np.random.default_rng(seed)
    dt = DT * (1.0 + jitter * rng.uniform(-1.0, 1.0, n))
    dt[::gap_every] *= 3.0
    t = np.cumsum(dt)
    tr = sim.rotation(float(t[-1]) + 1.0, 1000.0, peak_rate_dps=150.0, ramp_s=0.2)
    t0 = 0.1
    q = tr.quat_at(t0 + t)
    q_prev = np.vstack([tr.quat_at(np.array([t0])), q[:-1]])
    gyr = sim.quat_log(sim.quat_mul(sim.quat_conj(q_prev), q)) / dt[:, None]
    a_lin = lin_acc * np.stack([np.sin(2.1 * t), np.cos(1.3 * t), 0.0 * t], axis=1)
    acc = sim._rotate_inv(q, np.array([0.0, 0.0, sim.G_M_S2]) + a_lin)
    mag = sim._rotate_inv(q, sim.SHIJIAZHUANG.vector_ut)
    return q, gyr, acc, mag, dt


@pytest.fixture(scope="module")
def log():
    return _log()


def _make(cls, mode, dt=DT):
    return cls(dt, mode=mode) if mode == "robust" else cls(dt, 0.02, mode="paper")


@pytest.mark.parametrize("cls", CLASSES, ids=["float", "fixed"])
@pytest.mark.parametrize("mode", MODES)
def test_constant_periods_give_the_constant_path_bits(cls, mode, log):
    _, g, a, m, _ = log
    rng = np.random.default_rng(1)
    new = rng.random(len(g)) < 0.4  # a magnetometer slower than the IMU
    n = len(g)
    for kind in ("f64", "f32"):
        gg, aa, mm = (np.ascontiguousarray(x, np.float32 if kind == "f32" else np.float64)
                      for x in (g, a, m))
        for args in ((gg, aa, mm), (gg, aa, mm, new), (gg, aa)):
            q0, s0 = _make(cls, mode).update_batch(*args)
            for dts in (np.full(n, DT), DT, np.full(n, DT, np.float32)):
                q1, s1 = _make(cls, mode).update_batch(*args, dt_s=dts)
                assert np.array_equal(q0, q1) and np.array_equal(s0, s1), (kind, len(args))


@pytest.mark.parametrize("cls", CLASSES, ids=["float", "fixed"])
@pytest.mark.parametrize("mode", MODES)
def test_batch_equals_per_sample_with_periods(cls, mode, log):
    _, g, a, m, dt = log
    new = np.arange(len(g)) % 3 == 0
    f = _make(cls, mode)
    q, st = f.update_batch(g, a, m, mag_new=new, dt_s=dt)
    h = _make(cls, mode)
    for i in range(len(g)):
        s = h.update(g[i], a[i], m[i] if new[i] else None, dt_s=float(dt[i]))
        assert s == st[i] and np.array_equal(h.quat, q[i]), i


@pytest.mark.parametrize("cls", CLASSES, ids=["float", "fixed"])
@pytest.mark.parametrize("mode", MODES)
def test_irregular_sampling_is_followed(cls, mode, log):
    """Physical truth. Gyro only (paper mode, alpha = 0): with the true
    periods the integration reproduces the true attitude (the increments
    are exact, what is left is float32 rounding: below 0.02 deg after 1500
    steps); with the nominal period it is off by the accumulated time error
    (the gaps alone: several degrees). With the corrections on (either
    mode), the per-sample periods still give the smaller error."""
    q_true, g, a, m, dt = log
    if mode == "paper":
        f = cls(DT, 0.0, mode="paper")
        f.set_quat(q_true[0])
        q, _ = f.update_batch(g[1:], a[1:], m[1:], dt_s=dt[1:])
        f0 = cls(DT, 0.0, mode="paper")
        f0.set_quat(q_true[0])
        q0, _ = f0.update_batch(g[1:], a[1:], m[1:])
        err = np.degrees(ref.quat_angle(q, q_true[1:]))
        err0 = np.degrees(ref.quat_angle(q0, q_true[1:]))
        assert err.max() < 0.02, err.max()
        assert err0.max() > 2.0, err0.max()
    f = _make(cls, mode)
    q, _ = f.update_batch(g, a, m, dt_s=dt)
    q0, _ = _make(cls, mode).update_batch(g, a, m)
    err = np.degrees(ref.quat_angle(q, q_true))[200:]
    err0 = np.degrees(ref.quat_angle(q0, q_true))[200:]
    assert np.sqrt(np.mean(err ** 2)) < 0.5 * np.sqrt(np.mean(err0 ** 2)), (err.max(), err0.max())


def test_paper_steps_against_the_float64_reference(log):
    """Each paper-mode step with its own period against eq. (7)-(19) in
    float64 from the same state: within float32 rounding (2e-6 rad)."""
    q_true, g, a, m, dt = log
    incl = math.radians(57.4)
    f = Fusion(DT, 0.05, incl, mode="paper")
    f.update(g[0], a[0], m[0])
    worst = 0.0
    for i in range(1, 400):
        q0 = f.quat
        f.update(g[i], a[i], m[i], dt_s=float(dt[i]))
        g32, a32, m32 = (np.float32(x).astype(float) for x in (g[i], a[i], m[i]))
        want = ref.interp(ref.gyro_step(q0, g32, float(np.float32(dt[i]))),
                          ref.accmag(a32, m32, incl), 0.05)
        worst = max(worst, float(ref.quat_angle(f.quat, want)))
    assert worst < 2e-6, worst


@pytest.mark.parametrize("mod", [_fusion, _fusion_fx], ids=["float", "fixed"])
def test_robust_steps_against_the_float64_reference(mod):
    """Each robust step with its own period against the float64 reference
    of pf_robust_update given dt / 2 and the exact low-pass coefficient
    1 - exp(-dt / (tau_acc / sqrt 2)) for that period (the C code scales the
    init's by the ratio of the periods: 0.25 % of the coefficient for a
    doubled step, far below what moves q): within the per-update bound of
    the fixed-point work, 1e-4 deg."""
    q_true, g, a, m, dt = _log(n=600, lin_acc=2.0)
    core = mod.FusionCore(DT, 0.01, float("nan"), mode=mod.MODE_ROBUST)
    tau_lp = _fusion.DEFAULT_PARAMS["robust"]["tau_acc_s"] / math.sqrt(2.0)
    f32 = lambda v: [float(x) for x in np.float32(v)]  # noqa: E731
    core.update(*f32(g[0]), *f32(a[0]), *f32(m[0]))
    worst = worst_lp = 0.0
    for i in range(1, 600):
        d = float(np.float32(dt[i]))
        rc = dict(core.robust_coef, b_lp=1.0 - math.exp(-d / tau_lp))
        before = core.robust_state
        r = rr.robust_step(core.quat_state(), before, rc, core.flags, 0.5 * d,
                           f32(g[i]), f32(a[i]), f32(m[i]), True, slow=mod.ROBUST_SLOW)
        st = core.update_dt(*f32(g[i]), *f32(a[i]), *f32(m[i]), d)
        assert st == r["status"]
        worst = max(worst, float(ref.quat_angle(core.quat(), r["q_out"])))
        # the low-pass moves by the exact coefficient's step for this
        # period: the first-order scaling's 0.6 % at most (periods up to 3.5
        # times the nominal), float32 rounding of the state aside
        for k in ("lpx", "lpy"):
            want = r["rs"][k] - before[k]
            if abs(want) > 1e-3:
                worst_lp = max(worst_lp, abs((core.robust_state[k] - before[k]) / want - 1.0))
    assert worst < math.radians(1e-4), np.degrees(worst)
    assert worst_lp < 0.01, worst_lp


def test_fixed_envelope_per_sample():
    """The fixed build's integer steps hold dt / 2 in [2^-15, 2^17] s, now
    per sample: in the robust mode a sample whose own period is outside runs
    the float step, from the same state, bit for bit as the float build;
    inside, the integer step (within its 1e-4 deg, not bit-equal). The paper
    mode runs only the gyro step in float outside (the rest in integers):
    within 1e-4 deg of the float build either way."""
    q_true, g, a, m, dt = _log(n=300)
    for mode in (_fusion.MODE_ROBUST, _fusion.MODE_PAPER):
        fl = _fusion.FusionCore(DT, 0.02, float("nan"), mode=mode)
        fx = _fusion_fx.FusionCore(DT, 0.02, float("nan"), mode=mode)
        f32 = lambda v: [float(x) for x in np.float32(v)]  # noqa: E731
        for i in range(200):
            fl.update(*f32(g[i]), *f32(a[i]), *f32(m[i]))
        same = differ = 0
        for i, d in zip(range(200, 300), [1e-5, 8e-5, DT, 3e5] * 25):
            fx.set_state_bytes(fl.state_bytes())
            s_fl = fl.update_dt(*f32(g[i]), *f32(a[i]), *f32(m[i]), d)
            s_fx = fx.update_dt(*f32(g[i]), *f32(a[i]), *f32(m[i]), d)
            assert s_fl == s_fx
            inside = 2.0 ** -15 <= float(np.float32(d)) / 2 <= 2.0 ** 17
            assert ref.quat_angle(fx.quat(), fl.quat()) < math.radians(1e-4)
            if inside:
                differ += fx.state_bytes() != fl.state_bytes()
            elif mode == _fusion.MODE_ROBUST:
                assert fx.state_bytes() == fl.state_bytes(), d
                same += 1
        assert differ > 25 and same == (50 if mode == _fusion.MODE_ROBUST else 0), (same, differ)


@pytest.mark.parametrize("mod", [_fusion, _fusion_fx], ids=["float", "fixed"])
@pytest.mark.parametrize("mode", ["MODE_ROBUST", "MODE_PAPER"])
def test_bad_period_in_c_changes_nothing(mod, mode):
    core = mod.FusionCore(DT, 0.02, float("nan"), mode=getattr(mod, mode))
    core.update(0.1, 0.2, 0.3, 0.0, 0.0, 9.8, 0.0, 20.0, -30.0)
    before = core.state_bytes()
    for d in (0.0, -DT, math.nan, math.inf):
        assert core.update_dt(0.1, 0.2, 0.3, 0.0, 0.0, 9.8, 0.0, 20.0, -30.0, d) == Status.E_PARAM
        assert core.update_imu_dt(0.1, 0.2, 0.3, 0.0, 0.0, 9.8, d) == Status.E_PARAM
        assert core.state_bytes() == before
    q = np.zeros((3, 4), np.float32)
    st = np.zeros(3, np.int8)
    z = np.zeros((3, 3), np.float32)
    core.update_batch(z, (z + [0, 0, 9.8]).astype(np.float32), None, None, q, st,
                      np.array([0.0, DT, math.nan], np.float32))
    assert st.tolist() == [Status.E_PARAM, Status.OK, Status.E_PARAM]


@pytest.mark.parametrize("bad,msg", [
    (np.zeros(4), "row 0"), (np.r_[DT, DT, -1.0, DT], "row 2"), (np.r_[DT, np.nan, DT, DT], "row 1"),
    (np.full(3, DT), "shape"), (np.array(["a"] * 4), "dtype"), (1e-50, "row 0"),
])
def test_bad_periods_are_refused_in_python(bad, msg):
    f = Fusion(DT)
    z = np.zeros((4, 3))
    with pytest.raises((ValueError, TypeError), match=msg):
        f.update_batch(z, z + [0, 0, 9.8], dt_s=bad)
    with pytest.raises(ValueError, match="dt_s"):
        f.update([0, 0, 0], [0, 0, 9.8], dt_s=0.0)
