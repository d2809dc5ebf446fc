"""libFuzzer + AddressSanitizer + UndefinedBehaviorSanitizer over the C API.

The harness (tests/fuzz/fuzz_pf.c) turns bytes into configurations, SI
samples, register bursts and calibration streams, and aborts on any
sanitizer report or broken invariant (documented statuses only, finite unit
attitude, batch == per-sample, finite parameters from a successful solve,
the robust state finite and consistent with its counters within their
limits, the float and fixed steps within their tolerance of each other
from the same state, counters driven past the edges of their ranges).

Here: the committed seed corpus (tests/fuzz/corpus, edge cases and the
reproducers of fixed findings) replays clean; a canary build whose checks
always fail is caught on that corpus (so the checks do run); then a bounded
fuzzing run of PF_FUZZ_RUNS executions with a fixed seed (default 12,000, about 35 s, for each of the float and
the PF_FIXED=1 builds), finds nothing. A longer run by hand:

    tests/fuzz/build.sh && mkdir -p /tmp/fz && \\
        build/fuzz/fuzz_pf -max_total_time=3600 -max_len=4096 /tmp/fz tests/fuzz/corpus
"""
import os
import re
import subprocess

import pytest
from conftest import need

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FUZZ = os.path.join(ROOT, "tests", "fuzz")
CORPUS = os.path.join(FUZZ, "corpus")
# A fixed seed and a fixed number of executions keep the CI run's work the
# same on a fast or a slow machine (a time limit would explore more or fewer
# inputs with the machine's speed). libFuzzer is still not bit-reproducible
# run to run (coverage after 12,000 runs varied by ~0.5 % here), so a CI run
# can find what an earlier one did not: that is a real finding, to be fixed
# and added to the corpus. The time limit is only a safety cap.
# PF_FUZZ_SECONDS switches to a time-limited run for longer local fuzzing;
# PF_FUZZ_SEED=0 lets libFuzzer pick a seed.
RUNS = int(os.environ.get("PF_FUZZ_RUNS", "12000"))  # per build variant (~35 s here)
SECONDS = int(os.environ.get("PF_FUZZ_SECONDS", "0"))
SEED = int(os.environ.get("PF_FUZZ_SEED", "1"))



def build(out, extra=""):
    need("clang")
    env = dict(os.environ, EXTRA_CFLAGS=extra)
    res = subprocess.run(["bash", os.path.join(FUZZ, "build.sh"), str(out)], capture_output=True,
                         text=True, env=env)
    if res.returncode != 0 and "libclang_rt.fuzzer" in res.stderr and os.environ.get("CI") != "true":
        pytest.skip("clang's libFuzzer runtime (libclang-rt-14-dev) not installed")
    assert res.returncode == 0, res.stderr
    return str(out)


# The default float build, and PF_FIXED=1 (pf_config.h: the paper mode's
# updates and the Euler conversion in Q30 integers behind the same API).
VARIANTS = {"float": "", "fixed": "-DPF_FIXED=1"}


@pytest.fixture(scope="module", params=sorted(VARIANTS))
def fuzzer(request, tmp_path_factory):
    return build(tmp_path_factory.mktemp("fuzz") / f"fuzz_pf_{request.param}", VARIANTS[request.param])


def run(binary, *args, timeout):
    # csrc/ never allocates, so leak checking has nothing to find; LeakSanitizer
    # also aborts in containers that forbid ptrace, which CI machines may be.
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=0")
    return subprocess.run([binary, "-detect_leaks=0", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


def test_corpus_is_committed():
    names = os.listdir(CORPUS)
    assert len([n for n in names if n.startswith("seed-")]) >= 50
    # the seeds cover every target (byte 0: 250 and up the IMU calibration,
    # "imu", else its value mod 9)
    targets = set()
    for n in names:
        with open(os.path.join(CORPUS, n), "rb") as fh:
            b = fh.read(1)
        t = b[0] if b else 0
        targets.add("imu" if t >= 250 else t % 9)
    assert targets == {0, 1, 2, 3, 4, 5, 6, 7, 8, "imu"}


def test_corpus_replays_clean(fuzzer, tmp_path):
    res = run(fuzzer, "-runs=0", f"-artifact_prefix={tmp_path}/", CORPUS, timeout=300)
    assert res.returncode == 0, res.stderr[-4000:]
    m = re.search(r"INITED cov: (\d+) ft: (\d+)", res.stderr)
    assert m, res.stderr[-2000:]
    # the edge-case seeds alone reach a good part of the code (edges counted by
    # libFuzzer's 8-bit counters; the harness has about 2100)
    assert int(m.group(1)) > 700, m.group(0)


def test_canary_build_is_caught(tmp_path):
    """With PF_FUZZ_CANARY every unit-norm check fails: the corpus must crash it.
    (Built at -O0, which compiles in a third of -O1's time: the canary
    shows the harness's checks run, which does not depend on the
    optimiser.)"""
    canary = build(tmp_path / "fuzz_canary", "-DPF_FUZZ_CANARY -O0")
    res = run(canary, "-runs=0", f"-artifact_prefix={tmp_path}/", CORPUS, timeout=300)
    assert res.returncode != 0
    assert "fuzz_pf invariant failed" in res.stderr


def test_bounded_fuzzing_finds_nothing(fuzzer, tmp_path):
    scratch = tmp_path / "corpus"
    scratch.mkdir()
    limit = [f"-max_total_time={SECONDS}"] if SECONDS else [f"-runs={RUNS}", "-max_total_time=300"]
    res = run(fuzzer, *limit, f"-seed={SEED}", "-max_len=4096", "-timeout=20",
              "-rss_limit_mb=2048", "-print_final_stats=1", f"-artifact_prefix={tmp_path}/",
              str(scratch), CORPUS, timeout=(SECONDS or 300) + 300)
    crashes = [p.name for p in tmp_path.iterdir() if p.name.startswith(("crash-", "timeout-", "oom-", "leak-"))]
    assert res.returncode == 0 and not crashes, (
        f"fuzzer found {crashes} (save it to tests/fuzz/corpus/finding-*):\n" + res.stderr[-6000:])
    m = re.search(r"stat::number_of_executed_units: (\d+)", res.stderr)
    assert m and int(m.group(1)) > 0
    print(f"\nfuzz: {m.group(1)} executions; "
          + (re.findall(r"cov: \d+ ft: \d+", res.stderr) or ["?"])[-1])


# ---- soak: one hour of 1 kHz flight through the batch path ------------------

def _soak_module():
    import importlib.util
    spec = importlib.util.spec_from_file_location("pf_soak", os.path.join(ROOT, "bench", "soak.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_soak_generator_is_exact():
    """The soak's cheap generator: its gyro integrates onto its truth (the
    filter in gyro-only mode from the true start stays within float32
    rounding drift), and without disturbances the fused error is tiny."""
    import numpy as np
    import pyfusion
    soak = _soak_module()
    q, g, a, m = soak.chunk(0, 100_000, 1000.0, 1, clean=True)
    f = pyfusion.Fusion(0.001, 0.0)
    f.set_quat(soak.truth(np.array([-0.001]))[0])
    qe, _ = f.update_batch(g, a, m)
    assert soak.angle_deg(qe, q).max() < 0.02  # 100 s of float32 integration
    f = pyfusion.Fusion(0.001, 0.001, inclination_rad=soak.DIP)
    qe, _ = f.update_batch(g, a, m)
    assert soak.angle_deg(qe, q)[5000:].max() < 0.01


@pytest.mark.parametrize("mode", ["paper", "robust"])
def test_soak_one_hour(mode):
    """3.6 million samples (1 h at 1 kHz) with noise, gyro bias and 2 g
    dashes: never a non-finite attitude, |q| within 1e-5 of 1 throughout,
    only documented statuses, a bounded attitude error, and one that does
    not grow over the hour (bench/soak.py describes the flight)."""
    soak = _soak_module()
    s = soak.soak(3_600_000, mode=mode)
    assert s["samples"] == 3_600_000
    assert s["nonfinite"] == 0
    assert s["max_norm_dev"] <= 1e-5
    assert set(s["statuses"]) <= {0, -1, -2, -3, -4, -5}
    worst = s["worst_chunk_err_deg"]
    # measured (bench/soak.py, 24 h): paper 13.6 deg max (it follows the 2 g
    # dashes with its 0.5 s time constant), 2.8 rms; robust 1.1 max, 0.35 rms
    limit_max, limit_rms = {"paper": (20.0, 5.0), "robust": (5.0, 1.5)}[mode]
    assert s["max_err_deg"] < limit_max and s["rms_err_deg"] < limit_rms, s
    # bounded: the last chunks are no worse than the early ones (no drift)
    assert max(worst[-3:]) <= 1.2 * max(worst[1:4]) + 0.5
    print(f"\nsoak 1 h {mode}: max err {s['max_err_deg']:.3f} deg, rms {s['rms_err_deg']:.3f} deg, "
          f"max | |q| - 1 | {s['max_norm_dev']:.2e}")
