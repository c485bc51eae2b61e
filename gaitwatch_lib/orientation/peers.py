"""Peer orientation filters (vqf) wrapped in the project's convention.

vqf (Laidig and Seel, "VQF: Highly accurate IMU orientation estimation with
bias estimation and magnetic disturbance rejection", Information Fusion 91,
2023) is the reference peer of the orientation benchmarks. Its Python
package expects specific force in m/s^2 and returns quaternions that rotate
sensor coordinates into an East-North-Up-like navigation frame (z up). The
functions here take and return data in this project's convention (see
:mod:`gaitwatch_lib.conventions`): gravity-positive accelerometer in g,
Hamilton scalar-first quaternions body -> navigation, navigation z down.

Derivation of the conversion
----------------------------
Let ``a_b`` be our gravity-positive reading in g. The specific force vqf
wants is ``f_b = -g0 * a_b`` in m/s^2 (``g0`` = 9.80665 m/s^2, see
:func:`gaitwatch_lib.conventions.specific_force_from_gravity_positive`). At
rest vqf's orientation ``R_v`` (sensor -> z-up frame) satisfies
``R_v f_b = [0, 0, +g0]``, i.e. ``R_v a_b = [0, 0, -1]``; ours satisfies
``R a_b = [0, 0, +1]``. Both hold for every rest posture if ``R = C R_v``
with ``C`` any rotation that maps z-up to z-down; we take the half turn
about the navigation x axis, ``C = diag(1, -1, -1)``, quaternion
``q_C = [0, 1, 0, 0]``, so::

    q = q_C * q_vqf            (Hamilton product)

The body (sensor) axes are not changed and the gyroscope (rad/s, body frame)
is passed as is. Since ``C`` keeps the x axis and flips y and z, the
navigation x axis of ``q`` is vqf's first axis (East for 9D fusion), y is
South and z is Down: a valid project navigation frame (the heading of the
project's frame is arbitrary). Pitch, the elevation of the body X axis
above the horizontal plane, is the same in both frames:
``asin(-R[2, 0]) = asin(R_v[2, 0])``.
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib import _checks
from gaitwatch_lib.conventions import STANDARD_GRAVITY_MS2, quat_multiply, specific_force_from_gravity_positive
from gaitwatch_lib.orientation.params import VqfParams

#: Quaternion of the half turn about x that maps vqf's z-up navigation frame onto ours (z down).
Q_ZUP_TO_ZDOWN = np.array([0.0, 1.0, 0.0, 0.0])


def _inputs(gyro_rps, acc_g, fs_hz, mag):
    """The arrays as C-contiguous float64 and the rate, checked by :mod:`gaitwatch_lib._checks`."""
    gyr = _checks.array_n3("gyro_rps", gyro_rps)
    acc = _checks.array_n3("acc_g", acc_g)
    m = None if mag is None else _checks.array_n3("mag", mag)
    _checks.same_length(gyro_rps=gyr, acc_g=acc, mag=m)
    fs = _checks.sampling_rate("fs_hz", fs_hz)
    _checks.min_samples("gyro_rps", gyr, 2)
    return gyr, acc, fs, m


def _nan_to_vqf(gyr, acc, mag):
    """vqf has no NaN handling: a NaN gyro sample becomes zero rate, a NaN acc sample [0,0,0].

    vqf skips accelerometer samples that are exactly [0, 0, 0] (its
    ``updateAcc``), so the NaN rows become prediction-only steps.
    """
    gyr = np.where(np.isfinite(gyr).all(axis=1, keepdims=True), gyr, 0.0)
    acc = np.where(np.isfinite(acc).all(axis=1, keepdims=True), acc, 0.0)
    if mag is not None:
        mag = np.where(np.isfinite(mag).all(axis=1, keepdims=True), mag, 0.0)
    return np.ascontiguousarray(gyr), np.ascontiguousarray(acc), mag


def vqf_to_project_quat(q_vqf):
    """Convert vqf quaternions (sensor -> z-up frame) to the project's (sensor -> z-down).

    Parameters
    ----------
    q_vqf : array_like, shape (..., 4)
        vqf output, Hamilton scalar first.

    Returns
    -------
    ndarray, shape (..., 4)
        ``q_C * q_vqf`` with ``q_C = [0, 1, 0, 0]``, see the module docstring
        and :mod:`gaitwatch_lib.conventions`.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.peers import vqf_to_project_quat
    >>> print(vqf_to_project_quat([1.0, 0.0, 0.0, 0.0]))
    [0. 1. 0. 0.]
    """
    return quat_multiply(Q_ZUP_TO_ZDOWN, np.asarray(q_vqf, dtype=float))


def vqf_orientation(gyro_rps, acc_g, fs_hz, mag=None, offline=True, *, gravity_ms2: float = STANDARD_GRAVITY_MS2,
                    nav_frame: str = "ned", params: VqfParams | None = None):
    """Orientation from vqf, in the project's convention.

    Parameters
    ----------
    gyro_rps : array_like, shape (n, 3)
        Gyroscope in rad/s, body frame (see :mod:`gaitwatch_lib.conventions`).
    acc_g : array_like, shape (n, 3)
        Gravity-positive accelerometer in g (an axis pointing down reads +1 g).
    fs_hz : float
        Sampling rate in Hz (> 0).
    mag : array_like, shape (n, 3), optional
        Magnetometer in any unit (vqf normalises it); ``None`` (default) for
        6D fusion.
    offline : bool, default True
        ``True``: :func:`vqf.offlineVQF` (acausal, uses the whole recording).
        ``False``: the causal :class:`vqf.VQF` run over the batch.
    gravity_ms2 : float, default 9.80665
        The g that ``acc_g`` is expressed in (m/s^2): vqf gets
        ``-gravity_ms2 * acc_g``. A data set calibrated with another g (the
        Wagyromag rig: 9.797024) passes its own.
    nav_frame : {"ned", "enu"}, default "ned"
        ``"ned"``: the project's z-down frame (the conversion below);
        ``"enu"``: vqf's own z-up quaternions, unconverted (the Wagyromag
        rig's angle is read from those, as the lab's comparison always did).
    params : VqfParams, optional
        vqf's ``tauAcc`` is ``params.tau_acc_s``; its other parameters are
        vqf's own defaults (``params.acc_mount_offset_deg`` is the rig
        methods' offset of the angle, not vqf's: it is not used here).
        Default None: every parameter vqf's own default (``VQFParams()``).

    Returns
    -------
    ndarray, shape (n, 4)
        Quaternions body -> navigation (z down; z up with ``nav_frame="enu"``),
        the 9D ones when ``mag`` is given, else the 6D ones.

    Raises
    ------
    ValueError
        Arrays of the wrong shape or length (fewer than 2 samples), a bad
        ``fs_hz``, ``gravity_ms2`` or ``nav_frame``, ``params`` not a
        :class:`~gaitwatch_lib.orientation.params.VqfParams` (naming the argument).

    Notes
    -----
    ``f = -9.80665 * acc_g`` m/s^2 is passed to vqf and its output is
    converted with ``q = [0, 1, 0, 0] * q_vqf``; derivation in the module
    docstring. NaN gyro samples become zero rate and NaN accelerometer
    samples ``[0, 0, 0]``, which vqf skips (prediction only).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> from gaitwatch_lib.orientation.peers import vqf_orientation
    >>> acc = np.tile([-0.5, 0.0, np.sqrt(3) / 2], (500, 1))   # nose up 30 deg, at rest
    >>> q = vqf_orientation(np.zeros((500, 3)), acc, 100.0)
    >>> print(round(float(quat_pitch_deg(q[-1])), 3))
    30.0
    """
    gyr, acc, fs, m = _inputs(gyro_rps, acc_g, fs_hz, mag)
    g = _checks.positive("gravity_ms2", gravity_ms2)
    if nav_frame not in ("ned", "enu"):
        raise ValueError(f"nav_frame must be 'ned' or 'enu', got {nav_frame!r}")
    vqf_params = {} if params is None else {"tauAcc": _checks.instance("params", params, VqfParams).tau_acc_s}
    import vqf  # the peer's C++ extension (0.1 s to load), loaded when first used

    f_ms2 = specific_force_from_gravity_positive(acc) * g
    gyr, f_ms2, m = _nan_to_vqf(gyr, f_ms2, m)
    if offline:
        out = vqf.offlineVQF(gyr, f_ms2, m, 1.0 / fs, vqf_params or None)
    else:
        filt = vqf.VQF(1.0 / fs, **vqf_params)
        out = filt.updateBatch(gyr, f_ms2, m)
    q = out["quat9D"] if m is not None else out["quat6D"]
    return q if nav_frame == "enu" else vqf_to_project_quat(q)


def vqf_batch(gyro_rps, acc_g, fs_hz, mag=None, *, params: VqfParams | None = None):
    """Causal vqf (its C++ ``VQF.updateBatch``), in the project's convention.

    Same arguments (``params``: a :class:`~gaitwatch_lib.orientation.params.VqfParams`
    or None, vqf's defaults) and result as :func:`vqf_orientation` with
    ``offline=False``: quaternions (n, 4) body -> navigation (z down), see
    :mod:`gaitwatch_lib.conventions`.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_to_euler_zyx
    >>> from gaitwatch_lib.orientation.peers import vqf_batch
    >>> acc = np.tile([0.0, 0.5, np.sqrt(3) / 2], (500, 1))   # right side down 30 deg
    >>> q = vqf_batch(np.zeros((500, 3)), acc, 100.0)
    >>> print(round(float(quat_to_euler_zyx(q[-1])[2]), 1))
    30.0
    """
    return vqf_orientation(gyro_rps, acc_g, fs_hz, mag=mag, offline=False, params=params)

