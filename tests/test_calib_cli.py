"""``python -m pyfusion calibrate FILE.csv``: parameters printed, header written
with the same constants the Python API returns, refusals exit 1 with no header."""
import os
import subprocess
import sys

import numpy as np
import pyfusion
from pyfusion import sim

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _write(path, cols):
    names = list(cols)
    data = np.stack([cols[n] for n in names], axis=1)
    with open(path, "w") as fh:
        fh.write("# a calibration log\n" + ",".join(names) + "\n")
        for row in data:
            fh.write(",".join("%.10g" % v for v in row) + "\n")


def _run(*args):
    return subprocess.run([sys.executable, "-m", "pyfusion", "calibrate", *args], cwd=ROOT,
                          capture_output=True, text=True)


def _log(n=500):
    acc, _, _ = sim.acc_rest_counts(31, n=n)
    rng = np.random.default_rng(31)
    mag = sim.mag_rest_counts(sim.random_quat(n, rng), sim.soft_iron_matrix(0.05), rng=rng)
    mag[7, 1] = -4096.0
    gyr = sim.gyro_rest_counts(31, n=n).astype(float)
    return acc, mag, gyr


def test_cli_fits_prints_and_writes_header(tmp_path):
    acc, mag, gyr = _log()
    csv = tmp_path / "log.csv"
    _write(csv, {"t": np.arange(len(acc)) * 0.005, "gx": gyr[:, 0], "gy": gyr[:, 1], "gz": gyr[:, 2],
                 "ax": acc[:, 0], "ay": acc[:, 1], "az": acc[:, 2],
                 "mx": mag[:, 0], "my": mag[:, 1], "mz": mag[:, 2]})
    # a plain CSV does not say the gyro's full scale: it must be given
    r = _run(str(csv), "--header", str(tmp_path / "cal.h"))
    assert r.returncode == 2 and "--gyro-fs" in r.stderr
    r = _run(str(csv), "--header", str(tmp_path / "cal.h"), "--gyro-fs", "250")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "coverage" in r.stdout and "residual rms" in r.stdout and "gyro: bias" in r.stdout
    assert "1 rejected" in r.stdout  # the -4096 row
    hdr = (tmp_path / "cal.h").read_text()
    want = pyfusion.c_header({"PF_CAL_GYRO": pyfusion.calibrate_gyro(gyr),
                              "PF_CAL_ACC": pyfusion.fit_sphere(acc),
                              "PF_CAL_MAG": pyfusion.fit_ellipsoid(mag, reject=-4096)},
                             guard="CAL_H")
    body = lambda s: s[s.index("#ifndef"):]  # noqa: E731 - the comment names the file
    assert body(hdr) == body(want)


def test_cli_refusal_writes_no_header(tmp_path):
    acc, _, _ = _log()
    flat = acc.copy()
    flat[:, 2] = flat[0, 2]  # a plane: unobservable z
    csv = tmp_path / "bad.csv"
    _write(csv, {"ax": flat[:, 0], "ay": flat[:, 1], "az": flat[:, 2]})
    r = _run(str(csv))
    assert r.returncode == 1
    assert "REFUSED" in r.stdout
    assert not (tmp_path / "bad_calib.h").exists()


def test_cli_usage_errors(tmp_path):
    csv = tmp_path / "x.csv"
    csv.write_text("a,b\n1,2\n")
    assert _run(str(csv)).returncode == 2
    assert _run(str(tmp_path / "missing.csv")).returncode == 2


def test_cli_options_of_the_readme_table(tmp_path):
    """--gyro-rows START:STOP fits the bias on those rows, --acc-field sets
    the accelerometer's output field, --mag-model sphere fits the paper's
    per-axis model to the magnetometer: the header holds what the Python
    API gives for the same choices."""
    acc, mag, gyr = _log()
    csv = tmp_path / "log.csv"
    _write(csv, {"gx": gyr[:, 0], "gy": gyr[:, 1], "gz": gyr[:, 2],
                 "ax": acc[:, 0], "ay": acc[:, 1], "az": acc[:, 2],
                 "mx": mag[:, 0], "my": mag[:, 1], "mz": mag[:, 2]})
    r = _run(str(csv), "--header", str(tmp_path / "cal.h"), "--gyro-fs", "500",
             "--gyro-rows", "100:400", "--acc-field", "9.80665", "--mag-model", "sphere")
    assert r.returncode == 0, r.stdout + r.stderr
    want = pyfusion.c_header(
        {"PF_CAL_GYRO": pyfusion.calibrate_gyro(gyr[100:400], full_scale_dps=500),
         "PF_CAL_ACC": pyfusion.fit_sphere(acc, field=9.80665),
         "PF_CAL_MAG": pyfusion.fit_sphere(mag, reject=-4096)}, guard="CAL_H")
    body = lambda s: s[s.index("#ifndef"):]  # noqa: E731 - the comment names the file
    assert body((tmp_path / "cal.h").read_text()) == body(want)
    other = pyfusion.c_header({"PF_CAL_GYRO": pyfusion.calibrate_gyro(gyr, full_scale_dps=500)},
                              guard="CAL_H")
    assert body(other).split("PF_CAL_GYRO")[1][:200] != body(want).split("PF_CAL_GYRO")[1][:200]
