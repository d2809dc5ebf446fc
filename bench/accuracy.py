"""Accuracy benchmark on the BROAD development recordings.

Runs, side by side and scored by the same function (bench/broad.py,
the benchmark's measure: total / heading / inclination RMSE in degrees over
the movement phases):

- pyfusion paper mode (the paper's method as printed; alpha = dt / 7 s, the
  best constant alpha of the issue: 0.0005 at 285.7 Hz);
- pyfusion robust mode (defaults), 9-axis, and 6-axis (inclination only);
- VQF 2.1.2 with its defaults (pip install vqf), 9-axis and 6-axis;
- imufusion 1.3.3 (x-io Fusion, pip install imufusion) with its gyro offset
  estimator, two gains;
- Madgwick from the ahrs package 0.4 (pip install ahrs), beta 0.12 (the
  README's figure tuned on the benchmark).

The outside filters' frame conventions are not tuned per trial: each one's
fixed conversion to body-to-earth ENU quaternions is picked once, from a
synthetic check with known attitudes (``_convention``), and must reproduce
those attitudes to 0.5 deg. Missing packages are reported and skipped.
Means are reported over the first seven recordings (the ones the robust
defaults were first chosen on), the eight added later, and all fifteen.
When the Cortex-M3 harness (bench/cortex_m3) and the cross compiler are
there, the per-update instruction counts of both modes are measured too.

    .venv/bin/python bench/accuracy.py [--data DIR] [--out bench/results/accuracy.md]
        [--no-madgwick] [--no-m3] [--no-sim] [--require-peers]
"""
import argparse
import math
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

from broad import broad_dir, broad_errors, error_angles, load_broad  # noqa: E402
from pyfusion import _fusion, _fusion_fx, sim  # noqa: E402

G = 9.80665


# ---- filters: each takes (gyr rad/s, acc m/s^2, mag uT, rate) float64 and
# returns (N, 4) quaternions in the filter's own convention -----------------

def run_pyfusion(gyr, acc, mag, rate, mode, nine_axis=True, mod=_fusion, **tuning):
    """mod: pyfusion._fusion (float) or pyfusion._fusion_fx (PF_FIXED=1);
    tuning: robust-mode parameters (the defaults without)."""
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
    dt = 1.0 / rate
    alpha = dt / 7.0 if mode == _fusion.MODE_PAPER else 0.01
    core = mod.FusionCore(dt, alpha, float("nan"), mode=mode, **tuning)
    n = len(gyr)
    q = np.zeros((n, 4), np.float32)
    st = np.zeros(n, np.int8)
    core.update_batch(f32(gyr), f32(acc), f32(mag), np.full(n, 1 if nine_axis else 0, np.uint8),
                      q, st)
    return q.astype(np.float64)


def run_vqf(gyr, acc, mag, rate):
    import vqf
    v = vqf.VQF(1.0 / rate)
    c = np.ascontiguousarray
    return v.updateBatch(c(gyr), c(acc), c(mag))["quat9D"]


def run_vqf6(gyr, acc, mag, rate):
    import vqf
    v = vqf.VQF(1.0 / rate)
    c = np.ascontiguousarray
    return v.updateBatch(c(gyr), c(acc))["quat6D"]


def run_imufusion(gyr, acc, mag, rate, gain=0.5, rejection=10.0, bias=True):
    """x-io Fusion's AHRS, with its gyro offset (bias) estimator at rest as
    in its examples when bias is True."""
    import imufusion
    ahrs = imufusion.Ahrs()
    off = imufusion.Bias()
    bs = imufusion.BiasSettings()
    bs.sample_rate = float(rate)
    off.set_settings(bs)
    s = imufusion.AhrsSettings()
    s.convention = imufusion.CONVENTION_ENU
    s.sample_rate = float(rate)
    s.gain = gain
    s.gyroscope_range = 2000.0
    s.acceleration_rejection = rejection
    s.magnetic_rejection = rejection
    s.rejection_timeout = int(5 * rate)
    ahrs.set_settings(s)
    gd = np.degrees(gyr)
    ag = acc / G
    q = np.zeros((len(gyr), 4))
    for i in range(len(gyr)):
        gi = off.update(gd[i]) if bias else gd[i]
        ahrs.update(gi, ag[i], mag[i])
        q[i] = ahrs.get_quaternion()
    return q


def run_madgwick(gyr, acc, mag, rate, gain=0.12):
    from ahrs.filters import Madgwick
    return Madgwick(gyr=gyr, acc=acc, mag=mag, frequency=rate, gain=gain).Q


# ---- conventions -----------------------------------------------------------

def _qmul(a, b):
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2],
                    axis=1)


def _conj(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


# Earth-frame changes: ENU from ENU, from NED (x<->y, z flipped), from NWU.
_S = math.sqrt(0.5)
_EARTH = {
    "enu": np.array([1.0, 0.0, 0.0, 0.0]),
    "ned": np.array([0.0, _S, _S, 0.0]),   # 180 deg about (x + y) / sqrt 2
    "nwu": np.array([_S, 0.0, 0.0, _S]),   # 90 deg about z
}


def _candidates(q):
    n = len(q)
    for ename, e in _EARTH.items():
        for inv in (False, True):
            qq = _conj(q) if inv else q
            yield (ename, inv), _qmul(np.tile(e, (n, 1)), qq)
            yield (ename + "^-1", inv), _qmul(np.tile(_conj(e), (n, 1)), qq)


def _synthetic(rate=100.0, seconds=6.0, n_att=6, seed=0):
    """Static poses (each held `seconds`), sensors in the project's
    conventions: body-to-earth ENU q, acc = R^T [0 0 g], mag = R^T h."""
    rng = np.random.default_rng(seed)
    h = 50.0 * np.array([0.0, math.cos(math.radians(60)), -math.sin(math.radians(60))])
    qs = rng.normal(size=(n_att, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    m = int(seconds * rate)
    out = []
    for q in qs:
        qq = np.tile(q, (m, 1))
        r = lambda v: _qmul(_qmul(_conj(qq), np.column_stack([np.zeros(m), np.tile(v, (m, 1))])),  # noqa: E731,E501
                            qq)[:, 1:]
        out.append((qq, np.zeros((m, 3)), r(np.array([0.0, 0.0, G])), r(h)))
    return out, rate


def _convention(fn, nine_axis=True):
    """The fixed conversion that makes fn's output body-to-earth ENU, found
    on synthetic poses; raises when none reproduces them within 0.5 deg
    (total error, or inclination error for 6-axis output)."""
    poses, rate = _synthetic()
    best = None
    for qt, g, a, m in poses:
        q = fn(g, a, m, rate)
        k = len(q) - 1  # settled
        for key, cand in _candidates(q[k:k + 1]):
            err = float(np.degrees(error_angles(cand, qt[k:k + 1])[0, 0 if nine_axis else 2]))
            best = best or {}
            best[key] = max(best.get(key, 0.0), err)
    # The first candidate within 1e-3 deg of the best: the identity when it
    # fits (6-axis output fits any rotation about z equally).
    low = min(best.values())
    key = next(k for k in best if best[k] <= low + 1e-3)
    if best[key] > 0.5:
        raise RuntimeError("no frame convention reproduces the synthetic attitudes (%.2f deg)"
                           % best[key])
    ename, inv = key
    e = _EARTH[ename.rstrip("^-1")]
    e = _conj(e) if ename.endswith("^-1") else e

    def convert(q):
        qq = _conj(q) if inv else q
        return _qmul(np.tile(e, (len(q), 1)), qq)
    return convert, key, best[key]


# ---- Cortex-M3 instruction counts ------------------------------------------

def m3_counts(n=160):
    """Median / max instructions of one 9-axis pf_fusion_update per mode, or
    None when the harness or the toolchain is missing."""
    fw = os.path.join(HERE, "cortex_m3")
    if not os.path.exists(os.path.join(fw, "m3run.py")):
        return None
    try:
        subprocess.run(["make", "-s", "-C", fw], check=True, capture_output=True)
        sys.path.insert(0, fw)
        import struct

        import m3bench
        import m3run
        import traces
    except Exception as exc:  # noqa: BLE001 - report and go on
        print("Cortex-M3 counts skipped: %s" % exc)
        return None
    m = m3run.M3(m3bench.elf_path("O2"))
    gyr, acc, mag, _, rate = traces.trace(n + 1)
    out = {}
    # The default image is the float build; the fixed-point entry points are
    # linked in it too and called directly (as a PF_FIXED=1 build dispatches).
    for name, mode, shim, target in (
            ("paper", _fusion.MODE_PAPER, "bench_update", "pf_fusion_update"),
            ("robust", _fusion.MODE_ROBUST, "bench_update", "pf_fusion_update"),
            ("paper, fixed point (PF_FIXED)", _fusion.MODE_PAPER, "bench_fx_update",
             "pf_paper_fx_update"),
            ("robust, fixed point (PF_FIXED)", _fusion.MODE_ROBUST, "bench_robust_fx_update",
             "pf_robust_fx_update")):
        if not (m.has(shim) and m.has(target)):
            continue
        # pf_fusion_params_t in header order: dt_s, mode, the paper's
        # params (alpha, inclination), the robust mode's (its defaults)
        pb = struct.pack("<fI", 1.0 / rate, mode) + struct.pack("<ff", 0.01, float("nan"))
        pb += b"".join(struct.pack("<f", v) for v in _fusion.DEFAULT_PARAMS["robust"].values())
        m.reset_ram()
        f = m.alloc(1024)
        assert m.call("pf_fusion_init", f, m.alloc(128, pb), paint=False).ret == 0
        inb, outb = m.alloc(64), m.alloc(64)
        c = []
        for i in range(n + 1):
            m.write(inb, np.concatenate([gyr[i], acc[i], mag[i]]), np.float32)
            r = m.call(shim, f, inb, outb, count="block", target=target)
            if i:
                c.append(r.instr)
        out[name] = (int(np.median(c)), int(np.mean(c)), int(np.max(c)))
    return out


# ---- simulated scenarios ---------------------------------------------------

def sim_scenarios():
    """Known-truth scenarios (pyfusion.sim trajectories, sim.ideal_sensors
    plus white noise, the scenarios of tests/test_robust.py): peak and final
    errors of the paper mode (alpha = dt / 3 s, the robust mode's
    inclination time constant) and of the robust mode (defaults, but for
    sensor_delay_s = 0: these ideal samples are the trajectory's mean rates
    without a delay, the model that setting is for)."""
    fs, q0 = 200.0, sim.quat_from_euler_deg(10.0, -20.0, 30.0)
    dt = 1.0 / fs
    noise = dict(gyr_noise=0.002, acc_noise=0.02, mag_noise=0.2)  # rad/s, m/s^2, uT per sample

    def magnet(traj, t_mid):
        return dict(mag_extra_earth=sim.magnet_pass(traj, 40.0, t_mid, 1.5))

    def run(g, a, m, mode, alpha):
        if mode == "paper":
            core = _fusion.FusionCore(dt, alpha, float("nan"), mode=_fusion.MODE_PAPER)
        else:
            core = _fusion.FusionCore(dt, alpha, float("nan"), mode=_fusion.MODE_ROBUST,
                                      sensor_delay_s=0.0)
        n = len(g)
        q = np.zeros((n, 4), np.float32)
        st = np.zeros(n, np.int8)
        core.update_batch(g, a, m, np.ones(n, np.uint8), q, st)
        return q.astype(np.float64)

    st = sim.static(30.0, fs, q0)
    ro = sim.rotation(40.0, fs, peak_rate_dps=60.0, q_start=q0)
    cases = [
        ("magnet passing (40 uT), at rest", st, magnet(st, 15.0)),
        ("magnet passing (40 uT), turning 60 deg/s", ro, magnet(ro, 20.0)),
        ("5 g back-and-forth translation, 1 Hz", sim.translation(20.0, fs, 5.0, 1.0, q_start=q0), {}),
        ("5 g pushes, each stopped again", sim.push_stop(fs, q0), {}),
        ("5 g pulses (50 ms, every 1 s, same direction)",
         sim.accel_pulses(20.0, fs, 5.0, 0.05, 1.0, q_start=q0), {}),
        ("5 g vibration, 37 Hz (after 2 s at rest)",
         sim.concat(sim.static(2.0, fs, q0), sim.vibration(20.0, fs, 5.0, 37.0, q_start=q0)), {}),
        ("5 g sustained 4 s, horizontal", sim.sustained_accel(20.0, fs, 5.0, q_start=q0), {}),
        ("5 g sustained 4 s, along gravity",
         sim.sustained_accel(20.0, fs, 5.0, direction=(0.0, 0.0, 1.0), q_start=q0), {}),
        ("gyro bias (0.5, -0.8, 1.2) deg/s, turning 40 deg/s, 200 s",
         sim.rotation(200.0, fs, peak_rate_dps=40.0, q_start=q0),
         dict(gyr_bias=np.radians([0.5, -0.8, 1.2]))),
    ]
    out = []
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
    for name, traj, extra in cases:
        g, a, m = (f32(v) for v in sim.ideal_sensors(traj, **noise, **extra))
        row = [name]
        for mode, alpha in (("paper", dt / 3.0), ("robust", 0.01)):
            q = run(g, a, m, mode, alpha)
            e = np.degrees(error_angles(q, traj.quat))
            row.append((e[:, 2].max(), e[-1, 2], e[:, 0].max(), e[-1, 0]))
        out.append(row)
        print("%-58s paper incl max %6.2f  robust incl max %6.2f total max %6.2f"
              % (name, row[1][0], row[2][0], row[2][2]))
    return out


# ---- main ------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=str(broad_dir()))
    ap.add_argument("--out", default=os.path.join(HERE, "results", "accuracy.md"))
    ap.add_argument("--no-madgwick", action="store_true", help="skip ahrs' Madgwick (slow)")
    ap.add_argument("--no-m3", action="store_true", help="skip the Cortex-M3 counts")
    ap.add_argument("--no-sim", action="store_true", help="skip the simulated scenarios")
    ap.add_argument("--require-peers", action="store_true",
                    help="fail instead of skipping a peer filter whose package is missing "
                         "(make bench installs them)")
    args = ap.parse_args(argv)

    trials = list(load_broad(args.data))
    if not trials:
        sys.exit("no BROAD trials in %s" % args.data)

    filters = [
        ("pyfusion paper (alpha = dt/7s)",
         lambda g, a, m, r: run_pyfusion(g, a, m, r, _fusion.MODE_PAPER), True),
        ("pyfusion robust (defaults)",
         lambda g, a, m, r: run_pyfusion(g, a, m, r, _fusion.MODE_ROBUST), True),
        ("pyfusion robust, 6-axis",
         lambda g, a, m, r: run_pyfusion(g, a, m, r, _fusion.MODE_ROBUST, False), False),
        ("pyfusion robust, mean-rate gyro model (sensor_delay_s = 0)",
         lambda g, a, m, r: run_pyfusion(g, a, m, r, _fusion.MODE_ROBUST, sensor_delay_s=0.0),
         True),
        ("pyfusion robust, 6-axis, mean-rate gyro model (sensor_delay_s = 0)",
         lambda g, a, m, r: run_pyfusion(g, a, m, r, _fusion.MODE_ROBUST, False,
                                         sensor_delay_s=0.0), False),
        ("pyfusion paper, fixed point (PF_FIXED)",
         lambda g, a, m, r: run_pyfusion(g, a, m, r, _fusion.MODE_PAPER, mod=_fusion_fx), True),
        ("pyfusion robust, fixed point (PF_FIXED)",
         lambda g, a, m, r: run_pyfusion(g, a, m, r, _fusion.MODE_ROBUST, mod=_fusion_fx), True),
        ("pyfusion robust, 6-axis, fixed point (PF_FIXED)",
         lambda g, a, m, r: run_pyfusion(g, a, m, r, _fusion.MODE_ROBUST, False, mod=_fusion_fx),
         False),
        ("VQF 2.1.2 (defaults)", run_vqf, True),
        ("VQF 2.1.2 (defaults), 6-axis", run_vqf6, False),
        ("imufusion (gain 0.5, rejection 10, gyro offset)", run_imufusion, True),
        ("imufusion (gain 0.2, rejection 10, gyro offset)",
         lambda g, a, m, r: run_imufusion(g, a, m, r, 0.2, 10.0), True),
    ]
    if not args.no_madgwick:
        filters.append(("Madgwick, ahrs (beta 0.12)", run_madgwick, True))

    rows = []
    notes = []
    for name, fn, nine in filters:
        try:
            convert, key, cerr = _convention(fn, nine)
        except ImportError as exc:
            if args.require_peers:
                sys.exit("%s: %s (pip install vqf imufusion ahrs)" % (name, exc))
            notes.append("%s: skipped (%s)" % (name, exc))
            print(notes[-1])
            continue
        t0 = time.time()
        per = []
        for tname, d in trials:
            q = convert(fn(d["gyr"], d["acc"], d["mag"], float(d["rate"])))
            per.append(broad_errors(q, d["quat"], d["movement"]))
        mean = {k: float(np.mean([e[k] for e in per])) for k in per[0]}
        rows.append((name, nine, per, mean))
        names = [t[0] for t in trials]
        sets = "  ".join("%s %s" % (label, "%.3f/%.3f/%.3f" % tuple(
            m[k] for k in ("total", "heading", "inclination")) if m else "-")
            for label, m in (("first7", set_means(names, per, FIRST_SEVEN)),
                             ("added8", set_means(names, per, ADDED_EIGHT)),
                             ("all", mean)))
        print("%-48s %s  (%s, %.1f s)" % (name, sets, "%s%s" % (key[0], " inv" if key[1] else ""),
                                          time.time() - t0))
        if cerr > 0.05:
            notes.append("%s: convention check residual %.2f deg" % (name, cerr))

    counts = None if args.no_m3 else m3_counts()
    sims = None if args.no_sim else sim_scenarios()
    write_md(args.out, trials, rows, counts, notes, sims)
    print("written", args.out)


# The recordings the robust defaults were first chosen on, and the ones
# added later (the data README names both): reported apart, so that a
# change fitted to the first seven shows on the eight it was not chosen on.
FIRST_SEVEN = ("02", "07", "11", "16", "25", "31", "33")
ADDED_EIGHT = ("01", "04", "08", "15", "21", "26", "29", "35")
SETS = (("the first seven (%s)" % ", ".join(FIRST_SEVEN), FIRST_SEVEN),
        ("the added eight (%s)" % ", ".join(ADDED_EIGHT), ADDED_EIGHT),
        ("all fifteen", FIRST_SEVEN + ADDED_EIGHT))


def set_means(names, per, ids):
    """Mean of each measure over the trials whose two-digit id is in ids
    (None when the directory holds none of them)."""
    sel = [e for n, e in zip(names, per) if n[:2] in ids]
    if not sel:
        return None
    return {k: float(np.mean([e[k] for e in sel])) for k in sel[0]}


def write_md(path, trials, rows, counts, notes, sims=None):
    names = [t[0] for t in trials]
    lines = ["# Accuracy on the BROAD development recordings", "",
             "Written by `bench/accuracy.py` (`make bench`). %d trials "
             "of BROAD (Laidig et al., Data 6(7):72, 2021, CC BY 4.0) in "
             "`$PF_BROAD_DIR` (default `../shared/data/broad_dev`), scored by "
             "`bench/broad.py`'s `broad_errors`: RMSE in "
             "degrees over the movement phases, NaN reference rows skipped, mean over the trials. "
             "6-axis output is judged on inclination only. Every filter runs with the same "
             "settings on every trial." % len(names)]
    for title, ids in SETS:
        lines += ["", "## Mean over %s" % title, "",
                  "| filter | total | heading | inclination |", "|---|---|---|---|"]
        for name, nine, per, _ in rows:
            mean = set_means(names, per, ids)
            if mean is None:
                continue
            if nine:
                lines.append("| %s | %.3f | %.3f | %.3f |" % (name, mean["total"],
                                                            mean["heading"], mean["inclination"]))
            else:
                lines.append("| %s | - | - | %.3f |" % (name, mean["inclination"]))
    for metric in ("total", "heading", "inclination"):
        lines += ["", "## Per trial: %s" % metric, "",
                  "| filter | " + " | ".join(n[:2] for n in names) + " |",
                  "|---|" + "---|" * len(names)]
        for name, nine, per, mean in rows:
            if not nine and metric != "inclination":
                continue
            lines.append("| %s | " % name + " | ".join("%.2f" % e[metric] for e in per) + " |")
    lines += ["", "Trials: " + ", ".join(names) + "."]
    if counts:
        lines += ["", "## Cortex-M3 instructions per 9-axis update (emulated, -O2)", "",
                  "bench/cortex_m3 image under Unicorn, `pf_fusion_update` over 160 samples of the "
                  "benchmark trace (BROAD trial 07, bench/cortex_m3/traces.py).", "",
                  "| mode | median | mean | max |", "|---|---|---|---|"]
        for k, (med, mean, mx) in counts.items():
            lines.append("| %s | %d | %d | %d |" % (k, med, mean, mx))
        lines += ["", "VQF in single precision: 60,747 (same toolchain and emulator). The robust "
                  "mode's maximum is "
                  "the supervisor's tick (every 8th sample)."]
    if sims:
        lines += ["", "## Simulated scenarios (known truth)", "",
                  "200 Hz, `pyfusion.sim` trajectories, ideal sensors plus white noise (gyro "
                  "0.002 rad/s, acc 0.02 m/s^2, mag 0.2 uT per sample), the scenarios of "
                  "`tests/test_robust.py`. Errors in degrees: peak / final. Paper mode with "
                  "alpha = dt / 3 s; robust mode with `sensor_delay_s = 0`, the model for these "
                  "samples (the trajectory's rates, no delay).", "",
                  "| scenario | paper incl. | robust incl. | robust total |", "|---|---|---|---|"]
        for name, p, r in sims:
            lines.append("| %s | %.2f / %.2f | %.2f / %.2f | %.2f / %.2f |"
                         % (name, p[0], p[1], r[0], r[1], r[2], r[3]))
        lines += ["", "Same-direction pulses and sustained horizontal 5 g give the body an "
                  "unbounded velocity (31 and 200 m/s): an earth-frame low-pass, linear in the "
                  "acceleration as bounded-velocity motion needs (holding or normalising "
                  "strong samples instead cost 3 to 12 deg on the fast-translation recording, "
                  "clipping them at 2 g 0.11 deg of mean inclination), "
                  "reads their mean as tilt; the paper's per-sample blend saturates instead."]
    if notes:
        lines += ["", "Notes:", ""] + ["- " + n for n in notes]
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
