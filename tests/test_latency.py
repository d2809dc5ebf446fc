"""bench/latency.py: the gyro-to-truth lag estimate and the output
prediction it scores, checked on a motion whose timing is known."""
import importlib.util
import math
import os

import numpy as np
import pytest

from pyfusion import sim

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _latency():
    spec = importlib.util.spec_from_file_location("pf_bench_latency",
                                                  os.path.join(ROOT, "bench", "latency.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


RATE = 285.714


def _rate(t):
    """A smooth body rate, rad/s, (N, 3): three sines of 0.7 to 1.9 Hz."""
    t = np.asarray(t, dtype=np.float64)[:, None]
    amp = np.array([4.0, 3.0, 5.0])
    f = np.array([0.7, 1.3, 1.9])
    ph = np.array([0.0, 1.0, 2.0])
    return amp * np.sin(2.0 * math.pi * f * t + ph)


def _truth(n, over=32):
    """Body-to-earth quaternions at k / RATE, integrated at over times the
    rate with the midpoint rate (exact to far below the test's margins)."""
    h = 1.0 / (RATE * over)
    tm = (np.arange(n * over) + 0.5) * h
    inc = sim.quat_exp(_rate(tm) * h)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    out = np.empty((n, 4))
    for k in range(n):
        for j in range(over):
            q = sim.quat_mul(q, inc[k * over + j])
        q = q / np.linalg.norm(q)
        out[k] = q
    return out


@pytest.fixture(scope="module")
def truth():
    return _truth(2000)


@pytest.mark.parametrize("lag_ms", [0.0, 1.3, 4.2, -2.0])
def test_gyro_lag_is_recovered(truth, lag_ms):
    lat = _latency()
    t = np.arange(len(truth)) / RATE
    # the truth's rate at k / RATE is the rate after the first sample's
    # interval: the gyro reads it lag later
    gyr = _rate(t + 1.0 / RATE - lag_ms * 1e-3)
    est = lat.gyro_lag_s(gyr, truth, RATE) * 1e3
    assert est == pytest.approx(lag_ms, abs=0.15)


def test_prediction_is_the_attitude_tau_later():
    lat = _latency()
    w = np.array([[2.0, -1.0, 3.0]])
    q0 = sim.quat_exp(np.array([0.3, 0.2, -0.1]))[None, :]
    tau = 3e-3
    got = lat.predict(q0, w, tau)[0]
    want = sim.quat_mul(q0[0], sim.quat_exp(w[0] * tau))
    # first order in |w| tau / 2 (0.0056 rad): the angle's error is below 1e-7 rad
    assert np.linalg.norm(got - want) < 1e-6
    assert np.linalg.norm(lat.predict(q0, w, 0.0)[0] - q0[0]) == 0.0


def test_committed_lags_are_the_recordings():
    """bench/results/latency.md's lag column (quoted in the README) is what
    the estimate gives on the recordings."""
    import re

    from conftest import broad, need
    lat = _latency()
    path = os.path.join(ROOT, "bench", "results", "latency.md")
    rows = dict(re.findall(r"^\| (\d\d) \| (-?\d+\.\d\d) \|$", open(path).read(), re.M))
    assert len(rows) == 15
    bdir = broad().broad_dir()
    need("the BROAD recordings (%s)" % bdir, bdir.exists())
    seen = 0
    for trial, d in broad().load_broad(bdir):
        lag = lat.gyro_lag_s(d["gyr"], d["quat"], float(d["rate"])) * 1e3
        assert "%.2f" % lag == rows[trial[:2]]
        seen += 1
    assert seen == 15
