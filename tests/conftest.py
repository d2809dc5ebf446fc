"""What the test modules share (no test module imports another).

- ``need(what, found)``: a tool or package the test needs, or a skip (a
  failure under CI=true, where .ci/sysdeps.sh and the extras install them).
- ``BUILDS`` and the ``build`` fixture: the two builds of the C module,
  float (``pyfusion._fusion``) and PF_FIXED=1 (``pyfusion._fusion_fx``),
  so one test runs over both, as VQF's suite runs over its implementations.
- ``broad()``: the BROAD scoring and recordings (``bench/broad.py``, the
  benchmark's own measure); the one place tests import it from.
- Data with known truth from ``pyfusion.sim``: ``motion()`` (a random
  tumbling trajectory and its exact or noisy sensors), ``sensors32()``;
  ``run_core()`` runs the C filter over samples with its diagnostics;
  ``errors_deg()`` scores it against the truth.
- ``csrc_flags()``, ``csrc_sources()``: how the C module is compiled;
  C harness sources live in tests/c/ (``C_HARNESS``).
- The fixtures ``fw`` (``tests/firmware.py``, the Cortex-M3 images built)
  and ``m3`` (the -O2 image in the emulator) of the firmware tests.
- Child processes are started with fork(), not vfork() (see below).

The tests directory is on sys.path (reference.py, reference_robust.py,
firmware.py).
"""
import importlib.util
import math
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from types import ModuleType
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
CSRC = os.path.join(ROOT, "csrc")
C_HARNESS = os.path.join(HERE, "c")
sys.path.insert(0, HERE)

# Child processes start from fork(), not vfork(): a vfork()ed child that
# execs takes the parent's peak resident size as its own (getrusage's
# ru_maxrss), and tests/test_counts.py maps tens of GB of address space onto
# a few MB (every mapping of a page counts as resident), so a libFuzzer run
# started afterwards would see that peak and stop at once as out of memory.
# A fork()ed child starts its count from its own pages.
subprocess._USE_VFORK = False

import pyfusion  # noqa: E402
from pyfusion import _fusion, _fusion_fx, sim  # noqa: E402
from pyfusion.fixed import heading_fixed, quat_to_euler_fixed  # noqa: E402

DEG = math.pi / 180.0
F32_EPS = float(np.finfo(np.float32).eps)
_WHICH = object()


def need(what: str, found: Any = _WHICH) -> Any:
    """``found`` when it is truthy, by default ``shutil.which(what)`` (the
    path of the command `what`); otherwise skip the test, or fail it under
    CI=true, where nothing the tests need may be missing."""
    if not isinstance(what, str):
        raise TypeError("need(what, found): what names the tool or package, found is optional")
    if found is _WHICH:
        found = shutil.which(what)
    if not found:
        if os.environ.get("CI") == "true":
            pytest.fail("%s is required in CI (.ci/sysdeps.sh installs the tools, the extras "
                        "'test' and 'firmware' the Python packages)" % what)
        pytest.skip("%s not available" % what)
    return found


def csrc_flags(name: str) -> List[str]:
    """The options of csrc/<name> (numerics.flags, warnings.flags): the one
    truth for how the C module is compiled."""
    with open(os.path.join(CSRC, name)) as fh:
        return fh.read().split()


def csrc_sources() -> List[str]:
    """Every C file of the module, sorted."""
    return sorted(os.path.join(CSRC, f) for f in os.listdir(CSRC) if f.endswith(".c"))


def f32(a: Any) -> np.ndarray:
    """C-contiguous float32, as the C functions take arrays."""
    return np.ascontiguousarray(a, dtype=np.float32)


def angdiff(a: Any, b: Any) -> np.ndarray:
    """|a - b| wrapped into [0, pi] (angles in rad)."""
    return np.abs((np.asarray(a) - np.asarray(b) + np.pi) % (2 * np.pi) - np.pi)


# ---- the order of the files --------------------------------------------------

# The files that take longest (builds, fuzzing, static analysis, emulators,
# the 2^32-row batch) run first, longest first; the others follow in their
# usual order. With make test's two workers (pytest-xdist, whole files per
# worker, --no-loadscope-reorder) the short files then fill the gaps at the
# end instead of one long file running alone there.
LONG_FIRST = ("test_options.py", "test_fuzz.py", "test_packaging.py", "test_static_analysis.py",
              "test_counts.py", "test_cores.py", "test_device_e2e.py", "test_compile.py",
              "test_hypothesis_api.py", "test_sanitizers.py", "test_stm32_example.py")


def pytest_collection_modifyitems(config: Any, items: List[Any]) -> None:
    rank = {name: i for i, name in enumerate(LONG_FIRST)}
    items.sort(key=lambda item: rank.get(os.path.basename(str(item.fspath)), len(rank)))


# ---- the two builds ------------------------------------------------------------

@dataclass(frozen=True)
class Build:
    """One build of the fusion module: its extension (``core``: FusionCore,
    kernels, constants), the public filter class and the Euler / heading
    functions that run its code."""

    name: str
    core: ModuleType
    Fusion: type
    euler: Callable[..., np.ndarray]
    heading: Callable[..., Any]


BUILDS: Dict[str, Build] = {
    "float": Build("float", _fusion, pyfusion.Fusion, pyfusion.quat_to_euler, pyfusion.heading),
    "fixed": Build("fixed", _fusion_fx, pyfusion.FusionFixed, quat_to_euler_fixed, heading_fixed),
}


@pytest.fixture(params=sorted(BUILDS))
def build(request: Any) -> Build:
    """Each build in turn (ids "fixed", "float")."""
    return BUILDS[request.param]


# ---- recordings and scoring (bench/broad.py) -------------------------------------

_BROAD: Optional[ModuleType] = None


def broad() -> ModuleType:
    """``bench/broad.py``: ``error_angles``, ``broad_errors``,
    ``broad_dir`` ($PF_BROAD_DIR, else shared/data/broad_dev beside the
    repository) and ``load_broad``."""
    global _BROAD
    if _BROAD is None:
        spec = importlib.util.spec_from_file_location("pf_bench_broad",
                                                      os.path.join(ROOT, "bench", "broad.py"))
        assert spec is not None and spec.loader is not None
        _BROAD = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(_BROAD)
    return _BROAD


def recording(name: str) -> Dict[str, np.ndarray]:
    """One BROAD recording by file name, or a skip when the data is absent
    (a failure under CI=true, where the data lies beside the repository)."""
    path = broad().broad_dir() / name
    need("the BROAD recordings (%s)" % path, path.exists())
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


# ---- data with known truth ----------------------------------------------------

def motion(n: int = 2000, dt: float = 0.01, rate_rad_s: float = 1.0, seg: int = 50, seed: int = 1,
           gyr_noise: float = 0.0, acc_noise: float = 0.0, mag_noise: float = 0.0,
           q0: Any = None) -> Dict[str, Any]:
    """A random tumbling body (``sim.random_rotation``: rms rate
    rate_rad_s, constant over seg samples, from a random attitude) and its
    sensors in float64 (``sim.ideal_sensors`` at Shijiazhuang, white noise
    of the given per-sample standard deviations): dict gyr, acc, mag (N, 3),
    quat (N, 4) truth, dt, incl (the field's dip, rad)."""
    traj = sim.random_rotation(n, 1.0 / dt, rate_rad_s, seg, q_start=q0, seed=seed)
    g, a, m = sim.ideal_sensors(traj, gyr_noise=gyr_noise, acc_noise=acc_noise,
                                mag_noise=mag_noise, seed=seed)
    return dict(gyr=g, acc=a, mag=m, quat=traj.quat, dt=dt,
                incl=sim.SHIJIAZHUANG.inclination_deg * DEG)


def sensors32(traj: sim.Trajectory, **kw: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``sim.ideal_sensors(traj, **kw)`` as float32, what the C filter takes:
    every error a test sees is one it put in."""
    g, a, m = sim.ideal_sensors(traj, **kw)
    return f32(g), f32(a), f32(m)


def run_core(gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray, dt_s: float, mode: str = "robust",
             alpha: float = 0.01, use_mag: Any = None, q0: Any = None, core: ModuleType = _fusion,
             **tuning: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The FusionCore of extension `core` over the samples in one batch:
    q (N, 4) float64, status, bias (N, 3) float64 and flags after each
    sample. q0: an attitude set before the first sample (no fast start);
    use_mag: 0 for a 6-axis step (default: every sample 9-axis)."""
    m = core.MODE_ROBUST if mode == "robust" else core.MODE_PAPER
    c = core.FusionCore(float(dt_s), float(alpha), float("nan"), mode=m, **tuning)
    assert c.init_status == 0
    if q0 is not None:
        assert c.set_quat(*[float(v) for v in q0]) == 0
    n = len(gyr)
    um = np.ones(n, np.uint8) if use_mag is None else np.ascontiguousarray(use_mag, np.uint8)
    q = np.zeros((n, 4), np.float32)
    st = np.zeros(n, np.int8)
    b = np.zeros((n, 3), np.float32)
    fl = np.zeros(n, np.uint32)
    c.update_batch_diag(f32(gyr), f32(acc), f32(mag), um, q, st, b, fl)
    return q.astype(np.float64), st, b.astype(np.float64), fl


def errors_deg(q: np.ndarray, traj: sim.Trajectory) -> np.ndarray:
    """Per-sample (total, heading, inclination) error in degrees against the
    trajectory's true attitude (the BROAD measure, bench/broad.py)."""
    return np.degrees(broad().error_angles(q, traj.quat))


# ---- the Cortex-M3 firmware -----------------------------------------------------

@pytest.fixture(scope="module")
def fw() -> ModuleType:
    """``tests/firmware.py`` with the images of bench/cortex_m3 built; skips
    (fails under CI=true) without the cross compiler or the emulator."""
    import firmware
    firmware.require()
    firmware.build()
    return firmware


@pytest.fixture(scope="module")
def m3(fw: ModuleType) -> Any:
    """The -O2 STM32F103 image in the emulator."""
    return fw.load("O2")


def to_body(q: np.ndarray, v: Any) -> np.ndarray:
    """Earth vector(s) v in the body frame of each attitude q: conj(q) v q."""
    return sim.quat_rotate(sim.quat_conj(q), v)
