"""The fixed-point build: ``FusionFixed`` and the Euler / heading helpers of
``pyfusion._fusion_fx``, the C module compiled with ``PF_FIXED=1``
(csrc/pf_config.h), which is what a Cortex-M3 or any ARM core without FPU
runs by default.

Same API and conventions as :class:`pyfusion.Fusion` (both modes) and
:func:`pyfusion.quat_to_euler` / :func:`pyfusion.heading`; only the
arithmetic inside the C updates differs (integer internals:
csrc/pf_fusion_fx.c for the paper mode, csrc/pf_robust_fx.c for the robust
mode, csrc/pf_euler_fx.c), within 1e-4 deg of a float64 reference per
update and with the float build's statuses for every input.
"""
import numpy as np

from . import _fusion_fx
from .fusion import Fusion
from .quat import _rows

__all__ = ["FusionFixed", "quat_to_euler_fixed", "heading_fixed"]


class FusionFixed(Fusion):
    """:class:`pyfusion.Fusion` running the fixed-point updates: same
    arguments, modes and defaults (``mode="robust"`` unless alpha or
    ``mode="paper"`` is given), same methods and statuses.

    >>> f = FusionFixed(dt_s=0.005)
    >>> f.mode
    'robust'
    >>> FusionFixed(0.005, 0.01, mode="paper").mode
    'paper'
    """

    def _make_core(self):
        m = _fusion_fx.MODE_ROBUST if self._mode == "robust" else _fusion_fx.MODE_PAPER
        return _fusion_fx.FusionCore(*self._params, mode=m, **self._tuning)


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
