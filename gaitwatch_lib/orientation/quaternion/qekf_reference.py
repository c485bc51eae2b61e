"""Readable reference of the quaternion EKF (:mod:`~gaitwatch_lib.orientation.quaternion.qekf`).

:func:`quaternion_ekf_reference` has the API of
:func:`~gaitwatch_lib.orientation.quaternion.qekf.quaternion_ekf` and, to
rounding, its result (the tests hold them together on a real recording):
plain NumPy, one sample at a time, with the manual's equation numbers
(section 4.2.3, eq. 4.73-4.80). Like the kernel it carries the 4x4
covariance ``P = Xi(q) C Xi(q)^T / 4`` of the manual's state ``q`` as the
3x3 body-frame angle covariance ``C`` (see ``quaternion_ekf``, Notes), so
every 4x4 equation below appears in its 3x3 tangent form. Quaternions follow
:mod:`gaitwatch_lib.conventions`.

Examples
--------
>>> import numpy as np
>>> from gaitwatch_lib.conventions import quat_pitch_deg
>>> acc = np.tile([-0.5, 0.0, np.sqrt(0.75)], (300, 1))
>>> q = quaternion_ekf_reference(np.zeros((300, 3)), acc, 100.0)
>>> print(round(float(quat_pitch_deg(q[-1])), 4))
30.0
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.orientation.quaternion._reference_math import CONJ, qmul, rotmat, step_quat
from gaitwatch_lib.orientation.quaternion.madgwick_reference import descend
from gaitwatch_lib.orientation.quaternion.qekf import QuaternionEkfParams, qekf_inputs

__all__ = ["quaternion_ekf_reference"]


def _symmetric_from_upper(M):
    """The symmetric matrix with the upper triangle of ``M`` (as the kernel keeps it)."""
    return np.triu(M) + np.triu(M, 1).T


def quaternion_ekf_reference(gyro_rps, acc_g, fs_hz, mag=None, saturated=None, *,
                             params: QuaternionEkfParams = QuaternionEkfParams()):
    """Readable :func:`~gaitwatch_lib.orientation.quaternion.qekf.quaternion_ekf` (same API).

    See that function for the arguments, the result and the equations.
    """
    gyr, gyr_ok, acc, acc_ok, mag, mag_ok, use_mag, q, c = qekf_inputs(
        gyro_rps, acc_g, fs_hz, mag, saturated, params)
    dt, I3 = c.dt, np.eye(3)
    C = c.p0_var * I3  # P_0 = Xi C Xi^T / 4: init_error_deg about every axis
    out = np.empty((len(gyr), 4))
    out[0] = q
    for k in range(1, len(gyr)):
        # ---- time update, eq. 4.73 with f of eq. 4.78: q^- = A_k q = q * delta, where
        # delta = [1, dt w / 2] for the manual's first-order A_k (eq. 4.79-4.80, completed)
        # and the exact exp(w dt / 2) by default
        w = gyr[k]
        delta = np.concatenate([[1.0], 0.5 * dt * w]) if c.euler else step_quat(w, dt)
        d2 = delta @ delta  # |delta|^2: A_k scales P by it (1 for the exact transition)
        q = qmul(q, delta)
        q = q / np.linalg.norm(q)
        # eq. 4.74: P^- = A P A^T + W Q W^T, i.e. C^- = |delta|^2 R_d^T C R_d + dt^2 sigma^2 I
        # with R_d the rotation of delta and W = -dt/2 Xi(q); a NaN rate (zero) 1e4 sigma^2
        Rd = rotmat(delta / np.sqrt(d2))
        var = c.var_gyro if gyr_ok[k] else c.var_gyro * 1e4
        C = _symmetric_from_upper(d2 * (Rd.T @ (C @ Rd))) + dt * dt * var * I3
        if not acc_ok[k]:
            out[k] = q
            continue
        # ---- measurement: the gradient-descent quaternion (eq. 4.51) started at q^-, with the
        # sign of q^- (q and -q are the same rotation); H = I
        um = use_mag and mag_ok[k]
        h = mag[k] / np.linalg.norm(mag[k]) if um else None
        z = descend(q, acc[k] / np.linalg.norm(acc[k]), h, c.step, c.iterations)
        if z @ q < 0.0:
            z = -z
        # innovation z - h(q^-) of eq. 4.76 in the tangent space: 2 Xi(q)^T (z - q) = 2 vec(q^* z)
        e = 2.0 * qmul(q * CONJ, z)[1:]
        # R = Xi Sigma Xi^T / 4, Sigma = var_obs I, and without a magnetometer var_yaw about
        # the vertical v = R(q)^T e_z (gravity does not observe yaw)
        v = rotmat(q)[2]
        extra = 0.0 if um else c.var_yaw - c.var_obs
        Sigma = c.var_obs * I3 + extra * np.outer(v, v)
        K = C @ np.linalg.inv(C + Sigma)  # eq. 4.75: K = P^- (P^- + R)^-1, a true inverse
        dtheta = K @ e
        q = qmul(q, np.concatenate([[1.0], 0.5 * dtheta]))  # eq. 4.76: q + K (z - q) ...
        q = q / np.linalg.norm(q)  # ... normalised
        C = _symmetric_from_upper(C - K @ C)  # eq. 4.77: P = (I - K H) P^-
        out[k] = q
    return out
