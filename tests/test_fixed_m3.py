"""The fixed-point code (PF_FIXED: the paper mode, the robust mode and the
Euler conversion) as Cortex-M3 firmware: bit-identical to the host build
(pyfusion._fusion_fx, compiled with PF_FIXED=1) and within its instruction
budgets.

The default firmware image of bench/cortex_m3 is built with PF_FIXED=0 (the
Makefile's FIXED=0; pf_config.h alone would choose 1 for this core) and
holds the fixed entry points as well: bench_modules.c calls
pf_paper_fx_update / _update_imu and pf_robust_fx_update the way
pf_fusion.c dispatches to them with PF_FIXED=1, and pf_euler_fx_from_quat.
The PF_FIXED=1 image (build/fixed) is tested through the public functions.
The images run in the emulator of tests/firmware.py. Without the cross
compiler or the 'firmware' extra these tests skip, except with CI=true,
where they fail.
"""
import firmware
import numpy as np
import pytest

from pyfusion import _fusion, _fusion_fx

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

# What each shim counts: (function counted, init shim or None, its input(d),
# the per-call input rows(d)); d is firmware.trace_inputs(n). The paper
# mode's integer step takes the dip from init (the float first sample's).
FX_INIT = ("bench_fusion_init", lambda d: [d["dt"], 0.01, np.arctan2(*d["sin_cos_i"])])
ROBUST_INIT = ("bench_robust_init", lambda d: [d["dt"]])
NINE = lambda d: firmware.rows(d["gyr"], d["acc"], d["mag"])  # noqa: E731
SIX = lambda d: firmware.rows(d["gyr"], d["acc"])  # noqa: E731
SHIMS = {
    "bench_fx_update": ("pf_paper_fx_update", *FX_INIT, NINE),
    "bench_fx_update_imu": ("pf_paper_fx_update_imu", *FX_INIT, SIX),
    "bench_fx_euler": ("pf_euler_fx_from_quat", None, None, lambda d: firmware.rows(d["q"])),
    "bench_fx_heading": ("pf_euler_fx_heading", None, None, lambda d: firmware.rows(d["q"])),
    "bench_robust_fx_update": ("pf_robust_fx_update", *ROBUST_INIT, NINE),
    "bench_robust_fx_update_imu": ("pf_robust_fx_update", *ROBUST_INIT, SIX),
    "bench_robust_update": ("pf_robust_update", *ROBUST_INIT, NINE),
    "bench_robust_update_imu": ("pf_robust_update", *ROBUST_INIT, SIX),
    # the float rows, for the comparison; and the public functions (in the
    # PF_FIXED=1 image they dispatch to the integer steps), paper or robust init
    "bench_update": ("pf_fusion_update", "bench_fusion_init", lambda d: [d["dt"], 0.01, np.nan], NINE),
    "bench_update_imu": ("pf_fusion_update_imu", "bench_fusion_init",
                         lambda d: [d["dt"], 0.01, np.nan], SIX),
    "bench_euler": ("pf_euler_from_quat", None, None, lambda d: firmware.rows(d["q"])),
}


def shim_counts(m, shim, d, init=None):
    """firmware.count of one SHIMS entry over the inputs d; init: another
    (init shim, input(d)) pair."""
    target, init_shim, init_in, rows = SHIMS[shim]
    if init is not None:
        init_shim, init_in = init
    r = firmware.count(m, shim, rows(d), target, init_shim, init_in(d) if init_shim else ())
    assert r is not None, "%s missing from the image" % shim
    return r


def _host_batch(gyr, acc, mag, use_mag, dt):
    q, st, _, _ = firmware.host_batch(_fusion_fx, gyr, acc, mag, use_mag, dt)
    return q, st


def _fw_batch(m, gyr, acc, mag, use_mag, dt):
    """bench_fx_run_batch: the whole trace in one firmware call, no hooks."""
    return firmware.batch(m, gyr, acc, mag, use_mag, dt, entry="bench_fx_run_batch")


@pytest.mark.parametrize("opt", ["O2", "Os"])
def test_fixed_firmware_bit_identical_to_host(fw, opt):
    """12,000 samples (bad samples, 6-axis rows and the float first sample
    included) in one firmware call: every quaternion bit-identical to the
    PF_FIXED=1 host build's, every status equal. Integer code with
    fixed-width types only, and the float parts are exactly rounded
    operations, so the stated bound is 0 ulp."""
    m = fw.load(opt)
    gyr, acc, mag, use_mag, dt = firmware.long_trace()
    q_fw, st_fw = _fw_batch(m, gyr, acc, mag, use_mag, dt)
    q_host, st_host = _host_batch(gyr, acc, mag, use_mag, dt)
    assert len(set(st_host.tolist())) >= 4
    np.testing.assert_array_equal(st_fw, st_host)
    np.testing.assert_array_equal(q_fw.view(np.uint32), q_host.view(np.uint32))


def test_fixed_firmware_euler_bit_identical_to_host(fw, m3):
    gyr, acc, mag, use_mag, dt = firmware.long_trace()
    q, _ = _host_batch(gyr, acc, mag, use_mag, dt)
    s = np.float32(np.sqrt(0.5))
    extra = np.array([[s, 0, s, 0], [s, 0, -s, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 1, 0, 0],
                      [-1, 0, 0, 0], [np.nan, 0, 0, 0]], np.float32)
    q = np.ascontiguousarray(np.vstack([q, extra]))
    host = np.zeros((len(q), 3), np.float32)
    _fusion_fx.euler_from_quat(q, host)
    fwv = firmware.euler_batch(m3, q, "bench_fx_euler_batch")
    np.testing.assert_array_equal(fwv.view(np.uint32), host.view(np.uint32))


@pytest.fixture(scope="module")
def counts(fw, m3):
    d = fw.trace_inputs(BUDGET_N)
    return {shim: shim_counts(m3, shim, d) for shim in BUDGETS}


@pytest.mark.parametrize("shim", sorted(BUDGETS))
def test_fixed_instruction_budget(counts, shim):
    r = counts[shim]
    assert r is not None, "%s missing from the image" % shim
    assert np.all(r.status == 0)
    med = float(np.median(r.instr))
    assert med <= BUDGETS[shim], (shim, med)


def test_fixed_is_much_cheaper_than_float(fw, m3, counts):
    """The point of PF_FIXED: at most a quarter of the float path's median
    (bench/results/cortex_m3.md has the figures)."""
    d = fw.trace_inputs(BUDGET_N)
    for fl, fx in (("bench_update", "bench_fx_update"), ("bench_update_imu", "bench_fx_update_imu"),
                   ("bench_euler", "bench_fx_euler")):
        r = shim_counts(m3, fl, d)
        assert np.median(counts[fx].instr) < 0.25 * np.median(r.instr), (fx, fl)


# ---- the whole firmware built with PF_FIXED=1 ---------------------------------

@pytest.fixture(scope="module")
def fixed_image(fw):
    """bench/cortex_m3 built again with -DPF_FIXED=1 (the Makefile's variant
    build, in build/fixed): here pf_fusion_update / _update_imu and
    pf_euler_from_quat themselves dispatch to the fixed-point code, as a
    firmware built with the option would."""
    return fw.build(fixed=True)


def test_pf_fixed_image_dispatch_bit_identical_to_host(fw, fixed_image):
    """bench_run_batch (the public pf_fusion_update / _update_imu) and
    bench_euler_batch (pf_euler_from_quat) in the PF_FIXED=1 image: bit for
    bit the host PF_FIXED=1 build."""
    m = fw.load("O2", fixed=True)
    gyr, acc, mag, use_mag, dt = firmware.long_trace()
    n = len(gyr)
    q_fw, st_fw = fw.batch(m, gyr, acc, mag, use_mag, dt)  # bench_run_batch
    q_host, st_host = _host_batch(gyr, acc, mag, use_mag, dt)
    np.testing.assert_array_equal(st_fw, st_host)
    np.testing.assert_array_equal(q_fw.view(np.uint32), q_host.view(np.uint32))
    host = np.zeros((n, 3), np.float32)
    _fusion_fx.euler_from_quat(q_host, host)
    np.testing.assert_array_equal(firmware.euler_batch(m, q_host).view(np.uint32),
                                  host.view(np.uint32))


def test_pf_fixed_image_public_functions_within_budget(fw, fixed_image):
    """The same budgets for the public functions of the PF_FIXED=1 image
    (pf_fusion_update etc. counted, the dispatch included)."""
    m = fw.load("O2", fixed=True)
    d = fw.trace_inputs(BUDGET_N)
    for shim, budget in (("bench_update", BUDGETS["bench_fx_update"]),
                         ("bench_update_imu", BUDGETS["bench_fx_update_imu"]),
                         ("bench_euler", BUDGETS["bench_fx_euler"])):
        r = shim_counts(m, shim, d)
        assert np.median(r.instr) <= budget, (shim, np.median(r.instr))


# ---- the robust mode with integer internals (pf_robust_fx.c) -----------------
#
# Initialised as a user would: pf_fusion_init in the emulator with the packed
# robust parameters (firmware.robust_init), so the coefficients derived on
# the chip take part. Two ways into the integer step: in the default image
# (PF_FIXED=0) bench_robust_fx_run_batch calls pf_robust_fx_update the way
# pf_fusion.c's PF_FIXED=1 dispatch does; in the PF_FIXED=1 image the public
# pf_fusion_update / _update_imu (bench_run_batch) dispatch to it themselves.

# Instructions of pf_robust_fx_update (through its shims, -O2) over
# BUDGET_N samples of the benchmark trace, as bench/results/cortex_m3.md
# counts them: median budgets and budgets for the largest call after the
# first (the first runs the float start). The largest are the slow
# supervisor's tick samples, which run the float supervisor of
# pf_robust_tick.c (one code for both builds: rest test and averages, the
# gyro model's regressors and learning, in soft float on this core, about
# 4x a regular sample). Budgets are the measured counts plus about 2 %, the
# 9-axis medians capped at the target of 2,000, and the integer step must
# stay within a third of the float step's median.
ROBUST_BUDGETS = {            # shim: (median budget, max-after-the-first budget)
    "bench_robust_fx_update": (1975, 9120),      # measured 1,935 / 8,939
    "bench_robust_fx_update_imu": (1625, 8770),  # measured 1,589 / 8,598
}
ROBUST_TARGET_MEDIAN = 2000   # the target, fixed robust 9-axis
# The public functions of the PF_FIXED=1 image in robust mode: the same step
# plus the dispatch in pf_fusion_update.
ROBUST_PUBLIC_BUDGETS = {
    "bench_update": (1995, 9160),      # measured 1,956 / about 8,960
    "bench_update_imu": (1650, 8800),  # measured 1,611 / about 8,620
}


def _robust_trace(n=8000, seed=11):
    """The benchmark recording (rest, then fast rotation: the rest detector,
    the bias learning and the recording's own magnetic-disturbance flags all
    run) with a quarter of 6-axis steps, a field 40 % too strong for 3 s,
    three 0.1 s bursts of |a| x 2.2 (set aside by the rejection), and bad
    samples: NaN gyro axis, zero acc, NaN mag axis, zero mag, mag parallel to
    gravity, infinite acc axis (those run the float step from the same state,
    pf_robust_fx.c's envelope)."""
    gyr, acc, mag, use_mag, rate = firmware.traces.trace(n, mag_every=1)
    rng = np.random.default_rng(seed)
    use_mag[rng.random(n) < 0.25] = 0
    mag[3000:3000 + int(3 * rate)] *= np.float32(1.4)
    for s in (1500, 2500, 4500):
        acc[s:s + 30] *= np.float32(2.2)
    firmware.spoil(gyr, acc, mag, use_mag, rng, ("gyr nan", "acc zero", "mag nan", "mag zero",
                                                 "mag parallel", "acc inf"), mark_mag=True)
    return gyr, acc, mag, use_mag, np.float32(1.0 / rate)


def _host_robust(mod, gyr, acc, mag, use_mag, dt):
    """(q, status, flags, final state bytes) of mod.FusionCore in robust mode."""
    return firmware.host_batch(mod, gyr, acc, mag, use_mag, dt, mode="robust")


@pytest.fixture(scope="module")
def robust_host():
    gyr, acc, mag, use_mag, dt = _robust_trace()
    return (gyr, acc, mag, use_mag, dt), _host_robust(_fusion_fx, gyr, acc, mag, use_mag, dt)


def _fw_robust_batch(m, entry, gyr, acc, mag, use_mag, dt):
    """pf_fusion_init (robust, in the emulator), then `entry` over the
    trace in one call. Returns (q, status, init state bytes, final state bytes)."""
    m.reset_ram()
    f = firmware.robust_init(m, np.float32(dt))
    size = _fusion_fx.STATE_SIZE
    init = m.read(f, size, np.uint8).tobytes()
    q, st = firmware.run_batch(m, f, gyr, acc, mag, use_mag, entry)
    return q, st, init, m.read(f, size, np.uint8).tobytes()


def test_robust_trace_exercises_the_integer_step(robust_host):
    """The trace is a test of the integer step, not of its float fallback:
    every status path and the supervisor's flags occur, and the PF_FIXED=1
    host build differs from the float build on almost every sample (within
    a few 1e-6; tests/test_fixed.py states the accuracy)."""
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
    m = fw.load(opt)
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
    m = fw.load(opt, fixed=True)
    assert m.pf_fixed() == 1
    trace, (q_host, st_host, _, state_host) = robust_host
    q_fw, st_fw, _, state_fw = _fw_robust_batch(m, "bench_run_batch", *trace)
    np.testing.assert_array_equal(st_fw, st_host)
    np.testing.assert_array_equal(q_fw.view(np.uint32), q_host.view(np.uint32))
    assert state_fw == state_host


def _robust_counts(m, d, shims, public=False):
    """{shim: instructions per call} over the benchmark trace, robust init
    (bench_robust_init: pf_fusion_init with dt). public: the bench_update /
    _update_imu rows (pf_fusion_update counted) with that init."""
    out = {}
    for shim in shims:
        r = shim_counts(m, shim, d, init=ROBUST_INIT if public else None)
        assert np.all(r.status == 0)
        out[shim] = r.instr
    return out


@pytest.fixture(scope="module")
def robust_counts(fw, m3):
    d = fw.trace_inputs(BUDGET_N)
    return _robust_counts(m3, d, list(ROBUST_BUDGETS) +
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
    m = fw.load("O2", fixed=True)
    counts = _robust_counts(m, fw.trace_inputs(BUDGET_N), ROBUST_PUBLIC_BUDGETS, public=True)
    for shim, (med_budget, max_budget) in ROBUST_PUBLIC_BUDGETS.items():
        assert np.median(counts[shim]) <= min(med_budget, ROBUST_TARGET_MEDIAN), shim
        assert counts[shim][1:].max() <= max_budget, shim


def test_state_struct_same_in_both_builds(fw, m3, fixed_image):
    """The state structs are the same for PF_FIXED=0 and =1 (the integer code
    keeps its state as float) and on the host and the Cortex-M3:
    pf_fusion_t is the mode word and the union of pf_paper_t and pf_robust_t
    (= its coefficients + state, no padding)."""
    default = m3.struct_sizes()
    fixed = fw.load("O2", fixed=True).struct_sizes()
    assert default == fixed
    assert default["pf_fusion_t"] == _fusion_fx.STATE_SIZE == 4 + max(
        default["pf_paper_t"], default["pf_robust_t"])
    assert default["pf_fusion_t_paper_only"] == 4 + default["pf_paper_t"] <= 64
    assert default["pf_robust_t"] == _fusion_fx.ROBUST_SIZE == (
        default["pf_robust_coef_t"] + default["pf_robust_state_t"])
    assert (default["pf_robust_coef_t"], default["pf_robust_state_t"]) == (
        _fusion_fx.ROBUST_COEF_SIZE, _fusion_fx.ROBUST_STATE_SIZE)
