"""Host time of the calibration fits (csrc/pf_calib.c through pyfusion.calib) on
10,000-sample inputs, next to a float64 scipy least_squares fit of the same
paper objective and numpy's linear ellipsoid fit, and, when the cross compiler
and unicorn are installed, Cortex-M3 instruction counts of the per-sample
accumulate and of each solve. A benchmark, not a test: it prints figures and
asserts nothing.

    .venv/bin/python bench/calib_speed.py [--n 10000] [--repeat 7] [--no-m3]

Cortex-M3 counts come from the firmware harness image (make -C
bench/cortex_m3, built here when missing) under its emulator, m3run.py,
which counts every instruction, IT-skipped ones included.
"""
import argparse
import math
import os
import platform
import struct
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))

import pyfusion  # noqa: E402
from pyfusion import _calib  # noqa: E402


def best_of(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def samples(n, seed=1):
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    s = np.array([[1.02, 0.05, 0.05], [0.05, 0.97, 0.05], [0.05, 0.05, 1.01]])
    return np.round(u @ s.T * 590.0 + [62.0, -118.0, 35.0] + rng.normal(size=u.shape) * 2.0)


def host(n, repeat):
    m = samples(n)
    rows = []
    t = best_of(lambda: pyfusion.fit_sphere(m), repeat)
    rows.append(("pyfusion.fit_sphere (C, float32, streaming accumulate + solve)", t))
    t = best_of(lambda: pyfusion.fit_ellipsoid(m), repeat)
    rows.append(("pyfusion.fit_ellipsoid (C, float32)", t))
    m32 = np.ascontiguousarray(m, dtype=np.float32)
    st = np.empty(n, np.int8)

    def acc_only():
        core = _calib.FitCore(0.0, 0.0, 0.0, 0.0, math.nan)
        core.add_batch(m32, st)
        return core

    t_acc = best_of(acc_only, repeat)
    rows.append(("  of which: accumulate only (C batch loop, GIL released)", t_acc))
    core = acc_only()
    t = best_of(lambda: core.solve_sphere(1.0, 0, 0.1, 1e4, 8), repeat)
    rows.append(("  of which: sphere solve only", t))
    t = best_of(lambda: core.solve_ellipsoid(1.0, 0, 0.1, 1e4, 8), repeat)
    rows.append(("  of which: ellipsoid solve only", t))
    try:
        from scipy.optimize import least_squares

        def scipy_fit():
            def res(x):
                return np.sum(((m + x[:3]) * x[3:]) ** 2, axis=1) - 1.0
            x0 = np.r_[-m.mean(axis=0), 1.0 / (np.std(m, axis=0) * math.sqrt(3.0))]
            return least_squares(res, x0, method="lm")

        t = best_of(scipy_fit, repeat)
        rows.append(("scipy least_squares, paper objective (float64, reference)", t))
    except ImportError:  # pragma: no cover
        pass

    def numpy_ellipsoid():
        x, y, z = m.T
        d = np.c_[x * x, y * y, z * z, x * y, x * z, y * z, x, y, z, np.ones_like(x)]
        return np.linalg.svd(d, full_matrices=False)

    t = best_of(numpy_ellipsoid, repeat)
    rows.append(("numpy SVD linear ellipsoid fit (float64, no refine)", t))
    raw = np.round(np.random.default_rng(2).normal(size=(n, 3)) * 6.5 + [400, -1600, 90]).astype(np.int16)
    t = best_of(lambda: pyfusion.calibrate_gyro(raw), repeat)
    rows.append(("pyfusion.calibrate_gyro (C, exact integer sums)", t))
    return rows


def fit_params(centre=(0.0, 0.0, 0.0), radius=float("nan"), reject=float("nan")):
    """pf_calib_fit_params_t, packed."""
    return struct.pack("<5f", *centre, radius, reject)


def solve_params(field=1.0, min_samples=0, min_cov=0.1, max_cond=1e4, iterations=8, max_rms_pct=5.0):
    """pf_calib_solve_params_t, packed."""
    return struct.pack("<fIffIf", field, min_samples, min_cov, max_cond, iterations, max_rms_pct)


def m3_exact(n_add=500):
    """Exact counts (every instruction, IT-skipped ones too) with the firmware
    harness's runner on its STM32F103 image (make -C bench/cortex_m3)."""
    fw = os.path.join(HERE, "cortex_m3")
    elf = os.path.join(fw, "build", "stm32f103_O2.elf")
    try:
        import subprocess
        subprocess.run(["make", "-s", "-C", fw], check=True, capture_output=True)
        sys.path.insert(0, fw)
        import m3run
    except Exception as exc:  # noqa: BLE001 - report and go on
        return None, f"not run ({exc})"
    dev = m3run.M3(elf)
    if not dev.has("pf_calib_sphere_solve"):
        return None, "harness image has no pf_calib functions"

    def put(b):
        addr = dev.alloc(len(b))
        dev.write(addr, np.frombuffer(b, np.uint8), np.uint8)
        return addr

    a = dev.alloc(_calib.FIT_STATE_SIZE)
    dev.call("pf_calib_fit_init", a, put(fit_params()))
    m = samples(n_add).astype(np.float32)
    add = [dev.call("pf_calib_fit_add", a, *row, count="exact") for row in m]
    sp, out = put(solve_params()), dev.alloc(128)
    rs = dev.call("pf_calib_sphere_solve", a, sp, out, count="exact")
    re_ = dev.call("pf_calib_ellipsoid_solve", a, sp, out, count="exact")
    g = dev.alloc(_calib.GYRO_STATE_SIZE)
    dev.call("pf_calib_gyro_init", g, put(struct.pack("<IfI", 0, 0.25, 200)))
    gadd = [dev.call("pf_calib_gyro_add", g, 400 + (k % 7), -1600, 90, count="exact") for k in range(300)]
    rg = dev.call("pf_calib_gyro_solve", g, out, count="exact")
    med = lambda rs_: int(np.median([r.instr for r in rs_]))  # noqa: E731
    typ = lambda rs_: float(np.median([r.cycles[1] for r in rs_]))  # noqa: E731
    rows = [(f"pf_calib_fit_add (median of {n_add}; max {max(r.instr for r in add)} at a block flush)",
             med(add), typ(add), max(r.stack_bytes for r in add)),
            (f"pf_calib_sphere_solve, {n_add} samples (status {rs.ret})", rs.instr, rs.cycles[1], rs.stack_bytes),
            (f"pf_calib_ellipsoid_solve, {n_add} samples (status {re_.ret})", re_.instr, re_.cycles[1],
             re_.stack_bytes),
            ("pf_calib_gyro_add (median of 300)", med(gadd), typ(gadd), max(r.stack_bytes for r in gadd)),
            (f"pf_calib_gyro_solve, 300 samples (status {rg.ret})", rg.instr, rg.cycles[1], rg.stack_bytes)]
    return rows, "ok"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--no-m3", action="store_true")
    args = ap.parse_args(argv)
    print(f"Host: {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"numpy {np.__version__}; {args.n} samples, best of {args.repeat}")
    print("| fit | time (ms) | per sample (ns) |\n|---|---|---|")
    for name, t in host(args.n, args.repeat):
        print(f"| {name} | {t * 1e3:.3f} | {t / args.n * 1e9:.0f} |")
    if not args.no_m3:
        rows, why = m3_exact()
        if rows is None:
            print(f"\nCortex-M3 counts: {why}")
            return 0
        print("\nCortex-M3 (bench/cortex_m3 STM32F103 image, -O2, soft float; exact instruction counts; "
              "cycles from the harness's TRM model, typical, 0 wait states)\n"
              "| function | instructions | cycles (model) | ms @ 72 MHz (model) | stack B |\n|---|---|---|---|---|")
        for name, n, cyc, stack in rows:
            print(f"| {name} | {n} | {cyc:.0f} | {cyc / 72e3:.3f} | {stack} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
