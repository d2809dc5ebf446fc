"""Accuracy on real recordings: the robust mode over the fifteen BROAD
development trials ($PF_BROAD_DIR, by default shared/data/broad_dev beside
the repository), scored with the benchmark's own measure (bench/broad.py,
through conftest.broad) on the first seven, the added eight and all
fifteen, over both builds, plus independent checks of that measure.

The full trials run (about 800k samples, about a second in C), so no
decimation is needed. Bounds: the figures measured when the defaults were
chosen (bench/results/accuracy.md) plus a stated margin, and the issue's
floor (3.0 deg total, 1.0 deg inclination) which must hold regardless.
Locally the data may be absent (skip); under CI=true it must be there.
"""
import math
import os

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import broad
from pyfusion import _fusion, _fusion_fx

broad_errors, error_angles, load_broad = broad().broad_errors, broad().error_angles, broad().load_broad
DATA = broad().broad_dir()

# The seven recordings the defaults were first chosen on, and the eight
# added later (the data README names both): each set is held to its own
# bounds, so a change fitted to one set and lost on the other shows.
FIRST_SEVEN = ("02", "07", "11", "16", "25", "31", "33")
ADDED_EIGHT = ("01", "04", "08", "15", "21", "26", "29", "35")
# Measured with the defaults (bench/accuracy.py, bench/results/accuracy.md):
# mean over each set, 9-axis total / heading / inclination and 6-axis
# inclination.
MEASURED = {
    "first": {"total": 1.139, "heading": 1.017, "inclination": 0.454, "incl6": 0.454},
    "added": {"total": 1.736, "heading": 1.547, "inclination": 0.654, "incl6": 0.653},
    "all": {"total": 1.457, "heading": 1.300, "inclination": 0.561, "incl6": 0.560},
}
# The magnetically disturbed recordings one by one (9-axis total, the same
# measurement): moved past a stationary magnet (29, 31), a magnet riding
# along 2 and 4 cm from the sensor (33, 35). Held each with the margin, so
# that a better mean cannot hide one of them getting worse.
MEASURED_MAGNETIC = {"29": 1.44, "31": 1.00, "33": 1.54, "35": 1.04}
# The same four when the accuracy issue was filed (9f3aed9): none may be
# worse than then.
MAGNETIC_AT_FILING = {"29": 2.10, "31": 1.47, "33": 1.77, "35": 2.43}
# Margin for harmless numerical changes (operation order, a cheaper
# normalisation; the fixed-point build differs by less than 0.004 deg on
# any trial): 0.04 deg total/heading, 0.015 deg inclination, 2 to 3 % of
# the figures. A real regression costs more: the magnetometer sample's age
# not learned, +0.25 heading on all fifteen; the gyro's scale not learned,
# +0.07 inclination; the earlier 3rd-order loop, +0.07 inclination; the
# bias in motion against R instead of R of the low-passed attitude, +0.09
# inclination; without magnetic disturbance rejection, +0.4 total; a
# disturbance longer than the suspension used again at half gain, not
# weighted by its size, +2.0 total on 33.
MARGIN = {"total": 0.04, "heading": 0.04, "inclination": 0.015, "incl6": 0.015}
FLOOR = {"total": 3.0, "inclination": 1.0}
# The targets (all fifteen, the same defaults for every recording):
# 9-axis total / heading / inclination, 6-axis inclination; and on the added
# eight alone each of the three no worse than VQF's.
TARGET_ALL = {"total": 1.80, "heading": 1.60, "inclination": 0.75, "incl6": 0.75}
# VQF 2.1.2 with its defaults on the same sets (bench/accuracy.py runs it).
VQF = {"first": {"total": 1.908, "heading": 1.760, "inclination": 0.648},
       "added": {"total": 2.252, "heading": 2.010, "inclination": 0.952},
       "all": {"total": 2.091, "heading": 1.893, "inclination": 0.810}}
SETS = {"first": FIRST_SEVEN, "added": ADDED_EIGHT, "all": FIRST_SEVEN + ADDED_EIGHT}


@pytest.fixture(scope="module")
def trials():
    if not DATA.is_dir() or not any(DATA.glob("*.npz")):
        if os.environ.get("CI") == "true":
            pytest.fail("BROAD development data missing at %s (CI needs shared/ beside the repo)"
                        % DATA)
        pytest.skip("BROAD development data not found at %s" % DATA)
    out = []
    for name, d in load_broad(DATA):
        f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
        out.append((name, f32(d["gyr"]), f32(d["acc"]), f32(d["mag"]), d["quat"],
                    d["movement"].astype(bool), float(d["rate"])))
    assert sorted(t[0][:2] for t in out) == sorted(FIRST_SEVEN + ADDED_EIGHT)
    return out


def _run(trial, mode, nine_axis=True, alpha=0.01, mod=_fusion):
    name, g, a, m, qr, mv, rate = trial
    core = mod.FusionCore(1.0 / rate, alpha, float("nan"), mode=mode)
    assert core.init_status == 0
    n = len(g)
    q = np.zeros((n, 4), np.float32)
    st = np.zeros(n, np.int8)
    use = np.full(n, 1 if nine_axis else 0, np.uint8)
    core.update_batch(g, a, m, use, q, st)
    return broad_errors(q, qr, mv)


def _set_means(trials, errs, ids, keys=("total", "heading", "inclination")):
    sel = [e for t, e in zip(trials, errs) if t[0][:2] in ids]
    return {k: float(np.mean([e[k] for e in sel])) for k in keys}


_ERRS = {}


def _robust_errors(trials, mod, nine_axis):
    """Each trial's errors with the robust defaults, run once per build and
    sensor set for the three sets' tests."""
    key = (mod.__name__, nine_axis)
    if key not in _ERRS:
        _ERRS[key] = [_run(t, _fusion.MODE_ROBUST, nine_axis, mod=mod) for t in trials]
    return _ERRS[key]


@pytest.mark.parametrize("which", ["first", "added", "all"])
def test_robust_mode_on_the_development_recordings(build, trials, which):
    """Each set's mean within its measured figure plus the margin."""
    errs = _robust_errors(trials, build.core, True)
    mean = _set_means(trials, errs, SETS[which])
    for k in mean:
        assert mean[k] < MEASURED[which][k] + MARGIN[k], (which, k, mean[k])
    assert mean["total"] < FLOOR["total"]
    # ahead of VQF on every set and measure
    for k in mean:
        assert mean[k] < VQF[which][k], (which, k, mean[k], VQF[which][k])
    if which == "all":
        for k in mean:
            assert mean[k] <= TARGET_ALL[k], (k, mean[k])
        for t, e in zip(trials, errs):  # no trial left far behind
            assert e["total"] < 2.0 * FLOOR["total"], (t[0], e)


def test_robust_mode_on_the_magnetic_recordings(build, trials):
    """Each magnetically disturbed recording within its measured figure plus
    the margin, and no worse than when the accuracy issue was filed."""
    errs = _robust_errors(trials, build.core, True)
    seen = 0
    for t, e in zip(trials, errs):
        if t[0][:2] in MEASURED_MAGNETIC:
            seen += 1
            assert e["total"] < MEASURED_MAGNETIC[t[0][:2]] + MARGIN["total"], (t[0], e)
            assert e["total"] <= MAGNETIC_AT_FILING[t[0][:2]], (t[0], e)
    assert seen == len(MEASURED_MAGNETIC)


@pytest.mark.parametrize("which", ["first", "added", "all"])
def test_robust_mode_six_axis_inclination(build, trials, which):
    """6-axis (update_imu only): judged on inclination, as the README says."""
    errs = _robust_errors(trials, build.core, False)
    incl = _set_means(trials, errs, SETS[which], ("inclination",))["inclination"]
    assert incl < MEASURED[which]["incl6"] + MARGIN["incl6"], (which, incl)
    assert incl < VQF[which]["inclination"]  # VQF's 6-axis inclination is its 9-axis one
    if which == "all":
        assert incl <= TARGET_ALL["incl6"]


def test_paper_mode_is_far_behind(trials):
    """The paper's method as printed, with the best alpha the issue found
    (0.0005 at 285 Hz): about 9 deg total (9.6 measured here over the
    fifteen; 9.1 in an independent float64 implementation on the first
    seven). The robust mode is more than four times better on the same
    data."""
    errs = [_run(t, _fusion.MODE_PAPER, alpha=0.0005) for t in trials]
    rob = [_run(t, _fusion.MODE_ROBUST) for t in trials]
    assert np.mean([e["total"] for e in errs]) > 4.0 * np.mean([e["total"] for e in rob])


@pytest.mark.parametrize("mode,nine_axis,alpha", [(_fusion.MODE_ROBUST, True, 0.01),
                                                  (_fusion.MODE_ROBUST, False, 0.01),
                                                  (_fusion.MODE_PAPER, True, 0.0005)],
                         ids=["robust", "robust-6axis", "paper"])
def test_fixed_point_scores_as_the_float_path(trials, mode, nine_axis, alpha):
    """The PF_FIXED=1 build (what a Cortex-M3 runs by default) on the same
    fifteen recordings: every trial's total, heading and inclination RMSE
    within 0.01 deg of the float build's (measured, largest over the trials
    and measures: robust 2.1e-4, robust 6-axis 7.7e-6, paper 1.1e-4 deg)."""
    for t in trials:
        fl = _run(t, mode, nine_axis, alpha)
        fx = _run(t, mode, nine_axis, alpha, mod=_fusion_fx)
        for k in (("total", "heading", "inclination") if nine_axis else ("inclination",)):
            assert abs(fx[k] - fl[k]) < 0.01, (t[0], k, fl[k], fx[k])


# ---- the error measure, checked independently ------------------------------

def test_score_against_scipy():
    """total = rotation angle of q conj(r) (scipy's magnitude); inclination
    = the angle by which that error rotation tilts earth z; heading = its
    twist about z (swing-twist with the twist angle from scipy's rotation of
    the twist part). Random rotations; tolerance 1e-9 rad (float64)."""
    rng = np.random.default_rng(0)
    q = Rotation.random(500, random_state=1)
    r = Rotation.random(500, random_state=2)
    # also errors that are small and nearly pure tilt / pure heading
    small = Rotation.from_rotvec(rng.normal(scale=0.05, size=(500, 3)))
    for qe, qr in ((q, r), (small * r, r)):
        e = qe * qr.inv()
        ang = error_angles(_wxyz(qe), _wxyz(qr))
        np.testing.assert_allclose(ang[:, 0], e.magnitude(), atol=1e-9)
        z = e.apply([0.0, 0.0, 1.0])
        np.testing.assert_allclose(ang[:, 2], np.arccos(np.clip(z[:, 2], -1, 1)), atol=1e-7)
        # twist about z: e = twist * swing? Here e = swing * twist with the
        # swing taking z to R_e z; twist = swing^-1 * e, a pure z rotation.
        swing = _swing_to(z)
        twist = swing.inv() * e
        tv = twist.as_rotvec()
        np.testing.assert_allclose(tv[:, :2], 0.0, atol=1e-7)
        np.testing.assert_allclose(ang[:, 1], np.abs(tv[:, 2]), atol=1e-7)


def _wxyz(rot):
    xyzw = rot.as_quat()
    return np.column_stack([xyzw[:, 3], xyzw[:, :3]])


def _swing_to(z):
    """Smallest rotations taking earth z onto the rows of z."""
    axis = np.cross([0.0, 0.0, 1.0], z)
    s = np.linalg.norm(axis, axis=1, keepdims=True)
    ang = np.arctan2(s[:, 0], z[:, 2])
    return Rotation.from_rotvec(axis / np.where(s > 0, s, 1.0) * ang[:, None])


def test_score_of_known_errors():
    """A pure 3 deg heading error and a pure 2 deg tilt, RMSE over the
    movement mask only, NaN reference rows skipped, and q = -q."""
    n = 100
    r = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    h = math.radians(3.0) / 2
    q = np.tile([math.cos(h), 0.0, 0.0, math.sin(h)], (n, 1))
    t = math.radians(2.0) / 2
    q[50:] = [math.cos(t), math.sin(t), 0.0, 0.0]
    q[::7] *= -1.0
    r[10] = np.nan
    mv = np.ones(n, bool)
    e = broad_errors(q, r, mv)
    assert math.isclose(e["heading"], math.sqrt(49 / 99 * 9.0), rel_tol=1e-9)
    assert math.isclose(e["inclination"], math.sqrt(50 / 99 * 4.0), rel_tol=1e-9)
    mv[50:] = False
    e = broad_errors(q, r, mv)
    assert math.isclose(e["total"], 3.0, rel_tol=1e-9) and e["inclination"] < 1e-6
    with pytest.raises(ValueError):
        broad_errors(q, r, np.zeros(n, bool))


def test_same_defaults_at_a_lower_rate(build, trials):
    """Time constants are in seconds: the same defaults at half the rate
    (143 Hz; gyro averaged over each pair of samples, the interval's mean
    rate; acc/mag/reference taken at the pair's end) stay close to the full
    rate's figures on the first seven: measured 1.20 total, 0.48
    inclination (71 Hz, four samples averaged: 1.61, 0.71). Bounds: the
    full-rate bounds plus 0.1 deg."""
    res = []
    for name, g, a, m, qr, mv, rate in trials:
        if name[:2] not in FIRST_SEVEN:
            continue
        n = (len(g) // 2) * 2
        gd = np.ascontiguousarray(g[:n].reshape(-1, 2, 3).mean(axis=1), np.float32)
        ad, md = np.ascontiguousarray(a[1:n:2]), np.ascontiguousarray(m[1:n:2])
        core = build.core.FusionCore(2.0 / rate, 0.01, float("nan"), mode=_fusion.MODE_ROBUST)
        k = len(gd)
        q, st = np.zeros((k, 4), np.float32), np.zeros(k, np.int8)
        core.update_batch(gd, ad, md, np.ones(k, np.uint8), q, st)
        res.append(broad_errors(q, qr[1:n:2], mv[1:n:2]))
    assert np.mean([e["total"] for e in res]) < MEASURED["first"]["total"] + MARGIN["total"] + 0.1
    assert np.mean([e["inclination"] for e in res]) < (MEASURED["first"]["inclination"]
                                                       + MARGIN["inclination"] + 0.1)
