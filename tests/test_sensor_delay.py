"""The robust mode's read-out prediction (sensor_delay_s, pf_robust_quat_out):
the data sheet's delays it defaults to, the prediction against a float64
model of it, and against the truth of a sensor whose samples lag the motion
(the simulator's MPU6050 low-pass delay)."""
import math

import numpy as np
import pytest

from conftest import BUILDS, errors_deg, f32, run_core
from pyfusion import Fusion, _fusion, sensors, sim

DEG = math.pi / 180.0

# MPU6050 register map and product specification, register 26 (CONFIG): the
# delay column of the DLPF_CFG table, ms, accelerometer and gyro
DATASHEET_MS = {0: (0.0, 0.98), 1: (2.0, 1.9), 2: (3.0, 2.8), 3: (4.9, 4.8), 4: (8.5, 8.3),
                5: (13.8, 13.4), 6: (19.0, 18.6)}


def test_delays_are_the_data_sheet_table():
    assert sensors.MPU6050_GYRO_DELAY_S == pytest.approx(
        [DATASHEET_MS[k][1] / 1e3 for k in range(7)], rel=1e-7)
    assert sensors.MPU6050_ACCEL_DELAY_S == pytest.approx(
        [DATASHEET_MS[k][0] / 1e3 for k in range(7)], rel=1e-7)
    # the default is the gyro's at DLPF_CFG 3, the example firmware's setting
    assert _fusion.DEFAULT_PARAMS["robust"]["sensor_delay_s"] == pytest.approx(0.0048, rel=1e-7)
    assert float(np.float32(_fusion.DEFAULT_PARAMS["robust"]["sensor_delay_s"])) == \
        float(np.float32(sensors.MPU6050_GYRO_DELAY_S[3]))


def _spin(core, w, n=50):
    acc, mag = (0.0, 0.0, 9.81), (0.0, 20.0, -30.0)
    for _ in range(n):
        assert core.update(*w, *acc, *mag) == 0


@pytest.mark.parametrize("bname", sorted(BUILDS))
def test_prediction_is_the_model_rate_over_the_lead(bname):
    """quat() is quat_state() turned by the last sample's rate through the
    gyro model over sensor_delay_s - dt / 2, to float rounding; no turn at a
    delay of at most half a period."""
    mod = BUILDS[bname].core
    dt, delay = 0.005, 0.0048
    core = mod.FusionCore(dt, 0.01, float("nan"), mode=mod.MODE_ROBUST, sensor_delay_s=delay)
    assert core.robust_coef["delay_half_s"] == pytest.approx(0.5 * delay, rel=1e-6)
    w = (0.4, -0.9, 2.5)
    _spin(core, w)
    rs = core.robust_state
    b = np.array([rs["bias"][k] for k in "xyz"])
    wm = (np.array(w) - b) * (1.0 - rs["scale"])
    lead = delay - 0.5 * dt
    want = sim.quat_mul(np.array(core.quat_state()), sim.quat_exp(wm * lead))
    got = np.array(core.quat())
    assert min(np.linalg.norm(got - want), np.linalg.norm(got + want)) < 2e-7
    # the turn itself is there: |w| lead is 3e-3 rad
    assert np.linalg.norm(got - np.array(core.quat_state())) > 1e-3
    for d in (0.0, 0.5 * dt, 0.001):
        c = mod.FusionCore(dt, 0.01, float("nan"), mode=mod.MODE_ROBUST, sensor_delay_s=d)
        assert c.robust_coef["delay_half_s"] == pytest.approx(0.5 * d, rel=1e-6)
        _spin(c, w, 5)
        assert c.quat() == c.quat_state()


@pytest.mark.parametrize("bname", sorted(BUILDS))
def test_set_quat_and_a_bad_gyro_read_back_exactly(bname):
    mod = BUILDS[bname].core
    core = mod.FusionCore(0.005, 0.01, float("nan"), mode=mod.MODE_ROBUST)
    # 15 s at rest on a biased gyro: the bias is learned, and set_quat must
    # not predict with it
    for _ in range(3000):
        assert core.update(0.01, -0.02, 0.015, 0.0, 0.0, 9.81, 0.0, 20.0, -30.0) == 0
    rs = core.robust_state
    assert abs(rs["bias"]["y"] + 0.02) < 0.005
    q = (0.6, 0.0, 0.0, 0.8)
    assert core.set_quat(*q) == 0
    assert core.quat() == core.quat_state()
    _spin(core, (0.0, 0.0, 3.0))
    q = (0.6, 0.0, 0.0, 0.8)
    assert core.set_quat(*q) == 0
    assert core.quat() == core.quat_state()
    assert np.allclose(core.quat(), q, atol=1e-7)
    _spin(core, (0.0, 0.0, 3.0), 3)
    before = core.quat()
    assert before != core.quat_state()
    # a non-finite gyro holds the attitude: the reported one too
    assert core.update(float("nan"), 0.0, 0.0, 0.0, 0.0, 9.81, 0.0, 20.0, -30.0) != 0
    assert core.quat() == before


def test_paper_mode_reports_its_state():
    core = _fusion.FusionCore(0.005, 0.01, float("nan"), mode=_fusion.MODE_PAPER)
    _spin(core, (0.0, 0.0, 3.0))
    assert core.quat() == core.quat_state()


def test_parameter_is_checked():
    with pytest.raises(ValueError, match="sensor_delay_s"):
        Fusion(0.005, sensor_delay_s=-0.001)
    with pytest.raises(ValueError, match="sensor_delay_s"):
        Fusion(0.005, sensor_delay_s=float("inf"))
    f = Fusion(0.005, sensor_delay_s=0.0)
    f.update([0.0, 0.0, 3.0], [0.0, 0.0, 9.81], [0.0, 20.0, -30.0])
    f.update([0.0, 0.0, 3.0], [0.0, 0.0, 9.81], [0.0, 20.0, -30.0])
    assert np.array_equal(f.quat, f.quat_state)


def _delayed(traj, dlpf_cfg):
    """What sensors with the MPU6050's low-pass delay at dlpf_cfg read (the
    simulator's model: each sample reads the motion that long before its
    time), exact otherwise. The field is read at the filter state's time
    (the gyro's delay less half a period: an age against the state of 0,
    where the filter's learned age starts), so that what is measured is the
    gyro's and the accelerometer's timing."""
    t = traj.t_s
    g = traj.rate_at(t - sensors.MPU6050_GYRO_DELAY_S[dlpf_cfg])
    a = traj.specific_force_at(t - sensors.MPU6050_ACCEL_DELAY_S[dlpf_cfg])
    q = traj.quat_at(t - sensors.MPU6050_GYRO_DELAY_S[dlpf_cfg] + 0.5 * traj.dt_s)
    m = sim.quat_rotate(sim.quat_conj(q), np.broadcast_to(sim.SHIJIAZHUANG.vector_ut, a.shape))
    return g, a, m


@pytest.mark.parametrize("bname", sorted(BUILDS))
@pytest.mark.parametrize("rate_hz", [200.0, 500.0])
def test_point_sample_model_removes_the_sensor_lag(bname, rate_hz):
    """Physical truth: a fast smooth rotation read through the DLPF_CFG 3
    delays. A filter state integrated from such samples lags the motion by
    about the rate times the delay less half a period; the default's
    reported attitude by a small fraction of that, in inclination too (the
    accelerometer turned to the state's time). The mean-rate model
    (sensor_delay_s = 0) on the same samples is much worse."""
    traj = sim.rotation(20.0, rate_hz, peak_rate_dps=300.0)
    g, a, m = _delayed(traj, 3)
    core = BUILDS[bname].core
    moving = np.linalg.norm(traj.gyr_rad_s, axis=1) > 2.0
    moving[: int(5 * rate_hz)] = False  # after the fast start has settled
    rms = {}
    for d in (0.0, float(sensors.MPU6050_GYRO_DELAY_S[3])):
        q, st, _, _ = run_core(g, a, m, 1.0 / rate_hz, core=core, sensor_delay_s=d)
        assert (st == 0).all()
        e = errors_deg(q, traj)[moving]
        rms[d] = [float(np.sqrt(np.mean(e[:, k] ** 2))) for k in (0, 2)]
    lag = 0.0048 - 0.5 / rate_hz
    lag_deg = np.degrees(np.sqrt(np.mean(np.sum(traj.gyr_rad_s[moving] ** 2, axis=1)))) * lag
    assert rms[0.0048][0] < 0.2 * lag_deg
    assert rms[0.0048][1] < 0.1 * lag_deg
    assert rms[0.0][0] > 0.8 * lag_deg and rms[0.0][1] > 5 * rms[0.0048][1]


def test_simulated_mpu6050_reads_the_delay():
    """sim.simulate delays its MPU6050 samples by the configured DLPF's delay:
    the gyro's counts follow the delayed rate, not the undelayed one."""
    traj = sim.rotation(4.0, 200.0, peak_rate_dps=200.0)
    cfg = sim.Mpu6050Config.ideal(dlpf_cfg=3, gyro_fs=3)
    rec = sim.simulate(traj, cfg, seed=1)
    lsb = sensors.MPU6050_GYRO_LSB_PER_DPS[3] / DEG
    gyr = rec.imu_raw[:, 4:7] / lsb
    late = traj.rate_at(traj.t_s - 0.0048)
    now = traj.gyr_rad_s
    e_late = np.sqrt(np.mean((gyr - late) ** 2))
    e_now = np.sqrt(np.mean((gyr - now) ** 2))
    assert e_late < 0.5 / lsb * 2  # quantisation only
    assert e_now > 5 * e_late
    # without a DLPF setting the samples are the trajectory's own rates
    rec0 = sim.simulate(traj, sim.Mpu6050Config.ideal(gyro_fs=3), seed=1)
    assert np.sqrt(np.mean((rec0.imu_raw[:, 4:7] / lsb - now) ** 2)) < 0.5 / lsb * 2
    with pytest.raises(ValueError, match="dlpf_cfg"):
        sim.simulate(traj, sim.Mpu6050Config.ideal(dlpf_cfg=7), seed=1)
