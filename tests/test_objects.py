"""Filters behave as Python objects: copies and pickles carry the whole C
state (bit for bit), one filter used from several threads serialises its
calls, the mode that runs is always said, and masked arrays are refused."""
import copy
import pickle
import threading
import warnings

import numpy as np
import pytest

import pyfusion
from pyfusion import Fusion, FusionFixed, _fusion, _fusion_fx, sim

CLASSES = [Fusion, FusionFixed]
IDS = ["float", "fixed"]


def _data(n=2000, seed=0):
    """A consistent 200 Hz log (simulated rotation, true sensor readings
    with noise): gyr rad/s, acc m/s^2, mag uT."""
    rng = np.random.default_rng(seed)
    tr = sim.rotation(n / 200.0, 200.0, peak_rate_dps=60.0)
    gyr = tr.gyr_rad_s + rng.normal(0.0, 0.01, (n, 3))
    acc = tr.specific_force_body() + rng.normal(0.0, 0.05, (n, 3))
    mag = sim.quat_rotate(sim.quat_conj(tr.quat), sim.SHIJIAZHUANG.vector_ut)
    return gyr, acc, mag + rng.normal(0.0, 0.3, (n, 3))


def _filters(cls):
    yield cls(0.005)
    yield cls(0.005, mode="robust", tau_acc_s=1.5, mag_reject=0.2)
    yield cls(0.005, 0.03, 0.9, mode="paper")


@pytest.mark.parametrize("cls", CLASSES, ids=IDS)
@pytest.mark.parametrize("how", ["copy", "deepcopy", "pickle"])
def test_copies_are_independent_with_the_same_state(cls, how):
    g, a, m = _data()
    for f in _filters(cls):
        f.update_batch(g[:1000], a[:1000], m[:1000])
        c = {"copy": copy.copy, "deepcopy": copy.deepcopy,
             "pickle": lambda x: pickle.loads(pickle.dumps(x))}[how](f)
        assert type(c) is type(f) and c.mode == f.mode and repr(c) == repr(f)
        assert c.state_bytes() == f.state_bytes()
        # independent: updating the copy leaves the original alone ...
        before = f.state_bytes()
        qc, sc = c.update_batch(g[1000:], a[1000:], m[1000:])
        assert f.state_bytes() == before
        # ... and both continue identically from the same state
        qf, sf = f.update_batch(g[1000:], a[1000:], m[1000:])
        assert np.array_equal(qc, qf) and np.array_equal(sc, sf)
        assert c.state_bytes() == f.state_bytes()


def test_pickle_is_versioned_and_refuses_another_layout():
    f = Fusion(0.005)
    f.update([0.1, 0, 0], [0, 0, 9.8], [0, 20, -30])
    state = f.__getstate__()
    fmt, layout, raw = state["_core"]
    assert fmt == _fusion.STATE_FORMAT and layout == _fusion.STATE_LAYOUT
    assert raw == f.state_bytes() and len(raw) == 4 + _fusion.ROBUST_SIZE
    # the two builds have different layouts (a fixed pickle is no float state)
    assert _fusion.STATE_LAYOUT != _fusion_fx.STATE_LAYOUT
    for bad, msg in (((fmt + 1, layout, raw), "format"), ((fmt, layout + 1, raw), "layout"),
                     ((fmt, layout, raw[:-4]), "bytes")):
        g = Fusion.__new__(Fusion)
        with pytest.raises(ValueError, match=msg):
            g.__setstate__(dict(state, _core=bad))
    g = FusionFixed.__new__(FusionFixed)
    with pytest.raises(ValueError, match="layout"):
        g.__setstate__(dict(state))


def test_a_copy_of_a_paper_filter_keeps_its_estimated_dip():
    g, a, m = _data(300)
    f = Fusion(0.005, 0.02, mode="paper")
    f.update_batch(g, a, m)
    c = pickle.loads(pickle.dumps(f))
    assert c.inclination_rad == f.inclination_rad is not None


@pytest.mark.parametrize("cls", CLASSES, ids=IDS)
def test_one_filter_from_two_threads_serialises(cls):
    """Two threads run update_batch on the same filter at once: the calls
    run one after the other (the lock), so the final state is that of the
    two batches run in sequence, in one order or the other, and each
    thread's output is that batch's run from the state it started from.
    Without the lock the nogil loops interleave on one struct and match
    neither order."""
    g, a, m = (np.tile(x, (8, 1)) for x in _data(40000))
    h = len(g) // 2
    halves = [(g[:h], a[:h], m[:h]), (g[h:], a[h:], m[h:])]

    def sequence(order):
        f = cls(0.005)
        f.update(g[0], a[0], m[0])
        outs = {}
        for k in order:
            outs[k] = f.update_batch(*halves[k])
        return f.state_bytes(), outs

    expected = {order: sequence(order) for order in ((0, 1), (1, 0))}
    for _ in range(3):
        f = cls(0.005)
        f.update(g[0], a[0], m[0])
        outs = {}
        go = threading.Barrier(2)

        def run(k):
            go.wait()
            outs[k] = f.update_batch(*halves[k])

        th = [threading.Thread(target=run, args=(k,)) for k in (0, 1)]
        for t in th:
            t.start()
        for t in th:
            t.join()
        matches = [order for order, (state, o) in expected.items()
                   if state == f.state_bytes()
                   and all(np.array_equal(outs[k][0], o[k][0]) for k in (0, 1))]
        assert len(matches) == 1


def test_per_sample_calls_wait_for_a_batch_in_another_thread():
    """update() while another thread's update_batch holds the lock: the
    per-sample call runs before or after the whole batch, never inside."""
    g, a, m = _data(60000)
    f = Fusion(0.005)
    f.update(g[0], a[0], m[0])
    ref = copy.deepcopy(f)
    ref.update_batch(g, a, m)
    started = threading.Event()

    def batch():
        started.set()
        f.update_batch(g, a, m)

    t = threading.Thread(target=batch)
    t.start()
    started.wait()
    q_mid = f.quat  # a read during the batch sees a state before or after it, whole
    t.join()
    f0 = Fusion(0.005)
    f0.update(g[0], a[0], m[0])
    assert np.array_equal(q_mid, f0.quat) or np.array_equal(q_mid, ref.quat)
    assert f.state_bytes() == ref.state_bytes()


def test_reset_keeps_the_object_and_its_lock():
    g, a, m = _data(500)
    f = Fusion(0.005)
    core = f._core
    q1, _ = f.update_batch(g, a, m)
    f.reset()
    assert f._core is core
    q2, _ = f.update_batch(g, a, m)
    assert np.array_equal(q1, q2)


def test_the_mode_is_said():
    with pytest.warns(UserWarning, match="alpha given without a mode runs the paper mode"):
        f = Fusion(0.005, 0.01)
    assert f.mode == "paper" and "mode='paper'" in repr(f)
    with pytest.warns(UserWarning, match="FusionFixed: alpha given"):
        FusionFixed(0.005, alpha=0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Fusion(0.005).mode == "robust" and "mode='robust'" in repr(Fusion(0.005))
        assert Fusion(0.005, 0.01, mode="paper").mode == "paper"


@pytest.mark.parametrize("where", ["gyr", "acc", "mag", "mag_new", "dt_s"])
def test_masked_arrays_are_refused(where):
    g, a, m = _data(10)
    args = dict(gyr=g, acc=a, mag=m, mag_new=np.ones(10, bool), dt_s=np.full(10, 0.005))
    args[where] = np.ma.masked_array(args[where], mask=np.zeros_like(args[where], bool))
    with pytest.raises(TypeError, match=f"{where}: masked arrays are not supported"):
        Fusion(0.005).update_batch(**args)
    if where in ("gyr", "acc", "mag"):
        one = dict(gyr=g[0], acc=a[0], mag=m[0])
        one[where] = np.ma.masked_array(one[where], mask=[False, True, False])
        with pytest.raises(TypeError, match="masked"):
            Fusion(0.005).update(**one)
    with pytest.raises(TypeError, match="masked"):
        Fusion(np.ma.masked_array(0.005))


class _SeeOutput:
    """A filter's C core whose batch output another thread can watch: the
    output array is filled with NaN, published, then the real batch runs."""

    def __init__(self, core):
        self._real = core
        self.q = None
        self.entered = threading.Event()

    def update_batch_f64(self, g, a, m, use, q, st, dt):
        q[:] = np.nan
        self.q = q
        self.entered.set()
        return self._real.update_batch_f64(g, a, m, use, q, st, dt)

    def __getattr__(self, name):
        return getattr(self._real, name)


@pytest.mark.parametrize("cls", CLASSES, ids=IDS)
def test_batch_loop_runs_without_the_gil(cls):
    """While one filter's update_batch runs its C loop, Python code in
    another thread runs: it sees the output rows written so far, the first
    row done and the last not yet. A loop holding the GIL would let the
    watcher run only before the call or after it (first row NaN, or every
    row written). Up to three tries, in case the watcher is not scheduled
    before a batch ends."""
    n = 1_000_000
    gyr = np.zeros((n, 3))
    acc = np.tile([0.0, 0.0, 9.8], (n, 1))
    mag = np.tile([0.0, 20.0, -30.0], (n, 1))
    seen = []
    for _ in range(3):
        f = cls(0.005)
        spy = _SeeOutput(f._core)
        f._core = spy
        t = threading.Thread(target=f.update_batch, args=(gyr, acc, mag))
        t.start()
        spy.entered.wait()
        partial = False
        while t.is_alive() and not partial:
            partial = not np.isnan(spy.q[0, 0]) and bool(np.isnan(spy.q[-1, 0]))
        t.join()
        assert not np.isnan(spy.q).any()
        seen.append(partial)
        if partial:
            break
    assert seen[-1], seen
