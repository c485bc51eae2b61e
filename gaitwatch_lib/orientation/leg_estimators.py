"""Pitch of a thigh or shank from its GaitWatch unit: the estimators the project compares.

A leg unit measures the rate about its Y axis and the accelerometer along X
and Z (:mod:`gaitwatch_lib.conventions`: X forward, Z down along the segment,
pitch 0 upright and positive with the distal end forward). Every estimator
here takes the same inputs, ``(gyro_y_dps (n,), acc_xz_g (n, 2), fs_hz,
saturated=None)``, those with parameters ONE parameter object (``params=``,
keyword only: :mod:`gaitwatch_lib.orientation.params`), and returns the pitch
in degrees on the recording's time axis, so that the validation compares like
with like. They are called by name, with the frozen parameters of
``gaitwatch_lib/params/legs.toml``, through
:func:`gaitwatch_lib.orientation.leg_pitch.leg_pitch` (the list of methods is
in :mod:`gaitwatch_lib.orientation.leg_pitch`; the registry in
:mod:`gaitwatch_lib.orientation.methods`).

Prepared inputs: what the tunable estimators (``kf``, ``gated-kf``,
``smoother``, ``inertial``) compute from the inputs alone, whatever their
parameters (the checked arrays, the accelerometer angle, the initial angle
and bias, the valid samples, ``| |a| - 1 |``, the intensity mask, ...), is
held by a :class:`PreparedInputs` (:func:`prepare_inputs`), computed once
when first needed. Each of those estimators is a ``*_prepared`` function of
one (``pitch_kf_prepared(prepared, params=...)``, ...), and the plain
function is that on freshly prepared inputs: both paths run the same
floating-point operations in the same order, so their results are
bit-identical. A tuning, which runs a method hundreds of times on the same
segments with other parameters, prepares each segment once
(:mod:`gaitwatch_lib.tuning.legs`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.signal

from gaitwatch_lib import _checks
from gaitwatch_lib.conventions import leg_pitch_from_acc_deg, segment_pitch_from_quat_deg, wrap_deg
from gaitwatch_lib.orientation.params import InertialParams, SmootherParams
from gaitwatch_lib.orientation.peers import vqf_orientation
from gaitwatch_lib.orientation.pitch.integration import integrate_trapezoid
from gaitwatch_lib.orientation.pitch.intensity import fsd_intensity
from gaitwatch_lib.orientation.pitch.kalman import (GatedKalmanParams, KalmanParams, PitchEstimate,
    acc_norm_deviation_g, acc_norm_obs_noise_deg, deviation_obs_noise_deg, gated_kalman_pitch, kalman_pitch,
    smooth_pitch)
from gaitwatch_lib.orientation.pitch.lab import LabKalmanParams, lab_kalman_pitch
from gaitwatch_lib.orientation.pitch.turn_crosstalk import MAX_GAIN, gain_from_design, heading_deg, turn_design
from gaitwatch_lib.orientation.quaternion.mekf import MekfParams, mekf_orientation

#: FSD threshold of the legs' intensity detector (dB), the lab's leg setting
#: (docs/lab-orientation.md, "Motion-intensity detectors FSD and LTSD").
LEG_FSD_THRESHOLD_DB = 3.0
#: Iterations of :func:`pitch_inertial` (the slow error converges in a few).
INERTIAL_ITERATIONS = 3
#: ``inertial`` with the trunk's vertical rate: most regressions of the turns' leak gain, and the change
#: of the gain that ends them (dimensionless; :mod:`gaitwatch_lib.orientation.pitch.turn_crosstalk`).
TURN_PASSES, TURN_GAIN_TOLERANCE = 6, 0.002


def _inputs(gyro_y_dps, acc_xz_g, fs_hz):
    """The rate (n,), the accelerometer (n, 2) and the rate in Hz, checked by :mod:`gaitwatch_lib._checks`."""
    w = _checks.array_1d("gyro_y_dps", gyro_y_dps)
    a = _checks.array_nk("acc_xz_g", acc_xz_g, 2, "x, z")
    _checks.same_length(gyro_y_dps=w, acc_xz_g=a)
    return w, a, _checks.sampling_rate("fs_hz", fs_hz)


@dataclass(frozen=True, eq=False)
class PreparedInputs:
    """A leg segment's inputs, checked, and what the tunable estimators derive from them alone.

    Made by :func:`prepare_inputs`. The derived values (properties) are
    computed when first asked for, by the very operations the plain
    estimators run, and then kept: the object is not changed otherwise
    (frozen), and holds no parameter.

    Attributes
    ----------
    gyro_y_dps : ndarray, shape (n,)
        Rate about the unit's Y axis (deg/s), C-contiguous float64.
    acc_xz_g : ndarray, shape (n, 2)
        Accelerometer X and Z (g), C-contiguous float64.
    fs_hz : float
        Sampling rate (Hz), > 0.
    saturated : array_like of bool, shape (n,), or None
        As given: samples whose accelerometer is at its rails.
    vertical_rate_dps : ndarray, shape (n,), or None
        The trunk's rate about the vertical (deg/s,
        :func:`~gaitwatch_lib.orientation.pitch.turn_crosstalk.vertical_rate_dps`),
        when known: ``inertial`` then removes the turns' leak into the rate.
    """

    gyro_y_dps: np.ndarray
    acc_xz_g: np.ndarray
    fs_hz: float
    saturated: object = None
    vertical_rate_dps: object = None

    @cached_property
    def acc_pitch_deg(self) -> np.ndarray:
        """Accelerometer angle (eq. 4.3, deg), shape (n,): the filters' observation."""
        return leg_pitch_from_acc_deg(self.acc_xz_g[:, 0], self.acc_xz_g[:, 1])

    @cached_property
    def initial_pitch_deg(self) -> float:
        """The accelerometer angle of the first 0.1 s, median (deg)."""
        return _initial_pitch(self.acc_xz_g, self.fs_hz)

    @cached_property
    def initial_bias_dps(self) -> float:
        """:func:`initial_bias_dps` of the inputs (deg/s)."""
        return initial_bias_dps(self.gyro_y_dps, self.fs_hz, self.acc_xz_g)

    @cached_property
    def valid(self) -> np.ndarray:
        """Samples with a finite accelerometer that is not saturated, bool, shape (n,)."""
        return _valid(self.acc_xz_g, self.saturated)

    @cached_property
    def acc_norm_deviation_g(self) -> np.ndarray:
        """``| |a| - 1 g |`` (g), shape (n,); NaN where the accelerometer is."""
        return acc_norm_deviation_g(self.acc_xz_g)

    @cached_property
    def rate_filled_dps(self) -> np.ndarray:
        """The rate with NaN read as 0 (deg/s), shape (n,)."""
        return np.nan_to_num(self.gyro_y_dps)

    @cached_property
    def intense(self) -> np.ndarray:
        """:func:`intensity_mask` of the accelerometer (bool, shape (n,)), gating ``gated-kf``."""
        return intensity_mask(self.acc_xz_g)

    @cached_property
    def inertial_start_deg(self) -> np.ndarray:
        """:func:`pitch_inertial`'s first angle: the rate less the initial bias, integrated (deg), shape (n,)."""
        return integrate_trapezoid(self.rate_filled_dps - self.initial_bias_dps, self.fs_hz,
                                   initial_deg=self.initial_pitch_deg)


def prepare_inputs(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, vertical_rate_dps=None) -> PreparedInputs:
    """A segment's inputs, checked once, for the ``*_prepared`` estimators (see :class:`PreparedInputs`).

    Parameters
    ----------
    gyro_y_dps : array_like, shape (n,)
        Rate about the unit's Y axis, deg/s.
    acc_xz_g : array_like, shape (n, 2)
        Accelerometer X and Z, g.
    fs_hz : float
        Sampling rate, Hz.
    saturated : array_like of bool, shape (n,), optional
        Samples whose accelerometer is at its rails.
    vertical_rate_dps : array_like, shape (n,), optional
        The trunk's rate about the vertical (deg/s), for ``inertial``'s turn
        compensation (:mod:`gaitwatch_lib.orientation.pitch.turn_crosstalk`).

    Returns
    -------
    PreparedInputs

    Raises
    ------
    ValueError
        Inputs that are not of these shapes or lengths, or a bad ``fs_hz`` (naming the argument).
    """
    w, a, fs_hz = _inputs(gyro_y_dps, acc_xz_g, fs_hz)
    if vertical_rate_dps is not None:
        vertical_rate_dps = _checks.array_1d("vertical_rate_dps", vertical_rate_dps)
        _checks.same_length(gyro_y_dps=w, vertical_rate_dps=vertical_rate_dps)
    return PreparedInputs(w, a, fs_hz, saturated, vertical_rate_dps)


def _prepared(prepared) -> PreparedInputs:
    return _checks.instance("prepared", prepared, PreparedInputs)


def pitch_acc(gyro_y_dps, acc_xz_g, fs_hz, saturated=None):
    """Accelerometer-only pitch (eq. 4.3); NaN where the accelerometer is saturated."""
    w, a, fs_hz = _inputs(gyro_y_dps, acc_xz_g, fs_hz)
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
    w, a, fs_hz = _inputs(gyro_y_dps, acc_xz_g, fs_hz)
    return integrate_trapezoid(np.nan_to_num(w), fs_hz, initial_deg=_initial_pitch(a, fs_hz))


def pitch_lab_kf(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, *, params: LabKalmanParams):
    """The lab's KF on the accelerometer angle, ``params`` its ``(alpha, beta)`` (the lab's legs: 1000, 0.001)."""
    _checks.instance("params", params, LabKalmanParams)
    w, a, fs_hz = _inputs(gyro_y_dps, acc_xz_g, fs_hz)
    z = leg_pitch_from_acc_deg(a[:, 0], a[:, 1])
    return lab_kalman_pitch(w, z, fs_hz, params).pitch_deg


def _valid(a, saturated):
    ok = np.all(np.isfinite(a), axis=1)
    if saturated is not None:
        ok &= ~np.asarray(saturated, bool)
    return ok


def kf_estimate(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, *, params: KalmanParams) -> PitchEstimate:
    """The leg KF's whole estimate: angle, bias, gain, innovation and variance per sample.

    The same filter, started the same way, as :func:`pitch_kf` (which returns
    its ``pitch_deg``), for showing the filter's internals.

    Parameters
    ----------
    gyro_y_dps : array_like, shape (n,)
        Rate about the unit's Y axis, deg/s.
    acc_xz_g : array_like, shape (n, 2)
        Accelerometer X and Z, g.
    fs_hz : float
        Sampling rate, Hz.
    saturated : array_like of bool, shape (n,), optional
        Samples whose accelerometer is at its rails (not used as observations).
    params : KalmanParams
        The filter's noise parameters (e.g. the frozen ``leg_pitch.FROZEN_PARAMS["kf"]``).

    Returns
    -------
    PitchEstimate
        See :class:`gaitwatch_lib.orientation.pitch.kalman.PitchEstimate`.

    Notes
    -----
    The angle starts at the accelerometer angle of the first 0.1 s (median)
    and the bias at the median rate of the first second if the segment stood
    still then (:func:`initial_bias_dps`), else 0. The same as
    :func:`kf_estimate_prepared` on :func:`prepare_inputs` of the inputs.
    """
    _checks.instance("params", params, KalmanParams)
    return kf_estimate_prepared(prepare_inputs(gyro_y_dps, acc_xz_g, fs_hz, saturated), params=params)


def kf_estimate_prepared(prepared: PreparedInputs, *, params: KalmanParams) -> PitchEstimate:
    """:func:`kf_estimate` on prepared inputs (:func:`prepare_inputs`); bit-identical to it."""
    _checks.instance("params", params, KalmanParams)
    p = _prepared(prepared)
    return kalman_pitch(p.gyro_y_dps, p.acc_pitch_deg, p.fs_hz, params, initial_pitch_deg=p.initial_pitch_deg,
                        initial_bias_dps=p.initial_bias_dps, obs_valid=p.valid)


def pitch_kf(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, *, params: KalmanParams):
    """The manual's 2-state KF (section 4.1.3) with physical noise ``params``, started from the quiet standing."""
    return kf_estimate(gyro_y_dps, acc_xz_g, fs_hz, saturated, params=params).pitch_deg


def pitch_kf_prepared(prepared: PreparedInputs, *, params: KalmanParams):
    """:func:`pitch_kf` on prepared inputs (:func:`prepare_inputs`): pitch (deg), shape (n,), bit-identical."""
    return kf_estimate_prepared(prepared, params=params).pitch_deg


def intensity_input_g(acc_xz_g) -> np.ndarray:
    """The legs' intensity-detector input ``sqrt(a_x^2 + a_z^2)`` (g, shape (n,)); NaN samples read 1 g."""
    a = np.asarray(acc_xz_g, dtype=float)
    return np.nan_to_num(np.hypot(a[:, 0], a[:, 1]), nan=1.0)


def intensity(acc_xz_g, threshold_db: float = LEG_FSD_THRESHOLD_DB):
    """The lab's FSD motion-intensity detector on :func:`intensity_input_g` (legs: 3 dB); the whole result."""
    return fsd_intensity(intensity_input_g(acc_xz_g), threshold_db=threshold_db)


def intensity_mask(acc_xz_g, threshold_db: float = LEG_FSD_THRESHOLD_DB):
    """The lab's FSD motion-intensity marker (per sample, bool) that gates :func:`pitch_gated_kf`."""
    return intensity(acc_xz_g, threshold_db).mask


def pitch_gated_kf(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, *, params: GatedKalmanParams):
    """The KF gated by the FSD intensity detector (:data:`LEG_FSD_THRESHOLD_DB`): ``params.calm``/``params.intense``."""
    _checks.instance("params", params, GatedKalmanParams)
    return pitch_gated_kf_prepared(prepare_inputs(gyro_y_dps, acc_xz_g, fs_hz, saturated), params=params)


def pitch_gated_kf_prepared(prepared: PreparedInputs, *, params: GatedKalmanParams):
    """:func:`pitch_gated_kf` on prepared inputs (:func:`prepare_inputs`): pitch (deg), shape (n,), bit-identical."""
    _checks.instance("params", params, GatedKalmanParams)
    p = _prepared(prepared)
    return gated_kalman_pitch(p.gyro_y_dps, p.acc_pitch_deg, p.fs_hz, p.intense, params,
                              initial_pitch_deg=p.initial_pitch_deg, initial_bias_dps=p.initial_bias_dps,
                              obs_valid=p.valid).pitch_deg


def _smoother_sd(rate_filled_dps, norm_deviation_g, params: SmootherParams):
    """:func:`smoother_obs_noise_deg` from the NaN-filled rate and ``| |a| - 1 |`` (deg, shape (n,))."""
    sd = deviation_obs_noise_deg(norm_deviation_g, params.kalman.acc_noise_deg, params.norm_gain_deg_per_g)
    return np.sqrt(sd ** 2 + (params.rate_gain_deg_per_dps * rate_filled_dps) ** 2)


def smoother_obs_noise_deg(gyro_y_dps, acc_xz_g, params: SmootherParams):
    """Per-sample observation SD of the smoother: base, ``|a|`` deviation and rate terms (deg)."""
    _checks.instance("params", params, SmootherParams)
    w = np.nan_to_num(np.asarray(gyro_y_dps, dtype=float))
    return _smoother_sd(w, acc_norm_deviation_g(acc_xz_g), params)


def pitch_smoother(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, *, params: SmootherParams):
    """Offline RTS smoother, its observation noise adapted to the motion (:class:`SmootherParams`).

    Notes
    -----
    The accelerometer angle is disturbed by the motion acceleration of the
    sensor; its size is bounded below by ``| |a| - 1 g |`` and grows with the
    segment's angular rate (centripetal and tangential terms), so the
    observation SD is

    .. math:: \\sigma_k = \\sqrt{\\sigma_0^2 + (c_a\\,||a_k| - 1|)^2 + (c_\\omega\\,\\omega_k)^2}

    and samples of a saturated accelerometer are not used. The same as
    :func:`pitch_smoother_prepared` on :func:`prepare_inputs` of the inputs.
    """
    _checks.instance("params", params, SmootherParams)
    return pitch_smoother_prepared(prepare_inputs(gyro_y_dps, acc_xz_g, fs_hz, saturated), params=params)


def pitch_smoother_prepared(prepared: PreparedInputs, *, params: SmootherParams):
    """:func:`pitch_smoother` on prepared inputs (:func:`prepare_inputs`): pitch (deg), shape (n,), bit-identical."""
    _checks.instance("params", params, SmootherParams)
    p = _prepared(prepared)
    sd = np.where(p.valid, _smoother_sd(p.rate_filled_dps, p.acc_norm_deviation_g, params), np.nan)
    return smooth_pitch(p.gyro_y_dps, p.acc_pitch_deg, p.fs_hz, params.kalman, obs_noise_deg=sd,
                        initial_pitch_deg=p.initial_pitch_deg, initial_bias_dps=p.initial_bias_dps).pitch_deg


def pitch_inertial(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, *, params: InertialParams,
                   vertical_rate_dps=None):
    r"""Offline: the integrated rate, its slow error removed with the accelerometer in the navigation frame.

    Parameters
    ----------
    gyro_y_dps, acc_xz_g, fs_hz, saturated
        As every method here (:mod:`gaitwatch_lib.conventions`).
    params : InertialParams
        ``params.tau_s``: time constant of the zero-phase low-pass (2nd-order
        Butterworth at ``1 / (2 pi tau_s)`` Hz, applied forward and backward).

    Returns
    -------
    ndarray, shape (n,)
        Pitch (deg), wrapped to [-180, 180).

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
    removed; a few iterations (:data:`INERTIAL_ITERATIONS`) converge. This is the idea of vqf's filtering
    in an almost inertial frame, done offline with a zero-phase filter.
    Saturated accelerometer samples are interpolated over.

    Turns: the unit's Y axis is never quite horizontal, so a turn about the
    vertical leaks into the rate, :math:`\omega_y = \dot\theta + k\,\omega_v`
    (:mod:`gaitwatch_lib.orientation.pitch.turn_crosstalk`), and leaves a
    step in the integrated angle that the slow correction spreads over
    seconds. With ``vertical_rate_dps``, the gain :math:`k` is regressed from
    the correction on the low-passed heading
    (:func:`~gaitwatch_lib.orientation.pitch.turn_crosstalk.crosstalk_gain`),
    :math:`k\,\omega_v` taken off the rate and the method run again: the gain
    is the root of "the correction still asks for a gain", found by secant
    steps until that is below :data:`TURN_GAIN_TOLERANCE` (at most
    :data:`TURN_PASSES` runs; one regression alone overshoots, the correction
    not being a plain low-pass of the error). No turn of at least
    :data:`~gaitwatch_lib.orientation.pitch.turn_crosstalk.MIN_TURN_DEG`: no change.
    ``gaitwatch bench lab`` shows what it does on lab-like trials with turns,
    beside vqf (which has no trunk rate); the README gives the figures.
    The same as :func:`pitch_inertial_prepared` on :func:`prepare_inputs` of the inputs.
    """
    _checks.instance("params", params, InertialParams)
    return pitch_inertial_prepared(prepare_inputs(gyro_y_dps, acc_xz_g, fs_hz, saturated, vertical_rate_dps),
                                   params=params)


def pitch_inertial_prepared(prepared: PreparedInputs, *, params: InertialParams):
    """:func:`pitch_inertial` on prepared inputs (:func:`prepare_inputs`): pitch (deg), shape (n,), bit-identical."""
    _checks.instance("params", params, InertialParams)
    p = _prepared(prepared)
    tau_s = params.tau_s
    w, a, fs_hz = p.gyro_y_dps, p.acc_xz_g, p.fs_hz
    theta = p.inertial_start_deg
    good = p.valid
    if good.sum() < 2:
        return theta.copy()  # a new array, as ever: the prepared one stays as it is
    sos = scipy.signal.butter(2, min(1.0 / (2 * np.pi * tau_s), 0.4 * fs_hz), fs=fs_hz, output="sos")
    out = _inertial_passes(theta, a, good, sos)
    if p.vertical_rate_dps is None:
        return wrap_deg(out)
    psi = heading_deg(p.vertical_rate_dps, fs_hz)
    design = turn_design(psi, fs_hz, tau_s)
    if design is None:
        return wrap_deg(out)  # no turn to learn from

    def step(gain, out):  # the gain the correction still asks for, on the rate less gain * the vertical rate
        return gain_from_design(theta - gain * psi - out, design)

    # secant iterations on step(gain) = 0 (step is nearly linear in the gain: one secant lands near the root)
    g0, f0 = 0.0, step(0.0, out)
    if f0 == 0.0:
        return wrap_deg(out)
    g1 = float(np.clip(f0, -MAX_GAIN, MAX_GAIN))
    for _ in range(TURN_PASSES):
        out = _inertial_passes(theta - g1 * psi, a, good, sos)
        f1 = step(g1, out)
        if abs(f1) < TURN_GAIN_TOLERANCE or f1 == f0:
            break
        g0, g1, f0 = g1, float(np.clip(g1 - f1 * (g1 - g0) / (f1 - f0), -MAX_GAIN, MAX_GAIN)), f1
        if g1 == g0:
            break
    return wrap_deg(out)


def _inertial_passes(theta, a, good, sos):
    """:func:`pitch_inertial`'s correction of the angle ``theta`` (deg, not wrapped) by the low-passed gravity."""
    idx = np.arange(theta.size)
    for _ in range(INERTIAL_ITERATIONS):
        th = np.radians(theta)
        c, s = np.cos(th), np.sin(th)
        xn = np.interp(idx, idx[good], (c * a[:, 0] + s * a[:, 1])[good])
        zn = np.interp(idx, idx[good], (-s * a[:, 0] + c * a[:, 1])[good])
        if theta.size > 3 * (2 * len(sos) + 1):
            xn, zn = scipy.signal.sosfiltfilt(sos, xn), scipy.signal.sosfiltfilt(sos, zn)
        else:
            xn, zn = np.full(theta.size, xn.mean()), np.full(theta.size, zn.mean())
        theta = theta - np.degrees(np.arctan2(xn, zn))
    return theta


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


def pitch_mekf(gyro_y_dps, acc_xz_g, fs_hz, saturated=None, *, params: MekfParams):
    """The project's quaternion MEKF (offline) on the leg unit's axes (missing axes zero), ``params`` its parameters.

    The frozen leg parameters (``gaitwatch_lib/params/legs.toml``) are
    :class:`~gaitwatch_lib.orientation.quaternion.mekf.MekfParams`' defaults
    but for ``clipped_excess_g = 1.0`` (the ``saturated`` (clipped) readings
    enter the velocity with extra noise instead of being dropped; without a
    ``saturated`` mask that field changes nothing) and the accelerometer noise
    density, tuned on the training study (``gaitwatch tune legs``): about
    7e-4 g/sqrt(Hz), five times the sensor's own, for the soft-tissue wobble
    and the missing Y axis of a leg unit. With the sensor's 1.5e-4 the filter
    trusted the accelerometer so much that it drifted 5-8 deg on thighs in
    trials with turns (``gaitwatch bench lab --seeds``).
    """
    _checks.instance("params", params, MekfParams)
    w, a, fs_hz = _inputs(gyro_y_dps, acc_xz_g, fs_hz)
    gyr, acc = _axes3(w, a, fs_hz)
    q = mekf_orientation(gyr, acc, fs_hz, offline=True, saturated=saturated, params=params)
    return segment_pitch_from_quat_deg(q)


def pitch_vqf(gyro_y_dps, acc_xz_g, fs_hz, saturated=None):
    """vqf offline (6D) on the leg unit's axes; the peer, converted to the project convention."""
    w, a, fs_hz = _inputs(gyro_y_dps, acc_xz_g, fs_hz)
    gyr, acc = _axes3(w, a, fs_hz)
    if saturated is not None:
        acc[np.asarray(saturated, bool)] = np.nan
    return segment_pitch_from_quat_deg(vqf_orientation(gyr, acc, fs_hz, offline=True))
