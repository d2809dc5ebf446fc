"""The fixed-point build of the paper mode: ``FusionFixed`` and the Euler /
heading helpers of ``pyfusion._fusion_fx``, the C module compiled with
``PF_FIXED=1`` (csrc/pf_config.h).

Same API and conventions as :class:`pyfusion.Fusion` in ``mode="paper"``
and :func:`pyfusion.quat_to_euler` / :func:`pyfusion.heading`; only the
arithmetic inside the C updates differs (Q30 integers, csrc/pf_fusion_fx.c
and csrc/pf_euler_fx.c), which is what a Cortex-M3 without FPU runs with
that option. The robust mode has no fixed-point path yet.
"""
import numpy as np

from . import _fusion_fx
from .fusion import Fusion
from .quat import _rows

__all__ = ["FusionFixed", "quat_to_euler_fixed", "heading_fixed"]


class FusionFixed(Fusion):
    """:class:`pyfusion.Fusion` in the paper mode, running the fixed-point
    updates. ``FusionFixed(dt_s, alpha=0.01, inclination_rad=None)``."""

    def __init__(self, dt_s, alpha=0.01, inclination_rad=None):
        super().__init__(dt_s, alpha, inclination_rad, mode="paper")

    def _make_core(self):
        return _fusion_fx.FusionCore(*self._params, mode=_fusion_fx.MODE_PAPER)

    def __repr__(self):
        return f"FusionFixed(dt_s={self.dt_s!r}, alpha={self.alpha!r})"


def quat_to_euler_fixed(q, degrees=False):
    """:func:`pyfusion.quat_to_euler` computed by the fixed-point code
    (``pf_euler_fx_from_quat``); NaN for a quaternion that is not finite or
    has |q|^2 > 1.5 (it must be unit)."""
    arr, single = _rows(q)
    out = np.empty((arr.shape[0], 3), np.float32)
    _fusion_fx.euler_from_quat(arr, out)
    res = out.astype(np.float64)
    if degrees:
        res = np.degrees(res)
    return res[0] if single else res


def heading_fixed(q, degrees=False):
    """:func:`pyfusion.heading` computed by the fixed-point code."""
    arr, single = _rows(q)
    out = np.empty(arr.shape[0], np.float32)
    _fusion_fx.euler_heading(arr, out)
    res = out.astype(np.float64)
    if degrees:
        res = np.degrees(res)
    return res[0] if single else res
