"""The pitch Kalman filter of manual section 4.1.3.2 as a readable loop, to test the fast one against.

:func:`kalman_pitch_reference` is :func:`gaitwatch_lib.orientation.pitch.kalman.kalman_pitch`
(same arguments, same checks, same result to rounding) written as the
manual writes it: 2x2 numpy matrices, one line per equation, the equation
number beside it. It is slow (a Python loop, about 10^4 samples/s) and
exists to be read beside the manual and to test the fast version against.
Angles and rates follow :mod:`gaitwatch_lib.conventions`.
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.orientation.pitch.kalman import KalmanParams, PitchEstimate, _setup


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
    dt = 1.0 / fs
    phi = np.array([[1.0, -dt], [0.0, 1.0]])            # eq. 4.29: Phi
    h = np.array([[1.0, 0.0]])                           # eq. 4.29: H (z = angle, eq. 4.21)
    q = np.diag(params.q_diag(fs))                       # eq. 4.35, physical units
    r = params.acc_noise_deg ** 2                        # R (section 4.1.3.2, step 3), physical
    x = np.array([x0, b0])                               # eq. 4.19: [angle, bias]
    p = np.diag([sd0 ** 2, sb0 ** 2])                    # P_0 (step 1 takes I)
    n = w.shape[0]
    out_pitch, out_bias, out_var = np.empty(n), np.empty(n), np.empty(n)
    out_gain, out_innov = np.zeros((n, 2)), np.full(n, np.nan)
    for k in range(n):
        if k > 0:
            rate = w[k] if np.isfinite(w[k]) else 0.0
            x = np.array([x[0] + (rate - x[1]) * dt, x[1]])   # eq. 4.36
            p = phi @ p @ phi.T + q                          # eq. 4.31
        trusted = valid[k] if valid.size else True
        if trusted and np.isfinite(z[k]):
            s = (h @ p @ h.T)[0, 0] + r                      # eq. 4.32: H P^- H^T + R
            gain = (p @ h.T)[:, 0] / s                       # eq. 4.32
            innovation = z[k] - x[0]                         # eq. 4.33: z_k - H x_k^-
            x = x + gain * innovation                        # eq. 4.33
            p = (np.eye(2) - np.outer(gain, h[0])) @ p       # eq. 4.34
            out_gain[k] = gain
            out_innov[k] = innovation
        out_pitch[k], out_bias[k], out_var[k] = x[0], x[1], p[0, 0]
    return PitchEstimate(out_pitch, out_bias, out_gain, out_innov, out_var)
