"""Run the firmware's main under Debian's qemu-system-arm and read its report.

QEMU 7.2's mps2-an385 (Cortex-M3) with `-icount shift=10` executes one
instruction every 2^10 ns of virtual time, and SysTick (processor clock,
25 MHz on this board) counts that virtual time: every measured window of
N instructions reads 1024 N / 40 = 25.6 N ticks, up to the one tick the
window's start and end fall between. So N = round(ticks / 25.6), exactly.
(DWT CYCCNT reads 0 in QEMU 7.2; SysTick is the counter that works.)

The image is build/qemu_an385_<opt>.elf: the same objects as the STM32F103
image, linked for the board's memory map (code at 0 instead of 0x08000000).
"""
import os
import shutil
import subprocess

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ICOUNT_SHIFT = 10
SYSCLK_HZ = 25_000_000  # mps2-an385 SYSCLK
TICKS_PER_INSN = (2 ** ICOUNT_SHIFT) * SYSCLK_HZ / 1e9  # 25.6


def qemu_path():
    return shutil.which("qemu-system-arm")


def run(elf, timeout=60):
    """The semihosting lines main prints (QEMU writes them to stderr)."""
    cmd = [qemu_path() or "qemu-system-arm", "-M", "mps2-an385", "-nographic", "-monitor", "none",
           "-serial", "none", "-icount", "shift=%d" % ICOUNT_SHIFT,
           "-semihosting-config", "enable=on,target=native", "-kernel", elf]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if p.returncode != 0:
        raise RuntimeError("qemu failed (%d): %s" % (p.returncode, p.stderr[-2000:]))
    return (p.stdout + p.stderr).splitlines()


def parse(lines):
    """main's report -> (ticks[slot][i] as int array, q bits (N, 4) uint32,
    status (N,) int32). Lines: 'T slot t*8', 'Q i status w x y z', 'E'."""
    ticks, q, st = {}, {}, {}
    ended = False
    for ln in lines:
        f = ln.split()
        if not f:
            continue
        if f[0] == "T":
            ticks.setdefault(int(f[1], 16), []).extend(int(x, 16) for x in f[2:])
        elif f[0] == "Q":
            i = int(f[1], 16)
            st[i] = np.int32(np.uint32(int(f[2], 16)).view(np.int32))
            q[i] = [int(x, 16) for x in f[3:7]]
        elif f[0] == "E":
            ended = True
    if not ended:
        raise RuntimeError("firmware report incomplete:\n" + "\n".join(lines[-5:]))
    n = len(q)
    t = np.array([ticks[k] for k in sorted(ticks)], dtype=np.int64)
    return t, np.array([q[i] for i in range(n)], dtype=np.uint32), np.array(
        [st[i] for i in range(n)], dtype=np.int32)


def ticks_to_insns(ticks):
    """QEMU SysTick ticks -> instructions, and the largest distance of
    ticks / 25.6 from an integer (below 0.05 when the clock model holds)."""
    x = np.asarray(ticks, dtype=np.float64) / TICKS_PER_INSN
    n = np.rint(x).astype(np.int64)
    return n, float(np.max(np.abs(x - n))) if x.size else 0.0
