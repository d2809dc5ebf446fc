"""The package's types (py.typed): the modules annotated inline have every
public function and method annotated; the stubs shipped for the others
(pyfusion/*.pyi) match the runtime: every public name is declared, every
declared function and method has the runtime's parameter names; and mypy
accepts typical use."""
import ast
import importlib
import inspect
import os
import shutil
import subprocess
import sys
import textwrap

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKG = os.path.join(ROOT, "pyfusion")
STUBS = sorted(f[:-4] for f in os.listdir(PKG) if f.endswith(".pyi") and not f.startswith("_"))


def stub_tree(name):
    with open(os.path.join(PKG, name + ".pyi")) as fh:
        return ast.parse(fh.read())


def stub_defs(tree):
    """{qualified name: [parameter names]} for functions, {name: None} for the rest."""
    out = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out[node.name] = [a.arg for a in node.args.posonlyargs + node.args.args + node.args.kwonlyargs]
        elif isinstance(node, ast.ClassDef):
            out[node.name] = None
            for sub in node.body:
                if isinstance(sub, ast.FunctionDef):
                    out[f"{node.name}.{sub.name}"] = [a.arg for a in sub.args.posonlyargs + sub.args.args + sub.args.kwonlyargs]
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = None
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    out[t.id] = None
    return out


def _inline_annotated(name):
    """Public functions / methods of pyfusion/<name>.py missing an
    annotation (a parameter other than self / cls, or the return)."""
    with open(os.path.join(PKG, name + ".py")) as fh:
        tree = ast.parse(fh.read())
    missing = []

    def check(fn, where):
        if fn.name.startswith("_") and fn.name != "__init__":
            return
        args = fn.args.posonlyargs + fn.args.args + fn.args.kwonlyargs
        for a in args:
            if a.arg not in ("self", "cls") and a.annotation is None:
                missing.append(f"{where}{fn.name}({a.arg})")
        for a in (fn.args.vararg, fn.args.kwarg):
            if a is not None and a.annotation is None:
                missing.append(f"{where}{fn.name}(*{a.arg})")
        if fn.returns is None:
            missing.append(f"{where}{fn.name} -> ?")

    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            check(node, "")
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for sub in node.body:
                if isinstance(sub, ast.FunctionDef):
                    check(sub, node.name + ".")
    return missing


# Modules typed inline (no .pyi): the filter and the command line.
INLINE = sorted(f[:-3] for f in os.listdir(PKG)
                if f.endswith(".py") and not f.startswith("_") and f[:-3] not in STUBS
                and (f == "fusion.py" or f.startswith("cli_") or f == "csvlog.py"))


def test_every_public_module_is_typed():
    assert os.path.exists(os.path.join(PKG, "py.typed"))
    for name in ("fusion", "quat", "calib", "sensors"):
        assert name in STUBS or not _inline_annotated(name), name
    assert "fusion" in INLINE and not os.path.exists(os.path.join(PKG, "fusion.pyi"))


@pytest.mark.parametrize("name", INLINE)
def test_inline_annotations_are_complete(name):
    assert _inline_annotated(name) == []


@pytest.mark.parametrize("name", STUBS)
def test_stub_matches_runtime(name):
    mod = importlib.import_module("pyfusion." + name)
    defs = stub_defs(stub_tree(name))
    for public in getattr(mod, "__all__", []):
        assert public in defs, f"pyfusion.{name}.{public} is missing from {name}.pyi"
    for qual, params in defs.items():
        if params is None or qual.split(".")[-1].startswith("__") and qual.split(".")[-1] != "__init__":
            continue
        obj = mod
        for part in qual.split("."):
            obj = getattr(obj, part, None)
            if obj is None:
                break
        assert obj is not None, f"{name}.pyi declares {qual}, which does not exist"
        if isinstance(obj, property) or not callable(obj):
            continue
        try:
            sig = inspect.signature(obj)
        except (TypeError, ValueError):
            continue
        runtime = [p.name for p in sig.parameters.values() if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
        stub = [p for p in params if p not in ("self", "cls")]
        if runtime and runtime[0] in ("self", "cls"):
            runtime = runtime[1:]
        assert stub == runtime, f"{name}.{qual}: stub {stub} != runtime {runtime}"


def test_mypy_accepts_typical_use(tmp_path):
    if shutil.which("mypy") is None and importlib.util.find_spec("mypy") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("mypy is a test requirement")
        pytest.skip("mypy not installed")
    src = tmp_path / "use.py"
    src.write_text(textwrap.dedent("""
        import numpy as np
        import pyfusion

        f = pyfusion.Fusion(0.005)
        st: pyfusion.Status = f.update([0.0, 0.0, 0.0], [0.0, 0.0, 9.8], [0.0, 20.0, -30.0])
        q, s = f.update_batch(np.zeros((3, 3)), np.zeros((3, 3)))
        e = pyfusion.quat_to_euler(q, degrees=True)
        g = pyfusion.Fusion(0.005, 0.01, mode="paper")
        r = pyfusion.to_scipy(g.quat)
    """))
    bad = tmp_path / "bad.py"
    bad.write_text("import pyfusion\npyfusion.Fusion(0.005).update_batch()\n")
    cmd = [sys.executable, "-m", "mypy", "--no-incremental", "--cache-dir", str(tmp_path / "c"),
           "--ignore-missing-imports", "--follow-imports=silent"]
    env = dict(os.environ, MYPYPATH=ROOT)
    ok = subprocess.run(cmd + [str(src)], capture_output=True, text=True, cwd=ROOT, env=env)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    # and it is not blind: a call missing its arguments is reported
    ko = subprocess.run(cmd + [str(bad)], capture_output=True, text=True, cwd=ROOT, env=env)
    assert ko.returncode != 0 and "update_batch" in ko.stdout, ko.stdout
