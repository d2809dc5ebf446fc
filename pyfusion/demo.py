"""pyfusion demo: the paper's validation, re-run on a simulated device.

One simulated MPU6050 + HMC5883L (data-sheet errors, hard and soft iron, the
magnetometer on its own 75 Hz clock) is switched on once and taken through a
session: a rest period and a sequence of poses covering the sphere for
calibration, then the paper's experiments. Every sample goes the way it goes
on the device: register bytes -> pf_sensors parsers -> calibration
(pyfusion.calib: gyro bias of eq. (1)-(2), ellipsoid fits of the
accelerometer and magnetometer; beyond the paper, the gyro's 3x3 from a
separate hand-held session of the same device, pyfusion.calibrate_imu) ->
the C filter at the IMU rate, using a magnetometer sample only on the step
where it is new.

The table compares each claim of the paper (section 4-5) with the figure
measured here. "Each 5s" is read as 1,000 samples at 200 Hz (docs/design.md).
Figures like the paper's Fig. 1 and Fig. 2 are written as PNG to --out
(default demo_out/) when matplotlib is installed (pip install matplotlib;
in a clone, pip install '.[plot]').
"""
import argparse
import importlib
import math
import os
import sys
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import _fusion, sensors, sim

RATE_HZ = 200.0
ALPHA = 0.01
# staircase timing: the filter restarts at each experiment and converges with
# a time constant dt / alpha = 0.5 s, so the first plateau is taken after 3 s
STEP_LEAD_S = 3.0
# rest before each experiment: 5 time constants of the heading correction,
# which runs at the magnetometer's 75 Hz: 5 * (1 / 75) / alpha = 6.7 s
SETTLE_S = 7.0
MOTOR_A, MOTOR_ON_S, MOTOR_FRACTION = 10.0, 2.0, 0.3
DEG = 180.0 / math.pi
# The hand-held IMU calibration session, recorded separately from the main
# session with the same device (its drawn matrices are the simulator's first
# draws, so the same seed gives the same chip): about 2 minutes with 14 poses
# (the quick demo 12 poses in about 45 s).
IMU_SESSION = {"full": dict(n_poses=14, hold_s=(4.0, 6.0), move_s=(2.0, 3.5), seed=7),
               "quick": dict(n_poses=12, hold_s=(1.5, 2.5), move_s=(1.2, 2.0), seed=7)}


@dataclass
class Row:
    claim: str
    paper: str
    value: float      # the measured figure, in unit
    unit: str
    text: str         # how the value reads in the table
    method: str


@dataclass
class Experiment:
    """One experiment's arrays: the truth and what the pipeline produced."""

    t_s: np.ndarray
    q_true: np.ndarray     # (N, 4) float64
    q_fused: np.ndarray    # (N, 4) float32 from the C filter
    q_accmag: np.ndarray   # (N, 4) acc/mag-only attitude (eq. (9)-(18)); NaN where none
    status: np.ndarray     # (N,) int8 filter statuses
    euler_fused: np.ndarray  # (N, 3) roll, pitch, yaw rad, C eq. (20)
    acc: np.ndarray        # (N, 3) calibrated accelerometer fed to the filter
    extra: dict = field(default_factory=dict)


@dataclass
class DemoResult:
    rows: list
    experiments: dict
    notes: list
    calibration: dict
    recording: object = None  # the sim.Recording of the whole session
    spans: Optional[dict] = None  # experiment name -> slice of the recording


# ---- the session -------------------------------------------------------------

def _device(seed):
    """The simulated device: data-sheet MPU6050, an HMC5883L with hard and soft
    iron as mounted near electronics."""
    imu = sim.Mpu6050Config(gyro_fs=1, accel_fs=2)
    soft = np.array([[1.03, 0.02, -0.01], [0.02, 0.98, 0.015], [-0.01, 0.015, 1.01]])
    mag = sim.Hmc5883lConfig(gain=1, rate_hz=75.0, hard_iron_ut=(12.0, -8.0, 20.0),
                             soft_iron=soft, scale_err=0.01, cross_axis=0.0)
    return imu, mag


def n_poses(quick):
    """Calibration poses covering the sphere."""
    return 20 if quick else 32


def _session(quick):
    """The segments of the session, in order, as (name, trajectory)."""
    r = RATE_HZ
    segs = []
    q_level = np.array([1.0, 0.0, 0.0, 0.0])
    q_static = sim.quat_from_euler_deg(10.0, -5.0, 30.0)
    end = [q_level]

    def put(name, tr):
        segs.append((name, tr))
        re = sim.quat_mul(end[0], sim.quat_conj(tr.q_start))
        end[0] = sim.quat_mul(re, tr.quat[-1])

    def add(name, tr):
        # concat re-bases each segment onto the previous end: go back to the
        # experiment attitude first, then rest so the (continuously running)
        # filter has settled from the previous experiment before this one
        if not name.startswith("cal_"):
            put("move", sim.slew(r, end[0], q_static, 0.5))
            put("settle", sim.static(SETTLE_S, r, q_static))
        put(name, tr)

    add("cal_rest", sim.static(3.0 if quick else 5.0, r, q_level))
    add("cal_sphere", sim.sphere_poses(r, n_poses=n_poses(quick),
                                       hold_s=0.4 if quick else 0.8, move_s=0.6, q_start=q_level))
    add("static", sim.static(5.0, r, q_static))  # 1000 samples at 200 Hz
    add("static_long", sim.static(10.0 if quick else 30.0, r, q_static))
    sizes = (0.05, 0.1, 0.2) if quick else (0.02, 0.05, 0.1, 0.2)
    n_steps = 3 if quick else 5
    for s in sizes:
        add(f"steps_{s:g}", sim.steps(r, s, n_steps, hold_s=1.5, move_s=0.1, lead_s=STEP_LEAD_S,
                                      q_start=q_static))
    add("sustained_vertical", sim.sustained_accel(6.0, r, 5.0, (0, 0, 1), start_s=1.0,
                                                  hold_s=3.0, ramp_s=0.5, q_start=q_static))
    add("sustained_horizontal", sim.sustained_accel(6.0, r, 5.0, (1, 0, 0), start_s=1.0,
                                                    hold_s=3.0, ramp_s=0.5, q_start=q_static))
    # 5 g peak on each earth axis at 37 Hz (0.9 mm of travel, a motor mount)
    vib = sim.vibration(3.0 if quick else 5.0, r, acc_amp_g=5.0, freq_hz=37.0,
                        ang_amp_deg=0.1, q_start=q_static)
    add("vibration", sim.concat(sim.static(1.0, r, q_static), vib))
    add("motor", sim.static(1.0 + MOTOR_ON_S + 2.0, r, q_static))
    add("pulses", sim.accel_pulses(4.0 if quick else 6.0, r, 5.0, width_s=0.05, period_s=1.0,
                                   direction=(1, 1, 0), first_s=1.0, q_start=q_static))
    # tens of degrees on every axis, pitch within +-40 deg and no angle near
    # +-180 deg, so the Euler plot of Fig. 2 has no gimbal-lock or wrap jumps
    add("dynamic", sim.rotation(5.0, r, peak_rate_dps=40.0, phase_rad=(0.0, 2.0, 2.0),
                                q_start=q_static, ramp_s=0.5))
    add("dynamic_fast", sim.rotation(4.0 if quick else 6.0, r, peak_rate_dps=300.0,
                                     freqs_hz=(0.4, 0.55, 0.7), q_start=q_static, ramp_s=0.5))
    return segs


def _simulate(quick, seed):
    segs = _session(quick)
    traj = sim.concat(*[tr for _, tr in segs])
    spans, i = {}, 0
    for name, tr in segs:
        if name not in ("move", "settle"):
            spans[name] = slice(i, i + tr.n)
        i += tr.n
    imu, mag = _device(seed)
    # a motor next to the magnetometer: MOTOR_A for MOTOR_ON_S during the
    # "motor" experiment, each amp adding a field along body x, so that full
    # current is MOTOR_FRACTION of the earth field (docs/sensors.md: 5 % to 60 %)
    t_on = spans["motor"].start / RATE_HZ + 1.0
    mag.motor_current_a = lambda t: np.where((t >= t_on) & (t < t_on + MOTOR_ON_S), MOTOR_A, 0.0)
    mag.motor_ut_per_a = (MOTOR_FRACTION * sim.SHIJIAZHUANG.field_ut / MOTOR_A, 0.0, 0.0)
    rec = sim.simulate(traj, imu, mag, sim.SHIJIAZHUANG, seed=seed)
    return rec, spans


# ---- the device-side pipeline ------------------------------------------------

def _parse(rec):
    imu = sensors.mpu6050_parse(rec.imu_bytes, rec.imu.gyro_fs, rec.imu.accel_fs)
    mag = sensors.hmc5883l_parse(rec.mag_bytes, rec.mag.gain)
    return imu, mag


def _calibrate(rec, spans, imu, mag, notes, quick, seed=0, imu_calib=True):
    """Calibration from the session's first segments. Returns functions mapping
    parsed data to what the filter gets, and a dict describing the fits."""
    gyr_raw = imu.raw[:, 4:7]
    acc_raw = imu.raw[:, 0:3].astype(np.float64)
    mag_raw = mag.raw.astype(np.float64)
    info = {}
    try:
        calib = importlib.import_module("pyfusion.calib")
    except ImportError:
        calib = None
    if calib is None:
        notes.append("calibration skipped: pyfusion.calib is not available; the filter gets "
                     "the data-sheet scaling only (errors vs truth include the sensor errors)")
        k_g = math.radians(1.0) / sensors.MPU6050_GYRO_LSB_PER_DPS[rec.imu.gyro_fs]
        return (lambda r: r * k_g, lambda a: a, lambda m: m, info)
    fs_dps = (250, 500, 1000, 2000)[rec.imu.gyro_fs]
    rest = spans["cal_rest"]
    gcal = calib.calibrate_gyro(gyr_raw[rest], full_scale_dps=fs_dps)
    sph = spans["cal_sphere"]
    acal = calib.fit_ellipsoid(acc_raw[sph], field=1.0)
    sel = np.zeros(len(mag_raw), bool)
    sel[sph] = True
    sel &= rec.mag_new
    mcal = calib.fit_ellipsoid(mag_raw[sel], field=1.0, reject=-4096)
    info.update(gyro=gcal, acc=acal, mag=mcal)
    gyro_f = gcal.apply
    icl = _calibrate_imu(rec, quick, seed, fs_dps, notes, info) if imu_calib else None
    if icl is not None:
        # the 3x3 from the hand-held session, the bias measured at rest now
        icl = icl.with_gyro_bias(gcal.bias_lsb)
        info["imu"] = icl
        gyro_f = icl.gyro.apply
    true_bias = rec.truth["gyro_offset_rad_s"][rest].mean(axis=0)
    notes.append(
        "calibration (pyfusion.calib): gyro bias from %d samples at rest (error vs truth %.3f "
        "deg/s); accelerometer ellipsoid fit rms %.3f %%, magnetometer ellipsoid fit rms %.3f %% "
        "(%d samples) over %d poses covering the sphere"
        % (gcal.n, float(np.max(np.abs(gcal.bias_rad_s - true_bias))) * DEG,
           acal.quality.rms_pct, mcal.quality.rms_pct, mcal.quality.n,
           n_poses(quick)))
    return gyro_f, acal.apply, mcal.apply, info


def _calibrate_imu(rec, quick, seed, fs_dps, notes, info):
    """The gyro's 3x3 from a hand-held session of the same device (None when
    refused or unavailable), and a note of what it recovered against the
    simulator's truth. The session's own magnetometer samples give the field
    reference (its ellipsoid fit, as on the device)."""
    try:
        calib_imu = importlib.import_module("pyfusion.calib_imu")
    except ImportError:
        return None
    hand, _ = sim.handheld_poses(RATE_HZ, **IMU_SESSION["quick" if quick else "full"])
    _, mag_cfg = _device(seed)
    srec = sim.simulate(hand, rec.imu, mag_cfg, rec.earth, seed=seed)
    if not np.array_equal(srec.truth["gyro_matrix"], rec.truth["gyro_matrix"]):
        raise AssertionError("the calibration session must simulate the same device")
    info["imu_recording"] = srec
    simu, smag = _parse(srec)
    afs = (2, 4, 8, 16)[rec.imu.accel_fs]
    try:
        icl = calib_imu.calibrate_imu(simu.raw[:, 4:7], simu.raw[:, 0:3], 1.0 / RATE_HZ,
                                      mag_raw=smag.raw, mag_new=srec.mag_new,
                                      gyro_fs_dps=fs_dps, accel_fs_g=afs)
    except ValueError as exc:  # CalibrationError included
        notes.append(f"IMU calibration refused ({exc}); the gyro gets the data-sheet gain")
        return None
    sl = slice(0, srec.traj.n)
    g_lsb = sensors.MPU6050_GYRO_LSB_PER_DPS[rec.imu.gyro_fs] * DEG  # counts per rad/s
    a_lsb = sensors.MPU6050_ACCEL_LSB_PER_G[rec.imu.accel_fs]
    k = math.radians(1.0) / sensors.MPU6050_GYRO_LSB_PER_DPS[rec.imu.gyro_fs]
    after = imu_errors(icl.gyro.affine()[1], icl.acc.affine()[1], rec.truth, g_lsb, a_lsb)
    before = imu_errors(np.eye(3) * k, icl.acc.affine()[1], rec.truth, g_lsb, a_lsb)
    q = icl.quality
    notes.append(
        "IMU calibration (pyfusion.calibrate_imu, beyond the paper) from a hand-held session of "
        "%d poses over %.0f s: gyro scale error %.3f %% (data-sheet gain %.2f %%), misalignment "
        "%.3f deg (%.2f deg); accelerometer misalignment %.3f deg, scale %.3f %%, vs the "
        "simulator's truth (largest axis); gravity residual %.3f deg rms (%.2f before); the "
        "filter gets the 3x3 with the bias measured at rest"
        % (q.n_poses, (sl.stop - sl.start) / RATE_HZ, after["gyro_scale_pct"],
           before["gyro_scale_pct"], after["gyro_mis_deg"], before["gyro_mis_deg"],
           after["acc_mis_deg"], after["acc_scale_pct"], q.rms_deg, q.rms_before_deg))
    return icl


def imu_errors(gyro_m, acc_m, truth, gyro_lsb_rad_s, acc_lsb_g):
    """A calibration against the simulator's drawn matrices, in the frame the
    accelerometer's calibration defines: D_a = acc_m A (calibrated g per true
    g) = Q S with Q a rotation (the frame, free) and S symmetric (scale on the
    diagonal, axis misalignment off it); D_g = Q^T gyro_m G - I (the gyro's
    scale and misalignment in that frame). Largest absolute entries, in
    percent and degrees."""
    a = np.asarray(truth["acc_matrix"]) * acc_lsb_g
    g = np.asarray(truth["gyro_matrix"]) * gyro_lsb_rad_s
    u, _, vt = np.linalg.svd(np.asarray(acc_m) @ a)
    q = u @ vt
    s = q.T @ np.asarray(acc_m) @ a
    dg = q.T @ np.asarray(gyro_m) @ g

    def off(x):
        return float(np.max(np.abs(x - np.diag(np.diag(x)))))
    return dict(gyro_scale_pct=100.0 * float(np.max(np.abs(np.diag(dg) - 1.0))),
                gyro_mis_deg=off(dg) * DEG,
                acc_scale_pct=100.0 * float(np.max(np.abs(np.diag(s) - 1.0))),
                acc_mis_deg=off(s) * DEG)


def _run_filter(gyr, acc, mag, use_mag, inclination_rad, mode="paper"):
    if mode == "paper":
        f = _fusion.FusionCore(1.0 / RATE_HZ, ALPHA, inclination_rad, _fusion.MODE_PAPER)
    else:  # the robust mode's defaults; it learns its field reference itself
        f = _fusion.FusionCore(1.0 / RATE_HZ, ALPHA, math.nan, _fusion.MODE_ROBUST)
    n = gyr.shape[0]
    q = np.empty((n, 4), np.float32)
    st = np.empty(n, np.int8)
    f.update_batch(np.ascontiguousarray(gyr, np.float32), np.ascontiguousarray(acc, np.float32),
                   np.ascontiguousarray(mag, np.float32), np.ascontiguousarray(use_mag, np.uint8),
                   q, st)
    return q, st


def _startup_mask(use_mag, mag_ok, magc, t, t_first_mag, sl):
    """use_mag for a filter started at sl.start: at start-up the firmware reads
    the magnetometer's latest sample, new or not."""
    um = use_mag[sl].copy()
    um[0] = bool(mag_ok[sl][0] and np.isfinite(magc[sl][0]).all() and t_first_mag <= t[sl][0])
    return um


def _accmag(acc, mag, valid, inclination_rad):
    n = acc.shape[0]
    out = np.full((n, 4), np.nan, np.float32)
    st = np.empty(n, np.int8)
    _fusion.accmag(np.ascontiguousarray(acc, np.float32), np.ascontiguousarray(mag, np.float32),
                   math.sin(inclination_rad), math.cos(inclination_rad), out, st)
    out[(st != 0) | ~valid] = np.nan
    return out


def _euler(q):
    out = np.empty((q.shape[0], 3), np.float32)
    _fusion.euler_from_quat(np.ascontiguousarray(q, np.float32), out)
    return out


def angle_error_deg(q_est, q_true):
    """Total rotation angle between attitudes, degrees (NaN rows stay NaN).

    2 atan2(|v|, |w|) of the relative rotation conj(q_est) q_true, in float64:
    well conditioned at small angles, where 2 acos(|q_est . q_true|) loses
    digits (0.4 deg would come out 0.003 deg off from float32 quaternions)."""
    a = np.asarray(q_est, np.float64)
    b = np.asarray(q_true, np.float64)
    r = sim.quat_mul(sim.quat_conj(a), b)
    return 2.0 * np.degrees(np.arctan2(np.linalg.norm(r[:, 1:], axis=1), np.abs(r[:, 0])))


def _wrap_deg(a):
    return (a + 180.0) % 360.0 - 180.0


# ---- the measurements ----------------------------------------------------------

def _rows(ex, quick):
    rows = []
    st = ex["static"]
    roll = st.euler_fused[:, 0].astype(np.float64) * DEG
    n = roll.size
    drift = float(roll.max() - roll.min())
    late = float(roll[n // 2:].max() - roll[n // 2:].min())
    rows.append(Row(
        "static drift", "about 0.15 deg, decreasing", drift, "deg", f"{drift:.3f} deg",
        f"peak-to-peak roll over {n} samples at 200 Hz (5 ms each), filter started at sample 0 "
        f"(Fig. 1); over the last {n - n // 2} samples {late:.3f} deg"))
    lg = ex["static_long"]
    e = lg.euler_fused.astype(np.float64) * DEG
    e[:, 2] = _wrap_deg(e[:, 2] - e[0, 2])
    sd = e.std(axis=0, ddof=1)
    prec = float(sd.max())
    rows.append(Row(
        "precision", "0.01 deg", prec, "deg", f"{prec:.4f} deg",
        "std of the settled static output over %d samples (%.0f s), worst of roll %.4f / "
        "pitch %.4f / yaw %.4f" % (e.shape[0], e.shape[0] / RATE_HZ, sd[0], sd[1], sd[2])))
    # effective resolution: staircases of roll steps
    resolved, detail = None, []
    for name in sorted((k for k in ex if k.startswith("steps_")), key=lambda k: float(k[6:])):
        s = float(name[6:])
        e = ex[name]
        plateaus = e.extra["plateaus"]
        r = e.euler_fused[:, 0].astype(np.float64) * DEG
        means = np.array([r[a:b].mean() for a, b in plateaus])
        steps = np.diff(means)
        ok = bool(np.all(np.abs(steps - s) < 0.5 * s))
        detail.append(f"{s:g}: {'yes' if ok else 'no'} (worst {np.abs(steps - s).max():.3f})")
        if ok and resolved is None:
            resolved = s
    res = float("nan") if resolved is None else resolved
    rows.append(Row(
        "effective resolution", "0.1 deg", res, "deg",
        "none resolved" if resolved is None else f"{resolved:g} deg",
        "smallest roll step of a staircase whose every step, from 1 s plateau means, is "
        "within 50 %% of its size: %s" % "; ".join(detail)))
    for name, label in (("sustained_vertical", "5 g sustained, along gravity"),
                        ("sustained_horizontal", "5 g sustained, horizontal"),
                        ("pulses", "5 g brief pulses (50 ms)"),
                        ("vibration", "5 g vibration (37 Hz)")):
        e = ex[name]
        err = angle_error_deg(e.q_fused, e.q_true)
        base = e.extra["baseline"]
        win = e.extra["window"]
        mx = float(err[win].max() - err[base].mean())
        rows.append(Row(
            label, "stays stable", mx, "deg", f"{mx:.2f} deg",
            "max attitude error while accelerated minus the error before it (%.2f deg)"
            % err[base].mean()))
    e = ex["motor"]
    err = angle_error_deg(e.q_fused, e.q_true)
    am = angle_error_deg(e.q_accmag, e.q_true)
    base, win = e.extra["baseline"], e.extra["window"]
    mx = float(err[win].max() - err[base].mean())
    rows.append(Row(
        "motor interference", "improved (no figure)", mx, "deg", f"{mx:.2f} deg",
        "a field of %.0f %% of the earth's on body x for %.0f s: max fused error minus the error "
        "before (%.2f deg); acc/mag-only attitude %.2f deg" % (
            100 * MOTOR_FRACTION, MOTOR_ON_S, err[base].mean(),
            np.nanmax(am[win]) - np.nanmean(am[base]))))
    for name, label in (("dynamic", "dynamic tracking, 40 deg/s"),
                        ("dynamic_fast", "dynamic tracking, 300 deg/s")):
        e = ex[name]
        err = angle_error_deg(e.q_fused, e.q_true)
        am = angle_error_deg(e.q_accmag, e.q_true)
        rms = float(np.sqrt(np.mean(err ** 2)))
        rows.append(Row(
            label, "good (Fig. 2, no figure)", rms, "deg", f"{rms:.2f} deg rms",
            "total attitude error vs truth over %.0f s: rms %.2f, max %.2f deg; acc/mag only rms "
            "%.2f deg" % (e.t_s[-1] - e.t_s[0], rms, err.max(), np.sqrt(np.nanmean(am ** 2)))))
    acc_err = angle_error_deg(lg.q_fused, lg.q_true)
    rows.append(Row("static accuracy (not claimed)", "-", float(acc_err.mean()), "deg",
                    f"{acc_err.mean():.3f} deg",
                    "mean total error vs truth over the settled static run: "
                    "calibration residuals, not noise"))
    return rows


def run(quick=False, seed=0, mode="paper", imu_calib=True):
    """Simulate, calibrate, fuse and measure. Returns a :class:`DemoResult`.

    mode "paper" is the paper's method (what its claims are about); "robust"
    runs the package's default mode over the same simulated session.
    imu_calib=False leaves out the gyro's scale and misalignment from the
    hand-held session (the paper's calibration only: bias at rest, the
    data-sheet gain)."""
    notes = []
    rec, spans = _simulate(quick, seed)
    imu, mag = _parse(rec)
    gyr_f, acc_f, mag_f, cal = _calibrate(rec, spans, imu, mag, notes, quick, seed, imu_calib)
    gyr = gyr_f(imu.raw[:, 4:7])
    acc = acc_f(imu.raw[:, 0:3].astype(np.float64))
    mag_ok = mag.status == 0
    m = mag.raw.astype(np.float64)
    magc = mag_f(m)
    use_mag = rec.mag_new & mag_ok
    incl = math.radians(rec.earth.inclination_deg)
    t = rec.traj.t_s
    t_first_mag = rec.t_mag_s[0] if rec.t_mag_s.size else np.inf
    # one filter runs from the end of calibration to the end of the session, as
    # on a device; Fig. 1's static run also gets a filter started at its first sample
    # (the paper's "drift ... gradually decreases" is that start-up)
    s0 = spans["cal_sphere"].stop
    run_sl = slice(s0, t.size)
    q_run, st_run = _run_filter(gyr[run_sl], acc[run_sl], magc[run_sl],
                                _startup_mask(use_mag, mag_ok, magc, t, t_first_mag, run_sl), incl,
                                mode)
    ex = {}
    for name, sl in spans.items():
        if name.startswith("cal_"):
            continue
        if name == "static":
            q, st = _run_filter(gyr[sl], acc[sl], magc[sl],
                                _startup_mask(use_mag, mag_ok, magc, t, t_first_mag, sl), incl,
                                mode)
        else:
            q, st = q_run[sl.start - s0:sl.stop - s0], st_run[sl.start - s0:sl.stop - s0]
        # the acc/mag attitude of the latest magnetometer sample, as Fig. 2's green curve
        qam = _accmag(acc[sl], magc[sl], np.isfinite(magc[sl]).all(axis=1) & mag_ok[sl], incl)
        e = Experiment(t[sl] - t[sl][0], rec.traj.quat[sl], q, qam, st, _euler(q), acc[sl])
        e.extra["acc_lin_m_s2"] = rec.traj.acc_lin_m_s2[sl]
        fs = RATE_HZ
        if name.startswith("steps_"):
            # plateau k: the last 1 s before step k + 1 starts (step 0.1 s + hold 1.5 s)
            n_lead, n_step = int(STEP_LEAD_S * fs), int(1.6 * fs)
            k_max = (e.t_s.size - n_lead) // n_step
            e.extra["plateaus"] = [(n_lead + k * n_step - int(fs), n_lead + k * n_step)
                                   for k in range(k_max + 1)]
        elif name == "motor":
            fs_ = RATE_HZ
            on = np.flatnonzero(rec.mag.motor_current_a(t[sl]) > 0)
            e.extra["baseline"] = slice(max(on[0] - int(0.5 * fs_), 0), on[0])
            e.extra["window"] = slice(on[0], e.t_s.size)  # on, and the recovery after
            e.extra["motor_a"] = rec.mag.motor_current_a(t[sl])
        elif name.startswith("sustained") or name in ("pulses", "vibration"):
            # accelerated: from the first sample with linear acceleration to 0.5 s
            # after the last; the baseline is the 0.5 s before
            on = np.flatnonzero(np.linalg.norm(rec.traj.acc_lin_m_s2[sl], axis=1) > 0.0)
            half = int(0.5 * fs)
            e.extra["baseline"] = slice(max(on[0] - half, 0), on[0])
            e.extra["window"] = slice(on[0], min(on[-1] + 1 + half, e.t_s.size))
        ex[name] = e
    n_mag = int(rec.mag_new.sum())
    notes.append("IMU at %.0f Hz, magnetometer on its own clock at %.1f Hz (%d samples used, "
                 "%d overflowed); alpha = %g; dip %.1f deg; seed %d"
                 % (RATE_HZ, n_mag / (t[-1] - t[0]), int(use_mag.sum()),
                    int((rec.mag_new & ~mag_ok).sum()), ALPHA, rec.earth.inclination_deg, seed))
    return DemoResult(_rows(ex, quick), ex, notes, cal, rec, spans)


# ---- output ------------------------------------------------------------------

# Why the robust mode can come out worse than the paper's method on a row
# (printed under the table for every row where it does; a row without an
# entry says so).
ROBUST_WORSE_WHY = {
    "5 g sustained, along gravity":
        "the gyro's acceleration sensitivity (0.1 deg/s per g, about 0.6 deg/s at 6 g) turns "
        "the heading while the acceleration lasts; the robust mode's heading loop (7 s) takes "
        "it out more slowly than the paper's correction (about 1.3 s at the magnetometer's "
        "75 Hz)",
    "dynamic tracking, 40 deg/s":
        "the gyro's scale and cross-axis errors (this session has no gyro scale calibration: "
        "about 1 % per axis here) integrate over each swing; the paper's 0.5 s correction "
        "follows the accelerometer, which in a rotation about the sensor reads gravity alone, "
        "while the robust mode's loop, set for motion with linear acceleration, learns the "
        "scale only over minutes of motion",
    "dynamic tracking, 300 deg/s":
        "as at 40 deg/s: the gyro's scale and cross-axis errors (no gyro scale calibration in "
        "this session) over swings of 90 deg; the paper's 0.5 s correction follows the "
        "accelerometer, which reads gravity alone in this rotation about the sensor",
    "static accuracy (not claimed)":
        "calibration residuals, not noise: the paper's triad (eq. (10)-(18)) spreads the "
        "accelerometer's and magnetometer's residual direction errors over all three axes, "
        "the robust mode takes the tilt from the accelerometer alone and the heading from the "
        "horizontal field alone",
}


def robust_worse(rows, robust):
    """The claims where the robust mode's figure is larger (worse: every
    figure of the table is an error, a drift or a resolution) than the
    paper's method's; a missing figure (NaN) counts as worse."""
    out = []
    for p, r in zip(rows, robust):
        if np.isnan(r.value) and not np.isnan(p.value):
            out.append(r.claim)
        elif not np.isnan(r.value) and not np.isnan(p.value) and r.value > p.value:
            out.append(r.claim)
    return out


def format_table(rows, others=(), robust=None):
    """The claim table. ``others``: row lists of further seeds, shown as the
    range of each measured figure (a simulated device is one draw of the data
    sheet's spreads; the range says how much a figure depends on the draw).
    ``robust``: the rows of the same session in the robust mode, shown as a
    column next to the paper's method, a * where it is worse (the reason
    follows the table)."""
    head = ["claim", "paper", "measured here"]
    if others:
        head.append("over %d devices" % (len(others) + 1))
    if robust is not None:
        head.append("robust mode")
    head.append("how")
    body = []
    worse = robust_worse(rows, robust) if robust is not None else []
    for i, r in enumerate(rows):
        b = [r.claim, r.paper, r.text]
        if others:
            v = np.array([r.value] + [o[i].value for o in others], dtype=np.float64)
            b.append("n/a" if np.isnan(v).all() else "%.3g .. %.3g %s" % (
                np.nanmin(v), np.nanmax(v), r.unit))
        if robust is not None:
            b.append(robust[i].text + (" *" if robust[i].claim in worse else ""))
        b.append(r.method)
        body.append(b)
    nc = len(head) - 1
    w = [max(len(x[i]) for x in [head] + body) for i in range(nc)]
    lines = ["  ".join(h.ljust(w[i]) if i < nc else h for i, h in enumerate(head))]
    lines.append("  ".join("-" * w[i] if i < nc else "---" for i in range(nc + 1)))
    for b in body:
        lines.append("  ".join(c.ljust(w[i]) if i < nc else c for i, c in enumerate(b)))
    if worse:
        lines.append("")
    for claim in worse:
        lines.append("* robust mode worse than the paper's method on %s: %s" % (
            claim, ROBUST_WORSE_WHY.get(claim, "no reason recorded")))
    return "\n".join(lines)


def save_figures(result, out_dir):
    """Fig. 1 (static roll) and Fig. 2 (dynamic) like the paper's, as PNG.
    Returns the paths written, or None when matplotlib is missing."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    st = result.experiments["static"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    n = np.arange(st.t_s.size)
    ax.plot(n, st.euler_fused[:, 0] * DEG, lw=0.8, label="fused roll")
    ax.axhline(_euler(st.q_true.astype(np.float32))[0, 0] * DEG, color="k", lw=0.8, ls="--",
               label="truth")
    ax.set_xlabel("sample (200 Hz)")
    ax.set_ylabel("roll (deg)")
    ax.set_title("Fig. 1 (simulated): static output, 1,000 samples")
    ax.legend()
    fig.tight_layout()
    paths.append(os.path.join(out_dir, "fig1_static_roll.png"))
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    dyn = result.experiments["dynamic"]
    fig, axs = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    e_true = _euler(dyn.q_true.astype(np.float32)) * DEG
    e_am = _euler(np.nan_to_num(dyn.q_accmag, nan=1.0).astype(np.float32)) * DEG
    e_am[np.isnan(dyn.q_accmag[:, 0])] = np.nan
    for i, name in enumerate(("roll", "pitch", "yaw")):
        axs[i].plot(dyn.t_s, e_am[:, i], color="#7fd37f", lw=0.8, label="acc/mag only")
        axs[i].plot(dyn.t_s, dyn.euler_fused[:, i] * DEG, color="r", lw=0.9, label="fused")
        axs[i].plot(dyn.t_s, e_true[:, i], color="k", lw=0.7, ls="--", label="truth")
        axs[i].set_ylabel(name + " (deg)")
    axs[0].legend(loc="upper right", fontsize=8)
    axs[0].set_title("Fig. 2 (simulated): dynamic output")
    axs[-1].set_xlabel("time (s)")
    fig.tight_layout()
    paths.append(os.path.join(out_dir, "fig2_dynamic.png"))
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


def main(argv=None):
    ap = argparse.ArgumentParser(prog="pyfusion demo", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="demo_out", help="directory for the figures (demo_out)")
    ap.add_argument("--seed", type=int, default=0, help="simulator seed (0)")
    ap.add_argument("--quick", action="store_true", help="shorter session (for tests)")
    ap.add_argument("--no-plots", action="store_true", help="do not write figures")
    ap.add_argument("--devices", type=int, default=5,
                    help="simulated devices (seeds seed, seed+1, ...) for the range column "
                         "(default 5; 1 = none)")
    args = ap.parse_args(argv)
    if args.devices < 1:
        ap.error("--devices: must be >= 1")
    res = run(quick=args.quick, seed=args.seed)
    others = [run(quick=args.quick, seed=args.seed + k).rows for k in range(1, args.devices)]
    rob = run(quick=args.quick, seed=args.seed, mode="robust")
    print("pyfusion demo: the paper's claims on a simulated MPU6050 + HMC5883L\n")
    print("measured here: the paper's method (mode='paper') on device (seed) %d; figures and "
          "notes below are for it.\nrobust mode: the package's default mode "
          "(Fusion(dt_s)) on the same device and session.\n" % args.seed)
    print(format_table(res.rows, others, rob.rows))
    print()
    for n in res.notes:
        print("note:", n)
    if not args.no_plots:
        paths = save_figures(res, args.out)
        if paths is None:
            print("figures: matplotlib not installed; pip install matplotlib (in a clone: "
                  "pip install '.[plot]', or make demo) to get Fig. 1 and Fig. 2")
        else:
            print("figures:", ", ".join(paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
