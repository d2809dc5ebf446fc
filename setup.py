"""Build of the pyfusion extension modules.

Each ``pyx/_<name>.pyx`` becomes ``pyfusion._<name>`` (``_csv`` is host
code only, the CSV reader and writer of the command line). The C sources an
extension needs are named in its own ``# distutils: sources = ...`` header
line, so a module links only what it wraps. The numerics flags come from
``csrc/numerics.flags``, the same file the Cortex-M3 firmware build reads:
there is one truth for how floats are compiled (no fast-math, no FMA
contraction), which is what makes host and firmware results bit-identical.
"""
import glob
import os
import sys

import numpy as np
from Cython.Build import cythonize
from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py

HERE = os.path.dirname(os.path.abspath(__file__))


def _flags(name):
    with open(os.path.join(HERE, "csrc", name)) as fh:
        return fh.read().split()


NUMERICS = _flags("numerics.flags")
# -std=c99 applies to the C sources; Cython's generated C needs GNU extensions
# on some Pythons, so the extension's own file is compiled as gnu99 (the
# numerics flags are identical otherwise).
compile_args = ["-O2"] + ["-std=gnu99" if f == "-std=c99" else f for f in NUMERICS]
link_args = []
if sys.platform == "win32":  # pragma: no cover - MSVC spells these differently
    compile_args = ["/O2", "/fp:strict"]
elif os.environ.get("PYFUSION_DEBUG") != "1":
    # Release builds without debug information (Python's own CFLAGS ask for
    # -g): -g0 after them, and the linker strips what is left, so a wheel
    # carries code only. PYFUSION_DEBUG=1 keeps the symbols.
    compile_args.append("-g0")
    link_args = ["-Wl,-S,-x"] if sys.platform == "darwin" else ["-s"]

macros = [("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")]

extensions = []
for pyx in sorted(glob.glob(os.path.join("pyx", "_*.pyx"))):
    stem = os.path.splitext(os.path.basename(pyx))[0]
    extensions.append(
        Extension(
            "pyfusion." + stem,
            [pyx],
            include_dirs=["csrc", "pyx", np.get_include()],
            # A copy per extension: cythonize appends a module's own
            # "# distutils: define_macros" (e.g. PF_FIXED=1 of _fusion_fx) to
            # this list in place, which would leak into every extension.
            define_macros=list(macros),
            extra_compile_args=compile_args,
            extra_link_args=link_args,
        )
    )

class BuildExtPerModule(build_ext):
    """Object files in a directory per extension.

    Several extensions compile the same csrc/*.c with different macros
    (_fusion_fx with PF_FIXED=1); in build_ext's shared temp directory the
    second would reuse the first one's pf_fusion.o, silently linking the
    wrong variant. Extensions are built one after another (the temp
    directory is switched per extension, which parallel threads would race
    on)."""

    def finalize_options(self):
        super().finalize_options()
        self.parallel = False

    def build_extension(self, ext):
        base = self.build_temp
        self.build_temp = os.path.join(base, ext.name)
        try:
            super().build_extension(ext)
        finally:
            self.build_temp = base


class BuildPyNoStale(build_py):
    """build_py that also removes what build/lib/pyfusion holds from an
    earlier build but the package no longer has (a module deleted or moved,
    an extension dropped): pip wheel . in a used tree reuses build/lib, and
    the wheel takes everything it finds there."""

    def run(self):
        super().run()
        keep = {os.path.abspath(p) for p in self.get_outputs(include_bytecode=True)}
        stems = {e.name.rsplit(".", 1)[1] for e in extensions}
        pkg = os.path.join(self.build_lib, "pyfusion")
        for path in glob.glob(os.path.join(pkg, "*")):
            name = os.path.basename(path)
            if os.path.abspath(path) in keep or not os.path.isfile(path):
                continue
            if name.split(".")[0] in stems and name.endswith((".so", ".pyd")):
                continue  # an extension of this build (build_ext puts it there)
            os.remove(path)


setup(
    cmdclass={"build_ext": BuildExtPerModule, "build_py": BuildPyNoStale},
    ext_modules=cythonize(
        extensions,
        compiler_directives={
            "language_level": 3,
            "boundscheck": False,
            "wraparound": False,
            "cdivision": True,
            "initializedcheck": False,
        },
    ),
)
