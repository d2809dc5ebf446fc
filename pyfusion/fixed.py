"""The fixed-point build: ``FusionFixed`` and the Euler / heading helpers of
``pyfusion._fusion_fx``, the C module compiled with ``PF_FIXED=1``
(csrc/pf_config.h), which is what a Cortex-M3 or any ARM core without FPU
runs by default.

Same API and conventions as :class:`pyfusion.Fusion` (both modes) and
:func:`pyfusion.quat_to_euler` / :func:`pyfusion.heading`; only the
arithmetic inside the C updates differs (integer internals:
csrc/pf_paper_fx.c for the paper mode, csrc/pf_robust_fx.c for the robust
mode, csrc/pf_euler_fx.c; docs/design.md), within 1e-4 deg of a float64
reference per update and with the float build's statuses for every input.
"""
from __future__ import annotations

from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _fusion_fx
from .fusion import Fusion
from .quat import euler_of, heading_of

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

    def _make_core(self) -> Any:
        f: Any = self  # the settings Fusion keeps (pyfusion/fusion.py)
        m = _fusion_fx.MODE_ROBUST if f._mode == "robust" else _fusion_fx.MODE_PAPER
        dt_s, alpha, incl = f._params
        return _fusion_fx.FusionCore(dt_s, alpha, incl, mode=m, **f._tuning)


def quat_to_euler_fixed(q: ArrayLike, degrees: bool = False) -> NDArray[np.float64]:
    """:func:`pyfusion.quat_to_euler` computed by the fixed-point code
    (``pf_euler_fx_from_quat``); NaN for a quaternion that is not finite or
    has |q|^2 > 1.5 (it must be unit)."""
    return euler_of(_fusion_fx, q, degrees)


def heading_fixed(q: ArrayLike, degrees: bool = False) -> Union[float, NDArray[np.float64]]:
    """:func:`pyfusion.heading` computed by the fixed-point code."""
    return heading_of(_fusion_fx, q, degrees)
