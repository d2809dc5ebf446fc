"""The bad-input table of the core issue: each case gets its documented
status, and the attitude afterwards is a finite unit quaternion."""
import math

import numpy as np
import pytest

import pyfusion
from pyfusion import Status

NAN, INF = float("nan"), float("inf")
G0 = [0.01, -0.02, 0.03]
A0 = [0.1, 0.2, 9.8]
M0 = [0.0, 29.0, -45.0]


def fresh(**kw):
    f = pyfusion.Fusion(0.005, 0.02, **kw)
    assert f.update(G0, A0, M0) == Status.OK  # initialised, so holds are visible
    return f


def unit_finite(q):
    return np.all(np.isfinite(q)) and abs(np.linalg.norm(q) - 1.0) < 1e-6


CASES = [
    # name, gyr, acc, mag, expected status, what the step does
    ("ok", G0, A0, M0, Status.OK, "full"),
    ("gyr nan", [NAN, 0, 0], A0, M0, Status.E_GYR, "hold"),
    ("gyr inf", [0, -INF, 0], A0, M0, Status.E_GYR, "hold"),
    ("gyr huge finite", [1e30, 1e30, 1e30], A0, M0, Status.OK, "full"),
    ("acc nan", G0, [NAN, 0, 9.8], M0, Status.E_ACC, "gyro"),
    ("acc inf", G0, [0, INF, 9.8], M0, Status.E_ACC, "gyro"),
    ("acc zero", G0, [0, 0, 0], M0, Status.E_ACC, "gyro"),
    ("acc tiny", G0, [1e-30, 0, 0], M0, Status.E_ACC, "gyro"),
    ("acc overflowing square", G0, [3e19, 3e19, 3e19], M0, Status.E_ACC, "gyro"),
    ("mag nan", G0, A0, [NAN, 1, 1], Status.E_MAG, "imu"),
    ("mag inf", G0, A0, [1, 1, -INF], Status.E_MAG, "imu"),
    ("mag zero", G0, A0, [0, 0, 0], Status.E_MAG, "imu"),
    ("mag parallel", G0, A0, [0.2, 0.4, 19.6], Status.E_MAG_PARALLEL, "imu"),
    ("mag antiparallel", G0, A0, [-0.1, -0.2, -9.8], Status.E_MAG_PARALLEL, "imu"),
    ("both nan", G0, [NAN] * 3, [NAN] * 3, Status.E_ACC, "gyro"),
]


@pytest.mark.parametrize("name,g,a,m,status,kind", CASES, ids=[c[0] for c in CASES])
def test_bad_input_table(name, g, a, m, status, kind):
    f = fresh()
    before = f.quat
    st = f.update(g, a, m)
    assert st == status
    q = f.quat
    assert unit_finite(q)
    if kind == "hold":
        assert np.array_equal(q, before)
    elif kind == "gyro":
        # exactly the gyro-only step: same as an alpha = 0 filter from the same state
        ref = pyfusion.Fusion(0.005, 0.0)
        ref.set_quat(before)
        ref.update(g, A0, M0)
        assert np.allclose(q, ref.quat, atol=1e-7)
    elif kind == "imu":
        ref = fresh()
        assert ref.update(g, a) == Status.OK
        assert np.array_equal(q, ref.quat)
    # a good sample afterwards is processed normally
    assert f.update(G0, A0, M0) == Status.OK
    assert unit_finite(f.quat)


def test_six_axis_bad_inputs():
    f = fresh()
    assert f.update([NAN, 0, 0], A0) == Status.E_GYR
    assert f.update(G0, [0, 0, 0]) == Status.E_ACC
    assert f.update(G0, [NAN, 0, 0]) == Status.E_ACC
    assert unit_finite(f.quat)


def test_before_any_valid_sample():
    """No usable acc yet: gyro-only from identity, never NaN."""
    f = pyfusion.Fusion(0.01, 0.1)
    assert f.update([0, 0, 1.0], [0, 0, 0], M0) == Status.E_ACC
    assert not f.tilt_initialised and unit_finite(f.quat)
    # acc only: tilt set, heading still waiting for a magnetometer
    assert f.update([0, 0, 0], [0, 9.8, 0], [0, 0, 0]) == Status.E_MAG
    assert f.tilt_initialised and not f.initialised
    # first usable pair sets the whole attitude directly
    assert f.update([0, 0, 0], A0, M0) == Status.OK
    assert f.initialised
    # acc and mag parallel on the very first sample with an unknown dip
    g = pyfusion.Fusion(0.01, 0.1)
    assert g.update(G0, A0, A0) == Status.E_MAG_PARALLEL
    assert g.inclination_rad is None and unit_finite(g.quat)


def test_random_garbage_never_breaks_state():
    rng = np.random.default_rng(0)
    n = 20000
    vals = np.array([0.0, NAN, INF, -INF, 1e38, -1e38, 1e-38, 1e-45, 1.0, -3.0])
    pick = lambda: np.where(rng.random((n, 3)) < 0.3, vals[rng.integers(0, len(vals), (n, 3))],
                            rng.normal(scale=10, size=(n, 3)))
    f = pyfusion.Fusion(0.01, 0.5)
    q, st = f.update_batch(pick(), pick(), pick(), mag_new=rng.random(n) < 0.5)
    assert np.all(np.isfinite(q))
    assert np.abs(np.linalg.norm(q, axis=1) - 1).max() < 1e-6
    assert set(np.unique(st)) <= {int(s) for s in Status}


@pytest.mark.parametrize("kw,exc", [
    (dict(dt_s=0.0), ValueError), (dict(dt_s=-1.0), ValueError), (dict(dt_s=NAN), ValueError),
    (dict(dt_s=INF), ValueError), (dict(dt_s=1e-50), ValueError), (dict(dt_s="0.01"), TypeError),
    (dict(alpha=-0.1), ValueError), (dict(alpha=1.5), ValueError), (dict(alpha=NAN), ValueError),
    (dict(alpha=None), TypeError), (dict(inclination_rad=INF), ValueError),
    (dict(inclination_rad=math.pi / 2), ValueError), (dict(inclination_rad=2.0), ValueError),
    (dict(dt_s=True), TypeError),
])
def test_configuration_errors_rejected(kw, exc):
    args = dict(dt_s=0.01, alpha=0.1)
    args.update(kw)
    with pytest.raises(exc):
        pyfusion.Fusion(**args)


def test_c_init_rejects_what_python_rejects():
    """The C init checks the same ranges itself (firmware has no Python)."""
    from pyfusion import _fusion
    for dt, al, inc in [(0.0, 0.1, NAN), (-1.0, 0.1, NAN), (NAN, 0.1, NAN), (INF, 0.1, NAN),
                        (0.01, -0.1, NAN), (0.01, 1.1, NAN), (0.01, NAN, NAN), (0.01, 0.1, INF),
                        (0.01, 0.1, -INF), (0.01, 0.1, 1.6), (0.01, 0.1, math.pi / 2)]:
        c = _fusion.FusionCore(dt, al, inc, mode=_fusion.MODE_PAPER)
        assert c.init_status == Status.E_PARAM, (dt, al, inc)
        # still a defined state: identity, default coefficients
        assert c.quat() == (1.0, 0.0, 0.0, 0.0) and c.half_dt_s > 0
    for dt, al, inc in [(1e-6, 0.0, NAN), (10.0, 1.0, 0.0), (0.01, 0.5, -1.5), (0.01, 0.5, 1.5)]:
        assert _fusion.FusionCore(dt, al, inc, mode=_fusion.MODE_PAPER).init_status == Status.OK


@pytest.mark.parametrize("bad,exc", [
    (dict(gyr=np.zeros((5, 2))), ValueError),
    (dict(acc=np.zeros((4, 3))), ValueError),
    (dict(mag=np.zeros((6, 3))), ValueError),
    (dict(gyr=np.array([["a", "b", "c"]] * 5)), TypeError),
    (dict(gyr=[[1, 2, 3], [1, 2]]), TypeError),
    (dict(mag_new=np.ones(4, bool)), ValueError),
    (dict(mag_new=np.array(["x"] * 5)), TypeError),
    (dict(gyr=np.zeros((5, 3, 1))), ValueError),
])
def test_array_validation_names_the_argument(bad, exc):
    args = dict(gyr=np.zeros((5, 3)), acc=np.tile(A0, (5, 1)), mag=np.tile(M0, (5, 1)), mag_new=None)
    args.update(bad)
    name = next(iter(bad))
    f = pyfusion.Fusion(0.01)
    with pytest.raises(exc, match=name):
        f.update_batch(**args)


def test_scalar_update_validation():
    f = pyfusion.Fusion(0.01)
    with pytest.raises(ValueError, match="gyr"):
        f.update([1, 2], A0, M0)
    with pytest.raises(TypeError, match="acc"):
        f.update(G0, "abc", M0)
    with pytest.raises(ValueError, match="mag"):
        f.update(G0, A0, [[1, 2, 3], [4, 5, 6]])


def test_empty_batch():
    f = pyfusion.Fusion(0.01)
    q, st = f.update_batch(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    assert q.shape == (0, 4) and st.shape == (0,)
