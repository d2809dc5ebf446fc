"""Sphinx configuration of the API reference (make docs).

The pages are built from the package's own numpydoc docstrings: the
package is imported (the built extensions: make build first), nothing is
copied by hand.
"""
import os
import sys

sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))

import pyfusion  # noqa: E402

project = "pyfusion"
author = "the pyfusion authors"
copyright = "2025, the pyfusion authors"
release = version = pyfusion.__version__

extensions = ["sphinx.ext.autodoc", "numpydoc"]
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": True}
# the docstrings' own sections are numpydoc's; no class-member autosummary
# tables (each member is documented in place)
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
default_role = "obj"
nitpicky = False
html_theme = "alabaster"
html_title = f"pyfusion {release}"
exclude_patterns = ["_build"]


# The docstrings are written to read well in help() and in a terminal: |x|
# is a magnitude (not an RST substitution), and an indented or column-aligned
# paragraph is a table or a layout (not a block quote). Such paragraphs are
# shown as literal blocks, as the reader of help() sees them.
import re  # noqa: E402

_COLUMNS = re.compile(r"\S {2,}\S")


def _indent(s):
    return len(s) - len(s.lstrip())


def _paragraphs(lines):
    block = []
    for line in lines:
        if line.strip():
            block.append(line)
        elif block:
            yield block
            block = []
    if block:
        yield block


def _tidy(app, what, name, obj, options, lines):
    out, prev = [], None
    for para in _paragraphs(lines):
        head = para[0].lstrip()
        structural = head.startswith((":", "..", ">>>", "*", "- ", "="))
        after_literal = prev is not None and prev[-1].rstrip().endswith("::") and \
            _indent(para[0]) > _indent(prev[0])
        layout = not structural and not after_literal and (
            (prev is not None and _indent(para[0]) > _indent(prev[0])
             and not prev[0].lstrip().startswith(":"))
            or sum(bool(_COLUMNS.search(x)) for x in para) >= 2
            or any(_indent(x) > _indent(para[0]) for x in para[1:]))
        if layout:
            base = " " * _indent(para[0])
            out += [base + "::", ""] + ["    " + x for x in para] + [""]
        elif after_literal or structural and head.startswith(">>>"):
            out += para + [""]
        else:
            out += [x.replace("|", "\\|") for x in para] + [""]
        prev = para
    lines[:] = out


def setup(app):
    app.connect("autodoc-process-docstring", _tidy, priority=600)
