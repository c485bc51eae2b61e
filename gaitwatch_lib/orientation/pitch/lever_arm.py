"""Acceleration of an inertial unit on an arm turning about a fixed axis (a pendulum rig, a leg segment).

An accelerometer away from the axis of rotation reads, besides gravity, the
tangential and centripetal acceleration of its own circular motion; its
angle (manual eq. 4.3) is then wrong exactly when the unit moves. When the
axis is fixed and parallel to the unit's Y axis (the pitch axis), that
acceleration follows from the measured rate and the unit's position on the
arm, and can be removed from the accelerometer before its angle is taken
(the idea of the lab's 10-state EKF, on a fixed axis). Frames and signs:
:mod:`gaitwatch_lib.conventions`.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from gaitwatch_lib import _checks


def lever_arm_acceleration_g(rate_dps, fs_hz, lever_arm_m, cutoff_hz, gravity_ms2=9.80665):
    """Acceleration of a sensor turning about a fixed axis parallel to its Y axis, in g.

    Parameters
    ----------
    rate_dps : array_like, shape (n,)
        Rate about the body Y axis (deg/s), right-hand rule (see
        :mod:`gaitwatch_lib.conventions`).
    fs_hz : float
        Sampling rate (Hz), > 0.
    lever_arm_m : sequence of 2 floats
        ``(p_x, p_z)``: the sensor's position relative to the axis, in the
        body X and Z axes (metres).
    cutoff_hz : float
        Cut-off of the zero-phase 2nd-order Butterworth low-pass applied to
        the rate before differentiating (Hz; offline; must be below ``fs_hz / 2``).
    gravity_ms2 : float, default 9.80665
        The g used to express the result in g (m/s^2), > 0.

    Returns
    -------
    ndarray, shape (n, 3)
        Kinematic acceleration :math:`\\dot\\omega \\times p + \\omega \\times (\\omega \\times p)`
        in the body frame, in g. A gravity-positive accelerometer (this
        project's convention) reads ``g_b - result``: add the result to
        remove the motion.

    Raises
    ------
    ValueError
        If ``rate_dps`` is not 1-D or has no finite sample, ``lever_arm_m``
        is not two finite numbers, or ``fs_hz``, ``cutoff_hz`` (below
        ``fs_hz / 2``) or ``gravity_ms2`` is not a finite positive number.

    Notes
    -----
    Physics. Let the axis pass through a point O fixed in space, and the
    sensor sit at :math:`p`, constant in the body frame, from O. The body
    frame turns with :math:`\\omega`; a point fixed in a rotating frame whose
    origin does not move has, in that frame, the acceleration

    .. math:: a = \\dot\\omega \\times p + \\omega \\times (\\omega \\times p)

    (no Coriolis term, as :math:`\\dot p = 0` in the body frame; no transport
    term, as O does not move). The first term is the tangential acceleration
    (along the circle, proportional to the angular acceleration), the second
    the centripetal one (:math:`-|\\omega|^2` times the component of
    :math:`p` normal to the axis, i.e. towards the axis). With the axis along
    body Y, :math:`\\omega = (0, w, 0)` and only the components of :math:`p`
    normal to it matter, :math:`p = (p_x, 0, p_z)`:

    .. math:: a = (\\dot w p_z - w^2 p_x,\\; 0,\\; -\\dot w p_x - w^2 p_z)

    in rad/s, rad/s^2 and m, divided by ``gravity_ms2``. By the project's
    accelerometer convention (:mod:`gaitwatch_lib.conventions`: gravity-positive,
    ``a_b = R^T (g_n - acc_n) / g``) the sensor reads gravity minus this,
    hence the sign of the correction.

    Numerics: NaN rates are linearly interpolated; the rate is low-passed
    (zero-phase, so the correction is not delayed) when it has more than 9
    samples, then differentiated by central differences (``numpy.gradient``).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.pitch.lever_arm import lever_arm_acceleration_g
    >>> a = lever_arm_acceleration_g(np.full(100, 180.0), 100.0, (0.0, 1.0), 10.0, 1.0)
    >>> print(np.round(a[50], 3))   # centripetal pi^2 m/s^2 towards the axis (-z)
    [ 0.    0.   -9.87]
    """
    fs = _checks.sampling_rate("fs_hz", fs_hz)
    w = _checks.array_1d("rate_dps", rate_dps)
    p = np.asarray(lever_arm_m, dtype=float)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ValueError(f"lever_arm_m must be two finite numbers (p_x, p_z) in m, got {lever_arm_m!r}")
    fc = _checks.positive("cutoff_hz", cutoff_hz)
    if fc >= fs / 2:
        raise ValueError(f"cutoff_hz must be below fs_hz / 2 = {fs / 2}, got {cutoff_hz!r}")
    g = _checks.positive("gravity_ms2", gravity_ms2)
    bad = ~np.isfinite(w)
    if bad.all():
        raise ValueError("rate_dps has no finite sample")
    if bad.any():
        idx = np.arange(w.size)
        w = np.interp(idx, idx[~bad], w[~bad])
    w = np.radians(w)
    if w.size > 9:
        b, a = scipy.signal.butter(2, fc / (fs / 2))
        w = scipy.signal.filtfilt(b, a, w)
    wd = np.gradient(w) * fs if w.size > 1 else np.zeros_like(w)
    px, pz = p
    return np.column_stack([wd * pz - w * w * px, np.zeros_like(w), -wd * px - w * w * pz]) / g
