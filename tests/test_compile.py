"""Every C file compiles warning-free (warnings as errors) for the host and
for the Cortex-M3, and the Cortex-M3 objects pull in no double precision."""
import glob
import os
import re
import subprocess

import pytest
from conftest import C_HARNESS, CSRC, csrc_flags, csrc_sources, need

SOURCES = csrc_sources()


STRICT = csrc_flags("numerics.flags") + csrc_flags("warnings.flags")
# Double-precision soft-float helpers and double libm entry points.
DOUBLE_SYMS = re.compile(
    r"^(__aeabi_d\w+|__aeabi_[fil]2d|__aeabi_ul2d|__(add|sub|mul|div)df3|__extendsfdf2|__truncdfsf2|"
    r"(sin|cos|tan|asin|acos|atan|atan2|sqrt|pow|exp|log|log10|fabs|floor|ceil|fmod|hypot|round)$)"
)



# Allocation and stdio entry points csrc/ must not call.
NO_CALLS = re.compile(r"^(malloc|calloc|realloc|free|\w*printf|puts|putchar|fputs|fwrite|"
                      r"_sbrk|sbrk)$")


def _writable(nm, obj):
    """Symbols of writable data (.data, .bss, common) in obj."""
    out = subprocess.run([nm, str(obj)], capture_output=True, text=True, check=True).stdout
    return [ln.split()[-1] for ln in out.splitlines()
            if len(ln.split()) == 3 and ln.split()[1] in "DdBbCGgSs"]


def compile_one(cc, src, out, extra):
    cmd = [cc, *extra, *STRICT, "-I", CSRC, "-c", src, "-o", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, f"{' '.join(cmd)}\n{res.stderr}"
    assert res.stderr.strip() == "", res.stderr


def test_sources_exist():
    names = {os.path.basename(s) for s in SOURCES}
    assert {"pf_fusion.c", "pf_euler.c", "pf_paper_fx.c", "pf_euler_fx.c"} <= names


# Both settings of the compile-time fixed-point option (csrc/pf_config.h).
FIXED = pytest.mark.parametrize("fixed", ["-DPF_FIXED=0", "-DPF_FIXED=1"], ids=["float", "fixed"])


@pytest.mark.parametrize("src", SOURCES, ids=os.path.basename)
@pytest.mark.parametrize("opt", ["-O0", "-O2"])
@FIXED
def test_host_compiles_clean(src, opt, fixed, tmp_path):
    compile_one(need("gcc"), src, tmp_path / "x.o", [opt, fixed])


@pytest.mark.parametrize("src", SOURCES, ids=os.path.basename)
@pytest.mark.parametrize("opt", ["-O2", "-Os"])
@FIXED
def test_cortex_m3_compiles_clean_without_doubles(src, opt, fixed, tmp_path):
    cc = need("arm-none-eabi-gcc")
    obj = tmp_path / "x.o"
    compile_one(cc, src, obj, ["-mcpu=cortex-m3", "-mthumb", opt, fixed])
    nm = need("arm-none-eabi-nm")
    undef = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split()
    bad = [s for s in undef if DOUBLE_SYMS.match(s)]
    assert not bad, f"{os.path.basename(src)} references double precision: {bad}"
    # no allocation, no output, no mutable global or static (the README's
    # "no allocation, no globals, no printf": state lives in caller structs)
    assert not [s for s in undef if NO_CALLS.match(s)], [s for s in undef if NO_CALLS.match(s)]
    assert not _writable(nm, obj), f"{os.path.basename(src)} has mutable data: {_writable(nm, obj)}"


def test_headers_compile_as_cplusplus(tmp_path):
    """pf.h has its extern "C" guards: a C++ firmware can include it."""
    cxx = need("g++")
    src = os.path.join(C_HARNESS, "cplusplus.cpp")
    res = subprocess.run([cxx, "-std=c++11", "-Wall", "-Werror", "-I", CSRC, "-c", src, "-o",
                          str(tmp_path / "t.o")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_double_detector_is_not_blind(tmp_path):
    """The symbol check really catches a double: compile a deliberate one."""
    cc = need("arm-none-eabi-gcc")
    src = tmp_path / "d.c"
    src.write_text("double f(double x) { return x * 3.0; }\n")
    obj = tmp_path / "d.o"
    subprocess.run([cc, "-mcpu=cortex-m3", "-mthumb", "-O2", "-c", str(src), "-o", str(obj)], check=True)
    undef = subprocess.run([need("arm-none-eabi-nm"), "-u", str(obj)], capture_output=True, text=True).stdout.split()
    assert any(DOUBLE_SYMS.match(s) for s in undef)


def test_globals_and_printf_detectors_are_not_blind(tmp_path):
    """A file with a mutable static, a global and calls to malloc and printf
    is caught by both checks above."""
    cc, nm = need("arm-none-eabi-gcc"), need("arm-none-eabi-nm")
    src = tmp_path / "g.c"
    src.write_text("#include <stdio.h>\n#include <stdlib.h>\nint g_count;\n"
                   "int f(int x) { static int n = 1; n += x; g_count++; printf(\"%d\", n);\n"
                   "  return (int)(malloc(4) != 0); }\n")
    obj = tmp_path / "g.o"
    subprocess.run([cc, "-mcpu=cortex-m3", "-mthumb", "-O2", "-fno-common", "-c", str(src),
                    "-o", str(obj)], check=True)
    undef = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True).stdout.split()
    assert {"malloc", "printf"} <= {s for s in undef if NO_CALLS.match(s)}
    assert len(_writable(nm, obj)) == 2


# ---- the layering of csrc/ (docs/design.md) ----------------------------------

INTERNAL_HEADERS = {"pf_fx.h", "pf_robust_tick.h", "pf_linalg.h"}


def _includes():
    """{file: set of csrc headers it includes}."""
    out = {}
    for path in sorted(glob.glob(os.path.join(CSRC, "*.[ch]"))):
        with open(path) as fh:
            out[os.path.basename(path)] = set(re.findall(r'^#include "(pf_\w+\.h)"', fh.read(),
                                                         flags=re.M))
    return out


def _cycle(graph):
    """A cycle of the directed graph {node: set of nodes}, or None."""
    state = {}

    def visit(n, path):
        state[n] = 1
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return path[path.index(m):] + [m] if m in path else [n, m]
            if m not in state:
                c = visit(m, path + [m])
                if c:
                    return c
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            c = visit(n, [n])
            if c:
                return c
    return None


def _calls(tmp_path, fixed):
    """{source: set of other sources whose functions it calls}, from the
    symbols of the host objects."""
    cc = need("gcc")
    nm = need("nm")
    defined, undefined = {}, {}
    for src in SOURCES:
        name = os.path.basename(src)
        obj = tmp_path / (name + ".o")
        compile_one(cc, src, obj, ["-O2", fixed])
        out = subprocess.run([nm, str(obj)], capture_output=True, text=True, check=True).stdout
        for ln in out.splitlines():
            parts = ln.split()
            if len(parts) == 3 and parts[1] in "TDRB":
                defined[parts[2]] = name
            elif len(parts) == 2 and parts[0] == "U":
                undefined.setdefault(name, set()).add(parts[1])
    return {n: {defined[s] for s in u if s in defined and defined[s] != n}
            for n, u in undefined.items()}


def test_headers_form_no_include_cycle():
    inc = _includes()
    assert _cycle({h: v for h, v in inc.items() if h.endswith(".h")}) is None


@FIXED
def test_sources_form_no_call_cycle_and_calls_go_down(fixed, tmp_path):
    """No call cycle between files; within a fusion mode the integer file
    calls the float one (its fallback) and never the reverse; the algorithm
    files never call the public dispatch (pf_fusion.c)."""
    calls = _calls(tmp_path, fixed)
    assert _cycle(calls) is None, _cycle(calls)
    for mode in ("paper", "robust", "euler"):
        assert f"pf_{mode}_fx.c" not in calls.get(f"pf_{mode}.c", set()) or mode == "euler"
        assert f"pf_{mode}.c" not in calls.get(f"pf_{mode}_fx.c", set()) or mode != "euler"
    for src, callees in calls.items():
        if src != "pf_fusion.c":
            assert "pf_fusion.c" not in callees, src


def test_only_the_api_includes_the_api_header():
    """pf_fusion.h is the public API on top: no algorithm file includes it,
    and the umbrella pf.h includes no internal header."""
    inc = _includes()
    users = {f for f, hs in inc.items() if "pf_fusion.h" in hs}
    assert users == {"pf_fusion.c", "pf.h"}, users
    assert not inc["pf.h"] & INTERNAL_HEADERS
    for h in INTERNAL_HEADERS & set(inc):
        with open(os.path.join(CSRC, h)) as fh:
            assert "internal" in fh.read(40 * 80), h


def test_readme_layout_names_every_c_file():
    """The README's layout row for csrc/ names every file of the folder
    (a brace group {h,c} counts for both), and no file that is gone."""
    with open(os.path.join(os.path.dirname(CSRC), "README.md")) as fh:
        row = next(line for line in fh if line.startswith("| `csrc/` |"))
    named = set()
    for stem, exts in re.findall(r"`(pf\w*)\.(\{[a-z,]+\}|[a-z]+)`", row):
        for ext in exts.strip("{}").split(","):
            named.add(f"{stem}.{ext}")
    present = {f for f in os.listdir(CSRC) if re.fullmatch(r"pf\w*\.[ch]", f)}
    assert present - named == set(), f"not in the README's layout: {sorted(present - named)}"
    assert named - present == set(), f"in the README's layout but not in csrc/: {sorted(named - present)}"
