"""Orientation of the trunk box from its triaxial sensors, by every quaternion method.

The box (type C unit) has a triaxial accelerometer, gyroscope and
magnetometer; its orientation is estimated with the quaternion methods of
manual section 4.2 (:mod:`gaitwatch_lib.orientation.quaternion`) and with vqf
(:mod:`gaitwatch_lib.orientation.peers`), all in the project's convention
(:mod:`gaitwatch_lib.conventions`), each taken by name from the method
registry (:data:`gaitwatch_lib.orientation.methods.REGISTRY`, family
``"triaxial"``).
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.conventions import quat_to_euler_zyx
from gaitwatch_lib.orientation.methods import REGISTRY, TRIAXIAL
from gaitwatch_lib.orientation.quaternion.madgwick import gradient_descent_observation

#: The registry's quaternion filters (triaxial methods of family ``"quaternion"``), which take ``saturated``.
QUATERNION_METHODS = tuple(name for name, m in REGISTRY[TRIAXIAL].items() if m.family == "quaternion")
#: The registry's vqf method the trunk's ``"vqf-offline"`` is.
VQF_METHOD = "vqf-offline-6d"


def trunk_quaternions(signals, methods=None, with_vqf: bool = True) -> dict:
    """Quaternions (n, 4) of the trunk box per method, from :class:`CalibratedSignals`.

    Parameters
    ----------
    signals : CalibratedSignals
        Calibrated signals (:class:`gaitwatch_lib.device.profile.CalibratedSignals`):
        ``gyro_dps["trunk"]`` (n, 3) deg/s, ``acc_g["trunk"]`` (n, 3)
        gravity-positive g, ``mag_gauss`` (n, 3), ``saturated["trunk/acc"]``
        (n,) bool if present, ``fs_hz``.
    methods : iterable of str, optional
        Names of the registry's quaternion filters (:data:`QUATERNION_METHODS`:
        6D, gyroscope and accelerometer, default parameters); default all.
    with_vqf : bool, default True
        Add ``"vqf-offline"``: the registry's :data:`VQF_METHOD`
        (:func:`~gaitwatch_lib.orientation.peers.vqf_orientation` offline, its defaults).

    Returns
    -------
    dict
        Method name -> quaternions (n, 4) body -> navigation (z down,
        :mod:`gaitwatch_lib.conventions`): the ``methods``, then
        ``"gradient-descent (acc+mag)"`` (the 9D observation of eq. 4.40-4.57
        alone) and, with ``with_vqf``, ``"vqf-offline"``.

    Raises
    ------
    ValueError
        If a method is not a registered quaternion filter.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> n = 300
    >>> sig = SimpleNamespace(fs_hz=100.0, gyro_dps={"trunk": np.zeros((n, 3))},
    ...                       acc_g={"trunk": np.tile([-0.5, 0.0, np.sqrt(0.75)], (n, 1))},
    ...                       mag_gauss=np.tile([0.2, 0.0, 0.4], (n, 1)), saturated={})
    >>> q = trunk_quaternions(sig, methods=["madgwick"], with_vqf=False)
    >>> list(q), round(float(quat_pitch_deg(q["madgwick"][-1])), 4)
    (['madgwick', 'gradient-descent (acc+mag)'], 30.0)
    """
    gyr = np.radians(np.asarray(signals.gyro_dps["trunk"], dtype=float))
    acc = np.asarray(signals.acc_g["trunk"], dtype=float)
    sat = signals.saturated.get("trunk/acc")
    fs = signals.fs_hz
    out = {}
    for name in methods or QUATERNION_METHODS:
        if name not in QUATERNION_METHODS:
            raise ValueError(f"method {name!r}: must be one of {list(QUATERNION_METHODS)}")
        out[name] = REGISTRY[TRIAXIAL][name].function(gyr, acc, fs, saturated=sat)
    out["gradient-descent (acc+mag)"] = gradient_descent_observation(acc, signals.mag_gauss, saturated=sat)
    if with_vqf:
        out["vqf-offline"] = REGISTRY[TRIAXIAL][VQF_METHOD].function(gyr, acc, fs)
    return out


def trunk_angles(quaternions: dict) -> dict:
    """Pitch and roll of every method's quaternions (Z-Y-X angles, :mod:`gaitwatch_lib.conventions`).

    Parameters
    ----------
    quaternions : dict
        Method name -> quaternions (n, 4), as :func:`trunk_quaternions` returns.

    Returns
    -------
    dict
        ``{"pitch": {method: ndarray (n,) deg}, "roll": {method: ndarray (n,) deg}}``.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import euler_zyx_to_quat
    >>> angles = trunk_angles({"m": euler_zyx_to_quat(0.0, 20.0, -5.0)[None, :]})
    >>> print(round(float(angles["pitch"]["m"][0]), 6), round(float(angles["roll"]["m"][0]), 6))
    20.0 -5.0
    """
    pitch, roll = {}, {}
    for name, q in quaternions.items():
        _, p, r = quat_to_euler_zyx(q)
        pitch[name], roll[name] = p, r
    return {"pitch": pitch, "roll": roll}
