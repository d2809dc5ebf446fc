"""pyfusion calibrate FILE.csv: fit calibration, print it, write a C header.

The CSV has a header row naming its columns (order free, names in any case,
other columns such as a time stamp ignored, lines starting with # are
comments, the delimiter , ; tab or | detected, --columns maps other names):

  gx,gy,gz   raw MPU6050 gyro counts (int16), taken AT REST -> gyro bias, eq. (1)-(2)
  ax,ay,az   accelerometer, raw counts or any unit       -> sphere fit (paper, eq. (3)-(6))
  mx,my,mz   magnetometer, raw counts or any unit        -> ellipsoid fit (or --mag-model sphere);
             an empty cell means "no new sample on this row" (as for fuse)

When the gyro and accelerometer columns hold raw counts and the log holds
rotations between static poses (a hand-held session: the sensor set down in
12 or more orientations, turned by hand about every axis between them), the
gyro's full 3x3 and the accelerometer's 9-parameter model are fitted instead
(pyfusion.calibrate_imu; needs the sample rate: --rate-hz or a time column
t / t_s in seconds), with the magnetometer's field direction as a second
reference, and the header carries PF_CAL_GYRO, PF_CAL_ACC and PF_CAL_MAG as
pf_calib_affine_t (a device log's calibration file the same three). When the
IMU fit refuses the log, its reason is printed and the bias and field fits
are made; --imu on makes that refusal final (exit 1), --imu off skips the
IMU fit.

Each group present is fitted. The accelerometer and magnetometer fits need
the sensor turned through many orientations (rest between moves helps the
accelerometer); the gyro group needs the sensor still, so give the gyro
rows of a still period with --gyro-rows (default: all rows), and its full
scale with --gyro-fs (a plain CSV does not say it, and a wrong one scales
every rate).

A device log written by pyfusion record carries the board's chips and
ranges: the gyro range comes from it, the still period for the gyro bias
and the still poses for the accelerometer are found in the data, the
output is a calibration file (JSON, -o; default FILE stem + '_cal.json')
for fuse --calibration and upload, and what the recording still lacks
(time held still, faces not yet turned up) is said.

Exit status: 0 all fits accepted and the output written; 1 a fit was refused
(its reason printed; nothing written, so no partial calibration reaches
firmware); 2 bad usage or unreadable file.
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from . import calfile, calib, calib_imu, csvlog, devlog, guide

GROUPS = {"gyro": ("gx", "gy", "gz"), "acc": ("ax", "ay", "az"), "mag": ("mx", "my", "mz")}
# Columns read when present: the IMU fit's time base, the magnetometer's new-sample flags.
OPTIONAL = ("t", "t_s", "t_us", "mag_new")


def _parser() -> argparse.ArgumentParser:
    doc = __doc__ or ""
    p = argparse.ArgumentParser(prog="pyfusion calibrate",
                                description=doc.split("\n\n")[0],
                                epilog="CSV columns: gx,gy,gz (raw gyro counts at rest), "
                                       "ax,ay,az, mx,my,mz (any unit); see README 'Calibration'.")
    p.add_argument("csv", help="CSV file with a header row")
    p.add_argument("--header", help="C header to write (default for a CSV that is not a device "
                                    "log: FILE stem + '_calib.h')")
    p.add_argument("-o", "--output", help="calibration file (JSON) to write (default for a "
                                          "device log: FILE stem + '_cal.json')")
    p.add_argument("--columns", metavar="KEY=NAME,...",
                   help="columns under other names, e.g. gx=GyroX,ax=AccX,mx=MagX")
    p.add_argument("--prefix", default="PF_CAL", help="prefix of the C constants (default PF_CAL)")
    p.add_argument("--acc-field", type=float, default=1.0,
                   help="|a| after calibration, output units (default 1.0 = g; 9.80665 for m/s^2)")
    p.add_argument("--mag-field", type=float, default=1.0,
                   help="|h| after calibration, output units (default 1.0 = normalised)")
    p.add_argument("--acc-model", choices=("sphere", "ellipsoid"), default="sphere")
    p.add_argument("--mag-model", choices=("sphere", "ellipsoid"), default="ellipsoid")
    p.add_argument("--mag-reject", default="-4096",
                   help="magnetometer overflow marker, rows with it on any axis are skipped "
                        "(default -4096, the HMC5883L's; 'none' to keep every row)")
    p.add_argument("--gyro-fs", type=int, choices=(250, 500, 1000, 2000),
                   help="MPU6050 gyro full scale, deg/s: needed for a gyro group, unless a "
                        "device log says it")
    p.add_argument("--gyro-rows", default=":",
                   help="rows START:STOP (0-based, Python slice) taken at rest for the gyro bias")
    p.add_argument("--gyro-max-std", type=float, default=0.25,
                   help="rest threshold, deg/s standard deviation per axis (default 0.25)")
    p.add_argument("--min-coverage", type=float, default=0.1,
                   help="least accepted coverage of directions, 0..1 (default 0.1)")
    p.add_argument("--imu", choices=("auto", "on", "off"), default="auto",
                   help="gyro 3x3 + accelerometer model from static poses and rotations: "
                        "auto (when the log holds them), on (required), off")
    p.add_argument("--rate-hz", type=float, default=None,
                   help="IMU sample rate for --imu (default: from a device log, or a t, t_s or "
                        "t_us column)")
    p.add_argument("--acc-fs", type=int, default=None, choices=(2, 4, 8, 16),
                   help="MPU6050 accelerometer full scale, g, for --imu (default: from a device "
                        "log, else 2)")
    return p


def read_log(path: str, mapping: Optional[Dict[str, str]] = None
             ) -> Tuple[Dict[str, np.ndarray], Optional[Dict[str, Any]], int]:
    """The column groups present and the optional columns (a time column,
    mag_new) (name -> float64 array), the device
    description of a device log (or None), and the number of rows, through
    the command line's CSV reader (pyfusion.csvlog). Empty gyro or
    accelerometer cells are an error naming the line; empty magnetometer
    cells are rows without a sample (NaN)."""
    with csvlog.CsvLog(path, mapping) as log:
        meta = devlog.read_meta("\n".join(log.comments) + "\n") if log.comments else None
        keys = [k for names in GROUPS.values() if log.has(*names) for k in names]
        keys += [k for k in OPTIONAL if log.has(k)]
        ch = log.read(keys)
    cols = {k: ch[k].copy() for k in keys}
    for group in ("gyro", "acc"):
        names = GROUPS[group]
        if all(n in cols for n in names):
            bad = ~np.isfinite(np.stack([cols[n] for n in names], axis=1)).all(axis=1)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise csvlog.CsvError(f"{path}: {ch.where(i)}: {group} cell empty or not "
                                      "finite (only magnetometer cells may be empty: no new "
                                      "sample)", int(ch.lines[i]), i + 1)
    return cols, meta, len(ch)


def _slice(spec: str, n: int) -> Tuple[int, int, int]:
    try:
        parts = [int(p) if p.strip() else None for p in spec.split(":")]
    except ValueError:
        raise ValueError(f"--gyro-rows: expected START:STOP, got {spec!r}") from None
    if len(parts) != 2:
        raise ValueError(f"--gyro-rows: expected START:STOP, got {spec!r}")
    return slice(*parts).indices(n)


def _print_field(label: str, cal: Any) -> None:
    q = cal.quality
    print(f"{label}: {type(cal).__name__.replace('Calibration', '').lower()} fit, |c| = {cal.field:g}")
    print(f"  offset o      = [{', '.join('%.6g' % v for v in cal.offset)}]   (c = W (m + o))")
    if isinstance(cal, calib.SphereCalibration):
        print(f"  gain g        = [{', '.join('%.6g' % v for v in cal.gain)}]")
    else:
        for i, row in enumerate(cal.matrix):
            print(f"  {'W' if i == 0 else ' '}             {'=' if i == 0 else ' '} [{', '.join('%+.6g' % v for v in row)}]")
    print(f"  residual rms  = {q.rms_pct:.3f} % of G   (linear solution {q.rms_linear_pct:.3f} %, "
          f"{q.iterations} Gauss-Newton steps)")
    print(f"  coverage      = {q.coverage:.3f}   (1 whole sphere, 0.25 hemisphere; mean direction {q.mean_dir:.3f})")
    print(f"  condition     = {q.condition:.3g}")
    print(f"  samples       = {q.n} used, {q.n_rejected} rejected")


def _hints(meta: Dict[str, Any], cols: Dict[str, np.ndarray], args: argparse.Namespace
           ) -> Dict[str, Tuple[str, Any]]:
    """For a device log: group -> (advice line, rows to use or None)."""
    rate = float(meta["rate_hz"])
    lsb = float(meta["gyro_lsb_per_dps"])
    out: Dict[str, Tuple[str, Any]] = {}
    if all(n in cols for n in GROUPS["gyro"]):
        gyr = np.stack([cols[n] for n in GROUPS["gyro"]], axis=1)
        rest = guide.find_rest(gyr, rate, lsb, args.gyro_max_std)
        out["gyro"] = (guide.rest_advice(rest, rate), rest)
        still = guide.still_rows(gyr, rate, lsb)
        if all(n in cols for n in GROUPS["acc"]):
            acc = np.stack([cols[n] for n in GROUPS["acc"]], axis=1)
            out["acc"] = (guide.face_advice("acc", guide.missing_faces(acc[still], np.zeros(3))),
                          still)
    if all(n in cols for n in GROUPS["mag"]):
        mag = np.stack([cols[n] for n in GROUPS["mag"]], axis=1)
        out["mag"] = (guide.face_advice("mag", guide.missing_faces(mag)), None)
    return out


def _counts(cols: Dict[str, np.ndarray], names: Tuple[str, ...]) -> Optional[np.ndarray]:
    """The columns as int16 counts, or None when they are not raw counts."""
    data = np.stack([cols[n] for n in names], axis=1)
    if not np.isfinite(data).all() or (data != np.round(data)).any() or \
            data.min() < -32768 or data.max() > 32767:
        return None
    return data.astype(np.int16)


def _imu(args: argparse.Namespace, cols: Dict[str, np.ndarray], present: Dict[str, Any]) -> Any:
    """The IMU calibration of the log: an ImuCalibration, None when the log
    does not hold one (auto), the CalibrationError of a refusal, or False
    after a usage error (printed)."""
    if args.imu == "off" or not ("gyro" in present and "acc" in present):
        if args.imu == "on":
            print("calibrate: --imu on needs gx,gy,gz and ax,ay,az columns", file=sys.stderr)
            return False
        return None
    dt = None
    if args.rate_hz is not None:
        dt = 1.0 / args.rate_hz if args.rate_hz > 0 else None
    else:
        for name, scale in (("t", 1.0), ("t_s", 1.0), ("t_us", 1e-6)):
            t = cols.get(name)
            if t is not None and len(t) > 1:
                dt = float(np.median(np.diff(t))) * scale
                break
    gyr, acc = _counts(cols, GROUPS["gyro"]), _counts(cols, GROUPS["acc"])
    why = None
    if dt is None or not 0.0 < dt <= 0.1:
        why = "the sample rate is unknown (--rate-hz, or a t / t_s / t_us column)"
    elif gyr is None or acc is None:
        why = "the gyro and accelerometer columns are not raw int16 counts"
    if why is not None:
        if args.imu == "on":
            print(f"calibrate: --imu on: {why}", file=sys.stderr)
            return False
        print(f"imu: not fitted: {why}")
        return None
    assert dt is not None and gyr is not None and acc is not None  # why is None
    kw: Dict[str, Any] = {}
    if "mag" in present:
        mcols = np.stack([cols[n] for n in GROUPS["mag"]], axis=1)
        have = np.isfinite(mcols).all(axis=1)  # a device log leaves rows without a sample empty
        m = _counts({n: np.where(have, cols[n], 0.0) for n in GROUPS["mag"]}, GROUPS["mag"])
        if m is not None:
            kw["mag_raw"] = m
            kw["mag_new"] = have & (cols["mag_new"] != 0) if "mag_new" in cols else have
            if args.mag_reject.lower() == "none":
                kw["mag_reject"] = None
            else:
                kw["mag_reject"] = int(float(args.mag_reject))
    try:
        cal = calib_imu.calibrate_imu(gyr, acc, dt, gyro_fs_dps=args.gyro_fs,
                                      accel_fs_g=args.acc_fs, acc_field=args.acc_field, **kw)
    except calib.CalibrationError as exc:
        # auto: a log the IMU fit refuses is one for the bias and field fits (rest, faces
        # turned up, turns about one axis); say why and fit those. --imu on: refused.
        if args.imu == "auto":
            print(f"imu: not fitted ({exc}); bias and field fits")
            return None
        return exc
    _print_imu(cal, dt)
    return cal


def _print_imu(cal: Any, dt: float) -> None:
    q = cal.quality
    print(f"imu: gyro 3x3 and accelerometer model from {q.n_poses} static poses and "
          f"{q.n_motions} rotations ({1.0 / dt:g} Hz)")
    for label, part in (("gyro", cal.gyro), ("acc", cal.acc), ("mag", cal.mag)):
        if part is None:
            continue
        b, m = part.affine()
        print(f"  {label:4s} b    = [{', '.join('%.6g' % v for v in b)}]   (c = M (raw - b), "
              f"{part.unit})")
        for i, row in enumerate(m):
            print(f"       {'M' if i == 0 else ' '}    {'=' if i == 0 else ' '} "
                  f"[{', '.join('%+.6g' % v for v in row)}]")
    print(f"  gravity residual = {q.rms_deg:.3f} deg rms (data-sheet gain {q.rms_before_deg:.3f}); "
          f"field {q.mag_rms_deg:.3f} deg rms")
    print(f"  axis coverage    = {q.axis_coverage:.3f}, pose coverage {q.pose_coverage:.3f}, "
          f"condition {q.condition:.3g}, accelerometer rms {q.acc_rms_pct:.3f} %")
    for n in cal.notes:
        print(f"  note: {n}")


def main(argv: Optional[List[str]] = None) -> int:
    args = _parser().parse_args(argv)
    try:
        cols, meta, n_rows = read_log(args.csv, csvlog.parse_columns(args.columns))
    except (OSError, ValueError) as exc:
        print(f"calibrate: {exc}", file=sys.stderr)
        return 2
    if meta is not None:
        fs = 250 << meta["gyro_fs"]
        if args.gyro_fs is not None and args.gyro_fs != fs:
            print(f"calibrate: --gyro-fs {args.gyro_fs} contradicts the log (+-{fs} deg/s)",
                  file=sys.stderr)
            return 2
        args.gyro_fs = fs
        print(f"device log: firmware {meta['firmware']}, gyro +-{fs} deg/s, "
              f"accelerometer +-{meta['accel_range_g']} g, magnetometer {meta['mag_chip']}, "
              f"{meta['rate_hz']} Hz")
    elif args.gyro_fs is None and all(n in cols for n in GROUPS["gyro"]):
        print("calibrate: --gyro-fs: the log does not say the gyro's full scale; give "
              "--gyro-fs 250, 500, 1000 or 2000 (deg/s, the MPU6050's FS_SEL setting when it "
              "was recorded): a wrong one scales the bias and every rate", file=sys.stderr)
        return 2
    if meta is not None:
        afs = 2 << int(meta["accel_fs"])
        if args.acc_fs is not None and args.acc_fs != afs:
            print(f"calibrate: --acc-fs {args.acc_fs} contradicts the log (+-{afs} g)",
                  file=sys.stderr)
            return 2
        args.acc_fs = afs
        if args.rate_hz is None:
            args.rate_hz = float(meta["rate_hz"])
    elif args.acc_fs is None:
        args.acc_fs = 2
    present = {g: c for g, c in GROUPS.items() if all(n in cols for n in c)}
    if not present:
        print("calibrate: no column group gx,gy,gz / ax,ay,az / mx,my,mz in the header",
              file=sys.stderr)
        return 2
    print(f"{args.csv}: {n_rows} rows; fitting {', '.join(present)}")
    results, failed = {}, False
    hints = _hints(meta, cols, args) if meta is not None else {}
    imu = _imu(args, cols, present)
    if imu is False:
        return 2
    if isinstance(imu, calib.CalibrationError):
        print(f"imu: REFUSED - {imu}")
        failed = True
        present = {}
    elif imu is not None:  # the gyro 3x3, accelerometer model and aligned magnetometer
        results[args.prefix] = imu
        present = {}
    for group, names in present.items():
        data = np.stack([cols[n] for n in names], axis=1)
        cal: Any  # a GyroCalibration, SphereCalibration or EllipsoidCalibration
        if group in hints:
            print(hints[group][0])
        try:
            if group == "gyro":
                lo, hi, _ = _slice(args.gyro_rows, n_rows)
                if meta is not None and args.gyro_rows == ":" and hints["gyro"][1] is not None:
                    lo, hi = hints["gyro"][1]
                cal = calib.calibrate_gyro(data[lo:hi], full_scale_dps=args.gyro_fs,
                                           max_std_dps=args.gyro_max_std)
                print(f"gyro: bias = [{', '.join('%.3f' % b for b in cal.bias_lsb)}] LSB = "
                      f"[{', '.join('%.4f' % np.degrees(b) for b in cal.bias_rad_s)}] deg/s; "
                      f"std [{', '.join('%.2f' % s for s in cal.std_lsb)}] LSB; gain "
                      f"{cal.gain_rad_s_lsb:.6g} rad/s per LSB (+-{args.gyro_fs} deg/s); "
                      f"{cal.n} samples (rows {lo}..{hi - 1})")
            else:
                model = args.acc_model if group == "acc" else args.mag_model
                fit = calib.fit_sphere if model == "sphere" else calib.fit_ellipsoid
                field = args.acc_field if group == "acc" else args.mag_field
                reject = None
                if group == "mag" and args.mag_reject.lower() != "none":
                    reject = float(args.mag_reject)
                if group in hints and hints[group][1] is not None:
                    data = data[hints[group][1]]
                has = np.isfinite(data).all(axis=1)
                if group == "mag" and not has.all():
                    print(f"mag: {int((~has).sum())} rows without a sample (empty cells)")
                data = data[has]  # rows without a sample
                cal = fit(data, field=field, reject=reject, min_coverage=args.min_coverage)
                _print_field(group, cal)
            results[f"{args.prefix}_{group.upper()}"] = cal
        except calib.CalibrationError as exc:
            print(f"{group}: REFUSED - {exc}")
            failed = True
        except (ValueError, TypeError) as exc:
            print(f"{group}: bad data - {exc}", file=sys.stderr)
            failed = True
    if failed:
        print("calibrate: nothing written (a fit was refused)")
        return 1
    if meta is not None or args.output:
        out = args.output or os.path.splitext(args.csv)[0] + "_cal.json"
        dev = meta or {"mag_chip": "none", "gyro_fs": [250, 500, 1000, 2000].index(args.gyro_fs),
                       "accel_fs": 0, "mag_range": 0}
        fits = {g: results.get(f"{args.prefix}_{g.upper()}") for g in GROUPS}
        if isinstance(imu, calib_imu.ImuCalibration):
            fits = {"gyro": imu.gyro, "acc": imu.acc, "mag": imu.mag}
        cfile = calfile.Calibration.from_fits(
            {k: dev[k] for k in ("mag_chip", "gyro_fs", "accel_fs", "mag_range", "firmware")
             if k in dev}, fits["gyro"], fits["acc"], fits["mag"],
            source={"log": os.path.basename(args.csv), "rows": n_rows})
        cfile.save(out)
        print(f"wrote {out}")
        if not args.header:
            return 0
    path = args.header or os.path.splitext(args.csv)[0] + "_calib.h"
    guard = "".join(ch if ch.isalnum() else "_" for ch in os.path.basename(path)).upper()
    if guard[0].isdigit():
        guard = "_" + guard
    text = calib.c_header(results, guard=guard,
                          comment=f"From {os.path.basename(args.csv)} ({n_rows} rows) by "
                                  f"'python -m pyfusion calibrate'.")
    with open(path, "w") as fh:
        fh.write(text)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
