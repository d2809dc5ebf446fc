"""``python -m pyfusion fuse``: a simulated log written as CSV the way a user
would log it (gyro in deg/s, time in ms, magnetometer only on rows where a new
sample arrived), fused from the command line, checked against the truth and
against the filter run directly on the same numbers."""
import io
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pyfusion import cli_fuse, sensors, sim
from pyfusion.fusion import Fusion

ROOT = __file__.rsplit("/tests/", 1)[0]


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    tr = sim.concat(sim.static(2.0, 200.0), sim.rotation(6.0, 200.0, 60.0))
    imu_cfg = sim.Mpu6050Config.ideal(gyro_noise_dps_rthz=0.005, acc_noise_ug_rthz=400.0)
    rec = sim.simulate(tr, imu_cfg, sim.Hmc5883lConfig(), seed=4)
    imu = sensors.mpu6050_parse(rec.imu_bytes, imu_cfg.gyro_fs, imu_cfg.accel_fs)
    mag = sensors.hmc5883l_parse(rec.mag_bytes, 1).mag_ut
    gyr_dps = np.degrees(imu.gyr_rad_s.astype(np.float64))
    lines = ["# simulated log", "t_ms,gx,gy,gz,ax,ay,az,mx,my,mz,extra"]
    for i in range(tr.n):
        m = ",".join("%.4f" % v for v in mag[i]) if rec.mag_new[i] else ",,"
        lines.append("%.3f,%s,%s,%s,7" % (  # 'extra': a column fuse must ignore
            1000 * tr.t_s[i], ",".join("%.5f" % v for v in gyr_dps[i]),
            ",".join("%.5f" % v for v in imu.acc_m_s2[i]), m))
    p = tmp_path_factory.mktemp("fuse") / "log.csv"
    p.write_text("\n".join(lines) + "\n")
    return p, rec


def read_out(path):
    data = np.genfromtxt(path, delimiter=",", names=True)
    return data


def test_fuse_command_line(log, tmp_path):
    src, rec = log
    out = tmp_path / "out.csv"
    res = subprocess.run([sys.executable, "-m", "pyfusion", "fuse", str(src), "-o", str(out),
                          "--gyr-unit", "deg/s", "--time-col", "t_ms", "--time-unit", "ms",
                          "--inclination-deg", "57.4"], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    # it says which mode and rate it runs (the paper mode: --inclination-deg)
    assert "fuse: paper mode, 200 Hz (median step of 't_ms')" in res.stderr, res.stderr
    d = read_out(out)
    assert len(d) == rec.traj.n
    q = np.stack([d["qw"], d["qx"], d["qy"], d["qz"]], axis=1)
    # against the filter run directly on the numbers of the file
    cols = cli_fuse.read_csv(src.read_text())
    gyr = np.radians(np.stack([cols[k] for k in ("gx", "gy", "gz")], 1))
    acc = np.stack([cols[k] for k in ("ax", "ay", "az")], 1)
    mag = np.stack([cols[k] for k in ("mx", "my", "mz")], 1)
    new = np.isfinite(mag).all(1)
    assert new.sum() == rec.mag_new.sum()  # the 75 Hz rows survived the round trip
    f = Fusion(0.005, 0.01, math.radians(57.4))
    q_ref, st_ref = f.update_batch(gyr, acc, np.nan_to_num(mag), mag_new=new)
    np.testing.assert_allclose(q, q_ref, atol=6e-8)  # %.8f printing
    np.testing.assert_array_equal(d["status"], st_ref)
    # physical truth: after 1 s of convergence the attitude is within 2 deg (noise
    # and mag model errors of an uncalibrated-but-ideal-iron device)
    r = (Rotation.from_quat(q[:, [1, 2, 3, 0]]).inv()
         * Rotation.from_quat(rec.traj.quat[:, [1, 2, 3, 0]]))
    assert np.degrees(r.magnitude()[200:]).max() < 2.0
    # Euler columns against scipy (ZYX), within the C atan2's 7e-4 deg + printing
    e = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_euler("ZYX", degrees=True)
    np.testing.assert_allclose(d["roll_deg"], e[:, 2], atol=2e-3)
    np.testing.assert_allclose(d["pitch_deg"], e[:, 1], atol=2e-3)
    dyaw = (d["yaw_deg"] - e[:, 0] + 180) % 360 - 180
    assert np.abs(dyaw).max() < 2e-3
    np.testing.assert_allclose(d["t_s"], rec.traj.t_s, atol=1e-6)


def test_rate_flag_and_six_axis(log, tmp_path, capsys):
    src, rec = log
    out = tmp_path / "o.csv"
    assert cli_fuse.main([str(src), "-o", str(out), "--rate", "200", "--gyr-unit", "deg/s",
                          "--time-col", "none", "--no-mag"]) == 0
    d = read_out(out)
    np.testing.assert_allclose(d["t_s"], np.arange(len(d)) / 200.0, atol=1e-6)
    assert np.all(d["status"] == 0)
    assert "fuse: robust mode, 200 Hz (--rate)" in capsys.readouterr().err


def test_output_to_a_text_stdout(log, tmp_path, monkeypatch):
    """'-o -' into a sys.stdout without a binary buffer (a notebook, a
    doctest, a StringIO): the same text as into a file."""
    src, _ = log
    out = tmp_path / "o.csv"
    args = [str(src), "--rate", "200", "--gyr-unit", "deg/s", "--time-col", "none"]
    assert cli_fuse.main(args + ["-o", str(out)]) == 0
    sink = io.StringIO()
    monkeypatch.setattr(sys, "stdout", sink)
    assert cli_fuse.main(args) == 0
    assert sink.getvalue() == out.read_text()


@pytest.mark.parametrize("text,msg", [
    ("gx,gy,gz,ax,ay\n1,2,3,4,5\n", "missing column"),
    ("gx,gy,gz,ax,ay,az\n0,0,0,0,0,1\n0,0,0,0,0,1\n", "--rate"),
    ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,1\n0,0,0,0,0,0,1\n", "line 3 (data row 2): time stamp 0 repeats"),
    ("t,gx,gy,gz,ax,ay,az\n0,0,0,x,0,0,1\n", "not a number"),
    ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0\n", "fields"),
])
def test_bad_input_is_reported(tmp_path, capsys, text, msg):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    assert cli_fuse.main([str(p)]) == 2
    assert msg in capsys.readouterr().err


def test_raw_gyro_units_and_jitter_warning(tmp_path, capsys):
    # raw500 counts: 65.5 LSB = 1 deg/s about z for 1 s at 100 Hz -> 1 deg of yaw
    rows = ["t,gx,gy,gz,ax,ay,az"] + ["%.4f,0,0,65.5,0,0,1" % (i * 0.01 + (0.004 if i == 50 else 0))
                                      for i in range(101)]
    p = tmp_path / "raw.csv"
    p.write_text("\n".join(rows))
    out = tmp_path / "o.csv"
    assert cli_fuse.main([str(p), "-o", str(out), "--gyr-unit", "raw500", "--alpha", "0"]) == 0
    assert "vary by up to 40 %" in capsys.readouterr().err
    d = read_out(out)
    assert d["yaw_deg"][-1] - d["yaw_deg"][0] == pytest.approx(1.0, abs=1e-3)


def test_fuse_mode_selection(log):
    """Default robust (the package default); --alpha / --inclination-deg select
    the paper mode; robust with paper parameters is a usage error. Each mode's
    output equals that mode's filter run directly on the file's numbers."""
    src, rec = log
    cols = cli_fuse.read_csv(src.read_text())
    kw = dict(time_col="t_ms", time_unit="ms", gyr_unit="deg/s")
    gyr = np.radians(np.stack([cols[k] for k in ("gx", "gy", "gz")], 1))
    acc = np.stack([cols[k] for k in ("ax", "ay", "az")], 1)
    mag = np.stack([cols[k] for k in ("mx", "my", "mz")], 1)
    new = np.isfinite(mag).all(1)
    mag0 = np.where(new[:, None], mag, 0.0)
    _, q_r, _ = cli_fuse.fuse(cols, **kw)
    q_direct, _ = Fusion(0.005, mode="robust").update_batch(gyr, acc, mag0, mag_new=new)
    assert np.array_equal(q_r, q_direct)
    _, q_p, _ = cli_fuse.fuse(cols, alpha=0.02, **kw)
    q_direct, _ = Fusion(0.005, 0.02, mode="paper").update_batch(gyr, acc, mag0, mag_new=new)
    assert np.array_equal(q_p, q_direct)
    assert not np.array_equal(q_r, q_p)
    with pytest.raises(cli_fuse.UsageError):
        cli_fuse.fuse(cols, alpha=0.02, mode="robust", **kw)


def test_mode_flag_on_the_command_line(log, tmp_path, capsys):
    """--mode paper without --alpha: the paper mode at its default alpha of
    0.01, said on stderr, its output that filter's on the file's numbers."""
    src, _ = log
    args = [str(src), "--gyr-unit", "deg/s", "--time-col", "t_ms", "--time-unit", "ms"]
    outs = {}
    for mode in ("paper", "robust"):
        out = tmp_path / f"{mode}.csv"
        assert cli_fuse.main(args + ["-o", str(out), "--mode", mode]) == 0
        assert f"fuse: {mode} mode, 200 Hz" in capsys.readouterr().err
        d = read_out(out)
        outs[mode] = np.stack([d["qw"], d["qx"], d["qy"], d["qz"]], axis=1)
    cols = cli_fuse.read_csv(src.read_text())
    gyr = np.radians(np.stack([cols[k] for k in ("gx", "gy", "gz")], 1))
    acc = np.stack([cols[k] for k in ("ax", "ay", "az")], 1)
    mag = np.stack([cols[k] for k in ("mx", "my", "mz")], 1)
    new = np.isfinite(mag).all(1)
    mag0 = np.where(new[:, None], mag, 0.0)
    for mode, f in (("paper", Fusion(0.005, 0.01, mode="paper")), ("robust", Fusion(0.005))):
        q, _ = f.update_batch(gyr, acc, mag0, mag_new=new)
        np.testing.assert_allclose(outs[mode], q, atol=6e-8)  # 9 significant digits
    assert np.abs(outs["paper"] - outs["robust"]).max() > 1e-3
