"""The command line as a user meets it: pyfusion --version, help texts in
plain text (no RST markup), no advice to install a package that is not
published, and a plain message when Python imports a source tree without
built extensions (run from the clone's root) instead of the installed
package."""
import contextlib
import glob
import io
import os
import re
import shutil
import subprocess
import sys

import pytest

import pyfusion
from pyfusion import __main__ as cli

from conftest import ROOT
MARKUP = re.compile(r"``|:(func|class|meth|attr|mod):`")


def _main(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(argv)
        except SystemExit as exc:  # argparse's --help
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


def test_version():
    rc, out, _ = _main(["--version"])
    assert rc == 0 and out.startswith(f"pyfusion-ahrs {pyfusion.__version__} ")


def test_top_level_help_and_unknown_command():
    rc, out, _ = _main([])
    assert rc == 0 and "fuse" in out and not MARKUP.search(out)
    rc, _, err = _main(["nonsense"])
    assert rc == 2 and "unknown command 'nonsense'" in err


@pytest.mark.parametrize("command", sorted(cli.COMMANDS))
def test_help_is_plain_text(command):
    rc, out, err = _main([command, "--help"])
    assert rc == 0, err
    assert out.startswith(f"usage: pyfusion {command}")
    assert not MARKUP.search(out), MARKUP.search(out).group(0)


def test_no_advice_to_install_an_unpublished_distribution():
    """pyfusion-ahrs is not on PyPI: advice names what to pip install (or
    the extra of a clone, '.[plot]')."""
    files = glob.glob(os.path.join(ROOT, "pyfusion", "*.py")) + [os.path.join(ROOT, "README.md")]
    bad = []
    for path in files:
        with open(path) as fh:
            for k, line in enumerate(fh, 1):
                if re.search(r"pip install[^\n]*pyfusion-ahrs\[", line):
                    bad.append(f"{os.path.basename(path)}:{k}")
    assert not bad, bad


def test_source_tree_without_extensions_says_so(tmp_path):
    """A clone's root holds pyfusion/ without the built extensions: run from
    there, Python imports it rather than the installed package; the error
    says what happened and what to do (not Python's circular-import guess)."""
    shutil.copytree(os.path.join(ROOT, "pyfusion"), tmp_path / "pyfusion",
                    ignore=shutil.ignore_patterns("*.so", "*.pyd", "__pycache__"))
    (tmp_path / "csrc").mkdir()
    shutil.copy(os.path.join(ROOT, "csrc", "pf_fusion.c"), tmp_path / "csrc")
    # -S: without site-packages, where this tree's editable install would
    # hand the copy the extensions built here (a normal install does not)
    for cmd in (["-c", "import pyfusion"], ["-m", "pyfusion", "--version"]):
        res = subprocess.run([sys.executable, "-S", *cmd], capture_output=True, text=True,
                             cwd=str(tmp_path), env={k: v for k, v in os.environ.items()
                                                     if k != "PYTHONPATH"})
        assert res.returncode != 0
        assert "C extensions are not built" in res.stderr and "make build" in res.stderr
        assert "circular" not in res.stderr, res.stderr
