"""`pip install .` in a clean virtual environment: the PEP 517 build (with
build isolation, so only the declared build requirements are present)
compiles the extensions from csrc/ and the installed package works.

Slow (about a minute: pip fetches the build requirements and compiles the
extensions from scratch)."""
import os
import subprocess
import venv

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.slow
def test_pip_install_in_clean_venv(tmp_path):
    if os.environ.get("PYFUSION_SKIP_PACKAGING") == "1":
        pytest.skip("PYFUSION_SKIP_PACKAGING=1")
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = str(env_dir / "bin" / "python")
    run = lambda *a, **k: subprocess.run(a, capture_output=True, text=True, timeout=900, **k)
    res = run(py, "-m", "pip", "install", "-q", "--disable-pip-version-check", ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    code = (
        "import numpy as np, pyfusion, pyfusion._fusion as c, importlib.metadata as md\n"
        "assert md.version('pyfusion-ahrs')\n"
        "reqs = md.requires('pyfusion-ahrs') or []\n"
        "assert [r for r in reqs if 'extra' not in r] == ['numpy>=1.23'], reqs\n"
        "f = pyfusion.Fusion(0.01, 0.1)\n"
        "q, st = f.update_batch(np.zeros((5, 3)), np.tile([0, 0, 9.8], (5, 1)), np.tile([0, 20, -30.0], (5, 1)))\n"
        "assert st.tolist() == [0] * 5 and abs(np.linalg.norm(q[-1]) - 1) < 1e-6\n"
        "print(pyfusion.__file__)\n"
    )
    res = run(py, "-c", code, cwd=str(tmp_path))
    assert res.returncode == 0, res.stdout + res.stderr
    assert str(env_dir) in res.stdout  # the installed copy, not the source tree
