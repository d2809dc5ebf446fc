"""Accuracy on real recordings: the robust mode over the seven BROAD
development trials ($PF_BROAD_DIR, by default shared/data/broad_dev beside
the repository), scored with the benchmark's own measure (bench/broad.py,
through conftest.broad), plus independent checks of that measure.

The full trials run (about 370k samples, well under a second in C), so no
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

# The seven recordings the defaults were first chosen on (the data README
# names them); the others of the directory are not scored here.
FIRST_SEVEN = ("02", "07", "11", "16", "25", "31", "33")
# Measured with the defaults (bench/accuracy.py): mean over the seven trials.
MEASURED = {"total": 1.351, "heading": 1.135, "inclination": 0.648}
MEASURED_6AXIS_INCL = 0.651
# Margin for harmless numerical changes (operation order, a cheaper
# normalisation): 0.15 deg total/heading, 0.05 deg inclination, about 10 %
# and 8 % of the figures; a real regression (a broken mechanism) costs far
# more (without magnetic disturbance rejection: 2.21 total; without the
# rest bias estimate: 2.66 total, 0.78 inclination).
MARGIN = {"total": 0.15, "heading": 0.15, "inclination": 0.05}
FLOOR = {"total": 3.0, "inclination": 1.0}
# The VQF 2.1.2 figures of the data README (defaults, the same seven).
VQF = {"total": 1.91, "heading": 1.76, "inclination": 0.65}


@pytest.fixture(scope="module")
def trials():
    if not DATA.is_dir() or not any(DATA.glob("*.npz")):
        if os.environ.get("CI") == "true":
            pytest.fail("BROAD development data missing at %s (CI needs shared/ beside the repo)"
                        % DATA)
        pytest.skip("BROAD development data not found at %s" % DATA)
    out = []
    for name, d in load_broad(DATA):
        if name[:2] not in FIRST_SEVEN:
            continue
        f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
        out.append((name, f32(d["gyr"]), f32(d["acc"]), f32(d["mag"]), d["quat"],
                    d["movement"].astype(bool), float(d["rate"])))
    assert [t[0][:2] for t in out] == list(FIRST_SEVEN)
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


def test_robust_mode_on_the_development_recordings(build, trials):
    errs = [_run(t, _fusion.MODE_ROBUST, mod=build.core) for t in trials]
    mean = {k: float(np.mean([e[k] for e in errs])) for k in MEASURED}
    for k in MEASURED:
        assert mean[k] < MEASURED[k] + MARGIN[k], (k, mean[k])
    assert mean["total"] < FLOOR["total"] and mean["inclination"] < FLOOR["inclination"]
    # No trial is left behind: each one under the floor for the mean.
    for t, e in zip(trials, errs):
        assert e["total"] < FLOOR["total"], (t[0], e)
    # At or better than VQF with its defaults on the same seven, within the
    # margin (measured: 1.35 / 1.14 / 0.648 against 1.91 / 1.76 / 0.648).
    assert mean["total"] < VQF["total"] and mean["heading"] < VQF["heading"]
    assert mean["inclination"] < VQF["inclination"] + MARGIN["inclination"]


def test_robust_mode_six_axis_inclination(build, trials):
    """6-axis (update_imu only): judged on inclination, as the README says."""
    incl = np.mean([_run(t, _fusion.MODE_ROBUST, nine_axis=False, mod=build.core)["inclination"]
                    for t in trials])
    assert incl < MEASURED_6AXIS_INCL + MARGIN["inclination"]


def test_paper_mode_is_far_behind(trials):
    """The paper's method as printed, with the best alpha the issue found
    (0.0005 at 285 Hz): about 9 deg total (9.19 measured here, 9.1 in the
    issue's independent float64 implementation). The robust mode is more
    than four times better on the same data."""
    errs = [_run(t, _fusion.MODE_PAPER, alpha=0.0005) for t in trials]
    rob = [_run(t, _fusion.MODE_ROBUST) for t in trials]
    assert np.mean([e["total"] for e in errs]) > 4.0 * np.mean([e["total"] for e in rob])


@pytest.mark.parametrize("mode,nine_axis,alpha", [(_fusion.MODE_ROBUST, True, 0.01),
                                                  (_fusion.MODE_ROBUST, False, 0.01),
                                                  (_fusion.MODE_PAPER, True, 0.0005)],
                         ids=["robust", "robust-6axis", "paper"])
def test_fixed_point_scores_as_the_float_path(trials, mode, nine_axis, alpha):
    """The PF_FIXED=1 build (what a Cortex-M3 runs by default) on the same
    seven recordings: every trial's total, heading and inclination RMSE
    within 0.01 deg of the float build's (measured, largest over the trials
    and measures: robust 8.4e-5, robust 6-axis 3.0e-5, paper 9.6e-5 deg)."""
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
    rate's figures: measured 1.40 total, 0.68 inclination (71 Hz: 1.54,
    0.79). Bounds: the full-rate bounds plus 0.1 deg."""
    res = []
    for name, g, a, m, qr, mv, rate in trials:
        n = (len(g) // 2) * 2
        gd = np.ascontiguousarray(g[:n].reshape(-1, 2, 3).mean(axis=1), np.float32)
        ad, md = np.ascontiguousarray(a[1:n:2]), np.ascontiguousarray(m[1:n:2])
        core = build.core.FusionCore(2.0 / rate, 0.01, float("nan"), mode=_fusion.MODE_ROBUST)
        k = len(gd)
        q, st = np.zeros((k, 4), np.float32), np.zeros(k, np.int8)
        core.update_batch(gd, ad, md, np.ones(k, np.uint8), q, st)
        res.append(broad_errors(q, qr[1:n:2], mv[1:n:2]))
    assert np.mean([e["total"] for e in res]) < MEASURED["total"] + MARGIN["total"] + 0.1
    assert np.mean([e["inclination"] for e in res]) < (MEASURED["inclination"]
                                                       + MARGIN["inclination"] + 0.1)
