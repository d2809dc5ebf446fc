"""Size of the release wheel: an sdist of this tree, unpacked and built with
`pip wheel .` under build isolation (what a user without the tree gets),
its size and that of each extension in it, and whether the extensions
carry debug information or a symbol table. A benchmark, not a test: it
prints and records figures (tests/test_packaging.py asserts the limit).

    .venv/bin/python bench/wheel_size.py [--out bench/results/packaging.md]
"""
import argparse
import glob
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
import zipfile
from io import BytesIO

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def sections(data):
    """The ELF section names of an extension (bytes), or None without
    pyelftools (the firmware extra)."""
    try:
        from elftools.elf.elffile import ELFFile
    except ImportError:
        return None
    return [s.name for s in ELFFile(BytesIO(data)).iter_sections()]


def run(*args, **kw):
    res = subprocess.run(args, capture_output=True, text=True, **kw)
    if res.returncode != 0:
        raise SystemExit(res.stdout[-3000:] + res.stderr[-3000:])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(HERE, "results", "packaging.md"))
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        run(sys.executable, "-m", "build", "--sdist", "--no-isolation", "-o", tmp, ROOT)
        (sdist,) = glob.glob(os.path.join(tmp, "*.tar.gz"))
        with tarfile.open(sdist) as tf:
            top = tf.getnames()[0].split("/")[0]
            tf.extractall(tmp, filter="data")
        wheels = os.path.join(tmp, "wheels")
        run(sys.executable, "-m", "pip", "wheel", "-q", "--disable-pip-version-check", "--no-deps",
            "-w", wheels, ".", cwd=os.path.join(tmp, top))
        (whl,) = glob.glob(os.path.join(wheels, "*.whl"))
        size = os.path.getsize(whl)
        rows = []
        with zipfile.ZipFile(whl) as zf:
            for info in sorted(zf.infolist(), key=lambda i: i.filename):
                if not info.filename.endswith(".so"):
                    continue
                names = sections(zf.read(info))
                if names is None:
                    strip = "(pyelftools not installed)"
                else:
                    debug = [n for n in names if n.startswith(".debug")]
                    strip = ("none" if not debug and ".symtab" not in names
                             else ", ".join(debug + [n for n in names if n == ".symtab"]))
                rows.append((os.path.basename(info.filename), info.file_size, info.compress_size,
                             strip))
            n_files = len(zf.infolist())
    lines = [
        "# Size of the release wheel",
        "",
        f"Machine: {platform.machine()}, CPython {platform.python_version()}. Command: "
        "`python -m build --sdist` of the tree, unpacked, then `pip wheel . --no-deps` in it "
        "(PEP 517 build with isolation: only the declared build requirements; "
        f"`bench/wheel_size.py`). setup.py compiles release extensions with `-g0` and links "
        "them with `-s` (PYFUSION_DEBUG=1 keeps the symbols).",
        "",
        f"Wheel `{os.path.basename(whl)}`: **{size:,} bytes** ({size / 1e6:.3f} MB; the limit is "
        f"1 MB), {n_files} files.",
        "",
        "| extension | bytes | in the wheel (deflated) | debug sections / symbol table |",
        "|---|---:|---:|---|",
    ]
    lines += [f"| `{n}` | {a:,} | {b:,} | {s} |" for n, a, b, s in rows]
    text = "\n".join(lines) + "\n"
    print(text)
    with open(args.out, "w") as fh:
        fh.write(text)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
