"""pyfusion: the MPU6050 + HMC5883L attitude solver of Jin et al., as one
float C99 module that runs on a Cortex-M3 and is proven from Python.

Conventions: quaternions [w, x, y, z], body to earth; earth frame x = east,
y = magnetic north, z = up; gyro in rad/s; accelerometer and magnetometer in
any unit. See ``Fusion`` for the filter, ``quat_to_euler`` and ``heading``
for outputs.

Calibration (``pyfusion.calib``)::

    cal = pyfusion.fit_ellipsoid(mag_raw, field=1.0, reject=-4096)
    mag = cal.apply(mag_raw); header = cal.to_c_header("PF_CAL_MAG")
    imu = pyfusion.calibrate_imu(gyro_raw, acc_raw, dt_s, mag_raw=mag_raw)  # gyro 3x3, acc
"""
import os as _os

__version__ = "0.1.0"

try:
    from . import _fusion  # noqa: F401  (the C extension: built, or installed)
except ImportError:  # pragma: no cover - exercised by tests/test_packaging.py
    # Python's own message here would be a "partially initialized module
    # (most likely due to a circular import)", which it is not.
    _here = _os.path.dirname(_os.path.abspath(__file__))
    _tree = _os.path.exists(_os.path.join(_os.path.dirname(_here), "csrc", "pf_fusion.c"))
    raise ImportError(
        f"pyfusion: the C extensions are not built in {_here} (pyfusion._fusion is missing)"
        + ("; this is a source tree, which Python imports instead of the installed package when "
           "run from the clone's root: run 'make build' here, or run from another directory"
           if _tree else "")) from None

# Plain submodule imports: aliasing them as _calib / _sensors would rebind
# pyfusion._calib / pyfusion._sensors, the names of the C extensions.
from . import calib, calib_imu, sensors
from .calib import *  # noqa: F401,F403  (calibrate_gyro, fit_sphere, fit_ellipsoid, ...)
from .calib_imu import *  # noqa: F401,F403  (calibrate_imu: gyro 3x3, accelerometer model)
from ._validate import PlausibilityError, PlausibilityWarning
from .fusion import Details, Fusion, Status
from .fixed import FusionFixed  # both modes built with PF_FIXED=1 (pyfusion.fixed)
from .quat import ATAN2_MAX_ERR_RAD, from_scipy, heading, quat_to_euler, to_scipy
from .sensors import *  # noqa: F401,F403  (MPU6050 / HMC5883L register parsing)

__all__ = [
    "Details",
    "Fusion",
    "Status",
    "PlausibilityWarning",
    "PlausibilityError",
    "quat_to_euler",
    "heading",
    "to_scipy",
    "from_scipy",
    "ATAN2_MAX_ERR_RAD",
    *calib.__all__,
    *calib_imu.__all__,
    *sensors.__all__,
]
