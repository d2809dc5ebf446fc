"""From a board to the attitude on the host, without a board: the shipped
STM32F103C8 image boots on the modelled board (tests/stm32_board.py) and
the host tools talk to it through a pseudo-terminal, pyserial and all, the
path a USB serial adapter takes:

1. ``record`` logs a simulated calibration session (still, then poses);
2. ``calibrate`` fits the log, taking the ranges from the log's header;
3. ``upload`` stores the calibration in the board's flash and reads it back;
4. ``record --attitude`` logs a second session with the board's attitude;
5. ``fuse --calibration`` runs the host's filter on the logged counts:
   its attitude equals the board's, bit for bit, for the HMC5883L on the
   MPU6050's auxiliary bus (GY-86) and for the QMC5883L on the main bus
   (GY-521 + GY-271).

Then bad input on the link, and power cuts while the calibration area is
written: counted, refused, and the board keeps its last good constants.
"""
import os
import pty
import select
import subprocess
import sys
import time
import tty

import numpy as np
import pytest

import stm32_board as sb
from conftest import need

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLE = os.path.join(ROOT, "examples", "stm32f103")


@pytest.fixture(scope="module")
def elf(tmp_path_factory):
    need("arm-none-eabi-gcc")
    try:
        import unicorn  # noqa: F401
        import serial  # noqa: F401
    except ImportError as exc:
        need(f"{exc.name} (extras 'firmware', 'device')", False)
    path, _ = sb.build(EXAMPLE, str(tmp_path_factory.mktemp("e2e")), "c8")
    return path


class Bridge:
    """The board behind a pseudo-terminal: what a tool writes to the slave
    side reaches the board's RX; what the board sends comes out there.
    While samples are queued and the board streams raw counts, each pass
    feeds it one sample (a TIM2 interrupt)."""

    def __init__(self, board):
        self.board = board
        self.master, self.slave = pty.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        self.samples = []
        self.fed = 0

    def close(self):
        os.close(self.master)
        os.close(self.slave)

    def _write(self, data):
        while data:
            try:
                n = os.write(self.master, data)
                data = data[n:]
            except BlockingIOError:
                self._read_into_board()
                select.select([], [self.master], [], 0.01)

    def _read_into_board(self):
        try:
            data = os.read(self.master, 4096)
        except (BlockingIOError, OSError):
            return b""
        if data:
            self._pending_out = getattr(self, "_pending_out", b"") + self.board.receive(data)
        return data

    def pump(self):
        got = self._read_into_board()
        out = getattr(self, "_pending_out", b"")
        self._pending_out = b""
        if out:
            self._write(out)
        streaming = self.board.u8("s_stream") & 1
        if self.samples and streaming:
            imu, mag, status = self.samples.pop(0)
            self._write(self.board.tick(imu, mag, status))
            self.fed += 1
            return True
        return bool(got)

    def run(self, *args, timeout_s=600):
        """Runs python -m pyfusion ARGS while serving the board."""
        proc = subprocess.Popen([sys.executable, "-m", "pyfusion", *args], cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t_end = time.monotonic() + timeout_s
        while proc.poll() is None:
            if not self.pump():
                time.sleep(0.002)
            assert time.monotonic() < t_end, "tool did not finish"
        out, err = proc.communicate()
        return proc.returncode, out, err


def _samples(rec):
    return [(rec.imu_bytes[k], rec.mag_bytes[k], int(rec.mag_status[k]))
            for k in range(rec.traj.n)]


def _read_log(path):
    from pyfusion import cli_fuse
    with open(path) as fh:
        return cli_fuse.read_csv(fh.read())


BOARDS = {
    # GY-86: MPU6050 with an HMC5883L on its auxiliary bus
    "gy86_hmc5883l": dict(mag="hmc5883l", aux=True),
    # GY-521 + GY-271: MPU6050 and a QMC5883L side by side on I2C1
    "gy271_qmc5883l": dict(mag="qmc5883l", aux=False),
}


@pytest.mark.parametrize("kind", sorted(BOARDS))
def test_record_calibrate_upload_fuse_bit_identical(elf, tmp_path, kind):
    from pyfusion import calfile, devlog, link, sim
    cfg = BOARDS[kind]
    board = sb.Board(elf, "c8", **cfg)
    board.boot()
    assert board.attitude()[2]["init_status"] == 0
    bridge = Bridge(board)
    bridge._pending_out = board.drain()          # the start-up info frame
    rate = 200.0
    soft = np.array([[1.04, 0.02, 0.0], [0.02, 0.97, 0.01], [0.0, 0.01, 1.0]])
    magcfg = (sim.Hmc5883lConfig(hard_iron_ut=(12.0, -7.0, 4.0), soft_iron=soft)
              if cfg["mag"] == "hmc5883l" else
              sim.Qmc5883lConfig(hard_iron_ut=(12.0, -7.0, 4.0), soft_iron=soft))
    # one simulated device through both sessions: a calibration session (still
    # on the desk, then poses), then a run (still, then turning)
    cal_traj = sim.concat(sim.static(2.5, rate), sim.sphere_poses(rate, 14, 1.0, 0.75))
    n1 = cal_traj.n
    run_traj = sim.concat(sim.static(1.0, rate), sim.rotation(5.0, rate, 120.0))
    rec = sim.simulate(sim.concat(cal_traj, run_traj), mag=magcfg, seed=11)
    samples = _samples(rec)
    n2 = rec.traj.n - n1
    q_true2 = rec.traj.quat[n1:]
    try:
        # 1. the calibration session
        bridge.samples = samples[:n1]
        log1 = tmp_path / "cal_session.csv"
        rc, out, err = bridge.run("record", bridge.path, "-o", str(log1), "--samples", str(n1))
        assert rc == 0, out + err
        assert "0 CRC errors, 0 lost" in err, err
        # the board's line, as the README shows it
        assert (f"board: firmware 1.0.0, MPU6050 (WHO_AM_I 0x68), magnetometer {cfg['mag']}, "
                "200 Hz, calibration default") in err, err
        meta = devlog.read_meta(str(log1))
        assert meta["mag_chip"] == cfg["mag"] and meta["gyro_range_dps"] == 500
        cols = _read_log(log1)
        assert len(cols["gx"]) == n1
        # the logged counts are the simulated ones
        np.testing.assert_array_equal(np.stack([cols["ax"], cols["ay"], cols["az"]], 1),
                                      rec.imu_raw[:n1, 0:3])

        # 2. calibrate: the ranges from the log, the still period found
        cal_path = tmp_path / "cal.json"
        r = subprocess.run([sys.executable, "-m", "pyfusion", "calibrate", str(log1),
                            "-o", str(cal_path)], cwd=ROOT, capture_output=True, text=True)
        assert r.returncode == 0, r.stdout + r.stderr
        assert "gyro: still for" in r.stdout and "+-500 deg/s" in r.stdout
        # the same session cut after its still start (one face up): calibrate
        # says what it lacks, refuses and writes nothing
        text = log1.read_text().splitlines(keepends=True)
        head = next(i for i, ln in enumerate(text) if not ln.startswith("#")) + 1
        short = tmp_path / "short_session.csv"
        short.write_text("".join(text[:head + 400]))
        r_short = subprocess.run([sys.executable, "-m", "pyfusion", "calibrate", str(short),
                                  "-o", str(tmp_path / "short.json")], cwd=ROOT,
                                 capture_output=True, text=True)
        assert r_short.returncode == 1, r_short.stdout + r_short.stderr
        assert not (tmp_path / "short.json").exists()
        assert "gyro: still for" in r_short.stdout, r_short.stdout
        assert "not yet up: +X, -X, +Y, -Y, -Z" in r_short.stdout, r_short.stdout
        cal = calfile.load(cal_path)
        assert cal.device["mag_chip"] == cfg["mag"]
        assert cal.sensors["mag"]["model"] == "ellipsoid"

        # 3. upload into the board's flash, read back identical
        rc, out, err = bridge.run("upload", bridge.path, str(cal_path))
        assert rc == 0, out + err
        assert "read back: identical" in out
        src, seq, record = link.parse_cal(_cal_payload(board))
        assert src == "flash" and seq == 1 and record.pack() == cal.to_record().pack()

        # 4. the run, with the board's attitude
        bridge.samples = samples[n1:]
        log2 = tmp_path / "run.csv"
        rc, out, err = bridge.run("record", bridge.path, "-o", str(log2), "--attitude",
                                  "--samples", str(n2))
        assert rc == 0, out + err
        assert "0 CRC errors, 0 lost" in err, err
    finally:
        bridge.close()

    # 5. the host's filter on the logged counts
    fused = tmp_path / "fused.csv"
    r = subprocess.run([sys.executable, "-m", "pyfusion", "fuse", str(log2), "--calibration",
                        str(cal_path), "-o", str(fused)], cwd=ROOT, capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    board_log = _read_log(log2)
    host = _read_log(fused)
    q_board = np.stack([board_log[c] for c in ("qw", "qx", "qy", "qz")], 1).astype(np.float32)
    q_host = np.stack([host[c] for c in ("qw", "qx", "qy", "qz")], 1).astype(np.float32)
    assert q_board.shape == (n2, 4)
    assert np.array_equal(q_board.view(np.uint32), q_host.view(np.uint32))
    assert np.array_equal(board_log["status"], host["status"])
    # physical truth: at rest the calibrated board's tilt is the true one to
    # within 0.6 deg. What the calibration leaves (bias, per-axis scale,
    # soft iron removed) is the accelerometer's cross-axis error, simulated
    # at 0.5 % rms per term: about 0.3 deg rms of tilt at this pose. (In the
    # turn that follows, the gyro's uncalibrated 1 % scale errors dominate.)
    tilt = _tilt_error_deg(q_board.astype(np.float64), q_true2)
    print(f"\n{kind}: tilt error at rest {np.max(tilt[100:200]):.3f} deg, "
          f"in the turn up to {np.max(tilt[200:]):.2f} deg")
    assert np.max(tilt[100:200]) < 0.6
    # the whole run fits the part's stack
    assert board.stack_used() <= 0x1000


def _cal_payload(board):
    """The calibration read-back message the board sends now."""
    from pyfusion import link
    out = board.receive(link.encode(link.CMD_CAL_READ, 0x40))
    (f,) = [f for f in link.Decoder().feed(out) if f.type == link.MSG_CAL]
    return f.payload


def _tilt_error_deg(q_est, q_true):
    """Angle between the estimated and the true earth-up axis seen in the
    body frame (heading errors do not count)."""
    from pyfusion.sim import quat_conj, quat_rotate
    z = np.array([0.0, 0.0, 1.0])
    a = quat_rotate(quat_conj(q_est), z)
    b = quat_rotate(quat_conj(q_true), z)
    c = np.clip(np.sum(a * b, axis=1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1),
                -1.0, 1.0)
    return np.degrees(np.arccos(c))


# ---- bad input and power cuts, on the board directly -------------------------------

def _record(chip_code, offset):
    from pyfusion import link
    k = float(np.float32(1e-3))
    eye = tuple(tuple(k if i == j else 0.0 for j in range(3)) for i in range(3))
    off = tuple(float(np.float32(v)) for v in offset)
    return link.CalRecord(1, 2, chip_code, 0, (off, eye), (off, eye), (off, eye))


class Host:
    """Commands to a Board and its answers, decoded."""

    def __init__(self, board):
        from pyfusion import link
        self.link, self.board = link, board
        self.dec = link.Decoder()
        self.seq = 0
        self.frames = self.dec.feed(board.drain())

    def send_bytes(self, data):
        new = self.dec.feed(self.board.receive(data))
        self.frames += new
        return new

    def cmd(self, t, payload=b""):
        self.seq = (self.seq + 1) & 0xFF
        return self.send_bytes(self.link.encode(t, self.seq, payload))

    def ack(self, t, payload=b""):
        (f,) = [f for f in self.cmd(t, payload) if f.type == self.link.MSG_ACK]
        return self.link.parse_ack(f.payload)

    def info(self):
        (f,) = [f for f in self.cmd(self.link.CMD_INFO) if f.type == self.link.MSG_INFO]
        return self.link.parse_info(f.payload)

    def cal(self):
        (f,) = [f for f in self.cmd(self.link.CMD_CAL_READ) if f.type == self.link.MSG_CAL]
        return self.link.parse_cal(f.payload)


def test_bad_input_is_counted_and_refused(elf):
    """GY-87 with a QMC5883L on the auxiliary bus. After a good calibration:
    garbage bytes, a truncated frame, a wrong CRC, an unknown command, a
    calibration of the wrong length, of garbage, for another chip and with
    a NaN. Each is counted and refused, the flash page is not touched, the
    board keeps the good constants, and its attitude through all of it
    equals the host pipeline's with those constants, bit for bit."""
    import random

    from pyfusion import calfile, cli_fuse, link, sim
    board = sb.Board(elf, "c8", mag="qmc5883l", aux=True)
    board.boot()
    h = Host(board)
    good = _record(2, (30.0, -20.0, 10.0))
    assert h.ack(link.CMD_CAL_WRITE, good.pack()).ok
    page = board.cal_page_bytes()
    assert h.ack(link.CMD_STREAM, link.stream_command(True, True)).ok
    info0 = h.info()
    rec = sim.simulate(sim.concat(sim.static(0.5, 200.0), sim.rotation(1.5, 200.0, 60.0)),
                       mag=sim.Qmc5883lConfig(), seed=21)
    samples = _samples(rec)
    rng = random.Random(5)
    wrong_crc = bytearray(link.encode(link.CMD_INFO, 9))
    wrong_crc[-1] ^= 0x5A
    bad_cal = bytearray(good.pack())
    bad_cal[8:12] = np.float32(np.nan).tobytes()
    bad_inputs = [
        ("garbage", bytes(rng.randrange(256) for _ in range(64)), None),
        ("truncated", link.encode(link.CMD_INFO, 10)[:5], None),
        ("wrong CRC", bytes(wrong_crc), None),
        ("unknown command", link.encode(0x99, 11), link.ACK_RESULTS[-2]),
        ("cal of the wrong length", link.encode(link.CMD_CAL_WRITE, 12, good.pack()[:100]),
         link.ACK_RESULTS[-1]),
        ("cal of garbage", link.encode(link.CMD_CAL_WRITE, 13,
                                       bytes(rng.randrange(256) for _ in range(link.CAL_LEN))),
         link.ACK_RESULTS[-3]),
        ("cal for an HMC5883L", link.encode(link.CMD_CAL_WRITE, 14,
                                            _record(1, (0.0, 0.0, 0.0)).pack()),
         link.ACK_RESULTS[-3]),
        ("cal with a NaN", link.encode(link.CMD_CAL_WRITE, 15, bytes(bad_cal)),
         link.ACK_RESULTS[-3]),
    ]
    raws, atts = [], []

    def collect(frames):
        for f in frames:
            if f.type == link.MSG_RAW:
                raws.append(link.parse_raw(f.payload))
            elif f.type == link.MSG_ATTITUDE:
                atts.append(link.parse_attitude(f.payload))

    per = len(samples) // (len(bad_inputs) + 1)
    for k, (what, data, answer) in enumerate(bad_inputs + [("end", b"", None)]):
        for s in samples[k * per:(k + 1) * per]:
            collect(h.dec.feed(board.tick(*s)))
        if not data:
            continue
        frames = h.send_bytes(data)
        acks = [link.parse_ack(f.payload) for f in frames if f.type == link.MSG_ACK]
        if answer is None:
            assert not acks, what
        else:
            assert len(acks) == 1 and acks[0].reason == answer, (what, acks)
        # the truncated frame's missing bytes are taken from what follows: a
        # good command after it is still answered
        if what == "truncated":
            assert h.ack(link.CMD_STREAM, link.stream_command(True, True)).ok
    info1 = h.info()
    assert info1.rx_crc_errors >= info0.rx_crc_errors + 2     # wrong CRC, truncated
    assert info1.rx_rejected == info0.rx_rejected + 5
    assert info1.rx_skipped >= info0.rx_skipped + 60
    src, seq, now = h.cal()
    assert (src, seq) == ("flash", 1) and now == good
    assert board.cal_page_bytes() == page                     # nothing written
    # it kept running with the good constants: the host's pipeline on the
    # counts it sent gives its attitude, bit for bit
    n = len(raws)
    assert n == len(atts) == per * (len(bad_inputs) + 1) and h.dec.lost == 0
    cols = {"t_us": np.array([r.t_us for r in raws], float)}
    for i, c in enumerate("xyz"):
        cols["g" + c] = np.array([r.gyr[i] for r in raws], float)
        cols["a" + c] = np.array([r.acc[i] for r in raws], float)
        cols["m" + c] = np.array([r.mag[i] if r.mag_usable else np.nan for r in raws], float)
    cal = calfile.Calibration.from_record(good)
    _, q, st = cli_fuse.fuse(cols, rate=200.0, time_col="t_us", time_unit="us",
                             calibration=cal, fixed=True)
    q_board = np.array([a.q for a in atts], np.float32)
    assert np.array_equal(q.astype(np.float32).view(np.uint32), q_board.view(np.uint32))
    assert np.array_equal(st, [a.status for a in atts])


def test_power_cut_while_storing_never_leaves_bad_constants(elf):
    """The calibration area is two flash pages of 6 slots; a write goes into
    the page with the newest record, or into the other one (erased first if
    full), so an erase never touches the newest record. Nineteen records
    are written one after another, which fills both pages and erases each
    once; the power fails after k flash operations, for k from none to all
    of them (the erase included). After power
    returns the board uses the record before that write or the new one:
    never its defaults, never anything else. The cuts are swept over the
    first write, a plain one, the first into the second page and the two
    that erase a page (the others run uncut, to fill the pages)."""
    from pyfusion import _link, link
    recs = [_record(2, (1.0 + i, 2.0, 3.0)) for i in range(19)]
    swept = {0, 1, 6, 12, 18}

    def boot(page):
        board = sb.Board(elf, "c8", mag="qmc5883l", aux=False, cal_page=page)
        board.boot()
        return board, Host(board)

    board, h = boot(None)
    _, _, default = h.cal()
    area = board.cal_page_bytes()
    erases = 0
    for i, rec in enumerate(recs):
        probe, hp = boot(area)
        probe.fpec.ops = 0
        assert hp.ack(link.CMD_CAL_WRITE, rec.pack()).ok
        n_ops, erased = probe.fpec.ops, len(probe.fpec.erased)
        # every half-word of the slot, the commit last, after the erase if any
        assert n_ops == _link.CONST["SLOT_LEN"] // 2 + erased
        erases += erased
        if i not in swept:
            area = probe.cal_page_bytes()
            continue
        assert erased == (i in (12, 18)), i
        for k in sorted({0, 1, n_ops // 2, n_ops - 1, n_ops}):
            board, h = boot(area)
            board.fpec.ops, board.fpec.cut_after = 0, k
            try:
                h.cmd(link.CMD_CAL_WRITE, rec.pack())
                cut = False
            except sb.PowerCut:
                cut = True
            assert cut == (k < n_ops), (i, k)
            assert not board.fpec.violations
            src, _, got = boot(board.cal_page_bytes())[1].cal()
            if not cut:
                want = {("flash", rec)}
            elif i == 0:
                want = {("default", default)}                   # nothing stored before
            else:
                want = {("flash", recs[i - 1]), ("flash", rec)}  # the old one, or the new
            assert (src, got) in want, (i, k, src)
        area = probe.cal_page_bytes()
    assert erases == 2  # both pages were erased, each under the cuts
