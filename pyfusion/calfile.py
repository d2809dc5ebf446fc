"""The calibration file: what ``python -m pyfusion calibrate`` writes,
``fuse --calibration`` applies and ``upload`` sends to a board.

JSON, one object::

    {"format": "pyfusion-calibration", "version": 1,
     "device": {"mag_chip": "qmc5883l", "gyro_fs": 1, "accel_fs": 2, "mag_range": 0, ...},
     "gyro": {"b": [3 numbers], "M": [[3], [3], [3]], "unit": "rad/s", "model": "bias", ...},
     "acc":  {... "unit": "g", "model": "sphere"},
     "mag":  {... "unit": "normalised", "model": "ellipsoid"}}

Every sensor is one affine map, ``c = M (raw - b)`` (``pf_calib_affine_t``):
b in raw counts, M output units per count; the numbers are float32 values
written exactly, so the board and the host apply the same constants with
the same C function (``pf_calib_affine_apply``). The device block names
the chips and range settings the counts were taken with; a board refuses a
calibration for other settings. A sensor that was not fitted carries the
data-sheet scale (model "datasheet"), which is also what a board with a
blank calibration area uses.
"""
from __future__ import annotations

import dataclasses
import json
import math
from typing import Any, Dict, Mapping, Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _calib, _sensors, link

__all__ = ["Calibration", "datasheet", "load"]

FORMAT = "pyfusion-calibration"
VERSION = 1
SENSORS = ("gyro", "acc", "mag")
_CHIP_CODE = {v: k for k, v in link.MAG_CHIPS.items()}


def _f32(x: float) -> float:
    return float(np.float32(x))


def _affine_dict(b: ArrayLike, m: ArrayLike, unit: str, model: str, **extra: Any) -> Dict[str, Any]:
    b = [_f32(v) for v in np.asarray(b, dtype=np.float64).reshape(3)]
    m = [[_f32(v) for v in row] for row in np.asarray(m, dtype=np.float64).reshape(3, 3)]
    if not all(math.isfinite(v) for v in b + sum(m, [])):
        raise ValueError("calibration: a value is not finite")
    return dict(b=b, M=m, unit=unit, model=model, **extra)


def _mag_scale(chip: str, rng: int) -> float:
    if chip == "hmc5883l":
        st, k = _sensors.hmc5883l_scale(rng)
    elif chip == "qmc5883l":
        st, k = _sensors.qmc5883l_scale(rng)
    else:
        return 1.0
    if st != 0:
        raise ValueError(f"mag_range: {rng} is not a {chip} setting")
    return k


def datasheet(device: Mapping[str, Any]) -> Dict[str, Dict[str, Any]]:
    """The data-sheet scales the board uses with a blank page, for the
    device settings given (gyro rad/s, accelerometer m/s^2, magnetometer uT),
    as computed by the same C code (pf_mpu6050_scale_init, ..._scale_init)."""
    st, kg, ka = _sensors.mpu6050_scale(device["gyro_fs"], device["accel_fs"])
    if st != 0:
        raise ValueError("gyro_fs / accel_fs: not MPU6050 settings")
    km = _mag_scale(device["mag_chip"], device.get("mag_range", 0))
    eye = np.eye(3)
    return {"gyro": _affine_dict(np.zeros(3), kg * eye, "rad/s", "datasheet"),
            "acc": _affine_dict(np.zeros(3), ka * eye, "m/s^2", "datasheet"),
            "mag": _affine_dict(np.zeros(3), km * eye, "uT", "datasheet")}


class Calibration:
    """A calibration file in memory: ``device`` (dict) and, per sensor, a dict
    with ``b`` (3,), ``M`` (3, 3), ``unit`` and ``model``."""

    def __init__(self, device: Mapping[str, Any], sensors: Mapping[str, Any],
                 source: Optional[Mapping[str, Any]] = None) -> None:
        dev = dict(device)
        for key in ("mag_chip", "gyro_fs", "accel_fs", "mag_range"):
            if key not in dev:
                raise ValueError(f"calibration: device.{key} missing")
        if dev["mag_chip"] not in _CHIP_CODE:
            raise ValueError(f"calibration: unknown mag_chip {dev['mag_chip']!r}")
        defaults = datasheet(dev)
        self.device = dev
        self.sensors: Dict[str, Dict[str, Any]] = {}
        for s in SENSORS:
            d = sensors.get(s) or defaults[s]
            extra = {k: v for k, v in d.items() if k not in ("b", "M", "unit", "model")}
            self.sensors[s] = _affine_dict(d["b"], d["M"], d.get("unit", "?"),
                                           d.get("model", "?"), **extra)
        self.source = dict(source or {})

    # -- building --
    @classmethod
    def from_fits(cls, device: Mapping[str, Any], gyro: Any = None, acc: Any = None, mag: Any = None,
                  source: Optional[Mapping[str, Any]] = None) -> Calibration:
        """From pyfusion.calib results (anything with ``.affine()``, which
        returns ``(b, M)`` of c = M (raw - b)); None keeps the data-sheet scale."""
        sensors: Dict[str, Any] = {}
        for name, cal, unit in (("gyro", gyro, "rad/s"), ("acc", acc, None), ("mag", mag, None)):
            if cal is None:
                continue
            b, m = cal.affine()
            model = type(cal).__name__.replace("Calibration", "").lower()
            extra: Dict[str, Any] = {}
            q = getattr(cal, "quality", None)
            if q is not None:
                fields = dataclasses.asdict(q) if dataclasses.is_dataclass(q) and not isinstance(
                    q, type) else vars(q)
                extra["quality"] = {k: (float(v) if isinstance(v, float) else int(v))
                                    for k, v in fields.items()}
            if unit is None:
                f = float(getattr(cal, "field", 1.0))
                unit = "normalised" if f == 1.0 and name == "mag" else (
                    "g" if f == 1.0 else f"|c| = {f:g}")
            sensors[name] = _affine_dict(b, m, unit, model, **extra)
        return cls(device, sensors, source)

    @classmethod
    def from_record(cls, record: link.CalRecord,
                    device_extra: Optional[Mapping[str, Any]] = None) -> Calibration:
        """From a board's calibration record (link.CalRecord)."""
        dev = dict(mag_chip=link.MAG_CHIPS.get(record.mag_chip, "none"), gyro_fs=record.gyro_fs,
                   accel_fs=record.accel_fs, mag_range=record.mag_range)
        dev.update(device_extra or {})
        sensors = {s: _affine_dict(getattr(record, s)[0], getattr(record, s)[1], "?", "board")
                   for s in SENSORS}
        return cls(dev, sensors)

    # -- file --
    def to_json(self) -> str:
        doc = {"format": FORMAT, "version": VERSION, "device": self.device}
        doc.update(self.sensors)
        if self.source:
            doc["source"] = self.source
        return json.dumps(doc, indent=2) + "\n"

    def save(self, path: str) -> None:
        with open(path, "w") as fh:
            fh.write(self.to_json())

    # -- what the board stores --
    def to_record(self) -> link.CalRecord:
        return link.CalRecord(
            int(self.device["gyro_fs"]), int(self.device["accel_fs"]),
            _CHIP_CODE[self.device["mag_chip"]], int(self.device["mag_range"]),
            *((tuple(self.sensors[s]["b"]), tuple(tuple(r) for r in self.sensors[s]["M"]))
              for s in SENSORS))

    def same_constants(self, other: Calibration) -> bool:
        """True when the two hold bit-identical constants and settings."""
        return self.to_record().pack() == other.to_record().pack()

    def to_c_header(self, name: str = "PF_EXAMPLE_CAL", guard: str = "PF_EXAMPLE_CAL_H") -> str:
        """A C header defining ``static const pf_link_cal_t name``: the
        example's compiled-in calibration (-DPF_EXAMPLE_CALIB_HEADER)."""
        r = self.to_record()

        def lit(v: float) -> str:
            s = "%.9g" % v
            return (s if ("." in s or "e" in s or "n" in s) else s + ".0") + "f"

        def aff(pair: Any) -> str:
            b, m = pair
            rows = ", ".join("{ %s }" % ", ".join(lit(v) for v in row) for row in m)
            return "{ { %s }, { %s } }" % (", ".join(lit(v) for v in b), rows)
        return "\n".join([
            "/* Calibration generated by pyfusion (python -m pyfusion upload --c-header). */",
            f"#ifndef {guard}", f"#define {guard}", "", '#include "pf_link.h"', "",
            f"static const pf_link_cal_t {name} = {{",
            f"    {r.gyro_fs}u, {r.accel_fs}u, {r.mag_chip}u, {r.mag_range}u,",
            f"    {aff(r.gyro)},", f"    {aff(r.acc)},", f"    {aff(r.mag)} }};", "",
            f"#endif /* {guard} */", ""])

    # -- applying it, as the board does --
    def apply(self, sensor: str, raw: ArrayLike) -> NDArray[np.float32]:
        """(N, 3) raw counts -> float32 values of c = M (raw - b), computed by
        pf_calib_affine_apply (bit-identical to the board). NaN rows stay NaN."""
        r = np.ascontiguousarray(np.asarray(raw, dtype=np.float64).reshape(-1, 3))
        good = np.isfinite(r).all(axis=1)
        out = np.full(r.shape, np.nan, np.float32)
        d = self.sensors[sensor]
        res = np.empty((int(good.sum()), 3), np.float32)
        b0, b1, b2 = d["b"]
        _calib.affine_apply(np.ascontiguousarray(r[good], np.float32), b0, b1, b2,
                            np.ascontiguousarray(d["M"], np.float32), res)
        out[good] = res
        return out


def load(path: str) -> Calibration:
    """Reads a calibration file; ValueError when it is not one."""
    try:
        with open(path) as fh:
            doc = json.load(fh)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError(f"{path}: not a pyfusion calibration file")
    if doc.get("version") != VERSION:
        raise ValueError(f"{path}: calibration file version {doc.get('version')}, "
                         f"this pyfusion reads {VERSION}")
    try:
        return Calibration(doc["device"], {s: doc[s] for s in SENSORS if s in doc},
                           doc.get("source"))
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{path}: malformed calibration ({exc})") from None
