"""End to end with the project's sensor simulator (pyfusion.sim, written
independently of the calibration): a calibration session (3 s at rest, then
26 poses over the sphere) as raw MPU6050 / HMC5883L counts, fitted by the
calibration, checked against the simulator's drawn device errors and, for the
magnetometer, by the heading a second (validation) recording of the same
device gives with the true attitude.

Device: MPU6050 with the simulator's data-sheet error model (+-500 deg/s,
+-8 g: turn-on gyro bias, Gauss-Markov drift, scale and cross-axis errors,
accelerometer offsets, noise); HMC5883L with 12/-20/6 uT hard iron and 5 %
symmetric soft-iron cross-coupling, 0.2 uT noise, its own 75 Hz clock.
"""

import numpy as np
import pytest

import pyfusion
from pyfusion import sim

RATE = 100.0
N_STATIC = 300  # 3 s at rest
SOFT = np.array([[1.0, 0.05, 0.05], [0.05, 1.0, 0.05], [0.05, 0.05, 1.0]])
HARD_UT = (12.0, -20.0, 6.0)


def _mag_cfg(**kw):
    return sim.Hmc5883lConfig(hard_iron_ut=HARD_UT, soft_iron=SOFT, **kw)


@pytest.fixture(scope="module")
def session():
    traj = sim.concat(sim.static(N_STATIC / RATE, RATE), sim.sphere_poses(RATE, n_poses=26, hold_s=1.0,
                                                                           move_s=1.0))
    rec = sim.simulate(traj, imu=sim.Mpu6050Config(), mag=_mag_cfg(), seed=17)
    return rec


def test_gyro_bias_from_the_rest_segment(session):
    rec = session
    cal = pyfusion.calibrate_gyro(rec.imu_raw[:N_STATIC, 4:7], full_scale_dps=500)
    # Truth: the total rate offset at rest (turn-on + drift + g-sensitivity),
    # averaged over the same samples. Noise 0.05 deg/s per sample over 300
    # samples: 0.003 deg/s standard error; 0.012 deg/s is 4 sigma.
    truth = rec.truth["gyro_offset_rad_s"][:N_STATIC].mean(axis=0)
    assert np.max(np.abs(np.degrees(cal.bias_rad_s - truth))) < 0.012
    # The whole session (moving) is refused.
    with pytest.raises(pyfusion.CalibrationError):
        pyfusion.calibrate_gyro(rec.imu_raw[:, 4:7], full_scale_dps=500)


def test_accelerometer_offset(session):
    rec = session
    acc = rec.imu_raw[:, 0:3]
    lsb_per_g = 4096.0
    true_off = -rec.truth["acc_bias_m_s2"] / sim.G_M_S2 * lsb_per_g   # o of c = W (m + o)
    ell = pyfusion.fit_ellipsoid(acc, field=1.0)
    # The ellipsoid model is complete for the simulator's linear sensor
    # (offset + any 3x3 matrix, of which the fit sees the symmetric part):
    # the offset is exact up to noise (4 mg per sample over ~5000 samples).
    assert np.max(np.abs(ell.offset - true_off)) / lsb_per_g < 1e-3
    # The paper's axis-aligned model ignores the cross-axis terms (0.5 % std):
    # they distort the radius with the direction (higher residual), but over
    # poses spread evenly they average out of the offset (measured 1e-4 G).
    sph = pyfusion.fit_sphere(acc, field=1.0)
    assert np.max(np.abs(sph.offset - true_off)) / lsb_per_g < 1e-3
    assert ell.quality.rms_pct < 0.9 * sph.quality.rms_pct


def _heading_err_deg(cal, rec):
    q = rec.traj.quat_at(rec.t_mag_s)
    c = cal.apply(rec.mag_raw)
    h = sim.quat_rotate(q, c)
    return np.degrees(np.arctan2(h[:, 0], h[:, 1]))


def test_magnetometer_heading_on_a_validation_recording(session):
    rec = session
    mag = rec.mag_raw
    ell = pyfusion.fit_ellipsoid(mag, field=1.0, reject=-4096)
    sph = pyfusion.fit_sphere(mag, field=1.0, reject=-4096)
    # Same device, another motion, noise-free magnetometer so only the
    # calibration's error (and 1-count quantisation) shows.
    val = sim.simulate(sim.rotation(40.0, RATE, peak_rate_dps=40.0), imu=sim.Mpu6050Config(),
                       mag=_mag_cfg(noise_ut=0.0), seed=18)
    e_ell = np.max(np.abs(_heading_err_deg(ell, val)))
    e_sph = np.max(np.abs(_heading_err_deg(sph, val)))
    assert e_ell < 0.5, e_ell
    assert e_sph > 2.0, e_sph
    # The offset is the hard iron in counts (1090 LSB per gauss = 10.9 per
    # uT): noise 2.2 counts per sample over ~4200 samples is ~0.1 count of
    # standard error (measured 0.05); 0.5 count is 5 sigma.
    assert np.max(np.abs(ell.offset + np.array(HARD_UT) * 10.9)) < 0.5
