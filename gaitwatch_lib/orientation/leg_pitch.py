"""Pitch of a thigh or shank from its GaitWatch unit, by every method the project compares.

A leg unit measures the rate about its Y axis and the accelerometer along X
and Z (:mod:`gaitwatch_lib.conventions`: X forward, Z down along the segment,
pitch 0 upright and positive with the distal end forward). Every method here
takes the same inputs and returns the pitch in degrees on the recording's
time axis, so that the validation compares like with like:

=================  =====================================================
method             what it is
=================  =====================================================
``acc``            accelerometer only, eq. 4.3 (``atan2(-a_x, a_z)``)
``gyro``           trapezoidal integration of the rate, eq. 4.1, started
                   at the accelerometer angle of the first 0.1 s
``lab-kf``         the lab's fixed 2-state KF (alpha 1000, beta 0.001)
``kf``             the manual's 2-state KF, physical noise parameters,
                   bias started from the initial quiet standing
``gated-kf``       the KF with calm/intense parameters switched by the
                   FSD intensity detector (reference facts, section 4)
``smoother``       offline: RTS smoother with an observation noise that
                   grows with the deviation of ``|a|`` from 1 g, saturated
                   samples not trusted
``inertial``       offline: gyro integration (bias from the initial
                   standing) corrected by the accelerometer low-passed in
                   the navigation frame, where the motion averages out
``mekf``           the project's quaternion filter (offline), on the
                   unit's axes with the missing ones set to zero
``vqf``            vqf offline (peer), same inputs
=================  =====================================================

Frozen parameters (:data:`LEG_KF`, :data:`LEG_SMOOTHER`, ...) are the
library's defaults; the comment beside each says on which data they were
chosen (never on the trials they are scored on).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitwatch_lib.conventions import leg_pitch_from_acc_deg, segment_pitch_from_quat_deg, wrap_deg
from gaitwatch_lib.orientation.pitch.integration import integrate_trapezoid
from gaitwatch_lib.orientation.pitch.intensity import fsd_intensity
from gaitwatch_lib.orientation.pitch.kalman import (KalmanParams, acc_norm_obs_noise_deg, gated_kalman_pitch,
    kalman_pitch, lab_kalman_pitch, smooth_pitch)

#: The lab's fixed leg parameters (reference facts, section 4).
LAB_ALPHA, LAB_BETA = 1000.0, 0.001

#: Frozen parameters of the leg methods, chosen by ``python -m gaitwatch_lib.tuning.legs --seed 1
#: --trials-per-experiment 2 --max-evaluations 400``: tuned on a simulated TRAINING study of seed 1
#: (10 trials, two of each experiment), never on the default study (seed 20131210) or any trial the
#: reports score. The gyro noise is held at 2 deg/s (the IDG500's white noise at 200 Hz is about
#: 1 deg/s; only the ratios of the noises act); the search is bounded to physical values
#: (:data:`gaitwatch_lib.tuning.legs.BOUNDS`). Tuning result (mean RMSE over the training trials):
#: kf 5.42 -> 5.23 deg, gated-kf 8.59 -> 5.25 deg, smoother 3.14 -> 1.86 deg. The KF's bias walk
#: and accelerometer noise end at the bounds (1 deg/s per s, 60 deg): on 30-s trials that start
#: with quiet standing the gyroscope, with its bias taken from the standing, is worth more than the
#: accelerometer angle during gait; the gated filter's calm and intense sets end up nearly equal.
LEG_KF = KalmanParams(gyro_noise_dps=2.0, bias_walk_dps_per_s=1.0, acc_noise_deg=60.0)
LEG_GATED_CALM = KalmanParams(gyro_noise_dps=2.0, bias_walk_dps_per_s=1.0, acc_noise_deg=28.0)
LEG_GATED_INTENSE = KalmanParams(gyro_noise_dps=2.0, bias_walk_dps_per_s=1.0, acc_noise_deg=25.8)


@dataclass(frozen=True)
class SmootherParams:
    """The offline smoother's parameters (see :func:`pitch_smoother`)."""

    kalman: KalmanParams = KalmanParams(gyro_noise_dps=2.0, bias_walk_dps_per_s=0.623, acc_noise_deg=60.0)
    norm_gain_deg_per_g: float = 178.0  #: added observation SD per g of | |a| - 1 |
    rate_gain_deg_per_dps: float = 0.470  #: added observation SD per deg/s of rate (motion acceleration)


LEG_SMOOTHER = SmootherParams()

#: Time constant of the navigation-frame low-pass of :func:`pitch_inertial` (s), chosen like the
#: other frozen parameters (``python -m gaitwatch_lib.tuning.legs``, training study of seed 1).
LEG_INERTIAL_TAU_S = 5.1  # tuned: 5.09 s, training mean RMSE 1.89 -> 1.84 deg

METHODS = ("acc", "gyro", "lab-kf", "kf", "gated-kf", "smoother", "inertial", "mekf", "vqf")


def _check(gyro_y_dps, acc_xz_g, fs_hz):
    w = np.asarray(gyro_y_dps, dtype=float)
    a = np.asarray(acc_xz_g, dtype=float)
    if w.ndim != 1:
        raise ValueError(f"gyro_y_dps must have shape (n,); got {w.shape}")
    if a.shape != (w.size, 2):
        raise ValueError(f"acc_xz_g must have shape (n, 2) = ({w.size}, 2) (columns x, z); got {a.shape}")
    if not (np.isfinite(fs_hz) and fs_hz > 0):
        raise ValueError(f"fs_hz={fs_hz!r}: must be a positive rate in Hz")
    return w, a


def pitch_acc(gyro_y_dps, acc_xz_g, fs_hz, saturated=None):
    """Accelerometer-only pitch (eq. 4.3); NaN where the accelerometer is saturated."""
    w, a = _check(gyro_y_dps, acc_xz_g, fs_hz)
    p = leg_pitch_from_acc_deg(a[:, 0], a[:, 1])
    if saturated is not None:
        p = np.where(np.asarray(saturated, bool), np.nan, p)
    return p


def _initial_pitch(a, fs_hz, seconds=0.1):
    n = max(1, int(seconds * fs_hz))
    p = leg_pitch_from_acc_deg(a[:n, 0], a[:n, 1])
    return float(np.nanmedian(p))


def initial_bias_dps(gyro_y_dps, fs_hz, acc_xz_g=None, seconds: float = 1.0, quiet_sd_dps: float = 3.0,
                     quiet_span_deg: float = 2.0) -> float:
    """Gyro bias guess from the start of the recording, if the segment is still there.

    The protocol starts every trial with quiet standing: the median rate of
    the first ``seconds`` is then the bias. The segment counts as still when
    the rate's SD stays below ``quiet_sd_dps`` and (if ``acc_xz_g`` is given)
    the accelerometer angle spans less than ``quiet_span_deg``; otherwise the
    guess is 0 and the filter finds the bias itself. (The lab's code started
    the bias at the first gyro sample.)
    """
    n = max(2, int(seconds * fs_hz))
    w = np.asarray(gyro_y_dps, dtype=float)[:n]
    ok = np.isfinite(w)
    if ok.sum() < 2 or np.std(w[ok]) > quiet_sd_dps:
        return 0.0
    if acc_xz_g is not None:
        a = np.asarray(acc_xz_g, dtype=float)[:n]
        p = leg_pitch_from_acc_deg(a[:, 0], a[:, 1])
        p = p[np.isfinite(p)]
        if p.size < 2 or np.ptp(p) > quiet_span_deg + 6 * np.std(np.diff(p)):
            return 0.0
    return float(np.median(w[ok]))


def pitch_gyro(gyro_y_dps, acc_xz_g, fs_hz, saturated=None):
    """Gyro integration (eq. 4.1) from the accelerometer angle of the first 0.1 s (median)."""
    w, a = _check(gyro_y_dps, acc_xz_g, fs_hz)
    return integrate_trapezoid(np.nan_to_num(w), fs_hz, initial_deg=_initial_pitch(a, fs_hz))


def pitch_lab_kf(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, alpha=LAB_ALPHA, beta=LAB_BETA):
    """The lab's fixed KF on the accelerometer angle (alpha, beta of the lab)."""
    w, a = _check(gyro_y_dps, acc_xz_g, fs_hz)
    z = leg_pitch_from_acc_deg(a[:, 0], a[:, 1])
    return lab_kalman_pitch(w, z, fs_hz, alpha, beta).pitch_deg


def _valid(a, saturated):
    ok = np.all(np.isfinite(a), axis=1)
    if saturated is not None:
        ok &= ~np.asarray(saturated, bool)
    return ok


def pitch_kf(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, params: KalmanParams = LEG_KF):
    """The manual's 2-state KF with physical noise parameters (frozen :data:`LEG_KF`)."""
    w, a = _check(gyro_y_dps, acc_xz_g, fs_hz)
    z = leg_pitch_from_acc_deg(a[:, 0], a[:, 1])
    return kalman_pitch(w, z, fs_hz, params, initial_pitch_deg=_initial_pitch(a, fs_hz),
                        initial_bias_dps=initial_bias_dps(w, fs_hz, a), obs_valid=_valid(a, saturated)).pitch_deg


def intensity_mask(acc_xz_g, threshold_db: float = 3.0):
    """The lab's FSD motion-intensity marker on ``sqrt(a_x^2 + a_z^2)`` (legs: 3 dB)."""
    a = np.asarray(acc_xz_g, dtype=float)
    return fsd_intensity(np.nan_to_num(np.hypot(a[:, 0], a[:, 1]), nan=1.0), threshold_db=threshold_db).mask


def pitch_gated_kf(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, calm: KalmanParams = LEG_GATED_CALM,
                   intense: KalmanParams = LEG_GATED_INTENSE, threshold_db: float = 3.0):
    """The KF gated by the FSD intensity detector (calm / intense parameter sets)."""
    w, a = _check(gyro_y_dps, acc_xz_g, fs_hz)
    z = leg_pitch_from_acc_deg(a[:, 0], a[:, 1])
    return gated_kalman_pitch(w, z, fs_hz, intensity_mask(a, threshold_db), calm, intense,
                              initial_pitch_deg=_initial_pitch(a, fs_hz), initial_bias_dps=initial_bias_dps(w, fs_hz, a),
                              obs_valid=_valid(a, saturated)).pitch_deg


def smoother_obs_noise_deg(gyro_y_dps, acc_xz_g, params: SmootherParams = LEG_SMOOTHER):
    """Per-sample observation SD of the smoother: base, ``|a|`` deviation and rate terms (deg)."""
    w = np.nan_to_num(np.asarray(gyro_y_dps, dtype=float))
    sd = acc_norm_obs_noise_deg(acc_xz_g, params.kalman.acc_noise_deg, params.norm_gain_deg_per_g)
    return np.sqrt(sd ** 2 + (params.rate_gain_deg_per_dps * w) ** 2)


def pitch_smoother(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, params: SmootherParams = LEG_SMOOTHER):
    """Offline RTS smoother, observation noise adapted to the motion (frozen :data:`LEG_SMOOTHER`).

    Notes
    -----
    The accelerometer angle is disturbed by the motion acceleration of the
    sensor; its size is bounded below by ``| |a| - 1 g |`` and grows with the
    segment's angular rate (centripetal and tangential terms), so the
    observation SD is

    .. math:: \\sigma_k = \\sqrt{\\sigma_0^2 + (c_a\\,||a_k| - 1|)^2 + (c_\\omega\\,\\omega_k)^2}

    and samples of a saturated accelerometer are not used.
    """
    w, a = _check(gyro_y_dps, acc_xz_g, fs_hz)
    z = leg_pitch_from_acc_deg(a[:, 0], a[:, 1])
    sd = smoother_obs_noise_deg(w, a, params)
    ok = _valid(a, saturated)
    sd = np.where(ok, sd, np.nan)
    return smooth_pitch(w, z, fs_hz, params.kalman, obs_noise_deg=sd, initial_pitch_deg=_initial_pitch(a, fs_hz),
                        initial_bias_dps=initial_bias_dps(w, fs_hz, a)).pitch_deg


def pitch_inertial(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, tau_s: float = LEG_INERTIAL_TAU_S,
                   iterations: int = 3):
    r"""Offline: the integrated rate, its slow error removed with the accelerometer in the navigation frame.

    Parameters
    ----------
    gyro_y_dps, acc_xz_g, fs_hz, saturated
        As every method here (:mod:`gaitwatch_lib.conventions`).
    tau_s : float, default :data:`LEG_INERTIAL_TAU_S`
        Time constant of the zero-phase low-pass (2nd-order Butterworth at
        ``1 / (2 pi tau_s)`` Hz, applied forward and backward).
    iterations : int, default 3

    Notes
    -----
    The gyroscope gives the angle's fast changes exactly and its slow error
    not at all; the accelerometer the opposite. Rotated into the navigation
    frame with the current angle estimate :math:`\hat\theta = \theta + \delta`,
    the gravity-positive reading is :math:`R(\hat\theta) a_b = R(\delta)\,[0, 1]^T`
    plus the motion acceleration, and the motion acceleration of a limb
    averages to zero in the navigation frame over a few cycles (its velocity
    stays bounded) while it does not in the body frame (the body turns with
    it). Low-passed there, :math:`(\bar a_x, \bar a_z)` gives the slow error
    :math:`\delta = \operatorname{atan2}(\bar a_x, \bar a_z)`, which is
    removed; a few iterations converge. This is the idea of vqf's filtering
    in an almost inertial frame, done offline with a zero-phase filter.
    Saturated accelerometer samples are interpolated over.
    """
    import scipy.signal

    w, a = _check(gyro_y_dps, acc_xz_g, fs_hz)
    if not (np.isfinite(tau_s) and tau_s > 0):
        raise ValueError(f"tau_s={tau_s!r}: must be a positive time constant in s")
    theta = integrate_trapezoid(np.nan_to_num(w) - initial_bias_dps(w, fs_hz, a), fs_hz,
                                initial_deg=_initial_pitch(a, fs_hz))
    good = _valid(a, saturated)
    if good.sum() < 2:
        return theta
    sos = scipy.signal.butter(2, min(1.0 / (2 * np.pi * tau_s), 0.4 * fs_hz), fs=fs_hz, output="sos")
    idx = np.arange(w.size)
    for _ in range(int(iterations)):
        th = np.radians(theta)
        c, s = np.cos(th), np.sin(th)
        xn = np.interp(idx, idx[good], (c * a[:, 0] + s * a[:, 1])[good])
        zn = np.interp(idx, idx[good], (-s * a[:, 0] + c * a[:, 1])[good])
        if w.size > 3 * (2 * len(sos) + 1):
            xn, zn = scipy.signal.sosfiltfilt(sos, xn), scipy.signal.sosfiltfilt(sos, zn)
        else:
            xn, zn = np.full(w.size, xn.mean()), np.full(w.size, zn.mean())
        theta = theta - np.degrees(np.arctan2(xn, zn))
    return wrap_deg(theta)


def _axes3(w, a, fs_hz):
    """Leg unit axes as 3-axis arrays (missing axes zero), the initial quiet-standing bias removed.

    The quaternion filters (ours and vqf alike) expect a gyroscope whose bias is
    small; a unit calibrated with older constants can be several deg/s off, so
    the bias seen during the initial quiet standing (:func:`initial_bias_dps`)
    is removed first, as the 2-state filters start from it.
    """
    gyr = np.zeros((w.size, 3))
    gyr[:, 1] = np.radians(np.nan_to_num(w) - initial_bias_dps(w, fs_hz, a))
    acc = np.zeros((w.size, 3))
    acc[:, 0], acc[:, 2] = a[:, 0], a[:, 1]
    return gyr, acc


def pitch_mekf(gyro_y_dps, acc_xz_g, fs_hz, saturated=None):
    """The project's quaternion MEKF (offline) on the leg unit's axes (missing axes zero)."""
    from gaitwatch_lib.orientation.quaternion.filters import mekf_orientation

    w, a = _check(gyro_y_dps, acc_xz_g, fs_hz)
    gyr, acc = _axes3(w, a, fs_hz)
    # clipped readings enter the velocity with extra noise instead of being dropped (chosen on the
    # seed-1 training study: mean RMSE 1.39 -> 1.30 deg)
    q = mekf_orientation(gyr, acc, fs_hz, offline=True, saturated=saturated,
                         clipped_excess_g=1.0 if saturated is not None else None)
    return segment_pitch_from_quat_deg(q)


def pitch_vqf(gyro_y_dps, acc_xz_g, fs_hz, saturated=None):
    """vqf offline (6D) on the leg unit's axes; the peer, converted to the project convention."""
    from gaitwatch_lib.orientation.peers import vqf_orientation

    w, a = _check(gyro_y_dps, acc_xz_g, fs_hz)
    gyr, acc = _axes3(w, a, fs_hz)
    if saturated is not None:
        acc[np.asarray(saturated, bool)] = np.nan
    return segment_pitch_from_quat_deg(vqf_orientation(gyr, acc, fs_hz, offline=True))


PITCH_METHODS = {
    "acc": pitch_acc,
    "gyro": pitch_gyro,
    "lab-kf": pitch_lab_kf,
    "kf": pitch_kf,
    "gated-kf": pitch_gated_kf,
    "smoother": pitch_smoother,
    "inertial": pitch_inertial,
    "mekf": pitch_mekf,
    "vqf": pitch_vqf,
}


def leg_pitch(method: str, gyro_y_dps, acc_xz_g, fs_hz, saturated=None, **params):
    """Pitch of a leg segment by ``method`` (one of :data:`METHODS`), degrees."""
    if method not in PITCH_METHODS:
        raise ValueError(f"method={method!r}: must be one of {list(PITCH_METHODS)}")
    return PITCH_METHODS[method](gyro_y_dps, acc_xz_g, fs_hz, saturated=saturated, **params)
