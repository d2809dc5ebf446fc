"""``python -m pyfusion fuse FILE.csv -o OUT.csv``: run the filter over a log.

Input: a CSV file with a header row (lines starting with # are comments,
column order is free, other columns are ignored):

  gx,gy,gz   gyro, unit from --gyr-unit (default rad/s)
  ax,ay,az   accelerometer, any unit (only its direction is used)
  mx,my,mz   magnetometer, any unit; optional (6-axis without it). An empty
             or NaN cell means "no new magnetometer sample on this row", so a
             magnetometer logged at its own lower rate needs no resampling.
  mag_new    optional 0/1 column: 1 where the magnetometer values are a new
             sample (for logs that repeat the last value on every row)
  t          time stamp, unit from --time-unit (default s); optional if --rate

The filter runs at a fixed rate: --rate HZ, or the median step of the time
column. Give calibrated data (see ``python -m pyfusion calibrate``), or raw
counts with --calibration FILE.json: each sensor then goes through the
calibration file's c = M (raw - b), computed by the board's own C function.
A device log (``python -m pyfusion record``) brings its rate, its time
column t_us and its build: the host then runs the pipeline the board runs
(the fixed-point filter for a PF_FIXED=1 firmware), sample for sample.

Output CSV, one row per input row:
  t_s, qw, qx, qy, qz (body to earth; earth x = east, y = magnetic north,
  z = up), roll_deg, pitch_deg, yaw_deg (ZYX, eq. (20)), heading_deg
  (clockwise from magnetic north), status (pyfusion.Status code of the step).

Exit status 0 on success, 2 on bad usage or an unreadable file.
"""
import argparse
import csv
import io
import math
import sys

import numpy as np

from . import calfile, devlog
from .calib import GYRO_LSB_PER_DPS

GYR_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
# raw MPU6050 counts at each full scale (LSB per deg/s, pf_sensors.h)
for _fs, _lsb in GYRO_LSB_PER_DPS.items():
    GYR_UNITS[f"raw{_fs}"] = math.pi / 180.0 / _lsb
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}


class UsageError(Exception):
    pass


def _parser():
    p = argparse.ArgumentParser(prog="python -m pyfusion fuse",
                                description=__doc__.split("\n\n")[0],
                                epilog=__doc__.split("\n\n", 1)[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("csv", help="input CSV with a header row ('-' for stdin)")
    p.add_argument("-o", "--out", default="-", help="output CSV (default: stdout)")
    p.add_argument("--rate", type=float, help="sample rate in Hz (else from the time column)")
    p.add_argument("--time-col", default="t", help="name of the time column (default t)")
    p.add_argument("--time-unit", choices=sorted(TIME_UNITS), default="s")
    p.add_argument("--gyr-unit", choices=list(GYR_UNITS), default="rad/s",
                   help="gyro unit: rad/s, deg/s, or raw MPU6050 counts rawFS (FS in deg/s)")
    p.add_argument("--mode", choices=("robust", "paper"),
                   help="filter mode (default robust; paper when --alpha or --inclination-deg "
                        "is given)")
    p.add_argument("--alpha", type=float,
                   help="paper mode: eq. (19) coefficient (default 0.01; time constant ~ dt / alpha)")
    p.add_argument("--inclination-deg", type=float,
                   help="magnetic dip (default: from the first sample)")
    p.add_argument("--no-mag", action="store_true", help="ignore mx,my,mz (6-axis)")
    p.add_argument("--calibration", help="calibration file (JSON) for raw-count columns")
    p.add_argument("--build", choices=("float", "fixed"),
                   help="the filter's arithmetic (default: a device log's firmware build, "
                        "else float)")
    return p


def read_csv(text):
    """Header + rows -> dict of float64 columns (empty cells NaN)."""
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise UsageError("input: no header row")
    rd = csv.reader(lines)
    header = [h.strip() for h in next(rd)]
    cols = {h: [] for h in header}
    for i, rec in enumerate(rd, start=2):
        if len(rec) != len(header):
            raise UsageError(f"input: row {i} has {len(rec)} fields, header has {len(header)}")
        for h, v in zip(header, rec):
            v = v.strip()
            try:
                cols[h].append(float(v) if v else math.nan)
            except ValueError:
                raise UsageError(f"input: row {i}, column {h!r}: not a number: {v!r}") from None
    return {h: np.asarray(v, dtype=np.float64) for h, v in cols.items()}


def _group(cols, names, required):
    if all(n in cols for n in names):
        return np.stack([cols[n] for n in names], axis=1)
    if required:
        missing = [n for n in names if n not in cols]
        raise UsageError(f"input: missing column(s) {', '.join(missing)}")
    return None


def fuse(cols, rate=None, time_col="t", time_unit="s", gyr_unit="rad/s", alpha=None,
         inclination_deg=None, use_mag=True, warn=None, mode=None, calibration=None,
         fixed=False):
    """Run the filter over parsed columns; returns (t_s, q, status).

    mode None picks "paper" when alpha or inclination_deg is given (they are
    paper-mode parameters), else "robust" (the package default).
    calibration: a pyfusion.calfile.Calibration for raw-count columns.
    fixed: run the fixed-point build (pyfusion.FusionFixed)."""
    from .fixed import FusionFixed
    from .fusion import Fusion

    if fixed:
        Fusion = FusionFixed  # noqa: N806 - the same API, the board's arithmetic
    gyr = _group(cols, ("gx", "gy", "gz"), True)
    acc = _group(cols, ("ax", "ay", "az"), True)
    mag = _group(cols, ("mx", "my", "mz"), False) if use_mag else None
    if calibration is not None:
        gyr = calibration.apply("gyro", gyr).astype(np.float64)
        acc = calibration.apply("acc", acc).astype(np.float64)
        if mag is not None:
            mag = calibration.apply("mag", mag).astype(np.float64)
    else:
        gyr = gyr * GYR_UNITS[gyr_unit]
    n = gyr.shape[0]
    if n == 0:
        raise UsageError("input: no data rows")
    if time_col in cols:
        t = cols[time_col] * TIME_UNITS[time_unit]
        if not np.all(np.isfinite(t)) or (n > 1 and np.any(np.diff(t) <= 0)):
            raise UsageError(f"input: column {time_col!r} must be finite and increasing")
    else:
        t = None
    if rate is not None:
        if not (math.isfinite(rate) and rate > 0):
            raise UsageError(f"--rate: must be > 0, got {rate}")
        dt = 1.0 / rate
    elif t is not None and n > 1:
        d = np.diff(t)
        dt = float(np.median(d))
        jitter = float(np.max(np.abs(d - dt)) / dt)
        if jitter > 0.2 and warn is not None:
            warn(f"warning: time steps vary by up to {100 * jitter:.0f} % around the median "
                 f"{1e3 * dt:.3f} ms; the filter assumes a fixed rate")
    else:
        raise UsageError(f"give --rate HZ or a time column {time_col!r} (with more than one row)")
    if t is None:
        t = np.arange(n) * dt
    bad = ~np.all(np.isfinite(gyr), axis=1) | ~np.all(np.isfinite(acc), axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad)[0]) + 2
        raise UsageError(f"input: gyro/accelerometer not finite in row {row}")
    incl = None if inclination_deg is None else math.radians(inclination_deg)
    if mode is None:
        mode = "paper" if (alpha is not None or incl is not None) else "robust"
    if mode == "paper":
        f = Fusion(dt, alpha=0.01 if alpha is None else alpha, inclination_rad=incl, mode="paper")
    else:
        if alpha is not None or incl is not None:
            raise UsageError("--alpha and --inclination-deg are paper-mode parameters (--mode paper)")
        f = Fusion(dt, mode="robust")
    if mag is None:
        q, st = f.update_batch(gyr, acc)
    else:
        new = np.all(np.isfinite(mag), axis=1)
        if "mag_new" in cols:
            new &= np.nan_to_num(cols["mag_new"]) != 0
        q, st = f.update_batch(gyr, acc, np.where(new[:, None], mag, 0.0), mag_new=new)
    return t, q, st


def write_csv(fh, t, q, st):
    from .quat import heading, quat_to_euler

    e = quat_to_euler(q, degrees=True)
    h = heading(q, degrees=True)
    fh.write("t_s,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg,heading_deg,status\n")
    # %.9g: the float32 quaternion reads back exactly
    for i in range(q.shape[0]):
        fh.write("%.6f,%.9g,%.9g,%.9g,%.9g,%.5f,%.5f,%.5f,%.5f,%d\n"
                 % (t[i], q[i, 0], q[i, 1], q[i, 2], q[i, 3], e[i, 0], e[i, 1], e[i, 2], h[i],
                    st[i]))


def main(argv=None):
    args = _parser().parse_args(argv)
    try:
        try:
            if args.csv == "-":
                text = sys.stdin.read()
            else:
                with open(args.csv, newline="") as fh:
                    text = fh.read()
        except OSError as exc:
            raise UsageError(f"{args.csv}: {exc.strerror}") from None
        cols = read_csv(text)
        meta = devlog.read_meta(text)
        cal = calfile.load(args.calibration) if args.calibration else None
        fixed = args.build == "fixed"
        if meta is not None:
            if args.build is None:
                fixed = bool(meta.get("fixed"))
            if args.rate is None and args.time_col == "t" and "t_us" in cols:
                args.time_col, args.time_unit = "t_us", "us"
                args.rate = float(meta["rate_hz"])
            if cal is not None and any(cal.device[k] != meta[k] for k in
                                       ("mag_chip", "gyro_fs", "accel_fs", "mag_range")):
                raise UsageError("--calibration: taken with other chips or ranges than the log")
        t, q, st = fuse(cols, args.rate, args.time_col, args.time_unit, args.gyr_unit, args.alpha,
                        args.inclination_deg, not args.no_mag,
                        warn=lambda m: print(m, file=sys.stderr), mode=args.mode,
                        calibration=cal, fixed=fixed)
    except (UsageError, ValueError) as exc:
        print(f"fuse: {exc}", file=sys.stderr)
        return 2
    buf = io.StringIO()
    write_csv(buf, t, q, st)
    if args.out == "-":
        sys.stdout.write(buf.getvalue())
    else:
        with open(args.out, "w") as fh:
            fh.write(buf.getvalue())
        n_bad = int(np.sum(st != 0))
        print(f"fuse: {len(t)} rows -> {args.out} ({n_bad} steps with a non-OK status)",
              file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
