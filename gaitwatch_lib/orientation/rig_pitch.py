r"""Angle of a sensor on a one-axis pitch rig (the lab's Wagyromag), by every method compared on it.

A pitch rig turns a triaxial IMU about one axis, parallel to the sensor's Y
axis, and measures the angle with a potentiometer. The rig's angle is the
*inclination* of the sensor's ``-X`` axis from the measured accelerometer
vector, ``atan2(sqrt(a_y^2 + a_z^2), -a_x)``, in [0, 180] degrees
(:func:`rig_pitch_from_gravity_deg`; the Wagyromag's axes and why its angle
behaves as a pitch in the sense of :mod:`gaitwatch_lib.conventions` are in
:mod:`gaitwatch_lib.datasets.wagyromag`). Every method here takes the same
inputs, a :class:`RigSignals`, and one parameter object, and returns the rig
angle in degrees; :mod:`gaitwatch_lib.orientation.methods` names them:

=================================  ==================================================
method                             what it is
=================================  ==================================================
``acc-only``                       the accelerometer's rig angle
``gyro-integration``               trapezoid integration from the first
                                   accelerometer angle (eq. 4.1)
``kf``                             the 2-state KF of manual section 4.1.3
``gated-kf``                       the KF with the accelerometer noise switched by
                                   the intensity mask (:class:`GatedKalmanParams`)
``smoother``                       the offline RTS smoother over the KF
``lever-rts-smoother``             the smoother on the accelerometer with the arm's
                                   rotational acceleration removed, plus a mount angle
``vqf-offline-6d``                 vqf offline (6D), its z-up quaternion turned into
                                   the rig angle, plus a mount angle
``lab-kf``, ``lab-gated-kf``       the lab's filters, ``(alpha, beta)`` parameters
=================================  ==================================================

The lever arm: a sensor at ``p = (p_x, 0, p_z)`` from the axis also measures
:math:`\dot\omega \times p + \omega \times (\omega \times p)`, which the rate
gyro gives (:func:`lever_compensated_acc_g`; the lab's 10-state EKF removes
modelled motion acceleration the same way).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitwatch_lib import _checks
from gaitwatch_lib.conventions import quat_to_matrix
from gaitwatch_lib.orientation.params import LeverSmootherParams, VqfParams
from gaitwatch_lib.orientation.peers import vqf_orientation
from gaitwatch_lib.orientation.pitch.integration import integrate_trapezoid
from gaitwatch_lib.orientation.pitch.kalman import (GatedKalmanParams, KalmanParams, gated_kalman_pitch, kalman_pitch,
    smooth_pitch)
from gaitwatch_lib.orientation.pitch.lab import (LabGatedKalmanParams, LabKalmanParams, lab_gated_kalman_pitch,
    lab_kalman_pitch)
from gaitwatch_lib.orientation.pitch.lever_arm import lever_arm_acceleration_g


@dataclass(frozen=True)
class RigSignals:
    """What every rig method takes: the rig's signals in one frame.

    Attributes
    ----------
    fs_hz : float
        Sampling rate (Hz), > 0.
    pitch_rate_dps : ndarray, shape (n,)
        Rate about the rig axis (deg/s), the derivative of the rig angle.
    acc_pitch_deg : ndarray, shape (n,)
        The accelerometer's rig angle (deg).
    gyro_dps : ndarray, shape (n, 3)
        The three gyroscope axes (deg/s), in the accelerometer's axes.
    acc_g : ndarray, shape (n, 3)
        Gravity-positive accelerometer (g, see :mod:`gaitwatch_lib.conventions`).
    gravity_ms2 : float
        The g that ``acc_g`` was divided by (m/s^2).
    intense : ndarray of bool, shape (n,)
        The rig's motion-intensity mask (the gated filters switch on it).

    Raises
    ------
    ValueError
        Arrays of the wrong shape or length, a bad rate or g.
    """

    fs_hz: float
    pitch_rate_dps: np.ndarray
    acc_pitch_deg: np.ndarray
    gyro_dps: np.ndarray
    acc_g: np.ndarray
    gravity_ms2: float
    intense: np.ndarray

    def __post_init__(self):
        _checks.sampling_rate("fs_hz", self.fs_hz)
        _checks.positive("gravity_ms2", self.gravity_ms2)
        n = _checks.same_length(pitch_rate_dps=_checks.array_1d("pitch_rate_dps", self.pitch_rate_dps, 2),
                                acc_pitch_deg=_checks.array_1d("acc_pitch_deg", self.acc_pitch_deg),
                                gyro_dps=_checks.array_n3("gyro_dps", self.gyro_dps),
                                acc_g=_checks.array_n3("acc_g", self.acc_g))
        _checks.bool_mask("intense", self.intense, (n,))


def rig_pitch_from_gravity_deg(vec) -> np.ndarray:
    """Rig angle of an accelerometer (or estimated vertical).

    Parameters
    ----------
    vec : array_like, shape (..., 3)
        Vector in the sensor's axes (those of ``RigSignals.acc_g``).

    Returns
    -------
    ndarray, shape (...)
        ``atan2(sqrt(v_y^2 + v_z^2), -v_x)`` in degrees, in [0, 180].

    Examples
    --------
    >>> from gaitwatch_lib.orientation.rig_pitch import rig_pitch_from_gravity_deg
    >>> print(round(float(rig_pitch_from_gravity_deg([-0.5, 0.0, 0.75 ** 0.5])), 6))
    60.0
    """
    v = np.asarray(vec, dtype=float)
    return np.degrees(np.arctan2(np.hypot(v[..., 1], v[..., 2]), -v[..., 0]))


def rig_pitch_from_quat_deg(quat, nav_frame: str = "ned") -> np.ndarray:
    """Rig angle of orientation quaternions estimated from the rig's gyro and accelerometer.

    Parameters
    ----------
    quat : array_like, shape (n, 4)
        Scalar-first unit quaternions, body to navigation.
    nav_frame : {"ned", "enu"}, default "ned"
        ``"ned"``: this project's z-down navigation frame, the filter fed
        ``acc_g`` as gravity-positive (see :mod:`gaitwatch_lib.conventions`);
        ``"enu"``: a z-up frame, the filter fed the specific force
        ``-acc_g`` (vqf's own output).

    Returns
    -------
    ndarray, shape (n,)
        :func:`rig_pitch_from_gravity_deg` of the estimated direction of
        gravity in the body frame, ``R.T @ [0, 0, 1]`` (ned) or
        ``-R.T @ [0, 0, 1]`` (enu), i.e. of the accelerometer at rest.

    Raises
    ------
    ValueError
        For another ``nav_frame``.
    """
    if nav_frame not in ("ned", "enu"):
        raise ValueError(f"nav_frame must be 'ned' or 'enu', got {nav_frame!r}")
    down = quat_to_matrix(quat)[..., 2, :]
    return rig_pitch_from_gravity_deg(down if nav_frame == "ned" else -down)


def lever_compensated_acc_g(signals: RigSignals, lever_x_m: float, lever_z_m: float,
                            cutoff_hz: float) -> np.ndarray:
    """Accelerometer with the rig's rotational acceleration removed, shape (n, 3), g.

    The sensor turns about a fixed axis parallel to its Y axis at
    ``(lever_x_m, lever_z_m)`` from it (sensor axes, metres); see
    :func:`gaitwatch_lib.orientation.pitch.lever_arm.lever_arm_acceleration_g`
    (the accelerometer is gravity-positive, so the kinematic term is added),
    with the rate low-passed at ``cutoff_hz`` before it is differentiated.
    """
    return signals.acc_g + lever_arm_acceleration_g(signals.pitch_rate_dps, signals.fs_hz,
                                                    (lever_x_m, lever_z_m), cutoff_hz, signals.gravity_ms2)


def rig_acc(signals: RigSignals) -> np.ndarray:
    """``acc-only``: the accelerometer's rig angle (deg), shape (n,)."""
    return signals.acc_pitch_deg


def rig_gyro(signals: RigSignals) -> np.ndarray:
    """``gyro-integration``: the rate integrated (eq. 4.1) from the first accelerometer angle (deg)."""
    return integrate_trapezoid(signals.pitch_rate_dps, signals.fs_hz, signals.acc_pitch_deg[0])


def rig_kf(signals: RigSignals, params: KalmanParams) -> np.ndarray:
    """``kf``: the 2-state KF (manual section 4.1.3) on the accelerometer's rig angle (deg)."""
    _checks.instance("params", params, KalmanParams)
    return kalman_pitch(signals.pitch_rate_dps, signals.acc_pitch_deg, signals.fs_hz, params).pitch_deg


def rig_gated_kf(signals: RigSignals, params: GatedKalmanParams) -> np.ndarray:
    """``gated-kf``: the KF, its accelerometer noise switched by ``signals.intense`` (deg)."""
    _checks.instance("params", params, GatedKalmanParams)
    return gated_kalman_pitch(signals.pitch_rate_dps, signals.acc_pitch_deg, signals.fs_hz, signals.intense,
                              params, smooth=False).pitch_deg


def rig_smoother(signals: RigSignals, params: KalmanParams) -> np.ndarray:
    """``smoother``: the offline RTS smoother over the KF (deg)."""
    _checks.instance("params", params, KalmanParams)
    return smooth_pitch(signals.pitch_rate_dps, signals.acc_pitch_deg, signals.fs_hz, params).pitch_deg


def rig_lever_smoother(signals: RigSignals, params: LeverSmootherParams) -> np.ndarray:
    """``lever-rts-smoother``: the smoother on the lever-compensated accelerometer angle plus the mount (deg).

    Notes
    -----
    Observation :math:`z_k = \\theta_{acc}(a_k + \\dot\\omega_k \\times p + \\omega_k \\times (\\omega_k \\times p))
    + \\delta_{mount}` with :func:`rig_pitch_from_gravity_deg` as :math:`\\theta_{acc}`.
    """
    _checks.instance("params", params, LeverSmootherParams)
    acc = lever_compensated_acc_g(signals, params.lever_x_m, params.lever_z_m, params.cutoff_hz)
    z = rig_pitch_from_gravity_deg(acc) + params.acc_mount_offset_deg
    return smooth_pitch(signals.pitch_rate_dps, z, signals.fs_hz, params.kalman).pitch_deg


def rig_vqf(signals: RigSignals, params: VqfParams) -> np.ndarray:
    """``vqf-offline-6d``: vqf offline (6D, ``tauAcc`` from ``params``), as a rig angle plus the mount (deg).

    vqf gets the gyroscope in rad/s and the specific force
    ``-signals.gravity_ms2 * acc_g`` (:func:`gaitwatch_lib.orientation.peers.vqf_orientation`);
    its own z-up quaternion gives the rig angle. A mounting offset of the
    accelerometer about the rig axis shifts the rig angle by the same amount:
    it is added to the output.
    """
    _checks.instance("params", params, VqfParams)
    q = vqf_orientation(np.radians(signals.gyro_dps), signals.acc_g, signals.fs_hz, offline=True,
                        gravity_ms2=signals.gravity_ms2, nav_frame="enu", params=params)
    return rig_pitch_from_quat_deg(q, "enu") + params.acc_mount_offset_deg


def rig_lab_kf(signals: RigSignals, params: LabKalmanParams) -> np.ndarray:
    """``lab-kf``: the lab's KF (``alpha, beta``) on the accelerometer's rig angle (deg)."""
    _checks.instance("params", params, LabKalmanParams)
    return lab_kalman_pitch(signals.pitch_rate_dps, signals.acc_pitch_deg, signals.fs_hz, params).pitch_deg


def rig_lab_gated_kf(signals: RigSignals, params: LabGatedKalmanParams) -> np.ndarray:
    """``lab-gated-kf``: the lab's gated KF, its two ``(alpha, beta)`` switched by ``signals.intense`` (deg)."""
    _checks.instance("params", params, LabGatedKalmanParams)
    return lab_gated_kalman_pitch(signals.pitch_rate_dps, signals.acc_pitch_deg, signals.fs_hz, signals.intense,
                                  params).pitch_deg
