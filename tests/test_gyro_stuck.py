"""calibrate_gyro (pf_calib_gyro_solve) refuses a stuck or railed gyro with
its own status, E_CALIB_STUCK, and a message that says so.

A working MPU6050 at rest reads its zero-rate offset plus rate noise
(data sheet: 0.005 deg/s/sqrt(Hz), 0.05 deg/s rms with the 100 Hz filter;
offset within +-20 deg/s at 25 C and +-20 deg/s more over temperature).
So an axis that reads one count in every sample is a stuck output, and a
resting spread around a mean beyond 40 deg/s is no zero-rate offset: both
were accepted as a bias before (a constant one count below the rail among
them). Motion stays E_CALIB_MOTION, too few samples E_CALIB_FEW, and a
resting sensor with the quietest noise the data sheet allows (the 5 Hz
filter at the coarsest range, 0.23 counts rms) still calibrates.
"""
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import pyfusion
from pyfusion import _calib
from pyfusion.calib import CalibrationError, CalibStatus

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LSB = pyfusion.GYRO_LSB_PER_DPS
NOISE_DPS = 0.05  # data sheet rms, 100 Hz filter


def rest(seed, n=1000, fs=250, bias_dps=(3.1, -12.5, 0.7), noise_dps=NOISE_DPS):
    rng = np.random.default_rng(seed)
    return np.round((np.asarray(bias_dps) + rng.normal(size=(n, 3)) * noise_dps) * LSB[fs])


def refused(raw, **kw):
    with pytest.raises(CalibrationError) as ei:
        pyfusion.calibrate_gyro(np.asarray(raw).astype(np.int16), **kw)
    return ei.value


def test_status_code():
    assert CalibStatus.E_CALIB_STUCK == _calib.STATUS_CODES["E_CALIB_STUCK"] == -32


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_one_count_below_the_rail_is_stuck(axis):
    """The reported case: an axis at 32766 throughout (the add() rejects
    only the rail values themselves, +32767 and -32768)."""
    for v in (32766, -32767):
        raw = rest(axis)
        raw[:, axis] = v
        err = refused(raw)
        assert err.status == CalibStatus.E_CALIB_STUCK
        assert "stuck" in str(err) and "rail" in str(err)


@pytest.mark.parametrize("fs", [250, 500, 1000, 2000])
def test_constant_axis_is_stuck(fs):
    """One count throughout, anywhere in the range (a dead axis reading 0,
    a frozen register at its last value)."""
    for v in (0, 17, -250):
        raw = rest(fs, fs=fs)
        raw[:, 1] = v
        assert refused(raw, full_scale_dps=fs).status == CalibStatus.E_CALIB_STUCK
    assert refused(np.zeros((500, 3)), full_scale_dps=fs).status == CalibStatus.E_CALIB_STUCK


def test_every_sample_at_the_rail_is_stuck():
    raw = np.full((500, 3), 32767)
    err = refused(raw)
    assert err.status == CalibStatus.E_CALIB_STUCK and "500 saturated" in str(err)
    raw = rest(4)
    raw[:, 2] = -32768
    assert refused(raw).status == CalibStatus.E_CALIB_STUCK


@pytest.mark.parametrize("fs", [250, 500, 1000, 2000])
def test_mean_beyond_any_zero_rate_offset_is_stuck(fs):
    """A resting spread around 41 deg/s is refused as stuck; 39 deg/s, inside
    the data sheet's 40 deg/s, is a bias."""
    raw = rest(fs, fs=fs, bias_dps=(3.0, 41.0, -2.0))
    assert refused(raw, full_scale_dps=fs).status == CalibStatus.E_CALIB_STUCK
    raw = rest(fs, fs=fs, bias_dps=(3.0, -41.0, -2.0))
    assert refused(raw, full_scale_dps=fs).status == CalibStatus.E_CALIB_STUCK
    cal = pyfusion.calibrate_gyro(rest(fs, fs=fs, bias_dps=(3.0, 39.0, -39.0)).astype(np.int16),
                                  full_scale_dps=fs)
    assert np.degrees(cal.bias_rad_s[1]) == pytest.approx(39.0, abs=0.02)


def test_motion_is_still_motion():
    """A spin at 100 deg/s with an unsteady rate: its mean is beyond any
    offset but its spread says motion."""
    raw = rest(7, bias_dps=(100.0, 0.0, 0.0))
    raw[:, 0] += np.round(131 * 2.0 * np.sin(np.arange(len(raw)) * 0.05))
    assert refused(raw).status == CalibStatus.E_CALIB_MOTION
    raw = rest(7)
    raw[3, 0] = 32767
    assert refused(raw).status == CalibStatus.E_CALIB_MOTION
    assert refused(rest(7, n=100)).status == CalibStatus.E_CALIB_FEW


def test_quietest_working_sensor_is_not_stuck():
    """The smallest rate noise the data sheet allows: its density over the
    5 Hz filter, 0.005 sqrt(5 pi / 2) = 0.014 deg/s rms, at +-2000 deg/s
    (16.4 LSB per deg/s: 0.23 counts rms), with the offset half a count off
    an integer. Over 1000 samples the reading is never one count throughout
    (the chance is below 1e-9 here)."""
    sigma = 0.005 * math.sqrt(5 * math.pi / 2)
    for seed in range(5):
        raw = rest(seed, fs=2000, bias_dps=np.array([0.5, 12.5, -7.5]) / 16.4 + 0.7, noise_dps=sigma)
        cal = pyfusion.calibrate_gyro(raw.astype(np.int16), full_scale_dps=2000)
        assert np.all(cal.std_lsb > 0)


def test_c_solve_refuses_and_writes_nothing():
    core = _calib.GyroCore(0, 0.25, 200)
    for k in range(300):
        assert core.add(32766, k % 3, -(k % 2)) == 0
    st, res = core.solve()
    assert st == _calib.STATUS_CODES["E_CALIB_STUCK"] and res is None


def test_cli_reports_stuck(tmp_path):
    raw = rest(11)
    raw[:, 0] = 32766
    csv = tmp_path / "log.csv"
    with open(csv, "w") as fh:
        fh.write("gx,gy,gz\n")
        for r in raw:
            fh.write("%d,%d,%d\n" % tuple(r))
    r = subprocess.run([sys.executable, "-m", "pyfusion", "calibrate", str(csv), "--gyro-fs",
                        "250"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 1
    assert "gyro: REFUSED" in r.stdout and "stuck" in r.stdout
