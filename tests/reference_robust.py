"""Independent float64 reference of one step of the robust fusion mode,
pf_robust_update in csrc/pf_robust.c (with the supervisor of
csrc/pf_robust_tick.c), written from those files' equations in plain Python
floats (float64).

Nothing is shared with the C module: the inputs are the state the C filter
exposes (``FusionCore.quat()``, ``.robust_state``, ``.robust_coef``,
``.flags``, ``.half_dt_s``), read before the step; the output is the state
after it, computed exactly (up to float64 rounding) by the C source's
formulas, so that the float32 C path and the Q30 fixed-point path can both
be held against it sample by sample.

Covered: the regular path (the filter initialised: TILT and GREF set, and
HEADING and REF for a 9-axis step with a usable field), 9- and 6-axis steps,
the statuses and the in-band handling of unusable samples (gyro not finite:
attitude held; accelerometer not finite, zero, or its square overflowing
float32: gyro-only step, with the heading still corrected by a valid field;
field not finite or zero: E_MAG; no horizontal field: E_MAG_PARALLEL), the
gyro rail flag, the gyro model (bias, scale), the increment clamp, the
inclination loop (its low-pass, the slower rate while still, the lower gain
at rest, the |a| flag), the heading correction with the field's age rotated out,
the loops' speed-up for the rate and after the fast start, the reported
attitude predicted ahead (``quat_out``), and the slow supervisor (the field
tick on tick 0: the heading gain after a fast start, disturbance state
machine, stuck sensor, the field's age; the bias tick on tick
PF_ROBUST_SLOW / 2: the accelerometer's turn to the state's time for point
samples, the speed-up, rest test, rest averages, the tilt set at
a rest's start from the accelerometer's mean, the gyro model in motion). Not covered: the fast start (pf_robust_first; ``robust_step``
raises ``FastStart``).

Decisions the C code takes on float32 values (threshold comparisons) are
taken here on float64 values; the two can differ only when the compared
quantities are within float32 rounding of each other. ``robust_step``
reports, as ``margin``, the smallest relative distance of any such
comparison at this step, so a caller can tell a real disagreement from a
decision on the knife's edge.

Quaternions are [w, x, y, z], body to earth (pf_fusion.h).
"""
import copy
import math

import numpy as np

# pf_fusion.h / pf_robust.h / pf_status.h, restated (not imported from the
# extension).
FLAG_TILT = 1
FLAG_HEADING = 2
FLAG_REF = 4
FLAG_REST = 8
FLAG_ACC_DIST = 16
FLAG_MAG_DIST = 32
FLAG_GREF = 64
FLAG_MAG_DUE = 128
FLAG_GYR_SAT = 256
FLAG_SAT_SEEN = 512
FLAG_NO_BIAS = 1024
FLAG_HEAD_OFF = 2048
FLAG_HEAD_HALF = 4096
FLAG_STILL = 8192
OK, E_GYR, E_ACC, E_MAG, E_MAG_PARALLEL = 0, -2, -3, -4, -5

# float32 constants of pf_robust.c / pf_robust_tick.h, as the float64
# numbers they are.
F32_MAX = float(np.finfo(np.float32).max)
F32_1E_30 = float(np.float32(1.0e-30))      # the |a|^2 and h^2 floors
MAG_NEW_GYR2 = float(np.float32(0.121847))  # PF_MAG_NEW_GYR2, (20 deg/s)^2
STILL_RATE = 0.25                           # PF_STILL_RATE
SCALE_TAU_S = 300.0                         # PF_SCALE_TAU_S
SCALE_W0 = float(np.float32(0.2))           # PF_SCALE_W0
SCALE_MAX = float(np.float32(0.05))         # PF_SCALE_MAX
DELAY_TAU_S = 200.0                         # PF_DELAY_TAU_S
DELAY_MAX_S = float(np.float32(0.05))       # PF_DELAY_MAX_S
REST_FORGET_S = 100.0                       # PF_REST_FORGET_S
SNAP_SIN2 = float(np.float32(3.0459e-4))    # PF_SNAP_SIN2, sin^2(1 deg)
BOOST_MAX = 8.0                             # PF_BOOST_MAX
GYR_SCALE_TOL = 0.03                        # PF_GYR_SCALE_TOL
HEAD_GAIN_MAX = 48.0                        # PF_HEAD_GAIN_MAX
BOOST_TILT_RAD = 0.00872665                 # PF_BOOST_TILT_RAD
ACC_DEV_TAU_S = 0.5                         # PF_ACC_DEV_TAU_S
ACC_DEV_NOISE = 2.0                         # PF_ACC_DEV_NOISE
MAG_DEV_TAU_S = 2.0                         # PF_MAG_DEV_TAU_S
MAG_DEV_MAX = 1.0e4                         # PF_MAG_DEV_MAX


class FastStart(Exception):
    """The step would run pf_robust_first (filter not yet initialised)."""


def f32_bits_to_float(bits):
    """The float32 whose bit pattern is `bits` (coef bias_clip), as float64."""
    return float(np.array([bits], np.uint32).view(np.float32)[0])


def _finite(v):
    return all(math.isfinite(x) for x in v)


def _overflows_f32(x):
    return not (abs(x) <= F32_MAX)


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _clip(x, lim):
    """pf_clip_abs: x clamped to [-lim, lim]."""
    if abs(x) > lim:
        return math.copysign(lim, x)
    return x


def _qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return [aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw]


def _qnorm(q):
    n = math.sqrt(sum(c * c for c in q))
    return [c / n for c in q]


def rotation_rows(q):
    """Rows of R(q) (v_E = R v_body) of q normalised, written out from the
    quaternion (not from pf_att_matrix)."""
    w, x, y, z = _qnorm(q)
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def clamp_unit(h):
    """pf_clamp_unit: the increment cut to unit length; a component the
    float32 C code would hold as +-Inf keeps its sign (and only those
    count), NaN components are dropped."""
    v = [0.0 if x != x else x for x in h]
    if any(_overflows_f32(x) for x in v):
        v = [math.copysign(1.0, x) if _overflows_f32(x) else 0.0 for x in v]
    n = math.sqrt(_dot(v, v))
    if n == 0.0:
        return [0.0, 0.0, 0.0]
    return [x / n for x in v]


def gyro_step(q, w_corr, half_dt_s):
    """eq. (7)-(8) as pf_robust_update runs them: h = (w + corr) dt / 2
    (clamped to unit length beyond), q (x) [1, h], normalised."""
    h = [x * half_dt_s for x in w_corr]
    if not (_dot(h, h) <= 1.0) or any(_overflows_f32(x) for x in h):
        h = clamp_unit(h)
    return _qnorm(_qmul(q, [1.0, h[0], h[1], h[2]]))


class _Margin:
    """The smallest relative distance of a float decision to its threshold."""

    def __init__(self):
        self.value = math.inf

    def lt(self, a, b):
        """a < b, recording how close the call was."""
        scale = max(abs(a), abs(b))
        if scale > 0.0:
            self.value = min(self.value, abs(a - b) / scale)
        return a < b

    def gt(self, a, b):
        return self.lt(b, a)


def _tick_s(c):
    """The supervisor's period: the init's (coef tick_s), also in a step with
    its own period."""
    return c["tick_s"]


def gref_set(s, c, g2):
    """pf_robust_gref_set: |g|^2 and the gain in use per unit of
    acceleration."""
    s["g2"] = g2
    s["k_acc_g"] = s["k_acc_w"] / math.sqrt(g2)


def _f32_bits(x):
    return int(np.array([x], np.float32).view(np.uint32)[0])


def near_g(c, n2a, g2):
    """pf_robust_near_g: |a|^2 and g^2 as float32 bit patterns closer than
    rest_a2_bits."""
    return abs(_f32_bits(n2a) - _f32_bits(g2)) < c["rest_a2_bits"]


def k_head(s, flags):
    """pf_robust_k_head: the heading gain the supervisor decided."""
    if flags & FLAG_HEAD_OFF:
        return 0.0
    return 0.5 * s["k_head"] if flags & FLAG_HEAD_HALF else s["k_head"]


def head_gain(s, c, flags, dist):
    """pf_robust_head_gain; returns flags."""
    flags &= ~(FLAG_HEAD_OFF | FLAG_HEAD_HALF)
    if dist:
        flags |= FLAG_MAG_DIST
        if s["n_mag_rej"] < c["n_mag_max"]:
            s["n_mag_rej"] += 1
            flags |= FLAG_HEAD_OFF
        else:
            # half gain, divided by the disturbance's size when above 1
            flags |= FLAG_HEAD_HALF
            if s["mag_dev2"] > 1.0:
                s["k_head"] /= s["mag_dev2"]
        return flags
    s["n_mag_rej"] = s["n_mag_rej"] - 2 if s["n_mag_rej"] > 2 else 0
    return flags


def mag_dev(s, c, dev, lim):
    """pf_robust_mag_dev: (dev / lim)^2, at most MAG_DEV_MAX, low-passed
    over MAG_DEV_TAU_S into mag_dev2."""
    r = dev * dev / (lim * lim) if dev * dev < MAG_DEV_MAX * lim * lim else MAG_DEV_MAX
    s["mag_dev2"] += min(_tick_s(c) / MAG_DEV_TAU_S, 1.0) * (r - s["mag_dev2"])


def mag_tick(s, c, flags, h, v, w2, mg):
    """pf_robust_mag_tick: the heading gain after a fast start and for the
    rate, then the magnetic disturbance state machine."""
    t = _tick_s(c)
    kh = c["k_mag"]
    if s["head_n"] * t * c["k_mag"] < 1.0:
        s["head_n"] += 1.0
        kh = 1.0 / (s["head_n"] * t) if s["head_n"] * t > 0.0 else math.inf
        if not (kh > c["k_mag"]) or _overflows_f32(kh):
            kh = c["k_mag"]
        elif kh > HEAD_GAIN_MAX:
            kh = max(c["k_mag"], HEAD_GAIN_MAX)
    s["k_head"] = max(kh, c["k_mag"] * s["beta"])
    flags &= ~FLAG_MAG_DIST
    if c["mag_th"] <= 0.0:
        return flags & ~(FLAG_HEAD_OFF | FLAG_HEAD_HALF)
    th = c["mag_th"]
    dev, lim = abs(h - s["h_ref"]) + abs(v - s["v_ref"]), th * (s["h_ref"] + abs(s["v_ref"]))
    mag_dev(s, c, dev, lim)
    if mg.lt(dev, lim):
        if s["n_mag_ok"] < c["n_mag_ok"]:
            s["n_mag_ok"] += 1
        else:
            s["h_ref"] += c["k_ref"] * (h - s["h_ref"])
            s["v_ref"] += c["k_ref"] * (v - s["v_ref"])
    else:
        s["n_mag_ok"] = 0
    dist = s["n_mag_ok"] < c["n_mag_ok"]
    if mg.lt(abs(h - s["h_new"]) + abs(v - s["v_new"]), th * (s["h_new"] + abs(s["v_new"]))):
        if not mg.lt(w2, MAG_NEW_GYR2) and s["n_mag_new"] < c["n_mag_new"]:
            s["n_mag_new"] += 1
        s["h_new"] += c["k_ref"] * (h - s["h_new"])
        s["v_new"] += c["k_ref"] * (v - s["v_new"])
        if dist and s["n_mag_new"] >= c["n_mag_new"]:
            s["h_ref"] = s["h_new"]
            s["v_ref"] = s["v_new"]
            s["n_mag_ok"] = c["n_mag_ok"]
            dist = False
    else:
        s["n_mag_new"] = 0
        s["h_new"] = h
        s["v_new"] = v
    return head_gain(s, c, flags, dist)


def _rotl32(x, k):
    return ((x << k) | (x >> (32 - k))) & 0xFFFFFFFF


def mag_signature(m):
    """pf_mag_sig: an 8-bit signature of the float32 field's bit patterns."""
    x, y, z = (int(v) for v in np.array(m, np.float32).view(np.uint32))
    h = x ^ _rotl32(y, 11) ^ _rotl32(z, 22)
    h ^= h >> 16
    return (h ^ (h >> 8)) & 0xFF


def mag_stuck(s, c, flags, m, w2, mg):
    """pf_robust_mag_stuck: a field unchanged since the last tick while
    turning, for 4 n_mag_ok ticks (2 s; 2 to 255), is a fault."""
    n = min(max(4 * c["n_mag_ok"], 2), 255)
    sig = mag_signature(m)
    if sig != s["mag_sig"]:
        s["n_mag_stuck"] = 0
    elif not mg.lt(w2, MAG_NEW_GYR2) and s["n_mag_stuck"] < n:
        s["n_mag_stuck"] += 1
    s["mag_sig"] = sig
    if s["n_mag_stuck"] >= n:
        flags = (flags | FLAG_MAG_DIST | FLAG_HEAD_OFF) & ~FLAG_HEAD_HALF
    return flags


def delay_tick(s, c, flags, mx, my, ux, uy):
    """pf_robust_delay_tick: the field sample's age from the heading
    innovation while the body turns."""
    h2 = mx * mx + my * my
    if flags & (FLAG_HEAD_OFF | FLAG_NO_BIAS) or not my > 0.0 or not h2 >= F32_1E_30:
        return
    phi = (my * ux - mx * uy) / h2
    if _overflows_f32(phi * phi) or phi != phi:
        return
    k = min(_tick_s(c) / DELAY_TAU_S, 1.0)
    s["delay_pow"] += k * (phi * phi - s["delay_pow"])
    s["mag_delay"] -= k * (mx / math.sqrt(h2)) * phi / (s["delay_pow"] + 1.0)
    s["mag_delay"] = min(max(s["mag_delay"], 0.0), DELAY_MAX_S)


def heading(s, c, flags, r0, r1, r2, m, w, mg):
    """pf_robust_heading: (rate about earth z, flags, parallel, slow_mag)."""
    dw = [s["mag_delay"] * x for x in w]
    mc = list(m)
    if all(abs(x) < 0.25 for x in dw):  # beyond, the sample is taken as it is
        cr = _cross(m, dw)
        mc = [m[i] + cr[i] for i in range(3)]
    mx, my = _dot(r0, mc), _dot(r1, mc)
    h2 = mx * mx + my * my
    if _overflows_f32(h2) or mg.lt(h2, F32_1E_30):
        s["n_head_hold"] = 0
        return 0.0, flags, True, False
    rh = 1.0 / math.sqrt(h2)
    if my >= 0.0:
        e = mx * rh
    else:
        e = 1.0 if mx >= 0.0 else -1.0
    slow_mag = bool(flags & FLAG_MAG_DUE)
    if slow_mag:
        w2 = _dot(w, w)
        flags &= ~FLAG_MAG_DUE
        flags = mag_tick(s, c, flags, h2 * rh, _dot(r2, mc), w2, mg)
        flags = mag_stuck(s, c, flags, m, w2, mg)
        u = _cross(m, w)
        delay_tick(s, c, flags, mx, my, _dot(r0, u), _dot(r1, u))
    rate = k_head(s, flags) * e
    s["head_rate"] = rate
    s["n_head_hold"] = c["n_head_hold"]
    return rate, flags, False, slow_mag


def to_up(v):
    """pf_att_to_up: the smallest rotation of the unit v onto earth z."""
    w = 1.0 + v[2]
    if w < 1.0e-6:
        return [0.0, 1.0, 0.0, 0.0]
    return _qnorm([w, v[1], -v[0], 0.0])


def snap(s, q, acc, rows, mg):
    """pf_robust_snap: the tilt set from the accelerometer at a rest's
    start when they disagree by more than 1 deg; returns the attitude."""
    ae = [_dot(r, acc) for r in rows]
    n2 = _dot(ae, ae)
    if not mg.gt(ae[0] * ae[0] + ae[1] * ae[1], SNAP_SIN2 * n2):
        return q
    n = math.sqrt(n2)
    s["lpx"] = s["lpy"] = 0.0
    s["corr"] = [0.0, 0.0, 0.0]
    return _qnorm(_qmul(to_up([x / n for x in ae]), q))


def motion_tick(s, c, q, w, r0, r1, cex, cey):
    """pf_robust_motion_tick: the bias against R(q_lp) and the scale."""
    t = _tick_s(c)
    kl, ks = min(0.5 * c["k_acc"] * t, 1.0), min(t / SCALE_TAU_S, 1.0)
    if _overflows_f32(_dot(r0, w) ** 2 + _dot(r1, w) ** 2):
        return
    ql = s["q_lp"]
    if sum(a * b for a, b in zip(q, ql)) < 0.0:
        q = [-x for x in q]
    ql = [ql[i] + kl * (q[i] - ql[i]) for i in range(4)]
    s["q_lp"] = ql
    ux, uy = _dot(r0, w), _dot(r1, w)
    s["sr_x"] += kl * (ux - s["sr_x"])
    s["sr_y"] += kl * (uy - s["sr_y"])
    s["sr_pow"] += ks * (s["sr_x"] ** 2 + s["sr_y"] ** 2 - s["sr_pow"])
    if c["k_bias"] <= 0.0 or s["flags_still"]:
        return  # also while the gyro reports no rotation
    lw, lx, ly, lz = ql
    ww, xx, yy, zz = lw * lw, lx * lx, ly * ly, lz * lz
    d = [(ww + xx - yy - zz) * cex + 2 * (lx * ly + lw * lz) * cey,
         2 * (lx * ly - lw * lz) * cex + (ww - xx + yy - zz) * cey,
         2 * (lx * lz + lw * ly) * cex + 2 * (ly * lz - lw * lx) * cey]
    s["bias"] = [s["bias"][i] - c["k_bias"] * d[i] for i in range(3)]
    s["scale"] -= ks * (s["sr_x"] * cex + s["sr_y"] * cey) / (s["sr_pow"] + SCALE_W0 * SCALE_W0)
    s["scale"] = _clip(s["scale"], SCALE_MAX)


def boost(s, c, acc, w2, mg):
    """pf_robust_boost: the loops' speed-up for the tick's mean rate (w2
    its square), while |a| stays as close to |g| as at rest; returns the
    tick sample's | |a|^2 / g^2 - 1 |."""
    t = _tick_s(c)
    r = GYR_SCALE_TOL / (BOOST_TILT_RAD * c["k_acc"])
    x = w2 * r * r
    a2 = _dot(acc, acc)
    dv = abs(a2 / s["g2"] - 1.0) if not _overflows_f32(a2) else math.inf
    if not dv <= 1.0e30 or _overflows_f32(dv):
        dv = 1.0e30
    s["acc_dev"] += min(t / ACC_DEV_TAU_S, 1.0) * (dv - s["acc_dev"])
    beta = 1.0
    if mg.lt(s["acc_dev"], ACC_DEV_NOISE * s["acc_noise"]) and x >= 0.0:
        beta = math.sqrt(1.0 + x) if mg.lt(x, BOOST_MAX * BOOST_MAX - 1.0) else BOOST_MAX
    if s["start_t"] < 1.0e29:
        # the start-up: at least the rate 1 / t since the fast start (the
        # running mean), until that is below k_acc
        s["start_t"] += t
        bs = 1.0 / (s["start_t"] * c["k_acc"])
        if mg.lt(bs, 1.0):
            s["start_t"] = 1.0e30
        elif bs > beta and mg.lt(dv, 2.0 * c["rest_acc"]):
            beta = min(bs, BOOST_MAX)
    s["beta"] = beta
    s["k_acc_w"] = c["k_acc"] * beta
    s["b_w"] = min(c["b_lp"] * beta, 1.0)
    gref_set(s, c, s["g2"])
    return dv


def bias_tick(s, c, flags, q, w, acc, rows, cex, cey, mg, slow=8):
    """pf_robust_bias_tick: the speed-up, rest and the gyro model; returns
    (flags, q)."""
    da = [acc[i] - s["acc_tick"][i] for i in range(3)]
    dev2 = _dot(da, da)
    was_rest = bool(flags & FLAG_REST)
    w2 = _dot(w, w)
    if c["delay_half_s"] != 0.0:
        # point samples: the earth-frame part of a x h, h = w dt / 2, into
        # the low-pass once a tick for its PF_ROBUST_SLOW samples
        h = [x * c["half_dt_s"] for x in w]
        d2 = _dot(h, h)
        mg.lt(d2, 1.0)  # the decision's margin
        if d2 <= 1.0:  # |h| <= 1 only
            t = _cross(acc, h)
            nb = min(slow * min(c["b_lp"] * s["beta"], 1.0), 1.0)
            r0, r1 = rows[0], rows[1]
            s["lpx"] += nb * _dot(r0, t)
            s["lpy"] += nb * _dot(r1, t)
    dv = boost(s, c, acc, w2, mg)
    flags &= ~FLAG_STILL
    if mg.lt(w2, c["rest_gyr2"]):
        flags |= FLAG_STILL
    if flags & FLAG_SAT_SEEN:
        s["n_rest"] = 0
        s["acc_tick"] = list(acc)
        return flags & ~(FLAG_SAT_SEEN | FLAG_REST), q
    a2 = _dot(acc, acc)
    about_g = not mg.lt(a2, 0.5 * s["g2"]) and not mg.gt(a2, 2.0 * s["g2"])
    if mg.lt(w2, c["rest_gyr2"]) and mg.lt(dev2, c["rest_acc"] ** 2 * s["g2"]) and about_g:
        if s["n_rest"] < c["n_rest"]:
            s["n_rest"] += 1
        # the mean of the rest-like ticks' samples
        s["acc_tick"] = [s["acc_tick"][i] + da[i] / (s["n_rest"] + 1) for i in range(3)]
    else:
        s["n_rest"] = 0
        s["acc_tick"] = list(acc)
    if s["n_rest"] >= c["n_rest"]:
        flags |= FLAG_REST
        s["acc_noise"] += min(_tick_s(c) / ACC_DEV_TAU_S, 1.0) * (dv - s["acc_noise"])
        if not was_rest:
            q = snap(s, q, s["acc_tick"], rows, mg)
            s["rest_n"] = min(s["rest_n"], float(c["n_rest"]))
        if c["k_rest"] > 0.0:
            if s["rest_n"] * c["k_rest"] < 1.0:
                s["rest_n"] += 1.0
            k = max(1.0 / s["rest_n"], c["k_rest"])
            s["bias"] = [s["bias"][i] + k * w[i] for i in range(3)]
            gref_set(s, c, s["g2"] + k * (_dot(acc, acc) - s["g2"]))
    else:
        flags &= ~FLAG_REST
        s["rest_n"] -= s["rest_n"] * (_tick_s(c) / REST_FORGET_S)
        if not flags & FLAG_NO_BIAS:
            s["flags_still"] = bool(flags & FLAG_STILL)
            motion_tick(s, c, q, w, rows[0], rows[1], cex, cey)
            del s["flags_still"]
    lim = f32_bits_to_float(c["bias_clip"])
    s["bias"] = [_clip(x, lim) for x in s["bias"]]
    return flags, q


def _scale_z(s, r2, w):
    """The scale's part about earth z; 0 when float32 would not hold it."""
    d = _dot(r2, w)
    z = s["scale"] * d
    return 0.0 if _overflows_f32(d) or _overflows_f32(z) or z != z else z


def _vec(d):
    return [float(d["x"]), float(d["y"]), float(d["z"])]


def _quat(d):
    return [float(d["w"]), float(d["x"]), float(d["y"]), float(d["z"])]


def state_from_c(rs):
    """The C robust_state dict with its vectors and quaternions as lists of
    float64 (the attitude itself is passed to robust_step apart)."""
    s = {k: (float(v) if isinstance(v, float) else v) for k, v in rs.items()}
    for k in ("bias", "corr", "gyr", "acc_tick"):
        s[k] = _vec(rs[k])
    s["q_lp"] = _quat(rs["q_lp"])
    s.pop("q", None)
    return s


def robust_step(q, rs, rc, flags, half_dt_s, gyr, acc, mag=None, use_mag=True, slow=8):
    """One pf_robust_update from the C state (q, robust_state `rs` as the
    C dict or as returned here, robust_coef `rc`, flags, half_dt_s).

    Returns a dict: status, q (list [w, x, y, z]), q_out (the attitude
    reported, pf_robust_quat_out: q predicted ahead), rs (the new robust state,
    vectors as lists), flags, margin (smallest relative distance of a
    threshold decision taken at this step; inf if none), slow_mag /
    slow_bias (whether the supervisor halves ran). Raises FastStart when
    the C code would take the fast-start path instead."""
    c = dict(rc)
    c["half_dt_s"] = half_dt_s
    s = state_from_c(rs) if isinstance(rs["bias"], dict) else copy.deepcopy(rs)
    q = [float(x) for x in q]
    g = [float(x) for x in gyr]
    a = [float(x) for x in acc]
    m = [float(x) for x in mag] if (use_mag and mag is not None) else None
    mg = _Margin()
    out = dict(status=OK, q=q, rs=s, flags=flags, margin=math.inf, slow_mag=False,
               slow_bias=False)

    if not _finite(g):
        # held, the reported attitude too: the last gyro sample is kept
        out.update(status=E_GYR, q_out=quat_out(q, s, rc))
        return out
    s["gyr"] = list(g)
    # pf_robust_gyr_sat: the rail test, 0.97 gyr_range_rad_s (coef gyr_sat)
    if any(not (abs(x) < f32_bits_to_float(c["gyr_sat"])) for x in g):
        flags = (flags | FLAG_GYR_SAT | FLAG_SAT_SEEN) & ~FLAG_REST
    else:
        flags &= ~FLAG_GYR_SAT
    out["flags"] = flags
    n2a = _dot(a, a)
    # float32 |a|^2: Inf beyond the float32 range, and the 1e-30 floor
    acc_ok = _finite(a) and not _overflows_f32(n2a) and not mg.lt(n2a, F32_1E_30)
    st = OK
    mag_ok = False
    if use_mag:
        mag_ok = _finite(m) and any(x != 0.0 for x in m)
        if not mag_ok:
            st = E_MAG
    if not acc_ok:
        st = E_ACC
    if acc_ok and ((~flags & (FLAG_TILT | FLAG_GREF)) or
                   (mag_ok and (~flags & (FLAG_HEADING | FLAG_REF)))):
        raise FastStart()

    # eq. (7)-(8): the gyro model (bias removed, rate times 1 - scale) and
    # last step's correction added
    w = [g[i] - s["bias"][i] for i in range(3)]
    w = [x - s["scale"] * x for x in w]
    q = gyro_step(q, [w[i] + s["corr"][i] for i in range(3)], half_dt_s)
    out["q"] = q
    if not acc_ok:
        # gyro-only step: nothing learned, not rest; a valid field still
        # corrects the heading through the tilt the gyro carries
        flags &= ~FLAG_REST
        r0, r1, r2 = rotation_rows(q)
        cz = _scale_z(s, r2, w)
        slow_mag = False
        if mag_ok and (flags & FLAG_HEADING):
            if s["tick"] == 0:
                flags |= FLAG_MAG_DUE
            s["tick"] = (s["tick"] + 1) % slow
            rate, flags, _, slow_mag = heading(s, c, flags, r0, r1, r2, m, w, mg)
            cz += rate
        s["corr"] = [r2[i] * cz for i in range(3)]
        out.update(status=st, flags=flags, margin=mg.value, slow_mag=slow_mag,
                   q_out=quat_out(q, s, rc))
        return out
    r0, r1, r2 = rotation_rows(q)
    slow_mag = False
    if s["tick"] == 0:
        flags |= FLAG_MAG_DUE  # due on tick 0, runs on the next sample with a field
    slow_bias = s["tick"] == slow // 2
    s["tick"] = (s["tick"] + 1) % slow

    # inclination: the earth-frame horizontal acceleration, low-passed
    ax, ay = _dot(r0, a), _dot(r1, a)
    flags &= ~FLAG_ACC_DIST
    if mg.gt(n2a, c["acc_hi"] * s["g2"]) or mg.lt(n2a, c["acc_lo"] * s["g2"]):
        flags |= FLAG_ACC_DIST
    # still: the loop slower (b and k); at rest, on a sample with the
    # rest's |a|, k only (critically damped)
    bl, kg = min(c["b_lp"] * s["beta"], 1.0), s["k_acc_g"]
    if flags & (FLAG_STILL | FLAG_REST):
        kg *= STILL_RATE
        if not (flags & FLAG_REST and near_g(c, n2a, s["g2"])):
            bl *= STILL_RATE
    s["lpx"] += bl * (ax - s["lpx"])
    s["lpy"] += bl * (ay - s["lpy"])
    ce = [_clip(kg * s["lpy"], s["k_acc_w"]), _clip(-kg * s["lpx"], s["k_acc_w"]), 0.0]

    # heading: the horizontal field turned towards +y, about earth z only
    if mag_ok:
        ce[2], flags, par, slow_mag = heading(s, c, flags, r0, r1, r2, m, w, mg)
        if par:
            st = E_MAG_PARALLEL
    elif use_mag:
        s["n_head_hold"] = 0  # a bad field: no heading correction
    elif s["n_head_hold"] > 0:
        # 6-axis step between field samples: the last heading correction
        s["n_head_hold"] -= 1
        ce[2] = s["head_rate"]
    # the scale's part about earth z given back
    ce[2] += _scale_z(s, r2, w)

    # R^T cE: the correction rate in the body frame, for the next step
    s["corr"] = [r0[i] * ce[0] + r1[i] * ce[1] + r2[i] * ce[2] for i in range(3)]
    if slow_bias:
        lim = 0.25 * s["k_acc_w"]
        small = mg.lt(abs(ce[0]), lim) and mg.lt(abs(ce[1]), lim)
        flags, q = bias_tick(s, c, flags, q, w, a, (r0, r1, r2),
                             ce[0] if small else 0.0, ce[1] if small else 0.0, mg, slow)
        out["q"] = q
    out.update(status=st, flags=flags, margin=mg.value, slow_mag=slow_mag,
               slow_bias=slow_bias, q_out=quat_out(q, s, rc))
    return out


def quat_out(q, s, c):
    """pf_robust_quat_out: q turned by the last gyro sample through the gyro
    model over the prediction time, q (x) [1, w lead / 2] normalised (the
    gyro step's increment, gyro_step, with lead / 2 for dt / 2); c the
    coefficients as the init left them (the read-out takes the init's
    period, also after a step with its own)."""
    lead_half = float(c["delay_half_s"]) - 0.5 * float(c["half_dt_s"])
    if not lead_half > 0.0:
        return list(q)
    w = [s["gyr"][i] - s["bias"][i] for i in range(3)]
    w = [x - s["scale"] * x for x in w]
    return gyro_step(q, w, lead_half)
