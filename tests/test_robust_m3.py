"""The robust mode as Cortex-M3 firmware: bit-identical to the host build
(init included) and within its instruction budget.

Uses the firmware image and the emulator of tests/firmware.py (see
tests/test_firmware.py). pf_fusion_init itself is called in the emulator
with the robust parameters, so the coefficients derived on the chip are
compared too. Without the cross compiler or the 'firmware' extra these
tests skip, except with CI=true, where they fail.
"""
import firmware
import numpy as np
import pytest

from pyfusion import _fusion

pytestmark = pytest.mark.firmware

# Median / maximum instructions of one robust 9-axis pf_fusion_update over
# BUDGET_N samples of the benchmark trace (bench/cortex_m3/traces.py), -O2.
# Measured 6,739 median (samples without supervisor work) and 13,524 max (the
# supervisor's bias half, one sample in 8, which also turns the point
# samples' accelerometer to the state's time; its magnetic half is another);
# budgets are those plus about 2 % for harmless code-generation changes. The
# issue's target is 7,000 median. This is the float code: the default image
# is built with PF_FIXED=0 (tests/test_firmware.py checks it; the integer
# step's budgets are in tests/test_fixed_m3.py).
BUDGET_N = 160
BUDGET_MEDIAN = 6920
BUDGET_MAX = 13800
TARGET_MEDIAN = 7000


def _trace(n, seed=5):
    gyr, acc, mag, use_mag, rate = firmware.traces.trace(n, mag_every=1)
    rng = np.random.default_rng(seed)
    use_mag[rng.random(n) < 0.2] = 0
    for k, i in enumerate(rng.choice(np.arange(50, n), 30, replace=False)):
        (gyr, acc, mag)[k % 3][i] = (np.nan, 0.0, 0.0) if k % 2 else (0.0, 0.0, 0.0)
    return gyr, acc, mag, use_mag, 1.0 / rate


def test_init_bit_identical(m3):
    """The coefficients and the initial state derived on the chip equal the
    host's, bit for bit (init uses IEEE operations only, no libm)."""
    for dt in (1.0 / 285.714, 0.005, 0.001, 0.05):
        m3.reset_ram()
        f = firmware.robust_init(m3, np.float32(dt))
        host = _fusion.FusionCore(float(np.float32(dt)), 0.01, float("nan"),
                                  mode=_fusion.MODE_ROBUST)
        sb = host.state_bytes()
        assert m3.read(f, len(sb), np.uint8).tobytes() == sb


def test_batch_bit_identical(m3):
    """4,000 samples of the real recording (fast rotations), a fifth of them
    6-axis steps, with zero and NaN samples of each sensor: every
    quaternion, status and the final state are the same bits on the chip."""
    gyr, acc, mag, use_mag, dt = _trace(4000)
    n = len(gyr)
    host = _fusion.FusionCore(float(np.float32(dt)), 0.01, float("nan"), mode=_fusion.MODE_ROBUST)
    q = np.zeros((n, 4), np.float32)
    st = np.zeros(n, np.int8)
    host.update_batch(gyr, acc, mag, use_mag, q, st)

    m3.reset_ram()
    f = firmware.robust_init(m3, np.float32(dt))
    q_fw, st_fw = firmware.run_batch(m3, f, gyr, acc, mag, use_mag)
    np.testing.assert_array_equal(q_fw.view(np.uint32), q.view(np.uint32))
    np.testing.assert_array_equal(st_fw, st)
    sb = host.state_bytes()
    assert m3.read(f, len(sb), np.uint8).tobytes() == sb
    assert {int(s) for s in st} >= {0, _fusion.STATUS_CODES["E_ACC"]}


def test_instruction_budget(m3):
    """Median and maximum instructions of one robust 9-axis update."""
    gyr, acc, mag, _, rate = firmware.traces.trace(BUDGET_N + 1)
    m3.reset_ram()
    f = firmware.robust_init(m3, np.float32(1.0 / rate))
    inb, outb = m3.alloc(64), m3.alloc(64)
    counts = []
    for i in range(BUDGET_N + 1):
        m3.write(inb, np.concatenate([gyr[i], acc[i], mag[i]]), np.float32)
        r = m3.call("bench_update", f, inb, outb, count="block", target="pf_fusion_update")
        assert r.ret == 0
        if i > 0:  # the first sample is the fast start
            counts.append(r.instr)
    counts = np.array(counts)
    med = int(np.median(counts))
    assert med <= BUDGET_MEDIAN <= TARGET_MEDIAN, med
    assert counts.max() <= BUDGET_MAX, counts.max()
