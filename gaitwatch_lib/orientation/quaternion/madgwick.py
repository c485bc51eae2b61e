"""Orientation from the accelerometer (+ magnetometer), manual section 4.2.2, and Madgwick's filter.

- :func:`gradient_descent_observation`: the gradient-descent acc (+mag)
  observation of eq. 4.40-4.57, per sample (parameters
  :class:`GradientDescentParams`);
- :func:`madgwick_orientation`: Madgwick's filter, gyro propagation plus one
  normalised gradient step of eq. 4.43 per sample (parameters
  :class:`MadgwickParams`), the ``"madgwick"`` entry of
  :data:`~gaitwatch_lib.orientation.quaternion.registry.QUATERNION_FILTERS`;
- :func:`gd_gradient`, :func:`gd_solve`: the numba kernels of eq. 4.43-4.57,
  shared with :mod:`~gaitwatch_lib.orientation.quaternion.qekf`.

The readable references are in
:mod:`~gaitwatch_lib.orientation.quaternion.madgwick_reference`.

Translation of the manual's equations into the project convention
----------------------------------------------------------------
The manual (eq. 4.37-4.57, after Madgwick) writes the orientation as
``S_E q`` / ``E_S q`` and the Earth gravity reference as ``d = [0, 0, 1]``
with the accelerometer reading ``s = a`` (specific force, z up). Its
propagation ``q_dot = 0.5 q * [0, omega]`` (eq. 4.37) and its residual
``f = q^* * d * q - s = R(q)^T d - s`` (eq. 4.42) are the body -> navigation
forms, so the manual's quaternion is this project's ``q`` unchanged
(:mod:`gaitwatch_lib.conventions`). The reference ``d = [0, 0, 1]`` is "up"
for the manual's specific force and "down" for our gravity-positive reading
in our z-down frame: the two sign flips cancel, so eq. 4.46 and its Jacobian
4.48 hold literally with ``q = [q1, q2, q3, q4] = [w, x, y, z]`` and ``a``
our (normalised) gravity-positive reading. The magnetic reference
``b = [b_x, 0, b_z]`` of eq. 4.49-4.57 is then a north-east-down field
(``b_z > 0`` in the northern hemisphere) and the navigation x axis of a 9D
estimate points to magnetic north. (Eq. 4.45 carries a stray ``+ 2 d_x``
term in its first row; eq. 4.49 and 4.53, which are used here, do not.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from gaitwatch_lib import _checks
from gaitwatch_lib.orientation.quaternion._inputs import (magnetometer, positive_integer, prepare,
                                                           saturation_mask, unit_quaternion_arg, valid_rows)
from gaitwatch_lib.orientation.quaternion._kernel_math import DEG, exp_half, normalized, qmul, unit
from gaitwatch_lib.orientation.quaternion.gyro import initial_quat, tilt_quat_from_acc

__all__ = ["GradientDescentParams", "MadgwickParams", "gradient_descent_observation",
           "madgwick_orientation"]


@dataclass(frozen=True)
class GradientDescentParams:
    """Parameters of :func:`gradient_descent_observation` (eq. 4.43 / 4.51).

    Attributes
    ----------
    step : float, default 0.1
        Largest step ``mu`` of eq. 4.43 (quaternion units, > 0); the step
        taken is ``min(step, |f| / 2)`` (see the function's Notes).
    iterations : int, default 10
        Gradient steps per sample (>= 1); the first sample gets 20 times as
        many.

    Raises
    ------
    ValueError
        If a value is out of range (the message names the field).

    Examples
    --------
    >>> GradientDescentParams(iterations=3)
    GradientDescentParams(step=0.1, iterations=3)
    """

    step: float = 0.1
    iterations: int = 10

    def __post_init__(self):
        _checks.store_checked(self, _checks.positive, "step")
        _checks.store_checked(self, positive_integer, "iterations")


@dataclass(frozen=True)
class MadgwickParams:
    """Parameters of :func:`madgwick_orientation`.

    Attributes
    ----------
    gyro_error_dps : float, default 2.0
        Madgwick's "gyroscope measurement error" ``omega_beta`` in deg/s (>= 0);
        ``beta = sqrt(3/4) omega_beta`` (Madgwick 2010, eq. 50). 2 deg/s is
        a typical uncalibrated-bias figure for MEMS gyroscopes.
    init_window_s : float, default 0.1
        The start orientation is the tilt of the mean accelerometer over
        this first window (s, >= 0; at least one sample).

    Raises
    ------
    ValueError
        If a value is out of range (the message names the field).

    Examples
    --------
    >>> print(round(MadgwickParams().beta_rps(), 6))   # sqrt(3/4) * 2 deg/s in rad/s
    0.03023
    """

    gyro_error_dps: float = 2.0
    init_window_s: float = 0.1

    def __post_init__(self):
        _checks.store_checked(self, _checks.nonnegative, "gyro_error_dps", "init_window_s")

    def beta_rps(self) -> float:
        """Madgwick's gain ``beta = sqrt(3/4) omega_beta`` in rad/s."""
        return math.sqrt(0.75) * self.gyro_error_dps * DEG


# --------------------------------------------------------------------------
# 4.2.2 gradient-descent observation
# --------------------------------------------------------------------------

@numba.njit(cache=True)
def gd_gradient(q1, q2, q3, q4, ax, ay, az, hx, hy, hz, use_mag):
    """Gradient J^T f (eq. 4.44/4.52) and |f|; a, h unit vectors; b_x, b_z from eq. 4.55-4.57."""
    # f for gravity, eq. 4.46, and J of eq. 4.48
    f1 = 2.0 * (q2 * q4 - q1 * q3) - ax
    f2 = 2.0 * (q1 * q2 + q3 * q4) - ay
    f3 = 2.0 * (0.5 - q2 * q2 - q3 * q3) - az
    g1 = -2.0 * q3 * f1 + 2.0 * q2 * f2
    g2 = 2.0 * q4 * f1 + 2.0 * q1 * f2 - 4.0 * q2 * f3
    g3 = -2.0 * q1 * f1 + 2.0 * q4 * f2 - 4.0 * q3 * f3
    g4 = 2.0 * q2 * f1 + 2.0 * q3 * f2
    fn2 = f1 * f1 + f2 * f2 + f3 * f3
    if use_mag:
        # eq. 4.55: m = q * h * q^*  (h in the navigation frame)
        t0, t1, t2, t3 = qmul(q1, q2, q3, q4, 0.0, hx, hy, hz)
        _, m2, m3, m4 = qmul(t0, t1, t2, t3, q1, -q2, -q3, -q4)
        bx = math.sqrt(m2 * m2 + m3 * m3)  # eq. 4.56
        bz = m4  # eq. 4.57
        # f for the magnetic field, eq. 4.49, and J of eq. 4.50
        f4 = 2.0 * bx * (0.5 - q3 * q3 - q4 * q4) + 2.0 * bz * (q2 * q4 - q1 * q3) - hx
        f5 = 2.0 * bx * (q2 * q3 - q1 * q4) + 2.0 * bz * (q1 * q2 + q3 * q4) - hy
        f6 = 2.0 * bx * (q1 * q3 + q2 * q4) + 2.0 * bz * (0.5 - q2 * q2 - q3 * q3) - hz
        g1 += -2.0 * bz * q3 * f4 + (-2.0 * bx * q4 + 2.0 * bz * q2) * f5 + 2.0 * bx * q3 * f6
        g2 += 2.0 * bz * q4 * f4 + (2.0 * bx * q3 + 2.0 * bz * q1) * f5 + (2.0 * bx * q4 - 4.0 * bz * q2) * f6
        g3 += (-4.0 * bx * q3 - 2.0 * bz * q1) * f4 + (2.0 * bx * q2 + 2.0 * bz * q4) * f5 \
            + (2.0 * bx * q1 - 4.0 * bz * q3) * f6
        g4 += (-4.0 * bx * q4 + 2.0 * bz * q2) * f4 + (-2.0 * bx * q1 + 2.0 * bz * q3) * f5 + 2.0 * bx * q2 * f6
        fn2 += f4 * f4 + f5 * f5 + f6 * f6
    return g1, g2, g3, g4, math.sqrt(fn2)


@numba.njit(cache=True)
def gd_solve(q1, q2, q3, q4, ax, ay, az, hx, hy, hz, use_mag, step, iterations):
    """Iterate eq. 4.43/4.51 from q; the step is min(step, |f|/2) (see gradient_descent_observation)."""
    for _ in range(iterations):
        g1, g2, g3, g4, fn = gd_gradient(q1, q2, q3, q4, ax, ay, az, hx, hy, hz, use_mag)
        gn = math.sqrt(g1 * g1 + g2 * g2 + g3 * g3 + g4 * g4)
        if gn < 1e-15:
            break
        mu = min(step, 0.5 * fn) / gn
        q1, q2, q3, q4 = normalized(q1 - mu * g1, q2 - mu * g2, q3 - mu * g3, q4 - mu * g4)
    return q1, q2, q3, q4


@numba.njit(cache=True)
def _k_gd_obs(acc, acc_ok, mag, mag_ok, use_mag, q0, step, iterations, first_iterations):
    n = acc.shape[0]
    out = np.empty((n, 4))
    q1, q2, q3, q4 = q0[0], q0[1], q0[2], q0[3]
    first = True
    for k in range(n):
        if acc_ok[k]:
            ax, ay, az = unit(acc[k, 0], acc[k, 1], acc[k, 2])
            hx, hy, hz = 0.0, 0.0, 0.0
            um = False
            if use_mag and mag_ok[k]:
                hx, hy, hz = unit(mag[k, 0], mag[k, 1], mag[k, 2])
                um = True
            it = first_iterations if first else iterations
            q1, q2, q3, q4 = gd_solve(q1, q2, q3, q4, ax, ay, az, hx, hy, hz, um, step, it)
            first = False
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = q1, q2, q3, q4
    return out


def observation_inputs(acc_g, mag=None, q0=None, saturated=None):
    """Checked inputs of :func:`gradient_descent_observation` (shared with its reference).

    Returns ``(acc, acc_ok, mag, mag_ok, q0)``: the accelerometer (n, 3) and magnetometer with
    their unusable rows zeroed (``mag`` (1, 3) zeros and ``mag_ok`` (1,) False without one),
    their masks, and the unit start quaternion (default the tilt of the first valid row).
    """
    acc = _checks.array_n3("acc_g", acc_g)
    n = acc.shape[0]
    if n < 1:
        raise ValueError("acc_g is empty: at least 1 sample is needed")
    acc_ok = valid_rows(acc)
    if saturated is not None:
        acc_ok &= ~saturation_mask(saturated, n)
    acc = np.ascontiguousarray(np.where(acc_ok[:, None], acc, 0.0))
    if mag is not None:
        mag, mag_ok = magnetometer(mag, acc_g=acc)
    else:
        mag, mag_ok = np.zeros((1, 3)), np.zeros(1, dtype=bool)
    if q0 is None:
        if not acc_ok.any():
            raise ValueError("acc_g has no valid (finite, unsaturated, non-zero) sample: "
                             "at least one is needed")
        q0 = tilt_quat_from_acc(acc[np.argmax(acc_ok)])
    return acc, np.ascontiguousarray(acc_ok), mag, np.ascontiguousarray(mag_ok), \
        unit_quaternion_arg("q0", q0)


def gradient_descent_observation(acc_g, mag=None, q0=None, saturated=None, *,
                                 params: GradientDescentParams = GradientDescentParams()):
    """Orientation observed from the accelerometer (+ magnetometer) alone (eq. 4.40-4.57).

    Parameters
    ----------
    acc_g : array_like, shape (n, 3)
        Gravity-positive accelerometer in g (see :mod:`gaitwatch_lib.conventions`);
        it is normalised, only its direction is used.
    mag : array_like, shape (n, 3), optional
        Magnetometer (any unit, normalised) in the body frame. Without it the
        yaw is that of the starting quaternion (gravity does not observe yaw).
    q0 : array_like, shape (4,), optional
        Start of the descent at the first sample; default the accelerometer's
        tilt with zero yaw (:func:`~gaitwatch_lib.orientation.quaternion.gyro.tilt_quat_from_acc`).
    saturated : array_like of bool, shape (n,), optional
        True where the accelerometer must not be used; such samples (and NaN
        ones) repeat the previous estimate.
    params : GradientDescentParams, default GradientDescentParams()
        Largest step and iterations per sample.

    Returns
    -------
    ndarray, shape (n, 4)
        Quaternions body -> navigation; each sample starts the descent from
        the previous sample's result.

    Notes
    -----
    Minimises ``|f|^2`` with ``f = [R(q)^T [0,0,1] - a; R(q)^T b - h]``
    (eq. 4.46 and 4.49, in the project convention as derived in the module
    docstring), by ``q <- q - mu grad / |grad|``, ``grad = J^T f``
    (eq. 4.43-4.54), with ``b_x = hypot(m_x, m_y)``, ``b_z = m_z`` for
    ``m = q * h * q^*`` (eq. 4.55-4.57). The manual's fixed ``mu`` makes the
    iteration oscillate by ``+-mu`` about the minimum; here the step is
    ``min(step, |f| / 2)``, which near the minimum is the Gauss-Newton step
    for the gravity term (``|f|`` is the tilt error in rad and a rotation
    by ``theta`` moves the unit quaternion by ``theta / 2``), so the
    iteration converges. The mag Jacobian is that of eq. 4.50 completed with
    the derivatives of the ``b_x (1/2 - q_3^2 - q_4^2)`` terms.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_to_euler_zyx
    >>> acc = np.array([[0.0, 0.5, np.sqrt(0.75)]])   # right side down 30 deg
    >>> q = gradient_descent_observation(acc, q0=[1.0, 0, 0, 0])
    >>> print(round(float(quat_to_euler_zyx(q)[2][0]), 4))
    30.0
    """
    acc, acc_ok, mag, mag_ok, q0 = observation_inputs(acc_g, mag, q0, saturated)
    return _k_gd_obs(acc, acc_ok, mag, mag_ok, mag_ok.any(), q0, params.step, params.iterations,
                     20 * params.iterations)


# --------------------------------------------------------------------------
# Madgwick's filter (gyro + one gradient step per sample)
# --------------------------------------------------------------------------

@numba.njit(cache=True)
def _k_madgwick(gyr, acc, acc_ok, dt, q0, beta):
    n = gyr.shape[0]
    out = np.empty((n, 4))
    q1, q2, q3, q4 = q0[0], q0[1], q0[2], q0[3]
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = q1, q2, q3, q4
    for k in range(1, n):
        sw, sx, sy, sz = exp_half(gyr[k, 0], gyr[k, 1], gyr[k, 2], dt)
        q1, q2, q3, q4 = qmul(q1, q2, q3, q4, sw, sx, sy, sz)
        if acc_ok[k]:
            ax, ay, az = unit(acc[k, 0], acc[k, 1], acc[k, 2])
            g1, g2, g3, g4, _ = gd_gradient(q1, q2, q3, q4, ax, ay, az, 0.0, 0.0, 0.0, False)
            gn = math.sqrt(g1 * g1 + g2 * g2 + g3 * g3 + g4 * g4)
            if gn > 1e-15:
                c = beta * dt / gn
                q1, q2, q3, q4 = q1 - c * g1, q2 - c * g2, q3 - c * g3, q4 - c * g4
        q1, q2, q3, q4 = normalized(q1, q2, q3, q4)
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = q1, q2, q3, q4
    return out


def madgwick_orientation(gyro_rps, acc_g, fs_hz, saturated=None, *,
                         params: MadgwickParams = MadgwickParams()):
    """Madgwick's gradient-descent filter (6D), in the project convention.

    Parameters
    ----------
    gyro_rps : array_like, shape (n, 3)
        Body-frame rate in rad/s (see :mod:`gaitwatch_lib.conventions`); n >= 2.
    acc_g : array_like, shape (n, 3)
        Gravity-positive accelerometer in g.
    fs_hz : float
        Sampling rate in Hz (> 0).
    saturated : array_like of bool, shape (n,), optional
        True where the accelerometer must not be used.
    params : MadgwickParams, default MadgwickParams()
        Gyroscope error (the gain ``beta``) and start window.

    Returns
    -------
    ndarray, shape (n, 4)
        Quaternions body -> navigation (z down).

    Notes
    -----
    ``q_k = normalise(q_{k-1} * exp(omega dt / 2) - beta dt grad / |grad|)``
    with ``grad = J^T f`` of eq. 4.46-4.48 (one step of eq. 4.43 per sample).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> acc = np.tile([-0.5, 0.0, np.sqrt(0.75)], (200, 1))
    >>> q = madgwick_orientation(np.zeros((200, 3)), acc, 100.0)
    >>> print(round(float(quat_pitch_deg(q[-1])), 4))
    30.0
    """
    gyr, acc, fs, _, _, acc_ok, _ = prepare(gyro_rps, acc_g, fs_hz, None, saturated)
    q0 = initial_quat(acc, acc_ok, fs, params.init_window_s)
    return _k_madgwick(gyr, acc, acc_ok, 1.0 / fs, q0, params.beta_rps())
