"""Independent float64 reference of one step of the robust fusion mode,
pf_robust_update in csrc/pf_robust.c, written from that file's equations
in plain Python floats (float64).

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
float32: gyro-only step; field not finite or zero: E_MAG; no horizontal
field: E_MAG_PARALLEL), the gyro increment clamp, the accelerometer gate and
low-passes, the heading correction, and the slow supervisor (pf_mag_tick on
tick 0, pf_bias_tick on tick PF_ROBUST_SLOW / 2). Not covered: the fast
start (pf_robust_first; ``robust_step`` raises ``FastStart``).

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

# pf_fusion.h / pf_status.h, restated (not imported from the extension).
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
OK, E_GYR, E_ACC, E_MAG, E_MAG_PARALLEL = 0, -2, -3, -4, -5

# float32 constants of pf_robust.c, as the float64 numbers they are.
F32_MAX = float(np.finfo(np.float32).max)
F32_1E_30 = float(np.float32(1.0e-30))      # the |a|^2 and h^2 floors
F32_3_4E38 = float(np.float32(3.4e38))      # acc_hi with rejection disabled
MAG_NEW_GYR2 = float(np.float32(0.121847))  # PF_MAG_NEW_GYR2, (20 deg/s)^2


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


def _clip(x, lim):
    """pf_clip_abs: x clamped to [-lim, lim]."""
    if abs(x) > lim:
        return math.copysign(lim, x)
    return x


def rotation_rows(q):
    """Rows of R(q) (v_E = R v_body) of q normalised, written out from the
    quaternion (not from pf_mat3_from_quat)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = (c / n for c in q)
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
    qw, qx, qy, qz = q
    r = [qw - (qx * h[0] + qy * h[1] + qz * h[2]),
         qx + (qw * h[0] + qy * h[2] - qz * h[1]),
         qy + (qw * h[1] - qx * h[2] + qz * h[0]),
         qz + (qw * h[2] + qx * h[1] - qy * h[0])]
    n = math.sqrt(sum(c * c for c in r))
    return [c / n for c in r]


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


def gref_set(s, c, g2):
    """pf_gref_set: |g|^2 and what derives from it."""
    s["g2"] = g2
    s["k_acc_g"] = c["k_acc"] / math.sqrt(g2)
    th = c["acc_th"]
    s["acc_hi"] = (1.0 + th) * (1.0 + th) * g2
    s["acc_lo"] = (1.0 - th) * (1.0 - th) * g2 if th < 1.0 else 0.0
    if th <= 0.0:
        s["acc_hi"] = F32_3_4E38
        s["acc_lo"] = 0.0


def mag_tick(s, c, flags, h, v, w2, mg):
    """pf_mag_tick: the magnetic disturbance state machine; returns flags."""
    flags &= ~FLAG_MAG_DIST
    if c["mag_th"] <= 0.0:
        s["k_head"] = c["k_mag"]
        return flags
    th = c["mag_th"]
    if mg.lt(abs(h - s["h_ref"]) + abs(v - s["v_ref"]), th * (s["h_ref"] + abs(s["v_ref"]))):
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
    if dist:
        flags |= FLAG_MAG_DIST
        if s["n_mag_rej"] < c["n_mag_max"]:
            s["n_mag_rej"] += 1
            s["k_head"] = 0.0
        else:
            s["k_head"] = 0.5 * c["k_mag"]
        return flags
    s["n_mag_rej"] = s["n_mag_rej"] - 2 if s["n_mag_rej"] > 2 else 0
    s["k_head"] = c["k_mag"]
    return flags


def _rotl32(x, k):
    return ((x << k) | (x >> (32 - k))) & 0xFFFFFFFF


def mag_signature(m):
    """pf_mag_sig: a 16-bit signature of the float32 field's bit patterns."""
    x, y, z = (int(v) for v in np.array(m, np.float32).view(np.uint32))
    h = x ^ _rotl32(y, 11) ^ _rotl32(z, 22)
    return (h ^ (h >> 16)) & 0xFFFF


def mag_stuck(s, c, flags, m, w2, mg):
    """pf_robust_mag_stuck: a field unchanged since the last tick while
    turning, for 4 n_mag_ok ticks (2 s; at least 2), is a fault; returns
    flags."""
    n = min(max(4 * c["n_mag_ok"], 2), 65535)
    sig = mag_signature(m)
    if sig != s["mag_sig"]:
        s["n_mag_stuck"] = 0
    elif not mg.lt(w2, MAG_NEW_GYR2) and s["n_mag_stuck"] < n:
        s["n_mag_stuck"] += 1
    s["mag_sig"] = sig
    if s["n_mag_stuck"] >= n:
        flags |= FLAG_MAG_DIST
        s["k_head"] = 0.0
    return flags


def heading(s, c, flags, r0, r1, r2, m, w, mg):
    """pf_robust_heading: (rate about earth z, flags, parallel, slow_mag)."""
    mx, my = _dot(r0, m), _dot(r1, m)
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
        flags &= ~FLAG_MAG_DUE
        flags = mag_tick(s, c, flags, h2 * rh, _dot(r2, m), _dot(w, w), mg)
        flags = mag_stuck(s, c, flags, m, _dot(w, w), mg)
    rate = s["k_head"] * e
    s["head_rate"] = rate
    s["n_head_hold"] = c["n_head_hold"]
    return rate, flags, False, slow_mag


def bias_tick(s, c, flags, w, w2, dev2, n2a, d, mg):
    """pf_bias_tick: rest detection and the gyro bias; returns flags."""
    ra2 = c["rest_acc"] * s["g2"]
    dt2 = abs(n2a - s["n2a_tick"])
    s["n2a_tick"] = n2a
    if flags & FLAG_SAT_SEEN:
        # a saturated sample since the last tick: nothing learned
        s["n_rest"] = 0
        return flags & ~(FLAG_SAT_SEEN | FLAG_REST)
    if (mg.lt(w2, c["rest_gyr2"]) and mg.lt(dt2, 2.0 * ra2)
            and mg.lt(dev2, c["rest_acc"] * ra2)):
        if s["n_rest"] < c["n_rest"]:
            s["n_rest"] += 1
    else:
        s["n_rest"] = 0
    b = s["bias"]
    if s["n_rest"] >= c["n_rest"]:
        flags |= FLAG_REST
        b = [b[i] + w[i] * c["k_rest"] for i in range(3)]
        gref_set(s, c, s["g2"] + c["k_rest"] * (n2a - s["g2"]))
    else:
        flags &= ~FLAG_REST
        b = [b[i] - d[i] * c["k_bias"] for i in range(3)]
    lim = f32_bits_to_float(c["bias_clip"])
    s["bias"] = [_clip(x, lim) for x in b]
    return flags


def _vec(d):
    return [float(d["x"]), float(d["y"]), float(d["z"])]


def state_from_c(rs):
    """The C robust_state dict with its vectors as lists of float64."""
    s = {k: (float(v) if isinstance(v, float) else v) for k, v in rs.items()}
    s["bias"] = _vec(rs["bias"])
    s["corr"] = _vec(rs["corr"])
    return s


def robust_step(q, rs, rc, flags, half_dt_s, gyr, acc, mag=None, use_mag=True, slow=8):
    """One pf_robust_update from the C state (q, robust_state `rs` as the
    C dict or as returned here, robust_coef `rc`, flags, half_dt_s).

    Returns a dict: status, q (list [w, x, y, z]), rs (the new robust state,
    vectors as lists), flags, margin (smallest relative distance of a
    threshold decision taken at this step; inf if none), slow_mag /
    slow_bias (whether the supervisor halves ran), acc_gate ("low" / "high"
    when |a|^2 is outside the gate, "" inside). Raises FastStart when
    the C code would take the fast-start path instead."""
    c = rc
    s = state_from_c(rs) if isinstance(rs["bias"], dict) else copy.deepcopy(rs)
    q = [float(x) for x in q]
    g = [float(x) for x in gyr]
    a = [float(x) for x in acc]
    m = [float(x) for x in mag] if (use_mag and mag is not None) else None
    mg = _Margin()
    out = dict(status=OK, q=q, rs=s, flags=flags, margin=math.inf, slow_mag=False,
               slow_bias=False, acc_gate="")

    if not _finite(g):
        out["status"] = E_GYR
        return out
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

    # eq. (7)-(8): bias removed, last step's correction added
    w = [g[i] - s["bias"][i] for i in range(3)]
    q = gyro_step(q, [w[i] + s["corr"][i] for i in range(3)], half_dt_s)
    out["q"] = q
    if not acc_ok:
        # gyro-only step: no bias learning, not rest; a valid field still
        # corrects the heading through the tilt the gyro carries
        s["corr"] = [0.0, 0.0, 0.0]
        flags &= ~FLAG_REST
        slow_mag = False
        if mag_ok and (flags & FLAG_HEADING):
            r0, r1, r2 = rotation_rows(q)
            if s["tick"] == 0:
                flags |= FLAG_MAG_DUE
            s["tick"] = (s["tick"] + 1) % slow
            cz, flags, _, slow_mag = heading(s, c, flags, r0, r1, r2, m, w, mg)
            s["corr"] = [r2[i] * cz for i in range(3)]
        out.update(status=st, flags=flags, margin=mg.value, slow_mag=slow_mag)
        return out
    r0, r1, r2 = rotation_rows(q)
    slow_mag = False
    if s["tick"] == 0:
        flags |= FLAG_MAG_DUE  # due on tick 0, runs on the next sample with a field
    slow_bias = s["tick"] == slow // 2
    s["tick"] = (s["tick"] + 1) % slow

    # inclination: the earth-frame horizontal acceleration, low-passed twice
    ax, ay = _dot(r0, a), _dot(r1, a)
    dx, dy = ax - s["lp1x"], ay - s["lp1y"]
    ce = [0.0, 0.0, 0.0]
    flags &= ~FLAG_ACC_DIST
    b = c["b_lp"]
    outside = mg.gt(n2a, s["acc_hi"]) or mg.lt(n2a, s["acc_lo"])
    s["lp1x"] += b * dx
    s["lp1y"] += b * dy
    s["lp2x"] += b * (s["lp1x"] - s["lp2x"])
    s["lp2y"] += b * (s["lp1y"] - s["lp2y"])
    out["acc_gate"] = "low" if n2a < s["acc_lo"] else ("high" if outside else "")
    if outside and s["n_acc_rej"] < c["n_acc_max"]:
        s["n_acc_rej"] += 1
        flags |= FLAG_ACC_DIST
    else:
        if s["n_acc_rej"] > 0:
            s["n_acc_rej"] -= 1
        ce[0] = _clip(s["k_acc_g"] * s["lp2y"], c["k_acc"])
        ce[1] = _clip(-s["k_acc_g"] * s["lp2x"], c["k_acc"])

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

    # R^T cE: the correction rate in the body frame, for the next step
    d = [r0[i] * ce[0] + r1[i] * ce[1] + r2[i] * ce[2] for i in range(3)]
    s["corr"] = d
    if slow_bias:
        lim = 0.25 * c["k_acc"]
        small = mg.lt(abs(ce[0]), lim) and mg.lt(abs(ce[1]), lim)
        # only the inclination part of the correction is integrated
        di = [r0[i] * ce[0] + r1[i] * ce[1] for i in range(3)]
        flags = bias_tick(s, c, flags, w, _dot(w, w), dx * dx + dy * dy, n2a,
                          di if small else [0.0, 0.0, 0.0], mg)
    out.update(status=st, flags=flags, margin=mg.value, slow_mag=slow_mag,
               slow_bias=slow_bias)
    return out

