"""One CSV layer for fuse and calibrate (pyfusion.csvlog, pyx/_csv.pyx):
every number read and written exactly as Python's float() and %-formatting
would; the header found whatever its case, byte-order mark or delimiter,
or through --columns; every error naming its line; bad time stamps refused
unless --rate; empty magnetometer cells as 'no new sample' in both
commands; long logs fused in chunks, bit for bit as in one piece."""
import io
import json
import math
import os
import random
import struct
import subprocess
import sys

import numpy as np
import pytest

from pyfusion import _csv, cli_calibrate, cli_fuse, csvlog, devlog, sim
from pyfusion.fusion import Fusion

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# ---- the number conversions -------------------------------------------------------------

def _tokens(n, seed):
    rng = random.Random(seed)
    for _ in range(n):
        k = rng.random()
        if k < 0.3:
            yield "%.*f" % (rng.randint(0, 9), rng.uniform(-1000, 1000))
        elif k < 0.5:
            yield repr(rng.uniform(-1e5, 1e5))
        elif k < 0.7:
            yield "%.*e" % (rng.randint(0, 20), 10 ** rng.uniform(-40, 40) * rng.choice([-1, 1]))
        elif k < 0.8:
            yield str(rng.randint(-10 ** 18, 10 ** 18))
        elif k < 0.9:
            yield repr(struct.unpack("f", struct.pack("I", rng.getrandbits(32)))[0])
        else:
            yield rng.choice(["nan", "-inf", "inf", "1e400", "-0", "0.000", "00012.5000", "1E5",
                              "-.5", "5.", "1e-400", "4.9406564584124654e-324", " 7 ",
                              "0.1234567890123456789", "9007199254740993", "2.5e-22"])


def test_reader_converts_as_float_does():
    """Clinger's fast path and Python's conversion for the rest: the same
    double as float(), bit for bit (NaN as NaN), on 100,000 tokens of every
    shape; what float() refuses is refused."""
    for s in _tokens(100_000, 1):
        v, w = _csv.to_double(s.encode()), float(s)
        assert (math.isnan(v) and math.isnan(w)) or struct.pack("d", v) == struct.pack("d", w), s
    for s in ["abc", "1e", "1.2.3", "--1", "1,5", "0x10", "1e+", "+", "."]:
        assert _csv.to_double(s.encode()) is None, s
    assert math.isnan(_csv.to_double(b"")) and math.isnan(_csv.to_double(b"  "))


def _shaped_tokens(seed):
    """Numbers of every digit count before and after the point (0 to 10:
    below, at and past the eight bytes the reader scans at once), signed
    or not, with or without an exponent."""
    rng = random.Random(seed)
    digits = lambda n: "".join(rng.choice("0123456789") for _ in range(n))  # noqa: E731
    for la in range(11):
        for lb in range(-1, 11):  # -1: no point
            if la == 0 and lb <= 0:
                continue
            for _ in range(4):
                tok = (rng.choice(["", "-", "+"]) + digits(la) + ("" if lb < 0 else "." + digits(lb))
                       + rng.choice(["", "", "", "e5", "E-3", "e+22", "e-30"]))
                yield rng.choice(["", " "]) + tok + rng.choice(["", "", "\t"])


def test_reader_scans_fields_as_float_does(tmp_path):
    """The reader's own scan (eight bytes at a time, then byte by byte near
    the end of the input), on fields of every shape between others, at the
    end of a line and of the file without its newline: the same double as
    float(), bit for bit; an empty field is NaN."""
    rng = random.Random(4)
    toks = list(_shaped_tokens(3)) + list(_tokens(20_000, 5)) + ["", " "]
    rng.shuffle(toks)
    last = ["", "7", "0.25", "-12.5e3", "123456789012"]
    # an unread first column (not converted: any text), b, c
    lines = [f"{rng.choice(['x', '', 'abc'])},{tk},{rng.choice(last)}" for tk in toks]
    p = tmp_path / "tok.csv"
    p.write_text("junk,b,c\n" + "\n".join(lines) + "\n")
    got = csvlog.CsvLog(str(p)).read(["b", "c"])
    for tk, line, v, c in zip(toks, lines, got["b"], got["c"]):
        w = float(tk) if tk.strip() else math.nan
        assert struct.pack("d", v) == struct.pack("d", w) or (math.isnan(v) and math.isnan(w)), tk
        cs = line.rsplit(",", 1)[1]
        assert struct.pack("d", c) == struct.pack("d", float(cs) if cs else math.nan), line
    # the last field of the file, without a newline
    for tk in ("1.5", "0.990838", "-0.0193", "12345678.5", "7", "3e2"):
        log = csvlog.CsvLog.from_text(f"b\n{tk}")
        assert log.read(["b"])["b"][0] == float(tk), tk
    assert math.isnan(csvlog.CsvLog.from_text("b,c\n,1").read(["b"])["b"][0])
    for bad in ("-", "+", ".", "-.", "1.2.3", "1-2", "0x10"):
        with pytest.raises(csvlog.CsvError, match="not a number"):
            csvlog.CsvLog.from_text(f"b,c\n{bad},1\n").read(["b"])


@pytest.mark.parametrize("fmt", ["%.9g", "%.5f", "%.6f", "%.8f", "%.6g", "%.0f", "%.1g",
                                 "%.15g", "%d"])
def test_writer_prints_as_percent_formatting_does(fmt):
    rng = random.Random(2)
    vals = [float(np.float32(rng.uniform(-1, 1) * 10 ** rng.uniform(-12, 1))) for _ in range(30000)]
    vals += [rng.uniform(-400, 400) for _ in range(30000)]
    vals += [0.0, -0.0, 1e-5, 1e-4, 123456789.0, 1234567890.0, 9.9999999996, 0.5, 1.5, 2.5, -2.5,
             1e300, 5e-324, 0.125, 0.0001, 99999.999995, 1e22, 1e-22, 3.4e38, 0.999999999]
    if fmt == "%d":
        vals = [float(rng.randint(-10 ** 15, 10 ** 15)) for _ in range(10000)] + [0.0, -7.0]
    else:
        vals += [math.nan, math.inf, -math.inf]
    out = csvlog.format_rows([np.array(vals)], [fmt]).decode().splitlines()
    want = [(fmt % v) if fmt != "%d" else "%d" % int(v) for v in vals]
    bad = [(o, w) for o, w in zip(out, want) if o != w]
    assert not bad and len(out) == len(vals), bad[:5]


EDGE = [0.0, -0.0, math.nan, -math.nan, math.inf, -math.inf, 5e-324, -5e-324, 2.2250738585072014e-308,
        1.7976931348623157e308, -1.7976931348623157e308, 1e-300, 1e15, -1e15, 999999999999999.9,
        1e22, 1e23, 4503599627370495.5, 4503599627370496.0, 9007199254740993.0, 0.1, 0.5, 1.5,
        2.5, 0.125, 1e-5, 9.5e-5, 0.00010000000000000001, 123456789.0, 1234567890.0,
        99999.999995, 0.999999999, 0.9999999995, 1.0000000005, 359.999995, -359.999995,
        3.4028234663852886e38, 1.401298464324817e-45, 1.1754943508222875e-38]


def _typed_columns(rng):
    """One set of values as the column types the writer reads directly:
    float64 (contiguous and strided), float32, and integers."""
    f64 = np.array(EDGE + [rng.uniform(-1, 1) * 10 ** rng.uniform(-12, 16) for _ in range(20000)])
    with np.errstate(over="ignore"):  # doubles beyond float32 become inf
        f32 = np.concatenate([np.float32(EDGE), np.float32(f64[len(EDGE):] / 7)])
    wide = np.empty((f64.size, 3))
    wide[:, 1] = f64
    ints = {t: np.array([0, 1, np.iinfo(t).min, np.iinfo(t).max]
                        + [rng.randint(np.iinfo(t).min, np.iinfo(t).max) for _ in range(2000)],
                        dtype=t) for t in (np.int8, np.int16, np.int32, np.int64, np.uint8)}
    return f64, f32, wide[:, 1], ints


@pytest.mark.parametrize("fmt", ["%.9g", "%.5f", "%.6f", "%.1f", "%.0f", "%.15g", "%.1g", "%.3g",
                                 "%d"])
def test_writer_reads_typed_and_strided_columns(fmt):
    """float32 columns print as their float64 values, strided columns as
    contiguous ones, integer columns with '%d' as the integers (int64's
    extremes included) and with the float formats as their float64 values:
    every text as Python's own %-formatting, NaN, infinities, -0.0,
    subnormals, the largest doubles and values next to rounding ties
    included."""
    rng = random.Random(9)
    f64, f32, strided, ints = _typed_columns(rng)

    def want(v):
        if fmt == "%d":
            return "%d" % int(v) if math.isfinite(v) else "%.0f" % v
        return fmt % v

    for col in (f64, f32, strided):
        out = csvlog.format_rows([col], [fmt]).decode().splitlines()
        bad = [(o, want(float(v))) for o, v in zip(out, col) if o != want(float(v))]
        assert len(out) == len(col) and not bad, (col.dtype, bad[:5])
    for t, col in ints.items():
        out = csvlog.format_rows([col], [fmt]).decode().splitlines()
        exp = ["%d" % int(v) for v in col] if fmt == "%d" else [fmt % float(v) for v in col]
        assert out == exp, t


def test_writer_scales_as_np_degrees():
    """A column with a scale of 180 / pi prints what np.degrees of its
    float64 values prints, bit for bit (float32 radians, as the Euler
    angles come): the scaling is the same one multiplication."""
    rng = np.random.default_rng(3)
    rad = np.concatenate([rng.uniform(-np.pi, np.pi, 50000), rng.uniform(0, 2 * np.pi, 50000),
                          [0.0, -0.0, np.pi, -np.pi, 2 * np.pi, 1e-30, np.nan]]).astype(np.float32)
    deg = np.degrees(rad.astype(np.float64))
    for fmt in ("%.5f", "%.9g"):
        got = csvlog.format_rows([rad], [fmt], [180.0 / math.pi]).decode().splitlines()
        assert got == [fmt % v for v in deg], fmt
    two = csvlog.format_rows([rad, rad], ["%.5f", "%.5f"], [None, 180.0 / math.pi])
    assert two.decode().splitlines() == [f"{a:.5f},{b:.5f}" for a, b in zip(rad.astype(float), deg)]


def test_fuse_output_is_the_api_printed_by_python(tmp_path):
    """Each cell of fuse's output is Python's %-formatting of what the API
    gives (t, update_batch's q, quat_to_euler and heading in degrees, the
    status), and the quaternion's 9 significant digits read back to the
    float32 values exactly."""
    from pyfusion import heading, quat_to_euler

    n = 5000
    rng = np.random.default_rng(8)
    t = np.arange(n) / 200.0
    gyr = rng.normal(0, 1.5, (n, 3))  # tumbling: every angle and sign
    acc = rng.normal(0, 3, (n, 3)) + [0, 0, 9.8]
    mag = rng.normal(0, 5, (n, 3)) + [0, 20, -30]
    q, st = Fusion(0.005).update_batch(gyr, acc, mag)
    text = cli_fuse._rows(t, q, st).decode().splitlines()
    e = quat_to_euler(q, degrees=True)
    h = heading(q, degrees=True)
    cols = [t, *q.T, *e.T, h, st]
    for i in range(n):
        want = ",".join(f % (int(c[i]) if f == "%d" else float(c[i]))
                        for f, c in zip(cli_fuse.OUT_FORMATS, cols))
        assert text[i] == want, i
    back = np.array([[float(x) for x in r.split(",")[1:5]] for r in text]).astype(np.float32)
    assert np.array_equal(back, q.astype(np.float32))
    # --details: the flags (bool) and the float64 bias and linear acceleration after them
    q, st, d = Fusion(0.005).update_batch(gyr, acc, mag, details=True)
    text = cli_fuse._rows(t, q, st, d).decode().splitlines()
    cols = [d.rest, d.acc_disturbed, d.mag_disturbed, d.gyr_saturated, *d.bias.T, *d.lin_acc.T]
    for i in range(0, n, 7):
        want = ",".join(f % (int(c[i]) if f == "%d" else float(c[i]))
                        for f, c in zip(cli_fuse.DETAIL_FORMATS, cols))
        assert text[i].split(",", 10)[10] == want, i


# ---- the header ---------------------------------------------------------------------------

ROWS = [[0.005 * i, 0.01, -0.02, 0.03, 0.1, 0.2, 9.8, 20.0, 5.0, -40.0] for i in range(300)]
NAMES = ["t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz"]


def _text(names=NAMES, rows=ROWS, delim=",", bom=False, comments=("# a log",)):
    lines = list(comments) + [delim.join(names)] + [
        delim.join("" if v is None else repr(v) for v in r) for r in rows]
    return ("\ufeff" if bom else "") + "\n".join(lines) + "\n"


def _fuse_text(tmp_path, text, *args, name="log.csv"):
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    out = tmp_path / "out.csv"
    res = subprocess.run([sys.executable, "-m", "pyfusion", "fuse", str(p), "-o", str(out), *args],
                         capture_output=True, text=True, cwd=str(tmp_path))
    return res, (out.read_text() if out.exists() and res.returncode == 0 else None)


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    d = tmp_path_factory.mktemp("plain")
    res, out = _fuse_text(d, _text())
    assert res.returncode == 0, res.stderr
    return out


@pytest.mark.parametrize("variant", ["bom", "semicolon", "tab", "pipe", "case", "quoted",
                                     "crlf", "columns", "reordered"])
def test_header_variants_read_the_same(tmp_path, plain, variant):
    """A UTF-8 byte-order mark, ; tab | delimiters, names in any case or in
    quotes, CRLF lines, other names through --columns, other column orders:
    the same output as the plain log."""
    args = []
    if variant == "bom":
        text = _text(bom=True)
    elif variant in ("semicolon", "tab", "pipe"):
        text = _text(delim={"semicolon": ";", "tab": "\t", "pipe": "|"}[variant])
    elif variant == "case":
        text = _text(names=["T", "GX", "Gy", "gZ", "AX", "aY", "Az", "MX", "My", "mZ"])
    elif variant == "quoted":
        text = _text(names=['"%s"' % n for n in NAMES])
    elif variant == "crlf":
        text = _text().replace("\n", "\r\n")
    elif variant == "columns":
        names = ["Time", "GyroX", "GyroY", "GyroZ", "AccX", "AccY", "AccZ", "MagX", "MagY", "MagZ"]
        text = _text(names=names)
        args = ["--columns", ",".join(f"{k}={v}" for k, v in zip(NAMES, names))]
    else:
        perm = [9, 0, 4, 5, 6, 1, 2, 3, 7, 8]
        text = _text(names=[NAMES[i] for i in perm], rows=[[r[i] for i in perm] for r in ROWS])
    res, out = _fuse_text(tmp_path, text, *args)
    assert res.returncode == 0, res.stderr
    assert out == plain


def test_duplicated_columns(tmp_path):
    names = NAMES[:] + ["GX"]
    rows = [r + [7.0] for r in ROWS]
    res, _ = _fuse_text(tmp_path, _text(names=names, rows=rows))
    assert res.returncode == 2
    assert "columns 2 ('gx') and 11 ('GX') are both 'gx'" in res.stderr and "line 2" in res.stderr
    # the same name twice among the ignored columns does no harm
    res, _ = _fuse_text(tmp_path, _text(names=NAMES + ["x", "x"], rows=[r + [1, 2] for r in ROWS]))
    assert res.returncode == 0, res.stderr
    # and --columns may pick one of the two
    res, _ = _fuse_text(tmp_path, _text(names=names, rows=rows), "--columns", "gx=gx")
    assert res.returncode == 2  # still two columns named gx (case-insensitive)
    with pytest.raises(csvlog.CsvError, match="both map to column"):
        csvlog.CsvLog.from_text(_text(), {"gx": "gy", "gy": "GY"})
    with pytest.raises(csvlog.CsvError, match="no column 'GyroX'"):
        csvlog.CsvLog.from_text(_text(), {"gx": "GyroX"})
    with pytest.raises(csvlog.CsvError, match="KEY=COLUMN"):
        csvlog.parse_columns("gx:GyroX")


@pytest.mark.parametrize("text,msg", [
    ("", "no header row"),
    ("# only\n# comments\n", "no header row"),
    ("1,2,3\n4,5,6\n", "line 1 holds numbers, not column names"),
    ("gx,gy,gz,ax,ay,az\n0,0,0,0,0,1\n0,0,x,0,0,1\n", "line 3 (data row 2), column 'gz': not a number: 'x'"),
    ("gx,gy,gz,ax,ay,az\n0,0,0,0,0,1\n0,0,0,0,0\n", "line 3 (data row 2) has 5 fields, the header (line 1) has 6"),
    ("gx;gy;gz;ax;ay;az\n0,1;0;0;0;0;1\n", "(a decimal comma? write decimal points)"),
    ('gx,gy,gz,ax,ay,az\n"0,0,0,0,0,1\n', "line 2 (data row 1): a quoted field is not closed"),
    ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,1\n0.01,,0,0,0,0,1\n", "line 3 (data row 2): gyro/accelerometer not finite"),
    ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,1\n0.01,0,0,0,0,0,1\n0.01,0,0,0,0,0,1\n",
     "line 4 (data row 3): time stamp 0.01 repeats the row before (dt = 0)"),
    ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,1\n0.02,0,0,0,0,0,1\n0.01,0,0,0,0,0,1\n",
     "line 4 (data row 3): time stamp 0.01 goes back by 0.01"),
    ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,1\n,0,0,0,0,0,1\n", "line 3 (data row 2): time stamp 't' is not a number"),
    ("gx,gy,gz,ax,ay\n1,2,3,4,5\n", "missing column(s) az"),
])
def test_every_error_names_its_line(tmp_path, text, msg):
    res, _ = _fuse_text(tmp_path, text, *([] if text.startswith("t,") else ["--rate", "200"]))
    assert res.returncode == 2 and msg in res.stderr, res.stderr


def test_utf16_is_refused_plainly(tmp_path):
    res, _ = _fuse_text(tmp_path, _text().encode("utf-16"))
    assert res.returncode == 2 and "UTF-16" in res.stderr


def test_rate_overrides_bad_time_stamps(tmp_path):
    rows = [r[:] for r in ROWS]
    rows[10][0] = rows[9][0]          # repeated
    rows[50][0] = rows[40][0]         # backwards
    res, out = _fuse_text(tmp_path, _text(rows=rows), "--rate", "200")
    assert res.returncode == 0, res.stderr
    assert "line 13 (data row 11): time stamp" in res.stderr and "--rate 200 Hz" in res.stderr
    res2, out2 = _fuse_text(tmp_path, _text(names=["u"] + NAMES[1:], rows=ROWS), "--rate", "200")
    # the filter ran at 200 Hz either way; only t_s differs (the log's own stamps)
    strip = lambda o: [ln.split(",", 1)[1] for ln in o.splitlines()[1:]]  # noqa: E731
    assert strip(out) == strip(out2)


def test_empty_magnetometer_cells_are_no_new_sample_in_both_commands(tmp_path):
    """A magnetometer at its own rate leaves cells empty: fuse runs 6-axis
    steps there, calibrate fits the rows that have a sample."""
    rng = np.random.default_rng(4)
    n = 600
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    mag = u @ np.diag([450.0, 500.0, 420.0]) + [30.0, -60.0, 12.0]
    has = np.arange(n) % 3 == 0
    lines = ["t,mx,my,mz"] + [
        "%.3f," % (0.005 * i) + (",".join("%.6f" % v for v in mag[i]) if has[i] else ",,")
        for i in range(n)]
    p = tmp_path / "mag.csv"
    p.write_text("\n".join(lines) + "\n")
    r = subprocess.run([sys.executable, "-m", "pyfusion", "calibrate", str(p),
                        "--header", str(tmp_path / "m.h")],
                       capture_output=True, text=True, cwd=str(tmp_path))
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"mag: {n - has.sum()} rows without a sample" in r.stdout
    assert f"samples       = {has.sum()} used" in r.stdout
    # fuse: empty cells, 6-axis steps on those rows (as mag_new would mark)
    rows = [r[:7] + (r[7:] if i % 3 == 0 else [None] * 3) for i, r in enumerate(ROWS)]
    res, out = _fuse_text(tmp_path, _text(rows=rows))
    assert res.returncode == 0, res.stderr
    g = np.array([r[1:4] for r in ROWS])
    a = np.array([r[4:7] for r in ROWS])
    m = np.array([r[7:10] for r in ROWS])
    new = np.arange(len(ROWS)) % 3 == 0
    q, _ = Fusion(0.005).update_batch(g, a, np.where(new[:, None], m, 0.0), mag_new=new)
    got = np.array([[float(x) for x in ln.split(",")[1:5]] for ln in out.splitlines()[1:]])
    assert np.array_equal(got.astype(np.float32), q.astype(np.float32))


def test_calibrate_reads_as_fuse_reads(tmp_path):
    """Header case, delimiter and --columns in calibrate as in fuse, and a
    gyro group needs its full scale."""
    rng = np.random.default_rng(5)
    gyr = np.round(rng.normal([12, -30, 5], 2.0, (400, 3)))
    lines = ["GyroX;GY;gz"] + [";".join("%d" % v for v in r) for r in gyr]
    p = tmp_path / "g.csv"
    p.write_text("\ufeff" + "\n".join(lines) + "\n")
    run = lambda *a: subprocess.run([sys.executable, "-m", "pyfusion", "calibrate", str(p), *a],  # noqa: E731
                                    capture_output=True, text=True, cwd=str(tmp_path))
    r = run("--columns", "gx=GyroX")
    assert r.returncode == 2 and "--gyro-fs" in r.stderr and "the log does not say" in r.stderr
    r = run("--columns", "gx=GyroX", "--gyro-fs", "500", "--header", str(tmp_path / "g.h"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "gyro: bias = [12." in r.stdout and "+-500 deg/s" in r.stdout
    p.write_text("gx,gy,gz\n1,2,3\n4,,6\n")
    r = run("--gyro-fs", "250")
    assert r.returncode == 2 and "line 3 (data row 2): gyro cell empty" in r.stderr


# ---- long logs, streams, progress -----------------------------------------------------------

@pytest.fixture(scope="module")
def long_log(tmp_path_factory):
    """150,000 rows (more than two chunks of 65,536), simulated, with the
    magnetometer at 75 Hz; and the filter run on the same numbers in one
    piece."""
    d = tmp_path_factory.mktemp("long")
    tr = sim.rotation(750.0, 200.0, peak_rate_dps=60.0)
    n = tr.n
    rng = np.random.default_rng(6)
    gyr = tr.gyr_rad_s + rng.normal(0, 0.003, (n, 3))
    acc = tr.specific_force_body() + rng.normal(0, 0.05, (n, 3))
    mag = sim.quat_rotate(sim.quat_conj(tr.quat), sim.SHIJIAZHUANG.vector_ut)
    new = np.floor(np.arange(n) * 75 / 200) != np.floor((np.arange(n) - 1) * 75 / 200)
    t = np.arange(n) / 200.0
    body = csvlog.format_rows([t, *gyr.T, *acc.T], ["%.4f"] + ["%.7f"] * 6).splitlines()
    mt = csvlog.format_rows(list(mag.T), ["%.4f"] * 3).splitlines()
    p = d / "long.csv"
    p.write_bytes(b"t,gx,gy,gz,ax,ay,az,mx,my,mz\n" + b"\n".join(
        b + b"," + (m if w else b",,") for b, m, w in zip(body, mt, new)) + b"\n")
    cols = cli_fuse.read_csv(p.read_text())
    return p, cols


def test_chunked_run_equals_one_piece(tmp_path, long_log):
    p, cols = long_log
    out = tmp_path / "o.csv"
    assert cli_fuse.main([str(p), "-o", str(out), "--no-progress"]) == 0
    t, q, st = cli_fuse.fuse(cols)
    buf = io.StringIO()
    cli_fuse.write_csv(buf, t, q, st)
    assert out.read_text() == buf.getvalue()
    # and the filter on the numbers directly
    g = np.stack([cols[k] for k in ("gx", "gy", "gz")], 1)
    a = np.stack([cols[k] for k in ("ax", "ay", "az")], 1)
    m = np.stack([cols[k] for k in ("mx", "my", "mz")], 1)
    new = np.isfinite(m).all(1)
    q2, _ = Fusion(0.005).update_batch(g, a, np.nan_to_num(m), mag_new=new)
    assert np.array_equal(q, q2)


def test_reader_chunks_and_buffer_reuse(long_log):
    p, cols = long_log
    keys = ["gx", "mz", "t"]
    whole = csvlog.CsvLog(str(p)).read(keys)
    for rows, reuse in ((1000, 0), (65536, 4), (7, 3)):
        got = []
        log = csvlog.CsvLog(str(p))
        for ch in log.chunks(keys, rows=rows, reuse=reuse):
            assert len(ch) <= rows and ch.lines[0] == ch.first_row + 2
            got.append(ch.data.copy())
        assert np.array_equal(np.concatenate(got), whole.data, equal_nan=True)
    assert np.array_equal(whole["gx"], cols["gx"])


def _two_threads_log(tmp_path, bad_at=None):
    """A log of 150,000 rows (12 MB: two blocks of the reader) with comment
    and blank lines all through it, optionally a bad cell at row bad_at."""
    rng = np.random.default_rng(12)
    v = rng.normal(0, 1, (150_000, 3))
    body = csvlog.format_rows([np.arange(150_000) / 200.0, *v.T], ["%.4f"] + ["%.7f"] * 3)
    lines = body.decode().splitlines()
    for k in range(149_000, 0, -7_919):  # comments and blank lines, counted in line numbers
        lines.insert(k, "# note" if k % 2 else "")
    if bad_at is not None:
        i = [j for j, ln in enumerate(lines) if ln and not ln.startswith("#")][bad_at]
        lines[i] = lines[i].rsplit(",", 1)[0] + ",x"
    p = tmp_path / f"two_{bad_at}.csv"
    p.write_text("t,gx,gy,gz\n" + "\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize("rows,reuse", [(65536, 6), (10_000, 0), (7, 3)])
def test_reader_in_two_threads_equals_one(tmp_path, rows, reuse):
    """threads=2 (each large block's halves parsed at the same time): the
    same rows, line numbers and data row numbers as one thread, chunks of at
    most rows rows, each chunk's arrays intact until reuse - 1 chunks
    later."""
    p = _two_threads_log(tmp_path)
    keys = [["gx", "gy", "gz"], "t"]
    one = [(c.first_row, c.lines.copy(), c.groups[0].copy(), c["t"].copy())
           for c in csvlog.CsvLog(str(p)).chunks(keys, rows=rows)]
    got, held = [], []
    for c in csvlog.CsvLog(str(p)).chunks(keys, rows=rows, reuse=reuse, threads=2):
        assert 0 < len(c) <= rows
        held.append((c, c.groups[0].copy()))
        if reuse:
            held = held[-(reuse - 1):]
            assert all(np.array_equal(h.groups[0], copy) for h, copy in held)
        got.append((c.first_row, c.lines.copy(), c.groups[0].copy(), c["t"].copy()))
    for i in range(4):
        a = np.concatenate([np.atleast_1d(x[i]) for x in one])
        b = np.concatenate([np.atleast_1d(x[i]) for x in got])
        if i == 0:
            a = np.repeat(a, [len(x[1]) for x in one]) + np.concatenate(
                [np.arange(len(x[1])) for x in one])
            b = np.repeat(b, [len(x[1]) for x in got]) + np.concatenate(
                [np.arange(len(x[1])) for x in got])
        assert np.array_equal(a, b), i
    if rows == 65536:  # the halves were parsed apart
        assert [len(x[1]) for x in got] != [len(x[1]) for x in one]


@pytest.mark.parametrize("bad_at", [1000, 80_000, 140_000])
def test_reader_in_two_threads_names_the_line(tmp_path, bad_at):
    """A bad cell in the first or second half of a block: the error names
    the same line and data row as with one thread."""
    p = _two_threads_log(tmp_path, bad_at)
    msgs = []
    for threads in (1, 2):
        with pytest.raises(csvlog.CsvError) as exc:
            for _ in csvlog.CsvLog(str(p)).chunks(["gz"], threads=threads):
                pass
        msgs.append((str(exc.value), exc.value.line, exc.value.row))
    assert msgs[0] == msgs[1] and msgs[0][2] == bad_at + 1, msgs
    text = p.read_text().splitlines()
    assert text[msgs[0][1] - 1].endswith(",x")


def test_progress_and_stdin(tmp_path, long_log):
    p, _ = long_log
    out = tmp_path / "o.csv"
    r = subprocess.run([sys.executable, "-m", "pyfusion", "fuse", str(p), "-o", str(out),
                        "--progress"], capture_output=True, text=True, cwd=str(tmp_path))
    assert r.returncode == 0 and "100.0 % 150,000 rows" in r.stderr, r.stderr
    r2 = subprocess.run([sys.executable, "-m", "pyfusion", "fuse", "-"], stdin=open(p),
                        capture_output=True, text=True, cwd=str(tmp_path))
    assert r2.returncode == 0 and "%" not in r2.stderr  # not a terminal: no progress line
    assert r2.stdout == out.read_text()


def test_per_sample_dt_option(tmp_path):
    rng = np.random.default_rng(8)
    t = np.cumsum(0.005 * (1 + 0.3 * rng.uniform(-1, 1, 300)))
    rows = [[float(t[i])] + r[1:] for i, r in enumerate(ROWS)]
    res, out = _fuse_text(tmp_path, _text(rows=rows), "--per-sample-dt")
    assert res.returncode == 0 and "per-sample time steps" in res.stderr
    steps = np.diff(t, prepend=np.nan)
    dt0 = float(np.median(steps[1:]))
    g = np.array([r[1:4] for r in rows])
    a = np.array([r[4:7] for r in rows])
    m = np.array([r[7:10] for r in rows])
    q, _ = Fusion(dt0).update_batch(g, a, m, dt_s=np.where(np.isfinite(steps), steps, dt0))
    got = np.array([[float(x) for x in ln.split(",")[1:5]] for ln in out.splitlines()[1:]])
    assert np.array_equal(got.astype(np.float32), q.astype(np.float32))
    res, _ = _fuse_text(tmp_path, _text(rows=rows))
    assert "time steps vary by up to" in res.stderr and "--per-sample-dt" in res.stderr


# ---- plausibility through the command line ------------------------------------------------

def test_fuse_prints_unit_mistakes_and_the_option(tmp_path, long_log):
    p, cols = long_log
    text = p.read_text().splitlines()[:2000]
    deg = ["t,gx,gy,gz,ax,ay,az,mx,my,mz"]
    for ln in text[1:]:
        f = ln.split(",")
        deg.append(",".join([f[0]] + ["%.5f" % math.degrees(float(x)) for x in f[1:4]] + f[4:]))
    res, _ = _fuse_text(tmp_path, "\n".join(deg) + "\n")
    assert res.returncode == 0
    assert "fuse: warning: gyr:" in res.stderr and "(try --gyr-unit deg/s)" in res.stderr
    res, _ = _fuse_text(tmp_path, "\n".join(deg) + "\n", "--gyr-unit", "deg/s")
    assert "warning" not in res.stderr
    res, _ = _fuse_text(tmp_path, "\n".join(deg) + "\n", "--strict")
    assert res.returncode == 2 and "deg/s" in res.stderr
    res, _ = _fuse_text(tmp_path, "\n".join(text) + "\n", "--rate", "0.005")
    assert "a sample rate in Hz given as the period" not in res.stderr  # --rate is a rate ...
    assert "below 10 us" not in res.stderr and "above 1 s" in res.stderr  # ... 0.005 Hz: 200 s


def test_device_log_through_the_layer(tmp_path):
    """The log record writes (a '# pyfusion-device:' JSON line, then its
    header): its rate and time column are taken from it."""
    meta = {"format": "pyfusion-log", "version": 1, "firmware": "1.0.0", "rate_hz": 100,
            "mag_chip": "hmc5883l", "gyro_fs": 1, "accel_fs": 2, "mag_range": 1, "fixed": True,
            "gyro_range_dps": 500, "accel_range_g": 8}
    head = devlog.MARK + json.dumps(meta) + "\n# firmware 1.0.0\n"
    rows = ["t_us,ax,ay,az,temp,gx,gy,gz,mx,my,mz,mag_new"] + [
        f"{10000 * i},0,0,4096,0,0,0,0,{'100,-20,30,1' if i % 2 else ',,,0'}" for i in range(200)]
    res, out = _fuse_text(tmp_path, head + "\n".join(rows) + "\n")
    assert res.returncode == 0, res.stderr
    assert "100 Hz (the device log)" in res.stderr and "fixed-point" in res.stderr
    assert out.splitlines()[2].startswith("0.010000,")
