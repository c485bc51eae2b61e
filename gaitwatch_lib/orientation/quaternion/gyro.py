"""Orientation from the gyroscope alone (manual section 4.2.1, eq. 4.37-4.39), and the start tilt.

- :func:`integrate_gyro_quat`: eq. 4.37 integrated exactly (exponential map
  per step) or by the manual's first-order step (eq. 4.38-4.39);
- :func:`gyro_integration_orientation`: the same started at the
  accelerometer's tilt, the ``"gyro-integration"`` entry of
  :data:`~gaitwatch_lib.orientation.quaternion.registry.QUATERNION_FILTERS`
  (parameters :class:`GyroIntegrationParams`);
- :func:`tilt_quat_from_acc`, :func:`initial_quat`: the start orientation every
  filter of the package uses.

Quaternions follow :mod:`gaitwatch_lib.conventions` (Hamilton, scalar first,
body -> navigation, z down). The readable reference is
:mod:`~gaitwatch_lib.orientation.quaternion.gyro_reference`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from gaitwatch_lib import _checks
from gaitwatch_lib.orientation.quaternion._inputs import (prepare, propagation_method,
                                                           unit_quaternion_arg)
from gaitwatch_lib.orientation.quaternion._kernel_math import exp_half, normalized, qmul

__all__ = ["GyroIntegrationParams", "integrate_gyro_quat", "gyro_integration_orientation",
           "tilt_quat_from_acc", "initial_quat"]


@dataclass(frozen=True)
class GyroIntegrationParams:
    """Parameters of :func:`gyro_integration_orientation`.

    Attributes
    ----------
    method : {'exact', 'euler'}, default 'exact'
        Propagation of eq. 4.37 (see :func:`integrate_gyro_quat`).
    init_window_s : float, default 0.1
        The start orientation is the tilt of the mean valid accelerometer
        over this first window (s, >= 0; at least one sample).

    Raises
    ------
    ValueError
        If a value is out of range (the message names the field).

    Examples
    --------
    >>> GyroIntegrationParams(init_window_s=0.5).init_window_s
    0.5
    """

    method: str = "exact"
    init_window_s: float = 0.1

    def __post_init__(self):
        _checks.store_checked(self, propagation_method, "method")
        _checks.store_checked(self, _checks.nonnegative, "init_window_s")


def tilt_quat_from_acc(acc_g):
    """Quaternion of zero yaw whose pitch and roll match a gravity-positive reading.

    Parameters
    ----------
    acc_g : array_like, shape (3,)
        Gravity-positive accelerometer (g), see :mod:`gaitwatch_lib.conventions`.

    Returns
    -------
    ndarray, shape (4,)
        ``q = qy(pitch) * qx(roll)`` with ``pitch = atan2(-a_x, hypot(a_y, a_z))``
        and ``roll = atan2(a_y, a_z)`` (:func:`conventions.trunk_pitch_roll_from_acc_deg`).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> print(round(float(quat_pitch_deg(tilt_quat_from_acc([-0.5, 0, np.sqrt(0.75)]))), 6))
    30.0
    """
    a = np.asarray(acc_g, dtype=float)
    pitch = math.atan2(-a[0], math.hypot(a[1], a[2]))
    roll = math.atan2(a[1], a[2])
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    return np.array([cr * cp, sr * cp, cr * sp, -sr * sp])


def initial_quat(acc, acc_ok, fs_hz, init_window_s):
    """Start orientation: the tilt of the mean valid accelerometer over the first window.

    Parameters
    ----------
    acc : ndarray, shape (n, 3)
        Gravity-positive accelerometer (g).
    acc_ok : ndarray of bool, shape (n,)
        The rows that may be used.
    fs_hz : float
        Sampling rate (Hz).
    init_window_s : float
        Window length (s); at least one sample.

    Returns
    -------
    ndarray, shape (4,)
        :func:`tilt_quat_from_acc` of the mean of the valid rows of the window.

    Raises
    ------
    ValueError
        If the window holds no valid row.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> acc = np.array([[-0.5, 0.0, np.sqrt(0.75)], [np.nan, 0, 0], [0.0, 0.0, 1.0]])  # 30, -, 0 deg
    >>> q0 = initial_quat(acc, np.array([True, False, True]), 100.0, 0.02)   # the first 2 samples
    >>> print(round(float(quat_pitch_deg(q0)), 6))
    30.0
    """
    m = max(1, int(round(init_window_s * fs_hz)))
    sel = acc_ok[:m]
    if not sel.any():
        raise ValueError(
            f"cannot initialise the orientation: the first {m} samples ({init_window_s} s at "
            f"{fs_hz} Hz) contain no valid accelerometer sample; at least one finite, unsaturated, "
            f"non-zero acc_g sample is needed there (or pass q0)")
    return tilt_quat_from_acc(acc[:m][sel].mean(axis=0))


@numba.njit(cache=True)
def _k_gyro(gyr, dt, q0, euler):
    n = gyr.shape[0]
    out = np.empty((n, 4))
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = w, x, y, z
    for k in range(1, n):
        gx, gy, gz = gyr[k, 0], gyr[k, 1], gyr[k, 2]
        if euler:
            h = 0.5 * dt
            dw, dx, dy, dz = qmul(w, x, y, z, 0.0, gx, gy, gz)
            w, x, y, z = normalized(w + h * dw, x + h * dx, y + h * dy, z + h * dz)
        else:
            sw, sx, sy, sz = exp_half(gx, gy, gz, dt)
            w, x, y, z = normalized(*qmul(w, x, y, z, sw, sx, sy, sz))
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = w, x, y, z
    return out


def integration_inputs(gyro_rps, fs_hz, q0, method):
    """Checked inputs of :func:`integrate_gyro_quat` (shared with its reference).

    Returns ``(gyr, fs, q0)``: the rate (n, 3) with its NaN rows zeroed, the rate in Hz and
    the unit start quaternion (identity by default).
    """
    gyr = _checks.array_n3("gyro_rps", gyro_rps)
    fs = _checks.sampling_rate("fs_hz", fs_hz)
    if gyr.shape[0] < 1:
        raise ValueError("gyro_rps is empty: at least 1 sample is needed")
    propagation_method("method", method)
    gyr = np.ascontiguousarray(np.where(np.isfinite(gyr).all(axis=1)[:, None], gyr, 0.0))
    if q0 is None:
        return gyr, fs, np.array([1.0, 0.0, 0.0, 0.0])
    return gyr, fs, unit_quaternion_arg("q0", q0)


def integrate_gyro_quat(gyro_rps, fs_hz, q0=None, method="exact"):
    """Orientation from the gyroscope alone (manual eq. 4.37-4.39).

    Parameters
    ----------
    gyro_rps : array_like, shape (n, 3)
        Body-frame angular rate in rad/s (see :mod:`gaitwatch_lib.conventions`);
        a row with a NaN is treated as zero rate.
    fs_hz : float
        Sampling rate in Hz (> 0).
    q0 : array_like, shape (4,), optional
        Orientation at sample 0 (body -> navigation, scalar first); default
        identity.
    method : {'exact', 'euler'}, default 'exact'
        ``'exact'``: the exponential map per step. ``'euler'``: the manual's
        first-order update (eq. 4.38-4.39) followed by normalisation, for
        teaching.

    Returns
    -------
    ndarray, shape (n, 4)
        ``q[0] = q0``; ``q[k]`` propagated from ``q[k-1]`` with ``gyro_rps[k]``.

    Notes
    -----
    Eq. 4.37, ``q_dot = 0.5 q * [0, omega]``, holds unchanged for the
    project's body -> navigation quaternion (package docstring). For a rate
    constant over a step ``dt = 1/fs_hz`` its exact solution is

    .. math:: q_k = q_{k-1} \\otimes [\\cos(|\\omega| dt/2),\\;
              \\sin(|\\omega| dt/2)\\, \\omega/|\\omega|]

    and the manual's eq. 4.38, ``q_k = q_{k-1} + 0.5 dt q_{k-1} * [0, omega]``,
    is its first-order Taylor approximation (not unit norm; its angle error
    per step is ``(|omega| dt)^3 / 12`` after normalisation).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> gyro = np.tile([0.0, np.radians(10.0), 0.0], (101, 1))  # 10 deg/s about Y
    >>> q = integrate_gyro_quat(gyro, 100.0)
    >>> print(round(float(quat_pitch_deg(q[-1])), 6))   # 1 s: nose up 10 deg
    10.0
    """
    gyr, fs, q = integration_inputs(gyro_rps, fs_hz, q0, method)
    return _k_gyro(gyr, 1.0 / fs, q, method == "euler")


def gyro_integration_orientation(gyro_rps, acc_g, fs_hz, saturated=None, *,
                                 params: GyroIntegrationParams = GyroIntegrationParams()):
    """Gyro integration (eq. 4.37-4.39) started at the accelerometer's tilt.

    Parameters
    ----------
    gyro_rps : array_like, shape (n, 3)
        Body-frame rate in rad/s (see :mod:`gaitwatch_lib.conventions`); n >= 2.
    acc_g : array_like, shape (n, 3)
        Gravity-positive accelerometer in g, used only for the start tilt.
    fs_hz : float
        Sampling rate in Hz (> 0).
    saturated : array_like of bool, shape (n,), optional
        True where the accelerometer must not be used.
    params : GyroIntegrationParams, default GyroIntegrationParams()
        Propagation method and start window.

    Returns
    -------
    ndarray, shape (n, 4)
        Quaternions body -> navigation (z down); yaw starts at zero.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> acc = np.tile([-0.5, 0.0, np.sqrt(0.75)], (101, 1))   # nose up 30 deg
    >>> gyro = np.tile([0.0, np.radians(10.0), 0.0], (101, 1))
    >>> print(round(float(quat_pitch_deg(gyro_integration_orientation(gyro, acc, 100.0)[-1])), 6))
    40.0
    """
    gyr, acc, fs, _, _, acc_ok, _ = prepare(gyro_rps, acc_g, fs_hz, None, saturated)
    q0 = initial_quat(acc, acc_ok, fs, params.init_window_s)
    return _k_gyro(gyr, 1.0 / fs, q0, params.method == "euler")
