"""Every public C function, under AddressSanitizer + UndefinedBehaviorSanitizer,
gives bit for bit what the Python extension (gcc -O2) gives.

tests/c/vectors.c is built with clang -O1 -fsanitize=address,undefined
-fno-sanitize-recover=all and the project's numerics flags. This test writes
the vectors (the edge cases of the Python tests: the bad-input table, NaN/Inf,
zero and parallel vectors, rails and overflow markers, plus random and
simulated samples), runs the program, and compares each output line with
the line formatted from the extension's result for the same inputs. Any
sanitizer report aborts the program, which fails the test. The robust
mode's read-outs it prints (pf_robust_quat_out, pf_robust_fx_quat_out) are
also checked against their float64 definition from the state it prints,
and the DLPF delays are the data sheet's (tests/c_vectors.py).
"""
import importlib
import os
import subprocess

import pytest
from c_vectors import build_script, extension_is_current, readout_errors
from conftest import C_HARNESS, CSRC, ROOT, csrc_flags, csrc_sources, need

PROG = os.path.join(C_HARNESS, "vectors.c")

# Build variants: the default float build against pyfusion._fusion, and the
# PF_FIXED=1 build (paper mode and Euler in Q30 integers, pf_config.h)
# against pyfusion._fusion_fx, the same wrapper built with that macro.
VARIANTS = {"float": ([], "pyfusion._fusion"), "fixed": (["-DPF_FIXED=1"], "pyfusion._fusion_fx")}


@pytest.fixture(scope="module", params=sorted(VARIANTS))
def program(request, tmp_path_factory):
    cc = need("clang")
    defines, modname = VARIANTS[request.param]
    try:
        fus = importlib.import_module(modname)
    except ImportError:
        if request.param == "float":
            raise
        pytest.skip(f"{modname} not built")
    out = str(tmp_path_factory.mktemp("vectors") / "vectors")
    cmd = [cc, "-g", "-O1", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
           "-fno-sanitize-recover=all", *csrc_flags("numerics.flags"), *csrc_flags("warnings.flags"),
           *defines, "-I", CSRC, *csrc_sources(),
           PROG, "-lm", "-o", out]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return out, fus


def test_vectors_bit_exact_under_sanitizers(program):
    program, fus = program
    if not extension_is_current():
        msg = "pyfusion extension older than csrc/: run make build"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    s = build_script(fus)
    res = subprocess.run([program], input="\n".join(s.lines) + "\n", capture_output=True, text=True,
                         timeout=600, env=dict(os.environ, ASAN_OPTIONS="detect_leaks=0",  # LSan needs ptrace
                                               UBSAN_OPTIONS="print_stacktrace=1"))
    assert res.returncode == 0, res.stderr[-4000:]
    assert "runtime error" not in res.stderr and "Sanitizer" not in res.stderr, res.stderr[-4000:]
    got = [line.strip() for line in res.stdout.splitlines()]
    assert len(got) == len(s.expect)
    bad = [(i, e, g) for i, (e, g) in enumerate(zip(s.expect, got)) if e != g]
    assert not bad, f"{len(bad)} of {len(got)} lines differ; first: expected {bad[0][1]!r}, got {bad[0][2]!r}"
    # the read-outs against their definition in float64 (c_vectors.READOUT_TOL)
    assert len(s.readouts) > 100
    errs = readout_errors(s, got)
    assert not errs, f"{len(errs)} of {len(s.readouts)} read-outs: {errs[:3]}"
    # the vectors reach every status of every function family
    statuses = {int(line.split()[0]) for line in got if line and line.split()[0].lstrip("-").isdigit()}
    for code in (0, -1, -2, -3, -4, -5, -20, -21, -22, -24, -25, -26, -28, -30, -31, -40, -41, -42,
                 -43, -44):
        assert code in statuses, code


def test_sanitizer_build_catches_an_overrun(tmp_path):
    """The build really instruments: a batch told it has more rows than it
    was given reads past the heap buffer, and ASan must stop it."""
    exe = str(tmp_path / "overrun")
    cmd = [need("clang"), "-g", "-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
           *csrc_flags("numerics.flags"), "-I", CSRC, os.path.join(C_HARNESS, "overrun.c"),
           *csrc_sources(), "-lm", "-o", exe]
    subprocess.run(cmd, check=True, capture_output=True)
    res = subprocess.run([exe], capture_output=True, text=True,
                         env=dict(os.environ, ASAN_OPTIONS="detect_leaks=0"))
    assert res.returncode != 0 and "heap-buffer-overflow" in res.stderr


PUBLIC_HEADERS = ("pf_fusion.h", "pf_euler.h", "pf_sensors.h", "pf_calib.h", "pf_calib_imu.h",
                  "pf_paper.h", "pf_robust.h", "pf_attitude.h")


def public_functions():
    """Every function the public headers declare (prototypes and inline
    accessors), by name: the API both harnesses must cover."""
    import re
    names = set()
    for h in PUBLIC_HEADERS:
        with open(os.path.join(CSRC, h)) as fh:
            text = fh.read()
        text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
        names |= set(re.findall(r"^(?:PF_INLINE\s+)?[a-z_0-9]+\s*\*?\s*(pf_[a-z0-9_]+)\(", text, flags=re.M))
    return sorted(names)


@pytest.mark.parametrize("harness", ["tests/c/vectors.c", "tests/fuzz/fuzz_pf.c"])
def test_harnesses_cover_every_public_function(harness):
    names = public_functions()
    assert len(names) >= 30
    with open(os.path.join(ROOT, harness)) as fh:
        src = fh.read()
    missing = [n for n in names if n + "(" not in src]
    assert not missing, f"{harness} does not call {missing}"
