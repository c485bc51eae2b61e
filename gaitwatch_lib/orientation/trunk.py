"""Orientation of the trunk box from its triaxial sensors, by every quaternion method.

The box (type C unit) has a triaxial accelerometer, gyroscope and
magnetometer; its orientation is estimated with the quaternion methods of
manual section 4.2 (:mod:`gaitwatch_lib.orientation.quaternion.filters`) and with vqf
(:mod:`gaitwatch_lib.orientation.peers`), all in the project's convention
(:mod:`gaitwatch_lib.conventions`).
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.conventions import quat_to_euler_zyx
from gaitwatch_lib.orientation.peers import vqf_orientation
from gaitwatch_lib.orientation.quaternion.filters import QUATERNION_FILTERS, gradient_descent_observation


def trunk_quaternions(signals, methods=None, with_vqf: bool = True) -> dict:
    """Quaternions (n, 4) of the trunk box per method, from :class:`CalibratedSignals`.

    Methods: the keys of :data:`~gaitwatch_lib.orientation.quaternion.filters.QUATERNION_FILTERS`
    (6D: gyroscope and accelerometer), ``"gradient-descent (acc+mag)"`` (the
    9D observation of eq. 4.40-4.57 alone) and ``"vqf-offline"``.
    """
    gyr = np.radians(np.asarray(signals.gyro_dps["trunk"], dtype=float))
    acc = np.asarray(signals.acc_g["trunk"], dtype=float)
    sat = signals.saturated.get("trunk/acc")
    fs = signals.fs_hz
    out = {}
    for name in methods or QUATERNION_FILTERS:
        if name not in QUATERNION_FILTERS:
            raise ValueError(f"method {name!r}: must be one of {list(QUATERNION_FILTERS)}")
        out[name] = QUATERNION_FILTERS[name](gyr, acc, fs, saturated=sat)
    out["gradient-descent (acc+mag)"] = gradient_descent_observation(acc, signals.mag_gauss, saturated=sat)
    if with_vqf:
        out["vqf-offline"] = vqf_orientation(gyr, acc, fs, offline=True)
    return out


def trunk_angles(quaternions: dict) -> dict:
    """``{"pitch": {method: deg}, "roll": {method: deg}}`` (Z-Y-X angles, conventions module)."""
    pitch, roll = {}, {}
    for name, q in quaternions.items():
        _, p, r = quat_to_euler_zyx(q)
        pitch[name], roll[name] = p, r
    return {"pitch": pitch, "roll": roll}
