"""The firmware tests' interface to the Cortex-M3 images.

The images are those of bench/cortex_m3 (startup code, linker scripts, the
shims of bench_shims.c / bench_modules.c around every C entry point), built
by its Makefile; they run under Unicorn through the emulator library
bench/cortex_m3/m3run.py (the benchmark table m3bench.py uses the same
library; no test depends on that table) and, for the cross-check, under
QEMU (m3qemu.py). Input traces come from bench/cortex_m3/traces.py.

    require()                 skip (fail under CI=true) without the toolchain
    build(fixed=False)        make the images (PF_FIXED=1: build/fixed)
    load(opt, board, fixed)   an image in the emulator (an m3run.M3)
    traces, m3qemu            the input traces and the QEMU runner
    paper_init / robust_init  pf_fusion_init in the emulator, a state address
    run_batch / batch         a whole trace through a batch shim in one call
    count(m, shim, rows, ...) instructions, status and stack per call
"""
import fcntl
import os
import struct
import subprocess
import sys
from collections import namedtuple

import numpy as np

from conftest import need
from pyfusion import _fusion

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
FW = os.path.join(ROOT, "bench", "cortex_m3")
sys.path.insert(0, FW)

import m3qemu  # noqa: E402,F401  (the QEMU runner: qemu_path, run, parse, ticks_to_insns)
import traces  # noqa: E402,F401  (the input traces: trace, recording, vector, VEC_N)

BUILD = os.path.join(FW, "build")
FIXED_BUILD = os.path.join(BUILD, "fixed")


def require():
    """The cross compiler and the emulator's Python packages."""
    need("arm-none-eabi-gcc")
    try:
        import capstone  # noqa: F401
        import elftools  # noqa: F401
        import unicorn  # noqa: F401
    except ImportError:
        need("unicorn, capstone and pyelftools", False)


def build(fixed=False):
    """make -C bench/cortex_m3 (the default PF_FIXED=0 images in build/, or
    with fixed the PF_FIXED=1 variant in build/fixed), serialised with a
    lock: other test sessions may build in the same tree. Returns the
    build directory."""
    os.makedirs(BUILD, exist_ok=True)
    extra = ["B=build/fixed", "FIXED=1"] if fixed else []
    with open(os.path.join(BUILD, ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        subprocess.run(["make", "-s", "-C", FW, *extra], check=True)
    return FIXED_BUILD if fixed else BUILD


def elf_path(opt="O2", board="stm32f103", fixed=False):
    import m3run
    return m3run.image_path(opt, board, FIXED_BUILD if fixed else BUILD)


def load(opt="O2", board="stm32f103", fixed=False):
    """The image (-O2 or -Os; stm32f103 or qemu_an385) in the emulator."""
    import m3run
    return m3run.M3(elf_path(opt, board, fixed))


def flash_by_module(opt="O2", fixed=False):
    """{module: {'text', 'rodata', 'data', 'bss'}} bytes of the image's map file."""
    import m3run
    return m3run.flash_by_module(elf_path(opt, fixed=fixed).replace(".elf", ".map"))


def ret_f32(ret):
    """A call's r0 as the float32 it holds."""
    return np.uint32(ret).view(np.float32)


# ---- filter state in the emulator ------------------------------------------------

def paper_init(m, dt, alpha=0.01, incl=float("nan")):
    """bench_fusion_init (the paper mode: dt, alpha, dip; NaN: from the
    first sample) on fresh RAM; the state's address."""
    m.reset_ram()
    f = m.alloc(1024)
    inb, outb = m.alloc(64), m.alloc(64)
    m.write(inb, [dt, alpha, incl], np.float32)
    assert m.call("bench_fusion_init", f, inb, outb, paint=False).ret == 0
    return f


def robust_params(dt):
    """pf_fusion_params_t for the robust mode with the default tuning,
    packed in header order (dt_s, mode, the paper's params, the robust
    mode's: 4-byte fields, floats but the uint32 mode)."""
    d = _fusion.DEFAULT_PARAMS
    out = struct.pack("<fI", dt, _fusion.MODE_ROBUST)
    out += struct.pack("<ff", d["paper"]["alpha"], d["paper"]["inclination_rad"])
    out += b"".join(struct.pack("<f", v) for v in d["robust"].values())
    return out


def robust_init(m, dt):
    """pf_fusion_init itself in the emulator with robust_params(dt): the
    coefficients are derived on the chip. The state's address (RAM is not
    reset: the caller decides)."""
    f = m.alloc(1024)
    p = m.alloc(128, robust_params(dt))
    assert m.call("pf_fusion_init", f, p, paint=False).ret == 0
    return f


def run_batch(m, f, gyr, acc, mag, use_mag, entry="bench_run_batch"):
    """The trace through the batch shim `entry` (a pf_bench_batch_t of
    bench.h) on the initialised filter state at address f, in one call with
    no hooks. Returns (q (N, 4) float32, status (N,) int8)."""
    n = len(gyr)
    bufs = [m.alloc_array(a, np.float32) for a in (gyr, acc, mag)]
    um = m.alloc_array(use_mag, np.uint8)
    q_out, st_out = m.alloc(16 * n), m.alloc(n)
    batch = m.alloc_array(np.array(bufs + [um, q_out, st_out, n], np.uint32), np.uint32)
    m.call(entry, f, batch, paint=False)
    return m.read(q_out, 4 * n, np.float32).reshape(n, 4), m.read(st_out, n, np.int8)


def batch(m, gyr, acc, mag, use_mag, dt, entry="bench_run_batch"):
    """paper_init(m, dt), then run_batch."""
    return run_batch(m, paper_init(m, dt), gyr, acc, mag, use_mag, entry)


def host_batch(core, gyr, acc, mag, use_mag, dt, mode="paper"):
    """The same trace through the host extension `core` (_fusion or
    _fusion_fx) initialised as paper_init / robust_init do: (q, status,
    flags, final state bytes)."""
    m = core.MODE_PAPER if mode == "paper" else core.MODE_ROBUST
    c = core.FusionCore(float(dt), 0.01, float("nan"), mode=m)
    n = len(gyr)
    q = np.zeros((n, 4), np.float32)
    st = np.zeros(n, np.int8)
    bias = np.zeros((n, 3), np.float32)
    flags = np.zeros(n, np.uint32)
    c.update_batch_diag(gyr, acc, mag, use_mag, q, st, bias, flags)
    return q, st, flags, c.state_bytes()


# ---- instruction counts ------------------------------------------------------------

Counts = namedtuple("Counts", "instr status stack cycles out profile")


def count(m, shim, rows, target=None, init=None, init_in=(), mode="block", limit=None):
    """Calls shim(ctx, in, out) once per row of `rows` (the bytes of `in`),
    counting the instructions of `target` (default: the shim) and all it
    calls, after init(ctx, init_in) when given (on fresh RAM). Returns
    Counts: instr, status (signed r0), stack (largest, bytes), cycles (the
    timing model's (min, typ, max) estimates), out (the first four floats
    of `out` after each call), profile ({function: instructions} per call);
    None when the image lacks the shim or the target."""
    import m3run
    if not (m.has(shim) and m.has(target or shim)):
        return None
    rows = rows if limit is None else rows[:limit]
    m.reset_ram()
    ctx = m.alloc(4096)
    if init is not None:
        inb, outb = m.alloc(256), m.alloc(512)
        m.write(inb, init_in, np.float32)
        m.call(init, ctx, inb, outb)
    rs, outs = m.call_rows(shim, ctx, rows, count=mode, target=target)
    return Counts(np.array([r.instr for r in rs]), np.array([m3run.s32(r.ret) for r in rs]),
                  max(r.stack_bytes for r in rs), np.array([r.cycles for r in rs]), outs,
                  [r.profile for r in rs])


def rows(*cols):
    """float32 rows of the columns side by side (each (N,) or (N, k))."""
    n = len(cols[0])
    return np.ascontiguousarray(np.hstack([np.asarray(c, np.float32).reshape(n, -1) for c in cols]))


def trace_inputs(n):
    """The first n samples of the benchmark trace (traces.trace) and what
    the per-call shims take besides: dt (float32), the host paper filter's
    attitudes q after each sample and q_prev before it, the gyro step's
    dt / 2, its attitudes q_gyr (host kernel, bit-identical to the chip's)
    and the dip of the first sample as (sin I, cos I) (a^.h^ = -sin I)."""
    gyr, acc, mag, _, rate = traces.trace(n)
    dt = np.float32(1.0 / rate)
    q, _, _, _ = host_batch(_fusion, gyr, acc, mag, np.ones(n, np.uint8), dt)
    q_prev = np.vstack([[1, 0, 0, 0], q[:-1]]).astype(np.float32)
    half_dt = np.float32(_fusion.FusionCore(float(dt), 0.01, float("nan"),
                                            mode=_fusion.MODE_PAPER).half_dt_s)
    q_gyr = np.zeros((n, 4), np.float32)
    _fusion.gyro_step(q_prev, gyr, float(half_dt), q_gyr)
    a0, h0 = acc[0].astype(np.float64), mag[0].astype(np.float64)
    k = a0.dot(h0) / np.linalg.norm(a0) / np.linalg.norm(h0)
    return dict(gyr=gyr, acc=acc, mag=mag, dt=dt, n=n, q=q, q_prev=q_prev, half_dt=half_dt,
                q_gyr=q_gyr, sin_cos_i=[-k, np.sqrt(1 - k * k)])


def spoil(gyr, acc, mag, use_mag, rng, kinds, n_bad=60, start=100, mark_mag=False):
    """Injects n_bad bad samples at random rows from `start` on, cycling
    through `kinds`: "gyr nan" (one axis), "gyr fast" (40 rad/s), "acc zero",
    "acc inf" (one axis), "mag nan" (one axis), "mag inf" (y), "mag zero",
    "mag parallel" (3 acc). mark_mag: the magnetometer rows are 9-axis steps."""
    n = len(gyr)
    for k, i in enumerate(rng.choice(np.arange(start, n), n_bad, replace=False)):
        kind = kinds[k % len(kinds)]
        if kind == "gyr nan":
            gyr[i, k % 3] = np.nan
        elif kind == "gyr fast":
            gyr[i] = 40.0
        elif kind == "acc zero":
            acc[i] = 0
        elif kind == "acc inf":
            acc[i, k % 3] = np.inf
        elif kind == "mag nan":
            mag[i, k % 3] = np.nan
        elif kind == "mag inf":
            mag[i, 1] = np.inf
        elif kind == "mag zero":
            mag[i] = 0
        elif kind == "mag parallel":
            mag[i] = acc[i] * 3
        else:
            raise ValueError(kind)
        if mark_mag and kind.startswith("mag"):
            use_mag[i] = 1


def long_trace(n=12000):
    """n samples of the benchmark trace with a quarter of 6-axis rows (the
    magnetometer slower than the IMU) and 60 injected bad samples of every
    kind, so every status path and both update functions run:
    (gyr, acc, mag, use_mag, dt float32)."""
    gyr, acc, mag, use_mag, rate = traces.trace(n, mag_every=1)
    rng = np.random.default_rng(3)
    use_mag[rng.random(n) < 0.25] = 0
    spoil(gyr, acc, mag, use_mag, rng, ("gyr nan", "acc zero", "mag inf", "mag parallel",
                                        "mag zero", "gyr fast"))
    return gyr, acc, mag, use_mag, np.float32(1.0 / rate)


def euler_batch(m, q, entry="bench_euler_batch"):
    """The Euler batch shim `entry` over the attitudes q (N, 4) in one call:
    (N, 3) float32 roll, pitch, yaw."""
    q = np.ascontiguousarray(q, np.float32)
    m.reset_ram()
    qa = m.alloc_array(q, np.float32)
    out = m.alloc(12 * len(q))
    m.call(entry, qa, out, len(q), paint=False)
    return m.read(out, 3 * len(q), np.float32).reshape(-1, 3)
