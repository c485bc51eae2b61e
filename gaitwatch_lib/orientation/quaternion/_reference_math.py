"""Quaternion arithmetic of the readable references (``*_reference.py``), on NumPy arrays.

The same operations as :mod:`~gaitwatch_lib.orientation.quaternion._kernel_math`,
written for reading: a quaternion is an array ``[w, x, y, z]`` (Hamilton,
scalar first, body -> navigation, :mod:`gaitwatch_lib.conventions`).

Examples
--------
>>> import numpy as np
>>> print(qmul(np.array([0.0, 1, 0, 0]), np.array([0.0, 0, 1, 0])).tolist())   # i * j = k
[0.0, 0.0, 0.0, 1.0]
"""

from __future__ import annotations

import math

import numpy as np

#: ``q * CONJ`` is the conjugate of ``q``.
CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def skew(v):
    """The cross-product matrix ``[v x]`` (3, 3)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def qmul(a, b):
    """Hamilton product ``a * b`` (4,)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def step_quat(omega, dt):
    """``exp([0, omega] dt / 2)``: the rotation by ``|omega| dt`` about ``omega`` (4,)."""
    nrm = float(np.linalg.norm(omega))
    if nrm > 1e-12:
        return np.concatenate([[math.cos(0.5 * nrm * dt)], math.sin(0.5 * nrm * dt) / nrm * omega])
    return np.concatenate([[1.0], 0.5 * dt * omega])


def rotmat(q):
    """Rotation matrix (body -> navigation) of the unit quaternion ``q`` (3, 3)."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def box_plus(q, dtheta):
    """``normalise(q * [1, dtheta / 2])``: ``q`` turned by the small body-frame angle ``dtheta``."""
    q = qmul(q, np.concatenate([[1.0], 0.5 * np.asarray(dtheta)]))
    return q / np.linalg.norm(q)


def box_minus(q_a, q_b):
    """Body-frame rotation vector (small-angle) from q_b to q_a."""
    d = qmul(q_b * CONJ, q_a)
    return 2.0 * (1.0 if d[0] >= 0 else -1.0) * d[1:]
