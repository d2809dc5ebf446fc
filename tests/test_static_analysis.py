"""cppcheck and clang-tidy are clean on csrc/ (Debian packages `cppcheck`,
`clang-tidy`; installed in CI by .ci/sysdeps.sh).

cppcheck: `--enable=warning,portability` (plus its always-on error class:
out-of-bounds, null pointers, uninitialised data, undefined shifts...), C99,
`--platform=unix32` (int, long and pointers 32 bits, as on the Cortex-M3)
and again `--platform=unix64` (the host the Python extension runs on).
The `style` class is not enabled: its variableScope advice contradicts the
declarations-at-block-start the firmware code uses, and its
knownConditionTrueFalse fires on the batch loop bounds (false positives).
One false positive is suppressed by symbol: `inv_d` in the Cholesky solve of
pf_calib.c, which cppcheck thinks may be read uninitialised when n == 0
(no loop runs then).

clang-tidy: the checks of /.clang-tidy (clang-analyzer-*, bugprone-*,
cert-*, misc-*, portability-*, performance-*, with the two disabled checks
and the reason in that file), every warning an error, with the project's
numerics flags; once for the default build and once for the PF_FIXED=1
sources with that macro.

Each tool is also shown a file with planted bugs (tests/c/planted_bugs.c), so a test cannot pass
because the tool checked nothing.
"""
import glob
import os
import subprocess

import pytest
from conftest import C_HARNESS, CSRC, csrc_flags, need

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SOURCES = sorted(glob.glob(os.path.join(CSRC, "*.c")))

SUPPRESSIONS = """<?xml version="1.0"?>
<suppressions>
  <suppress><id>uninitvar</id><fileName>*pf_calib.c</fileName><symbolName>inv_d</symbolName></suppress>
</suppressions>
"""


def cppcheck(paths, platform, tmp_path):
    supp = tmp_path / "suppressions.xml"
    supp.write_text(SUPPRESSIONS)
    cmd = [need("cppcheck"), "--std=c99", "--enable=warning,portability", "--inline-suppr",
           "--error-exitcode=1", "-q", f"--platform={platform}", f"--suppress-xml={supp}",
           "-I", CSRC, *paths]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def clang_tidy(paths, defines=()):
    cmd = [need("clang-tidy"), "--quiet", f"--config-file={os.path.join(ROOT, '.clang-tidy')}",
           *paths, "--", *csrc_flags("numerics.flags"), *defines, "-I", CSRC]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT)


def test_sources_present():
    assert len(SOURCES) >= 5


@pytest.mark.parametrize("platform", ["unix32", "unix64"])
def test_cppcheck_clean(platform, tmp_path):
    res = cppcheck(SOURCES, platform, tmp_path)
    assert res.returncode == 0 and res.stderr.strip() == "", res.stderr + res.stdout


@pytest.mark.parametrize("variant", ["float", "fixed"])
def test_clang_tidy_clean(variant):
    """cppcheck checks every #if configuration itself; clang-tidy sees one,
    so the PF_FIXED=1 build's sources are checked again with it defined."""
    if variant == "float":
        res = clang_tidy(SOURCES)
    else:
        fx = [p for p in SOURCES if p.endswith("_fx.c")]
        if not fx:
            pytest.skip("no fixed-point sources")
        paths = fx + [os.path.join(CSRC, "pf_fusion.c"), os.path.join(CSRC, "pf_euler.c")]
        res = clang_tidy(paths, ["-DPF_FIXED=1"])
    findings = [ln for ln in res.stdout.splitlines() if ": warning:" in ln or ": error:" in ln]
    assert res.returncode == 0 and not findings, "\n".join(findings) or res.stderr[-3000:]


def test_tools_catch_planted_bugs(tmp_path):
    src = os.path.join(C_HARNESS, "planted_bugs.c")
    res = cppcheck([str(src)], "unix32", tmp_path)
    assert res.returncode != 0 and "arrayIndexOutOfBounds" in res.stderr, res.stderr
    res = clang_tidy([str(src)])
    assert res.returncode != 0 and "clang-analyzer-core.NullDereference" in res.stdout, res.stdout
