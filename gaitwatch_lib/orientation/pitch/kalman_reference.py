"""The pitch Kalman filter of manual section 4.1.3.2 and its smoother as readable loops, to test the fast ones against.

:func:`kalman_pitch_reference` is :func:`gaitwatch_lib.orientation.pitch.kalman.kalman_pitch`
and :func:`smooth_pitch_reference` is
:func:`gaitwatch_lib.orientation.pitch.kalman.smooth_pitch` (same arguments,
same checks, same result to rounding) written as the manual writes the
filter: 2x2 numpy matrices, one line per equation, the equation number
beside it; the smoother's backward pass is the Rauch-Tung-Striebel
recursion as the textbook writes it. They are slow (Python loops, about
10^4 samples/s) and exist to be read beside the manual and to test the fast
versions against. Angles and rates follow :mod:`gaitwatch_lib.conventions`.
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.orientation.pitch.kalman import KalmanParams, PitchEstimate, _obs_variance, _setup


def kalman_pitch_reference(gyro_dps, acc_pitch_deg, fs_hz, params: KalmanParams = KalmanParams(), *,
                           initial_pitch_deg=None, initial_bias_dps=0.0, initial_pitch_sd_deg=None,
                           initial_bias_sd_dps=1.0, obs_valid=None) -> PitchEstimate:
    """Readable pure-Python version of :func:`~gaitwatch_lib.orientation.pitch.kalman.kalman_pitch`.

    Parameters
    ----------
    gyro_dps, acc_pitch_deg, fs_hz, params
        As in :func:`~gaitwatch_lib.orientation.pitch.kalman.kalman_pitch`:
        the same types, shapes, units and defaults, checked by the same code.
    initial_pitch_deg, initial_bias_dps, initial_pitch_sd_deg, initial_bias_sd_dps, obs_valid
        Likewise.

    Returns
    -------
    PitchEstimate
        As :func:`~gaitwatch_lib.orientation.pitch.kalman.kalman_pitch`
        returns it (to rounding).

    Raises
    ------
    ValueError
        As :func:`~gaitwatch_lib.orientation.pitch.kalman.kalman_pitch`.

    Notes
    -----
    The algorithm of manual section 4.1.3.2, with physical noise: the state
    ``x = [angle, bias]`` (eq. 4.19), ``Phi`` and ``H`` of eq. 4.29, ``Q``
    diagonal as in eq. 4.35 but from ``params`` (``(gyro_noise_dps dt)^2``,
    ``(bias_walk_dps_per_s dt)^2``) and ``R = acc_noise_deg^2`` (step 3);
    for every sample the prediction with the measured rate (eq. 4.36), the
    prior covariance (eq. 4.31), the gain (eq. 4.32), the state update
    (eq. 4.33) and the covariance update (eq. 4.34). Differences from the
    manual's steps: the initial covariance is ``diag(initial_pitch_sd_deg^2,
    initial_bias_sd_dps^2)`` instead of the identity (step 1), the first
    sample is updated without a prediction, and a sample without a valid
    observation is predicted only. The fast filter arranges the same
    arithmetic differently and holds its covariance once it is steady: on
    the Wagyromag rig's recordings the two angles differ by less than 2e-13
    deg (measured in ``tests/test_kalman_pitch.py``).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.pitch.kalman import kalman_pitch
    >>> from gaitwatch_lib.orientation.pitch.kalman_reference import kalman_pitch_reference
    >>> w, z = np.sin(np.arange(50) / 5.0), np.cos(np.arange(50) / 7.0)
    >>> a = kalman_pitch(w, z, 50.0).pitch_deg
    >>> b = kalman_pitch_reference(w, z, 50.0).pitch_deg
    >>> print(bool(np.max(np.abs(a - b)) < 1e-9))
    True
    """
    fs, params, w, z, valid, x0, b0, sd0, sb0 = _setup(
        gyro_dps, acc_pitch_deg, fs_hz, params, obs_valid, initial_pitch_deg, initial_bias_dps,
        initial_pitch_sd_deg, initial_bias_sd_dps)
    n = w.shape[0]
    q = np.diag(params.q_diag(fs))                       # eq. 4.35, physical units
    r = params.acc_noise_deg ** 2                        # R (section 4.1.3.2, step 3), physical
    fwd = _forward(w, z, valid, 1.0 / fs, np.broadcast_to(q, (n, 2, 2)), np.full(n, r), x0, b0, sd0, sb0)
    return PitchEstimate(fwd.x[:, 0].copy(), fwd.x[:, 1].copy(), fwd.gain, fwd.innovation, fwd.p[:, 0, 0].copy())


def smooth_pitch_reference(gyro_dps, acc_pitch_deg, fs_hz, params: KalmanParams = KalmanParams(), *,
                           obs_noise_deg=None, initial_pitch_deg=None, initial_bias_dps=0.0,
                           initial_pitch_sd_deg=None, initial_bias_sd_dps=1.0, obs_valid=None) -> PitchEstimate:
    """Readable pure-Python version of :func:`~gaitwatch_lib.orientation.pitch.kalman.smooth_pitch`.

    Parameters
    ----------
    gyro_dps, acc_pitch_deg, fs_hz, params
        As in :func:`~gaitwatch_lib.orientation.pitch.kalman.smooth_pitch`:
        the same types, shapes, units and defaults, checked by the same code.
    obs_noise_deg : array_like, shape (n,), optional
        Per-sample standard deviation of the observation (degrees) replacing
        ``params.acc_noise_deg``; a non-finite value skips that update.
    initial_pitch_deg, initial_bias_dps, initial_pitch_sd_deg, initial_bias_sd_dps, obs_valid
        As in :func:`~gaitwatch_lib.orientation.pitch.kalman.smooth_pitch`.

    Returns
    -------
    PitchEstimate
        Smoothed angle, bias and angle variance; gain and innovation of the
        forward pass (as :func:`~gaitwatch_lib.orientation.pitch.kalman.smooth_pitch`
        returns them, to rounding).

    Raises
    ------
    ValueError
        As :func:`~gaitwatch_lib.orientation.pitch.kalman.smooth_pitch`.

    Notes
    -----
    The forward pass is :func:`kalman_pitch_reference`'s (manual eq.
    4.31-4.36), keeping every prior :math:`x_k^-, P_k^-` and posterior
    :math:`x_k, P_k`; the backward pass, for k = n-2 ... 0, is the
    Rauch-Tung-Striebel recursion (Rauch, Tung and Striebel 1965, "Maximum
    likelihood estimates of linear dynamic systems", AIAA Journal 3(8)):

    .. math::
        C_k = P_k \\Phi^T (P_{k+1}^-)^{-1},\\quad
        x_k^s = x_k + C_k (x_{k+1}^s - x_{k+1}^-),\\quad
        P_k^s = P_k + C_k (P_{k+1}^s - P_{k+1}^-) C_k^T

    started at :math:`x_{n-1}^s = x_{n-1}`, :math:`P_{n-1}^s = P_{n-1}`. The
    fast smoother recomputes the priors instead of storing them, holds its
    gain in steady stretches and writes :math:`C_k` as
    :math:`\\Phi^{-1} (I - Q (P_{k+1}^-)^{-1})`: the same value to rounding.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.pitch.kalman import smooth_pitch
    >>> from gaitwatch_lib.orientation.pitch.kalman_reference import smooth_pitch_reference
    >>> z = 10.0 * np.cos(np.arange(60) / 7.0)
    >>> z[20:30] = np.nan                                  # a gap: predicted only, then smoothed
    >>> fast, ref = smooth_pitch(np.zeros(60), z, 50.0), smooth_pitch_reference(np.zeros(60), z, 50.0)
    >>> print(bool(np.abs(fast.pitch_deg - ref.pitch_deg).max() < 1e-9), bool(np.isnan(ref.innovation_deg[25])))
    True True
    """
    fs, params, w, z, valid, x0, b0, sd0, sb0 = _setup(
        gyro_dps, acc_pitch_deg, fs_hz, params, obs_valid, initial_pitch_deg, initial_bias_dps,
        initial_pitch_sd_deg, initial_bias_sd_dps)
    n = w.shape[0]
    r = _obs_variance(obs_noise_deg, w.shape)
    q = np.diag(params.q_diag(fs))                       # eq. 4.35, physical units
    rs = np.full(n, params.acc_noise_deg ** 2) if r is None else r
    return _smooth(w, z, valid, 1.0 / fs, np.broadcast_to(q, (n, 2, 2)), rs, x0, b0, sd0, sb0)


class _Forward:
    """The forward pass of every sample: priors ``x_prior`` (n, 2), ``p_prior`` (n, 2, 2),
    posteriors ``x`` (n, 2), ``p`` (n, 2, 2), gains (n, 2) and innovations (n,)."""

    def __init__(self, n):
        self.x_prior, self.p_prior = np.empty((n, 2)), np.empty((n, 2, 2))
        self.x, self.p = np.empty((n, 2)), np.empty((n, 2, 2))
        self.gain, self.innovation = np.zeros((n, 2)), np.full(n, np.nan)


def _forward(w, z, valid, dt, q, r, x0, b0, sd0, sb0) -> _Forward:
    """The filter of manual section 4.1.3.2, one sample at a time.

    ``q`` (n, 2, 2): the Q of each step (``q[k]`` predicts sample k); ``r``
    (n,): the R of each sample (non-finite: no update); ``valid`` as
    :func:`~gaitwatch_lib.orientation.pitch.kalman._signals` returns it.
    """
    phi = np.array([[1.0, -dt], [0.0, 1.0]])            # eq. 4.29: Phi
    h = np.array([[1.0, 0.0]])                           # eq. 4.29: H (z = angle, eq. 4.21)
    x = np.array([x0, b0])                               # eq. 4.19: [angle, bias]
    p = np.diag([sd0 ** 2, sb0 ** 2])                    # P_0 (step 1 takes I)
    n = w.shape[0]
    out = _Forward(n)
    for k in range(n):
        if k > 0:
            rate = w[k] if np.isfinite(w[k]) else 0.0
            x = np.array([x[0] + (rate - x[1]) * dt, x[1]])   # eq. 4.36
            p = phi @ p @ phi.T + q[k]                       # eq. 4.31
        out.x_prior[k], out.p_prior[k] = x, p
        trusted = valid[k] if valid.size else True
        if trusted and np.isfinite(z[k]) and np.isfinite(r[k]):
            s = (h @ p @ h.T)[0, 0] + r[k]                   # eq. 4.32: H P^- H^T + R
            gain = (p @ h.T)[:, 0] / s                       # eq. 4.32
            innovation = z[k] - x[0]                         # eq. 4.33: z_k - H x_k^-
            x = x + gain * innovation                        # eq. 4.33
            p = (np.eye(2) - np.outer(gain, h[0])) @ p       # eq. 4.34
            out.gain[k] = gain
            out.innovation[k] = innovation
        out.x[k], out.p[k] = x, p
    return out


def _smooth(w, z, valid, dt, q, r, x0, b0, sd0, sb0) -> PitchEstimate:
    """:func:`_forward`, then the Rauch-Tung-Striebel pass (see :func:`smooth_pitch_reference`).

    With a Q and an R per sample it is also the reference of the gated
    filter's smoother (``gated_kalman_pitch(..., smooth=True)``).
    """
    fwd = _forward(w, z, valid, dt, q, r, x0, b0, sd0, sb0)
    phi = np.array([[1.0, -dt], [0.0, 1.0]])            # eq. 4.29: Phi
    xs, ps = fwd.x.copy(), fwd.p.copy()                  # x_{n-1}^s = x_{n-1}, P_{n-1}^s = P_{n-1}
    for k in range(w.shape[0] - 2, -1, -1):
        c = fwd.p[k] @ phi.T @ np.linalg.inv(fwd.p_prior[k + 1])          # C_k = P_k Phi^T (P_{k+1}^-)^-1
        xs[k] = fwd.x[k] + c @ (xs[k + 1] - fwd.x_prior[k + 1])           # x_k^s
        ps[k] = fwd.p[k] + c @ (ps[k + 1] - fwd.p_prior[k + 1]) @ c.T     # P_k^s
    return PitchEstimate(xs[:, 0].copy(), xs[:, 1].copy(), fwd.gain, fwd.innovation, ps[:, 0, 0].copy())
