"""The property tests of tests/test_hypothesis_api.py for the fixed-point
build and for threads.

- FusionFixed (PF_FIXED=1, what a Cortex-M0/M3 runs) takes the same inputs
  as Fusion: whatever array is passed, a clear TypeError / ValueError or a
  documented result (shapes, dtypes, statuses, a finite unit attitude);
  and on the same rows both builds give the same statuses (pyfusion.fixed:
  "the float build's statuses for every input"), in both modes.
- Threads: the batch loops run without the GIL; filters in several threads
  at once (both builds, both modes) give bit for bit what the same calls
  give one after another, so nothing in the C module is shared between
  filters.
Example counts as in test_hypothesis_api.py (PF_HYPOTHESIS_EXAMPLES).
"""
import threading

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import pyfusion
from pyfusion import FusionFixed, Status
from test_hypothesis_api import FLOATS, SETTINGS, STATUS, arrays, call, n_rows, rows_like, \
    unit_finite_rows

BUILDS = {"float": pyfusion.Fusion, "fixed": FusionFixed}


def make(build, robust):
    cls = BUILDS[build]
    return cls(0.005, mode="robust") if robust else cls(0.005, 0.02)


@SETTINGS
@given(gyr=rows_like(3), acc=rows_like(3), mag=st.one_of(st.none(), rows_like(3)),
       mag_new=st.one_of(st.none(), arrays()), robust=st.booleans())
def test_update_batch_fixed(gyr, acc, mag, mag_new, robust):
    f = make("fixed", robust)
    ok, res = call(f.update_batch, gyr, acc, mag, mag_new=mag_new)
    g = make("float", robust)
    ok_g, res_g = call(g.update_batch, gyr, acc, mag, mag_new=mag_new)
    assert ok == ok_g  # the same validation
    if ok:
        q, status = res
        n = n_rows(gyr)
        assert q.shape == (n, 4) and q.dtype == np.float64
        assert status.shape == (n,) and status.dtype == np.int8
        assert set(status.tolist()) <= STATUS
        assert unit_finite_rows(q)
        assert np.array_equal(status, res_g[1])
    assert f.update([0.0, 0.0, 0.0], [0.0, 0.0, 9.8], [0.0, 20.0, -30.0]) in Status
    assert unit_finite_rows(f.quat.reshape(1, 4))


def _rows(draw, n, scale):
    vals = draw(st.lists(st.one_of(FLOATS, st.floats(-scale, scale)), min_size=3 * n,
                         max_size=3 * n))
    with np.errstate(over="ignore", invalid="ignore"):
        return np.array(vals, np.float64).reshape(n, 3).astype(np.float32)


@st.composite
def plausible_or_not(draw):
    """Rows around a resting sensor with some values replaced by edge
    values (NaN, Inf, huge, subnormal, zero)."""
    n = draw(st.integers(1, 60))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    g = rng.normal(0, 0.3, (n, 3))
    a = rng.normal(0, 0.5, (n, 3)) + [0.0, 0.0, 9.8]
    m = rng.normal(0, 2.0, (n, 3)) + [0.0, 25.0, -40.0]
    for arr in (g, a, m):
        k = draw(st.integers(0, n))
        idx = rng.integers(0, n, k)
        arr[idx, rng.integers(0, 3, k)] = [draw(FLOATS) for _ in range(k)]
    with np.errstate(over="ignore", invalid="ignore"):
        return tuple(x.astype(np.float32) for x in (g, a, m))


@SETTINGS
@given(rows=plausible_or_not(), robust=st.booleans(), six=st.booleans())
def test_builds_give_the_same_statuses(rows, robust, six):
    g, a, m = rows
    res = {}
    for build in BUILDS:
        f = make(build, robust)
        res[build] = f.update_batch(g, a, None if six else m)
    assert np.array_equal(res["float"][1], res["fixed"][1])
    assert unit_finite_rows(res["fixed"][0])


@SETTINGS
@given(rows=plausible_or_not(), threads=st.integers(2, 6))
def test_filters_in_threads_match_one_after_another(rows, threads):
    g, a, m = rows
    reps = 50  # long enough batches that the threads overlap inside the C loop
    g, a, m = (np.ascontiguousarray(np.tile(x, (reps, 1))) for x in (g, a, m))
    kinds = [(b, r) for b in BUILDS for r in (False, True)]
    jobs = [kinds[k % len(kinds)] for k in range(threads)]
    alone = {kind: make(*kind).update_batch(g, a, m) for kind in set(jobs)}
    out = [None] * threads
    barrier = threading.Barrier(threads)

    def work(k):
        f = make(*jobs[k])
        barrier.wait()
        out[k] = f.update_batch(g, a, m)

    ts = [threading.Thread(target=work, args=(k,)) for k in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    for k, kind in enumerate(jobs):
        q, s = out[k]
        assert np.array_equal(s, alone[kind][1])
        assert np.array_equal(q.view(np.uint64), alone[kind][0].view(np.uint64))
