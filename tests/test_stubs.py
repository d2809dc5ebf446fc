"""The package's types (py.typed): hand-written stubs (.pyi) for the extension
modules only, each matching the .pyx it describes and the module at run
time; inline annotations on the public functions of the pure-Python modules;
and mypy accepts typical use, the package itself, and reports misuse."""
import ast
import importlib
import inspect
import os
import re
import subprocess
import sys
import textwrap

import pytest
from conftest import ROOT, need

PKG = os.path.join(ROOT, "pyfusion")
PYX = os.path.join(ROOT, "pyx")
EXTENSIONS = sorted(f[:-4] for f in os.listdir(PYX) if f.startswith("_") and f.endswith(".pyx"))
STUBS = sorted(f[:-4] for f in os.listdir(PKG) if f.endswith(".pyi"))
# The modules of the API; the commands (cli_*, demo) are not an API.
PURE = sorted(f[:-3] for f in os.listdir(PKG)
              if f.endswith(".py") and f[:-3] not in STUBS and f not in ("__init__.py", "__main__.py")
              and not f.startswith("cli_") and f != "demo.py")


def stub_defs(name):
    """{qualified name: [parameter names]} for the functions and methods of
    pyfusion/<name>.pyi, {name: None} for its other names; a star import
    from a sibling stub brings that stub's names."""
    with open(os.path.join(PKG, name + ".pyi")) as fh:
        tree = ast.parse(fh.read())
    out = {}
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level == 1 and node.names[0].name == "*":
            out.update(stub_defs(node.module))
        elif isinstance(node, ast.FunctionDef):
            out[node.name] = _params(node)
        elif isinstance(node, ast.ClassDef):
            out[node.name] = None
            for sub in node.body:
                if isinstance(sub, ast.FunctionDef):
                    prop = any(isinstance(d, ast.Name) and d.id == "property" for d in sub.decorator_list)
                    out[f"{node.name}.{sub.name}"] = None if prop else _params(sub)
                elif isinstance(sub, ast.AnnAssign) and isinstance(sub.target, ast.Name):
                    out[f"{node.name}.{sub.target.id}"] = None
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = None
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    out[t.id] = None
    return out


def _params(fn):
    a = fn.args
    names = [p.arg for p in a.posonlyargs + a.args + a.kwonlyargs]
    if a.kwarg is not None:
        names.append("**" + a.kwarg.arg)
    return [n for n in names if n not in ("self", "cls")]


def _split_top(s):
    """Split at the commas outside brackets (memoryview types hold commas)."""
    out, depth, cur = [], 0, ""
    for ch in s:
        depth += ch in "[(" and 1 or ch in "])" and -1 or 0
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    return [p.strip() for p in out + [cur] if p.strip()]


def pyx_defs(name):
    """{qualified name: [parameter names]} of every def in pyx/<name>.pyx and
    the files it includes; a cdef class's __cinit__ counts as __init__."""
    with open(os.path.join(PYX, name + ".pyx")) as fh:
        src = fh.read()
    out = {}
    for inc in re.findall(r'^include "(\w+)\.pyx"', src, flags=re.M):
        out.update(pyx_defs(inc))
    cls = None
    for m in re.finditer(r'^(cdef class (\w+)|( *)def (\w+)\(([^)]*)\))', src, flags=re.M):
        if m.group(2):
            cls = m.group(2)
            continue
        indent, fn, args = m.group(3), m.group(4), m.group(5)
        names = []
        for p in _split_top(args.replace("\n", " ")):
            p = p.split("=")[0].strip()
            names.append(p if p.startswith("**") else re.findall(r"\w+$", p)[0])
        names = [n for n in names if n != "self"]
        fn = "__init__" if fn == "__cinit__" else fn
        out[f"{cls}.{fn}" if indent else fn] = names
        if not indent:
            cls = None
    return out


def test_stubs_are_the_extension_modules():
    assert EXTENSIONS and {"_fusion", "_fusion_fx", "_calib", "_sensors"} <= set(EXTENSIONS)
    missing = [e for e in EXTENSIONS if e not in STUBS]
    assert not missing, f"extension modules without a stub: {missing}"
    extra = set(STUBS) - set(EXTENSIONS)
    assert not extra, f"stubs of pure-Python modules (annotate the module instead): {sorted(extra)}"
    assert os.path.exists(os.path.join(PKG, "py.typed"))


@pytest.mark.parametrize("name", EXTENSIONS)
def test_extension_stub_matches_source_and_runtime(name):
    """Every public name of the extension (and of its classes) is declared;
    every declared name exists; every declared function and method is a def
    of the .pyx with the same parameter names (Cython keeps no signatures
    to inspect), properties and fields aside."""
    mod = importlib.import_module("pyfusion." + name)
    defs, src = stub_defs(name), pyx_defs(name)
    public = [n for n in dir(mod) if not n.startswith("_") and not inspect.ismodule(getattr(mod, n))]
    assert public
    for n in public:
        assert n in defs, f"pyfusion.{name}.{n} is missing from {name}.pyi"
        if inspect.isclass(getattr(mod, n)):
            for attr in vars(getattr(mod, n)):
                if not attr.startswith("_"):
                    assert f"{n}.{attr}" in defs, f"{name}.pyi lacks {n}.{attr}"
    for qual, params in defs.items():
        if qual.startswith("_"):
            continue  # the stub's own type aliases
        obj = mod
        for part in qual.split("."):
            obj = getattr(obj, part, None)
        assert obj is not None, f"{name}.pyi declares {qual}, which does not exist"
        if params is not None:
            assert qual in src, f"{name}.pyi declares {qual}(), not a def of pyx/{name}.pyx"
            assert params == src[qual], f"{name}.{qual}: stub {params} != pyx {src[qual]}"


def _public_functions(tree):
    """(name, node) of the public functions and public classes' public
    methods (and __init__) of a module's AST."""
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
            yield node.name, node
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for sub in node.body:
                if isinstance(sub, ast.FunctionDef) and (not sub.name.startswith("_")
                                                         or sub.name == "__init__"):
                    yield f"{node.name}.{sub.name}", sub


@pytest.mark.parametrize("name", PURE)
def test_pure_module_is_annotated(name):
    """Every public function and method of a pure-Python module without a
    stub has a type on each parameter and on its return, and every name of
    __all__ exists."""
    with open(os.path.join(PKG, name + ".py")) as fh:
        tree = ast.parse(fh.read())
    mod = importlib.import_module("pyfusion." + name)
    for public in getattr(mod, "__all__", []):
        assert hasattr(mod, public), f"pyfusion.{name}.__all__ names {public}, which does not exist"
    bare = []
    for qual, fn in _public_functions(tree):
        a = fn.args
        params = a.posonlyargs + a.args + a.kwonlyargs + [p for p in (a.vararg, a.kwarg) if p]
        if params and params[0].arg in ("self", "cls"):
            params = params[1:]
        if any(p.annotation is None for p in params) or fn.returns is None:
            bare.append(qual)
    assert not bare, f"pyfusion.{name}: not annotated: {bare}"


def test_mypy_accepts_typical_use_and_the_package(tmp_path):
    need("mypy", importlib.util.find_spec("mypy"))
    src = tmp_path / "use.py"
    src.write_text(textwrap.dedent("""
        import numpy as np
        import pyfusion
        from pyfusion import _fusion, sim

        f = pyfusion.Fusion(0.005)
        st: pyfusion.Status = f.update([0.0, 0.0, 0.0], [0.0, 0.0, 9.8], [0.0, 20.0, -30.0])
        q, s = f.update_batch(np.zeros((3, 3)), np.zeros((3, 3)))
        e = pyfusion.quat_to_euler(q, degrees=True)
        g = pyfusion.Fusion(0.005, 0.01, mode="paper")
        r = pyfusion.to_scipy(g.quat)
        tr = sim.rotation(2.0, 200.0, peak_rate_dps=90.0)
        gyr, acc, mag = sim.ideal_sensors(tr, gyr_noise=0.01)
        cal = pyfusion.fit_sphere(sim.acc_rest_counts(1)[0])
        core = _fusion.FusionCore(0.005, 0.01, float("nan"), mode=_fusion.MODE_ROBUST)
        code: int = core.update_imu(0.0, 0.0, 0.0, 0.0, 0.0, 9.8)
    """))
    bad = tmp_path / "bad.py"
    bad.write_text("import pyfusion\nfrom pyfusion import _fusion, sim\n"
                   "pyfusion.Fusion(0.005).update_batch()\n"
                   "_fusion.FusionCore(0.005).update(1.0)\n"
                   "sim.static('long', 200.0)\n")
    cmd = [sys.executable, "-m", "mypy", "--cache-dir", str(tmp_path / "c"),
           "--ignore-missing-imports", "--follow-imports=silent"]
    env = dict(os.environ, MYPYPATH=ROOT)
    ok = subprocess.run(cmd + [str(src), PKG], capture_output=True, text=True, cwd=ROOT, env=env)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    # and it is not blind: calls missing their arguments or with a wrong type are reported
    ko = subprocess.run(cmd + [str(bad)], capture_output=True, text=True, cwd=ROOT, env=env)
    assert ko.returncode != 0, ko.stdout
    for want in ("update_batch", "FusionCore", "static"):
        assert want in ko.stdout, (want, ko.stdout)
