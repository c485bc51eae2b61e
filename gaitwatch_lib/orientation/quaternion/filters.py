"""Quaternion orientation estimators of manual section 4.2, and a better one.

Every function here follows :mod:`gaitwatch_lib.conventions`: quaternions are
Hamilton, scalar first ``[w, x, y, z]``, body -> navigation
(``v_n = q * v_b * conj(q)``); the navigation frame has z **down**; the
accelerometer is gravity-positive in g (an axis pointing down reads +1 g);
the gyroscope is in rad/s in the body frame.

Translation of the manual's equations into the project convention
----------------------------------------------------------------
The manual (eq. 4.37-4.57, after Madgwick) writes the orientation as
``S_E q`` / ``E_S q`` and the Earth gravity reference as ``d = [0, 0, 1]``
with the accelerometer reading ``s = a`` (specific force, z up). Its
propagation ``q_dot = 0.5 q * [0, omega]`` (eq. 4.37) and its residual
``f = q^* * d * q - s = R(q)^T d - s`` (eq. 4.42) are the body -> navigation
forms, so the manual's quaternion is this project's ``q`` unchanged. The
reference ``d = [0, 0, 1]`` is "up" for the manual's specific force and
"down" for our gravity-positive reading in our z-down frame: the two sign
flips cancel, so eq. 4.46 and its Jacobian 4.48 hold literally with
``q = [q1, q2, q3, q4] = [w, x, y, z]`` and ``a`` our (normalised)
gravity-positive reading. The magnetic reference ``b = [b_x, 0, b_z]`` of
eq. 4.49-4.57 is then a north-east-down field (``b_z > 0`` in the northern
hemisphere) and the navigation x axis of a 9D estimate points to magnetic
north. (Eq. 4.45 carries a stray ``+ 2 d_x`` term in its first row; eq. 4.49
and 4.53, which are used here, do not.)

Estimators
----------
- :func:`integrate_gyro_quat`: gyro only (eq. 4.37-4.39), exact exponential
  map per step, or the manual's first-order (Euler) step.
- :func:`gradient_descent_observation`: the Madgwick-type gradient-descent
  acc (+mag) observation (eq. 4.40-4.57), per sample.
- :func:`madgwick_orientation`: Madgwick's filter: gyro propagation plus one
  normalised gradient step of eq. 4.43 per sample.
- :func:`quaternion_ekf`: the manual's EKF (eq. 4.58-4.80), state ``q``,
  ``H = I``, the gradient-descent quaternion as observation.
- :func:`mekf_orientation`: the project's best filter, a velocity-aided
  multiplicative (error-state) EKF with gyro-bias estimation, a horizontal
  mean-velocity state (overground walking), rest and stance detection with
  zero-velocity updates, in which the accelerometer corrects the tilt through the
  navigation-frame velocity it implies (robust to motion acceleration);
  ``offline=True`` adds a Rauch-Tung-Striebel smoother over the whole
  recording.

All loops are :func:`numba.njit` kernels; :func:`mekf_orientation_reference`
is a slow, readable pure-Python/NumPy implementation of the best filter that
the tests hold equal to the kernel. :data:`QUATERNION_FILTERS` maps method
names to ``f(gyro_rps, acc_g, fs_hz) -> q (n, 4)`` with default parameters.

Input handling, common to all: ``gyro_rps`` and ``acc_g`` of shape (n, 3)
with equal n; ``fs_hz > 0``; a gyro sample with a NaN is treated as zero
rate (the orientation is held, the uncertainty still grows); an accelerometer
sample with a NaN, an all-zero one, or one flagged in ``saturated`` is not
used (prediction only; with ``clipped_excess_g`` the MEKF integrates a
saturated, i.e. clipped, reading into its velocity, see
:func:`mekf_orientation`). Output never contains NaN.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np

from gaitwatch_lib.conventions import STANDARD_GRAVITY_MS2

__all__ = [
    "integrate_gyro_quat",
    "gradient_descent_observation",
    "madgwick_orientation",
    "quaternion_ekf",
    "mekf_orientation",
    "mekf_orientation_reference",
    "tilt_quat_from_acc",
    "QUATERNION_FILTERS",
]

_DEG = math.pi / 180.0


# --------------------------------------------------------------------------
# input checks (Python)
# --------------------------------------------------------------------------

def _as_n3(x, name):
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got shape {a.shape}")
    return np.ascontiguousarray(a)


def _check_fs(fs_hz):
    try:
        fs = float(fs_hz)
    except (TypeError, ValueError):
        raise ValueError(f"fs_hz must be a positive sampling rate in Hz, got {fs_hz!r}") from None
    if not math.isfinite(fs) or fs <= 0.0:
        raise ValueError(f"fs_hz must be a positive finite sampling rate in Hz, got {fs_hz!r}")
    return fs


def _check_positive(value, name):
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return v


def _check_nonneg(value, name):
    v = float(value)
    if not math.isfinite(v) or v < 0.0:
        raise ValueError(f"{name} must be >= 0 and finite, got {value!r}")
    return v


def _valid_rows(x):
    return np.isfinite(x).all(axis=1) & (np.abs(x).sum(axis=1) > 0.0)


@numba.njit(cache=True)
def _pos_zero(v):
    return v == 0.0 and math.copysign(1.0, v) > 0.0


@numba.njit(cache=True)
def _k_masks(gyr, acc, sat, use_sat, gyr_ok, acc_ok):
    """Validity masks: a gyro row is valid when finite, an acc row when finite, not all zero
    and (``use_sat``) not flagged in ``sat``. Returns whether zeroing the invalid rows would
    change ``gyr``, ``acc`` (an invalid row other than +0.0 on every axis)."""
    change_g = False
    change_a = False
    for k in range(gyr.shape[0]):
        g0, g1, g2 = gyr[k, 0], gyr[k, 1], gyr[k, 2]
        ok = math.isfinite(g0) and math.isfinite(g1) and math.isfinite(g2)
        gyr_ok[k] = ok
        if not ok:
            change_g = True
        a0, a1, a2 = acc[k, 0], acc[k, 1], acc[k, 2]
        ok = (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2)
              and (a0 != 0.0 or a1 != 0.0 or a2 != 0.0))
        if use_sat and sat[k]:
            ok = False
        acc_ok[k] = ok
        if not ok and not (_pos_zero(a0) and _pos_zero(a1) and _pos_zero(a2)):
            change_a = True
    return change_g, change_a


@numba.njit(cache=True)
def _k_zero_invalid(x, ok, out):
    """``out = np.where(ok[:, None], x, 0.0)`` for x (n, 3)."""
    for k in range(x.shape[0]):
        if ok[k]:
            out[k, 0], out[k, 1], out[k, 2] = x[k, 0], x[k, 1], x[k, 2]
        else:
            out[k, 0], out[k, 1], out[k, 2] = 0.0, 0.0, 0.0


def _prepare(gyro_rps, acc_g, fs_hz, mag=None, saturated=None):
    """Validate inputs; return gyro/acc/mag with NaN rows zeroed and validity masks."""
    gyr = _as_n3(gyro_rps, "gyro_rps")
    acc = _as_n3(acc_g, "acc_g")
    n = gyr.shape[0]
    if acc.shape[0] != n:
        raise ValueError(f"acc_g has {acc.shape[0]} samples but gyro_rps has {n}: lengths must match")
    fs = _check_fs(fs_hz)
    if n < 2:
        raise ValueError(f"gyro_rps has {n} sample(s): at least 2 samples are needed")
    if saturated is not None:
        sat = np.asarray(saturated)
        if sat.shape != (n,):
            raise ValueError(f"saturated must be a boolean mask of shape ({n},), got shape {sat.shape}")
        sat = np.ascontiguousarray(sat.astype(bool))
    else:
        sat = np.zeros(1, dtype=bool)
    # the masks isfinite(gyr).all(1) and _valid_rows(acc) & ~saturated in one numba pass;
    # the invalid rows are zeroed in a copy, made only when that changes something (the
    # kernels never write to their inputs)
    gyr_ok, acc_ok = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    change_g, change_a = _k_masks(gyr, acc, sat, saturated is not None, gyr_ok, acc_ok)
    if change_g:
        gyr_c = np.empty((n, 3))
        _k_zero_invalid(gyr, gyr_ok, gyr_c)
        gyr = gyr_c
    if change_a:
        acc_c = np.empty((n, 3))
        _k_zero_invalid(acc, acc_ok, acc_c)
        acc = acc_c
    mag_ok = None
    if mag is not None:
        mag = _as_n3(mag, "mag")
        if mag.shape[0] != n:
            raise ValueError(f"mag has {mag.shape[0]} samples but gyro_rps has {n}: lengths must match")
        mag_ok = _valid_rows(mag)
        mag = np.ascontiguousarray(np.where(mag_ok[:, None], mag, 0.0))
    return (np.ascontiguousarray(gyr), np.ascontiguousarray(acc), fs, mag,
            np.ascontiguousarray(gyr_ok), np.ascontiguousarray(acc_ok), mag_ok)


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


def _initial_quat(acc, acc_ok, fs, init_window_s, q0=None):
    """Start orientation: ``q0`` if given, else the tilt of the mean valid acc over the first window."""
    if q0 is not None:
        q = np.asarray(q0, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) == 0:
            raise ValueError(f"q0 must be a finite non-zero quaternion of shape (4,), got {q0!r}")
        return q / np.linalg.norm(q)
    m = max(1, int(round(init_window_s * fs)))
    sel = acc_ok[:m]
    if not sel.any():
        raise ValueError(
            f"cannot initialise the orientation: the first {m} samples ({init_window_s} s at "
            f"{fs} Hz) contain no valid accelerometer sample; at least one finite, unsaturated, "
            f"non-zero acc_g sample is needed there (or pass q0)")
    return tilt_quat_from_acc(acc[:m][sel].mean(axis=0))


# --------------------------------------------------------------------------
# small numba helpers
# --------------------------------------------------------------------------

@numba.njit(cache=True)
def _qmul(aw, ax, ay, az, bw, bx, by, bz):
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


@numba.njit(cache=True)
def _exp_half(wx, wy, wz, dt):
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
def _normalized(w, x, y, z):
    s = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    return w * s, x * s, y * s, z * s


# --------------------------------------------------------------------------
# 4.2.1 gyroscope integration
# --------------------------------------------------------------------------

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
            dw, dx, dy, dz = _qmul(w, x, y, z, 0.0, gx, gy, gz)
            w, x, y, z = _normalized(w + h * dw, x + h * dx, y + h * dy, z + h * dz)
        else:
            sw, sx, sy, sz = _exp_half(gx, gy, gz, dt)
            w, x, y, z = _normalized(*_qmul(w, x, y, z, sw, sx, sy, sz))
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = w, x, y, z
    return out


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
    project's body -> navigation quaternion (module docstring). For a rate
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
    gyr = _as_n3(gyro_rps, "gyro_rps")
    fs = _check_fs(fs_hz)
    if gyr.shape[0] < 1:
        raise ValueError("gyro_rps is empty: at least 1 sample is needed")
    if method not in ("exact", "euler"):
        raise ValueError(f"method must be 'exact' or 'euler', got {method!r}")
    gyr = np.ascontiguousarray(np.where(np.isfinite(gyr).all(axis=1)[:, None], gyr, 0.0))
    if q0 is None:
        q = np.array([1.0, 0.0, 0.0, 0.0])
    else:
        q = _initial_quat(None, None, fs, 0.0, q0)
    return _k_gyro(gyr, 1.0 / fs, q, method == "euler")


def _gyro_integration_filter(gyro_rps, acc_g, fs_hz, saturated=None, init_window_s=0.1):
    """Gyro integration started at the accelerometer's tilt (for :data:`QUATERNION_FILTERS`)."""
    gyr, acc, fs, _, _, acc_ok, _ = _prepare(gyro_rps, acc_g, fs_hz, None, saturated)
    q0 = _initial_quat(acc, acc_ok, fs, init_window_s)
    return _k_gyro(gyr, 1.0 / fs, q0, False)


# --------------------------------------------------------------------------
# 4.2.2 gradient-descent observation
# --------------------------------------------------------------------------

@numba.njit(cache=True)
def _gd_gradient(q1, q2, q3, q4, ax, ay, az, hx, hy, hz, use_mag):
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
        t0, t1, t2, t3 = _qmul(q1, q2, q3, q4, 0.0, hx, hy, hz)
        _, m2, m3, m4 = _qmul(t0, t1, t2, t3, q1, -q2, -q3, -q4)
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
def _gd_solve(q1, q2, q3, q4, ax, ay, az, hx, hy, hz, use_mag, step, iterations):
    """Iterate eq. 4.43/4.51 from q; the step is min(step, |f|/2) (see gradient_descent_observation)."""
    for _ in range(iterations):
        g1, g2, g3, g4, fn = _gd_gradient(q1, q2, q3, q4, ax, ay, az, hx, hy, hz, use_mag)
        gn = math.sqrt(g1 * g1 + g2 * g2 + g3 * g3 + g4 * g4)
        if gn < 1e-15:
            break
        mu = min(step, 0.5 * fn) / gn
        q1, q2, q3, q4 = _normalized(q1 - mu * g1, q2 - mu * g2, q3 - mu * g3, q4 - mu * g4)
    return q1, q2, q3, q4


@numba.njit(cache=True)
def _unit(x, y, z):
    s = 1.0 / math.sqrt(x * x + y * y + z * z)
    return x * s, y * s, z * s


@numba.njit(cache=True)
def _k_gd_obs(acc, acc_ok, mag, mag_ok, use_mag, q0, step, iterations, first_iterations):
    n = acc.shape[0]
    out = np.empty((n, 4))
    q1, q2, q3, q4 = q0[0], q0[1], q0[2], q0[3]
    first = True
    for k in range(n):
        if acc_ok[k]:
            ax, ay, az = _unit(acc[k, 0], acc[k, 1], acc[k, 2])
            hx, hy, hz = 0.0, 0.0, 0.0
            um = False
            if use_mag and mag_ok[k]:
                hx, hy, hz = _unit(mag[k, 0], mag[k, 1], mag[k, 2])
                um = True
            it = first_iterations if first else iterations
            q1, q2, q3, q4 = _gd_solve(q1, q2, q3, q4, ax, ay, az, hx, hy, hz, um, step, it)
            first = False
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = q1, q2, q3, q4
    return out


def gradient_descent_observation(acc_g, mag=None, q0=None, step=0.1, iterations=10,
                                 saturated=None):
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
        tilt with zero yaw (:func:`tilt_quat_from_acc`).
    step : float, default 0.1
        Largest step ``mu`` of eq. 4.43 (quaternion units, > 0).
    iterations : int, default 10
        Gradient steps per sample (> 0); the first sample gets 20 times as many.
    saturated : array_like of bool, shape (n,), optional
        True where the accelerometer must not be used; such samples (and NaN
        ones) repeat the previous estimate.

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
    acc = _as_n3(acc_g, "acc_g")
    n = acc.shape[0]
    if n < 1:
        raise ValueError("acc_g is empty: at least 1 sample is needed")
    step = _check_positive(step, "step")
    if int(iterations) != iterations or iterations < 1:
        raise ValueError(f"iterations must be a positive integer, got {iterations!r}")
    acc_ok = _valid_rows(acc)
    if saturated is not None:
        sat = np.asarray(saturated)
        if sat.shape != (n,):
            raise ValueError(f"saturated must be a boolean mask of shape ({n},), got shape {sat.shape}")
        acc_ok &= ~sat.astype(bool)
    acc = np.ascontiguousarray(np.where(acc_ok[:, None], acc, 0.0))
    if mag is not None:
        mag = _as_n3(mag, "mag")
        if mag.shape[0] != n:
            raise ValueError(f"mag has {mag.shape[0]} samples but acc_g has {n}: lengths must match")
        mag_ok = _valid_rows(mag)
        mag = np.ascontiguousarray(np.where(mag_ok[:, None], mag, 0.0))
    else:
        mag, mag_ok = np.zeros((1, 3)), np.zeros(1, dtype=bool)
    if q0 is None:
        if not acc_ok.any():
            raise ValueError("acc_g has no valid (finite, unsaturated, non-zero) sample: "
                             "at least one is needed")
        q0 = tilt_quat_from_acc(acc[np.argmax(acc_ok)])
    q0 = _initial_quat(None, None, 1.0, 0.0, q0)
    return _k_gd_obs(acc, np.ascontiguousarray(acc_ok), mag, np.ascontiguousarray(mag_ok),
                     mag_ok.any(), q0, step, int(iterations), 20 * int(iterations))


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
        sw, sx, sy, sz = _exp_half(gyr[k, 0], gyr[k, 1], gyr[k, 2], dt)
        q1, q2, q3, q4 = _qmul(q1, q2, q3, q4, sw, sx, sy, sz)
        if acc_ok[k]:
            ax, ay, az = _unit(acc[k, 0], acc[k, 1], acc[k, 2])
            g1, g2, g3, g4, _ = _gd_gradient(q1, q2, q3, q4, ax, ay, az, 0.0, 0.0, 0.0, False)
            gn = math.sqrt(g1 * g1 + g2 * g2 + g3 * g3 + g4 * g4)
            if gn > 1e-15:
                c = beta * dt / gn
                q1, q2, q3, q4 = q1 - c * g1, q2 - c * g2, q3 - c * g3, q4 - c * g4
        q1, q2, q3, q4 = _normalized(q1, q2, q3, q4)
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = q1, q2, q3, q4
    return out


def madgwick_orientation(gyro_rps, acc_g, fs_hz, gyro_error_dps=2.0, saturated=None,
                         init_window_s=0.1):
    """Madgwick's gradient-descent filter (6D), in the project convention.

    Parameters
    ----------
    gyro_rps : array_like, shape (n, 3)
        Body-frame rate in rad/s (see :mod:`gaitwatch_lib.conventions`).
    acc_g : array_like, shape (n, 3)
        Gravity-positive accelerometer in g.
    fs_hz : float
        Sampling rate in Hz (> 0).
    gyro_error_dps : float, default 2.0
        Madgwick's "gyroscope measurement error" ``omega_beta`` in deg/s;
        ``beta = sqrt(3/4) omega_beta`` (Madgwick 2010, eq. 50). 2 deg/s is
        a typical uncalibrated-bias figure for MEMS gyroscopes.
    saturated : array_like of bool, shape (n,), optional
        True where the accelerometer must not be used.
    init_window_s : float, default 0.1
        The start orientation is the tilt of the mean accelerometer over
        this first window.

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
    gyr, acc, fs, _, _, acc_ok, _ = _prepare(gyro_rps, acc_g, fs_hz, None, saturated)
    beta = math.sqrt(0.75) * _check_nonneg(gyro_error_dps, "gyro_error_dps") * _DEG
    q0 = _initial_quat(acc, acc_ok, fs, init_window_s)
    return _k_madgwick(gyr, acc, acc_ok, 1.0 / fs, q0, beta)


# --------------------------------------------------------------------------
# 4.2.3 the manual's quaternion EKF (state q, H = I)
# --------------------------------------------------------------------------

@numba.njit(cache=True)
def _chol_solve_inplace(S, B, m, nb):
    """Solve S X = B for SPD S (m x m), B (m x nb), in place (B <- X); S is destroyed."""
    for j in range(m):
        d = S[j, j]
        for k in range(j):
            d -= S[j, k] * S[j, k]
        if d <= 0.0:
            d = 1e-300
        d = math.sqrt(d)
        S[j, j] = d
        for i in range(j + 1, m):
            s = S[i, j]
            for k in range(j):
                s -= S[i, k] * S[j, k]
            S[i, j] = s / d
    for c in range(nb):
        for i in range(m):
            s = B[i, c]
            for k in range(i):
                s -= S[i, k] * B[k, c]
            B[i, c] = s / S[i, i]
        for i in range(m - 1, -1, -1):
            s = B[i, c]
            for k in range(i + 1, m):
                s -= S[k, i] * B[k, c]
            B[i, c] = s / S[i, i]


@numba.njit(cache=True)
def _k_qekf(gyr, gyr_ok, acc, acc_ok, mag, mag_ok, use_mag, dt, q0, var_gyro, var_obs, var_yaw,
            p0_var, step, iterations, euler):
    """The manual's EKF with its 4x4 covariance held in the 3-D tangent space of the unit sphere.

    ``P = Xi(q) C Xi(q)^T / 4`` with ``Xi(q) v = q * [0, v]`` (orthonormal columns) and ``C``
    the 3x3 body-frame angle covariance: every 4x4 product of the manual's equations keeps P
    in that form (``A_k Xi(q) = |delta| Xi(q^-) R_delta^T``, the process and observation
    noises are ``Xi (.) Xi^T / 4`` and the gain ``K = P (P + R + q q^T)^-1`` acts on the
    tangent part of the innovation only), so the filter runs on ``C``; the same estimates
    as the 4x4 form to first order, at a fraction of the cost (the 4x4 form's projection of P
    onto the tangent space at the corrected q, a second-order effect, is not reproduced: on
    the tests' 9-s recording the tilt of the two forms agrees to 0.1 deg, the unobserved yaw
    of a 6D estimate to 5 deg, the pitch RMSE against the truth to 0.003 deg).
    """
    n = gyr.shape[0]
    out = np.empty((n, 4))
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    C = np.zeros((3, 3))
    T = np.empty((3, 3))
    Rd = np.empty((3, 3))
    for i in range(3):
        C[i, i] = p0_var
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = w, x, y, z
    for k in range(1, n):
        # ---- time update: q^- = q * delta = A_k q (eq. 4.73, 4.78-4.80)
        wx, wy, wz = gyr[k, 0], gyr[k, 1], gyr[k, 2]
        if euler:
            dw, dx_, dy, dz = 1.0, 0.5 * dt * wx, 0.5 * dt * wy, 0.5 * dt * wz
        else:
            dw, dx_, dy, dz = _exp_half(wx, wy, wz, dt)
        d2 = dw * dw + dx_ * dx_ + dy * dy + dz * dz
        w, x, y, z = _normalized(*_qmul(w, x, y, z, dw, dx_, dy, dz))
        # C^- = |delta|^2 R_delta^T C R_delta + dt^2 var I (A P A^T + W Q W^T, eq. 4.74)
        sq = 1.0 / math.sqrt(d2)
        _rotmat(dw * sq, dx_ * sq, dy * sq, dz * sq, Rd)
        for i in range(3):
            for j in range(3):
                T[i, j] = C[i, 0] * Rd[0, j] + C[i, 1] * Rd[1, j] + C[i, 2] * Rd[2, j]
        qn = dt * dt * (var_gyro if gyr_ok[k] else var_gyro * 1e4)
        for i in range(3):
            for j in range(i, 3):
                v = d2 * (Rd[0, i] * T[0, j] + Rd[1, i] * T[1, j] + Rd[2, i] * T[2, j])
                C[i, j] = v
                C[j, i] = v
            C[i, i] += qn
        if acc_ok[k]:
            # ---- observation: gradient-descent quaternion started at q^-
            ax, ay, az = _unit(acc[k, 0], acc[k, 1], acc[k, 2])
            um = use_mag and mag_ok[k]
            hx, hy, hz = 0.0, 0.0, 0.0
            if um:
                hx, hy, hz = _unit(mag[k, 0], mag[k, 1], mag[k, 2])
            z1, z2, z3, z4 = _gd_solve(w, x, y, z, ax, ay, az, hx, hy, hz, um, step, iterations)
            if z1 * w + z2 * x + z3 * y + z4 * z < 0.0:
                z1, z2, z3, z4 = -z1, -z2, -z3, -z4
            # tangent innovation 2 Xi(q)^T (z - q) = 2 vec(q^* z)
            _, e0, e1, e2 = _qmul(w, -x, -y, -z, z1, z2, z3, z4)
            e0, e1, e2 = 2.0 * e0, 2.0 * e1, 2.0 * e2
            # S = C + Sigma, Sigma = var_obs I + extra v v^T, v = R(q)^T e_z (vertical, body)
            extra = 0.0 if um else var_yaw - var_obs
            v0 = 2.0 * (x * z - w * y)
            v1 = 2.0 * (y * z + w * x)
            v2 = 1.0 - 2.0 * (x * x + y * y)
            s00 = C[0, 0] + var_obs + extra * v0 * v0
            s11 = C[1, 1] + var_obs + extra * v1 * v1
            s22 = C[2, 2] + var_obs + extra * v2 * v2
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
            w, x, y, z = _normalized(*_qmul(w, x, y, z, 1.0, 0.5 * t0, 0.5 * t1, 0.5 * t2))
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


def quaternion_ekf(gyro_rps, acc_g, fs_hz, mag=None, gyro_noise_dps_rthz=0.05, obs_noise_deg=2.0,
                   unobserved_yaw_deg=180.0, init_error_deg=5.0, step=0.1, iterations=1,
                   method="exact", saturated=None, init_window_s=0.1):
    """The manual's quaternion EKF (eq. 4.58-4.80), completed and corrected.

    Parameters
    ----------
    gyro_rps : array_like, shape (n, 3)
        Body-frame rate in rad/s (see :mod:`gaitwatch_lib.conventions`).
    acc_g : array_like, shape (n, 3)
        Gravity-positive accelerometer in g.
    fs_hz : float
        Sampling rate in Hz (> 0).
    mag : array_like, shape (n, 3), optional
        Magnetometer (any unit) for 9D fusion; default 6D.
    gyro_noise_dps_rthz : float, default 0.05
        Gyroscope rate noise density in deg/s/sqrt(Hz) (process noise). The
        filter has no bias state, so this covers white noise (about
        0.01 deg/s/sqrt(Hz) for MEMS gyroscopes) and unestimated bias drift.
    obs_noise_deg : float, default 2.0
        Standard deviation of the gradient-descent orientation per sample, in
        degrees (accelerometer noise plus motion acceleration of slow human
        movement). With the default noise density the accelerometer time
        constant is about ``obs / (gyro sqrt(fs))`` = 2.4 s at 285 Hz.
    unobserved_yaw_deg : float, default 180.0
        Observation standard deviation about the vertical when no
        magnetometer is given (gravity does not observe yaw).
    init_error_deg : float, default 5.0
        Initial orientation standard deviation.
    step, iterations : float, int
        Gradient-descent step and iterations per sample
        (:func:`gradient_descent_observation`), started at the prediction;
        default 0.1 and 1: the capped step ``|f| / 2`` along the normalised
        gravity gradient is the geodesic tilt correction, exact to third
        order in the (small) innovation, so more iterations change nothing
        that matters (BROAD: < 0.01 deg) and cost time.
    method : {'exact', 'euler'}
        Propagation with the exact transition matrix or the manual's
        first-order one.
    saturated : array_like of bool, shape (n,), optional
        True where the accelerometer must not be used (prediction only).
    init_window_s : float, default 0.1
        Initial tilt from the mean accelerometer over this first window.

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
    real matrix inverse (Cholesky solve): the lab's trunk EKF omitted the
    inverse, a defect (reference facts section 4). The state is normalised
    after each step. ``P`` stays in the tangent space of the unit sphere
    (``P q = 0``), ``P = Xi(q) C Xi(q)^T / 4`` with ``C`` the 3x3 body-frame
    angle covariance, and the kernel propagates and updates ``C`` (every
    4x4 product above keeps that form; the gain only sees the tangent part
    ``2 vec(q^* z)`` of the innovation ``z - q``).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> acc = np.tile([-0.5, 0.0, np.sqrt(0.75)], (300, 1))
    >>> q = quaternion_ekf(np.zeros((300, 3)), acc, 100.0)
    >>> print(round(float(quat_pitch_deg(q[-1])), 4))
    30.0
    """
    gyr, acc, fs, mag, gyr_ok, acc_ok, mag_ok = _prepare(gyro_rps, acc_g, fs_hz, mag, saturated)
    if method not in ("exact", "euler"):
        raise ValueError(f"method must be 'exact' or 'euler', got {method!r}")
    if int(iterations) != iterations or iterations < 1:
        raise ValueError(f"iterations must be a positive integer, got {iterations!r}")
    var_gyro = (_check_positive(gyro_noise_dps_rthz, "gyro_noise_dps_rthz") * _DEG) ** 2 * fs
    var_obs = (_check_positive(obs_noise_deg, "obs_noise_deg") * _DEG) ** 2
    var_yaw = (_check_positive(unobserved_yaw_deg, "unobserved_yaw_deg") * _DEG) ** 2
    p0 = (_check_positive(init_error_deg, "init_error_deg") * _DEG) ** 2
    q0 = _initial_quat(acc, acc_ok, fs, init_window_s)
    use_mag = mag is not None and bool(mag_ok.any())
    if mag is None:
        mag, mag_ok = np.zeros((1, 3)), np.zeros(1, dtype=bool)
    return _k_qekf(gyr, gyr_ok, acc, acc_ok, mag, np.ascontiguousarray(mag_ok), use_mag, 1.0 / fs,
                   q0, var_gyro, var_obs, var_yaw, p0, _check_positive(step, "step"),
                   int(iterations), method == "euler")


# --------------------------------------------------------------------------
# the project's best filter: velocity-aided multiplicative EKF with gyro bias,
# rest detection, optional RTS smoothing (offline)
# --------------------------------------------------------------------------

_G0 = STANDARD_GRAVITY_MS2
#: error-state size of the MEKF: attitude (3), gyro bias (3), velocity (3), horizontal mean velocity (2)
_NS = 11
_NTRI = _NS * (_NS + 1) // 2
# width of a row of the smoother's store: q, b, v, u (12), P_pred packed (_NTRI), the
# transition blocks (36), predicted q and v (7), process noise (2)
_ST_W = 57 + _NTRI


@numba.njit(cache=True)
def _rotmat(w, x, y, z, R):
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


@numba.njit(cache=True)
def _col_update(P, dx, col, y, r, ph):
    """Scalar measurement ``y = dx[col] + noise(r)``: update ``dx`` and ``P`` (n x n) in place."""
    ns = _NS
    for i in range(ns):
        ph[i] = P[i, col]
    inv = 1.0 / (ph[col] + r)
    innov = y - dx[col]
    for i in range(ns):
        dx[i] += ph[i] * inv * innov
    for i in range(ns):
        ki = ph[i] * inv
        for j in range(i, ns):
            v = P[i, j] - ki * ph[j]
            P[i, j] = v
            P[j, i] = v


@numba.njit(cache=True)
def _pack_lower(P, dst):
    """Row-major lower triangle of the symmetric P (n x n) into dst (n (n + 1) / 2)."""
    c = 0
    for i in range(P.shape[0]):
        for j in range(i + 1):
            dst[c] = P[i, j]
            c += 1


@numba.njit(cache=True)
def _diff_update(P, dx, c1, c2, y, r, ph):
    """Scalar measurement ``y = dx[c1] - dx[c2] + noise(r)``: update ``dx`` and ``P`` in place."""
    ns = _NS
    for i in range(ns):
        ph[i] = P[i, c1] - P[i, c2]
    inv = 1.0 / (ph[c1] - ph[c2] + r)
    innov = y - dx[c1] + dx[c2]
    for i in range(ns):
        dx[i] += ph[i] * inv * innov
    for i in range(ns):
        ki = ph[i] * inv
        for j in range(i, ns):
            v = P[i, j] - ki * ph[j]
            P[i, j] = v
            P[j, i] = v


@numba.njit(cache=True)
def _propagate_cross(P, F, c0, qu, p0):
    """Columns ``c0:`` (states with an identity transition) of P: ``P[:9, c] <- F9 P[:9, c]``.

    ``F9`` is the 9x9 block transition (:func:`_block_transition`); the states from ``c0`` on
    have an identity transition and no coupling, so their block only gains ``qu`` on the
    diagonal. ``p0`` is scratch space of at least 9 floats.
    """
    ns = _NS
    for c in range(c0, ns):
        for i in range(9):
            p0[i] = P[i, c]
        for i in range(3):
            s1 = 0.0
            s3 = p0[6 + i]
            for m in range(3):
                s1 += F[i, m] * p0[m] + F[i, 3 + m] * p0[3 + m]
                s3 += F[6 + i, m] * p0[m] + F[6 + i, 3 + m] * p0[3 + m]
            P[i, c] = s1
            P[6 + i, c] = s3
        for i in range(9):
            P[c, i] = P[i, c]
        P[c, c] += qu


@numba.njit(cache=True)
def _block_transition(Rs, Re, SR, u, Dacc, dt, F):
    """F (9x9) of one block: [[Re^T Rs, -dt Re^T SR, 0], [0, I, 0], [g dt [u x] Rs, -g dt^2 Dacc, I]]."""
    for i in range(9):
        for j in range(9):
            F[i, j] = 0.0
        F[i, i] = 1.0
    for i in range(3):
        for j in range(3):
            a = 0.0
            b = 0.0
            for m in range(3):
                a += Re[m, i] * Rs[m, j]
                b += Re[m, i] * SR[m, j]
            F[i, j] = a
            F[i, 3 + j] = -dt * b
            F[6 + i, 3 + j] = -_G0 * dt * dt * Dacc[i, j]
    # [u x] Rs
    for j in range(3):
        F[6, j] = _G0 * dt * (-u[2] * Rs[1, j] + u[1] * Rs[2, j])
        F[7, j] = _G0 * dt * (u[2] * Rs[0, j] - u[0] * Rs[2, j])
        F[8, j] = _G0 * dt * (-u[1] * Rs[0, j] + u[0] * Rs[1, j])


@numba.njit(cache=True)
def _propagate9(P, F, T, qth, qb, qv):
    """P <- F P F^T + diag(qth I, qb I, qv I) for F = [[A, B, 0], [0, I, 0], [C, D, I]].

    Only the blocks A = F[0:3, 0:3], B = F[0:3, 3:6], C = F[6:9, 0:3] and D = F[6:9, 3:6] are
    read; the other blocks are those of the identity (see :func:`_block_transition`).
    """
    # T = F P
    for j in range(9):
        for i in range(3):
            s = 0.0
            for m in range(3):
                s += F[i, m] * P[m, j] + F[i, 3 + m] * P[3 + m, j]
            T[i, j] = s
            T[3 + i, j] = P[3 + i, j]
            s = P[6 + i, j]
            for m in range(3):
                s += F[6 + i, m] * P[m, j] + F[6 + i, 3 + m] * P[3 + m, j]
            T[6 + i, j] = s
    # P = T F^T (symmetric)
    for i in range(9):
        for jj in range(3):
            s = 0.0
            for m in range(3):
                s += T[i, m] * F[jj, m] + T[i, 3 + m] * F[jj, 3 + m]
            P[i, jj] = s
            P[i, 3 + jj] = T[i, 3 + jj]
            s = T[i, 6 + jj]
            for m in range(3):
                s += T[i, m] * F[6 + jj, m] + T[i, 3 + m] * F[6 + jj, 3 + m]
            P[i, 6 + jj] = s
    for i in range(9):
        for j in range(i + 1, 9):
            a = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = a
            P[j, i] = a
    for i in range(3):
        P[i, i] += qth
        P[3 + i, 3 + i] += qb
        P[6 + i, 6 + i] += qv


@numba.njit(cache=True)
def _chol_solve_packed(pp, L, e):
    """Solve ``A x = e`` in place (``e <- x``) for the SPD A (_NS x _NS) given as the row-major
    packed lower triangle ``pp`` (:func:`_pack_lower`); ``L`` (_NS x _NS) is scratch space.

    Row-wise Cholesky ``A = L L^T`` fused with the forward substitution ``L y = e``, then
    ``L^T x = y``, read straight from the packed store (no copy into a square matrix). The
    reciprocal of each diagonal element is kept on the diagonal of ``L`` and multiplied by:
    one division per row instead of one per element (the divisions, not the multiply-adds,
    are the critical path of an 11x11 factorization); this differs from dividing by at most
    one rounding per element.
    """
    ns = _NS
    c = 0
    for i in range(ns):
        for j in range(i):
            s = pp[c]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s * L[j, j]
            c += 1
        d = pp[c]
        for k in range(i):
            d -= L[i, k] * L[i, k]
        if d <= 0.0:
            d = 1e-300
        r = 1.0 / math.sqrt(d)
        L[i, i] = r
        c += 1
        s = e[i]
        for k in range(i):
            s -= L[i, k] * e[k]
        e[i] = s * r
    for i in range(ns - 1, -1, -1):
        s = e[i]
        for k in range(i + 1, ns):
            s -= L[k, i] * e[k]
        e[i] = s * L[i, i]


@numba.njit(cache=True)
def _smoothed_block(out, s0w, s0x, s0y, s0z, s1w, s1x, s1y, s1z, qf, qp, k0, k1):
    """Per-sample output of one block of the smoother (samples ``k0 + 1 .. k1``).

    The forward nominal attitude (still in ``out`` between block ends) corrected by the
    smoothing correction, expressed in the navigation frame (where an attitude error stays
    constant under gyro propagation) and interpolated linearly from the correction at the
    block start (smoothed ``s0`` vs filtered ``qf``) to the one at the block end (smoothed
    ``s1`` vs predicted ``qp``).
    """
    ew, ex0, ey0, ez0 = _qmul(s0w, s0x, s0y, s0z, qf[0], -qf[1], -qf[2], -qf[3])
    if ew < 0.0:
        ex0, ey0, ez0 = -ex0, -ey0, -ez0
    ew, ex1, ey1, ez1 = _qmul(s1w, s1x, s1y, s1z, qp[0], -qp[1], -qp[2], -qp[3])
    if ew < 0.0:
        ex1, ey1, ez1 = -ex1, -ey1, -ez1
    span = float(k1 - k0)
    for k in range(k0 + 1, k1):
        al = (k - k0) / span
        cx = ex0 + al * (ex1 - ex0)
        cy = ey0 + al * (ey1 - ey0)
        cz = ez0 + al * (ez1 - ez0)
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = _normalized(
            *_qmul(1.0, cx, cy, cz, out[k, 0], out[k, 1], out[k, 2], out[k, 3]))
    out[k1, 0], out[k1, 1], out[k1, 2], out[k1, 3] = s1w, s1x, s1y, s1z


@numba.njit(cache=True)
def _k_vmekf(gyr, gyr_ok, acc, acc_ok, dt, q0, block, var_att0, var_bias0, var_vel0, qth, qb, qv,
             qv_unknown, var_vel, var_rest, rest_th_gyr, rest_th_acc, rest_min_s, rest_alpha,
             offline, var_mean0, qu, var_zupt, still_th_gyr, still_th_acc, still_min_s, gate2,
             acc_int, acc_int_ok, qv_clip, out, st):
    """The velocity-aided MEKF (:func:`mekf_orientation`); ``out`` (n, 4) receives the
    quaternions; with ``offline`` the smoother's store ``st`` (blocks + 1, _ST_W) holds one
    contiguous row per block end (views below; block ``j`` ends at sample
    ``min(j * block, n - 1)``)."""
    n = gyr.shape[0]
    st_q = st[:, 0:4]
    st_b = st[:, 4:7]
    st_v = st[:, 7:10]
    st_u = st[:, 10:12]
    # the predicted covariance as a packed lower triangle, the transition as its four
    # non-trivial 3x3 blocks and the process noise of the block (attitude, velocity; the bias
    # and mean-velocity noise are m qb and m qu): all the smoother needs (see below)
    st_Pp = st[:, 12:12 + _NTRI]
    st_F = st[:, 12 + _NTRI:48 + _NTRI]
    st_qp = st[:, 48 + _NTRI:52 + _NTRI]
    st_vp = st[:, 52 + _NTRI:55 + _NTRI]
    st_qn = st[:, 55 + _NTRI:57 + _NTRI]
    P = np.zeros((_NS, _NS))
    for i in range(3):
        P[i, i] = var_att0
        P[3 + i, 3 + i] = var_bias0
        P[6 + i, 6 + i] = var_vel0
    P[9, 9] = var_mean0
    P[10, 10] = var_mean0
    F = np.empty((9, 9))
    T = np.empty((_NS, _NS))
    ph = np.empty(_NS)
    dx = np.zeros(_NS)
    ub = np.zeros(2)
    d = np.empty(_NS)
    Rs = np.empty((3, 3))
    Rn = np.empty((3, 3))
    SR = np.zeros((3, 3))
    Dacc = np.zeros((3, 3))
    u = np.zeros(3)
    gsum = np.zeros(3)
    b = np.zeros(3)
    v = np.zeros(3)
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    _rotmat(w, x, y, z, Rs)
    for i in range(3):
        for j in range(3):
            Rn[i, j] = Rs[i, j]
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = w, x, y, z
    if offline:
        st_q[0, 0], st_q[0, 1], st_q[0, 2], st_q[0, 3] = w, x, y, z
        for i in range(3):
            st_b[0, i] = 0.0
            st_v[0, i] = 0.0
        st_u[0, 0] = 0.0
        st_u[0, 1] = 0.0
    gl0, gl1, gl2 = gyr[0, 0], gyr[0, 1], gyr[0, 2]
    al0, al1, al2 = acc[0, 0], acc[0, 1], acc[0, 2]
    rest_t = 0.0
    still_t = 0.0
    # | |a| - 1 | < still_th_acc  <=>  (1 - th)^2 < |a|^2 < (1 + th)^2  (th < 1)
    still_lo2 = (1.0 - still_th_acc) ** 2 if still_th_acc < 1.0 else -1.0
    still_hi2 = (1.0 + still_th_acc) ** 2
    m = 0
    rest_all = True
    qth_sum = 0.0
    qv_sum = 0.0
    jb = 0
    for k in range(1, n):
        # ---- nominal attitude with the bias-corrected rate
        if gyr_ok[k]:
            wx, wy, wz = gyr[k, 0] - b[0], gyr[k, 1] - b[1], gyr[k, 2] - b[2]
            qth_sum += qth
        else:
            wx, wy, wz = 0.0, 0.0, 0.0
            qth_sum += qth * 1e4
            rest_all = False
        sw, sx, sy, sz = _exp_half(wx, wy, wz, dt)
        w, x, y, z = _normalized(*_qmul(w, x, y, z, sw, sx, sy, sz))
        _rotmat(w, x, y, z, Rn)
        for i in range(3):
            for j in range(3):
                SR[i, j] += Rn[i, j]
        # ---- nominal velocity: kinematic acceleration g (e_z - R a), with the attitude R at
        # the time of the sample a (after the step: exact for a pure rotation); a saturated
        # (clipped) sample is integrated with the extra noise of what the clipping removed
        if acc_int_ok[k]:
            a0, a1, a2 = acc_int[k, 0], acc_int[k, 1], acc_int[k, 2]
            n0 = Rn[0, 0] * a0 + Rn[0, 1] * a1 + Rn[0, 2] * a2
            n1 = Rn[1, 0] * a0 + Rn[1, 1] * a1 + Rn[1, 2] * a2
            n2 = Rn[2, 0] * a0 + Rn[2, 1] * a1 + Rn[2, 2] * a2
            v[0] -= _G0 * dt * n0
            v[1] -= _G0 * dt * n1
            v[2] += _G0 * dt * (1.0 - n2)
            # Dacc += [n x] SR  (SR = sum of R over the block so far, this step included)
            for j in range(3):
                Dacc[0, j] += -n2 * SR[1, j] + n1 * SR[2, j]
                Dacc[1, j] += n2 * SR[0, j] - n0 * SR[2, j]
                Dacc[2, j] += -n1 * SR[0, j] + n0 * SR[1, j]
            u[0] += n0
            u[1] += n1
            u[2] += n2
            qv_sum += qv if acc_ok[k] else qv + qv_clip
        else:
            qv_sum += qv + qv_unknown
        m += 1
        # ---- rest detection (vqf-like: deviations from first-order low-passes)
        if gyr_ok[k] and acc_ok[k]:
            g0, g1, g2 = gyr[k, 0], gyr[k, 1], gyr[k, 2]
            gsum[0] += g0
            gsum[1] += g1
            gsum[2] += g2
            gl0 += rest_alpha * (g0 - gl0)
            gl1 += rest_alpha * (g1 - gl1)
            gl2 += rest_alpha * (g2 - gl2)
            al0 += rest_alpha * (acc[k, 0] - al0)
            al1 += rest_alpha * (acc[k, 1] - al1)
            al2 += rest_alpha * (acc[k, 2] - al2)
            dg = (g0 - gl0) ** 2 + (g1 - gl1) ** 2 + (g2 - gl2) ** 2
            da = (acc[k, 0] - al0) ** 2 + (acc[k, 1] - al1) ** 2 + (acc[k, 2] - al2) ** 2
            big = max(abs(gl0), max(abs(gl1), abs(gl2))) > rest_th_gyr
            if dg >= rest_th_gyr * rest_th_gyr or da >= rest_th_acc * rest_th_acc or big:
                rest_t = 0.0
            else:
                rest_t += dt
            # stance / stillness: small bias-corrected rate and |a| close to 1 g
            wb = (g0 - b[0]) ** 2 + (g1 - b[1]) ** 2 + (g2 - b[2]) ** 2
            an2 = acc[k, 0] ** 2 + acc[k, 1] ** 2 + acc[k, 2] ** 2
            if wb < still_th_gyr * still_th_gyr and still_lo2 < an2 < still_hi2:
                still_t += dt
            else:
                still_t = 0.0
        else:
            rest_t = 0.0
            still_t = 0.0
        if rest_t < rest_min_s:
            rest_all = False
        if m < block and k < n - 1:
            out[k, 0], out[k, 1], out[k, 2], out[k, 3] = w, x, y, z
            continue
        # ---- block end: covariance over the block, then the measurements
        _block_transition(Rs, Rn, SR, u, Dacc, dt, F)
        _propagate9(P, F, T, qth_sum, m * qb, qv_sum)
        _propagate_cross(P, F, 9, m * qu, d)
        jb += 1
        if offline:
            st_qp[jb, 0], st_qp[jb, 1], st_qp[jb, 2], st_qp[jb, 3] = w, x, y, z
            for i in range(3):
                st_vp[jb, i] = v[i]
            for i in range(3):
                for j in range(3):
                    st_F[jb, 3 * i + j] = F[i, j]
                    st_F[jb, 9 + 3 * i + j] = F[i, 3 + j]
                    st_F[jb, 18 + 3 * i + j] = F[6 + i, j]
                    st_F[jb, 27 + 3 * i + j] = F[6 + i, 3 + j]
            st_qn[jb, 0] = qth_sum
            st_qn[jb, 1] = qv_sum
            _pack_lower(P, st_Pp[jb])
        for i in range(_NS):
            dx[i] = 0.0
        if rest_all:
            # at rest the gyroscope measures its bias
            for i in range(3):
                _col_update(P, dx, 3 + i, gsum[i] / m - b[i], var_rest / m, ph)
        if rest_all or still_t >= still_min_s:
            # zero-velocity update: the sensor at rest, or the foot in stance unless the
            # inertial velocity is known to be non-zero (innovation beyond the gate; tested
            # before the mean-velocity pseudo-measurement below, which pulls v towards u)
            ok = True
            for i in range(3 if not rest_all else 0):
                iv = -v[i] - dx[6 + i]
                if iv * iv > gate2 * (P[6 + i, 6 + i] + var_zupt):
                    ok = False
            if ok:
                for i in range(3):
                    _col_update(P, dx, 6 + i, -v[i], var_zupt, ph)
        # the velocity is its horizontal mean plus bounded movement: v - [u, 0] = 0 + noise
        # (density var_vel per sample)
        _diff_update(P, dx, 6, 9, ub[0] - v[0], var_vel / m, ph)
        _diff_update(P, dx, 7, 10, ub[1] - v[1], var_vel / m, ph)
        _col_update(P, dx, 8, -v[2], var_vel / m, ph)
        w, x, y, z = _normalized(*_qmul(w, x, y, z, 1.0, 0.5 * dx[0], 0.5 * dx[1], 0.5 * dx[2]))
        for i in range(3):
            b[i] += dx[3 + i]
            v[i] += dx[6 + i]
        ub[0] += dx[9]
        ub[1] += dx[10]
        _rotmat(w, x, y, z, Rn)
        for i in range(3):
            u[i] = 0.0
            gsum[i] = 0.0
            for j in range(3):
                Rs[i, j] = Rn[i, j]
                SR[i, j] = 0.0
                Dacc[i, j] = 0.0
        m = 0
        rest_all = True
        qth_sum = 0.0
        qv_sum = 0.0
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = w, x, y, z
        if offline:
            st_q[jb, 0], st_q[jb, 1], st_q[jb, 2], st_q[jb, 3] = w, x, y, z
            for i in range(3):
                st_b[jb, i] = b[i]
                st_v[jb, i] = v[i]
            st_u[jb, 0] = ub[0]
            st_u[jb, 1] = ub[1]
    if not offline:
        return out
    # ---- Rauch-Tung-Striebel smoother over the block states (error-state form):
    # dx_j = P_j F^T P_pred^-1 e with e = x_{j+1}^s - x_{j+1|j}; as P_pred = F P_j F^T + Q,
    # P_j F^T = F^-1 (P_pred - Q) and dx_j = F^-1 (e - Q P_pred^-1 e): neither P_j nor a
    # product with it is needed. F^-1 of F = [[A, B, 0], [0, I, 0], [C, D, I]] (A a rotation,
    # A^-1 = A^T; the identity for u): z_b = y_b, z_a = A^T (y_a - B z_b),
    # z_c = y_c - C z_a - D z_b.
    e = np.empty(_NS)
    w_ = np.empty(_NS)
    # the smoothed attitude at the end of the block (s1) and at its start (s0); the smoothed
    # bias overwrites the filtered one (st_b[j] is read once, before)
    s1w, s1x, s1y, s1z = st_q[jb, 0], st_q[jb, 1], st_q[jb, 2], st_q[jb, 3]
    sv0, sv1, sv2 = st_v[jb, 0], st_v[jb, 1], st_v[jb, 2]
    su0, su1 = st_u[jb, 0], st_u[jb, 1]
    for j in range(jb - 1, -1, -1):
        k0 = j * block
        k1 = min(k0 + block, n - 1)
        mb = k1 - k0
        pw, px, py, pz = st_qp[j + 1, 0], st_qp[j + 1, 1], st_qp[j + 1, 2], st_qp[j + 1, 3]
        ew, ex, ey, ez = _qmul(pw, -px, -py, -pz, s1w, s1x, s1y, s1z)
        sg = 2.0 if ew >= 0.0 else -2.0
        e[0], e[1], e[2] = sg * ex, sg * ey, sg * ez
        for i in range(3):
            e[3 + i] = st_b[j + 1, i] - st_b[j, i]
        e[6] = sv0 - st_vp[j + 1, 0]
        e[7] = sv1 - st_vp[j + 1, 1]
        e[8] = sv2 - st_vp[j + 1, 2]
        e[9] = su0 - st_u[j, 0]
        e[10] = su1 - st_u[j, 1]
        for i in range(_NS):
            w_[i] = e[i]
        _chol_solve_packed(st_Pp[j + 1], T, e)  # e <- P_pred^-1 e
        # w = e - Q P_pred^-1 e
        qa, qbb, qvv, quu = st_qn[j + 1, 0], mb * qb, st_qn[j + 1, 1], mb * qu
        for i in range(3):
            w_[i] -= qa * e[i]
            w_[3 + i] -= qbb * e[3 + i]
            w_[6 + i] -= qvv * e[6 + i]
        w_[9] -= quu * e[9]
        w_[10] -= quu * e[10]
        # d = F^-1 w
        fj = st_F[j + 1]
        for i in range(3):
            d[3 + i] = w_[3 + i]
        for i in range(3):
            ya = w_[i]
            for r in range(3):
                ya -= fj[9 + 3 * i + r] * d[3 + r]
            e[i] = ya  # y_a - B z_b (e is free now)
        for i in range(3):
            d[i] = fj[i] * e[0] + fj[3 + i] * e[1] + fj[6 + i] * e[2]
        for i in range(3):
            zc = w_[6 + i]
            for r in range(3):
                zc -= fj[18 + 3 * i + r] * d[r] + fj[27 + 3 * i + r] * d[3 + r]
            d[6 + i] = zc
        d[9] = w_[9]
        d[10] = w_[10]
        fw, fx, fy, fz = st_q[j, 0], st_q[j, 1], st_q[j, 2], st_q[j, 3]
        s0w, s0x, s0y, s0z = _normalized(
            *_qmul(fw, fx, fy, fz, 1.0, 0.5 * d[0], 0.5 * d[1], 0.5 * d[2]))
        for i in range(3):
            st_b[j, i] = st_b[j, i] + d[3 + i]
        sv0, sv1, sv2 = st_v[j, 0] + d[6], st_v[j, 1] + d[7], st_v[j, 2] + d[8]
        su0, su1 = st_u[j, 0] + d[9], st_u[j, 1] + d[10]
        # the samples of block j (here, not in a pass of its own: this work does not depend
        # on the next smoothing step, and fills the time the CPU waits for that chain)
        _smoothed_block(out, s0w, s0x, s0y, s0z, s1w, s1x, s1y, s1z, st_q[j], st_qp[j + 1],
                        k0, k1)
        s1w, s1x, s1y, s1z = s0w, s0x, s0y, s0z
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = s1w, s1x, s1y, s1z
    return out


_MEKF_DEFAULTS = dict(
    gyro_noise_dps_rthz=0.01,
    bias_rw_dps_rts=0.01,
    acc_noise_g_rthz=150e-6,
    velocity_noise_ms_rts=0.1,
    mean_velocity_rw_ms_rts=0.01,
    init_mean_velocity_ms=1.0,
    zupt_velocity_ms=0.02,
    stance_gyro_dps=50.0,
    stance_acc_g=0.1,
    stance_min_s=0.05,
    zupt_gate_sigma=3.0,
    clipped_excess_g=None,
    update_hz=10.0,
    init_error_deg=2.0,
    init_bias_dps=0.5,
    init_velocity_ms=0.3,
    rest_gyro_dps=2.0,
    rest_acc_g=0.05,
    rest_min_s=1.5,
    rest_tau_s=0.5,
    init_window_s=0.1,
)


def _mekf_params(fs, p):
    """Kernel parameters (SI, per sample or per step) from the physical ones."""
    unknown = set(p) - set(_MEKF_DEFAULTS)
    if unknown:
        raise ValueError(f"unknown parameter(s) {sorted(unknown)}; allowed: {sorted(_MEKF_DEFAULTS)}")
    q = dict(_MEKF_DEFAULTS, **p)
    for name in ("gyro_noise_dps_rthz", "acc_noise_g_rthz", "velocity_noise_ms_rts", "update_hz",
                 "init_error_deg", "init_bias_dps", "init_velocity_ms", "rest_gyro_dps",
                 "rest_acc_g", "rest_tau_s"):
        _check_positive(q[name], name)
    if q["clipped_excess_g"] is not None:
        _check_nonneg(q["clipped_excess_g"], "clipped_excess_g")
    for name in ("bias_rw_dps_rts", "rest_min_s", "init_window_s", "mean_velocity_rw_ms_rts",
                 "stance_gyro_dps", "stance_acc_g", "stance_min_s"):
        _check_nonneg(q[name], name)
    _check_positive(q["zupt_velocity_ms"], "zupt_velocity_ms")
    _check_positive(q["zupt_gate_sigma"], "zupt_gate_sigma")
    _check_positive(q["init_mean_velocity_ms"], "init_mean_velocity_ms")
    dt = 1.0 / fs
    sg = q["gyro_noise_dps_rthz"] * _DEG
    return dict(
        dt=dt,
        block=max(1, int(round(fs / q["update_hz"]))),
        var_att0=(q["init_error_deg"] * _DEG) ** 2,
        var_bias0=(q["init_bias_dps"] * _DEG) ** 2,
        var_vel0=q["init_velocity_ms"] ** 2,
        var_mean0=q["init_mean_velocity_ms"] ** 2,
        qu=q["mean_velocity_rw_ms_rts"] ** 2 * dt,  # mean-velocity random walk per step ((m/s)^2)
        var_zupt=q["zupt_velocity_ms"] ** 2,
        still_th_gyr=q["stance_gyro_dps"] * _DEG,
        still_th_acc=q["stance_acc_g"],
        still_min_s=q["stance_min_s"],
        gate2=q["zupt_gate_sigma"] ** 2,
        qth=sg * sg * dt,  # angle random walk per step (rad^2)
        qb=(q["bias_rw_dps_rts"] * _DEG) ** 2 * dt,  # bias random walk per step ((rad/s)^2)
        qv=(_G0 * q["acc_noise_g_rthz"]) ** 2 * dt,  # velocity random walk per step ((m/s)^2)
        qv_unknown=(_G0 * dt) ** 2,  # an unusable acc sample: kinematic acc unknown to +-1 g
        # a clipped sample: what the clipping cut off (None: saturated samples not integrated)
        qv_clip=(_G0 * dt * (q["clipped_excess_g"] or 0.0)) ** 2,
        integrate_clipped=q["clipped_excess_g"] is not None,
        var_vel=q["velocity_noise_ms_rts"] ** 2 * fs,  # per-sample variance of v = 0
        var_rest=sg * sg * fs,  # per-sample gyro noise variance ((rad/s)^2)
        rest_th_gyr=q["rest_gyro_dps"] * _DEG,
        rest_th_acc=q["rest_acc_g"],
        rest_min_s=q["rest_min_s"],
        rest_alpha=dt / (q["rest_tau_s"] + dt),
    ), q["init_window_s"]


def _clipped_acc(acc_g, acc, acc_ok, saturated):
    """Accelerometer rows the velocity integrates: the valid ones and the saturated (clipped)
    but finite, non-zero ones; the same arrays when nothing is saturated."""
    if saturated is None or not np.asarray(saturated).any():
        return acc, acc_ok
    raw = np.asarray(acc_g, dtype=float)
    clipped = np.asarray(saturated).astype(bool) & _valid_rows(raw) & ~acc_ok
    use = acc_ok | clipped
    return np.ascontiguousarray(np.where(use[:, None], raw, 0.0)), np.ascontiguousarray(use)


def mekf_orientation(gyro_rps, acc_g, fs_hz, offline=False, saturated=None, **params):
    """The project's best 6D orientation filter: velocity-aided multiplicative EKF.

    Parameters
    ----------
    gyro_rps : array_like, shape (n, 3)
        Body-frame rate in rad/s (see :mod:`gaitwatch_lib.conventions`); NaN
        rows are zero rate with inflated process noise.
    acc_g : array_like, shape (n, 3)
        Gravity-positive accelerometer in g; NaN, all-zero and ``saturated``
        rows are not used (their kinematic acceleration is taken as unknown,
        +-1 g), except that with ``clipped_excess_g`` a saturated row's
        clipped reading is integrated into the velocity (it stays out of
        the rest and stance detection).
    fs_hz : float
        Sampling rate in Hz (> 0).
    offline : bool, default False
        ``True``: forward filter plus a Rauch-Tung-Striebel smoother over
        the whole recording (acausal; memory ``O(n)``: the predicted 11x11
        covariance packed, four 3x3 transition blocks and the nominal
        states per update, 123 floats, i.e. about 4.3 floats per sample at
        285 Hz with ``update_hz=10``).
    saturated : array_like of bool, shape (n,), optional
        True where the accelerometer must not be trusted (saturated, i.e.
        clipped at its range, or otherwise bad).
    **params
        Physical parameters (defaults, and where they come from; none was
        fitted to the benchmark data):

        - ``gyro_noise_dps_rthz=0.01``: gyro rate noise density,
          deg/s/sqrt(Hz) (MEMS data sheets: 0.004-0.015).
        - ``bias_rw_dps_rts=0.01``: gyro bias random walk, deg/s/sqrt(s):
          the bias wanders about 0.1 deg/s in 100 s, vqf's model of the bias
          in motion (``biasSigmaMotion`` 0.1 deg/s over
          ``biasForgettingTime`` 100 s) and the order of the warm-up drift of
          a body-worn MEMS gyroscope; 0.002-0.01 was compared on the training
          study (seed 1), 0.01 was best.
        - ``acc_noise_g_rthz=150e-6``: accelerometer noise density,
          g/sqrt(Hz) (MEMS data sheets: 100-300 ug/sqrt(Hz)).
        - ``velocity_noise_ms_rts=0.1``: the sensor's velocity minus its
          horizontal mean ``u`` (below) is modelled as zero-mean white noise
          of this density, m/s*sqrt(s). What matters is its density at the
          sub-Hz frequencies where the tilt is corrected: a body segment's
          excursion about its mean path is bounded (a leg's by about half a
          step, a hand-held unit's by the arm), so its velocity has little
          power there even when it reaches 1-3 m/s within a stride; slow
          movement of about 0.07 m/s changing sign within a second gives
          ``0.07 * sqrt(2 * 1 s)`` = 0.1. 0.05-0.3 was compared on the
          training study (seed 1), 0.1 was best.
        - ``mean_velocity_rw_ms_rts=0.01``: random walk of the horizontal
          mean velocity ``u`` (navigation frame), m/s/sqrt(s): a walking
          speed that wanders by about 0.1 m/s in 100 s (steady overground
          walking; chosen among 0.005-0.05 on the project's training study,
          simulation seed 1). 0 with a tiny ``init_mean_velocity_ms`` gives
          back the zero-mean model of movement in place.
        - ``init_mean_velocity_ms=1.0``: initial standard deviation of ``u``
          (a recording may start during a walk of up to about 1.5 m/s).
        - ``zupt_velocity_ms=0.02``: standard deviation of the zero-velocity
          update (a foot in stance rolls at a few cm/s; Foxlin 2005,
          "Pedestrian tracking with shoe-mounted inertial sensors", uses
          0.01 m/s).
        - ``stance_gyro_dps=50.0``, ``stance_acc_g=0.1``, ``stance_min_s=0.05``:
          stance detection, after Jimenez et al. 2009 ("A comparison of
          pedestrian dead-reckoning algorithms using a low-cost MEMS IMU",
          WISP): bias-corrected rate below 50 deg/s and ``|a|`` within
          0.1 g (1 m/s^2) of 1 g (their rate and magnitude conditions), here
          for at least 50 ms (a foot is flat for 0.2-0.6 s of each stride).
          ``stance_gyro_dps=0`` disables it. On a treadmill the stance foot
          moves with the belt, which the gate below is meant to catch (not
          verified on treadmill data).
        - ``zupt_gate_sigma=3.0``: a stance zero-velocity update is skipped
          when the filter's velocity is more than this many standard
          deviations from zero on any axis (a chi-square gate, 99.7 %): a
          sensor that is merely turning slowly while moving (a thigh in
          stance, a hand-held unit) is not stopped.
        - ``clipped_excess_g=None``: off by default (``saturated`` rows are
          not integrated). When the mask flags clipping only, a number is the
          standard deviation (g, per sample) of the kinematic acceleration a
          clipped reading misses, and the clipped reading is integrated into
          the velocity: it is a better estimate of an impact than none
          (integrating zero reads the impact's velocity change as a tilt).
          The impacts of walking exceed a 2 g range by about 1 g for a few
          ms; on the training study (seed 1) 1 g improved walking (fast
          walking 1.70 -> 1.32 deg) without loss on jumping (3 g favours
          jumping, 0.3 g walking). Not for a mask of garbage samples.
        - ``update_hz=10``: rate of the covariance propagation and of the
          measurement updates (the block transition is exact, only the
          process noise is lumped); the attitude and velocity are integrated
          at every sample. 10 Hz is about 50 times the bandwidth of the tilt
          correction (time constant of seconds); on BROAD 10, 20 or 285 Hz
          give the same RMSE to 0.001 deg.
        - ``init_error_deg=2.0``, ``init_bias_dps=0.5`` (vqf's
          ``biasSigmaInit``), ``init_velocity_ms=0.3``: initial standard
          deviations.
        - ``rest_gyro_dps=2.0``, ``rest_acc_g=0.05``, ``rest_min_s=1.5``,
          ``rest_tau_s=0.5``: rest detection, vqf's defaults (``restThGyr``,
          ``restThAcc`` = 0.5 m/s^2, ``restMinT``, ``restFilterTau``).
        - ``init_window_s=0.1``: initial tilt from the mean accelerometer.

    Returns
    -------
    ndarray, shape (n, 4)
        Quaternions body -> navigation (z down); yaw is the integrated gyro
        (gravity does not observe it).

    Notes
    -----
    The accelerometer is not used as a direct tilt measurement (which
    mistakes every motion acceleration for tilt) but through the velocity
    it implies: with ``a`` gravity-positive, the kinematic acceleration is
    ``g (e_z - R a)`` (:mod:`gaitwatch_lib.conventions`), integrated into a
    navigation-frame velocity ``v``; a tilt error ``dtheta`` makes ``v``
    grow like ``g t dtheta`` while motion accelerations integrate to a
    bounded velocity, and the pseudo-measurement ``v = 0`` (noise density
    ``velocity_noise_ms_rts``) corrects the tilt: a second-order low-pass on
    the motion acceleration, like vqf's filtering of the accelerometer in an
    almost inertial frame, but inside a Kalman filter that also estimates
    the gyro bias. Nominal state ``q``, ``b`` (rad/s), ``v`` (m/s), ``u``
    (m/s, horizontal); error state ``[dtheta, db, dv, du]`` with
    ``q_true = q * exp(dtheta / 2)`` (body frame). Per sample
    ``q_k = q_{k-1} * exp((w_k - b) dt / 2)`` and
    ``v_k = v_{k-1} + g dt (e_z - R_k a_k)``, with the attitude ``R_k`` at the
    time of the sample ``a_k`` (exact for a pure rotation; ``R_{k-1} a_k``
    would read a rotation at ``w`` as a horizontal acceleration of
    ``g w dt``, 0.2 m/s^2 at 120 deg/s and 100 Hz), i.e.

    .. math:: F_k = \\begin{bmatrix} \\Delta R_k^T & -dt I & 0 \\\\ 0 & I & 0 \\\\
       g\\,dt\\,R_k [a_k\\times] \\Delta R_k^T & -g\\,dt^2 R_k [a_k\\times] & I
       \\end{bmatrix}

    (and the identity for ``du``), composed in closed form over blocks of
    ``fs / update_hz`` samples (``prod F_k = [[R_e^T R_s, -dt R_e^T sum R_j, 0],
    [0, I, 0], [g dt [c x] R_s, -g dt^2 sum [(R_j a_j) x] S_j, I]]`` with
    ``c = sum R_j a_j``, ``S_j = sum_{i<=j} R_i``); process noise
    ``diag(sigma_g^2, sigma_b^2, (g sigma_a)^2, sigma_u^2) dt`` per sample. At rest
    (gyro within ``rest_gyro_dps`` of its low-pass and the low-pass within
    ``rest_gyro_dps`` of zero, accelerometer within ``rest_acc_g`` of its
    low-pass, for ``rest_min_s``) the mean gyro of a block measures the bias
    and the velocity is zero (zero-velocity update, ``v = 0`` with standard
    deviation ``zupt_velocity_ms``); in a detected stance (see the
    parameters) the same zero-velocity update is made unless its innovation
    fails the ``zupt_gate_sigma`` gate.
    No gating of the accelerometer by ``| |a| - 1 g |`` is needed, and it
    was tried and rejected for the direct tilt measurement of a plain MEKF:
    it keeps the samples where ``|a|`` is close to 1 g, which are those
    whose motion acceleration is horizontal, exactly the ones that tilt a
    gravity measurement (on BROAD trial 10 it made the error worse). The
    velocity is modelled as its horizontal mean plus a zero-mean movement,
    ``v = [u_x, u_y, 0] + w``: the pseudo-measurement is ``v - [u, 0] = 0``,
    and ``u`` (navigation frame, 2 states, identity transition) follows a
    random walk of density ``mean_velocity_rw_ms_rts``. Overground walking
    then does not bias the tilt: a zero-mean-only model (``u = 0``) reads
    a steady walk at 1.2 m/s as a tilt of up to 1 deg for tens of seconds.
    The tilt stays observable because a tilt error makes the velocity grow
    like ``g t dtheta`` (about 0.17 m/s^2 per degree), which the slow random
    walk of ``u`` cannot follow, and through the zero-velocity updates. The
    full error state is ``[dtheta, db, dv, du]`` (11). The RTS smoother runs on the block states,
    ``dx_j^s = P_j F^T P_{j+1|j}^{-1} (x_{j+1}^s - x_{j+1|j})``, evaluated as
    ``F^{-1} (e - Q P_{j+1|j}^{-1} e)`` with ``e = x_{j+1}^s - x_{j+1|j}`` (the
    same, as ``P_{j+1|j} = F P_j F^T + Q``; it needs neither ``P_j`` nor a
    product with it, and ``F^{-1}`` is closed-form); between block
    ends the forward attitude is corrected by the smoothing correction
    (navigation frame), interpolated linearly from one block end to the next.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> acc = np.tile([-0.5, 0.0, np.sqrt(0.75)], (300, 1))   # nose up 30 deg, at rest
    >>> q = mekf_orientation(np.zeros((300, 3)), acc, 100.0, offline=True)
    >>> print(round(float(quat_pitch_deg(q[-1])), 4))
    30.0
    """
    gyr, acc, fs, _, gyr_ok, acc_ok, _ = _prepare(gyro_rps, acc_g, fs_hz, None, saturated)
    kp, init_window_s = _mekf_params(fs, params)
    q0 = _initial_quat(acc, acc_ok, fs, init_window_s)
    acc_int, acc_int_ok = _clipped_acc(acc_g, acc, acc_ok,
                                       saturated if kp["integrate_clipped"] else None)
    n = gyr.shape[0]
    nb = (n - 1 + kp["block"] - 1) // kp["block"] + 1 if offline else 1  # blocks + the start
    # numpy-allocated (not numba-allocated) output and store: numpy asks the kernel for huge
    # pages for large arrays, which halves the cost of first touching them
    out = np.empty((n, 4))
    st = np.empty((nb, _ST_W))
    _k_vmekf(gyr, gyr_ok, acc, acc_ok, kp["dt"], q0, kp["block"], kp["var_att0"],
             kp["var_bias0"], kp["var_vel0"], kp["qth"], kp["qb"], kp["qv"],
             kp["qv_unknown"], kp["var_vel"], kp["var_rest"], kp["rest_th_gyr"],
             kp["rest_th_acc"], kp["rest_min_s"], kp["rest_alpha"], bool(offline),
             kp["var_mean0"], kp["qu"], kp["var_zupt"], kp["still_th_gyr"],
             kp["still_th_acc"], kp["still_min_s"], kp["gate2"], acc_int, acc_int_ok,
             kp["qv_clip"], out, st)
    return out


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _py_qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def _py_step_quat(omega, dt):
    nrm = float(np.linalg.norm(omega))
    if nrm > 1e-12:
        return np.concatenate([[math.cos(0.5 * nrm * dt)], math.sin(0.5 * nrm * dt) / nrm * omega])
    return np.concatenate([[1.0], 0.5 * dt * omega])


def _py_rotmat(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _py_box_plus(q, dtheta):
    q = _py_qmul(q, np.concatenate([[1.0], 0.5 * np.asarray(dtheta)]))
    return q / np.linalg.norm(q)


def _py_box_minus(q_a, q_b):
    """Body-frame rotation vector (small-angle) from q_b to q_a."""
    d = _py_qmul(q_b * np.array([1.0, -1.0, -1.0, -1.0]), q_a)
    return 2.0 * (1.0 if d[0] >= 0 else -1.0) * d[1:]


def mekf_orientation_reference(gyro_rps, acc_g, fs_hz, offline=False, saturated=None, **params):
    """Slow, readable implementation of :func:`mekf_orientation` (same API and result).

    Written with plain NumPy matrices in a Python loop as the specification
    of the numba kernel: the block transition is the product of the
    per-sample ``F_k`` (not the kernel's closed form), the measurement
    updates are joint vector updates with ``np.linalg.inv``, the smoother
    uses ``np.linalg.solve``. The tests hold the two equal. About 10^4
    samples/s: for short recordings only. See :func:`mekf_orientation` for
    the arguments and equations and :mod:`gaitwatch_lib.conventions` for
    frames and signs.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> acc = np.tile([-0.5, 0.0, np.sqrt(0.75)], (100, 1))
    >>> q = mekf_orientation_reference(np.zeros((100, 3)), acc, 100.0)
    >>> print(round(float(quat_pitch_deg(q[-1])), 4))
    30.0
    """
    gyr, acc, fs, _, gyr_ok, acc_ok, _ = _prepare(gyro_rps, acc_g, fs_hz, None, saturated)
    kp, init_window_s = _mekf_params(fs, params)
    dt, block, g = kp["dt"], kp["block"], _G0
    n = gyr.shape[0]
    I3, ez = np.eye(3), np.array([0.0, 0.0, 1.0])
    q = _initial_quat(acc, acc_ok, fs, init_window_s)
    acc_int, acc_int_ok = _clipped_acc(acc_g, acc, acc_ok,
                                       saturated if kp["integrate_clipped"] else None)
    b, v, u = np.zeros(3), np.zeros(3), np.zeros(2)
    # error state [dtheta (3), db (3), dv (3), du (2)]
    P = np.diag([kp["var_att0"]] * 3 + [kp["var_bias0"]] * 3 + [kp["var_vel0"]] * 3
                + [kp["var_mean0"]] * 2)
    out = np.empty((n, 4))
    out[0] = q
    # filtered block states, and the predictions into each block end
    hist = [dict(k=0, q=q.copy(), b=b.copy(), v=v.copy(), u=u.copy(), P=P.copy())]
    gyro_lp, acc_lp, rest_time, still_time = gyr[0].copy(), acc[0].copy(), 0.0, 0.0

    def new_block():
        return dict(F=np.eye(11), m=0, qth=0.0, qv=0.0, gsum=np.zeros(3), rest=True)

    def cols(*idx):
        H = np.zeros((len(idx), 11))
        for r, c in enumerate(idx):
            H[r, c] = 1.0
        return H

    blk = new_block()
    for k in range(1, n):
        omega = gyr[k] - b if gyr_ok[k] else np.zeros(3)
        dq = _py_step_quat(omega, dt)
        q = _py_qmul(q, dq)
        q = q / np.linalg.norm(q)
        R_new = _py_rotmat(q)
        F_k = np.eye(11)
        F_k[0:3, 0:3] = _py_rotmat(dq).T
        F_k[0:3, 3:6] = -dt * I3
        if acc_int_ok[k]:
            # the attitude at the time of the sample; dv_k = g dt R_k [a x] dtheta_k with
            # dtheta_k = dR^T dtheta_{k-1} - dt db; a clipped sample adds its own noise
            a_k = acc_int[k]
            v = v + g * dt * (ez - R_new @ a_k)
            F_k[6:9, 0:3] = g * dt * R_new @ _skew(a_k) @ F_k[0:3, 0:3]
            F_k[6:9, 3:6] = -g * dt * dt * R_new @ _skew(a_k)
            blk["qv"] += kp["qv"] + (0.0 if acc_ok[k] else kp["qv_clip"])
        else:
            blk["qv"] += kp["qv"] + kp["qv_unknown"]
        blk["F"] = F_k @ blk["F"]
        blk["qth"] += kp["qth"] if gyr_ok[k] else kp["qth"] * 1e4
        blk["m"] += 1
        if gyr_ok[k] and acc_ok[k]:
            blk["gsum"] += gyr[k]
            gyro_lp = gyro_lp + kp["rest_alpha"] * (gyr[k] - gyro_lp)
            acc_lp = acc_lp + kp["rest_alpha"] * (acc[k] - acc_lp)
            moving = (np.sum((gyr[k] - gyro_lp) ** 2) >= kp["rest_th_gyr"] ** 2
                      or np.sum((acc[k] - acc_lp) ** 2) >= kp["rest_th_acc"] ** 2
                      or np.max(np.abs(gyro_lp)) > kp["rest_th_gyr"])
            rest_time = 0.0 if moving else rest_time + dt
            th = kp["still_th_acc"]
            lo2 = (1.0 - th) ** 2 if th < 1.0 else -1.0
            still = (np.sum((gyr[k] - b) ** 2) < kp["still_th_gyr"] ** 2
                     and lo2 < np.sum(acc[k] ** 2) < (1.0 + th) ** 2)  # | |a| - 1 | < th
            still_time = still_time + dt if still else 0.0
        else:
            rest_time = 0.0
            still_time = 0.0
        if not gyr_ok[k] or rest_time < kp["rest_min_s"]:
            blk["rest"] = False
        if blk["m"] < block and k < n - 1:
            out[k] = q
            continue
        m = blk["m"]
        F = blk["F"]
        Q = np.diag([blk["qth"]] * 3 + [m * kp["qb"]] * 3 + [blk["qv"]] * 3 + [m * kp["qu"]] * 2)
        P = F @ P @ F.T + Q
        pred = dict(q=q.copy(), v=v.copy(), F=F, P=P.copy())
        dx = np.zeros(11)

        def update(H, y, r):
            nonlocal dx, P
            K = P @ H.T @ np.linalg.inv(H @ P @ H.T + r * np.eye(H.shape[0]))
            dx = dx + K @ (y - H @ dx)
            P = P - K @ H @ P

        if blk["rest"]:
            # at rest the gyroscope measures its bias
            update(cols(3, 4, 5), blk["gsum"] / m - b, kp["var_rest"] / m)
        innov = -v - dx[6:9]
        if blk["rest"] or (still_time >= kp["still_min_s"] and np.all(
                innov ** 2 <= kp["gate2"] * (np.diag(P)[6:9] + kp["var_zupt"]))):
            # zero-velocity update: the sensor is at rest, or the foot in stance unless the
            # inertial velocity is known to be non-zero (an innovation beyond the gate)
            update(cols(6, 7, 8), -v, kp["var_zupt"])
        # the velocity is its horizontal mean plus zero-mean movement: v - [u, 0] = 0
        H = cols(6, 7, 8)
        H[0, 9] = H[1, 10] = -1.0
        update(H, np.array([u[0] - v[0], u[1] - v[1], -v[2]]), kp["var_vel"] / m)
        P = 0.5 * (P + P.T)
        q = _py_box_plus(q, dx[0:3])
        b = b + dx[3:6]
        v = v + dx[6:9]
        u = u + dx[9:11]
        out[k] = q
        hist.append(dict(k=k, q=q.copy(), b=b.copy(), v=v.copy(), u=u.copy(), P=P.copy(), pred=pred))
        blk = new_block()
    if not offline:
        return out
    smoothed = [None] * len(hist)
    smoothed[-1] = dict(q=hist[-1]["q"], b=hist[-1]["b"], v=hist[-1]["v"], u=hist[-1]["u"])
    for j in range(len(hist) - 2, -1, -1):
        nxt, pred = smoothed[j + 1], hist[j + 1]["pred"]
        e = np.concatenate([_py_box_minus(nxt["q"], pred["q"]), nxt["b"] - hist[j]["b"],
                            nxt["v"] - pred["v"], nxt["u"] - hist[j]["u"]])
        d = hist[j]["P"] @ pred["F"].T @ np.linalg.solve(pred["P"], e)
        smoothed[j] = dict(q=_py_box_plus(hist[j]["q"], d[0:3]), b=hist[j]["b"] + d[3:6],
                           v=hist[j]["v"] + d[6:9], u=hist[j]["u"] + d[9:11])

    def nav_half_error(q_a, q_b):
        """Half the navigation-frame rotation vector from q_b to q_a (q_a = exp * q_b)."""
        d = _py_qmul(q_a, q_b * np.array([1.0, -1.0, -1.0, -1.0]))
        return (1.0 if d[0] >= 0 else -1.0) * d[1:]

    out[0] = smoothed[0]["q"]
    for j in range(len(hist) - 1):
        k0, k1 = hist[j]["k"], hist[j + 1]["k"]
        c0 = nav_half_error(smoothed[j]["q"], hist[j]["q"])
        c1 = nav_half_error(smoothed[j + 1]["q"], hist[j + 1]["pred"]["q"])
        for k in range(k0 + 1, k1):
            c = c0 + (k - k0) / (k1 - k0) * (c1 - c0)
            q = _py_qmul(np.concatenate([[1.0], c]), out[k])  # out[k]: forward nominal
            out[k] = q / np.linalg.norm(q)
        out[k1] = smoothed[j + 1]["q"]
    return out

# --------------------------------------------------------------------------
# the registry used by the benchmarks and the contract tests
# --------------------------------------------------------------------------

#: Method name -> ``f(gyro_rps (n, 3), acc_g (n, 3) gravity-positive g, fs_hz) -> q (n, 4)``,
#: every quaternion filter of this module with its default parameters.
QUATERNION_FILTERS = {
    "gyro-integration": _gyro_integration_filter,
    "madgwick": madgwick_orientation,
    "quaternion-ekf": quaternion_ekf,
    "mekf": functools.partial(mekf_orientation, offline=False),
    "mekf-offline": functools.partial(mekf_orientation, offline=True),
}
