"""Quaternion maths and eq. (20) against scipy's Rotation (an outside
implementation) and the float64 reference."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import pyfusion
from pyfusion import _fusion
import reference as ref
from pyfusion import sim

F32_EPS = float(np.finfo(np.float32).eps)


def f32(a):
    return np.ascontiguousarray(a, dtype=np.float32)


def test_quat_mul_and_rotate_match_scipy():
    rng = np.random.default_rng(0)
    a, b = sim.random_quat(2000, rng), sim.random_quat(2000, rng)
    out = np.empty((2000, 4), np.float32)
    _fusion.quat_mul(f32(a), f32(b), out)
    # scipy: (Ra * Rb) applies b first, as the Hamilton product a (x) b
    sp = pyfusion.from_scipy((Rotation.from_quat(pyfusion.to_scipy(a)) * Rotation.from_quat(pyfusion.to_scipy(b))).as_quat())
    assert ref.quat_angle(out, sp).max() < 1e-6
    v = rng.normal(size=(2000, 3))
    vo = np.empty((2000, 3), np.float32)
    _fusion.quat_rotate(f32(a), f32(v), vo)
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


def angdiff(a, b):
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)


def test_euler_matches_scipy():
    """Worst-case error (stated in pf_euler.h): polynomial atan2 2e-6 rad plus
    float32 rounding of the matrix terms (1.2e-7 absolute), which roll and
    yaw amplify by 1 / cos(pitch). Bound 1e-3 deg for |pitch| <= 89.5 deg;
    pitch itself everywhere."""
    rng = np.random.default_rng(2)
    q = sim.random_quat(200000, rng)
    q = f32(q).astype(float)
    e = pyfusion.quat_to_euler(q)
    s = scipy_zyx(q)
    err = angdiff(e, s)
    ok = np.abs(s[:, 1]) <= np.radians(89.5)
    assert np.degrees(err[ok].max()) < 1e-3, np.degrees(err[ok].max(0))
    assert np.degrees(err[:, 1].max()) < 1e-3
    assert np.allclose(e[ok], ref.euler(q[ok]), atol=2e-5)


@pytest.mark.parametrize("pitch_deg", [89.0, 89.9, 89.99, 90.0, -89.9, -90.0])
def test_pitch_near_90(pitch_deg):
    rng = np.random.default_rng(3)
    eul = np.column_stack([rng.uniform(-3, 3, 200), np.full(200, np.radians(pitch_deg)), rng.uniform(-3, 3, 200)])
    q = pyfusion.from_scipy(Rotation.from_euler("ZYX", eul[:, ::-1]).as_quat())
    e = pyfusion.quat_to_euler(q)
    assert np.all(np.isfinite(e))
    assert np.all(np.abs(e[:, 1]) <= np.pi / 2 + 1e-6)
    # pitch itself is accurate right up to the pole (no asin precision loss)
    assert np.degrees(np.abs(e[:, 1] - np.radians(pitch_deg)).max()) < 0.02
    if abs(pitch_deg) < 89.95:
        # away from gimbal lock the full rotation is recovered
        back = Rotation.from_euler("ZYX", e[:, ::-1])
        err = (back.inv() * Rotation.from_quat(pyfusion.to_scipy(q))).magnitude()
        assert np.degrees(err.max()) < 0.01


def test_pitch_argument_past_one_does_not_nan():
    """Rounding can push 2 (w y - z x) past 1; the asin form would return NaN."""
    s = np.nextafter(np.float32(np.sqrt(0.5)), np.float32(1))
    q = np.array([[s, 0, s, 0]], np.float32)  # pitch 90 deg, |q| = 1 + 1e-7
    assert np.float32(2) * (s * s) > 1.0  # the float32 argument really exceeds 1
    with np.errstate(invalid="ignore"):
        assert np.isnan(np.arcsin(np.float32(2) * (s * s)))
    e = pyfusion.quat_to_euler(q)
    assert np.isfinite(e).all() and abs(e[0, 1] - np.pi / 2) < 1e-6


def test_printed_roll_formula_is_wrong():
    """eq. (20) as printed, atan2(2 w x + y z, ...), fails against scipy;
    the corrected atan2(2 (w x + y z), ...) passes."""
    rng = np.random.default_rng(4)
    q = sim.random_quat(1000, rng)
    s = scipy_zyx(q)
    assert np.degrees(angdiff(ref.euler_printed_roll(q), s[:, 0]).max()) > 10.0
    assert np.degrees(angdiff(ref.euler(q)[:, 0], s[:, 0]).max()) < 1e-9
    assert np.degrees(angdiff(pyfusion.quat_to_euler(q)[:, 0], s[:, 0]).max()) < 1e-3


def test_atan2_polynomial_error_bound():
    """Dense grid over all octants and scales: |pf_atan2f - atan2| below the
    stated PF_ATAN2F_MAX_ERR_RAD."""
    t = np.linspace(-np.pi, np.pi, 400001)
    r = np.geomspace(1e-30, 1e30, 7)
    y = f32((np.sin(t)[None, :] * r[:, None]).ravel())
    x = f32((np.cos(t)[None, :] * r[:, None]).ravel())
    out = np.empty_like(y)
    _fusion.atan2f(y, x, out)
    err = angdiff(out.astype(float), np.arctan2(y.astype(float), x.astype(float)))
    assert err.max() <= pyfusion.ATAN2_MAX_ERR_RAD, err.max()
    special = f32([0, 0, -0.0, 1, -1, np.inf, -np.inf, np.inf])
    xs = f32([0, -1, -1, 0, 0, np.inf, np.inf, -np.inf])
    o = np.empty_like(special)
    _fusion.atan2f(special, xs, o)
    assert np.allclose(o, np.arctan2(special, xs), atol=3e-6)
    o2 = np.empty(1, np.float32)
    _fusion.atan2f(f32([np.nan]), f32([1.0]), o2)
    assert np.isnan(o2[0])


def test_heading_is_90_minus_yaw():
    rng = np.random.default_rng(5)
    q = sim.random_quat(5000, rng)
    hd = pyfusion.heading(q)
    yaw = scipy_zyx(q)[:, 2]
    assert np.all((hd >= 0) & (hd < 2 * np.pi))
    assert np.degrees(angdiff(hd, np.pi / 2 - yaw).max()) < 1e-3
    # facing north (body x along earth y = yaw 90 deg) is heading 0; east is 90
    qn = pyfusion.from_scipy(Rotation.from_euler("z", 90, degrees=True).as_quat())
    assert abs(pyfusion.heading(qn, degrees=True)) < 1e-3 or abs(pyfusion.heading(qn, degrees=True) - 360) < 1e-3
    assert abs(pyfusion.heading([1, 0, 0, 0], degrees=True) - 90) < 1e-3


def test_rsqrt_is_within_one_ulp():
    rng = np.random.default_rng(6)
    x = f32(np.concatenate([np.geomspace(1.2e-38, 3e38, 200000), rng.uniform(0.5, 4.0, 200000)]))
    out = np.empty_like(x)
    _fusion.rsqrtf(x, out)
    exact = 1 / np.sqrt(x.astype(np.float64))
    ulp = np.abs(out - exact) / np.spacing(exact.astype(np.float32)).astype(float)
    assert ulp.max() <= 1.0, ulp.max()
    edge = f32([0.0, np.inf, 1e-45, 1.0, 4.0])
    o = np.empty_like(edge)
    _fusion.rsqrtf(edge, o)
    assert o[0] == np.inf and o[1] == 0.0 and o[3] == 1.0 and o[4] == 0.5
    assert abs(o[2] / (1 / np.sqrt(float(edge[2]))) - 1) < 1e-6


def test_rsqrt_exhaustive_over_mantissas():
    """1/sqrt(m 2^e) = 2^(-e/2)/sqrt(m): the integer path depends only on the
    mantissa and the parity of the exponent, so two exponents cover every
    normal float. Bound: 0.52 ulp (two Newton steps from a 0.4 % seed)."""
    m = np.arange(2**23, dtype=np.uint32)
    for ebits in (127, 128):
        x = ((np.uint32(ebits) << 23) | m).view(np.float32)
        out = np.empty_like(x)
        _fusion.rsqrtf(x, out)
        exact = 1 / np.sqrt(x.astype(np.float64))
        ulp = np.abs(out - exact) / np.spacing(exact.astype(np.float32)).astype(float)
        assert ulp.max() < 0.52, ulp.max()
