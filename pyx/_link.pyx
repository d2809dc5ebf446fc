# distutils: sources = csrc/pf_link.c
# cython: language_level=3
"""Low-level wrapper of csrc/pf_link.c: the board's side of the serial link,
for testing it against the host's own implementation (pyfusion.link).

Arguments are already validated (bytes of the right length); this module is
not the host's protocol code, pyfusion.link is.
"""
from libc.stdint cimport uint8_t, int8_t, int16_t, uint16_t, uint32_t, int32_t
from pf_math cimport *
from pf_calib cimport pf_calib_affine_t
from pf_link cimport *

STATUS_CODES = {"E_LINK_FORMAT": PF_E_LINK_FORMAT, "E_LINK_VALUE": PF_E_LINK_VALUE}

CONST = {
    "PROTOCOL_VERSION": PF_LINK_PROTOCOL_VERSION,
    "SYNC0": PF_LINK_SYNC0, "SYNC1": PF_LINK_SYNC1,
    "HEADER_LEN": PF_LINK_HEADER_LEN, "CRC_LEN": PF_LINK_CRC_LEN,
    "OVERHEAD": PF_LINK_OVERHEAD, "MAX_PAYLOAD": PF_LINK_MAX_PAYLOAD,
    "MAX_FRAME": PF_LINK_MAX_FRAME,
    "MSG_RAW": PF_LINK_MSG_RAW, "MSG_ATTITUDE": PF_LINK_MSG_ATTITUDE,
    "MSG_INFO": PF_LINK_MSG_INFO, "MSG_CAL": PF_LINK_MSG_CAL, "MSG_ACK": PF_LINK_MSG_ACK,
    "CMD_STREAM": PF_LINK_CMD_STREAM, "CMD_INFO": PF_LINK_CMD_INFO,
    "CMD_CAL_READ": PF_LINK_CMD_CAL_READ, "CMD_CAL_WRITE": PF_LINK_CMD_CAL_WRITE,
    "STREAM_RAW": PF_LINK_STREAM_RAW, "STREAM_ATTITUDE": PF_LINK_STREAM_ATTITUDE,
    "RAW_MAG_NEW": PF_LINK_RAW_MAG_NEW, "RAW_MAG_OVERFLOW": PF_LINK_RAW_MAG_OVERFLOW,
    "RAW_SATURATED": PF_LINK_RAW_SATURATED,
    "MAG_NONE": PF_LINK_MAG_NONE, "MAG_HMC5883L": PF_LINK_MAG_HMC5883L,
    "MAG_QMC5883L": PF_LINK_MAG_QMC5883L,
    "BUILD_FIXED": PF_LINK_BUILD_FIXED, "BUILD_ROBUST": PF_LINK_BUILD_ROBUST,
    "CAL_DEFAULT": PF_LINK_CAL_DEFAULT, "CAL_FLASH": PF_LINK_CAL_FLASH,
    "CAL_BUILTIN": PF_LINK_CAL_BUILTIN,
    "ACK_OK": PF_LINK_ACK_OK, "ACK_LENGTH": PF_LINK_ACK_LENGTH,
    "ACK_UNKNOWN": PF_LINK_ACK_UNKNOWN, "ACK_REFUSED": PF_LINK_ACK_REFUSED,
    "ACK_FLASH": PF_LINK_ACK_FLASH,
    "RAW_LEN": PF_LINK_RAW_LEN, "ATTITUDE_LEN": PF_LINK_ATTITUDE_LEN,
    "INFO_LEN": PF_LINK_INFO_LEN, "ACK_LEN": PF_LINK_ACK_LEN,
    "CAL_FORMAT": PF_LINK_CAL_FORMAT, "CAL_LEN": PF_LINK_CAL_LEN,
    "SLOT_LEN": PF_LINK_SLOT_LEN, "SLOT_COMMIT_OFFSET": PF_LINK_SLOT_COMMIT_OFFSET,
    "SLOT_MAGIC": PF_LINK_SLOT_MAGIC,
}


def crc16(bytes data, int crc=0xFFFF):
    cdef const uint8_t[::1] b = data
    return pf_link_crc16(&b[0] if len(data) else NULL, <uint32_t>len(data), <uint16_t>crc)


def encode(int msg_type, int seq, bytes payload):
    """The frame, or b"" when the payload is too long."""
    cdef uint8_t out[PF_LINK_MAX_FRAME]
    cdef const uint8_t[::1] p = payload
    cdef uint32_t n
    if len(payload) > PF_LINK_MAX_PAYLOAD:
        return b""
    n = pf_link_encode(<uint8_t>msg_type, <uint8_t>seq, &p[0] if len(payload) else NULL,
                       <uint32_t>len(payload), out)
    return bytes(out[:n])


cdef class Receiver:
    """pf_link_rx_t: feed bytes, get the frames (type, seq, payload)."""
    cdef pf_link_rx_t rx

    def __cinit__(self):
        pf_link_rx_init(&self.rx)

    def feed(self, bytes data):
        cdef pf_link_frame_t f
        cdef uint8_t b
        out = []
        for b in data:
            pf_link_rx_push(&self.rx, b)
            while pf_link_rx_next(&self.rx, &f):
                out.append((f.type, f.seq, bytes(f.payload[:f.len])))
        return out

    @property
    def counters(self):
        return {"frames": self.rx.frames, "crc_errors": self.rx.crc_errors,
                "bad_length": self.rx.bad_length, "skipped": self.rx.skipped}


def raw_pack(uint32_t t_us, acc, int temp, gyr, mag, int flags):
    cdef pf_link_raw_t m
    cdef uint8_t out[PF_LINK_RAW_LEN]
    cdef int i
    m.t_us = t_us
    for i in range(3):
        m.acc[i] = <int16_t>acc[i]
        m.gyr[i] = <int16_t>gyr[i]
        m.mag[i] = <int16_t>mag[i]
    m.temp = <int16_t>temp
    m.flags = <uint8_t>flags
    return bytes(out[:pf_link_raw_pack(&m, out)])


def attitude_pack(uint32_t t_us, q, int status, int flags):
    cdef pf_link_attitude_t m
    cdef uint8_t out[PF_LINK_ATTITUDE_LEN]
    m.t_us = t_us
    m.q.w, m.q.x, m.q.y, m.q.z = q[0], q[1], q[2], q[3]
    m.status = <int8_t>status
    m.flags = <uint8_t>flags
    return bytes(out[:pf_link_attitude_pack(&m, out)])


def info_pack(dict d):
    cdef pf_link_info_t m = d
    cdef uint8_t out[PF_LINK_INFO_LEN]
    return bytes(out[:pf_link_info_pack(&m, out)])


cdef pf_calib_affine_t _affine(pair):
    cdef pf_calib_affine_t a
    cdef int i, j
    b, mm = pair
    a.b.x, a.b.y, a.b.z = b[0], b[1], b[2]
    for i in range(3):
        for j in range(3):
            a.m[i][j] = mm[i][j]
    return a


cdef tuple _pair(pf_calib_affine_t a):
    return ((a.b.x, a.b.y, a.b.z), tuple(tuple(a.m[i][j] for j in range(3)) for i in range(3)))


def cal_pack(int gyro_fs, int accel_fs, int mag_chip, int mag_range, gyro, acc, mag):
    """gyro, acc, mag: (b (3,), M (3, 3)) each."""
    cdef pf_link_cal_t c
    cdef uint8_t out[PF_LINK_CAL_LEN]
    c.gyro_fs, c.accel_fs, c.mag_chip, c.mag_range = gyro_fs, accel_fs, mag_chip, mag_range
    c.gyro = _affine(gyro)
    c.acc = _affine(acc)
    c.mag = _affine(mag)
    pf_link_cal_pack(&c, out)
    return bytes(out[:PF_LINK_CAL_LEN])


def cal_unpack(bytes record):
    """(status, dict or None) of pf_link_cal_unpack."""
    cdef pf_link_cal_t c
    cdef const uint8_t[::1] r = record
    cdef pf_status_t st = pf_link_cal_unpack(&r[0], &c)
    if st != PF_OK:
        return st, None
    return st, {"gyro_fs": c.gyro_fs, "accel_fs": c.accel_fs, "mag_chip": c.mag_chip,
                "mag_range": c.mag_range, "gyro": _pair(c.gyro), "acc": _pair(c.acc),
                "mag": _pair(c.mag)}


def slot_encode(bytes record, uint32_t seq):
    cdef uint8_t out[PF_LINK_SLOT_LEN]
    cdef const uint8_t[::1] r = record
    pf_link_slot_encode(&r[0], seq, out)
    return bytes(out[:PF_LINK_SLOT_LEN])


def page_scan(bytes page):
    """(offset of the newest valid slot or -1, its sequence, first free offset or -1)."""
    cdef const uint8_t[::1] p = page
    cdef uint32_t seq = 0
    cdef int32_t free_off = -1
    cdef int32_t off = pf_link_page_scan(&p[0], <uint32_t>len(page), &seq, &free_off)
    return off, seq, free_off
