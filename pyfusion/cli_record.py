"""pyfusion record PORT -o log.csv: log a board's raw counts.

PORT is a serial device (/dev/ttyUSB0, COM3) or any pyserial URL. The
board is asked what it is (firmware, chips, ranges, rates: written into
the log's header, see pyfusion.devlog), switched to the raw stream (with
--attitude also its own attitude), and every sample is written as it
arrives until --seconds or --samples is reached or Ctrl-C is pressed;
the board's previous stream selection is restored at the end. Progress
(samples, frames, CRC errors, lost sequence numbers) goes to stderr once a
second.

For a calibration recording: first hold the board still on the desk for a
few seconds (gyro bias), then hold each of its six faces up for two
seconds in turn, then turn it slowly through all orientations (the
magnetometer), then run pyfusion calibrate log.csv.

Exit status 0; 1 when the board does not answer or the stream breaks off;
2 on bad usage.
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import IO, Any, Callable, Dict, List, Optional

from . import devlog, link


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pyfusion record",
                                description=__doc__.split("\n\n")[0],
                                epilog=__doc__.split("\n\n", 1)[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("port", help="serial port or pyserial URL")
    p.add_argument("-o", "--out", required=True, help="log file (CSV) to write")
    p.add_argument("--seconds", type=float, help="stop after this many seconds of samples")
    p.add_argument("--samples", type=int, help="stop after this many samples")
    p.add_argument("--attitude", action="store_true",
                   help="also log the board's attitude (qw,qx,qy,qz,status,flags)")
    p.add_argument("--baud", type=int, default=link.BAUD, help=f"default {link.BAUD}")
    p.add_argument("--timeout", type=float, default=3.0,
                   help="seconds without a sample before giving up (default 3)")
    return p


def _row(raw: Any, att: Any) -> str:
    mx = my = mz = ""
    if raw.mag_usable:
        mx, my, mz = raw.mag
    cells = [raw.t_us, *raw.acc, raw.temp, *raw.gyr, mx, my, mz, int(raw.mag_usable),
             int(bool(raw.flags & link.RAW_MAG_OVERFLOW)),
             int(bool(raw.flags & link.RAW_SATURATED))]
    if att is not None:
        cells += ["%.9g" % v for v in att.q] + [att.status, att.flags]
    return ",".join(str(c) for c in cells) + "\n"


def record(port: Any, out: IO[str], seconds: Optional[float] = None,
           samples: Optional[int] = None, attitude: bool = False, timeout_s: float = 3.0,
           log: Optional[Callable[[str], None]] = None, port_name: Optional[str] = None
           ) -> Dict[str, int]:
    """Records from an open link.Port into the text file out. Returns a
    dict of counts (samples, frames, crc_errors, lost, skipped, unpaired)."""
    say = log or (lambda m: None)
    info = None
    for _ in range(3):
        try:
            info = port.info(timeout_s=1.0)
            break
        except link.LinkError:
            continue
    if info is None:
        raise link.LinkError("the board does not answer (wiring, port, baud rate?)")
    say(f"board: firmware {info.firmware}, MPU6050 (WHO_AM_I 0x{info.who_am_i:02x}), "
        f"magnetometer {info.mag_chip}, {info.rate_hz} Hz, calibration {info.cal_source}"
        + ("" if info.init_status == 0 else f", start-up status {info.init_status}"))
    meta = devlog.meta_from_info(info, port_name)
    out.write(devlog.header(meta, attitude))
    ack = port.set_stream(raw=True, attitude=attitude)
    if not ack.ok:
        raise link.LinkError(f"stream selection refused: {ack.reason}")
    n = unpaired = 0
    pending = None                      # a raw sample waiting for its attitude
    t_first = None
    t_last_rx = time.monotonic()
    t_print = t_last_rx
    try:
        while True:
            frames = port.read()
            now = time.monotonic()
            if frames:
                t_last_rx = now
            elif now - t_last_rx > timeout_s:
                raise link.LinkError(f"no sample for {timeout_s:g} s")
            for f in frames:
                if f.type == link.MSG_RAW:
                    raw = link.parse_raw(f.payload)
                    if attitude:
                        if pending is not None:
                            unpaired += 1
                        pending = raw
                        continue
                    out.write(_row(raw, None))
                elif f.type == link.MSG_ATTITUDE and attitude:
                    att = link.parse_attitude(f.payload)
                    if pending is None or pending.t_us != att.t_us:
                        unpaired += 1
                        pending = None
                        continue
                    raw, pending = pending, None
                    out.write(_row(raw, att))
                else:
                    continue
                if t_first is None:
                    t_first = raw.t_us
                n += 1
                if samples is not None and n >= samples:
                    raise StopIteration
                if seconds is not None and (raw.t_us - t_first) * 1e-6 >= seconds:
                    raise StopIteration
            if now - t_print >= 1.0:
                t_print = now
                d = port.decoder
                say(f"{n} samples, {d.frames} frames, {d.crc_errors} CRC errors, "
                    f"{d.lost} lost")
    except (StopIteration, KeyboardInterrupt):
        pass
    finally:
        try:
            port.set_stream(raw=bool(info.stream & link.STREAM_RAW),
                            attitude=bool(info.stream & link.STREAM_ATTITUDE), timeout_s=1.0)
        except link.LinkError:
            pass
    d = port.decoder
    counts = dict(samples=n, frames=d.frames, crc_errors=d.crc_errors, lost=d.lost,
                  skipped=d.skipped, unpaired=unpaired)
    out.write("# end: " + ", ".join(f"{k}={v}" for k, v in counts.items()) + "\n")
    return counts


def main(argv: Optional[List[str]] = None) -> int:
    args = _parser().parse_args(argv)
    if args.samples is not None and args.samples <= 0 or args.seconds is not None and \
            args.seconds <= 0:
        print("record: --samples / --seconds must be > 0", file=sys.stderr)
        return 2

    def say(m: str) -> None:
        print(m, file=sys.stderr, flush=True)
    try:
        port = link.Port(args.port, args.baud)
    except link.LinkError as exc:
        print(f"record: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # pyserial's SerialException and OSError
        print(f"record: cannot open {args.port}: {exc}", file=sys.stderr)
        return 1
    try:
        with open(args.out, "w") as out:
            counts = record(port, out, args.seconds, args.samples, args.attitude,
                            args.timeout, say, args.port)
    except link.LinkError as exc:
        print(f"record: {exc}", file=sys.stderr)
        return 1
    finally:
        port.close()
    say(f"record: {counts['samples']} samples -> {args.out}; {counts['frames']} frames, "
        f"{counts['crc_errors']} CRC errors, {counts['lost']} lost sequence numbers, "
        f"{counts['skipped']} bytes skipped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
