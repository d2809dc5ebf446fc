"""The examples of the README and of the docstrings are run, as doctests:
what they print is what the package does; and the API reference (make docs:
Sphinx over the numpydoc docstrings) builds without a warning and has a
page entry for every public name."""
import doctest
import importlib
import importlib.util
import os
import pkgutil
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

import pyfusion
from conftest import ROOT, need

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
MODULES = sorted(m.name for m in pkgutil.iter_modules(pyfusion.__path__)
                 if not m.name.startswith("__"))


def _run(test, globs=None):
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # examples show warnings they catch themselves
        np.set_printoptions(legacy=False)
        runner.run(test, out=lambda s: report.append(s), clear_globs=False)
    return runner


report = []


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module("pyfusion." + name)
    tests = doctest.DocTestFinder().find(mod, "pyfusion." + name)
    report.clear()
    failed = sum(_run(t).failures for t in tests)
    assert failed == 0, "".join(report)


def readme_blocks():
    with open(os.path.join(ROOT, "README.md")) as fh:
        text = fh.read()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_examples_run():
    """Every ```python block of the README, in order, in one namespace
    (each may use what the blocks before it defined); each is a doctest."""
    blocks = readme_blocks()
    assert len(blocks) >= 5
    globs = {}
    parser = doctest.DocTestParser()
    report.clear()
    failed = 0
    for k, block in enumerate(blocks):
        assert ">>>" in block, f"README python block {k} is not a doctest"
        test = parser.get_doctest(block, globs, f"README block {k}", "README.md", 0)
        r = _run(test)
        failed += r.failures
        globs = test.globs
    assert failed == 0, "".join(report)
    assert sum(len(parser.get_examples(b)) for b in blocks) >= 30


def test_api_reference_builds(tmp_path):
    """docs/api as make docs builds it (-W: a warning fails), into a scratch
    directory; every name of pyfusion.__all__ is documented on a page."""
    need("sphinx", importlib.util.find_spec("sphinx"))
    need("numpydoc", importlib.util.find_spec("numpydoc"))
    out = tmp_path / "html"
    res = subprocess.run([sys.executable, "-m", "sphinx", "-q", "-W", "-E", "-b", "html",
                          os.path.join(ROOT, "docs", "api"), str(out)],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    html = "".join(p.read_text() for p in out.glob("*.html"))
    ids = set(re.findall(r'id="(pyfusion\.[\w.]+)"', html))
    public = [n for n in pyfusion.__all__ if not n.isupper() or n == "ATAN2_MAX_ERR_RAD"]
    missing = [n for n in public
               if not any(i == f"pyfusion.{n}" or i.endswith("." + n) for i in ids)]
    assert not missing, missing
    for method in ("Fusion.update_batch", "Fusion.update", "Fusion.state_bytes"):
        assert f"pyfusion.{method}" in ids, method
    # numpydoc rendered the sections (a field list of parameters), not raw text
    page = (out / "filter.html").read_text()
    assert "Parameters" in page and "field-list" in page and "----------" not in page
