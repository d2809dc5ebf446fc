"""The fixed-point build's envelope, as the README states it: a sample
outside the integer envelope runs the float step from the same state, so it
gives the float build's attitude, status and state bit for bit.

Each case of the README's list is a sample of that kind given to both
builds (pyfusion._fusion and pyfusion._fusion_fx, the FusionFixed build)
from the same state: a chain of such samples after the samples that set the
attitude (which run in float too), so the states agree before every one.
After each sample the status, the state's quaternion (quat_state) and every
byte of the mode's state (FusionCore.state_bytes) must be equal; the robust
mode's reported attitude is each build's own read-out of that state
(pf_robust_quat_out, pf_robust_fx_quat_out). A control shows the check can
fail: samples inside the envelope do differ in the last bits.

Below 2^-15 s (dt / 2), every sample is outside the envelope: a long run at
dt = 1e-6 s is the float build's, bit for bit, in both modes. The robust
step's learned state outside a format (a bias, a correction rate, a gain, the
modelled rate, the field's age times the rate) is written into both builds'
state bytes, and the next sample is the float build's too.
"""
import math

import numpy as np
import pytest

import reference as ref
from pyfusion import _fusion, _fusion_fx

NAN, INF = float("nan"), float("inf")
PAPER, ROBUST = _fusion.MODE_PAPER, _fusion.MODE_ROBUST
G = 9.80665
DIP = math.radians(57.5)
# the fixed build's read-out of a state against the float build's: its Q30
# rounding (tests/test_sensor_delay.py holds the read-out to float64)
READ_OUT_RAD = 1e-6
A0 = np.array([0.3, -0.2, 9.8], np.float32)
M0 = np.array([1.0, 29.0, -45.0], np.float32)
W0 = np.array([0.01, -0.02, 0.03], np.float32)


def pair(mode, dt=0.005, **robust):
    return (_fusion.FusionCore(dt, 0.01, NAN, mode=mode, **robust),
            _fusion_fx.FusionCore(dt, 0.01, NAN, mode=mode, **robust))


def bits(q):
    return np.asarray(q, np.float32).view(np.uint32).tolist()


def step(core, g, a, m):
    g, a = np.asarray(g, np.float32), np.asarray(a, np.float32)
    if m is None:
        return core.update_imu(*g, *a)
    return core.update(*g, *a, *np.asarray(m, np.float32))


def vertical_field(core):
    """A field along the earth's vertical as the robust filter sees it after
    this step's gyro increment (W0 through the gyro model, with the
    correction rate the last step left), with a horizontal part of 2^-11 of
    it."""
    from scipy.spatial.transform import Rotation
    rs = core.robust_state
    vec = lambda d: np.array([d["x"], d["y"], d["z"]], float)  # noqa: E731
    w = (W0.astype(float) - vec(rs["bias"])) * (1.0 - rs["scale"]) + vec(rs["corr"])
    q = ref.qmul(np.array(core.quat_state(), float), np.array([1.0, *(w * core.half_dt_s)]))
    q /= np.linalg.norm(q)
    r = Rotation.from_quat([q[1], q[2], q[3], q[0]]).inv()  # earth to body
    return r.apply([2.0**-11, 0.0, -1.0]) * 50.0


def same_step(fl, fx, g, a, m, what):
    if isinstance(m, str):
        m = vertical_field(fl)
    sa, sb = step(fl, g, a, m), step(fx, g, a, m)
    assert sa == sb, f"{what}: status float {sa}, fixed {sb}"
    assert bits(fl.quat_state()) == bits(fx.quat_state()), f"{what}: attitude differs"
    assert fl.state_bytes() == fx.state_bytes(), f"{what}: state differs"
    return sa


# the README's list, both modes: (what, gyr, acc, mag or None for a 6-axis step)
BOTH = [
    ("gyro NaN", [NAN, 0, 0], A0, M0),
    ("gyro Inf", [0, -INF, 0], A0, None),
    ("acceleration NaN", W0, [NAN, 0, 9.8], M0),
    ("acceleration Inf, 6-axis", W0, [0, INF, 9.8], None),
    ("acceleration zero", W0, [0, 0, 0], M0),
    ("acceleration zero, 6-axis", W0, [0, 0, 0], None),
    ("field NaN", W0, A0, [NAN, 1, 1]),
    ("field Inf", W0, A0, [1, 1, -INF]),
    ("field zero", W0, A0, [0, 0, 0]),
    ("a rate of 64 rad/s", [64.0, 0, 0], A0, M0),
    ("a rate of 70 rad/s, 6-axis", [0, 0, -70.0], A0, None),
]
ROBUST_ONLY = [
    ("an acceleration component of 40 |g|", W0, [40 * G, 0, 1.0], M0),
    ("an acceleration component of -33 |g|, 6-axis", W0, [0.1, -33 * G, 0], None),
    ("|a| of 2^-11 |g|", W0, A0 * 2.0**-11, M0),
    ("a horizontal field of 2^-11 of the field", W0, A0, "vertical"),
    ("a field component of 2^42", W0, A0, M0 * 2.0**37),
    ("a field component below 2^-40", W0, A0, M0 * 2.0**-47),
]
PAPER_ONLY = [
    ("an acceleration component of 2^60", W0, A0 * 2.0**57, M0),
    ("an acceleration component below 2^-40, 6-axis", W0, A0 * 2.0**-44, None),
    ("a field component of 2^61", W0, A0, M0 * 2.0**56),
    ("a field component below 2^-40", W0, A0, M0 * 2.0**-46),
]


@pytest.mark.parametrize("start", ["9-axis", "6-axis then 9-axis"])
@pytest.mark.parametrize("mode", [PAPER, ROBUST], ids=["paper", "robust"])
def test_out_of_envelope_samples_are_the_float_build(mode, start):
    fl, fx = pair(mode)
    # the samples that set the attitude
    if start == "6-axis then 9-axis":
        assert same_step(fl, fx, W0, A0, None, "first sample, 6-axis") == 0
    assert same_step(fl, fx, W0, A0, M0, "first 9-axis sample") == 0
    cases = BOTH + (ROBUST_ONLY if mode == ROBUST else PAPER_ONLY)
    # each kind after each other kind: the state before every sample is the
    # one the float build has
    for k in range(2):
        for what, g, a, m in cases[k:] + cases[:k]:
            same_step(fl, fx, g, a, m, what)


@pytest.mark.parametrize("mode", [PAPER, ROBUST], ids=["paper", "robust"])
def test_control_inside_the_envelope_differs(mode):
    """The same comparison fails for ordinary samples: the check can fail."""
    fl, fx = pair(mode)
    same_step(fl, fx, W0, A0, M0, "first")
    rng = np.random.default_rng(1)
    differ = 0
    for _ in range(50):
        g = W0 + rng.normal(0, 0.2, 3).astype(np.float32)
        a = A0 + rng.normal(0, 0.5, 3).astype(np.float32)
        step(fl, g, a, M0)
        step(fx, g, a, M0)
        differ += bits(fl.quat_state()) != bits(fx.quat_state())
    assert differ > 10


def test_large_increment_is_outside():
    """|w_i| dt / 2 >= 0.5 below 64 rad/s: 25 rad/s and more at dt = 40 ms
    (the robust mode's increment adds its correction rate and removes its
    bias, a few mrad/s here: 25.1 rad/s and more)."""
    for mode in (PAPER, ROBUST):
        fl, fx = pair(mode, dt=0.04)
        same_step(fl, fx, W0, A0, M0, "first")
        for g in ([25.1, 0, 0], [0, -25.1, 1.0], [0, 0, 40.0]):
            same_step(fl, fx, g, A0, M0, f"{g} rad/s at 40 ms")
            same_step(fl, fx, g, A0, None, f"{g} rad/s at 40 ms, 6-axis")


def past_start(fl, fx, t_s=3.0):
    """fl run on W0, A0, M0 for t_s, beyond the robust tilt loop's start-up
    (its 1 / t speed-up, whose correction rates would take from a rate's
    increment), and its state copied into fx."""
    dt = fl.half_dt_s * 2.0
    for _ in range(int(t_s / dt) + 1):
        step(fl, W0, A0, M0)
    fx.set_state_bytes(fl.state_bytes())


def test_2000_deg_s_beyond_28_ms_is_outside():
    """The README's example of the bound: 2000 deg/s (34.9 rad/s, the
    MPU6050's full scale) on an axis from dt = 28.65 ms on; at 28.7 ms
    (|w_i| dt / 2 = 0.501) both modes run the float step, and the control
    at 28.0 ms (0.489) runs integers and differs from the float build. Both
    from a state past the robust mode's start-up (past_start)."""
    w = math.radians(2000.0)
    for mode in (PAPER, ROBUST):
        fl, fx = pair(mode, dt=0.0287)
        past_start(fl, fx)
        for k in range(20):
            g = [w, 0.0, 0.0] if k % 2 else [0.0, -w, 0.0]
            same_step(fl, fx, g, A0, M0 if k % 3 else None, f"2000 deg/s at 28.7 ms, step {k}")
        fl, fx = pair(mode, dt=0.028)
        past_start(fl, fx)
        differ = 0
        for k in range(20):
            g = [w, 0.0, 0.0] if k % 2 else [0.0, -w, 0.0]
            step(fl, g, A0, M0)
            step(fx, g, A0, M0)
            differ += bits(fl.quat_state()) != bits(fx.quat_state())
        assert differ > 0, mode


def test_gain_of_64_per_s_is_outside():
    """Robust: an inclination gain k_acc = 10 / (9 tau_acc) of 64/s and more
    (tau_acc_s = 0.01 s: 111/s) puts every sample outside."""
    fl, fx = pair(ROBUST, tau_acc_s=0.01)
    rng = np.random.default_rng(2)
    for k in range(400):
        g = W0 + rng.normal(0, 0.1, 3).astype(np.float32)
        a = A0 + rng.normal(0, 0.3, 3).astype(np.float32)
        same_step(fl, fx, g, a, M0 if k % 2 else None, f"sample {k}")


def test_fast_heading_loop_is_outside():
    """Robust: a heading gain k_mag = 1 / tau_mag of 6/s and more (tau_mag_s
    = 0.1 s: 10/s; sped up to 80/s by the rate) puts every sample with a
    field outside, so that no gain a tick sets leaves the Q24 format; 0.2 s
    runs integers."""
    for tau, outside in ((0.1, True), (0.2, False)):
        fl, fx = pair(ROBUST, tau_mag_s=tau)
        rng = np.random.default_rng(4)
        differ = 0
        for k in range(400):
            g = W0 + rng.normal(0, 0.3, 3).astype(np.float32)
            a = A0 + rng.normal(0, 0.3, 3).astype(np.float32)
            m = M0 if (outside or k % 2) else None
            if outside:
                same_step(fl, fx, g, a, m, f"tau_mag {tau}: sample {k}")
            else:
                step(fl, g, a, m)
                step(fx, g, a, m)
                differ += bits(fl.quat_state()) != bits(fx.quat_state())
        assert outside or differ > 100, differ


def test_fixed_heading_gain_at_1_khz_after_the_fast_start():
    """At 1 kHz the fast start's heading gain 1 / t (t the time since the
    start) would be 125/s at the first tick; both builds cap it at 48/s, and
    the fixed build's integer step corrects the heading with it (its
    correction rate is the float build's)."""
    fl, fx = pair(ROBUST, dt=0.001)
    g, a, m = rotating(200, 0.001)
    for k in range(200):
        step(fl, g[k], a[k], m[k])
        step(fx, g[k], a[k], m[k])
        if k == 8:
            assert fl.robust_state["k_head"] == pytest.approx(48.0)
            assert fx.robust_state["k_head"] == pytest.approx(48.0)
    cf, cx = fl.robust_state["corr"], fx.robust_state["corr"]
    assert abs(cf["z"]) > 1e-3  # a heading correction is running
    for ax in "xyz":
        assert abs(cf[ax] - cx[ax]) < 1e-4 + 1e-3 * abs(cf[ax]), (ax, cf, cx)


def rotating(n, dt, seed=3):
    """n samples of a body turning at a constant rate (gyro, gravity and a
    dipping field rotated into the body frame, with noise), float32."""
    from scipy.spatial.transform import Rotation
    rng = np.random.default_rng(seed)
    w = np.array([0.4, -0.3, 0.6])
    rot = Rotation.from_rotvec(np.outer(np.arange(n) * dt, w))  # body to earth
    g_e = np.array([0.0, 0.0, G])
    h_e = 50.0 * np.array([0.0, math.cos(DIP), -math.sin(DIP)])
    acc = rot.inv().apply(g_e) + rng.normal(0, 0.05, (n, 3))
    mag = rot.inv().apply(h_e) + rng.normal(0, 0.5, (n, 3))
    gyr = w + rng.normal(0, 0.01, (n, 3))
    return tuple(np.ascontiguousarray(x, np.float32) for x in (gyr, acc, mag))


def batch(core, g, a, m):
    n = len(g)
    q = np.empty((n, 4), np.float32)
    st = np.empty(n, np.int8)
    core.update_batch(g, a, m, (np.arange(n) % 4 != 3).astype(np.uint8), q, st)
    return q, st


@pytest.mark.parametrize("dt", [1e-6, 2.0**-14 * 0.99, 2.0**18 * 1.01], ids=["1us", "below 2^-14", "above 2^18"])
@pytest.mark.parametrize("mode", [PAPER, ROBUST], ids=["paper", "robust"])
def test_dt_outside_the_envelope_is_the_float_build(mode, dt):
    """dt / 2 outside [2^-15, 2^17) s: every sample runs the float step, the
    whole run is the float build's (200,000 samples at 1 us: the fixed
    build used to end 0.2 deg from the float one in the paper mode). The
    robust mode's reported attitude is the fixed build's own read-out of
    that state (pf_robust_fx_quat_out, integers inside its envelope):
    within its rounding of the float read-out."""
    n = 200_000 if dt < 1e-3 else 2_000
    g, a, m = rotating(n, dt if dt < 1.0 else 1e-3)
    fl, fx = pair(mode, dt=dt)
    qa, sa = batch(fl, g, a, m)
    qb, sb = batch(fx, g, a, m)
    assert np.array_equal(sa, sb)
    assert fl.state_bytes() == fx.state_bytes()
    if mode == PAPER:
        assert np.array_equal(qa.view(np.uint32), qb.view(np.uint32))
    else:
        assert np.max(ref.quat_angle(qa.astype(float), qb.astype(float))) < READ_OUT_RAD


@pytest.mark.parametrize("mode", [PAPER, ROBUST], ids=["paper", "robust"])
def test_dt_inside_the_envelope_runs_integers(mode):
    """The control: at dt / 2 = 2^-15 s the integer step runs, and the
    outputs differ (two roundings of each step, the differences carried on
    by the state)."""
    g, a, m = rotating(20_000, 2.0**-14)
    fl, fx = pair(mode, dt=2.0**-14)
    qa, _ = batch(fl, g, a, m)
    qb, _ = batch(fx, g, a, m)
    assert not np.array_equal(qa.view(np.uint32), qb.view(np.uint32))


# ---- the robust step's learned state outside its formats ----------------------

def state_offsets(core):
    """Byte offset in core.state_bytes() of each float of the robust state up
    to its flags (the mode word, the coefficients, then the state's floats in
    header order: a vector 12 bytes, a quaternion 16), checked against the
    robust_state dict so a layout this reading does not know fails here."""
    raw = core.state_bytes()
    off, pos = {}, 4 + _fusion.ROBUST_COEF_SIZE
    for name, v in core.robust_state.items():
        if name == "flags":
            break
        n = len(v) if isinstance(v, dict) else 1
        off[name] = pos
        got = np.frombuffer(raw[pos:pos + 4 * n], np.float32)
        want = np.float32([v[k] for k in ("wxyz"[:n] if n == 4 else "xyz")] if n > 1 else [v])
        assert np.array_equal(got.view(np.uint32), want.view(np.uint32)), name
        pos += 4 * n
    return off


def poke(core, off, *values):
    """The state with the floats at byte offset off replaced by values."""
    raw = bytearray(core.state_bytes())
    raw[off:off + 4 * len(values)] = np.float32(values).tobytes()
    core.set_state_bytes(bytes(raw))


# (what, the state's field, the index of the float in it, the values written
# there, gyro, field or None): each leaves the integer step's format
# (docs/design.md, pf_robust_fx.c's header)
LEARNED = [
    ("a bias of 64 rad/s", "bias", 0, (64.0,), W0, M0),
    ("a correction rate of -64 rad/s", "corr", 1, (-64.0,), W0, None),
    ("an inclination gain of 70/s", "k_acc_w", 0, (70.0,), W0, M0),
    # (63 + 63) rad/s through a scale of -5 %: a modelled rate of 132 rad/s
    ("a modelled rate of 132 rad/s", "bias", 0, (-63.0,), [63.0, 0.0, 0.0], M0),
    ("a field age times the rate of 0.3 rad", "mag_delay", 0, (0.05,), [6.0, 0.0, 0.0], M0),
]


def test_learned_state_outside_a_format_is_the_float_build():
    """README: the robust step takes the float step when its learned state
    leaves a format. Each case writes such a state into both builds (the
    same bytes) and gives both an ordinary sample: status, attitude and
    state must agree bit for bit; a control state inside the formats
    differs."""
    for what, field, i, values, g, m in LEARNED + [("control: a bias of 1 rad/s", "bias", 0,
                                                    (1.0,), W0, M0)]:
        fl, fx = pair(ROBUST)
        same_step(fl, fx, W0, A0, M0, "first")
        for _ in range(20):
            step(fl, W0, A0, M0)
        fx.set_state_bytes(fl.state_bytes())
        off = state_offsets(fl)
        poke(fl, off[field] + 4 * i, *values)
        poke(fx, off[field] + 4 * i, *values)
        if what.startswith("a modelled rate"):
            poke(fl, off["scale"], -0.05)
            poke(fx, off["scale"], -0.05)
        if what.startswith("control"):
            differ = 0
            for _ in range(10):
                step(fl, W0, A0, M0)
                step(fx, W0, A0, M0)
                differ += bits(fl.quat_state()) != bits(fx.quat_state())
            assert differ > 0, what
        else:
            same_step(fl, fx, g, A0, m, what)
