"""Raw MPU6050 / HMC5883L / QMC5883L register bytes into SI units (``csrc/pf_sensors.c``).

The parsers take the bytes an I2C burst read returns, exactly as the firmware
sees them, and run the same C code as the device:

* MPU6050: 14 bytes from ACCEL_XOUT_H (0x3B), big-endian int16
  AX, AY, AZ, TEMP, GX, GY, GZ. Gyro in rad/s, accelerometer in m/s^2
  (+1 g along up at rest), temperature in deg C. An axis at -32768 or +32767
  is flagged as saturated (status ``E_SENSOR_SATURATED``; still converted).
* HMC5883L: 6 bytes from DATA X MSB (0x03) in the chip's order X, Z, Y;
  returned as body X, Y, Z in uT. An axis reading -4096 (ADC overflow) makes
  the whole sample unusable: status ``E_MAG_OVERFLOW`` and NaN field, which
  the filter treats as "no magnetometer this step".
* QMC5883L (the chip on most GY-271 / GY-273 boards sold today): 6 bytes
  from register 0x00, X, Y, Z little-endian, with the status register read
  before them; OVL (or an axis clipped at a rail) is ``E_MAG_OVERFLOW``.

The data sheets' sensitivity and rate tables below are read from the C
header (``pf_sensors.h``), their only copy.

Mixed rates: the magnetometer runs at its own rate (75 Hz at most); the filter
runs at the IMU rate and uses a magnetometer sample only on the IMU step where
it is new. :func:`mag_hold` builds that per-step mask from time stamps.
"""
from __future__ import annotations

import enum
from typing import Any, Dict, NamedTuple, Optional, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _sensors

__all__ = [
    "SensorStatus",
    "MPU6050_GYRO_LSB_PER_DPS",
    "MPU6050_GYRO_DELAY_S",
    "MPU6050_ACCEL_DELAY_S",
    "MPU6050_ACCEL_LSB_PER_G",
    "HMC5883L_LSB_PER_GAUSS",
    "HMC5883L_RATES_HZ",
    "QMC5883L_LSB_PER_GAUSS",
    "QMC5883L_RATES_HZ",
    "MPU6050_REG",
    "HMC5883L_REG",
    "QMC5883L_REG",
    "Mpu6050Samples",
    "Hmc5883lSamples",
    "MagSamples",
    "mpu6050_parse",
    "hmc5883l_parse",
    "qmc5883l_parse",
    "mag_hold",
]


def _datasheet(table: Any) -> Tuple[float, ...]:
    """The C table's float32 values as the shortest decimals that read back
    to them: the data sheet's numbers (32.8, not 32.79999923706055)."""
    return tuple(float(np.format_float_positional(np.float32(v), unique=True)) for v in table)


#: LSB per deg/s for GYRO_CONFIG FS_SEL 0..3 (+-250/500/1000/2000 deg/s).
MPU6050_GYRO_LSB_PER_DPS: Tuple[float, ...] = _datasheet(_sensors.MPU6050_GYRO_LSB_PER_DPS)
#: LSB per g for ACCEL_CONFIG AFS_SEL 0..3 (+-2/4/8/16 g).
MPU6050_ACCEL_LSB_PER_G: Tuple[float, ...] = _datasheet(_sensors.MPU6050_ACCEL_LSB_PER_G)
#: LSB per gauss for HMC5883L config register B gain 0..7.
HMC5883L_LSB_PER_GAUSS: Tuple[float, ...] = _datasheet(_sensors.HMC5883L_LSB_PER_GAUSS)
#: Group delay in s of the MPU6050's digital low-pass filter, CONFIG DLPF_CFG
#: 0..6: the gyro's, and the accelerometer's (how long each sample lags the
#: motion). The robust mode's ``sensor_delay_s`` defaults to the gyro's at 3.
MPU6050_GYRO_DELAY_S: Tuple[float, ...] = _datasheet(_sensors.MPU6050_GYRO_DELAY_S)
MPU6050_ACCEL_DELAY_S: Tuple[float, ...] = _datasheet(_sensors.MPU6050_ACCEL_DELAY_S)
#: HMC5883L continuous-mode output rates, config register A bits 4:2 = 0..6.
HMC5883L_RATES_HZ: Tuple[float, ...] = _datasheet(_sensors.HMC5883L_RATES_HZ)
#: LSB per gauss for QMC5883L CONTROL_1 RNG 0..1 (+-2 / +-8 gauss).
QMC5883L_LSB_PER_GAUSS: Tuple[float, ...] = _datasheet(_sensors.QMC5883L_LSB_PER_GAUSS)
#: QMC5883L output rates, CONTROL_1 ODR 0..3.
QMC5883L_RATES_HZ: Tuple[float, ...] = _datasheet(_sensors.QMC5883L_RATES_HZ)
MPU6050_REG: Dict[str, int] = dict(_sensors.MPU6050_REG)
HMC5883L_REG: Dict[str, int] = dict(_sensors.HMC5883L_REG)
QMC5883L_REG: Dict[str, int] = dict(_sensors.QMC5883L_REG)


class SensorStatus(enum.IntEnum):
    """Statuses of the sensor parsers (pf_status.h range -40..-59).

    OK                  sample converted, nothing flagged
    E_SENSOR_PARAM      full-scale / gain setting out of range
    E_SENSOR_SATURATED  MPU6050 axis at a rail (-32768/+32767); still converted
    E_MAG_OVERFLOW      HMC5883L axis read -4096, or QMC5883L OVL / axis at a
                        rail; sample unusable (NaN)
    E_SENSOR_RANGE      HMC5883L axis outside -2048..2047 (bus error); NaN
    E_SENSOR_ID         identification register mismatch
    """

    OK = 0
    E_SENSOR_PARAM = _sensors.STATUS_CODES["E_SENSOR_PARAM"]
    E_SENSOR_SATURATED = _sensors.STATUS_CODES["E_SENSOR_SATURATED"]
    E_MAG_OVERFLOW = _sensors.STATUS_CODES["E_MAG_OVERFLOW"]
    E_SENSOR_RANGE = _sensors.STATUS_CODES["E_SENSOR_RANGE"]
    E_SENSOR_ID = _sensors.STATUS_CODES["E_SENSOR_ID"]


class Mpu6050Samples(NamedTuple):
    acc_m_s2: np.ndarray   #: (N, 3) float32
    gyr_rad_s: np.ndarray  #: (N, 3) float32
    temp_degc: np.ndarray  #: (N,) float32
    raw: np.ndarray        #: (N, 7) int16: AX AY AZ TEMP GX GY GZ
    saturated: np.ndarray  #: (N,) uint8: bit i acc axis i, bit 3+i gyro axis i
    status: np.ndarray     #: (N,) int8: 0 or E_SENSOR_SATURATED


class MagSamples(NamedTuple):
    """Parsed magnetometer samples, either chip."""

    mag_ut: np.ndarray  #: (N, 3) float32, body X Y Z; NaN where unusable
    raw: np.ndarray     #: (N, 3) int16, X Y Z order
    status: np.ndarray  #: (N,) int8: 0, E_MAG_OVERFLOW or (HMC5883L) E_SENSOR_RANGE


Hmc5883lSamples = MagSamples


Bytes = Union[bytes, bytearray, memoryview, ArrayLike]


def _as_rows(buf: Any, width: int, name: str) -> NDArray[np.uint8]:
    if isinstance(buf, (bytes, bytearray, memoryview)):
        arr = np.frombuffer(bytes(buf), dtype=np.uint8)
        if arr.size % width:
            raise ValueError(f"{name}: length {arr.size} is not a multiple of {width} bytes")
        arr = arr.reshape(-1, width)
    else:
        arr = np.asarray(buf)
        if arr.dtype != np.uint8:
            if not np.issubdtype(arr.dtype, np.integer) or arr.size and (
                    arr.min() < 0 or arr.max() > 255):
                raise TypeError(f"{name}: expected bytes or uint8 values 0..255")
            arr = arr.astype(np.uint8)
        if arr.ndim == 1:
            arr = arr.reshape(1, -1)
        if arr.ndim != 2 or arr.shape[1] != width:
            raise ValueError(f"{name}: expected shape (N, {width}), got {arr.shape}")
    return np.ascontiguousarray(arr)


def _setting(value: Any, n: int, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < n:
        raise ValueError(f"{name}: must be an integer register value 0..{n - 1}, got {value!r}")
    return int(value)


def mpu6050_parse(buf: Bytes, gyro_fs: int = 0, accel_fs: int = 0) -> Mpu6050Samples:
    """Parse MPU6050 14-byte bursts (``pf_mpu6050_parse``).

    Parameters
    ----------
    buf : bytes of length 14 N, or array (N, 14) / (14,) of uint8
        The bytes read from ACCEL_XOUT_H onwards.
    gyro_fs, accel_fs : int
        FS_SEL (0..3: +-250..2000 deg/s) and AFS_SEL (0..3: +-2..16 g)
        as written to GYRO_CONFIG / ACCEL_CONFIG bits 4:3.
    """
    b = _as_rows(buf, 14, "buf")
    g = _setting(gyro_fs, 4, "gyro_fs")
    a = _setting(accel_fs, 4, "accel_fs")
    n = b.shape[0]
    raw = np.empty((n, 7), np.int16)
    acc = np.empty((n, 3), np.float32)
    gyr = np.empty((n, 3), np.float32)
    temp = np.empty(n, np.float32)
    sat = np.empty(n, np.uint8)
    st = np.empty(n, np.int8)
    _sensors.mpu6050_parse_batch(b, g, a, raw, acc, gyr, temp, sat, st)
    return Mpu6050Samples(acc, gyr, temp, raw, sat, st)


def hmc5883l_parse(buf: Bytes, gain: int = 1) -> MagSamples:
    """Parse HMC5883L 6-byte data reads (``pf_hmc5883l_parse``).

    Parameters
    ----------
    buf : bytes of length 6 N, or array (N, 6) / (6,) of uint8
        Registers 0x03..0x08: X, Z, Y, each MSB first.
    gain : int
        Config register B bits 7:5 (0..7: 1370..230 LSB/gauss; 1 = 1090,
        the power-on default).
    """
    b = _as_rows(buf, 6, "buf")
    g = _setting(gain, 8, "gain")
    n = b.shape[0]
    raw = np.empty((n, 3), np.int16)
    mag = np.empty((n, 3), np.float32)
    st = np.empty(n, np.int8)
    _sensors.hmc5883l_parse_batch(b, g, raw, mag, st)
    return MagSamples(mag, raw, st)


def qmc5883l_parse(buf: Bytes, status: Optional[ArrayLike] = None,
                   rng: int = 0) -> MagSamples:
    """Parse QMC5883L 6-byte data reads (``pf_qmc5883l_parse``).

    Parameters
    ----------
    buf : bytes of length 6 N, or array (N, 6) / (6,) of uint8
        Registers 0x00..0x05: X, Y, Z, each LSB first.
    status : None, int, or array (N,) of uint8
        The status register (0x06) read before the data; its OVL bit marks
        the sample as overflowed. None: no status read (only axes clipped at
        a rail count as overflow).
    rng : int
        CONTROL_1 RNG (0: +-2 gauss, 12000 LSB/gauss; 1: +-8 gauss, 3000).
    """
    b = _as_rows(buf, 6, "buf")
    g = _setting(rng, 2, "rng")
    n = b.shape[0]
    if status is None:
        stat = np.zeros(n, np.uint8)
    else:
        stat = np.asarray(status)
        if stat.ndim == 0:
            stat = np.full(n, stat)
        if not np.issubdtype(stat.dtype, np.integer) or stat.shape != (n,) or stat.size and (
                stat.min() < 0 or stat.max() > 255):
            raise ValueError(f"status: expected {n} integer register values 0..255")
        stat = np.ascontiguousarray(stat, dtype=np.uint8)
    raw = np.empty((n, 3), np.int16)
    mag = np.empty((n, 3), np.float32)
    st = np.empty(n, np.int8)
    _sensors.qmc5883l_parse_batch(b, stat, g, raw, mag, st)
    return MagSamples(mag, raw, st)


def mag_hold(t_imu_s: ArrayLike, t_mag_s: ArrayLike,
             mag: ArrayLike) -> Tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Put magnetometer samples onto the IMU time grid.

    For IMU step k the magnetometer sample is new when one was taken in
    (t_imu[k-1], t_imu[k]] (for k = 0: at or before t_imu[0]); the latest such
    sample is used, as firmware that polls the data-ready flag once per IMU
    step would. Between new samples the last one is held.

    Returns ``(mag_on_imu (N, 3) float64, mag_new (N,) bool)``; rows before the
    first magnetometer sample are NaN with mag_new False. Pass both to
    ``Fusion.update_batch(gyr, acc, mag_on_imu, mag_new=mag_new)``.
    """
    t_imu = np.asarray(t_imu_s, dtype=np.float64).reshape(-1)
    t_mag = np.asarray(t_mag_s, dtype=np.float64).reshape(-1)
    m = np.asarray(mag, dtype=np.float64)
    if m.ndim != 2 or m.shape[1] != 3 or m.shape[0] != t_mag.size:
        raise ValueError(f"mag: expected shape ({t_mag.size}, 3), got {m.shape}")
    if np.any(np.diff(t_imu) <= 0) or np.any(np.diff(t_mag) < 0):
        raise ValueError("t_imu_s must increase strictly and t_mag_s must not decrease")
    # index of the last magnetometer sample at or before each IMU time
    idx = np.searchsorted(t_mag, t_imu, side="right") - 1
    have = idx >= 0
    out = np.full((t_imu.size, 3), np.nan)
    out[have] = m[idx[have]]
    prev = np.concatenate(([-1], idx[:-1]))
    new = have & (idx != prev)
    return out, new
