"""The bad-input table: one table of samples (non-finite, zero, tiny, huge,
subnormal and parallel vectors, rates at and past full scale, vectors at the
edges of the float and fixed-point thresholds), run in both modes, both
builds (float and PF_FIXED=1) and as 9-axis and 6-axis steps, from a filter
that has run before.

Every case gets the status the table states for its mode and step, and the
attitude afterwards is a finite unit quaternion; a good sample afterwards is
processed normally. Beyond the status, what the step did:
- paper mode: "hold" (E_GYR) leaves the attitude bit for bit; "gyro"
  (E_ACC) is the gyro-only step (an alpha = 0 filter from the same state);
  "imu" (E_MAG, E_MAG_PARALLEL) is bit for bit the 6-axis step of the same
  sample;
- robust mode: E_GYR holds the attitude bit for bit, and every step is
  within 1e-4 deg of the float64 reference (tests/reference_robust.py)
  stepped from the state the C filter exposes, status included;
- both modes: the fixed build's attitude is within 1e-6 rad of the float
  build's beyond what they differed by before the sample (two float32
  roundings of different computations), but for a paper-mode gyro sample
  past eq. (7)'s clamp.

The rest are the configuration and argument errors of the public API.
"""
import math

import numpy as np
import pytest

import reference as ref
import reference_robust as rr
from conftest import BUILDS, DEG, f32, sensors32
from pyfusion import Status, _fusion, sim

NAN, INF = float("nan"), float("inf")
OK, E_PARAM, E_GYR, E_ACC, E_MAG, E_PAR = (int(s) for s in (
    Status.OK, Status.E_PARAM, Status.E_GYR, Status.E_ACC, Status.E_MAG, Status.E_MAG_PARALLEL))
G0 = [0.01, -0.02, 0.03]
A0 = [0.1, 0.2, 9.8]
M0 = [0.0, 29.0, -45.0]
PER_UPDATE_RAD = 1e-4 * DEG

# Vectors at the float path's thresholds (|v|^2 in [1e-30, float max],
# sin^2 of the acc/mag angle >= 1e-4), every exponent range of the fixed
# build's block-floating-point conversion, subnormals and mixed scales.
EDGE_VECTORS = [
    [1.01e-15, 0, 0], [0.99e-15, 0, 0], [1e-15, 1e-16, 0], [6e-16, 6e-16, 6e-16],
    [1.8e19, 0, 0], [1.85e19, 0, 0], [1e19, 1e19, 1e19], [1.3e19, 1.3e19, 0.0],
    [3e38, 1, 1], [1e-45, 0, 0], [1e-40, 1e-40, 1e-40], [5.0, 1e-45, -1e-40],
    [1e30, 1e30, 1e30], [2e-16, 2e-16, -3e-16], [-0.0, -0.0, 9.8], [1e-20, 0, 9.8],
]


def _at(angle_deg):
    """A field at angle_deg from [0, 0, 9.8] (the 0.57 deg parallel limit)."""
    t = math.radians(angle_deg)
    return [0.0, 30 * math.sin(t), 30 * math.cos(t)]


# name, gyr, acc, mag (None: that sensor's good sample; "par" / "anti":
# 2 acc / -acc), then the statuses: paper 9-axis, paper 6-axis, robust
# 9-axis, robust 6-axis, and what the paper 9-axis step does.
TABLE = [
    ("ok", None, None, None, OK, OK, OK, OK, "full"),
    ("gyr nan", [NAN, 0, 0], None, None, E_GYR, E_GYR, E_GYR, E_GYR, "hold"),
    ("gyr inf", [0, -INF, 0], None, None, E_GYR, E_GYR, E_GYR, E_GYR, "hold"),
    ("gyr zero", [0, 0, 0], None, None, OK, OK, OK, OK, "full"),
    ("gyr huge finite", [1e30, 1e30, 1e30], None, None, OK, OK, OK, OK, "full"),
    ("gyr huge mixed", [1e30, -1e30, 1e30], None, None, OK, OK, OK, OK, "full"),
    ("gyr max", [3.4e38, 3.4e38, 3.4e38], None, None, OK, OK, OK, OK, "full"),
    ("gyr 2000 dps", [34.9, -34.9, 34.9], None, None, OK, OK, OK, OK, "full"),
    ("acc nan", None, [NAN, 0, 9.8], None, E_ACC, E_ACC, E_ACC, E_ACC, "gyro"),
    ("acc inf", None, [0, INF, 9.8], None, E_ACC, E_ACC, E_ACC, E_ACC, "gyro"),
    ("acc zero", None, [0, 0, 0], None, E_ACC, E_ACC, E_ACC, E_ACC, "gyro"),
    ("acc tiny", None, [1e-30, 0, 0], None, E_ACC, E_ACC, E_ACC, E_ACC, "gyro"),
    ("acc tiny all", None, [1e-30, 1e-30, 1e-30], None, E_ACC, E_ACC, E_ACC, E_ACC, "gyro"),
    ("acc subnormal", None, [1e-40, 0, 0], None, E_ACC, E_ACC, E_ACC, E_ACC, "gyro"),
    ("acc overflowing square", None, [3e19, 3e19, 3e19], None, E_ACC, E_ACC, E_ACC, E_ACC, "gyro"),
    ("acc huge", None, [1e30, 1e30, 1e30], None, E_ACC, E_ACC, E_ACC, E_ACC, "gyro"),
    ("acc huge square finite", None, [1e19, 1e19, 1e19], None, OK, OK, OK, OK, "full"),
    ("acc 16 g", None, [0.0, 0.0, 16 * 9.8], None, OK, OK, OK, OK, "full"),
    ("acc 40 g", None, [0.0, 300.0, 250.0], None, OK, OK, OK, OK, "full"),
    ("acc free fall", None, [1e-3, 0.0, 0.0], None, OK, OK, OK, OK, "full"),
    ("mag nan", None, None, [NAN, 1, 1], E_MAG, OK, E_MAG, OK, "imu"),
    ("mag inf", None, None, [1, 1, -INF], E_MAG, OK, E_MAG, OK, "imu"),
    ("mag zero", None, None, [0, 0, 0], E_MAG, OK, E_MAG, OK, "imu"),
    ("mag minus zero", None, None, [-0.0, 0, -0.0], E_MAG, OK, E_MAG, OK, "imu"),
    ("mag tiny", None, None, [1e-30, 1e-30, 1e-30], E_MAG, OK, E_PAR, OK, "imu"),
    ("mag huge", None, None, [1e30, 1e30, 1e30], E_MAG, OK, E_PAR, OK, "imu"),
    ("mag weak", None, None, [0.0, 1e-12, -1e-12], OK, OK, OK, OK, "full"),
    ("mag parallel", None, None, "par", E_PAR, OK, OK, OK, "imu"),
    ("mag antiparallel", None, None, "anti", E_PAR, OK, OK, OK, "imu"),
    ("both nan", None, [NAN] * 3, [NAN] * 3, E_ACC, E_ACC, E_ACC, E_ACC, "gyro"),
    ("all nan", [NAN] * 3, [NAN] * 3, [NAN] * 3, E_GYR, E_GYR, E_GYR, E_GYR, "hold"),
] + [("mag at %g deg" % d, None, [0.0, 0.0, 9.8], _at(d), st, OK, OK, OK, kind)
     for d, st, kind in ((0.5, E_PAR, "imu"), (0.56, E_PAR, "imu"), (0.58, OK, "full"),
                         (0.6, OK, "full"), (179.4, OK, "full"), (179.43, E_PAR, "imu"),
                         (179.5, E_PAR, "imu"))]
# The edge vectors as acc (with the good field, and with a slightly other
# one) and as mag; their statuses (EDGE_STATUS) are the float build's, and
# the table asserts the fixed build's equal them.
EDGE = ([("edge acc %s" % (v,), None, v, None) for v in EDGE_VECTORS]
        + [("edge acc %s, other mag" % (v,), None, v, [0.0, 29.0, -45.0 + 1e-3]) for v in EDGE_VECTORS]
        + [("edge mag %s" % (v,), None, None, v) for v in EDGE_VECTORS])
IDS = [c[0] for c in TABLE] + [c[0] for c in EDGE]


def _sample(case, good):
    """The case's (gyr, acc, mag) as float32-representable float64 arrays,
    the good sample where the table says None."""
    name, gb, ab, mb = case[:4]
    g1, a1, m1 = (np.array(v if v is not None else d, float) for v, d in
                  zip((gb, ab, None if isinstance(mb, str) else mb), good))
    if mb == "par":
        m1 = 2.0 * a1
    elif mb == "anti":
        m1 = -a1
    return tuple(f32(v).astype(float) for v in (g1, a1, m1))


def _step(core, g, a, m, nine_axis):
    g, a, m = (tuple(float(x) for x in v) for v in (g, a, m))
    return core.update(*g, *a, *m) if nine_axis else core.update_imu(*g, *a)


def _unit_finite(q):
    return bool(np.all(np.isfinite(q))) and abs(np.linalg.norm(q) - 1.0) < 1e-6


# ---- the filters before the sample --------------------------------------------

def _paper(core_mod, alpha=0.02):
    """A paper-mode filter after one good sample (initialised, so holds are
    visible)."""
    c = core_mod.FusionCore(0.005, alpha, NAN, mode=core_mod.MODE_PAPER)
    assert c.update(*G0, *A0, *M0) == OK
    return c


@pytest.fixture(scope="module")
def warm():
    """A 3 s trace (200 Hz, rotating at up to 90 deg/s, noise and a gyro
    bias) that the robust filters run before the sample: it leaves a learned
    bias, low-passes and field reference in the state. Its last sample is
    the robust mode's good sample."""
    tr = sim.rotation(3.0, 200.0, peak_rate_dps=90.0,
                      q_start=sim.quat_from_euler_deg(10.0, -20.0, 30.0))
    return sensors32(tr, gyr_bias=np.radians([0.5, -0.8, 1.2]), seed=5,
                     gyr_noise=0.002, acc_noise=0.02, mag_noise=0.2)


def _robust(core_mod, warm):
    g, a, m = warm
    n = len(g) - 1
    c = core_mod.FusionCore(0.005, 0.01, NAN, mode=core_mod.MODE_ROBUST)
    q, st = np.zeros((n, 4), np.float32), np.zeros(n, np.int8)
    c.update_batch(g[:-1], a[:-1], m[:-1], np.ones(n, np.uint8), q, st)
    assert np.all(st == 0)
    return c


def _run_case(case, mode, nine_axis, warm):
    """Both builds through the case from the same sample history: (cores,
    statuses, attitudes before, the sample)."""
    good = (G0, A0, M0) if mode == "paper" else tuple(v[-1].astype(float) for v in warm)
    g, a, m = _sample(case, good)
    out = []
    for b in (BUILDS["float"], BUILDS["fixed"]):
        core = _paper(b.core) if mode == "paper" else _robust(b.core, warm)
        before = core.quat()
        r = None
        if mode == "robust":
            r = rr.robust_step(core.quat_state(), core.robust_state, core.robust_coef, core.flags,
                               core.half_dt_s, g, a, m, nine_axis, slow=b.core.ROBUST_SLOW)
        st = _step(core, g, a, m, nine_axis)
        out.append((b, core, st, before, r))
    return out, (g, a, m)


def _check(case, mode, nine_axis, want, kind, warm):
    runs, (g, a, m) = _run_case(case, mode, nine_axis, warm)
    if mode == "paper" and nine_axis:
        assert kind == {E_GYR: "hold", E_ACC: "gyro", E_MAG: "imu", E_PAR: "imu"}.get(want, "full")
    for b, core, st, before, r in runs:
        q = np.array(core.quat())
        assert st == want, (b.name, st, want)
        assert _unit_finite(q), (b.name, q)
        if st == E_GYR:
            assert core.quat() == before, b.name
        if mode == "robust":
            assert st == r["status"], (b.name, st, r["status"])
            assert ref.quat_angle(q, r["q_out"]) <= PER_UPDATE_RAD, b.name
        elif st == E_ACC:
            # the gyro-only step: an alpha = 0 filter from the same state
            z = b.core.FusionCore(0.005, 0.0, NAN, mode=b.core.MODE_PAPER)
            assert z.set_quat(*before) == OK
            _step(z, g, A0, M0, nine_axis)
            assert np.allclose(q, z.quat(), atol=1e-7), b.name
        elif nine_axis and kind == "imu":
            # the fixed build runs a field outside its integer envelope (not
            # finite, zero, tiny or huge components: E_MAG) through the float
            # step, an (anti)parallel one through its integer 6-axis step
            z = _paper((BUILDS["float"] if st == E_MAG else b).core)
            assert _step(z, g, a, m, False) == OK
            assert np.array_equal(q, z.quat()), b.name
    (_, c_fl, _, q_fl, _), (_, c_fx, _, q_fx, _) = runs
    if not (mode == "paper" and np.linalg.norm(g) * 0.0025 > 1.0):
        # (|w| dt / 2 > 1 clamps eq. (7)'s radicand: the gyro turns the body
        # half a turn, the attitudes eq. (19) blends end up 180 deg apart,
        # their dot product is rounding noise and the hemisphere may go
        # either way in either build.)
        d0 = ref.quat_angle(q_fl, q_fx)
        assert ref.quat_angle(c_fl.quat(), c_fx.quat()) <= d0 + 1e-6
    for _, core, _, _, _ in runs:
        good = _sample(("good", None, None, None), (G0, A0, M0) if mode == "paper" else
                       tuple(v[-1].astype(float) for v in warm))
        assert _step(core, *good, True) == OK
        assert _unit_finite(core.quat())


MODES = pytest.mark.parametrize("mode", ["paper", "robust"])
AXES = pytest.mark.parametrize("nine_axis", [True, False], ids=["9axis", "6axis"])


@MODES
@AXES
@pytest.mark.parametrize("case", TABLE, ids=[c[0] for c in TABLE])
def test_bad_input_table(case, mode, nine_axis, warm):
    col = {("paper", True): 4, ("paper", False): 5, ("robust", True): 6, ("robust", False): 7}
    _check(case, mode, nine_axis, case[col[mode, nine_axis]], case[8], warm)


@MODES
@AXES
@pytest.mark.parametrize("case", EDGE, ids=[c[0] for c in EDGE])
def test_edge_vectors(case, mode, nine_axis, warm):
    """The edge vectors: the fixed build decides every threshold as the
    float build does (its thresholds are the same, decided on the exact sum
    of squares; none of these lies within float rounding of one), with the
    checks of the table."""
    runs, _ = _run_case(case, mode, nine_axis, warm)
    st_float = runs[0][2]
    kind = {E_GYR: "hold", E_ACC: "gyro", E_MAG: "imu", E_PAR: "imu"}.get(st_float, "full")
    _check(case, mode, nine_axis, st_float, kind, warm)


def test_edge_vectors_reach_every_threshold(warm):
    """The edge vectors are not all of one kind: as acc they give OK and
    E_ACC in both modes; as mag OK and E_MAG (paper: thresholds on |m|^2)
    and OK and E_MAG_PARALLEL (robust: on the horizontal field)."""
    seen = {}
    for mode in ("paper", "robust"):
        for case in EDGE:
            runs, _ = _run_case(case, mode, True, warm)
            seen.setdefault((mode, case[0].split()[1]), set()).add(runs[0][2])
    assert seen["paper", "acc"] == seen["robust", "acc"] == {OK, E_ACC}
    assert seen["paper", "mag"] == {OK, E_MAG}
    assert seen["robust", "mag"] == {OK, E_PAR}


def test_robust_statuses_match_the_reference_rules():
    """The robust statuses of the table are the float64 reference's rules
    (tests/reference_robust.py), in this order: E_GYR (gyro not finite),
    E_ACC (not finite, |a|^2 below 1e-30 or overflowing float32), E_MAG
    (field not finite or all +-0), E_MAG_PARALLEL (the earth-frame
    horizontal field h2 not finite or below 1e-30, an absolute test: a field
    overflowing float32 when squared, or tiny, ends here), else OK -- also
    for a field along gravity, whose horizontal part is rounding noise
    (pf_robust.c's regular path has no relative parallel test); 6-axis
    steps: E_GYR, E_ACC or OK."""
    core = _fusion.FusionCore(0.005, 0.01, NAN, mode=_fusion.MODE_ROBUST)
    assert _step(core, G0, A0, M0, True) == OK
    state = (core.quat_state(), core.robust_state, core.robust_coef, core.flags, core.half_dt_s)
    for case in TABLE:
        g, a, m = _sample(case, (G0, A0, M0))
        for nine, col in ((True, 6), (False, 7)):
            r = rr.robust_step(*state, g, a, m, nine)
            assert r["status"] == case[col], (case[0], nine, r["status"])


# ---- the public API: before any valid sample, garbage, configuration --------------

@pytest.fixture(params=sorted(BUILDS))
def Fusion(request):
    return BUILDS[request.param].Fusion


def test_before_any_valid_sample(Fusion):
    """No usable acc yet: gyro-only from identity, never NaN."""
    f = Fusion(0.01, 0.1)
    assert f.update([0, 0, 1.0], [0, 0, 0], M0) == Status.E_ACC
    assert not f.tilt_initialised and _unit_finite(f.quat)
    # acc only: tilt set, heading still waiting for a magnetometer
    assert f.update([0, 0, 0], [0, 9.8, 0], [0, 0, 0]) == Status.E_MAG
    assert f.tilt_initialised and not f.initialised
    # first usable pair sets the whole attitude directly
    assert f.update([0, 0, 0], A0, M0) == Status.OK
    assert f.initialised
    # acc and mag parallel on the very first sample with an unknown dip
    g = Fusion(0.01, 0.1)
    assert g.update(G0, A0, A0) == Status.E_MAG_PARALLEL
    assert g.inclination_rad is None and _unit_finite(g.quat)


@pytest.mark.parametrize("deg,status", [(0.0, E_PAR), (0.56, E_PAR), (0.58, OK), (179.4, OK),
                                        (179.43, E_PAR), (180.0, E_PAR)])
def test_robust_heading_needs_a_field_off_gravity(Fusion, deg, status):
    """The robust mode's sample that sets the heading: a field within 0.57
    deg of (anti)parallel to the accelerometer gives E_MAG_PARALLEL and
    leaves the heading unset (the table above runs from a started filter,
    where the robust mode tests the horizontal field only)."""
    f = Fusion(0.01)
    assert f.mode == "robust"
    assert f.update([0.0, 0.0, 0.0], [0.0, 0.0, 9.8], _at(deg)) == status
    assert f.initialised == (status == OK) and _unit_finite(f.quat)


@pytest.mark.parametrize("mode", ["paper", "robust"])
def test_random_garbage_never_breaks_state(Fusion, mode):
    rng = np.random.default_rng(0)
    n = 20000
    vals = np.array([0.0, NAN, INF, -INF, 1e38, -1e38, 1e-38, 1e-45, 1.0, -3.0])
    pick = lambda: np.where(rng.random((n, 3)) < 0.3, vals[rng.integers(0, len(vals), (n, 3))],  # noqa: E731
                            rng.normal(scale=10, size=(n, 3)))
    f = Fusion(0.01, 0.5) if mode == "paper" else Fusion(0.01)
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
def test_configuration_errors_rejected(Fusion, kw, exc):
    args = dict(dt_s=0.01, alpha=0.1)
    args.update(kw)
    with pytest.raises(exc):
        Fusion(**args)


@pytest.mark.parametrize("build", sorted(BUILDS))
def test_c_init_rejects_what_python_rejects(build):
    """The C init checks the same ranges itself (firmware has no Python)."""
    core = BUILDS[build].core
    for dt, al, inc in [(0.0, 0.1, NAN), (-1.0, 0.1, NAN), (NAN, 0.1, NAN), (INF, 0.1, NAN),
                        (0.01, -0.1, NAN), (0.01, 1.1, NAN), (0.01, NAN, NAN), (0.01, 0.1, INF),
                        (0.01, 0.1, -INF), (0.01, 0.1, 1.6), (0.01, 0.1, math.pi / 2)]:
        c = core.FusionCore(dt, al, inc, mode=core.MODE_PAPER)
        assert c.init_status == E_PARAM, (dt, al, inc)
        # still a defined state: identity, default coefficients
        assert c.quat() == (1.0, 0.0, 0.0, 0.0) and c.half_dt_s > 0
    for dt, al, inc in [(1e-6, 0.0, NAN), (10.0, 1.0, 0.0), (0.01, 0.5, -1.5), (0.01, 0.5, 1.5)]:
        assert core.FusionCore(dt, al, inc, mode=core.MODE_PAPER).init_status == OK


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
def test_array_validation_names_the_argument(Fusion, bad, exc):
    args = dict(gyr=np.zeros((5, 3)), acc=np.tile(A0, (5, 1)), mag=np.tile(M0, (5, 1)), mag_new=None)
    args.update(bad)
    name = next(iter(bad))
    f = Fusion(0.01)
    with pytest.raises(exc, match=name):
        f.update_batch(**args)


def test_scalar_update_validation(Fusion):
    f = Fusion(0.01)
    with pytest.raises(ValueError, match="gyr"):
        f.update([1, 2], A0, M0)
    with pytest.raises(TypeError, match="acc"):
        f.update(G0, "abc", M0)
    with pytest.raises(ValueError, match="mag"):
        f.update(G0, A0, [[1, 2, 3], [4, 5, 6]])


def test_empty_batch(Fusion):
    f = Fusion(0.01)
    q, st = f.update_batch(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    assert q.shape == (0, 4) and st.shape == (0,)


def test_empty_inputs_are_zero_rows(Fusion):
    """An empty list is no samples, as an empty (0, 3) array is: an empty
    result and the state unchanged, in both forms and with periods."""
    f = Fusion(0.005)
    before = f.state_bytes()
    for gyr in ([], np.zeros((0, 3)), np.zeros((0, 3), np.float32)):
        for kw in ({}, {"dt_s": []}):
            q, st = f.update_batch(gyr, [], [], **kw)
            assert q.shape == (0, 4) and st.shape == (0,)
            q, st = f.update_batch(gyr, [], **kw)
            assert q.shape == (0, 4) and st.shape == (0,)
    assert f.state_bytes() == before
