"""pyfusion fuse LOG.csv -o OUT.csv: run the filter over a log.

Input: a CSV log with a header row (column order free, names in any case,
other columns ignored; lines starting with # are comments; the delimiter
, ; tab or | is detected; --columns gx=GyroX,... maps other names):

  gx,gy,gz   gyro, unit from --gyr-unit (default rad/s)
  ax,ay,az   accelerometer, any unit (only its direction is used)
  mx,my,mz   magnetometer, any unit; optional (6-axis without it). An empty
             or NaN cell means "no new magnetometer sample on this row", so a
             magnetometer logged at its own lower rate needs no resampling.
  mag_new    optional 0/1 column: 1 where the magnetometer values are a new
             sample (for logs that repeat the last value on every row)
  t          time stamp, unit from --time-unit (default s); optional with --rate

The filter runs at a fixed rate: --rate HZ, or the median step of the time
column (over the first 65,536 rows); time stamps must then increase, and a
row whose stamp repeats or goes back is an error naming its line (--rate
runs regardless of them). --per-sample-dt integrates each row over its own
time step instead (logs with jitter or gaps). Give calibrated data (see
pyfusion calibrate), or raw counts with --calibration FILE.json: each
sensor then goes through the calibration file's c = M (raw - b), computed
by the board's own C function. A device log (pyfusion record) brings its
rate, its time column t_us and its build: the host then runs the pipeline
the board runs (the fixed-point filter for a PF_FIXED=1 firmware).

The first second of data is checked for unit mistakes (deg/s or raw counts
given as rad/s, an accelerometer in no unit of g, a rate given as the
period): a warning names the likely mistake (--strict: an error).

Output CSV, one row per input row, written as the log is read:
  t_s, qw, qx, qy, qz (body to earth; earth x = east, y = magnetic north,
  z = up; 9 significant digits, so the float32 values read back exactly),
  roll_deg, pitch_deg, yaw_deg (ZYX, eq. (20)), heading_deg (clockwise from
  magnetic north), status (pyfusion.Status code of the step); with --details
  also rest, acc_dist, mag_dist, gyr_sat (0/1 flags), bias_x/y/z_rad_s (gyro
  bias estimate) and lin_acc_e/n/u (earth-frame linear acceleration, gravity
  removed, in the accelerometer's unit).

Exit status 0 on success, 2 on bad usage or an unreadable file.
"""
from __future__ import annotations

import argparse
import math
import queue
import sys
import threading
import time
import warnings
from typing import IO, Any, Callable, Dict, Iterator, List, Optional, Tuple

import numpy as np

from . import csvlog, devlog
from ._validate import GYR_SCALES, PlausibilityError, PlausibilityWarning
from .calib import GYRO_LSB_PER_DPS

GYR_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
# raw MPU6050 counts at each full scale (LSB per deg/s, pf_sensors.h)
for _fs, _lsb in GYRO_LSB_PER_DPS.items():
    GYR_UNITS[f"raw{_fs}"] = math.pi / 180.0 / _lsb
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
OUT_COLUMNS = ("t_s", "qw", "qx", "qy", "qz", "roll_deg", "pitch_deg", "yaw_deg", "heading_deg",
               "status")
OUT_FORMATS = ("%.6f", "%.9g", "%.9g", "%.9g", "%.9g", "%.5f", "%.5f", "%.5f", "%.5f", "%d")
# the angles come in radians (float32) and print in degrees
OUT_SCALES = (None,) * 5 + (180.0 / math.pi,) * 4 + (None,)
# --details: the per-sample outputs of Fusion.update_batch(..., details=True)
DETAIL_COLUMNS = ("rest", "acc_dist", "mag_dist", "gyr_sat", "bias_x_rad_s", "bias_y_rad_s",
                  "bias_z_rad_s", "lin_acc_e", "lin_acc_n", "lin_acc_u")
DETAIL_FORMATS = ("%d", "%d", "%d", "%d", "%.9g", "%.9g", "%.9g", "%.9g", "%.9g", "%.9g")
JITTER_WARN = 0.2  # time steps off the median by more than this fraction are reported


class UsageError(Exception):
    pass


def _doc_parts() -> Tuple[str, str]:
    doc = __doc__ or ""
    head, _, rest = doc.partition("\n\n")
    return head, rest


def _parser() -> argparse.ArgumentParser:
    head, rest = _doc_parts()
    p = argparse.ArgumentParser(prog="pyfusion fuse", description=head, epilog=rest,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("csv", help="input CSV with a header row ('-' for stdin)")
    p.add_argument("-o", "--out", default="-", help="output CSV (default: stdout)")
    p.add_argument("--rate", type=float, help="sample rate in Hz (else from the time column)")
    p.add_argument("--time-col", default="t", help="name of the time column (default t)")
    p.add_argument("--time-unit", choices=sorted(TIME_UNITS), default="s")
    p.add_argument("--per-sample-dt", action="store_true",
                   help="integrate each row over its own time step (jitter, gaps)")
    p.add_argument("--gyr-unit", choices=list(GYR_UNITS), default="rad/s",
                   help="gyro unit: rad/s, deg/s, or raw MPU6050 counts rawFS (FS in deg/s)")
    p.add_argument("--columns", metavar="KEY=NAME,...",
                   help="columns under other names, e.g. gx=GyroX,gy=GyroY,gz=GyroZ,t=Time")
    p.add_argument("--mode", choices=("robust", "paper"),
                   help="filter mode (default robust; paper when --alpha or --inclination-deg "
                        "is given)")
    p.add_argument("--alpha", type=float,
                   help="paper mode: eq. (19) coefficient (default 0.01; time constant ~ dt / alpha)")
    p.add_argument("--inclination-deg", type=float,
                   help="paper mode: magnetic dip (default: from the first sample)")
    p.add_argument("--no-mag", action="store_true", help="ignore mx,my,mz (6-axis)")
    p.add_argument("--details", action="store_true",
                   help="also write, per row, the rest / acceleration / magnetic disturbance / "
                        "gyro saturation flags, the gyro bias estimate and the earth-frame "
                        "linear acceleration (" + ",".join(DETAIL_COLUMNS) + ")")
    p.add_argument("--calibration", help="calibration file (JSON) for raw-count columns")
    p.add_argument("--build", choices=("float", "fixed"),
                   help="the filter's arithmetic (default: a device log's firmware build, "
                        "else float)")
    p.add_argument("--strict", action="store_true",
                   help="implausible units or rates are an error, not a warning")
    p.add_argument("--progress", action="store_true", default=None,
                   help="show progress on stderr (default: when stderr is a terminal)")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    return p


# ---- the pipeline, one chunk at a time -----------------------------------------------


class _Fuse:
    """The filter over a log's rows, chunk after chunk: the checks (time
    stamps, finite gyro / accelerometer), units and calibration, the fusion,
    the Euler angles. Shared by the streaming command and :func:`fuse`."""

    def __init__(self, rate: Optional[float], has_time: bool, time_col: str, time_unit: str,
                 gyr_unit: str, alpha: Optional[float], inclination_deg: Optional[float],
                 use_mag: bool, mode: Optional[str], calibration: Any, fixed: bool,
                 per_sample_dt: bool, strict: bool, say: Callable[[str], None],
                 rate_source: str = "--rate", details: bool = False) -> None:
        if rate is not None and not (math.isfinite(rate) and rate > 0):
            raise UsageError(f"--rate: must be > 0, got {rate}")
        if per_sample_dt and not has_time:
            raise UsageError(f"--per-sample-dt needs a time column ({time_col!r})")
        if rate is None and not has_time:
            raise UsageError(f"give --rate HZ or a time column {time_col!r} (--time-col, "
                             "--columns t=NAME)")
        self.rate, self.has_time, self.time_col = rate, has_time, time_col
        self.t_scale = TIME_UNITS[time_unit]
        self.gyr_unit = gyr_unit
        self.use_mag = use_mag
        self.calibration = calibration
        self.fixed = fixed
        self.per_sample_dt = per_sample_dt
        self.details = details
        self.strict = strict
        self.say = say
        self.rate_source = rate_source
        self.incl = None if inclination_deg is None else math.radians(inclination_deg)
        self.alpha = alpha
        if mode is None:
            mode = "paper" if (alpha is not None or self.incl is not None) else "robust"
        if mode == "robust" and (alpha is not None or self.incl is not None):
            raise UsageError("--alpha and --inclination-deg are paper-mode parameters (--mode paper)")
        self.mode = mode
        self.filter: Any = None
        self.dt: Optional[float] = None
        self.t_last: Optional[float] = None
        self.bad_stamp: Optional[str] = None
        self.jitter = (0.0, "")
        self.n_bad = 0
        self.rows = 0

    def _times(self, t: np.ndarray, where: Callable[[int], str]) -> np.ndarray:
        """Checks a chunk's stamps (s) against each other and the previous
        chunk's last; returns the steps (the first row of the log: NaN)."""
        prev = np.nan if self.t_last is None else self.t_last
        steps = np.diff(t, prepend=prev)
        bad = ~np.isfinite(t) | (steps <= 0)
        if self.t_last is None:
            bad[0] = not math.isfinite(t[0])
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            if not math.isfinite(t[i]):
                why = f"time stamp {self.time_col!r} is not a number"
            elif steps[i] == 0:
                why = f"time stamp {t[i] / self.t_scale:.9g} repeats the row before (dt = 0)"
            else:
                why = (f"time stamp {t[i] / self.t_scale:.9g} goes back by "
                       f"{-steps[i] / self.t_scale:.9g} from the row before")
            if self.rate is None:
                raise UsageError(f"{where(i)}: {why}; give --rate HZ to run at a fixed rate "
                                 "whatever the time stamps")
            if self.bad_stamp is None:
                self.bad_stamp = f"{where(i)}: {why}"
        if len(t):
            self.t_last = float(t[-1])
        return steps

    def _start(self, steps: Optional[np.ndarray]) -> None:
        from .fixed import FusionFixed
        from .fusion import Fusion

        if self.rate is not None:
            self.dt = 1.0 / self.rate
            src = self.rate_source
        else:
            d = steps[np.isfinite(steps)] if steps is not None else np.zeros(0)
            if d.size == 0:
                raise UsageError(f"give --rate HZ or a time column {self.time_col!r} with more "
                                 "than one row")
            self.dt = float(np.median(d))
            src = f"median step of {self.time_col!r}"
        cls = FusionFixed if self.fixed else Fusion
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always", PlausibilityWarning)
            if self.mode == "paper":
                self.filter = cls(self.dt, 0.01 if self.alpha is None else self.alpha,
                                  self.incl, mode="paper", strict=self.strict)
            else:
                self.filter = cls(self.dt, mode="robust", strict=self.strict)
        self._report(w)
        self.say(f"fuse: {self.mode} mode{' (fixed-point build)' if self.fixed else ''}, "
                 f"{1.0 / self.dt:.6g} Hz ({src})"
                 + (", per-sample time steps" if self.per_sample_dt else ""))

    def _report(self, caught: List[warnings.WarningMessage]) -> None:
        for w in caught:
            if issubclass(w.category, PlausibilityWarning):
                msg: Any = w.message
                self.say(f"fuse: warning: {msg}{self._hint(msg)}")
            else:
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)

    def _hint(self, w: Any) -> str:
        """The option that fixes a unit mistake, from the factor the data
        show and the unit they were converted from."""
        if getattr(w, "mistake", "").startswith("dt"):
            return ""
        if not getattr(w, "mistake", "").startswith("gyr") or self.calibration is not None:
            return ""
        scale = w.gyr_scale
        if scale is None and w.likely in GYR_SCALES:
            scale = GYR_SCALES[w.likely]
        if scale is None:
            return " (try --gyr-unit deg/s, or rawFS for raw counts)"
        want = GYR_UNITS[self.gyr_unit] * scale
        best = min(GYR_UNITS, key=lambda k: abs(math.log(GYR_UNITS[k] / want)))
        if abs(math.log(GYR_UNITS[best] / want)) < math.log(1.6) and best != self.gyr_unit:
            return f" (try --gyr-unit {best})"
        return ""

    def run(self, gyr: np.ndarray, acc: np.ndarray, mag: Optional[np.ndarray],
            extra: Dict[str, np.ndarray], where: Callable[[int], str]) -> Tuple[Any, ...]:
        """One chunk: gyr, acc (n, 3), mag (n, 3) or None (NaN rows: no new
        sample), extra the other columns (mag_new, the time column) when
        present; returns (t_s, q, status), and with details the chunk's
        Fusion.Details as a fourth item."""
        if not self.use_mag:
            mag = None
        n = gyr.shape[0]
        if not (np.isfinite(gyr).all() and np.isfinite(acc).all()):
            bad = ~np.isfinite(gyr).all(axis=1) | ~np.isfinite(acc).all(axis=1)
            i = int(np.flatnonzero(bad)[0])
            raise UsageError(f"{where(i)}: gyro/accelerometer not finite (an empty cell?)")
        if self.calibration is not None:
            gyr = self.calibration.apply("gyro", gyr).astype(np.float64)
            acc = self.calibration.apply("acc", acc).astype(np.float64)
            if mag is not None:
                mag = self.calibration.apply("mag", mag).astype(np.float64)
        elif GYR_UNITS[self.gyr_unit] != 1.0:
            gyr = gyr * GYR_UNITS[self.gyr_unit]
        cols = extra
        steps: Optional[np.ndarray] = None
        t: Optional[np.ndarray] = None
        if self.has_time:
            t = cols[self.time_col] * self.t_scale
            steps = self._times(t, where)
        if self.filter is None:
            self._start(steps)
        assert self.dt is not None
        if t is None:
            t = (self.rows + np.arange(n)) * self.dt
        dt: Optional[np.ndarray] = None
        if self.per_sample_dt and steps is not None:
            dt = np.where(np.isfinite(steps) & (steps > 0), steps, self.dt)
        if steps is not None and self.rate is None and n > 1:
            d = steps[np.isfinite(steps)]
            if d.size:
                dev = np.abs(d - self.dt) / self.dt
                k = int(np.argmax(dev))
                if dev[k] > self.jitter[0]:
                    self.jitter = (float(dev[k]), where(int(np.flatnonzero(np.isfinite(steps))[k])))
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always", PlausibilityWarning)
            if mag is None:
                res = self.filter.update_batch(gyr, acc, dt_s=dt, details=self.details)
            else:
                # rows without a new sample (NaN, or mag_new 0) run a 6-axis
                # step: the filter does not read their values
                fin = np.isfinite(mag)  # (all(axis=1) is several times slower)
                new = fin[:, 0] & fin[:, 1] & fin[:, 2]
                if "mag_new" in cols:
                    new &= np.nan_to_num(cols["mag_new"]) != 0
                res = self.filter.update_batch(gyr, acc, mag, mag_new=new, dt_s=dt,
                                               details=self.details)
        self._report(w)
        st = res[1]
        self.rows += n
        self.n_bad += int(np.count_nonzero(st))
        return (t,) + tuple(res)

    def finish(self) -> None:
        if self.bad_stamp is not None:
            self.say(f"fuse: note: {self.bad_stamp}: the time stamps are not used for the "
                     f"filter (--rate {self.rate:g} Hz); t_s copies them as they are")
        if self.jitter[0] > JITTER_WARN and not self.per_sample_dt:
            assert self.dt is not None
            self.say(f"fuse: warning: time steps vary by up to {100 * self.jitter[0]:.0f} % around "
                     f"the median {1e3 * self.dt:.3f} ms ({self.jitter[1]}); the filter assumes "
                     "a fixed rate (--per-sample-dt integrates each step as it is)")


def _where_rows(offset: int = 0) -> Callable[[int], str]:
    return lambda i: f"row {offset + i + 1}"


def read_csv(text: str) -> Dict[str, np.ndarray]:
    """Header + rows -> dict of float64 columns by lower-case name (empty
    cells NaN), through the command line's CSV reader (pyfusion.csvlog)."""
    try:
        log = csvlog.CsvLog.from_text(text)
        keys = [k for k in dict.fromkeys(csvlog._norm(h) for h in log.header) if k]
        ch = log.read(keys)
    except csvlog.CsvError as exc:
        raise UsageError(str(exc)) from None
    return {k: ch[k].copy() for k in keys}


def fuse(cols: Dict[str, np.ndarray], rate: Optional[float] = None, time_col: str = "t",
         time_unit: str = "s", gyr_unit: str = "rad/s", alpha: Optional[float] = None,
         inclination_deg: Optional[float] = None, use_mag: bool = True,
         warn: Optional[Callable[[str], None]] = None, mode: Optional[str] = None,
         calibration: Any = None, fixed: bool = False, per_sample_dt: bool = False,
         strict: bool = False, details: bool = False) -> Tuple[Any, ...]:
    """Run the filter over columns already in memory (name -> array);
    returns (t_s, q, status), as the command line does chunk by chunk, and
    with details=True (t_s, q, status, Fusion.update_batch's Details).

    mode None picks "paper" when alpha or inclination_deg is given (they are
    paper-mode parameters), else "robust" (the package default).
    calibration: a pyfusion.calfile.Calibration for raw-count columns.
    fixed: run the fixed-point build (pyfusion.FusionFixed)."""
    cols = {k.lower(): np.asarray(v, dtype=np.float64) for k, v in cols.items()}
    time_col = time_col.lower()
    for g in (("gx", "gy", "gz"), ("ax", "ay", "az")):
        missing = [k for k in g if k not in cols]
        if missing:
            raise UsageError(f"input: missing column(s) {', '.join(missing)}")
    if len(cols["gx"]) == 0:
        raise UsageError("input: no data rows")
    if use_mag and not all(k in cols for k in ("mx", "my", "mz")):
        use_mag = False
    f = _Fuse(rate, time_col in cols, time_col, time_unit, gyr_unit, alpha, inclination_deg,
              use_mag, mode, calibration, fixed, per_sample_dt, strict,
              warn if warn is not None else (lambda m: None), details=details)
    group = lambda *ks: np.ascontiguousarray(np.stack([cols[k] for k in ks], axis=1))  # noqa: E731
    mag = group("mx", "my", "mz") if use_mag else None
    res = f.run(group("gx", "gy", "gz"), group("ax", "ay", "az"), mag,
                {k: v for k, v in cols.items() if k in ("mag_new", time_col)}, _where_rows())
    f.finish()
    return res


def _header(details: bool) -> str:
    return ",".join(OUT_COLUMNS + (DETAIL_COLUMNS if details else ())) + "\n"


def _formats(details: bool) -> Tuple[str, ...]:
    return OUT_FORMATS + (DETAIL_FORMATS if details else ())


class _Rows:
    """The output rows of chunks of (t_s, q, status[, details]): the Euler
    angles and the heading of each row by the C module in one pass
    (float32, radians, into buffers kept from one chunk to the next),
    printed in degrees by the formatter, which multiplies by 180 / pi as
    np.degrees does; both run without the GIL. The text is that of
    quat_to_euler(q, degrees=True) and heading(q, degrees=True) printed with
    OUT_FORMATS; details (Fusion.update_batch's Details) adds DETAIL_COLUMNS.
    One thread at a time; a call's text is valid until the next."""

    def __init__(self, details: bool = False) -> None:
        self.details = details
        self.writer = csvlog.RowWriter(_formats(details),
                                       OUT_SCALES + ((None,) * len(DETAIL_FORMATS) if details
                                                     else ()))
        self.euler = np.empty((0, 3), np.float32)
        self.heading = np.empty(0, np.float32)

    def format(self, t: np.ndarray, q: np.ndarray, st: np.ndarray,
               details: Any = None) -> memoryview:
        from . import _fusion

        n = len(t)
        if self.euler.shape[0] < n:
            self.euler = np.empty((n, 3), np.float32)
            self.heading = np.empty(n, np.float32)
        e, h = self.euler[:n], self.heading[:n]
        q = np.ascontiguousarray(q, dtype=np.float64)
        _fusion.euler_and_heading_f64(q, e, h)
        cols = [t, q[:, 0], q[:, 1], q[:, 2], q[:, 3], e[:, 0], e[:, 1], e[:, 2], h, st]
        if self.details:
            d = details
            cols += [d.rest, d.acc_disturbed, d.mag_disturbed, d.gyr_saturated,
                     d.bias[:, 0], d.bias[:, 1], d.bias[:, 2], d.lin_acc[:, 0], d.lin_acc[:, 1],
                     d.lin_acc[:, 2]]
        return self.writer.format(cols)


def _rows(t: np.ndarray, q: np.ndarray, st: np.ndarray, details: Any = None) -> bytes:
    return bytes(_Rows(details is not None).format(t, q, st, details))


def write_csv(fh: IO[str], t: np.ndarray, q: np.ndarray, st: np.ndarray,
              details: Any = None) -> None:
    """The output rows of (t_s, q, status), with the header; details
    (Fusion.update_batch's Details) adds DETAIL_COLUMNS: the flags as 0/1,
    the gyro bias estimate and the earth-frame (east, north, up) linear
    acceleration in the input's accelerometer unit."""
    fh.write(_header(details is not None))
    fh.write(_rows(t, q, st, details).decode())


def _part(item: Tuple[Any, ...], part: slice) -> List[Any]:
    """Rows `part` of a chunk's (t_s, q, status[, details])."""
    out: List[Any] = [c[part] for c in item[:3]]
    if len(item) > 3:
        out.append(type(item[3])(*(a[part] for a in item[3])))
    return out


# ---- the command ------------------------------------------------------------------------


class _Progress:
    """A one-line progress display on stderr, at most ten updates a second."""

    def __init__(self, on: bool) -> None:
        self.on = on
        self.t0 = time.monotonic()
        self.last = 0.0
        self.shown = False

    def __call__(self, done: int, total: Optional[int], rows: int) -> None:
        now = time.monotonic()
        if not self.on or now - self.last < 0.1:
            return
        self.last = now
        pct = f"{100.0 * done / total:5.1f} % " if total else ""
        sys.stderr.write(f"\rfuse: {pct}{rows:,} rows, {now - self.t0:.1f} s")
        sys.stderr.flush()
        self.shown = True

    def end(self, rows: int) -> None:
        if self.on:
            sys.stderr.write(f"\rfuse: 100.0 % {rows:,} rows, {time.monotonic() - self.t0:.1f} s\n")
            sys.stderr.flush()


# ---- the stages in threads: reading (2), fusing (1), formatting + writing (2) -------
# Parsing, the filter's batch loop and the formatting all run in C without
# the GIL, so on a machine with two cores or more the stages overlap (and on
# a loaded one, more threads at work get more of its time).


def _read_ahead(items: Iterator[Any], depth: int = 2) -> Iterator[Any]:
    """items, produced in a thread of their own up to depth ahead; an
    exception there is raised here."""
    q: "queue.Queue[Tuple[int, Any]]" = queue.Queue(depth)
    stop = threading.Event()

    def run() -> None:
        try:
            for x in items:
                q.put((0, x))
                if stop.is_set():
                    return
            q.put((1, None))
        except BaseException as exc:  # handed over to the consumer
            q.put((2, exc))

    th = threading.Thread(target=run, name="pyfusion-read", daemon=True)
    th.start()
    try:
        while True:
            kind, x = q.get()
            if kind == 0:
                yield x
            elif kind == 1:
                return
            else:
                raise x
    finally:
        stop.set()
        while th.is_alive():  # let the reader finish its put
            try:
                q.get(timeout=0.05)
            except queue.Empty:
                pass


class _Writer:
    """Formats and writes chunks of (t_s, q, status) in two threads: each
    formats one half of every chunk (the Euler angles and the formatting,
    the slowest stage, run without the GIL) and writes it in its turn, so
    that the halves go out in order and both threads do the same work."""

    def __init__(self, out: IO[bytes], depth: int = 2, details: bool = False) -> None:
        self.out = out
        self.error: Optional[BaseException] = None
        self.details = details
        self.seq = 0  # the number of the next chunk's first half
        self.turn = 0  # the half to be written next (2 per chunk)
        self.cond = threading.Condition()
        self.qs: Tuple["queue.Queue[Any]", ...] = (queue.Queue(depth), queue.Queue(depth))
        self.threads = [threading.Thread(target=self._run, args=(k,), name=f"pyfusion-write{k}",
                                         daemon=True) for k in (0, 1)]
        for th in self.threads:
            th.start()

    def _run(self, k: int) -> None:
        rows = _Rows(self.details)
        while True:
            item = self.qs[k].get()
            if item is None:
                return
            seq, cols = item
            text: Any = None
            if self.error is None:
                try:
                    text = rows.format(*cols)
                except BaseException as exc:
                    self._fail(exc)
            with self.cond:
                while self.turn != seq and self.error is None:
                    self.cond.wait()
                if self.error is None:
                    try:
                        self.out.write(text)
                    except BaseException as exc:
                        self.error = exc
                self.turn = seq + 1
                self.cond.notify_all()

    def _fail(self, exc: BaseException) -> None:
        with self.cond:
            if self.error is None:
                self.error = exc
            self.cond.notify_all()

    def put(self, item: Tuple[Any, ...]) -> None:
        if self.error is not None:
            raise self.error
        k = len(item[0]) // 2
        self.qs[0].put((self.seq, _part(item, slice(None, k))))
        self.qs[1].put((self.seq + 1, _part(item, slice(k, None))))
        self.seq += 2

    def close(self) -> None:
        for q in self.qs:
            q.put(None)
        for th in self.threads:
            th.join()
        if self.error is not None:
            raise self.error


class _TextOut:
    """A byte sink over a text stream without a binary buffer (sys.stdout
    replaced by a notebook, a doctest or a StringIO): the CSV is ASCII."""

    def __init__(self, stream: IO[str]) -> None:
        self.stream = stream

    def write(self, b: Any) -> int:
        return self.stream.write(bytes(b).decode("ascii"))

    def flush(self) -> None:
        self.stream.flush()


def _open_out(path: str) -> Any:
    """The output: the file, or standard output as bytes (flushed, never
    closed)."""
    if path == "-":
        buf = getattr(sys.stdout, "buffer", None)
        return buf if buf is not None else _TextOut(sys.stdout)
    try:
        return open(path, "wb")
    except OSError as exc:
        raise UsageError(f"{path}: {exc.strerror}") from None


def main(argv: Optional[List[str]] = None) -> int:
    args = _parser().parse_args(argv)

    def say(m: str) -> None:
        print(m, file=sys.stderr)

    out: Optional[IO[bytes]] = None
    try:
        log = csvlog.CsvLog(args.csv, csvlog.parse_columns(args.columns))
        with log:
            meta = devlog.read_meta("\n".join(log.comments) + "\n") if log.comments else None
            cal = None
            if args.calibration:
                from . import calfile  # (and the link layer it needs) only when used

                cal = calfile.load(args.calibration)
            fixed = args.build == "fixed"
            rate, time_col, time_unit = args.rate, args.time_col.lower(), args.time_unit
            rate_source = "--rate"
            if meta is not None:
                if args.build is None:
                    fixed = bool(meta.get("fixed"))
                if rate is None and time_col == "t" and log.has("t_us"):
                    time_col, time_unit = "t_us", "us"
                    rate = float(meta["rate_hz"])
                    rate_source = "the device log"
                if cal is not None and any(cal.device[k] != meta[k] for k in
                                           ("mag_chip", "gyro_fs", "accel_fs", "mag_range")):
                    raise UsageError("--calibration: taken with other chips or ranges than the log")
            log.require("gx", "gy", "gz", "ax", "ay", "az")
            groups: List[Any] = [["gx", "gy", "gz"], ["ax", "ay", "az"]]
            use_mag = not args.no_mag and log.has("mx", "my", "mz")
            if use_mag:
                groups.append(["mx", "my", "mz"])
            extra = ["mag_new"] if use_mag and log.has("mag_new") else []
            has_time = log.has(time_col)
            if has_time:
                extra.append(time_col)
            f = _Fuse(rate, has_time, time_col, time_unit, args.gyr_unit, args.alpha,
                      args.inclination_deg, use_mag, args.mode, cal, fixed, args.per_sample_dt,
                      args.strict, say, rate_source, details=args.details)
            progress = _Progress(sys.stderr.isatty() if args.progress is None else args.progress)
            out = _open_out(args.out)
            out.write(_header(args.details).encode())
            writer = _Writer(out, details=args.details)
            n = 0
            try:
                # read ahead by 2 chunks, parsed two at a time: a chunk's buffers
                # come back 5 chunks later, when the filter is done with it
                for ch in _read_ahead(log.chunks(groups + extra, progress=progress, reuse=6,
                                                 threads=2), depth=2):
                    g = ch.groups
                    assert g is not None
                    writer.put(f.run(g[0], g[1], g[2] if use_mag else None,
                                     {k: ch[k] for k in extra}, ch.where))
                    n += len(ch)
            finally:
                writer.close()
            if n == 0:
                raise UsageError(f"{log.name}: no data rows")
            progress.end(n)
            f.finish()
    except (UsageError, csvlog.CsvError, PlausibilityError, ValueError) as exc:
        print(f"fuse: {exc}", file=sys.stderr)
        return 2
    finally:
        if out is not None and args.out != "-":
            out.close()
        elif out is not None:
            out.flush()
    if args.out != "-":
        print(f"fuse: {n} rows -> {args.out} ({f.n_bad} steps with a non-OK status)",
              file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
