"""Sensor faults the robust mode must notice and survive, in the float and
the fixed-point build (issue 17's fault list), and the per-sample outputs
of update_batch (flags, bias estimate, earth-frame linear acceleration).

Truth comes from pyfusion.sim trajectories (conftest.sensors32 reads
their exact sensors plus the errors each test adds); each test states the
physical bound it checks and the figure measured."""
import warnings

import numpy as np
import pytest

from conftest import errors_deg, sensors32
from pyfusion import Fusion, Status, _fusion, sim

FS = 200.0
DT = 1.0 / FS
Q0 = sim.quat_from_euler_deg(10.0, -20.0, 30.0)
NOISE = dict(gyr_noise=0.002, acc_noise=0.02, mag_noise=0.2)


def _run(mod, g, a, m, dt=DT, mode=_fusion.MODE_ROBUST, **tuning):
    """(q, status, flags, bias) after each sample through the batch path
    with the per-sample outputs."""
    core = mod.FusionCore(float(dt), 0.01, float("nan"), mode=mode, **tuning)
    assert core.init_status == 0
    n = len(g)
    q, st = np.zeros((n, 4), np.float32), np.zeros(n, np.int8)
    fl, b, la = np.zeros(n, np.uint32), np.zeros((n, 3), np.float32), np.zeros((n, 3), np.float32)
    core.update_batch_ex(g, a, m, np.ones(n, np.uint8), q, st, fl, b, la)
    return q.astype(np.float64), st, fl, b.astype(np.float64), la.astype(np.float64)


def test_gyro_at_its_rail_is_flagged_and_teaches_no_bias(build):
    """At rest for 60 s with a 0.5 deg/s bias (learned in the first 10 s),
    then the z axis reads its rail (2000 deg/s, the default full scale) for
    5 s:
    every one of those samples carries FLAG_GYR_SAT, no other does, and the
    bias estimate does not move from the last tick before the rail to the
    end (a learning filter would take the rail's 35 rad/s as rest or as a
    correction to integrate: the bias would jump to its 5 deg/s clip)."""
    tr = sim.static(60.0, FS, Q0)
    bias = np.radians([0.5, -0.3, 0.2])
    g, a, m = sensors32(tr, gyr_bias=bias, **NOISE)
    k0, k1 = int(10 * FS), int(15 * FS)
    g[k0:k1, 2] = np.float32(np.radians(2000.0))
    q, st, fl, b, _ = _run(build.core, g, a, m)
    sat = (fl & _fusion.FLAG_GYR_SAT) != 0
    assert sat[k0:k1].all() and not sat[:k0].any() and not sat[k1:].any()
    assert not (fl[k0:k1] & _fusion.FLAG_REST).any()
    # the last bias tick before the rail may be up to 8 samples before k0
    np.testing.assert_array_equal(b[k0:k1], np.broadcast_to(b[k0], (k1 - k0, 3)))
    # the 5 s of false rotation scrambled the attitude; once the tilt has
    # recovered the body is at rest again and the bias is re-learned
    assert np.degrees(np.abs(b[-1] - bias)).max() < 0.05, np.degrees(b[-1] - bias)


def test_gyro_range_is_a_parameter():
    """A 250 deg/s gyro: 245 deg/s (98 %) is at the rail, 240 deg/s (96 %)
    is not (the threshold is 97 %, the data sheet's sensitivity
    tolerance); the 2000 deg/s default flags neither."""
    acc, mag = [0.0, 0.0, 9.81], [0.0, 20.0, -30.0]
    for rate_dps, expect in ((245.0, True), (240.0, False)):
        f = Fusion(DT, gyr_range_rad_s=np.radians(250.0))
        f.update([0.0, 0.0, np.radians(rate_dps)], acc, mag)
        assert f.gyr_saturated is expect
        f = Fusion(DT)
        f.update([0.0, 0.0, np.radians(rate_dps)], acc, mag)
        assert not f.gyr_saturated
    with pytest.raises(ValueError):
        Fusion(DT, gyr_range_rad_s=0.0)


def test_stuck_magnetometer_is_a_magnetic_fault(build):
    """Turning at up to 40 deg/s for 120 s, the magnetometer repeats its
    sample of t = 20 s from then on. Within 2.5 s of turning (PF_MAG_STUCK_S
    2 s plus a tick) the field counts as disturbed (FLAG_MAG_DIST) and stays
    so; the heading then runs on the gyro alone for 100 s and stays within
    10 deg of truth to the end (measured 4.5: the bias about the axis that
    stays near vertical, never learned at rest here, integrates), where
    following a field that turns with the body would drag the heading
    along with every turn."""
    tr = sim.rotation(120.0, FS, peak_rate_dps=40.0, q_start=Q0)
    g, a, m = sensors32(tr, **NOISE)
    k = int(20 * FS)
    m[k:] = m[k]
    q, st, fl, b, _ = _run(build.core, g, a, m)
    dist = (fl & _fusion.FLAG_MAG_DIST) != 0
    assert dist[k + int(2.5 * FS):].all()
    e = errors_deg(q, tr)
    assert e[:, 1].max() < 10.0, e[:, 1].max()


def test_accelerometer_dropout_keeps_the_heading_on_the_magnetometer(build):
    """Level, turning about the vertical from the start for 300 s (up to 40
    deg/s) with a 0.5 deg/s gyro bias about body z (vertical, so it only
    turns the heading) that there was no rest to learn; after 5 s the
    accelerometer reads NaN.
    The steps are gyro-only for the tilt (status E_ACC), but the valid
    field still corrects the heading, about earth z through the tilt the
    gyro carries: heading within 5 deg of truth over the last 10 s (the
    first-order loop's steady lag is bias x tau_mag = 0.5 x 7 = 3.5 deg,
    measured 3.2; on the gyro alone the bias integrates to about 150 deg).
    The bias estimate does not change during the dropout (no learning from
    gyro-only steps) and no sample is taken as rest."""
    t = np.arange(int(300 * FS)) / FS
    rates = np.zeros((len(t), 3))
    rates[:, 2] = np.radians(40.0) * np.sin(2 * np.pi * 0.05 * t)
    tr = sim.Trajectory.from_body_rate(FS, rates, sim.quat_from_euler_deg(0.0, 0.0, 30.0))
    bias = np.radians([0.0, 0.0, 0.5])
    g, a, m = sensors32(tr, gyr_bias=bias, **NOISE)
    k = int(5 * FS)
    a[k:] = np.nan
    q, st, fl, b, _ = _run(build.core, g, a, m)
    assert np.all(st[k:] == Status.E_ACC)
    np.testing.assert_array_equal(b[k:], np.broadcast_to(b[k], b[k:].shape))
    e = errors_deg(q, tr)
    assert e[-int(10 * FS):, 1].max() < 5.0, e[-int(10 * FS):, 1].max()
    assert not (fl[k:] & _fusion.FLAG_REST).any()


def test_too_slow_a_rate_turns_bias_learning_off(build):
    """dt = 1 s: the supervisor's 8 s tick cannot resolve the 1.5 s rest
    test nor follow the 2 s rest low-pass. Init says so (E_SLOW) and
    learns no bias (it stays exactly zero through 200 s of a biased gyro at
    rest, where a learning filter at this rate pins it at its clip); at
    0.2 s (a 1.6 s tick, still above 0.75 s) the same; at 0.05 s init is
    OK. Fusion warns and runs."""
    for dt, status in ((1.0, Status.E_SLOW), (0.2, Status.E_SLOW), (0.05, Status.OK)):
        core = build.core.FusionCore(dt, 0.01, float("nan"), mode=_fusion.MODE_ROBUST)
        assert core.init_status == status
        assert bool(core.flags & _fusion.FLAG_NO_BIAS) is (status == Status.E_SLOW)
    core = build.core.FusionCore(1.0, 0.01, float("nan"), mode=_fusion.MODE_ROBUST)
    n = 200
    g = np.tile(np.float32(np.radians([1.0, -1.0, 0.5])), (n, 1))
    a = np.tile(np.float32([0.0, 0.0, 9.81]), (n, 1))
    m = np.tile(np.float32([0.0, 20.0, -30.0]), (n, 1))
    q, st = np.zeros((n, 4), np.float32), np.zeros(n, np.int8)
    fl, b, la = np.zeros(n, np.uint32), np.zeros((n, 3), np.float32), np.zeros((n, 3), np.float32)
    core.update_batch_ex(g, a, m, np.ones(n, np.uint8), q, st, fl, b, la)
    assert np.all(b == 0.0)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        f = Fusion(1.0)
    assert any("bias learning is off" in str(x.message) for x in w)
    assert f.update([0.0, 0.0, 0.0], [0.0, 0.0, 9.81], [0.0, 20.0, -30.0]) == Status.OK


# ---- per-sample outputs ----------------------------------------------------

def test_batch_details_are_the_per_sample_state(build):
    """update_batch_ex's attitude and statuses are update_batch's bit for
    bit, and its flags and bias are the state after each sample
    (update_batch_diag, which reads them one call at a time)."""
    tr = sim.concat(sim.static(3.0, FS, Q0), sim.rotation(10.0, FS, peak_rate_dps=60.0))
    g, a, m = sensors32(tr, gyr_bias=np.radians([0.3, 0.2, -0.1]), **NOISE)
    q, st, fl, b, _ = _run(build.core, g, a, m)
    core = build.core.FusionCore(DT, 0.01, float("nan"), mode=_fusion.MODE_ROBUST)
    n = len(g)
    q2, st2 = np.zeros((n, 4), np.float32), np.zeros(n, np.int8)
    core.update_batch(g, a, m, np.ones(n, np.uint8), q2, st2)
    np.testing.assert_array_equal(q, q2)
    np.testing.assert_array_equal(st, st2)
    core = build.core.FusionCore(DT, 0.01, float("nan"), mode=_fusion.MODE_ROBUST)
    q3, st3 = np.zeros((n, 4), np.float32), np.zeros(n, np.int8)
    b3, fl3 = np.zeros((n, 3), np.float32), np.zeros(n, np.uint32)
    core.update_batch_diag(g, a, m, np.ones(n, np.uint8), q3, st3, b3, fl3)
    np.testing.assert_array_equal(fl, fl3)
    np.testing.assert_array_equal(b, b3)


def test_linear_acceleration_in_the_earth_frame():
    """A 0.5 g back-and-forth translation at 0.5 Hz along earth x while the
    body is tilted: the earth-frame linear acceleration output follows the
    truth within 0.05 g rms (measured about 0.01: the attitude error times
    g plus the accelerometer noise), and at rest it is zero within 0.02 g.
    The rest / disturbance flags come out as bool arrays; the paper mode
    gives NaN (it keeps no |g| reference)."""
    tr = sim.concat(sim.static(5.0, FS, Q0),
                    sim.translation(20.0, FS, 0.5, 0.5, direction=(1.0, 0.0, 0.0)))
    g, a, m = sensors32(tr, **NOISE)
    f = Fusion(DT)
    q, st, d = f.update_batch(g, a, m, details=True)
    k = int(5 * FS)
    g0 = sim.G_M_S2
    err = d.lin_acc[k:] - tr.acc_lin_m_s2[k:]
    assert np.sqrt(np.mean(err ** 2)) < 0.05 * g0, np.sqrt(np.mean(err ** 2)) / g0
    assert np.abs(d.lin_acc[int(2 * FS):k]).max() < 0.02 * g0
    assert d.rest.dtype == bool and d.rest[int(3 * FS):k].all() and not d.rest[k + 200:].any()
    assert d.bias.shape == (len(g), 3) and d.mag_disturbed.dtype == bool
    q2, _, d2 = Fusion(DT, alpha=0.01).update_batch(g, a, m, details=True)
    assert np.isnan(d2.lin_acc).all()
