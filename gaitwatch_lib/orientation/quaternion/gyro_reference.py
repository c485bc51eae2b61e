"""Readable references of :mod:`~gaitwatch_lib.orientation.quaternion.gyro` (manual section 4.2.1).

Plain NumPy, one sample at a time, with the manual's equation numbers; the
same API and, to rounding, the same result as the numba kernels (the tests
hold them together on a real recording). Quaternions follow
:mod:`gaitwatch_lib.conventions`.

Examples
--------
>>> import numpy as np
>>> from gaitwatch_lib.conventions import quat_pitch_deg
>>> gyro = np.tile([0.0, np.radians(10.0), 0.0], (101, 1))  # 10 deg/s about Y
>>> print(round(float(quat_pitch_deg(integrate_gyro_quat_reference(gyro, 100.0)[-1])), 6))
10.0
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.orientation.quaternion._inputs import prepare
from gaitwatch_lib.orientation.quaternion._reference_math import qmul, step_quat
from gaitwatch_lib.orientation.quaternion.gyro import GyroIntegrationParams, initial_quat, integration_inputs

__all__ = ["integrate_gyro_quat_reference", "gyro_integration_orientation_reference"]


def _integrate(gyr, dt, q, euler):
    """Propagate ``q`` (4,) with every row of ``gyr`` after the first; returns (n, 4)."""
    out = np.empty((len(gyr), 4))
    out[0] = q
    for k in range(1, len(gyr)):
        omega = gyr[k]
        if euler:
            # eq. 4.38-4.39: q_k = q_{k-1} + dt/2 q_{k-1} * [0, omega_k] (the derivative of
            # eq. 4.37 times dt), normalised afterwards
            q = q + 0.5 * dt * qmul(q, np.concatenate([[0.0], omega]))
        else:
            # eq. 4.37 integrated exactly for a rate constant over the sample:
            # q_k = q_{k-1} * [cos(|w| dt / 2), sin(|w| dt / 2) w / |w|]
            q = qmul(q, step_quat(omega, dt))
        q = q / np.linalg.norm(q)
        out[k] = q
    return out


def integrate_gyro_quat_reference(gyro_rps, fs_hz, q0=None, method="exact"):
    """Readable :func:`~gaitwatch_lib.orientation.quaternion.gyro.integrate_gyro_quat` (same API).

    See that function for the arguments, result and equations.
    """
    gyr, fs, q = integration_inputs(gyro_rps, fs_hz, q0, method)
    return _integrate(gyr, 1.0 / fs, q, method == "euler")


def gyro_integration_orientation_reference(gyro_rps, acc_g, fs_hz, saturated=None, *,
                                           params: GyroIntegrationParams = GyroIntegrationParams()):
    """Readable :func:`~gaitwatch_lib.orientation.quaternion.gyro.gyro_integration_orientation`.

    The same API (see that function); the start is the accelerometer's tilt.
    """
    gyr, acc, fs, _, _, acc_ok, _ = prepare(gyro_rps, acc_g, fs_hz, None, saturated)
    q0 = initial_quat(acc, acc_ok, fs, params.init_window_s)
    return _integrate(gyr, 1.0 / fs, q0, params.method == "euler")
