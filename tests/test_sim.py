"""The simulator against physics and against its configuration.

Noise statistics are checked with an overlapping Allan deviation written
here from its definition (IEEE Std 952), against the analytic Allan variance
of the configured model: white rate noise N^2 / tau, plus the first-order
Gauss-Markov term, plus the quantisation of the rate to LSB (white, variance
LSB^2 / 12 per sample). Records are seeded, so each figure is deterministic;
the 10 % tolerance is about 4 standard deviations of the estimator at the
longest tau used (about 400 independent intervals, three axes pooled).
"""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pyfusion import sensors, sim

D2R = math.pi / 180


def adev(rate, fs, m):
    """Overlapping Allan deviation of a rate record at tau = m / fs."""
    theta = np.concatenate([np.zeros((1,) + rate.shape[1:]), np.cumsum(rate, axis=0)]) / fs
    tau = m / fs
    d = theta[2 * m:] - 2 * theta[m:-m] + theta[:-2 * m]
    return np.sqrt(np.mean(d ** 2, axis=0) / (2 * tau ** 2))


def gm_avar(tau, sigma, T):
    """Allan variance of a first-order Gauss-Markov process (variance sigma^2,
    correlation time T): q^2 T^2 / tau [1 - T / (2 tau) (3 - 4 e^-x + e^-2x)],
    q^2 = 2 sigma^2 / T, x = tau / T."""
    x = tau / T
    return 2 * sigma ** 2 * T / tau * (1 - (3 - 4 * np.exp(-x) + np.exp(-2 * x)) / (2 * x))


def test_gm_peak_is_the_bias_instability():
    # the sim's sigma makes the GM Allan deviation peak at 0.664 B; find the peak here
    b = 4.5 / 3600 * D2R
    sig = sim.gm_sigma_from_bias_instability(b, 50.0)
    taus = np.geomspace(1, 1000, 4000)
    peak = np.sqrt(gm_avar(taus, sig, 50.0)).max()
    assert peak == pytest.approx(b * math.sqrt(2 * math.log(2) / math.pi), rel=1e-4)
    assert taus[np.argmax(gm_avar(taus, sig, 50.0))] == pytest.approx(1.89 * 50, rel=0.01)


@pytest.fixture(scope="module")
def long_static_gyro():
    fs, T = 10.0, 50.0
    cfg = sim.Mpu6050Config.ideal(gyro_noise_dps_rthz=0.005, gyro_bias_instability_dph=4.5,
                                  gyro_bias_corr_s=T, gyro_turn_on_bias_dps=2.0)
    rec = sim.simulate(sim.static(40000.0, fs), cfg, sim.Hmc5883lConfig.ideal(rate_hz=0.75),
                       seed=11)
    gyr = sensors.mpu6050_parse(rec.imu_bytes, cfg.gyro_fs, cfg.accel_fs).gyr_rad_s
    return gyr.astype(np.float64), fs, T, cfg


def test_gyro_noise_density_and_bias_instability(long_static_gyro):
    gyr, fs, T, cfg = long_static_gyro
    n_w = cfg.gyro_noise_dps_rthz * D2R
    lsb = D2R / sensors.MPU6050_GYRO_LSB_PER_DPS[cfg.gyro_fs]
    sig = cfg.gyro_bias_instability_dph / 3600 * D2R * math.sqrt(2 * math.log(2) / math.pi) \
        / math.sqrt(np.max(gm_avar(np.geomspace(0.5 * T, 5 * T, 2000), 1.0, T)))

    def model(tau, with_gm=True):
        white = (n_w ** 2 + lsb ** 2 / (12 * fs)) / tau
        return math.sqrt(white + (gm_avar(tau, sig, T) if with_gm else 0.0))

    gyr = gyr - gyr.mean(axis=0)  # the turn-on bias does not change the Allan deviation
    for tau in (1.0, 1.89 * T):
        m = int(round(tau * fs))
        got = adev(gyr, fs, m)
        want = model(m / fs)
        np.testing.assert_allclose(got, want, rtol=0.10, err_msg=f"tau = {tau}")
    # the bias instability is visible: without it the model misses by far more than 10 %
    m = int(round(1.89 * T * fs))
    assert np.mean(adev(gyr, fs, m)) > 1.3 * model(m / fs, with_gm=False)
    # and the noise density read the usual way (sigma(tau) sqrt(tau) at short tau)
    assert np.mean(adev(gyr, fs, 10)) * 1.0 == pytest.approx(n_w, rel=0.10)


def test_accel_noise_density():
    fs = 200.0
    cfg = sim.Mpu6050Config.ideal(acc_noise_ug_rthz=400.0, accel_fs=0)
    rec = sim.simulate(sim.static(200.0, fs), cfg, sim.Hmc5883lConfig.ideal(), seed=3)
    acc = sensors.mpu6050_parse(rec.imu_bytes, cfg.gyro_fs, cfg.accel_fs).acc_m_s2
    acc = acc.astype(np.float64)
    acc -= acc.mean(axis=0)
    lsb = 9.80665 / 16384
    want = math.sqrt((400e-6 * 9.80665) ** 2 + lsb ** 2 / (12 * fs))
    for m in (20, 200):
        np.testing.assert_allclose(adev(acc, fs, m) * math.sqrt(m / fs), want, rtol=0.10)


def test_gyro_matches_the_attitude_exactly():
    # the true rates are the rotation vectors between consecutive true attitudes
    tr = sim.rotation(20.0, 200.0, peak_rate_dps=200.0)
    r = Rotation.from_quat(tr.quat[:, [1, 2, 3, 0]])
    w = (r[:-1].inv() * r[1:]).as_rotvec() * tr.rate_hz
    np.testing.assert_allclose(w, tr.gyr_rad_s[1:], atol=1e-9)
    # and an ideal sensor reports them to half an LSB (+ float32 rounding of a
    # value below 4 rad/s: 3 roundings of at most 2.4e-7 each)
    cfg = sim.Mpu6050Config.ideal(gyro_fs=1)
    rec = sim.simulate(tr, cfg, sim.Hmc5883lConfig.ideal(), seed=0)
    g = sensors.mpu6050_parse(rec.imu_bytes, 1, cfg.accel_fs).gyr_rad_s
    assert np.abs(g - tr.gyr_rad_s).max() <= 0.5 * D2R / 65.5 + 1e-6


def test_specific_force_and_field_follow_the_attitude():
    tr = sim.concat(sim.static(0.5, 100.0), sim.rotation(5.0, 100.0, 90.0),
                    sim.translation(3.0, 100.0, peak_acc_g=3.0))
    rec = sim.simulate(tr, sim.Mpu6050Config.ideal(accel_fs=3), sim.Hmc5883lConfig.ideal(),
                       seed=0)
    r = Rotation.from_quat(tr.quat[:, [1, 2, 3, 0]])
    f = r.inv().apply(tr.acc_lin_m_s2 + [0, 0, 9.80665])
    acc = sensors.mpu6050_parse(rec.imu_bytes, 0, 3).acc_m_s2
    assert np.abs(acc - f).max() <= 0.5 * 9.80665 / 2048 * (1 + 1e-5)
    # field at the magnetometer's own sample times, from the exact attitude there
    rm = Rotation.from_quat(tr.quat_at(rec.t_mag_s)[:, [1, 2, 3, 0]])
    h = rm.inv().apply(sim.SHIJIAZHUANG.vector_ut)
    m = sensors.hmc5883l_parse(sim.encode_hmc5883l(rec.mag_raw), 1).mag_ut
    assert np.abs(m - h).max() <= 0.5 * 100 / 1090 + 1e-5


def test_quat_at_is_exact_between_samples():
    tr = sim.rotation(2.0, 50.0, 120.0)
    t = 0.7 + 0.013  # inside interval k = 36
    k = 36
    q = tr.quat_at(np.array([t]))[0]
    r = Rotation.from_quat(tr.quat[k - 1, [1, 2, 3, 0]]) * \
        Rotation.from_rotvec(tr.gyr_rad_s[k] * (t - (k - 1) / 50.0))
    assert abs(abs(np.dot(q, np.roll(r.as_quat(), 1))) - 1) < 1e-12


def test_magnetometer_rate_and_overflow():
    tr = sim.static(10.0, 200.0)
    rec = sim.simulate(tr, mag=sim.Hmc5883lConfig(rate_hz=75.0, clock_err=0.004), seed=2)
    assert rec.mag_new.sum() == pytest.approx(10.0 * 75.0 * 1.004, abs=1.5)
    assert len(rec.t_mag_s) == rec.mag_new.sum()
    # gain 0 (1370 LSB/Ga: the -2048..2047 output ends at 149 uT) with 120 uT of
    # hard iron on z (-45.7 - 120 uT = -2270 LSB): z overflows -> -4096
    rec = sim.simulate(tr, mag=sim.Hmc5883lConfig(gain=0, hard_iron_ut=(0, 0, -120.0)), seed=2)
    s = sensors.hmc5883l_parse(rec.mag_bytes[rec.mag_new], 0)
    assert np.all(s.status == sensors.SensorStatus.E_MAG_OVERFLOW)
    assert np.all(s.raw[:, 2] == -4096)


def test_hard_soft_iron_and_motor_interference():
    tr = sim.static(4.0, 100.0)
    soft = np.array([[1.05, 0.03, 0.0], [0.03, 0.97, 0.0], [0.0, 0.0, 1.0]])
    cur = lambda t: np.where(t > 2.0, 10.0, 0.0)  # noqa: E731, a 10 A step at 2 s
    cfg = sim.Hmc5883lConfig.ideal(hard_iron_ut=(5.0, -3.0, 2.0), soft_iron=soft,
                                   motor_ut_per_a=(0.5, 0.0, -0.2), motor_current_a=cur)
    rec = sim.simulate(tr, mag=cfg, seed=0)
    m = sensors.hmc5883l_parse(sim.encode_hmc5883l(rec.mag_raw), 1).mag_ut
    want = soft @ sim.SHIJIAZHUANG.vector_ut + [5.0, -3.0, 2.0]
    on = rec.t_mag_s > 2.0
    tol = 0.5 * 100 / 1090 + 1e-5
    assert np.abs(m[~on] - want).max() <= tol
    assert np.abs(m[on] - want - [5.0, 0.0, -2.0]).max() <= tol


def test_saturation_in_fast_rotation():
    tr = sim.rotation(3.0, 200.0, peak_rate_dps=800.0)  # beyond +-500 deg/s
    rec = sim.simulate(tr, seed=0)
    s = sensors.mpu6050_parse(rec.imu_bytes, rec.imu.gyro_fs, rec.imu.accel_fs)
    assert np.any(s.saturated & 0x38)
    assert np.all(np.abs(s.raw[:, 4:]) <= 32767)
    assert np.all((s.status != 0) == (s.saturated != 0))


def test_seeded_and_reproducible():
    tr = sim.vibration(1.0, 200.0)
    a = sim.simulate(tr, seed=7)
    b = sim.simulate(tr, seed=7)
    c = sim.simulate(tr, seed=8)
    assert np.array_equal(a.imu_bytes, b.imu_bytes) and np.array_equal(a.mag_bytes, b.mag_bytes)
    assert not np.array_equal(a.imu_bytes, c.imu_bytes)


def test_sphere_poses_cover_the_sphere():
    tr = sim.sphere_poses(50.0, n_poses=26)
    up = Rotation.from_quat(tr.quat[:, [1, 2, 3, 0]]).inv().apply([0, 0, 1])
    # every direction of a fine test grid is within 35 deg of some pose's up axis
    g = Rotation.random(500, random_state=1).apply([0, 0, 1])
    assert np.max(np.degrees(np.arccos(np.clip(g @ up.T, -1, 1)).min(axis=1))) < 35.0
    assert np.abs(np.linalg.norm(tr.quat, axis=1) - 1).max() < 1e-12


# ---- the generators for tests and benchmarks -------------------------------------

def test_random_rotation_is_exact_and_seeded():
    """Each sample's attitude is the previous one times exp(gyr dt): the rate
    the gyro reads is the rate that turned the body. Constant over segments,
    at rest on sample 0, rms rate as asked, the same for the same seed."""
    tr = sim.random_rotation(30_000, 500.0, rms_rate_rad_s=1.5, seg=100, seed=4)
    q, w = tr.quat, tr.gyr_rad_s
    step = sim.quat_mul(q[:-1], sim.quat_exp(w[1:] * tr.dt_s))
    assert np.abs(np.abs(np.sum(step * q[1:], axis=1)) - 1).max() < 1e-12
    assert np.array_equal(w[0], np.zeros(3)) and np.abs(q[0] - tr.q_start).max() < 1e-15
    assert np.abs(np.linalg.norm(q, axis=1) - 1).max() < 1e-12
    seg = w[1:-99].reshape(-1, 100, 3)  # samples 1..100, 101..200, ... (the last one short)
    assert np.all(seg == seg[:, :1])
    rms = np.sqrt(np.mean(np.sum(seg[:, 0] ** 2, axis=1)))
    assert abs(rms / 1.5 - 1) < 0.15  # 299 segments: a few % of statistical spread
    again = sim.random_rotation(30_000, 500.0, rms_rate_rad_s=1.5, seg=100, seed=4)
    assert np.array_equal(again.quat, q)
    assert not np.array_equal(sim.random_rotation(100, 500.0, seed=5).quat, q[:100])


def test_ideal_sensors_read_the_truth():
    """Exact sensors: the accelerometer and the magnetometer rotated back to
    the earth frame give g up and the field; the gyro reads the body rate
    plus the bias asked for; an earth-frame field adds in the earth frame, a
    body-frame one in the body frame; the noise has the asked deviation."""
    tr = sim.concat(sim.static(1.0, 100.0), sim.rotation(10.0, 100.0, peak_rate_dps=200.0),
                    sim.translation(3.0, 100.0, peak_acc_g=2.0))
    ext = np.tile([3.0, -2.0, 1.0], (tr.n, 1))
    g, a, m = sim.ideal_sensors(tr, gyr_bias=(0.1, -0.2, 0.3), mag_extra_earth=ext,
                                mag_extra_body=(0.5, 0.0, 0.0))
    assert np.abs(g - tr.gyr_rad_s - [0.1, -0.2, 0.3]).max() < 1e-15
    up = sim.quat_rotate(tr.quat, a)
    assert np.abs(up - tr.acc_lin_m_s2 - [0.0, 0.0, sim.G_M_S2]).max() < 1e-12
    h = sim.quat_rotate(tr.quat, m - [0.5, 0.0, 0.0])
    assert np.abs(h - sim.SHIJIAZHUANG.vector_ut - ext).max() < 1e-11
    n0 = sim.ideal_sensors(tr, seed=3)
    n1 = sim.ideal_sensors(tr, gyr_noise=0.01, acc_noise=0.1, mag_noise=0.5, seed=3)
    for x0, x1, sd in zip(n0, n1, (0.01, 0.1, 0.5)):
        assert abs(np.std(x1 - x0) / sd - 1) < 0.03  # 4200 samples x 3 axes


def test_magnet_pass_and_push_stop():
    """A magnet's field peaks at t_mid along its direction and falls as a
    Gaussian of the time; a push-stop leaves the body at rest again after
    each push (its linear acceleration integrates to zero velocity) with
    the attitude unchanged."""
    tr = sim.static(10.0, 200.0)
    f = sim.magnet_pass(tr, 40.0, 5.0, 0.5, direction=(0.0, 3.0, 4.0))
    assert np.allclose(f[1000], [0.0, 24.0, 32.0]) and np.argmax(np.linalg.norm(f, axis=1)) == 1000
    assert math.isclose(np.linalg.norm(f[1100]), 40.0 * math.exp(-0.5), rel_tol=1e-12)
    q0 = sim.quat_from_euler_deg(10, 20, 30)
    ps = sim.push_stop(200.0, q0, n_push=3, duration_s=10.0)
    v = np.cumsum(ps.acc_lin_m_s2, axis=0) / 200.0
    assert np.abs(v[-1]).max() < 1e-9 and np.abs(v).max() > 0.5
    assert np.abs(np.linalg.norm(ps.acc_lin_m_s2, axis=1)).max() <= 5.0 * sim.G_M_S2 + 1e-9
    assert np.abs(ps.acc_lin_m_s2[:, 2]).max() == 0.0  # horizontal by default
    assert np.array_equal(ps.quat, np.tile(ps.q_start, (ps.n, 1))) and np.allclose(ps.q_start, q0, atol=1e-15)


def test_calibration_sets():
    """The accelerometer counts, corrected with the true eq. (3) parameters,
    have unit length up to the noise (1.6 mg rms), the drawn errors within
    the data sheet's limits; the magnetometer counts are the soft- and
    hard-iron map of the earth field to a count; the gyro counts average to
    the bias."""
    raw, o, g = sim.acc_rest_counts(3, n=4000)
    r = np.linalg.norm((raw + o) * g, axis=1)
    assert abs(np.std(r) / sim.ACC_CAL_NOISE_G - 1) < 0.1
    assert abs(np.mean(r) - 1) < 1e-4
    assert np.all(np.abs(o / sim.ACC_CAL_LSB_PER_G) <= [0.05, 0.05, 0.08])
    assert np.all(np.abs(1 / (g * sim.ACC_CAL_LSB_PER_G) - 1) <= 0.03)
    poses = np.repeat(np.eye(3), 10, axis=0)
    assert np.allclose(sim.acc_rest_counts(3, directions=poses)[0].shape, (30, 3))
    s = sim.soft_iron_matrix(0.05)
    assert np.array_equal(s, s.T) and np.allclose(np.diag(s), [1.02, 0.97, 1.01])
    q = sim.random_quat(500, np.random.default_rng(1))
    m = sim.mag_rest_counts(q, s)
    body = np.linalg.solve(s, (m - sim.MAG_CAL_HARD_IRON_LSB).T).T
    h = sim.quat_rotate(q, body) / sim.MAG_CAL_LSB_PER_GAUSS * 100.0
    assert np.abs(h - sim.SHIJIAZHUANG.vector_ut).max() < 0.1  # half a count, through S^-1
    noisy = sim.mag_rest_counts(q, s, rng=np.random.default_rng(2))
    assert abs(np.std(noisy - m) / sim.MAG_CAL_NOISE_LSB - 1) < 0.1
    for fs, sel in ((250, 0), (2000, 3)):
        gr = sim.gyro_rest_counts(5, n=20000, full_scale_dps=fs)
        lsb = sensors.MPU6050_GYRO_LSB_PER_DPS[sel]
        assert gr.dtype == np.int16
        assert np.abs(gr.mean(axis=0) / lsb - [3.1, -12.5, 0.7]).max() < 0.005


def test_handheld_poses_hold_still_and_move_by_hand():
    """The hand-held calibration session: every hold is exactly static (zero
    rate, zero linear acceleration) at a pose of its own, the motions between
    them rotate at hand-like rates and accelerate the sensor, and the poses'
    up directions spread over the sphere."""
    tr, poses = sim.handheld_poses(200.0, n_poses=14, seed=3)
    assert len(poses) == 14
    ups = []
    for p in poses:
        assert np.all(tr.gyr_rad_s[p.start + 1:p.stop] == 0.0)
        assert np.all(tr.acc_lin_m_s2[p] == 0.0)
        assert np.ptp(tr.quat[p], axis=0).max() == 0.0
        ups.append(sim.quat_rotate(sim.quat_conj(tr.quat[p.start]), [0.0, 0.0, 1.0]))
    holds = [(p.stop - p.start) / 200.0 for p in poses[1:]]
    assert min(holds) >= 3.0 - 0.005 and max(holds) <= 5.0 + 0.005
    for a, b in zip(poses[:-1], poses[1:]):
        w = np.degrees(np.linalg.norm(tr.gyr_rad_s[a.stop:b.start], axis=1))
        assert 20.0 < w.max() < 600.0
        assert np.linalg.norm(tr.acc_lin_m_s2[a.stop:b.start], axis=1).max() > 0.1
    # up directions: the covariance has no small axis (not a plane or a cap)
    ev = np.linalg.eigvalsh(np.cov(np.array(ups).T, bias=True))
    assert ev.min() > 0.15
    # the degenerate variant turns about one body axis only
    tr1, _ = sim.handheld_poses(200.0, n_poses=6, axes=(1.0, 0.0, 0.0), wobble_deg=0.0, seed=1)
    assert np.abs(tr1.gyr_rad_s[:, 1:]).max() < 1e-9
