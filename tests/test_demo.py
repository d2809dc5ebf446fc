"""The demo's table is computed, not written: a shortened demo runs once, and
each figure is recomputed here from the truth and the filter output with
independent code (scipy's Rotation for angles and errors, definitions
re-implemented from the demo's stated methods). The pipeline itself is
re-run from the recorded register bytes with struct, numpy calibration
formulas and the bare C filter.

Tolerances: the demo's Euler angles come from the C eq. (20) with the
polynomial atan2 (max error 7e-4 deg, pf_euler.h), scipy's are float64, so
angle statistics agree within 2e-3 deg; errors computed in float64 from the
same quaternions agree within 1e-3 deg (float32 quaternion rounding).
"""
import math
import struct

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pyfusion import _fusion, demo

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")


@pytest.fixture(scope="module")
def result():
    return demo.run(quick=True, seed=3)


def rot(q):
    q = np.asarray(q, dtype=np.float64)
    return Rotation.from_quat(q[:, [1, 2, 3, 0]])


def euler_deg(q):
    """[roll, pitch, yaw] from scipy's intrinsic ZYX (yaw, pitch, roll)."""
    return rot(q).as_euler("ZYX", degrees=True)[:, ::-1]


def err_deg(q_est, q_true):
    return np.degrees((rot(q_est).inv() * rot(q_true)).magnitude())


def row(result, claim):
    (r,) = [r for r in result.rows if r.claim == claim]
    return r


def test_static_drift_and_precision(result):
    st = result.experiments["static"]
    roll = euler_deg(st.q_fused)[:, 0]
    assert len(roll) == 1000  # 1,000 samples at 200 Hz (docs/design.md's reading of "each 5s")
    assert row(result, "static drift").value == pytest.approx(np.ptp(roll), abs=2e-3)
    lg = result.experiments["static_long"]
    e = euler_deg(lg.q_fused)
    e[:, 2] = (e[:, 2] - e[0, 2] + 180) % 360 - 180
    assert row(result, "precision").value == pytest.approx(e.std(axis=0, ddof=1).max(), abs=2e-3)
    assert row(result, "static accuracy (not claimed)").value == pytest.approx(
        err_deg(lg.q_fused, lg.q_true).mean(), abs=1e-3)


def test_effective_resolution(result):
    # plateaus found from the truth: the last 1 s of each run of constant attitude
    found = None
    names = sorted((k for k in result.experiments if k.startswith("steps_")),
                   key=lambda k: float(k[6:]))
    assert names
    for name in names:
        size = float(name[6:])
        e = result.experiments[name]
        moving = np.r_[True, err_deg(e.q_true[1:], e.q_true[:-1]) > 1e-9]
        ends = [i for i in range(1, len(moving)) if moving[i] and not moving[i - 1]] + [len(moving)]
        roll = euler_deg(e.q_fused)[:, 0]
        means = np.array([roll[j - 200:j].mean() for j in ends])
        true_steps = np.diff([euler_deg(e.q_true[j - 1:j])[0, 0] for j in ends])
        assert np.allclose(true_steps, size, atol=1e-6)
        if found is None and np.all(np.abs(np.diff(means) - size) < 0.5 * size):
            found = size
    got = row(result, "effective resolution").value
    assert (math.isnan(got) and found is None) or got == found


@pytest.mark.parametrize("name,claim", [
    ("sustained_vertical", "5 g sustained, along gravity"),
    ("sustained_horizontal", "5 g sustained, horizontal"),
    ("pulses", "5 g brief pulses (50 ms)"),
    ("vibration", "5 g vibration (37 Hz)"),
])
def test_acceleration_rows(result, name, claim):
    e = result.experiments[name]
    a = np.linalg.norm(e.extra["acc_lin_m_s2"], axis=1)
    on = np.flatnonzero(a > 0)
    # the experiment really reaches 5 g of linear acceleration (vibration: per axis)
    peak = np.abs(e.extra["acc_lin_m_s2"]).max() if name == "vibration" else a.max()
    assert peak == pytest.approx(5 * 9.80665, rel=2e-3)
    err = err_deg(e.q_fused, e.q_true)
    base = err[on[0] - 100:on[0]].mean()
    want = err[on[0]:on[-1] + 101].max() - base
    assert row(result, claim).value == pytest.approx(want, abs=1e-3)


@pytest.mark.parametrize("name,claim", [("dynamic", "dynamic tracking, 40 deg/s"),
                                        ("dynamic_fast", "dynamic tracking, 300 deg/s")])
def test_dynamic_rows(result, name, claim):
    e = result.experiments[name]
    rms = np.sqrt(np.mean(err_deg(e.q_fused, e.q_true) ** 2))
    assert row(result, claim).value == pytest.approx(rms, abs=1e-3)
    # the truth really moves by tens of degrees
    assert err_deg(e.q_true, e.q_true[:1].repeat(len(e.q_true), 0)).max() > 20


def test_pipeline_from_the_register_bytes(result):
    """Re-run Fig. 1's static experiment from the recorded bytes with struct
    parsing, the calibration formulas in float64 and the bare C filter."""
    rec, sl = result.recording, result.spans["static"]
    cal = result.calibration
    if not cal:
        pytest.skip("pyfusion.calib not available: the demo ran uncalibrated")
    imu = np.array([struct.unpack(">7h", bytes(b)) for b in rec.imu_bytes[sl]], np.float64)
    mag_xzy = np.array([struct.unpack(">3h", bytes(b)) for b in rec.mag_bytes[sl]], np.float64)
    mag = mag_xzy[:, [0, 2, 1]]
    g, a, m = cal["gyro"], cal["acc"], cal["mag"]
    gyr = (imu[:, 4:7] - g.bias_lsb) * g.gain_rad_s_lsb
    if "imu" in cal:  # the gyro's 3x3 from the hand-held session, the bias at rest
        b, mg3 = cal["imu"].gyro.affine()
        np.testing.assert_array_equal(b, np.float32(g.bias_lsb))
        gyr = (imu[:, 4:7] - b) @ mg3.T
    acc = (imu[:, 0:3] + a.offset) @ np.asarray(a.matrix).T
    mg = (mag + m.offset) @ np.asarray(m.matrix).T
    use = rec.mag_new[sl] & ~np.any(mag == -4096, axis=1)
    use[0] = rec.t_mag_s[0] <= rec.traj.t_s[sl][0]  # start-up reads the latest sample
    f = _fusion.FusionCore(1 / 200, 0.01, math.radians(rec.earth.inclination_deg), mode=_fusion.MODE_PAPER)
    q = np.empty((len(gyr), 4), np.float32)
    st = np.empty(len(gyr), np.int8)
    f32 = lambda x: np.ascontiguousarray(x, np.float32)  # noqa: E731
    f.update_batch(f32(gyr), f32(acc), f32(mg), use.astype(np.uint8), q, st)
    # float64 vs float32 calibration arithmetic: inputs differ by ~1e-7 relative,
    # the filter is contracting, so outputs agree to well below 1e-3 deg
    assert err_deg(q, result.experiments["static"].q_fused).max() < 1e-3
    assert np.all(st == 0)


def test_demo_calibrates_the_gyro(result):
    """The gyro's 3x3 comes from a hand-held session of the same simulated
    device (the same drawn matrices) and is close to the truth; the note says
    what was recovered."""
    cal = result.calibration
    srec = cal["imu_recording"]
    np.testing.assert_array_equal(srec.truth["gyro_matrix"], result.recording.truth["gyro_matrix"])
    icl = cal["imu"]
    assert icl.quality.n_poses >= 12
    g_lsb = 65.5 * 180.0 / math.pi
    err = demo.imu_errors(icl.gyro.affine()[1], icl.acc.affine()[1], srec.truth, g_lsb, 4096.0)
    assert err["gyro_scale_pct"] < 0.2 and err["gyro_mis_deg"] < 0.1 and err["acc_mis_deg"] < 0.05
    (note,) = [n for n in result.notes if n.startswith("IMU calibration")]
    assert "gyro scale error %.3f %%" % err["gyro_scale_pct"] in note


def test_main_prints_the_table(result, capsys, tmp_path):
    assert demo.main(["--quick", "--no-plots", "--seed", "3", "--devices", "2",
                      "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for claim in ("static drift", "precision", "effective resolution", "5 g brief pulses",
                  "5 g vibration",
                  "dynamic tracking", "motor interference"):
        assert claim in out
    assert "1000 samples at 200 Hz" in out and "over 2 devices" in out
    assert not any(tmp_path.iterdir())
    # the range column is the min .. max over the seeds 3 and 4
    other = demo.run(quick=True, seed=4)
    (line,) = [ln for ln in out.splitlines() if ln.startswith("precision ")]
    v = [row(result, "precision").value, row(other, "precision").value]
    assert "%.3g .. %.3g deg" % (min(v), max(v)) in line
    assert row(result, "precision").text in line


def test_figures_or_how_to_get_them(result, tmp_path, monkeypatch, capsys):
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        pass
    else:
        paths = demo.save_figures(result, str(tmp_path))
        assert [p.rsplit("/", 1)[1] for p in paths] == ["fig1_static_roll.png", "fig2_dynamic.png"]
        for p in paths:
            with open(p, "rb") as fh:
                assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    import sys
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # as if not installed
    assert demo.save_figures(result, str(tmp_path / "none")) is None
    monkeypatch.setattr(demo, "run", lambda quick, seed, mode="paper": result)
    demo.main(["--out", str(tmp_path / "none")])
    assert "matplotlib not installed" in capsys.readouterr().out


def test_runs_without_calibration(monkeypatch):
    """Without pyfusion.calib the demo skips calibration, says so, and still
    computes every row (errors vs truth then include the raw sensor errors)."""
    import sys
    monkeypatch.setitem(sys.modules, "pyfusion.calib", None)
    res = demo.run(quick=True, seed=3)
    assert any("calibration skipped" in n for n in res.notes)
    assert not res.calibration
    st = res.experiments["static"]
    assert row(res, "static drift").value == pytest.approx(np.ptp(euler_deg(st.q_fused)[:, 0]),
                                                            abs=2e-3)
    assert all(np.isfinite(r.value) or r.claim == "effective resolution" for r in res.rows)


def test_motor_row(result):
    e = result.experiments["motor"]
    on = np.flatnonzero(e.extra["motor_a"] > 0)
    assert on.size == int(round(demo.MOTOR_ON_S * 200))
    err = err_deg(e.q_fused, e.q_true)
    want = err[on[0]:].max() - err[on[0] - 100:on[0]].mean()
    assert row(result, "motor interference").value == pytest.approx(want, abs=1e-3)
    # the disturbance really reaches the magnetometer: the acc/mag attitude moves
    am = err_deg(np.nan_to_num(e.q_accmag, nan=1.0), e.q_true)
    assert am[on].mean() > 5 * am[on[0] - 100:on[0]].mean()


def test_robust_column_is_the_robust_mode(result):
    """The robust-mode column is the same session through the package's default
    mode, measured the same way: it sets the motor field and the vibration
    aside (heading about z only; the earth-frame low-pass), where the paper's
    method is off by tens of degrees."""
    rob = demo.run(quick=True, seed=3, mode="robust")  # the fixture's session
    assert [r.claim for r in rob.rows] == [r.claim for r in result.rows]
    by = lambda rows: {r.claim: r.value for r in rows}
    p, r = by(result.rows), by(rob.rows)
    assert r["5 g vibration (37 Hz)"] < 0.2 * p["5 g vibration (37 Hz)"]
    assert r["motor interference"] < 0.2 * p["motor interference"]
    assert not np.array_equal(rob.experiments["static"].q_fused, result.experiments["static"].q_fused)


def test_robust_mode_on_the_default_session():
    """The demo's own session (seed 0, full length), as `python -m pyfusion
    demo` prints it: at rest the robust mode is at least as quiet as the
    paper's method (static drift and precision no larger: measured 0.199 /
    0.017 deg against 0.267 / 0.036) and resolves at least as small a step;
    every row where it is worse carries its reason under the table."""
    paper = demo.run(seed=0)
    rob = demo.run(seed=0, mode="robust")
    p = {r.claim: r.value for r in paper.rows}
    r = {x.claim: x.value for x in rob.rows}
    for claim in ("static drift", "precision", "effective resolution"):
        assert r[claim] <= p[claim], (claim, r[claim], p[claim])
    worse = demo.robust_worse(paper.rows, rob.rows)
    assert set(worse) <= set(demo.ROBUST_WORSE_WHY), worse
    table = demo.format_table(paper.rows, robust=rob.rows)
    for claim in worse:
        assert ("* robust mode worse than the paper's method on %s: %s"
                % (claim, demo.ROBUST_WORSE_WHY[claim])) in table


def test_robust_dynamic_rows_with_and_without_the_gyro_scale_calibration():
    """The demo's default session (seed 0). With the gyro's 3x3 from the
    hand-held session (calibrate_imu), the robust mode tracks the 40 and
    300 deg/s rows within 0.6 deg rms. Without it (the gyro's scale and
    cross-axis errors of the data sheet left in), the robust mode, which
    trusts its gyro for seconds, stays within 25 % of the paper's method,
    whose 0.5 s correction follows the accelerometer in these rotations
    about the sensor."""
    rows = ("dynamic tracking, 40 deg/s", "dynamic tracking, 300 deg/s")
    cal = {r.claim: r.value for r in demo.run(seed=0, mode="robust").rows}
    for claim in rows:
        assert cal[claim] <= 0.6, (claim, cal[claim])
    p = {r.claim: r.value for r in demo.run(seed=0, imu_calib=False).rows}
    r = {r.claim: r.value for r in demo.run(seed=0, mode="robust", imu_calib=False).rows}
    for claim in rows:
        assert r[claim] <= 1.25 * p[claim], (claim, r[claim], p[claim])
        # the uncalibrated gyro really costs accuracy: the test sees the error it bounds
        assert r[claim] > cal[claim], (claim, r[claim], cal[claim])
