"""Shared test set-up: the tests directory on sys.path (reference.py,
trajectory.py, ...) and the emulated Cortex-M3 fixtures used by every
firmware test module."""
import fcntl
import os
import shutil
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
FW = os.path.join(ROOT, "bench", "cortex_m3")
sys.path.insert(0, HERE)
sys.path.insert(0, FW)


def need(ok, what):
    """Skip when a tool is missing locally; fail under CI=true, where
    .ci/sysdeps.sh and the 'firmware' extra must have installed it."""
    if not ok:
        if os.environ.get("CI") == "true":
            pytest.fail("%s is required in CI (.ci/sysdeps.sh, extra 'firmware')" % what)
        pytest.skip("%s not available" % what)


@pytest.fixture(scope="module")
def fw():
    """The firmware images built (make -C bench/cortex_m3, serialised with a
    lock: other test sessions may build in the same tree) and the harness
    modules (m3run, m3bench)."""
    need(shutil.which("arm-none-eabi-gcc"), "arm-none-eabi-gcc")
    try:
        import capstone  # noqa: F401
        import elftools  # noqa: F401
        import unicorn  # noqa: F401
    except ImportError:
        need(False, "unicorn, capstone and pyelftools")
    os.makedirs(os.path.join(FW, "build"), exist_ok=True)
    with open(os.path.join(FW, "build", ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        subprocess.run(["make", "-s", "-C", FW], check=True)
    import m3bench
    import m3run
    return m3run, m3bench


@pytest.fixture(scope="module")
def m3(fw):
    """The -O2 STM32F103 image under Unicorn."""
    m3run, m3bench = fw
    return m3run.M3(m3bench.elf_path("O2"))


def fw_batch(m, gyr, acc, mag, use_mag, dt, entry="bench_run_batch"):
    """A whole trace through the firmware's batch shim (`entry`) in one call
    with no hooks: init with (dt, alpha 0.01, dip from the first sample), then
    the batch. Returns (q (N, 4) float32, status (N,) int8)."""
    import numpy as np

    m.reset_ram()
    f = m.alloc(1024)
    inb, outb = m.alloc(64), m.alloc(64)
    m.write(inb, [dt, 0.01, np.nan], np.float32)
    assert m.call("bench_fusion_init", f, inb, outb, paint=False).ret == 0
    return fw_run_batch(m, f, gyr, acc, mag, use_mag, entry)


def fw_run_batch(m, f, gyr, acc, mag, use_mag, entry="bench_run_batch"):
    """The trace through the batch shim `entry` (a pf_bench_batch_t of
    bench.h) on the firmware filter state at address f, already
    initialised. Returns (q (N, 4) float32, status (N,) int8)."""
    import numpy as np

    n = len(gyr)
    bufs = [m.alloc_array(a, np.float32) for a in (gyr, acc, mag)]
    um = m.alloc_array(use_mag, np.uint8)
    q_out, st_out = m.alloc(16 * n), m.alloc(n)
    batch = m.alloc_array(np.array(bufs + [um, q_out, st_out, n], np.uint32), np.uint32)
    m.call(entry, f, batch, paint=False)
    return m.read(q_out, 4 * n, np.float32).reshape(n, 4), m.read(st_out, n, np.int8)
