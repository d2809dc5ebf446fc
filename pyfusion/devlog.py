"""The device log: the CSV file ``python -m pyfusion record`` writes.

A comment line ``# pyfusion-device: {JSON}`` carries what the board said
about itself (firmware, chips, range settings and their data-sheet values,
rates, calibration in use), so that ``calibrate`` and ``fuse`` take the
ranges from the log instead of from options a user can get wrong. Then
the usual header row and one row per sample:

  t_us               sample time, microseconds since the board started
  ax,ay,az,temp      MPU6050 counts
  gx,gy,gz
  mx,my,mz           magnetometer counts, X Y Z; empty on rows without a new
                     usable sample (the board runs a 6-axis step there)
  mag_new            1 on the rows with a new usable magnetometer sample
  mag_overflow       1 where a new sample overflowed (not used)
  saturated          1 where an MPU6050 axis sat at a rail
  qw,qx,qy,qz,       with --attitude: the board's own attitude after the
  status,flags       sample (float32 values written exactly), its status
                     and PF_FUSION_FLAG_* flags

Lines starting with # are comments for both the CSV readers of pyfusion.
"""
from __future__ import annotations

import json
from typing import Any, Dict, Optional

__all__ = ["MARK", "COLUMNS", "ATTITUDE_COLUMNS", "meta_from_info", "header", "read_meta"]

MARK = "# pyfusion-device: "
COLUMNS = ("t_us", "ax", "ay", "az", "temp", "gx", "gy", "gz", "mx", "my", "mz", "mag_new",
           "mag_overflow", "saturated")
ATTITUDE_COLUMNS = ("qw", "qx", "qy", "qz", "status", "flags")


def meta_from_info(info: Any, port: Optional[object] = None) -> Dict[str, Any]:
    """The log's device description from a link.DeviceInfo."""
    meta = {"format": "pyfusion-log", "version": 1, "firmware": info.firmware,
            "protocol": info.protocol, "fixed": info.fixed, "robust": info.robust,
            "rate_hz": info.rate_hz, "imu": "mpu6050", "who_am_i": info.who_am_i,
            "gyro_fs": info.gyro_fs, "accel_fs": info.accel_fs, "mag_chip": info.mag_chip,
            "mag_range": info.mag_range, "mag_rate": info.mag_rate,
            "cal_source": info.cal_source, "cal_seq": info.cal_seq}
    meta.update(info.ranges())
    if port is not None:
        meta["port"] = str(port)
    return meta


def header(meta: Dict[str, Any], attitude: bool = False) -> str:
    """The comment lines and the header row."""
    lines = [MARK + json.dumps(meta, sort_keys=True)]
    rng = f"+-{meta['gyro_range_dps']} deg/s, +-{meta['accel_range_g']} g"
    mag = meta["mag_chip"]
    if "mag_lsb_per_gauss" in meta:
        mag += f" ({meta['mag_lsb_per_gauss']:g} LSB/G, {meta['mag_rate_hz']:g} Hz)"
    lines.append(f"# firmware {meta['firmware']}, MPU6050 {rng} at {meta['rate_hz']} Hz, "
                 f"magnetometer {mag}, calibration {meta['cal_source']}")
    cols = COLUMNS + (ATTITUDE_COLUMNS if attitude else ())
    return "\n".join(lines) + "\n" + ",".join(cols) + "\n"


def read_meta(path_or_text: str) -> Optional[Dict[str, Any]]:
    """The device description of a log (dict), or None for another CSV."""
    if "\n" in path_or_text:
        lines = path_or_text.splitlines()
    else:
        with open(path_or_text, newline="") as fh:
            lines = []
            for ln in fh:
                if not ln.startswith("#"):
                    break
                lines.append(ln)
    for ln in lines:
        if ln.startswith(MARK):
            try:
                meta = json.loads(ln[len(MARK):])
            except json.JSONDecodeError:
                raise ValueError("log: the pyfusion-device line is not JSON") from None
            if meta.get("format") != "pyfusion-log":
                raise ValueError("log: unknown device description")
            return meta
        if not ln.startswith("#"):
            break
    return None
