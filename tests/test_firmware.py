"""The C module as STM32F103 firmware: the image, the instruction counter, the
QEMU cross-check, bit-identity with the host build, and instruction budgets.

The firmware is bench/cortex_m3 (startup, linker scripts, harness), built
with arm-none-eabi-gcc -mcpu=cortex-m3 -mthumb, newlib-nano and the project's
csrc/numerics.flags. Its machine code runs under Unicorn and, for the
cross-check, under Debian's qemu-system-arm (tests/firmware.py).

Without the cross compiler, QEMU or the 'firmware' extra these tests skip,
except with CI=true, where they fail.
"""
import os

import firmware
import numpy as np
import pytest
from conftest import ROOT, need

from pyfusion import _fusion

pytestmark = pytest.mark.firmware

# ---- budgets: median instructions over the first BUDGET_N samples of the
# trace (bench/cortex_m3/traces.py), -O2. Deterministic; a regression fails.
# Set from the measured figures (bench/results/cortex_m3.md) plus 2 % margin
# for harmless code-generation changes (Euler: the target itself); lower them
# when the code gets faster.
BUDGET_N = 120
BUDGETS = {
    "bench_update": 6395,      # measured 6,270 (target 6,000: see bench/results/cortex_m3.md)
    "bench_update_imu": 5835,  # measured 5,718
    "bench_gyro_step": 1600,   # measured 1,566
    "bench_accmag": 3660,      # measured 3,588 (pf_paper_accmag)
    "bench_interp": 1395,      # measured 1,368 (pf_paper_interp)
    "bench_euler": 3000,       # measured 2,962; the target is 3,000
}
BUDGET_STACK_UPDATE = 512   # bytes, painted high-water of pf_fusion_update (measured 396)
BUDGET_FUSION_TEXT = 10240  # bytes of pf_fusion.o .text at -O2 (target 4096: see report)

# What each shim counts: (function counted, init shim or None, its input(d),
# the per-call input rows(d)); d is firmware.trace_inputs(n).
PAPER_INIT = ("bench_fusion_init", lambda d: [d["dt"], 0.01, np.nan])
SHIMS = {
    "bench_update": ("pf_fusion_update", *PAPER_INIT,
                     lambda d: firmware.rows(d["gyr"], d["acc"], d["mag"])),
    "bench_update_imu": ("pf_fusion_update_imu", *PAPER_INIT,
                         lambda d: firmware.rows(d["gyr"], d["acc"])),
    "bench_gyro_step": ("pf_paper_gyro_step", None, None,
                        lambda d: firmware.rows(d["q_prev"], d["gyr"], np.full(d["n"], d["half_dt"]))),
    "bench_accmag": ("pf_paper_accmag", "bench_ref_from_dip", lambda d: d["sin_cos_i"],
                     lambda d: firmware.rows(d["acc"], d["mag"])),
    "bench_interp": ("pf_paper_interp", None, None,
                     lambda d: firmware.rows(d["q_gyr"], d["q_am_fw"], np.full(d["n"], 0.01))),
    "bench_euler": ("pf_euler_from_quat", None, None, lambda d: firmware.rows(d["q"])),
}


def shim_counts(m, shim, d, mode="block", limit=None):
    """firmware.count of one SHIMS entry over the inputs d."""
    target, init, init_in, rows = SHIMS[shim]
    return firmware.count(m, shim, rows(d), target, init, init_in(d) if init else (), mode, limit)


def _host_batch(gyr, acc, mag, use_mag, dt):
    q, st, _, _ = firmware.host_batch(_fusion, gyr, acc, mag, use_mag, dt)
    return q, st


def _fw_batch(m, gyr, acc, mag, use_mag, dt):
    """bench_run_batch: the whole trace in one firmware call, no hooks."""
    return firmware.batch(m, gyr, acc, mag, use_mag, dt, entry="bench_run_batch")


# ---- the image -------------------------------------------------------------

def test_image_layout(fw, m3):
    """Vector table at the start of flash: initial SP = top of the 64 KB SRAM,
    reset handler in flash (Thumb bit set); .data/.bss fit below the 8 KB
    stack; map files exist for both optimisation levels."""
    sp, reset = (int(x) for x in np.frombuffer(m3._flash[:8], "<u4"))
    assert m3.flash_base == 0x08000000
    assert sp == 0x20000000 + 64 * 1024 == m3.sym("_estack")
    assert reset & 1 and (reset & ~1) == m3.sym("Reset_Handler")
    assert m3.sym("_ebss") <= m3.sym("_sstack")
    for opt in ("O2", "Os"):
        assert os.path.exists(fw.elf_path(opt).replace(".elf", ".map"))


def test_no_double_precision(fw):
    """No double-precision soft-float helper and no double libm function in
    any image: every float operation stays single precision."""
    double_libm = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sqrt", "exp", "log",
                   "pow", "floor", "ceil", "fabs", "fmod", "hypot"}
    for opt in ("O2", "Os"):
        m = fw.load(opt)
        bad = sorted(s for s in m.symbols if s.startswith("__aeabi_d") or s in double_libm
                     or s.startswith(("__adddf", "__muldf", "__divdf", "__extendsfdf",
                                      "__truncdfsf")))
        assert bad == [], (opt, bad)


def test_module_built_with_numerics_flags(fw):
    """The module objects were compiled with csrc/numerics.flags (gcc records
    its command line, less the -D options, in DW_AT_producer)."""
    from elftools.elf.elffile import ELFFile
    flags = open(os.path.join(ROOT, "csrc", "numerics.flags")).read().split()
    for opt in ("O2", "Os"):
        for obj in ("pf_fusion.o", "pf_euler.o"):
            with open(os.path.join(fw.BUILD, opt, obj), "rb") as fh:
                cu = next(ELFFile(fh).get_dwarf_info().iter_CUs())
                producer = cu.get_top_DIE().attributes["DW_AT_producer"].value.decode()
            for fl in flags + ["-mcpu=cortex-m3", "-mthumb", "-" + opt]:
                assert fl in producer, (obj, fl, producer)
            assert "-ffast-math" not in producer


def test_default_image_is_the_float_build(fw):
    """pf_config.h defaults to fixed point on this core; the Makefile's
    FIXED=0 overrides it, and these tests (the float host build as the
    reference, the float budgets) are about the float code: the compiled-in
    PF_FIXED of both images is 0 (bench_config_pf_fixed), and the public
    9-axis / 6-axis updates and Euler conversion run no fixed-point code."""
    d = fw.trace_inputs(10)
    for opt in ("O2", "Os"):
        m = fw.load(opt)
        assert m.pf_fixed() == 0
        for shim in ("bench_update", "bench_update_imu", "bench_euler"):
            r = shim_counts(m, shim, d)
            ran = set().union(*r.profile)
            assert not [f for f in ran if "_fx" in f], (opt, shim, sorted(ran))


# ---- the counter -----------------------------------------------------------

def test_block_and_exact_counters_agree(fw, m3):
    """The block counter (fast) and the per-instruction counter with IT-block
    decoding (slow) give the same count for every call, and IT-skipped
    instructions do occur (so the decoding is exercised)."""
    d = fw.trace_inputs(30)
    skipped = 0
    for shim in ("bench_update", "bench_euler", "bench_gyro_step"):
        a = shim_counts(m3, shim, d, mode="block", limit=30)
        b = shim_counts(m3, shim, d, mode="exact", limit=30)
        np.testing.assert_array_equal(a.instr, b.instr)
        np.testing.assert_array_equal(a.status, b.status)
        # The cycle model agrees too, up to the block counter costing an
        # IT-skipped instruction as executed (exact: 1 cycle): 0.5 %.
        np.testing.assert_allclose(a.cycles, b.cycles, rtol=5e-3)
    # A soft-float add with IT blocks, counted alone: skipped instructions.
    inb, outb = m3.alloc(64), m3.alloc(64)
    m3.write(inb, [1.5, -2.25], np.float32)
    r = m3.call("bench_atan2f", 0, inb, outb, count="exact")
    skipped += r.skipped
    assert skipped > 0


@pytest.mark.parametrize("opt", ["O2", "Os"])
def test_qemu_cross_check(fw, opt):
    """The firmware's main times every call with SysTick. Under QEMU with
    -icount shift=10 the ticks convert to whole instructions (25.6 per
    instruction on mps2-an385); under Unicorn SysTick counts one per
    instruction. Every window agrees exactly, on the QEMU link and on the
    STM32 link of the same objects, and both emulators print the same
    quaternion bits."""
    m3qemu = fw.m3qemu
    need("qemu-system-arm", m3qemu.qemu_path())
    elf = fw.elf_path(opt, "qemu_an385")
    q_ticks, q_bits, q_st = m3qemu.parse(m3qemu.run(elf))
    q_insn, frac = m3qemu.ticks_to_insns(q_ticks)
    assert frac < 0.05, "SysTick ticks are not a whole number of instructions: %f" % frac
    for board in ("qemu_an385", "stm32f103"):
        m = fw.load(opt, board)
        u_ticks, u_bits, u_st = m3qemu.parse(m.run_main(count="block"))
        np.testing.assert_array_equal(u_ticks, q_insn)
        np.testing.assert_array_equal(u_bits, q_bits)
        np.testing.assert_array_equal(u_st, q_st)
        # startup.c painted the stack; main's high-water mark stays inside
        # the 8 KB the linker script reserves (and above main's own frame).
        assert 256 < m.main_stack_bytes < 8192 - 64
    # The nop slot is the bare measurement (a handful of instructions), the
    # 9-axis slot thousands.
    assert 3 <= q_insn[0].min() == q_insn[0].max() <= 10
    assert q_insn[1].min() > 1000


def test_qemu_main_matches_host(fw):
    """main's 9-axis run over the flash test vector, under QEMU, is
    bit-identical to the host Cython build over the same samples."""
    m3qemu = fw.m3qemu
    need("qemu-system-arm", m3qemu.qemu_path())
    _, q_bits, q_st = m3qemu.parse(m3qemu.run(fw.elf_path("O2", "qemu_an385")))
    gyr, acc, mag, dt = fw.traces.vector()
    q, st = _host_batch(gyr, acc, mag, np.ones(len(gyr), np.uint8), dt)
    np.testing.assert_array_equal(q_bits, q.view(np.uint32))
    np.testing.assert_array_equal(q_st, st)


# ---- bit identity over a long trace ----------------------------------------

@pytest.mark.parametrize("opt", ["O2", "Os"])
def test_firmware_bit_identical_to_host(fw, opt):
    """12,000 samples of a real recording (plus injected bad samples), run in
    the firmware in one call: every quaternion is bit-identical to the host
    Cython build's, every status equal."""
    m = fw.load(opt)
    gyr, acc, mag, use_mag, dt = firmware.long_trace()
    q_fw, st_fw = _fw_batch(m, gyr, acc, mag, use_mag, dt)
    q_host, st_host = _host_batch(gyr, acc, mag, use_mag, dt)
    assert len(set(st_host.tolist())) >= 4  # several status paths ran
    np.testing.assert_array_equal(st_fw, st_host)
    np.testing.assert_array_equal(q_fw.view(np.uint32), q_host.view(np.uint32))


def test_firmware_euler_bit_identical_to_host(fw, m3):
    """pf_euler_from_quat in the firmware over 12,000 attitudes equals the
    host build's to 0 ulp (stated bound: 0; pf_atan2f uses only exactly
    rounded float operations, so nothing can differ)."""
    gyr, acc, mag, use_mag, dt = firmware.long_trace()
    q, _ = _host_batch(gyr, acc, mag, use_mag, dt)
    # Also the awkward attitudes: pitch +-90 deg, identity, yaw 180 deg.
    s = np.float32(np.sqrt(0.5))
    extra = np.array([[s, 0, s, 0], [s, 0, -s, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 1, 0, 0]],
                     np.float32)
    q = np.ascontiguousarray(np.vstack([q, extra]))
    host = np.zeros((len(q), 3), np.float32)
    _fusion.euler_from_quat(q, host)
    fwv = firmware.euler_batch(m3, q)
    ulp = np.abs(fwv.view(np.int32).astype(np.int64) - host.view(np.int32).astype(np.int64))
    assert ulp.max() == 0


# ---- budgets ---------------------------------------------------------------

@pytest.fixture(scope="module")
def budget_rows(fw, m3):
    """Counts of every BUDGETS shim; eq. (19)'s inputs are the firmware's
    own acc/mag attitudes."""
    d = fw.trace_inputs(BUDGET_N)
    out = {"bench_accmag": shim_counts(m3, "bench_accmag", d)}
    d["q_am_fw"] = out["bench_accmag"].out
    for shim in BUDGETS:
        if shim not in out:
            out[shim] = shim_counts(m3, shim, d)
    return out


@pytest.mark.parametrize("shim", sorted(BUDGETS))
def test_instruction_budget(budget_rows, shim):
    r = budget_rows[shim]
    med = int(np.median(r.instr))
    assert med <= BUDGETS[shim], "%s: median %d instructions > budget %d" % (
        shim, med, BUDGETS[shim])


def test_stack_and_flash_budget(fw, budget_rows):
    assert budget_rows["bench_update"].stack <= BUDGET_STACK_UPDATE
    flash = fw.flash_by_module("O2")
    assert 0 < flash["pf_fusion"]["text"] <= BUDGET_FUSION_TEXT


def test_call_exported_function_with_float_arguments(fw, m3):
    """Any exported function can be called directly: pf_atan2f(y, x) with
    float arguments in registers returns the host build's float, bit for bit."""
    ys = np.array([1.0, -0.5, 3e-8, -2.0], np.float32)
    xs = np.array([2.0, -0.25, 1.0, -1e-3], np.float32)
    host = np.zeros(4, np.float32)
    _fusion.atan2f(ys, xs, host)
    for y, x, h in zip(ys, xs, host):
        r = m3.call("pf_atan2f", y, x, count="block")
        assert fw.ret_f32(r.ret).view(np.uint32) == h.view(np.uint32)
        assert 300 < r.instr < 1000


def test_cycle_model_on_known_code(fw, m3):
    """The timing model on code whose cycles the TRM gives directly:
    bench_nop is `movs r0, #0` (1 cycle) + `bx lr` (1 + P, P = 1..3), so
    3 / 4 / 5 cycles (min / typ / max), in both counters."""
    inb, outb = m3.alloc(64), m3.alloc(64)
    for mode in ("block", "exact"):
        r = m3.call("bench_nop", 0, inb, outb, count=mode)
        assert r.instr == 2 and r.taken == 1
        assert r.cycles == (3.0, 4.0, 5.0)


def test_stack_paint_measures_use(fw, m3):
    """The painted-stack high-water mark is what the function really uses: a
    leaf that needs no stack reads 0 bytes, the 9-axis update more than its
    own frame (it calls helpers)."""
    inb, outb = m3.alloc(64), m3.alloc(64)
    m3.write(inb, [2.0], np.float32)
    assert m3.call("bench_nop", 0, inb, outb).stack_bytes == 0
    r = m3.call("bench_rsqrtf", 0, inb, outb)
    assert np.float32(m3.read(outb, 1, np.float32)[0]) == np.float32(1 / np.sqrt(2.0))
    assert r.stack_bytes <= 16
