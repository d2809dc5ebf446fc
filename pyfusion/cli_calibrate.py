"""pyfusion calibrate FILE.csv: fit calibration, print it, write a C header.

The CSV has a header row naming its columns (order free, names in any case,
other columns such as a time stamp ignored, lines starting with # are
comments, the delimiter , ; tab or | detected, --columns maps other names):

  gx,gy,gz   raw MPU6050 gyro counts (int16), taken AT REST -> gyro bias, eq. (1)-(2)
  ax,ay,az   accelerometer, raw counts or any unit       -> sphere fit (paper, eq. (3)-(6))
  mx,my,mz   magnetometer, raw counts or any unit        -> ellipsoid fit (or --mag-model sphere);
             an empty cell means "no new sample on this row" (as for fuse)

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

from . import calfile, calib, csvlog, devlog, guide

GROUPS = {"gyro": ("gx", "gy", "gz"), "acc": ("ax", "ay", "az"), "mag": ("mx", "my", "mz")}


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
    return p


def read_log(path: str, mapping: Optional[Dict[str, str]] = None
             ) -> Tuple[Dict[str, np.ndarray], Optional[Dict[str, Any]], int]:
    """The column groups present (name -> float64 array), the device
    description of a device log (or None), and the number of rows, through
    the command line's CSV reader (pyfusion.csvlog). Empty gyro or
    accelerometer cells are an error naming the line; empty magnetometer
    cells are rows without a sample (NaN)."""
    with csvlog.CsvLog(path, mapping) as log:
        meta = devlog.read_meta("\n".join(log.comments) + "\n") if log.comments else None
        keys = [k for names in GROUPS.values() if log.has(*names) for k in names]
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
    out = {}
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
    present = {g: c for g, c in GROUPS.items() if all(n in cols for n in c)}
    if not present:
        print("calibrate: no column group gx,gy,gz / ax,ay,az / mx,my,mz in the header",
              file=sys.stderr)
        return 2
    print(f"{args.csv}: {n_rows} rows; fitting {', '.join(present)}")
    results, failed = {}, False
    hints = _hints(meta, cols, args) if meta is not None else {}
    for group, names in present.items():
        data = np.stack([cols[n] for n in names], axis=1)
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
                data = data[has]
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
        cal = calfile.Calibration.from_fits(
            {k: dev[k] for k in ("mag_chip", "gyro_fs", "accel_fs", "mag_range", "firmware")
             if k in dev}, fits["gyro"], fits["acc"], fits["mag"],
            source={"log": os.path.basename(args.csv), "rows": n_rows})
        cal.save(out)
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
