"""The C test vectors of tests/c/vectors.c: a script of commands and the
output lines expected for them, formatted from the Python extensions'
results for the same inputs (the edge cases of the Python tests: the
bad-input table, NaN/Inf, zero and parallel vectors, rails and overflow
markers, random and simulated samples).

Shared by the tests that run vectors.c: under the sanitizers
(test_sanitizers.py), in every build option (test_options.py) and on the
emulated Cortex-M cores (test_cores.py).
"""
import importlib
import math
import os

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# the extension modules themselves (the package namespace may reuse these names)
_calib, _fusion, _sensors = (importlib.import_module("pyfusion." + m) for m in ("_calib", "_fusion", "_sensors"))

NAN, INF = float("nan"), float("inf")
F32 = np.float32
EDGE = [0.0, -0.0, 1.0, -1.0, 0.5, 2.0, 1e-45, 1e-38, 1.1754944e-38, 1e-30, 1e-20, 1e-7,
        3e19, 1e30, 3.4028235e38, -3.4028235e38, INF, -INF, NAN]


# ---- formatting: inputs and expected outputs in the program's notation ------

def hx(v):
    return "%08x" % int(np.asarray(F32(v)).view(np.uint32))


def hxs(vals):
    return " ".join(hx(v) for v in vals)


def rows(a, width):
    return np.ascontiguousarray(np.asarray(a, dtype=np.float32).reshape(-1, width))


class Script:
    def __init__(self):
        self.lines, self.expect = [], []
        self.readouts = []  # indices in expect of the fout lines (readout_errors)

    def add(self, cmd, *out):
        self.lines.append(cmd)
        self.expect.append(" ".join(str(o) for o in out).strip())


def quats(rng, n):
    q = rng.standard_normal((n, 4))
    return (q / np.linalg.norm(q, axis=1, keepdims=True)).astype(np.float32)


def build_script(_fusion=_fusion, _calib=_calib, _calib_imu=None, _fusion_other=None):
    """The script (commands and the expected output lines) from the
    extensions `_fusion` (a build of the fusion module), `_calib` and
    `_calib_imu` (default: the package's). `_fusion_other`: the fusion
    module's other build (float for a PF_FIXED=1 one, and the reverse) with
    the same arithmetic otherwise, for the read-out that `_fusion` does not
    report (default: the package's)."""
    rng = np.random.default_rng(8)
    s = Script()
    if _fusion_other is None:
        _fusion_other = importlib.import_module(
            "pyfusion._fusion" if _fusion.FIXED_BUILD else "pyfusion._fusion_fx")
    assert bool(_fusion_other.FIXED_BUILD) != bool(_fusion.FIXED_BUILD)
    readers = {bool(m.FIXED_BUILD): m for m in (_fusion, _fusion_other)}

    def fout(core, args):
        """The fout line of `core` (a FusionCore made with `args`): its state's
        and its reported attitude; in the robust mode then each build's
        read-out of that state (pf_robust_quat_out, pf_robust_fx_quat_out:
        the reported attitude of a core of that build given the state's
        bytes) and the state and coefficients they read."""
        out = [hxs(core.quat_state()), hxs(core.quat())]
        if core.mode == _fusion.MODE_ROBUST:
            state = core.state_bytes()
            for fixed in (False, True):
                twin = readers[fixed].FusionCore(*args[:4], **args[4])
                twin.set_state_bytes(state)
                out.append(hxs(twin.quat()))
            rs, rc = core.robust_state, core.robust_coef
            out += [hxs([rs["gyr"][k] for k in "xyz"]), hxs([rs["bias"][k] for k in "xyz"]),
                    hx(rs["scale"]), hx(rc["delay_half_s"]), hx(rc["half_dt_s"])]
        s.readouts.append(len(s.expect))
        s.add("fout", *out)

    def fstep(core, gk, ak, mk, new_mag):
        """One fupd (a new field sample) or fimu line of `core`."""
        if new_mag:
            st = core.update(*gk, *ak, *mk)
            s.add(f"fupd {hxs(gk)} {hxs(ak)} {hxs(mk)}", st, hxs(core.quat()))
        else:
            st = core.update_imu(*gk, *ak)
            s.add(f"fimu {hxs(gk)} {hxs(ak)}", st, hxs(core.quat()))

    # pf_rsqrtf, pf_atan2f
    x = np.concatenate([EDGE, [4.0, 0.25, 3.9999998, 1.0000001, -2.0],
                        10.0 ** rng.uniform(-40, 38, 200)]).astype(np.float32)
    out = np.empty_like(x)
    _fusion.rsqrtf(x, out)
    for a, b in zip(x, out):
        s.add(f"rsqrt {hx(a)}", hx(b))
    y = np.concatenate([np.repeat(EDGE, len(EDGE)), rng.standard_normal(200) * 10]).astype(np.float32)
    xx = np.concatenate([np.tile(EDGE, len(EDGE)), rng.standard_normal(200) * 10]).astype(np.float32)
    out = np.empty_like(y)
    _fusion.atan2f(y, xx, out)
    for a, b, c in zip(y, xx, out):
        s.add(f"atan2 {hx(a)} {hx(b)}", hx(c))

    # Euler and heading: random, gimbal lock, non-unit, zero, NaN
    h = np.float32(0.70710677)
    q = np.concatenate([quats(rng, 200), [[h, 0, h, 0], [h, 0, -h, 0], [0.5, 0.5, 0.5, 0.5],
                                          [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0], [2, 0, 0, 0],
                                          [NAN, 0, 0, 0], [INF, 0, 0, 0]]]).astype(np.float32)
    e = np.empty((q.shape[0], 3), np.float32)
    hd = np.empty(q.shape[0], np.float32)
    _fusion.euler_from_quat(q, e)
    _fusion.euler_heading(q, hd)
    for qi, ei, hi in zip(q, e, hd):
        s.add(f"euler {hxs(qi)}", hxs(ei), hx(hi))
    # the integer conversion, callable in every build
    from pyfusion import _fusion_fx
    _fusion_fx.euler_from_quat(q, e)
    _fusion_fx.euler_heading(q, hd)
    for qi, ei, hi in zip(q, e, hd):
        s.add(f"fxeuler {hxs(qi)}", hxs(ei), hx(hi))
    iy = np.concatenate([[0, 1, -1, 2**31 - 1, -2**31, 0], rng.integers(-2**31, 2**31, 100)])
    ix = np.concatenate([[0, 0, 0, -2**31, 2**31 - 1, -5], rng.integers(-2**31, 2**31, 100)])
    iy, ix = iy.astype(np.int32), ix.astype(np.int32)
    ang = np.empty_like(iy)
    _fusion_fx.fx_atan2(iy, ix, ang)
    for a, b, c in zip(iy, ix, ang):
        s.add(f"fxatan2 {a} {b}", int(c))

    # eq. (7)-(8): ordinary, fast, clamped (|w| dt > 2), non-finite |h|^2
    q = quats(rng, 60)
    g = np.concatenate([rng.standard_normal((40, 3)), rng.standard_normal((10, 3)) * 1e3,
                        [[1e30, 1e30, 1e30], [3.4e38, -3.4e38, 3.4e38], [0, 0, 0], [1e-45, 0, 0],
                         [5, 0, 0], [0, 400, 0], [1e19, 0, 1e19], [0, 0, -1e20], [2, 2, 2],
                         [100, 100, 100]]]).astype(np.float32)
    for hdt in (0.0025, 0.5, 1.0):
        out = np.empty_like(q)
        _fusion.gyro_step(q, g, hdt, out)
        for qi, gi, oi in zip(q, g, out):
            s.add(f"gstep {hxs(qi)} {hxs(gi)} {hx(hdt)}", hxs(oi))

    # reference triad; accmag; tilt (the bad-input table's vectors + random)
    dips = [0.0, 0.3, 1.0017, -0.9, 1.5697963, -1.5697963]
    for d in dips:
        sd, cd = float(F32(np.sin(d))), float(F32(np.cos(d)))
        s.add(f"ref {hx(sd)} {hx(cd)}", hxs(_fusion.ref_from_dip(sd, cd)))
    a0, m0 = [0.1, 0.2, 9.8], [0.0, 29.0, -45.0]
    acc = [a0, [NAN, 0, 9.8], [0, INF, 9.8], [0, 0, 0], [1e-30, 0, 0], [3e19, 3e19, 3e19],
           a0, a0, a0, a0, a0, [NAN] * 3, [0, 0, -9.8], [1e-45, 1e-45, 1e-45], [3.4e38] * 3]
    mag = [m0, m0, m0, m0, m0, m0, [NAN, 1, 1], [1, 1, -INF], [0, 0, 0], [0.2, 0.4, 19.6],
           [-0.1, -0.2, -9.8], [NAN] * 3, [0, 1, 0], [0, 1e-45, 0], [-3.4e38, 3.4e38, 0]]
    acc = rows(np.concatenate([acc, rng.standard_normal((100, 3)) * 9.8]), 3)
    mag = rows(np.concatenate([mag, rng.standard_normal((100, 3)) * 50]), 3)
    for d in (1.0017, -0.5):
        sd, cd = float(F32(np.sin(d))), float(F32(np.cos(d)))
        out = np.empty((acc.shape[0], 4), np.float32)
        st = np.empty(acc.shape[0], np.int8)
        _fusion.accmag(acc, mag, sd, cd, out, st)
        for ai, mi, oi, si in zip(acc, mag, out, st):
            s.add(f"accmag {hxs(ai)} {hxs(mi)} {hx(sd)} {hx(cd)}", int(si), hxs(oi))
    out = np.empty((acc.shape[0], 4), np.float32)
    st = np.empty(acc.shape[0], np.int8)
    _fusion.acc_tilt(acc, out, st)
    for ai, oi, si in zip(acc, out, st):
        s.add(f"tilt {hxs(ai)}", int(si), hxs(oi))

    # the attitude kernels of pf_attitude.h (the same vectors, and unit ones)
    ok = np.empty(acc.shape[0], np.int8)
    u = np.empty_like(acc)
    _fusion.att_unit(acc, u, ok)
    for ai, ui, ki in zip(acc, u, ok):
        s.add(f"aunit {hxs(ai)}", int(ki), hxs(ui))
    ups = np.concatenate([u[ok == 1], [[0, 0, -1], [0, 1e-7, -1], [1, 0, 0], [0, 0, 1]]]).astype(np.float32)
    ups = rows(ups, 3)
    out = np.empty((ups.shape[0], 4), np.float32)
    _fusion.att_to_up(ups, out)
    for ui, oi in zip(ups, out):
        s.add(f"aup {hxs(ui)}", "q " + hxs(oi))
    hxy = rows(np.concatenate([rng.standard_normal((60, 2)) * 30, [[0, -1], [1e-8, -1], [0, 1], [1, 0],
                                                                  [0, 0], [NAN, 1], [INF, 1]]]), 2)
    out = np.empty((hxy.shape[0], 4), np.float32)
    _fusion.att_heading(hxy, out)
    for hi, oi in zip(hxy, out):
        s.add(f"ahead {hxs(hi)}", "q " + hxs(oi))
    qa = rows(np.concatenate([quats(rng, 40), rng.standard_normal((10, 4)) * 1e3,
                              [[0, 0, 0, 0], [NAN, 0, 0, 0], [1e-30, 0, 0, 0], [3e38, 3e38, 0, 0],
                               [INF, 0, 0, 0], [1e-15, 0, 0, 0]]]), 4)
    mat = np.empty((qa.shape[0], 9), np.float32)
    _fusion.att_matrix(qa, mat)
    for qi, mi in zip(qa, mat):
        s.add(f"amat {hxs(qi)}", "m " + hxs(mi))
    flags = np.array([0, 4, 7, 8] * (qa.shape[0] // 4 + 1), np.uint32)[:qa.shape[0]]
    f0 = flags.copy()
    out = np.empty((qa.shape[0], 4), np.float32)
    st = np.empty(qa.shape[0], np.int8)
    _fusion.att_set_quat(qa, out, st, flags)
    for qi, fi, oi, si, fo in zip(qa, f0, out, st, flags):
        s.add(f"aset {hxs(qi)} {int(fi)}", int(si), hxs(oi), int(fo))

    # eq. (19)
    q1, q2 = quats(rng, 50), quats(rng, 50)
    q2[:5] = -q1[:5]
    for al in (0.0, 0.01, 0.5, 1.0):
        out = np.empty_like(q1)
        _fusion.interp(q1, q2, al, out)
        for a, b, o in zip(q1, q2, out):
            s.add(f"interp {hxs(a)} {hxs(b)} {hx(al)}", hxs(o))

    # the filter, both modes: init cases, a moving recording with the bad-input
    # table spliced in, set_quat, and the batch path in its three mask forms
    from pyfusion import sim
    traj = sim.rotation(4.0, 200.0, peak_rate_dps=90.0)
    rec = sim.simulate(traj, seed=3)
    from pyfusion.sensors import hmc5883l_parse, mpu6050_parse
    imu = mpu6050_parse(rec.imu_bytes)
    mg = hmc5883l_parse(rec.mag_bytes).mag_ut
    n = imu.gyr_rad_s.shape[0]
    for dt, al, inc, mode in [(NAN, 0.01, NAN, 0), (0.0, 0.01, NAN, 0), (0.005, 1.5, NAN, 0),
                              (0.005, 0.01, INF, 0), (0.005, 0.01, 1.5707964, 0),
                              (0.005, 0.01, NAN, 7)]:
        core = _fusion.FusionCore(dt, al, inc, mode=mode)
        s.add(f"finit {hx(dt)} {hx(al)} {hx(inc)} {mode}", core.init_status, hxs(core.quat()))
    # the paper mode's reference field from the dip (pf_paper_init's sin / cos
    # of the inclination, no libm): every decade of small dips, steps across
    # the whole range, both sides of pi/4 and of the cos I > 1e-3 limit, and
    # the dips next to +-pi/2; each one then runs an update
    f32s = np.float32
    dips = [0.0, -0.0, 1e-45, 1e-30, 1e-10, 1e-5, 1e-3, 0.1, -0.2, 1.0017, -1.0017]
    dips += list(np.linspace(-1.5697, 1.5697, 41))
    for x in (0.7853982, 1.5697963, 1.5697964, 1.5697965, 1.5707962, 1.5707963):
        x = f32s(x)
        dips += [float(np.nextafter(x, f32s(0))), float(x), float(np.nextafter(x, f32s(2)))]
    dips += [-d for d in dips[-18:]]
    for inc in dips:
        core = _fusion.FusionCore(0.005, 0.02, inc, mode=_fusion.MODE_PAPER)
        s.add(f"finit {hx(0.005)} {hx(0.02)} {hx(inc)} {_fusion.MODE_PAPER}", core.init_status,
              hxs(core.quat()))
        s.add("fref", hxs(core.ref))
        g0 = [0.01, -0.02, 0.03]
        st = core.update(*rows(g0, 3)[0], *rows(a0, 3)[0], *rows(m0, 3)[0])
        s.add(f"fupd {hxs(g0)} {hxs(a0)} {hxs(m0)}", st, hxs(core.quat()))
    bad = [([NAN, 0, 0], a0, m0), ([0, -INF, 0], a0, m0), ([1e30, 1e30, 1e30], a0, m0),
           ([0.01, 0, 0], [NAN, 0, 9.8], m0), ([0.01, 0, 0], [0, 0, 0], m0),
           ([0.01, 0, 0], [3e19, 3e19, 3e19], m0), ([0.01, 0, 0], a0, [NAN, 1, 1]),
           ([0.01, 0, 0], a0, [0, 0, 0]), ([0.01, 0, 0], a0, [0.2, 0.4, 19.6]),
           ([0.01, 0, 0], a0, [-0.1, -0.2, -9.8]), ([0.01, 0, 0], [NAN] * 3, [NAN] * 3)]
    for mode in (_fusion.MODE_PAPER, _fusion.MODE_ROBUST):
        for al, inc in ((0.02, NAN), (0.01, 1.0017)):
            core = _fusion.FusionCore(0.005, al, inc, mode=mode)
            args = (0.005, al, inc, mode, {})
            s.add(f"finit {hx(0.005)} {hx(al)} {hx(inc)} {mode}", core.init_status, hxs(core.quat()))
            fout(core, args)
            for k in range(n):
                gk, ak, mk = imu.gyr_rad_s[k], imu.acc_m_s2[k], mg[k]
                if k % 97 == 50:
                    for gb, ab, mb in bad:
                        st = core.update(*rows(gb, 3)[0], *rows(ab, 3)[0], *rows(mb, 3)[0])
                        s.add(f"fupd {hxs(gb)} {hxs(ab)} {hxs(mb)}", st, hxs(core.quat()))
                        if k == 50:
                            fout(core, args)
                fstep(core, gk, ak, mk, rec.mag_new[k])
                if k % 50 == 0:
                    s.add("fbias", hxs(core.bias))
                    s.add("fflags", core.flags)
                    fout(core, args)
                if k == n // 2:
                    for qs in ([0, 0, 0, 0], [NAN, 0, 0, 0], [1e-30, 0, 0, 0], [0.5, 0.5, 0.5, 0.5],
                               [3e38, 3e38, 0, 0]):
                        st = core.set_quat(*rows(qs, 4)[0])
                        s.add(f"fset {hxs(qs)}", st, hxs(core.quat()))
                        fout(core, args)
            for use in (0, 1, 2):
                sl = slice(use * 100, use * 100 + 100)
                g_b, a_b = rows(imu.gyr_rad_s[sl], 3), rows(imu.acc_m_s2[sl], 3)
                m_b = rows(mg[sl], 3)
                g_b[7] = NAN
                a_b[9] = 0.0
                new = rec.mag_new[sl].astype(np.uint8)
                qo = np.empty((100, 4), np.float32)
                so = np.empty(100, np.int8)
                if use == 0:
                    core.update_imu_batch(g_b, a_b, qo, so)
                else:
                    core.update_batch(g_b, a_b, m_b, new if use == 2 else np.ones(100, np.uint8), qo, so)
                s.lines.append(f"fbatch 100 {use}")
                s.lines.extend(f"row {hxs(g_b[i])} {hxs(a_b[i])} {hxs(m_b[i])} {new[i]}" for i in range(100))
                s.expect.extend(f"{so[i]} {hxs(qo[i])}" for i in range(100))
                # the same rows with a period each: jitter, and refused periods
                d_b = rows(0.005 * (1.0 + 0.4 * np.sin(np.arange(100.0))), 1)[:, 0].copy()
                d_b[[5, 6, 7, 8, 9]] = [0.0, -0.005, NAN, INF, 1e-45]
                core.update_batch(g_b, a_b, None if use == 0 else m_b,
                                  None if use == 0 else (new if use == 2 else np.ones(100, np.uint8)),
                                  qo, so, d_b)
                s.lines.append(f"fbatchdt 100 {use}")
                s.lines.extend(f"row {hxs(g_b[i])} {hxs(a_b[i])} {hxs(m_b[i])} {new[i]} {hx(d_b[i])}"
                               for i in range(100))
                s.expect.extend(f"{so[i]} {hxs(qo[i])}" for i in range(100))
            # per-sample periods, one step at a time
            for k in range(300, 360):
                gk, ak, mk = imu.gyr_rad_s[k], imu.acc_m_s2[k], mg[k]
                d = float(rows([0.005 * (1 + 0.3 * math.sin(k)), 0, 0], 3)[0, 0]) if k % 13 else 0.0
                if rec.mag_new[k]:
                    st = core.update_dt(*gk, *ak, *mk, d)
                    s.add(f"fupddt {hxs(gk)} {hxs(ak)} {hxs(mk)} {hx(d)}", st, hxs(core.quat()))
                else:
                    st = core.update_imu_dt(*gk, *ak, d)
                    s.add(f"fimudt {hxs(gk)} {hxs(ak)} {hx(d)}", st, hxs(core.quat()))
            # the batch with every per-sample output (flags, bias, linear
            # acceleration), 9-axis with a mask, bad rows included; 40 rows,
            # so that the harness's heap buffers fit the Cortex-M0's 16 KB
            # beside its static state and stack
            sl = slice(300, 340)
            g_b, a_b, m_b = (rows(v[sl], 3) for v in (imu.gyr_rad_s, imu.acc_m_s2, mg))
            g_b[3] = NAN
            a_b[5] = 0.0
            g_b[11, 2] = 40.0  # at the gyro's rail
            new = rec.mag_new[sl].astype(np.uint8)
            nb = sl.stop - sl.start
            qo, so = np.empty((nb, 4), np.float32), np.empty(nb, np.int8)
            fo, bo, lo = np.empty(nb, np.uint32), np.empty((nb, 3), np.float32), np.empty((nb, 3), np.float32)
            core.update_batch_ex(g_b, a_b, m_b, new, qo, so, fo, bo, lo)
            s.lines.append(f"fbatchx {nb} 2")
            s.lines.extend(f"row {hxs(g_b[i])} {hxs(a_b[i])} {hxs(m_b[i])} {new[i]}" for i in range(nb))
            s.expect.extend(f"{so[i]} {hxs(qo[i])} {fo[i]} {hxs(bo[i])} {hxs(lo[i])}" for i in range(nb))
            fout(core, args)

    # the robust mode's read-out prediction over sensor_delay_s: none (0, -0,
    # and dt / 2, where the prediction time is 0), just above that, the
    # default and the longest DLPF delay, long ones (the increment cut to
    # unit length, the integer read-out's envelope left), refused ones (the
    # defaults); each over samples of the recording, a fast turn, a huge
    # and a NaN gyro sample, and a set attitude
    for d in (0.0, -0.0, 0.0025, 0.0026, 0.0048, 0.0186, 1.0, 1e30, NAN, INF, -0.001):
        mode = _fusion.MODE_ROBUST
        args = (0.005, 0.02, NAN, mode, {"sensor_delay_s": float(F32(d))})
        core = _fusion.FusionCore(*args[:4], **args[4])
        s.add(f"finitd {hx(0.005)} {hx(d)} {mode}", core.init_status, hxs(core.quat()))
        fout(core, args)
        extra = {40: [25.0, -20.0, 30.0], 41: [1e30, -1e30, 1e30], 42: [NAN, 0.0, 0.0]}
        for k in range(60):
            gk, ak, mk = imu.gyr_rad_s[k], imu.acc_m_s2[k], mg[k]
            if k in extra:
                gk = rows(extra[k], 3)[0]
            fstep(core, gk, ak, mk, rec.mag_new[k])
            if k % 10 == 0 or k in extra:
                fout(core, args)
        st = core.set_quat(0.5, -0.5, 0.5, 0.5)
        s.add(f"fset {hxs([0.5, -0.5, 0.5, 0.5])}", st, hxs(core.quat()))
        fout(core, args)

    # sensors: random bursts, rails, overflow and range markers, every setting
    bursts = rng.integers(0, 256, (60, 14), dtype=np.uint8)
    bursts[0] = np.frombuffer(np.array([-32768, 32767, 0, 0, 32767, -32768, 1], ">i2").tobytes(), np.uint8)
    bursts[1] = 0
    for gfs in range(5):
        for afs in (0, 1, 2, 3, 4):
            n = bursts.shape[0]
            raw, a_o, g_o = np.empty((n, 7), np.int16), np.empty((n, 3), np.float32), np.empty((n, 3), np.float32)
            t_o, sat, st = np.empty(n, np.float32), np.empty(n, np.uint8), np.empty(n, np.int8)
            st0 = _sensors.mpu6050_parse_batch(bursts, gfs, afs, raw, a_o, g_o, t_o, sat, st)
            for i in range(n):
                cmd = f"mpu {gfs} {afs} " + " ".join(str(b) for b in bursts[i])
                if st0 != 0:
                    s.add(cmd, st0)
                else:
                    s.add(cmd, int(st[i]), hxs(a_o[i]), hxs(g_o[i]), hx(t_o[i]),
                          " ".join(str(r) for r in raw[i]), int(sat[i]))
    n = bursts.shape[0]
    raw, a_o, g_o = np.empty((n, 7), np.int16), np.empty((n, 3), np.float32), np.empty((n, 3), np.float32)
    t_o, sat, st = np.empty(n, np.float32), np.empty(n, np.uint8), np.empty(n, np.int8)
    _sensors.mpu6050_parse_batch(bursts, 0, 0, raw, a_o, g_o, t_o, sat, st)
    for i in range(n):
        s.add("mpuraw " + " ".join(str(b) for b in bursts[i]), "r " + " ".join(str(r) for r in raw[i]))
    mb = rng.integers(0, 256, (40, 6), dtype=np.uint8)
    for i, v in enumerate([(-4096, 0, 0), (0, -4096, 5), (2047, -2048, 0), (2048, 0, 0), (0, 0, -2049),
                           (-32768, 32767, 0)]):
        mb[i] = np.frombuffer(np.array(v, ">i2").tobytes(), np.uint8)
    n = mb.shape[0]
    qs = rng.integers(0, 256, n)
    mq = mb.copy()
    mq[6] = np.frombuffer(np.array([-32768, 5, 0], "<i2").tobytes(), np.uint8)

    def mag_lines(prefixes, parse, buf):
        """One command per read: the parser's init status, or each sample's
        status, field and raw counts."""
        raw, m_o, st = np.empty((n, 3), np.int16), np.empty((n, 3), np.float32), np.empty(n, np.int8)
        st0 = parse(raw, m_o, st)
        for i in range(n):
            cmd = prefixes[i] + " ".join(str(b) for b in buf[i])
            if st0 != 0:
                s.add(cmd, st0)
            else:
                s.add(cmd, int(st[i]), hxs(m_o[i]), " ".join(str(v) for v in raw[i]))

    for gain in range(9):
        mag_lines([f"hmc {gain} "] * n, lambda *o: _sensors.hmc5883l_parse_batch(mb, gain, *o), mb)
    for r in range(3):
        mag_lines([f"qmc {r} {q} " for q in qs],
                  lambda *o: _sensors.qmc5883l_parse_batch(mq, qs.astype(np.uint8), r, *o), mq)
    for rate, r, osr in ((2, 0, 0), (3, 1, 3), (4, 0, 0), (0, 2, 0), (0, 0, 4)):
        st0, c = _sensors.qmc5883l_control_1(rate, r, osr)
        s.add(f"qmcctl {rate} {r} {osr}", st0, c)
    for v in (0xFF, 0x00):
        s.add(f"qmcid {v}", _sensors.qmc5883l_check_id(v))
    tables = (_sensors.MPU6050_GYRO_LSB_PER_DPS, _sensors.MPU6050_ACCEL_LSB_PER_G,
              _sensors.HMC5883L_LSB_PER_GAUSS, _sensors.HMC5883L_RATES_HZ,
              _sensors.QMC5883L_LSB_PER_GAUSS, _sensors.QMC5883L_RATES_HZ)
    for k in range(9):
        s.add(f"tables {k}", *(hx(t[k] if k < len(t) else 0.0) for t in tables))
    # the DLPF group delays against the data sheet's table (DLPF_CFG 0..6;
    # 7 is reserved and any other value none: 0)
    from test_sensor_delay import DATASHEET_MS
    for cfg in (0, 1, 2, 3, 4, 5, 6, 7, 8, 255, 2**31, 2**32 - 1):
        acc_ms, gyr_ms = DATASHEET_MS.get(cfg, (0.0, 0.0))
        s.add(f"delay {cfg}", hx(gyr_ms / 1e3), hx(acc_ms / 1e3))
    for v in (0x68, 0x69, 0, 255):
        s.add(f"mpuid {v}", _sensors.mpu6050_check_id(v))
    for ident in (b"H43", b"H44", b"\0\0\0"):
        s.add("hmcid " + " ".join(str(b) for b in ident), _sensors.hmc5883l_check_id(ident))

    # gyro calibration: rest, motion, saturation, too few, bad parameters
    for fs in range(5):
        s.add(f"ggain {fs}", hx(_calib.gyro_gain(fs)))
    for fs, std, mn, data in [
            (0, 0.25, 200, rng.normal([10, -20, 30], 3, (300, 3))),
            (1, 0.25, 200, rng.normal([10, -20, 30], 300, (300, 3))),
            (2, 0.25, 2, np.array([[32767, 0, 0], [1, 2, 3], [1, 2, 3]])),
            (0, 0.25, 200, rng.normal(0, 3, (50, 3))),
            (3, 2.0, 2, np.array([[-32767, 32766, 0], [32766, -32767, 0]])),
            (7, NAN, 1, np.zeros((3, 3)))]:
        core = _calib.GyroCore(fs, std, mn)
        s.add(f"ginit {fs} {hx(std)} {mn}", core.init_status)
        data = np.clip(np.rint(data), -32768, 32767).astype(np.int16)
        for r in data:
            s.add(f"gadd {r[0]} {r[1]} {r[2]}", core.add(*r))
        st, res = core.solve()
        if st == 0:
            s.add("gsolve", st, hxs(res["bias_lsb"]), hx(res["gain_rad_s_lsb"]), hxs(res["std_lsb"]),
                  res["n"])
        else:
            s.add("gsolve", st)
    raw = rng.integers(-32768, 32768, (30, 3)).astype(np.int16)
    out = np.empty((30, 3), np.float32)
    _calib.gyro_apply(raw, 10.5, -3.25, 0.0, 1.3323e-4, out)
    for r, o in zip(raw, out):
        s.add(f"gapply {hxs([10.5, -3.25, 0.0])} {hx(1.3323e-4)} {r[0]} {r[1]} {r[2]}", hxs(o))

    # calibration apply, with huge and non-finite samples too
    m = rows(np.concatenate([rng.standard_normal((40, 3)) * 500, [[1e30, -1e30, 0], [NAN, 0, 0],
                                                                   [3.4e38, 3.4e38, 3.4e38]]]), 3)
    off, gain = rows([60.0, -35.0, 20.0], 3), rows([0.0021, 0.0019, 0.0022], 3)
    w = rows([[0.0021, 1e-5, -2e-5], [1e-5, 0.0019, 3e-6], [-2e-5, 3e-6, 0.0022]], 3)
    out = np.empty_like(m)
    _calib.sphere_apply(m, *off[0], *gain[0], out)
    for mi, oi in zip(m, out):
        s.add(f"sapply {hxs(off[0])} {hxs(gain[0])} {hxs(mi)}", hxs(oi))
    _calib.ellipsoid_apply(m, *off[0], w, out)
    for mi, oi in zip(m, out):
        s.add(f"eapply {hxs(off[0])} {hxs(w.ravel())} {hxs(mi)}", hxs(oi))

    # the affine form every stored calibration takes
    for kind, a0, a1, args in (("gyro", [10.5, -3.25, 0.0], 1.3323e-4, None),
                               ("sphere", off[0], gain[0], None),
                               ("ellipsoid", off[0], w, "ellip")):
        b, mat = _calib.affine_from(kind, [float(v) for v in a0],
                                    a1 if kind == "gyro" else np.asarray(a1, np.float32).tolist())
        tail = hx(a1) if kind == "gyro" else hxs(np.ravel(a1))
        s.add(f"afrom {args or kind} {hxs(a0)} {tail}", hxs(b), hxs(np.ravel(mat)))
        mat = rows(mat, 3)
        _calib.affine_apply(m, *b, mat, out)
        for mi, oi in zip(m, out):
            s.add(f"aapply {hxs(b)} {hxs(mat.ravel())} {hxs(mi)}", hxs(oi))

    # field fits: a noisy ellipsoid (magnetometer counts), a cap, a plane,
    # rejected samples, degenerate priors
    u = rng.standard_normal((400, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    ell = (u * [480.0, 510.0, 450.0] + [60.0, -35.0, 20.0] + rng.normal(0, 2, (400, 3))).astype(np.float32)
    uc = rng.standard_normal((300, 3))
    uc /= np.linalg.norm(uc, axis=1, keepdims=True)
    uc[:, 2] = np.abs(uc[:, 2]) + 1.0  # within about 60 deg of +z
    uc /= np.linalg.norm(uc, axis=1, keepdims=True)
    cap = (uc * 500.0 + rng.normal(0, 1, (300, 3))).astype(np.float32)
    plane = ell.copy()
    plane[:, 2] = 20.0
    spec = [((0, 0, 0), NAN, NAN, ell), ((50, -30, 20), 500.0, -4096.0, ell),
            ((0, 0, 0), NAN, NAN, cap), ((0, 0, 0), NAN, NAN, plane),
            ((0, 0, 0), 0.0, -4096.0, np.concatenate([[[-4096, 0, 0], [NAN, 0, 0], [0, 0, 0]], ell[:200]])),
            ((NAN, 0, 0), -1.0, NAN, ell[:10]), ((0, 0, 0), 1e-45, NAN, ell[:200])]
    for centre, radius, reject, data in spec:
        core = _calib.FitCore(*centre, radius, reject)
        s.add(f"cinit {hxs(centre)} {hx(radius)} {hx(reject)}", core.init_status)
        for r in rows(data, 3):
            s.add(f"cadd {hxs(r)}", core.add(*r))
        s.add("cmom", "m " + hxs(core.moments()))
        for field, mn, cov, cond, it, rms in [(1.0, 0, 0.1, 1e4, 8, 5.0), (54.2, 0, 0.0, 1e6, 0, 100.0),
                                              (1.0, 500, 0.1, 1e4, 8, 5.0), (0.0, 0, 0.1, 1e4, 8, 5.0),
                                              (1.0, 0, 0.5, 1e9, 8, 100.0)]:
            args = f"{hx(field)} {mn} {hx(cov)} {hx(cond)} {it} {hx(rms)}"
            st, res = core.solve_sphere(field, mn, cov, cond, it, rms)
            if st == 0:
                q = res["quality"]
                s.add(f"csphere {args}", st, hxs(res["offset"]), hxs(res["gain"]),
                      hxs([q["rms_pct"], q["coverage"], q["mean_dir"], q["condition"], q["rms_linear_pct"]]),
                      q["n"], q["n_rejected"], q["iterations"])
            else:
                s.add(f"csphere {args}", st)
            st, res = core.solve_ellipsoid(field, mn, cov, cond, it, rms)
            if st == 0:
                q = res["quality"]
                s.add(f"cellip {args}", st, hxs(res["offset"]), hxs(np.ravel(res["w"])),
                      hxs([q["rms_pct"], q["coverage"], q["mean_dir"], q["condition"], q["rms_linear_pct"]]),
                      q["n"], q["n_rejected"], q["iterations"])
            else:
                s.add(f"cellip {args}", st)
    imu_script(s, _calib_imu)
    return s


IMU_RATE = 50.0


def imu_script(s, _calib_imu=None):
    """The IMU calibration over short simulated sessions at 50 Hz: a good one
    (solved with and without the magnetometer), turns about one axis, too few
    poses, a gyro saturating in a motion, poses held in a hand, and bad
    parameters; every add, pose, motion and solve against the extension."""
    from pyfusion import calib, sensors, sim
    if _calib_imu is None:
        _calib_imu = importlib.import_module("pyfusion._calib_imu")
    kw = dict(hold_s=(0.8, 1.2), move_s=(0.8, 1.2), lead_s=1.0)
    cases = [(dict(n_poses=13, seed=1), {}), (dict(n_poses=12, axes=(1.0, 0, 0), wobble_deg=0.0, seed=2), {}),
             (dict(n_poses=5, seed=3), {}), (dict(n_poses=12, move_s=(0.3, 0.4), seed=4), dict(gyro_fs=0)),
             (dict(n_poses=12, tremor_dps=1.5, seed=5), {})]
    for sess, imu_kw in cases:
        opts = dict(kw)
        opts.update(sess)
        tr, _ = sim.handheld_poses(IMU_RATE, **opts)
        rec = sim.simulate(tr, sim.Mpu6050Config(**dict(dict(gyro_fs=1, accel_fs=2), **imu_kw)),
                           sim.Hmc5883lConfig(rate_hz=30.0), seed=opts["seed"])
        mraw = sensors.hmc5883l_parse(rec.mag_bytes, rec.mag.gain).raw.astype(np.int16)
        g = np.ascontiguousarray(rec.imu_raw[:, 4:7])
        a = np.ascontiguousarray(rec.imu_raw[:, 0:3])
        new = np.ascontiguousarray(rec.mag_new, np.uint8)
        pars = (1.0 / IMU_RATE, rec.imu.gyro_fs, 2, 0.5, 0.05, 0.06, 0.3, -4096)
        core = _calib_imu.ImuCore(*pars)
        s.add("iinit %s %d %d %s %d" % (hx(pars[0]), pars[1], pars[2], hxs(pars[3:7]), pars[7]),
              core.init_status)
        st = np.empty(len(g), np.int8)
        core.add_batch(g, a, mraw, new, st)
        for k in range(len(g)):
            s.add("iadd %s %d" % (" ".join("%d" % v for v in np.r_[g[k], a[k], mraw[k]]), new[k]),
                  int(st[k]))
        poses, motions = core.poses(), core.motions()
        for i, p in enumerate(poses + [None]):
            if p is None:
                s.add(f"ipose {i}", 0)
            else:
                s.add(f"ipose {i}", 1, hxs(p["acc"]), hxs(p["mag"]), hx(p["gyro_std"]), p["n"],
                      p["n_mag"])
        for k, m in enumerate(motions + [None]):
            if m is None:
                s.add(f"imotion {k}", 0)
            else:
                s.add(f"imotion {k}", 1, hxs(m["q"]), hx(m["j_scale"]), " ".join(map(str, m["j"])),
                      m["saturated"])
        keep = rec.mag_new & ~(mraw == -4096).any(axis=1)
        try:
            mb, mm = calib.fit_ellipsoid(mraw[keep].astype(np.float64), field=1.0).affine()
        except calib.CalibrationError:
            mb, mm = np.zeros(3), np.eye(3)
        for use in (1, 0):
            for sp in [(1.0, 12, 0.25, 0.1, 1e4, 20, 1.0, 0.5), (9.80665, 3, 0.25, 0.0, 1e6, 5, 0.5, 5.0),
                       (0.0, 12, 0.25, 0.1, 1e4, 20, 1.0, 0.5)]:
                args = "%d %s %s %s %d %s %s %d %s %s" % (
                    use, hxs(mb), hxs(np.ravel(mm)), hx(sp[0]), sp[1], hxs(sp[2:5]), "", sp[5],
                    hx(sp[6]), hx(sp[7]))
                stt, res, q = core.solve([float(v) for v in mb] if use else None,
                                         [[float(v) for v in r] for r in mm] if use else None, *sp)
                out = []
                if stt == 0:
                    for part in ("gyro", "acc", "mag")[:3 if use else 2]:
                        out += [hxs(res[part]["b"]), hxs(np.ravel(res[part]["m"]))]
                s.add(f"isolve {args}", stt, *out, hx(q["rms_deg"]), hx(q["axis_coverage"]),
                      hx(q["condition"]), q["n_poses"], q["n_unsteady"], q["n_split"], q["iterations"])


# The float read-out q (x) [1, h] / |q (x) [1, h]| in float32, per
# component: h's roundings (gyr - bias, the scale, the prediction time:
# relative, on |h| <= 1), the product's four on terms up to 2 in magnitude
# (|q| = 1, |h| <= 1), the normalisation's 1 / sqrt (0.75 FLT_EPSILON) and
# product: within eight roundings of values up to 2, 8 * 2 * 2^-24 = 2^-20.
# The integer read-out: rates rounded to Q24 (2^-25 rad/s, times a
# prediction time below 1 s), q and the product in Q30, the result rounded
# to float once: within the same bound.
READOUT_TOL = 2.0 ** -20


def _f(tok):
    return float(np.array(int(tok, 16), np.uint32).view(np.float32))


def readout_errors(s, got):
    """The fout lines of the program's output `got` (one line per expected
    line of `s`) against the read-out's definition in float64 from the state
    each line prints: the robust mode's q (x) [1, h] normalised, h = (gyr -
    bias) (1 - scale) lead / 2 (cut to unit length beyond it), lead = 2
    (delay_half_s - half_dt_s / 2), each read-out within READOUT_TOL per
    component; when lead is not positive, and in the paper mode, the
    state's q itself, bit for bit. Returns the failures, as text."""
    errs = []
    for i in s.readouts:
        tok = got[i].split()
        if tok[-1:] == ["DIRECT"]:
            errs.append(f"line {i}: the accessors differ from the mode's struct: {got[i]}")
            continue
        v = np.array([_f(t) for t in tok])
        if len(v) == 8:  # the paper mode: the state's attitude, unpredicted
            if tok[4:8] != tok[0:4]:
                errs.append(f"line {i}: paper read-out is not the state's q: {got[i]}")
            continue
        q, reported = v[0:4], tok[4:8]
        outs = {"float": (v[8:12], tok[8:12]), "fixed": (v[12:16], tok[12:16])}
        gyr, bias, scale, delay_half, half_dt = v[16:19], v[19:22], v[22], v[23], v[24]
        if reported not in (tok[8:12], tok[12:16]):
            errs.append(f"line {i}: pf_fusion_quat is neither read-out: {got[i]}")
        lead_half = delay_half - 0.5 * half_dt
        if not lead_half > 0.0:
            for name, (_, t) in outs.items():
                if t != tok[0:4]:
                    errs.append(f"line {i}: {name} read-out with lead {2 * lead_half} is not q: {got[i]}")
            continue
        h = (gyr - bias) * (1.0 - scale) * lead_half
        if h @ h > 1.0:
            h = h / math.sqrt(h @ h)
        w, x, y, z = q
        want = np.array([w - (x * h[0] + y * h[1] + z * h[2]), x + (w * h[0] + y * h[2] - z * h[1]),
                         y + (w * h[1] - x * h[2] + z * h[0]), z + (w * h[2] + x * h[1] - y * h[0])])
        want /= np.linalg.norm(want)
        for name, (qo, _) in outs.items():
            err = np.abs(qo - want).max()
            if not err <= READOUT_TOL:
                errs.append(f"line {i}: {name} read-out {err:.3g} from the float64 one: {got[i]}")
    return errs


def extension_is_current():
    """The extension .so files are newer than every csrc/ file (else the
    comparison would be against another version of the C)."""
    import glob
    for pyx in glob.glob(os.path.join(ROOT, "pyx", "_*.pyx")):
        stem = os.path.splitext(os.path.basename(pyx))[0]
        sos = glob.glob(os.path.join(ROOT, "pyfusion", stem + ".*so")) + \
            glob.glob(os.path.join(ROOT, "pyfusion", stem + ".*pyd"))
        with open(pyx) as fh:
            first = fh.readline()
        deps = [pyx] + [os.path.join(ROOT, d) for d in first.split("sources =")[-1].split()] \
            if "sources" in first else [pyx]
        if not sos or os.path.getmtime(sos[0]) < max(os.path.getmtime(d) for d in deps if os.path.exists(d)):
            return False
    return True
