"""Readable references of :mod:`~gaitwatch_lib.orientation.quaternion.madgwick` (manual section 4.2.2).

Plain NumPy, one sample at a time, with the manual's equation numbers; the
same API and, to rounding, the same result as the numba kernels (the tests
hold them together on a real recording). The translation of the manual's
frames into the project convention is in the ``madgwick`` module docstring:
eq. 4.46-4.57 hold literally with ``q = [q1, q2, q3, q4] = [w, x, y, z]``
and ``a`` the normalised gravity-positive reading
(:mod:`gaitwatch_lib.conventions`).

- :func:`objective`: ``f`` (eq. 4.46 / 4.53) and its Jacobian (eq. 4.48 / 4.54);
- :func:`descend`: the iteration of eq. 4.43 / 4.51;
- :func:`gradient_descent_observation_reference`, :func:`madgwick_orientation_reference`.

Examples
--------
>>> import numpy as np
>>> from gaitwatch_lib.conventions import quat_pitch_deg
>>> acc = np.tile([-0.5, 0.0, np.sqrt(0.75)], (200, 1))
>>> q = madgwick_orientation_reference(np.zeros((200, 3)), acc, 100.0)
>>> print(round(float(quat_pitch_deg(q[-1])), 4))
30.0
"""

from __future__ import annotations

import math

import numpy as np

from gaitwatch_lib.orientation.quaternion._inputs import prepare
from gaitwatch_lib.orientation.quaternion._reference_math import CONJ, qmul, step_quat
from gaitwatch_lib.orientation.quaternion.gyro import initial_quat
from gaitwatch_lib.orientation.quaternion.madgwick import (GradientDescentParams, MadgwickParams,
                                                            observation_inputs)

__all__ = ["objective", "descend", "gradient_descent_observation_reference",
           "madgwick_orientation_reference"]


def objective(q, a, h=None):
    """The residual ``f`` and its Jacobian ``J`` at ``q`` for the unit readings ``a`` (and ``h``).

    Parameters
    ----------
    q : ndarray, shape (4,)
        Unit quaternion ``[q1, q2, q3, q4]``.
    a : ndarray, shape (3,)
        Unit gravity-positive accelerometer reading.
    h : ndarray, shape (3,), optional
        Unit magnetometer reading.

    Returns
    -------
    f : ndarray, shape (3,) or (6,)
        Eq. 4.46 (gravity), followed by eq. 4.49 (magnetic field) with ``h``: eq. 4.53.
    J : ndarray, shape (3, 4) or (6, 4)
        ``df / dq``: eq. 4.48, followed with ``h`` by eq. 4.50 completed with the
        derivatives of its ``b_x (1/2 - q_3^2 - q_4^2)`` terms (eq. 4.54).
    """
    q1, q2, q3, q4 = q
    ax, ay, az = a
    f = [2.0 * (q2 * q4 - q1 * q3) - ax,  # eq. 4.46, F_1
         2.0 * (q1 * q2 + q3 * q4) - ay,  # F_2
         2.0 * (0.5 - q2 * q2 - q3 * q3) - az]  # F_3
    J = [[-2.0 * q3, 2.0 * q4, -2.0 * q1, 2.0 * q2],  # eq. 4.48
         [2.0 * q2, 2.0 * q1, 2.0 * q4, 2.0 * q3],
         [0.0, -4.0 * q2, -4.0 * q3, 0.0]]
    if h is not None:
        hx, hy, hz = h
        m = qmul(qmul(q, np.concatenate([[0.0], h])), q * CONJ)  # eq. 4.55: m = q * h * q^*
        bx = math.sqrt(m[1] * m[1] + m[2] * m[2])  # eq. 4.56
        bz = m[3]  # eq. 4.57
        f += [2.0 * bx * (0.5 - q3 * q3 - q4 * q4) + 2.0 * bz * (q2 * q4 - q1 * q3) - hx,  # eq. 4.49
              2.0 * bx * (q2 * q3 - q1 * q4) + 2.0 * bz * (q1 * q2 + q3 * q4) - hy,
              2.0 * bx * (q1 * q3 + q2 * q4) + 2.0 * bz * (0.5 - q2 * q2 - q3 * q3) - hz]
        J += [[-2.0 * bz * q3, 2.0 * bz * q4,  # eq. 4.50 (first row completed)
               -4.0 * bx * q3 - 2.0 * bz * q1, -4.0 * bx * q4 + 2.0 * bz * q2],
              [-2.0 * bx * q4 + 2.0 * bz * q2, 2.0 * bx * q3 + 2.0 * bz * q1,
               2.0 * bx * q2 + 2.0 * bz * q4, -2.0 * bx * q1 + 2.0 * bz * q3],
              [2.0 * bx * q3, 2.0 * bx * q4 - 4.0 * bz * q2, 2.0 * bx * q1 - 4.0 * bz * q3, 2.0 * bx * q2]]
    return np.array(f), np.array(J)


def descend(q, a, h, step, iterations):
    """``iterations`` steps of eq. 4.43 (eq. 4.51 with ``h``) from ``q``; the step is ``min(step, |f| / 2)``.

    See :func:`~gaitwatch_lib.orientation.quaternion.madgwick.gradient_descent_observation`
    (Notes) for the capped step.
    """
    for _ in range(iterations):
        f, J = objective(q, a, h)
        grad = J.T @ f  # eq. 4.44 / 4.52: grad f = J^T f
        gn = np.linalg.norm(grad)
        if gn < 1e-15:
            break
        mu = min(step, 0.5 * np.linalg.norm(f))
        q = q - mu * grad / gn  # eq. 4.43 / 4.51
        q = q / np.linalg.norm(q)
    return q


def gradient_descent_observation_reference(acc_g, mag=None, q0=None, saturated=None, *,
                                           params: GradientDescentParams = GradientDescentParams()):
    """Readable :func:`~gaitwatch_lib.orientation.quaternion.madgwick.gradient_descent_observation`.

    The same API and arguments (see that function).
    """
    acc, acc_ok, mag, mag_ok, q = observation_inputs(acc_g, mag, q0, saturated)
    use_mag = bool(mag_ok.any())
    out = np.empty((len(acc), 4))
    first = True
    for k in range(len(acc)):
        if acc_ok[k]:  # else: the previous estimate is repeated
            a = acc[k] / np.linalg.norm(acc[k])
            h = mag[k] / np.linalg.norm(mag[k]) if use_mag and mag_ok[k] else None
            # each sample starts from the previous result; the first one has 20 times the steps
            q = descend(q, a, h, params.step, params.iterations * (20 if first else 1))
            first = False
        out[k] = q
    return out


def madgwick_orientation_reference(gyro_rps, acc_g, fs_hz, saturated=None, *,
                                   params: MadgwickParams = MadgwickParams()):
    """Readable :func:`~gaitwatch_lib.orientation.quaternion.madgwick.madgwick_orientation` (same API).

    Per sample: ``q_k = normalise(q_{k-1} * exp(omega dt / 2) - beta dt grad / |grad|)``.
    """
    gyr, acc, fs, _, _, acc_ok, _ = prepare(gyro_rps, acc_g, fs_hz, None, saturated)
    q = initial_quat(acc, acc_ok, fs, params.init_window_s)
    dt, beta = 1.0 / fs, params.beta_rps()
    out = np.empty((len(gyr), 4))
    out[0] = q
    for k in range(1, len(gyr)):
        q = qmul(q, step_quat(gyr[k], dt))  # eq. 4.37, integrated exactly over the sample
        if acc_ok[k]:
            f, J = objective(q, acc[k] / np.linalg.norm(acc[k]))  # eq. 4.46, 4.48
            grad = J.T @ f  # eq. 4.47
            gn = np.linalg.norm(grad)
            if gn > 1e-15:
                q = q - beta * dt * grad / gn  # one step of eq. 4.43, mu = beta dt
        q = q / np.linalg.norm(q)
        out[k] = q
    return out
