"""Streaming on the device equals the batch fit from Python.

csrc/pf_calib.c is cross-compiled for the Cortex-M3 (arm-none-eabi-gcc -O2,
soft float, the project's numerics flags) and its functions are run one
sample at a time under Unicorn (the image's own machine code), exactly as
firmware would call them. The accumulator bytes after every sample stream and
the solved parameters must be bit-identical to what pyfusion computes on the
host from the same samples: the C uses only exactly rounded float operations
and integer arithmetic, with -ffp-contract=off on both sides.

Instruction counts of the calls are asserted as budgets (deterministic under
the emulator). The counter here is Unicorn's per-instruction hook, which
skips instructions inside a failed IT condition (FACTS.md), so these counts
are lower bounds of the exact counts; the budgets carry margin for that. The
firmware harness in bench/cortex_m3 gives exact counts.
"""
import os
import shutil
import struct
import subprocess

import numpy as np
import pytest

import pyfusion
from pyfusion import _calib
from test_calib import sim_acc, sim_gyro_rest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
pytestmark = pytest.mark.firmware

FLASH, RAM, XRAM = 0x08000000, 0x20000000, 0x60000000
LINKER = """
MEMORY { FLASH (rx) : ORIGIN = 0x08000000, LENGTH = 512K
         RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 64K }
ENTRY(pf_calib_fit_add)
SECTIONS {
  .text : { KEEP(*(.text.pf_calib_*)) *(.text .text.*) *(.rodata .rodata.*) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  .data : { *(.data .data.*) } > RAM AT > FLASH
  .bss : { *(.bss .bss.*) *(COMMON) } > RAM
  end = .;
}
"""


def _need(tool):
    path = shutil.which(tool)
    if path is None:
        if os.environ.get("CI") == "true":
            pytest.fail(f"{tool} is required in CI (installed by .ci/sysdeps.sh)")
        pytest.skip(f"{tool} not installed")
    return path


def _flags(name):
    with open(os.path.join(ROOT, "csrc", name)) as fh:
        return fh.read().split()


@pytest.fixture(scope="module")
def device(tmp_path_factory):
    cc = _need("arm-none-eabi-gcc")
    try:
        import unicorn  # noqa: F401
        from elftools.elf.elffile import ELFFile  # noqa: F401
    except ImportError:
        if os.environ.get("CI") == "true":
            pytest.fail("unicorn and pyelftools are required in CI (extra 'firmware')")
        pytest.skip("unicorn / pyelftools not installed")
    d = tmp_path_factory.mktemp("calm3")
    (d / "calib.ld").write_text(LINKER)
    elf = d / "calib.elf"
    subprocess.run([cc, "-mcpu=cortex-m3", "-mthumb", "-mfloat-abi=soft", "-O2", *_flags("numerics.flags"),
                    *_flags("warnings.flags"), "-ffunction-sections", "-I", os.path.join(ROOT, "csrc"),
                    "-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs", "-T", str(d / "calib.ld"),
                    os.path.join(ROOT, "csrc", "pf_calib.c"), os.path.join(ROOT, "csrc", "pf_linalg.c"),
                    "-lm", "-o", str(elf)], check=True)
    return Device(str(elf))


class Device:
    """The cross-compiled module in an emulated Cortex-M3 (flash, 64 KB SRAM,
    and 1 MB at 0x60000000 for host buffers)."""

    def __init__(self, path):
        from elftools.elf.elffile import ELFFile
        from unicorn import UC_ARCH_ARM, UC_HOOK_CODE, UC_MODE_MCLASS, UC_MODE_THUMB, Uc
        from unicorn import arm_const

        self.A = arm_const
        self.uc = uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB | UC_MODE_MCLASS)
        uc.ctl_set_cpu_model(arm_const.UC_CPU_ARM_CORTEX_M3)
        uc.mem_map(FLASH, 512 * 1024)
        uc.mem_map(RAM, 64 * 1024)
        uc.mem_map(XRAM, 1024 * 1024)
        self.sym = {}
        with open(path, "rb") as fh:
            elf = ELFFile(fh)
            for s in elf.get_section_by_name(".symtab").iter_symbols():
                if s["st_info"]["type"] == "STT_FUNC":
                    self.sym[s.name] = s["st_value"] & ~1
            for seg in elf.iter_segments():
                if seg["p_type"] == "PT_LOAD" and seg.data():
                    uc.mem_write(seg["p_paddr"], seg.data())
                    uc.mem_write(seg["p_vaddr"], seg.data())
        self.halt = FLASH + 512 * 1024 - 16
        uc.mem_write(self.halt, b"\xfe\xe7")  # b . (never executed: emu stops there)
        self.heap = XRAM
        self.count = 0
        uc.hook_add(UC_HOOK_CODE, self._tick)

    def _tick(self, uc, addr, size, _):
        self.count += 1

    def alloc(self, nbytes):
        addr = self.heap
        self.heap += (nbytes + 7) & ~7
        return addr

    def write(self, addr, data):
        self.uc.mem_write(addr, bytes(data))

    def read(self, addr, n):
        return bytes(self.uc.mem_read(addr, n))

    def call(self, fn, *args):
        A, uc = self.A, self.uc
        for k, a in enumerate(args):
            uc.reg_write(A.UC_ARM_REG_R0 + k, int(a) & 0xFFFFFFFF)
        uc.reg_write(A.UC_ARM_REG_SP, RAM + 64 * 1024)
        uc.reg_write(A.UC_ARM_REG_LR, self.halt | 1)
        self.count = 0
        uc.emu_start(self.sym[fn] | 1, self.halt)
        r0 = uc.reg_read(A.UC_ARM_REG_R0)
        return (r0 - (1 << 32) if r0 & 0x80000000 else r0), self.count


def f32bits(x):
    return struct.unpack("<I", struct.pack("<f", float(x)))[0]


def fit_params(centre=(0.0, 0.0, 0.0), radius=float("nan"), reject=float("nan")):
    return struct.pack("<5f", *centre, radius, reject)


def solve_params(field=1.0, min_samples=0, min_cov=0.1, max_cond=1e4, iterations=8, max_rms_pct=5.0):
    return struct.pack("<fIffIf", field, min_samples, min_cov, max_cond, iterations, max_rms_pct)


def test_stream_on_device_equals_python_batch(device):
    raw, _, _ = sim_acc(12, n=500)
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

    # Budgets (lower-bound counts, see the module docstring): per sample
    # 31 float multiplies and 38 adds of the monomial sums; each solve a few
    # hundred thousand instructions (10x10 moment matrix, Jacobi, Cholesky,
    # Gauss-Newton): a few ms at 72 MHz, once per calibration.
    per_sample = int(np.median(counts))
    assert per_sample < 6000, per_sample
    assert n_sph < 1_500_000 and n_ell < 3_000_000, (n_sph, n_ell)
    print(f"\nCortex-M3 (Unicorn, lower bound): fit_add median {per_sample}, "
          f"sphere_solve {n_sph}, ellipsoid_solve {n_ell} instructions")


def test_gyro_stream_on_device_equals_python(device):
    raw = sim_gyro_rest(13, n=400)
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
    print(f"\nCortex-M3 (Unicorn, lower bound): gyro_add median {int(np.median(counts))}, "
          f"gyro_solve {n_solve} instructions")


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
