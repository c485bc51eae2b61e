"""Turns leak into a leg unit's one gyroscope axis; the trunk's rate about the vertical removes the leak.

Frames and signs: :mod:`gaitwatch_lib.conventions` (Z down; the leg pitch 0
upright, positive with the distal end forward). A leg unit measures the rate
about its Y axis only (manual chapter 4). While the subject turns, the whole
body rotates about the vertical at a rate :math:`\\omega_v`. That rotation
does not change the segment's pitch in its own sagittal plane, but the unit's
Y axis is not exactly horizontal (the leg leans into the turn, the hip is
ab- or adducted, the unit is strapped with some roll), so the gyroscope reads

.. math:: \\omega_y = \\dot\\theta + k\\,\\omega_v, \\qquad k = \\hat y \\cdot \\hat d

with :math:`\\hat d` the downward vertical: :math:`k` is the sine of the
tilt of the unit's Y axis from the horizontal. Integrated, a 180-deg turn
with the axis tilted 8 deg leaves a step of :math:`180 \\sin 8^\\circ = 25`
deg in the angle. The accelerometer corrects it only slowly (it is the
signal's slow part), so every method that integrates the rate is worse for
seconds after each turn.

The trunk box has a three-axis gyroscope and accelerometer, so the trunk's
rate about the vertical (:func:`vertical_rate_dps`) is known; the legs turn
with it. :func:`crosstalk_gain` finds :math:`k` of one segment from the
correction that the accelerometer asks for: integrated, the leak is
:math:`k\\,\\psi(t)` with :math:`\\psi = \\int \\omega_v\\,dt` the trunk's
heading, so the slow correction :math:`D(t)` regresses on the low-passed
heading (with an offset and a linear trend for the gyroscope's bias):

.. math:: D(t) \\approx k\\, \\mathrm{LP}[\\psi](t) + c_0 + c_1 t .

Used by :func:`gaitwatch_lib.orientation.leg_estimators.pitch_inertial`
(``vertical_rate_dps``); the module docstring of :mod:`gaitwatch_lib.validation.trial`
says where the rate comes from.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from gaitwatch_lib import _checks

#: The heading must turn by at least this (deg, after its linear trend is removed) for a gain.
MIN_TURN_DEG = 90.0
#: Largest gain accepted: the sine of a 30-deg tilt of the unit's Y axis.
MAX_GAIN = 0.5
#: Low-pass of the trunk's accelerometer that gives the vertical (Hz).
GRAVITY_CUTOFF_HZ = 0.5


def vertical_rate_dps(gyro_dps, acc_g, fs_hz, gravity_cutoff_hz: float = GRAVITY_CUTOFF_HZ) -> np.ndarray:
    """The trunk unit's rate about the downward vertical (deg/s).

    Parameters
    ----------
    gyro_dps : array_like, shape (n, 3)
        The trunk's calibrated gyroscope (deg/s), :mod:`gaitwatch_lib.conventions` axes.
    acc_g : array_like, shape (n, 3)
        The trunk's gravity-positive accelerometer (g): at rest it points down.
    fs_hz : float
        Sampling rate (Hz), > 0.
    gravity_cutoff_hz : float, default 0.5
        The accelerometer is low-passed (zero-phase Butterworth-2) at this
        frequency (Hz) to give the vertical in the trunk's axes.

    Returns
    -------
    ndarray, shape (n,)
        :math:`\\omega \\cdot \\hat d`, deg/s: positive turning to the subject's
        right seen from above (right-hand rule about the downward vertical).
        Samples without a finite gyroscope read 0.

    Raises
    ------
    ValueError
        Arrays not of these shapes or lengths, a bad ``fs_hz`` or cutoff, or
        an accelerometer that never reads gravity (naming the argument).

    Examples
    --------
    >>> import numpy as np
    >>> n = 400
    >>> gyro = np.tile([0.0, 0.0, 90.0], (n, 1))     # about the unit's Z (down), upright
    >>> acc = np.tile([0.0, 0.0, 1.0], (n, 1))
    >>> print(round(float(vertical_rate_dps(gyro, acc, 100.0)[200]), 6))
    90.0
    """
    g = _checks.array_nk("gyro_dps", gyro_dps, 3, "x, y, z")
    a = _checks.array_nk("acc_g", acc_g, 3, "x, y, z")
    _checks.same_length(gyro_dps=g, acc_g=a)
    fs_hz = _checks.sampling_rate("fs_hz", fs_hz)
    if not (np.isfinite(gravity_cutoff_hz) and 0 < gravity_cutoff_hz < 0.5 * fs_hz):
        raise ValueError(f"gravity_cutoff_hz must lie in (0, fs_hz / 2 = {0.5 * fs_hz:g}) Hz, "
                         f"got {gravity_cutoff_hz!r}")
    ok = np.all(np.isfinite(a), axis=1)
    if ok.sum() < 2:
        raise ValueError("acc_g: fewer than 2 finite samples, no vertical")
    idx = np.arange(a.shape[0])
    a = np.column_stack([np.interp(idx, idx[ok], a[ok, i]) for i in range(3)])
    sos = scipy.signal.butter(2, gravity_cutoff_hz, fs=fs_hz, output="sos")
    if a.shape[0] > 3 * (2 * len(sos) + 1):
        a = scipy.signal.sosfiltfilt(sos, a, axis=0)
    norm = np.linalg.norm(a, axis=1)
    if not np.median(norm) > 0.5:
        raise ValueError(f"acc_g: the low-passed accelerometer reads {np.median(norm):.2f} g, not gravity "
                         "(about 1 g): no vertical")
    return np.einsum("ij,ij->i", np.nan_to_num(g), a / np.maximum(norm, 1e-9)[:, None])


def heading_deg(vertical_rate, fs_hz) -> np.ndarray:
    """:math:`\\psi(t) = \\int \\omega_v\\,dt` (deg), 0 at the first sample (rectangle rule), shape (n,)."""
    w = np.nan_to_num(np.asarray(vertical_rate, dtype=float))
    return np.concatenate([[0.0], np.cumsum(w[1:])]) / float(fs_hz)


def turn_design(heading, fs_hz, tau_s, min_turn_deg: float = MIN_TURN_DEG):
    """The regressors of :func:`crosstalk_gain` for one heading and low-pass, or None when it does not turn.

    Parameters as :func:`crosstalk_gain`. Returns an (n, 3) array: the heading
    low-passed (zero-phase Butterworth-2 at ``1 / (2 pi tau_s)`` Hz), an offset
    and the time (s). Made once per segment and low-pass: the gain is then
    regressed on it as often as asked (:func:`gain_from_design`).
    """
    psi = np.asarray(heading, dtype=float)
    n = psi.size
    if n < 10:
        return None
    t = np.arange(n) / float(fs_hz)
    trend = np.column_stack([np.ones(n), t])
    turn = psi - trend @ np.linalg.lstsq(trend, psi, rcond=None)[0]
    if not np.ptp(turn) >= min_turn_deg:
        return None
    sos = scipy.signal.butter(2, min(1.0 / (2 * np.pi * tau_s), 0.4 * fs_hz), fs=fs_hz, output="sos")
    lp = scipy.signal.sosfiltfilt(sos, psi) if n > 3 * (2 * len(sos) + 1) else psi
    return np.column_stack([lp, trend])


def gain_from_design(correction_deg, design, max_gain: float = MAX_GAIN) -> float:
    """:func:`crosstalk_gain` on the regressors of :func:`turn_design` (0 for None)."""
    if design is None:
        return 0.0
    d = np.asarray(correction_deg, dtype=float)
    if d.shape != design.shape[:1]:
        return 0.0
    ok = np.isfinite(d)
    k = float(np.linalg.lstsq(design[ok], d[ok], rcond=None)[0][0])
    return float(np.clip(k, -max_gain, max_gain)) if np.isfinite(k) else 0.0


def crosstalk_gain(correction_deg, heading, fs_hz, tau_s, min_turn_deg: float = MIN_TURN_DEG,
                   max_gain: float = MAX_GAIN) -> float:
    """The gain :math:`k` of the turns' leak into a leg unit's rate (module docstring), from one pass.

    Parameters
    ----------
    correction_deg : array_like, shape (n,)
        What the accelerometer took off the integrated rate (deg): the
        integrated angle minus the corrected one, unwrapped.
    heading : array_like, shape (n,)
        The trunk's heading :math:`\\psi` (deg, :func:`heading_deg`).
    fs_hz : float
        Sampling rate (Hz).
    tau_s : float
        Time constant of the correction's low-pass (s): the heading is
        low-passed the same way (zero-phase Butterworth-2 at ``1 / (2 pi tau_s)`` Hz).
    min_turn_deg : float, default :data:`MIN_TURN_DEG`
        The gain is 0 when the heading, less its linear trend (a gyroscope
        bias), spans less than this (deg): no turn to learn from.
    max_gain : float, default :data:`MAX_GAIN`
        The gain is clipped to ``[-max_gain, max_gain]``.

    Returns
    -------
    float
        :math:`k` (dimensionless), the least-squares slope of the correction on
        the low-passed heading, with an offset and a linear trend
        (:func:`turn_design`, :func:`gain_from_design`).
    """
    if np.shape(correction_deg) != np.shape(heading):
        return 0.0
    return gain_from_design(correction_deg, turn_design(heading, fs_hz, tau_s, min_turn_deg), max_gain)
