"""pyfusion COMMAND [options] (or python -m pyfusion COMMAND [options])

Commands (each lives in its own module and is imported only when used):
  demo       simulate the paper's experiments and print claim vs measured
  fuse       run the filter over a CSV log
  calibrate  fit accelerometer/magnetometer calibration from a CSV file
  record     log a board's raw counts over its serial link (pyserial)
  upload     store a calibration file on a board
  live       show a board's attitude live (matplotlib)

pyfusion COMMAND --help shows a command's options; pyfusion --version the
version.
"""
from __future__ import annotations

import importlib
import sys
from typing import List, Optional

COMMANDS = {
    "demo": "pyfusion.demo",
    "fuse": "pyfusion.cli_fuse",
    "calibrate": "pyfusion.cli_calibrate",
    "record": "pyfusion.cli_record",
    "upload": "pyfusion.cli_upload",
    "live": "pyfusion.cli_live",
}


def version() -> str:
    """'pyfusion-ahrs X.Y.Z' with what the C module was built with."""
    from . import __version__, _fusion, _fusion_fx

    return (f"pyfusion-ahrs {__version__} (C module: float build, and PF_FIXED=1 as "
            f"pyfusion.FusionFixed; filter state {_fusion.STATE_SIZE} bytes, state layout "
            f"{_fusion.STATE_LAYOUT:08x}/{_fusion_fx.STATE_LAYOUT:08x})")


def main(argv: Optional[List[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-V", "--version"):
        print(version())
        return 0
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        print((__doc__ or "").strip())
        if argv and argv[0] not in ("-h", "--help"):
            print(f"\npyfusion: unknown command {argv[0]!r}", file=sys.stderr)
            return 2
        return 0
    mod = importlib.import_module(COMMANDS[argv[0]])
    return int(mod.main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
