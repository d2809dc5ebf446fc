"""pyfusion upload PORT cal.json: store a calibration on the board.

The calibration file (pyfusion calibrate) is checked against
what the board reports (magnetometer chip and range settings: a
calibration taken with other settings is refused here, and by the board),
sent, stored by the board in its calibration flash pages (write, read back, then
commit), and read back over the link to confirm the board now uses exactly
these constants. The board restarts its filter with them.

upload --c-header OUT.h cal.json writes the calibration as the
example's compiled-in default instead (make EXTRA_CFLAGS=
'-DPF_EXAMPLE_CALIB_HEADER=\\"OUT.h\\"'), for a board without a serial link.

Exit status 0 stored and verified; 1 refused or not confirmed; 2 bad usage.
"""
from __future__ import annotations

import argparse
import sys
from typing import Any, Callable, List, Optional

from . import calfile, link


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pyfusion upload",
                                description=__doc__.split("\n\n")[0],
                                epilog=__doc__.split("\n\n", 1)[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("args", nargs="+", metavar="PORT CAL.json",
                   help="serial port or pyserial URL, then the calibration file")
    p.add_argument("--c-header", metavar="OUT.h",
                   help="write a C header instead of sending (give only CAL.json)")
    p.add_argument("--baud", type=int, default=link.BAUD, help=f"default {link.BAUD}")
    return p


def upload(port: Any, cal: Any, log: Callable[..., Any] = print) -> Any:
    """Sends cal (calfile.Calibration) over an open link.Port and confirms
    it. Returns the record sequence number the board stored it under;
    raises link.LinkError with the reason otherwise."""
    info = port.info()
    mine = cal.device
    theirs = dict(mag_chip=info.mag_chip, gyro_fs=info.gyro_fs, accel_fs=info.accel_fs,
                  mag_range=info.mag_range)
    diff = [k for k in theirs if mine[k] != theirs[k]]
    if diff:
        raise link.LinkError("the calibration was taken with other settings than the board "
                             "has: " + ", ".join(f"{k} {mine[k]} (board {theirs[k]})"
                                                 for k in diff))
    log(f"board: firmware {info.firmware}, magnetometer {info.mag_chip}, calibration "
        f"{info.cal_source}" + (f" (record {info.cal_seq})" if info.cal_seq else ""))
    ack = port.write_cal(cal.to_record())
    if not ack.ok:
        raise link.LinkError(f"the board refused the calibration: {ack.reason}")
    source, seq, record = port.read_cal()
    if source != "flash" or record.pack() != cal.to_record().pack():
        raise link.LinkError(f"the board reads back other constants (source {source})")
    log(f"stored as record {seq} in the board's flash and read back: identical")
    return seq


def main(argv: Optional[List[str]] = None) -> int:
    args = _parser().parse_args(argv)
    if args.c_header:
        if len(args.args) != 1:
            print("upload: with --c-header give only the calibration file", file=sys.stderr)
            return 2
        cal_path = args.args[0]
    elif len(args.args) != 2:
        print("upload: give PORT and the calibration file", file=sys.stderr)
        return 2
    else:
        port_name, cal_path = args.args
    try:
        cal = calfile.load(cal_path)
    except (OSError, ValueError) as exc:
        print(f"upload: {exc}", file=sys.stderr)
        return 2
    if args.c_header:
        with open(args.c_header, "w") as fh:
            fh.write(cal.to_c_header())
        print(f"wrote {args.c_header}")
        return 0
    try:
        port = link.Port(port_name, args.baud)
    except link.LinkError as exc:
        print(f"upload: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # pyserial's SerialException and OSError
        print(f"upload: cannot open {port_name}: {exc}", file=sys.stderr)
        return 1
    try:
        upload(port, cal)
    except link.LinkError as exc:
        print(f"upload: {exc}", file=sys.stderr)
        return 1
    finally:
        port.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
