"""The examples of the README and of the docstrings are run, as doctests:
what they print is what the package does."""
import doctest
import importlib
import os
import pkgutil
import re
import warnings

import numpy as np
import pytest

import pyfusion

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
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
