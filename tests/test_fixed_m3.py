"""The fixed-point paper mode (PF_FIXED) as Cortex-M3 firmware: bit-identical
to the host build (pyfusion._fusion_fx, compiled with PF_FIXED=1) and within
its instruction budgets.

The firmware image of bench/cortex_m3 is built with the default PF_FIXED=0
and holds the fixed entry points as well (bench_modules.c calls
pf_fusion_fx_update / _update_imu the way pf_fusion.c dispatches to them
with PF_FIXED=1, and pf_euler_fx_from_quat). Without the cross compiler or
the 'firmware' extra these tests skip, except with CI=true, where they fail.
"""
import fcntl
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import fw_batch

from pyfusion import _fusion_fx

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FW = os.path.join(ROOT, "bench", "cortex_m3")
sys.path.insert(0, FW)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
pytestmark = pytest.mark.firmware

# Median instructions per call over BUDGET_N samples of the benchmark trace
# (bench/cortex_m3/traces.py), -O2, conversions of the float inputs, state
# and outputs included. The budgets are the targets (heading: the
# measured count plus 5 %); measured 1,190 / 923 / 552 / 254.
BUDGET_N = 120
BUDGETS = {
    "bench_fx_update": 1300,      # paper 9-axis
    "bench_fx_update_imu": 1000,  # paper 6-axis
    "bench_fx_euler": 600,        # ZYX Euler, eq. (20)
    "bench_fx_heading": 267,
}


# fixtures fw and m3, and need(), are in conftest.py


def _trace():
    """tests/test_firmware.py's long trace (a real recording, or its
    synthetic stand-in, with injected bad samples and 6-axis rows)."""
    import test_firmware
    return test_firmware._long_trace()


def _host_batch(gyr, acc, mag, use_mag, dt):
    core = _fusion_fx.FusionCore(float(dt), 0.01, float("nan"), mode=_fusion_fx.MODE_PAPER)
    n = len(gyr)
    q = np.zeros((n, 4), np.float32)
    st = np.zeros(n, np.int8)
    core.update_batch(gyr, acc, mag, use_mag, q, st)
    return q, st


def _fw_batch(m, gyr, acc, mag, use_mag, dt):
    """bench_fx_run_batch: the whole trace in one firmware call, no hooks."""
    return fw_batch(m, gyr, acc, mag, use_mag, dt, entry="bench_fx_run_batch")


@pytest.mark.parametrize("opt", ["O2", "Os"])
def test_fixed_firmware_bit_identical_to_host(fw, opt):
    """12,000 samples (bad samples, 6-axis rows and the float first sample
    included) in one firmware call: every quaternion bit-identical to the
    PF_FIXED=1 host build's, every status equal. Integer code with
    fixed-width types only, and the float parts are exactly rounded
    operations, so the stated bound is 0 ulp."""
    m3run, m3bench = fw
    m = m3run.M3(m3bench.elf_path(opt))
    gyr, acc, mag, use_mag, dt = _trace()
    q_fw, st_fw = _fw_batch(m, gyr, acc, mag, use_mag, dt)
    q_host, st_host = _host_batch(gyr, acc, mag, use_mag, dt)
    assert len(set(st_host.tolist())) >= 4
    np.testing.assert_array_equal(st_fw, st_host)
    np.testing.assert_array_equal(q_fw.view(np.uint32), q_host.view(np.uint32))


def test_fixed_firmware_euler_bit_identical_to_host(fw, m3):
    gyr, acc, mag, use_mag, dt = _trace()
    q, _ = _host_batch(gyr, acc, mag, use_mag, dt)
    s = np.float32(np.sqrt(0.5))
    extra = np.array([[s, 0, s, 0], [s, 0, -s, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 1, 0, 0],
                      [-1, 0, 0, 0], [np.nan, 0, 0, 0]], np.float32)
    q = np.ascontiguousarray(np.vstack([q, extra]))
    host = np.zeros((len(q), 3), np.float32)
    _fusion_fx.euler_from_quat(q, host)
    m3.reset_ram()
    qa = m3.alloc_array(q, np.float32)
    out = m3.alloc(12 * len(q))
    m3.call("bench_fx_euler_batch", qa, out, len(q), paint=False)
    fwv = m3.read(out, 3 * len(q), np.float32).reshape(-1, 3)
    np.testing.assert_array_equal(fwv.view(np.uint32), host.view(np.uint32))


@pytest.fixture(scope="module")
def counts(fw, m3):
    m3run, m3bench = fw
    d = m3bench.make_data(BUDGET_N)
    return {row.shim: m3bench.run_row(m3, row, d) for row in m3bench.ROWS if row.shim in BUDGETS}


@pytest.mark.parametrize("shim", sorted(BUDGETS))
def test_fixed_instruction_budget(counts, shim):
    r = counts[shim]
    assert r is not None, "%s missing from the image" % shim
    assert np.all(r.status == 0)
    med = float(np.median(r.instr))
    assert med <= BUDGETS[shim], (shim, med)


def test_fixed_is_much_cheaper_than_float(fw, m3, counts):
    """The point of PF_FIXED: at most a quarter of the float path's median
    (9-axis 6,270, 6-axis 5,718, Euler 2,962 at the time of writing)."""
    m3run, m3bench = fw
    d = m3bench.make_data(BUDGET_N)
    rows = {row.shim: row for row in m3bench.ROWS}
    for fl, fx in (("bench_update", "bench_fx_update"), ("bench_update_imu", "bench_fx_update_imu"),
                   ("bench_euler", "bench_fx_euler")):
        r = m3bench.run_row(m3, rows[fl], d)
        assert np.median(counts[fx].instr) < 0.25 * np.median(r.instr), (fx, fl)


# ---- the whole firmware built with PF_FIXED=1 ---------------------------------

@pytest.fixture(scope="module")
def fixed_image(fw):
    """bench/cortex_m3 built again with -DPF_FIXED=1 (the Makefile's variant
    build, in build/fixed): here pf_fusion_update / _update_imu and
    pf_euler_from_quat themselves dispatch to the fixed-point code, as a
    firmware built with the option would."""
    m3run, m3bench = fw
    with open(os.path.join(FW, "build", ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        subprocess.run(["make", "-s", "-C", FW, "B=build/fixed", "FIXED=1"],
                       check=True)
    return os.path.join(FW, "build", "fixed")


def test_pf_fixed_image_dispatch_bit_identical_to_host(fw, fixed_image):
    """bench_run_batch (the public pf_fusion_update / _update_imu) and
    bench_euler_batch (pf_euler_from_quat) in the PF_FIXED=1 image: bit for
    bit the host PF_FIXED=1 build."""
    m3run, m3bench = fw
    m = m3run.M3(os.path.join(fixed_image, "stm32f103_O2.elf"))
    gyr, acc, mag, use_mag, dt = _trace()
    n = len(gyr)
    m.reset_ram()
    f = m.alloc(1024)
    inb, outb = m.alloc(64), m.alloc(64)
    m.write(inb, [dt, 0.01, np.nan], np.float32)
    assert m.call("bench_fusion_init", f, inb, outb, paint=False).ret == 0
    bufs = [m.alloc_array(a, np.float32) for a in (gyr, acc, mag)]
    um = m.alloc_array(use_mag, np.uint8)
    q_out, st_out = m.alloc(16 * n), m.alloc(n)
    batch = m.alloc_array(np.array(bufs + [um, q_out, st_out, n], np.uint32), np.uint32)
    m.call("bench_run_batch", f, batch, paint=False)
    q_fw = m.read(q_out, 4 * n, np.float32).reshape(n, 4)
    q_host, st_host = _host_batch(gyr, acc, mag, use_mag, dt)
    np.testing.assert_array_equal(m.read(st_out, n, np.int8), st_host)
    np.testing.assert_array_equal(q_fw.view(np.uint32), q_host.view(np.uint32))
    host = np.zeros((n, 3), np.float32)
    _fusion_fx.euler_from_quat(q_host, host)
    m.reset_ram()
    qa = m.alloc_array(q_host, np.float32)
    out = m.alloc(12 * n)
    m.call("bench_euler_batch", qa, out, n, paint=False)
    np.testing.assert_array_equal(m.read(out, 3 * n, np.float32).reshape(-1, 3).view(np.uint32),
                                  host.view(np.uint32))


def test_pf_fixed_image_public_functions_within_budget(fw, fixed_image):
    """The same budgets for the public functions of the PF_FIXED=1 image
    (pf_fusion_update etc. counted, the dispatch included)."""
    m3run, m3bench = fw
    m = m3run.M3(os.path.join(fixed_image, "stm32f103_O2.elf"))
    d = m3bench.make_data(BUDGET_N)
    rows = {row.shim: row for row in m3bench.ROWS}
    for shim, budget in (("bench_update", BUDGETS["bench_fx_update"]),
                         ("bench_update_imu", BUDGETS["bench_fx_update_imu"]),
                         ("bench_euler", BUDGETS["bench_fx_euler"])):
        r = m3bench.run_row(m, rows[shim], d)
        assert np.median(r.instr) <= budget, (shim, np.median(r.instr))
