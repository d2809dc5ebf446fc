"""The IMU calibration (csrc/pf_calib_imu.c through pyfusion.calibrate_imu):
gyro 3x3 + bias and the accelerometer's 9-parameter model from a simulated
hand-held session, checked against

* the simulator's truth (physical: the drawn gyro and accelerometer
  matrices), over 20 devices with the data sheet's spreads;
* an independent float64 reference that solves the same model with
  scipy.optimize.least_squares over the stored log, re-integrating every gyro
  sample exactly (tests/reference_calib_imu.py);
* the refusals, each with its own status and message.

Sessions: pyfusion.sim.handheld_poses, 14 poses over the sphere held 4-6 s,
joined by 2-3.5 s hand motions (about 110 s), MPU6050 at +-500 deg/s and
+-8 g, 200 Hz, with sensitivity errors of 1 % and cross-axis errors of
0.67 % standard deviation (the data sheet's 3 % and 2 % at three sigma), the
data sheet's noise, bias instability and g-sensitivity; an HMC5883L with hard
and soft iron on its own 75 Hz clock.
"""
import math
import os
import subprocess

import numpy as np
import pytest

import pyfusion
from pyfusion import _calib_imu, sensors, sim
from pyfusion.calib import CalibrationError, CalibStatus

import reference_calib_imu as ref
from conftest import C_HARNESS, CSRC, need

FS = 200.0
SOFT = np.array([[1.03, 0.02, -0.01], [0.02, 0.98, 0.015], [-0.01, 0.015, 1.01]])
GYRO_FS_DPS, ACC_FS_G = 500, 8
GAIN = math.radians(1.0) / 65.5          # rad/s per count at +-500 deg/s
SEEDS = range(20)


def device(**kw):
    base = dict(gyro_fs=1, accel_fs=2, gyro_scale_err=0.01, gyro_cross_axis=0.02 / 3,
                acc_scale_err=0.01, acc_cross_axis=0.02 / 3)
    base.update(kw)
    return sim.Mpu6050Config(**base)


def session(seed, n_poses=14, imu=None, mag=None, **kw):
    opts = dict(hold_s=(4.0, 6.0), move_s=(2.0, 3.5))
    opts.update(kw)
    tr, poses = sim.handheld_poses(FS, n_poses=n_poses, seed=seed + 1000, **opts)
    mag = mag or sim.Hmc5883lConfig(gain=1, rate_hz=75.0, hard_iron_ut=(12.0, -8.0, 20.0),
                                    soft_iron=SOFT, scale_err=0.01)
    rec = sim.simulate(tr, imu or device(), mag, seed=seed)
    mraw = sensors.hmc5883l_parse(rec.mag_bytes, rec.mag.gain).raw
    return rec, poses, mraw


def calibrate(rec, mraw, **kw):
    fs = (250, 500, 1000, 2000)[rec.imu.gyro_fs]
    return pyfusion.calibrate_imu(rec.imu_raw[:, 4:7], rec.imu_raw[:, 0:3], 1.0 / FS,
                                  mag_raw=mraw, mag_new=rec.mag_new, gyro_fs_dps=fs,
                                  accel_fs_g=(2, 4, 8, 16)[rec.imu.accel_fs], **kw)


def truth_errors(cal, rec, gyro_m=None):
    """ref.errors with the chip's data-sheet sensitivities (counts per rad/s, per g)."""
    g_lsb = (131.0, 65.5, 32.8, 16.4)[rec.imu.gyro_fs] * 180.0 / math.pi
    a_lsb = (16384.0, 8192.0, 4096.0, 2048.0)[rec.imu.accel_fs]
    gm = cal.gyro.affine()[1] if gyro_m is None else gyro_m
    return ref.errors(gm, cal.acc.affine()[1], rec.truth, g_lsb, a_lsb)


@pytest.fixture(scope="module")
def twenty():
    """Calibrations of 20 simulated devices, and the same error measure for
    the data-sheet gain (what the filter had before)."""
    out = []
    for seed in SEEDS:
        rec, poses, mraw = session(seed)
        cal = calibrate(rec, mraw)
        err = truth_errors(cal, rec)
        before = truth_errors(cal, rec, np.eye(3) * GAIN)
        out.append(dict(cal=cal, err=err, before=before, rec=rec, poses=poses, mraw=mraw))
    return out


def test_twenty_devices_meet_the_targets(twenty):
    """Done-when figures of the issue: gyro scale <= 0.2 % (median), gyro
    misalignment <= 0.1 deg and accelerometer misalignment <= 0.05 deg (here
    asserted for the worst device too). The data-sheet gain leaves the
    sensitivity and cross-axis errors the simulator drew (median 1.5 %, so the
    measure itself sees them)."""
    gs = np.array([r["err"]["gyro_scale_pct"] for r in twenty])
    gm = np.array([r["err"]["gyro_mis_deg"] for r in twenty])
    am = np.array([r["err"]["acc_mis_deg"] for r in twenty])
    before = np.array([r["before"]["gyro_scale_pct"] for r in twenty])
    assert np.median(gs) <= 0.2 and gs.max() <= 0.2
    assert gm.max() <= 0.1
    assert am.max() <= 0.05
    assert np.median(before) > 0.8  # what calibration removed
    for r in twenty:
        q = r["cal"].quality
        assert q.n_poses == 14 and q.n_motions == 13
        assert q.rms_deg < 0.1 < q.rms_before_deg
        assert q.axis_coverage > 0.2 and q.pose_coverage > 0.5
        assert q.condition < 100.0


def test_agrees_with_least_squares_over_the_stored_log(twenty):
    """The streaming, linearised estimator against the float64 reference that
    re-integrates the stored gyro samples exactly. Tolerances: the
    linearisation's error is second order in the gyro's matrix error times
    the rotation angle (3 % and 3 rad give 5e-3 rad per motion, averaged over
    13 motions into about 1e-4 of E), the reference uses the simulator's hold
    intervals (trimmed by 10 samples) where the C detected its own, and float32
    rounding is 1e-6; E entries within 3e-4, the magnetometer frame's rotation
    within 5e-4 rad, the accelerometer matrix within 1e-4 relative, the bias
    within 0.3 counts (the rest noise of 4 s of samples is 0.02)."""
    for r in twenty[:3]:
        rec, cal = r["rec"], r["cal"]
        mb, mm = pyfusion.fit_ellipsoid(r["mraw"][rec.mag_new].astype(np.float64), field=1.0,
                                        reject=-4096).affine()
        rf = ref.fit(rec.imu_raw[:, 4:7], rec.imu_raw[:, 0:3], r["poses"], GAIN, 1.0 / FS,
                     r["mraw"], rec.mag_new, (mb, mm))
        assert rf["result"].success
        e_c = cal.gyro.affine()[1] / GAIN - np.eye(3)
        np.testing.assert_allclose(e_c, rf["e"], atol=3e-4)
        qm = cal.mag.affine()[1] @ np.linalg.inv(mm)  # Q of the C fit
        from scipy.spatial.transform import Rotation
        np.testing.assert_allclose(Rotation.from_matrix(qm).as_rotvec(), rf["phi"], atol=5e-4)
        w_c = cal.acc.affine()[1]
        np.testing.assert_allclose(w_c, rf["acc_w"], atol=1e-4 * np.abs(rf["acc_w"]).max())
        np.testing.assert_allclose(cal.acc.affine()[0], rf["acc_b"], atol=1e-4 * 4096)
        np.testing.assert_allclose(cal.gyro.affine()[0], rf["gyro_b"], atol=0.3)


def test_gravity_only_fits_too_and_the_field_sees_its_frame():
    """Without the magnetometer the gravity residuals alone fit the gyro
    (every rotation here has components off the vertical). With it, the fit
    also finds the rotation between the magnetometer calibration's frame and
    the accelerometer's: a board whose magnetometer is mounted 2 deg off
    (soft iron times a 2 deg turn) gets 2 deg back, and the aligned
    magnetometer calibration points the field along its true body direction
    within 0.05 deg (0.1 deg of noise and fit error at a single pose)."""
    from scipy.spatial.transform import Rotation
    turn = Rotation.from_rotvec(np.radians(2.0) * np.array([0.6, -0.64, 0.48])).as_matrix()
    mag = sim.Hmc5883lConfig(gain=1, rate_hz=75.0, hard_iron_ut=(12.0, -8.0, 20.0),
                             soft_iron=turn @ SOFT, scale_err=0.0)
    rec, poses, mraw = session(4, mag=mag)
    cal = calibrate(rec, mraw)
    only = pyfusion.calibrate_imu(rec.imu_raw[:, 4:7], rec.imu_raw[:, 0:3], 1.0 / FS,
                                  gyro_fs_dps=GYRO_FS_DPS, accel_fs_g=ACC_FS_G)
    assert only.mag is None and only.quality.mag_rms_deg == 0.0
    for c in (cal, only):
        err = truth_errors(c, rec)
        assert err["gyro_scale_pct"] < 0.2 and err["gyro_mis_deg"] < 0.1
    assert cal.quality.mag_rotation_deg == pytest.approx(2.0, abs=0.1)
    # the field through the aligned calibration vs the true field in the
    # accelerometer's frame (Q of the polar factor: the body frame as fitted)
    q = truth_errors(cal, rec)["q"]
    ang = []
    for p in poses:
        m = mraw[p][rec.mag_new[p]].astype(np.float64).mean(0)
        c = cal.mag.apply(m[None])[0]
        h_body = sim.quat_rotate(sim.quat_conj(rec.traj.quat[p.start]), rec.earth.vector_ut)
        t = q @ h_body
        ang.append(np.degrees(np.arccos(np.clip(c @ t / np.linalg.norm(c) / np.linalg.norm(t), -1, 1))))
    assert np.median(ang) < 0.05


# ---- refusals ----------------------------------------------------------------

def refusal(rec, mraw, **kw):
    with pytest.raises(CalibrationError) as ei:
        calibrate(rec, mraw, **kw)
    return ei.value


def test_refuses_too_few_poses():
    rec, _, mraw = session(0, n_poses=8)
    e = refusal(rec, mraw)
    assert e.status == CalibStatus.E_CALIB_FEW
    assert "too few static poses: 8, at least 12" in str(e)


def test_refuses_motion_during_the_static_poses():
    """Poses held in a hand (0.8 deg/s of tremor) never keep still: the holds
    are seen, no pose is kept, and the refusal says why."""
    rec, _, mraw = session(1, tremor_dps=0.8)
    e = refusal(rec, mraw)
    assert e.status == CalibStatus.E_CALIB_MOTION
    assert "motion during the static poses" in str(e) and "tremor" in str(e)
    # a pose that passes the detector but whose spread exceeds the limit
    rec, _, mraw = session(1, tremor_dps=0.15)
    e = refusal(rec, mraw, max_std_dps=0.05)
    assert e.status == CalibStatus.E_CALIB_MOTION
    assert "motion during a static pose" in str(e)


def test_refuses_rotations_about_one_axis():
    """Every motion turns about body x: the gyro's y and z rows are not
    observed (and the poses' gravity lies in a plane)."""
    rec, _, mraw = session(2, n_poses=13, axes=(1.0, 0.0, 0.0), wobble_deg=0.0)
    e = refusal(rec, mraw)
    assert e.status == CalibStatus.E_CALIB_AXES
    assert "rotations about too few axes" in str(e)


def test_refuses_gyro_saturation_during_a_motion():
    """+-250 deg/s and quick hand motions (0.5-0.8 s): the gyro hits its rail."""
    rec, _, mraw = session(3, imu=device(gyro_fs=0), move_s=(0.5, 0.8))
    assert (np.abs(rec.imu_raw[:, 4:7].astype(np.int32)) >= 32767).any()
    e = refusal(rec, mraw)
    assert e.status == CalibStatus.E_CALIB_SATURATED
    assert "gyro saturation during a motion" in str(e) and "250 deg/s" in str(e)


def test_refusal_statuses_and_messages_are_distinct():
    codes = {CalibStatus.E_CALIB_FEW, CalibStatus.E_CALIB_MOTION, CalibStatus.E_CALIB_AXES,
             CalibStatus.E_CALIB_SATURATED}
    assert len({int(c) for c in codes}) == 4
    assert all(-39 <= int(c) <= -20 for c in codes)


# ---- streaming -----------------------------------------------------------------

def core_for(rec, mraw, n=None):
    n = rec.imu_raw.shape[0] if n is None else n
    core = _calib_imu.ImuCore(1.0 / FS, 1, 2, 0.5, 0.05, 0.1, 0.5, -4096)
    st = np.empty(n, np.int8)
    core.add_batch(np.ascontiguousarray(rec.imu_raw[:n, 4:7]),
                   np.ascontiguousarray(rec.imu_raw[:n, 0:3]),
                   np.ascontiguousarray(mraw[:n].astype(np.int16)),
                   np.ascontiguousarray(rec.mag_new[:n], np.uint8), st)
    return core, st


SOLVE = (1.0, 12, 0.25, 0.1, 1e4, 20, 0.0, 0.5)


def test_poses_are_the_holds_and_solve_leaves_the_state(twenty):
    """The detector keeps one pose per hold, each the hold's own mean
    accelerometer (within the rest noise), and a solve changes nothing: an
    open pose counts as it will once closed (same affine maps, bit for bit)."""
    rec, poses, mraw = twenty[5]["rec"], twenty[5]["poses"], twenty[5]["mraw"]
    core, _ = core_for(rec, mraw)
    got = core.poses()
    assert len(got) == len(poses)
    for p, g in zip(poses, got):
        hold = rec.imu_raw[p, 0:3].astype(np.float64).mean(0)
        assert np.abs(np.array(g["acc"]) - hold).max() < 2.0  # counts (1 count = 0.24 mg)
        assert p.stop - p.start - 60 < g["n"] <= p.stop - p.start
    # stop in the middle of the last hold: it is open, and counts
    end = poses[-1].start + 400
    open_core, _ = core_for(rec, mraw, end)
    before = open_core.state_bytes()
    st1, r1, _ = open_core.solve(None, None, *SOLVE)
    assert open_core.state_bytes() == before and st1 == 0
    # the same samples, then a motion closes the pose: identical maps
    closed, _ = core_for(rec, mraw, end)
    n_more = 40
    g = np.ascontiguousarray(np.repeat(rec.imu_raw[end - 1:end, 4:7], n_more, 0))
    g[:, 0] += 2000  # a turn of 30 deg/s about x
    a = np.ascontiguousarray(np.repeat(rec.imu_raw[end - 1:end, 0:3], n_more, 0))
    closed.add_batch(g, a, np.zeros((n_more, 3), np.int16), np.zeros(n_more, np.uint8),
                     np.empty(n_more, np.int8))
    assert closed.n_pose == len(poses)
    st2, r2, _ = closed.solve(None, None, *SOLVE)
    assert st2 == 0 and r2 == r1


def test_poses_beyond_the_table_are_ignored():
    """The state keeps IMU_MAX_POSES poses; a longer session still calibrates
    from the first ones, and add says the table is full."""
    rec, poses, mraw = session(6, n_poses=18, hold_s=(2.0, 3.0), move_s=(1.5, 2.5))
    core, st = core_for(rec, mraw)
    assert core.n_pose == pyfusion.IMU_MAX_POSES
    assert (st == -23).any()  # PF_E_CALIB_FULL
    cal = calibrate(rec, mraw)
    assert cal.quality.n_poses == pyfusion.IMU_MAX_POSES
    err = truth_errors(cal, rec)
    assert err["gyro_scale_pct"] < 0.2 and err["gyro_mis_deg"] < 0.1


def test_state_fits_in_two_kilobytes():
    """The README's figures: a 2,048-byte state keeping up to 15 poses."""
    assert _calib_imu.STATE_SIZE == 2048 and pyfusion.IMU_MAX_POSES == 15
    assert _calib_imu.POSE_SIZE == 32 and _calib_imu.MOTION_SIZE == 76


# ---- the result ------------------------------------------------------------------

def test_apply_affine_and_c_header(twenty, tmp_path):
    """apply is c = M (raw - b) in float32 (pf_calib_affine_apply); the C
    header carries the full matrices and reads back bit for bit."""
    cal = twenty[0]["cal"]
    rec = twenty[0]["rec"]
    raw = rec.imu_raw[:500]
    gyr, acc = cal.apply(raw[:, 4:7], raw[:, 0:3])
    b, m = cal.gyro.affine()
    want = (raw[:, 4:7].astype(np.float32) - b.astype(np.float32)) @ m.astype(np.float32).T
    np.testing.assert_allclose(gyr, want, rtol=1e-6, atol=1e-7)
    assert set(cal.affine()) == {"gyro", "acc", "mag"}
    np.testing.assert_array_equal(acc, cal.acc.apply(raw[:, 0:3]))
    # the static poses read 1 g through the accelerometer's calibration: the
    # fit's residual is 0.01 % rms over 14 poses (0.4 mg of noise in a 4 s
    # mean), so every pose within 5e-4 (five sigma)
    for p in twenty[0]["poses"]:
        g = np.linalg.norm(cal.acc.apply(rec.imu_raw[p, 0:3]).mean(0))
        assert g == pytest.approx(1.0, abs=5e-4)
    cc = need("gcc")
    (tmp_path / "cal.h").write_text(cal.to_c_header("PF_CAL"))
    exe = tmp_path / "main"
    subprocess.run([cc, "-std=c99", "-Wall", "-Werror", "-I", str(tmp_path), "-I", CSRC,
                    os.path.join(C_HARNESS, "calib_imu_header.c"), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split("\n")
    for line, part in zip(out, (cal.gyro, cal.acc, cal.mag)):
        b, m = part.affine()
        vals = [float.fromhex(v) for v in line.split()]
        assert vals == [float(np.float32(v)) for v in list(b) + list(m.ravel())]


def test_with_gyro_bias_keeps_the_matrix(twenty):
    cal = twenty[0]["cal"]
    c2 = cal.with_gyro_bias([1.0, -2.0, 3.5])
    np.testing.assert_array_equal(c2.gyro.affine()[1], cal.gyro.affine()[1])
    np.testing.assert_array_equal(c2.gyro.affine()[0], [1.0, -2.0, 3.5])
    with pytest.raises(ValueError):
        cal.with_gyro_bias([1.0, 2.0])


@pytest.mark.parametrize("kw,exc,text", [
    (dict(gyro_raw=np.zeros((10, 2))), ValueError, "gyro_raw: expected shape (N, 3)"),
    (dict(acc_raw=np.zeros((9, 3))), ValueError, "acc_raw: expected 10 rows"),
    (dict(gyro_raw=np.full((10, 3), 0.5)), ValueError, "gyro_raw: raw counts must be integers"),
    (dict(dt_s=0.0), ValueError, "dt_s"),
    (dict(gyro_fs_dps=300), ValueError, "gyro_fs_dps"),
    (dict(accel_fs_g=3), ValueError, "accel_fs_g"),
    (dict(mag_new=np.ones(10, bool)), ValueError, "given without mag_raw"),
    (dict(min_axis_coverage=2.0), ValueError, "min_axis_coverage"),
    (dict(mag_reject=1.5), TypeError, "mag_reject"),
])
def test_bad_arguments_name_themselves(kw, exc, text):
    args = dict(gyro_raw=np.zeros((10, 3), np.int16), acc_raw=np.zeros((10, 3), np.int16),
                dt_s=0.005)
    args.update(kw)
    with pytest.raises(exc) as ei:
        pyfusion.calibrate_imu(args.pop("gyro_raw"), args.pop("acc_raw"), args.pop("dt_s"), **args)
    assert text in str(ei.value)


# ---- command line --------------------------------------------------------------

def test_command_line_fits_a_hand_held_log(tmp_path):
    """``python -m pyfusion calibrate`` finds the poses in a log of raw counts
    with a time column, writes the affine constants calibrate_imu returns,
    and refuses (exit 1, no header) a log of poses held in a hand."""
    import sys
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    rec, _, mraw = session(8, n_poses=13, hold_s=(2.0, 3.0), move_s=(1.5, 2.5))

    def write(path, rec, mraw):
        raw = rec.imu_raw
        cols = np.column_stack([np.arange(len(raw)) / FS, raw[:, 4:7], raw[:, 0:3], mraw,
                                rec.mag_new.astype(int)])
        with open(path, "w") as fh:
            fh.write("t,gx,gy,gz,ax,ay,az,mx,my,mz,mag_new\n")
            for r in cols:
                fh.write("%.3f," % r[0] + ",".join("%d" % v for v in r[1:]) + "\n")

    csv = tmp_path / "hand.csv"
    write(csv, rec, mraw)
    run = lambda *a: subprocess.run([sys.executable, "-m", "pyfusion", "calibrate", *a],  # noqa: E731
                                    cwd=root, capture_output=True, text=True)
    r = run(str(csv), "--gyro-fs", "500", "--acc-fs", "8", "--header", str(tmp_path / "c.h"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "imu: gyro 3x3 and accelerometer model from 13 static poses" in r.stdout
    cal = calibrate(rec, mraw)
    hdr = (tmp_path / "c.h").read_text()
    want = cal.to_c_header("PF_CAL")
    body = lambda s: s[s.index('#include "pf_calib.h"'):s.index("#endif")]  # noqa: E731
    assert body(hdr) == body(want)
    assert "pf_calib_affine_t PF_CAL_GYRO" in hdr and "PF_CAL_MAG" in hdr
    rec2, _, mraw2 = session(8, n_poses=13, hold_s=(2.0, 3.0), move_s=(1.5, 2.5), tremor_dps=0.8)
    write(tmp_path / "held.csv", rec2, mraw2)
    # --imu on: the refusal is the IMU fit's own (auto would fall back to the bias
    # and field fits for a log with fewer than 12 poses kept, and refuse those)
    r = run(str(tmp_path / "held.csv"), "--gyro-fs", "500", "--acc-fs", "8", "--imu", "on")
    assert r.returncode == 1 and "imu: REFUSED - E_CALIB_MOTION" in r.stdout
    assert not (tmp_path / "held_calib.h").exists()
    # auto: the refused IMU fit's reason printed, then the bias and field fits
    r = run(str(tmp_path / "held.csv"), "--gyro-fs", "500", "--acc-fs", "8")
    assert "imu: not fitted (" in r.stdout and "); bias and field fits" in r.stdout, r.stdout
    assert "gyro: bias" in r.stdout or "gyro: REFUSED" in r.stdout, r.stdout
    assert "acc:" in r.stdout and "mag:" in r.stdout, r.stdout
    # --imu off: no IMU fit on a log it would fit
    r = run(str(csv), "--gyro-fs", "500", "--acc-fs", "8", "--imu", "off")
    assert "imu:" not in r.stdout and "acc:" in r.stdout, r.stdout


def test_command_line_device_log_writes_the_affine_maps(tmp_path):
    """A device log (``python -m pyfusion record``'s format: ranges and rate in
    its description line, empty magnetometer cells on rows without a new
    sample) of a hand-held session: the calibration file carries the IMU fit's
    three affine maps, bit for bit what calibrate_imu returns."""
    import sys
    from pyfusion import calfile, devlog
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    rec, _, mraw = session(9, n_poses=13, hold_s=(2.0, 3.0), move_s=(1.5, 2.5))
    meta = {"format": "pyfusion-log", "version": 1, "firmware": "test", "rate_hz": FS,
            "gyro_fs": 1, "accel_fs": 2, "mag_chip": "hmc5883l", "mag_range": 1,
            "gyro_range_dps": 500, "accel_range_g": 8, "gyro_lsb_per_dps": 65.5,
            "cal_source": "none"}
    path = tmp_path / "dev.csv"
    with open(path, "w") as fh:
        fh.write(devlog.header(meta))
        for k, r in enumerate(rec.imu_raw):
            m = ",".join("%d" % v for v in mraw[k]) if rec.mag_new[k] else ",,"
            fh.write("%d,%d,%d,%d,%d,%d,%d,%d,%s,%d,0,0\n" % (
                k * 5000, r[0], r[1], r[2], r[3], r[4], r[5], r[6], m, int(rec.mag_new[k])))
    r = subprocess.run([sys.executable, "-m", "pyfusion", "calibrate", str(path), "-o",
                        str(tmp_path / "cal.json")], cwd=root, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "imu: gyro 3x3 and accelerometer model from 13 static poses" in r.stdout
    got = calfile.load(str(tmp_path / "cal.json"))
    cal = calibrate(rec, mraw)
    for name, part in (("gyro", cal.gyro), ("acc", cal.acc), ("mag", cal.mag)):
        b, m = part.affine()
        assert np.array_equal(np.float32(got.sensors[name]["b"]), np.float32(b))
        assert np.array_equal(np.float32(got.sensors[name]["M"]), np.float32(m))
