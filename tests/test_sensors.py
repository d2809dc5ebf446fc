"""MPU6050 / HMC5883L parsers (csrc/pf_sensors.c) against hand-computed byte
vectors, an independent struct-based float64 reference, and the simulator's
byte encoder.

Tolerances: the C conversion is float(raw) * k with k = float32(float32(pi/180)
/ float32(sens)) (or 9.80665f / sens): three float32 roundings, so the result is
within 3 * 2^-24 relative of the exact float64 value; we allow 4e-7.
"""
import math
import struct

import numpy as np
import pytest

from pyfusion import sensors, sim
from pyfusion.sensors import SensorStatus

RTOL = 4e-7
G = 9.80665
D2R = math.pi / 180.0


def burst(ax, ay, az, t, gx, gy, gz):
    return struct.pack(">7h", ax, ay, az, t, gx, gy, gz)


@pytest.mark.parametrize("fs,lsb", [(0, 131.0), (1, 65.5), (2, 32.8), (3, 16.4)])
def test_gyro_every_full_scale(fs, lsb):
    # 0x0083 = 131, 0xFF7D = -131, 0x1000 = 4096 written out by hand
    b = bytes([0, 0, 0, 0, 0, 0, 0, 0, 0x00, 0x83, 0xFF, 0x7D, 0x10, 0x00])
    s = sensors.mpu6050_parse(b, gyro_fs=fs, accel_fs=0)
    np.testing.assert_array_equal(s.raw[0], [0, 0, 0, 0, 131, -131, 4096])
    want = np.array([131.0, -131.0, 4096.0]) / lsb * D2R
    np.testing.assert_allclose(s.gyr_rad_s[0], want, rtol=RTOL)
    assert s.status[0] == 0 and s.saturated[0] == 0


@pytest.mark.parametrize("fs,lsb", [(0, 16384.0), (1, 8192.0), (2, 4096.0), (3, 2048.0)])
def test_accel_every_full_scale(fs, lsb):
    # AX 0x4000 = 16384, AY 0xC000 = -16384, AZ 0x0800 = 2048
    b = bytes([0x40, 0x00, 0xC0, 0x00, 0x08, 0x00] + [0] * 8)
    s = sensors.mpu6050_parse(b, gyro_fs=0, accel_fs=fs)
    want = np.array([16384.0, -16384.0, 2048.0]) / lsb * G
    np.testing.assert_allclose(s.acc_m_s2[0], want, rtol=RTOL)
    if fs == 0:  # 16384 LSB at +-2 g is exactly 1 g
        assert abs(s.acc_m_s2[0, 0] - G) < 1e-6


def test_temperature():
    # 0xF8A8 = -1880: -1880 / 340 + 36.53 = 31.00059 deg C (register map formula)
    s = sensors.mpu6050_parse(bytes([0] * 6 + [0xF8, 0xA8] + [0] * 6))
    assert s.raw[0, 3] == -1880
    assert abs(s.temp_degc[0] - (-1880 / 340 + 36.53)) < 4e-6  # 1 ulp at 31 is 1.9e-6


def test_saturation_flags_each_axis():
    rails = (-32768, 32767)
    for axis in range(7):
        if axis == 3:
            continue  # temperature has no saturation flag
        for r in rails:
            v = [100] * 7
            v[axis] = r
            s = sensors.mpu6050_parse(burst(*v))
            bit = axis if axis < 3 else axis - 1  # acc 0..2 -> bits 0..2; gyr 4..6 -> 3..5
            assert s.saturated[0] == 1 << bit, (axis, r)
            assert s.status[0] == SensorStatus.E_SENSOR_SATURATED
            assert np.all(np.isfinite(s.acc_m_s2)) and np.all(np.isfinite(s.gyr_rad_s))
    # one below the rails is not saturated
    s = sensors.mpu6050_parse(burst(-32767, 32766, 0, 0, -32767, 32766, 0))
    assert s.saturated[0] == 0 and s.status[0] == 0


def test_mpu_against_struct_reference():
    rng = np.random.default_rng(5)
    vals = rng.integers(-32768, 32768, size=(500, 7))
    buf = b"".join(burst(*map(int, v)) for v in vals)
    for g in range(4):
        for a in range(4):
            s = sensors.mpu6050_parse(buf, g, a)
            ref = np.array(struct.unpack(">" + "h" * 3500, buf)).reshape(-1, 7)
            np.testing.assert_array_equal(s.raw, ref)
            np.testing.assert_allclose(s.acc_m_s2,
                                       ref[:, :3] / sensors.MPU6050_ACCEL_LSB_PER_G[a] * G,
                                       rtol=RTOL, atol=0)
            np.testing.assert_allclose(s.gyr_rad_s,
                                       ref[:, 4:] / sensors.MPU6050_GYRO_LSB_PER_DPS[g] * D2R,
                                       rtol=RTOL, atol=0)
            sat = (np.isin(ref[:, :3], (-32768, 32767)) * [1, 2, 4]).sum(1) + \
                (np.isin(ref[:, 4:], (-32768, 32767)) * [8, 16, 32]).sum(1)
            np.testing.assert_array_equal(s.saturated, sat)


def test_hmc_xzy_order_every_gain():
    # chip order X, Z, Y: X = 0x0100 (256), Z = 0xFF00 (-256), Y = 0x0080 (128)
    b = bytes([0x01, 0x00, 0xFF, 0x00, 0x00, 0x80])
    for gain, lsb in enumerate((1370, 1090, 820, 660, 440, 390, 330, 230)):
        s = sensors.hmc5883l_parse(b, gain)
        np.testing.assert_array_equal(s.raw[0], [256, 128, -256])
        np.testing.assert_allclose(s.mag_ut[0], np.array([256, 128, -256]) * 100.0 / lsb,
                                   rtol=RTOL)
        assert s.status[0] == 0


@pytest.mark.parametrize("pos", [0, 2, 4])
def test_hmc_overflow_marks_whole_sample(pos):
    b = bytearray([0x00, 0x10] * 3)
    b[pos:pos + 2] = b"\xF0\x00"  # -4096
    s = sensors.hmc5883l_parse(bytes(b))
    assert s.status[0] == SensorStatus.E_MAG_OVERFLOW
    assert np.all(np.isnan(s.mag_ut[0]))
    assert -4096 in s.raw[0]


def test_hmc_out_of_range_and_edges():
    ok = sensors.hmc5883l_parse(struct.pack(">3h", -2048, 2047, 0))
    assert ok.status[0] == 0 and np.all(np.isfinite(ok.mag_ut))
    for v in (2048, -2049, 32767, -32768):
        s = sensors.hmc5883l_parse(struct.pack(">3h", 0, v, 0))
        assert s.status[0] == SensorStatus.E_SENSOR_RANGE and np.all(np.isnan(s.mag_ut))
    # overflow wins over a range error in another axis
    s = sensors.hmc5883l_parse(struct.pack(">3h", 3000, -4096, 0))
    assert s.status[0] == SensorStatus.E_MAG_OVERFLOW


def test_overflowed_mag_makes_filter_drop_the_magnetometer():
    from pyfusion import _fusion
    s = sensors.hmc5883l_parse(struct.pack(">3h", -4096, 0, 0))
    f = _fusion.FusionCore(0.005, 0.01, float("nan"), mode=_fusion.MODE_PAPER)
    st = f.update(0, 0, 0, 0, 0, 9.8, *map(float, s.mag_ut[0]))
    assert st == _fusion.STATUS_CODES["E_MAG"]
    assert all(math.isfinite(c) for c in f.quat())


def test_round_trip_through_simulator_encoders():
    rng = np.random.default_rng(1)
    raw = rng.integers(-32768, 32768, size=(300, 7)).astype(np.int16)
    b = sim.encode_mpu6050(raw)
    assert b.shape == (300, 14) and b.dtype == np.uint8
    assert bytes(b[0]) == burst(*map(int, raw[0]))
    np.testing.assert_array_equal(sensors.mpu6050_parse(b).raw, raw)
    mraw = rng.integers(-2048, 2048, size=(300, 3)).astype(np.int16)
    mb = sim.encode_hmc5883l(mraw)
    assert bytes(mb[0]) == struct.pack(">3h", mraw[0, 0], mraw[0, 2], mraw[0, 1])
    s = sensors.hmc5883l_parse(mb, 1)
    np.testing.assert_array_equal(s.raw, mraw)
    assert np.all(s.status == 0)


def test_recording_parses_to_physics():
    # a level, ideal device at rest: +1 g up, earth field [0, B cos I, -B sin I]
    rec = sim.simulate(sim.static(1.0, 200), sim.Mpu6050Config.ideal(),
                       sim.Hmc5883lConfig.ideal(), seed=0)
    imu = sensors.mpu6050_parse(rec.imu_bytes, rec.imu.gyro_fs, rec.imu.accel_fs)
    lsb_acc = G / sensors.MPU6050_ACCEL_LSB_PER_G[rec.imu.accel_fs]
    np.testing.assert_allclose(imu.acc_m_s2, np.tile([0, 0, G], (200, 1)), atol=0.5 * lsb_acc)
    np.testing.assert_array_equal(imu.gyr_rad_s, 0)
    assert np.allclose(imu.temp_degc, 25.0, atol=0.5 / 340)
    m = sensors.hmc5883l_parse(rec.mag_bytes[rec.mag_new], rec.mag.gain).mag_ut
    i = math.radians(57.4)
    lsb_ut = 100 / 1090
    np.testing.assert_allclose(m, np.tile([0, 54.2 * math.cos(i), -54.2 * math.sin(i)],
                                          (len(m), 1)), atol=0.5 * lsb_ut + 1e-5)


def test_settings_and_inputs_are_checked():
    with pytest.raises(ValueError, match="gyro_fs"):
        sensors.mpu6050_parse(bytes(14), gyro_fs=4)
    with pytest.raises(ValueError, match="accel_fs"):
        sensors.mpu6050_parse(bytes(14), accel_fs=-1)
    with pytest.raises(ValueError, match="gain"):
        sensors.hmc5883l_parse(bytes(6), gain=8)
    with pytest.raises(ValueError, match="multiple of 14"):
        sensors.mpu6050_parse(bytes(15))
    with pytest.raises(ValueError, match=r"\(N, 6\)"):
        sensors.hmc5883l_parse(np.zeros((2, 5), np.uint8))
    with pytest.raises(TypeError):
        sensors.hmc5883l_parse(np.full(6, 300))
    # the C init rejects out-of-range settings with E_SENSOR_PARAM and keeps defaults
    from pyfusion import _sensors
    st, kg, ka = _sensors.mpu6050_scale(7, 0)
    assert st == SensorStatus.E_SENSOR_PARAM and kg == pytest.approx(D2R / 131, rel=RTOL)
    st, km = _sensors.hmc5883l_scale(9)
    assert st == SensorStatus.E_SENSOR_PARAM and km == pytest.approx(100 / 1090, rel=RTOL)


def test_identification():
    from pyfusion import _sensors
    assert _sensors.mpu6050_check_id(0x68) == 0
    assert _sensors.mpu6050_check_id(0x69) == SensorStatus.E_SENSOR_ID
    assert _sensors.hmc5883l_check_id(b"H43") == 0
    assert _sensors.hmc5883l_check_id(b"H44") == SensorStatus.E_SENSOR_ID


def test_mag_hold_marks_new_samples():
    t_imu = np.arange(10) * 0.005               # 200 Hz
    t_mag = np.array([0.0031, 0.0164, 0.0168, 0.0297])
    mag = np.arange(12.0).reshape(4, 3)
    held, new = sensors.mag_hold(t_imu, t_mag, mag)
    # steps: t = 0 .005 .010 .015 .020 .025 .030 ...
    np.testing.assert_array_equal(new, [0, 1, 0, 0, 1, 0, 1, 0, 0, 0])
    assert np.all(np.isnan(held[0]))
    np.testing.assert_array_equal(held[4], mag[2])  # latest of the two in (0.015, 0.020]
    np.testing.assert_array_equal(held[9], mag[3])


@pytest.mark.parametrize("imu_hz", [100.0, 1000.0])
def test_mixed_rates_through_the_byte_path(imu_hz):
    """IMU at 100 or 1000 Hz, magnetometer on its own 75 Hz clock: the filter
    runs at the IMU rate and takes each magnetometer sample once (mag_new).
    Physical truth: a device with the data-sheet noise and bias instability
    (no fixed errors, nothing to calibrate) turning at up to 60 deg/s is
    tracked within 1 deg once the start-up has settled (the acc/mag attitude
    alone is off by a few tenths of a degree per sample from noise)."""
    from scipy.spatial.transform import Rotation
    from pyfusion import _fusion
    tr = sim.concat(sim.static(3.0, imu_hz), sim.rotation(6.0, imu_hz, 60.0))
    cfg = sim.Mpu6050Config.ideal(gyro_noise_dps_rthz=0.005, gyro_bias_instability_dph=4.5,
                                  acc_noise_ug_rthz=400.0)
    rec = sim.simulate(tr, cfg, sim.Hmc5883lConfig(), seed=9)
    imu = sensors.mpu6050_parse(rec.imu_bytes, cfg.gyro_fs, cfg.accel_fs)
    mag = sensors.hmc5883l_parse(rec.mag_bytes, 1)
    new = rec.mag_new & (mag.status == 0)
    # 75 Hz (+0.2 % clock error) whatever the IMU rate
    assert new.sum() / (tr.n / imu_hz) == pytest.approx(75.0 * 1.002, rel=0.01)
    alpha = 0.01 * 200.0 / imu_hz  # the same 0.5 s time constant at every rate
    f = _fusion.FusionCore(1.0 / imu_hz, alpha, math.radians(57.4), mode=_fusion.MODE_PAPER)
    q = np.empty((tr.n, 4), np.float32)
    st = np.empty(tr.n, np.int8)
    f.update_batch(imu.gyr_rad_s, imu.acc_m_s2, np.nan_to_num(mag.mag_ut), new.astype(np.uint8),
                   q, st)
    err = np.degrees((Rotation.from_quat(q[:, [1, 2, 3, 0]].astype(float)).inv()
                      * Rotation.from_quat(tr.quat[:, [1, 2, 3, 0]])).magnitude())
    assert err[int(2 * imu_hz):].max() < 1.0
    assert set(np.unique(st[~new])) <= {0}  # 6-axis steps between magnetometer samples
