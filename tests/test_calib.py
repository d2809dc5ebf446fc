"""Calibration (csrc/pf_calib.c through pyfusion.calib): gyro bias eq. (1)-(2),
the paper's sphere fit eq. (3)-(6), the ellipsoid fit, metrics, bad input,
streaming vs batch, and the generated C header.

Simulated sensors: the calibration sets of pyfusion.sim (docs/sensors.md):
* MPU6050 accelerometer at +-2 g (16384 LSB/g): zero-g offset up to +-50 mg
  (x, y) and +-80 mg (z), sensitivity tolerance +-3 %, 1.6 mg rms noise (the
  DLPF at 10 Hz); samples rounded to counts (sim.acc_rest_counts).
* HMC5883L at 1090 LSB/G, Shijiazhuang field 0.542 G, dip 57.4 deg, 2 LSB rms
  noise; hard iron and gain errors of a typical board (not data-sheet values:
  the data sheet gives none) (sim.mag_rest_counts).
* MPU6050 gyro: 0.05 deg/s rms noise, zero-rate offset up to +-20 deg/s
  (sim.gyro_rest_counts).
"""
import math
import os
import subprocess

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

import pyfusion
from pyfusion import _calib
from conftest import C_HARNESS, CSRC, csrc_flags, need, recording
from pyfusion import sim
from pyfusion.calib import CalibrationError, CalibStatus

ACC_LSB_PER_G = sim.ACC_CAL_LSB_PER_G
ACC_NOISE_G = sim.ACC_CAL_NOISE_G
MAG_LSB_PER_G = sim.MAG_CAL_LSB_PER_GAUSS
MAG_FIELD_G = sim.SHIJIAZHUANG.field_ut / 100.0
HARD_IRON_LSB = np.array(sim.MAG_CAL_HARD_IRON_LSB)
SEEDS = range(8)


def mag_counts(rot, s, noise_rng=None):
    """sim.mag_rest_counts at the attitudes of a scipy Rotation."""
    return sim.mag_rest_counts(pyfusion.from_scipy(rot.as_quat()), s, rng=noise_rng)


def paper_objective_fit(m, field=1.0):
    """Independent float64 optimum of the paper's U = sum((|c|^2 - G^2)^2),
    c = (m + o) g, by scipy's Levenberg-Marquardt from a crude start."""
    m = np.asarray(m, dtype=np.float64)

    def res(t):
        return np.sum(((m + t[:3]) * t[3:]) ** 2, axis=1) - field**2

    x0 = np.r_[-m.mean(axis=0), field / (np.std(m, axis=0) * math.sqrt(3.0))]
    r = least_squares(res, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert r.success
    return r.x[:3], r.x[3:]


# ---- sphere fit (paper, eq. (3)-(6)) -----------------------------------------

@pytest.mark.parametrize("seed", SEEDS)
def test_sphere_recovers_accelerometer_parameters(seed):
    # Full-sphere coverage, 500 samples: offset error < 0.2 % of G, scale
    # error < 0.1 % (the acceptance figures). The statistical error
    # at this noise is about 0.03 % (offset) and 0.05 % (gain) at worst over
    # the seeds, so the bounds hold with margin without being loose.
    raw, o, g = sim.acc_rest_counts(seed)
    cal = pyfusion.fit_sphere(raw, field=1.0)
    off_err_pct = np.max(np.abs(cal.offset - o) * g) * 100.0
    gain_err_pct = np.max(np.abs(cal.gain / g - 1.0)) * 100.0
    assert off_err_pct < 0.2
    assert gain_err_pct < 0.1
    q = cal.quality
    assert q.n == 500 and q.n_rejected == 0
    assert q.coverage > 0.8  # uniform directions: 1 up to sampling
    # Radial noise 1.6 mg = 0.16 % of G: the fit's residual must be that.
    assert abs(q.rms_pct - ACC_NOISE_G * 100.0) < 0.03


@pytest.mark.parametrize("seed", SEEDS)
def test_sphere_equals_scipy_on_paper_objective(seed):
    # Same samples (as float32, what the C module sees), exact objective in
    # float64 by scipy. Tolerance: the C fit works in float32 from float32
    # moment sums; condition ~8 times a few ulp of rounding in the sums gives
    # ~3e-7 measured; 3e-6 (about 25 ulp) bounds it.
    raw, _, _ = sim.acc_rest_counts(seed)
    cal = pyfusion.fit_sphere(raw)
    o_ref, g_ref = paper_objective_fit(raw.astype(np.float32))
    np.testing.assert_allclose(cal.gain, g_ref, rtol=3e-6)
    assert np.max(np.abs(cal.offset - o_ref) * g_ref) < 3e-6  # in units of G
    # The refinement is what makes it the paper's optimum: the linear
    # reparametrisation alone is measurably off.
    lin = pyfusion.fit_sphere(raw, iterations=0)
    assert np.max(np.abs(lin.gain / g_ref - 1.0)) > 10 * np.max(np.abs(cal.gain / g_ref - 1.0))


def test_sphere_any_unit_and_field():
    # Scaled input (m/s^2) with G = 9.80665 gives the same fit as counts.
    raw, o, g = sim.acc_rest_counts(11)
    ms2 = raw * (9.80665 / ACC_LSB_PER_G)
    cal = pyfusion.fit_sphere(ms2, field=9.80665)
    c = cal.apply(ms2)
    assert abs(np.mean(np.linalg.norm(c, axis=1)) - 9.80665) < 9.80665 * 1e-3
    ref = pyfusion.fit_sphere(raw)
    np.testing.assert_allclose(cal.offset * ACC_LSB_PER_G / 9.80665, ref.offset, atol=0.05)


def test_sphere_magnetometer_with_overflow_rows():
    rng = np.random.default_rng(5)
    rot = Rotation.random(600, random_state=rng)
    s = np.diag([1.04, 0.96, 1.0])
    m = mag_counts(rot, s, rng)
    m[[3, 50, 400], [0, 2, 1]] = -4096.0  # HMC5883L overflow on one axis
    cal = pyfusion.fit_sphere(m, field=1.0, reject=-4096)
    assert cal.quality.n == 597 and cal.quality.n_rejected == 3
    clean = np.delete(m, [3, 50, 400], axis=0)
    # The rejected rows leave no trace: identical to the fit without them.
    ref = pyfusion.fit_sphere(clean, field=1.0, prior=_auto_prior(clean))
    same = pyfusion.fit_sphere(m, field=1.0, reject=-4096, prior=_auto_prior(clean))
    assert np.array_equal(ref.offset, same.offset) and np.array_equal(ref.gain, same.gain)
    g_true = 1.0 / (MAG_FIELD_G * MAG_LSB_PER_G * np.diag(s))
    assert np.max(np.abs(cal.gain / g_true - 1.0)) < 2e-3
    assert np.max(np.abs(cal.offset + HARD_IRON_LSB) * g_true) < 2e-3
    # Without reject the -4096 rows are taken as data: three outliers 7 field
    # radii away dominate U, and the fit is refused (the residual; with the
    # residual limit lifted, for coverage: the fitted sphere is huge, so the
    # true samples all lie in a small cap of it).
    with pytest.raises(CalibrationError) as ei:
        pyfusion.fit_sphere(m, field=1.0)
    assert ei.value.status == CalibStatus.E_CALIB_RESIDUAL
    with pytest.raises(CalibrationError) as ei:
        pyfusion.fit_sphere(m, field=1.0, max_rms_pct=1e3)
    assert ei.value.status in (CalibStatus.E_CALIB_COVERAGE, CalibStatus.E_CALIB_SHAPE)


def _auto_prior(m):
    lo, hi = m.min(axis=0), m.max(axis=0)
    return (0.5 * (lo + hi), float(np.mean(0.5 * (hi - lo))))


# ---- ellipsoid fit --------------------------------------------------------------

def heading_errors_deg(cal, s):
    """Worst-case heading error over 72 yaws x 5 tilts, noise-free samples so
    only the calibration's error shows: the calibrated body field rotated to
    the earth frame with the true attitude must point to magnetic north (+y)."""
    errs = []
    for roll, pitch in [(0, 0), (30, 0), (-30, 0), (0, 30), (0, -30)]:
        yaws = np.arange(0.0, 360.0, 5.0)
        rot = Rotation.from_euler("ZYX", np.c_[yaws, np.full_like(yaws, pitch), np.full_like(yaws, roll)],
                                  degrees=True)
        c = cal.apply(mag_counts(rot, s))
        h = rot.apply(c)
        errs.append(np.degrees(np.arctan2(h[:, 0], h[:, 1])))
    return np.max(np.abs(np.concatenate(errs)))


def test_soft_iron_heading_ellipsoid_vs_sphere():
    # 5 % cross-coupling (all three off-diagonals 0.05) plus +-3 % gains and
    # hard iron; 500 noisy calibration samples over random attitudes.
    # The axis-aligned fit leaves up to ~7 deg, the ellipsoid ~0.3 (docs/sensors.md).
    rng = np.random.default_rng(7)
    s = sim.soft_iron_matrix(0.05)
    m = mag_counts(Rotation.random(500, random_state=rng), s, rng)
    sph = pyfusion.fit_sphere(m, field=1.0)
    ell = pyfusion.fit_ellipsoid(m, field=1.0)
    e_sph = heading_errors_deg(sph, s)
    e_ell = heading_errors_deg(ell, s)
    assert e_sph > 3.0, e_sph   # "several degrees"
    assert e_ell < 0.5, e_ell
    # The ellipsoid recovers the soft-iron matrix: W = (G S)^-1 (S symmetric).
    w_true = np.linalg.inv(s) / (MAG_FIELD_G * MAG_LSB_PER_G)
    assert np.max(np.abs(ell.matrix - w_true)) / np.max(np.abs(w_true)) < 5e-3
    np.testing.assert_allclose(ell.matrix, ell.matrix.T, rtol=0, atol=0)
    # and the residual tells the models apart.
    assert ell.quality.rms_pct < 0.5 * sph.quality.rms_pct


def test_ellipsoid_refine_matches_float64_optimum():
    # Independent float64 optimum of the same U over (o, symmetric W) by scipy.
    rng = np.random.default_rng(8)
    s = sim.soft_iron_matrix(0.05)
    m = mag_counts(Rotation.random(400, random_state=rng), s, rng).astype(np.float32).astype(float)
    ell = pyfusion.fit_ellipsoid(m, field=1.0)

    iu = np.triu_indices(3)

    def unpack(t):
        w = np.zeros((3, 3))
        w[iu] = t[3:]
        return t[:3], w + np.triu(w, 1).T

    def res(t):
        o, w = unpack(t)
        return np.sum(((m + o) @ w.T) ** 2, axis=1) - 1.0

    x0 = np.r_[ell.offset, ell.matrix[iu]] * (1 + 1e-3)
    r = least_squares(res, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, x_scale="jac")
    o_ref, w_ref = unpack(r.x)
    assert np.max(np.abs(ell.matrix - w_ref)) / np.max(np.abs(w_ref)) < 1e-5
    assert np.max(np.abs(ell.offset - o_ref)) * np.max(np.abs(w_ref)) < 1e-5


def test_ellipsoid_on_sphere_data_is_diagonal():
    raw, o, g = sim.acc_rest_counts(3)
    ell = pyfusion.fit_ellipsoid(raw)
    sph = pyfusion.fit_sphere(raw)
    off_diag = ell.matrix - np.diag(np.diag(ell.matrix))
    assert np.max(np.abs(off_diag)) / np.max(g) < 2e-3   # noise-level cross terms
    assert np.max(np.abs(ell.offset - sph.offset) * g) < 1e-3


# ---- quality metrics -------------------------------------------------------------

def cap_directions(rng, n, half_angle_deg):
    """Uniform on the spherical cap around +z of the given half-angle."""
    zmin = math.cos(math.radians(half_angle_deg))
    z = rng.uniform(zmin, 1.0, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    r = np.sqrt(1 - z**2)
    return np.c_[r * np.cos(phi), r * np.sin(phi), z]


@pytest.mark.parametrize("half_angle", [180.0, 90.0, 120.0])
def test_coverage_matches_analytic_value(half_angle):
    # For uniform samples on a cap of half-angle a: var(u_z) = (1 - cos a)^2 / 12
    # and var(u_x) = E[1 - u_z^2] / 2; coverage = 3 x the smaller. Sampling
    # error with 4000 samples is about 2 %; tolerance 0.03 absolute.
    rng = np.random.default_rng(21)
    u = cap_directions(rng, 4000, half_angle)
    raw = np.round(u * ACC_LSB_PER_G + rng.normal(size=u.shape) * 20)
    cal = pyfusion.fit_sphere(raw, min_coverage=0.0, max_condition=1e6)
    zmin = math.cos(math.radians(half_angle))
    ez2 = (1 - zmin**3) / (3 * (1 - zmin))
    var_z = (1 - zmin) ** 2 / 12
    var_x = (1 - ez2) / 2
    assert abs(cal.quality.coverage - 3 * min(var_z, var_x)) < 0.03
    assert abs(cal.quality.mean_dir - (1 + zmin) / 2) < 0.03


def test_small_cap_is_refused_for_coverage():
    rng = np.random.default_rng(22)
    u = cap_directions(rng, 600, 60.0)
    raw = np.round(u * ACC_LSB_PER_G + rng.normal(size=u.shape) * 26)
    with pytest.raises(CalibrationError) as ei:
        pyfusion.fit_sphere(raw, max_condition=1e7)
    assert ei.value.status == CalibStatus.E_CALIB_COVERAGE


def test_rms_metric_matches_exact_residual():
    # quality.rms_pct is sqrt(U/n)/2 from moment sums (first order in the
    # residual); the exact per-sample rms from apply must agree within the
    # first-order error (~residual^2) plus the float32 floor of U (~0.01 %).
    for noise in (5.0, 50.0, 300.0):
        rng = np.random.default_rng(int(noise))
        u = sim.uniform_directions(1000, rng)
        raw = np.round(u * ACC_LSB_PER_G + rng.normal(size=u.shape) * noise)
        cal = pyfusion.fit_sphere(raw)
        exact = math.sqrt(np.mean(cal.residual_pct(raw) ** 2))
        assert abs(cal.quality.rms_pct - exact) < 0.015 + 0.03 * exact, (noise, cal.quality.rms_pct, exact)


# ---- bad input ------------------------------------------------------------------

def test_identical_samples_refused():
    raw = np.tile([100.0, -200.0, 16000.0], (300, 1))
    for fit in (pyfusion.fit_sphere, pyfusion.fit_ellipsoid):
        with pytest.raises(CalibrationError) as ei:
            fit(raw)
        assert ei.value.status == CalibStatus.E_CALIB_SINGULAR
        with pytest.raises(CalibrationError) as ei:   # device prior: origin, first sample
            fit(raw, prior=((0, 0, 0), 0.0))
        assert ei.value.status in (CalibStatus.E_CALIB_SINGULAR, CalibStatus.E_CALIB_SHAPE)


def test_planar_samples_refused():
    # A great circle (rotating about one axis only): z never varies.
    rng = np.random.default_rng(3)
    phi = rng.uniform(0, 2 * math.pi, 400)
    raw = np.round(np.c_[np.cos(phi), np.sin(phi), np.zeros_like(phi)] * 16384 + rng.normal(size=(400, 3)) * 26)
    for fit in (pyfusion.fit_sphere, pyfusion.fit_ellipsoid):
        with pytest.raises(CalibrationError) as ei:
            fit(raw)
        assert ei.value.status in (CalibStatus.E_CALIB_SINGULAR, CalibStatus.E_CALIB_COVERAGE)


def test_too_few_samples_refused():
    raw, _, _ = sim.acc_rest_counts(1, n=60)
    with pytest.raises(CalibrationError) as ei:
        pyfusion.fit_sphere(raw)          # default minimum 100
    assert ei.value.status == CalibStatus.E_CALIB_FEW
    with pytest.raises(CalibrationError) as ei:
        pyfusion.fit_ellipsoid(sim.acc_rest_counts(1, n=120)[0])   # default minimum 150
    assert ei.value.status == CalibStatus.E_CALIB_FEW
    assert pyfusion.fit_sphere(raw, min_samples=50).quality.n == 60


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1e39])
def test_non_finite_samples_raise_in_python(bad):
    raw, _, _ = sim.acc_rest_counts(2)
    raw[17, 1] = bad
    with pytest.raises(ValueError, match="samples: row 17"):
        pyfusion.fit_sphere(raw)


def test_c_accumulator_rejects_bad_samples_untouched():
    core = _calib.FitCore(0.0, 0.0, 0.0, 1.0, -4096.0)
    assert core.add(0.1, 0.2, 0.9) == 0
    before = core.moments()
    for s, code in [((np.nan, 0, 0), "E_CALIB_SAMPLE"), ((0, np.inf, 0), "E_CALIB_SAMPLE"),
                    ((0, 0, -np.inf), "E_CALIB_SAMPLE"), ((1e6, 0, 0), "E_CALIB_SAMPLE"),
                    ((-4096.0, 3, 4), "E_CALIB_OVERFLOW"), ((3, 4, -4096.0), "E_CALIB_OVERFLOW")]:
        assert core.add(*s) == _calib.STATUS_CODES[code]
    assert core.moments() == before and core.n == 1
    assert core.n_nonfinite == 4 and core.n_overflow == 2


def test_all_overflow_refused():
    m = np.full((200, 3), -4096.0)
    with pytest.raises(CalibrationError) as ei:
        pyfusion.fit_sphere(m, reject=-4096)
    assert ei.value.status == CalibStatus.E_CALIB_FEW


def test_argument_errors_name_the_argument():
    raw, _, _ = sim.acc_rest_counts(2)
    with pytest.raises(ValueError, match="samples"):
        pyfusion.fit_sphere(raw[:, :2])
    with pytest.raises(TypeError, match="samples"):
        pyfusion.fit_sphere([["a", "b", "c"]])
    with pytest.raises(ValueError, match="field"):
        pyfusion.fit_sphere(raw, field=0.0)
    with pytest.raises(ValueError, match="min_coverage"):
        pyfusion.fit_ellipsoid(raw, min_coverage=2.0)
    with pytest.raises(ValueError, match="prior"):
        pyfusion.fit_sphere(raw, prior=((0, 0, np.nan), 1.0))


def test_field_beyond_float_range_refused():
    # field = FLT_MAX over unit-radius samples would give infinite gains, a
    # tiny field over large samples subnormal ones (digits lost): both are
    # refused, not returned as a "successful" fit.
    u = sim.uniform_directions(300, np.random.default_rng(0))
    for field, radius in ((3.4e38, 1.0), (1e-38, 1e3)):
        for fit in (pyfusion.fit_sphere, pyfusion.fit_ellipsoid):
            with pytest.raises(CalibrationError) as ei:
                fit(u * radius, field=field)
            assert ei.value.status == CalibStatus.E_CALIB_PARAM
    assert np.all(np.isfinite(pyfusion.fit_sphere(u, field=1e30).gain))


def test_solve_param_errors_are_statuses_in_c():
    core = _calib.FitCore(0.0, 0.0, 0.0, np.nan, np.nan)
    assert core.init_status == 0
    for args in [(0.0, 0, 0.1, 1e4, 8), (1.0, 0, -0.1, 1e4, 8), (1.0, 0, 0.1, 0.5, 8),
                 (1.0, 0, 0.1, 1e4, 1000), (np.nan, 0, 0.1, 1e4, 8), (1.0, 0, 0.1, 1e4, 8, 0.0)]:
        assert core.solve_sphere(*args) == (_calib.STATUS_CODES["E_CALIB_PARAM"], None)
    bad = _calib.FitCore(0.0, np.inf, 0.0, 1.0, np.nan)
    assert bad.init_status == _calib.STATUS_CODES["E_CALIB_PARAM"]
    assert bad.centre == (0.0, 0.0, 0.0)  # initialised with the defaults


# ---- streaming == batch ----------------------------------------------------------

def test_streaming_equals_batch_bitwise():
    # The device adds one sample at a time; pyfusion runs the same C over the
    # array. Same prior -> identical accumulator bytes and parameters.
    raw, _, _ = sim.acc_rest_counts(4, n=700)
    prior = ((0.0, 0.0, 0.0), 0.0)  # the firmware default: origin, first sample
    core = _calib.FitCore(0.0, 0.0, 0.0, 0.0, np.nan)
    for row in raw.astype(np.float32):
        assert core.add(*row) == 0
    st, res = core.solve_sphere(1.0, 0, 0.1, 1e4, 8)
    assert st == 0
    batch = pyfusion.fit_sphere(raw, prior=prior)
    assert tuple(batch.offset) == res["offset"] and tuple(batch.gain) == res["gain"]
    st, res = core.solve_ellipsoid(1.0, 0, 0.1, 1e4, 8)
    batch_e = pyfusion.fit_ellipsoid(raw, prior=prior)
    assert st == 0 and np.array_equal(batch_e.matrix, np.array(res["w"], dtype=np.float32))
    # The batch with its own (midrange) prior agrees to float32 rounding.
    auto = pyfusion.fit_sphere(raw)
    np.testing.assert_allclose(auto.gain, batch.gain, rtol=2e-6)


def test_moment_sums_match_float64():
    # The 35 float32 sums (two-level, blocks of 64) against float64 sums of
    # the same monomials: error bound (64 + n/64) ulp of the sum of |terms|.
    raw, _, _ = sim.acc_rest_counts(6, n=5000)
    m = raw.astype(np.float32)
    core = _calib.FitCore(0.0, 0.0, 0.0, 0.0, np.nan)
    st = np.empty(len(m), np.int8)
    core.add_batch(np.ascontiguousarray(m), st)
    r = np.float32(core.radius)
    x = ((m - np.float32(0)) * (np.float32(1) / r)).astype(np.float64)
    exps = [(i, j, d - i - j) for d in range(5) for i in range(d, -1, -1) for j in range(d - i, -1, -1)]
    terms = np.stack([x[:, 0] ** i * x[:, 1] ** j * x[:, 2] ** k for i, j, k in exps], axis=1)
    ref = terms.sum(axis=0)
    bound = (64 + len(m) / 64 + 8) * 2.0**-24 * np.abs(terms).sum(axis=0)
    assert np.all(np.abs(np.array(core.moments()) - ref) <= bound)


def test_accumulator_size_is_fixed():
    assert _calib.FIT_STATE_SIZE == 320 and _calib.GYRO_STATE_SIZE == 72


# ---- gyro bias, eq. (1)-(2) ------------------------------------------------------

@pytest.mark.parametrize("fs", [250, 500, 1000, 2000])
def test_gyro_bias_is_the_exact_mean(fs):
    raw = sim.gyro_rest_counts(fs, full_scale_dps=fs)
    cal = pyfusion.calibrate_gyro(raw, full_scale_dps=fs)
    mean = raw.astype(np.int64).sum(axis=0) / len(raw)   # exact integer sum, eq. (1)
    np.testing.assert_array_equal(cal.bias_lsb, np.float32(np.float32(raw.astype(np.int64).sum(axis=0)) / np.float32(len(raw))))
    assert np.max(np.abs(cal.bias_lsb - mean)) <= 1e-6 * np.max(np.abs(mean))
    gain = math.radians(1.0) / pyfusion.GYRO_LSB_PER_DPS[fs]
    assert abs(cal.gain_rad_s_lsb - gain) <= 1e-7 * gain
    np.testing.assert_allclose(cal.std_lsb, raw.std(axis=0), rtol=1e-5)
    # eq. (2): the bias-corrected rates average to zero and match float64.
    rate = cal.apply(raw)
    np.testing.assert_allclose(rate, (raw - cal.bias_lsb) * gain, rtol=0, atol=1e-6 * gain * 32768)
    assert np.all(np.abs(rate.mean(axis=0)) < 1e-6)
    np.testing.assert_allclose(np.degrees(cal.bias_rad_s), [3.1, -12.5, 0.7], atol=0.02)


def test_gyro_refuses_motion():
    raw = sim.gyro_rest_counts(1)
    # A slow 1 deg/s swing on x during the last half: the spread gives it away.
    t = np.arange(len(raw)) / 200.0
    moving = raw.astype(float)
    moving[:, 0] += 131.0 * 1.0 * np.sin(2 * math.pi * 0.5 * t)
    with pytest.raises(CalibrationError) as ei:
        pyfusion.calibrate_gyro(np.round(moving))
    assert ei.value.status == CalibStatus.E_CALIB_MOTION
    # Data-sheet noise (0.05 deg/s) at the finest and the coarsest scale passes.
    pyfusion.calibrate_gyro(sim.gyro_rest_counts(2, full_scale_dps=250), full_scale_dps=250)
    pyfusion.calibrate_gyro(sim.gyro_rest_counts(2, full_scale_dps=2000), full_scale_dps=2000)


def test_gyro_refuses_saturation_and_few():
    raw = sim.gyro_rest_counts(3)
    raw[10, 2] = 32767
    with pytest.raises(CalibrationError) as ei:
        pyfusion.calibrate_gyro(raw)
    assert ei.value.status == CalibStatus.E_CALIB_MOTION
    with pytest.raises(CalibrationError) as ei:
        pyfusion.calibrate_gyro(sim.gyro_rest_counts(3, n=150))
    assert ei.value.status == CalibStatus.E_CALIB_FEW
    with pytest.raises(ValueError, match="raw"):
        pyfusion.calibrate_gyro(np.full((300, 3), 0.5))
    with pytest.raises(ValueError, match="full_scale_dps"):
        pyfusion.calibrate_gyro(sim.gyro_rest_counts(3), full_scale_dps=300)


def test_gyro_variance_is_exact_at_the_limits():
    # Extreme values: sums of squares near 2^46 stay exact (no float rounding
    # in the variance numerator): alternating -32767 / 32766 has a known std.
    core = _calib.GyroCore(0, 1e6, 2)
    for k in range(65536):
        v = -32767 if k % 2 else 32766
        assert core.add(v, k % 2, 1 - k % 2) == 0
    assert core.add(0, 0, 0) == _calib.STATUS_CODES["E_CALIB_FULL"]
    st, res = core.solve()
    assert st == 0
    assert res["std_lsb"][0] == pytest.approx(32766.5, rel=1e-6)
    assert res["std_lsb"][1] == 0.5 and res["std_lsb"][2] == 0.5
    assert res["bias_lsb"][0] == -0.5


# ---- C header ---------------------------------------------------------------------

def test_c_header_compiles_and_applies_bit_exact(tmp_path):
    """The header pyfusion writes, compiled with the C module (host gcc, the
    project's flags) into tests/c/calib_header_probe.c: every calibrated
    vector bit for bit what the Python objects give."""
    cc = need("gcc")
    raw, _, _ = sim.acc_rest_counts(9)
    rng = np.random.default_rng(9)
    mag = mag_counts(Rotation.random(400, random_state=rng), sim.soft_iron_matrix(0.05), rng)
    gyro = pyfusion.calibrate_gyro(sim.gyro_rest_counts(9))
    acc = pyfusion.fit_sphere(raw)
    mg = pyfusion.fit_ellipsoid(mag)
    hdr = pyfusion.c_header({"CAL_GYRO": gyro, "CAL_ACC": acc, "CAL_MAG": mg})
    (tmp_path / "cal.h").write_text(hdr)
    probe_a, probe_m = raw[:5].astype(np.float32), mag[:5].astype(np.float32)
    probe_g = sim.gyro_rest_counts(10)[:5]
    lines = ["%s %s %d %d %d" % (" ".join("%08x" % u for u in a.view(np.uint32)),
                                 " ".join("%08x" % u for u in mm.view(np.uint32)), *g)
             for a, mm, g in zip(probe_a, probe_m, probe_g)]
    warn = [w for w in csrc_flags("warnings.flags") if w != "-Wconversion"]
    exe = tmp_path / "probe"
    subprocess.run([cc, *csrc_flags("numerics.flags"), *warn, "-O2", "-I", str(tmp_path), "-I", CSRC,
                    os.path.join(C_HARNESS, "calib_header_probe.c"), os.path.join(CSRC, "pf_calib.c"),
                    os.path.join(CSRC, "pf_linalg.c"), "-o", str(exe), "-lm"], check=True)
    out = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True, text=True,
                         check=True).stdout.split("\n")
    want = []
    for a, mm, g in zip(probe_a, probe_m, probe_g):
        for v in (acc.apply(a[None]), mg.apply(mm[None]), gyro.apply(g[None])):
            want.append(" ".join("%08x" % x for x in v.astype(np.float32).view(np.uint32)[0]))
    assert len(want) == 15 and out[: len(want)] == want


# ---- pose sets a user really produces ------------------------------------------

def test_single_pose_cloud_refused_by_residual():
    # Samples from one pose only (a device left lying): noise and vibration
    # make a small cloud, and a tiny sphere through the cloud has directions
    # that look spread about its own centre. The residual gives it away.
    rng = np.random.default_rng(40)
    raw = np.round(np.array([120.0, -340.0, 16500.0]) + rng.normal(size=(2000, 3)) * 200.0)
    for fit in (pyfusion.fit_sphere, pyfusion.fit_ellipsoid):
        with pytest.raises(CalibrationError) as ei:
            fit(raw)
        assert ei.value.status in (CalibStatus.E_CALIB_RESIDUAL, CalibStatus.E_CALIB_SINGULAR,
                                   CalibStatus.E_CALIB_SHAPE)


def test_real_single_pose_recording_refused():
    # BROAD trial 07's rest phases: the IMU lay in one pose (real data).
    d = recording("07_undisturbed_fast_rotation_B.npz")
    acc = d["acc"][~d["movement"]]
    with pytest.raises(CalibrationError) as ei:
        pyfusion.fit_sphere(acc, field=9.80665)
    assert ei.value.status in (CalibStatus.E_CALIB_RESIDUAL, CalibStatus.E_CALIB_COVERAGE,
                               CalibStatus.E_CALIB_SINGULAR)


def test_real_calibrated_magnetometer_fits_near_identity():
    # BROAD trial 02 (slow rotations, clean field): the recording's
    # magnetometer is already calibrated (uT), so the fit must accept it and
    # stay near the identity. The indoor field is not homogeneous (README of
    # the data): the residual is ~1.8 % and the gains within ~2.5 % of 1.
    mag = recording("02_undisturbed_slow_rotation_B.npz")["mag"]
    field = float(np.median(np.linalg.norm(mag, axis=1)))
    cal = pyfusion.fit_ellipsoid(mag, field=field)
    assert cal.quality.rms_pct < 3.0 and cal.quality.coverage > 0.15
    assert np.max(np.abs(cal.matrix - np.eye(3))) < 0.04
    assert np.max(np.abs(cal.offset)) < 0.03 * field


def test_six_position_calibration():
    # The classic six-position accelerometer calibration (+-x, +-y, +-z, 80
    # samples each): determines the paper's 6 parameters, not the 9 of the
    # ellipsoid (cross terms are unobservable from axis-aligned poses).
    rng = np.random.default_rng(41)
    poses = np.repeat(np.vstack([np.eye(3), -np.eye(3)]), 80, axis=0)
    raw, o, g = sim.acc_rest_counts(41, directions=poses)
    cal = pyfusion.fit_sphere(raw)
    assert np.max(np.abs(cal.offset - o) * g) * 100 < 0.2
    assert np.max(np.abs(cal.gain / g - 1)) * 100 < 0.1
    with pytest.raises(CalibrationError) as ei:
        pyfusion.fit_ellipsoid(raw)
    assert ei.value.status in (CalibStatus.E_CALIB_SINGULAR, CalibStatus.E_CALIB_SHAPE)
    del rng


def test_prior_only_changes_conditioning():
    # The sums are taken about a prior centre. The firmware default (origin,
    # first sample's distance) is right for accelerometers; with hard iron
    # twice the field it costs conditioning (measured 1.6e3 vs 7) and digits
    # (gain 2e-5 vs 1e-7 from the float64 optimum), and at 4x the field the
    # default max_condition 1e4 refuses it: give the previous offset as prior.
    rng = np.random.default_rng(3)
    m = np.round(sim.uniform_directions(1000, rng) * 590 + rng.normal(size=(1000, 3)) * 2
                 + np.array([0.6, -0.7, 0.4]) * 590 * 2.0)
    o_ref, g_ref = paper_objective_fit(m.astype(np.float32))
    dev = pyfusion.fit_sphere(m, prior=((0, 0, 0), 0.0))
    good = pyfusion.fit_sphere(m, prior=(-o_ref, 590.0))
    assert dev.quality.condition > 100 * good.quality.condition
    assert np.max(np.abs(good.gain / g_ref - 1)) < 3e-6
    assert np.max(np.abs(dev.gain / g_ref - 1)) < 1e-4
    far = m + np.array([0.6, -0.7, 0.4]) * 590 * 2.0
    with pytest.raises(CalibrationError) as ei:
        pyfusion.fit_sphere(far, prior=((0, 0, 0), 0.0))
    assert ei.value.status == CalibStatus.E_CALIB_SINGULAR
    assert pyfusion.fit_sphere(far).quality.condition < 20


# ---- exact recovery, any parameters (property) --------------------------------------

from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale_exp=st.integers(-6, 6),
       spread=st.floats(0.0, 0.4), offset_radii=st.floats(0.0, 5.0), diagonal=st.booleans())
def test_noise_free_samples_give_exact_parameters(seed, scale_exp, spread, offset_radii, diagonal):
    # Samples exactly on an ellipsoid c = W (m + o), |c| = 1: both fits must
    # return (o, W) to float32 accuracy for any unit (radius 10^scale_exp),
    # gains within a factor 1.5, offsets up to 5 radii (batch prior), cross
    # terms up to 0.4 * spread. Tolerance 2e-5 relative: about 150 ulp,
    # the condition (up to ~50 here) times the rounding of the sums.
    rng = np.random.default_rng(seed)
    radius = 10.0 ** scale_exp
    a = np.diag(rng.uniform(1.0 - spread, 1.0 + spread, 3))
    if not diagonal:
        k = rng.uniform(-0.4, 0.4, 3) * spread
        a[0, 1] = a[1, 0] = k[0]
        a[0, 2] = a[2, 0] = k[1]
        a[1, 2] = a[2, 1] = k[2]
    w = a / radius                       # c = W (m + o)
    o = -rng.normal(size=3) / math.sqrt(3) * offset_radii * radius
    u = sim.uniform_directions(300, rng)
    m = (np.linalg.solve(w, u.T).T - o).astype(np.float32)
    if diagonal:
        cal = pyfusion.fit_sphere(m)
        np.testing.assert_allclose(cal.gain, np.diag(w), rtol=2e-5)
    else:
        cal = pyfusion.fit_ellipsoid(m)
        assert np.max(np.abs(cal.matrix - w)) < 2e-5 * np.max(np.abs(w))
    assert np.max(np.abs(cal.offset - o)) < 2e-5 * radius
    assert cal.quality.rms_pct < 0.05   # float32 floor of U, ~0.01 %


def test_centring_and_scaling_is_what_makes_float32_work():
    # In raw counts the normal matrix is far beyond float32's 1/eps
    # (~1.7e7). The same constrained linear problem as the C solve (trace 1,
    # z^2 eliminated) built in float64 from raw accelerometer counts, against
    # the condition the C module reports after centring and scaling.
    raw, _, _ = sim.acc_rest_counts(0)
    x, y, z = raw.T.astype(np.float64)
    f = np.c_[x * x - z * z, y * y - z * z, x, y, z, np.ones_like(x)]
    ev = np.linalg.eigvalsh(f.T @ f)
    assert ev[-1] / ev[0] > 1e12
    for prior in (None, ((0.0, 0.0, 0.0), 0.0)):   # batch and firmware default
        assert pyfusion.fit_sphere(raw, prior=prior).quality.condition < 20


def test_affine_form_equals_each_model():
    """pf_calib_affine_t (c = M (raw - b), the stored form of every sensor)
    gives bit for bit what each model's own apply gives: b = -offset makes
    raw - b the same IEEE sum as raw + offset, and the zero entries of M add
    exact zeros."""
    gyr = sim.gyro_rest_counts(3)
    gcal = pyfusion.calibrate_gyro(gyr)
    b, m = gcal.affine()
    assert np.array_equal(b, np.asarray(gcal.bias_lsb, np.float32).astype(np.float64))
    assert np.array_equal(m, np.eye(3) * np.float32(gcal.gain_rad_s_lsb))
    assert np.array_equal(gcal.apply_affine(gyr), gcal.apply(gyr))
    acc = sim.acc_rest_counts(4)[0]
    for cal in (pyfusion.fit_sphere(acc), pyfusion.fit_ellipsoid(acc)):
        b, m = cal.affine()
        assert np.array_equal(b, -np.asarray(cal.offset, np.float32).astype(np.float64))
        assert np.array_equal(cal.apply_affine(acc), cal.apply(acc))
