"""Writes the seed corpus of tests/fuzz/fuzz_pf.c: one file per edge case.

    .venv/bin/python tests/fuzz/make_corpus.py

The byte format is the harness's (see the comments in fuzz_pf.c): byte 0
picks the target (0 filter, 1 equations, 2 sensors, 3 gyro calibration,
4 field fits, 5 attitude kernels, 6 float against fixed, 7 the robust
counters at their edges, 8 the filter with a period per sample; modulo 9;
250 and up the IMU calibration), then a program. Seeds named ``seed-*`` are
generated here; reproducers of fixed findings are committed as ``finding-*``
and kept.
"""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
CORPUS = os.path.join(HERE, "corpus")

# f32() tags: <96 edge table index, 96..191 int8/16, >=192 raw bits.
EDGE = ["0", "-0", "1", "-1", "2", "0.5", "g", "-g", "0.005", "0.001", "1e-3", "pi", "pi/2",
        "-pi/2", "1.5697963", "1e-5", "1e-7", "1e-20", "1e-30", "1e-38", "1e-45", "FLT_MIN",
        "FLT_EPSILON", "1e3", "1e6", "1e10", "1e19", "3e19", "1e30", "FLT_MAX", "-FLT_MAX", "inf",
        "-inf", "nan", "-nan", "4096", "-4096", "2047", "-2048", "32767", "-32768", "54.2",
        "0.99999994", "1.00000012", "1e-4", "0.0349066", "100", "3600", "4e9", "16777216"]


def e(name):
    """An edge value by name."""
    return bytes([EDGE.index(name)])


def small(v):
    """A value v = k / 16, k in -128..127."""
    k = int(round(v * 16))
    assert -128 <= k <= 127
    return bytes([96, k & 0xFF])


def raw(f):
    """A float by bit pattern."""
    return bytes([192]) + struct.pack(">f", f)


def vec(*xs):
    return b"".join(x if isinstance(x, bytes) else small(x) for x in xs)


G0, A0, M0 = vec(0.0625, -0.125, 0.0625), vec(0.125, 0.25, 7.9375), vec(0, 2.9, -4.5)


def fusion(sel, params=b"", program=b""):
    return bytes([0, sel]) + params + program


def full(g, a, m):
    return bytes([3]) + g + a + m


def hold(n):
    return bytes([5]) + struct.pack(">H", n - 1)


def seeds():
    s = {}
    ok = full(G0, A0, M0)
    # ---- filter: configurations
    s["fusion-default"] = fusion(0, b"", ok + hold(50))
    s["fusion-robust"] = fusion(1, b"", ok + hold(600))
    s["fusion-dt-nan"] = fusion(2, e("nan"), ok)
    s["fusion-dt-zero"] = fusion(2, e("0"), ok)
    s["fusion-dt-negzero"] = fusion(2, e("-0"), ok)
    s["fusion-dt-denormal"] = fusion(2, e("1e-45"), ok + hold(10))
    s["fusion-dt-huge"] = fusion(2, e("FLT_MAX"), ok + hold(10))
    s["fusion-dt-huge-robust"] = fusion(3, e("1e30"), ok + hold(10))
    s["fusion-dt-tiny-robust"] = fusion(3, e("1e-45"), ok + hold(10))
    s["fusion-dt-inf"] = fusion(2, e("inf"), ok)
    s["fusion-alpha-one"] = fusion(4, e("1"), ok + hold(20))
    s["fusion-alpha-above"] = fusion(4, e("1.00000012"), ok)
    s["fusion-alpha-nan"] = fusion(4, e("nan"), ok)
    s["fusion-incl-pi2"] = fusion(8, e("pi/2"), ok)
    s["fusion-incl-near-pi2"] = fusion(8, e("1.5697963"), ok + hold(5))
    s["fusion-incl-inf"] = fusion(8, e("-inf"), ok)
    s["fusion-mode-unknown"] = fusion(16, b"\x07", ok)
    # robust: every field at an edge (mask 0x1fff), zero time constants
    s["fusion-robust-zero-taus"] = fusion(33, b"\x1f\xff" + e("0") * 13, ok)
    s["fusion-robust-tiny-taus"] = fusion(33, b"\x1f\xff" + e("1e-45") * 13, ok + hold(30))
    s["fusion-robust-huge-taus"] = fusion(33, b"\x1f\xff" + e("FLT_MAX") * 13, ok + hold(30))
    s["fusion-robust-nan-field"] = fusion(33, b"\x00\x01" + e("nan"), ok)
    s["fusion-robust-no-reject"] = fusion(33, b"\x00\x14" + e("0") + e("0"), ok + hold(300))
    # ---- filter: bad samples (the bad-input table)
    for name, g, a, m in [
        ("gyr-nan", vec(e("nan"), 0, 0), A0, M0),
        ("gyr-inf", vec(0, e("-inf"), 0), A0, M0),
        ("gyr-huge", vec(e("1e30"), e("1e30"), e("1e30")), A0, M0),
        ("gyr-max", vec(e("FLT_MAX"), e("-FLT_MAX"), e("FLT_MAX")), A0, M0),
        ("acc-nan", G0, vec(e("nan"), 0, 7.5), M0),
        ("acc-zero", G0, vec(0, 0, 0), M0),
        ("acc-tiny", G0, vec(e("1e-30"), 0, 0), M0),
        ("acc-denormal", G0, vec(e("1e-45"), e("1e-45"), e("1e-45")), M0),
        ("acc-overflow-square", G0, vec(e("3e19"), e("3e19"), e("3e19")), M0),
        ("acc-max", G0, vec(e("FLT_MAX"), e("FLT_MAX"), e("FLT_MAX")), M0),
        ("mag-nan", G0, A0, vec(e("nan"), 1, 1)),
        ("mag-zero", G0, A0, vec(0, 0, 0)),
        ("mag-parallel", G0, A0, vec(0.125, 0.25, 7.9375)),
        ("mag-antiparallel", G0, A0, vec(-0.125, -0.25, -7.9375)),
        ("mag-max", G0, A0, vec(e("-FLT_MAX"), e("FLT_MAX"), 0)),
        ("both-nan", G0, vec(e("nan"), e("nan"), e("nan")), vec(e("nan"), e("nan"), e("nan"))),
        ("acc-down", G0, vec(0, 0, -7.9375), M0),
    ]:
        s["fusion-" + name] = fusion(0, b"", full(g, a, m) + ok + full(g, a, m))
        s["fusion-robust-" + name] = fusion(1, b"", ok + hold(400) + full(g, a, m) + hold(3) + ok)
        s["fusion-first-" + name] = fusion(0, b"", full(g, a, m) + b"\x07" + full(g, a, m) + ok)
    # stuck sensor and 6-axis runs, set_quat
    s["fusion-stuck"] = fusion(0, b"", ok + hold(2000) + b"\x07" + hold(100))
    s["fusion-imu-only"] = fusion(0, b"", b"\x07" + ok + hold(40))
    s["fusion-set-quat"] = fusion(0, b"", ok + b"\x06" + vec(0, 0, 0, 0) + b"\x06" +
                                  vec(e("nan"), 1, 0, 0) + b"\x06" + vec(e("1e-30"), 0, 0, 0) +
                                  b"\x06" + vec(e("FLT_MAX"), e("FLT_MAX"), 0, 0) + ok)
    s["fusion-set-quat-valid"] = fusion(0, b"", b"\x06" + vec(0.5, 0.5, 0.5, 0.5) + ok + b"\x06" +
                                        vec(e("1e-20"), e("1e-20"), 0, 0) + ok)
    s["fusion-robust-imu"] = fusion(1, b"", b"\x07" + ok + hold(40) + b"\x07" + ok + b"\x07" +
                                    full(vec(e("nan"), 0, 0), A0, M0) + full(G0, vec(0, 0, 0), M0))
    s["fusion-robust-turning"] = fusion(1, b"", ok + full(vec(0.5, 0.25, 0.5), A0, M0) + hold(1500))
    for name, g, a, m in [("mag-parallel", G0, A0, vec(0.125, 0.25, 7.9375)),
                          ("mag-zero", G0, A0, vec(0, 0, 0)), ("acc-down", G0, vec(0, 0, -7.9375), M0),
                          ("mag-south", G0, A0, vec(0, -2.9, -4.5))]:
        s["fusion-robust-first-" + name] = fusion(1, b"", full(g, a, m) + hold(3) + ok + hold(3))
    poses = [(0, 100, 0, 0), (0, 0, 100, 0), (0, 0, 0, 100), (0, 70, 70, 0), (0, 0, 70, -70),
             (10, -90, 30, 20), (-50, 20, -80, 40), (1, 1, 1, 120)]
    s["fusion-poses"] = fusion(0, b"", b"".join(bytes([4, 1, w & 255, x & 255, y & 255, z & 255, 0, 0, 0]) +
                                                hold(20) for w, x, y, z in poses))
    s["fusion-poses-robust"] = fusion(1, b"", b"".join(bytes([4, 1, w & 255, x & 255, y & 255, z & 255, 0, 0, 0]) +
                                                       hold(300) for w, x, y, z in poses))
    s["eq-heading-wrap"] = bytes([1, 5]) + raw(0.70710677) + small(0) + small(0) + raw(0.70710677) + \
        bytes([5]) + raw(0.64278764) + small(0) + small(0) + raw(0.76604444) + bytes([5]) + \
        raw(0.70710683) + small(0) + small(0) + raw(0.70710671) + bytes([5]) + \
        raw(-0.70710677) + small(0) + small(0) + raw(0.70710677)
    s["eq-accmag-poses"] = b"".join(bytes([1, 2]) + vec(*a) + vec(*m) + e("1") for a, m in [
        ((0, 0, -7.5), (0, 2.9, 4.5)), ((7.5, 0, 0), (0, 2.9, 4.5)), ((0, -7.5, 0), (4.5, 0, 2.9)),
        ((0, 7.5, 0), (-4.5, 0, -2.9)), ((-7.5, 0, 0), (2.9, 4.5, 0)), ((0, 0, 7.5), (0, -2.9, -4.5))])
    s["fusion-spin"] = fusion(0, b"", full(vec(7.9, -7.9, 7.9), A0, M0) + hold(500))
    s["fusion-wild-dt"] = fusion(2, e("1e3"), full(vec(7.9, 3, -2), A0, M0) + hold(100))
    # plausible poses (op 4)
    s["fusion-plausible"] = fusion(0, b"", bytes([4, 1, 10, 20, 30, 40, 1, 2, 3]) * 8 + hold(64))
    s["fusion-plausible-robust"] = fusion(1, b"", bytes([4, 1, 100, 0, 0, 0, 0, 0, 0]) + hold(700) +
                                          bytes([4, 8, 1, 2, 3, 60]) + hold(500) +
                                          bytes([4, 4, 2, 3, 4]) + small(7) + small(-7) + small(7) +
                                          hold(1500))
    # ---- equations
    s["eq-gyro-step"] = bytes([1, 0]) + vec(1, 0, 0, 0) + vec(e("1e30"), 0, 0) + e("0.005") + \
        bytes([0]) + vec(1, 0, 0, 0) + vec(e("FLT_MAX"), e("FLT_MAX"), e("FLT_MAX")) + e("FLT_MAX") + \
        bytes([0]) + vec(1, 0, 0, 0) + vec(3, 4, 0) + e("1")
    s["eq-ref"] = bytes([1, 1]) + e("0") + e("1") + bytes([1]) + e("1") + e("0") + bytes([1]) + \
        e("-1") + e("1e-3")
    s["eq-accmag"] = bytes([1, 2]) + A0 + M0 + e("1") + bytes([2]) + A0 + vec(0.25, 0.5, 7) + e("0") + \
        bytes([2]) + vec(e("1e-45"), 0, 0) + vec(0, e("1e-45"), 0) + e("nan")
    s["eq-tilt"] = bytes([1, 3]) + vec(0, 0, -1) + bytes([3]) + vec(0, 0, 0) + bytes([3]) + \
        vec(e("-FLT_MAX"), 0, e("1e-45"))
    s["eq-interp"] = bytes([1, 4]) + vec(1, 0, 0, 0) + vec(-1, 0, 0, 0) + e("0.5") + bytes([4]) + \
        vec(1, 0, 0, 0) + vec(0, 1, 0, 0) + e("1") + bytes([4]) + vec(1, 0, 0, 0) + \
        vec(e("nan"), 0, 0, 0) + e("0.5")
    s["eq-euler"] = bytes([1, 5]) + vec(0.5, 0.5, 0.5, 0.5) + bytes([5]) + \
        raw(0.70710677) + small(0) + raw(0.70710677) + small(0) + bytes([5]) + vec(0, 0, 0, 0) + \
        bytes([5]) + vec(e("nan"), 0, 0, 0) + bytes([5]) + vec(e("FLT_MAX"), e("FLT_MAX"), 0, 0)
    s["eq-atan2-rsqrt"] = bytes([1, 6]) + e("0") + e("-0") + bytes([6]) + e("-0") + e("-1") + \
        bytes([6]) + e("1e-45") + e("FLT_MAX") + bytes([6]) + e("inf") + e("inf") + bytes([6]) + \
        e("1") + e("FLT_MIN") + bytes([6]) + raw(1.0) + raw(3.9999998)
    # ---- attitude kernels: v (3), q (4), hx hy, flags byte, repeated
    s["att-unit-edges"] = bytes([5]) + b"".join(
        vec(*v) + vec(1, 0, 0, 0) + e("0") + e("1") + bytes([0])
        for v in ((0, 0, 1), (0, 0, -1), (e("1e-20"), 0, 0), (e("1e19"), 0, 0), (e("nan"), 0, 0),
                  (e("1e-45"), e("1e-45"), 0), (e("FLT_MAX"), 0, 0), (0.25, -0.5, e("1e-20"))))
    s["att-quat-heading"] = bytes([5]) + b"".join(
        vec(0, 0, 1) + vec(*q) + h + bytes([f])
        for q, h, f in (((0, 0, 0, 0), e("0") + e("0"), 4), ((e("nan"), 0, 0, 0), e("1") + e("-1"), 7),
                        ((raw(1e-15), 0, 0, 0), raw(1e-15) + e("0"), 0),
                        ((e("1e19"), e("1e19"), 0, 0), e("FLT_MAX") + e("1"), 1),
                        ((0.5, 0.5, 0.5, 0.5), e("-1") + e("0"), 8),
                        ((1, 0, 0, 0), e("0") + e("-1"), 3)))
    # ---- sensors: (cfg, gain, who_am_i, id[3]) then bursts
    mpu_rest = struct.pack(">7h", 0, 0, 16384, 0, 0, 0, 0)
    mpu_rail = struct.pack(">7h", -32768, 32767, 32767, 32767, -32768, 32767, 0)
    hmc_ok = struct.pack(">3h", 100, -400, 200)
    hmc_ovf = struct.pack(">3h", -4096, 0, 0)
    hmc_rng = struct.pack(">3h", 2048, 0, -2049)
    hdr = bytes([2, 0x00, 1, 0x68]) + b"H43"
    s["sensors-rest"] = hdr + (bytes([2]) + mpu_rest + hmc_ok) * 4
    s["sensors-rail"] = hdr + bytes([2]) + mpu_rail + hmc_ok + bytes([0]) + mpu_rail
    s["sensors-hmc-overflow"] = hdr + bytes([2]) + mpu_rest + hmc_ovf + bytes([6]) + mpu_rest + hmc_rng
    s["sensors-bad-settings"] = bytes([2, 0x3F, 0x0F, 0x00]) + b"H44" + bytes([3]) + mpu_rest + \
        b"\x05\x80" + hmc_ok
    s["sensors-robust-zero"] = bytes([2, 0x40 | 0x1B, 7, 0x69]) + b"\0\0\0" + \
        (bytes([2]) + b"\0" * 14 + b"\0" * 6) * 3
    s["sensors-glitch"] = hdr + bytes([3]) + mpu_rest + b"\x04\xff" + hmc_ok
    # ---- gyro calibration
    s["gyro-rest"] = bytes([3, 0, 1]) + struct.pack(">3h", 10, -20, 30) + bytes([4 | 8]) + \
        struct.pack(">H", 150)
    s["gyro-saturated"] = bytes([3, 0, 1]) + struct.pack(">3h", 32767, 0, 0) + bytes([1 | 4 | 8]) + \
        struct.pack(">3h", 1, 2, 3) + struct.pack(">H", 300)
    s["gyro-full"] = bytes([3, 0, 4 | 8]) + struct.pack(">H", 40000) + bytes([8])
    s["gyro-bad-params"] = bytes([3, 7, 9]) + e("nan") + struct.pack(">I", 1) + bytes([9]) + \
        struct.pack(">3h", 1, 1, 1)
    s["gyro-min-two"] = bytes([3, 4]) + struct.pack(">I", 2) + bytes([1]) + \
        struct.pack(">3h", -32767, 32766, 0) + bytes([1 | 8]) + struct.pack(">3h", 32766, -32767, 0)
    s["gyro-motion"] = bytes([3, 0]) + (bytes([2 | 4]) + b"\x00\x40" + struct.pack(">H", 100)) * 3 + \
        bytes([8])
    # ---- field fits: op & 3: 0 raw sample, 1/2 sphere points (x1 / x1000), 3 solve params;
    # op & 4 cap; op & 0x80 solve
    s["fit-sphere"] = bytes([4, 0]) + bytes([1, 255]) + bytes([0x81, 0])
    s["fit-ellipsoid-offset"] = bytes([4, 8]) + vec(0.5, -1, 2) + bytes([20, 0xF0, 7]) + \
        bytes([2, 200]) + bytes([0x82, 0])
    s["fit-cap"] = bytes([4, 0]) + bytes([5, 255]) + bytes([0x85, 100])
    s["fit-few"] = bytes([4, 0]) + bytes([1, 5]) + bytes([0x80]) + vec(0.5, 0.5, 0.5)
    s["fit-identical"] = bytes([4, 2]) + e("1") + bytes([0x80 | 0]) + vec(1, 0, 0) + \
        (bytes([0]) + vec(1, 0, 0)) * 200 + bytes([0x80]) + vec(1, 0, 0)
    s["fit-nonfinite"] = bytes([4, 4]) + e("-4096") + bytes([0]) + vec(e("nan"), 0, 0) + \
        bytes([0]) + vec(e("-4096"), 1, 1) + bytes([0]) + vec(e("inf"), 0, 0) + bytes([1, 200]) + \
        bytes([0x80]) + vec(0, 0, 0)
    s["fit-bad-prior"] = bytes([4, 3]) + vec(e("nan"), 0, 0) + e("-1") + bytes([1, 200, 0x80]) + \
        vec(1, 1, 1)
    s["fit-solve-params"] = bytes([4, 0, 1, 255, 3, 31]) + e("0") + b"\x00\x00" + e("nan") + e("1") + \
        b"\xff" + bytes([0x81, 0]) + bytes([3, 31]) + e("FLT_MAX") + b"\xff\xff" + e("1") + \
        e("FLT_MAX") + b"\x00" + bytes([0x80]) + vec(0, 0, 0)
    s["fit-huge-values"] = bytes([4, 0]) + (bytes([0]) + vec(e("1e30"), e("-FLT_MAX"), e("1e19"))) * 3 + \
        bytes([0]) + vec(e("FLT_MAX"), 0, 0) + bytes([1, 255, 0x80]) + vec(0, 0, 0)
    s["fit-radius-tiny"] = bytes([4, 2]) + e("1e-45") + bytes([1, 255, 0x81, 0])
    # target 6: float against fixed from the same state, plausible inputs
    # (op: bit 0 a 6-axis step, bit 1 a gyro perturbation, high nibble repeats
    # in the robust mode; then a plausible() sample)
    pose = bytes([1, 10, 20, 30, 40])
    s["diff-robust"] = bytes([6, 1, 0, 0]) + (
        bytes([0x30]) + pose + bytes([5, 253, 2]) + bytes([0x31, 0, 5, 5, 5]) +
        bytes([0x12, 2, 9, 9, 9]) + small(0.5) + small(-0.5) + small(1.0) + bytes([40, 30, 20]) +
        bytes([0xF0, 8, 1, 2, 3, 60]) + bytes([0x20, 4, 0, 0, 0]) + vec(2.0, -1.0, 0.5)) * 6
    s["diff-robust-tuned"] = bytes([6, 1, 31, 10, 12, 8, 3, 20, 2]) + (
        bytes([0x50]) + pose + bytes([1, 1, 1]) + bytes([0x51, 0, 100, 0, 0]) +
        bytes([0x70, 1, 127, 0, 0, 0, 0, 0, 0]) + bytes([0x70, 1, 0, 127, 0, 0, 0, 0, 0])) * 8
    s["diff-paper"] = bytes([6, 0, 0, 0, 3]) + (
        bytes([0x00]) + pose + bytes([5, 253, 2]) + bytes([0x01, 0, 5, 5, 5]) +
        bytes([0x02, 2, 9, 9, 9]) + small(0.5) + small(-0.5) + small(1.0) + bytes([40, 30, 20])) * 20
    # a pose turned upside down under a filter that has not followed: the
    # 6-axis step's ill-conditioned geometry
    s["diff-paper-upside-down"] = bytes([6, 0, 1, 0, 97]) + (
        bytes([0x00]) + pose + bytes([0, 0, 0]) + bytes([0x01, 1, 0, 127, 0, 1, 0, 0, 0]) +
        bytes([0x01, 0, 0, 0, 0]) * 5 + bytes([0x00, 1, 0, 126, 3, 1, 0, 0, 0])) * 10
    # target 7: counters and their limits at the edges of uint16_t, then long
    # runs (op: bit 0 6-axis, bit 1 turning, bit 2 |a| set aside, bit 3 a
    # magnet; a repeat byte of up to 2041 samples; a plausible() sample)
    still = bytes([0, 0, 0, 0])
    rest, turning, aside, magnet = (bytes([op, 255]) + still for op in (0x00, 0x02, 0x04, 0x08))
    mixed = bytes([0x0A, 255]) + still + bytes([0x01, 255]) + still + bytes([0x09, 40]) + still
    for name, limits, states, prog in (
            # limits 65535 and counters at 65534, each driven past it first
            ("max-rest", [131] * 5, [2] * 5, rest + turning + aside + magnet + mixed),
            ("max-aside", [131] * 5, [2] * 5, aside + rest + magnet + mixed),
            ("max-magnet", [131] * 5, [2] * 5, magnet + turning + rest + mixed),
            ("max-turning", [131] * 5, [2] * 5, turning + magnet + mixed),
            # limits 65534 with counters at them; init's limits; limits 0
            ("near-max", [130] * 5, [3] * 5, rest + aside + magnet + turning + mixed),
            ("given", [0] * 5, [3] * 5, rest + aside + magnet + turning + mixed),
            ("zero", [132] * 5, [0] * 5, rest + aside + magnet + turning + mixed)):
        s["counters-" + name] = (bytes([7, 0]) + still + bytes(limits) + bytes([1]) + bytes(states) +
                                 bytes([255, 3]) + prog)
    # ---- a period per sample (target 8): op & 7: 0/1/2 g/a/m, 3 any period, 4 jittered
    # 5 ms, else a plausible pose; op & 8 a 9-axis step
    pose = bytes([13, 1, 10, 20, 30, 40, 1, 2, 3])
    jitter = b"".join(bytes([12, k & 255]) + pose for k in (0, 40, -40, 120, -100, 7))
    bad = b"".join(bytes([11]) + e(v) + pose for v in ("0", "-0", "-1", "nan", "inf", "-inf",
                                                       "1e-45", "1e-38", "FLT_MAX", "1e-5", "1e3",
                                                       "0.005"))
    for sel, name in ((0, "paper"), (1, "robust")):
        s[f"dt-jitter-{name}"] = bytes([8, sel]) + pose + jitter * 20
        s[f"dt-bad-{name}"] = bytes([8, sel]) + pose * 4 + bad + jitter
        s[f"dt-imu-{name}"] = bytes([8, sel]) + bytes([5, 1, 0, 0, 0, 100]) + \
            b"".join(bytes([4, k & 255, 5, 0]) for k in range(-120, 120, 9))
    return s


def findings():
    """Reproducers of the bugs fuzzing found (fixed; see the commit log)."""
    ok = full(G0, A0, M0)
    return {
        # paper gyro_step: rate x huge dt overflowed h; the axis came out NaN
        "gyro-step-overflow": fusion(2, e("FLT_MAX"), ok + full(vec(7.9, 0.5, -3), A0, M0)),
        "gyro-step-overflow-eq": bytes([1, 0]) + vec(1, 0, 0, 0) + vec(7.9, 0.5, -3) + e("FLT_MAX"),
        # robust: a 1e30 rad/s sample overflowed q, which normalised to zero
        "robust-gyr-huge": fusion(1, b"", ok + hold(3) + full(vec(e("1e30"), 0, 0), A0, M0) + ok),
        # robust: a huge dt, same overflow
        "robust-dt-huge": fusion(3, e("1e30"), ok + hold(3)),
        # robust: denormal time constants give infinite gains, then a NaN attitude
        "robust-tiny-taus": fusion(33, b"\x1f\xff" + e("1e-45") * 13, ok + hold(30)),
        # paper: a denormal / tiny alpha, which must not scale the first q_am to
        # zero (NaN after normalising)
        "alpha-tiny": fusion(4, e("1e-30"), ok + hold(3)),
        "alpha-denormal": fusion(6, e("1") + e("1e-45"), full(vec(7.9, 7.9, 7.9), A0, M0) + ok),
        # robust: bias_clip -0 (must clip) and a denormal tau_bias_rest (must not
        # give a non-finite coefficient, a NaN bias)
        "robust-bias-clip-negzero": bytes.fromhex(
            "00211fff14141414141414141414141401" "0060f00000535f0500140360016" "0fe6001600203600160fe600160"
            "0203600160fe602160026004607f6000602" "92e60b800" "00562cf8f0ba8005018f03600160fe1c0160026004607f6000"
            "6000" "60f7f7f7f7f7f7f7f7f7"),
        # robust: with a denormal dt the supervisor's tick is 0 s, and the
        # heading gain after the fast start, 1 / t, was infinite (a NaN
        # correction); the |a| deviation's low-pass gain beyond 1 diverged
        "robust-dt-denormal-heading-gain": bytes.fromhex(
            "002b1403606001c6200260c6602b7f6000602e6002600009"),
        # robust: the field's age learned from a rate whose square is not a
        # float (a NaN mean square)
        "robust-delay-huge-rate": bytes.fromhex("000314036060fe600160fe600160026004607f6000602e60b8050009"),
        # robust: |a|^2 / g^2 beyond the float range, an infinite |a|
        # deviation low-passed
        "robust-acc-dev-overflow": bytes.fromhex(
            "600909090909090909090909090909090909090909090909090909090909090909090909090909090909"
            "090909090909090909090909090909090909090909090909090909090909090909090909090909090909"
            "09090909090909607e603060e06002ffff549c540000353535353535353535350e020000000000003535"
            "353535353535350100016003fe5f0160026004607f60000000000000000002600160fe6001600260602e"
            "65007f600460b8050002"),
        # robust: the gyro model in motion from a rate whose square is beyond
        # the float range (an infinite mean square)
        "robust-motion-huge-rate": bytes.fromhex(
            "002d010360013b62fe605900016060011b1b1b600098602e5a87020032600000b8600501000056463417"
            "991c606000602e60b8"),
        # the harness's own check, once too strict: applying a fit to a 1e30 sample
        # may overflow; the invariant is finite parameters
        "harness-apply-huge-sample": bytes.fromhex("0400001c1e1a9c0000001d1d600000000160ff00801a1c1e1a60006000"),
    }


def main():
    os.makedirs(CORPUS, exist_ok=True)
    for name in os.listdir(CORPUS):
        if name.startswith(("seed-", "finding-")):
            os.remove(os.path.join(CORPUS, name))
    for prefix, table in (("seed-", seeds()), ("finding-", findings())):
        for name, data in sorted(table.items()):
            with open(os.path.join(CORPUS, prefix + name), "wb") as fh:
                fh.write(data)
    print(f"{len(seeds())} seeds, {len(findings())} findings in {CORPUS}")


if __name__ == "__main__":
    main()
