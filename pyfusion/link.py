"""The host side of the serial link to a board (docs/protocol.md).

Written independently of the board's C code (csrc/pf_link.c) and tested
against it: the frame format, the messages and the calibration record are
decoded and encoded here with :mod:`struct` and :func:`binascii.crc_hqx`
(CRC-16/CCITT-FALSE with initial value 0xFFFF).

Frame: ``A5 5A | length | type | seq | payload | CRC-16 (LE)``, the CRC over
length, type, seq and payload; little-endian fields, IEEE-754 floats.

:class:`Decoder` turns a byte stream into frames, counting CRC errors,
discarded bytes and lost sequence numbers; :class:`Port` talks to a board
over pyserial (``pip install pyserial``; in a clone ``pip install
'.[device]'``), any pyserial URL (a device path, ``loop://``,
``socket://host:port``).
"""
from __future__ import annotations

import binascii
import dataclasses
import math
import struct
import time
from typing import Any, Dict, List, NamedTuple, Optional, Tuple, Union

import numpy as np

__all__ = [
    "BAUD",
    "SYNC",
    "MAX_PAYLOAD",
    "MSG_RAW", "MSG_ATTITUDE", "MSG_INFO", "MSG_CAL", "MSG_ACK",
    "CMD_STREAM", "CMD_INFO", "CMD_CAL_READ", "CMD_CAL_WRITE",
    "STREAM_RAW", "STREAM_ATTITUDE",
    "MAG_CHIPS",
    "Frame", "Raw", "Attitude", "DeviceInfo", "CalRecord", "Ack",
    "crc16", "encode", "Decoder",
    "parse_raw", "parse_attitude", "parse_info", "parse_cal", "parse_ack",
    "stream_command", "cal_write_command",
    "frame_bytes_per_s", "LinkError", "Port",
]

#: 8 data bits, no parity, 1 stop bit: 10 bit times per byte.
BAUD = 230400
SYNC = b"\xa5\x5a"
HEADER_LEN = 5
OVERHEAD = 7
MAX_PAYLOAD = 160
PROTOCOL_VERSION = 1

MSG_RAW, MSG_ATTITUDE, MSG_INFO, MSG_CAL, MSG_ACK = 0x01, 0x02, 0x03, 0x04, 0x05
CMD_STREAM, CMD_INFO, CMD_CAL_READ, CMD_CAL_WRITE = 0x81, 0x82, 0x83, 0x84
STREAM_RAW, STREAM_ATTITUDE = 0x01, 0x02
RAW_MAG_NEW, RAW_MAG_OVERFLOW, RAW_SATURATED = 0x01, 0x02, 0x04
#: mag_chip codes of the protocol
MAG_CHIPS = {0: "none", 1: "hmc5883l", 2: "qmc5883l"}
CAL_SOURCES = {0: "default", 1: "flash", 2: "builtin"}
ACK_RESULTS = {0: "ok", -1: "wrong payload length", -2: "unknown command",
               -3: "calibration refused", -4: "flash write failed"}
BUILD_FIXED, BUILD_ROBUST = 0x01, 0x02
CAL_FORMAT = 1
CAL_LEN = 152

_RAW = struct.Struct("<I3hh3h3hB")
_ATT = struct.Struct("<I4fbB")
_INFO = struct.Struct("<14BH9I")
_ACK = struct.Struct("<BBb")
_AFFINE = struct.Struct("<12f")


class LinkError(RuntimeError):
    """The board did not answer as the protocol says."""


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection)."""
    return binascii.crc_hqx(bytes(data), crc)


def encode(msg_type: int, seq: int, payload: bytes = b"") -> bytes:
    """One frame."""
    payload = bytes(payload)
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload: at most {MAX_PAYLOAD} bytes, got {len(payload)}")
    body = bytes((len(payload), msg_type & 0xFF, seq & 0xFF)) + payload
    return SYNC + body + struct.pack("<H", crc16(body))


class Frame(NamedTuple):
    type: int
    seq: int
    payload: bytes


class Decoder:
    """Byte stream -> frames, resynchronising after damage.

    Counters: ``frames`` accepted, ``crc_errors`` (frames whose CRC did not
    match), ``bad_length`` (a length above the maximum), ``skipped`` (bytes
    thrown away while looking for a frame) and ``lost`` (sequence numbers
    missing between accepted frames: frames dropped by the board or damaged
    on the way).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.frames = self.crc_errors = self.bad_length = self.skipped = self.lost = 0
        self._last_seq: Optional[int] = None

    def feed(self, data: bytes) -> List[Frame]:
        """Adds bytes; returns the complete good frames among them, in order."""
        self._buf += data
        out: List[Frame] = []
        buf = self._buf
        while True:
            i = buf.find(SYNC)
            if i < 0:
                keep = 1 if buf[-1:] == SYNC[:1] else 0
                self.skipped += len(buf) - keep
                del buf[:len(buf) - keep]
                break
            if i:
                self.skipped += i
                del buf[:i]
            if len(buf) < 3:
                break
            n = buf[2]
            if n > MAX_PAYLOAD:
                self.bad_length += 1
                del buf[:1]
                continue
            if len(buf) < n + OVERHEAD:
                break
            body = bytes(buf[2:HEADER_LEN + n])
            (crc,) = struct.unpack_from("<H", buf, HEADER_LEN + n)
            if crc != crc16(body):
                self.crc_errors += 1
                del buf[:1]           # look again inside: a cut frame hides the next
                continue
            f = Frame(body[1], body[2], body[3:])
            del buf[:n + OVERHEAD]
            if self._last_seq is not None:
                self.lost += (f.seq - self._last_seq - 1) % 256
            self._last_seq = f.seq
            self.frames += 1
            out.append(f)
        return out

    def counters(self) -> Dict[str, int]:
        """The counters by name."""
        return {"frames": self.frames, "crc_errors": self.crc_errors,
                "bad_length": self.bad_length, "skipped": self.skipped, "lost": self.lost}


# ---- messages ------------------------------------------------------------------

class Raw(NamedTuple):
    t_us: int
    acc: tuple      # AX AY AZ counts
    temp: int
    gyr: tuple      # GX GY GZ counts
    mag: tuple      # X Y Z counts (the last sample, held)
    flags: int      # RAW_MAG_NEW | RAW_MAG_OVERFLOW | RAW_SATURATED

    @property
    def mag_new(self) -> bool:
        return bool(self.flags & RAW_MAG_NEW)

    @property
    def mag_usable(self) -> bool:
        return (self.flags & (RAW_MAG_NEW | RAW_MAG_OVERFLOW)) == RAW_MAG_NEW


class Attitude(NamedTuple):
    t_us: int
    q: tuple        # float32 values [w, x, y, z], body to earth
    status: int     # pf_status_t of the step
    flags: int      # PF_FUSION_FLAG_*: 8 rest, 16 acceleration set aside, 32 magnetic disturbance


@dataclasses.dataclass(frozen=True)
class DeviceInfo:
    protocol: int
    firmware: str
    fixed: bool
    robust: bool
    who_am_i: int
    mag_chip: str
    gyro_fs: int
    accel_fs: int
    mag_range: int
    mag_rate: int
    init_status: int
    cal_source: str
    stream: int
    rate_hz: int
    cal_seq: int
    rx_frames: int
    rx_crc_errors: int
    rx_skipped: int
    rx_rejected: int
    tx_dropped: int
    i2c_errors: int
    mag_rejected: int
    saturated: int

    def ranges(self) -> Dict[str, float]:
        """The sensor settings in physical units (data-sheet tables)."""
        from . import sensors
        out: Dict[str, float] = {"gyro_range_dps": 250 << self.gyro_fs, "accel_range_g": 2 << self.accel_fs,
               "gyro_lsb_per_dps": sensors.MPU6050_GYRO_LSB_PER_DPS[self.gyro_fs],
               "accel_lsb_per_g": sensors.MPU6050_ACCEL_LSB_PER_G[self.accel_fs]}
        if self.mag_chip == "hmc5883l":
            out.update(mag_lsb_per_gauss=sensors.HMC5883L_LSB_PER_GAUSS[self.mag_range],
                       mag_rate_hz=sensors.HMC5883L_RATES_HZ[self.mag_rate])
        elif self.mag_chip == "qmc5883l":
            out.update(mag_lsb_per_gauss=sensors.QMC5883L_LSB_PER_GAUSS[self.mag_range],
                       mag_rate_hz=sensors.QMC5883L_RATES_HZ[self.mag_rate])
        return out


class Ack(NamedTuple):
    command: int
    command_seq: int
    result: int

    @property
    def ok(self) -> bool:
        return self.result == 0

    @property
    def reason(self) -> str:
        return ACK_RESULTS.get(self.result, f"result {self.result}")


def _check_len(payload: bytes, n: int, what: str) -> None:
    if len(payload) != n:
        raise ValueError(f"{what}: payload of {len(payload)} bytes, expected {n}")


def parse_raw(payload: bytes) -> Raw:
    _check_len(payload, _RAW.size, "raw")
    v = _RAW.unpack(payload)
    return Raw(v[0], v[1:4], v[4], v[5:8], v[8:11], v[11])


def parse_attitude(payload: bytes) -> Attitude:
    _check_len(payload, _ATT.size, "attitude")
    v = _ATT.unpack(payload)
    return Attitude(v[0], v[1:5], v[5], v[6])


def parse_info(payload: bytes) -> DeviceInfo:
    _check_len(payload, _INFO.size, "info")
    v = _INFO.unpack(payload)
    return DeviceInfo(
        protocol=v[0], firmware=f"{v[1]}.{v[2]}.{v[3]}", fixed=bool(v[4] & BUILD_FIXED),
        robust=bool(v[4] & BUILD_ROBUST), who_am_i=v[5], mag_chip=MAG_CHIPS.get(v[6], str(v[6])),
        gyro_fs=v[7], accel_fs=v[8], mag_range=v[9], mag_rate=v[10],
        init_status=v[11] - 256 if v[11] > 127 else v[11],
        cal_source=CAL_SOURCES.get(v[12], str(v[12])), stream=v[13], rate_hz=v[14],
        cal_seq=v[15], rx_frames=v[16], rx_crc_errors=v[17], rx_skipped=v[18],
        rx_rejected=v[19], tx_dropped=v[20], i2c_errors=v[21], mag_rejected=v[22],
        saturated=v[23])


def parse_ack(payload: bytes) -> Ack:
    _check_len(payload, _ACK.size, "ack")
    return Ack(*_ACK.unpack(payload))


@dataclasses.dataclass(frozen=True)
class CalRecord:
    """The calibration the board stores: per sensor c = M (raw - b), and the
    chip settings it was taken with."""

    gyro_fs: int
    accel_fs: int
    mag_chip: int        # MAG_CHIPS code
    mag_range: int
    gyro: tuple          # (b (3,), M (3, 3)) as float32-exact floats
    acc: tuple
    mag: tuple

    def pack(self) -> bytes:
        out = struct.pack("<8B", CAL_FORMAT, self.gyro_fs, self.accel_fs, self.mag_chip,
                          self.mag_range, 0, 0, 0)
        for b, m in (self.gyro, self.acc, self.mag):
            vals = list(np.asarray(b, np.float64).reshape(3)) + list(
                np.asarray(m, np.float64).reshape(9))
            out += _AFFINE.pack(*vals)
        return out

    @classmethod
    def unpack(cls, record: bytes) -> CalRecord:
        """Reads a record; ValueError when its format byte, reserved bytes or
        values are wrong (the checks the board makes before storing one)."""
        _check_len(record, CAL_LEN, "calibration")
        head = record[:8]
        if head[0] != CAL_FORMAT or any(head[5:8]):
            raise ValueError("calibration: unknown format")
        pairs = []
        for k in range(3):
            v = _AFFINE.unpack_from(record, 8 + 48 * k)
            b, m = v[:3], v[3:]
            if not all(math.isfinite(x) for x in v) or max(abs(x) for x in b) > 65536.0 \
                    or max(abs(x) for x in m) > 1e6 or not any(m):
                raise ValueError("calibration: a value is not finite or out of range")
            pairs.append((tuple(b), tuple(tuple(m[3 * i:3 * i + 3]) for i in range(3))))
        return cls(head[1], head[2], head[3], head[4], *pairs)


def parse_cal(payload: bytes) -> Tuple[str, int, CalRecord]:
    """(source name, record sequence, CalRecord) of a calibration read-back."""
    _check_len(payload, 5 + CAL_LEN, "calibration read-back")
    src, seq = struct.unpack_from("<BI", payload)
    return CAL_SOURCES.get(src, str(src)), seq, CalRecord.unpack(payload[5:])


def stream_command(raw: bool = True, attitude: bool = False) -> bytes:
    return bytes(((STREAM_RAW if raw else 0) | (STREAM_ATTITUDE if attitude else 0),))


def cal_write_command(record: Union[CalRecord, bytes]) -> bytes:
    return record.pack() if isinstance(record, CalRecord) else bytes(record)


def frame_bytes_per_s(rate_hz: float, raw: bool = True, attitude: bool = False) -> float:
    """Bytes per second of the sample stream (frame overhead included)."""
    per = (OVERHEAD + _RAW.size if raw else 0) + (OVERHEAD + _ATT.size if attitude else 0)
    return per * rate_hz


# ---- a board on a serial port -------------------------------------------------------

class Port:
    """A board on a serial port (pyserial): commands out, frames in.

    ``url`` is anything ``serial.serial_for_url`` opens: ``/dev/ttyUSB0``,
    ``COM3``, ``loop://``, ``socket://localhost:7000``.
    """

    def __init__(self, url: str, baud: int = BAUD, timeout_s: float = 0.05,
                 serial_port: Any = None) -> None:
        if serial_port is None:
            try:
                import serial
            except ImportError:
                raise LinkError("pyserial is needed: pip install pyserial (in a clone: "
                                "pip install '.[device]')") from None
            serial_port = serial.serial_for_url(url, baudrate=baud, timeout=timeout_s)
        self.ser = serial_port
        self.decoder = Decoder()
        self._seq = 0
        self._backlog: List[Frame] = []

    def close(self) -> None:
        self.ser.close()

    def __enter__(self) -> Port:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def send(self, cmd: int, payload: bytes = b"") -> int:
        """Sends a command; returns its sequence number."""
        seq = self._seq
        self._seq = (self._seq + 1) & 0xFF
        self.ser.write(encode(cmd, seq, payload))
        self.ser.flush()
        return seq

    def read(self) -> List[Frame]:
        """Frames received since the last call (may be empty)."""
        out, self._backlog = self._backlog, []
        data = self.ser.read(max(1, getattr(self.ser, "in_waiting", 0) or 1))
        if data:
            out += self.decoder.feed(data)
        return out

    def request(self, cmd: int, payload: bytes = b"", want: Optional[int] = None,
                timeout_s: float = 2.0, keep: bool = False) -> Any:
        """Sends a command and waits for the frame of type ``want`` (an ACK of
        this command when want is None) and returns it (parsed for an ACK).
        Frames that arrive after the answer stay for the next :meth:`read`;
        those that came before it too when ``keep``."""
        seq = self.send(cmd, payload)
        t_end = time.monotonic() + timeout_s
        held: List[Frame] = []
        while time.monotonic() < t_end:
            frames = self.read()
            for i, f in enumerate(frames):
                answer: Any = None
                if want is None and f.type == MSG_ACK:
                    ack = parse_ack(f.payload)
                    if ack.command == cmd and ack.command_seq == seq:
                        answer = ack
                elif want is not None and f.type == want:
                    answer = f
                if answer is not None:
                    self._backlog = (held if keep else []) + frames[i + 1:]
                    return answer
                held.append(f)
        self._backlog = held if keep else []
        raise LinkError(f"no answer to command 0x{cmd:02x} within {timeout_s:g} s")

    def info(self, timeout_s: float = 2.0) -> DeviceInfo:
        return parse_info(self.request(CMD_INFO, want=MSG_INFO, timeout_s=timeout_s).payload)

    def read_cal(self, timeout_s: float = 2.0) -> Tuple[str, int, CalRecord]:
        return parse_cal(self.request(CMD_CAL_READ, want=MSG_CAL, timeout_s=timeout_s).payload)

    def set_stream(self, raw: bool = True, attitude: bool = False, timeout_s: float = 2.0) -> Ack:
        return self.request(CMD_STREAM, stream_command(raw, attitude), timeout_s=timeout_s,
                            keep=True)

    def write_cal(self, record: Union[CalRecord, bytes], timeout_s: float = 5.0) -> Ack:
        return self.request(CMD_CAL_WRITE, cal_write_command(record), timeout_s=timeout_s)
