"""One-angle (pitch) Kalman filter of manual section 4.1.3: plain, gated and smoothed.

The state is ``x = [angle, gyro bias]`` (manual eq. 4.19), the transition
``Phi = [[1, -dt], [0, 1]]`` (eq. 4.29) with the measured rate as input
(eq. 4.36), the observation the accelerometer angle (eq. 4.21). Angles and
rates follow :mod:`gaitwatch_lib.conventions` (degrees, deg/s, pitch about
the body Y axis, right-hand rule): the rate must be the derivative of the
observed angle (for a leg segment, gyro Y and ``atan2(-a_x, a_z)``).

Noise parameters are physical (:class:`KalmanParams`; the gated filter's
:class:`GatedKalmanParams`): the standard deviation of the rate noise, of
the bias change and of the accelerometer angle.

Functions
---------
- :func:`kalman_pitch`: forward filter (fast: numba kernels, below);
- :func:`gated_kalman_pitch`: the accelerometer noise switched by an intensity mask;
- :func:`smooth_pitch`: Rauch-Tung-Striebel smoother (offline), with an
  optional per-sample observation noise (:func:`acc_norm_obs_noise_deg`).

Elsewhere in this package: the same forward filter and smoother as readable
loops (:func:`gaitwatch_lib.orientation.pitch.kalman_reference.kalman_pitch_reference`,
:func:`~gaitwatch_lib.orientation.pitch.kalman_reference.smooth_pitch_reference`),
the lab's ``(alpha, beta)`` filters (:mod:`gaitwatch_lib.orientation.pitch.lab`)
and the acceleration of a sensor on a rotating arm
(:mod:`gaitwatch_lib.orientation.pitch.lever_arm`). Those modules share this
module's input set-up (``_signals``, ``_initial_state``, ``_setup``,
``_obs_variance``) and kernel driver (``_run``).

Handling of missing data (all filters)
--------------------------------------
- NaN observation, ``obs_valid[k] == False`` or a non-finite per-sample
  observation noise: the update is skipped (prediction only); the gain of
  that sample is 0 and its innovation NaN.
- NaN rate: the rate of that step is taken as 0 deg/s (the bias estimate is
  still subtracted, so the transition stays linear and the smoother exact);
  the angle then drifts only by the estimated bias until the rate returns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from gaitwatch_lib import _checks

# ---------------------------------------------------------------------------
# parameters and results
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class KalmanParams:
    """Physical noise parameters of the 2-state pitch filter.

    Attributes
    ----------
    gyro_noise_dps : float, default 1.0
        Standard deviation of the white noise of the rate, per sample (deg/s):
        the angle process noise is ``Q[0, 0] = (gyro_noise_dps * dt)^2``.
    bias_walk_dps_per_s : float, default 0.1
        Standard deviation of the rate of change of the gyro bias (deg/s per
        second), white per sample: ``Q[1, 1] = (bias_walk_dps_per_s * dt)^2``.
    acc_noise_deg : float, default 2.0
        Standard deviation of the accelerometer angle (deg): ``R = acc_noise_deg^2``.

    Raises
    ------
    ValueError
        If a value is not a finite positive number (naming the parameter).

    Notes
    -----
    Every value is stored as a float (an int or a NumPy scalar is converted
    when the object is made).
    """

    gyro_noise_dps: float = 1.0
    bias_walk_dps_per_s: float = 0.1
    acc_noise_deg: float = 2.0

    def __post_init__(self):
        _checks.store_checked(self, _checks.positive)

    def q_diag(self, fs_hz: float) -> tuple[float, float]:
        """Process noise ``(Q[0, 0] in deg^2, Q[1, 1] in (deg/s)^2)`` at ``fs_hz``."""
        dt = 1.0 / fs_hz
        return (self.gyro_noise_dps * dt) ** 2, (self.bias_walk_dps_per_s * dt) ** 2


@dataclass(frozen=True)
class GatedKalmanParams:
    """The gated 2-state filter: one process noise, two accelerometer noises switched by intensity.

    The parameters of :func:`gated_kalman_pitch` (docs/lab-orientation.md,
    "The gated Kalman filter"), each a float > 0.

    Attributes
    ----------
    gyro_noise_dps : float
        Rate noise per sample (deg/s), both sets (see :class:`KalmanParams`).
    bias_walk_dps_per_s : float
        Bias walk (deg/s per s), both sets.
    calm_acc_noise_deg : float
        Accelerometer angle SD (deg) where the motion is calm.
    intense_acc_noise_deg : float
        Accelerometer angle SD (deg) where the intensity detector fires.

    Raises
    ------
    ValueError
        If a value is not a finite positive number (naming the class and field).

    Examples
    --------
    >>> from gaitwatch_lib.orientation.pitch.kalman import GatedKalmanParams
    >>> print(GatedKalmanParams(2, 1.0, 28.0, 25.8).intense)
    KalmanParams(gyro_noise_dps=2.0, bias_walk_dps_per_s=1.0, acc_noise_deg=25.8)
    """

    gyro_noise_dps: float
    bias_walk_dps_per_s: float
    calm_acc_noise_deg: float
    intense_acc_noise_deg: float

    def __post_init__(self):
        _checks.store_checked(self, _checks.positive)

    @property
    def calm(self) -> KalmanParams:
        """The :class:`KalmanParams` of calm samples."""
        return KalmanParams(self.gyro_noise_dps, self.bias_walk_dps_per_s, self.calm_acc_noise_deg)

    @property
    def intense(self) -> KalmanParams:
        """The :class:`KalmanParams` of intense samples."""
        return KalmanParams(self.gyro_noise_dps, self.bias_walk_dps_per_s, self.intense_acc_noise_deg)


@dataclass(frozen=True)
class PitchEstimate:
    """Output of the pitch filters, with the internals a teaching notebook plots.

    Attributes
    ----------
    pitch_deg : ndarray, shape (n,)
        Estimated angle (a posteriori, or smoothed), degrees.
    bias_dps : ndarray, shape (n,)
        Estimated gyro bias, deg/s.
    gain : ndarray, shape (n, 2)
        Kalman gain ``K_k`` of the forward filter (eq. 4.32); 0 where the
        update was skipped.
    innovation_deg : ndarray, shape (n,)
        ``z_k - H x_k^-`` of the forward filter (eq. 4.33); NaN where skipped.
    variance_deg2 : ndarray, shape (n,)
        Variance of the angle estimate ``P[0, 0]`` (a posteriori or smoothed), deg^2.
    """

    pitch_deg: np.ndarray
    bias_dps: np.ndarray
    gain: np.ndarray
    innovation_deg: np.ndarray
    variance_deg2: np.ndarray


#: Samples a filter needs: one to initialise, one to predict.
MIN_SAMPLES = 2

# ---------------------------------------------------------------------------
# input set-up (shared with kalman_reference and lab)
# ---------------------------------------------------------------------------


def _signals(gyro_dps, acc_pitch_deg, obs_valid=None):
    """Checked rate, observation and validity mask (empty: every observation valid)."""
    w = _checks.array_1d("gyro_dps", gyro_dps, MIN_SAMPLES)
    z = _checks.array_1d("acc_pitch_deg", acc_pitch_deg)
    _checks.same_length(gyro_dps=w, acc_pitch_deg=z)
    valid = _NO_BOOL if obs_valid is None else _checks.bool_mask("obs_valid", obs_valid, w.shape)
    return w, z, valid


def _initial_state(z, valid, initial_pitch_deg, initial_bias_dps):
    """Initial angle (default the first finite, valid observation) and bias."""
    if initial_pitch_deg is None:
        i = _first_valid(z, valid)
        if i < 0:
            raise ValueError("acc_pitch_deg has no finite, valid sample to initialise the angle; "
                             "pass initial_pitch_deg")
        x0 = float(z[i])
    else:
        x0 = _checks.finite("initial_pitch_deg", initial_pitch_deg)
    b0 = _checks.finite("initial_bias_dps", initial_bias_dps)
    return x0, b0


def _setup(gyro_dps, acc_pitch_deg, fs_hz, params, obs_valid, initial_pitch_deg, initial_bias_dps,
           initial_pitch_sd_deg, initial_bias_sd_dps):
    """Checked inputs and initial state shared by the single-parameter-set filters."""
    fs = _checks.sampling_rate("fs_hz", fs_hz)
    params = _checks.instance("params", params, KalmanParams)
    w, z, valid = _signals(gyro_dps, acc_pitch_deg, obs_valid)
    x0, b0 = _initial_state(z, valid, initial_pitch_deg, initial_bias_dps)
    sd0 = params.acc_noise_deg if initial_pitch_sd_deg is None else _checks.positive(
        "initial_pitch_sd_deg", initial_pitch_sd_deg)
    sb0 = _checks.positive("initial_bias_sd_dps", initial_bias_sd_dps)
    return fs, params, w, z, valid, x0, b0, sd0, sb0


# ---------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------


_NO_BOOL = np.zeros(0, dtype=np.bool_)
_NO_FLOAT = np.zeros(0, dtype=np.float64)
#: Relative change of the prior covariance below which the forward filter
#: holds its covariance and gain fixed (steady state) until a parameter
#: changes or an update is skipped. The result differs from the full
#: recursion by about this relative amount (far below 1e-6 deg).
STEADY_RTOL = 1e-13


class KalmanCoefficients(NamedTuple):
    """What the kernels :func:`_kf_forward` and :func:`_rts_backward` need besides the signals.

    Two parameter sets (index 0, and 1 where the gating mask is True; the
    same twice without a mask), the sampling interval and the initial state.
    """

    q_angle: np.ndarray  #: Q[0, 0] of sets 0 and 1 (deg^2 per sample), shape (2,)
    q_bias: np.ndarray  #: Q[1, 1] of sets 0 and 1 ((deg/s)^2 per sample), shape (2,)
    r: np.ndarray  #: R of sets 0 and 1 (deg^2), shape (2,); a per-sample R replaces it
    dt: float  #: sampling interval (s)
    x0: float  #: initial angle (deg)
    b0: float  #: initial bias (deg/s)
    p00: float  #: initial angle variance P[0, 0] (deg^2)
    p11: float  #: initial bias variance P[1, 1] ((deg/s)^2)


@numba.njit(cache=True)
def _first_valid(z, valid):
    nv = valid.shape[0]
    for k in range(z.shape[0]):
        if (nv == 0 or valid[k]) and math.isfinite(z[k]):
            return k
    return -1


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _nanvar(x):
    """Population variance of the finite values of ``x`` (NaN if none), two passes."""
    s = 0.0
    c = 0.0
    for v in x:
        f = math.isfinite(v)
        s += v if f else 0.0
        c += 1.0 if f else 0.0
    if c == 0.0:
        return np.nan
    m = s / c
    q = 0.0
    for v in x:
        d = (v - m) if math.isfinite(v) else 0.0
        q += d * d
    return q / c


@numba.njit(cache=True)
def _close(a, b):
    return abs(a - b) <= STEADY_RTOL * (abs(a) + abs(b))


@numba.njit(cache=True, fastmath={"contract"})
def _kf_forward(w, z, valid, sel, rvec, c, pitch, bias, gain, innov, var, store, ppost, held_at):
    """Forward 2-state filter (eq. 4.31-4.36).

    ``valid`` (bool), ``sel`` (bool: parameter set 1 instead of 0) and
    ``rvec`` (per-sample R) have length n or 0 (absent). ``c`` is a
    :class:`KalmanCoefficients` (the two parameter sets, the step, the
    initial state). With ``store`` the smoother's
    posterior covariances are kept: ``P_k[0, 0]`` is ``var[k]``, and
    ``(P_k[0, 1], P_k[1, 1])`` is the next row of ``ppost`` (n, 2) at each
    sample where the covariance is computed (``held_at[k]`` False), the
    last written row where it is held (``held_at[k]`` True, steady state):
    ``ppost`` is filled from the top and its memory only touched outside
    steady stretches. Returns the number of rows written.
    Steady state: once the prior covariance of a valid update equals the
    previous one within STEADY_RTOL with unchanged parameters, covariance
    and gain are held until that changes.
    """
    qa2 = c.q_angle
    qb2 = c.q_bias
    r2 = c.r
    dt = c.dt
    p00 = c.p00
    p11 = c.p11
    n = w.shape[0]
    has_valid = valid.shape[0] > 0
    has_sel = sel.shape[0] > 0
    has_r = rvec.shape[0] > 0
    dt2 = dt * dt
    th = c.x0
    b = c.b0
    p01 = 0.0
    a00 = p00
    a01 = 0.0
    a11 = p11
    # m = Phi P Phi^T of the last posterior (the next prior without Q)
    m00 = 0.0
    m01 = 0.0
    m11 = 0.0
    k0 = 0.0
    k1 = 0.0
    steady = False
    jprev = -1
    rprev = np.nan
    rows = 0
    for k in range(n):
        j = 1 if (has_sel and sel[k]) else 0
        rk = rvec[k] if has_r else r2[j]
        zk = z[k]
        ok = (not has_valid or valid[k]) and math.isfinite(zk) and math.isfinite(rk)
        if k > 0:
            wk = w[k]
            if not math.isfinite(wk):
                wk = 0.0
            th = th + (wk - b) * dt
        held = steady and ok and j == jprev and rk == rprev
        if held:
            y = zk - th
            th = th + k0 * y
            b = b + k1 * y
        else:
            # the update's denominator A00 + R straight from the last
            # posterior (m00 + (Q00 + R)): one addition off the division chain
            den = a00 + rk
            if k > 0:
                den = m00 + (qa2[j] + rk)
                n00 = m00 + qa2[j]
                n01 = m01
                n11 = m11 + qb2[j]
                steady = (ok and j == jprev and rk == rprev and _close(n00, a00)
                          and _close(n01, a01) and _close(n11, a11))
                a00 = n00
                a01 = n01
                a11 = n11
            if ok:
                # eq. 4.32-4.34, arranged so that the next prior is one
                # multiply-add after the division (the recursion's latency
                # chain): P = A - K H A with K = A H^T / (A00 + R), then
                # Phi P Phi^T = inv * X + Y with X, Y known before inv.
                x00 = rk * (a00 - 2.0 * dt * a01) - dt2 * a01 * a01
                x01 = rk * a01 + dt * a01 * a01
                y00 = dt2 * a11
                y01 = -dt * a11
                sq01 = a01 * a01
                inv = 1.0 / den
                k0 = a00 * inv
                k1 = a01 * inv
                y = zk - th
                th = th + k0 * y
                b = b + k1 * y
                p00 = rk * a00 * inv
                p01 = rk * a01 * inv
                p11 = a11 - sq01 * inv
                m00 = inv * x00 + y00
                m01 = inv * x01 + y01
                m11 = p11
            else:
                steady = False
                k0 = 0.0
                k1 = 0.0
                y = np.nan
                p00 = a00
                p01 = a01
                p11 = a11
                m00 = p00 - 2.0 * dt * p01 + dt2 * p11
                m01 = p01 - dt * p11
                m11 = p11
        gain[k, 0] = k0 if ok else 0.0
        gain[k, 1] = k1 if ok else 0.0
        innov[k] = y if ok else np.nan
        pitch[k] = th
        bias[k] = b
        var[k] = p00
        if store:
            held_at[k] = held
            if not held:
                ppost[rows, 0] = p01
                ppost[rows, 1] = p11
                rows += 1
        jprev = j
        rprev = rk
    return rows


@numba.njit(cache=True, fastmath={"contract"})
def _rts_backward(w, sel, c, pitch, bias, var, ppost, held_at, rows):
    """Rauch-Tung-Striebel pass, in place on ``pitch``, ``bias``, ``var``.

    ``c`` is the :class:`KalmanCoefficients` of the forward pass (its
    ``q_angle``, ``q_bias`` and ``dt`` are used). The priors of the forward
    pass are recomputed from its posteriors (the
    state from ``w``, the covariance from ``var``, ``ppost`` and Q, with
    ``held_at`` and ``rows`` as returned by :func:`_kf_forward`), so only the
    posterior covariances are stored. The smoother gain C is recomputed only
    when its inputs change (steady state), as
    ``C = P Phi^T A^-1 = Phi^-1 (I - Q A^-1)`` (from ``A = Phi P Phi^T + Q``
    with diagonal Q: fewer operations than the textbook product, same value
    to rounding). The smoothed state of sample k+1 is carried in registers.
    """
    qa2 = c.q_angle
    qb2 = c.q_bias
    dt = c.dt
    n = pitch.shape[0]
    has_sel = sel.shape[0] > 0
    row = rows - 1
    s00 = var[n - 1]
    s01 = ppost[row, 0]
    s11 = ppost[row, 1]
    xs = pitch[n - 1]
    bs = bias[n - 1]
    dt2 = dt * dt
    c00 = c01 = c10 = c11 = 0.0
    a00 = a01 = a11 = 0.0
    q00 = np.nan
    q01 = np.nan
    q11 = np.nan
    jprev = -1
    for k in range(n - 2, -1, -1):
        # row of sample k: that of k + 1, one up if k + 1 wrote its own
        if not held_at[k + 1]:
            row -= 1
        p00 = var[k]  # not yet overwritten: the pass writes var[k] below
        p01 = ppost[row, 0]
        p11 = ppost[row, 1]
        j = 1 if (has_sel and sel[k + 1]) else 0
        if not (p00 == q00 and p01 == q01 and p11 == q11 and j == jprev):
            qa = qa2[j]
            qb = qb2[j]
            a00 = p00 - 2.0 * dt * p01 + dt2 * p11 + qa
            a01 = p01 - dt * p11
            a11 = p11 + qb
            inv_det = 1.0 / (a00 * a11 - a01 * a01)
            i00 = a11 * inv_det
            i01 = -a01 * inv_det
            i11 = a00 * inv_det
            c10 = -qb * i01
            c11 = 1.0 - qb * i11
            c00 = 1.0 - qa * i00 + dt * c10
            c01 = dt * c11 - qa * i01
            q00 = p00
            q01 = p01
            q11 = p11
            jprev = j
        wk = w[k + 1]
        if not math.isfinite(wk):
            wk = 0.0
        xk = pitch[k]
        bk = bias[k]
        d0 = xs - (xk + (wk - bk) * dt)
        d1 = bs - bk
        xs = xk + c00 * d0 + c01 * d1
        bs = bk + c10 * d0 + c11 * d1
        pitch[k] = xs
        bias[k] = bs
        e00 = s00 - a00
        e01 = s01 - a01
        e11 = s11 - a11
        t00 = c00 * e00 + c01 * e01
        t01 = c00 * e01 + c01 * e11
        t10 = c10 * e00 + c11 * e01
        t11 = c10 * e01 + c11 * e11
        s00 = p00 + t00 * c00 + t01 * c01
        s01 = p01 + t00 * c10 + t01 * c11
        s11 = p11 + t10 * c10 + t11 * c11
        var[k] = s00


def _run(w, z, valid, fs, x0, b0, p00, p11, sets, sel=None, rvec=None, smooth=False) -> PitchEstimate:
    """Run the kernels. ``sets``: [(q_angle, q_bias, r)] for set 0 (and 1 with ``sel``)."""
    n = w.shape[0]
    pitch = np.empty(n)
    bias = np.empty(n)
    gain = np.empty((n, 2))
    innov = np.empty(n)
    var = np.empty(n)
    ppost = np.empty((n, 2)) if smooth else np.empty((1, 2))
    held_at = np.empty(n if smooth else 1, dtype=np.bool_)
    sets = list(sets) + [sets[0]] * (2 - len(sets))
    qa2 = np.array([sets[0][0], sets[1][0]], dtype=np.float64)
    qb2 = np.array([sets[0][1], sets[1][1]], dtype=np.float64)
    r2 = np.array([sets[0][2], sets[1][2]], dtype=np.float64)
    sel = _NO_BOOL if sel is None else sel
    rvec = _NO_FLOAT if rvec is None else rvec
    c = KalmanCoefficients(qa2, qb2, r2, 1.0 / fs, x0, b0, p00, p11)
    rows = _kf_forward(w, z, valid, sel, rvec, c, pitch, bias, gain, innov, var, smooth, ppost, held_at)
    if smooth:
        _rts_backward(w, sel, c, pitch, bias, var, ppost, held_at, rows)
    return PitchEstimate(pitch, bias, gain, innov, var)


# ---------------------------------------------------------------------------
# public filters
# ---------------------------------------------------------------------------

def kalman_pitch(gyro_dps, acc_pitch_deg, fs_hz, params: KalmanParams = KalmanParams(), *,
                 initial_pitch_deg=None, initial_bias_dps=0.0, initial_pitch_sd_deg=None,
                 initial_bias_sd_dps=1.0, obs_valid=None) -> PitchEstimate:
    """Two-state Kalman filter of the pitch and the gyro bias (manual eq. 4.19-4.36).

    Parameters
    ----------
    gyro_dps : array_like, shape (n,)
        Measured rate about the pitch axis in deg/s, the derivative of the
        observed angle (see :mod:`gaitwatch_lib.conventions`). A NaN rate is
        taken as 0 deg/s for that step.
    acc_pitch_deg : array_like, shape (n,)
        Accelerometer angle in degrees, same length. NaN: update skipped.
    fs_hz : float
        Sampling rate in Hz, > 0, of uniformly spaced samples.
    params : KalmanParams, default ``KalmanParams()``
        Physical noise parameters.
    initial_pitch_deg : float, optional
        Initial angle; default the first finite, valid observation.
    initial_bias_dps : float, default 0.0
        Initial bias (deg/s).
    initial_pitch_sd_deg : float, optional
        Standard deviation of the initial angle; default ``params.acc_noise_deg``.
    initial_bias_sd_dps : float, default 1.0
        Standard deviation of the initial bias (deg/s).
    obs_valid : array_like of bool, shape (n,), optional
        False marks observations not to be trusted (e.g. saturated samples):
        their update is skipped.

    Returns
    -------
    PitchEstimate
        A posteriori angle, bias, gain, innovation and angle variance.

    Raises
    ------
    ValueError
        Inputs of different lengths or not 1-D, fewer than 2 samples,
        ``fs_hz <= 0``, non-finite initial values, ``obs_valid`` not boolean,
        no valid observation to initialise from.

    Notes
    -----
    Prediction (eq. 4.36 and 4.31), with :math:`\\Delta t = 1/f_s`:

    .. math::
        \\alpha_k^- = \\alpha_{k-1} + (\\omega_k - b_{k-1})\\Delta t,\\quad
        b_k^- = b_{k-1},\\quad
        P_k^- = \\Phi P_{k-1} \\Phi^T + Q,\\quad
        \\Phi = \\begin{bmatrix}1 & -\\Delta t\\\\ 0 & 1\\end{bmatrix}

    update (eq. 4.32-4.34) with :math:`H = [1, 0]`:

    .. math::
        K_k = P_k^- H^T / (H P_k^- H^T + R),\\quad
        x_k = x_k^- + K_k (z_k - H x_k^-),\\quad
        P_k = (I - K_k H) P_k^-

    with :math:`Q = \\operatorname{diag}((\\sigma_\\omega \\Delta t)^2,
    (\\sigma_b \\Delta t)^2)` and :math:`R = \\sigma_a^2` from ``params``.
    The first sample is the prior ``[initial_pitch_deg, initial_bias_dps]``
    updated with the first observation. Implemented with numba;
    :func:`~gaitwatch_lib.orientation.pitch.kalman_reference.kalman_pitch_reference`
    is the same filter as a readable loop.
    Steady state: once the prior covariance repeats (relative change below
    :data:`STEADY_RTOL`) with unchanged parameters, covariance and gain are
    held, so a long recording costs little more than its memory traffic;
    any skipped update or parameter change restarts the full recursion.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.pitch.kalman import kalman_pitch
    >>> est = kalman_pitch(np.full(2000, 0.5), np.zeros(2000), 100.0)
    >>> print(round(float(est.bias_dps[-1]), 2))  # a constant rate with a still angle is bias
    0.5
    """
    fs, params, w, z, valid, x0, b0, sd0, sb0 = _setup(
        gyro_dps, acc_pitch_deg, fs_hz, params, obs_valid, initial_pitch_deg, initial_bias_dps,
        initial_pitch_sd_deg, initial_bias_sd_dps)
    qa, qb = params.q_diag(fs)
    return _run(w, z, valid, fs, x0, b0, sd0 ** 2, sb0 ** 2, [(qa, qb, params.acc_noise_deg ** 2)])


#: Default parameters of :func:`gated_kalman_pitch` (physical counterparts of
#: the lab's gating: trust the accelerometer less when intense); its calm set
#: is ``KalmanParams()``.
DEFAULT_GATED = GatedKalmanParams(gyro_noise_dps=1.0, bias_walk_dps_per_s=0.1, calm_acc_noise_deg=2.0,
                                  intense_acc_noise_deg=20.0)


def gated_kalman_pitch(gyro_dps, acc_pitch_deg, fs_hz, intense, params: GatedKalmanParams = DEFAULT_GATED, *,
                       initial_pitch_deg=None, initial_bias_dps=0.0, initial_bias_sd_dps=1.0, obs_valid=None,
                       smooth=False) -> PitchEstimate:
    """Gated Kalman filter: parameters switched by a motion-intensity mask.

    See docs/lab-orientation.md, "The gated Kalman filter".

    Parameters
    ----------
    gyro_dps, acc_pitch_deg, fs_hz
        As in :func:`kalman_pitch`.
    intense : array_like of bool, shape (n,)
        True where motion is intense (e.g. :func:`gaitwatch_lib.orientation.pitch.intensity.fsd_intensity`).
    params : GatedKalmanParams, default :data:`DEFAULT_GATED`
        ``params.calm`` where ``intense`` is False, ``params.intense`` where
        it is True.
    initial_pitch_deg, initial_bias_dps, initial_bias_sd_dps, obs_valid
        As in :func:`kalman_pitch` (initial angle SD: ``params.calm_acc_noise_deg``).
    smooth : bool, default False
        Run the Rauch-Tung-Striebel smoother over the gated filter (offline).

    Returns
    -------
    PitchEstimate

    Raises
    ------
    ValueError
        As :func:`kalman_pitch`; ``params`` not a :class:`GatedKalmanParams`,
        ``intense`` not a boolean array of the signals' shape.

    Notes
    -----
    At sample k, :math:`Q_k` and :math:`R_k` of :func:`kalman_pitch` are those
    of ``params.intense`` if ``intense[k]`` else those of ``params.calm``
    (the same Q, the accelerometer noise switched).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.pitch.kalman import gated_kalman_pitch
    >>> z = np.r_[np.zeros(100), np.full(100, 30.0)]   # a 30-degree disturbance ...
    >>> hot = np.arange(200) >= 100                      # ... flagged intense
    >>> est = gated_kalman_pitch(np.zeros(200), z, 100.0, hot)
    >>> print(bool(est.pitch_deg[120] < 10.0))           # barely followed
    True
    """
    fs = _checks.sampling_rate("fs_hz", fs_hz)
    params = _checks.instance("params", params, GatedKalmanParams)
    calm, hot = params.calm, params.intense
    w, z, valid = _signals(gyro_dps, acc_pitch_deg, obs_valid)
    m = _checks.bool_mask("intense", intense, w.shape)
    x0, b0 = _initial_state(z, valid, initial_pitch_deg, initial_bias_dps)
    sb0 = _checks.positive("initial_bias_sd_dps", initial_bias_sd_dps)
    sets = [(*calm.q_diag(fs), calm.acc_noise_deg ** 2), (*hot.q_diag(fs), hot.acc_noise_deg ** 2)]
    return _run(w, z, valid, fs, x0, b0, calm.acc_noise_deg ** 2, sb0 ** 2, sets, sel=m,
                smooth=bool(smooth))


def smooth_pitch(gyro_dps, acc_pitch_deg, fs_hz, params: KalmanParams = KalmanParams(), *,
                 obs_noise_deg=None, initial_pitch_deg=None, initial_bias_dps=0.0,
                 initial_pitch_sd_deg=None, initial_bias_sd_dps=1.0, obs_valid=None) -> PitchEstimate:
    """Rauch-Tung-Striebel smoother over :func:`kalman_pitch` (offline: uses the whole recording).

    Parameters
    ----------
    gyro_dps, acc_pitch_deg, fs_hz, params
        As in :func:`kalman_pitch`.
    obs_noise_deg : array_like, shape (n,), optional
        Per-sample standard deviation of the observation (degrees), replacing
        ``params.acc_noise_deg`` (e.g. :func:`acc_norm_obs_noise_deg`); a
        non-finite value skips that update.
    initial_pitch_deg, initial_bias_dps, initial_pitch_sd_deg, initial_bias_sd_dps, obs_valid
        As in :func:`kalman_pitch`.

    Returns
    -------
    PitchEstimate
        Smoothed angle, bias and angle variance; gain and innovation of the
        forward pass.

    Notes
    -----
    After the forward filter, for k = n-2 ... 0:

    .. math::
        C_k = P_k \\Phi^T (P_{k+1}^-)^{-1},\\quad
        x_k^s = x_k + C_k (x_{k+1}^s - x_{k+1}^-),\\quad
        P_k^s = P_k + C_k (P_{k+1}^s - P_{k+1}^-) C_k^T

    (Rauch, Tung and Striebel 1965, "Maximum likelihood estimates of linear
    dynamic systems", AIAA Journal 3(8)), with :math:`P_{k+1}^-` and
    :math:`x_{k+1}^-` the prior of sample k+1 (eq. 4.31, 4.36).
    :func:`~gaitwatch_lib.orientation.pitch.kalman_reference.smooth_pitch_reference`
    is the same smoother as a readable loop.
    Memory: besides the outputs (6 floats per sample), a flag per sample and
    the forward covariance's ``P[0, 1], P[1, 1]`` (2 floats) where it is not
    in steady state are kept for the backward pass (``P[0, 0]`` is the
    forward variance output); the priors are recomputed.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.pitch.kalman import kalman_pitch, smooth_pitch
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(2000) / 100.0
    >>> truth = 20 * np.sin(t)
    >>> gyro = 20 * np.cos(t) + rng.normal(0, 1, t.size)
    >>> acc = truth + rng.normal(0, 2, t.size)
    >>> e_f = np.std(kalman_pitch(gyro, acc, 100.0).pitch_deg - truth)
    >>> e_s = np.std(smooth_pitch(gyro, acc, 100.0).pitch_deg - truth)
    >>> print(bool(e_s < e_f))
    True
    """
    fs, params, w, z, valid, x0, b0, sd0, sb0 = _setup(
        gyro_dps, acc_pitch_deg, fs_hz, params, obs_valid, initial_pitch_deg, initial_bias_dps,
        initial_pitch_sd_deg, initial_bias_sd_dps)
    qa, qb = params.q_diag(fs)
    r = _obs_variance(obs_noise_deg, w.shape)
    return _run(w, z, valid, fs, x0, b0, sd0 ** 2, sb0 ** 2, [(qa, qb, params.acc_noise_deg ** 2)],
                rvec=r, smooth=True)


def _obs_variance(obs_noise_deg, shape):
    """Checked per-sample observation variance ``obs_noise_deg ** 2`` (deg^2), or None if not given."""
    if obs_noise_deg is None:
        return None
    sd = np.asarray(obs_noise_deg, dtype=np.float64)
    if sd.shape != shape:
        raise ValueError(f"obs_noise_deg must have shape {shape} like gyro_dps, got {sd.shape}")
    bad = np.flatnonzero(np.isfinite(sd) & (sd <= 0))
    if bad.size:
        raise ValueError(f"obs_noise_deg must be positive where finite, got {float(sd[bad[0]])!r} "
                         f"at index {bad[0]}")
    return np.ascontiguousarray(sd * sd)


# ---------------------------------------------------------------------------
# observation models
# ---------------------------------------------------------------------------


def acc_norm_obs_noise_deg(acc_g, base_deg, norm_gain_deg_per_g):
    """Observation noise of the accelerometer angle from the deviation of ``|a|`` from 1 g.

    Parameters
    ----------
    acc_g : array_like, shape (n, 3) or (n, 2)
        Accelerometer in g (any sign convention, see :mod:`gaitwatch_lib.conventions`).
    base_deg : float
        Standard deviation at rest (degrees), > 0.
    norm_gain_deg_per_g : float
        Added standard deviation per g of ``| |a| - 1 |`` (degrees per g), >= 0.

    Returns
    -------
    ndarray, shape (n,)
        :math:`\\sigma_k = \\sqrt{\\sigma_0^2 + (c\\,||a_k| - 1|)^2}` in
        degrees; NaN where ``acc_g`` is NaN (those updates are then skipped).

    Notes
    -----
    A motion acceleration :math:`d` perturbs the angle by up to
    :math:`|d|/g` rad while changing the norm by at most :math:`|d|`;
    ``| |a| - 1 |`` is therefore a lower bound of the disturbance.
    With ``c`` about 57 deg/g the bound is used as a 1-sigma error.

    Examples
    --------
    >>> from gaitwatch_lib.orientation.pitch.kalman import acc_norm_obs_noise_deg
    >>> print(acc_norm_obs_noise_deg([[0, 0, 1.0], [0, 0, 1.5]], 2.0, 40.0).round(2))
    [ 2.  20.1]
    """
    return deviation_obs_noise_deg(acc_norm_deviation_g(acc_g), base_deg, norm_gain_deg_per_g)


def acc_norm_deviation_g(acc_g) -> np.ndarray:
    """``| |a| - 1 |`` (g), shape (n,), of ``acc_g`` (g, shape (n, 3) or (n, 2)): :func:`acc_norm_obs_noise_deg`'s."""
    a = np.asarray(acc_g, dtype=float)
    if a.ndim != 2 or a.shape[1] not in (2, 3):
        raise ValueError(f"acc_g must have shape (n, 3) or (n, 2), got {a.shape}")
    return np.abs(np.linalg.norm(a, axis=1) - 1.0)


def deviation_obs_noise_deg(norm_deviation_g, base_deg, norm_gain_deg_per_g) -> np.ndarray:
    """:func:`acc_norm_obs_noise_deg` (deg, shape (n,)) from its :func:`acc_norm_deviation_g` (g, shape (n,))."""
    s0 = _checks.positive("base_deg", base_deg)
    c = _checks.nonnegative("norm_gain_deg_per_g", norm_gain_deg_per_g)
    return np.sqrt(s0 * s0 + (c * np.asarray(norm_deviation_g, dtype=float)) ** 2)

