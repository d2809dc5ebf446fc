"""Quaternion maths and eq. (20) against scipy's Rotation (an outside
implementation) and the float64 reference, in both builds: the float Euler
conversion (csrc/pf_euler.c) and the fixed-point one (PF_FIXED=1,
csrc/pf_euler_fx.c), each with the tolerance it states; the float kernels
both extensions share."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import pyfusion
import reference as ref
from conftest import BUILDS, angdiff, f32
from pyfusion import sim


def test_quat_mul_and_rotate_match_scipy(build):
    rng = np.random.default_rng(0)
    a, b = sim.random_quat(2000, rng), sim.random_quat(2000, rng)
    out = np.empty((2000, 4), np.float32)
    build.core.quat_mul(f32(a), f32(b), out)
    # scipy: (Ra * Rb) applies b first, as the Hamilton product a (x) b
    sp = pyfusion.from_scipy((Rotation.from_quat(pyfusion.to_scipy(a)) * Rotation.from_quat(pyfusion.to_scipy(b))).as_quat())
    assert ref.quat_angle(out, sp).max() < 1e-6
    v = rng.normal(size=(2000, 3))
    vo = np.empty((2000, 3), np.float32)
    build.core.quat_rotate(f32(a), f32(v), vo)
    assert np.abs(vo - Rotation.from_quat(pyfusion.to_scipy(a)).apply(v)).max() < 1e-5 * np.abs(v).max()


def test_scipy_order_round_trip():
    rng = np.random.default_rng(1)
    q = sim.random_quat(10, rng)
    assert np.array_equal(pyfusion.from_scipy(pyfusion.to_scipy(q)), q)
    r = Rotation.from_quat(pyfusion.to_scipy(q))
    assert np.allclose(r.as_matrix(), np.array([ref.rotmat(x) for x in q]))
    with pytest.raises(ValueError):
        pyfusion.to_scipy(np.zeros((3, 3)))


def scipy_zyx(q):
    """[roll, pitch, yaw] from scipy: intrinsic 'ZYX' gives [yaw, pitch, roll]."""
    return Rotation.from_quat(pyfusion.to_scipy(q)).as_euler("ZYX")[:, ::-1]


# Worst-case error of each build's conversion against scipy on random float32
# attitudes, by |pitch| bound: float (pf_euler.h): polynomial atan2 2e-6 rad
# plus float32 rounding of the matrix terms (1.2e-7 absolute), which roll
# and yaw amplify by 1 / cos(pitch): 1e-3 deg up to 89.5 deg. Fixed
# (pf_euler_fx.c): the integer part costs at most 5e-8 rad, the float32 input
# rounding (6e-8 per component) is amplified as in the float build: 1e-4 deg
# up to 85 deg (where 1 / cos < 12), 1e-3 deg up to 89.5 deg. Pitch itself
# within 1e-3 deg everywhere in both.
EULER_TOL_DEG = {"float": {89.5: 1e-3}, "fixed": {85.0: 1e-4, 89.5: 1e-3}}


@pytest.fixture(scope="module")
def euler_data():
    rng = np.random.default_rng(2)
    q = f32(sim.random_quat(200000, rng)).astype(float)
    s = scipy_zyx(q)
    return q, s, {b: np.degrees(angdiff(BUILDS[b].euler(q), s)) for b in BUILDS}


def test_euler_matches_scipy(build, euler_data):
    """200k random float32 attitudes, each build against scipy within its
    stated bounds (EULER_TOL_DEG) and the float64 reference within 2e-5 rad
    up to 89.5 deg; the fixed build at least as accurate as the float one
    up to 85 deg (the float path's polynomial atan2 alone has 2e-6 rad)."""
    q, s, errs = euler_data
    err = errs[build.name]
    p = np.abs(s[:, 1])
    for lim, tol in EULER_TOL_DEG[build.name].items():
        ok = p <= np.radians(lim)
        assert err[ok].max() < tol, (lim, err[ok].max(0))
    assert err[:, 1].max() < 1e-3
    ok = p <= np.radians(89.5)
    assert np.allclose(build.euler(q[ok]), ref.euler(q[ok]), atol=2e-5)
    if build.name == "fixed":
        ok = p <= np.radians(85)
        assert err[ok].max() <= errs["float"][ok].max()


@pytest.mark.parametrize("pitch_deg", [89.0, 89.9, 89.99, 90.0, -89.9, -90.0])
def test_pitch_near_90(build, pitch_deg):
    rng = np.random.default_rng(3)
    eul = np.column_stack([rng.uniform(-3, 3, 200), np.full(200, np.radians(pitch_deg)), rng.uniform(-3, 3, 200)])
    q = pyfusion.from_scipy(Rotation.from_euler("ZYX", eul[:, ::-1]).as_quat())
    e = build.euler(q)
    assert np.all(np.isfinite(e))
    assert np.all(np.abs(e[:, 1]) <= np.pi / 2 + 1e-6)
    # pitch itself is accurate right up to the pole (no asin precision loss)
    assert np.degrees(np.abs(e[:, 1] - np.radians(pitch_deg)).max()) < 0.02
    if abs(pitch_deg) < 89.95:
        # away from gimbal lock the full rotation is recovered
        back = Rotation.from_euler("ZYX", e[:, ::-1])
        err = (back.inv() * Rotation.from_quat(pyfusion.to_scipy(q))).magnitude()
        assert np.degrees(err.max()) < 0.01


@pytest.mark.parametrize("q", [[math.sqrt(0.5), 0, math.sqrt(0.5), 0], [math.sqrt(0.5), 0, -math.sqrt(0.5), 0],
                               [1, 0, 0, 0], [0, 0, 0, 1], [0, 1, 0, 0], [0.5, 0.5, 0.5, 0.5],
                               [-1, 0, 0, 0]])
def test_euler_special_attitudes(build, q):
    """Pitch +-90 deg, identity, half turns: finite, and the rotation
    rebuilt from the angles equals q (roll/yaw split freely at the pole)."""
    e = build.euler(q)
    assert np.all(np.isfinite(e))
    r = Rotation.from_euler("ZYX", e[::-1])
    assert ref.quat_angle(pyfusion.from_scipy(r.as_quat()), np.array(q, float)) < 1e-6
    assert np.all(angdiff(e, pyfusion.quat_to_euler(q)) < 2e-5) or abs(abs(e[1]) - np.pi / 2) < 1e-6


def test_pitch_argument_past_one_does_not_nan(build):
    """Rounding can push 2 (w y - z x) past 1; the asin form would return NaN."""
    s = np.nextafter(np.float32(np.sqrt(0.5)), np.float32(1))
    q = np.array([[s, 0, s, 0]], np.float32)  # pitch 90 deg, |q| = 1 + 1e-7
    assert np.float32(2) * (s * s) > 1.0  # the float32 argument really exceeds 1
    with np.errstate(invalid="ignore"):
        assert np.isnan(np.arcsin(np.float32(2) * (s * s)))
    e = build.euler(q)
    assert np.isfinite(e).all() and abs(e[0, 1] - np.pi / 2) < 1e-6


def test_printed_roll_formula_is_wrong(build):
    """eq. (20) as printed, atan2(2 w x + y z, ...), fails against scipy;
    the corrected atan2(2 (w x + y z), ...) passes."""
    rng = np.random.default_rng(4)
    q = sim.random_quat(1000, rng)
    s = scipy_zyx(q)
    assert np.degrees(angdiff(ref.euler_printed_roll(q), s[:, 0]).max()) > 10.0
    assert np.degrees(angdiff(ref.euler(q)[:, 0], s[:, 0]).max()) < 1e-9
    assert np.degrees(angdiff(build.euler(q)[:, 0], s[:, 0]).max()) < 1e-3


def test_atan2_polynomial_error_bound(build):
    """Dense grid over all octants and scales: |pf_atan2f - atan2| below the
    stated PF_ATAN2F_MAX_ERR_RAD (the float kernel, in both extensions)."""
    t = np.linspace(-np.pi, np.pi, 400001)
    r = np.geomspace(1e-30, 1e30, 7)
    y = f32((np.sin(t)[None, :] * r[:, None]).ravel())
    x = f32((np.cos(t)[None, :] * r[:, None]).ravel())
    out = np.empty_like(y)
    build.core.atan2f(y, x, out)
    err = angdiff(out.astype(float), np.arctan2(y.astype(float), x.astype(float)))
    assert err.max() <= pyfusion.ATAN2_MAX_ERR_RAD, err.max()
    special = f32([0, 0, -0.0, 1, -1, np.inf, -np.inf, np.inf])
    xs = f32([0, -1, -1, 0, 0, np.inf, np.inf, -np.inf])
    o = np.empty_like(special)
    build.core.atan2f(special, xs, o)
    assert np.allclose(o, np.arctan2(special, xs), atol=3e-6)
    o2 = np.empty(1, np.float32)
    build.core.atan2f(f32([np.nan]), f32([1.0]), o2)
    assert np.isnan(o2[0])


# How far each build's heading is from pi/2 minus its own yaw: float, two
# roundings of the polynomial atan2 (2 PF_ATAN2F_MAX_ERR_RAD); fixed, both
# come from the same Q29 angle (5e-7 rad).
HEADING_YAW_RAD = {"float": 2 * pyfusion.ATAN2_MAX_ERR_RAD + 1e-7, "fixed": 5e-7}


def test_heading_is_90_minus_yaw(build):
    rng = np.random.default_rng(5)
    q = f32(sim.random_quat(50000, rng)).astype(float)
    hd = build.heading(q)
    assert np.all((hd >= 0) & (hd < 2 * np.pi))
    assert np.degrees(angdiff(hd, np.pi / 2 - scipy_zyx(q)[:, 2]).max()) < 1e-3
    assert angdiff(hd, np.pi / 2 - build.euler(q)[:, 2]).max() < HEADING_YAW_RAD[build.name]
    assert angdiff(hd, pyfusion.heading(q)).max() < 2e-5  # the builds agree
    # facing north (body x along earth y = yaw 90 deg) is heading 0; east is 90
    qn = pyfusion.from_scipy(Rotation.from_euler("z", 90, degrees=True).as_quat())
    h = build.heading(qn, degrees=True)
    assert abs(h) < 1e-3 or abs(h - 360) < 1e-3
    assert abs(build.heading([1, 0, 0, 0], degrees=True) - 90) < 1e-3


def test_rsqrt_is_within_one_ulp(build):
    rng = np.random.default_rng(6)
    x = f32(np.concatenate([np.geomspace(1.2e-38, 3e38, 200000), rng.uniform(0.5, 4.0, 200000)]))
    out = np.empty_like(x)
    build.core.rsqrtf(x, out)
    exact = 1 / np.sqrt(x.astype(np.float64))
    ulp = np.abs(out - exact) / np.spacing(exact.astype(np.float32)).astype(float)
    assert ulp.max() <= 1.0, ulp.max()
    edge = f32([0.0, np.inf, 1e-45, 1.0, 4.0])
    o = np.empty_like(edge)
    build.core.rsqrtf(edge, o)
    assert o[0] == np.inf and o[1] == 0.0 and o[3] == 1.0 and o[4] == 0.5
    assert abs(o[2] / (1 / np.sqrt(float(edge[2]))) - 1) < 1e-6


def test_rsqrt_exhaustive_over_mantissas(build):
    """1/sqrt(m 2^e) = 2^(-e/2)/sqrt(m): the integer path depends only on the
    mantissa and the parity of the exponent, so two exponents cover every
    normal float. Bound: 0.52 ulp (two Newton steps from a 0.4 % seed)."""
    m = np.arange(2**23, dtype=np.uint32)
    for ebits in (127, 128):
        x = ((np.uint32(ebits) << 23) | m).view(np.float32)
        out = np.empty_like(x)
        build.core.rsqrtf(x, out)
        exact = 1 / np.sqrt(x.astype(np.float64))
        ulp = np.abs(out - exact) / np.spacing(exact.astype(np.float32)).astype(float)
        assert ulp.max() < 0.52, ulp.max()
