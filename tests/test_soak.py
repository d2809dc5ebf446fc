"""A shorter run of bench/soak.py in both builds with its fault schedule.

bench/soak.py flies a closed-form trajectory at 1 kHz through the batch
path; with faults, one every 150 s from 90 s on, in turn: accelerometer and
magnetometer dropouts, NaN bursts (gyro; every sensor), a magnetometer, gyro
and accelerometer stuck at the reading of the fault's start, the gyro pinned
at a 0.5 rad/s rail while the body turns faster, the accelerometer clipped
at 2 g through a dash. Here one whole cycle of the schedule (24 min, 1.44 M
samples) per mode and build (Fusion, FusionFixed), with bench/soak.py's
checks (soak.check): no non-finite attitude, |q| within 1e-5 of 1, only
documented statuses; during each fault (and 1 s after) the error at most the
fault-free maximum (the same flight's without faults, flown alongside)
plus how far the body turned during the fault plus 2 deg
(the paper mode's stuck magnetometer, accelerometer and gyro excepted: its
method follows them); after each fault, within its recovery time (paper
5 s, robust 90 s), back within 0.5 deg of the fault-free maximum. The 24 h
run of both builds is `bench/soak.py --hours 24`.
"""
import importlib.util
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _soak():
    spec = importlib.util.spec_from_file_location("pf_soak", os.path.join(ROOT, "bench", "soak.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


soak = _soak()
CYCLE = int((soak.FAULT_START_S + len(soak.FAULTS) * soak.FAULT_PERIOD_S) * 1000)
_RUNS = {}


def run(mode, build):
    if (mode, build) not in _RUNS:
        _RUNS[mode, build] = soak.soak(CYCLE, mode=mode, build=build, faults=True)
    return _RUNS[mode, build]


@pytest.mark.parametrize("build", ["float", "fixed"])
@pytest.mark.parametrize("mode", ["paper", "robust"])
def test_fault_schedule(mode, build):
    s = run(mode, build)
    assert s["samples"] == CYCLE
    # every fault happened, and the dropouts and bursts reached the filter
    assert set(s["faults"]) == {name for name, _ in soak.FAULTS}
    assert all(d["n"] >= 1 for d in s["faults"].values())
    st = s["statuses"]
    assert st.get(-2, 0) >= 150 and st.get(-3, 0) >= 2000 and st.get(-4, 0) >= 10000, st
    bad = soak.check(s)
    assert not bad, bad
    # the fault-free error: the clean soak's (tests/test_fuzz.py's limits)
    lim_max, lim_rms = {"paper": (20.0, 5.0), "robust": (5.0, 1.5)}[mode]
    assert s["max_err_deg"] < lim_max and s["rms_err_deg"] < lim_rms, s


@pytest.mark.parametrize("mode", ["paper", "robust"])
def test_builds_agree_through_the_faults(mode):
    """The fixed build's figures are the float build's, fault by fault, to
    0.01 deg (float rounding carried through the filter, measured 1e-3)."""
    a, b = run(mode, "float"), run(mode, "fixed")
    assert a["statuses"] == b["statuses"]
    assert abs(a["max_err_deg"] - b["max_err_deg"]) < 0.01
    assert abs(a["rms_err_deg"] - b["rms_err_deg"]) < 0.01
    for name, d in a["faults"].items():
        e = b["faults"][name]
        for k in ("max_during_deg", "max_after_deg"):
            assert abs(d[k] - e[k]) < 0.01, (name, k, d[k], e[k])


def test_check_can_fail():
    """The recovery check bites: with 5 s instead of 90 s, the robust mode
    has not recovered from the stuck gyro (a 1 s fault that leaves about
    30 deg and a wrongly learned bias, bench/soak.py's RECOVERY_S); and a
    made-up record above the bounds fails both checks."""
    saved = dict(soak.RECOVERY_S)
    try:
        soak.RECOVERY_S["robust"] = 5.0
        n = int((soak.FAULT_START_S + 5 * soak.FAULT_PERIOD_S) * 1000)
        s = soak.soak(n, mode="robust", faults=True)
    finally:
        soak.RECOVERY_S.update(saved)
    bad = soak.check(s)
    assert any("stuck gyro" in b and "after recovery" in b for b in bad), bad
    fake = dict(mode="robust", nonfinite=1, max_norm_dev=0.0, statuses={0: 1}, max_err_deg=1.0,
                fault_free_max_err_deg=1.0,
                faults={"stuck mag": dict(n=1, max_during_deg=50.0, max_during_less_turn_deg=4.0,
                                          max_after_deg=2.0)})
    bad = soak.check(fake)
    assert len(bad) == 3, bad
