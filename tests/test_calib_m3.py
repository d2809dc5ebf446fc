"""Streaming on the device equals the batch fit from Python.

csrc/pf_calib.c, in the Cortex-M3 image of tests/firmware.py
(arm-none-eabi-gcc -O2, soft float, the project's numerics flags), is run
one sample at a time in the emulator (the image's own machine code), exactly
as firmware would call it. The accumulator bytes after every sample stream
and the solved parameters must be bit-identical to what pyfusion computes on
the host from the same samples: the C uses only exactly rounded float
operations and integer arithmetic, with -ffp-contract=off on both sides.

Instruction counts of the calls (exact, deterministic under the emulator)
are asserted as budgets.
"""
import struct

import numpy as np
import pytest

import pyfusion
from pyfusion import _calib, sim

pytestmark = pytest.mark.firmware


class Device:
    """The image in the emulator with the calls these tests make: r0 as a
    signed status and the call's instruction count."""

    def __init__(self, m):
        self.m = m
        m.reset_ram()

    def alloc(self, nbytes):
        """nbytes of zeroed emulator memory (as the struct padding the host
        build has)."""
        return self.m.alloc(nbytes, bytes(nbytes))

    def write(self, addr, data):
        self.m.uc.mem_write(addr, bytes(data))

    def read(self, addr, n):
        return bytes(self.m.uc.mem_read(addr, n))

    def call(self, fn, *args):
        r = self.m.call(fn, *args, count="block", paint=False)
        return (r.ret - (1 << 32) if r.ret & 0x80000000 else r.ret), r.instr


@pytest.fixture
def device(m3):
    return Device(m3)


def f32bits(x):
    return struct.unpack("<I", struct.pack("<f", float(x)))[0]


def fit_params(centre=(0.0, 0.0, 0.0), radius=float("nan"), reject=float("nan")):
    return struct.pack("<5f", *centre, radius, reject)


def solve_params(field=1.0, min_samples=0, min_cov=0.1, max_cond=1e4, iterations=8, max_rms_pct=5.0):
    return struct.pack("<fIffIf", field, min_samples, min_cov, max_cond, iterations, max_rms_pct)


def test_stream_on_device_equals_python_batch(device):
    raw, _, _ = sim.acc_rest_counts(12, n=500)
    m = raw.astype(np.float32)
    m[100, 0] = -4096.0          # an overflow row, rejected by the device too
    a = device.alloc(_calib.FIT_STATE_SIZE)
    p = device.alloc(20)
    device.write(p, fit_params(reject=-4096.0))  # 20 bytes
    assert device.call("pf_calib_fit_init", a, p)[0] == 0
    host = _calib.FitCore(0.0, 0.0, 0.0, float("nan"), -4096.0)
    counts = []
    for k, row in enumerate(m):
        st, n = device.call("pf_calib_fit_add", a, *(f32bits(v) for v in row))
        counts.append(n)
        assert st == host.add(*row)
        if k % 97 == 0 or k == len(m) - 1:  # the state, byte for byte, as it streams
            assert device.read(a, _calib.FIT_STATE_SIZE) == host.state_bytes()
    assert st == 0 and host.n_overflow == 1
    sp = device.alloc(24)
    device.write(sp, solve_params())
    out = device.alloc(128)
    st, n_sph = device.call("pf_calib_sphere_solve", a, sp, out)
    assert st == 0
    dev = np.frombuffer(device.read(out, 24), dtype="<f4")
    batch = pyfusion.fit_sphere(m, reject=-4096, prior=((0.0, 0.0, 0.0), 0.0))
    np.testing.assert_array_equal(dev, np.r_[batch.offset, batch.gain].astype(np.float32))
    q = np.frombuffer(device.read(out + 24, 20), dtype="<f4")
    assert q[0] == np.float32(batch.quality.rms_pct) and q[1] == np.float32(batch.quality.coverage)

    st, n_ell = device.call("pf_calib_ellipsoid_solve", a, sp, out)
    assert st == 0
    dev = np.frombuffer(device.read(out, 48), dtype="<f4")
    ell = pyfusion.fit_ellipsoid(m, reject=-4096, prior=((0.0, 0.0, 0.0), 0.0))
    np.testing.assert_array_equal(dev[:3], ell.offset.astype(np.float32))
    np.testing.assert_array_equal(dev[3:12].reshape(3, 3), ell.matrix.astype(np.float32))

    # Budgets: per sample 31 float multiplies and 38 adds of the monomial
    # sums; each solve a few hundred thousand instructions (10x10 moment
    # matrix, Jacobi, Cholesky, Gauss-Newton): a few ms at 72 MHz, once per
    # calibration.
    per_sample = int(np.median(counts))
    assert per_sample < 6000, per_sample
    assert n_sph < 1_500_000 and n_ell < 3_000_000, (n_sph, n_ell)


def test_gyro_stream_on_device_equals_python(device):
    raw = sim.gyro_rest_counts(13, n=400)
    c = device.alloc(_calib.GYRO_STATE_SIZE)
    p = device.alloc(12)
    device.write(p, struct.pack("<IfI", 0, 0.25, 200))
    assert device.call("pf_calib_gyro_init", c, p)[0] == 0
    host = _calib.GyroCore(0, 0.25, 200)
    counts = []
    for row in raw:
        st, n = device.call("pf_calib_gyro_add", c, *(int(v) for v in row))  # AAPCS: sign-extended
        counts.append(n)
        assert st == host.add(*row) == 0
    assert device.read(c, _calib.GYRO_STATE_SIZE) == host.state_bytes()
    out = device.alloc(32)
    st, n_solve = device.call("pf_calib_gyro_solve", c, out)
    assert st == 0
    dev = np.frombuffer(device.read(out, 28), dtype="<f4")
    cal = pyfusion.calibrate_gyro(raw)
    np.testing.assert_array_equal(dev[:3], cal.bias_lsb.astype(np.float32))
    assert dev[3] == np.float32(cal.gain_rad_s_lsb)
    assert int(np.median(counts)) < 200 and n_solve < 20_000


def test_refused_solve_writes_nothing(device):
    # "Nothing partial applied": a refused solve leaves the caller's
    # calibration untouched, so firmware keeps using its previous constants.
    a = device.alloc(_calib.FIT_STATE_SIZE)
    p = device.alloc(20)
    device.write(p, fit_params())
    device.call("pf_calib_fit_init", a, p)
    for row in np.tile([[100.0, -200.0, 16000.0]], (300, 1)).astype(np.float32):  # one pose
        device.call("pf_calib_fit_add", a, *(f32bits(v) for v in row))
    sp = device.alloc(24)
    device.write(sp, solve_params())
    out = device.alloc(128)
    pattern = bytes(range(128))
    for fn in ("pf_calib_sphere_solve", "pf_calib_ellipsoid_solve"):
        device.write(out, pattern)
        st, _ = device.call(fn, a, sp, out)
        assert st == _calib.STATUS_CODES["E_CALIB_SINGULAR"]
        assert device.read(out, 128) == pattern
    g = device.alloc(_calib.GYRO_STATE_SIZE)
    device.write(p, struct.pack("<IfI", 0, 0.25, 200))
    device.call("pf_calib_gyro_init", g, p)
    for k in range(300):
        device.call("pf_calib_gyro_add", g, 131 * (k % 2) * 5, k % 3, k % 5)  # 2.5 deg/s std: moving
    device.write(out, pattern)
    assert device.call("pf_calib_gyro_solve", g, out)[0] == _calib.STATUS_CODES["E_CALIB_MOTION"]
    assert device.read(out, 128) == pattern
