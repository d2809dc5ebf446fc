"""The release artefacts: an sdist (what it holds: the package sources, the
C module, LICENSE, the tests and their vectors, the benchmarks, the docs
and examples/), unpacked and built with ``pip wheel .`` under PEP 517 build
isolation (only the declared build requirements present); the wheel is
small and stripped, installs in a fresh virtual environment, and works
from outside any source tree: import and fuse, the console script, the
tests shipped in the sdist. Run from a source tree without built
extensions, ``import pyfusion`` says so plainly (no circular-import
message). The STM32 example builds from the sdist to the image this tree
builds.

Slow (a few minutes: pip fetches the build requirements and compiles the
extensions from scratch)."""
import importlib.util
import os
import subprocess
import sys
import tarfile
import venv
import zipfile

import pytest
from conftest import ROOT, need

WHEEL_MAX_BYTES = 1_000_000

SMOKE = (
    "import numpy as np, pyfusion, importlib.metadata as md\n"
    "assert md.version('pyfusion-ahrs') == pyfusion.__version__\n"
    "reqs = md.requires('pyfusion-ahrs') or []\n"
    "assert [r for r in reqs if 'extra' not in r] == ['numpy>=1.23'], reqs\n"
    "f = pyfusion.Fusion(0.01)\n"
    "assert f.mode == 'robust'\n"
    "q, st = f.update_batch(np.zeros((5, 3)), np.tile([0, 0, 9.8], (5, 1)), "
    "np.tile([0, 20, -30.0], (5, 1)))\n"
    "assert st.tolist() == [0] * 5 and abs(np.linalg.norm(q[-1]) - 1) < 1e-6\n"
    "print(pyfusion.__file__)\n"
)


def _run(*args, **kw):
    return subprocess.run(args, capture_output=True, text=True, timeout=1500, **kw)


def _ok(res):
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return res


def _stripped(data):
    """Section names of an ELF image (bytes): no debug information, no
    symbol table beyond the dynamic one."""
    from io import BytesIO

    from elftools.elf.elffile import ELFFile
    names = [s.name for s in ELFFile(BytesIO(data)).iter_sections()]
    return not any(n.startswith(".debug") for n in names) and ".symtab" not in names, names


def test_build_drops_files_of_an_earlier_build(tmp_path):
    """build_py into a build directory holding a module the package no
    longer has (and a dropped extension): they are removed, what the
    package has is there, the current extensions are left to build_ext."""
    lib = tmp_path / "lib"
    pkg = lib / "pyfusion"
    pkg.mkdir(parents=True)
    stale = [pkg / "score.py", pkg / "sim.pyi", pkg / "_gone.cpython-311-x86_64-linux-gnu.so"]
    ext = pkg / "_fusion.cpython-311-x86_64-linux-gnu.so"
    for p in stale + [ext]:
        p.write_text("")
    _ok(_run(sys.executable, "setup.py", "-q", "build_py", "--build-lib", str(lib), cwd=ROOT))
    assert not [p for p in stale if p.exists()]
    assert ext.exists()
    have = {p.name for p in pkg.iterdir()}
    want = {f for f in os.listdir(os.path.join(ROOT, "pyfusion"))
            if f.endswith((".py", ".pyi")) or f == "py.typed"}
    assert want <= have, want - have


@pytest.mark.slow
def test_sdist_wheel_and_installed_package(tmp_path):
    if os.environ.get("PYFUSION_SKIP_PACKAGING") == "1":
        pytest.skip("PYFUSION_SKIP_PACKAGING=1")
    need("build", importlib.util.find_spec("build"))
    # 1. the sdist, and what it holds
    dist = tmp_path / "dist"
    _ok(_run(sys.executable, "-m", "build", "--sdist", "--no-isolation", "-o", str(dist), ROOT))
    (sdist,) = dist.glob("*.tar.gz")
    with tarfile.open(sdist) as tf:
        names = tf.getnames()
        top = names[0].split("/")[0]
        tf.extractall(tmp_path / "src", filter="data")
    rel = {n.split("/", 1)[1] for n in names if "/" in n}
    for want in ("LICENSE", "README.md", "pyproject.toml", "setup.py", "Makefile",
                 "csrc/pf_fusion.c", "csrc/numerics.flags", "pyx/_fusion.pyx", "pyx/_csv.pyx",
                 "pyfusion/fusion.py", "pyfusion/py.typed", "tests/test_fusion.py",
                 "tests/fuzz/fuzz_pf.c", "tests/c/vectors.c", "bench/csv_speed.py",
                 "bench/cortex_m3/Makefile", "docs/design.md", "docs/api/conf.py",
                 "examples/stm32f103/main.c"):
        assert want in rel, want
    assert not [n for n in rel if n.endswith((".so", ".o", ".pyc"))]
    src = tmp_path / "src" / top

    # 2. pip wheel . in the unpacked sdist: a PEP 517 build with isolation
    wheels = tmp_path / "wheels"
    _ok(_run(sys.executable, "-m", "pip", "wheel", "-q", "--disable-pip-version-check",
             "--no-deps", "-w", str(wheels), ".", cwd=str(src)))
    (whl,) = wheels.glob("pyfusion_ahrs-*.whl")
    assert whl.stat().st_size <= WHEEL_MAX_BYTES, whl.stat().st_size
    with zipfile.ZipFile(whl) as zf:
        files = zf.namelist()
        sos = [n for n in files if n.endswith(".so")]
        assert {os.path.basename(n).split(".")[0] for n in sos} >= {
            "_fusion", "_fusion_fx", "_calib", "_sensors", "_csv"}
        for n in sos:
            ok, sections = _stripped(zf.read(n))
            assert ok, (n, sections)
        assert any(n.endswith(".dist-info/licenses/LICENSE") or n.endswith("/LICENSE")
                   for n in files), files
        entry = zf.read(next(n for n in files if n.endswith("entry_points.txt"))).decode()
        assert "pyfusion = pyfusion.__main__:main" in entry

    # 3. a fresh virtual environment: numpy and the wheel (pytest for step 5),
    # installed by this environment's pip into it (--python: no copy of pip
    # bootstrapped into the new environment first)
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = str(env_dir / "bin" / "python")
    _ok(_run(sys.executable, "-m", "pip", "--python", py, "install", "-q",
             "--disable-pip-version-check", str(whl), "pytest"))
    res = _ok(_run(py, "-c", "import numpy, pytest, sys; print(numpy.__file__)"))
    assert str(env_dir) in res.stdout  # installed there, not seen through this environment

    # 4. from outside any source tree: import and fuse, the console script
    work = tmp_path / "work"
    work.mkdir()
    res = _ok(_run(py, "-c", SMOKE, cwd=str(work)))
    assert str(env_dir) in res.stdout  # the installed copy
    exe = str(env_dir / "bin" / "pyfusion")
    res = _ok(_run(exe, "--version", cwd=str(work)))
    assert res.stdout.startswith("pyfusion-ahrs ")
    log = work / "log.csv"
    log.write_text("t,gx,gy,gz,ax,ay,az,mx,my,mz\n"
                   + "".join(f"{0.005 * i:.3f},0,0,0,0,0,9.81,0,20,-30\n" for i in range(300)))
    _ok(_run(exe, "fuse", str(log), "-o", str(work / "out.csv"), cwd=str(work)))
    assert len((work / "out.csv").read_text().splitlines()) == 301

    # 5. tests shipped in the sdist, run against the installed package
    res = _run(py, "-m", "pytest", "-q", "-p", "no:cacheprovider",
               str(src / "tests" / "test_objects.py"), str(src / "tests" / "test_fusion_dt.py"),
               cwd=str(work))
    assert res.returncode == 0 and " passed" in res.stdout, res.stdout[-3000:]

    # 6. the unpacked sdist is a source tree without built extensions: run
    # from its root, Python imports it (not the installed package) and must
    # say what to do, not fail with a circular import
    res = _run(py, "-c", "import pyfusion", cwd=str(src))
    assert res.returncode != 0
    assert "C extensions are not built" in res.stderr and "circular" not in res.stderr, res.stderr

    # 7. the firmware example builds from the sdist alone, to the same image
    # as from this tree (the same sources, flags and linker scripts); last,
    # so that without the cross compiler only this step is skipped
    need("arm-none-eabi-gcc")
    need("make")
    bins = []
    for tree in (src, ROOT):
        build = tmp_path / f"stm32_{len(bins)}"
        _ok(_run("make", "-s", "-C", os.path.join(str(tree), "examples", "stm32f103"),
                 f"BUILD={build}"))
        bins.append((build / "stm32_example.bin").read_bytes())
    assert len(bins[0]) > 10_000 and bins[0] == bins[1]
