"""QMC5883L support (csrc/pf_sensors.c through pyfusion.sensors) against hand
computed bytes and an independent struct-based reference; its simulator
(pyfusion.sim.Qmc5883lConfig) against the data sheet's ranges, rates, noise
and status flags; the data-sheet tables read from the C header.

Tolerance of the conversion: float(raw) * float32(100 / LSB per gauss), two
float32 roundings: within 2 * 2^-24 relative of the exact value; 3e-7 allowed.
"""
import struct

import numpy as np
import pytest

from pyfusion import _sensors, sensors, sim
from pyfusion.sensors import SensorStatus

RTOL = 3e-7


def test_tables_are_the_data_sheets():
    """The tables Python sees come from pf_sensors.h and hold the data sheets'
    numbers (written out here from the data sheets, independently)."""
    assert sensors.MPU6050_GYRO_LSB_PER_DPS == (131.0, 65.5, 32.8, 16.4)
    assert sensors.MPU6050_ACCEL_LSB_PER_G == (16384.0, 8192.0, 4096.0, 2048.0)
    assert sensors.HMC5883L_LSB_PER_GAUSS == (1370.0, 1090.0, 820.0, 660.0, 440.0, 390.0,
                                              330.0, 230.0)
    assert sensors.HMC5883L_RATES_HZ == (0.75, 1.5, 3.0, 7.5, 15.0, 30.0, 75.0)
    assert sensors.QMC5883L_LSB_PER_GAUSS == (12000.0, 3000.0)
    assert sensors.QMC5883L_RATES_HZ == (10.0, 50.0, 100.0, 200.0)
    # the C scale coefficients are built from the same tables
    for g, lsb in enumerate(sensors.HMC5883L_LSB_PER_GAUSS):
        assert _sensors.hmc5883l_scale(g)[1] == np.float32(np.float32(100.0) / np.float32(lsb))
    for r, lsb in enumerate(sensors.QMC5883L_LSB_PER_GAUSS):
        st, k = _sensors.qmc5883l_scale(r)
        assert st == 0 and k == np.float32(np.float32(100.0) / np.float32(lsb))
    assert _sensors.qmc5883l_scale(2)[0] == SensorStatus.E_SENSOR_PARAM


def test_register_map():
    assert _sensors.QMC5883L_I2C_ADDR == 0x0D
    assert sensors.QMC5883L_REG == {"DATA_X_LSB": 0x00, "STATUS": 0x06, "TEMP_LSB": 0x07,
                                    "CONTROL_1": 0x09, "CONTROL_2": 0x0A, "SET_RESET": 0x0B,
                                    "CHIP_ID": 0x0D}
    assert _sensors.qmc5883l_check_id(0xFF) == 0
    assert _sensors.qmc5883l_check_id(0x00) == SensorStatus.E_SENSOR_ID
    assert sensors.MPU6050_REG["USER_CTRL"] == 0x6A and sensors.MPU6050_REG["INT_PIN_CFG"] == 0x37
    assert _sensors.MPU6050_INT_PIN_CFG_BYPASS_EN == 0x02
    assert _sensors.MPU6050_USER_CTRL_I2C_MST_EN == 0x20


@pytest.mark.parametrize("rate,rng,osr,want", [
    (0, 0, 0, 0b00_00_00_01),   # 10 Hz, 2 G, OSR 512, continuous
    (2, 0, 0, 0b00_00_10_01),   # 100 Hz
    (3, 1, 0, 0b00_01_11_01),   # 200 Hz, 8 G
    (1, 1, 3, 0b11_01_01_01),   # 50 Hz, 8 G, OSR 64
])
def test_control_1(rate, rng, osr, want):
    assert _sensors.qmc5883l_control_1(rate, rng, osr) == (0, want)


@pytest.mark.parametrize("bad", [(4, 0, 0), (0, 2, 0), (0, 0, 4)])
def test_control_1_refuses_settings_out_of_range(bad):
    assert _sensors.qmc5883l_control_1(*bad) == (SensorStatus.E_SENSOR_PARAM, 0b01)


def test_parse_hand_computed_bytes():
    # X = 0x0102 = 258, Y = 0xFF38 = -200, Z = 0x2EE0 = 12000 (1 gauss at +-2 G)
    b = bytes([0x02, 0x01, 0x38, 0xFF, 0xE0, 0x2E])
    s = sensors.qmc5883l_parse(b, 0x01, rng=0)
    np.testing.assert_array_equal(s.raw[0], [258, -200, 12000])
    np.testing.assert_allclose(s.mag_ut[0], np.array([258, -200, 12000]) / 12000 * 100, rtol=RTOL)
    assert s.status[0] == 0
    s8 = sensors.qmc5883l_parse(b, rng=1)
    np.testing.assert_allclose(s8.mag_ut[0], np.array([258, -200, 12000]) / 3000 * 100, rtol=RTOL)


def test_against_struct_reference():
    rng = np.random.default_rng(3)
    vals = rng.integers(-32767, 32767, size=(400, 3))  # rails excluded
    buf = b"".join(struct.pack("<3h", *map(int, v)) for v in vals)
    for r, lsb in enumerate((12000.0, 3000.0)):
        s = sensors.qmc5883l_parse(buf, np.ones(400, np.uint8), r)
        np.testing.assert_array_equal(s.raw, vals)
        np.testing.assert_allclose(s.mag_ut, vals / lsb * 100.0, rtol=RTOL)
        assert not s.status.any()
    np.testing.assert_array_equal(sensors.qmc5883l_parse(sim.encode_qmc5883l(vals)).raw, vals)


def test_overflow_from_the_flag_and_from_the_rails():
    ok = struct.pack("<3h", 100, -100, 50)
    s = sensors.qmc5883l_parse(ok * 2, [0x01, 0x01 | 0x02])  # OVL on the second
    assert list(s.status) == [0, SensorStatus.E_MAG_OVERFLOW]
    assert np.all(np.isfinite(s.mag_ut[0])) and np.all(np.isnan(s.mag_ut[1]))
    np.testing.assert_array_equal(s.raw[1], [100, -100, 50])  # counts kept
    for axis in range(3):
        for rail in (-32768, 32767):
            v = [10, 20, 30]
            v[axis] = rail
            s = sensors.qmc5883l_parse(struct.pack("<3h", *v), 0x01)
            assert s.status[0] == SensorStatus.E_MAG_OVERFLOW and np.isnan(s.mag_ut[0]).all()
    # one inside the rails, with DOR (an overwritten sample) only: usable
    s = sensors.qmc5883l_parse(struct.pack("<3h", -32767, 32766, 0), 0x05)
    assert s.status[0] == 0


def test_parse_rejects_bad_arguments():
    with pytest.raises(ValueError):
        sensors.qmc5883l_parse(bytes(6), rng=2)
    with pytest.raises(ValueError):
        sensors.qmc5883l_parse(bytes(12), status=[1])
    with pytest.raises(ValueError):
        sensors.qmc5883l_parse(bytes(7))


def test_simulator_rate_clock_and_flags():
    """The simulated chip: its own clock at the configured output rate, DRDY
    on the steps a new sample arrived, DOR exactly when a sample was lost."""
    tr = sim.static(4.0, 200.0)
    for rate in range(4):
        rec = sim.simulate(tr, mag=sim.Qmc5883lConfig(rate=rate, clock_err=0.01), seed=rate)
        hz = sensors.QMC5883L_RATES_HZ[rate]
        period = np.diff(rec.t_mag_s)
        np.testing.assert_allclose(period, 1.0 / (hz * 1.01), rtol=1e-9)
        assert rec.mag_chip == "qmc5883l"
        np.testing.assert_array_equal(rec.mag_status & 1, rec.mag_new)
        assert not (rec.mag_status & 0x02).any()
        # DOR: a sample overwritten unread. None below the 200 Hz polling
        # rate; at 202 Hz one sample in 101 is lost, each flagged once.
        lost = len(rec.t_mag_s) - int(rec.mag_new.sum())
        assert int((rec.mag_status & 0x04).astype(bool).sum()) == lost
        assert (lost == 0) == (rate < 3)
    slow = sim.simulate(sim.static(2.0, 50.0), mag=sim.Qmc5883lConfig(rate=2), seed=1)
    assert (slow.mag_status & 0x04).sum() > 0.9 * slow.mag_new.sum()  # 100 Hz polled at 50 Hz


def test_simulator_noise_and_range():
    """Counts at +-2 G are the field in gauss times 12000 plus the data sheet's
    2 mG rms noise; a field beyond the range clips at the rails with OVL."""
    earth = sim.SHIJIAZHUANG
    rec = sim.simulate(sim.static(10.0, 200.0), mag=sim.Qmc5883lConfig(), seed=2)
    m = sensors.qmc5883l_parse(rec.mag_raw.astype("<i2").tobytes(), None, 0)
    true_ut = sim._rotate_inv(rec.traj.quat_at(rec.t_mag_s), earth.vector_ut)
    err = m.mag_ut - true_ut
    assert abs(np.std(err) - 0.2) < 0.02            # 0.2 uT, 1000 samples: 3 % standard error
    assert np.abs(np.mean(err, axis=0)).max() < 0.03
    strong = sim.simulate(sim.static(1.0, 200.0),
                          mag=sim.Qmc5883lConfig(hard_iron_ut=(300.0, 0.0, 0.0)), seed=3)
    assert (strong.mag_status[strong.mag_new] & 0x02).all()  # 3 G on X: beyond +-2.73 G rails
    assert (strong.mag_raw[:, 0] == 32767).all()
    s = sensors.qmc5883l_parse(strong.mag_bytes, strong.mag_status, 0)
    assert (s.status[strong.mag_new] == SensorStatus.E_MAG_OVERFLOW).all()
    wide = sim.simulate(sim.static(1.0, 200.0),
                        mag=sim.Qmc5883lConfig(rng=1, hard_iron_ut=(300.0, 0.0, 0.0)), seed=3)
    assert not (wide.mag_status & 0x02).any()       # +-8 G holds it
