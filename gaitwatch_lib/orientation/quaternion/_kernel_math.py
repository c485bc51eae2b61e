"""Quaternion arithmetic shared by the numba kernels of the quaternion filters.

Scalar-argument :func:`numba.njit` helpers (no array allocation), in the
convention of :mod:`gaitwatch_lib.conventions`: Hamilton quaternions, scalar
first ``[w, x, y, z]``, body -> navigation. The readable references
(``*_reference.py``) write the same operations with NumPy arrays.

Examples
--------
>>> print(qmul(0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0))   # i * j = k
(0.0, 0.0, 0.0, 1.0)
"""

from __future__ import annotations

import math

import numba

#: Degrees to radians, the factor every parameter conversion uses.
DEG = math.pi / 180.0


@numba.njit(cache=True)
def qmul(aw, ax, ay, az, bw, bx, by, bz):
    """Hamilton product ``a * b`` of two quaternions given by their components."""
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


@numba.njit(cache=True)
def exp_half(wx, wy, wz, dt):
    """Unit quaternion exp([0, omega] dt / 2): rotation by |omega| dt about omega."""
    n2 = wx * wx + wy * wy + wz * wz
    a2 = 0.25 * n2 * dt * dt  # (half angle)^2
    if a2 < 0.01:
        # half angle below 0.1 rad (1146 deg/s at 100 Hz): the series of cos and sin / x to
        # x^6, whose truncation (x^8 / 40320 < 3e-13) is far below the rounding of a step
        c = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 / 720.0))
        s = 0.5 * dt * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 / 5040.0)))
        return c, s * wx, s * wy, s * wz
    nrm = math.sqrt(n2)
    ang = 0.5 * nrm * dt
    s = math.sin(ang) / nrm
    return math.cos(ang), s * wx, s * wy, s * wz


@numba.njit(cache=True)
def normalized(w, x, y, z):
    """The quaternion divided by its norm (multiplied by the reciprocal of the norm)."""
    s = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    return w * s, x * s, y * s, z * s


@numba.njit(cache=True)
def unit(x, y, z):
    """The 3-vector divided by its norm (multiplied by the reciprocal of the norm)."""
    s = 1.0 / math.sqrt(x * x + y * y + z * z)
    return x * s, y * s, z * s


@numba.njit(cache=True)
def rotmat(w, x, y, z, R):
    """R = rotation matrix (body -> navigation) of the unit quaternion [w, x, y, z]."""
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)
