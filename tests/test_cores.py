"""The C test vectors on emulated Cortex-M cores, bit for bit against the
host build that does the same arithmetic.

tests/c/vectors.c and csrc/ are built for each core with arm-none-eabi-gcc
-O2, newlib-nano and semihosting (tests/cores/startup.c, core.ld), with
csrc/numerics.flags and csrc/warnings.flags (-Werror), and with the PF_FIXED
that csrc/pf_config.h picks for the core (checked here): the integer path
on a core without FPU, the float path with one. QEMU runs the image; it
reads the script of tests/c_vectors.py from a host file and prints one line
per command, which must equal the line formatted from the host extension's
result (pyfusion._fusion_fx for the integer path, pyfusion._fusion for the
float path):

| core | QEMU machine | flags | path | against |
|---|---|---|---|---|
| Cortex-M0 (ARMv6-M) | microbit (nRF51: 256 KB flash, 16 KB RAM) | -mcpu=cortex-m0 -mthumb, soft float | integer (PF_FIXED=1) | _fusion_fx |
| Cortex-M3 | mps2-an385 | -mcpu=cortex-m3 -mthumb, soft float | integer (PF_FIXED=1) | _fusion_fx |
| Cortex-M4F | mps2-an386 | -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard | float, on the FPU | _fusion |
| Cortex-M7 | mps2-an500 | -mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard | float, on the FPU | _fusion |

(The float build on the Cortex-M3's soft float, and the M3's instruction
counts, are tests/test_firmware.py's and test_fixed_m3.py's.)

Bit for bit, NaN excepted: where the host prints a NaN, the core must print
a NaN, but not necessarily the same one (IEEE 754 leaves the sign and
payload of an invalid operation's NaN open: x86 SSE gives 0xffc00000, the
ARM FPU and libgcc's soft float 0x7fc00000).

The benchmark's images on other cores (bench/cortex_m3's `make cores`,
the M0 and M4F columns of bench/results/cortex_m3.md): the 9-axis update
shims, run by Unicorn on its Cortex-M0 and Cortex-M4 models, give the host
build's attitude after every sample, bit for bit, and both instruction
counters agree.

That the cores are what they are named: the M0 image contains no
instruction the microbit's ARMv6-M core lacks (a udiv built for the M3
faults there, built for the M0 it runs), and the M4F / M7 images run their
float arithmetic in FPU instructions, not libgcc calls.
"""
import os
import re
import subprocess

import numpy as np
import pytest

import c_vectors
from conftest import BUILDS, C_HARNESS, CSRC, HERE, csrc_flags, csrc_sources, need

CORES_DIR = os.path.join(HERE, "cores")
LINE = 512  # PF_VECTORS_LINE: the longest script line (checked) and room to spare

# core: (QEMU machine, compiler flags, (flash origin, length, RAM origin, length),
#        the PF_FIXED pf_config.h must pick, the host build to compare with)
CORES = {
    "cortex-m0": ("microbit", ["-mcpu=cortex-m0", "-mthumb", "-mfloat-abi=soft"],
                  (0x0, 256 << 10, 0x20000000, 16 << 10), 1, "fixed"),
    "cortex-m3": ("mps2-an385", ["-mcpu=cortex-m3", "-mthumb", "-mfloat-abi=soft"],
                  (0x0, 4 << 20, 0x20000000, 1 << 20), 1, "fixed"),
    "cortex-m4f": ("mps2-an386", ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                                  "-mfloat-abi=hard"], (0x0, 4 << 20, 0x20000000, 1 << 20), 0, "float"),
    "cortex-m7": ("mps2-an500", ["-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16", "-mfloat-abi=hard"],
                  (0x0, 4 << 20, 0x20000000, 1 << 20), 0, "float"),
}


def _run(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def link(cc, arch, mem, sources, out, defines=()):
    """An image of `sources` for the board memory `mem`, -O2, warnings as
    errors; returns its path."""
    fo, fl, ro, rl = mem
    syms = ["-Wl,--defsym=%s=0x%x" % kv for kv in
            (("FLASH_ORIGIN", fo), ("FLASH_LENGTH", fl), ("RAM_ORIGIN", ro), ("RAM_LENGTH", rl))]
    res = _run([cc, *arch, "-O2", *csrc_flags("numerics.flags"), *csrc_flags("warnings.flags"),
                *defines, "-I", CSRC, *sources, os.path.join(CORES_DIR, "startup.c"),
                "-T", os.path.join(CORES_DIR, "core.ld"), *syms, "-nostartfiles",
                "--specs=nano.specs", "--specs=rdimon.specs", "-Wl,--gc-sections", "-lm",
                "-o", out])
    assert res.returncode == 0 and not res.stderr.strip(), res.stderr
    return out


def qemu(machine, elf, cwd, timeout=120):
    return _run([need("qemu-system-arm"), "-M", machine, "-nographic", "-monitor", "none",
                 "-serial", "none", "-semihosting-config", "enable=on,target=native",
                 "-kernel", elf], cwd=cwd, timeout=timeout)


def default_pf_fixed(cc, arch):
    """PF_FIXED as csrc/pf_config.h defines it for the core."""
    res = _run([cc, *arch, "-I", CSRC, "-dM", "-E", "-x", "c", "-"],
               input='#include "pf_config.h"\n')
    assert res.returncode == 0, res.stderr
    m = re.search(r"^#define PF_FIXED (\d+)", res.stdout, re.M)
    assert m, "pf_config.h defines no PF_FIXED"
    return int(m.group(1))


_SCRIPTS = {}


def script(build):
    if build not in _SCRIPTS:
        s = c_vectors.build_script(BUILDS[build].core)
        _SCRIPTS[build] = (s.lines, s.expect)
    return _SCRIPTS[build]


def _is_nan_bits(tok):
    """tok is a float32 printed as 8 hex digits, and a NaN (integers are
    printed in decimal: never a NaN's exponent of all ones)."""
    return re.fullmatch(r"[0-9a-f]{8}", tok) is not None and (int(tok, 16) & 0x7FFFFFFF) > 0x7F800000


def same_line(want, got):
    """want == got token by token, a NaN matching any NaN."""
    a, b = want.split(), got.split()
    return len(a) == len(b) and all(x == y or (_is_nan_bits(x) and _is_nan_bits(y))
                                    for x, y in zip(a, b))


@pytest.fixture(scope="module", params=sorted(CORES))
def core(request, tmp_path_factory):
    cc = need("arm-none-eabi-gcc")
    need("qemu-system-arm")
    need("pyfusion extensions built from the current csrc/ (make build)",
         c_vectors.extension_is_current())
    name = request.param
    machine, arch, mem, fixed, build = CORES[name]
    out = tmp_path_factory.mktemp(name.replace("-", "_"))
    assert default_pf_fixed(cc, arch) == fixed, name
    elf = link(cc, arch, mem, [*csrc_sources(), os.path.join(C_HARNESS, "vectors.c")],
               str(out / "vectors.elf"),
               ['-DPF_VECTORS_INPUT="vectors.in"', "-DPF_VECTORS_LINE=%d" % LINE])
    return name, machine, arch, mem, build, elf, out


def test_vectors_bit_exact_on_the_core(core):
    name, machine, _, _, build, elf, out = core
    lines, expect = script(build)
    assert max(len(ln) for ln in lines) < LINE - 1
    (out / "vectors.in").write_text("\n".join(lines) + "\n")
    res = qemu(machine, elf, str(out))
    assert res.returncode == 0, (res.returncode, res.stderr[-2000:])
    got = [ln.strip() for ln in res.stdout.splitlines()]
    assert len(got) == len(expect), (len(got), len(expect), res.stderr[-2000:])
    bad = [(k, e, g) for k, (e, g) in enumerate(zip(expect, got)) if not same_line(e, g)]
    assert not bad, f"{name}: {len(bad)} of {len(got)} lines differ; first: {bad[0]}"
    # (and the script reaches the filter in both modes, the field fits and
    # the IMU calibration: its commands all ran)
    ops = {ln.split()[0] for ln in lines}
    assert {"fupd", "fimu", "fbatch", "fref", "csphere", "cellip", "isolve"} <= ops


@pytest.mark.parametrize("arch,fixed", [
    (["-mcpu=cortex-m0", "-mthumb"], 1), (["-mcpu=cortex-m0plus", "-mthumb"], 1),
    (["-mcpu=cortex-m3", "-mthumb"], 1), (["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft"], 1),
    (["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"], 0),
    (["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=softfp"], 0),
    (["-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16", "-mfloat-abi=hard"], 0)],
    ids=lambda v: " ".join(v) if isinstance(v, list) else str(v))
def test_pf_config_picks_the_path(arch, fixed):
    """PF_FIXED's default: the integer path on an ARM core without FPU
    (Cortex-M0/M0+/M3, a soft-float M4), the float path with one."""
    assert default_pf_fixed(need("arm-none-eabi-gcc"), arch) == fixed


def test_nan_matching_is_no_wider_than_nan():
    assert same_line("0 7fc00000 3f800000", "0 ffc00000 3f800000")
    assert same_line("ffc00001", "7f800001")  # signalling and quiet NaNs are NaNs
    assert not same_line("7f800000", "7fc00000")  # +Inf is not a NaN
    assert not same_line("0 3f800000", "0 3f800001")
    assert not same_line("12345678", "12345679")
    assert not same_line("-1 7fc00000", "-2 7fc00000")


def test_the_m0_is_an_armv6m(tmp_path):
    """A udiv (ARMv7-M, the M3 has it) faults on the microbit's core; the
    same program built for the M0 divides in software and returns 7 / 2."""
    cc = need("arm-none-eabi-gcc")
    src = tmp_path / "udiv.c"
    src.write_text("int main(void);\nint main(void)\n{\n    volatile unsigned a = 7u, b = 2u;\n"
                   "    return (int)(a / b);\n}\n")
    machine, arch, mem = CORES["cortex-m0"][:3]
    m0 = link(cc, arch, mem, [str(src)], str(tmp_path / "m0.elf"))
    m3 = link(cc, CORES["cortex-m3"][1], mem, [str(src)], str(tmp_path / "m3.elf"))
    dis = _run(["arm-none-eabi-objdump", "-d", m3]).stdout
    assert re.search(r"\budiv\b", dis)
    assert qemu(machine, m0, str(tmp_path), timeout=30).returncode == 3
    assert qemu(machine, m3, str(tmp_path), timeout=30).returncode not in (0, 3)


@pytest.mark.parametrize("name", ["cortex-m4f", "cortex-m7"])
def test_the_float_path_runs_on_the_fpu(name, tmp_path):
    """The update steps of the float images compute in VFP instructions and
    call no soft-float helper (libgcc's __aeabi_f*)."""
    cc = need("arm-none-eabi-gcc")
    arch = CORES[name][1]
    obj = str(tmp_path / "pf_paper.o")
    res = _run([cc, *arch, "-O2", *csrc_flags("numerics.flags"), "-I", CSRC, "-c",
                os.path.join(CSRC, "pf_paper.c"), "-o", obj])
    assert res.returncode == 0, res.stderr
    dis = _run(["arm-none-eabi-objdump", "-dr", obj]).stdout
    assert len(re.findall(r"\bvmul\.f32\b", dis)) > 20 and len(re.findall(r"\bvadd\.f32\b", dis)) > 10
    assert "__aeabi_f" not in dis


# shim, counted target, init shim, host build and mode (tests/firmware.py's inits)
NINE_AXIS = [("bench_update", "pf_fusion_update", "bench_fusion_init", "float", "paper"),
             ("bench_robust_update", "pf_robust_update", "bench_robust_init", "float", "robust"),
             ("bench_fx_update", "pf_paper_fx_update", "bench_fusion_init", "fixed", "paper"),
             ("bench_robust_fx_update", "pf_robust_fx_update", "bench_robust_init", "fixed", "robust")]


@pytest.mark.parametrize("sub,cpu", [("m0", "cortex-m0"), ("m4f", "cortex-m4")])
def test_bench_nine_axis_rows_on_other_cores(fw, sub, cpu):
    fw.build_cores()
    m = fw.load_core(sub, cpu)
    d = fw.trace_inputs(40)
    incl = float(np.arctan2(*d["sin_cos_i"]))
    for shim, target, init, build, mode in NINE_AXIS:
        fx = shim.startswith("bench_fx")
        init_in = [d["dt"]] if mode == "robust" else [d["dt"], 0.01, incl if fx else np.nan]
        rows = fw.rows(d["gyr"], d["acc"], d["mag"])
        c = fw.count(m, shim, rows, target=target, init=init, init_in=init_in)
        e = fw.count(m, shim, rows, target=target, init=init, init_in=init_in, mode="exact",
                     limit=8)  # per-instruction hooks: slow, a few calls suffice
        core = BUILDS[build].core
        h = core.FusionCore(float(d["dt"]), 0.01, incl if fx else float("nan"),
                            mode=core.MODE_ROBUST if mode == "robust" else core.MODE_PAPER)
        q = np.zeros((d["n"], 4), np.float32)
        st = np.zeros(d["n"], np.int8)
        h.update_batch(d["gyr"], d["acc"], d["mag"], np.ones(d["n"], np.uint8), q, st)
        assert np.array_equal(c.out.view(np.uint32), q.view(np.uint32)), (sub, shim)
        assert np.array_equal(c.status, st), (sub, shim)
        assert np.array_equal(c.instr[:8], e.instr) and c.instr.min() > 100, (sub, shim)
