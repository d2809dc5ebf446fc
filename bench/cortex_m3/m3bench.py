"""Per-function Cortex-M3 table: instructions (exact, Unicorn), cycles (model
estimate), stack, flash and RAM per module. `make bench` runs it.

    python bench/cortex_m3/m3bench.py [--n 500] [--out bench/results/cortex_m3.md]

Every function is called through its shim in bench_shims.c /
bench_modules.c; the counted region runs from the target function's first
instruction to its return (everything it calls included). Adding a function
to the table = one shim in C and one Row below.
"""
import argparse
import os
import subprocess
import sys
from collections import namedtuple

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)

import m3run  # noqa: E402
import m3timing  # noqa: E402
import traces  # noqa: E402
from m3run import flash_by_module  # noqa: E402

BUILD = os.path.join(HERE, "build")
CLOCK_HZ = 72e6

# Targets of issue 3 (instructions, median over the trace) and the field:
# the peers' own code measured with the same toolchain and emulator.
TARGET_UPDATE = 6000
TARGET_EULER = 3000
TARGET_STATE_BYTES = 64
TARGET_STATE_BYTES_ROBUST = 276  # both modes: the robust mode with its gyro model, as tests/test_robust.py holds it
TARGET_ROBUST_UPDATE = 7000
# The fixed-point (PF_FIXED) targets: median instructions.
TARGET_FX_UPDATE = 1300         # paper 9-axis
TARGET_FX_ROBUST_UPDATE = 2000  # robust 9-axis
TARGET_FX_UPDATE_IMU = 1000     # 6-axis (given for the paper mode only)
TARGET_FX_EULER = 600
TARGET_FUSION_TEXT = 4096
FIELD = [("x-io Fusion 9-axis", 6608), ("x-io Fusion 6-axis", 5348), ("Mahony 9-axis", 7325),
         ("Madgwick 9-axis", 12558), ("VQF 9-axis, single precision", 60747),
         ("x-io Fusion quaternion to Euler", 3106)]


def elf_path(opt="O2", board="stm32f103"):
    return m3run.image_path(opt, board, BUILD)


# Other cores (make -C bench/cortex_m3 cores): label, build subdirectory,
# Unicorn CPU model, the PF_FIXED csrc/pf_config.h picks for the core, flags.
CORES = (("Cortex-M0", "m0", "cortex-m0", 1, "`-mcpu=cortex-m0 -mthumb`, soft float"),
         ("Cortex-M4F", "m4f", "cortex-m4", 0,
          "`-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard`"))
# The 9-axis rows tabulated for them: shim, the PF_FIXED whose dispatch runs it.
NINE_AXIS = (("bench_update", 0), ("bench_robust_update", 0), ("bench_fx_update", 1),
             ("bench_robust_fx_update", 1))


def build():
    subprocess.run(["make", "-s", "-C", HERE, "all", "cores"], check=True)


def core_path(sub):
    return m3run.image_path("O2", "stm32f103", os.path.join(BUILD, sub))


def use_build_dir(path):
    """Tabulate the images of another build directory (a variant built with
    make B=<dir> EXTRA_CFLAGS=...)."""
    global BUILD
    BUILD = os.path.abspath(path)


# ---- inputs ----------------------------------------------------------------

def _f32(*cols):
    return np.ascontiguousarray(np.hstack([np.asarray(c, dtype=np.float32).reshape(len(cols[0]), -1)
                                           for c in cols]), dtype=np.float32)


def _be16(a):
    return np.asarray(np.clip(np.rint(a), -32768, 32767), dtype=">i2")


def make_data(n):
    """The trace and everything derived from it that rows need as inputs."""
    gyr, acc, mag, use_mag, rate = traces.trace(n)
    d = dict(gyr=gyr, acc=acc, mag=mag, dt=np.float32(1.0 / rate), n=n)
    from pyfusion import _fusion
    core = _fusion.FusionCore(float(d["dt"]), 0.01, float("nan"), mode=_fusion.MODE_PAPER)
    q = np.zeros((n, 4), np.float32)
    st = np.zeros(n, np.int8)
    core.update_batch(gyr, acc, mag, np.ones(n, np.uint8), q, st)
    d["q"] = q
    d["q_prev"] = np.vstack([[1, 0, 0, 0], q[:-1]]).astype(np.float32)
    # The dip as the filter estimates it from the first sample: a^.h^ = -sin I.
    a0, h0 = acc[0].astype(np.float64), mag[0].astype(np.float64)
    k = a0.dot(h0) / np.linalg.norm(a0) / np.linalg.norm(h0)
    d["sin_cos_i"] = [-k, np.sqrt(1 - k * k)]
    d["half_dt"] = np.float32(core.half_dt_s)
    # The gyro and acc/mag attitudes eq. (19) interpolates, from the host
    # kernels (bit-identical to the firmware's, as the tests prove).
    qg = np.zeros((n, 4), np.float32)
    _fusion.gyro_step(d["q_prev"], gyr, float(d["half_dt"]), qg)
    qam = np.zeros((n, 4), np.float32)
    qam[:, 0] = 1
    d["q_gyr"], d["q_am"] = qg, qam
    # MPU6050 bursts (+-2000 deg/s, +-16 g) and HMC5883L data (gain 1090).
    raw_acc = acc / (9.80665 / 2048.0)
    raw_gyr = gyr / (np.pi / 180.0 / 16.4)
    burst = np.hstack([_be16(raw_acc), _be16(np.zeros((n, 1))), _be16(raw_gyr)])
    d["mpu_bytes"] = np.ascontiguousarray(burst).view(np.uint8).reshape(n, 14)
    raw_mag = mag * (1090.0 / 100.0)  # uT -> counts (1 G = 100 uT)
    d["hmc_bytes"] = np.ascontiguousarray(_be16(raw_mag[:, [0, 2, 1]])).view(np.uint8).reshape(n, 6)
    d["gyr_raw"] = np.ascontiguousarray(np.asarray(np.rint(raw_gyr), "<i2")).view(np.uint8).reshape(n, 6)
    r00 = 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2)
    r10 = 2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2])
    d["atan2_yx"] = _f32(r10, r00)
    d["rsqrt_x"] = _f32(np.sum(acc.astype(np.float64) ** 2, axis=1))
    # Calibration accumulates over a wide rotation: n samples spread over
    # the whole recording (a short window covers too little of the sphere
    # for the solves to accept it).
    _, _, mag_all, _ = traces.recording()
    step = max(1, (len(mag_all) - traces.START) // n)
    d["mag_cal"] = np.ascontiguousarray(mag_all[traces.START::step][:n])
    d.update(imu_cal_data())
    return d


# The IMU calibration rows: a simulated hand-held session (pyfusion.sim), as
# many poses as the state keeps, at 100 Hz with short holds and motions so
# every add of the session runs in the emulator (the cost of an add does not
# depend on the session's length; the solve's grows with the poses).
IMU_CAL_RATE_HZ = 100.0
IMU_CAL_SESSION = dict(hold_s=(1.0, 1.5), move_s=(1.0, 1.6), lead_s=1.5, seed=5)


def imu_cal_data():
    from pyfusion import _calib_imu, calib, sensors, sim
    tr, _ = sim.handheld_poses(IMU_CAL_RATE_HZ, n_poses=_calib_imu.MAX_POSES, **IMU_CAL_SESSION)
    rec = sim.simulate(tr, sim.Mpu6050Config(gyro_fs=1, accel_fs=2), sim.Hmc5883lConfig(), seed=5)
    mraw = sensors.hmc5883l_parse(rec.mag_bytes, rec.mag.gain).raw
    rows = np.hstack([rec.imu_raw[:, 4:7], rec.imu_raw[:, 0:3], mraw.astype(np.int16),
                      rec.mag_new[:, None].astype(np.int16)])
    keep = rec.mag_new & ~(mraw == -4096).any(axis=1)
    b, m = calib.fit_ellipsoid(mraw[keep].astype(np.float64), field=1.0).affine()
    return dict(imu_rows=np.ascontiguousarray(rows.astype("<i2")).view(np.uint8).reshape(len(rows), 20),
                imu_mag=_f32(np.r_[b, m.ravel(), 1.0].reshape(1, -1)),
                imu_dt=np.float32(1.0 / IMU_CAL_RATE_HZ), imu_n=len(rows),
                imu_moving_mask=np.linalg.norm(tr.gyr_rad_s, axis=1) > 0.0,
                imu_moving=float(np.mean(np.linalg.norm(tr.gyr_rad_s, axis=1) > 0.0)))


# ---- rows ------------------------------------------------------------------
# label, module (for grouping), shim, counted target, init shim + its input,
# inputs(d) -> (N, k) array of per-call `in` rows (bytes), and whether the
# context is the fusion reference triad (filled from the host) instead.
Row = namedtuple("Row", "label module shim target init init_in inputs ctx")


def _rows_f(cols):
    return lambda d: _f32(*[d[c] if isinstance(c, str) else c(d) for c in cols])


ROWS = [
    Row("gyro step, eq. (7)-(8)", "fusion", "bench_gyro_step", "pf_paper_gyro_step", None, None,
        lambda d: _f32(d["q_prev"], d["gyr"], np.full(d["n"], d["half_dt"])), None),
    Row("acc/mag attitude, eq. (9)-(18)", "fusion", "bench_accmag", "pf_paper_accmag",
        "bench_ref_from_dip", lambda d: d["sin_cos_i"], _rows_f(["acc", "mag"]), "state"),
    Row("fusion step, eq. (19) (pf_paper_interp)", "fusion", "bench_interp", "pf_paper_interp", None, None,
        lambda d: _f32(d["q_gyr"], d["q_am_fw"], np.full(d["n"], 0.01)), None),
    Row("accelerometer tilt (6-axis target)", "fusion", "bench_acc_tilt", "pf_att_tilt",
        None, None, _rows_f(["acc"]), None),
    Row("full 9-axis update", "fusion", "bench_update", "pf_fusion_update", "bench_fusion_init",
        lambda d: [d["dt"], 0.01, np.nan], _rows_f(["gyr", "acc", "mag"]), "state"),
    Row("6-axis update", "fusion", "bench_update_imu", "pf_fusion_update_imu", "bench_fusion_init",
        lambda d: [d["dt"], 0.01, np.nan], _rows_f(["gyr", "acc"]), "state"),
    Row("robust 9-axis update", "robust", "bench_robust_update", "pf_robust_update",
        "bench_robust_init", lambda d: [d["dt"]], _rows_f(["gyr", "acc", "mag"]), "state"),
    Row("robust 6-axis update", "robust", "bench_robust_update_imu", "pf_robust_update",
        "bench_robust_init", lambda d: [d["dt"]], _rows_f(["gyr", "acc"]), "state"),
    Row("Euler angles, eq. (20)", "euler", "bench_euler", "pf_euler_from_quat", None, None,
        _rows_f(["q"]), None),
    Row("compass heading", "euler", "bench_heading", "pf_euler_heading", None, None,
        _rows_f(["q"]), None),
    # PF_FIXED: the paper mode and Euler with Q30 internals (csrc/pf_paper_fx.c, pf_euler_fx.c).
    Row("fixed-point 9-axis update (PF_FIXED)", "fusion_fx", "bench_fx_update", "pf_paper_fx_update",
        "bench_fusion_init", lambda d: [d["dt"], 0.01, np.arctan2(*d["sin_cos_i"])],
        _rows_f(["gyr", "acc", "mag"]), "state"),
    Row("fixed-point 6-axis update (PF_FIXED)", "fusion_fx", "bench_fx_update_imu",
        "pf_paper_fx_update_imu", "bench_fusion_init",
        lambda d: [d["dt"], 0.01, np.arctan2(*d["sin_cos_i"])], _rows_f(["gyr", "acc"]), "state"),
    Row("fixed-point robust 9-axis update (PF_FIXED)", "robust", "bench_robust_fx_update",
        "pf_robust_fx_update", "bench_robust_init", lambda d: [d["dt"]], _rows_f(["gyr", "acc", "mag"]),
        "state"),
    Row("fixed-point robust 6-axis update (PF_FIXED)", "robust", "bench_robust_fx_update_imu",
        "pf_robust_fx_update", "bench_robust_init", lambda d: [d["dt"]], _rows_f(["gyr", "acc"]),
        "state"),
    Row("fixed-point robust read-out, the prediction (PF_FIXED, pf_robust_fx_quat_out)", "robust",
        "bench_robust_fx_quat_out", "pf_robust_fx_quat_out", "bench_robust_init", lambda d: [d["dt"]],
        _rows_f(["gyr", "acc", "mag"]), "state"),
    Row("fixed-point Euler angles (PF_FIXED)", "euler_fx", "bench_fx_euler", "pf_euler_fx_from_quat",
        None, None, _rows_f(["q"]), None),
    Row("fixed-point compass heading (PF_FIXED)", "euler_fx", "bench_fx_heading",
        "pf_euler_fx_heading", None, None, _rows_f(["q"]), None),
    Row("pf_atan2f", "euler", "bench_atan2f", "pf_atan2f", None, None, _rows_f(["atan2_yx"]), None),
    Row("pf_rsqrtf (inline; shim body)", "math", "bench_rsqrtf", "bench_rsqrtf", None, None,
        _rows_f(["rsqrt_x"]), None),
    Row("MPU6050 burst parse", "sensors", "bench_mpu6050_parse", "pf_mpu6050_parse",
        "bench_mpu6050_init", lambda d: [0.0], lambda d: d["mpu_bytes"], "state"),
    Row("HMC5883L data parse", "sensors", "bench_hmc5883l_parse", "pf_hmc5883l_parse",
        "bench_hmc5883l_init", lambda d: [0.0], lambda d: d["hmc_bytes"], "state"),
    Row("gyro bias: add sample, eq. (1)", "calib", "bench_calib_gyro_add", "pf_calib_gyro_add",
        "bench_calib_gyro_init", lambda d: [0.0], lambda d: d["gyr_raw"], "state"),
    Row("gyro bias: solve", "calib", "bench_calib_gyro_solve", "pf_calib_gyro_solve", "chain", None,
        lambda d: _f32(np.zeros(1)), "state"),
    Row("acc/mag fit: add sample", "calib", "bench_calib_fit_add", "pf_calib_fit_add",
        "bench_calib_fit_init", lambda d: [0.0], _rows_f(["mag_cal"]), "state"),
    Row("sphere solve, eq. (3)-(6)", "calib", "bench_calib_sphere_solve", "pf_calib_sphere_solve",
        "chain", None, lambda d: _f32(np.full(1, 50.0)), "state"),
    Row("ellipsoid solve", "calib", "bench_calib_ellipsoid_solve", "pf_calib_ellipsoid_solve",
        "chain", None, lambda d: _f32(np.full(1, 50.0)), "state"),
    Row("IMU calibration: add sample (hand-held session)", "calib_imu", "bench_calib_imu_add",
        "pf_calib_imu_add", "bench_calib_imu_init", lambda d: [d["imu_dt"], 1.0, 2.0],
        lambda d: d["imu_rows"], "state"),
    Row("IMU calibration: solve (gyro 3x3, accelerometer, field)", "calib_imu",
        "bench_calib_imu_solve", "pf_calib_imu_solve", "chain", None, lambda d: d["imu_mag"],
        "state"),
]

Result = namedtuple("Result", "row instr cycles ws stack status profile calls")


def run_row(m, row, d, count="block", limit=None):
    """Calls row's shim once per input row; returns a Result or None when
    the image lacks the function. 'chain' rows reuse the previous row's
    context (a solve after its accumulation)."""
    if not (m.has(row.shim) and m.has(row.target)):
        return None
    inputs = row.inputs(d)
    if limit is not None:
        inputs = inputs[:limit]
    if row.init == "chain":
        ctx = m._chain_ctx
    else:
        m.reset_ram()
        ctx = m.alloc(4096)
        m._chain_ctx = ctx
    if row.init not in (None, "chain"):
        inb, outb = m.alloc(256), m.alloc(512)
        m.write(inb, row.init_in(d), np.float32)
        m.call(row.init, ctx, inb, outb)
    rs, outs = m.call_rows(row.shim, ctx, inputs, count=count, target=row.target)
    return Result(row, np.array([r.instr for r in rs]), np.array([r.cycles for r in rs]),
                  np.array([(r.flash_reads + r.taken) * m3timing.FLASH_WS for r in rs]),
                  max(r.stack_bytes for r in rs), np.array([m3run.s32(r.ret) for r in rs]),
                  [(r.profile, r.calls) for r in rs], outs)


def _band(c):
    c = np.asarray(c)
    return "%.0f [%.0f-%.0f]" % (np.median(c[:, 1]), np.median(c[:, 0]), np.median(c[:, 2]))


def euler_error_deg(d):
    """Worst-case error of pf_euler_from_quat (host build, bit-identical to
    the firmware) against float64 ZYX Euler of the same float32 q."""
    from pyfusion import _fusion
    q = d["q"]
    e = np.zeros((len(q), 3), np.float32)
    _fusion.euler_from_quat(q, e)
    w, x, y, z = (q[:, k].astype(np.float64) for k in range(4))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    ref = np.stack([roll, pitch, yaw], 1)
    err = np.abs(np.angle(np.exp(1j * (e.astype(np.float64) - ref))))
    return float(np.degrees(err.max()))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500, help="samples of the trace (default 500)")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "cortex_m3.md"))
    ap.add_argument("--no-build", action="store_true")
    ap.add_argument("--build-dir", help="tabulate the images in this directory (a variant "
                    "built with make B=<dir> EXTRA_CFLAGS=...; implies --no-build)")
    a = ap.parse_args(argv)
    if a.build_dir:
        use_build_dir(a.build_dir)
    elif not a.no_build:
        build()
    d = make_data(a.n)
    images = {opt: m3run.M3(elf_path(opt)) for opt in ("O2", "Os")}
    results = {}
    for opt, m in images.items():
        # The interpolation row takes q_am from the firmware's own accmag.
        rows = {}
        for row in ROWS:
            if row.shim == "bench_interp":
                acc_res = rows.get("bench_accmag")
                d["q_am_fw"] = acc_res.calls if acc_res is not None else d["q_am"]
            r = run_row(m, row, d)
            if r is not None:
                rows[row.shim] = r
        results[opt] = rows
    for label, sub, cpu, _, _ in CORES:
        if os.path.exists(core_path(sub)):
            m = m3run.M3(core_path(sub), cpu=cpu)
            byshim = {row.shim: row for row in ROWS}
            results[label] = {shim: run_row(m, byshim[shim], d) for shim, _ in NINE_AXIS}
    md = render(a.n, d, images, results)
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as fh:
        fh.write(md)
    print(md)
    print("written to", os.path.relpath(a.out, ROOT))


def render(n, d, images, results):
    m = images["O2"]
    L = []
    L.append("# Cortex-M3 benchmark: STM32F103ZET6 image of csrc/\n")
    if os.path.abspath(BUILD) != os.path.join(HERE, "build"):
        L.append("Images: `%s`.\n" % os.path.relpath(BUILD, ROOT))
    L.append("Generated by `make bench` (`bench/cortex_m3/m3bench.py --n %d`). Toolchain: %s, "
             "newlib-nano, `-mcpu=cortex-m3 -mthumb`, soft float, numerics flags from "
             "`csrc/numerics.flags`. Trace: %d consecutive samples of BROAD trial %s from sample "
             "%d (rest, start of motion, fast rotation), magnetometer every sample; the "
             "acc/mag fit rows take as many magnetometer samples spread over the whole "
             "recording.\n" % (
                 n, _gcc_version(), n, traces.TRIAL[:-4], traces.START))
    fixed = m.pf_fixed()
    if fixed == 0:
        L.append("Images built with `PF_FIXED=0` (the Makefile's default, `FIXED=0`, overriding "
                 "`csrc/pf_config.h`'s fixed-point default for a core without FPU): the rows "
                 "without \"fixed-point\" measure the float code; the fixed-point rows call the "
                 "integer entry points (`pf_paper_fx_update`, `pf_robust_fx_update`, ...) "
                 "directly, as the `PF_FIXED=1` dispatch of `pf_fusion_update` does. `make "
                 "B=build/fixed FIXED=1` and `--build-dir build/fixed` tabulate the fixed "
                 "build, where the public rows measure that dispatch.\n")
    elif fixed == 1:
        L.append("Images built with `PF_FIXED=1`: the public rows (full 9-axis update, 6-axis "
                 "update, Euler angles, compass heading) measure the fixed-point dispatch; the "
                 "`robust` rows without \"fixed-point\" and the equation rows call float "
                 "functions directly.\n")
    L.append("Status column: the C return codes seen (code: count when several; see "
             "csrc/pf_status.h). The solves run once, on what the preceding add row "
             "accumulated from the trace.\n")
    L.append("Instruction counts are exact (Unicorn, every executed instruction including those "
             "skipped by an IT condition; cross-checked against QEMU -icount SysTick by "
             "tests/test_firmware.py). Cycles are a **model estimate** (m3timing.py: Cortex-M3 "
             "TRM timings; typ [min-max]); the 72 MHz column adds the model's 2 flash wait states "
             "per taken branch and per flash data read. Stack is the high-water mark of the "
             "painted stack from the function's entry.\n")
    L.append("## Per function (-O2; median instructions also at -Os)\n")
    L.append("| function | calls | status | instr min | median | max | cycles typ [min-max] (model) "
             "| 72 MHz 2 WS cycles (model) | us @ 72 MHz (model) | stack B | -Os median |")
    L.append("|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for row in ROWS:
        r = results["O2"].get(row.shim)
        if r is None:
            L.append("| %s | - | not in the image | | | | | | | | |" % row.label)
            continue
        ros = results["Os"].get(row.shim)
        c = np.asarray(r.cycles)
        typ = c[:, 1] + r.ws
        vals, cnt = np.unique(r.status, return_counts=True)
        st = ", ".join("%d: %d" % (v, c) for v, c in zip(vals, cnt)) if len(vals) > 1 else "%d" % vals[0]
        L.append("| %s | %d | %s | %d | %d | %d | %s | %.0f | %.1f | %d | %s |" % (
            row.label, len(r.instr), st, r.instr.min(), np.median(r.instr), r.instr.max(), _band(c),
            np.median(typ), np.median(typ) / CLOCK_HZ * 1e6, r.stack,
            "%d" % np.median(ros.instr) if ros is not None else "-"))
    L.append("")
    L += render_cores(results)
    # Targets.
    up = results["O2"].get("bench_update")
    eu = results["O2"].get("bench_euler")
    sizes = m.struct_sizes()
    flash = flash_by_module(elf_path("O2").replace(".elf", ".map"))
    fus_text = flash.get("pf_fusion", {}).get("text", 0)
    L.append("## Targets\n")
    L.append("| target | limit | measured | verdict |")
    L.append("|---|---:|---:|---|")

    def verdict(val, lim):
        return "met" if val <= lim else "**missed by %d (%.0f %%)**" % (val - lim, 100.0 * (val - lim) / lim)
    if up is not None:
        v = int(np.median(up.instr))
        L.append("| full 9-axis update, median instructions | %d | %d | %s |" % (
            TARGET_UPDATE, v, verdict(v, TARGET_UPDATE)))
    if eu is not None:
        v = int(np.median(eu.instr))
        L.append("| Euler conversion, median instructions | %d | %d | %s |" % (
            TARGET_EULER, v, verdict(v, TARGET_EULER)))
        L.append("| Euler worst-case error over the trace (deg, vs float64 of the same q) | 0.001 | "
                 "%.1e | %s |" % (euler_error_deg(d), "met" if euler_error_deg(d) <= 1e-3 else "missed"))
    rob = results["O2"].get("bench_robust_update")
    if rob is not None:
        v = int(np.median(rob.instr))
        L.append("| robust 9-axis update (float), median instructions | %d | %d | %s |" % (
            TARGET_ROBUST_UPDATE, v, verdict(v, TARGET_ROBUST_UPDATE)))
    for shim, what, lim in (
            ("bench_fx_update", "fixed-point paper 9-axis update", TARGET_FX_UPDATE),
            ("bench_robust_fx_update", "fixed-point robust 9-axis update", TARGET_FX_ROBUST_UPDATE),
            ("bench_fx_update_imu", "fixed-point paper 6-axis update", TARGET_FX_UPDATE_IMU),
            ("bench_robust_fx_update_imu", "fixed-point robust 6-axis update", None),
            ("bench_fx_euler", "fixed-point Euler conversion", TARGET_FX_EULER)):
        r = results["O2"].get(shim)
        if r is None:
            continue
        v = int(np.median(r.instr))
        if lim is None:
            L.append("| %s, median instructions | none given | %d | (no target; the 6-axis "
                     "target is the paper mode's) |" % (what, v))
        else:
            L.append("| %s, median instructions | %d | %d | %s |" % (what, lim, v, verdict(v, lim)))
    paper = sizes.get("pf_fusion_t_paper_only")
    whole = sizes.get("pf_fusion_t")
    if paper is not None:
        L.append("| paper-mode firmware (`PF_FUSION_ROBUST=0`): `sizeof(pf_fusion_t)`, bytes "
                 "| %d | %d | %s |" % (TARGET_STATE_BYTES, paper, verdict(paper, TARGET_STATE_BYTES)))
    if whole is not None:
        L.append("| both modes compiled in: `sizeof(pf_fusion_t)` (the robust mode's state), "
                 "bytes | %d | %d | %s |" % (TARGET_STATE_BYTES_ROBUST, whole,
                                             verdict(whole, TARGET_STATE_BYTES_ROBUST)))
    L.append("| fusion module .text (pf_fusion.o, functions linked), bytes, -O2 | %d | %d | %s |" % (
        TARGET_FUSION_TEXT, fus_text, verdict(fus_text, TARGET_FUSION_TEXT)))
    fus_os = flash_by_module(elf_path("Os").replace(".elf", ".map")).get("pf_fusion", {}).get("text", 0)
    L.append("| fusion module .text, bytes, -Os | %d | %d | %s |" % (
        TARGET_FUSION_TEXT, fus_os, verdict(fus_os, TARGET_FUSION_TEXT)))
    L.append("")
    rc, rs = sizes.get("pf_robust_coef_t"), sizes.get("pf_robust_state_t")
    pt, rt = sizes.get("pf_paper_t"), sizes.get("pf_robust_t")
    if None not in (paper, whole, rc, rs, pt, rt):
        L.append("State: `pf_fusion_t` is the mode word and a union of the modes compiled in: "
                 "`pf_paper_t` %d B (coefficients dt / 2, alpha; state: attitude, reference "
                 "triad, flags) and `pf_robust_t` %d B = %d (`pf_robust_coef_t`, derived by init) "
                 "+ %d (`pf_robust_state_t`: attitude, bias, low-passes, field reference, "
                 "counters, flags). With both modes `sizeof(pf_fusion_t)` = %d B; with "
                 "`PF_FUSION_ROBUST=0` a paper-mode firmware holds %d B. The structs are the "
                 "same in the `PF_FIXED=0` and `=1` builds.\n" % (pt, rt, rc, rs, whole, paper))
    for shim, what in (("bench_robust_fx_update", "fixed-point robust 9-axis"),
                       ("bench_robust_fx_update_imu", "fixed-point robust 6-axis")):
        r = results["O2"].get(shim)
        if r is not None and len(r.instr) > 1:
            L.append("%s update: median %d, max %d after the first sample (the slow supervisor's "
                     "tick samples); the first sample, which runs the float start: %d.\n" % (
                         what[0].upper() + what[1:], np.median(r.instr), r.instr[1:].max(),
                         r.instr[0]))
    add, slv = results["O2"].get("bench_calib_imu_add"), results["O2"].get("bench_calib_imu_solve")
    if add is not None and slv is not None:
        L.append("## IMU calibration (pf_calib_imu)\n")
        L.append("Session: a simulated hand-held session (`pyfusion.sim.handheld_poses`) of %d "
                 "samples at %.0f Hz, %d poses (the most the state keeps), %.0f %% of the samples "
                 "in motion. The state, `pf_calib_imu_t`, is %d bytes (target 2,048): %d poses of "
                 "%d bytes and %d motions of %d bytes (the motion's sensitivity J as int16), the "
                 "%d-sample lag ring, the open pose's exact sums and the open motion's float "
                 "integration. Session length limit: %d poses (later ones are ignored: add "
                 "returns `PF_E_CALIB_FULL`), each pose at most 65,535 samples (5.5 min at 200 Hz), "
                 "a motion any number of samples; nothing else grows with time.\n" % (
                     d["imu_n"], IMU_CAL_RATE_HZ, _imu_const("MAX_POSES"), 100 * d["imu_moving"],
                     sizes.get("pf_calib_imu_t", 0), _imu_const("MAX_POSES"),
                     _imu_const("POSE_SIZE"), _imu_const("MAX_POSES") - 1,
                     _imu_const("MOTION_SIZE"), _imu_const("LAG"), _imu_const("MAX_POSES")))
        L.append("| IMU calibration | figure |")
        L.append("|---|---:|")
        lag = _imu_const("LAG")
        mv = np.zeros(len(add.instr), bool)
        mv[lag:] = d["imu_moving_mask"][:-lag]  # processing lags the newest sample
        L.append("| add, instructions per sample, median over the session | %d |" % np.median(add.instr))
        L.append("| add, median of the samples at rest (after the lag) | %d |"
                 % np.median(add.instr[~mv][lag:]))
        L.append("| add, median of the samples in motion | %d |" % np.median(add.instr[mv]))
        L.append("| add, instructions, max (a pose closes: its motion's bias correction and J "
                 "quantised) | %d |" % add.instr.max())
        L.append("| add, stack bytes | %d |" % add.stack)
        L.append("| solve, instructions (status %d) | %d |" % (slv.status[0], slv.instr[0]))
        L.append("| solve, stack bytes | %d |" % slv.stack)
        L.append("| solve, ms at 72 MHz (cycle model estimate, 2 WS) | %.0f |" % (
            (np.asarray(slv.cycles)[0, 1] + slv.ws[0]) / CLOCK_HZ * 1e3))
        L.append("| state `pf_calib_imu_t`, bytes | %d |" % sizes.get("pf_calib_imu_t", 0))
        L.append("")
    L.append("Field (the peers' code, same toolchain and emulator): " + "; ".join(
        "%s %s" % (k, format(v, ",")) for k, v in FIELD) + ".\n")
    # Profiles of the median updates.
    for shim, what in (("bench_update", "a 9-axis update"), ("bench_update_imu", "a 6-axis update"),
                       ("bench_euler", "an Euler conversion"),
                       ("bench_fx_update", "a fixed-point 9-axis update"),
                       ("bench_robust_fx_update", "a fixed-point robust 9-axis update")):
        res = results["O2"].get(shim)
        if res is None:
            continue
        k = int(np.argsort(res.instr)[len(res.instr) // 2])
        prof, calls = res.profile[k]
        L.append("## Where the instructions of %s go (median sample, %d instructions)\n"
                 % (what, res.instr[k]))
        L.append("| function | instructions | calls |")
        L.append("|---|---:|---:|")
        for name, v in sorted(prof.items(), key=lambda t: -t[1]):
            L.append("| %s | %d | %s |" % (name, v, calls.get(name, "")))
        L.append("")
    L.append("Soft-float helpers entered by fall-through (`__subsf3` into `__aeabi_fadd`) "
             "are counted under the entry's name (calls: entries at that name); libgcc aliases "
             "share one name. Static functions inlined by -O2 count under their caller.\n")
    # Flash and RAM.
    L.append("## Flash and RAM per module (-O2 / -Os, bytes, from the map files)\n")
    flash_os = flash_by_module(elf_path("Os").replace(".elf", ".map"))
    L.append("| module | .text | .rodata | .data | .bss | .text -Os | .rodata -Os |")
    L.append("|---|---:|---:|---:|---:|---:|---:|")
    for g in sorted(flash):
        v, w = flash[g], flash_os.get(g, {})
        L.append("| %s | %d | %d | %d | %d | %s | %s |" % (g, v["text"], v["rodata"], v["data"],
                 v["bss"], w.get("text", "-"), w.get("rodata", "-")))
    tot = {k: sum(v[k] for v in flash.values()) for k in ("text", "rodata", "data", "bss")}
    L.append("| **image** | %d | %d | %d | %d | | |" % (tot["text"], tot["rodata"], tot["data"],
                                                         tot["bss"]))
    L.append("")
    L.append("| state struct | bytes |")
    L.append("|---|---:|")
    for k, v in sizes.items():
        L.append("| `%s` | %d |" % (k, v))
    L.append("")
    stacks = [(row.label, results["O2"][row.shim].stack) for row in ROWS if row.shim in results["O2"]]
    L.append("Stack high-water (painted, from the function's entry), largest: %s.\n" % ", ".join(
        "%s %d B" % s for s in sorted(stacks, key=lambda s: -s[1])[:4]))
    m.run_main(count=None)
    L.append("The firmware's own `main` (reset handler paints the 8 KB stack; main runs the "
             "filter, each equation and Euler over the %d-sample flash vector and reports by "
             "semihosting) peaks at %d B of stack.\n" % (traces.VEC_N, m.main_stack_bytes))
    return "\n".join(L) + "\n"


def render_cores(results):
    """The 9-axis rows on the other cores, beside the M3's."""
    have = [c for c in CORES if c[0] in results]
    L = ["## 9-axis updates on the Cortex-M0 and Cortex-M4F (instructions)\n"]
    if not have:
        return L + ["Not measured: no images in `%s/m0`, `m4f` (`make -C bench/cortex_m3 "
                    "cores`).\n" % os.path.relpath(BUILD, ROOT)]
    L.append("The same sources, harness and flags compiled for other cores (`make -C "
             "bench/cortex_m3 cores`, -O2, `PF_FIXED=0` as above, so the rows call the same "
             "functions): %s. Unicorn runs them on its %s models over the same trace, counting "
             "as for the M3; every attitude equals the host build's bit for bit "
             "(tests/test_cores.py). **Instruction counts only**: the cycle model is the M3's, "
             "and no cycle figures are given for these cores. In bold, the path "
             "`csrc/pf_config.h` picks on each core by default: the integer one where there is "
             "no FPU (M0, M3), the float one with an FPU (M4F).\n" % (
                 "; ".join("%s: %s" % (c[0], c[4]) for c in have),
                 " and ".join(c[2].replace("cortex-m", "Cortex-M") for c in have)))
    cols = [("Cortex-M3", 1, "O2")] + [(c[0], c[3], c[0]) for c in have]
    L.append("| 9-axis update | " + " | ".join("%s median [min-max]" % c[0] for c in cols) + " |")
    L.append("|---|" + "---:|" * len(cols))
    label = {row.shim: row.label for row in ROWS}
    for shim, fixed in NINE_AXIS:
        cells = []
        for _, core_fixed, key in cols:
            r = results.get(key, {}).get(shim)
            if r is None:
                cells.append("-")
                continue
            v = "%d [%d-%d]" % (np.median(r.instr), r.instr.min(), r.instr.max())
            cells.append("**%s**" % v if fixed == core_fixed else v)
        L.append("| %s | %s |" % (label[shim], " | ".join(cells)))
    L.append("")
    return L


def _imu_const(name):
    from pyfusion import _calib_imu
    return int(getattr(_calib_imu, name))


def _gcc_version():
    try:
        out = subprocess.run(["arm-none-eabi-gcc", "--version"], capture_output=True, text=True)
        return out.stdout.splitlines()[0]
    except Exception:  # pragma: no cover
        return "arm-none-eabi-gcc"


if __name__ == "__main__":
    main()
