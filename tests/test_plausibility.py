"""Plausibility checks: the mistakes that otherwise run with status OK and
give garbage (a rate given as the period, deg/s or raw counts given as
rad/s, an accelerometer in no unit of g) give a PlausibilityWarning that
names them; strict=True makes it a PlausibilityError, raised before the
state changes; correct data, simulated and real, give none."""
import glob
import math
import os
import pickle
import warnings

import numpy as np
import pytest

import pyfusion
from pyfusion import Fusion, FusionFixed, PlausibilityError, PlausibilityWarning, sensors, sim

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BROAD = sorted(glob.glob(os.path.join(ROOT, "..", "shared", "data", "broad_dev", "*.npz")))
RAW_LSB = {250: 131.0, 500: 65.5, 1000: 32.8, 2000: 16.4}


def _device_log(traj, gyro_fs=1, seed=5):
    """A simulated MPU6050 + HMC5883L (data-sheet errors: turn-on bias,
    noise, scale, quantisation) over traj: gyr rad/s, acc m/s^2, mag uT
    (NaN rows between magnetometer samples), mag_new, raw gyro counts."""
    cfg = sim.Mpu6050Config(gyro_fs=gyro_fs)
    rec = sim.simulate(traj, cfg, sim.Hmc5883lConfig(), seed=seed)
    imu = sensors.mpu6050_parse(rec.imu_bytes, cfg.gyro_fs, cfg.accel_fs)
    mag = sensors.hmc5883l_parse(rec.mag_bytes, 1).mag_ut.astype(np.float64)
    gyr = imu.gyr_rad_s.astype(np.float64)
    return gyr, imu.acc_m_s2.astype(np.float64), mag, rec.mag_new, rec.imu_raw[:, 4:7].astype(float)


@pytest.fixture(scope="module")
def still():
    return _device_log(sim.static(3.0, 200.0, sim.quat_from_euler_deg(3.0, -5.0, 40.0)))


@pytest.fixture(scope="module")
def moving():
    return _device_log(sim.rotation(3.0, 200.0, peak_rate_dps=90.0, ramp_s=0.2))


def _findings(f, *args, **kw):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        f.update_batch(*args, **kw)
    return [x.message for x in w if issubclass(x.category, PlausibilityWarning)]


def _one(f, *args, **kw):
    found = _findings(f, *args, **kw)
    assert len(found) == 1, [str(x) for x in found]
    return found[0]


# ---- configuration ---------------------------------------------------------------------

@pytest.mark.parametrize("cls", [Fusion, FusionFixed])
def test_rate_given_as_period(cls):
    with pytest.warns(PlausibilityWarning, match=r"rate in Hz given as the period.*dt_s=0\.01") as w:
        f = cls(100)
    assert w[0].message.mistake == "dt_large" and f.dt_s == 100
    with pytest.raises(PlausibilityError, match="rate in Hz"):
        cls(100, strict=True)
    with pytest.warns(PlausibilityWarning, match="below 10 us") as w:
        cls(5e-6)
    assert w[0].message.mistake == "dt_small"
    with warnings.catch_warnings():
        # the limits and the MPU6050's fastest rate are plausible periods (at
        # 1 s the robust mode turns its bias learning off, with a warning of
        # its own: tests/test_robust_faults.py)
        warnings.simplefilter("error", PlausibilityWarning)
        warnings.filterwarnings("ignore", "dt_s=1.0 is too long", RuntimeWarning)
        cls(1.0), cls(1e-5), cls(1 / 8000)


def test_per_sample_periods_are_checked(moving):
    g, a, m, new, _ = moving
    dt = np.full(len(g), 0.005)
    dt[500] = 200.0  # after the first second (inside it, the gyro test sees it too)
    w = _one(Fusion(0.005), g, a, m, new, dt_s=dt)
    assert w.mistake == "dt_large" and "dt_s (largest)" in str(w)
    with pytest.raises(PlausibilityError):
        Fusion(0.005, strict=True).update_batch(g, a, m, new, dt_s=dt)


# ---- gyro units --------------------------------------------------------------------------

def test_correct_units_give_no_warning(still, moving):
    for g, a, m, new, _ in (still, moving):
        for f in (Fusion(0.005), FusionFixed(0.005), Fusion(0.005, 0.01, mode="paper")):
            assert _findings(f, g, a, np.nan_to_num(m), new) == []
        assert _findings(Fusion(0.005), g, a) == []  # 6-axis
        assert _findings(Fusion(0.005), g, a / sim.G_M_S2) == []  # acc in g


def test_deg_s_as_rad_s_in_motion(moving):
    g, a, m, new, _ = moving
    w = _one(Fusion(0.005), np.degrees(g), a, np.nan_to_num(m), new)
    assert w.mistake in ("gyr_full_scale", "gyr_scale") and w.likely == "deg/s"
    assert "deg/s, given as rad/s" in str(w) and "pi/180" in str(w)


def test_deg_s_as_rad_s_slow_motion_within_full_scale(moving):
    """Rates of a few deg/s read as rad/s stay below any full scale (34.9
    rad/s): the gyro then turns the gravity and field directions by far more
    than they move, which the consistency test sees."""
    g, a, m, new, _ = _device_log(sim.rotation(3.0, 200.0, peak_rate_dps=15.0, ramp_s=0.2))
    assert np.abs(np.degrees(g[:200])).max() < 34.9
    w = _one(Fusion(0.005), np.degrees(g), a, np.nan_to_num(m), new)
    assert w.mistake == "gyr_scale" and w.likely == "deg/s", str(w)
    assert w.gyr_scale == pytest.approx(math.pi / 180, rel=0.4)


def test_deg_s_as_rad_s_at_rest(still):
    """At rest the gyro reads its offset (the simulated part: about 2 deg/s
    per axis): in deg/s given as rad/s, 57 times more than any offset the
    robust mode can learn, while gravity and field stand still."""
    g, a, m, new, _ = still
    w = _one(Fusion(0.005), np.degrees(g), a, np.nan_to_num(m), new)
    assert w.mistake == "gyr_rest" and w.likely == "deg/s" and "57 x" in str(w)
    w = _one(Fusion(0.005), np.degrees(g), a)  # 6-axis: the part off the vertical
    assert w.mistake == "gyr_rest"


@pytest.mark.parametrize("fs", [250, 2000])
def test_raw_counts_as_rad_s(still, moving, fs):
    for g, a, m, new, _ in (still, moving):
        raw = np.round(np.degrees(g) * RAW_LSB[fs])
        w = _one(Fusion(0.005), raw, a, np.nan_to_num(m), new)
        assert w.likely is not None and w.likely.startswith("raw"), str(w)
        assert "raw MPU6050 counts" in str(w)


def test_rad_s_scaled_as_deg_s(moving):
    """The reverse: rad/s data converted as if deg/s (fuse --gyr-unit
    deg/s on a rad/s log) read 57 x less than the rotation seen."""
    g, a, m, new, _ = moving
    w = _one(Fusion(0.005), np.radians(g), a, np.nan_to_num(m), new)
    assert w.mistake == "gyr_scale" and w.likely == "rad/s"
    assert w.gyr_scale == pytest.approx(180 / math.pi, rel=0.4)


# ---- accelerometer units ----------------------------------------------------------------

@pytest.mark.parametrize("scale", [1.0, 1 / sim.G_M_S2, 1000 / sim.G_M_S2, 4096 / sim.G_M_S2,
                                   32.174 / sim.G_M_S2])
def test_accelerometer_in_a_unit_of_g(still, scale):
    g, a, m, new, _ = still
    assert _findings(Fusion(0.005), g, a * scale, np.nan_to_num(m), new) == []


@pytest.mark.parametrize("scale", [5.3, 0.05, 1 / 9.80665 / 1.5])
def test_accelerometer_in_no_unit_of_g(still, scale):
    g, a, m, new, _ = still
    w = _one(Fusion(0.005), g, a * scale, np.nan_to_num(m), new)
    assert w.mistake == "acc_unit" and "no unit" in str(w)


# ---- when and how ------------------------------------------------------------------------

def test_strict_raises_before_the_state_changes(moving):
    g, a, m, new, _ = moving
    f = Fusion(0.005, strict=True)
    before = f.state_bytes()
    with pytest.raises(PlausibilityError, match="deg/s") as e:
        f.update_batch(np.degrees(g), a, np.nan_to_num(m), new)
    assert isinstance(e.value, ValueError) and e.value.likely == "deg/s"
    assert f.state_bytes() == before


def test_per_sample_updates_are_checked_over_their_first_second(moving):
    g, a, m, new, _ = moving
    f = Fusion(0.005)
    seen = []
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        for i in range(300):
            f.update(np.degrees(g[i]), a[i], m[i] if new[i] else None)
            seen.append(len(w))
    assert seen[-1] == 1 and seen.index(1) <= 200  # at the latest when the second is complete
    assert issubclass(w[0].category, PlausibilityWarning)
    # strict: the sample that completes the check raises, and is not applied
    f = Fusion(0.005, strict=True)
    with pytest.raises(PlausibilityError):
        for i in range(300):
            before = f.state_bytes()
            f.update(np.degrees(g[i]), a[i], m[i] if new[i] else None)
    assert f.state_bytes() == before


def test_checks_span_batches_and_copies():
    """The first second may arrive in pieces, and a copy or a pickle taken
    in between carries the collected part along."""
    g, a, m, new, _ = _device_log(sim.rotation(3.0, 200.0, peak_rate_dps=15.0, ramp_s=0.2))
    gd, m0 = np.degrees(g), np.nan_to_num(m)
    f = Fusion(0.005)
    assert _findings(f, gd[:20], a[:20], m0[:20], new[:20]) == []
    c = pickle.loads(pickle.dumps(f))
    for x in (f, c):
        w = _one(x, gd[20:400], a[20:400], m0[20:400], new[20:400])
        assert w.likely == "deg/s"
        assert _findings(x, gd[400:], a[400:], m0[400:], new[400:]) == []  # said once


def test_full_scale_test_runs_on_every_batch(moving):
    g, a, m, new, _ = moving
    f = Fusion(0.005)
    assert _findings(f, g, a, np.nan_to_num(m), new) == []
    g2 = g.copy()
    g2[100] = [0.0, 300.0, 0.0]
    w = _one(f, g2, a, np.nan_to_num(m), new)
    assert w.mistake == "gyr_full_scale"
    f.reset()  # a reset starts the checks again
    assert _findings(f, g, a, np.nan_to_num(m), new) == []


def test_exported():
    assert pyfusion.PlausibilityWarning is PlausibilityWarning
    assert issubclass(PlausibilityWarning, UserWarning) and issubclass(PlausibilityError, ValueError)


@pytest.mark.skipif(not BROAD, reason="the BROAD recordings are not available")
def test_real_recordings_give_no_warning_and_their_mistakes_do():
    """The 15 BROAD recordings (rad/s, m/s^2, uT; 285.7 Hz) over their
    first seconds (at rest) and the first seconds of their motion phase give
    no warning. The same data in deg/s do, except where the data cannot
    tell: at rest, a gyro offset below 0.15 deg/s is, read as rad/s, still
    an offset the robust mode learns; at the start of the vibration
    recording's motion, the vibration moves the gravity direction as much as
    the deg/s gyro says it turns."""
    missed = {0: 0, 1: 0}
    for path in BROAD:
        d = np.load(path)
        rate = float(d["rate"])
        n = int(round(rate))
        s0 = int(np.flatnonzero(d["movement"])[0])
        for k, start in enumerate((0, s0)):
            sl = slice(start, start + 2 * n)
            g, a, m = d["gyr"][sl], d["acc"][sl], d["mag"][sl]
            assert _findings(Fusion(1 / rate), g, a, m) == [], (path, start)
            found = _findings(Fusion(1 / rate), np.degrees(g), a, m)
            if not found:
                missed[k] += 1
                continue
            assert len(found) == 1 and found[0].likely == "deg/s", (path, start)
    assert missed[0] <= 3 and missed[1] <= 1, missed
