"""Host speed: ns per sample of pyfusion's batch and per-sample paths next to
VQF (C++ updateBatch), imufusion (per-sample loop from Python) and the ahrs
package's Madgwick (pure Python), on the same generated 9-axis data, in one
process. A benchmark, not a test: it prints figures and asserts nothing.

    .venv/bin/python bench/host_speed.py [--n 200000] [--out bench/results/host_speed.md]
"""
import argparse
import os
import platform
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import pyfusion  # noqa: E402
from pyfusion import sim  # noqa: E402


def best_of(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def two_threads(gyr, acc, mag, dt, reps=4, repeat=5):
    """Two update_batch calls (reps x the data each): on two filters one
    after the other, on two filters in two threads, and on one filter from
    two threads (its lock makes them take turns). Best wall times, and for
    the two threads at once the CPU time each thread got and how long they
    ran at the same time: with the GIL released both run at once; whether
    that halves the wall time depends on two cores being free."""
    import threading

    g, a, m = (np.ascontiguousarray(np.tile(x, (reps, 1))) for x in (gyr, acc, mag))
    spans = {}

    def work(f, k):
        t0, c0 = time.perf_counter(), time.thread_time()
        f.update_batch(g, a, m)
        spans[k] = (t0, time.perf_counter(), time.thread_time() - c0)

    def run(filters):
        th = [threading.Thread(target=work, args=(f, k)) for k, f in enumerate(filters)]
        for t in th:
            t.start()
        for t in th:
            t.join()

    def seq():
        for f in (pyfusion.Fusion(dt), pyfusion.Fusion(dt)):
            f.update_batch(g, a, m)

    best = {"seq": best_of(seq, repeat)}
    t_par, info = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        run([pyfusion.Fusion(dt), pyfusion.Fusion(dt)])
        t = time.perf_counter() - t0
        if t < t_par:
            (a0, a1, ca), (b0, b1, cb) = spans[0], spans[1]
            t_par, info = t, (max(0.0, min(a1, b1) - max(a0, b0)), ca, cb, a1 - a0, b1 - b0)
    best["par"] = t_par
    best["par_info"] = info

    def one():
        f = pyfusion.Fusion(dt)
        run([f, f])
    best["one"] = best_of(one, repeat)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200000, help="samples for the fast paths")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "host_speed.md"))
    args = ap.parse_args(argv)

    dt = 0.005
    traj = sim.random_rotation(args.n, 1.0 / dt, 1.5, seed=3)
    gyr, acc, mag = sim.ideal_sensors(traj, gyr_noise=0.01, acc_noise=0.05, mag_noise=0.5, seed=3)
    rows = []  # (name, ns/sample, n)

    t = best_of(lambda: pyfusion.Fusion(dt, 0.01, mode="paper").update_batch(gyr, acc, mag), 5)
    rows.append(("pyfusion paper mode update_batch (C loop, GIL released)", t / args.n * 1e9, args.n))
    t = best_of(lambda: pyfusion.Fusion(dt).update_batch(gyr, acc, mag), 5)
    rows.append(("pyfusion robust mode (default) update_batch", t / args.n * 1e9, args.n))

    g32, a32, m32 = (x.astype(np.float32) for x in (gyr, acc, mag))
    import pyfusion._fusion as _f
    q = np.empty((args.n, 4), np.float32)
    st = np.empty(args.n, np.int8)
    use = np.ones(args.n, np.uint8)

    def core_batch():
        c = _f.FusionCore(dt, 0.01, float("nan"), mode=_f.MODE_PAPER)
        c.update_batch(g32, a32, m32, use, q, st)
    t = best_of(core_batch, 5)
    rows.append(("pyfusion paper mode, C loop only (float32 in, no conversion)", t / args.n * 1e9, args.n))

    m_loop = min(args.n, 20000)
    # (rows[0] is the paper batch, rows[1] the robust batch: the ratios below use them)

    def per_sample():
        ff = pyfusion.Fusion(dt, 0.01, mode="paper")
        for i in range(m_loop):
            ff.update(gyr[i], acc[i], mag[i])
    t = best_of(per_sample, 3)
    rows.append(("pyfusion paper mode Fusion.update per-sample loop", t / m_loop * 1e9, m_loop))

    peers = {}
    try:
        from vqf import VQF

        def vqf_batch():
            VQF(dt).updateBatch(gyr, acc, mag)
        t = best_of(vqf_batch, 5)
        rows.append(("VQF(Ts).updateBatch (C++ batch)", t / args.n * 1e9, args.n))
        peers["vqf"] = t / args.n * 1e9
    except ImportError:
        print("vqf not installed (pip install vqf)")
    try:
        import imufusion

        def imuf():
            ahrs_ = imufusion.Ahrs()
            ahrs_.set_sample_period(dt)  # imufusion 1.3: the period is a setting
            gd, ag = gyr * 57.29577951308232, acc / 9.80665
            for i in range(m_loop):
                ahrs_.update(gd[i], ag[i], mag[i])
        t = best_of(imuf, 3)
        rows.append(("imufusion Ahrs.update per-sample loop", t / m_loop * 1e9, m_loop))
    except ImportError:
        print("imufusion not installed (pip install imufusion)")
    try:
        from ahrs.filters import Madgwick
        k = 2000

        def madg():
            Madgwick(gyr=gyr[:k], acc=acc[:k], mag=mag[:k], frequency=1 / dt)
        t = best_of(madg, 2)
        rows.append(("ahrs Madgwick (pure Python, batch constructor)", t / k * 1e9, k))
    except ImportError:
        print("ahrs not installed (pip install ahrs)")

    load0 = os.getloadavg()
    threads = two_threads(gyr, acc, mag, dt)
    load1 = os.getloadavg()

    base = rows[0][1]
    lines = [
        "# Host speed, ns per 9-axis sample",
        "",
        f"Machine: {platform.machine()}, {platform.python_implementation()} {platform.python_version()}, "
        f"numpy {np.__version__}; one process, same generated data, best of repeated runs. "
        "Wall-clock figures: they vary with the machine and its load.",
        "",
        "| path | ns/sample | samples | x pyfusion batch |",
        "|---|---:|---:|---:|",
    ]
    for name, ns, n in rows:
        lines.append(f"| {name} | {ns:,.1f} | {n:,} | {ns / base:,.2f} |")
    if "vqf" in peers:
        lines += ["", f"VQF batch / pyfusion paper batch = {peers['vqf'] / base:.1f}x, "
                  f"/ robust batch = {peers['vqf'] / rows[1][1]:.1f}x (target: at least 5x)."]
    seq, par, one = threads["seq"], threads["par"], threads["one"]
    overlap, ca, cb, wa, wb = threads["par_info"]
    lines += ["", "Threads: two robust filters over the same data (each its own object, the batch "
              "loop without the GIL), best of 5.", "",
              "| two filters | ms | speed-up |", "|---|---:|---:|",
              f"| one after the other, one thread | {1e3 * seq:.1f} | 1.00 |",
              f"| in two threads at once | {1e3 * par:.1f} | {seq / par:.2f} |",
              f"| one filter, two threads at once (serialised by its lock) | {1e3 * one:.1f} | "
              f"{seq / one:.2f} |", "",
              f"In the two-thread run the threads ran at the same time for {1e3 * overlap:.0f} ms of "
              f"their {1e3 * wa:.0f} and {1e3 * wb:.0f} ms, with {1e3 * ca:.0f} and {1e3 * cb:.0f} ms "
              f"of CPU each ({os.cpu_count()} cores, shared with whatever else runs: a thread's CPU "
              "time well below its wall time means the cores were busy elsewhere, not a lock). "
              f"The 1-minute load average was {load0[0]:.2f} before the thread runs and "
              f"{load1[0]:.2f} after them (these runs included).",
              ]
    text = "\n".join(lines) + "\n"
    print(text)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as fh:
        fh.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
