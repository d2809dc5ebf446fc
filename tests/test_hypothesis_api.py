"""Python API fuzzing with hypothesis: whatever array a user passes, the
public functions give a clear TypeError / ValueError or a documented result,
never a crash (a segfault would kill the test run).

Inputs: arbitrary shapes (0-3 dims, empty included), every numpy dtype kind
(bool, signed/unsigned ints, float16/32/64, complex, strings, object),
values including NaN, +-Inf, huge and subnormal numbers, Fortran-ordered,
strided (non-contiguous) and read-only arrays, lists and scalars.
Documented results checked on success: shapes and dtypes as the docstrings
say, statuses from the documented enums, a finite unit attitude from the
filter, finite calibration parameters.

Both builds alike: on the same rows Fusion and FusionFixed take or refuse
the same inputs and give the same statuses (pyfusion.fixed: "the float
build's statuses for every input"), in both modes. Threads: the batch loops
run without the GIL; filters in several threads at once (both builds, both
modes) give bit for bit what the same calls give one after another, so
nothing in the C module is shared between filters.

Example counts are modest for CI (PF_HYPOTHESIS_EXAMPLES, default 200 per
test; deadline off, since the shared CI machine's timing is not behaviour).
"""
import importlib
import math
import os
import threading
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import pyfusion
from conftest import BUILDS
from pyfusion import Fusion, Status
from pyfusion.calib import CalibStatus
from pyfusion.sensors import SensorStatus

EXAMPLES = int(os.environ.get("PF_HYPOTHESIS_EXAMPLES", "200"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much])
CLEAR = (TypeError, ValueError)  # pyfusion.CalibrationError is a ValueError

FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -0.0, 1e-45, 1e-38, 3.4028235e38, 1e39, 1e300, -1e300, 5e-324]),
    st.floats(-20.0, 20.0),
)
DTYPES = st.one_of(
    hnp.floating_dtypes(), hnp.integer_dtypes(), hnp.unsigned_integer_dtypes(),
    hnp.boolean_dtypes(), hnp.complex_number_dtypes(), st.just(np.dtype("U3")),
    st.just(np.dtype(object)),
)


def _elements(dtype):
    if dtype.kind == "f":
        return FLOATS.map(lambda v: dtype.type(v) if math.isfinite(v) and abs(v) < np.finfo(dtype).max
                          else dtype.type(v) if not math.isfinite(v) else dtype.type(np.inf))
    if dtype.kind == "O":
        return st.one_of(st.none(), st.floats(), st.text(max_size=2), st.integers(-5, 5))
    return None  # hypothesis' default elements for the dtype


@st.composite
def arrays(draw, shape=None, dtype=None):
    dt = draw(DTYPES) if dtype is None else np.dtype(dtype)
    shp = draw(hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=6)) if shape is None \
        else shape
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = draw(hnp.arrays(dt, shp, elements=_elements(dt)))
    layout = draw(st.sampled_from(["c", "fortran", "strided", "transposed", "readonly", "list"]))
    if layout == "fortran":
        a = np.asfortranarray(a)
    elif layout == "strided" and a.ndim >= 1:
        big = np.repeat(a, 2, axis=0)
        a = big[::2]  # same values, non-contiguous
    elif layout == "transposed" and a.ndim >= 2:
        a = np.ascontiguousarray(a.T).T
    elif layout == "readonly":
        a = a.copy()
        a.setflags(write=False)
    elif layout == "list" and dt.kind in "fiub":
        return a.tolist()
    return a


def rows_like(width):
    """Arrays that are often, not always, (N, width): the interesting case."""
    return st.one_of(
        arrays(),
        st.integers(0, 40).flatmap(lambda n: arrays(shape=(n, width))),
        st.integers(0, 40).flatmap(lambda n: arrays(shape=(n, width), dtype=np.float64)),
        st.integers(0, 40).flatmap(lambda n: arrays(shape=(n, width), dtype=np.float32)),
    )


def call(fn, *args, **kw):
    """fn(*args) returning (True, result) or (False, exc) for a clear error."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpy's overflow warnings on float32 conversion
        try:
            return True, fn(*args, **kw)
        except CLEAR as exc:
            assert str(exc), f"{type(exc).__name__} without a message"
            return False, exc


def n_rows(x):
    return np.shape(np.asarray(x, dtype=object) if isinstance(x, list) else x)[0]


def unit_finite_rows(q):
    q = np.asarray(q)
    return np.all(np.isfinite(q)) and np.all(np.abs(np.linalg.norm(q, axis=1) - 1.0) <= 1e-5)


STATUS = {int(s) for s in Status}


# Each example draws the build too (float or PF_FIXED=1): both are covered
# for the same number of examples.
BUILD = st.sampled_from(sorted(BUILDS))


def make_fusion(build, robust, dt_s=0.005, alpha=0.02):
    """The build's filter in the paper mode, or the robust one."""
    Fusion = BUILDS[build].Fusion
    return Fusion(dt_s, mode="robust") if robust else Fusion(dt_s, alpha)


_ROBUST = tuple(importlib.import_module("pyfusion._fusion").ROBUST_PARAMS)


@SETTINGS
@given(dt=st.one_of(st.just(0.005), FLOATS),
       tuning=st.dictionaries(st.sampled_from(_ROBUST) if _ROBUST else st.nothing(),
                              st.one_of(FLOATS, st.integers(-2, 2), st.booleans(), st.none()),
                              max_size=4),
       gyr=st.one_of(st.just(np.zeros((20, 3))), st.integers(0, 30).flatmap(
           lambda n: arrays(shape=(n, 3), dtype=np.float64))), build=BUILD)
def test_robust_tuning(dt, tuning, gyr, build):
    """Robust-mode tuning: a clear error, or a filter whose attitude stays a
    finite unit quaternion (denormal time constants would give infinite
    gains: init must refuse or guard them)."""
    ok, f = call(BUILDS[build].Fusion, dt, mode="robust", **tuning)
    if not ok:
        return
    n = n_rows(gyr)
    acc = np.tile([0.3, -0.2, 9.8], (n, 1))
    mag = np.tile([0.0, 20.0, -30.0], (n, 1))
    ok2, res = call(f.update_batch, gyr, acc, mag)
    assert ok2, res
    assert unit_finite_rows(res[0]) and set(res[1].tolist()) <= STATUS


# ---- the filter -----------------------------------------------------------

@SETTINGS
@given(gyr=rows_like(3), acc=rows_like(3), mag=st.one_of(st.none(), rows_like(3)),
       mag_new=st.one_of(st.none(), arrays()), robust=st.booleans(), build=BUILD)
def test_update_batch(gyr, acc, mag, mag_new, robust, build):
    f = make_fusion(build, robust)
    ok, res = call(f.update_batch, gyr, acc, mag, mag_new=mag_new)
    if ok:
        q, status = res
        n = n_rows(gyr)
        assert q.shape == (n, 4) and q.dtype == np.float64
        assert status.shape == (n,) and status.dtype == np.int8
        assert set(status.tolist()) <= STATUS
        assert unit_finite_rows(q)
    # the filter is usable afterwards whatever happened
    assert f.update([0.0, 0.0, 0.0], [0.0, 0.0, 9.8], [0.0, 20.0, -30.0]) in Status
    assert unit_finite_rows(f.quat.reshape(1, 4))


@SETTINGS
@given(gyr=rows_like(3), acc=rows_like(3), mag=st.one_of(st.none(), rows_like(3)),
       mag_new=st.one_of(st.none(), arrays()), robust=st.booleans())
def test_builds_validate_alike(gyr, acc, mag, mag_new, robust):
    """The same arrays: both builds refuse them, or both give a result with
    the same statuses."""
    (ok_f, res_f), (ok_x, res_x) = (call(make_fusion(b, robust).update_batch, gyr, acc, mag,
                                         mag_new=mag_new) for b in ("float", "fixed"))
    assert ok_f == ok_x
    if ok_f:
        assert np.array_equal(res_f[1], res_x[1])


@st.composite
def plausible_or_not(draw):
    """Rows around a resting sensor with some values replaced by edge
    values (NaN, Inf, huge, subnormal, zero)."""
    n = draw(st.integers(1, 60))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    g = rng.normal(0, 0.3, (n, 3))
    a = rng.normal(0, 0.5, (n, 3)) + [0.0, 0.0, 9.8]
    m = rng.normal(0, 2.0, (n, 3)) + [0.0, 25.0, -40.0]
    for arr in (g, a, m):
        k = draw(st.integers(0, n))
        idx = rng.integers(0, n, k)
        arr[idx, rng.integers(0, 3, k)] = [draw(FLOATS) for _ in range(k)]
    with np.errstate(over="ignore", invalid="ignore"):
        return tuple(x.astype(np.float32) for x in (g, a, m))


@SETTINGS
@given(rows=plausible_or_not(), robust=st.booleans(), six=st.booleans())
def test_builds_give_the_same_statuses(rows, robust, six):
    g, a, m = rows
    res = {b: make_fusion(b, robust).update_batch(g, a, None if six else m) for b in BUILDS}
    assert np.array_equal(res["float"][1], res["fixed"][1])
    assert unit_finite_rows(res["fixed"][0])


@SETTINGS
@given(rows=plausible_or_not(), threads=st.integers(2, 6))
def test_filters_in_threads_match_one_after_another(rows, threads):
    g, a, m = rows
    reps = 50  # long enough batches that the threads overlap inside the C loop
    g, a, m = (np.ascontiguousarray(np.tile(x, (reps, 1))) for x in (g, a, m))
    kinds = [(b, r) for b in sorted(BUILDS) for r in (False, True)]
    jobs = [kinds[k % len(kinds)] for k in range(threads)]
    alone = {kind: make_fusion(*kind).update_batch(g, a, m) for kind in set(jobs)}
    out = [None] * threads
    barrier = threading.Barrier(threads)

    def work(k):
        f = make_fusion(*jobs[k])
        barrier.wait()
        out[k] = f.update_batch(g, a, m)

    ts = [threading.Thread(target=work, args=(k,)) for k in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    for k, kind in enumerate(jobs):
        q, s = out[k]
        assert np.array_equal(s, alone[kind][1])
        assert np.array_equal(q.view(np.uint64), alone[kind][0].view(np.uint64))


@SETTINGS
@given(g=st.one_of(arrays(), st.lists(FLOATS, max_size=4), FLOATS, st.none(), st.text(max_size=3)),
       a=st.one_of(arrays(shape=(3,)), st.lists(FLOATS, min_size=3, max_size=3), arrays()),
       m=st.one_of(st.none(), arrays(shape=(3,)), st.lists(FLOATS, min_size=3, max_size=3), arrays()),
       build=BUILD)
def test_update(g, a, m, build):
    f = BUILDS[build].Fusion(0.01, 0.05)
    ok, st_ = call(f.update, g, a, m)
    if ok:
        assert isinstance(st_, Status)
        if m is None:
            assert st_ in (Status.OK, Status.E_GYR, Status.E_ACC)
    assert unit_finite_rows(f.quat.reshape(1, 4))


@SETTINGS
@given(dt=st.one_of(FLOATS, st.integers(-3, 3), st.none(), st.booleans(), st.text(max_size=2)),
       alpha=st.one_of(FLOATS, st.booleans()),
       incl=st.one_of(st.none(), FLOATS), build=BUILD)
def test_fusion_constructor(dt, alpha, incl, build):
    ok, f = call(BUILDS[build].Fusion, dt, alpha, incl)
    if ok:
        assert math.isfinite(f.dt_s) and f.dt_s > 0 and 0.0 <= f.alpha <= 1.0
        ok2, _ = call(f.update_batch, np.ones((5, 3)) * 1e3, np.ones((5, 3)), np.ones((5, 3)) * [1, -1, 2])
        assert ok2
        assert unit_finite_rows(f.quat.reshape(1, 4))


@SETTINGS
@given(q=st.one_of(arrays(), st.lists(FLOATS, max_size=5)), build=BUILD)
def test_set_quat(q, build):
    f = BUILDS[build].Fusion(0.005)
    ok, _ = call(f.set_quat, q)
    assert unit_finite_rows(f.quat.reshape(1, 4))
    if ok:
        assert f.initialised


# ---- Euler and heading -------------------------------------------------------

@SETTINGS
@given(q=rows_like(4), degrees=st.booleans(), build=BUILD)
def test_quat_to_euler_and_heading(q, degrees, build):
    ok, e = call(BUILDS[build].euler, q, degrees=degrees)
    ok_h, h = call(BUILDS[build].heading, q, degrees=degrees)
    assert ok == ok_h
    if not ok:
        return
    single = np.ndim(q) == 1
    n = 1 if single else n_rows(q)
    assert e.shape == ((3,) if single else (n, 3)) and e.dtype == np.float64
    assert np.shape(h) == (() if single else (n,))
    # finite unit rows (in float32) give finite angles in their ranges
    with np.errstate(over="ignore", invalid="ignore"):
        q32 = np.asarray(q, dtype=np.float64).reshape(-1, 4).astype(np.float32).astype(np.float64)
    good = np.all(np.isfinite(q32), axis=1) & (np.abs(np.linalg.norm(q32, axis=1) - 1) < 1e-5)
    e2, h2 = np.reshape(e, (-1, 3))[good], np.reshape(h, (-1,))[good]
    lim = 180.0 if degrees else math.pi
    assert np.all(np.isfinite(e2)) and np.all(np.abs(e2) <= lim * (1 + 1e-6))
    assert np.all(np.abs(e2[:, 1]) <= lim / 2 * (1 + 1e-6))
    assert np.all((h2 >= 0) & (h2 <= 2 * lim * (1 + 1e-6)))


# ---- sensor parsers ------------------------------------------------------------

SENSOR_STATUS = {int(s) for s in SensorStatus}


def byte_inputs(width):
    return st.one_of(
        st.binary(max_size=6 * width + 3),
        arrays(),
        st.integers(0, 8).flatmap(lambda n: arrays(shape=(n, width), dtype=np.uint8)),
        st.integers(0, 8).flatmap(lambda n: arrays(shape=(n, width), dtype=np.int64)),
        st.integers(0, 8).flatmap(lambda n: arrays(shape=(n, width))),
        st.lists(st.integers(-300, 300), max_size=2 * width),
    )


SETTING = st.one_of(st.integers(-3, 9), st.booleans(), FLOATS, st.none(), st.text(max_size=1))


@SETTINGS
@given(buf=byte_inputs(14), gfs=SETTING, afs=SETTING)
def test_mpu6050_parse(buf, gfs, afs):
    ok, r = call(pyfusion.mpu6050_parse, buf, gfs, afs)
    if ok:
        n = r.status.shape[0]
        assert r.acc_m_s2.shape == (n, 3) and r.gyr_rad_s.shape == (n, 3) and r.raw.shape == (n, 7)
        assert set(r.status.tolist()) <= SENSOR_STATUS
        assert np.all(np.isfinite(r.acc_m_s2)) and np.all(np.isfinite(r.gyr_rad_s))
        assert np.array_equal(r.status != 0, r.saturated != 0)


@SETTINGS
@given(buf=byte_inputs(6), gain=SETTING)
def test_hmc5883l_parse(buf, gain):
    ok, r = call(pyfusion.hmc5883l_parse, buf, gain)
    if ok:
        n = r.status.shape[0]
        assert r.mag_ut.shape == (n, 3) and r.raw.shape == (n, 3)
        assert set(r.status.tolist()) <= SENSOR_STATUS
        usable = r.status == 0
        assert np.all(np.isfinite(r.mag_ut[usable])) and np.all(np.isnan(r.mag_ut[~usable]))


@SETTINGS
@given(t_imu=arrays(), t_mag=arrays(), mag=arrays())
def test_mag_hold(t_imu, t_mag, mag):
    ok, r = call(pyfusion.mag_hold, t_imu, t_mag, mag)
    if ok:
        out, new = r
        assert out.shape[1] == 3 and new.shape == (out.shape[0],)


# ---- calibration -------------------------------------------------------------

def calib_samples():
    """Mostly sphere-like clouds (so fits may succeed), corrupted at random."""
    @st.composite
    def cloud(draw):
        n = draw(st.integers(0, 400))
        seed = draw(st.integers(0, 2 ** 32 - 1))
        rng = np.random.default_rng(seed)
        u = rng.standard_normal((n, 3))
        u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
        scale = draw(st.sampled_from([1.0, 1e-30, 1e30, 500.0, 3e38]))
        a = u * scale * rng.uniform(0.8, 1.2, 3) + rng.uniform(-1, 1, 3) * scale * 0.2
        k = draw(st.integers(0, 3))
        if n and k:
            idx = rng.integers(0, n, k)
            a[idx, rng.integers(0, 3, k)] = draw(st.sampled_from([np.nan, np.inf, -4096.0, 1e300]))
        if draw(st.booleans()):
            with np.errstate(over="ignore"):
                a = a.astype(np.float32)
        return a
    return st.one_of(cloud(), rows_like(3))


@SETTINGS
@given(samples=calib_samples(), field=st.one_of(FLOATS, st.just(1.0)),
       reject=st.one_of(st.none(), st.just(-4096.0), FLOATS),
       prior=st.one_of(st.none(), st.tuples(arrays(), FLOATS), st.just(((0, 0, 0), 0.0))),
       kind=st.sampled_from(["sphere", "ellipsoid"]),
       min_cov=st.one_of(st.just(0.1), FLOATS), iterations=st.one_of(st.just(8), st.integers(-2, 200)))
def test_field_fits(samples, field, reject, prior, kind, min_cov, iterations):
    fit = pyfusion.fit_sphere if kind == "sphere" else pyfusion.fit_ellipsoid
    ok, cal = call(fit, samples, field, reject=reject, prior=prior, min_coverage=min_cov,
                   iterations=iterations)
    if not ok:
        if isinstance(cal, pyfusion.CalibrationError):
            assert cal.status in set(CalibStatus) and cal.status != CalibStatus.OK
        return
    params = [cal.offset, cal.gain if kind == "sphere" else cal.matrix]
    assert all(np.all(np.isfinite(p)) for p in params)
    q = cal.quality
    assert all(math.isfinite(v) for v in (q.rms_pct, q.coverage, q.mean_dir, q.condition))
    ok2, out = call(cal.apply, samples)
    if ok2:
        assert out.shape == np.shape(samples)
    assert isinstance(cal.to_c_header("PF_CAL"), str)


@SETTINGS
@given(raw=st.one_of(rows_like(3), st.integers(0, 300).flatmap(
    lambda n: arrays(shape=(n, 3), dtype=np.int16))),
    fs=st.one_of(st.sampled_from([250, 500, 1000, 2000]), st.integers(-5, 3000), FLOATS),
    max_std=st.one_of(st.just(0.25), FLOATS), min_samples=st.one_of(st.just(2), st.integers(-3, 10 ** 6)))
def test_calibrate_gyro(raw, fs, max_std, min_samples):
    ok, cal = call(pyfusion.calibrate_gyro, raw, fs, max_std, min_samples)
    if ok:
        assert np.all(np.isfinite(cal.bias_lsb)) and math.isfinite(cal.gain_rad_s_lsb)
        assert np.all(np.isfinite(cal.apply(np.zeros((2, 3), np.int16))))


def test_strategies_reach_success_and_errors():
    """The property tests above would pass vacuously if every call raised:
    fixed inputs of each kind succeed, and malformed ones raise clearly."""
    f = Fusion(0.005)
    q, s = f.update_batch(np.zeros((4, 3)), np.tile([0, 0, 9.8], (4, 1)), np.tile([0, 20, -30], (4, 1)))
    assert unit_finite_rows(q) and set(s.tolist()) <= STATUS
    for bad in (np.zeros((4, 2)), "abc", np.zeros((4, 3), complex), [[1, 2], [3]]):
        assert call(f.update_batch, bad, np.zeros((4, 3)))[0] is False
    rng = np.random.default_rng(0)
    u = rng.standard_normal((300, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    assert call(pyfusion.fit_ellipsoid, u * [1.1, 0.9, 1.0] + 0.1)[0] is True
    assert call(pyfusion.fit_sphere, u[:3])[0] is False


@SETTINGS
@given(q=arrays())
def test_scipy_order_helpers(q):
    for fn in (pyfusion.to_scipy, pyfusion.from_scipy):
        ok, r = call(fn, q)
        if ok:
            assert r.shape == np.shape(q) and r.dtype == np.float64


_RNG = np.random.default_rng(5)
_U = _RNG.standard_normal((300, 3))
_U /= np.linalg.norm(_U, axis=1, keepdims=True)
_CALS = [pyfusion.fit_sphere(_U * [1.1, 0.9, 1.0] + 0.1), pyfusion.fit_ellipsoid(_U * [1.1, 0.9, 1.0] + 0.1),
         pyfusion.calibrate_gyro(np.round(_RNG.normal(5, 1, (300, 3))).astype(np.int16))]


@SETTINGS
@given(samples=rows_like(3), which=st.integers(0, 2))
def test_calibration_apply(samples, which):
    cal = _CALS[which]
    ok, out = call(cal.apply, samples)
    if ok:
        assert out.shape == (n_rows(samples), 3) and out.dtype == np.float64
    if which < 2:
        ok, r = call(cal.residual_pct, samples)
        if ok:
            assert r.shape == (n_rows(samples),)
