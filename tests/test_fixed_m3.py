"""The fixed-point code (PF_FIXED: the paper mode, the robust mode and the
Euler conversion) as Cortex-M3 firmware: bit-identical to the host build
(pyfusion._fusion_fx, compiled with PF_FIXED=1) and within its instruction
budgets.

The default firmware image of bench/cortex_m3 is built with PF_FIXED=0 (the
Makefile's FIXED=0; pf_config.h alone would choose 1 for this core) and
holds the fixed entry points as well: bench_modules.c calls
pf_fusion_fx_update / _update_imu and pf_robust_fx_update the way
pf_fusion.c dispatches to them with PF_FIXED=1, and pf_euler_fx_from_quat.
The PF_FIXED=1 image (build/fixed) is tested through the public functions.
Without the cross compiler or the 'firmware' extra these tests skip, except
with CI=true, where they fail.
"""
import fcntl
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import fw_batch, fw_run_batch

from pyfusion import _fusion_fx

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FW = os.path.join(ROOT, "bench", "cortex_m3")
sys.path.insert(0, FW)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
pytestmark = pytest.mark.firmware

# Median instructions per call over BUDGET_N samples of the benchmark trace
# (bench/cortex_m3/traces.py), -O2, conversions of the float inputs, state
# and outputs included. The budgets are the targets (heading: the
# measured count plus 5 %); measured 1,190 / 923 / 552 / 254.
BUDGET_N = 120
BUDGETS = {
    "bench_fx_update": 1300,      # paper 9-axis
    "bench_fx_update_imu": 1000,  # paper 6-axis
    "bench_fx_euler": 600,        # ZYX Euler, eq. (20)
    "bench_fx_heading": 267,
}


# fixtures fw and m3, and need(), are in conftest.py


def _trace():
    """tests/test_firmware.py's long trace (a real recording, or its
    synthetic stand-in, with injected bad samples and 6-axis rows)."""
    import test_firmware
    return test_firmware._long_trace()


def _host_batch(gyr, acc, mag, use_mag, dt):
    core = _fusion_fx.FusionCore(float(dt), 0.01, float("nan"), mode=_fusion_fx.MODE_PAPER)
    n = len(gyr)
    q = np.zeros((n, 4), np.float32)
    st = np.zeros(n, np.int8)
    core.update_batch(gyr, acc, mag, use_mag, q, st)
    return q, st


def _fw_batch(m, gyr, acc, mag, use_mag, dt):
    """bench_fx_run_batch: the whole trace in one firmware call, no hooks."""
    return fw_batch(m, gyr, acc, mag, use_mag, dt, entry="bench_fx_run_batch")


@pytest.mark.parametrize("opt", ["O2", "Os"])
def test_fixed_firmware_bit_identical_to_host(fw, opt):
    """12,000 samples (bad samples, 6-axis rows and the float first sample
    included) in one firmware call: every quaternion bit-identical to the
    PF_FIXED=1 host build's, every status equal. Integer code with
    fixed-width types only, and the float parts are exactly rounded
    operations, so the stated bound is 0 ulp."""
    m3run, m3bench = fw
    m = m3run.M3(m3bench.elf_path(opt))
    gyr, acc, mag, use_mag, dt = _trace()
    q_fw, st_fw = _fw_batch(m, gyr, acc, mag, use_mag, dt)
    q_host, st_host = _host_batch(gyr, acc, mag, use_mag, dt)
    assert len(set(st_host.tolist())) >= 4
    np.testing.assert_array_equal(st_fw, st_host)
    np.testing.assert_array_equal(q_fw.view(np.uint32), q_host.view(np.uint32))


def test_fixed_firmware_euler_bit_identical_to_host(fw, m3):
    gyr, acc, mag, use_mag, dt = _trace()
    q, _ = _host_batch(gyr, acc, mag, use_mag, dt)
    s = np.float32(np.sqrt(0.5))
    extra = np.array([[s, 0, s, 0], [s, 0, -s, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 1, 0, 0],
                      [-1, 0, 0, 0], [np.nan, 0, 0, 0]], np.float32)
    q = np.ascontiguousarray(np.vstack([q, extra]))
    host = np.zeros((len(q), 3), np.float32)
    _fusion_fx.euler_from_quat(q, host)
    m3.reset_ram()
    qa = m3.alloc_array(q, np.float32)
    out = m3.alloc(12 * len(q))
    m3.call("bench_fx_euler_batch", qa, out, len(q), paint=False)
    fwv = m3.read(out, 3 * len(q), np.float32).reshape(-1, 3)
    np.testing.assert_array_equal(fwv.view(np.uint32), host.view(np.uint32))


@pytest.fixture(scope="module")
def counts(fw, m3):
    m3run, m3bench = fw
    d = m3bench.make_data(BUDGET_N)
    return {row.shim: m3bench.run_row(m3, row, d) for row in m3bench.ROWS if row.shim in BUDGETS}


@pytest.mark.parametrize("shim", sorted(BUDGETS))
def test_fixed_instruction_budget(counts, shim):
    r = counts[shim]
    assert r is not None, "%s missing from the image" % shim
    assert np.all(r.status == 0)
    med = float(np.median(r.instr))
    assert med <= BUDGETS[shim], (shim, med)


def test_fixed_is_much_cheaper_than_float(fw, m3, counts):
    """The point of PF_FIXED: at most a quarter of the float path's median
    (9-axis 6,270, 6-axis 5,718, Euler 2,962 at the time of writing)."""
    m3run, m3bench = fw
    d = m3bench.make_data(BUDGET_N)
    rows = {row.shim: row for row in m3bench.ROWS}
    for fl, fx in (("bench_update", "bench_fx_update"), ("bench_update_imu", "bench_fx_update_imu"),
                   ("bench_euler", "bench_fx_euler")):
        r = m3bench.run_row(m3, rows[fl], d)
        assert np.median(counts[fx].instr) < 0.25 * np.median(r.instr), (fx, fl)


# ---- the whole firmware built with PF_FIXED=1 ---------------------------------

@pytest.fixture(scope="module")
def fixed_image(fw):
    """bench/cortex_m3 built again with -DPF_FIXED=1 (the Makefile's variant
    build, in build/fixed): here pf_fusion_update / _update_imu and
    pf_euler_from_quat themselves dispatch to the fixed-point code, as a
    firmware built with the option would."""
    m3run, m3bench = fw
    with open(os.path.join(FW, "build", ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        subprocess.run(["make", "-s", "-C", FW, "B=build/fixed", "FIXED=1"],
                       check=True)
    return os.path.join(FW, "build", "fixed")


def test_pf_fixed_image_dispatch_bit_identical_to_host(fw, fixed_image):
    """bench_run_batch (the public pf_fusion_update / _update_imu) and
    bench_euler_batch (pf_euler_from_quat) in the PF_FIXED=1 image: bit for
    bit the host PF_FIXED=1 build."""
    m3run, m3bench = fw
    m = m3run.M3(os.path.join(fixed_image, "stm32f103_O2.elf"))
    gyr, acc, mag, use_mag, dt = _trace()
    n = len(gyr)
    q_fw, st_fw = fw_batch(m, gyr, acc, mag, use_mag, dt)  # bench_run_batch
    q_host, st_host = _host_batch(gyr, acc, mag, use_mag, dt)
    np.testing.assert_array_equal(st_fw, st_host)
    np.testing.assert_array_equal(q_fw.view(np.uint32), q_host.view(np.uint32))
    host = np.zeros((n, 3), np.float32)
    _fusion_fx.euler_from_quat(q_host, host)
    m.reset_ram()
    qa = m.alloc_array(q_host, np.float32)
    out = m.alloc(12 * n)
    m.call("bench_euler_batch", qa, out, n, paint=False)
    np.testing.assert_array_equal(m.read(out, 3 * n, np.float32).reshape(-1, 3).view(np.uint32),
                                  host.view(np.uint32))


def test_pf_fixed_image_public_functions_within_budget(fw, fixed_image):
    """The same budgets for the public functions of the PF_FIXED=1 image
    (pf_fusion_update etc. counted, the dispatch included)."""
    m3run, m3bench = fw
    m = m3run.M3(os.path.join(fixed_image, "stm32f103_O2.elf"))
    d = m3bench.make_data(BUDGET_N)
    rows = {row.shim: row for row in m3bench.ROWS}
    for shim, budget in (("bench_update", BUDGETS["bench_fx_update"]),
                         ("bench_update_imu", BUDGETS["bench_fx_update_imu"]),
                         ("bench_euler", BUDGETS["bench_fx_euler"])):
        r = m3bench.run_row(m, rows[shim], d)
        assert np.median(r.instr) <= budget, (shim, np.median(r.instr))


# ---- the robust mode with integer internals (pf_robust_fx.c) -----------------
#
# Initialised as a user would: pf_fusion_init in the emulator with the packed
# robust parameters (tests/test_robust_m3.py), so the coefficients derived on
# the chip take part. Two ways into the integer step: in the default image
# (PF_FIXED=0) bench_robust_fx_run_batch calls pf_robust_fx_update the way
# pf_fusion.c's PF_FIXED=1 dispatch does; in the PF_FIXED=1 image the public
# pf_fusion_update / _update_imu (bench_run_batch) dispatch to it themselves.

# Instructions of pf_robust_fx_update (through its shims, -O2) over
# BUDGET_N samples of the benchmark trace, as bench/results/cortex_m3.md
# counts them: median budgets and budgets for the largest call after the
# first (the first runs the float start). The largest are the slow
# supervisor's tick samples, which run the float supervisor of
# pf_robust_tick.c (one code for both builds). Budgets are the measured
# counts plus about 2 %; the target for the 9-axis median is 2,000, and the
# integer step must stay within a third of the float step's median.
ROBUST_BUDGETS = {            # shim: (median budget, max-after-the-first budget)
    "bench_robust_fx_update": (1905, 3215),
    "bench_robust_fx_update_imu": (1645, 2490),
}
ROBUST_TARGET_MEDIAN = 2000   # the target, fixed robust 9-axis
# The public functions of the PF_FIXED=1 image in robust mode: the same step
# plus the dispatch in pf_fusion_update.
ROBUST_PUBLIC_BUDGETS = {
    "bench_update": (1930, 3240),
    "bench_update_imu": (1670, 2510),
}


def _robust_trace(n=8000, seed=11):
    """The benchmark recording (rest, then fast rotation: the rest detector,
    the bias learning and the recording's own magnetic-disturbance flags all
    run) with a quarter of 6-axis steps, a field 40 % too strong for 3 s,
    three 0.1 s bursts of |a| x 2.2 (set aside by the rejection), and bad
    samples: NaN gyro axis, zero acc, NaN mag axis, zero mag, mag parallel to
    gravity, infinite acc axis (those run the float step from the same state,
    pf_robust_fx.c's envelope)."""
    import traces
    gyr, acc, mag, use_mag, rate = traces.trace(n, mag_every=1)
    rng = np.random.default_rng(seed)
    use_mag[rng.random(n) < 0.25] = 0
    mag[3000:3000 + int(3 * rate)] *= np.float32(1.4)
    for s in (1500, 2500, 4500):
        acc[s:s + 30] *= np.float32(2.2)
    for k, i in enumerate(rng.choice(np.arange(100, n), 60, replace=False)):
        kind = k % 6
        if kind == 0:
            gyr[i, k % 3] = np.nan
        elif kind == 1:
            acc[i] = 0
        elif kind == 2:
            mag[i, k % 3] = np.nan
            use_mag[i] = 1
        elif kind == 3:
            mag[i] = 0
            use_mag[i] = 1
        elif kind == 4:
            mag[i] = acc[i] * 3
            use_mag[i] = 1
        else:
            acc[i, k % 3] = np.inf
    return gyr, acc, mag, use_mag, np.float32(1.0 / rate)


def _host_robust(mod, gyr, acc, mag, use_mag, dt):
    """(q, status, flags, final state bytes) of mod.FusionCore in robust mode."""
    core = mod.FusionCore(float(dt), 0.01, float("nan"), mode=mod.MODE_ROBUST)
    n = len(gyr)
    q = np.zeros((n, 4), np.float32)
    st = np.zeros(n, np.int8)
    bias = np.zeros((n, 3), np.float32)
    flags = np.zeros(n, np.uint32)
    core.update_batch_diag(gyr, acc, mag, use_mag, q, st, bias, flags)
    return q, st, flags, core.state_bytes()


@pytest.fixture(scope="module")
def robust_host():
    gyr, acc, mag, use_mag, dt = _robust_trace()
    return (gyr, acc, mag, use_mag, dt), _host_robust(_fusion_fx, gyr, acc, mag, use_mag, dt)


def _fw_robust_batch(m, entry, gyr, acc, mag, use_mag, dt):
    """pf_fusion_init (robust, in the emulator), then `entry` over the
    trace in one call. Returns (q, status, init state bytes, final state bytes)."""
    from test_robust_m3 import _fw_init
    m.reset_ram()
    f = _fw_init(m, np.float32(dt))
    size = _fusion_fx.STATE_SIZE
    init = m.read(f, size, np.uint8).tobytes()
    q, st = fw_run_batch(m, f, gyr, acc, mag, use_mag, entry)
    return q, st, init, m.read(f, size, np.uint8).tobytes()


def test_robust_trace_exercises_the_integer_step(robust_host):
    """The trace is a test of the integer step, not of its float fallback:
    every status path and the supervisor's flags occur, and the PF_FIXED=1
    host build differs from the float build on almost every sample (within
    a few 1e-6; tests/test_fixed.py states the accuracy)."""
    from pyfusion import _fusion
    trace, (q, st, flags, _) = robust_host
    codes = _fusion_fx.STATUS_CODES
    assert {int(s) for s in st} >= {0, codes["E_GYR"], codes["E_ACC"], codes["E_MAG"]}
    for flag in ("FLAG_REST", "FLAG_ACC_DIST", "FLAG_MAG_DIST"):
        on = (flags & getattr(_fusion_fx, flag)) != 0
        assert 0 < on.sum() < len(on), flag
    q_float, st_float, _, _ = _host_robust(_fusion, *trace)
    np.testing.assert_array_equal(st, st_float)
    differ = np.any(q.view(np.uint32) != q_float.view(np.uint32), axis=1)
    assert differ.mean() > 0.9
    assert np.abs(q - q_float).max() < 1e-5


@pytest.mark.parametrize("opt", ["O2", "Os"])
def test_robust_fx_firmware_bit_identical_to_host(fw, robust_host, opt):
    """Default image: pf_robust_fx_update over 8,000 samples (9- and 6-axis,
    bad samples, disturbances) in one call: every quaternion bit and status,
    and the whole state after init and at the end, equal the PF_FIXED=1 host
    build in robust mode. Stated bound 0 ulp: fixed-width integer code and
    exactly rounded float operations only."""
    m3run, m3bench = fw
    m = m3run.M3(m3bench.elf_path(opt))
    trace, (q_host, st_host, _, state_host) = robust_host
    q_fw, st_fw, init_fw, state_fw = _fw_robust_batch(m, "bench_robust_fx_run_batch", *trace)
    assert init_fw == _fusion_fx.FusionCore(float(trace[4]), 0.01, float("nan"),
                                            mode=_fusion_fx.MODE_ROBUST).state_bytes()
    np.testing.assert_array_equal(st_fw, st_host)
    np.testing.assert_array_equal(q_fw.view(np.uint32), q_host.view(np.uint32))
    assert state_fw == state_host


@pytest.mark.parametrize("opt", ["O2", "Os"])
def test_pf_fixed_image_robust_dispatch_bit_identical_to_host(fw, fixed_image, robust_host, opt):
    """PF_FIXED=1 image: the public pf_fusion_update / _update_imu in robust
    mode (bench_run_batch) give the host PF_FIXED=1 build's bits, statuses
    and final state."""
    m3run, m3bench = fw
    m = m3run.M3(os.path.join(fixed_image, "stm32f103_%s.elf" % opt))
    assert int(m.read(m.sym("bench_config_pf_fixed"), 1, np.uint32)[0]) == 1
    trace, (q_host, st_host, _, state_host) = robust_host
    q_fw, st_fw, _, state_fw = _fw_robust_batch(m, "bench_run_batch", *trace)
    np.testing.assert_array_equal(st_fw, st_host)
    np.testing.assert_array_equal(q_fw.view(np.uint32), q_host.view(np.uint32))
    assert state_fw == state_host


def _robust_counts(m3bench, m, d, shims, public=False):
    """{shim: instructions per call} over the benchmark trace, robust init
    (bench_robust_init: pf_fusion_init with dt). public: the bench_update /
    _update_imu rows (pf_fusion_update counted) with that init."""
    rows = {row.shim: row for row in m3bench.ROWS}
    out = {}
    for shim in shims:
        row = rows[shim]
        if public:
            row = row._replace(init="bench_robust_init", init_in=lambda d: [d["dt"]])
        r = m3bench.run_row(m, row, d)
        assert r is not None, "%s missing from the image" % shim
        assert np.all(r.status == 0)
        out[shim] = r.instr
    return out


@pytest.fixture(scope="module")
def robust_counts(fw, m3):
    m3run, m3bench = fw
    d = m3bench.make_data(BUDGET_N)
    return _robust_counts(m3bench, m3, d, list(ROBUST_BUDGETS) +
                          ["bench_robust_update", "bench_robust_update_imu"])


@pytest.mark.parametrize("shim", sorted(ROBUST_BUDGETS))
def test_robust_fx_instruction_budget(robust_counts, shim):
    """Median and, after the first sample (the float start), maximum."""
    med_budget, max_budget = ROBUST_BUDGETS[shim]
    instr = robust_counts[shim]
    med = float(np.median(instr))
    assert med <= med_budget, (shim, med)
    assert instr[1:].max() <= max_budget, (shim, int(instr[1:].max()))
    if shim == "bench_robust_fx_update":
        assert med <= ROBUST_TARGET_MEDIAN


def test_robust_fx_is_a_third_of_float(robust_counts):
    for fx, fl in (("bench_robust_fx_update", "bench_robust_update"),
                   ("bench_robust_fx_update_imu", "bench_robust_update_imu")):
        ratio = np.median(robust_counts[fx]) / np.median(robust_counts[fl])
        assert ratio <= 1.0 / 3.0, (fx, ratio)


def test_pf_fixed_image_robust_public_functions_within_budget(fw, fixed_image):
    """pf_fusion_update / _update_imu of the PF_FIXED=1 image in robust mode,
    the dispatch counted."""
    m3run, m3bench = fw
    m = m3run.M3(os.path.join(fixed_image, "stm32f103_O2.elf"))
    counts = _robust_counts(m3bench, m, m3bench.make_data(BUDGET_N), ROBUST_PUBLIC_BUDGETS,
                            public=True)
    for shim, (med_budget, max_budget) in ROBUST_PUBLIC_BUDGETS.items():
        assert np.median(counts[shim]) <= min(med_budget, ROBUST_TARGET_MEDIAN), shim
        assert counts[shim][1:].max() <= max_budget, shim


def test_state_struct_same_in_both_builds(fw, m3, fixed_image):
    """The state structs are the same for PF_FIXED=0 and =1 (the integer code
    keeps its state as float) and on the host and the Cortex-M3:
    pf_fusion_t is the mode word and the union of pf_paper_t and pf_robust_t
    (= its coefficients + state, no padding)."""
    m3run, m3bench = fw
    default = m3bench.struct_sizes(m3)
    fixed = m3bench.struct_sizes(m3run.M3(os.path.join(fixed_image, "stm32f103_O2.elf")))
    assert default == fixed
    assert default["pf_fusion_t"] == _fusion_fx.STATE_SIZE == 4 + max(
        default["pf_paper_t"], default["pf_robust_t"])
    assert default["pf_fusion_t_paper_only"] == 4 + default["pf_paper_t"] <= 64
    assert default["pf_robust_t"] == _fusion_fx.ROBUST_SIZE == (
        default["pf_robust_coef_t"] + default["pf_robust_state_t"])
    assert (default["pf_robust_coef_t"], default["pf_robust_state_t"]) == (
        _fusion_fx.ROBUST_COEF_SIZE, _fusion_fx.ROBUST_STATE_SIZE)
