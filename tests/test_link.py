"""The serial link: the board's C code (csrc/pf_link.c, through pyfusion._link)
against the host's independent Python (pyfusion.link), and both against an
outside CRC (binascii.crc_hqx) and the CRC catalogue's check value.

Exact comparisons throughout: the protocol is bytes."""
import binascii
import random
import struct

import numpy as np
import pytest

from pyfusion import _link, link

C = _link.CONST


def test_constants_agree():
    assert (C["SYNC0"], C["SYNC1"]) == tuple(link.SYNC)
    assert C["MAX_PAYLOAD"] == link.MAX_PAYLOAD and C["OVERHEAD"] == link.OVERHEAD
    assert C["PROTOCOL_VERSION"] == link.PROTOCOL_VERSION
    for name in ("MSG_RAW", "MSG_ATTITUDE", "MSG_INFO", "MSG_CAL", "MSG_ACK", "CMD_STREAM",
                 "CMD_INFO", "CMD_CAL_READ", "CMD_CAL_WRITE", "STREAM_RAW", "STREAM_ATTITUDE"):
        assert C[name] == getattr(link, name), name
    assert C["CAL_LEN"] == link.CAL_LEN and C["CAL_FORMAT"] == link.CAL_FORMAT
    assert C["RAW_LEN"] == 25 and C["ATTITUDE_LEN"] == 22 and C["INFO_LEN"] == 52
    assert {C["MAG_NONE"]: "none", C["MAG_HMC5883L"]: "hmc5883l",
            C["MAG_QMC5883L"]: "qmc5883l"} == link.MAG_CHIPS


def test_crc16_is_ccitt_false():
    assert _link.crc16(b"123456789") == 0x29B1 == link.crc16(b"123456789")  # catalogue check
    rng = random.Random(1)
    for n in (0, 1, 2, 7, 64, 160):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert _link.crc16(data) == binascii.crc_hqx(data, 0xFFFF) == link.crc16(data)


def test_encode_c_equals_python():
    rng = random.Random(2)
    for _ in range(200):
        n = rng.randrange(0, 161)
        p = bytes(rng.randrange(256) for _ in range(n))
        t, s = rng.randrange(256), rng.randrange(256)
        assert _link.encode(t, s, p) == link.encode(t, s, p)
    assert _link.encode(1, 0, bytes(161)) == b""
    with pytest.raises(ValueError):
        link.encode(1, 0, bytes(161))


def _stream(rng, n_frames):
    frames, data = [], bytearray()
    for k in range(n_frames):
        p = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 40)))
        f = (rng.choice((1, 2, 3, 0x81)), k & 0xFF, p)
        frames.append((f, len(data)))
        data += link.encode(*f)
    return frames, data


def test_both_decoders_resynchronise_identically():
    """Damage of every kind the link sees: garbage between frames, flipped
    bytes, frames cut short by the next one, a header with a length beyond
    the maximum. Both receivers return the same frames; every frame whose
    bytes were not touched comes through; nothing damaged does."""
    rng = random.Random(3)
    frames, clean = _stream(rng, 300)
    data = bytearray()
    intact = []
    for (f, _), k in zip(frames, range(len(frames))):
        enc = bytearray(link.encode(*f))
        kind = k % 7
        if kind == 1:
            data += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 9)))  # garbage
        if kind == 2:
            enc[rng.randrange(2, len(enc))] ^= 1 << rng.randrange(8)  # one bit flipped
        elif kind == 3:
            enc = enc[:rng.randrange(1, len(enc))]  # truncated
        elif kind == 4:
            data += bytes((0xA5, 0x5A, 200))  # impossible length
        if kind not in (2, 3):
            intact.append(f)
        data += enc
    py = link.Decoder()
    got_py = [tuple(f) for f in py.feed(bytes(data))]
    c = _link.Receiver()
    got_c = c.feed(bytes(data))
    assert got_c == got_py
    # every intact frame came through (damaged ones may not hide them), and
    # nothing that was damaged did, except by chance a CRC collision (1 in 65536)
    assert set(intact) <= set(got_py)
    assert len(got_py) == len(intact)
    cc = c.counters
    assert cc["frames"] == py.frames == len(intact)
    assert py.crc_errors > 0 and cc["crc_errors"] == py.crc_errors
    assert cc["bad_length"] == py.bad_length >= sum(1 for k in range(300) if k % 7 == 4)
    assert py.lost == sum(1 for k in range(300) if k % 7 in (2, 3))


def test_decoders_byte_at_a_time():
    rng = random.Random(4)
    frames, data = _stream(rng, 50)
    py, c = link.Decoder(), _link.Receiver()
    got_py, got_c = [], []
    for b in data:
        got_py += [tuple(f) for f in py.feed(bytes((b,)))]
        got_c += c.feed(bytes((b,)))
    assert got_py == got_c == [f for f, _ in frames]
    assert py.skipped == 0 and py.lost == 0


def test_messages_c_to_python():
    rng = np.random.default_rng(5)
    for _ in range(100):
        v = rng.integers(-32768, 32768, 10)
        t = int(rng.integers(0, 2 ** 32))
        fl = int(rng.integers(0, 8))
        p = _link.raw_pack(t, v[0:3], int(v[3]), v[4:7], v[7:10], fl)
        r = link.parse_raw(p)
        assert r == link.Raw(t, tuple(v[0:3]), int(v[3]), tuple(v[4:7]), tuple(v[7:10]), fl)
        q = rng.standard_normal(4).astype(np.float32)
        st = int(rng.integers(-128, 128))
        a = link.parse_attitude(_link.attitude_pack(t, [float(x) for x in q], st, fl))
        assert np.array_equal(np.array(a.q, np.float32).view(np.uint32), q.view(np.uint32))
        assert (a.t_us, a.status, a.flags) == (t, st, fl)
    info = dict(fw_major=1, fw_minor=2, fw_patch=3, build=3, who_am_i=0x68, mag_chip=2,
                gyro_fs=1, accel_fs=2, mag_range=0, mag_rate=2, init_status=-2, cal_source=1,
                stream=3, rate_hz=200, cal_seq=7, rx_frames=11, rx_crc_errors=12,
                rx_skipped=13, rx_rejected=14, tx_dropped=15, i2c_errors=16,
                mag_rejected=17, saturated=18)
    d = link.parse_info(_link.info_pack(info))
    assert d.firmware == "1.2.3" and d.fixed and d.robust and d.mag_chip == "qmc5883l"
    assert d.init_status == -2 and d.cal_source == "flash" and d.protocol == 1
    for k in ("who_am_i", "gyro_fs", "accel_fs", "mag_range", "mag_rate", "stream", "rate_hz",
              "cal_seq", "rx_frames", "rx_crc_errors", "rx_skipped", "rx_rejected",
              "tx_dropped", "i2c_errors", "mag_rejected", "saturated"):
        assert getattr(d, k) == info[k], k
    assert d.ranges()["gyro_range_dps"] == 500 and d.ranges()["mag_lsb_per_gauss"] == 12000


def _record(rng):
    def aff():
        b = tuple(float(np.float32(x)) for x in rng.normal(0, 100, 3))
        m = tuple(tuple(float(np.float32(x)) for x in row) for row in rng.normal(0, 1e-3, (3, 3)))
        return b, m
    return link.CalRecord(1, 2, 2, 0, aff(), aff(), aff())


def test_calibration_record_both_ways():
    rng = np.random.default_rng(6)
    for _ in range(50):
        rec = _record(rng)
        py = rec.pack()
        c = _link.cal_pack(rec.gyro_fs, rec.accel_fs, rec.mag_chip, rec.mag_range,
                           rec.gyro, rec.acc, rec.mag)
        assert py == c and len(py) == link.CAL_LEN
        st, d = _link.cal_unpack(py)
        assert st == 0 and (d["gyro"], d["acc"], d["mag"]) == (rec.gyro, rec.acc, rec.mag)
        assert link.CalRecord.unpack(c) == rec


def test_calibration_record_refusals_agree():
    rng = np.random.default_rng(7)
    good = bytearray(_record(rng).pack())
    bad = []
    for pos, val in ((0, 2), (5, 1), (7, 9)):                   # format, reserved bytes
        b = bytearray(good)
        b[pos] = val
        bad.append((bytes(b), _link.STATUS_CODES["E_LINK_FORMAT"]))
    for off, val in ((8, float("nan")), (60, float("inf")), (8, 1e5), (20, 2e6)):
        b = bytearray(good)
        struct.pack_into("<f", b, off, val)
        bad.append((bytes(b), _link.STATUS_CODES["E_LINK_VALUE"]))
    b = bytearray(good)
    b[104 + 12:104 + 48] = bytes(36)                            # M of the magnetometer zero
    bad.append((bytes(b), _link.STATUS_CODES["E_LINK_VALUE"]))
    r = random.Random(8)
    for _ in range(200):                                        # garbage
        g = bytes(r.randrange(256) for _ in range(link.CAL_LEN))
        bad.append((g, None))
    for b, want in bad:
        st, _ = _link.cal_unpack(b)
        if want is not None:
            assert st == want
        py_ok = True
        try:
            link.CalRecord.unpack(b)
        except ValueError:
            py_ok = False
        assert py_ok == (st == 0)
        assert st != 0 or want is None


def _page(size=1024):
    return bytearray(b"\xff" * size)


def test_page_scan_write_then_commit():
    rng = np.random.default_rng(9)
    slot = C["SLOT_LEN"]
    commit = C["SLOT_COMMIT_OFFSET"]
    page = _page()
    assert _link.page_scan(bytes(page)) == (-1, 0, 0)
    recs = [_record(rng).pack() for _ in range(8)]
    # slot 0: committed record 1
    page[0:slot] = _link.slot_encode(recs[0], 1)
    assert _link.page_scan(bytes(page)) == (-1, 0, slot)         # not committed yet: not used
    page[commit:commit + 2] = b"\x00\x00"
    assert _link.page_scan(bytes(page)) == (0, 1, slot)
    # slot 1: torn (power cut half way through the write): skipped, and
    # the next record goes after it
    torn = _link.slot_encode(recs[1], 2)
    page[slot:slot + 60] = torn[:60]
    assert _link.page_scan(bytes(page)) == (0, 1, 2 * slot)
    # slot 2: complete but its commit never written: still record 1
    page[2 * slot:3 * slot] = _link.slot_encode(recs[2], 3)
    assert _link.page_scan(bytes(page)) == (0, 1, 3 * slot)
    # slot 3: committed but a bit flipped in the record: CRC refuses it
    s3 = bytearray(_link.slot_encode(recs[3], 4))
    s3[commit:commit + 2] = b"\x00\x00"
    s3[40] ^= 0x10
    page[3 * slot:4 * slot] = s3
    assert _link.page_scan(bytes(page)) == (0, 1, 4 * slot)
    # slot 4: committed, newer: wins; slot 5 fills the 1 KB page (6 slots)
    for k in (4, 5):
        s = bytearray(_link.slot_encode(recs[k], k + 1))
        s[commit:commit + 2] = b"\x00\x00"
        page[k * slot:(k + 1) * slot] = s
    assert 1024 // slot == 6
    off, seq, free = _link.page_scan(bytes(page))
    assert (off, seq, free) == (5 * slot, 6, -1)                 # full: erase before writing
    assert bytes(page[off + 8:off + 8 + link.CAL_LEN]) == recs[5]


def test_bandwidth_sums_of_docs_protocol():
    """The sums docs/protocol.md states for 200 Hz at 230400 baud."""
    assert link.BAUD == 230400
    assert link.frame_bytes_per_s(200, raw=True) == 6400
    assert link.frame_bytes_per_s(200, raw=False, attitude=True) == 5800
    both = link.frame_bytes_per_s(200, raw=True, attitude=True)
    assert both == 12200 and both * 10 / link.BAUD < 0.55
