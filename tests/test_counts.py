"""Batch counts beyond 32 bits: every row of a 2^32 + 3 row batch is processed.

pf_fusion_update_batch and pf_paper_update_batch take size_t counts and
offsets, and the Cython wrappers pass the array's row count unchanged. A
32-bit count would run 3 of the 2^32 + 3 rows (and 32-bit offsets would wrap
from row 2^30 on, writing over the start of the output).

The arrays are address space, not memory: 2^32 + 3 rows are 48 GiB per input
and 64 GiB of quaternions. A reservation (PROT_NONE, MAP_NORESERVE) is
covered by MAP_SHARED mappings of one small memfd repeated every PERIOD bytes
(the rows in the middle of the batch), and by memfds of their own for the
windows whose rows are checked one by one: the first and the last WINDOW
rows. So the whole batch needs a few tens of MB of memory.

The rows are chosen so the result of each is known without running 2^32
steps: valid samples in the windows, a non-finite gyro in between (E_GYR:
the attitude and the state are held, pf_fusion.h), so the last rows continue
from the state the first rows left, exactly as a per-sample run of the two
windows alone.

Two checks:
- test_batch_runs_every_row: one full batch (the paper mode's batch loop,
  through FusionCore.update_batch, the path of the report): the first and
  last windows bit-identical to the per-sample run, every quaternion and
  status slot of the repeated middle written with the held attitude and
  E_GYR. About 2^32 steps: 20 to 60 s. PF_COUNTS_FULL=1 runs it for every
  entry point, both modes and both builds.
- test_entry_point_passes_the_count: every Cython entry point, both modes,
  both builds: the batch runs in a child process and the parent, which sees
  the shared output, stops it once the whole first window (more rows than a
  truncated count of 3) is written and checks it.

Linux only (memfd_create, MAP_FIXED); 64-bit only.
"""
import ctypes
import functools
import mmap
import os
import signal
import sys
import time
import traceback

import numpy as np
import pytest
from conftest import BUILDS

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux") or sys.maxsize < 2**40 or not hasattr(os, "memfd_create"),
    reason="needs 64-bit Linux (memfd_create, MAP_FIXED)")

N = 2**32 + 3
WINDOW = 4096           # rows checked one by one at each end
PERIOD = 12 << 20       # bytes of the repeated memfd: a multiple of the page size and of
                        # every row size (12, 16, 24, 32 bytes)
PAGE = mmap.PAGESIZE
E_GYR = -2
SENTINEL = 0x7F         # a status no step returns

_libc = ctypes.CDLL(None, use_errno=True)
_libc.mmap.restype = ctypes.c_void_p
_libc.mmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int, ctypes.c_int, ctypes.c_int,
                       ctypes.c_long]
_libc.munmap.restype = ctypes.c_int
_libc.munmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t]
_libc.madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
_MAP_SHARED, _MAP_PRIVATE, _MAP_FIXED, _MAP_ANON, _MAP_NORESERVE = 0x1, 0x2, 0x10, 0x20, 0x4000
_MAP_POPULATE = 0x8000  # page tables built at mmap: cheaper than a fault per page
_MADV_HUGEPAGE = 14
_PROT_RW = mmap.PROT_READ | mmap.PROT_WRITE


def _mmap(addr, size, prot, flags, fd=-1):
    r = _libc.mmap(addr, size, prot, flags, fd, 0)
    if r is None or r == ctypes.c_void_p(-1).value:
        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err))
    return r


class Memfd:
    """A memfd of `size` bytes, filled by repeating `fill` (bytes), with a
    numpy view of its contents."""

    def __init__(self, size, fill):
        self.fd = os.memfd_create("pf_counts")
        os.ftruncate(self.fd, size)
        self.map = mmap.mmap(self.fd, size)
        pat = np.frombuffer(fill, np.uint8)
        view = np.frombuffer(self.map, np.uint8)
        assert size % pat.size == 0
        view.reshape(-1, pat.size)[:] = pat
        self.bytes = view

    def close(self):
        self.bytes = None
        try:
            self.map.close()
        except BufferError:  # a view is still alive: the mapping goes with it
            pass
        os.close(self.fd)


class BigArray:
    """A C-contiguous array of `rows` x `cols` `dtype` in address space:
    the pages of the first and last `window` rows are memfds of their own;
    every other page maps the repeated memfd `middle`, or, with middle None,
    reads as zeros (private anonymous memory never written: the kernel's
    shared zero page, 2 MiB at a time with transparent huge pages)."""

    def __init__(self, rows, cols, dtype, middle, populate=False, window=WINDOW):
        dtype = np.dtype(dtype)
        row = cols * dtype.itemsize
        self.size = -(-rows * row // PAGE) * PAGE
        prot = _PROT_RW if middle is None else 0
        self.base = _mmap(None, self.size, prot, _MAP_PRIVATE | _MAP_ANON | _MAP_NORESERVE)
        self.fds = []
        if middle is None:
            _libc.madvise(ctypes.c_void_p(self.base), ctypes.c_size_t(self.size), _MADV_HUGEPAGE)
            pat = np.zeros(PAGE, np.uint8)
        else:
            period = middle.bytes.size
            assert period % row == 0 and period % PAGE == 0
            # write faults on shared pages come one page at a time: populate
            # the outputs up front (reads fault 16 pages at a time anyway)
            flags = _MAP_SHARED | _MAP_FIXED | (_MAP_POPULATE if populate else 0)
            for off in range(0, self.size, period):
                _mmap(self.base + off, min(period, self.size - off), _PROT_RW, flags, middle.fd)
            pat = middle.bytes[:period]
        head = -(-window * row // PAGE) * PAGE             # the pages of the first rows
        self.tail0 = (rows - window) * row // PAGE * PAGE  # first byte of the last rows' pages
        self.head = self._window(0, head, pat)
        self.tail = self._window(self.tail0, self.size - self.tail0, pat)
        self.middle, self.head_size = middle, head
        self.row_bytes = row
        self.rows, self.cols, self.dtype = rows, cols, dtype

    def populate(self):
        """Map the repeated middle again with its page tables built
        (MAP_POPULATE), then the windows over it: in the process that
        writes the batch, so that only it holds the resident pages."""
        period = self.middle.bytes.size
        for off in range(0, self.size, period):
            _mmap(self.base + off, min(period, self.size - off), _PROT_RW,
                  _MAP_SHARED | _MAP_FIXED | _MAP_POPULATE, self.middle.fd)
        for off, size, fd in ((0, self.head_size, self.head),
                              (self.tail0, self.size - self.tail0, self.tail)):
            _mmap(self.base + off, size, _PROT_RW, _MAP_SHARED | _MAP_FIXED, fd.fd)

    def _window(self, off, size, pat):
        """A memfd of its own at byte off, holding what the middle would."""
        fd = Memfd(size, bytes(np.roll(pat, -(off % pat.size))[:min(size, pat.size)]))
        _mmap(self.base + off, size, _PROT_RW, _MAP_SHARED | _MAP_FIXED, fd.fd)
        self.fds.append(fd)
        return fd

    def array(self):
        shape = (self.rows,) if self.cols == 1 else (self.rows, self.cols)
        holder = type("Holder", (), {})()
        holder.__array_interface__ = {"data": (self.base, False), "shape": shape,
                                      "typestr": self.dtype.str, "version": 3}
        return np.asarray(holder)

    def rows_view(self, start, stop):
        """Rows [start, stop) of the first or last window, read through the
        window's own memfd (visible to a parent process after fork)."""
        if stop <= WINDOW:
            fd, off = self.head, start * self.row_bytes
        else:
            assert start >= self.rows - WINDOW
            fd, off = self.tail, start * self.row_bytes - self.tail0
        raw = fd.bytes[off:off + (stop - start) * self.row_bytes]
        out = raw.view(self.dtype)
        return out if self.cols == 1 else out.reshape(-1, self.cols)

    def close(self):
        _libc.munmap(self.base, self.size)
        for fd in self.fds:
            fd.close()


def _module(build):
    return BUILDS[build].core


@functools.lru_cache(maxsize=None)
def _window_samples(seed, n):
    """n plausible 9-axis samples: a slow rotation, gravity and a dipping
    field, rotated into the body frame (float32 rows)."""
    from pyfusion import sim
    traj = sim.rotation(n / 200.0 + 0.1, 200.0, peak_rate_dps=60.0)
    rec = sim.simulate(traj, seed=seed)
    from pyfusion.sensors import hmc5883l_parse, mpu6050_parse
    imu = mpu6050_parse(rec.imu_bytes)
    mag = hmc5883l_parse(rec.mag_bytes).mag_ut
    g, a, m = (np.ascontiguousarray(x[:n], np.float32) for x in (imu.gyr_rad_s, imu.acc_m_s2, mag))
    m = np.where(np.isfinite(m), m, np.float32(30.0))
    return g, a, m


def _core(mod, mode):
    return mod.FusionCore(0.005, 0.01, float("nan"), mode=mode)


def _per_sample(mod, mode, g, a, m, new):
    """The reference: per-sample calls over the rows given."""
    core = _core(mod, mode)
    q = np.empty((len(g), 4), np.float32)
    st = np.empty(len(g), np.int8)
    for i in range(len(g)):
        if m is not None and new[i]:
            st[i] = core.update(*g[i], *a[i], *m[i])
        else:
            st[i] = core.update_imu(*g[i], *a[i])
        q[i] = core.quat()
    return q, st


class Batch:
    """The arrays of one 2^32 + 3 row batch for `entry` (update_batch,
    update_imu_batch or update_batch_f64)."""

    def populate(self):
        """Build the outputs' page tables (see BigArray.populate)."""
        self.q.populate()
        self.s.populate()

    def __init__(self, entry, populate=False):
        self.entry = entry
        f64 = entry == "update_batch_f64"
        ft = np.float64 if f64 else np.float32
        self.ft = ft
        # the middle rows: a non-finite gyro, zeros elsewhere (no new field)
        self.nan = Memfd(PERIOD, np.full(1, np.nan, ft).tobytes())
        self.qmid = Memfd(PERIOD, np.zeros(1, ft).tobytes())
        self.smid = Memfd(PERIOD, bytes([SENTINEL]))
        self.g = BigArray(N, 3, ft, self.nan)
        self.a = BigArray(N, 3, ft, None)
        self.m = BigArray(N, 3, ft, None)
        self.new = BigArray(N, 1, np.uint8, None)
        self.q = BigArray(N, 4, ft, self.qmid, populate)
        self.s = BigArray(N, 1, np.int8, self.smid, populate)
        self.uses_mag = entry != "update_imu_batch"
        # valid samples in both windows
        g, a, m = _window_samples(5, 2 * WINDOW)
        self.rows = g, a, m
        for arr, src in ((self.g, g), (self.a, a), (self.m, m)):
            arr.rows_view(0, WINDOW)[:] = src[:WINDOW]
            arr.rows_view(N - WINDOW, N)[:] = src[WINDOW:]
        new = (np.arange(2 * WINDOW) % 3 != 1).astype(np.uint8)  # a slower magnetometer
        self.new.rows_view(0, WINDOW)[:] = new[:WINDOW]
        self.new.rows_view(N - WINDOW, N)[:] = new[WINDOW:]
        self.mask = new

    def run(self, core):
        g, a, m = self.g.array(), self.a.array(), self.m.array()
        q, s, new = self.q.array(), self.s.array(), self.new.array()
        if self.entry == "update_batch":
            core.update_batch(g, a, m, new, q, s)
        elif self.entry == "update_imu_batch":
            core.update_imu_batch(g, a, q, s)
        else:
            core.update_batch_f64(g, a, m, new, q, s)

    def expected(self, mod, mode):
        g, a, m = self.rows
        return _per_sample(mod, mode, g, a, m if self.uses_mag else None, self.mask)

    def head(self):
        return self.q.rows_view(0, WINDOW), self.s.rows_view(0, WINDOW)

    def tail(self):
        return self.q.rows_view(N - WINDOW, N), self.s.rows_view(N - WINDOW, N)

    def close(self):
        for arr in (self.g, self.a, self.m, self.new, self.q, self.s):
            arr.close()
        for fd in (self.nan, self.qmid, self.smid):
            fd.close()


def _same(got, want):
    """Bit-identical float32 quaternions (float64 outputs hold float32 values)."""
    return np.array_equal(np.asarray(got, np.float32).view(np.uint32), want.view(np.uint32))


ENTRIES = ["update_batch", "update_imu_batch", "update_batch_f64"]
MODES = {"paper": 0, "robust": 1}
FULL = [("update_batch", "paper", "float")]
if os.environ.get("PF_COUNTS_FULL") == "1":
    FULL = [(e, mo, b) for e in ENTRIES for mo in MODES for b in ("float", "fixed")]


@pytest.mark.parametrize("entry,mode,build", FULL)
def test_batch_runs_every_row(entry, mode, build):
    mod = _module(build)
    b = Batch(entry)
    try:
        # The batch runs in a child process: its pages (tens of GiB of
        # repeated mappings) count towards the resident set of the process
        # that touches them, and a child forked later (the fuzzers' RSS
        # limit) would inherit that peak. The outputs are shared mappings,
        # so the parent checks them; the final attitude comes through a pipe.
        rfd, wfd = os.pipe()
        pid = os.fork()
        if pid == 0:
            try:
                os.close(rfd)
                b.populate()
                core = _core(mod, MODES[mode])
                t = time.perf_counter()
                b.run(core)
                secs = time.perf_counter() - t
                os.write(wfd, np.asarray(core.quat(), np.float32).tobytes() +
                         np.float64(secs).tobytes())
            except BaseException:
                traceback.print_exc()
            finally:
                os._exit(0)
        os.close(wfd)
        with os.fdopen(rfd, "rb") as fh:
            out = fh.read()
        os.waitpid(pid, 0)
        assert len(out) == 24, "the child process running the batch failed"
        q_last = np.frombuffer(out[:16], np.float32)
        secs = float(np.frombuffer(out[16:], np.float64)[0])
        q_ref, s_ref = b.expected(mod, MODES[mode])
        qh, sh = b.head()
        qt, st = b.tail()
        # the first rows, untouched by any later row (a wrapped offset would
        # have written the E_GYR rows of 2^30 on over them)
        assert np.array_equal(sh, s_ref[:WINDOW]) and _same(qh, q_ref[:WINDOW])
        # the last rows continue from the first ones' state (the E_GYR rows hold it)
        assert np.array_equal(st, s_ref[WINDOW:]) and _same(qt, q_ref[WINDOW:])
        # every slot of the repeated middle was written: E_GYR and the held attitude
        held = q_ref[WINDOW - 1]
        assert (b.smid.bytes.view(np.int8) == E_GYR).all()
        qm = b.qmid.bytes.view(b.ft).reshape(-1, 4)
        assert _same(qm, np.broadcast_to(held, qm.shape).astype(np.float32))
        assert _same(q_last, q_ref[-1])
        print(f"\n{entry} {mode} {build}: {N} rows in {secs:.1f} s")
    finally:
        b.close()


@pytest.mark.parametrize("build", ["float", "fixed"])
@pytest.mark.parametrize("mode", sorted(MODES))
@pytest.mark.parametrize("entry", ENTRIES)
def test_entry_point_passes_the_count(entry, mode, build):
    mod = _module(build)
    b = Batch(entry)
    try:
        q_ref, s_ref = b.expected(mod, MODES[mode])
        pid = os.fork()
        if pid == 0:  # the child runs the batch; the parent watches the shared output
            try:
                b.run(_core(mod, MODES[mode]))
            finally:
                os._exit(0)
        done = False
        t0 = time.monotonic()
        _, sh = b.head()
        while time.monotonic() - t0 < 120:
            if sh[WINDOW - 1] != SENTINEL and (b.smid.bytes[:PAGE] != SENTINEL).all():
                done = True
                break
            wpid, _ = os.waitpid(pid, os.WNOHANG)
            if wpid:
                pid = 0
                break
            time.sleep(0.01)
        if pid:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        qh, sh = b.head()
        # a count truncated to 32 bits (3 rows) ends the call before the
        # first window is complete, and leaves the middle untouched
        assert done, f"the batch stopped after {int((sh != SENTINEL).sum())} of the first rows"
        assert np.array_equal(sh, s_ref[:WINDOW]) and _same(qh, q_ref[:WINDOW])
    finally:
        b.close()


def _batch_args(entry, n, short=None):
    """Arguments of a FusionCore batch entry point for n rows, the array
    named short one row shorter (or, for 'q_out3', q_out with 3 columns)."""
    dt = np.float64 if entry == "update_batch_f64" else np.float32
    arr = {"gyr": np.zeros((n, 3), dt), "acc": np.tile(np.array([0, 0, 1], dt), (n, 1)),
           "mag": np.tile(np.array([0, 1, -1], dt), (n, 1)), "use_mag": np.ones(n, np.uint8),
           "q_out": np.zeros((n, 4), dt), "status_out": np.zeros(n, np.int8),
           "flags_out": np.zeros(n, np.uint32), "bias_out": np.zeros((n, 3), np.float32),
           "lin_acc_out": np.zeros((n, 3), np.float32)}
    if short == "q_out3":
        arr["q_out"] = np.zeros((n, 3), dt)
    elif short is not None:
        arr[short] = arr[short][:-1]
    names = {"update_batch": ["gyr", "acc", "mag", "use_mag", "q_out", "status_out"],
             "update_batch_f64": ["gyr", "acc", "mag", "use_mag", "q_out", "status_out"],
             "update_batch_ex": ["gyr", "acc", "mag", "use_mag", "q_out", "status_out",
                                 "flags_out", "bias_out", "lin_acc_out"],
             "update_batch_diag": ["gyr", "acc", "mag", "use_mag", "q_out", "status_out",
                                   "bias_out", "flags_out"]}[entry]
    return [arr[k] for k in names], names


@pytest.mark.parametrize("build", ["float", "fixed"])
@pytest.mark.parametrize("entry", ["update_batch", "update_batch_f64", "update_batch_ex",
                                   "update_batch_diag"])
def test_batch_refuses_arrays_of_another_row_count(entry, build):
    """The C loops read and write n = len(gyr) rows of every array through
    bare pointers: an array with fewer rows (or q_out without 4 columns) is
    refused before the loop runs, and the state is left as it was."""
    mod = _module(build)
    core = _core(mod, MODES["robust"])
    before = core.state_bytes()
    _, names = _batch_args(entry, 8, "gyr")
    for short in [k for k in names if k != "gyr"] + ["q_out3"]:
        args, _ = _batch_args(entry, 8, short)
        with pytest.raises(ValueError, match="rows"):
            getattr(core, entry)(*args)
        assert core.state_bytes() == before, short
    args, _ = _batch_args(entry, 8)  # every array with 8 rows: the batch runs
    getattr(core, entry)(*args)
    assert core.state_bytes() != before
