"""The manual's quaternion EKF (section 4.2.3, eq. 4.58-4.80), completed and corrected.

- :class:`QuaternionEkfParams`: its physical parameters;
- :func:`quaternion_ekf`: the filter (numba kernel), the ``"quaternion-ekf"``
  entry of :data:`~gaitwatch_lib.orientation.quaternion.registry.QUATERNION_FILTERS`.

The readable reference, one sample at a time with the manual's equation
numbers, is :mod:`~gaitwatch_lib.orientation.quaternion.qekf_reference`.
Quaternions follow :mod:`gaitwatch_lib.conventions`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from gaitwatch_lib import _checks
from gaitwatch_lib.orientation.quaternion._inputs import positive_integer, prepare, propagation_method
from gaitwatch_lib.orientation.quaternion._kernel_math import DEG, exp_half, normalized, qmul, rotmat, unit
from gaitwatch_lib.orientation.quaternion.gyro import initial_quat
from gaitwatch_lib.orientation.quaternion.madgwick import gd_solve

__all__ = ["QuaternionEkfParams", "quaternion_ekf"]


@dataclass(frozen=True)
class QuaternionEkfParams:
    """Parameters of :func:`quaternion_ekf`.

    Attributes
    ----------
    gyro_noise_dps_rthz : float, default 0.05
        Gyroscope rate noise density in deg/s/sqrt(Hz) (process noise, > 0).
        The filter has no bias state, so this covers white noise (about
        0.01 deg/s/sqrt(Hz) for MEMS gyroscopes) and unestimated bias drift.
    obs_noise_deg : float, default 2.0
        Standard deviation of the gradient-descent orientation per sample, in
        degrees (> 0; accelerometer noise plus motion acceleration of slow
        human movement). With the default noise density the accelerometer
        time constant is about ``obs / (gyro sqrt(fs))`` = 2.4 s at 285 Hz.
    unobserved_yaw_deg : float, default 180.0
        Observation standard deviation about the vertical when no
        magnetometer is given (gravity does not observe yaw), degrees (> 0).
    init_error_deg : float, default 5.0
        Initial orientation standard deviation, degrees (> 0).
    step : float, default 0.1
        Largest gradient-descent step (quaternion units, > 0), see
        :class:`~gaitwatch_lib.orientation.quaternion.madgwick.GradientDescentParams`.
    iterations : int, default 1
        Gradient-descent iterations per sample (>= 1), started at the
        prediction: the capped step ``|f| / 2`` along the normalised gravity
        gradient is the geodesic tilt correction, exact to third order in
        the (small) innovation, so more iterations change nothing that
        matters (BROAD: < 0.01 deg) and cost time.
    method : {'exact', 'euler'}, default 'exact'
        Propagation with the exact transition matrix or the manual's
        first-order one.
    init_window_s : float, default 0.1
        Initial tilt from the mean accelerometer over this first window
        (s, >= 0; at least one sample).

    Raises
    ------
    ValueError
        If a value is out of range (the message names the field).

    Examples
    --------
    >>> c = QuaternionEkfParams().kernel_coefficients(100.0)
    >>> print(round(math.degrees(math.sqrt(c.var_obs)), 6), c.iterations, c.euler)
    2.0 1 False
    """

    gyro_noise_dps_rthz: float = 0.05
    obs_noise_deg: float = 2.0
    unobserved_yaw_deg: float = 180.0
    init_error_deg: float = 5.0
    step: float = 0.1
    iterations: int = 1
    method: str = "exact"
    init_window_s: float = 0.1

    def __post_init__(self):
        _checks.store_checked(self, _checks.positive, "gyro_noise_dps_rthz", "obs_noise_deg",
                    "unobserved_yaw_deg", "init_error_deg", "step")
        _checks.store_checked(self, positive_integer, "iterations")
        _checks.store_checked(self, propagation_method, "method")
        _checks.store_checked(self, _checks.nonnegative, "init_window_s")

    def kernel_coefficients(self, fs_hz: float) -> QekfCoefficients:
        """The kernel's coefficients (SI, per sample) at ``fs_hz``."""
        return QekfCoefficients(
            dt=1.0 / fs_hz,
            var_gyro=(self.gyro_noise_dps_rthz * DEG) ** 2 * fs_hz,  # rate variance per sample
            var_obs=(self.obs_noise_deg * DEG) ** 2,
            var_yaw=(self.unobserved_yaw_deg * DEG) ** 2,
            p0_var=(self.init_error_deg * DEG) ** 2,
            step=self.step,
            iterations=self.iterations,
            euler=self.method == "euler",
        )


class QekfCoefficients(NamedTuple):
    """What the kernel of :func:`quaternion_ekf` needs, in rad, s and per sample."""

    dt: float  #: sampling interval (s)
    var_gyro: float  #: rate noise variance per sample ((rad/s)^2)
    var_obs: float  #: observation angle variance (rad^2)
    var_yaw: float  #: observation variance about the vertical without a magnetometer (rad^2)
    p0_var: float  #: initial angle variance (rad^2)
    step: float  #: largest gradient-descent step
    iterations: int  #: gradient-descent iterations per sample
    euler: bool  #: first-order transition (eq. 4.79) instead of the exact one


@numba.njit(cache=True)
def _k_qekf(gyr, gyr_ok, acc, acc_ok, mag, mag_ok, use_mag, q0, c):
    """The manual's EKF with its 4x4 covariance held in the 3-D tangent space of the unit sphere.

    ``c`` is a :class:`QekfCoefficients`. ``P = Xi(q) C Xi(q)^T / 4`` with ``Xi(q) v = q * [0, v]``
    (orthonormal columns) and ``C`` the 3x3 body-frame angle covariance: every 4x4 product of
    the manual's equations keeps P in that form (``A_k Xi(q) = |delta| Xi(q^-) R_delta^T``, the
    process and observation noises are ``Xi (.) Xi^T / 4`` and the gain
    ``K = P (P + R + q q^T)^-1`` acts on the tangent part of the innovation only), so the
    filter runs on ``C``; the same estimates as the 4x4 form to first order, at a fraction of
    the cost (the 4x4 form's projection of P onto the tangent space at the corrected q, a
    second-order effect, is not reproduced: on the tests' 9-s recording the tilt of the two
    forms agrees to 0.1 deg, the unobserved yaw of a 6D estimate to 5 deg, the pitch RMSE
    against the truth to 0.003 deg).
    """
    dt = c.dt
    n = gyr.shape[0]
    out = np.empty((n, 4))
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    C = np.zeros((3, 3))
    T = np.empty((3, 3))
    Rd = np.empty((3, 3))
    for i in range(3):
        C[i, i] = c.p0_var
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = w, x, y, z
    for k in range(1, n):
        # ---- time update: q^- = q * delta = A_k q (eq. 4.73, 4.78-4.80)
        wx, wy, wz = gyr[k, 0], gyr[k, 1], gyr[k, 2]
        if c.euler:
            dw, dx_, dy, dz = 1.0, 0.5 * dt * wx, 0.5 * dt * wy, 0.5 * dt * wz
        else:
            dw, dx_, dy, dz = exp_half(wx, wy, wz, dt)
        d2 = dw * dw + dx_ * dx_ + dy * dy + dz * dz
        w, x, y, z = normalized(*qmul(w, x, y, z, dw, dx_, dy, dz))
        # C^- = |delta|^2 R_delta^T C R_delta + dt^2 var I (A P A^T + W Q W^T, eq. 4.74)
        sq = 1.0 / math.sqrt(d2)
        rotmat(dw * sq, dx_ * sq, dy * sq, dz * sq, Rd)
        for i in range(3):
            for j in range(3):
                T[i, j] = C[i, 0] * Rd[0, j] + C[i, 1] * Rd[1, j] + C[i, 2] * Rd[2, j]
        qn = dt * dt * (c.var_gyro if gyr_ok[k] else c.var_gyro * 1e4)
        for i in range(3):
            for j in range(i, 3):
                v = d2 * (Rd[0, i] * T[0, j] + Rd[1, i] * T[1, j] + Rd[2, i] * T[2, j])
                C[i, j] = v
                C[j, i] = v
            C[i, i] += qn
        if acc_ok[k]:
            # ---- observation: gradient-descent quaternion started at q^-
            ax, ay, az = unit(acc[k, 0], acc[k, 1], acc[k, 2])
            um = use_mag and mag_ok[k]
            hx, hy, hz = 0.0, 0.0, 0.0
            if um:
                hx, hy, hz = unit(mag[k, 0], mag[k, 1], mag[k, 2])
            z1, z2, z3, z4 = gd_solve(w, x, y, z, ax, ay, az, hx, hy, hz, um, c.step, c.iterations)
            if z1 * w + z2 * x + z3 * y + z4 * z < 0.0:
                z1, z2, z3, z4 = -z1, -z2, -z3, -z4
            # tangent innovation 2 Xi(q)^T (z - q) = 2 vec(q^* z)
            _, e0, e1, e2 = qmul(w, -x, -y, -z, z1, z2, z3, z4)
            e0, e1, e2 = 2.0 * e0, 2.0 * e1, 2.0 * e2
            # S = C + Sigma, Sigma = var_obs I + extra v v^T, v = R(q)^T e_z (vertical, body)
            extra = 0.0 if um else c.var_yaw - c.var_obs
            v0 = 2.0 * (x * z - w * y)
            v1 = 2.0 * (y * z + w * x)
            v2 = 1.0 - 2.0 * (x * x + y * y)
            s00 = C[0, 0] + c.var_obs + extra * v0 * v0
            s11 = C[1, 1] + c.var_obs + extra * v1 * v1
            s22 = C[2, 2] + c.var_obs + extra * v2 * v2
            s01 = C[0, 1] + extra * v0 * v1
            s02 = C[0, 2] + extra * v0 * v2
            s12 = C[1, 2] + extra * v1 * v2
            # S^-1 by cofactors (S symmetric positive definite); a true inverse (eq. 4.75)
            i00 = s11 * s22 - s12 * s12
            i01 = s02 * s12 - s01 * s22
            i02 = s01 * s12 - s02 * s11
            det = s00 * i00 + s01 * i01 + s02 * i02
            idet = 1.0 / det
            i00 *= idet
            i01 *= idet
            i02 *= idet
            i11 = (s00 * s22 - s02 * s02) * idet
            i12 = (s01 * s02 - s00 * s12) * idet
            i22 = (s00 * s11 - s01 * s01) * idet
            # K = C S^-1
            for i in range(3):
                T[i, 0] = C[i, 0] * i00 + C[i, 1] * i01 + C[i, 2] * i02
                T[i, 1] = C[i, 0] * i01 + C[i, 1] * i11 + C[i, 2] * i12
                T[i, 2] = C[i, 0] * i02 + C[i, 1] * i12 + C[i, 2] * i22
            t0 = T[0, 0] * e0 + T[0, 1] * e1 + T[0, 2] * e2
            t1 = T[1, 0] * e0 + T[1, 1] * e1 + T[1, 2] * e2
            t2 = T[2, 0] * e0 + T[2, 1] * e1 + T[2, 2] * e2
            # q <- normalise(q + K r) = normalise(q * [1, dtheta / 2])
            w, x, y, z = normalized(*qmul(w, x, y, z, 1.0, 0.5 * t0, 0.5 * t1, 0.5 * t2))
            # C <- (I - K) C (eq. 4.77)
            for i in range(3):
                for j in range(i, 3):
                    v = C[i, j] - (T[i, 0] * C[0, j] + T[i, 1] * C[1, j] + T[i, 2] * C[2, j])
                    Rd[i, j] = v
            for i in range(3):
                for j in range(i, 3):
                    C[i, j] = Rd[i, j]
                    C[j, i] = Rd[i, j]
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = w, x, y, z
    return out


def qekf_inputs(gyro_rps, acc_g, fs_hz, mag, saturated, params):
    """Checked inputs of :func:`quaternion_ekf` (shared with its reference).

    Returns ``(gyr, gyr_ok, acc, acc_ok, mag, mag_ok, use_mag, q0, coefficients)``;
    without a magnetometer ``mag`` is (1, 3) zeros and ``mag_ok`` (1,) False.
    """
    gyr, acc, fs, mag, gyr_ok, acc_ok, mag_ok = prepare(gyro_rps, acc_g, fs_hz, mag, saturated)
    coefficients = params.kernel_coefficients(fs)
    q0 = initial_quat(acc, acc_ok, fs, params.init_window_s)
    use_mag = mag is not None and bool(mag_ok.any())
    if mag is None:
        mag, mag_ok = np.zeros((1, 3)), np.zeros(1, dtype=bool)
    return gyr, gyr_ok, acc, acc_ok, mag, np.ascontiguousarray(mag_ok), use_mag, q0, coefficients


def quaternion_ekf(gyro_rps, acc_g, fs_hz, mag=None, saturated=None, *,
                   params: QuaternionEkfParams = QuaternionEkfParams()):
    """The manual's quaternion EKF (eq. 4.58-4.80), completed and corrected.

    Parameters
    ----------
    gyro_rps : array_like, shape (n, 3)
        Body-frame rate in rad/s (see :mod:`gaitwatch_lib.conventions`); n >= 2.
    acc_g : array_like, shape (n, 3)
        Gravity-positive accelerometer in g.
    fs_hz : float
        Sampling rate in Hz (> 0).
    mag : array_like, shape (n, 3), optional
        Magnetometer (any unit) for 9D fusion; default 6D.
    saturated : array_like of bool, shape (n,), optional
        True where the accelerometer must not be used (prediction only).
    params : QuaternionEkfParams, default QuaternionEkfParams()
        Noise, initial error, gradient-descent observation, propagation
        method and start window.

    Returns
    -------
    ndarray, shape (n, 4)
        Quaternions body -> navigation (z down).

    Notes
    -----
    State ``x = q`` (4), propagated by eq. 4.78, which is linear in ``q``:
    ``q_k^- = A_k q_{k-1}`` with the manual's unfinished eq. 4.80 completed as

    .. math:: A_k = \\partial y / \\partial q = I + \\frac{dt}{2} \\Omega(\\omega_k),\\quad
       \\Omega(\\omega) = \\begin{bmatrix} 0 & -\\omega_x & -\\omega_y & -\\omega_z \\\\
       \\omega_x & 0 & \\omega_z & -\\omega_y \\\\ \\omega_y & -\\omega_z & 0 & \\omega_x \\\\
       \\omega_z & \\omega_y & -\\omega_x & 0 \\end{bmatrix}

    (``method='euler'``); the default uses the exact transition
    ``A_k = cos(|w| dt/2) I + sin(|w| dt/2)/|w| Omega(w)``, whose first-order
    expansion is the above. Process noise ``W Q W^T`` with
    ``W = -dt/2 Xi(q)`` (``q * [0, v] = Xi(q) v``) and ``Q = sigma_g^2 fs I``.
    The observation ``z_k`` is the gradient-descent quaternion (eq. 4.51)
    started at ``q_k^-``, sign-aligned with ``q_k^-`` (``q`` and ``-q`` are the
    same rotation), ``H = I`` and ``R = Xi Sigma Xi^T / 4`` (body-frame angle
    covariance ``Sigma``). Gain ``K = P^- (P^- + R)^{-1}`` (eq. 4.75) with a
    real matrix inverse (by cofactors of the 3x3 tangent form): the lab's
    trunk EKF omitted the inverse, a defect (docs/lab-code-defects.md, D10). The
    state is normalised after each step. ``P`` stays in the tangent space of
    the unit sphere (``P q = 0``), ``P = Xi(q) C Xi(q)^T / 4`` with ``C`` the
    3x3 body-frame angle covariance, and the kernel propagates and updates
    ``C`` (every 4x4 product above keeps that form; the gain only sees the
    tangent part ``2 vec(q^* z)`` of the innovation ``z - q``).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> acc = np.tile([-0.5, 0.0, np.sqrt(0.75)], (300, 1))
    >>> q = quaternion_ekf(np.zeros((300, 3)), acc, 100.0)
    >>> print(round(float(quat_pitch_deg(q[-1])), 4))
    30.0
    """
    gyr, gyr_ok, acc, acc_ok, mag, mag_ok, use_mag, q0, c = qekf_inputs(
        gyro_rps, acc_g, fs_hz, mag, saturated, params)
    return _k_qekf(gyr, gyr_ok, acc, acc_ok, mag, mag_ok, use_mag, q0, c)
