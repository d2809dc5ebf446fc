"""The IMU calibration streaming on the device equals the host's, bit for bit.

The firmware image of bench/cortex_m3 (arm-none-eabi-gcc -O2, soft float,
the project's numerics flags) runs pf_calib_imu_add one sample at a time
under Unicorn over a simulated hand-held session, as firmware would call it.
The state bytes after the session, every pose and motion in it, and the
solve's result are bit-identical to what pyfusion computes on the host from
the same samples: the C uses integer sums and exactly rounded float
operations only, with -ffp-contract=off on both sides.

Instruction counts are exact and deterministic, asserted as budgets with
margin. They come from the runner's block counter, which counts
IT-skipped instructions too and gives the per-instruction counter's
figures call for call (tests/test_firmware.py's
test_block_and_exact_counters_agree), at a fraction of its cost.
"""
import struct

import numpy as np
import pytest

import pyfusion
from pyfusion import _calib_imu, sensors, sim

pytestmark = pytest.mark.firmware

RATE = 100.0
# Budgets (exact -O2 instructions): the figures of bench/results/cortex_m3.md
# with about 15 % of margin.
ADD_MOTION_MAX = 11_000      # a motion sample: integration, J, ramp sums
ADD_MAX = 26_000             # a pose closing: its motion's correction, J quantised
SOLVE_MAX = 13_700_000
SOLVE_STACK_MAX = 4_096


@pytest.fixture(scope="module")
def session():
    tr, _ = sim.handheld_poses(RATE, n_poses=_calib_imu.MAX_POSES, hold_s=(1.0, 1.5),
                               move_s=(1.0, 1.6), lead_s=1.5, seed=5)
    rec = sim.simulate(tr, sim.Mpu6050Config(gyro_fs=1, accel_fs=2), sim.Hmc5883lConfig(), seed=5)
    mraw = sensors.hmc5883l_parse(rec.mag_bytes, rec.mag.gain).raw.astype(np.int16)
    keep = rec.mag_new & ~(mraw == -4096).any(axis=1)
    mag_b, mag_m = pyfusion.fit_ellipsoid(mraw[keep].astype(np.float64), field=1.0).affine()
    return rec, mraw, mag_b, mag_m


def host_core(rec, mraw):
    core = _calib_imu.ImuCore(1.0 / RATE, 1, 2, 0.5, 0.05, 0.1, 0.5, -4096)
    n = rec.imu_raw.shape[0]
    st = np.empty(n, np.int8)
    core.add_batch(np.ascontiguousarray(rec.imu_raw[:, 4:7]), np.ascontiguousarray(rec.imu_raw[:, 0:3]),
                   np.ascontiguousarray(mraw), np.ascontiguousarray(rec.mag_new, np.uint8), st)
    return core, st


def device_init(m3):
    m3.reset_ram()
    ctx = m3.alloc(_calib_imu.STATE_SIZE)
    p = m3.alloc(32, struct.pack("<fIIffffi", 1.0 / RATE, 1, 2, 0.5, 0.05, 0.1, 0.5, -4096))
    assert m3.call("pf_calib_imu_init", ctx, p, paint=False).ret == 0
    return ctx


def test_state_and_solve_bit_identical_on_the_device(m3, session):
    rec, mraw, mag_b, mag_m = session
    ctx = device_init(m3)
    g, a, mg = m3.alloc(8), m3.alloc(8), m3.alloc(8)
    status = []
    for i in range(rec.imu_raw.shape[0]):
        m3.write(g, rec.imu_raw[i, 4:7], "<i2")
        m3.write(a, rec.imu_raw[i, 0:3], "<i2")
        if rec.mag_new[i]:
            m3.write(mg, mraw[i], "<i2")
        r = m3.call("pf_calib_imu_add", ctx, g, a, mg if rec.mag_new[i] else 0, paint=False)
        status.append(np.int32(np.uint32(r.ret)))
    core, st = host_core(rec, mraw)
    np.testing.assert_array_equal(np.array(status, np.int8), st)
    dev_state = m3.read(ctx, _calib_imu.STATE_SIZE, np.uint8).tobytes()
    assert dev_state == core.state_bytes()
    assert core.n_pose + 1 == _calib_imu.MAX_POSES  # the last pose is open and counts
    # the solve on the device against the host's
    sp = m3.alloc(32, struct.pack("<fIfffIff", 1.0, 12, 0.25, 0.1, 1e4, 20, 1.0, 0.5))
    ma = m3.alloc(48, struct.pack("<12f", *mag_b, *np.ravel(mag_m)))
    out = m3.alloc(256)
    r = m3.call("pf_calib_imu_solve", ctx, ma, sp, out, count="block")
    st_h, res, q = core.solve([float(v) for v in mag_b], [[float(v) for v in row] for row in mag_m],
                              1.0, 12, 0.25, 0.1, 1e4, 20, 1.0, 0.5)
    assert st_h == 0 and np.int32(np.uint32(r.ret)) == 0
    words = m3.read(out, 51, np.float32)
    host = np.float32([*res["gyro"]["b"], *np.ravel(res["gyro"]["m"]), *res["acc"]["b"],
                       *np.ravel(res["acc"]["m"]), *res["mag"]["b"], *np.ravel(res["mag"]["m"])])
    np.testing.assert_array_equal(words[:36].view(np.uint32), host.view(np.uint32))
    qf = np.float32([q[k] for k in ("rms_deg", "rms_before_deg", "mag_rms_deg", "acc_rms_pct",
                                    "axis_coverage", "pose_coverage", "condition",
                                    "max_pose_std_dps", "mag_rotation_deg")])
    np.testing.assert_array_equal(words[36:45].view(np.uint32), qf.view(np.uint32))
    assert r.instr <= SOLVE_MAX and r.stack_bytes <= SOLVE_STACK_MAX


def test_add_instruction_budgets(m3, session):
    """Exact counts over the first motion and the pose it ends in: every
    motion sample within ADD_MOTION_MAX, the pose close within ADD_MAX."""
    rec, mraw, _, _ = session
    ctx = device_init(m3)
    g, a, mg = m3.alloc(8), m3.alloc(8), m3.alloc(8)
    moving = np.linalg.norm(rec.traj.gyr_rad_s, axis=1) > 0.0
    first = int(np.flatnonzero(moving)[0])
    end = int(np.flatnonzero(moving)[np.flatnonzero(np.diff(np.flatnonzero(moving)) > 1)[0]]) + 1
    counts = []
    for i in range(end + 3 * int(RATE)):  # into the next motion: the pose closes there
        m3.write(g, rec.imu_raw[i, 4:7], "<i2")
        m3.write(a, rec.imu_raw[i, 0:3], "<i2")
        if rec.mag_new[i]:
            m3.write(mg, mraw[i], "<i2")
        counted = i >= first
        r = m3.call("pf_calib_imu_add", ctx, g, a, mg if rec.mag_new[i] else 0, paint=False,
                    count="block" if counted else None)
        if counted:
            counts.append(r.instr)
    counts = np.array(counts)
    lag = _calib_imu.LAG
    in_motion = counts[lag:end - first + lag]
    assert in_motion.max() <= ADD_MOTION_MAX
    assert counts.max() <= ADD_MAX
    assert counts.max() > ADD_MOTION_MAX // 2  # the pose close was among them
