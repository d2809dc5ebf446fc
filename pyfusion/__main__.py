"""Command line: ``python -m pyfusion COMMAND [options]``.

Commands (each lives in its own module and is imported only when used):
  demo       simulate the paper's experiments and print claim vs measured
  fuse       run the filter over a CSV log
  calibrate  fit accelerometer/magnetometer calibration from a CSV file
  record     log a board's raw counts over its serial link (pyserial)
  upload     store a calibration file on a board
  live       show a board's attitude live (matplotlib)
"""
import importlib
import sys

COMMANDS = {
    "demo": "pyfusion.demo",
    "fuse": "pyfusion.cli_fuse",
    "calibrate": "pyfusion.cli_calibrate",
    "record": "pyfusion.cli_record",
    "upload": "pyfusion.cli_upload",
    "live": "pyfusion.cli_live",
}


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        print(__doc__.strip())
        return 0 if (not argv or argv[0] in ("-h", "--help")) else 2
    mod = importlib.import_module(COMMANDS[argv[0]])
    return mod.main(argv[1:])


if __name__ == "__main__":
    sys.exit(main())
