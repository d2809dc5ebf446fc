"""The build-option matrix: every option of csrc/pf_config.h, one at a time
and combined with PF_FIXED=1 where it meets the integer code.

For each variant:
- csrc/ builds warning-free (csrc/warnings.flags, -Werror) for the host
  (gcc, and clang in the sanitizer build) and for the Cortex-M3
  (arm-none-eabi-gcc -mcpu=cortex-m3 -mthumb);
- the fuzz harness (tests/fuzz/fuzz_pf.c) built with the variant under
  AddressSanitizer + UndefinedBehaviorSanitizer replays the seed corpus
  with every invariant checked (the rsqrt bound is the variant's own);
- the C test vectors (tests/c/vectors.c, sanitizers on) give
  bit for bit what the Python extension of the same configuration gives:
  the project's extensions for the options that change no arithmetic
  (PF_ASSERT, PF_INLINE, a mode left out: its commands are left out of the
  script), an extension built here with the variant's options for those
  that do (PF_RSQRT_INTEGER=0, PF_ROBUST_SLOW);
- those extension variants pass the float64 reference tests at the
  documented tolerance: every paper-mode update within 1e-4 deg of the
  float64 equations (and a run within 2e-5 rad of the float64 filter),
  every robust-mode update against tests/reference_robust.py stepped from
  the C state with the variant's PF_ROBUST_SLOW (tests/robust_check.py's
  compare_per_update, as tests/test_robust_fixed.py runs it); PF_RSQRT_INTEGER=0's 1 / sqrtf over every float
  significand of both exponent parities within its stated 0.75 FLT_EPSILON.
And the values pf_config.h refuses (no mode at all, PF_ROBUST_SLOW not a
power of two from 1 to 64) stop the build with its #error; PF_ASSERT
defined as assert() fires on a NULL filter.

The default build and PF_FIXED=1 alone are the project's own extensions,
checked the same way by tests/test_fuzz.py and tests/test_sanitizers.py.
"""
import glob
import importlib.machinery
import importlib.util
import os
import subprocess
import sysconfig

import numpy as np
import pytest

import c_vectors
import reference as ref
import robust_check
from conftest import C_HARNESS, CSRC, DEG, ROOT, csrc_flags, csrc_sources, f32, motion, need

SOURCES = csrc_sources()
FUZZ = os.path.join(ROOT, "tests", "fuzz", "fuzz_pf.c")
VECTORS = os.path.join(C_HARNESS, "vectors.c")
CORPUS = os.path.join(ROOT, "tests", "fuzz", "corpus")

ASSERT = ["-include", "assert.h", "-DPF_ASSERT(cond)=assert(cond)"]
FIXED = ["-DPF_FIXED=1"]
# name: (defines, what the vectors are compared with: "float" / "fixed" for
# the project's extensions, "own" for an extension built with the defines;
# the mode left out, if any)
VARIANTS = {
    # PF_ASSERT live and PF_INLINE in another compiler's spelling: no arithmetic changes
    "assert+inline": (ASSERT + ["-DPF_INLINE=static __inline__"], "float", None),
    "assert+fixed": (ASSERT + FIXED, "fixed", None),
    "rsqrt-libm": (["-DPF_RSQRT_INTEGER=0"], "own", None),
    "rsqrt-libm+fixed": (["-DPF_RSQRT_INTEGER=0"] + FIXED, "own", None),
    "paper-only": (["-DPF_FUSION_ROBUST=0"], "float", "robust"),
    "paper-only+fixed": (["-DPF_FUSION_ROBUST=0"] + FIXED, "fixed", "robust"),
    "robust-only": (["-DPF_FUSION_PAPER=0"], "float", "paper"),
    "robust-only+fixed": (["-DPF_FUSION_PAPER=0"] + FIXED, "fixed", "paper"),
    # the supervisor on every sample, and on every 64th
    "slow-1+fixed": (["-DPF_ROBUST_SLOW=1u"] + FIXED, "own", None),
    "slow-64": (["-DPF_ROBUST_SLOW=64u"], "own", None),
}
INVALID = {
    "no mode": ["-DPF_FUSION_PAPER=0", "-DPF_FUSION_ROBUST=0"],
    "slow 0": ["-DPF_ROBUST_SLOW=0u"],
    "slow 3": ["-DPF_ROBUST_SLOW=3u"],
    "slow 128": ["-DPF_ROBUST_SLOW=128u"],
}
MODES = {"paper": 0, "robust": 1}


def run(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def compile_only(cc, arch, defines, out):
    """Every csrc/*.c to an object (-O2), with the warnings as errors.
    Returns (returncode, compiler output)."""
    os.makedirs(out, exist_ok=True)
    res = run([cc, *arch, "-O2", *csrc_flags("numerics.flags"), *csrc_flags("warnings.flags"), *defines,
               "-I", CSRC, "-c", *SOURCES], cwd=out)
    return res.returncode, (res.stdout + res.stderr).strip()


# ---- building a variant -------------------------------------------------------

# -O0: a third of -O1's compile time, and every check the sanitizers make
SAN = ["-g", "-O0", "-fno-sanitize-recover=all"]


class Variant:
    def __init__(self, name, out):
        self.name = name
        self.defines, self.compare, self.left_out = VARIANTS[name]
        self.fixed = "-DPF_FIXED=1" in self.defines
        self.out = out
        self.module = self.calib = self.calib_imu = None

    def sanitizer_builds(self):
        """csrc/ once with ASan + UBSan (and libFuzzer's coverage), then the
        fuzz harness and the vectors program linked on it."""
        if hasattr(self, "fuzz"):
            return
        clang = need("clang")
        obj = os.path.join(self.out, "san")
        os.makedirs(obj, exist_ok=True)
        res = run([clang, *SAN, "-fsanitize=address,undefined,fuzzer-no-link",
                   *csrc_flags("numerics.flags"), *csrc_flags("warnings.flags"), *self.defines, "-I", CSRC,
                   "-c", *SOURCES], cwd=obj)
        assert res.returncode == 0 and not res.stderr.strip(), res.stderr
        objs = sorted(glob.glob(os.path.join(obj, "*.o")))
        self.fuzz = os.path.join(self.out, "fuzz_pf")
        res = run([clang, *SAN, "-fsanitize=fuzzer,address,undefined", *csrc_flags("numerics.flags"),
                   "-Wall", "-Wextra", "-Werror", *self.defines, "-I", CSRC, *objs, FUZZ, "-lm",
                   "-o", self.fuzz])
        if res.returncode and "libclang_rt.fuzzer" in res.stderr and os.environ.get("CI") != "true":
            pytest.skip("clang's libFuzzer runtime not installed")
        assert res.returncode == 0, res.stderr
        self.vectors = os.path.join(self.out, "vectors")
        res = run([clang, *SAN, "-fsanitize=address,undefined", *csrc_flags("numerics.flags"),
                   *csrc_flags("warnings.flags"), *self.defines, "-I", CSRC, *objs, VECTORS, "-lm",
                   "-o", self.vectors])
        assert res.returncode == 0, res.stderr

    def extension(self):
        """The Python extensions (fusion, calibration, IMU calibration) of this build: the
        project's, or built here with the variant's defines."""
        if self.module is not None:
            return self.module, self.calib, self.calib_imu
        if self.compare == "own":
            stem = "_fusion_fx" if self.fixed else "_fusion"
            self.module = build_extension(self.defines, stem, self.out)
            self.calib = build_extension(self.defines, "_calib", self.out)
            self.calib_imu = build_extension(self.defines, "_calib_imu", self.out)
        else:
            self.module = importlib.import_module(
                "pyfusion._fusion_fx" if self.compare == "fixed" else "pyfusion._fusion")
            self.calib = importlib.import_module("pyfusion._calib")
            self.calib_imu = importlib.import_module("pyfusion._calib_imu")
        return self.module, self.calib, self.calib_imu

    def other(self):
        """The fusion module's other build (float for a PF_FIXED=1 variant,
        and the reverse) with the variant's other options, for the read-out
        the variant does not report (c_vectors.build_script); None: the
        package's, which does the same arithmetic."""
        if self.compare != "own":
            return None
        if self.fixed:
            return build_extension([d for d in self.defines if d not in FIXED], "_fusion", self.out)
        return build_extension(self.defines, "_fusion_fx", self.out)


_EXTENSIONS = {}


def build_extension(defines, stem, out):
    """pyx/<stem>.c (the code Cython generated for the project's extension)
    and the C sources its .pyx names, compiled with the extension's flags
    (setup.py) and the variant's defines, loaded under its own name (not
    entered in sys.modules)."""
    key = (tuple(defines), stem)
    if key not in _EXTENSIONS:
        _EXTENSIONS[key] = _build_extension(defines, stem, os.path.join(out, stem))
    return _EXTENSIONS[key]


def _build_extension(defines, stem, out):
    pyx = os.path.join(ROOT, "pyx", stem + ".pyx")
    gen = os.path.join(ROOT, "pyx", stem + ".c")
    if not os.path.exists(gen) or os.path.getmtime(gen) < os.path.getmtime(pyx):
        msg = f"{gen} missing or older than its .pyx: run make build"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    with open(pyx) as fh:
        head = fh.read(4000)
    sources = head.split("sources =")[1].splitlines()[0].split()
    macros = ["-D" + m for m in head.split("define_macros =")[1].splitlines()[0].split()] \
        if "define_macros =" in head else []
    os.makedirs(out, exist_ok=True)
    import numpy
    so = os.path.join(out, stem + sysconfig.get_config_var("EXT_SUFFIX"))
    numerics = ["-std=gnu99" if f == "-std=c99" else f for f in csrc_flags("numerics.flags")]
    inc = ["-I", sysconfig.get_paths()["include"], "-I", numpy.get_include(), "-I", CSRC,
           "-I", os.path.join(ROOT, "pyx")]
    cc = need("gcc")
    objs = []
    for src in [gen] + [os.path.join(ROOT, s) for s in sources]:
        o = os.path.join(out, os.path.basename(src) + ".o")
        opt = "-O0" if src == gen else "-O2"  # the wrapper's speed does not matter here
        res = run([cc, opt, "-fPIC", *numerics, "-DNPY_NO_DEPRECATED_API=NPY_1_7_API_VERSION",
                   *macros, *defines, *inc, "-c", src, "-o", o])
        assert res.returncode == 0, res.stderr
        objs.append(o)
    res = run([cc, "-shared", *objs, "-lm", "-o", so])
    assert res.returncode == 0, res.stderr
    loader = importlib.machinery.ExtensionFileLoader("pyfusion." + stem, so)
    spec = importlib.util.spec_from_file_location("pyfusion." + stem, so, loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module", params=sorted(VARIANTS))
def variant(request, tmp_path_factory):
    return Variant(request.param, str(tmp_path_factory.mktemp("opt")))


# ---- 1. warning-free builds -------------------------------------------------------

@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_builds_warning_free(name, tmp_path):
    """gcc for the host (the warnings of warnings.flags are the front end's;
    the optimiser's own, -Wmaybe-uninitialized and the like, come with the
    Cortex-M3 build at -O2 by the same compiler, and clang's with the
    sanitizer build below)."""
    defines = VARIANTS[name][0]
    code, text = compile_only(need("gcc"), ["-fsyntax-only"], defines, str(tmp_path / "host"))
    assert code == 0 and not text, text
    # on the Cortex-M3, a variant without PF_FIXED is the float build the
    # host runs (pf_config.h would pick fixed point on a core without FPU)
    m3 = defines if "-DPF_FIXED=1" in defines else defines + ["-DPF_FIXED=0"]
    code, text = compile_only(need("arm-none-eabi-gcc"), ["-mcpu=cortex-m3", "-mthumb"], m3,
                              str(tmp_path / "m3"))
    assert code == 0 and not text, text


@pytest.mark.parametrize("name", sorted(INVALID))
def test_invalid_options_are_refused(name, tmp_path):
    res = run([need("gcc"), *csrc_flags("numerics.flags"), *INVALID[name], "-I", CSRC, "-c",
               os.path.join(CSRC, "pf_fusion.c"), "-o", str(tmp_path / "x.o")])
    assert res.returncode != 0 and "pf_config.h:" in res.stderr and "#error" in res.stderr, res.stderr


# ---- 2. the fuzz corpus under the sanitizers -----------------------------------------

def test_fuzz_corpus_replays_clean(variant, tmp_path):
    variant.sanitizer_builds()
    res = run([variant.fuzz, "-runs=0", "-detect_leaks=0", f"-artifact_prefix={tmp_path}/", CORPUS],
              timeout=600,
              env=dict(os.environ, ASAN_OPTIONS="detect_leaks=0"))
    assert res.returncode == 0, res.stderr[-4000:]
    assert "INITED" in res.stderr


def test_assert_fires_on_a_null_filter(tmp_path):
    """PF_ASSERT as assert(): a NULL filter stops the program (and the
    corpus above ran with every assert live)."""
    src = tmp_path / "null.c"
    src.write_text('#include "pf.h"\nint main(void) { return (int)pf_fusion_update_imu(0, '
                   'pf_vec3(0.0f, 0.0f, 0.0f), pf_vec3(0.0f, 0.0f, 1.0f)); }\n')
    exe = str(tmp_path / "null")
    res = run([need("gcc"), *csrc_flags("numerics.flags"), *ASSERT, "-I", CSRC, str(src), *SOURCES,
               "-lm", "-o", exe])
    assert res.returncode == 0, res.stderr
    res = run([exe])
    assert res.returncode != 0 and "Assertion" in res.stderr, res.stderr


# ---- 3. the C vectors, bit for bit against the extension of the same build ----------

_SCRIPTS = {}


def script_for(mod, calib, calib_imu, other=None):
    """The vectors' script (tests/c_vectors.py), expectations from the
    fusion extension `mod` (and its other build `other`) and the
    calibration extensions `calib`, `calib_imu`."""
    key = (id(mod), id(calib), id(calib_imu), id(other))
    if key not in _SCRIPTS:
        s = c_vectors.build_script(mod, calib, calib_imu, other)
        _SCRIPTS[key] = (list(s.lines), list(s.expect))
    return _SCRIPTS[key]


def without_mode(lines, expect, mode):
    """The script without the filter runs of `mode` ('paper' / 'robust'): an
    finit / finitd of that mode and the filter commands after it, up to the
    next one (an fbatch / fbatchdt line is followed by its rows, one
    expected line each)."""
    out_l, out_e = [], []
    skip = False
    j = 0
    i = 0
    while i < len(lines):
        line = lines[i]
        op = line.split(" ", 1)[0]
        if op in ("finit", "finitd"):
            skip = int(line.split()[-1]) == MODES[mode]
        filt = op in ("finit", "finitd", "fupd", "fimu", "fupddt", "fimudt", "fset", "fref",
                      "fbias", "fflags", "fout", "fbatch", "fbatchdt", "fbatchx")
        if op in ("fbatch", "fbatchdt", "fbatchx"):
            n = int(line.split()[1])
            block_l, block_e = lines[i:i + 1 + n], expect[j:j + n]
            i += 1 + n
            j += n
        else:
            block_l, block_e = [line], [expect[j]]
            i += 1
            j += 1
        if not (skip and filt):
            out_l += block_l
            out_e += block_e
    assert j == len(expect)
    return out_l, out_e


def test_vectors_bit_exact(variant):
    variant.sanitizer_builds()
    lines, expect = script_for(*variant.extension(), variant.other())
    if variant.left_out:
        lines, expect = without_mode(lines, expect, variant.left_out)
    res = run([variant.vectors], input="\n".join(lines) + "\n", timeout=600,
              env=dict(os.environ, ASAN_OPTIONS="detect_leaks=0", UBSAN_OPTIONS="print_stacktrace=1"))
    assert res.returncode == 0, res.stderr[-4000:]
    got = [ln.strip() for ln in res.stdout.splitlines()]
    assert len(got) == len(expect)
    bad = [(k, e, g) for k, (e, g) in enumerate(zip(expect, got)) if e != g]
    assert not bad, f"{len(bad)} of {len(got)} lines differ; first: {bad[0]}"


# ---- 4. the float64 reference tests, for the variants that change arithmetic ------

OWN = sorted(n for n, v in VARIANTS.items() if v[1] == "own")


@pytest.fixture(scope="module", params=OWN)
def own(request, tmp_path_factory):
    v = Variant(request.param, str(tmp_path_factory.mktemp("ext")))
    return v, v.extension()[0]


def _ref_step9(q_prev, g, a, m, dt, alpha, incl):
    return ref.interp(ref.gyro_step(q_prev, g, dt), ref.accmag(a, m, incl), alpha)


def _ref_step6(q_prev, g, a, dt, alpha):
    qg = ref.gyro_step(q_prev, g, dt)
    up = ref.rotate(qg, a / np.linalg.norm(a))
    u = ref.rotate_onto(up, np.array([0.0, 0.0, 1.0]))
    return ref.interp(qg, ref.qmul(u, qg), alpha)


def test_paper_mode_matches_float64_reference(own):
    """Every 9-axis and 6-axis update within 1e-4 deg of the float64
    equations from the same state; the 9-axis run within 2e-5 rad of the
    float64 filter (tests/test_fixed.py's and test_fusion.py's bounds)."""
    v, mod = own
    d = motion(n=1500, dt=0.01, rate_rad_s=2.0, gyr_noise=0.01, acc_noise=0.05, mag_noise=0.5,
               seed=3)
    g, a, m = (f32(d[k]) for k in ("gyr", "acc", "mag"))
    for alpha in (0.02, 0.3):
        core = mod.FusionCore(d["dt"], alpha, d["incl"], mode=mod.MODE_PAPER)
        n = len(g)
        q, st = np.empty((n, 4), np.float32), np.empty(n, np.int8)
        core.update_batch(g, a, m, np.ones(n, np.uint8), q, st)
        assert np.all(st == 0)
        dt = float(np.float32(np.float32(d["dt"]) * np.float32(0.5))) * 2
        al = float(np.float32(alpha))
        gd, ad, md = g.astype(float), a.astype(float), m.astype(float)
        err = [ref.quat_angle(q[k], _ref_step9(q[k - 1].astype(float), gd[k], ad[k], md[k], dt,
                                                al, d["incl"])) for k in range(1, n)]
        assert max(err) < 1e-4 * DEG, (v.name, max(err))
        assert ref.quat_angle(q, ref.filter_run(gd, ad, md, dt, al, d["incl"])).max() < 2e-5
        core = mod.FusionCore(d["dt"], alpha, d["incl"], mode=mod.MODE_PAPER)
        core.set_quat(*d["quat"][0])
        core.update_imu_batch(g, a, q, st)
        err = [ref.quat_angle(q[k], _ref_step6(q[k - 1].astype(float), gd[k], ad[k], dt, al))
               for k in range(1, n)]
        assert max(err) < 1e-4 * DEG, (v.name, max(err))


def test_robust_mode_matches_float64_reference(own):
    """Every robust update of the 25 s scenario of tests/robust_check.py
    against tests/reference_robust.py with the variant's PF_ROBUST_SLOW:
    attitude within 1e-4 deg, statuses, flags, counters and the state
    within STATE_TOL."""
    v, mod = own
    tr, g, a, m, use = robust_check.scenario(100.0, seed=1)
    err, err_chain, edge, seen = robust_check.compare_per_update(mod, 0.01, g, a, m, use)
    assert err <= robust_check.PER_UPDATE_RAD and err_chain <= robust_check.PER_UPDATE_RAD, v.name
    assert edge <= len(g) // 1000 and seen["ticks"] > 0


def test_rsqrt_libm_bound_over_every_significand(tmp_path):
    """PF_RSQRT_INTEGER=0: pf_rsqrtf is 1.0f / sqrtf(x) bit for bit (the
    variant's extension against numpy's IEEE float32 operations on every
    float in [1, 4): every significand of both exponent parities, which
    scaling by powers of 4 maps onto every normal float), and that is
    within 0.75 FLT_EPSILON of 1 / sqrt(x), relative (pf_config.h)."""
    mod = build_extension(VARIANTS["rsqrt-libm"][0], "_fusion", str(tmp_path))
    x = np.arange(0x3F800000, 0x40800000, dtype=np.uint32).view(np.float32)
    got = np.empty_like(x)
    mod.rsqrtf(x, got)
    want = np.float32(1.0) / np.sqrt(x)
    assert np.array_equal(got.view(np.uint32), want.view(np.uint32))
    exact = 1.0 / np.sqrt(x.astype(np.float64))
    rel = np.abs(got.astype(np.float64) - exact) / exact / np.finfo(np.float32).eps
    assert rel.max() <= 0.75, rel.max()
    assert rel.max() > 0.52  # not within the integer path's bound: the option differs
